//! The rover of the paper's Fig. 2 in a world: kinematics, touch sensors,
//! camera, map and planner, bound to a spec's sensors and actions by name.

use super::planner::Grid;
use super::world::{bearing_right, World, ROVER_RADIUS};
use super::SimError;
use crate::exec::Plant;
use crate::model::{ActionId, Model};
use nalgebra::{Point2, Vector2};

/// Distance per tick when driving (m).
pub const STEP: f64 = 0.1;
/// Turn per tick (degrees).
pub const TURN_DEG: f64 = 2.0;
/// Bearings within this band of 0 read as 0 (degrees).
pub const BAND_DEG: f64 = 4.0;
/// Within this distance a target reads as reached (m).
pub const REACH: f64 = 0.5;
/// A waypoint is passed within this distance (m).
pub const WAYPOINT_REACH: f64 = 0.3;
/// Contact is sensed within this gap (m).
const CONTACT_GAP: f64 = 0.02;
/// How far the rover's own planner keeps its body off the walls, beyond the body's radius (m):
/// walls are not on the map as rocks are, so a contact with one teaches the map nothing, and a
/// valid plan must never lead there (docs/simulator.md, "What a valid plan guarantees").
pub const WALL_CLEARANCE: f64 = 0.5;
/// The longest leg between waypoints (m): longer legs are cut into equal pieces, so that
/// driving at the next waypoint within the bearing band keeps the rover near the planned line.
pub const MAX_LEG: f64 = 3.0;
/// How far the rover may stray from its planned route before the plan no longer holds (m): the
/// path-following monitor then marks it stale (`path_clear` reads false), as a contact does.
pub const CORRIDOR: f64 = 0.6;
/// While the rover does not carry the object, its planner keeps the route this far from the
/// lander's centre (m, the rover's centre, before the grid's rounding): a rover does not drive
/// through its lander, and a valid plan to the object never brings it into the lander's reach.
/// [`REACH`] plus [`CORRIDOR`] plus the grid's rounding (0.18 m) is 1.28 m (docs/simulator.md,
/// "What a valid plan guarantees").
pub const LANDER_KEEP_OUT: f64 = 1.3;

const SENSORS: [(&str, &str); 8] = [
    ("goal_heading", "real"),
    ("goal_dist", "real >= 0"),
    ("obj_heading", "real"),
    ("obj_dist", "real >= 0"),
    ("touch", "0..8"),
    ("carrying", "bool"),
    ("path_clear", "bool"),
    ("map_updated", "bool"),
];

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Act {
    TurnRight,
    TurnLeft,
    Forward,
    Backward,
    PickUp,
    WriteObstacle,
    PlanPath,
}

const ACTIONS: [(&str, Act); 7] = [
    ("turn_right", Act::TurnRight),
    ("turn_left", Act::TurnLeft),
    ("move_forward", Act::Forward),
    ("move_backward", Act::Backward),
    ("pick_up", Act::PickUp),
    ("write_obstacle", Act::WriteObstacle),
    ("plan_path", Act::PlanPath),
];

/// The rover's sensor names, in its own order (fault files name them).
pub const SENSOR_NAMES: [&str; 8] = [
    SENSORS[0].0,
    SENSORS[1].0,
    SENSORS[2].0,
    SENSORS[3].0,
    SENSORS[4].0,
    SENSORS[5].0,
    SENSORS[6].0,
    SENSORS[7].0,
];

/// The rover's action names (fault files name them).
pub const ACTION_NAMES: [&str; 7] = [
    ACTIONS[0].0,
    ACTIONS[1].0,
    ACTIONS[2].0,
    ACTIONS[3].0,
    ACTIONS[4].0,
    ACTIONS[5].0,
    ACTIONS[6].0,
];

/// The built-in kind as fault entries ([`super::fault`]).
pub fn builtin_faults(f: Fault) -> Vec<super::fault::FaultSpec> {
    use super::fault::{Effect, FaultSpec, Reading};
    let at = |effect| FaultSpec { tick: f.tick, effect };
    let s = |x: &str| x.to_string();
    match f.kind {
        FaultKind::ReverseTurn => vec![
            at(Effect::BehavesAs {
                action: s("turn_right"),
                other: s("turn_left"),
            }),
            at(Effect::BehavesAs {
                action: s("turn_left"),
                other: s("turn_right"),
            }),
        ],
        FaultKind::DeadTouch => vec![at(Effect::Reads {
            sensor: s("touch"),
            reading: Reading::Dead(Some(f64::from(DEAD_TOUCH_SENSOR))),
        })],
        FaultKind::SlowDrive => vec![at(Effect::Speed {
            action: s("move_forward"),
            fraction: 0.5,
        })],
        FaultKind::FlakyPickup => vec![at(Effect::FailsWith {
            action: s("pick_up"),
            probability: 0.5,
        })],
    }
}

/// Reads a fault file for the rover (its sensor and action names).
pub fn parse_fault_file(file: &str, text: &str) -> Result<Vec<super::fault::FaultSpec>, String> {
    super::fault::parse(file, text, &SENSOR_NAMES, &ACTION_NAMES)
}

/// A fault entry resolved against the rover's own sensors and motions.
#[derive(Clone, Debug)]
enum Active {
    BehavesAs(Act, Act),
    /// A sensor (the rover's own index) and what it reads.
    Reads(usize, super::fault::Reading),
    FailsWith(Act, f64),
    Speed(Act, f64),
}

fn act_named(name: &str) -> Act {
    ACTIONS
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, a)| *a)
        .expect("fault files are checked against ACTION_NAMES")
}

