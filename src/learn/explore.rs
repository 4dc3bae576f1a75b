//! Exploration: the paper's learning phase. The robot chooses actions at
//! random, each continued until at least one abstract sensor changes (or a
//! time limit passes, recorded as "no change"), and every such transition is
//! recorded as a [`Sample`].

use super::{LearnError, Progress, Sample};
use crate::exec::{Explorable, Plant, Readings};
use crate::model::{ActionId, Model, QuantityIndex};
use crate::rng::Rng;

/// Options of exploration; each with its default and range.
#[derive(Clone, Debug)]
pub struct ExploreOptions {
    /// Transitions to record, over all actions. Default 40 000; range 1 up.
    pub samples: u64,
    pub seed: u64,
    /// Actions per episode before the rover is placed anew. Default 20;
    /// range 1 up.
    pub episode_len: u32,
    /// Ticks a motion is continued without a change before it is recorded
    /// as "no change". Default 300 (a full turn takes 180); range 1 up.
    pub hold_ticks: u32,
    /// The same for actions that act at once ([`Plant::is_instant`]).
    /// Default 5.
    pub hold_ticks_instant: u32,
    /// Only these actions are chosen (default: all of the model's).
    pub actions: Option<Vec<ActionId>>,
}

impl Default for ExploreOptions {
    fn default() -> ExploreOptions {
        ExploreOptions {
            samples: DEFAULT_SAMPLES,
            seed: 1,
            episode_len: 20,
            hold_ticks: 300,
            hold_ticks_instant: 5,
            actions: None,
        }
    }
}

/// The default sample budget of `ranc learn`.
pub const DEFAULT_SAMPLES: u64 = 40_000;

/// One action, continued until the abstract state changes or `hold` ticks
/// pass. Returns the sample (with the progress the plant's readings show,
/// where it reports them) and the ticks it took.
pub fn sample_once(model: &Model, plant: &mut dyn Plant, action: ActionId, hold: u32) -> (Sample, u32) {
    let from_digits = plant.observe();
    let from = model.encode(&from_digits);
    let start = Readings::of(&*plant, model);
    let mut to = from;
    let mut to_digits = from_digits.clone();
    let mut ticks = 0;
    while ticks < hold {
        plant.apply(action);
        ticks += 1;
        to_digits = plant.observe();
        to = model.encode(&to_digits);
        if to != from {
            break;
        }
    }
    // The quantities' index only for a plant with readings (a plant without them costs nothing).
    let progress = match (start, Readings::of(&*plant, model)) {
        (Some(a), Some(b)) => QuantityIndex::new(model)
            .map(|index| Progress::of(model, &index, (&from_digits, &to_digits), (&a, &b)))
            .unwrap_or_default(),
        _ => Progress::default(),
    };
    let sample = Sample {
        action,
        from,
        to,
        ticks,
        progress,
        episode: super::NO_EPISODE,
        drawn: false,
        mission: false,
    };
    (sample, ticks)
}

