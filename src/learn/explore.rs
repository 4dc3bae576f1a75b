//! Exploration: the paper's learning phase. The robot chooses actions at
//! random, each continued until at least one abstract sensor changes (or a
//! time limit passes, recorded as "no change"), and every such transition is
//! recorded as a [`Sample`].

use super::Sample;
use crate::exec::Plant;
use crate::gen::Rng;
use crate::model::{ActionId, Model};
use crate::sim::plant::{RoverPlant, Start};
use crate::sim::world::{GenParams, World, ROVER_RADIUS};
use nalgebra::{Point2, Vector2};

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
    /// The same for actions that act at once (pick_up, write_obstacle,
    /// plan_path). Default 5.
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

/// A random walk of `len` actions on any plant.
pub fn episode(
    model: &Model,
    plant: &mut dyn Plant,
    actions: &[ActionId],
    len: u32,
    hold: &dyn Fn(ActionId) -> u32,
    rng: &mut Rng,
    out: &mut Vec<Sample>,
) {
    for _ in 0..len {
        let a = actions[rng.below(actions.len() as u64) as usize];
        out.push(sample_once(model, plant, a, hold(a)).0);
    }
}

fn is_instant(name: &str) -> bool {
    matches!(name, "pick_up" | "write_obstacle" | "plan_path")
}

fn uniform(rng: &mut Rng, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64
}

fn free(world: &World, p: Point2<f64>) -> bool {
    let r = ROVER_RADIUS;
    p.x >= r
        && p.y >= r
        && p.x <= world.width - r
        && p.y <= world.height - r
        && world.rocks.iter().all(|k| (p - k.center).norm() >= k.radius + r)
}

fn around(rng: &mut Rng, c: Point2<f64>, lo: f64, hi: f64) -> Point2<f64> {
    let a = uniform(rng, -std::f64::consts::PI, std::f64::consts::PI);
    c + Vector2::new(a.cos(), a.sin()) * uniform(rng, lo, hi)
}

/// A start state for one episode, drawn so that exploration covers the
/// abstract space: free terrain, touching a rock or a wall, near the object,
/// carrying it, near the goal; the software's path and map in any state.
pub fn random_start(world: &World, rng: &mut Rng) -> Start {
    let kind = rng.below(20);
    let mut carrying = false;
    let mut pos = None;
    for _ in 0..50 {
        let p = match kind {
            // Touching a rock.
            0..=4 if !world.rocks.is_empty() => {
                let k = &world.rocks[rng.below(world.rocks.len() as u64) as usize];
                around(
                    rng,
                    k.center,
                    k.radius + ROVER_RADIUS + 0.005,
                    k.radius + ROVER_RADIUS + 0.015,
                )
            }
            // Near the object, within reach or a little outside it.
            5..=7 => around(rng, world.object, 0.0, 1.5),
            // Carrying, near the goal or anywhere.
            8..=9 => {
                carrying = true;
                around(rng, world.goal, 0.0, 2.0)
            }
            10..=12 => {
                carrying = true;
                Point2::new(
                    uniform(rng, 0.3, world.width - 0.3),
                    uniform(rng, 0.3, world.height - 0.3),
                )
            }
            // Against a wall.
            13 => {
                let t = uniform(rng, 0.5, world.width - 0.5);
                let d = ROVER_RADIUS + 0.01;
                match rng.below(4) {
                    0 => Point2::new(t, d),
                    1 => Point2::new(t, world.height - d),
                    2 => Point2::new(d, t.min(world.height - 0.5)),
                    _ => Point2::new(world.width - d, t.min(world.height - 0.5)),
                }
            }
            _ => Point2::new(
                uniform(rng, 0.3, world.width - 0.3),
                uniform(rng, 0.3, world.height - 0.3),
            ),
        };
        if free(world, p) {
            pos = Some(p);
            break;
        }
    }
    let pos = pos.unwrap_or(world.start);
    let heading = uniform(rng, -std::f64::consts::PI, std::f64::consts::PI);
    // The software's state: mostly as a mission leaves it (a valid plan, the
    // map written), sometimes stale, so that every combination is seen.
    Start {
        pos,
        heading,
        carrying,
        path_clear: rng.chance(17, 20),
        map_updated: rng.chance(17, 20),
    }
}

/// Explores in generated worlds of the rover simulator. Episodes run in
/// parallel; each has its own world and generator seeded from (`seed`,
/// episode), and the samples are joined in episode order, so the result
/// does not depend on the thread count. `progress` is called with the
/// number of samples done.
pub fn explore_rover(
    model: &Model,
    opts: &ExploreOptions,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Vec<Sample>, String> {
    use rayon::prelude::*;
    use std::sync::atomic::{AtomicU64, Ordering};
    crate::sim::plant::bind(model)?;
    let actions: Vec<ActionId> = opts
        .actions
        .clone()
        .unwrap_or_else(|| (0..model.actions.len()).map(|i| ActionId(i as u32)).collect());
    if actions.is_empty() {
        return Err("no action to explore".into());
    }
    let len = opts.episode_len.max(1);
    let n_episodes = opts.samples.div_ceil(u64::from(len));
    let done = AtomicU64::new(0);
    let hold = |a: ActionId| {
        if is_instant(&model.action(a).name) {
            opts.hold_ticks_instant
        } else {
            opts.hold_ticks
        }
    };
    let per_episode: Vec<Vec<Sample>> = (0..n_episodes)
        .into_par_iter()
        .map(|ep| {
            let mix = opts.seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ ep;
            let world = World::generate(mix, &GenParams::default());
            let mut rng = Rng::new(mix.rotate_left(17) ^ 0x1ea7);
            let start = random_start(&world, &mut rng);
            let mut plant = RoverPlant::with_start(&world, model, &start).expect("bound above");
            let mut out = Vec::with_capacity(len as usize);
            episode(model, &mut plant, &actions, len, &hold, &mut rng, &mut out);
            let k = done.fetch_add(out.len() as u64, Ordering::Relaxed) + out.len() as u64;
            progress(k);
            out
        })
        .collect();
    let mut samples: Vec<Sample> = per_episode.into_iter().flatten().collect();
    samples.truncate(opts.samples as usize);
    Ok(samples)
}