/// Checks that the plant has every sensor and action the spec names, with
/// the right types, and returns the binding.
pub fn bind(model: &Model) -> Result<(Vec<usize>, Vec<Act>), SimError> {
    let mut sensors = Vec::new();
    for s in &model.sensors {
        let Some(k) = SENSORS.iter().position(|(n, _)| *n == s.name) else {
            let names: Vec<&str> = SENSORS.iter().map(|(n, _)| *n).collect();
            return Err(SimError::NoSensor {
                name: s.name.clone(),
                known: names.join(", "),
            });
        };
        let want = SENSORS[k].1;
        if s.domain.type_text() != want {
            return Err(SimError::SensorType {
                name: s.name.clone(),
                found: s.domain.type_text(),
                want,
            });
        }
        sensors.push(k);
    }
    let mut actions = Vec::new();
    for a in &model.actions {
        let Some(&(_, act)) = ACTIONS.iter().find(|(n, _)| *n == a.name) else {
            let names: Vec<&str> = ACTIONS.iter().map(|(n, _)| *n).collect();
            return Err(SimError::NoAction {
                name: a.name.clone(),
                known: names.join(", "),
            });
        };
        actions.push(act);
    }
    Ok((sensors, actions))
}

/// The rover's higher-level actions, specified by the designer (the
/// paper: "hard to learn and easily defined beforehand"): adaptation never
/// relearns them, and `ranc simulate --baseline` drops their behaviours.
pub const DESIGNER_ACTIONS: [&str; 2] = ["write_obstacle", "plan_path"];

impl Act {
    /// Acts at once rather than over many ticks.
    pub fn is_instant(self) -> bool {
        matches!(self, Act::PickUp | Act::WriteObstacle | Act::PlanPath)
    }
}

/// Where and in which state a rover starts (see [`RoverPlant::with_start`]).
#[derive(Clone, Debug)]
pub struct Start {
    pub pos: Point2<f64>,
    /// Radians, counter-clockwise from +x.
    pub heading: f64,
    pub carrying: bool,
    /// The planned path is valid (when a path exists at all).
    pub path_clear: bool,
    pub map_updated: bool,
}

/// What a run leaves behind for the summary and the picture.
#[derive(Clone, Debug, Default)]
pub struct Log {
    pub trajectory: Vec<(Point2<f64>, Option<usize>)>,
    pub contacts: Vec<Point2<f64>>,
    pub plans: Vec<Vec<Point2<f64>>>,
    pub distance: f64,
    pub collisions: u64,
    pub replans: u64,
    /// Where the rover stopped to relearn and recompile.
    pub adapted: Vec<Point2<f64>>,
}

/// A fault injected into the rover from a given tick on (`--fault KIND@TICK`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FaultKind {
    /// turn_right turns left and turn_left turns right.
    ReverseTurn,
    /// The front touch sensor 2 stops reporting: a contact there reads 0.
    DeadTouch,
    /// move_forward drives at half speed.
    SlowDrive,
    /// pick_up fails half the time, knocking the object 0.8 m away.
    FlakyPickup,
}

