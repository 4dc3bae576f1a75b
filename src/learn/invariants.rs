//! Learned invariants: implications `A = a => B in V` between two sensors that hold in every
//! recorded state, where the data is strong enough to say that the values left out of `V` do not
//! occur with `A = a` (rather than were merely not met).
//!
//! The evidence test: among the recorded states (every sample's start and end) `n` have `A = a`,
//! and a fraction `p` of all recorded states has `B = b`. Had `B = b` been possible with `A = a`
//! at its usual rate, the chance of never meeting it in `n` states is `(1 - p)^n`; the value is
//! left out only when that is below [`InvariantTuning::max_chance`]. An implication the spec's
//! own invariants already imply (no state of its space has `A = a` and `B = b`) is not written, and
//! neither is one that would remove a goal state.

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
    /// A second test of the condition (`A = a & C = c => B in V`), for what no single value says
    /// (the object is never within reach at the lander unless carried).
    pub if_also: Option<(SensorId, u32)>,
    pub then_sensor: SensorId,
    pub values: ValueSet,
    pub support: u64,
}

impl LearnedInvariant {
    /// The spec line, with its support as a comment.
    pub fn text(&self, model: &Model) -> String {
        let atom = |s: SensorId, v: u32| model.atom_text(s, &ValueSet::single(model.sensor(s).domain.size(), v));
        let cond = match self.if_also {
            None => atom(self.if_sensor, self.if_value),
            Some((k, c)) => format!("{} & {}", atom(self.if_sensor, self.if_value), atom(k, c)),
        };
        format!(
            "invariant {cond} => {}  // learned: holds in all {} recorded states with its condition",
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
    // Every implication the data supports, with the values it leaves out: (if sensor, value, the
    // second test if any, then sensor, values left out, support).
    type Found = (usize, usize, Option<(usize, usize)>, usize, Vec<usize>, u64);
    let mut found: Vec<Found> = Vec::new();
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
                found.push((i, a, None, j, left_out, n_a));
            }
        }
    }
    // Two tests in the condition: only with two-valued second sensors and few-valued others, so
    // that the counts stay small.
    let pair_ok = |i: usize| size(i) <= 3;
    let mut pairs: BTreeMap<(usize, usize, usize), Vec<u64>> = BTreeMap::new();
    for &i in &small {
        for &k in small.iter().filter(|&&k| k > i && size(k) == 2 && pair_ok(i)) {
            for &j in small.iter().filter(|&&j| j != i && j != k) {
                pairs.insert((i, k, j), vec![0; size(i) * size(k) * size(j)]);
            }
        }
    }
    for (&state, &k) in &seen {
        model.decode(state, &mut digits);
        for (&(i, kk, j), c) in pairs.iter_mut() {
            c[(digits[i] as usize * size(kk) + digits[kk] as usize) * size(j) + digits[j] as usize] += k;
        }
    }
    for (&(i, kk, j), c) in &pairs {
        let sj = size(j);
        for a in 0..size(i) {
            for cv in 0..size(kk) {
                let base = (a * size(kk) + cv) * sj;
                let n_ac: u64 = c[base..base + sj].iter().sum();
                if n_ac < t.min_support {
                    continue;
                }
                let left_out: Vec<usize> = (0..sj)
                    .filter(|&b| {
                        let p = of_value[j][b] as f64 / total as f64;
                        c[base + b] == 0 && (1.0 - p).powf(n_ac as f64) < t.max_chance
                    })
                    .collect();
                if !left_out.is_empty() {
                    found.push((i, a, Some((kk, cv)), j, left_out, n_ac));
                }
            }
        }
    }
    // The widest first (the most values left out, then the best supported), each written only if
    // it removes a state the spec and the invariants written before it still allow: so
    // `goal_dist = 0 => touch = 0` is written and its eight contrapositives are not.
    // Single tests before pairs; within each, the widest first.
    found.sort_by(|x, y| {
        x.2.is_some()
            .cmp(&y.2.is_some())
            .then(y.4.len().cmp(&x.4.len()))
            .then(y.5.cmp(&x.5))
            .then((x.0, x.1, x.2, x.3).cmp(&(y.0, y.1, y.2, y.3)))
    });
    let mut space = model.space_set();
    let mut goal = model.eval_set(&model.goal);
    goal.and_with(&space);
    let mut out = Vec::new();
    for (i, a, also, j, left_out, support) in found {
        if out.len() >= t.max_invariants {
            break;
        }
        let (si, sj) = (SensorId(i as u32), SensorId(j as u32));
        let mut if_set = model.atom_set(si, &ValueSet::single(size(i) as u64, a as u32));
        if let Some((k, c)) = also {
            if_set.and_with(&model.atom_set(SensorId(k as u32), &ValueSet::single(size(k) as u64, c as u32)));
        }
        let removes: Vec<usize> = left_out
            .into_iter()
            .filter(|&b| {
                let mut x = if_set.clone();
                x.and_with(&model.atom_set(sj, &ValueSet::single(size(j) as u64, b as u32)));
                // Never a goal state: the data's starts rarely show the goal, and an invariant
                // that removed one would make the compiler miss a way to reach it.
                x.intersects(&space) && !x.intersects(&goal)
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
            if_also: also.map(|(k, c)| (SensorId(k as u32), c as u32)),
            then_sensor: sj,
            values,
            support,
        });
    }
    out
}
