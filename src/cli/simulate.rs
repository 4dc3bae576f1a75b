//! `ranc simulate`: one run with its picture and trace, or many runs with
//! their statistics, optionally under faults and adaptation.

use super::common::{check_outputs, load_model, load_ran, progress, read_file, write_file, EXIT_FAIL, EXIT_INPUT};
use ranc::adapt::{AdaptOptions, Adapter};
use ranc::exec::{Outcome, Supervisor};
use ranc::model::Model;
use ranc::ran::Ran;
use ranc::sim::{self, world::GenParams, world::World, Batch, SimOptions};
use ranc::spec;

/// What the network runs against.
#[derive(Clone, Copy, clap::ValueEnum, PartialEq, Eq, Debug)]
pub enum PlantKind {
    /// The bundled rover simulator (the spec must use the rover's sensors and actions).
    Rover,
    /// A plant that follows a spec itself (SPEC, or --plant-spec FILE): each tick the running
    /// action moves to one of the successors its rules predict, drawn at random (seeded, uniform).
    Spec,
}

#[derive(clap::Args)]
pub struct SimArgs {
    /// The spec (a .bnet file).
    spec: String,
    /// What to run against: the rover simulator, or a plant that follows the spec.
    #[arg(long, value_enum, default_value = "rover")]
    plant: PlantKind,
    /// With --plant spec: the spec the plant follows (same sensors, in the same order, and every
    /// action of SPEC with rules); default SPEC itself.
    #[arg(long, value_name = "FILE", requires = "plant")]
    plant_spec: Option<String>,
    /// The network to run (default: compile the spec).
    #[arg(long, value_name = "RAN")]
    ran: Option<String>,
    /// A world file (TOML).
    #[arg(long, value_name = "FILE", conflicts_with = "seed")]
    world: Option<String>,
    /// Generate the world from this seed (default 1).
    #[arg(long)]
    seed: Option<u64>,
    /// Write a picture of the run.
    #[arg(long, value_name = "FILE")]
    svg: Option<String>,
    /// Write the run tick by tick as JSON lines.
    #[arg(long, value_name = "FILE")]
    trace: Option<String>,
    /// Run this many generated worlds (seeds SEED, SEED+1, ...) in parallel.
    /// 1 to 1 000 000.
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=1_000_000))]
    runs: Option<u64>,
    /// The network without the behaviours of the designer's actions
    /// (write_obstacle and plan_path).
    #[arg(long)]
    baseline: bool,
    /// The tick budget of one run (1 to 10^8).
    #[arg(long, default_value_t = ranc::sim::DEFAULT_MAX_TICKS, value_parser = clap::value_parser!(u64).range(1..=100_000_000))]
    max_ticks: u64,
    /// Inject a fault from a tick on: reverse-turn, dead-touch, slow-drive or
    /// flaky-pickup, as `reverse-turn@300`.
    #[arg(long, value_name = "KIND@TICK")]
    fault: Option<ranc::sim::plant::Fault>,
    /// Inject the faults a TOML file describes, by what they change from a tick on (keys `tick`,
    /// `action` with `behaves_as`, `fails_with` or `speed`, `sensor` with `reads`; docs/adaptation.md).
    #[arg(long, value_name = "FILE")]
    fault_file: Option<String>,
    /// Adapt at run time: on repeated contradictions of an action, relearn
    /// it by local exploration, recompile, verify, and resume.
    #[arg(long)]
    adapt: bool,
    /// With --adapt: contradictions of one action that raise the alarm.
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u32).range(1..=1000))]
    alarm_after: u32,
    /// Print the summary as JSON.
    #[arg(long)]
    json: bool,
}

impl SimArgs {
    fn sim_options(&self, keep_trace: bool, faults: &[sim::fault::FaultSpec]) -> SimOptions {
        SimOptions {
            max_ticks: self.max_ticks,
            keep_trace,
            fault: self.fault,
            faults: faults.to_vec(),
        }
    }

    /// The adaptation supervisor of the run with this seed, with `--adapt`.
    fn adapt_options(&self, seed: u64) -> Option<AdaptOptions> {
        self.adapt.then(|| AdaptOptions {
            alarm_after: self.alarm_after.max(1),
            seed,
            designer_actions: sim::DESIGNER_ACTIONS.iter().map(|s| s.to_string()).collect(),
            ..Default::default()
        })
    }
}