impl FaultKind {
    pub const ALL: [(&'static str, FaultKind); 4] = [
        ("reverse-turn", FaultKind::ReverseTurn),
        ("dead-touch", FaultKind::DeadTouch),
        ("slow-drive", FaultKind::SlowDrive),
        ("flaky-pickup", FaultKind::FlakyPickup),
    ];

    pub fn name(self) -> &'static str {
        FaultKind::ALL
            .iter()
            .find(|(_, k)| *k == self)
            .map(|(n, _)| *n)
            .unwrap_or("?")
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Fault {
    pub kind: FaultKind,
    /// The tick (of the plant's own count) from which it acts.
    pub tick: u64,
}

impl std::str::FromStr for Fault {
    type Err = String;
    /// `KIND@TICK`, as in `reverse-turn@300`.
    fn from_str(text: &str) -> Result<Fault, String> {
        let names: Vec<&str> = FaultKind::ALL.iter().map(|(n, _)| *n).collect();
        let (kind, tick) = text.split_once('@').ok_or_else(|| {
            format!(
                "expected KIND@TICK, as in `reverse-turn@300`; kinds: {}",
                names.join(", ")
            )
        })?;
        let kind = FaultKind::ALL
            .iter()
            .find(|(n, _)| *n == kind)
            .map(|(_, k)| *k)
            .ok_or_else(|| format!("unknown fault `{kind}`; kinds: {}", names.join(", ")))?;
        let tick = tick
            .parse::<u64>()
            .map_err(|_| format!("`{tick}` is not a tick number (a non-negative integer)"))?;
        Ok(Fault { kind, tick })
    }
}

/// The touch sensor that `dead-touch` silences.
pub const DEAD_TOUCH_SENSOR: u32 = 2;

pub struct RoverPlant<'a> {
    world: &'a World,
    /// Where the object lies (a flaky gripper can knock it away).
    object: Point2<f64>,
    /// The faults injected, each from its tick on ([`RoverPlant::set_faults`]).
    faults: Vec<(u64, Active)>,
    /// The true sensor values and readings of the last ticks (the rover's own sensor order), for
    /// delayed readings; the newest last.
    past: std::collections::VecDeque<([u32; 8], [f64; 8])>,
    /// Ticks applied so far.
    pub ticks: u64,
    fault_rng: crate::rng::Rng,
    sensors: Vec<usize>,
    actions: Vec<Act>,
    pub pos: Point2<f64>,
    pub heading: f64,
    pub carrying: bool,
    known: Vec<bool>,
    map_updated: bool,
    path: Vec<Point2<f64>>,
    path_valid: bool,
    /// The route of the last plan, from where the rover stood (the path-following monitor's line).
    route: Vec<Point2<f64>>,
    /// The rock of the last contact not yet written to the map.
    unwritten: Option<usize>,
    /// Extra clearance the planner keeps from each rock (m).
    extra: Vec<f64>,
    pub log: Log,
}

impl<'a> RoverPlant<'a> {
    pub fn new(world: &'a World, model: &Model) -> Result<RoverPlant<'a>, SimError> {
        let mut p = Self::unplanned(world, model)?;
        p.replan();
        p.log.trajectory.push((p.pos, None));
        Ok(p)
    }

    /// A rover placed anywhere in the world, in any state of its software:
    /// the start states of exploration.
    pub fn with_start(world: &'a World, model: &Model, start: &Start) -> Result<RoverPlant<'a>, SimError> {
        let mut p = Self::unplanned(world, model)?;
        p.pos = start.pos;
        p.heading = start.heading;
        p.carrying = start.carrying;
        p.replan();
        p.path_valid &= start.path_clear;
        p.map_updated = start.map_updated;
        p.log.trajectory.push((p.pos, None));
        Ok(p)
    }

    fn unplanned(world: &'a World, model: &Model) -> Result<RoverPlant<'a>, SimError> {
        let (sensors, actions) = bind(model)?;
        Ok(RoverPlant {
            world,
            object: world.object,
            faults: Vec::new(),
            past: Default::default(),
            ticks: 0,
            // Each world its own flaky gripper, the same one every time.
            fault_rng: crate::rng::Rng::new(world.object.x.to_bits() ^ world.object.y.to_bits().rotate_left(29)),
            sensors,
            actions,
            pos: world.start,
            heading: world.start_heading,
            carrying: false,
            known: world.rocks.iter().map(|r| r.known).collect(),
            map_updated: true,
            path: Vec::new(),
            path_valid: false,
            route: Vec::new(),
            unwritten: None,
            extra: vec![0.0; world.rocks.len()],
            log: Log::default(),
        })
    }

    fn target(&self) -> Point2<f64> {
        if self.carrying {
            self.world.goal
        } else {
            self.object
        }
    }

    fn replan(&mut self) {
        // The known rocks, each with the clearance it has earned.
        let mut obstacles: Vec<_> = self
            .world
            .rocks
            .iter()
            .zip(&self.known)
            .zip(&self.extra)
            .filter(|((_, k), _)| **k)
            .map(|((r, _), &e)| (r.center, r.radius, e))
            .collect();
        // On the way to the object the lander is in the way like a rock, unless the object lies
        // so near it that no way outside its keep-out reaches the object.
        if !self.carrying && (self.object - self.world.goal).norm() > LANDER_KEEP_OUT + REACH {
            obstacles.push((
                self.world.goal,
                LANDER_KEEP_OUT - ROVER_RADIUS - super::planner::MARGIN,
                0.0,
            ));
        }
        let (w, h) = (self.world.width, self.world.height);
        let (from, to) = (self.pos, self.target());
        let walled = Grid::with_edge(w, h, ROVER_RADIUS, WALL_CLEARANCE, &obstacles);
        // Well off the walls where the terrain allows; where it does not (a target near a wall, in
        // a world written by hand), as close as the rocks' margin; where the clearances close
        // every way (a pocket between rocks the rover has driven into, or a target within a
        // clearance earned), across them. The guarantee of a valid plan is void on the last two
        // (docs/simulator.md, "What a valid plan guarantees").
        let planned = walled
            .plan(from, to)
            .or_else(|| Grid::new(w, h, ROVER_RADIUS, &obstacles).plan(from, to))
            .or_else(|| walled.plan_through_clearances(from, to));
        match planned {
            Some(path) => {
                let path = split_legs(self.pos, &path);
                self.route = std::iter::once(self.pos).chain(path.iter().copied()).collect();
                self.log.plans.push(self.route.clone());
                self.path = path;
                self.path_valid = true;
            }
            None => {
                // No path: keep the old waypoints (the bearings do not
                // change) and report the path as not clear.
                self.path_valid = false;
            }
        }
    }

    /// Faces `heading` (radians, counter-clockwise from +x) where it stands: a probe's start
    /// ([`super::explore::RoverExplorer`]) tries the headings that give the state it wants.
    pub(crate) fn set_heading(&mut self, heading: f64) {
        self.heading = super::world::normalize(heading);
    }

    /// The next point to head for: the next waypoint, or the target.
    fn aim(&self) -> Point2<f64> {
        self.path.first().copied().unwrap_or(self.target())
    }

    /// Turns by `angle`, or by less when that would change two sensors at
    /// once: bisection finds the first change, so that two bearings that
    /// cross their thresholds at different angles change on different ticks.
    fn turn_to_first_change(&mut self, angle: f64, reference: &[u32]) {
        let start = self.heading;
        let changes = |p: &mut Self, a: f64| {
            p.heading = super::world::normalize(start + a);
            let now = p.observe();
            now.iter().zip(reference).filter(|(x, y)| x != y).count()
        };
        if changes(self, angle) < 2 {
            return;
        }
        let (mut lo, mut hi) = (0.0, angle);
        for _ in 0..30 {
            let mid = (lo + hi) / 2.0;
            if changes(self, mid) == 0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        self.heading = super::world::normalize(start + hi);
    }

    /// Whether writing a contact with rock `r` to the map teaches it something: the rock is not on
    /// it, or its clearance can still widen (`map_lessons_left` would shrink).
    fn teaches(&self, r: usize) -> bool {
        !self.known[r] || self.extra[r] < MAX_EXTRA_CLEARANCE - 1e-9
    }

    /// The rock in contact (the nearest within the sensing gap), if any.
    fn contact_rock(&self) -> Option<usize> {
        self.world
            .rocks
            .iter()
            .enumerate()
            .map(|(i, r)| (i, (self.pos - r.center).norm() - r.radius - ROVER_RADIUS))
            .filter(|&(_, gap)| gap <= CONTACT_GAP)
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(i, _)| i)
    }

    /// The touch reading: 0, 1..4 for a contact ahead (right to left... by
    /// sector from -90 to +90 degrees), 5..8 for one behind.
    fn touch(&self) -> u32 {
        let mut best: Option<(f64, f64)> = None;
        for r in &self.world.rocks {
            let gap = (self.pos - r.center).norm() - r.radius - ROVER_RADIUS;
            if gap <= CONTACT_GAP && best.is_none_or(|(g, _)| gap < g) {
                best = Some((gap, bearing_right(self.pos, self.heading, r.center)));
            }
        }
        let walls = [
            (self.pos.x, Point2::new(0.0, self.pos.y)),
            (self.world.width - self.pos.x, Point2::new(self.world.width, self.pos.y)),
            (self.pos.y, Point2::new(self.pos.x, 0.0)),
            (
                self.world.height - self.pos.y,
                Point2::new(self.pos.x, self.world.height),
            ),
        ];
        for (d, at) in walls {
            let gap = d - ROVER_RADIUS;
            if gap <= CONTACT_GAP && best.is_none_or(|(g, _)| gap < g) {
                best = Some((gap, bearing_right(self.pos, self.heading, at)));
            }
        }
        let Some((_, b)) = best else { return 0 };
        let quarter = std::f64::consts::FRAC_PI_4;
        if b.abs() <= 2.0 * quarter {
            1 + (((b + 2.0 * quarter) / quarter).floor() as u32).min(3)
        } else {
            let rb = super::world::normalize(b - std::f64::consts::PI);
            5 + (((rb + 2.0 * quarter) / quarter).floor().max(0.0) as u32).min(3)
        }
    }

    /// Where a knocked object lands: 0.8 m ahead, or to a side, or behind,
    /// the first of them clear of rocks and walls.
    fn knock_object(&mut self) {
        let d = 0.8;
        for turn in [0.0, 1.0, -1.0, 2.0] {
            let a = self.heading + turn * std::f64::consts::FRAC_PI_2;
            let p = self.pos + Vector2::new(a.cos(), a.sin()) * d;
            let inside = p.x > 0.5 && p.y > 0.5 && p.x < self.world.width - 0.5 && p.y < self.world.height - 0.5;
            let clear = self
                .world
                .rocks
                .iter()
                .all(|r| (p - r.center).norm() > r.radius + ROVER_RADIUS + 0.1);
            if inside && clear {
                self.object = p;
                return;
            }
        }
    }

    /// Moves by `dist` along the heading (negative: backwards), stopping at
    /// the first contact. Returns whether it hit something.
    fn drive(&mut self, dist: f64) -> bool {
        // The software learns of a contact from the touch sensor as it reads (a dead sensor hides it).
        let touch_before = self.touch_sensed();
        let dir = Vector2::new(self.heading.cos(), self.heading.sin()) * dist.signum();
        let mut allowed = dist.abs();
        let mut hit = None;
        for (i, r) in self.world.rocks.iter().enumerate() {
            // Distance along `dir` before touching this rock, if any.
            let rel = r.center - self.pos;
            let along = rel.dot(&dir);
            if along <= 0.0 {
                continue;
            }
            let reach = r.radius + ROVER_RADIUS;
            let perp2 = rel.norm_squared() - along * along;
            if perp2 >= reach * reach {
                continue;
            }
            let t = along - (reach * reach - perp2).sqrt();
            // Ending within the sensing gap of a rock is a contact too.
            if t < allowed + CONTACT_GAP {
                allowed = t.max(0.0);
                hit = Some(Some(i));
            }
        }
        let next = self.pos + dir * allowed;
        let lim = ROVER_RADIUS;
        let clamped = Point2::new(
            next.x.clamp(lim, self.world.width - lim),
            next.y.clamp(lim, self.world.height - lim),
        );
        if clamped != next {
            hit = Some(None);
        }
        self.log.distance += (clamped - self.pos).norm();
        self.pos = clamped;
        if self.path_valid && distance_to_route(&self.route, self.pos) > CORRIDOR {
            // Off the planned route: what the planner checked no longer covers where the rover is.
            self.path_valid = false;
        }
        if touch_before == 0 && self.touch_sensed() != 0 {
            // A new contact: the plan no longer holds, and the map is stale if the contact can
            // teach it something (a rock not on it, or one whose clearance can still widen). A
            // wall, or a rock whose clearance is used up, is on the map as well as it can be: the
            // last contact is written already, and writing it again would teach nothing
            // (`map_lessons_left` would not shrink).
            self.log.collisions += 1;
            self.log.contacts.push(self.pos + dir * ROVER_RADIUS);
            let rock = self.contact_rock();
            if rock.is_some_and(|r| self.teaches(r)) {
                self.map_updated = false;
                self.unwritten = rock;
            }
            self.path_valid = false;
            return true;
        }
        if hit.is_some() {
            return true;
        }
        if self.path.len() > 1 && (self.path[0] - self.pos).norm() < WAYPOINT_REACH {
            self.path.remove(0);
        }
        false
    }

    fn sign(v: f64, band: f64) -> u32 {
        if v.abs() <= band {
            1
        } else if v > 0.0 {
            2
        } else {
            0
        }
    }

    pub fn at_goal(&self) -> bool {
        self.carrying && (self.pos - self.world.goal).norm() <= REACH
    }
}

impl RoverPlant<'_> {
    /// Injects these faults (names as in [`SENSOR_NAMES`] and [`ACTION_NAMES`]; a fault file is
    /// checked against them when read), replacing any before.
    pub fn set_faults(&mut self, specs: &[super::fault::FaultSpec]) {
        use super::fault::Effect;
        self.faults = specs
            .iter()
            .map(|f| {
                let what = match &f.effect {
                    Effect::BehavesAs { action, other } => Active::BehavesAs(act_named(action), act_named(other)),
                    Effect::Reads { sensor, reading } => Active::Reads(
                        SENSOR_NAMES
                            .iter()
                            .position(|n| n == sensor)
                            .expect("fault files are checked against SENSOR_NAMES"),
                        reading.clone(),
                    ),
                    Effect::FailsWith { action, probability } => Active::FailsWith(act_named(action), *probability),
                    Effect::Speed { action, fraction } => Active::Speed(act_named(action), *fraction),
                };
                (f.tick, what)
            })
            .collect();
        // Delayed readings start from what the sensors read now.
        self.past.clear();
        self.remember();
    }

    /// The touch reading with the sensor faults applied (what the software sees).
    fn touch_sensed(&self) -> u32 {
        if self.faults.is_empty() {
            self.touch()
        } else {
            self.sensed(false).0[4]
        }
    }

    /// The faults acting now.
    fn acting(&self) -> impl Iterator<Item = &Active> + '_ {
        self.faults.iter().filter(|(t, _)| self.ticks >= *t).map(|(_, a)| a)
    }

    /// The true values and readings with the sensor faults applied.
    /// The readings only when asked (`want_readings`; else zeros): the abstract state is observed
    /// at every sub-step of a motion, and the readings (path lengths, bearings) cost more.
    fn sensed(&self, want_readings: bool) -> ([u32; 8], [f64; 8]) {
        use super::fault::Reading;
        let mut v = self.true_values();
        let mut r = if want_readings { self.true_readings() } else { [0.0; 8] };
        for a in self.acting() {
            let Active::Reads(k, reading) = a else { continue };
            let k = *k;
            let ty = SENSORS[k].1;
            match reading {
                Reading::Inverted => match ty {
                    "real" => {
                        v[k] = 2 - v[k];
                        r[k] = -r[k];
                    }
                    "0..8" => {
                        v[k] = 8 - v[k];
                        r[k] = 8.0 - r[k];
                    }
                    _ => {
                        v[k] = 1 - v[k];
                        r[k] = 1.0 - r[k];
                    }
                },
                Reading::Stuck(x) => {
                    r[k] = *x;
                    v[k] = match ty {
                        "real" => Self::sign(*x, BAND_DEG.to_radians()),
                        "real >= 0" => u32::from(*x > REACH),
                        "0..8" => x.round().clamp(0.0, 8.0) as u32,
                        _ => u32::from(*x != 0.0),
                    };
                }
                Reading::Delayed(ticks) => {
                    let n = self.past.len();
                    if let Some((pv, pr)) = self.past.get(n.saturating_sub(1 + *ticks as usize)) {
                        v[k] = pv[k];
                        r[k] = pr[k];
                    }
                }
                Reading::Dead(only) => {
                    if only.is_none_or(|x| f64::from(v[k]) == x) {
                        // The zero class: "0" is the middle class of a signed real.
                        v[k] = u32::from(ty == "real");
                        r[k] = 0.0;
                    }
                }
            }
        }
        (v, r)
    }

    /// Remembers the true values for delayed readings (as many ticks as the longest delay).
    fn remember(&mut self) {
        let keep = self
            .faults
            .iter()
            .filter_map(|(_, a)| match a {
                Active::Reads(_, super::fault::Reading::Delayed(k)) => Some(*k as usize + 1),
                _ => None,
            })
            .max()
            .unwrap_or(0);
        if keep == 0 {
            return;
        }
        self.past.push_back((self.true_values(), self.true_readings()));
        while self.past.len() > keep {
            self.past.pop_front();
        }
    }

    /// The abstract state (what [`Plant::observe`] returns).
    pub fn observe_pure(&self) -> Vec<u32> {
        let values = self.sensed(false).0;
        self.sensors.iter().map(|&k| values[k]).collect()
    }

    /// The abstract values before any sensor fault, in the rover's own sensor order.
    fn true_values(&self) -> [u32; 8] {
        let band = BAND_DEG.to_radians();
        let goal_dist = u32::from((self.pos - self.world.goal).norm() > REACH);
        let obj_dist = u32::from(!self.carrying && (self.pos - self.object).norm() > REACH);
        let (gh, oh) = if self.carrying {
            // At the goal its bearing reads 0, as the object's does in reach.
            let gh = if goal_dist == 0 {
                1
            } else {
                Self::sign(bearing_right(self.pos, self.heading, self.aim()), band)
            };
            (gh, 1)
        } else {
            (
                Self::sign(bearing_right(self.pos, self.heading, self.world.goal), band),
                // Within reach the object is at hand: its bearing reads 0.
                if obj_dist == 0 {
                    1
                } else {
                    Self::sign(bearing_right(self.pos, self.heading, self.aim()), band)
                },
            )
        };
        [
            gh,
            goal_dist,
            oh,
            obj_dist,
            self.touch(),
            u32::from(self.carrying),
            u32::from(self.path_valid),
            u32::from(self.map_updated),
        ]
    }
}

/// The waypoints of `path` (driven from `from`) with every leg longer than [`MAX_LEG`] cut into
/// equal pieces.
fn split_legs(from: Point2<f64>, path: &[Point2<f64>]) -> Vec<Point2<f64>> {
    let mut out = Vec::with_capacity(path.len());
    let mut at = from;
    for &w in path {
        let pieces = ((w - at).norm() / MAX_LEG).ceil().max(1.0) as usize;
        for k in 1..pieces {
            out.push(at + (w - at) * (k as f64 / pieces as f64));
        }
        out.push(w);
        at = w;
    }
    out
}

/// The distance from `p` to the polyline `route` (infinite when it is empty).
fn distance_to_route(route: &[Point2<f64>], p: Point2<f64>) -> f64 {
    let to_segment = |a: Point2<f64>, b: Point2<f64>| {
        let ab = b - a;
        let t = if ab.norm_squared() > 0.0 {
            ((p - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0)
        } else {
            0.0
        };
        (p - (a + ab * t)).norm()
    };
    match route {
        [] => f64::INFINITY,
        [only] => (p - only).norm(),
        _ => route
            .windows(2)
            .map(|s| to_segment(s[0], s[1]))
            .fold(f64::INFINITY, f64::min),
    }
}

/// Clearance the planner adds around a known rock touched again, and the most it adds (m).
pub const EXTRA_CLEARANCE_STEP: f64 = 0.2;
pub const MAX_EXTRA_CLEARANCE: f64 = 1.0;

impl RoverPlant<'_> {
    /// The length of the planned path still to drive to the target: to the next waypoint, then
    /// along the rest (the straight line when there is no path).
    fn path_left(&self) -> f64 {
        let mut at = self.pos;
        let mut len = 0.0;
        for &w in &self.path {
            len += (w - at).norm();
            at = w;
        }
        len + (self.target() - at).norm()
    }

    /// The measure `map_lessons_left`: what writing contacts to the map can still teach, one per
    /// rock not on the map and one per clearance step a known rock can still earn.
    pub fn map_lessons_left(&self) -> f64 {
        let steps = (MAX_EXTRA_CLEARANCE / EXTRA_CLEARANCE_STEP).round();
        self.known
            .iter()
            .zip(&self.extra)
            .map(|(&k, &e)| {
                let widenings = (e / EXTRA_CLEARANCE_STEP).round();
                f64::from(u8::from(!k)) + (steps - widenings).max(0.0)
            })
            .sum()
    }

    /// The measure `contact_overlap`: how far the rover is inside the sensing gap of the rocks and
    /// walls it touches, summed (m; 0 without contact). Backing off a contact shrinks it; a bump
    /// sets it.
    pub fn contact_overlap(&self) -> f64 {
        let rocks = self
            .world
            .rocks
            .iter()
            .map(|r| (self.pos - r.center).norm() - r.radius - ROVER_RADIUS);
        let walls = [
            self.pos.x,
            self.world.width - self.pos.x,
            self.pos.y,
            self.world.height - self.pos.y,
        ]
        .map(|d| d - ROVER_RADIUS);
        rocks
            .chain(walls)
            .filter(|&gap| gap <= CONTACT_GAP)
            .map(|gap| CONTACT_GAP - gap)
            .sum()
    }

    /// The continuous readings behind [`RoverPlant::observe_pure`], in the same sensor order:
    /// bearings in radians (+ to the right) toward what the rover aims at; the distance to the
    /// current target as the planned path still to drive (what driving at the next waypoint
    /// shortens), the other distance as the crow flies; in metres.
    pub fn readings_pure(&self) -> Vec<f64> {
        let values = self.sensed(true).1;
        self.sensors.iter().map(|&k| values[k]).collect()
    }

    /// The readings before any sensor fault, in the rover's own sensor order.
    fn true_readings(&self) -> [f64; 8] {
        let straight = |p: Point2<f64>| (self.pos - p).norm();
        let (goal_dist, obj_dist) = if self.carrying {
            (self.path_left(), 0.0)
        } else {
            (straight(self.world.goal), self.path_left())
        };
        let (gh, oh) = if self.carrying {
            (bearing_right(self.pos, self.heading, self.aim()), 0.0)
        } else {
            (
                bearing_right(self.pos, self.heading, self.world.goal),
                bearing_right(self.pos, self.heading, self.aim()),
            )
        };
        [
            gh,
            goal_dist,
            oh,
            obj_dist,
            f64::from(self.touch()),
            f64::from(u8::from(self.carrying)),
            f64::from(u8::from(self.path_valid)),
            f64::from(u8::from(self.map_updated)),
        ]
    }
}

impl Plant for RoverPlant<'_> {
    fn observe(&mut self) -> Vec<u32> {
        self.observe_pure()
    }

