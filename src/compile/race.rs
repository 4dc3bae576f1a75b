//! Races: decisions of a fair policy that wait on an outcome a deterministic plant can miss for
//! ever.
//!
//! A fair policy may wait in a state for one outcome of its action while another outcome leads to
//! a state whose decision undoes the motion (turning until the goal's bearing leaves the band; the
//! object's bearing leaves first, and the next behaviour turns back until it is in the band
//! again). The fair objective counts on the outcome it waits for coming some time. But the motion
//! back stops as soon as the threshold just crossed is crossed again, so the plant comes back in
//! nearly the continuous state it left, and which threshold the first motion crosses first is set
//! by that state: the same one, every time. The learned rover does exactly this in the state where
//! goal and object are both dead ahead (docs/learning.md), and no rate in the data shows it: the
//! way back is `possible` there (from where the data entered that state, the other threshold came
//! first), while right after the crossing it is certain.
//!
//! So a state `s` taking action `a` is a **race** when a firm outcome `t` of `a` moves a continuous
//! reading (a `real` sensor) across a threshold and goes no nearer the goal by the policy's own
//! expected steps, the policy takes another action `b` in `t`, `b` may
//! bring `t` back to `s` (by any rule, `possible` ones too), and the two steps are an idle cycle:
//! every quantity one of them may decrease the other may increase, so that nothing changes for
//! good (as `verify::sieve::idle_cycle_nodes` reports). A drive that shortens a distance while
//! the turn back keeps it is no race: that cycle cannot repeat for ever.
//!
//! The repair (`compile::race_free`) changes each race's decision to the best other action by the
//! fair lookahead that is no race and that a firm rule of the action itself (not only an event
//! during it, such as a bump) moves on from there, and realises the changed policy. Where no such
//! action exists, it changes the decision that undoes the losing outcome instead (`undo_side`), to
//! one with which neither state is a race.
//!
//! The same two steps through an outcome of a `possible` rule are a **race through a `possible`
//! outcome** ([`Policy::possible_races`]): the data showed it too rarely to count on, but where the
//! geometry gives it, it gives it every time. For these only the undoing decision changes.

use super::policy::ActionGraph;
use crate::model::{Domain, Model};
use crate::verify::sieve::ActionLabels;

/// A policy over the local nodes of `labels` (`action[i]`: the action node `i` takes) with its
/// expected steps per valuation (`steps`; the goal's are 0).
pub struct Policy<'a> {
    pub model: &'a Model,
    pub labels: &'a ActionLabels,
    pub graph: &'a ActionGraph,
    pub action: &'a [usize],
    pub steps: &'a [f64],
}

