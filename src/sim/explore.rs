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
    /// The rover's own index of each spec sensor, in the spec's order (the binding).
    sensors: Vec<usize>,
}

impl<'m> RoverExplorer<'m> {
    /// Checks that the rover has the spec's sensors and actions.
    pub fn new(model: &'m Model) -> Result<RoverExplorer<'m>, SimError> {
        let (sensors, _) = super::plant::bind(model)?;
        Ok(RoverExplorer { model, sensors })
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

    /// A rover placed in `target` in the world `episode_seed`: [`PROBE_POSITIONS`] positions drawn
    /// where the target's distances and contact say (on the lander, at the object, touching a rock
    /// or anywhere), the software's plan and map as it says, each tried at [`PROBE_HEADINGS`]
    /// headings; the first that reads `target` starts the probe.
    fn probe(
        &self,
        episode_seed: u64,
        target: &[u32],
        rng: &mut Rng,
        explore: &mut dyn FnMut(&mut dyn Plant, &mut Rng),
    ) -> bool {
        if target.len() != self.sensors.len() {
            return false;
        }
        // The target in the rover's own sensor order.
        let mut want = [u32::MAX; 8];
        for (i, &k) in self.sensors.iter().enumerate() {
            want[k] = target[i];
        }
        let world = World::generate(episode_seed, &GenParams::default());
        for _ in 0..PROBE_POSITIONS {
            let Some(start) = probe_start(&world, &want, rng) else {
                continue;
            };
            let Ok(mut plant) = RoverPlant::with_start(&world, self.model, &start) else {
                return false;
            };
            let offset = rng.uniform(0.0, std::f64::consts::TAU);
            for k in 0..PROBE_HEADINGS {
                plant.set_heading(offset + std::f64::consts::TAU * f64::from(k) / f64::from(PROBE_HEADINGS));
                if plant.observe_pure() == target {
                    explore(&mut plant, rng);
                    return true;
                }
            }
        }
        false
    }
}

/// Positions a probe tries ([`RoverExplorer`]'s `probe`). 24.
pub const PROBE_POSITIONS: u32 = 24;

/// Headings tried at each position, evenly spaced (finer than the bearings' band of
/// ±[`super::plant::BAND_DEG`]). 720.
pub const PROBE_HEADINGS: u32 = 720;

/// A start for a probe of the abstract state `want` (in the rover's sensor order: goal_heading,
/// goal_dist, obj_heading, obj_dist, touch, carrying, path_clear, map_updated; the headings are
/// left to the caller): a free position at the distances and contact it asks for.
fn probe_start(world: &World, want: &[u32; 8], rng: &mut Rng) -> Option<Start> {
    use super::plant::REACH;
    let (goal_dist, obj_dist, touch, carrying) = (want[1], want[3], want[4], want[5] == 1);
    let near = |rng: &mut Rng, c: Point2<f64>| around(rng, c, 0.0, REACH - 0.02);
    let pos = if touch != 0 {
        touching_rock(world, rng)?
    } else if goal_dist == 0 {
        near(rng, world.goal)
    } else if obj_dist == 0 && !carrying {
        near(rng, world.object)
    } else {
        Point2::new(
            rng.uniform(0.3, world.width - 0.3),
            rng.uniform(0.3, world.height - 0.3),
        )
    };
    free(world, pos).then_some(Start {
        pos,
        heading: 0.0,
        carrying,
        path_clear: want[6] == 1,
        map_updated: want[7] == 1,
    })
}

fn free(world: &World, p: Point2<f64>) -> bool {
    let r = ROVER_RADIUS;
    p.x >= r
        && p.y >= r
        && p.x <= world.width - r
        && p.y <= world.height - r
        && world.rocks.iter().all(|k| (p - k.center).norm() >= k.radius + r)
}

/// A position just inside a contact's sensing gap of a rock drawn at random (none without rocks).
fn touching_rock(world: &World, rng: &mut Rng) -> Option<Point2<f64>> {
    if world.rocks.is_empty() {
        return None;
    }
    let k = &world.rocks[rng.below(world.rocks.len() as u64) as usize];
    Some(around(
        rng,
        k.center,
        k.radius + ROVER_RADIUS + 0.005,
        k.radius + ROVER_RADIUS + 0.015,
    ))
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
            0..=4 if !world.rocks.is_empty() => touching_rock(world, rng).expect("a rock"),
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::exec::Explorable;

    /// A probe puts the rover where the state says: on the lander with a valid plan and the
    /// object's waypoint dead ahead (a state random starts never drew in 40 000 samples of the
    /// learned rover, docs/learning.md), at a rock's contact, or carrying near the goal. A state no
    /// pose gives is no probe: carrying, the object's distance reads 0 wherever the rover is.
    #[test]
    fn a_probe_places_the_rover_in_the_state_asked_for() {
        let model = crate::spec::check_text(
            "rover.bnet",
            include_str!("../../specs/rover.bnet"),
            &crate::spec::CheckOptions::default(),
        )
        .model
        .expect("the rover spec checks");
        let explorer = RoverExplorer::new(&model).unwrap();
        let state = |text: &str| -> Vec<u32> {
            let n: u64 = model.sensors.iter().map(|s| s.domain.size()).product();
            let s = (0..n).find(|&s| model.state_text(s) == text).expect("a state");
            let mut d = Vec::new();
            model.decode(s, &mut d);
            d
        };
        let targets = [
            "goal_heading=+ goal_dist=0 obj_heading=0 obj_dist=+ touch=0 carrying=false path_clear=true map_updated=true",
            "goal_heading=- goal_dist=+ obj_heading=+ obj_dist=+ touch=2 carrying=false path_clear=false map_updated=false",
            "goal_heading=0 goal_dist=+ obj_heading=0 obj_dist=0 touch=0 carrying=true path_clear=true map_updated=true",
        ];
        for text in targets {
            let want = state(text);
            // Some world of the first few places it (a world without a rock has no contact).
            let placed = (1..6).any(|seed| {
                let mut rng = Rng::new(seed);
                let mut seen = None;
                let ok = explorer.probe(seed, &want, &mut rng, &mut |p: &mut dyn Plant, _| {
                    seen = Some(p.observe())
                });
                assert_eq!(ok, seen.is_some());
                seen.is_some_and(|s| {
                    assert_eq!(s, want, "{text}");
                    true
                })
            });
            assert!(placed, "{text}");
        }
        let never = state("goal_heading=0 goal_dist=+ obj_heading=0 obj_dist=+ touch=0 carrying=true path_clear=true map_updated=true");
        let mut rng = Rng::new(1);
        assert!(!explorer.probe(1, &never, &mut rng, &mut |_: &mut dyn Plant, _| {}));
    }
}
