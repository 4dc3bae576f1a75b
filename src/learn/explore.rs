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

/// Options of probing; each with its default and range.
#[derive(Clone, Debug)]
pub struct ProbeOptions {
    /// Probe a (state, action) pair only while the data holds fewer samples of it than this; each
    /// probe of it is one sample. Default 8; range 0 (off) up.
    pub per_pair: u64,
    /// Pairs probed per round at most, the first in state order. Default 300; range 0 (off) up.
    pub max_pairs: usize,
    /// Actions per probe: the pair's action, then in each state the proof needs (a state of the
    /// pairs) its preferred action, elsewhere or at the chance `epsilon` the learned action tried
    /// least there, so that a probe goes on as a network would and reaches states by acting (whose
    /// outcomes are evidence to rely on, [`Sample::drawn`]). Default 1 (the pair's action only);
    /// range 1 up. Measured on specs/learn/rover-all.bnet, seeds 1 to 20 (docs/learning.md, session
    /// 20): 6 gave as many `terminating` networks (6 of 20) and one seed at 65.4% of 1000 worlds.
    pub walk: u32,
    /// The chance, per later step of a walk, that the learned action tried least in the state runs
    /// instead of its preferred one. Default 0.2; range 0 to 1.
    pub epsilon: f64,
    /// As in [`ExploreOptions`].
    pub hold_ticks: u32,
    pub hold_ticks_instant: u32,
}

impl Default for ProbeOptions {
    fn default() -> ProbeOptions {
        ProbeOptions {
            per_pair: 8,
            max_pairs: 300,
            walk: 1,
            epsilon: 0.2,
            hold_ticks: 300,
            hold_ticks_instant: 5,
        }
    }
}

/// The first probe episode's seed (for the rover, its world): apart from exploration's episodes
/// (0 up), the on-policy missions ([`super::session::ON_POLICY_FIRST_MISSION`]) and the gate's.
pub const PROBE_FIRST_EPISODE: u64 = 2_000_000_000;

