//! The rover's exploration: the distribution of start states from which
//! `ranc learn` explores the rover (the learner itself knows no rover).

use super::plant::{RoverPlant, Start};
use super::world::{GenParams, World, ROVER_RADIUS};
use super::SimError;
use crate::exec::{Explorable, Plant};
use crate::model::Model;
use crate::rng::Rng;
use nalgebra::{Point2, Vector2};

/// Exploration episodes in generated worlds: each episode its own world
/// (from the episode's seed) and a start drawn by [`random_start`].
pub struct RoverExplorer<'m> {
    model: &'m Model,
}

impl<'m> RoverExplorer<'m> {
    /// Checks that the rover has the spec's sensors and actions.
    pub fn new(model: &'m Model) -> Result<RoverExplorer<'m>, SimError> {
        super::plant::bind(model)?;
        Ok(RoverExplorer { model })
    }
}

impl Explorable for RoverExplorer<'_> {
    fn episode(&self, episode_seed: u64, rng: &mut Rng, explore: &mut dyn FnMut(&mut dyn Plant, &mut Rng)) {
        let world = World::generate(episode_seed, &GenParams::default());
        let start = random_start(&world, rng);
        let mut plant = RoverPlant::with_start(&world, self.model, &start).expect("bound in RoverExplorer::new");
        explore(&mut plant, rng);
    }

    fn mission(&self, mission_seed: u64, rng: &mut Rng, run: &mut dyn FnMut(&mut dyn Plant, &mut Rng)) {
        let world = World::generate(mission_seed, &GenParams::default());
        let mut plant = RoverPlant::new(&world, self.model).expect("bound in RoverExplorer::new");
        run(&mut plant, rng);
    }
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
    let a = rng.uniform(-std::f64::consts::PI, std::f64::consts::PI);
    c + Vector2::new(a.cos(), a.sin()) * rng.uniform(lo, hi)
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
                    rng.uniform(0.3, world.width - 0.3),
                    rng.uniform(0.3, world.height - 0.3),
                )
            }
            // Against a wall.
            13 => {
                let t = rng.uniform(0.5, world.width - 0.5);
                let d = ROVER_RADIUS + 0.01;
                match rng.below(4) {
                    0 => Point2::new(t, d),
                    1 => Point2::new(t, world.height - d),
                    2 => Point2::new(d, t.min(world.height - 0.5)),
                    _ => Point2::new(world.width - d, t.min(world.height - 0.5)),
                }
            }
            _ => Point2::new(
                rng.uniform(0.3, world.width - 0.3),
                rng.uniform(0.3, world.height - 0.3),
            ),
        };
        if free(world, p) {
            pos = Some(p);
            break;
        }
    }
    let (pos, touching) = match pos {
        Some(p) => (p, matches!(kind, 0..=4 | 13)),
        None => (world.start, false),
    };
    let heading = rng.uniform(-std::f64::consts::PI, std::f64::consts::PI);
    // The software's state as a mission can leave it: a valid plan needs a written map, and a
    // contact makes the plan stale (written to the map or not yet). So a start touching something
    // has a stale plan, mostly with the contact not yet written; elsewhere the plan is mostly
    // valid, sometimes stale after a contact left behind.
    let (path_clear, map_updated) = if touching {
        (false, rng.chance(3, 10))
    } else {
        match rng.below(10) {
            0 => (false, false),
            1 => (false, true),
            _ => (true, true),
        }
    };
    Start {
        pos,
        heading,
        carrying,
        path_clear,
        map_updated,
    }
}
