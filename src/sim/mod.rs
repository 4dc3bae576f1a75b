//! The bundled rover simulator: a 2D world with rocks (some missing from
//! the orbital map), the rover of the paper's Fig. 2, an A* planner, and a
//! plant that binds the spec's sensors and actions by name. docs/simulator.md
//! describes it. Everything that names a rover sensor or action lives in
//! this module.

pub mod explore;
pub mod fault;
pub mod planner;
pub mod plant;
pub mod render;
pub mod world;

use crate::exec::{self, Outcome, Supervisor};
use crate::model::Model;
use crate::ran::Ran;
use plant::{Log, RoverPlant};
use serde::Serialize;
use std::collections::BTreeMap;
use world::World;

pub use explore::RoverExplorer;
pub use plant::DESIGNER_ACTIONS;

/// The tick budget of one run. Default 20 000.
pub const DEFAULT_MAX_TICKS: u64 = 20_000;

/// Why the simulator cannot run: the spec does not fit the rover, or a
/// world file is wrong.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error("the rover simulator has no sensor `{name}`; it has: {known}")]
    NoSensor { name: String, known: String },
    #[error("sensor `{name}` is `{found}` in the spec, but the simulator reads it as `{want}`")]
    SensorType {
        name: String,
        found: String,
        want: &'static str,
    },
    #[error("the rover simulator has no action `{name}`; it has: {known}")]
    NoAction { name: String, known: String },
    /// The world file is not valid TOML of the world format.
    #[error("{0}")]
    WorldFile(String),
    /// The world makes no sense (see [`World::validate`]).
    #[error("{0}")]
    World(String),
}

#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    pub outcome: Outcome,
    pub ticks: u64,
    pub distance: f64,
    pub collisions: u64,
    pub replans: u64,
    pub switches: u64,
    pub unpredicted: u64,
    pub unpredicted_by_action: BTreeMap<String, u64>,
    /// The first unpredicted transition, as `action: from -> to` text.
    pub first_unpredicted: Option<String>,
    /// Interventions of the supervisor (adaptations) during the run.
    pub adaptations: u64,
    /// Why the rover stopped, when the supervisor stopped it.
    pub gave_up: Option<String>,
    /// Transitions whose magnitude claims the readings could check, and of them those no
    /// predicting rule's claims fit; per rule.
    pub magnitude_checked: u64,
    pub magnitude_contradictions: u64,
    pub magnitude_per_rule: BTreeMap<String, u64>,
}

impl Summary {
    /// A run's summary; `(distance, collisions, replans)` are the rover's (zeros for a plant that
    /// has none).
    pub fn of_run(model: &Model, run: &exec::Run, (distance, collisions, replans): (f64, u64, u64)) -> Summary {
        Summary {
            outcome: run.outcome,
            ticks: run.ticks,
            distance,
            collisions,
            replans,
            switches: run.switches,
            unpredicted: run.monitor.unpredicted.len() as u64,
            unpredicted_by_action: run.monitor.per_action.clone(),
            adaptations: run.interventions.len() as u64,
            gave_up: run.stopped.clone(),
            magnitude_checked: run.monitor.magnitude_checked,
            magnitude_contradictions: run.monitor.magnitude_contradictions,
            magnitude_per_rule: run.monitor.magnitude_per_rule.clone(),
            first_unpredicted: run.monitor.unpredicted.first().map(|u| {
                format!(
                    "{}: {} -> {}",
                    u.action,
                    model.state_text(u.from),
                    model.state_text(u.to)
                )
            }),
        }
    }
}

pub struct SimRun {
    pub summary: Summary,
    pub run: exec::Run,
    pub log: Log,
}

/// How to run: the tick budget, a fault to inject.
#[derive(Clone, Debug, Default)]
pub struct SimOptions {
    pub max_ticks: u64,
    pub keep_trace: bool,
    pub fault: Option<plant::Fault>,
    /// Faults described as data (`--fault-file`), beside `fault`.
    pub faults: Vec<fault::FaultSpec>,
}

/// Runs a network in a world.
pub fn simulate(model: &Model, ran: &Ran, world: &World, max_ticks: u64, keep_trace: bool) -> Result<SimRun, SimError> {
    let opts = SimOptions {
        max_ticks,
        keep_trace,
        ..Default::default()
    };
    simulate_with(model, ran, world, &opts, None)
}

/// Runs a network in a world, with a fault as asked, under a supervisor
/// (adaptation) when one is given.
pub fn simulate_with(
    model: &Model,
    ran: &Ran,
    world: &World,
    opts: &SimOptions,
    supervisor: Option<&mut dyn Supervisor>,
) -> Result<SimRun, SimError> {
    let mut plant = RoverPlant::new(world, model)?;
    let mut faults: Vec<fault::FaultSpec> = opts.fault.map(plant::builtin_faults).unwrap_or_default();
    faults.extend(opts.faults.iter().cloned());
    plant.set_faults(&faults);
    let run = exec::run_supervised(model, ran, &mut plant, opts.max_ticks, opts.keep_trace, supervisor).run;
    let mut log = plant.log;
    for &t in &run.interventions {
        if let Some(p) = log.trajectory.get(t as usize) {
            log.adapted.push(p.0);
        }
    }
    // Colour the trajectory by the behaviour that fired at each tick.
    if opts.keep_trace {
        for (i, t) in run.trace.iter().enumerate() {
            if let Some(p) = log.trajectory.get_mut(i + 1) {
                p.1 = t.behaviour;
            }
        }
    }
    let summary = Summary::of_run(model, &run, (log.distance, log.collisions, log.replans));
    Ok(SimRun { summary, run, log })
}

