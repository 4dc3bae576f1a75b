//! Behaviour variants (the paper's rule 1), regression from the goal (rules
//! 2 and 3), and the candidate behaviours the search chooses from.

use super::budget::{Budget, SearchStop};
use crate::bitset::Bitset;
use crate::model::{ActionId, Formula, Model, Origin, SensorId, ValueSet};
use std::collections::BTreeSet;

/// "Continue `action` until `sensor` = `value`."
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub struct Variant {
    pub action: ActionId,
    pub sensor: SensorId,
    pub value: u32,
}

/// A literal: the sensor's value is in the set.
pub type Literal = (SensorId, ValueSet);

/// A candidate behaviour: a variant with a stimulus (a conjunction of
/// literals).
#[derive(Clone, Debug)]
pub struct Candidate {
    pub variant: Variant,
    pub stimulus: Vec<Literal>,
    /// Where it is active: stimulus, not until, in the space, not a goal.
    pub active: Bitset,
    /// Where its action can make progress to its `until`: the union of the
    /// conditions of the rules that give the sensor that value. A behaviour
    /// may only decide states in here (the paper's rule 3: a behaviour
    /// fires where its preconditions hold, the others being established by
    /// the behaviours that suppress it).
    pub progress: Bitset,
}

impl Candidate {
    pub fn n_literals(&self) -> usize {
        self.stimulus.len()
    }
    pub fn until_formula(&self, model: &Model) -> Formula {
        let size = model.sensor(self.variant.sensor).domain.size();
        Formula::In(self.variant.sensor, ValueSet::single(size, self.variant.value))
    }
    pub fn stimulus_formula(&self) -> Formula {
        Formula::and(self.stimulus.iter().map(|(s, v)| Formula::In(*s, v.clone())).collect())
    }
    /// The paper's naming: `move_forward(goal_dist = 0)`.
    pub fn name(&self, model: &Model) -> String {
        format!(
            "{}({})",
            model.action(self.variant.action).name,
            model.formula_text(&self.until_formula(model))
        )
    }
}

/// Rule 1: for each action and each value one of its own rules (not an
/// event's) can give a sensor, the variant "the action until the sensor
/// has that value".
pub fn variants(model: &Model) -> Vec<Variant> {
    let mut out = BTreeSet::new();
    for (ai, a) in model.actions.iter().enumerate() {
        // An anomaly is not a purpose: only the action's own rules give
        // variants (events still shape every transition).
        for r in a.rules.iter().filter(|r| r.origin == Origin::Action) {
            for sensor in r.changed_sensors() {
                for v in r.values_given(model, sensor).iter().flat_map(|vs| vs.iter()) {
                    out.insert(Variant {
                        action: ActionId(ai as u32),
                        sensor,
                        value: v,
                    });
                }
            }
        }
    }
    out.into_iter().collect()
}

/// The literals of a formula that is a conjunction of sensor tests (others
/// contribute none: their applicability is not a conjunction).
pub fn literals(f: &Formula, out: &mut Vec<Literal>) {
    match f {
        Formula::In(s, vs) if !vs.is_full() && !vs.is_empty() => out.push((*s, vs.clone())),
        Formula::Not(inner) => {
            if let Formula::In(s, vs) = inner.as_ref() {
                let c = vs.complement();
                if !c.is_full() && !c.is_empty() {
                    out.push((*s, c));
                }
            }
        }
        Formula::And(fs) => fs.iter().for_each(|g| literals(g, out)),
        _ => {}
    }
}

fn push_unique(pool: &mut Vec<Literal>, l: &Literal) -> bool {
    if pool.contains(l) {
        false
    } else {
        pool.push(l.clone());
        true
    }
}

