//! Any spec in closed loop, without a simulator: a plant that follows a spec itself
//! (`ranc simulate SPEC --plant spec`, `ranc learn SPEC --plant spec`). Each tick the running
//! action moves the state to one of the successors its rules predict, drawn uniformly with a seeded
//! generator; the faults of a fault file change that (an action running another's rules, failing,
//! slowed down, a sensor misread). The plant may follow another spec than the network's, with the
//! same sensors (`--plant-spec FILE`): the truth a learner explores, or a model the network was not
//! compiled for.

use crate::bitset::Bitset;
use crate::exec::{self, Explorable, Plant, Supervisor};
use crate::model::{ActionId, Domain, Model};
use crate::ran::Ran;
use crate::rng::Rng;
use crate::sim::fault::{Effect, FaultSpec, Reading};
use crate::sim::Summary;
use std::collections::VecDeque;
use std::sync::Arc;

/// Why a plant cannot follow a spec for a network's model.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Mismatch(pub String);

impl std::fmt::Display for Mismatch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

/// A fault with its names resolved against the followed spec.
#[derive(Clone, Debug)]
enum Active {
    BehavesAs(ActionId, ActionId),
    Reads(usize, Reading),
    FailsWith(ActionId, f64),
    Speed(ActionId, f64),
}

/// How the plant follows `truth` for a network over `model`: the action of `model` each of
/// `truth`'s actions is, by name.
#[derive(Clone, Debug)]
pub struct Binding<'a> {
    pub truth: &'a Model,
    /// `model`'s action `i` is `truth`'s action `actions[i]`.
    actions: Vec<ActionId>,
    faults: Vec<(u64, Active)>,
    /// `truth`'s space, built once for all the plants of a batch.
    space: Arc<Bitset>,
    /// The longest delay a delayed reading needs (0: no past states are kept).
    longest_delay: usize,
}

impl<'a> Binding<'a> {
    /// Checks that `truth` has `model`'s sensors (same names and domains, in the same order) and
    /// every one of its actions, and that each of `model`'s actions has rules in `truth` (a plant
    /// cannot follow an action the spec says nothing about).
    pub fn new(model: &Model, truth: &'a Model, faults: &[FaultSpec]) -> Result<Binding<'a>, Mismatch> {
        if model.sensors.len() != truth.sensors.len()
            || model
                .sensors
                .iter()
                .zip(&truth.sensors)
                .any(|(a, b)| a.name != b.name || a.domain != b.domain)
        {
            let names = |m: &Model| m.sensors.iter().map(|s| s.name.as_str()).collect::<Vec<_>>().join(", ");
            return Err(Mismatch(format!(
                "the plant's spec `{}` must declare the same sensors, with the same types, in the same order, as `{}` (it has: {}; the network's spec has: {})",
                truth.name,
                model.name,
                names(truth),
                names(model)
            )));
        }
        let mut actions = Vec::new();
        for a in &model.actions {
            let Some(t) = truth.action_by_name(&a.name) else {
                return Err(Mismatch(format!(
                    "the plant's spec `{}` has no action `{}`",
                    truth.name, a.name
                )));
            };
            if truth.action(t).to_learn || truth.action(t).rules.is_empty() {
                return Err(Mismatch(format!(
                    "the action `{}` has no rules in `{}`, so a plant that follows that spec cannot run it",
                    a.name, truth.name
                )));
            }
            actions.push(t);
        }
        let action = |name: &str| {
            truth
                .action_by_name(name)
                .ok_or_else(|| Mismatch(format!("no action `{name}`")))
        };
        let sensor = |name: &str| {
            truth
                .sensors
                .iter()
                .position(|s| s.name == name)
                .ok_or_else(|| Mismatch(format!("no sensor `{name}`")))
        };
        let mut resolved = Vec::new();
        for f in faults {
            let a = match &f.effect {
                Effect::BehavesAs { action: a, other } => Active::BehavesAs(action(a)?, action(other)?),
                Effect::Reads { sensor: s, reading } => Active::Reads(sensor(s)?, reading.clone()),
                Effect::FailsWith { action: a, probability } => Active::FailsWith(action(a)?, *probability),
                Effect::Speed { action: a, fraction } => Active::Speed(action(a)?, *fraction),
            };
            resolved.push((f.tick, a));
        }
        let longest_delay = resolved
            .iter()
            .filter_map(|(_, a)| match a {
                Active::Reads(_, Reading::Delayed(k)) => Some((*k as usize).min(MAX_DELAY)),
                _ => None,
            })
            .max()
            .unwrap_or(0);
        Ok(Binding {
            truth,
            actions,
            faults: resolved,
            space: Arc::new(truth.space_set()),
            longest_delay,
        })
    }

    /// The plant, in `start` (a state of `truth`), drawing outcomes from `seed`.
    pub fn plant(&self, start: u64, seed: u64) -> SpecFollower<'a> {
        SpecFollower {
            binding: self.clone(),
            state: start,
            rng: Rng::new(seed),
            ticks: 0,
            progress: (None, 0),
            history: VecDeque::new(),
        }
    }
}