    fn readings(&self) -> Option<Vec<f64>> {
        Some(self.readings_pure())
    }

    /// `map_lessons_left` ([`RoverPlant::map_lessons_left`]) and `contact_overlap`
    /// ([`RoverPlant::contact_overlap`]); other measures are unknown here.
    fn measure(&self, name: &str) -> Option<f64> {
        match name {
            "map_lessons_left" => Some(self.map_lessons_left()),
            "contact_overlap" => Some(self.contact_overlap()),
            _ => None,
        }
    }

    fn is_instant(&self, action: ActionId) -> bool {
        self.actions[action.idx()].is_instant()
    }

    fn apply(&mut self, action: ActionId) {
        // Motions are integrated in sub-steps that stop at the first change
        // of the abstract state, so that one tick changes as few sensors as
        // the world allows (the paper's "until at least one sensor changes").
        const SUB: u32 = 8;
        self.ticks += 1;
        let commanded = self.actions[action.idx()];
        // The motion that runs: another's where a fault says so (each action looked up once, so
        // that two actions can swap).
        let act = self
            .acting()
            .find_map(|a| match a {
                Active::BehavesAs(from, to) if *from == commanded => Some(*to),
                _ => None,
            })
            .unwrap_or(commanded);
        let speed: f64 = self
            .acting()
            .filter_map(|a| match a {
                Active::Speed(x, f) if *x == commanded => Some(*f),
                _ => None,
            })
            .product();
        let fail_chance = self.acting().find_map(|a| match a {
            Active::FailsWith(x, p) if *x == commanded => Some(*p),
            _ => None,
        });
        let step = STEP * speed;
        let is_motion = matches!(act, Act::TurnRight | Act::TurnLeft | Act::Forward | Act::Backward);
        if is_motion && fail_chance.is_some_and(|p| self.fault_rng.uniform(0.0, 1.0) < p) {
            // A failed motion: nothing moves this tick.
            self.log.trajectory.push((self.pos, None));
            self.remember();
            return;
        }
        if is_motion {
            let before = self.observe();
            let mut changed: Option<Vec<u32>> = None;
            let turn = TURN_DEG.to_radians() * speed / f64::from(SUB);
            for _ in 0..SUB {
                let saved = (self.pos, self.heading, self.log.distance, self.path_valid);
                let hit = match act {
                    Act::TurnRight | Act::TurnLeft => {
                        let sign = if act == Act::TurnRight { -1.0 } else { 1.0 };
                        self.turn_to_first_change(sign * turn, changed.as_ref().unwrap_or(&before));
                        false
                    }
                    Act::Forward => self.drive(step / f64::from(SUB)),
                    _ => self.drive(-step / f64::from(SUB)),
                };
                if hit {
                    break;
                }
                let now = self.observe();
                match &changed {
                    None if now != before => changed = Some(now),
                    Some(first) if now != *first => {
                        // A second change within the tick: take it next tick.
                        (self.pos, self.heading, self.log.distance, self.path_valid) = saved;
                        break;
                    }
                    _ => {}
                }
            }
            self.log.trajectory.push((self.pos, None));
            self.remember();
            return;
        }
        match act {
            Act::TurnRight | Act::TurnLeft | Act::Forward | Act::Backward => {}
            Act::PickUp => {
                if !self.carrying && (self.pos - self.object).norm() <= REACH {
                    if fail_chance.is_some_and(|p| self.fault_rng.uniform(0.0, 1.0) < p) {
                        self.knock_object();
                    } else {
                        self.carrying = true;
                    }
                    self.replan();
                }
            }
            Act::WriteObstacle => {
                if let Some(r) = self.unwritten.take() {
                    if self.known[r] && self.teaches(r) {
                        // Touched although on the map: keep further away
                        // from it next time (up to a limit, so that what the
                        // map can still learn is finite: the spec's measure).
                        self.extra[r] += EXTRA_CLEARANCE_STEP;
                    }
                    self.known[r] = true;
                }
                self.map_updated = true;
            }
            Act::PlanPath => {
                if self.map_updated && !self.path_valid {
                    self.log.replans += 1;
                    self.replan();
                }
            }
        }
        self.log.trajectory.push((self.pos, None));
        self.remember();
    }
}

#[cfg(test)]
mod fault_tests {
    use super::*;