pub fn run(args: &SimArgs) -> u8 {
    let inputs: Vec<&str> = [Some(args.spec.as_str()), args.ran.as_deref(), args.world.as_deref()]
        .into_iter()
        .flatten()
        .collect();
    let outputs = [("--trace", args.trace.as_deref()), ("--svg", args.svg.as_deref())];
    if let Err(c) = check_outputs(&inputs, &outputs) {
        return c;
    }
    let faults = match read_faults(args, sim::plant::parse_fault_file) {
        Ok(f) => f,
        Err(c) => return c,
    };
    let model = match load_model(&args.spec, spec::DEFAULT_MAX_STATES) {
        Ok(m) => m,
        Err(c) => return c,
    };
    if args.plant == PlantKind::Spec {
        return simulate_spec_plant(&model, args);
    }
    if args.plant_spec.is_some() {
        eprintln!("error: --plant-spec is for --plant spec");
        return EXIT_INPUT;
    }
    if let Err(e) = sim::plant::bind(&model) {
        eprintln!("error: {e}");
        eprintln!(
            "hint: the rover simulator runs only specs with the rover's sensors and actions; run any spec against a plant that follows it with `--plant spec`"
        );
        return EXIT_INPUT;
    }
    let mut ran = match &args.ran {
        Some(p) => match load_ran(&model, p) {
            Ok(r) => r,
            Err(c) => return c,
        },
        None => match ranc::compile::compile(&model, &Default::default()) {
            Ok(c) => c.ran,
            Err(_) => {
                eprintln!(
                    "error: the spec does not compile; run `ranc compile {}` for the reason",
                    args.spec
                );
                return EXIT_FAIL;
            }
        },
    };
    if args.baseline {
        ran.behaviours
            .retain(|b| !sim::DESIGNER_ACTIONS.contains(&model.action(b.action).name.as_str()));
    }
    let seed = args.seed.unwrap_or(1);
    if let Some(n) = args.runs {
        if args.world.is_some() || args.svg.is_some() || args.trace.is_some() {
            eprintln!("error: --runs takes generated worlds and writes no picture or trace");
            return EXIT_INPUT;
        }
        return simulate_many(&model, &ran, seed, n, args, &faults);
    }
    let world = match &args.world {
        Some(p) => {
            let text = match read_file(p) {
                Ok(t) => t,
                Err(c) => return c,
            };
            match World::from_toml(&text) {
                Ok(w) => w,
                Err(e) => {
                    eprintln!("error: `{p}`: {e}");
                    return EXIT_INPUT;
                }
            }
        }
        None => World::generate(seed, &GenParams::default()),
    };
    let mut adapter = args.adapt_options(seed).map(|o| Adapter::new(&o));
    let supervisor = adapter.as_mut().map(|a| a as &mut dyn Supervisor);
    let r = match sim::simulate_with(&model, &ran, &world, &args.sim_options(true, &faults), supervisor) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: {e}");
            return EXIT_INPUT;
        }
    };
    let adaptations = adapter.map(|a| a.log).unwrap_or_default();
    print_run(&model, &ran, &r, &adaptations, args);
    if let Some(p) = &args.svg {
        let title = format!(
            "{} on {}",
            model.name,
            args.world.clone().unwrap_or(format!("seed {seed}"))
        );
        if let Err(c) = write_file(p, &sim::render::svg(&model, &ran, &world, &r.log, &title)) {
            return c;
        }
    }
    if let Some(p) = &args.trace {
        if let Err(c) = write_file(p, &trace_text(&model, &ran, &world, &r)) {
            return c;
        }
    }
    u8::from(r.summary.outcome != Outcome::Success)
}

/// The magnitude claims the readings checked and contradicted, with the rules most often wrong.
fn print_magnitudes(checked: u64, contradicted: u64, per_rule: &std::collections::BTreeMap<String, u64>) {
    if checked == 0 {
        return;
    }
    println!("magnitude claims (dec/inc/keep) checked against the readings: {checked} transitions, {contradicted} contradicted");
    let mut worst: Vec<(&String, &u64)> = per_rule.iter().collect();
    worst.sort_by(|a, b| b.1.cmp(a.1).then(a.0.cmp(b.0)));
    for (rule, k) in worst.into_iter().take(5) {
        println!("  {k} x {}", ranc::text::shorten(rule, 160));
    }
}

