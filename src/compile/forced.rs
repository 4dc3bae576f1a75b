//! Forced progress in the compiler: states with no firm way to the goal that a policy can still
//! make every run leave.
//!
//! The fair class needs a path of firm outcomes to the goal from every state. Where the only way
//! out of a region is an outcome the data showed too rarely to count on (arriving at the object:
//! each drive's first change is mostly the bearing leaving the band, and only the last one
//! arrives), no state of the region has such a path, yet a policy can make staying impossible:
//! every drive shortens the distance and the turns keep it, so the drive-and-turn cycle cannot go
//! on for ever, and the run must leave by an outcome that is only `possible`. The verifier accepts
//! that (docs/semantics.md, "forced progress"); this module finds such policies.
//!
//! The states outside the fair region are decided bottom up, as SIEVE takes a loop apart
//! ([`repair::attracted`]): a state is decided when an action with a firm outcome (so that it
//! does something) has every outcome in the fair region, decided already, or leaving a layer by a
//! decrease. The action graph then promotes every outcome of those actions there to firm (equally
//! likely, so that the fair objective has a finite value), and drops every other action in those
//! states and every action outside the fair region it does not decide, so that the fair fixpoint
//! on it gives exactly the fair region and the decided states; in the fair region each state keeps
//! the actions the fair fixpoint had found safe, so that no state there comes to rely on a forced
//! one and every state there keeps its firm way to the goal in any network realised.
//!
//! **Invariant:** the verifier never sees the promoted graph: it re-derives the forced states from
//! the network and the spec and checks them with its own SIEVE.

use super::policy::{self, ActionGraph, Optimum, Row};
use super::repair;
use crate::bitset::Bitset;
use crate::model::{Model, QuantityIndex};
use crate::verify::sieve::ActionLabels;

/// Rounds of layers at most, each without the decisions the last one found going nowhere.
pub const MAX_FORCED_ROUNDS: usize = 6;

/// What forced progress added to the fair region.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct ForcedRegion {
    /// States with no firm way to the goal that the compiler's policy makes every run leave.
    pub n_states: u64,
    /// Those states as formulas (a few cubes, then a count).
    pub region: Vec<String>,
    /// States still without a policy (a partial network leaves them out).
    pub n_left: u64,
}

