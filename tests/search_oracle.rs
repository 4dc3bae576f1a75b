//! The first phase's search against the plainest oracle there is: every list of at most four
//! distinct candidates, on random covering instances (where each candidate is active, and where it
//! is correct), checked in order. The search's bounds (counting, packing, LP), its memo, its
//! dominance rules and its merging of candidates that act alike must never change the optimum.

use proptest::prelude::*;
use ranc::bitset::Bitset;
use ranc::compile::candidates::{Candidate, Variant};
use ranc::compile::search::{self, Found, SearchOptions};
use ranc::model::{ActionId, SensorId, ValueSet};
use ranc::rng::Rng;

const MAX_LEN: usize = 4;

/// A random instance: `n_states` undecided states, candidates with random active sets, each
/// correct on a random part of where it is active, with zero to two literals.
fn instance(seed: u64) -> (Vec<Candidate>, Vec<Bitset>, Bitset) {
    let mut rng = Rng::new(seed);
    let n_states = 3 + rng.below(8);
    let n_cands = 2 + rng.below(6) as usize;
    let mut cands = Vec::new();
    let mut corr = Vec::new();
    for i in 0..n_cands {
        let mut active = Bitset::new(n_states);
        let mut correct = Bitset::new(n_states);
        for s in 0..n_states {
            if rng.chance(1, 2) {
                active.set(s);
                if rng.chance(3, 4) {
                    correct.set(s);
                }
            }
        }
        let n_literals = rng.below(3) as u32;
        cands.push(Candidate {
            variant: Variant {
                action: ActionId(i as u32),
                sensor: SensorId(0),
                value: 0,
            },
            stimulus: (0..n_literals).map(|k| (SensorId(k), ValueSet::single(2, 0))).collect(),
            active: active.clone(),
            progress: active,
        });
        corr.push(correct);
    }
    (cands, corr, Bitset::full(n_states))
}

/// The oracle: the cheapest (behaviours, literals) list, in lexicographic order, that decides
/// every state, each behaviour correct wherever it decides.
fn oracle(cands: &[Candidate], corr: &[Bitset], u: &Bitset) -> Option<search::Cost> {
    fn walk(cands: &[Candidate], corr: &[Bitset], u: &Bitset, list: &mut Vec<usize>, best: &mut Option<search::Cost>) {
        if u.is_empty() {
            let c = search::cost(cands, list);
            if best.is_none_or(|b| c < b) {
                *best = Some(c);
            }
            return;
        }
        if list.len() == MAX_LEN {
            return;
        }
        for b in 0..cands.len() {
            if list.contains(&b) {
                continue;
            }
            let mut decided = cands[b].active.clone();
            decided.and_with(u);
            if !decided.is_subset_of(&corr[b]) {
                continue;
            }
            let mut rest = u.clone();
            rest.and_not_with(&decided);
            list.push(b);
            walk(cands, corr, &rest, list, best);
            list.pop();
        }
    }
    let mut best = None;
    walk(cands, corr, u, &mut Vec::new(), &mut best);
    best
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 3000,
        failure_persistence: Some(Box::new(proptest::test_runner::FileFailurePersistence::Direct(
            "tests/proptest-regressions/search_oracle.txt"
        ))),
        ..ProptestConfig::default()
    })]

    #[test]
    fn the_search_finds_the_oracles_optimum(seed in any::<u64>(), use_bound in any::<bool>()) {
        let (cands, corr, u) = instance(seed);
        let expected = oracle(&cands, &corr, &u);
        let opts = SearchOptions { max_behaviours: MAX_LEN, use_bound, ..Default::default() };
        let (found, _, root_lb) = search::search(&cands, &corr, &u, &opts);
        match found {
            Found::Optimal(list) => {
                prop_assert_eq!(Some(search::cost(&cands, &list)), expected, "list {:?}", list);
                prop_assert!(root_lb <= list.len(), "root bound {} above the optimum {}", root_lb, list.len());
            }
            Found::None => prop_assert_eq!(expected, None),
            Found::Stopped { .. } => prop_assert!(false, "no limit should stop a search this small"),
        }
    }
}