fn print_run(model: &Model, ran: &Ran, r: &sim::SimRun, adaptations: &[ranc::adapt::Adaptation], args: &SimArgs) {
    let s = &r.summary;
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({
                "summary": s, "monitor": r.run.monitor, "adaptations": adaptations, "gave_up": r.run.stopped,
            }))
            .expect("serializes")
        );
        return;
    }
    println!(
        "outcome: {}; ticks: {}; distance: {:.1} m; collisions: {}; re-plans: {}; behaviour switches: {}; unpredicted transitions: {}",
        s.outcome.as_str(), s.ticks, s.distance, s.collisions, s.replans, s.switches, s.unpredicted
    );
    print_magnitudes(s.magnitude_checked, s.magnitude_contradictions, &s.magnitude_per_rule);
    print_unpredicted(model, &r.run.monitor);
    print_livelock(model, ran, &r.run, adaptations);
    print_adaptations(adaptations, args);
    if let Some(why) = &r.run.stopped {
        println!("stopped: {why}");
    }
}

/// The loop a livelocked run came back on, step by step (the network's behaviours: not after an
/// adaptation replaced the network, whose behaviours the loop then names).
fn print_livelock(model: &Model, ran: &Ran, run: &ranc::exec::Run, adaptations: &[ranc::adapt::Adaptation]) {
    if run.livelock_loop.is_empty() || !adaptations.is_empty() {
        return;
    }
    println!(
        "livelock: the plant came back to the same readings on this loop of {}, and would go round it for ever:",
        ranc::text::count(run.livelock_loop.len() as u64, "step", "steps")
    );
    // One column per sensor, as the verifier's counterexamples.
    let mut rows: Vec<Vec<String>> = vec![std::iter::once("behaviour".to_string())
        .chain(model.sensors.iter().map(|s| s.name.clone()))
        .collect()];
    let mut digits = Vec::new();
    for &(state, b) in &run.livelock_loop {
        model.decode(state, &mut digits);
        rows.push(
            std::iter::once(ran.behaviours[b].name.clone())
                .chain(model.sensors.iter().zip(&digits).map(|(s, &v)| s.domain.label(v)))
                .collect(),
        );
    }
    print!("{}", ranc::text::table(&rows));
}

/// The first unpredicted transitions of a run (at most 5).
fn print_unpredicted(model: &Model, monitor: &ranc::exec::Monitor) {
    for u in monitor.unpredicted.iter().take(5) {
        println!(
            "  unpredicted at tick {}: {} from {} to {}",
            u.tick,
            u.action,
            model.state_text(u.from),
            model.state_text(u.to)
        );
    }
}

/// Each adaptation of a run: the alarm, the repair or relearning, the candidates ruled out, the
/// rules before and after.
fn print_adaptations(adaptations: &[ranc::adapt::Adaptation], args: &SimArgs) {
    for (k, a) in adaptations.iter().enumerate() {
        println!(
            "adaptation {} at tick {}: `{}` contradicted its rules {} times; last: {}",
            k + 1,
            a.tick,
            a.action,
            args.alarm_after.max(1),
            a.contradiction
        );
        let cpu = a
            .cpu_ms
            .map(|ms| format!("; {ms:.1} ms CPU in all"))
            .unwrap_or_default();
        match &a.repair {
            Some(repair) => {
                let probed = if a.exploration_ticks > 0 {
                    format!("; {} probing", ranc::text::count(a.exploration_ticks, "tick", "ticks"))
                } else {
                    String::new()
                };
                println!(
                    "  repaired, not relearned: {repair}; verified in {:.1} ms{probed}{cpu}; verdict: {}",
                    a.compile_ms,
                    a.outcome_text()
                );
            }
            None => println!(
                "  relearned from {} transitions ({} ticks exploring); recompiled in {:.0} ms{}{cpu}; verdict: {}",
                a.samples,
                a.exploration_ticks,
                a.compile_ms,
                if a.reused_network {
                    " (the old network still verifies: kept)"
                } else {
                    ""
                },
                a.outcome_text()
            ),
        }
        for r in &a.ruled_out {
            println!("  (not: {r})");
        }
        for r in &a.rules_before {
            println!("  - {r}");
        }
        for r in &a.rules_after {
            println!("  + {r}");
        }
    }
}

/// A state as an object of sensor values (as text: `-`, `0`, `+`, `true`, `3`).
fn state_values(model: &Model, state: u64) -> serde_json::Value {
    let mut digits = Vec::new();
    model.decode(state, &mut digits);
    serde_json::Value::Object(
        model
            .sensors
            .iter()
            .zip(&digits)
            .map(|(x, &v)| (x.name.clone(), serde_json::Value::String(x.domain.label(v))))
            .collect(),
    )
}