    #[test]
    fn faults_parse_as_kind_at_tick() {
        assert_eq!(
            "reverse-turn@300".parse::<Fault>(),
            Ok(Fault {
                kind: FaultKind::ReverseTurn,
                tick: 300
            })
        );
        let e = "wobble@3".parse::<Fault>().unwrap_err();
        assert!(
            e.contains("unknown fault `wobble`") && e.contains("flaky-pickup"),
            "{e}"
        );
        assert!("slow-drive".parse::<Fault>().unwrap_err().contains("KIND@TICK"));
        assert!("slow-drive@soon"
            .parse::<Fault>()
            .unwrap_err()
            .contains("not a tick number"));
    }
}

#[cfg(test)]
mod sensor_fault_tests {
    use super::*;
    use crate::exec::Plant;
    use crate::sim::fault::{Effect, FaultSpec, Reading};

    pub(super) fn rover() -> Model {
        let c = crate::spec::check_text(
            "rover.bnet",
            include_str!("../../specs/rover.bnet"),
            &crate::spec::CheckOptions::default(),
        );
        c.model.expect("the rover spec checks")
    }

    fn reads(sensor: &str, reading: Reading) -> FaultSpec {
        FaultSpec {
            tick: 0,
            effect: Effect::Reads {
                sensor: sensor.into(),
                reading,
            },
        }
    }

