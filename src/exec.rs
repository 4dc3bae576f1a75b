//! The executor: runs any network against any plant, one tick at a time,
//! and the monitor, which compares every observed abstract transition with
//! what the spec predicts.
//!
//! A plant is anything that can report its abstract state and apply an
//! action for one tick ([`Plant`]); the rover simulator is one, tests use
//! toy plants. Which behaviour fires is decided by [`Ran::firing`], the same
//! definition the verifier's certificate checker uses.

use crate::bitset::Bitset;
use crate::model::{ActionId, Direction, Model, Quantity, Rule};
use crate::ran::Ran;
use crate::rng::Rng;
use serde::Serialize;
use std::collections::BTreeMap;

/// A system the executor can drive.
pub trait Plant {
    /// The current abstract state: one value per sensor of the model, in
    /// the model's sensor order.
    fn observe(&mut self) -> Vec<u32>;
    /// Runs the action for one tick.
    fn apply(&mut self, action: ActionId);
    /// Whether the action acts at once (a computation, a grip) rather than
    /// over many ticks (a motion): exploration holds such an action only a
    /// few ticks. Default: no action is instant.
    fn is_instant(&self, action: ActionId) -> bool {
        let _ = action;
        false
    }
    /// The continuous readings behind the abstract state, one per sensor of the model (any number
    /// for a bool), if the plant knows them: the monitor checks `dec`/`inc`/`keep` claims against
    /// them, and the livelock alarm looks for a repeated pose. Default: unknown.
    fn readings(&self) -> Option<Vec<f64>> {
        None
    }
    /// The value of the measure `name`, if the plant can count it. Default: unknown.
    fn measure(&self, name: &str) -> Option<f64> {
        let _ = name;
        None
    }
}

/// What a plant reports beside the abstract state: its sensors' readings and its measures.
#[derive(Clone, Debug, PartialEq)]
pub struct Readings {
    pub sensors: Vec<f64>,
    pub measures: Vec<Option<f64>>,
}

impl Readings {
    /// What `plant` reports now, or `None` when it knows no readings.
    pub fn of(plant: &dyn Plant, model: &Model) -> Option<Readings> {
        Some(Readings {
            sensors: plant.readings()?,
            measures: model.measures.iter().map(|m| plant.measure(m)).collect(),
        })
    }

    /// The magnitude of a quantity, where it is known.
    pub fn magnitude(&self, q: Quantity) -> Option<f64> {
        match q {
            Quantity::Sensor(s) => self.sensors.get(s.idx()).map(|v| v.abs()),
            Quantity::Measure(m) => self.measures.get(m as usize).copied().flatten(),
        }
    }

    /// Whether every reading and measure is within `tol` of the other's.
    fn same(&self, other: &Readings, tol: f64) -> bool {
        let close = |a: f64, b: f64| (a - b).abs() <= tol;
        self.sensors.iter().zip(&other.sensors).all(|(a, b)| close(*a, *b))
            && self.measures.iter().zip(&other.measures).all(|(a, b)| match (a, b) {
                (Some(a), Some(b)) => close(*a, *b),
                _ => a == b,
            })
    }
}

/// Tolerance of the magnitude checks: a `dec` must shrink the magnitude by more than this, a
/// `keep` must leave it within it.
pub const MAGNITUDE_TOLERANCE: f64 = 1e-6;

/// The livelock alarm: a run ends as [`Outcome::Livelock`] when one (abstract state, behaviour)
/// is entered again with every reading and measure within [`MAGNITUDE_TOLERANCE`] of an earlier
/// entry this many times (the plant has come back to where it was and will do the same again).
pub const LIVELOCK_REPEATS: u32 = 3;
/// Earlier entries of each (state, behaviour) remembered for the comparison.
const LIVELOCK_MEMORY: usize = 8;
/// The last entries of a run kept to report the loop of a livelock ([`Run::livelock_loop`]).
const LIVELOCK_PATH: usize = 256;

