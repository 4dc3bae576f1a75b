//! Worlds: bounded terrain with circular rocks, an orbital map that knows
//! only some of them, the object, the goal, and the rover's start pose.
//! From TOML files (specs/worlds/*.toml) or generated from a seed.

use super::planner::Grid;
use super::SimError;
use crate::rng::Rng;
use nalgebra::{Point2, Vector2};
use serde::{Deserialize, Serialize};

/// The rover's body radius (m).
pub const ROVER_RADIUS: f64 = 0.3;

#[derive(Clone, Debug, PartialEq)]
pub struct Rock {
    pub center: Point2<f64>,
    pub radius: f64,
    /// On the orbital (prior) map.
    pub known: bool,
}

#[derive(Clone, Debug, PartialEq)]
pub struct World {
    pub width: f64,
    pub height: f64,
    pub rocks: Vec<Rock>,
    pub object: Point2<f64>,
    pub goal: Point2<f64>,
    pub start: Point2<f64>,
    /// Radians, counter-clockwise from +x.
    pub start_heading: f64,
}

/// The TOML form. Unknown keys are errors.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorldFile {
    /// [width, height] in metres.
    pub size: [f64; 2],
    pub start: StartFile,
    pub object: [f64; 2],
    pub goal: [f64; 2],
    #[serde(default)]
    pub rocks: Vec<RockFile>,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StartFile {
    pub x: f64,
    pub y: f64,
    /// Degrees, counter-clockwise from +x.
    pub heading: f64,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RockFile {
    pub x: f64,
    pub y: f64,
    pub r: f64,
    /// On the orbital map (default false: found only by touching it).
    #[serde(default)]
    pub known: bool,
}

/// Parameters of generated worlds; each has a default and a range.
#[derive(Clone, Debug)]
pub struct GenParams {
    /// Terrain size in metres. Default 20 x 20; range 5 to 200.
    pub width: f64,
    pub height: f64,
    /// Number of rocks. Default 30; range 0 to 500.
    pub n_rocks: usize,
    /// Rock radii in metres. Default 0.3 to 1.0.
    pub r_min: f64,
    pub r_max: f64,
    /// Share of rocks missing from the orbital map. Default 0.5; 0 to 1.
    pub unknown_share: f64,
    /// The narrowest gap left between two rocks, and between a rock and a wall, surface to surface
    /// (m). Default 0.7, more than the rover's 0.6 m width and the sensing gap on either side, so
    /// that the rover never touches two things at once: no wedge, where backing off one contact
    /// is a contact with another (docs/simulator.md). Range 0 to 5.
    pub min_gap: f64,
}

impl Default for GenParams {
    fn default() -> Self {
        GenParams {
            width: 20.0,
            height: 20.0,
            n_rocks: 30,
            r_min: 0.3,
            r_max: 1.0,
            unknown_share: 0.5,
            min_gap: 0.7,
        }
    }
}

impl World {
    pub fn from_toml(text: &str) -> Result<World, SimError> {
        let f: WorldFile = toml::from_str(text).map_err(|e| SimError::WorldFile(e.to_string()))?;
        let w = World {
            width: f.size[0],
            height: f.size[1],
            rocks: f
                .rocks
                .iter()
                .map(|r| Rock {
                    center: Point2::new(r.x, r.y),
                    radius: r.r,
                    known: r.known,
                })
                .collect(),
            object: Point2::new(f.object[0], f.object[1]),
            goal: Point2::new(f.goal[0], f.goal[1]),
            start: Point2::new(f.start.x, f.start.y),
            start_heading: f.start.heading.to_radians(),
        };
        w.validate().map_err(SimError::World)?;
        Ok(w)
    }

    pub fn to_toml(&self) -> String {
        let f = WorldFile {
            size: [self.width, self.height],
            start: StartFile {
                x: self.start.x,
                y: self.start.y,
                heading: self.start_heading.to_degrees(),
            },
            object: [self.object.x, self.object.y],
            goal: [self.goal.x, self.goal.y],
            rocks: self
                .rocks
                .iter()
                .map(|r| RockFile {
                    x: r.center.x,
                    y: r.center.y,
                    r: r.radius,
                    known: r.known,
                })
                .collect(),
        };
        toml::to_string(&f).expect("world serializes")
    }

    /// Checks what a world needs to make sense: a finite, positive size;
    /// start, object and goal inside and not under a rock; and the object
    /// and the goal reachable for the rover when every rock is known.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.width.is_finite() && self.height.is_finite() && self.width >= 2.0 && self.height >= 2.0) {
            return Err(format!(
                "size must be at least 2 x 2 metres, got {} x {}",
                self.width, self.height
            ));
        }
        if !self.start_heading.is_finite() {
            return Err(format!(
                "the start heading must be a finite number of degrees, got {}",
                self.start_heading
            ));
        }
        for (i, r) in self.rocks.iter().enumerate() {
            if !(r.center.x.is_finite() && r.center.y.is_finite()) {
                return Err(format!(
                    "rock {} is at ({}, {}); coordinates must be finite",
                    i + 1,
                    r.center.x,
                    r.center.y
                ));
            }
        }
        if self.width * self.height > 250_000.0 {
            return Err("the terrain is larger than 500 x 500 metres".into());
        }
        for (name, p) in [("start", self.start), ("object", self.object), ("goal", self.goal)] {
            if !(p.x.is_finite() && p.y.is_finite()) || p.x < 0.0 || p.y < 0.0 || p.x > self.width || p.y > self.height
            {
                return Err(format!("the {name} ({}, {}) is outside the terrain", p.x, p.y));
            }
            for (i, r) in self.rocks.iter().enumerate() {
                if !(r.radius.is_finite() && r.radius > 0.0) {
                    return Err(format!(
                        "rock {} has radius {}; radii must be positive",
                        i + 1,
                        r.radius
                    ));
                }
                if (p - r.center).norm() < r.radius + ROVER_RADIUS {
                    return Err(format!(
                        "rock {} at ({}, {}) covers the {name}",
                        i + 1,
                        r.center.x,
                        r.center.y
                    ));
                }
            }
        }
        let obstacles: Vec<_> = self.rocks.iter().map(|r| (r.center, r.radius, 0.0)).collect();
        let grid = Grid::new(self.width, self.height, ROVER_RADIUS, &obstacles);
        for (name, p) in [("object", self.object), ("goal", self.goal)] {
            if grid.plan(self.start, p).is_none() {
                return Err(format!(
                    "the {name} cannot be reached from the start, even knowing every rock"
                ));
            }
        }
        if grid.plan(self.object, self.goal).is_none() {
            return Err("the goal cannot be reached from the object, even knowing every rock".into());
        }
        Ok(())
    }

    /// A world generated from a seed: the same seed gives the same world
    /// on any machine (only integer arithmetic feeds the generator, and the
    /// floating-point steps are the same IEEE operations everywhere).
    pub fn generate(seed: u64, p: &GenParams) -> World {
        for attempt in 0.. {
            let mut rng = Rng::new(seed.wrapping_mul(1_000_003).wrapping_add(attempt));
            let mut uniform = |lo: f64, hi: f64| rng.uniform(lo, hi);
            let margin = 1.0;
            let point = |uniform: &mut dyn FnMut(f64, f64) -> f64| {
                Point2::new(uniform(margin, p.width - margin), uniform(margin, p.height - margin))
            };
            let start = point(&mut uniform);
            let object = point(&mut uniform);
            let goal = point(&mut uniform);
            let spread = p.width.min(p.height) / 4.0;
            if (object - start).norm() < spread || (goal - object).norm() < spread {
                continue;
            }
            let start_heading = uniform(-std::f64::consts::PI, std::f64::consts::PI);
            let mut rocks = Vec::new();
            let mut tries = 0;
            while rocks.len() < p.n_rocks && tries < p.n_rocks * 20 {
                tries += 1;
                let radius = uniform(p.r_min, p.r_max);
                let center = point(&mut uniform);
                let clear = [start, object, goal]
                    .iter()
                    .all(|q| (q - center).norm() > radius + ROVER_RADIUS + 0.5);
                let apart = rocks
                    .iter()
                    .all(|r: &Rock| (r.center - center).norm() - r.radius - radius >= p.min_gap);
                let off_walls =
                    center.x.min(center.y).min(p.width - center.x).min(p.height - center.y) - radius >= p.min_gap;
                if clear && apart && off_walls {
                    let known = uniform(0.0, 1.0) >= p.unknown_share;
                    rocks.push(Rock { center, radius, known });
                }
            }
            let w = World {
                width: p.width,
                height: p.height,
                rocks,
                object,
                goal,
                start,
                start_heading,
            };
            if w.validate().is_ok() {
                return w;
            }
        }
        unreachable!("the loop returns a world")
    }
}

/// The bearing of `target` seen from `p` facing `heading`, in radians,
/// positive to the right, in (-pi, pi].
pub fn bearing_right(p: Point2<f64>, heading: f64, target: Point2<f64>) -> f64 {
    let d: Vector2<f64> = target - p;
    let b = d.y.atan2(d.x) - heading;
    -normalize(b)
}

/// An angle in (-pi, pi].
pub fn normalize(a: f64) -> f64 {
    let two_pi = 2.0 * std::f64::consts::PI;
    let mut a = a % two_pi;
    if a <= -std::f64::consts::PI {
        a += two_pi;
    } else if a > std::f64::consts::PI {
        a -= two_pi;
    }
    a
}