    #[test]
    fn the_built_in_kinds_are_fault_entries() {
        let rt = builtin_faults("reverse-turn@7".parse().unwrap());
        assert_eq!(rt.len(), 2);
        assert!(rt.iter().all(|f| f.tick == 7));
        let err = parse_fault_file("f.toml", "[[fault]]\ntick = 1\naction = \"fly\"\nspeed = 2\n").unwrap_err();
        assert!(err.contains("no action `fly`; it has: turn_right, turn_left"), "{err}");
    }

    #[test]
    fn sensor_faults_change_what_the_rover_reads_not_what_it_does() {
        let model = rover();
        let world = World::generate(1, &Default::default());
        let oh = model.sensor_by_name("obj_heading").unwrap().idx();
        let mut clean = RoverPlant::new(&world, &model).unwrap();
        let mut inverted = RoverPlant::new(&world, &model).unwrap();
        inverted.set_faults(&[reads("obj_heading", Reading::Inverted)]);
        let mut stuck = RoverPlant::new(&world, &model).unwrap();
        stuck.set_faults(&[reads("obj_heading", Reading::Stuck(0.0))]);
        let mut delayed = RoverPlant::new(&world, &model).unwrap();
        delayed.set_faults(&[reads("obj_heading", Reading::Delayed(40))]);
        let turn = model.action_by_name("turn_left").unwrap();
        let start = clean.observe()[oh];
        let mut seen_change = false;
        for _ in 0..60 {
            for p in [&mut clean, &mut inverted, &mut stuck, &mut delayed] {
                p.apply(turn);
            }
            let (c, i, s, d) = (clean.observe(), inverted.observe(), stuck.observe(), delayed.observe());
            assert_eq!(i[oh], 2 - c[oh], "inverted: the sign flipped");
            assert_eq!(s[oh], 1, "stuck at 0: always the zero class");
            assert_eq!(clean.readings_pure()[oh], -inverted.readings_pure()[oh]);
            // The motion is the same: only the reading differs.
            assert_eq!((clean.pos, clean.heading), (inverted.pos, inverted.heading));
            seen_change |= c[oh] != start;
            if clean.ticks <= 40 {
                assert_eq!(d[oh], start, "delayed by 40 ticks: still the first reading");
            }
        }
        assert!(seen_change, "turning changed the object's bearing class");
    }
}

#[cfg(test)]
mod route_tests {
    use super::sensor_fault_tests::rover;
    use super::*;
    use crate::exec::Plant;