/// A source of exploration episodes: a plant placed in a start state that
/// the plant itself draws (for the rover, a generated world and a pose), so
/// that the learner can explore any robot the same way.
pub trait Explorable: Sync {
    /// Starts the episode `episode_seed`, drawing its start state from
    /// `rng`, and hands the plant to `explore` with the same generator.
    fn episode(&self, episode_seed: u64, rng: &mut Rng, explore: &mut dyn FnMut(&mut dyn Plant, &mut Rng));
    /// Starts the mission `mission_seed` as a user would run it (for the rover, the generated
    /// world `mission_seed` from its start pose, as `ranc simulate --seed`): where the learner
    /// runs its networks, on-policy, and the validation gate its held-out missions. Default: an
    /// exploration episode.
    fn mission(&self, mission_seed: u64, rng: &mut Rng, run: &mut dyn FnMut(&mut dyn Plant, &mut Rng)) {
        self.episode(mission_seed, rng, run)
    }
    /// Starts the episode `episode_seed` in the abstract state `target` (sensor values, in the
    /// spec's order), if the plant can place itself there, and hands it to `explore`: a *probe*,
    /// the learner's active choice of a state the data says too little about. Returns whether the
    /// plant got there (a state it cannot be put in, or did not find in its tries, is no probe).
    /// Default: the plant cannot be placed.
    fn probe(
        &self,
        episode_seed: u64,
        target: &[u32],
        rng: &mut Rng,
        explore: &mut dyn FnMut(&mut dyn Plant, &mut Rng),
    ) -> bool {
        let _ = (episode_seed, target, rng, explore);
        false
    }
}

/// An observed transition that no rule of the action predicted. A stall
/// (the action ran without any change where its rules predict one) has
/// `to == from`.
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
    /// Predicted transitions whose predicting rules claim magnitudes the readings could check.
    pub magnitude_checked: u64,
    /// Of those, the transitions that no predicting rule's claims fit (every such rule has a
    /// `dec`/`inc`/`keep` the readings contradict).
    pub magnitude_contradictions: u64,
    /// Contradicted claims per rule (`action: when ... then ...`).
    pub magnitude_per_rule: BTreeMap<String, u64>,
}

impl Monitor {
    /// Records the transition `from -> to` under `action` at `tick`, and
    /// says whether it was unpredicted.
    pub fn observe(&mut self, model: &Model, space: &Bitset, tick: u64, action: ActionId, from: u64, to: u64) -> bool {
        if from == to {
            return false;
        }
        self.checked += 1;
        let predicted = model.action_successors(action, from, |t| space.get(t));
        let unpredicted = predicted.binary_search(&to).is_err();
        if unpredicted {
            self.record(model, tick, action, from, to);
        }
        unpredicted
    }

    /// Checks the magnitude claims of the rules that predict `from -> to` under `action` against
    /// the readings at the start and at the end of the action's run.
    pub fn check_magnitudes(
        &mut self,
        model: &Model,
        space: &Bitset,
        action: ActionId,
        (from, to): (u64, u64),
        (start, end): (&Readings, &Readings),
    ) {
        let mut digits = Vec::new();
        model.decode(from, &mut digits);
        let mut succ = Vec::new();
        let mut any_claim = false;
        let mut failing: Vec<&Rule> = Vec::new();
        for r in model.action(action).rules.iter().filter(|r| r.cond.eval(&digits)) {
            succ.clear();
            model.rule_successors(r, from, |t| space.get(t), &mut succ);
            if !succ.contains(&to) {
                continue;
            }
            let checkable: Vec<_> = r
                .magnitudes
                .iter()
                .filter_map(|m| Some((m.dir, start.magnitude(m.quantity)?, end.magnitude(m.quantity)?)))
                .collect();
            if checkable.is_empty() {
                // A predicting rule with nothing to check: the transition fits it.
                return;
            }
            any_claim = true;
            let holds = checkable.iter().all(|&(dir, a, b)| match dir {
                Direction::Dec => b < a - MAGNITUDE_TOLERANCE,
                Direction::Inc => b > a + MAGNITUDE_TOLERANCE,
                Direction::Keep => (b - a).abs() <= MAGNITUDE_TOLERANCE,
            });
            if holds {
                self.magnitude_checked += 1;
                return;
            }
            failing.push(r);
        }
        if !any_claim {
            return;
        }
        self.magnitude_checked += 1;
        self.magnitude_contradictions += 1;
        for r in failing {
            let key = format!("{}: {}", model.action(action).name, model.rule_text(r));
            *self.magnitude_per_rule.entry(key).or_insert(0) += 1;
        }
    }

    /// Records a stall of `action` in `state`: it ran without a change
    /// where its rules predict one.
    pub fn stall(&mut self, model: &Model, tick: u64, action: ActionId, state: u64) {
        self.record(model, tick, action, state, state);
    }

