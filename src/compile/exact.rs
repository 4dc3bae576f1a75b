//! A network that realises a policy exactly where the search space has none: stimuli of
//! `max_literals` literals may partition the states too coarsely for a policy the layers built
//! (`compile::repair::layered`), while a network of one behaviour per state, its stimulus the
//! state's whole valuation, realises any policy its variants can take. Between the two, a
//! decision list built greedily: each behaviour starts from one undecided state's valuation and a
//! variant that may decide it, drops what literals it can and widens the rest value by value,
//! as long as every undecided state it would decide takes an action the policy allows there and
//! lies where the variant can make progress (the paper's rule 3, as for every candidate); the one
//! that decides the most states is appended and its states are decided.

use super::candidates::{Candidate, Literal, Variant};
use crate::bitset::Bitset;
use crate::model::{Model, SensorId, ValueSet};

/// Undecided states tried as the start of each behaviour: the first ones in valuation order. More
/// give shorter lists and cost time in proportion.
const MAX_SEEDS: usize = 32;

/// Why no decision list was built: a state that no variant may decide with an action the policy
/// allows there.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct NoVariant {
    pub state: u64,
}

/// A decision list that takes, in every state of `live`, an action of `allowed(state)` (a bit per
/// action). `variants` are the variants with the states each may decide (its progress set);
/// `space` and `goal` the spec's states and goal states. The behaviours in priority order.
pub fn decision_list(
    model: &Model,
    space: &Bitset,
    goal: &Bitset,
    variants: &[(Variant, Bitset)],
    live: &Bitset,
    allowed: &dyn Fn(u64) -> u64,
) -> Result<Vec<Candidate>, NoVariant> {
    let n = model.n_valuations;
    let n_sensors = model.sensors.len();
    let sizes: Vec<u64> = (0..n_sensors)
        .map(|i| model.sensor(SensorId(i as u32)).domain.size())
        .collect();
    // The states of each value of each sensor.
    let atoms: Vec<Vec<Bitset>> = (0..n_sensors)
        .map(|i| {
            (0..sizes[i] as u32)
                .map(|x| model.atom_set(SensorId(i as u32), &ValueSet::single(sizes[i], x)))
                .collect()
        })
        .collect();
    let mut non_goal = space.clone();
    non_goal.and_not_with(goal);
    // Per variant: where it is not yet at its `until` (and not at the goal), and where it may
    // decide a state (progress, and an action the policy allows there).
    let n_actions = model.actions.len();
    let mut allowing: Vec<Bitset> = vec![Bitset::new(n); n_actions];
    for s in live.ones() {
        let bits = allowed(s);
        for (a, set) in allowing.iter_mut().enumerate() {
            if bits >> a & 1 == 1 {
                set.set(s);
            }
        }
    }
    let before_until: Vec<Bitset> = variants
        .iter()
        .map(|(v, _)| {
            let mut b = atoms[v.sensor.0 as usize][v.value as usize].clone();
            b.negate();
            b.and_with(&non_goal);
            b
        })
        .collect();
    let good: Vec<Bitset> = variants
        .iter()
        .map(|(v, progress)| {
            let mut g = progress.clone();
            g.and_with(&allowing[v.action.idx()]);
            g
        })
        .collect();
    let stimulus_set = |lits: &[Option<ValueSet>]| -> Bitset {
        let mut t = Bitset::full(n);
        for (i, l) in lits.iter().enumerate() {
            if let Some(vs) = l {
                let mut u = Bitset::new(n);
                for x in vs.iter() {
                    u.or_with(&atoms[i][x as usize]);
                }
                t.and_with(&u);
            }
        }
        t
    };
    let mut undecided = live.clone();
    let mut out = Vec::new();
    let mut digits = Vec::new();
    while !undecided.is_empty() {
        // The best behaviour: (states it decides, literals, its literals, variant index).
        let mut best: Option<(u64, usize, Vec<Option<ValueSet>>, usize)> = None;
        for seed in undecided.ones().take(MAX_SEEDS).collect::<Vec<_>>() {
            model.decode(seed, &mut digits);
            for (vi, (good_v, before_v)) in good.iter().zip(&before_until).enumerate() {
                if !good_v.get(seed) || !before_v.get(seed) {
                    continue;
                }
                // The undecided states this variant would decide wrongly: it must not be active in
                // any of them.
                let mut bad = undecided.clone();
                bad.and_with(before_v);
                bad.and_not_with(good_v);
                let mut lits: Vec<Option<ValueSet>> = (0..n_sensors)
                    .map(|i| Some(ValueSet::single(sizes[i], digits[i])))
                    .collect();
                for i in 0..n_sensors {
                    let kept = lits[i].take();
                    if stimulus_set(&lits).intersects(&bad) {
                        lits[i] = kept;
                    }
                }
                for i in 0..n_sensors {
                    for x in 0..sizes[i] as u32 {
                        let Some(vs) = &lits[i] else { break };
                        if vs.contains(x) {
                            continue;
                        }
                        let mut wider = vs.clone();
                        wider.insert(x);
                        let kept = lits[i].replace(wider);
                        if stimulus_set(&lits).intersects(&bad) {
                            lits[i] = kept;
                        } else if lits[i].as_ref().is_some_and(|w| w.is_full()) {
                            lits[i] = None;
                        }
                    }
                }
                let mut decided = stimulus_set(&lits);
                decided.and_with(before_v);
                decided.and_with(&undecided);
                let count = decided.count();
                let n_lits = lits.iter().filter(|l| l.is_some()).count();
                let better = match &best {
                    None => true,
                    Some((c, k, _, _)) => count > *c || (count == *c && n_lits < *k),
                };
                if better {
                    best = Some((count, n_lits, lits, vi));
                }
            }
        }
        let Some((_, _, lits, vi)) = best else {
            return Err(NoVariant {
                state: undecided.first_one().unwrap_or(0),
            });
        };
        let mut active = stimulus_set(&lits);
        active.and_with(&before_until[vi]);
        undecided.and_not_with(&active);
        let stimulus: Vec<Literal> = lits
            .into_iter()
            .enumerate()
            .filter_map(|(i, l)| l.map(|vs| (SensorId(i as u32), vs)))
            .collect();
        out.push(Candidate {
            variant: variants[vi].0,
            stimulus,
            active,
            progress: variants[vi].1.clone(),
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spec::{check_text, CheckOptions};

    fn model() -> Model {
        let text = "spec t\nsensor x: 0..3\nsensor y: 0..3\nsensor done: bool\ngoal done\n\
                    action a {\n  when !done then done\n}\naction b {\n  when !done then done\n}\n";
        check_text("t.bnet", text, &CheckOptions::default()).model.unwrap()
    }

    /// The states, goal states and non-goal states of `m`, and its variants, each of which may
    /// decide every non-goal state (both actions reach the goal from anywhere).
    fn problem(m: &Model) -> (Bitset, Bitset, Bitset, Vec<(Variant, Bitset)>) {
        let space = m.space_set();
        let goal = m.eval_set(&m.goal);
        let mut live = space.clone();
        live.and_not_with(&goal);
        let variants = crate::compile::candidates::variants(m)
            .into_iter()
            .map(|v| (v, live.clone()))
            .collect();
        (space, goal, live, variants)
    }

    /// The action the first active behaviour of `list` takes in `s`.
    fn taken(list: &[Candidate], s: u64) -> Option<usize> {
        list.iter().find(|c| c.active.get(s)).map(|c| c.variant.action.idx())
    }

    /// A checkerboard: `a` where x + y is even, `b` where it is odd. No network of few literals
    /// per stimulus tells the squares apart; the list takes the policy's action in each of the 16
    /// states, each of its behaviours deciding one state at least.
    #[test]
    fn a_checkerboard_policy_is_realised_state_by_state() {
        let m = model();
        let (space, goal, live, variants) = problem(&m);
        let mut digits = Vec::new();
        let policy = |s: u64| {
            let mut d = Vec::new();
            m.decode(s, &mut d);
            (d[0] + d[1]) as usize % 2
        };
        let list = decision_list(&m, &space, &goal, &variants, &live, &|s| 1 << policy(s)).unwrap();
        for s in live.ones() {
            m.decode(s, &mut digits);
            assert_eq!(taken(&list, s), Some(policy(s)), "state {digits:?}");
        }
        assert!(list.len() <= 16, "{}", list.len());
        // Where every action is allowed one behaviour of no literal does.
        let any = decision_list(&m, &space, &goal, &variants, &live, &|_| 0b11).unwrap();
        assert_eq!(any.len(), 1);
        assert!(any[0].stimulus.is_empty());
    }

    /// A state whose allowed actions no variant has: the list cannot be built, and the state is
    /// named.
    #[test]
    fn a_state_no_variant_may_decide_is_reported() {
        let m = model();
        let (space, goal, live, variants) = problem(&m);
        let lonely = live.ones().nth(5).unwrap();
        let got = decision_list(&m, &space, &goal, &variants, &live, &|s| {
            if s == lonely {
                0
            } else {
                1
            }
        });
        assert_eq!(got.err(), Some(NoVariant { state: lonely }));
    }
}