    #[test]
    fn long_legs_are_cut_into_equal_pieces_no_longer_than_the_limit() {
        let from = Point2::new(0.0, 0.0);
        let path = [Point2::new(7.0, 0.0), Point2::new(8.0, 0.0)];
        let cut = split_legs(from, &path);
        assert_eq!(cut.len(), 4, "{cut:?}");
        assert!((cut[0].x - 7.0 / 3.0).abs() < 1e-12 && (cut[1].x - 14.0 / 3.0).abs() < 1e-12);
        assert_eq!(&cut[2..], &path, "the planned waypoints stay, in order");
        let mut at = from;
        for w in &cut {
            assert!((w - at).norm() <= MAX_LEG + 1e-12);
            at = *w;
        }
    }

    #[test]
    fn the_distance_to_a_route_is_to_its_nearest_segment() {
        let route = [Point2::new(0.0, 0.0), Point2::new(4.0, 0.0), Point2::new(4.0, 4.0)];
        assert!((distance_to_route(&route, Point2::new(2.0, 0.5)) - 0.5).abs() < 1e-12);
        assert!((distance_to_route(&route, Point2::new(4.3, 2.0)) - 0.3).abs() < 1e-12);
        assert!((distance_to_route(&route, Point2::new(-1.0, 0.0)) - 1.0).abs() < 1e-12);
        assert_eq!(distance_to_route(&[], Point2::new(1.0, 1.0)), f64::INFINITY);
    }