impl Policy<'_> {
    /// Whether node `i`, taking action `a` (the others as the policy says), is a race; the state
    /// its losing outcome leads to, as a local node.
    pub fn race(&self, i: usize, a: usize) -> Option<usize> {
        self.race_through(i, a, true)
    }

    /// Whether node `i`, taking `a`, is a race whose losing outcome is only `possible` (see
    /// [`Policy::possible_races`]); the state that outcome leads to, as a local node.
    pub fn possible_race(&self, i: usize, a: usize) -> Option<usize> {
        self.race(i, a)
            .is_none()
            .then(|| self.race_through(i, a, false))
            .flatten()
    }

    fn race_through(&self, i: usize, a: usize, firm_only: bool) -> Option<usize> {
        let nodes = self.labels.nodes();
        let here = self.steps[nodes[i] as usize];
        let firm = self.graph.firm(nodes[i] as usize, a);
        self.labels.row(i, a).find_map(|(j, out)| {
            let j = j as usize;
            let t = nodes[j];
            if j == i
                || (firm_only && !firm.contains(&(t as u32)))
                || self.steps[t as usize] < here
                || !self.crosses(nodes[i], t)
            {
                return None;
            }
            let b = self.action[j];
            if b == a {
                return None;
            }
            let idle_back = self
                .labels
                .row(j, b)
                .any(|(k, back)| k as usize == i && (out.dec | back.dec) & !(out.inc | back.inc) == 0);
            idle_back.then_some(j)
        })
    }

    /// Whether the step from valuation `s` to `t` moves a continuous reading (a `real` sensor)
    /// across a threshold: only such a step is undone at once by the motion back, so that the
    /// plant is where it was. A flag or a counter that changes and changes back says nothing of
    /// the kind.
    fn crosses(&self, s: u64, t: u64) -> bool {
        self.model.sensors.iter().enumerate().any(|(k, sensor)| {
            let id = crate::model::SensorId(k as u32);
            matches!(sensor.domain, Domain::Real | Domain::RealNonNeg)
                && self.model.digit(s, id) != self.model.digit(t, id)
        })
    }

    /// What `test` says of this policy with node `j`'s decision changed to `b`.
    pub fn with_decision(&self, j: usize, b: usize, test: impl FnOnce(&Policy<'_>) -> bool) -> bool {
        let mut action = self.action.to_vec();
        action[j] = b;
        test(&Policy {
            action: &action,
            ..*self
        })
    }

    /// The races of the policy, as local nodes in order.
    pub fn races(&self) -> Vec<usize> {
        (0..self.labels.nodes().len())
            .filter(|&i| self.race(i, self.action[i]).is_some())
            .collect()
    }

    /// The races on a `possible` outcome: the losing outcome is one the data showed too rarely to
    /// count on, so the fair objective waits for the firm ones; but where the plant's geometry
    /// gives it, it gives it every time, and the next decision undoes it (the learned rover drives
    /// into the lander's reach on its way to the object, and backs out of it). Only the undoing
    /// decision is changed for these (`compile::race_free`): changing the waiting one, as for a
    /// firm race, takes away decisions the fair objective does rely on.
    pub fn possible_races(&self) -> Vec<usize> {
        (0..self.labels.nodes().len())
            .filter(|&i| self.possible_race(i, self.action[i]).is_some())
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use crate::compile::{compile, CompileOptions, Optimality};

    /// Two bearings in a band and a distance, after the learned rover: turning left moves both
    /// bearings out of the band and which leaves first is a race; turning right brings the object's
    /// bearing back; driving shortens the distance and lets the object's bearing drift out. A jammed
    /// wheel comes free only by chance (rocking blinks a lamp), so that no network terminates and
    /// the fair one is kept. The corpus spec, so that the CLI test and this one read one text.
    const RACE: &str = include_str!("../../tests/specs/compile/race_dead_ahead.bnet");

    /// The action the compiled network takes with both bearings dead ahead, the object away and
    /// the wheel free.
    fn dead_ahead(repair_races: bool) -> (String, Optimality) {
        let m = crate::spec::check_text("race.bnet", RACE, &crate::spec::CheckOptions::default())
            .model
            .expect("checks");
        let opts = CompileOptions {
            repair_races,
            ..Default::default()
        };
        let c = compile(&m, &opts).expect("compiles");
        assert_eq!(c.report.verdict, crate::verify::Verdict::Fair);
        // Digits index each sensor's domain (a real's `-`, `0`, `+`; false, true), in the order
        // declared: gh = 0, oh = 0, od > 0, !jam, !lamp.
        let digits = [1, 1, 1, 0, 0];
        let b = c.ran.firing(&digits).expect("a behaviour fires");
        (m.actions[c.ran.behaviours[b].action.idx()].name.clone(), c.optimality)
    }

    /// The lander's reach on the way to the object (docs/compiler.md, "Races through a `possible`
    /// outcome"): the corpus spec, so that the corpus and this test read one text.
    const LANDER: &str = include_str!("../../tests/specs/compile/race_possible_lander.bnet");

    #[test]
    fn a_race_through_a_possible_outcome_changes_the_decision_that_undoes_it() {
        let m = crate::spec::check_text("lander.bnet", LANDER, &crate::spec::CheckOptions::default())
            .model
            .expect("checks");
        // Inside the lander's reach, the object away, no dust (digits: lander = 0, od > 0, !dust).
        let inside = [0, 1, 0];
        let action_inside = |repair_races: bool| {
            let opts = CompileOptions {
                repair_races,
                ..Default::default()
            };
            let c = compile(&m, &opts).expect("compiles");
            assert_eq!(c.report.verdict, crate::verify::Verdict::Fair);
            let b = c.ran.firing(&inside).expect("a behaviour fires");
            (m.actions[c.ran.behaviours[b].action.idx()].name.clone(), c.races)
        };
        // The fair objective backs out (driving on may raise dust): with the drive into the reach
        // that is a loop a deterministic plant repeats for ever.
        let (kept, _) = action_inside(false);
        assert_eq!(kept, "back");
        // The repair drives on instead, and says why.
        let (repaired, races) = action_inside(true);
        assert_eq!(repaired, "drive");
        let races = races.expect("a race report");
        assert_eq!(
            (races.races, races.on_possible, races.changes, races.left),
            (0, 1, 1, 0)
        );
    }

    #[test]
    fn a_decision_that_waits_on_a_race_is_changed_to_one_that_makes_progress() {
        // The fair objective turns: one outcome in two is the goal's bearing leaving first, and
        // from there a drive arrives; the other is undone by the turn back, a cycle that changes
        // nothing, so a plant that starts it with the object's bearing nearer the edge repeats it.
        let (kept, how) = dead_ahead(false);
        assert_eq!(kept, "turn_left");
        assert!(!matches!(how, Optimality::RaceFree { .. }));
        // Driving shortens the distance on its cycle with the turn back: no race.
        let (repaired, how) = dead_ahead(true);
        assert_eq!(repaired, "drive");
        // One decision per value of the lamp.
        assert!(matches!(how, Optimality::RaceFree { changes: 2, .. }), "{how:?}");
    }
}