/// The statistics of many runs.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Batch {
    pub runs: u64,
    pub successes: u64,
    pub success_rate: f64,
    pub timeouts: u64,
    pub stuck: u64,
    /// Runs ended by the livelock alarm.
    pub livelocks: u64,
    pub magnitude_checked: u64,
    pub magnitude_contradictions: u64,
    pub magnitude_per_rule: BTreeMap<String, u64>,
    /// Ticks of the successful runs: mean and median.
    pub mean_ticks: f64,
    pub median_ticks: u64,
    pub collisions_per_run: f64,
    pub unpredicted: u64,
    pub unpredicted_by_action: BTreeMap<String, u64>,
    pub gave_up: u64,
    pub adapted_runs: u64,
    pub adaptations: u64,
    /// The first unpredicted transition of the first runs that had one
    /// (at most 3).
    #[serde(skip)]
    pub examples: Vec<String>,
    /// Why the first stopped runs stopped (at most 3).
    #[serde(skip)]
    pub gave_up_reasons: Vec<String>,
}

impl Batch {
    /// The statistics of these runs, in run order.
    pub fn of(results: &[Summary]) -> Batch {
        let n = results.len() as u64;
        let count = |o: Outcome| results.iter().filter(|r| r.outcome == o).count() as u64;
        let successes = count(Outcome::Success);
        let mut ticks: Vec<u64> = results
            .iter()
            .filter(|r| r.outcome == Outcome::Success)
            .map(|r| r.ticks)
            .collect();
        ticks.sort_unstable();
        let mean_ticks = if ticks.is_empty() {
            0.0
        } else {
            ticks.iter().sum::<u64>() as f64 / ticks.len() as f64
        };
        let mut unpredicted_by_action = BTreeMap::new();
        let mut magnitude_per_rule = BTreeMap::new();
        for r in results {
            for (a, k) in &r.unpredicted_by_action {
                *unpredicted_by_action.entry(a.clone()).or_insert(0) += k;
            }
            for (a, k) in &r.magnitude_per_rule {
                *magnitude_per_rule.entry(a.clone()).or_insert(0) += k;
            }
        }
        Batch {
            runs: n,
            successes,
            success_rate: successes as f64 / n.max(1) as f64,
            timeouts: count(Outcome::Timeout),
            stuck: count(Outcome::Stuck),
            livelocks: count(Outcome::Livelock),
            magnitude_checked: results.iter().map(|r| r.magnitude_checked).sum(),
            magnitude_contradictions: results.iter().map(|r| r.magnitude_contradictions).sum(),
            magnitude_per_rule,
            mean_ticks,
            median_ticks: ticks.get(ticks.len() / 2).copied().unwrap_or(0),
            collisions_per_run: results.iter().map(|r| r.collisions).sum::<u64>() as f64 / n.max(1) as f64,
            unpredicted: results.iter().map(|r| r.unpredicted).sum(),
            unpredicted_by_action,
            gave_up: count(Outcome::GaveUp),
            adapted_runs: results.iter().filter(|r| r.adaptations > 0).count() as u64,
            adaptations: results.iter().map(|r| r.adaptations).sum(),
            examples: results
                .iter()
                .filter_map(|r| r.first_unpredicted.clone())
                .take(3)
                .collect(),
            gave_up_reasons: results.iter().filter_map(|r| r.gave_up.clone()).take(3).collect(),
        }
    }
}

/// A supervisor for one run of a batch, made afresh from the run's seed.
pub type SupervisorFactory<'a> = dyn Fn(u64) -> Option<Box<dyn Supervisor>> + Sync + 'a;

/// Runs generated worlds `seed`, `seed + 1`, ... in parallel; results in
/// seed order, so they do not depend on the thread count. `progress` is
/// called with the number of runs done.
pub fn run_batch(
    model: &Model,
    ran: &Ran,
    seed: u64,
    n_runs: u64,
    opts: &SimOptions,
    supervisor: &SupervisorFactory<'_>,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Vec<Summary>, SimError> {
    use rayon::prelude::*;
    use std::sync::atomic::{AtomicU64, Ordering};
    plant::bind(model)?;
    let done = AtomicU64::new(0);
    let results = (0..n_runs)
        .into_par_iter()
        .map(|i| {
            let world = World::generate(seed + i, &Default::default());
            let mut sup = supervisor(seed + i);
            let r = simulate_with(
                model,
                ran,
                &world,
                opts,
                sup.as_mut().map(|b| b.as_mut() as &mut dyn Supervisor),
            )
            .expect("bound above");
            progress(done.fetch_add(1, Ordering::Relaxed) + 1);
            r.summary
        })
        .collect();
    Ok(results)
}
