//! The executor: runs any network against any plant, one tick at a time,
//! and the monitor, which compares every observed abstract transition with
//! what the spec predicts.
//!
//! A plant is anything that can report its abstract state and apply an
//! action for one tick ([`Plant`]); the rover simulator is one, tests use
//! toy plants. Which behaviour fires is decided by [`Ran::firing`], the same
//! definition the verifier's certificate checker uses.

use crate::model::{ActionId, Model};
use crate::ran::Ran;
use serde::Serialize;
use std::collections::BTreeMap;

/// A system the executor can drive.
pub trait Plant {
    /// The current abstract state: one value per sensor of the model, in
    /// the model's sensor order.
    fn observe(&mut self) -> Vec<u32>;
    /// Runs the action for one tick.
    fn apply(&mut self, action: ActionId);
}

/// An observed transition that no rule of the action predicted.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct Unpredicted {
    pub tick: u64,
    pub action: String,
    /// The state when the action started, and the first different state.
    pub from: u64,
    pub to: u64,
}

/// The monitor. An action runs until the abstract state changes (the
/// paper's learning phase); the first different state must be one of the
/// successors the spec predicts from the state where the action started.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Monitor {
    pub checked: u64,
    pub unpredicted: Vec<Unpredicted>,
    /// Unpredicted transitions per action name.
    pub per_action: BTreeMap<String, u64>,
}

impl Monitor {
    /// Records the transition `from -> to` under `action` at `tick`.
    pub fn observe(
        &mut self,
        model: &Model,
        space: &crate::bitset::Bitset,
        tick: u64,
        action: ActionId,
        from: u64,
        to: u64,
    ) {
        if from == to {
            return;
        }
        self.checked += 1;
        let predicted = model.action_successors(action, from, |t| space.get(t));
        if predicted.binary_search(&to).is_err() {
            let name = model.action(action).name.clone();
            *self.per_action.entry(name.clone()).or_insert(0) += 1;
            self.unpredicted.push(Unpredicted {
                tick,
                action: name,
                from,
                to,
            });
        }
    }
}

/// How a run ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Outcome {
    Success,
    /// The tick budget ran out.
    Timeout,
    /// No behaviour was active in a non-goal state.
    Stuck,
    /// Adaptation found that no network exists any more: the rover stopped.
    #[serde(rename = "gave_up")]
    GaveUp,
}

/// One tick of a run, for traces.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct Tick {
    pub tick: u64,
    pub state: u64,
    pub behaviour: Option<usize>,
}

#[derive(Clone, Debug, Serialize)]
pub struct Run {
    pub outcome: Outcome,
    pub ticks: u64,
    /// Times the firing behaviour changed.
    pub switches: u64,
    pub monitor: Monitor,
    #[serde(skip)]
    pub trace: Vec<Tick>,
}

/// Runs `ran` on `plant` until the goal, a stuck state, or `max_ticks`:
/// the adaptive executor with adaptation and stall detection off, so that
/// there is one executor loop.
pub fn run(model: &Model, ran: &Ran, plant: &mut dyn Plant, max_ticks: u64, keep_trace: bool) -> Run {
    let opts = crate::adapt::AdaptOptions {
        max_adaptations: 0,
        stall_ticks: u64::MAX,
        ..Default::default()
    };
    crate::adapt::run_adaptive(model, ran, plant, max_ticks, &opts, keep_trace).run
}

/// A replacement outcome for one action: the next state, or none to stay.
pub type Misbehaviour<'a> = Box<dyn Fn(u64) -> Option<u64> + 'a>;

/// A plant that follows the spec itself, choosing among the predicted
/// successors with a seeded generator after `delay` ticks of each action:
/// the reference plant for tests, and a way to run a network without a
/// simulator. `override_action` can make one action misbehave (for tests of
/// the monitor): its successors are then replaced by the given function.
pub struct SpecPlant<'a> {
    pub model: &'a Model,
    space: crate::bitset::Bitset,
    state: u64,
    rng: crate::gen::Rng,
    pub delay: u32,
    progress: u32,
    pub misbehave: Vec<(ActionId, Misbehaviour<'a>)>,
    /// The misbehaviour starts at this many applied ticks (default 0).
    pub misbehave_from: u64,
    ticks: u64,
}