    fn record(&mut self, model: &Model, tick: u64, action: ActionId, from: u64, to: u64) {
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

/// How a run ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Outcome {
    Success,
    /// The tick budget ran out.
    Timeout,
    /// No behaviour was active in a non-goal state.
    Stuck,
    /// The supervisor stopped the run (adaptation found that no network
    /// exists any more): the robot stopped.
    #[serde(rename = "gave_up")]
    GaveUp,
    /// The livelock alarm: the plant came back to the same readings in the same state under the
    /// same behaviour [`LIVELOCK_REPEATS`] times.
    Livelock,
}

impl Outcome {
    /// The outcome in words, as the reports print it.
    pub fn as_str(self) -> &'static str {
        match self {
            Outcome::Success => "success",
            Outcome::Timeout => "timeout",
            Outcome::Stuck => "stuck",
            Outcome::GaveUp => "gave up",
            Outcome::Livelock => "livelock",
        }
    }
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
    /// The ticks at which the supervisor intervened (switched the model or
    /// the network, or stopped the run).
    pub interventions: Vec<u64>,
    /// Why the supervisor stopped the run, with [`Outcome::GaveUp`].
    pub stopped: Option<String>,
    #[serde(skip)]
    pub trace: Vec<Tick>,
    /// With [`Outcome::Livelock`]: the loop the plant came back on, as the (state, behaviour)
    /// entries from the earlier entry with the same readings up to the one that raised the alarm
    /// (excluded), in order. Failure as data: where the network goes round.
    #[serde(skip)]
    pub livelock_loop: Vec<(u64, usize)>,
}

/// What the executor tells a supervisor: an action's run ended in a new
/// state, or it stalled.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Event {
    pub tick: u64,
    pub action: ActionId,
    /// The state where the action started.
    pub from: u64,
    /// The first different state (`from` for a stall).
    pub to: u64,
    /// The monitor found the transition unpredicted (always, for a stall).
    pub unpredicted: bool,
}

/// What a supervisor has the executor do next.
#[derive(Debug)]
pub enum Decision {
    /// Go on with the current model and network.
    Continue,
    /// Go on with a new model, and a new network (`None`: keep the network).
    Switch { model: Box<Model>, ran: Option<Ran> },
    /// Stop the run: the robot stops, for this reason.
    Stop(String),
}

/// The executor's state a supervisor may use: the plant (to explore it),
/// the model and network in use, and the clock, which the supervisor
/// advances by the ticks it spends on the plant.
pub struct Context<'a> {
    pub plant: &'a mut dyn Plant,
    pub model: &'a Model,
    pub ran: &'a Ran,
    pub tick: u64,
    pub max_ticks: u64,
}

