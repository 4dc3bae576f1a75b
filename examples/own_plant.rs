//! Plugging your own simulator into ranc: a docking robot that drives to its charger.
//!
//! A Rust crate implements [`ranc::exec::Plant`] (observe the abstract state, apply an action for
//! one tick; optionally the continuous readings, so that the monitor checks `dec`/`inc`/`keep`) and,
//! to learn, [`ranc::exec::Explorable`] (start an exploration episode or a mission). Then the
//! library compiles the spec, runs the verified network on the plant, and learns actions declared
//! without rules from it. docs/interop.md walks through this file.
//!
//! Run it with `cargo run --release --example own_plant`.

use ranc::exec::{self, Explorable, Outcome, Plant};
use ranc::learn::session::{self, LearnOptions};
use ranc::model::{ActionId, Model};
use ranc::rng::Rng;
use ranc::spec::{check_text, CheckOptions};

/// The spec: the bearing and distance of the charger, and whether the robot is plugged in.
const SPEC: &str = "spec dock
sensor bearing: real     // + = the charger is to the right
sensor dist: real >= 0
sensor plugged: bool
goal plugged
action turn_left {
  when bearing > 0 then bearing = 0, keep dist
}
action turn_right {
  when bearing < 0 then bearing = 0, keep dist
}
action forward {
  when bearing = 0 & dist > 0 then dist = 0
  when bearing = 0 & dist > 0 then bearing != 0, dist > 0, dec dist
}
action plug {
  when dist = 0 & bearing = 0 then plugged
}
";

/// The same robot with its turns left for learning (as specs/learn/rover.bnet leaves the rover's:
/// learning the drive too runs into what docs/learning.md says still fails, outcomes that depend on
/// where exactly the robot is).
const TO_LEARN: &str = "spec dock
sensor bearing: real
sensor dist: real >= 0
sensor plugged: bool
goal plugged
action turn_left
action turn_right
action forward {
  when bearing = 0 & dist > 0 then dist = 0
  when bearing = 0 & dist > 0 then bearing != 0, dist > 0, dec dist
}
action plug {
  when dist = 0 & bearing = 0 then plugged
}
";

/// The robot's own continuous model: a position relative to the charger and a heading.
struct Dock {
    x: f64,
    y: f64,
    heading: f64,
    plugged: bool,
    /// The spec's action index of each motion, looked up by name once.
    names: Vec<String>,
}

impl Dock {
    fn new(model: &Model, x: f64, y: f64, heading: f64) -> Dock {
        Dock {
            x,
            y,
            heading,
            plugged: false,
            names: model.actions.iter().map(|a| a.name.clone()).collect(),
        }
    }

    /// The charger's bearing from the robot, in (-pi, pi], + to the right; 0 once the robot is at
    /// the charger (within 0.1 m, where the bearing of a point underneath means nothing).
    fn bearing(&self) -> f64 {
        if self.dist() <= 0.1 {
            return 0.0;
        }
        let to = (-self.y).atan2(-self.x);
        let d = self.heading - to;
        d.sin().atan2(d.cos())
    }

    fn dist(&self) -> f64 {
        self.x.hypot(self.y)
    }
}

/// The sign abstraction: a bearing within 0.05 rad is 0, a distance within 0.1 m is 0.
impl Plant for Dock {
    fn observe(&mut self) -> Vec<u32> {
        let b = self.bearing();
        let bearing = if b < -0.05 {
            0
        } else if b > 0.05 {
            2
        } else {
            1
        };
        vec![bearing, u32::from(self.dist() > 0.1), u32::from(self.plugged)]
    }

    fn apply(&mut self, action: ActionId) {
        match self.names[action.idx()].as_str() {
            "turn_left" => self.heading -= 0.02,
            "turn_right" => self.heading += 0.02,
            "forward" => {
                // A slight drift to the right: the robot must correct its bearing on the way.
                self.heading += 0.0005;
                self.x += 0.05 * self.heading.cos();
                self.y += 0.05 * self.heading.sin();
            }
            _ => self.plugged = self.dist() <= 0.1 && self.bearing().abs() <= 0.05,
        }
    }

    fn is_instant(&self, action: ActionId) -> bool {
        self.names[action.idx()] == "plug"
    }

    /// The readings behind the abstraction, in sensor order: the monitor checks `dec dist` with them.
    fn readings(&self) -> Option<Vec<f64>> {
        Some(vec![self.bearing(), self.dist(), f64::from(u8::from(self.plugged))])
    }
}

/// Episodes for the learner: a random pose within 5 m of the charger.
struct Episodes<'m>(&'m Model);

impl Explorable for Episodes<'_> {
    fn episode(&self, _seed: u64, rng: &mut Rng, explore: &mut dyn FnMut(&mut dyn Plant, &mut Rng)) {
        let mut dock = Dock::new(
            self.0,
            rng.uniform(-5.0, 5.0),
            rng.uniform(-5.0, 5.0),
            rng.uniform(-3.1, 3.1),
        );
        explore(&mut dock, rng);
    }
}

fn main() {
    let model = check_text("dock.bnet", SPEC, &CheckOptions::default())
        .model
        .expect("the spec checks");
    let compiled = ranc::compile::compile(&model, &Default::default()).expect("the dock compiles");
    println!("verdict: {}", compiled.report.verdict.as_str());
    let mut rng = Rng::new(7);
    let mut successes = 0;
    let mut unpredicted = 0;
    for _ in 0..100 {
        let mut dock = Dock::new(
            &model,
            rng.uniform(-5.0, 5.0),
            rng.uniform(-5.0, 5.0),
            rng.uniform(-3.1, 3.1),
        );
        let run = exec::run(&model, &compiled.ran, &mut dock, 10_000, false);
        successes += u32::from(run.outcome == Outcome::Success);
        unpredicted += run.monitor.unpredicted.len();
    }
    println!("the compiled network docks from {successes} of 100 random poses; {unpredicted} unpredicted transitions");

    // Learning the motions from the robot itself.
    let to_learn = check_text("dock-learn.bnet", TO_LEARN, &CheckOptions::default())
        .model
        .expect("the spec checks");
    let opts = LearnOptions {
        samples: 4000,
        plant_name: "docking robot".into(),
        ..Default::default()
    };
    let s = session::learn_spec(&to_learn, TO_LEARN, &Episodes(&to_learn), &opts, &|_| {}).expect("learns");
    let gate = s.gate().map(|g| g.line()).unwrap_or_default();
    println!("learned {} actions; validation gate: {gate}", s.learned.len());
}
