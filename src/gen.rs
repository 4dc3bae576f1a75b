//! Spec generators for tests and benchmarks: families solvable or not by
//! construction, and random small specs and networks from a seed.
//!
//! Every generator is deterministic: the same arguments give the same text
//! on any machine.

use crate::model::{Domain, Model};
use crate::ran::{BehaviourEntry, RanFile, RAN_FORMAT};
use crate::rng::Rng;
use std::collections::BTreeMap;

/// The three variants of the chain family.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Chain {
    /// `set_i` makes `x_i` true and `x_{i+1}` arbitrary: the network
    /// "fix the first false sensor" is strong.
    Strong,
    /// `set_i` may also clear `x_{i-1}`: the goal stays reachable but loops
    /// exist, so the network is fair.
    Fair,
    /// `set_{n-1}` needs `!x_0`, which the network never leaves in place:
    /// the network is stuck one step before the goal.
    Stuck,
}

/// The chain family: `n` bool sensors, `n` actions, 2^n states, with the
/// network that fixes the first false sensor. Returns (spec, RAN) texts.
pub fn chain(n: usize, variant: Chain) -> (String, String) {
    assert!(n >= 2, "the chain family needs at least two sensors");
    let mut spec = format!("spec chain{n}\n\n");
    for i in 0..n {
        spec.push_str(&format!("sensor x{i}: bool\n"));
    }
    let all: Vec<String> = (0..n).map(|i| format!("x{i}")).collect();
    spec.push_str(&format!("\ngoal {}\n", all.join(" & ")));
    for i in 0..n {
        let mut cond = format!("!x{i}");
        if variant == Chain::Stuck && i == n - 1 {
            cond.push_str(" & !x0");
        }
        let mut effects = vec![format!("x{i}")];
        if i + 1 < n {
            effects.push(format!("x{} = *", i + 1));
        }
        if variant == Chain::Fair && i > 0 {
            effects.push(format!("x{} = *", i - 1));
        }
        spec.push_str(&format!(
            "\naction set{i} {{\n  when {cond} then {}\n}}\n",
            effects.join(", ")
        ));
    }
    let ran = RanFile {
        format: RAN_FORMAT.to_string(),
        spec: format!("chain{n}"),
        spec_hash: None,
        domain: None,
        behaviours: (0..n)
            .map(|i| BehaviourEntry {
                name: format!("set{i}(x{i})"),
                action: format!("set{i}"),
                until: format!("x{i}"),
                stimulus: "true".to_string(),
                extra: BTreeMap::new(),
            })
            .collect(),
        extra: BTreeMap::new(),
    };
    (spec, serde_json::to_string_pretty(&ran).expect("RAN serializes"))
}

/// Sizes for [`random_spec`].
#[derive(Clone, Copy, Debug)]
pub struct RandomSize {
    pub max_sensors: usize,
    pub max_actions: usize,
    pub max_rules: usize,
    /// Also measures and magnitude effects (`dec`, `inc`, `keep`). Default off, so that the specs of
    /// a seed stay what they were before magnitudes existed.
    pub magnitudes: bool,
    /// Also `possible` rules (about one in three). Default off, as above.
    pub possible: bool,
}

impl Default for RandomSize {
    fn default() -> Self {
        RandomSize {
            max_sensors: 4,
            max_actions: 3,
            max_rules: 3,
            magnitudes: false,
            possible: false,
        }
    }
}

#[derive(Clone, Copy)]
enum Ty {
    Bool,
    Int(i64, i64),
    Real,
    RealNonNeg,
}

fn literal(rng: &mut Rng, name: &str, ty: Ty, negate_ok: bool) -> String {
    match ty {
        Ty::Bool => {
            if negate_ok && rng.chance(1, 2) {
                format!("!{name}")
            } else {
                name.to_string()
            }
        }
        Ty::Int(lo, hi) => {
            let v = lo + rng.below((hi - lo + 1) as u64) as i64;
            match rng.below(4) {
                0 => format!("{name} != {v}"),
                1 if v < hi => format!("{name} in {v}..{hi}"),
                2 => format!("{name} <= {v}"),
                _ => format!("{name} = {v}"),
            }
        }
        Ty::Real => format!(
            "{name} {}",
            ["< 0", "= 0", "> 0", "!= 0", ">= 0"][rng.below(5) as usize]
        ),
        Ty::RealNonNeg => format!("{name} {}", ["= 0", "> 0"][rng.below(2) as usize]),
    }
}

fn conj(rng: &mut Rng, sensors: &[(String, Ty)], max: u64) -> String {
    let k = rng.below(max + 1);
    if k == 0 {
        return "true".to_string();
    }
    let mut parts = Vec::new();
    let mut used = Vec::new();
    for _ in 0..k {
        let i = rng.below(sensors.len() as u64) as usize;
        if used.contains(&i) {
            continue;
        }
        used.push(i);
        parts.push(literal(rng, &sensors[i].0, sensors[i].1, true));
    }
    parts.join(" & ")
}

