//! Learned invariants: implications `A = a => B in V` between two sensors that hold in every
//! recorded state, where the data is strong enough to say that the values left out of `V` do not
//! occur with `A = a` (rather than were merely not met).
//!
//! The evidence test: among the recorded states (every sample's start and end) `n` have `A = a`,
//! and a fraction `p` of all recorded states has `B = b`. Had `B = b` been possible with `A = a`
//! at its usual rate, the chance of never meeting it in `n` states is `(1 - p)^n`; the value is
//! left out only when that is below [`InvariantTuning::max_chance`]. An implication the spec's
//! own invariants already imply (no state of its space has `A = a` and `B = b`) is not written.

use super::Sample;
use crate::model::{Model, SensorId, ValueSet};
use std::collections::BTreeMap;

/// The thresholds of invariant learning; each with its default and range.
#[derive(Clone, Debug)]
pub struct InvariantTuning {
    /// Recorded states with `A = a` needed before anything is said about them. Default 50; range 1 up.
    pub min_support: u64,
    /// A value is left out when the chance of never meeting it by accident is below this. Default
    /// 1e-6; range 0 to 1.
    pub max_chance: f64,
    /// Sensors with more values than this take no part (their implications would be many and
    /// weak). Default 16.
    pub max_values: u64,
    /// Invariants written at most (the best supported first). Default 24.
    pub max_invariants: usize,
}

impl Default for InvariantTuning {
    fn default() -> InvariantTuning {
        InvariantTuning {
            min_support: 50,
            max_chance: 1e-6,
            max_values: 16,
            max_invariants: 24,
        }
    }
}

/// `if_sensor = if_value => then_sensor in values`, found in `support` recorded states.
#[derive(Clone, Debug, PartialEq)]
pub struct LearnedInvariant {
    pub if_sensor: SensorId,
    pub if_value: u32,
    pub then_sensor: SensorId,
    pub values: ValueSet,
    pub support: u64,
}

impl LearnedInvariant {
    /// The spec line, with its support as a comment.
    pub fn text(&self, model: &Model) -> String {
        let size = model.sensor(self.if_sensor).domain.size();
        format!(
            "invariant {} => {}  // learned: holds in all {} recorded states with its condition",
            model.atom_text(self.if_sensor, &ValueSet::single(size, self.if_value)),
            model.atom_text(self.then_sensor, &self.values),
            self.support
        )
    }
}

/// The invariants the samples support (see the module's comment), deterministic (the order below,
/// then by sensors and values).
pub fn learn_invariants(model: &Model, samples: &[Sample], t: &InvariantTuning) -> Vec<LearnedInvariant> {
    let mut seen: BTreeMap<u64, u64> = BTreeMap::new();
    for s in samples {
        *seen.entry(s.from).or_default() += 1;
        *seen.entry(s.to).or_default() += 1;
    }
    let n_sensors = model.sensors.len();
    let small: Vec<usize> = (0..n_sensors)
        .filter(|&i| model.sensors[i].domain.size() <= t.max_values)
        .collect();
    // counts[a_sensor][b_sensor][a_value][b_value], over the recorded states with their counts.
    let size = |i: usize| model.sensors[i].domain.size() as usize;
    let mut counts: BTreeMap<(usize, usize), Vec<u64>> = BTreeMap::new();
    for &i in &small {
        for &j in &small {
            if i != j {
                counts.insert((i, j), vec![0; size(i) * size(j)]);
            }
        }
    }
    let mut digits = Vec::new();
    let mut total = 0u64;
    let mut of_value: Vec<Vec<u64>> = (0..n_sensors).map(|i| vec![0; size(i).min(1 << 16)]).collect();
    for (&state, &k) in &seen {
        model.decode(state, &mut digits);
        total += k;
        for &i in &small {
            of_value[i][digits[i] as usize] += k;
        }
        for (&(i, j), c) in counts.iter_mut() {
            c[digits[i] as usize * size(j) + digits[j] as usize] += k;
        }
    }
    if total == 0 {
        return Vec::new();
    }
    // Every implication the data supports, with the values it leaves out.
    let mut found: Vec<(usize, usize, usize, Vec<usize>, u64)> = Vec::new();
    for (&(i, j), c) in &counts {
        let (si, sj) = (size(i), size(j));
        for a in 0..si {
            let n_a: u64 = c[a * sj..(a + 1) * sj].iter().sum();
            if n_a < t.min_support {
                continue;
            }
            let left_out: Vec<usize> = (0..sj)
                .filter(|&b| {
                    let p = of_value[j][b] as f64 / total as f64;
                    c[a * sj + b] == 0 && (1.0 - p).powf(n_a as f64) < t.max_chance
                })
                .collect();
            if !left_out.is_empty() {
                found.push((i, a, j, left_out, n_a));
            }
        }
    }
    // The widest first (the most values left out, then the best supported), each written only if
    // it removes a state the spec and the invariants written before it still allow: so
    // `goal_dist = 0 => touch = 0` is written and its eight contrapositives are not.
    found.sort_by(|x, y| {
        y.3.len()
            .cmp(&x.3.len())
            .then(y.4.cmp(&x.4))
            .then((x.0, x.1, x.2).cmp(&(y.0, y.1, y.2)))
    });
    let mut space = model.space_set();
    let mut out = Vec::new();
    for (i, a, j, left_out, support) in found {
        if out.len() >= t.max_invariants {
            break;
        }
        let (si, sj) = (SensorId(i as u32), SensorId(j as u32));
        let if_set = model.atom_set(si, &ValueSet::single(size(i) as u64, a as u32));
        let removes: Vec<usize> = left_out
            .into_iter()
            .filter(|&b| {
                let mut x = if_set.clone();
                x.and_with(&model.atom_set(sj, &ValueSet::single(size(j) as u64, b as u32)));
                x.intersects(&space)
            })
            .collect();
        if removes.is_empty() {
            continue;
        }
        let mut values = ValueSet::empty(size(j) as u64);
        for b in (0..size(j)).filter(|b| !removes.contains(b)) {
            values.insert(b as u32);
        }
        let mut excluded = if_set;
        let mut not_then = model.atom_set(sj, &values);
        not_then.negate();
        excluded.and_with(&not_then);
        space.and_not_with(&excluded);
        out.push(LearnedInvariant {
            if_sensor: si,
            if_value: a as u32,
            then_sensor: sj,
            values,
            support,
        });
    }
    out
}
