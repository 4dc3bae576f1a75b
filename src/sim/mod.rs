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
    /// Adaptations (relearn and recompile) during the run.
    pub adaptations: u64,
    /// Why the rover stopped, when adaptation found no network any more.
    pub gave_up: Option<String>,
}

pub struct SimRun {
    pub summary: Summary,
    pub run: exec::Run,
    pub log: Log,
    /// Adaptations, with `--adapt`.
    pub adaptations: Vec<crate::adapt::Adaptation>,
    /// Why the rover stopped, when adaptation found no network.
    pub gave_up: Option<String>,
}

/// How to run: the tick budget, a fault to inject, adaptation.
#[derive(Clone, Debug, Default)]
pub struct SimOptions {
    pub max_ticks: u64,
    pub keep_trace: bool,
    pub fault: Option<plant::Fault>,
    pub adapt: Option<crate::adapt::AdaptOptions>,
}

/// Runs a network in a world.
pub fn simulate(model: &Model, ran: &Ran, world: &World, max_ticks: u64, keep_trace: bool) -> Result<SimRun, String> {
    simulate_with(
        model,
        ran,
        world,
        &SimOptions {
            max_ticks,
            keep_trace,
            ..Default::default()
        },
    )
}

/// Runs a network in a world, with a fault and adaptation as asked.
pub fn simulate_with(model: &Model, ran: &Ran, world: &World, opts: &SimOptions) -> Result<SimRun, String> {
    let (max_ticks, keep_trace) = (opts.max_ticks, opts.keep_trace);
    let mut plant = RoverPlant::new(world, model)?;
    plant.fault = opts.fault;
    let (run, adaptations, gave_up) = match &opts.adapt {
        Some(a) => {
            let r = crate::adapt::run_adaptive(model, ran, &mut plant, max_ticks, a, keep_trace);
            (r.run, r.adaptations, r.gave_up)
        }
        None => (
            exec::run(model, ran, &mut plant, max_ticks, keep_trace),
            Vec::new(),
            None,
        ),
    };
    let mut log = plant.log;
    for a in &adaptations {
        if let Some(p) = log.trajectory.get(a.tick as usize) {
            log.adapted.push(p.0);
        }
    }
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
        adaptations: adaptations.len() as u64,
        gave_up: gave_up.clone(),
        first_unpredicted: run.monitor.unpredicted.first().map(|u| {
            format!(
                "{}: {} -> {}",
                u.action,
                model.state_text(u.from),
                model.state_text(u.to)
            )
        }),
    };
    Ok(SimRun {
        summary,
        run,
        log,
        adaptations,
        gave_up,
    })
}