/// The run tick by tick as JSON lines.
fn trace_text(model: &Model, ran: &Ran, world: &World, r: &sim::SimRun) -> String {
    let mut text = String::new();
    for (i, t) in r.run.trace.iter().enumerate() {
        let pos = r.log.trajectory.get(i).map(|p| p.0).unwrap_or(world.start);
        let line = serde_json::json!({
            "tick": t.tick,
            "x": (pos.x * 1000.0).round() / 1000.0,
            "y": (pos.y * 1000.0).round() / 1000.0,
            "state": state_values(model, t.state),
            "behaviour": t.behaviour.map(|b| serde_json::json!({"index": b + 1, "name": ran.behaviours[b].name})),
        });
        text.push_str(&line.to_string());
        text.push('\n');
    }
    text
}

/// The faults of `--fault-file`, read with `parse` (which knows the plant's names); none without it.
fn read_faults(
    args: &SimArgs,
    parse: impl Fn(&str, &str) -> Result<Vec<sim::fault::FaultSpec>, String>,
) -> Result<Vec<sim::fault::FaultSpec>, u8> {
    let Some(p) = &args.fault_file else {
        return Ok(Vec::new());
    };
    let text = read_file(p)?;
    parse(p, &text).map_err(|e| {
        eprintln!("error: {e}");
        EXIT_INPUT
    })
}

/// The network: the one given, or the spec compiled.
fn network(model: &Model, args: &SimArgs) -> Result<Ran, u8> {
    match &args.ran {
        Some(p) => load_ran(model, p),
        None => ranc::compile::compile(model, &Default::default())
            .map(|c| c.ran)
            .map_err(|_| {
                eprintln!(
                    "error: the spec does not compile; run `ranc compile {}` for the reason",
                    args.spec
                );
                EXIT_FAIL
            }),
    }
}

/// `--plant spec`: runs on a plant that follows SPEC (or `--plant-spec`), one run or a batch.
fn simulate_spec_plant(model: &Model, args: &SimArgs) -> u8 {
    if args.world.is_some() || args.svg.is_some() || args.baseline || args.fault.is_some() {
        eprintln!("error: --world, --svg, --baseline and --fault are the rover simulator's; with --plant spec give faults in a --fault-file");
        return EXIT_INPUT;
    }
    let truth_owned;
    let truth = match &args.plant_spec {
        None => model,
        Some(p) => {
            truth_owned = match load_model(p, spec::DEFAULT_MAX_STATES) {
                Ok(m) => m,
                Err(c) => return c,
            };
            &truth_owned
        }
    };
    let sensors: Vec<&str> = truth.sensors.iter().map(|s| s.name.as_str()).collect();
    let actions: Vec<&str> = truth.actions.iter().map(|a| a.name.as_str()).collect();
    let faults = match read_faults(args, |p, text| sim::fault::parse(p, text, &sensors, &actions)) {
        Ok(f) => f,
        Err(c) => return c,
    };
    let binding = match ranc::spec_plant::Binding::new(model, truth, &faults) {
        Ok(b) => b,
        Err(e) => {
            eprintln!("error: {e}");
            if args.plant_spec.is_none() {
                eprintln!("hint: give the spec the plant should follow with --plant-spec FILE");
            }
            return EXIT_INPUT;
        }
    };
    let ran = match network(model, args) {
        Ok(r) => r,
        Err(c) => return c,
    };
    let starts = ranc::spec_plant::start_states(model, &ran);
    if starts.is_empty() {
        eprintln!("error: every state of the spec is a goal state: there is nothing to run");
        return EXIT_INPUT;
    }
    let seed = args.seed.unwrap_or(1);
    let runs = ranc::spec_plant::SpecRuns {
        model,
        ran: &ran,
        binding: &binding,
        starts: &starts,
        max_ticks: args.max_ticks,
    };
    let adapt = |run_seed: u64| {
        args.adapt.then(|| {
            Adapter::new(&AdaptOptions {
                alarm_after: args.alarm_after.max(1),
                seed: run_seed,
                ..Default::default()
            })
        })
    };
    let n = args.runs.unwrap_or(1);
    if args.runs.is_some() {
        if args.trace.is_some() {
            eprintln!("error: --runs writes no trace");
            return EXIT_INPUT;
        }
        use rayon::prelude::*;
        let bar = progress("runs", n);
        let done = std::sync::atomic::AtomicU64::new(0);
        let results: Vec<sim::Summary> = (0..n)
            .into_par_iter()
            .map(|i| {
                let mut adapter = adapt(seed + i);
                let sup = adapter.as_mut().map(|a| a as &mut dyn Supervisor);
                let run = runs.run(seed + i, false, sup);
                bar(done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1);
                ranc::spec_plant::summary(model, &run)
            })
            .collect();
        return print_batch(&Batch::of(&results), args, false);
    }
    let mut adapter = adapt(seed);
    let sup = adapter.as_mut().map(|a| a as &mut dyn Supervisor);
    let run = runs.run(seed, true, sup);
    let adaptations = adapter.map(|a| a.log).unwrap_or_default();
    let first = run.trace.first().map(|t| model.state_text(t.state)).unwrap_or_default();
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({
                "summary": ranc::spec_plant::summary(model, &run), "start": first,
                "monitor": run.monitor, "adaptations": adaptations, "gave_up": run.stopped,
            }))
            .expect("serializes")
        );
    } else {
        println!("plant: follows `{}` (seed {seed}); start: {first}", truth.name);
        println!(
            "outcome: {}; ticks: {}; behaviour switches: {}; unpredicted transitions: {}",
            run.outcome.as_str(),
            run.ticks,
            run.switches,
            run.monitor.unpredicted.len()
        );
        print_unpredicted(model, &run.monitor);
        print_livelock(model, &ran, &run, &adaptations);
        print_adaptations(&adaptations, args);
        if let Some(why) = &run.stopped {
            println!("stopped: {why}");
        }
    }
    if let Some(p) = &args.trace {
        let mut text = String::new();
        for t in &run.trace {
            let line = serde_json::json!({
                "tick": t.tick,
                "state": state_values(model, t.state),
                "behaviour": t.behaviour.map(|b| serde_json::json!({"index": b + 1, "name": ran.behaviours[b].name})),
            });
            text.push_str(&line.to_string());
            text.push('\n');
        }
        if let Err(c) = write_file(p, &text) {
            return c;
        }
    }
    u8::from(run.outcome != Outcome::Success)
}