/// The action graph and fair region with forced progress added, when it adds anything: `takeable`
/// are the actions some candidate can take in each valuation (a bit per action).
pub fn extend(
    model: &Model,
    graph: &ActionGraph,
    space: &Bitset,
    goal: &Bitset,
    fair: &Optimum,
    takeable: &[u64],
) -> Option<(ActionGraph, Optimum, ForcedRegion)> {
    if !graph.has_possible() {
        // Without `possible` rules every outcome is firm: a state left out of the fair region has
        // no way to it at all.
        return None;
    }
    let qi = QuantityIndex::new(model).filter(|q| !q.quantities.is_empty())?;
    let mut rest = space.clone();
    rest.and_not_with(goal);
    for s in space.ones() {
        if fair.solvable(s as usize) {
            rest.clear(s);
        }
    }
    if rest.is_empty() {
        return None;
    }
    let labels = ActionLabels::build(model, &qi, &rest, |t| space.get(t));
    let nodes = labels.nodes();
    // Actions that do something there (a firm outcome) and that some candidate can take.
    let allowed: Vec<u64> = nodes
        .iter()
        .map(|&s| {
            (0..graph.n_actions)
                .filter(|&a| !graph.firm(s as usize, a).is_empty())
                .fold(0u64, |m, a| m | 1 << a)
                & takeable[s as usize]
        })
        .collect();
    let firm_rows = repair::firm_rows(graph, nodes);
    // The layers prove that no run goes on for ever, not that one can end: a decision whose every
    // way on leads only to others that decrease something for ever (a model that claims a bearing
    // shrinks on every turn, and no turn ever reaching the band) goes nowhere. The fair region of
    // the promoted graph drops those; their actions are then not allowed, and the layers built
    // again, a few rounds at most.
    let mut allowed = allowed;
    let mut built = None;
    for _ in 0..MAX_FORCED_ROUNDS {
        let fitting = repair::attracted(
            &labels,
            &allowed,
            &firm_rows,
            qi.quantities.len(),
            &vec![false; nodes.len()],
        );
        if fitting.iter().all(|&m| m == 0) {
            break;
        }
        let promoted = graph.with_rows(|s, a| {
            if let Ok(i) = nodes.binary_search(&(s as u64)) {
                if fitting[i] >> a & 1 == 1 {
                    Row::Promote
                } else {
                    Row::Drop
                }
            } else if fair.solvable(s) && fair.safe[s] >> a & 1 == 0 {
                Row::Drop
            } else {
                Row::Keep
            }
        });
        let region = policy::fair_region(model, &promoted, space, goal);
        let stranded: Vec<usize> = (0..nodes.len())
            .filter(|&i| fitting[i] != 0 && !region.solvable(nodes[i] as usize))
            .collect();
        built = Some((promoted, region));
        if stranded.is_empty() {
            break;
        }
        for i in stranded {
            allowed[i] &= !fitting[i];
        }
    }
    let (promoted, region) = built?;
    let mut forced = Bitset::new(model.n_valuations);
    for &s in nodes {
        if region.solvable(s as usize) {
            forced.set(s);
        }
    }
    if forced.is_empty() {
        return None;
    }
    let n_left = rest.count() - forced.count();
    let found = ForcedRegion {
        n_states: forced.count(),
        region: crate::verify::describe(model, &forced, space, 4),
        n_left,
    };
    Some((promoted, region, found))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::compile::budget::Budget;

    /// tests/specs/compile/forced_drive.bnet: a drive that shortens the distance each time,
    /// blinking a lamp, and arrives only now and then (`possible`): no state has a firm way to the
    /// goal, yet no run can blink for ever. `wait` also blinks but may lengthen the distance: it is
    /// never chosen.
    const BLINK: &str = include_str!("../../tests/specs/compile/forced_drive.bnet");

    #[test]
    fn a_region_every_run_must_leave_joins_the_fair_region_with_its_decreasing_action() {
        let checked = crate::spec::check_text("forced_drive.bnet", BLINK, &crate::spec::CheckOptions::default());
        let model = checked.model.expect("the spec checks");
        let space = model.space_set();
        let mut goal = model.eval_set(&model.goal);
        goal.and_with(&space);
        let budget = Budget {
            deadline: None,
            max_bytes: u64::MAX,
        };
        let graph = ActionGraph::build(&model, &space, &goal, &budget).unwrap();
        let fair = policy::fair_region(&model, &graph, &space, &goal);
        let live: Vec<u64> = space.ones().filter(|&s| !goal.get(s)).collect();
        assert_eq!(live.len(), 2);
        assert!(live.iter().all(|&s| !fair.solvable(s as usize)));
        let all = vec![u64::MAX; model.n_valuations as usize];
        let (promoted, region, found) = extend(&model, &graph, &space, &goal, &fair, &all).expect("forced");
        assert_eq!((found.n_states, found.n_left), (2, 0));
        assert_eq!(found.region, vec!["d > 0".to_string()]);
        let step = model.action_by_name("drive").unwrap().idx();
        for &s in &live {
            assert!(region.solvable(s as usize));
            assert_eq!(region.safe[s as usize], 1 << step);
            // The arrival is firm in the promoted graph, and only there.
            assert_eq!(promoted.firm(s as usize, step).len(), 2);
            assert_eq!(graph.firm(s as usize, step).len(), 1);
        }
        // When no candidate can take `step`, nothing is forced.
        let wait_only = vec![1u64 << model.action_by_name("wait").unwrap().idx(); model.n_valuations as usize];
        assert!(extend(&model, &graph, &space, &goal, &fair, &wait_only).is_none());
    }
}