/// Watches a run and may change the model and network it runs, or stop it:
/// run-time adaptation is one. The plain run has none.
pub trait Supervisor {
    /// Ticks `action` may run without any change, where its rules predict
    /// one, before [`Supervisor::on_stall`] is called; `None`: never.
    fn stall_ticks(&self, model: &Model, action: ActionId) -> Option<u64>;
    /// An action's run ended in a different state (not the goal).
    fn on_transition(&mut self, cx: &mut Context<'_>, event: &Event) -> Decision;
    /// An action stalled (the monitor has recorded it).
    fn on_stall(&mut self, cx: &mut Context<'_>, event: &Event) -> Decision;
}

/// Runs `ran` on `plant` until the goal, a stuck state, or `max_ticks`.
pub fn run(model: &Model, ran: &Ran, plant: &mut dyn Plant, max_ticks: u64, keep_trace: bool) -> Run {
    run_supervised(model, ran, plant, max_ticks, keep_trace, None).run
}

/// What the running action `(from, action, since)` did by `tick`: ended in
/// `state` (checked by the monitor), stalled past the supervisor's limit
/// (recorded as a stall; `true`), or neither.
fn ended_or_stalled(
    model: &Model,
    space: &Bitset,
    monitor: &mut Monitor,
    supervisor: Option<&dyn Supervisor>,
    tick: u64,
    state: u64,
    (from, action, since): (u64, ActionId, u64),
) -> Option<(Event, bool)> {
    if from != state {
        let unpredicted = monitor.observe(model, space, tick, action, from, state);
        let ev = Event {
            tick,
            action,
            from,
            to: state,
            unpredicted,
        };
        return Some((ev, false));
    }
    let limit = supervisor.and_then(|s| s.stall_ticks(model, action))?;
    if tick - since < limit || model.action_successors(action, from, |t| space.get(t)).is_empty() {
        return None;
    }
    monitor.stall(model, tick, action, from);
    let ev = Event {
        tick,
        action,
        from,
        to: from,
        unpredicted: true,
    };
    Some((ev, true))
}

/// Tells the supervisor of `ev`; its decision and the clock after it.
fn consult(sup: &mut dyn Supervisor, mut cx: Context<'_>, ev: &Event, stalled: bool) -> (Decision, u64) {
    let decision = if stalled {
        sup.on_stall(&mut cx, ev)
    } else {
        sup.on_transition(&mut cx, ev)
    };
    (decision, cx.tick)
}

/// A supervised run, and the model and network in use at its end.
pub struct Supervised {
    pub run: Run,
    pub model: Model,
    pub ran: Ran,
}

/// The one executor loop. Each tick: observe; when the running action has
/// changed the state, the monitor checks the transition (or, past the
/// supervisor's stall limit, records a stall); the goal ends the run; the
/// supervisor, if any, hears of the event and decides; then the first
/// active behaviour fires for one tick.
pub fn run_supervised(
    model: &Model,
    ran: &Ran,
    plant: &mut dyn Plant,
    max_ticks: u64,
    keep_trace: bool,
    mut supervisor: Option<&mut dyn Supervisor>,
) -> Supervised {
    let mut model = model.clone();
    let mut ran = ran.clone();
    let mut space = model.space_set();
    let mut run = Run {
        outcome: Outcome::Timeout,
        ticks: max_ticks,
        switches: 0,
        monitor: Monitor::default(),
        interventions: Vec::new(),
        stopped: None,
        trace: Vec::new(),
        livelock_loop: Vec::new(),
    };
    let mut last_behaviour: Option<usize> = None;
    // The running action, the state where it started, and the tick; and the readings then.
    let mut started: Option<(u64, ActionId, u64)> = None;
    let mut start_readings: Option<Readings> = None;
    // The livelock alarm's memory: per (state, behaviour), the repeats seen and recent entries
    // (with their place in `path`); and the entries in order, the last `LIVELOCK_PATH` of them.
    type Remembered = std::collections::VecDeque<(Readings, u64)>;
    let mut entries: BTreeMap<(u64, usize), (u32, Remembered)> = BTreeMap::new();
    let mut path: std::collections::VecDeque<(u64, usize)> = std::collections::VecDeque::new();
    let mut n_entries = 0u64;
    let mut last_entry: Option<(u64, usize)> = None;
    let mut tick = 0u64;
    while tick < max_ticks {
        let digits = plant.observe();
        let state = model.encode(&digits);
        let event = match started {
            Some(run_of) => ended_or_stalled(
                &model,
                &space,
                &mut run.monitor,
                supervisor.as_deref(),
                tick,
                state,
                run_of,
            ),
            None => None,
        };
        if let Some((ev, stalled)) = event {
            if !stalled {
                if let (Some(a), Some(b)) = (&start_readings, Readings::of(&*plant, &model)) {
                    run.monitor
                        .check_magnitudes(&model, &space, ev.action, (ev.from, ev.to), (a, &b));
                }
            }
            started = if stalled {
                Some((ev.from, ev.action, tick))
            } else {
                None
            };
        }
        if model.goal.eval(&digits) {
            if keep_trace {
                run.trace.push(Tick {
                    tick,
                    state,
                    behaviour: None,
                });
            }
            run.outcome = Outcome::Success;
            run.ticks = tick;
            return Supervised { run, model, ran };
        }
        if let (Some((ev, stalled)), Some(sup)) = (event, supervisor.as_deref_mut()) {
            let cx = Context {
                plant: &mut *plant,
                model: &model,
                ran: &ran,
                tick,
                max_ticks,
            };
            let (decision, after) = consult(sup, cx, &ev, stalled);
            if !matches!(decision, Decision::Continue) {
                run.interventions.push(tick);
            }
            match decision {
                Decision::Continue => {}
                Decision::Switch { model: m, ran: r } => {
                    model = *m;
                    space = model.space_set();
                    if let Some(r) = r {
                        ran = r;
                        last_behaviour = None;
                    }
                    started = None;
                    entries.clear();
                    path.clear();
                    last_entry = None;
                    tick = after;
                    continue;
                }
                Decision::Stop(why) => {
                    run.outcome = Outcome::GaveUp;
                    run.ticks = after;
                    run.stopped = Some(why);
                    return Supervised { run, model, ran };
                }
            }
        }
        let Some(b) = ran.firing(&digits) else {
            run.outcome = Outcome::Stuck;
            run.ticks = tick;
            return Supervised { run, model, ran };
        };
        if keep_trace {
            run.trace.push(Tick {
                tick,
                state,
                behaviour: Some(b),
            });
        }
        if last_behaviour.is_some_and(|l| l != b) {
            run.switches += 1;
        }
        last_behaviour = Some(b);
        if last_entry != Some((state, b)) {
            last_entry = Some((state, b));
            if let Some(now) = Readings::of(&*plant, &model) {
                let (repeats, seen) = entries.entry((state, b)).or_default();
                if let Some(&(_, at)) = seen.iter().rev().find(|(r, _)| r.same(&now, MAGNITUDE_TOLERANCE)) {
                    *repeats += 1;
                    if *repeats >= LIVELOCK_REPEATS {
                        run.outcome = Outcome::Livelock;
                        run.ticks = tick;
                        // The entries since the last one with these readings: the loop. (Longer
                        // than the path kept, it is left out.)
                        let first = n_entries - path.len() as u64;
                        if at >= first {
                            run.livelock_loop = path.iter().skip((at - first) as usize).copied().collect();
                        }
                        return Supervised { run, model, ran };
                    }
                }
                if seen.len() == LIVELOCK_MEMORY {
                    seen.pop_front();
                }
                seen.push_back((now, n_entries));
            }
            if path.len() == LIVELOCK_PATH {
                path.pop_front();
            }
            path.push_back((state, b));
            n_entries += 1;
        }
        let action = ran.behaviours[b].action;
        if !matches!(started, Some((_, a, _)) if a == action) {
            started = Some((state, action, tick));
            start_readings = Readings::of(&*plant, &model);
        }
        plant.apply(action);
        tick += 1;
    }
    Supervised { run, model, ran }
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
    space: Bitset,
    state: u64,
    rng: Rng,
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
            rng: Rng::new(seed),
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
    use crate::model::{Formula, ValueSet};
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

    /// A plant over `d: real >= 0` and `aligned: bool` whose drive knocks the rover off its
    /// bearing and aligning restores it; `shrink` says whether a drive shortens the distance (real
    /// progress) or leaves the pose where it was (a livelock).
    struct Toggle {
        dist: f64,
        aligned: bool,
        shrink: bool,
    }

    impl Plant for Toggle {
        fn observe(&mut self) -> Vec<u32> {
            vec![u32::from(self.dist > 0.0), u32::from(self.aligned)]
        }
        fn apply(&mut self, action: ActionId) {
            if action.0 == 0 {
                if self.shrink {
                    self.dist = (self.dist - 1.0).max(0.0);
                }
                self.aligned = false;
            } else {
                self.aligned = true;
            }
        }
        fn readings(&self) -> Option<Vec<f64>> {
            Some(vec![self.dist, f64::from(u8::from(self.aligned))])
        }
    }

    fn toggle_model() -> (Model, Ran) {
        let text = "spec t\nsensor d: real >= 0\nsensor aligned: bool\ngoal d = 0\n\
            action drive {\n  when aligned & d > 0 then d = 0\n  when aligned & d > 0 then !aligned, d > 0, dec d\n}\n\
            action align {\n  when !aligned then aligned, keep d\n}\n";
        let model = check_text("t.bnet", text, &CheckOptions::default()).model.unwrap();
        let ran = Ran {
            behaviours: vec![
                crate::ran::Behaviour {
                    name: "drive".into(),
                    action: ActionId(0),
                    until: Formula::Const(false),
                    stimulus: Formula::In(model.sensor_by_name("aligned").unwrap(), ValueSet::single(2, 1)),
                },
                crate::ran::Behaviour {
                    name: "align".into(),
                    action: ActionId(1),
                    until: Formula::Const(false),
                    stimulus: Formula::Const(true),
                },
            ],
            domain: None,
        };
        (model, ran)
    }

    #[test]
    fn a_pose_that_comes_back_raises_the_livelock_alarm_and_progress_does_not() {
        let (model, ran) = toggle_model();
        let mut stuck = Toggle {
            dist: 5.0,
            aligned: true,
            shrink: false,
        };
        let r = run(&model, &ran, &mut stuck, 10_000, false);
        assert_eq!(r.outcome, Outcome::Livelock);
        assert!(r.ticks < 20, "{}", r.ticks);
        // The drive's `dec d` is contradicted by the readings every time.
        assert!(r.monitor.magnitude_contradictions > 0);
        // The loop it came back on: drive while aligned, then align, and no more.
        let state = |d: u32, aligned: u32| model.encode(&[d, aligned]);
        assert_eq!(r.livelock_loop, vec![(state(1, 1), 0), (state(1, 0), 1)]);
        let mut moving = Toggle {
            dist: 5.0,
            aligned: true,
            shrink: true,
        };
        let r = run(&model, &ran, &mut moving, 10_000, false);
        assert_eq!(r.outcome, Outcome::Success);
        assert!(r.livelock_loop.is_empty());
        assert_eq!(r.monitor.magnitude_contradictions, 0);
        assert!(r.monitor.magnitude_checked > 0);
    }
}