/// Probes: for each `(state, action)` of `pairs` (a learned action's, `tried`'s) with fewer than
/// [`ProbeOptions::per_pair`] samples in `tried`, episodes that start the plant in the state
/// ([`Explorable::probe`]), run the action and walk on ([`ProbeOptions::walk`]), until the pair has
/// that many samples (the first [`ProbeOptions::max_pairs`] such pairs). The active choice where
/// the data says least and a proof needs most: the states whose outcomes keep a terminating network
/// from being built. A probe's start is drawn, not produced by acting, so its first sample is no
/// evidence that a network may rely on the outcome ([`Sample::drawn`]), but its progress is what
/// the plant did; the walk's later samples are such evidence. Probes run in parallel, each seeded
/// from (`seed`, `round`, its index), joined in order: the result does not depend on the thread
/// count. Returns the samples, the pairs probed and how many of them the plant could not be put in.
pub fn probe(
    model: &Model,
    plant: &dyn Explorable,
    pairs: &[(u64, ActionId)],
    tried: &Tried,
    opts: &ProbeOptions,
    (seed, round): (u64, u64),
) -> (Vec<Sample>, usize, usize) {
    use rayon::prelude::*;
    let wanted: Vec<(u64, ActionId, u64)> = pairs
        .iter()
        .filter(|(_, a)| tried.actions.contains(a))
        .map(|&(s, a)| (s, a, opts.per_pair.saturating_sub(tried.count(s, a))))
        .filter(|&(_, _, k)| k > 0)
        .take(opts.max_pairs)
        .collect();
    let jobs: Vec<(usize, u64, ActionId)> = (wanted.iter().enumerate())
        .flat_map(|(i, &(s, a, k))| (0..k).map(move |_| (i, s, a)))
        .collect();
    let first = PROBE_FIRST_EPISODE.wrapping_add(round.wrapping_mul(1 << 24));
    // Where a walk goes on: the preferred action of every state the proof needs.
    let preferred: std::collections::BTreeMap<u64, ActionId> = pairs.iter().copied().collect();
    let results: Vec<(usize, Vec<Sample>)> = (jobs.par_iter().enumerate())
        .map(|(k, &(i, state, a))| {
            let episode = first.wrapping_add(k as u64);
            let mix = seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ episode;
            let mut rng = Rng::new(mix.rotate_left(29) ^ 0x960b);
            let mut digits = Vec::new();
            model.decode(state, &mut digits);
            let mut out = Vec::new();
            plant.probe(mix, &digits, &mut rng, &mut |p: &mut dyn Plant, rng: &mut Rng| {
                for step in 0..opts.walk.max(1) {
                    let here = model.encode(&p.observe());
                    let act = match (step, preferred.get(&here)) {
                        (0, _) => a,
                        (_, Some(&b)) if rng.uniform(0.0, 1.0) >= opts.epsilon => b,
                        _ => match tried.least_tried(here, rng) {
                            Some(b) => b,
                            None => break,
                        },
                    };
                    let hold = if p.is_instant(act) {
                        opts.hold_ticks_instant
                    } else {
                        opts.hold_ticks
                    };
                    out.push(Sample {
                        episode,
                        drawn: step == 0,
                        ..sample_once(model, p, act, hold).0
                    });
                }
            });
            (i, out)
        })
        .collect();
    let mut reached = vec![false; wanted.len()];
    let mut samples = Vec::new();
    for (i, s) in results {
        if !s.is_empty() {
            reached[i] = true;
            samples.extend(s);
        }
    }
    let unplaced = reached.iter().filter(|&&r| !r).count();
    (samples, wanted.len(), unplaced)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A plant that cannot be put anywhere: the default [`Explorable::probe`].
    struct Unplaceable<'a>(crate::spec_plant::SpecEpisodes<'a>);

    impl Explorable for Unplaceable<'_> {
        fn episode(&self, seed: u64, rng: &mut Rng, explore: &mut dyn FnMut(&mut dyn Plant, &mut Rng)) {
            self.0.episode(seed, rng, explore)
        }
    }

    /// Probes bring each pair with too few samples up to `per_pair`, start in its state (drawn:
    /// no evidence to rely on), give the same samples on one thread as on two, and say which pairs
    /// a plant could not be put in.
    #[test]
    fn probes_fill_the_pairs_with_too_few_samples() {
        let m = crate::spec_plant::tests::lift();
        let episodes = crate::spec_plant::SpecEpisodes::new(crate::spec_plant::Binding::new(&m, &m, &[]).unwrap());
        let up = m.action_by_name("up").unwrap();
        let (s0, s1, s2) = (m.encode(&[0]), m.encode(&[1]), m.encode(&[2]));
        let pairs = [(s0, up), (s1, up), (s2, up)];
        // Floor 1 has 3 samples of `up` already, floor 0 one.
        let old: Vec<Sample> = vec![
            Sample::new(up, s1, s2),
            Sample::new(up, s1, s2),
            Sample::new(up, s1, s2),
            Sample::new(up, s0, s1),
        ];
        let tried = Tried::of(&old, &[up]);
        let opts = ProbeOptions {
            per_pair: 3,
            walk: 1,
            ..Default::default()
        };
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            pool.install(|| probe(&m, &episodes, &pairs, &tried, &opts, (7, 0)))
        };
        let (samples, n_pairs, unplaced) = run(1);
        assert_eq!((n_pairs, unplaced), (2, 0));
        let from = |s: u64| samples.iter().filter(|x| x.from == s).count();
        assert_eq!((from(s0), from(s1), from(s2)), (2, 0, 3));
        assert!(samples
            .iter()
            .all(|x| x.drawn && !x.mission && x.action == up && x.to > x.from));
        assert_eq!(run(2).0, samples);
        // A walk goes on from where the pair's action led, by acting: those samples are not drawn.
        let walk = ProbeOptions {
            walk: 3,
            ..opts.clone()
        };
        let (walked, _, _) = probe(&m, &episodes, &pairs, &tried, &walk, (7, 0));
        assert_eq!(walked.iter().filter(|x| x.drawn).count(), 5);
        assert!(
            walked.len() > 5
                && walked
                    .iter()
                    .filter(|x| !x.drawn)
                    .all(|x| x.episode >= PROBE_FIRST_EPISODE)
        );
        // Off, or a plant that cannot be placed: no samples.
        let off = ProbeOptions {
            per_pair: 0,
            ..opts.clone()
        };
        assert_eq!(probe(&m, &episodes, &pairs, &tried, &off, (7, 0)).1, 0);
        let (none, n_pairs, unplaced) = probe(&m, &Unplaceable(episodes), &pairs, &tried, &opts, (7, 0));
        assert!(none.is_empty());
        assert_eq!((n_pairs, unplaced), (2, 2));
    }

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