/// Explores any plant: episodes of random actions, each from a start state
/// the plant draws. Episodes run in parallel; each has its own generator
/// seeded from (`seed`, episode), and the samples are joined in episode
/// order, so the result does not depend on the thread count. `progress` is
/// called with the number of samples done.
pub fn explore(
    model: &Model,
    plant: &dyn Explorable,
    opts: &ExploreOptions,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Vec<Sample>, LearnError> {
    use rayon::prelude::*;
    use std::sync::atomic::{AtomicU64, Ordering};
    let actions: Vec<ActionId> = opts
        .actions
        .clone()
        .unwrap_or_else(|| (0..model.actions.len()).map(|i| ActionId(i as u32)).collect());
    if actions.is_empty() {
        return Err(LearnError::NoActionToExplore);
    }
    let len = opts.episode_len.max(1);
    let n_episodes = opts.samples.div_ceil(u64::from(len));
    let done = AtomicU64::new(0);
    let per_episode: Vec<Vec<Sample>> = (0..n_episodes)
        .into_par_iter()
        .map(|ep| {
            let mix = opts.seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ ep;
            let mut rng = Rng::new(mix.rotate_left(17) ^ 0x1ea7);
            let mut out = Vec::with_capacity(len as usize);
            plant.episode(mix, &mut rng, &mut |p: &mut dyn Plant, rng: &mut Rng| {
                for i in 0..len {
                    let a = actions[rng.below(actions.len() as u64) as usize];
                    let hold = if p.is_instant(a) {
                        opts.hold_ticks_instant
                    } else {
                        opts.hold_ticks
                    };
                    out.push(Sample {
                        episode: ep,
                        drawn: i == 0,
                        ..sample_once(model, p, a, hold).0
                    });
                }
            });
            let k = done.fetch_add(out.len() as u64, Ordering::Relaxed) + out.len() as u64;
            progress(k);
            out
        })
        .collect();
    let mut samples: Vec<Sample> = per_episode.into_iter().flatten().collect();
    samples.truncate(opts.samples as usize);
    Ok(samples)
}

/// Options of on-policy exploration; each with its default and range.
#[derive(Clone, Debug)]
pub struct OnPolicyOptions {
    /// Missions to run. Default 200; range 1 up.
    pub missions: u64,
    /// The first mission's seed; mission `k` is `first_mission + k`.
    pub first_mission: u64,
    /// Seeds the random actions.
    pub seed: u64,
    /// The chance, per action, that a random action runs instead of the network's. Default 0.2;
    /// range 0 to 1.
    pub epsilon: f64,
    /// Actions per mission at most. Default 200; range 1 up.
    pub max_actions: u32,
    /// As in [`ExploreOptions`].
    pub hold_ticks: u32,
    pub hold_ticks_instant: u32,
    /// The random actions are chosen actively: in each state, one of the learned actions tried
    /// least often there so far ([`Tried::least_tried`]), rather than any action uniformly.
    /// Default on.
    pub active: bool,
}

/// How often each (state, action) was sampled before a round: the active choice of what to try
/// next is the learned action whose outcome in the current state rests on the fewest samples.
/// Fixed for the round (missions running in parallel read it, none writes it), so the round's
/// data does not depend on the thread count.
#[derive(Clone, Debug, Default)]
pub struct Tried {
    counts: std::collections::BTreeMap<(u64, u32), u64>,
    /// The actions to choose among: the learned ones.
    actions: Vec<ActionId>,
}

impl Tried {
    /// The counts of `samples`, for choosing among `actions`.
    pub fn of(samples: &[Sample], actions: &[ActionId]) -> Tried {
        let mut counts = std::collections::BTreeMap::new();
        for s in samples {
            *counts.entry((s.from, s.action.0)).or_insert(0) += 1;
        }
        Tried {
            counts,
            actions: actions.to_vec(),
        }
    }

    /// How often `action` was tried in `state`.
    pub fn count(&self, state: u64, action: ActionId) -> u64 {
        self.counts.get(&(state, action.0)).copied().unwrap_or(0)
    }

    /// One of the actions tried least often in `state` (drawn among the ties), or `None` without
    /// actions to choose among.
    pub fn least_tried(&self, state: u64, rng: &mut Rng) -> Option<ActionId> {
        let least = self.actions.iter().map(|&a| self.count(state, a)).min()?;
        let ties: Vec<ActionId> = self
            .actions
            .iter()
            .copied()
            .filter(|&a| self.count(state, a) == least)
            .collect();
        Some(ties[rng.below(ties.len() as u64) as usize])
    }
}

impl Default for OnPolicyOptions {
    fn default() -> OnPolicyOptions {
        OnPolicyOptions {
            missions: 200,
            first_mission: 0,
            seed: 1,
            epsilon: 0.2,
            max_actions: 200,
            hold_ticks: 300,
            hold_ticks_instant: 5,
            active: true,
        }
    }
}

/// On-policy exploration: missions run by `ran` (the network compiled from what was learned so
/// far), with a random action instead of the network's at the chance `epsilon` and wherever no
/// behaviour fires, every action held until the state changes and recorded; a mission ends at the
/// goal or after `max_actions`. The data then comes from the states missions produce, which random
/// starts reach only by chance. With `tried` (and [`OnPolicyOptions::active`]) the random action is
/// the learned action tried least often in the state. Missions run in parallel and are joined in
/// order, so the result does not depend on the thread count.
pub fn explore_on_policy(
    model: &Model,
    ran: &crate::ran::Ran,
    plant: &dyn Explorable,
    opts: &OnPolicyOptions,
    tried: Option<&Tried>,
    progress: &(dyn Fn(u64) + Sync),
) -> Vec<Sample> {
    use rayon::prelude::*;
    use std::sync::atomic::{AtomicU64, Ordering};
    let n_actions = model.actions.len() as u64;
    let goal = model.eval_set(&model.goal);
    let done = AtomicU64::new(0);
    let per_mission: Vec<Vec<Sample>> = (0..opts.missions)
        .into_par_iter()
        .map(|k| {
            let mission = opts.first_mission.wrapping_add(k);
            let mix = opts.seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ mission;
            let mut rng = Rng::new(mix.rotate_left(23) ^ 0x0b5e);
            let mut out = Vec::new();
            plant.mission(mission, &mut rng, &mut |p: &mut dyn Plant, rng: &mut Rng| {
                for _ in 0..opts.max_actions {
                    let digits = p.observe();
                    if goal.get(model.encode(&digits)) {
                        break;
                    }
                    let chosen = ran.firing(&digits).map(|b| ran.behaviours[b].action);
                    let a = match chosen {
                        Some(a) if rng.uniform(0.0, 1.0) >= opts.epsilon => a,
                        _ => tried
                            .filter(|_| opts.active)
                            .and_then(|t| t.least_tried(model.encode(&digits), rng))
                            .unwrap_or_else(|| ActionId(rng.below(n_actions) as u32)),
                    };
                    let hold = if p.is_instant(a) {
                        opts.hold_ticks_instant
                    } else {
                        opts.hold_ticks
                    };
                    // A mission starts where a user's would: no start here is a drawn one.
                    out.push(Sample {
                        episode: mission,
                        mission: true,
                        ..sample_once(model, p, a, hold).0
                    });
                }
            });
            progress(done.fetch_add(1, Ordering::Relaxed) + 1);
            out
        })
        .collect();
    per_mission.into_iter().flatten().collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The active choice takes an action never tried in the state over ones tried there, and
    /// draws among the ties.
    #[test]
    fn the_least_tried_action_is_chosen() {
        let (a, b, c) = (ActionId(0), ActionId(1), ActionId(2));
        let samples: Vec<Sample> = vec![Sample::new(a, 7, 8), Sample::new(a, 7, 9), Sample::new(b, 7, 8)];
        let tried = Tried::of(&samples, &[a, b, c]);
        let mut rng = Rng::new(3);
        for _ in 0..20 {
            assert_eq!(tried.least_tried(7, &mut rng), Some(c));
        }
        // In a state nothing was tried in, every action is a tie, and each gets drawn.
        let drawn: std::collections::BTreeSet<u32> = (0..60)
            .filter_map(|_| tried.least_tried(5, &mut rng))
            .map(|x| x.0)
            .collect();
        assert_eq!(drawn.len(), 3);
        assert_eq!(Tried::of(&samples, &[]).least_tried(7, &mut rng), None);
    }
}