/// The plant that follows a spec (see the module's documentation).
pub struct SpecFollower<'a> {
    binding: Binding<'a>,
    state: u64,
    rng: Rng,
    ticks: u64,
    /// The action last applied and the ticks it has spent toward its next transition (a slowed
    /// action needs more; another action starts from 0).
    progress: (Option<ActionId>, u32),
    /// The true sensor values of the last ticks (as many as the longest delayed reading needs;
    /// none without one), newest last.
    history: VecDeque<Vec<u32>>,
}

/// Longest delay a delayed reading can look back, in ticks.
const MAX_DELAY: usize = 10_000;

impl SpecFollower<'_> {
    fn active(&self) -> impl Iterator<Item = &Active> {
        let ticks = self.ticks;
        self.binding
            .faults
            .iter()
            .filter(move |(t, _)| ticks >= *t)
            .map(|(_, a)| a)
    }

    /// A sensor's value (a digit of its domain) as a reading of `x` gives it.
    fn digit_of(domain: &Domain, x: f64) -> u32 {
        match domain {
            Domain::Bool => u32::from(x != 0.0),
            Domain::Real => {
                if x < 0.0 {
                    0
                } else if x > 0.0 {
                    2
                } else {
                    1
                }
            }
            Domain::RealNonNeg => u32::from(x > 0.0),
            Domain::Int { lo, hi } => ((x.round() as i64).clamp(*lo, *hi) - lo) as u32,
        }
    }

    /// The digit of the value 0 (false for a bool; the lowest value where 0 is out of range).
    fn zero(domain: &Domain) -> u32 {
        Self::digit_of(domain, 0.0)
    }
}

impl Plant for SpecFollower<'_> {
    fn observe(&mut self) -> Vec<u32> {
        let truth = self.binding.truth;
        let mut d = Vec::new();
        truth.decode(self.state, &mut d);
        let real = d.clone();
        for a in self.active() {
            let Active::Reads(s, reading) = a else { continue };
            let domain = &truth.sensors[*s].domain;
            let size = domain.size() as u32;
            d[*s] = match reading {
                // The sign flipped, a bool negated, an integer mirrored in its range (a `real >= 0`
                // reads 0 and + swapped).
                Reading::Inverted => size - 1 - real[*s],
                Reading::Stuck(x) => Self::digit_of(domain, *x),
                Reading::Delayed(k) => {
                    let k = *k as usize;
                    if k == 0 || self.history.len() < k {
                        real[*s]
                    } else {
                        self.history[self.history.len() - k][*s]
                    }
                }
                Reading::Dead(None) => Self::zero(domain),
                Reading::Dead(Some(v)) if real[*s] == Self::digit_of(domain, *v) => Self::zero(domain),
                Reading::Dead(Some(_)) => real[*s],
            };
        }
        d
    }

    fn apply(&mut self, action: ActionId) {
        self.ticks += 1;
        if self.binding.longest_delay > 0 {
            let mut d = Vec::new();
            self.binding.truth.decode(self.state, &mut d);
            self.history.push_back(d);
            if self.history.len() > self.binding.longest_delay {
                self.history.pop_front();
            }
        }
        let mut acting = self.binding.actions[action.idx()];
        let mut needed = 1u32;
        let mut fails = 0.0;
        for a in self.active() {
            match *a {
                Active::BehavesAs(x, y) if x == acting => acting = y,
                Active::Speed(x, f) if x == self.binding.actions[action.idx()] && f > 0.0 => {
                    needed = (1.0 / f).ceil().min(f64::from(u32::MAX)) as u32
                }
                Active::FailsWith(x, p) if x == self.binding.actions[action.idx()] => fails = p,
                _ => {}
            }
        }
        if self.progress.0 != Some(action) {
            self.progress = (Some(action), 0);
        }
        self.progress.1 += 1;
        if self.progress.1 < needed {
            return;
        }
        self.progress.1 = 0;
        // Failure: this tick does nothing (the plant's own failure, in a plant that is only a spec).
        if fails > 0.0 && (self.rng.below(1 << 20) as f64) < fails * f64::from(1u32 << 20) {
            return;
        }
        let succ = self
            .binding
            .truth
            .action_successors(acting, self.state, |t| self.binding.space.get(t));
        if !succ.is_empty() {
            self.state = succ[self.rng.below(succ.len() as u64) as usize];
        }
    }
}