/// A random small spec. It is well formed; its invariant may exclude every
/// state or its goal may be unsatisfiable, which the checker reports.
pub fn random_spec(seed: u64, size: RandomSize) -> String {
    let mut rng = Rng::new(seed);
    let n_sensors = 1 + rng.below(size.max_sensors.max(1) as u64) as usize;
    let sensors: Vec<(String, Ty)> = (0..n_sensors)
        .map(|i| {
            let ty = match rng.below(4) {
                0 => Ty::Bool,
                1 => Ty::Int(0, 1 + rng.below(2) as i64),
                2 => Ty::Real,
                _ => Ty::RealNonNeg,
            };
            (format!("s{i}"), ty)
        })
        .collect();
    let mut out = format!("spec random{seed}\n\n");
    for (name, ty) in &sensors {
        let t = match ty {
            Ty::Bool => "bool".to_string(),
            Ty::Int(lo, hi) => format!("{lo}..{hi}"),
            Ty::Real => "real".to_string(),
            Ty::RealNonNeg => "real >= 0".to_string(),
        };
        out.push_str(&format!("sensor {name}: {t}\n"));
    }
    if rng.chance(1, 3) {
        let a = conj(&mut rng, &sensors, 1);
        let b = conj(&mut rng, &sensors, 1);
        out.push_str(&format!("invariant {a} => {b}\n"));
    }
    let goal = {
        let g = conj(&mut rng, &sensors, 2);
        if g == "true" {
            literal(&mut rng, &sensors[0].0, sensors[0].1, true)
        } else {
            g
        }
    };
    out.push_str(&format!("goal {goal}\n"));
    let n_measures = if size.magnitudes { 1 + rng.below(2) as usize } else { 0 };
    for k in 0..n_measures {
        out.push_str(&format!("measure m{k}\n"));
    }
    let n_actions = 1 + rng.below(size.max_actions.max(1) as u64) as usize;
    for a in 0..n_actions {
        out.push_str(&format!("\naction a{a} {{\n"));
        let n_rules = 1 + rng.below(size.max_rules.max(1) as u64) as usize;
        for _ in 0..n_rules {
            let cond = conj(&mut rng, &sensors, 2);
            let n_eff = 1 + rng.below(2) as usize;
            let mut effects = Vec::new();
            let mut used = Vec::new();
            for _ in 0..n_eff {
                let i = rng.below(sensors.len() as u64) as usize;
                if used.contains(&i) {
                    continue;
                }
                used.push(i);
                let (name, ty) = &sensors[i];
                if rng.chance(1, 5) {
                    effects.push(format!("{name} = *"));
                } else {
                    effects.push(literal(&mut rng, name, *ty, true));
                }
            }
            if size.magnitudes {
                effects.extend(magnitude_effects(&mut rng, &sensors, &used, n_measures));
            }
            let marker = if size.possible && rng.chance(1, 3) {
                "possible "
            } else {
                ""
            };
            out.push_str(&format!("  {marker}when {cond} then {}\n", effects.join(", ")));
        }
        out.push_str("}\n");
    }
    if rng.chance(1, 4) {
        let during = rng.below(n_actions as u64);
        let (name, ty) = &sensors[rng.below(sensors.len() as u64) as usize];
        let cond = conj(&mut rng, &sensors, 1);
        let eff = literal(&mut rng, name, *ty, true);
        out.push_str(&format!(
            "\nevent e0 during a{during} {{\n  when {cond} then {eff}\n}}\n"
        ));
    }
    out
}

/// Up to two magnitude effects of distinct quantities: numeric sensors the rule's value effects
/// leave alone (so that no effect contradicts another), or measures.
fn magnitude_effects(rng: &mut Rng, sensors: &[(String, Ty)], used: &[usize], n_measures: usize) -> Vec<String> {
    let mut names: Vec<String> = sensors
        .iter()
        .enumerate()
        .filter(|(i, (_, ty))| !used.contains(i) && !matches!(ty, Ty::Bool))
        .map(|(_, (name, _))| name.clone())
        .collect();
    names.extend((0..n_measures).map(|k| format!("m{k}")));
    let mut out = Vec::new();
    // Mostly decreases, so that terminating networks are common enough to test.
    for _ in 0..2 {
        if names.is_empty() || !rng.chance(3, 4) {
            break;
        }
        let name = names.remove(rng.below(names.len() as u64) as usize);
        let word = ["dec", "dec", "dec", "inc", "keep"][rng.below(5) as usize];
        out.push(format!("{word} {name}"));
    }
    out
}

/// A random network for a model: 1 to `max_behaviours` behaviours, each
/// "an action until one sensor takes one value", with a random stimulus.
pub fn random_ran(model: &Model, seed: u64, max_behaviours: usize) -> RanFile {
    let mut rng = Rng::new(seed.wrapping_mul(31).wrapping_add(7));
    let sensors: Vec<(String, Ty)> = model
        .sensors
        .iter()
        .map(|s| {
            let ty = match s.domain {
                Domain::Bool => Ty::Bool,
                Domain::Int { lo, hi } => Ty::Int(lo, hi),
                Domain::Real => Ty::Real,
                Domain::RealNonNeg => Ty::RealNonNeg,
            };
            (s.name.clone(), ty)
        })
        .collect();
    let n = 1 + rng.below(max_behaviours.max(1) as u64) as usize;
    let behaviours = (0..n)
        .map(|k| {
            let a = &model.actions[rng.below(model.actions.len() as u64) as usize].name;
            let i = rng.below(sensors.len() as u64) as usize;
            let until = literal(&mut rng, &sensors[i].0, sensors[i].1, true);
            let stimulus = if rng.chance(1, 3) {
                "true".to_string()
            } else {
                conj(&mut rng, &sensors, 2)
            };
            BehaviourEntry {
                name: format!("b{k}:{a}({until})"),
                action: a.clone(),
                until,
                stimulus,
                extra: BTreeMap::new(),
            }
        })
        .collect();
    RanFile {
        format: RAN_FORMAT.to_string(),
        spec: model.name.clone(),
        spec_hash: None,
        domain: None,
        behaviours,
        extra: BTreeMap::new(),
    }
}