fn simulate_many(model: &Model, ran: &Ran, seed: u64, n: u64, args: &SimArgs, faults: &[sim::fault::FaultSpec]) -> u8 {
    let factory = |run_seed: u64| {
        args.adapt_options(run_seed)
            .map(|o| Box::new(Adapter::new(&o)) as Box<dyn Supervisor>)
    };
    let results = match sim::run_batch(
        model,
        ran,
        seed,
        n,
        &args.sim_options(false, faults),
        &factory,
        &progress("runs", n),
    ) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: {e}");
            return EXIT_INPUT;
        }
    };
    print_batch(&Batch::of(&results), args, true)
}

/// A batch's statistics; `rover` adds the rover's collisions. Exit 1 when no run reached the goal.
fn print_batch(b: &Batch, args: &SimArgs, rover: bool) -> u8 {
    if args.json {
        println!("{}", serde_json::to_value(b).expect("serializes"));
        return u8::from(b.successes == 0);
    }
    let collisions = if rover {
        format!("; collisions per run: {:.2}", b.collisions_per_run)
    } else {
        String::new()
    };
    println!(
        "runs: {}; successes: {} ({:.1}%); timeouts: {}; stuck: {}; livelocks: {}; ticks (successful runs): mean {:.0}, median {}{collisions}; unpredicted transitions: {}",
        b.runs, b.successes, b.success_rate * 100.0, b.timeouts, b.stuck, b.livelocks, b.mean_ticks, b.median_ticks, b.unpredicted
    );
    print_magnitudes(b.magnitude_checked, b.magnitude_contradictions, &b.magnitude_per_rule);
    if args.adapt || b.gave_up > 0 {
        println!(
            "adaptations: {} in {}; gave up (no network any more): {}",
            b.adaptations,
            ranc::text::count(b.adapted_runs, "run", "runs"),
            b.gave_up
        );
        for why in &b.gave_up_reasons {
            println!("  e.g. {why}");
        }
    }
    if b.unpredicted > 0 {
        let parts: Vec<String> = b
            .unpredicted_by_action
            .iter()
            .map(|(a, k)| format!("{a}: {k}"))
            .collect();
        println!("unpredicted by action: {}", parts.join(", "));
        for e in &b.examples {
            println!("  e.g. {e}");
        }
    }
    // Like a single run: a negative answer when no run reaches the goal.
    u8::from(b.successes == 0)
}