impl<'a> SpecPlant<'a> {
    pub fn new(model: &'a Model, start: u64, seed: u64, delay: u32) -> SpecPlant<'a> {
        SpecPlant {
            model,
            space: model.space_set(),
            state: start,
            rng: crate::gen::Rng::new(seed),
            delay,
            progress: 0,
            misbehave: Vec::new(),
            misbehave_from: 0,
            ticks: 0,
        }
    }
}

impl Plant for SpecPlant<'_> {
    fn observe(&mut self) -> Vec<u32> {
        let mut d = Vec::new();
        self.model.decode(self.state, &mut d);
        d
    }

    fn apply(&mut self, action: ActionId) {
        self.ticks += 1;
        self.progress += 1;
        if self.progress <= self.delay {
            return;
        }
        self.progress = 0;
        for (a, f) in &self.misbehave {
            if *a == action && self.ticks > self.misbehave_from {
                if let Some(t) = f(self.state) {
                    self.state = t;
                }
                return;
            }
        }
        let succ = self.model.action_successors(action, self.state, |t| self.space.get(t));
        if !succ.is_empty() {
            self.state = succ[self.rng.below(succ.len() as u64) as usize];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spec::{check_text, CheckOptions};

    fn rover() -> (Model, Ran) {
        let text = include_str!("../specs/rover.bnet");
        let model = check_text("rover.bnet", text, &CheckOptions::default()).model.unwrap();
        let ran_text = include_str!("../specs/rover.ran.json");
        let ran = crate::ran::load(&model, &crate::Source::new("rover.ran.json", ran_text)).unwrap();
        (model, ran)
    }

    #[test]
    fn the_rover_network_reaches_the_goal_on_the_spec_plant_without_alarms() {
        let (model, ran) = rover();
        let space = model.space_set();
        let mut successes = 0;
        for (k, start) in space.ones().enumerate().step_by(37) {
            let mut plant = SpecPlant::new(&model, start, k as u64, 2);
            let r = run(&model, &ran, &mut plant, 5000, false);
            assert!(r.monitor.unpredicted.is_empty());
            if r.outcome == Outcome::Success {
                successes += 1;
            }
        }
        // A fair network with random outcomes reaches the goal with
        // probability 1; 5000 ticks are plenty for these starts.
        assert!(successes >= 40, "{successes}");
    }

    #[test]
    fn the_monitor_flags_an_injected_wrong_transition() {
        let (model, ran) = rover();
        let touch = model.sensor_by_name("touch").unwrap();
        let mb = model.action_by_name("move_backward").unwrap();
        // move_backward that turns a front contact into a rear one.
        let mut digits = Vec::new();
        let m = &model;
        let start = {
            let mut d = vec![0u32; model.sensors.len()];
            d[touch.idx()] = 2;
            d[model.sensor_by_name("goal_dist").unwrap().idx()] = 1;
            model.encode(&d)
        };
        let mut plant = SpecPlant::new(&model, start, 1, 0);
        plant.misbehave = vec![(
            mb,
            Box::new(move |s: u64| {
                let mut d = Vec::new();
                m.decode(s, &mut d);
                d[touch.idx()] = 6;
                Some(m.encode(&d))
            }),
        )];
        let r = run(&model, &ran, &mut plant, 50, false);
        assert!(!r.monitor.unpredicted.is_empty());
        assert!(r.monitor.per_action.get("move_backward").is_some_and(|&n| n >= 1));
        assert_eq!(r.monitor.per_action.len(), 1, "only the broken action is flagged");
        model.decode(r.monitor.unpredicted[0].to, &mut digits);
        assert_eq!(digits[touch.idx()], 6);
    }
}