/// Regression from the goal: the variants that can matter, each with its
/// literal pool (the conditions of the rules it relies on, and the context
/// inherited from the behaviours it suppresses).
pub fn regression(model: &Model, max_pool: usize) -> Vec<(Variant, Vec<Literal>)> {
    let all = variants(model);
    let mut goal_lits = Vec::new();
    literals(&model.goal, &mut goal_lits);
    // The conditions of the rules a variant relies on.
    let pre = |v: &Variant| -> Vec<Literal> {
        let mut out = Vec::new();
        for r in &model.action(v.action).rules {
            if r.gives(model, v.sensor, v.value) {
                literals(&r.cond, &mut out);
            }
        }
        let mut uniq = Vec::new();
        for l in &out {
            push_unique(&mut uniq, l);
        }
        uniq
    };
    let achieves = |v: &Variant, l: &Literal| v.sensor == l.0 && l.1.contains(v.value);
    let mut pools: Vec<Option<Vec<Literal>>> = vec![None; all.len()];
    let mut queue: Vec<usize> = Vec::new();
    for (i, v) in all.iter().enumerate() {
        let is_goal_achiever = goal_lits.is_empty() || goal_lits.iter().any(|l| achieves(v, l));
        if is_goal_achiever {
            let mut pool = pre(v);
            for l in &goal_lits {
                if l.0 != v.sensor && pool.len() < max_pool {
                    push_unique(&mut pool, l);
                }
            }
            pools[i] = Some(pool);
            queue.push(i);
        }
    }
    while let Some(i) = queue.pop() {
        let pool_i = pools[i].clone().unwrap_or_default();
        let pre_i = pre(&all[i]);
        for (j, w) in all.iter().enumerate() {
            if !pre_i.iter().any(|l| achieves(w, l)) {
                continue;
            }
            // w suppresses all[i]: it inherits i's context, except what w
            // itself changes.
            let fresh = pools[j].is_none();
            let pool_j = pools[j].get_or_insert_with(|| pre(w));
            let mut grew = fresh;
            for l in &pool_i {
                if l.0 != w.sensor && pool_j.len() < max_pool {
                    grew |= push_unique(pool_j, l);
                }
            }
            if grew {
                queue.push(j);
            }
        }
    }
    // Goal achievers first (the paper's rule 2 puts them at the lowest
    // level): where the search ties, it prefers them.
    let is_goal_achiever = |v: &Variant| goal_lits.iter().any(|l| achieves(v, l));
    let mut out: Vec<(Variant, Vec<Literal>)> = all
        .into_iter()
        .zip(pools)
        .filter_map(|(v, p)| p.map(|p| (v, p)))
        .collect();
    out.sort_by_key(|(v, _)| (!is_goal_achiever(v), *v));
    out
}

/// All candidates: every regression variant with every consistent stimulus
/// of at most `max_literals` literals from its pool, keeping those active
/// somewhere.
pub fn candidates(
    model: &Model,
    space: &Bitset,
    goal: &Bitset,
    max_literals: usize,
    max_pool: usize,
    budget: &Budget,
) -> Result<Vec<Candidate>, SearchStop> {
    // Each candidate holds two bitsets over the valuations.
    let bytes_per_candidate = (model.n_valuations / 8 + 8).saturating_mul(2);
    let mut out = Vec::new();
    let live = {
        let mut l = space.clone();
        l.and_not_with(goal);
        l
    };
    for (v, pool) in regression(model, max_pool) {
        let mut progress = Bitset::new(model.n_valuations);
        for r in model
            .action(v.action)
            .rules
            .iter()
            .filter(|r| r.origin == Origin::Action)
        {
            if r.gives(model, v.sensor, v.value) {
                progress.or_with(&model.eval_set(&r.cond));
            }
        }
        let mut until = model.atom_set(
            v.sensor,
            &ValueSet::single(model.sensor(v.sensor).domain.size(), v.value),
        );
        until.negate();
        until.and_with(&live);
        let atoms: Vec<Bitset> = pool.iter().map(|(s, vs)| model.atom_set(*s, vs)).collect();
        let mut subsets: Vec<Vec<usize>> = vec![vec![]];
        for k in 1..=max_literals.min(pool.len()) {
            subsets.extend(combinations(pool.len(), k));
        }
        for sub in subsets {
            // One literal per sensor: two on the same sensor would be one.
            let sensors: BTreeSet<SensorId> = sub.iter().map(|&i| pool[i].0).collect();
            if sensors.len() != sub.len() {
                continue;
            }
            let mut active = until.clone();
            for &i in &sub {
                active.and_with(&atoms[i]);
            }
            if active.is_empty() {
                continue;
            }
            let mut stimulus: Vec<Literal> = sub.iter().map(|&i| pool[i].clone()).collect();
            stimulus.sort();
            if !active.intersects(&progress) {
                continue;
            }
            out.push(Candidate {
                variant: v,
                stimulus,
                active,
                progress: progress.clone(),
            });
            budget.check((out.len() as u64).saturating_mul(bytes_per_candidate))?;
        }
    }
    Ok(out)
}

fn combinations(n: usize, k: usize) -> Vec<Vec<usize>> {
    let mut out = Vec::new();
    let mut cur = Vec::new();
    fn rec(start: usize, n: usize, k: usize, cur: &mut Vec<usize>, out: &mut Vec<Vec<usize>>) {
        if cur.len() == k {
            out.push(cur.clone());
            return;
        }
        for i in start..n {
            cur.push(i);
            rec(i + 1, n, k, cur, out);
            cur.pop();
        }
    }
    rec(0, n, k, &mut cur, &mut out);
    out
}