/// The states a run may start from: the non-goal states of the network's space (its domain, for a
/// partial network), in index order.
pub fn start_states(model: &Model, ran: &Ran) -> Vec<u64> {
    let mut digits = Vec::new();
    let domain = ran.domain.as_ref();
    model
        .space_set()
        .ones()
        .filter(|&s| {
            model.decode(s, &mut digits);
            !model.goal.eval(&digits) && domain.is_none_or(|d| d.eval(&digits))
        })
        .collect()
}

/// Runs of a network on a plant following a binding's spec, each from the start state its seed
/// draws (uniformly among [`start_states`]), its outcomes drawn from the same seed.
pub struct SpecRuns<'a> {
    pub model: &'a Model,
    pub ran: &'a Ran,
    pub binding: &'a Binding<'a>,
    pub starts: &'a [u64],
    pub max_ticks: u64,
}

impl SpecRuns<'_> {
    pub fn run(&self, seed: u64, keep_trace: bool, supervisor: Option<&mut dyn Supervisor>) -> exec::Run {
        let mut rng = Rng::new(seed ^ 0x5eed_5bec);
        let start = if self.starts.is_empty() {
            0
        } else {
            self.starts[rng.below(self.starts.len() as u64) as usize]
        };
        let mut plant = self.binding.plant(start, rng.next_u64());
        exec::run_supervised(self.model, self.ran, &mut plant, self.max_ticks, keep_trace, supervisor).run
    }
}

/// A run's summary in the form the rover's batches use (no distance, collisions or re-plans).
pub fn summary(model: &Model, run: &exec::Run) -> Summary {
    Summary::of_run(model, run, (0.0, 0, 0))
}

/// Exploration and missions on a plant that follows a spec, for the learner: an episode starts in
/// a state of the followed spec's space drawn by the episode's generator; a mission in a non-goal
/// state drawn from the mission's seed.
pub struct SpecEpisodes<'a> {
    pub binding: Binding<'a>,
    states: Vec<u64>,
    non_goal: Vec<u64>,
}

impl<'a> SpecEpisodes<'a> {
    pub fn new(binding: Binding<'a>) -> SpecEpisodes<'a> {
        let truth = binding.truth;
        let states: Vec<u64> = binding.space.ones().collect();
        let mut digits = Vec::new();
        let non_goal = states
            .iter()
            .copied()
            .filter(|&s| {
                truth.decode(s, &mut digits);
                !truth.goal.eval(&digits)
            })
            .collect();
        SpecEpisodes {
            binding,
            states,
            non_goal,
        }
    }
}

impl Explorable for SpecEpisodes<'_> {
    fn episode(&self, _episode_seed: u64, rng: &mut Rng, explore: &mut dyn FnMut(&mut dyn Plant, &mut Rng)) {
        let start = self.states[rng.below(self.states.len().max(1) as u64) as usize % self.states.len().max(1)];
        let mut plant = self.binding.plant(start, rng.next_u64());
        explore(&mut plant, rng);
    }

    /// A plant that follows a spec is put in any state of its space.
    fn probe(
        &self,
        _episode_seed: u64,
        target: &[u32],
        rng: &mut Rng,
        explore: &mut dyn FnMut(&mut dyn Plant, &mut Rng),
    ) -> bool {
        let truth = self.binding.truth;
        let fits = target.len() == truth.sensors.len()
            && target
                .iter()
                .zip(&truth.sensors)
                .all(|(&v, s)| u64::from(v) < s.domain.size());
        if !fits {
            return false;
        }
        let state = truth.encode(target);
        if !self.binding.space.get(state) {
            return false;
        }
        let mut plant = self.binding.plant(state, rng.next_u64());
        explore(&mut plant, rng);
        true
    }

