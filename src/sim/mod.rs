//! The bundled rover simulator: a 2D world with rocks (some missing from
//! the orbital map), the rover of the paper's Fig. 2, an A* planner, and a
//! plant that binds the spec's sensors and actions by name. docs/simulator.md
//! describes it.

pub mod planner;
pub mod plant;
pub mod render;
pub mod world;

use crate::exec::{self, Outcome};
use crate::model::Model;
use crate::ran::Ran;
use plant::{Log, RoverPlant};
use serde::Serialize;
use world::World;

/// The tick budget of one run. Default 20 000.
pub const DEFAULT_MAX_TICKS: u64 = 20_000;

#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    pub outcome: Outcome,
    pub ticks: u64,
    pub distance: f64,
    pub collisions: u64,
    pub replans: u64,
    pub switches: u64,
    pub unpredicted: u64,
    pub unpredicted_by_action: std::collections::BTreeMap<String, u64>,
    /// The first unpredicted transition, as `action: from -> to` text.
    pub first_unpredicted: Option<String>,
}

pub struct SimRun {
    pub summary: Summary,
    pub run: exec::Run,
    pub log: Log,
}

/// Runs a network in a world.
pub fn simulate(model: &Model, ran: &Ran, world: &World, max_ticks: u64, keep_trace: bool) -> Result<SimRun, String> {
    let mut plant = RoverPlant::new(world, model)?;
    let run = exec::run(model, ran, &mut plant, max_ticks, keep_trace);
    let mut log = plant.log;
    // Colour the trajectory by the behaviour that fired at each tick.
    if keep_trace {
        for (i, t) in run.trace.iter().enumerate() {
            if let Some(p) = log.trajectory.get_mut(i + 1) {
                p.1 = t.behaviour;
            }
        }
    }
    let summary = Summary {
        outcome: run.outcome,
        ticks: run.ticks,
        distance: log.distance,
        collisions: log.collisions,
        replans: log.replans,
        switches: run.switches,
        unpredicted: run.monitor.unpredicted.len() as u64,
        unpredicted_by_action: run.monitor.per_action.clone(),
        first_unpredicted: run.monitor.unpredicted.first().map(|u| {
            format!(
                "{}: {} -> {}",
                u.action,
                model.state_text(u.from),
                model.state_text(u.to)
            )
        }),
    };
    Ok(SimRun { summary, run, log })
}
