//! Exploration: the paper's learning phase. The robot chooses actions at
//! random, each continued until at least one abstract sensor changes (or a
//! time limit passes, recorded as "no change"), and every such transition is
//! recorded as a [`Sample`].

use super::{LearnError, Sample};
use crate::exec::{Explorable, Plant};
use crate::model::{ActionId, Model};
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
/// pass. Returns the sample and the ticks it took.
pub fn sample_once(model: &Model, plant: &mut dyn Plant, action: ActionId, hold: u32) -> (Sample, u32) {
    let from = model.encode(&plant.observe());
    let mut to = from;
    let mut ticks = 0;
    while ticks < hold {
        plant.apply(action);
        ticks += 1;
        to = model.encode(&plant.observe());
        if to != from {
            break;
        }
    }
    (Sample { action, from, to }, ticks)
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
                for _ in 0..len {
                    let a = actions[rng.below(actions.len() as u64) as usize];
                    let hold = if p.is_instant(a) {
                        opts.hold_ticks_instant
                    } else {
                        opts.hold_ticks
                    };
                    out.push(sample_once(model, p, a, hold).0);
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