    #[test]
    fn the_plants_plans_keep_the_rover_well_off_the_walls() {
        let model = rover();
        let edge = ROVER_RADIUS + WALL_CLEARANCE;
        for seed in 1..=30 {
            let world = World::generate(seed, &Default::default());
            let plant = RoverPlant::new(&world, &model).unwrap();
            assert!(plant.path_valid, "world {seed}: a plan exists from the start");
            for w in &plant.route[1..] {
                let off = w.x.min(w.y).min(world.width - w.x).min(world.height - w.y);
                assert!(
                    off >= edge - 1e-9,
                    "world {seed}: waypoint {w:?} only {off} m off a wall"
                );
            }
        }
    }

    /// On the way to the object a valid plan keeps the rover out of the lander's reach: within the
    /// corridor of its route `goal_dist` never reads 0 (docs/simulator.md, "What a valid plan
    /// guarantees"). Worlds where the lander stands on the straight way are among those checked.
    #[test]
    fn a_plan_to_the_object_keeps_out_of_the_landers_reach() {
        let model = rover();
        let mut in_the_way = 0;
        for seed in 1..=60 {
            let world = World::generate(seed, &Default::default());
            let plant = RoverPlant::new(&world, &model).unwrap();
            assert!(plant.path_valid, "world {seed}: a plan exists from the start");
            if distance_to_route(&[world.start, world.object], world.goal) < REACH + CORRIDOR {
                in_the_way += 1;
            }
            let mut legs = plant.route.windows(2);
            // A rover that starts inside the keep-out (world 26 starts 0.92 m from the lander)
            // first leaves it: its first leg ends farther out than it starts.
            if (world.start - world.goal).norm() < LANDER_KEEP_OUT {
                let first = legs.next().unwrap();
                assert!(
                    (first[1] - world.goal).norm() > (first[0] - world.goal).norm(),
                    "world {seed}"
                );
            }
            for leg in legs {
                let d = distance_to_route(leg, world.goal);
                assert!(
                    d > REACH + CORRIDOR,
                    "world {seed}: the leg {:?} to {:?} comes {d} m from the lander",
                    leg[0],
                    leg[1]
                );
            }
        }
        assert!(
            in_the_way >= 2,
            "only {in_the_way} worlds with the lander on the straight way"
        );
    }

    #[test]
    fn straying_from_the_route_makes_the_plan_stale_without_a_contact() {
        let model = rover();
        let path_clear = model.sensor_by_name("path_clear").unwrap().idx();
        let back = model.action_by_name("move_backward").unwrap();
        let world = World::generate(1, &Default::default());
        let mut plant = RoverPlant::new(&world, &model).unwrap();
        assert_eq!(plant.observe()[path_clear], 1);
        let mut ticks = 0;
        while plant.observe()[path_clear] == 1 && ticks < 100 {
            plant.apply(back);
            ticks += 1;
        }
        assert_eq!(plant.log.collisions, 0, "backed up on free ground");
        assert_eq!(plant.observe()[path_clear], 0, "the plan went stale");
        let strayed = distance_to_route(&plant.route, plant.pos);
        assert!(
            strayed > CORRIDOR && strayed < CORRIDOR + STEP,
            "stale at the first sub-step past the corridor: {strayed} m after {ticks} ticks"
        );
    }
}