    fn mission(&self, mission_seed: u64, rng: &mut Rng, run: &mut dyn FnMut(&mut dyn Plant, &mut Rng)) {
        let mut r = Rng::new(mission_seed);
        let pool = if self.non_goal.is_empty() {
            &self.states
        } else {
            &self.non_goal
        };
        let start = pool[r.below(pool.len().max(1) as u64) as usize % pool.len().max(1)];
        let mut plant = self.binding.plant(start, r.next_u64());
        run(&mut plant, rng);
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::spec::{check_text, CheckOptions};

    /// A lift of four floors: `up` and `down` move it one or more floors (also the learner's toy
    /// plant in `learn::explore`'s tests).
    pub(crate) const LIFT: &str = "spec lift
sensor floor: 0..3
goal floor = 3
action up {
  when floor < 3 then floor = *, inc floor
}
action down {
  when floor > 0 then floor = *, dec floor
}
";

    pub(crate) fn lift() -> Model {
        check_text("lift.bnet", LIFT, &CheckOptions::default())
            .model
            .expect("checks")
    }

    #[test]
    fn the_plant_moves_only_to_predicted_successors() {
        let m = lift();
        let b = Binding::new(&m, &m, &[]).unwrap();
        let up = m.action_by_name("up").unwrap();
        let mut p = b.plant(m.encode(&[0]), 7);
        let mut seen = Vec::new();
        for _ in 0..3 {
            let before = p.observe()[0];
            p.apply(up);
            let after = p.observe()[0];
            assert!(after > before || before == 3, "{before} -> {after}");
            seen.push(after);
            if after == 3 {
                break;
            }
        }
        assert_eq!(seen.last(), Some(&3));
    }

    /// A probe starts the plant in the state asked for, and refuses a state outside the spec's
    /// space or a valuation that is not one.
    #[test]
    fn a_probe_starts_in_the_state_asked_for() {
        let m = lift();
        let episodes = SpecEpisodes::new(Binding::new(&m, &m, &[]).unwrap());
        let mut rng = Rng::new(5);
        for floor in 0..4 {
            let mut seen = None;
            let placed = episodes.probe(9, &[floor], &mut rng, &mut |p: &mut dyn Plant, _| {
                seen = Some(p.observe());
            });
            assert!(placed);
            assert_eq!(seen, Some(vec![floor]));
        }
        let mut called = false;
        assert!(!episodes.probe(9, &[4], &mut rng, &mut |_: &mut dyn Plant, _| called = true));
        assert!(!episodes.probe(9, &[1, 1], &mut rng, &mut |_: &mut dyn Plant, _| called = true));
        assert!(!called);
    }

    #[test]
    fn a_swap_fault_runs_the_other_actions_rules() {
        let m = lift();
        let faults = [FaultSpec {
            tick: 0,
            effect: Effect::BehavesAs {
                action: "up".into(),
                other: "down".into(),
            },
        }];
        let b = Binding::new(&m, &m, &faults).unwrap();
        let up = m.action_by_name("up").unwrap();
        let mut p = b.plant(m.encode(&[2]), 1);
        p.apply(up);
        assert!(p.observe()[0] < 2);
    }

    /// At half speed a transition takes two ticks of the same action; a reading delayed by one tick
    /// shows the state before the last tick.
    #[test]
    fn speed_and_delay_faults_act_as_described() {
        let m = lift();
        let up = m.action_by_name("up").unwrap();
        let faults = [
            FaultSpec {
                tick: 0,
                effect: Effect::Speed {
                    action: "up".into(),
                    fraction: 0.5,
                },
            },
            FaultSpec {
                tick: 0,
                effect: Effect::Reads {
                    sensor: "floor".into(),
                    reading: Reading::Delayed(1),
                },
            },
        ];
        let b = Binding::new(&m, &m, &faults).unwrap();
        let mut p = b.plant(m.encode(&[0]), 3);
        p.apply(up);
        assert_eq!(p.state, m.encode(&[0]), "one tick at half speed changes nothing");
        p.apply(up);
        assert_ne!(p.state, m.encode(&[0]), "the second does");
        assert_eq!(p.observe()[0], 0, "the delayed reading still shows floor 0");
    }

    #[test]
    fn a_plant_spec_without_the_networks_sensors_is_refused() {
        let m = lift();
        let other = check_text(
            "o.bnet",
            "spec o\nsensor x: bool\ngoal x\naction up { when !x then x }\n",
            &CheckOptions::default(),
        )
        .model
        .unwrap();
        let e = Binding::new(&m, &other, &[]).unwrap_err();
        assert!(e.0.contains("same sensors"), "{e}");
        let rule_less = check_text(
            "r.bnet",
            "spec r\nsensor floor: 0..3\ngoal floor = 3\naction up\naction down\n",
            &CheckOptions::default(),
        )
        .model
        .unwrap();
        let e = Binding::new(&m, &rule_less, &[]).unwrap_err();
        assert!(e.0.contains("has no rules"), "{e}");
    }
}
