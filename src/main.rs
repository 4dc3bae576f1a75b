//! The `ranc` command line: a thin layer over the library.

use clap::{Parser, Subcommand, ValueEnum};
use ranc::diag::{self, Diagnostic, Source};
use ranc::model::Model;
use ranc::spec::{self, CheckOptions};
use ranc::verify::{self, cert, render, Verdict, VerifyOptions};
use std::io::IsTerminal;
use std::process::ExitCode;
use std::time::Duration;

#[derive(Parser)]
#[command(
    name = "ranc",
    version,
    about = "Compile robot behaviour rules into a verified reflex action network"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, ValueEnum, PartialEq, Eq)]
enum Format {
    Human,
    Json,
}

#[derive(Clone, Copy, ValueEnum, PartialEq, Eq)]
enum Require {
    Strong,
    Fair,
}

#[derive(Subcommand)]
enum Command {
    /// Parse and check spec files; report every error and warning.
    Check {
        #[arg(required = true)]
        files: Vec<String>,
        /// How to print diagnostics.
        #[arg(long, value_enum, default_value = "human")]
        format: Format,
        /// Write the checked model as JSON (one spec only).
        #[arg(long, value_name = "FILE")]
        emit_model: Option<String>,
        /// The largest state space (valuations) to build; at most 2^32.
        #[arg(long, default_value_t = spec::DEFAULT_MAX_STATES)]
        max_states: u64,
    },
    /// Print a spec in canonical form.
    Fmt {
        file: String,
        /// Rewrite the file in place (left untouched when it has errors).
        #[arg(long)]
        write: bool,
        /// Exit with 1 when the file is not in canonical form.
        #[arg(long, conflicts_with = "write")]
        check: bool,
    },
    /// Verify a network against a spec over every abstract state.
    Verify {
        spec: String,
        ran: String,
        /// Write the certificate (a rank per state) as JSON.
        #[arg(long, value_name = "FILE")]
        certificate: Option<String>,
        /// The verdict needed to pass: `strong` fails a fair network.
        #[arg(long, value_enum, default_value = "fair")]
        require: Require,
        /// One counterexample per failing region, not just the shortest.
        #[arg(long)]
        all: bool,
        /// Print the report as JSON.
        #[arg(long)]
        json: bool,
        #[arg(long, default_value_t = spec::DEFAULT_MAX_STATES)]
        max_states: u64,
        /// Stop after this many seconds, with the stop reason.
        #[arg(long, value_name = "SECONDS")]
        timeout: Option<f64>,
    },
    /// Compile a spec into the best network, and verify it.
    Compile(CompileArgs),
    /// Run a network in the bundled rover simulator (compiling the spec when
    /// no network is given).
    Simulate(SimArgs),
    /// Learn the rules of every action declared without rules, by exploring
    /// the bundled rover simulator, and write the completed spec.
    Learn(LearnArgs),
    /// Re-check a certificate written by `ranc verify --certificate`.
    CheckCert { spec: String, ran: String, cert: String },
    /// Write a generated spec (and, for the chain family, its network).
    Gen {
        #[command(subcommand)]
        family: GenFamily,
    },
}

#[derive(Clone, Copy, ValueEnum)]
enum ChainVariant {
    Strong,
    Fair,
    Stuck,
}

#[derive(Subcommand)]
enum GenFamily {
    /// N bool sensors, N actions: 2^N states; writes chainN.bnet and chainN.ran.json.
    Chain {
        n: usize,
        #[arg(long, value_enum, default_value = "strong")]
        variant: ChainVariant,
        #[arg(long, default_value = ".")]
        out_dir: String,
    },
    /// A random small spec from a seed, printed to standard output.
    Random { seed: u64 },
    /// A generated rover world (TOML), printed to standard output.
    World { seed: u64 },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let code = match cli.command {
        Command::Check {
            files,
            format,
            emit_model,
            max_states,
        } => cmd_check(&files, format, emit_model.as_deref(), max_states),
        Command::Fmt { file, write, check } => cmd_fmt(&file, write, check),
        Command::Verify {
            spec,
            ran,
            certificate,
            require,
            all,
            json,
            max_states,
            timeout,
        } => cmd_verify(
            &spec,
            &ran,
            certificate.as_deref(),
            require,
            all,
            json,
            max_states,
            timeout,
        ),
        Command::CheckCert { spec, ran, cert } => cmd_check_cert(&spec, &ran, &cert),
        Command::Gen { family } => cmd_gen(family),
        Command::Simulate(args) => cmd_simulate(&args),
        Command::Compile(args) => cmd_compile(&args),
        Command::Learn(args) => cmd_learn(&args),
    };
    ExitCode::from(code)
}

fn color() -> bool {
    std::io::stderr().is_terminal()
}

fn print_diags(src: &Source, diags: &[Diagnostic], format: Format) {
    match format {
        Format::Human => diag::print_stderr(src, diags, color()),
        Format::Json => print!("{}", diag::render_json(src, diags)),
    }
}

/// Loads and checks a spec, printing diagnostics; `Err(exit code)` on failure.
fn load_model(path: &str, max_states: u64) -> Result<Model, u8> {
    let (source, diags) = spec::read_source(path).map_err(|e| {
        eprintln!("error: {e}");
        2u8
    })?;
    let checked = spec::check_source(source, diags, &CheckOptions { max_states });
    let errors: Vec<Diagnostic> = checked.diags.iter().filter(|d| d.is_error()).cloned().collect();
    if !errors.is_empty() {
        diag::print_stderr(&checked.source, &errors, color());
        eprintln!("error: `{path}` has errors; run `ranc check {path}` for all diagnostics");
        return Err(2);
    }
    checked.model.ok_or(2)
}

fn cmd_check(files: &[String], format: Format, emit_model: Option<&str>, max_states: u64) -> u8 {
    if emit_model.is_some() && files.len() != 1 {
        eprintln!("error: --emit-model takes exactly one spec file");
        return 2;
    }
    let mut worst = 0u8;
    for path in files {
        let (source, diags) = match spec::read_source(path) {
            Ok(x) => x,
            Err(e) => {
                eprintln!("error: {e}");
                worst = 2;
                continue;
            }
        };
        let checked = spec::check_source(source, diags, &CheckOptions { max_states });
        print_diags(&checked.source, &checked.diags, format);
        if checked.has_errors() {
            worst = worst.max(1);
            continue;
        }
        if let Some(model) = &checked.model {
            if format == Format::Human {
                let n_states = model.space_set().count();
                let n_rules: usize = model.actions.iter().map(|a| a.rules.len()).sum();
                let warnings = checked.diags.len();
                println!(
                    "{path}: ok: spec `{}`, {} sensors, {} states ({} valuations), {} actions, {} rules{}",
                    model.name,
                    model.sensors.len(),
                    n_states,
                    model.n_valuations,
                    model.actions.len(),
                    n_rules,
                    if warnings > 0 {
                        format!(", {warnings} warnings")
                    } else {
                        String::new()
                    }
                );
            }
            if let Some(out) = emit_model {
                let json = serde_json::to_string_pretty(model).expect("model serializes");
                if let Err(e) = std::fs::write(out, json + "\n") {
                    eprintln!("error: cannot write `{out}`: {e}");
                    return 2;
                }
            }
        }
    }
    worst
}

fn cmd_fmt(path: &str, write: bool, check: bool) -> u8 {
    let (source, diags) = match spec::read_source(path) {
        Ok(x) => x,
        Err(e) => {
            eprintln!("error: {e}");
            return 2;
        }
    };
    if !diags.is_empty() {
        diag::print_stderr(&source, &diags, color());
        return 1;
    }
    match spec::format_text(&source.text) {
        Err(diags) => {
            diag::print_stderr(&source, &diags, color());
            eprintln!("error: `{path}` has syntax errors; it was not formatted");
            1
        }
        Ok(text) => {
            if check {
                if text == source.text {
                    0
                } else {
                    eprintln!("`{path}` is not in canonical form (run `ranc fmt --write {path}`)");
                    1
                }
            } else if write {
                if text == source.text {
                    return 0;
                }
                // Write beside the file, then rename, so that a failure
                // midway never leaves the user's spec half written.
                let tmp = format!("{path}.ranc-fmt.tmp");
                match std::fs::write(&tmp, &text).and_then(|_| std::fs::rename(&tmp, path)) {
                    Ok(()) => 0,
                    Err(e) => {
                        let _ = std::fs::remove_file(&tmp);
                        eprintln!("error: cannot write `{path}`: {e}");
                        2
                    }
                }
            } else {
                print!("{text}");
                0
            }
        }
    }
}

fn load_ran(model: &Model, path: &str) -> Result<ranc::ran::Ran, u8> {
    let text = std::fs::read_to_string(path).map_err(|e| {
        eprintln!("error: cannot read `{path}`: {e}");
        2u8
    })?;
    let src = Source::new(path, text);
    ranc::ran::load(model, &src).map_err(|diags| {
        diag::print_stderr(&src, &diags, color());
        2u8
    })
}

#[allow(clippy::too_many_arguments)]
fn cmd_verify(
    spec_path: &str,
    ran_path: &str,
    certificate: Option<&str>,
    require: Require,
    all: bool,
    json: bool,
    max_states: u64,
    timeout: Option<f64>,
) -> u8 {
    let model = match load_model(spec_path, max_states) {
        Ok(m) => m,
        Err(c) => return c,
    };
    let ran = match load_ran(&model, ran_path) {
        Ok(r) => r,
        Err(c) => return c,
    };
    let time_limit = match timeout {
        Some(t) if !(t.is_finite() && t > 0.0) => {
            eprintln!("error: --timeout must be a positive number of seconds");
            return 2;
        }
        Some(t) => Some(Duration::from_secs_f64(t)),
        None => None,
    };
    let opts = VerifyOptions {
        max_states,
        time_limit,
        max_counterexamples: if all { 64 } else { 1 },
    };
    let report = match verify::verify(&model, &ran, &opts) {
        Ok(r) => r,
        Err(stop) => {
            if json {
                println!("{}", serde_json::json!({ "verdict": null, "stopped": stop }));
            }
            eprintln!("stopped without a verdict: {stop}");
            return 3;
        }
    };
    let pass = match require {
        Require::Fair => report.verdict.is_pass(),
        Require::Strong => report.verdict == Verdict::Strong,
    };
    if json {
        println!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({ "pass": pass, "report": report }))
                .expect("report serializes")
        );
    } else {
        print!("{}", render::summary(&model, &report));
        let show = !pass || all;
        if show {
            for (i, c) in report.counterexamples.iter().enumerate() {
                print!("{}", render::counterexample(&model, &ran, i + 1, c));
            }
        }
        if !pass && report.verdict == Verdict::Fair {
            println!("fail: --require strong, and the network is only fair");
        }
    }
    if let Some(path) = certificate {
        match cert::Certificate::from_report(&model, &ran, &report) {
            Some(c) => {
                let text = serde_json::to_string(&c).expect("certificate serializes");
                if let Err(e) = std::fs::write(path, text + "\n") {
                    eprintln!("error: cannot write `{path}`: {e}");
                    return 2;
                }
                if !json {
                    println!("certificate written to {path}");
                }
            }
            None => eprintln!("no certificate: the network fails"),
        }
    }
    if pass {
        0
    } else {
        1
    }
}

fn cmd_check_cert(spec_path: &str, ran_path: &str, cert_path: &str) -> u8 {
    let model = match load_model(spec_path, spec::HARD_MAX_STATES) {
        Ok(m) => m,
        Err(c) => return c,
    };
    let ran = match load_ran(&model, ran_path) {
        Ok(r) => r,
        Err(c) => return c,
    };
    let text = match std::fs::read_to_string(cert_path) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("error: cannot read `{cert_path}`: {e}");
            return 2;
        }
    };
    let c: cert::Certificate = match serde_json::from_str(&text) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("error: `{cert_path}` is not a certificate: {e}");
            return 2;
        }
    };
    match cert::check(&model, &ran, &c) {
        Ok(v) => {
            println!(
                "certificate accepted: the network is {v} ({} valuations checked)",
                model.n_valuations
            );
            0
        }
        Err(r) => {
            println!("certificate rejected: {r}");
            1
        }
    }
}

fn cmd_gen(family: GenFamily) -> u8 {
    match family {
        GenFamily::Chain { n, variant, out_dir } => {
            if !(2..=32).contains(&n) {
                eprintln!("error: the chain family takes 2 to 32 sensors");
                return 2;
            }
            let v = match variant {
                ChainVariant::Strong => ranc::gen::Chain::Strong,
                ChainVariant::Fair => ranc::gen::Chain::Fair,
                ChainVariant::Stuck => ranc::gen::Chain::Stuck,
            };
            let (spec, ran) = ranc::gen::chain(n, v);
            let dir = std::path::Path::new(&out_dir);
            for (name, text) in [(format!("chain{n}.bnet"), spec), (format!("chain{n}.ran.json"), ran)] {
                let path = dir.join(&name);
                if path.exists() {
                    eprintln!("error: `{}` exists; not overwriting it", path.display());
                    return 2;
                }
                if let Err(e) = std::fs::write(&path, text) {
                    eprintln!("error: cannot write `{}`: {e}", path.display());
                    return 2;
                }
                println!("wrote {}", path.display());
            }
            0
        }
        GenFamily::World { seed } => {
            print!(
                "{}",
                ranc::sim::world::World::generate(seed, &Default::default()).to_toml()
            );
            0
        }
        GenFamily::Random { seed } => {
            print!("{}", ranc::gen::random_spec(seed, ranc::gen::RandomSize::default()));
            0
        }
    }
}

#[derive(clap::Args)]
struct CompileArgs {
    spec: String,
    /// Write the network as a RAN file.
    #[arg(short = 'o', long = "output", value_name = "FILE")]
    output: Option<String>,
    /// Write the network as Graphviz.
    #[arg(long, value_name = "FILE")]
    dot: Option<String>,
    /// Write the verifier's certificate.
    #[arg(long, value_name = "FILE")]
    certificate: Option<String>,
    /// Print search statistics: nodes, pruning, LP solves, time per phase.
    #[arg(long)]
    stats: bool,
    /// Turn the covering bounds off (same optimum, more nodes).
    #[arg(long)]
    no_bound: bool,
    /// Literals in a stimulus at most (0 to 6).
    #[arg(long, default_value_t = 2)]
    max_literals: usize,
    /// Stop the search after this many nodes.
    #[arg(long, default_value_t = 200_000)]
    max_nodes: u64,
    /// Node budget of the second phase (the search for the best network
    /// with more steps than the optimum, when no optimal one exists).
    #[arg(long, default_value_t = 20_000)]
    max_second_phase_nodes: u64,
    /// Stop the search after this many seconds.
    #[arg(long, value_name = "SECONDS")]
    timeout: Option<f64>,
    /// Print the result as JSON.
    #[arg(long)]
    json: bool,
    /// When no network can work from some states, compile one for the
    /// others; the RAN file records its domain.
    #[arg(long)]
    partial: bool,
    #[arg(long, default_value_t = spec::DEFAULT_MAX_STATES)]
    max_states: u64,
}

fn write_file(path: &str, text: &str) -> Result<(), u8> {
    std::fs::write(path, text).map_err(|e| {
        eprintln!("error: cannot write `{path}`: {e}");
        2u8
    })
}

fn cmd_compile(args: &CompileArgs) -> u8 {
    let spec_path = args.spec.as_str();
    use ranc::compile::{self, CompileOptions, Failure, Optimality};
    let model = match load_model(spec_path, args.max_states) {
        Ok(m) => m,
        Err(c) => return c,
    };
    if args.max_literals > 6 {
        eprintln!("error: --max-literals takes 0 to 6");
        return 2;
    }
    let time_limit = match args.timeout {
        Some(t) if !(t.is_finite() && t > 0.0) => {
            eprintln!("error: --timeout must be a positive number of seconds");
            return 2;
        }
        Some(t) => Some(Duration::from_secs_f64(t)),
        None => None,
    };
    let opts = CompileOptions {
        max_literals: args.max_literals,
        search: ranc::compile::search::SearchOptions {
            use_bound: !args.no_bound,
            max_nodes: args.max_nodes.max(1),
            max_second_phase_nodes: args.max_second_phase_nodes.max(1),
            time_limit,
            ..Default::default()
        },
        partial: args.partial,
        ..Default::default()
    };
    let result = compile::compile(&model, &opts);
    let c = match result {
        Ok(c) => c,
        Err(f) => {
            let (msg, lines): (String, Vec<String>) = match f {
                Failure::NoPolicy { n_states, region } => (
                    format!("no network exists: from {n_states} states no policy over these actions keeps the goal reachable"),
                    region
                        .into_iter()
                        .map(|r| format!("  from: {r}"))
                        .chain(std::iter::once("  help: --partial compiles a network for the other states".to_string()))
                        .collect(),
                ),
                Failure::NoNetworkInSpace { uncovered, detail } => (
                    format!("no network found in the search space: {detail}"),
                    uncovered
                        .into_iter()
                        .map(|r| format!("  no candidate handles: {r}"))
                        .chain(std::iter::once(
                            "  help: allow longer stimuli with --max-literals".to_string(),
                        ))
                        .collect(),
                ),
                Failure::Stopped { reason, lower_bound } => (
                    format!("stopped by the {reason:?} before any network was found (at least {lower_bound} behaviours are needed)"),
                    vec!["  help: raise --max-nodes or --timeout".to_string()],
                ),
                Failure::Verify(stop) => (format!("the verifier stopped: {stop}"), vec![]),
                Failure::Unsupported(m) => (m, vec![]),
            };
            if args.json {
                println!(
                    "{}",
                    serde_json::json!({ "compiled": false, "error": msg, "detail": lines })
                );
            } else {
                println!("{msg}");
                for l in lines {
                    println!("{l}");
                }
            }
            return 1;
        }
    };
    let verdict = c.report.verdict;
    let file = c.ran.to_file(&model);
    let ran_text = serde_json::to_string_pretty(&file).expect("RAN serializes") + "\n";
    if args.json {
        let j = serde_json::json!({
            "compiled": true,
            "class": compile::class_name(c.class),
            "optimality": c.optimality,
            "optimal_steps": c.optimal_steps,
            "steps": c.steps,
            "behaviours": c.n_behaviours,
            "literals": c.n_literals,
            "verdict": verdict,
            "network": file,
            "stats": c.stats,
        });
        println!("{}", serde_json::to_string_pretty(&j).expect("serializes"));
    } else {
        println!(
            "network for spec `{}`: {} behaviours, {} stimulus literals (highest priority first)",
            model.name, c.n_behaviours, c.n_literals
        );
        if let Some(d) = &c.ran.domain {
            println!(
                "partial: for the states where some policy works: {}",
                model.formula_text(d)
            );
        }
        print!("{}", compile::emit::table(&model, &c.ran));
        if (c.steps - c.optimal_steps).abs() > 1e-6 {
            println!(
                "no network of the search space realises an optimal policy: this network takes {:.3} steps summed over all states, the least any policy takes is {:.3}",
                c.steps, c.optimal_steps
            );
        }
        match &c.optimality {
            Optimality::Proven if (c.steps - c.optimal_steps).abs() > 1e-6 => println!(
                "optimal within the search space: {} network; no network of the space has fewer steps, or as many with fewer behaviours or literals",
                compile::class_name(c.class)
            ),
            Optimality::Proven => println!(
                "optimal: {} network; {} steps to the goal summed over all states = {:.3} (the least any policy achieves); no network of the search space has fewer behaviours, or as many with fewer literals",
                compile::class_name(c.class),
                if c.class == compile::policy::Class::Strong { "worst-case" } else { "expected (outcomes equally likely)" },
                c.optimal_steps
            ),
            Optimality::Relaxed { slack, proven } => println!(
                "no network realises an optimal policy: this is the {} network whose every decision gets closer to the goal{}",
                if *proven { "smallest" } else { "smallest found (NOT PROVEN)" },
                match slack {
                    Some(k) => format!(" at most {k} expected steps worse than the best decision"),
                    None => String::new(),
                }
            ),
            Optimality::Unproven { lower_bound, reason } => println!(
                "NOT PROVEN OPTIMAL: stopped by {reason:?}; best found has {} behaviours, at least {lower_bound} are needed (gap {})",
                c.n_behaviours,
                c.n_behaviours.saturating_sub(*lower_bound)
            ),
        }
        if let Some(n) = &c.strong_note {
            println!("{n}");
        }
        println!("verified independently:");
        print!("{}", render::summary(&model, &c.report));
        if args.stats {
            let s = &c.stats;
            println!("stats: {} variants, {} candidates; {} nodes, {} pruned by bound, {} pruned by dominance, {} LP solves, {} incumbents; root lower bound {}; second phase: {} nodes",
                s.n_variants, s.n_candidates, s.search.nodes, s.search.pruned_by_bound, s.search.pruned_by_dominance, s.search.lp_solves, s.search.incumbents, s.root_lower_bound, s.search.second_phase_nodes);
            for (phase, ms) in &s.timings_ms {
                println!("  {phase}: {ms:.1} ms");
            }
        }
    }
    if let Some(p) = &args.output {
        if let Err(code) = write_file(p, &ran_text) {
            return code;
        }
    }
    if let Some(p) = &args.dot {
        if let Err(code) = write_file(p, &compile::emit::dot(&model, &c.ran)) {
            return code;
        }
    }
    if let Some(p) = &args.certificate {
        if let Some(cert) = cert::Certificate::from_report(&model, &c.ran, &c.report) {
            if let Err(code) = write_file(p, &(serde_json::to_string(&cert).expect("serializes") + "\n")) {
                return code;
            }
        }
    }
    if verdict.is_pass() {
        0
    } else {
        eprintln!(
            "internal error: the verifier rejects the compiled network ({}); please report this",
            verdict.as_str()
        );
        1
    }
}

#[derive(clap::Args)]
struct SimArgs {
    spec: String,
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
    #[arg(long)]
    runs: Option<u64>,
    /// The network without its write_obstacle and plan_path behaviours.
    #[arg(long)]
    baseline: bool,
    #[arg(long, default_value_t = ranc::sim::DEFAULT_MAX_TICKS)]
    max_ticks: u64,
    /// Inject a fault from a tick on: reverse-turn, dead-touch, slow-drive or
    /// flaky-pickup, as `reverse-turn@300`.
    #[arg(long, value_name = "KIND@TICK")]
    fault: Option<ranc::sim::plant::Fault>,
    /// Adapt at run time: on repeated contradictions of an action, relearn
    /// it by local exploration, recompile, verify, and resume.
    #[arg(long)]
    adapt: bool,
    /// With --adapt: contradictions of one action that raise the alarm.
    #[arg(long, default_value_t = 2)]
    alarm_after: u32,
    /// Print the summary as JSON.
    #[arg(long)]
    json: bool,
}

impl SimArgs {
    fn sim_options(&self, keep_trace: bool, seed: u64) -> ranc::sim::SimOptions {
        ranc::sim::SimOptions {
            max_ticks: self.max_ticks,
            keep_trace,
            fault: self.fault,
            adapt: self.adapt.then(|| ranc::adapt::AdaptOptions {
                alarm_after: self.alarm_after.max(1),
                seed,
                ..Default::default()
            }),
        }
    }
}

fn cmd_simulate(args: &SimArgs) -> u8 {
    use ranc::sim::{self, world::GenParams, world::World};
    let model = match load_model(&args.spec, spec::DEFAULT_MAX_STATES) {
        Ok(m) => m,
        Err(c) => return c,
    };
    if let Err(e) = sim::plant::bind(&model) {
        eprintln!("error: {e}");
        return 2;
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
                return 1;
            }
        },
    };
    if args.baseline {
        ran.behaviours
            .retain(|b| !matches!(model.action(b.action).name.as_str(), "write_obstacle" | "plan_path"));
    }
    let seed = args.seed.unwrap_or(1);
    if let Some(n) = args.runs {
        if args.world.is_some() || args.svg.is_some() || args.trace.is_some() {
            eprintln!("error: --runs takes generated worlds and writes no picture or trace");
            return 2;
        }
        return simulate_many(&model, &ran, seed, n, args);
    }
    let world = match &args.world {
        Some(p) => {
            let text = match std::fs::read_to_string(p) {
                Ok(t) => t,
                Err(e) => {
                    eprintln!("error: cannot read `{p}`: {e}");
                    return 2;
                }
            };
            match World::from_toml(&text) {
                Ok(w) => w,
                Err(e) => {
                    eprintln!("error: `{p}`: {e}");
                    return 2;
                }
            }
        }
        None => World::generate(seed, &GenParams::default()),
    };
    let r = match sim::simulate_with(&model, &ran, &world, &args.sim_options(true, seed)) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: {e}");
            return 2;
        }
    };
    let s = &r.summary;
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({
                "summary": s, "monitor": r.run.monitor, "adaptations": r.adaptations, "gave_up": r.gave_up,
            }))
            .expect("serializes")
        );
    } else {
        println!(
            "outcome: {:?}; ticks: {}; distance: {:.1} m; collisions: {}; re-plans: {}; behaviour switches: {}; unpredicted transitions: {}",
            s.outcome, s.ticks, s.distance, s.collisions, s.replans, s.switches, s.unpredicted
        );
        for u in r.run.monitor.unpredicted.iter().take(5) {
            println!(
                "  unpredicted at tick {}: {} from {} to {}",
                u.tick,
                u.action,
                model.state_text(u.from),
                model.state_text(u.to)
            );
        }
        for (k, a) in r.adaptations.iter().enumerate() {
            println!(
                "adaptation {} at tick {}: `{}` contradicted its rules {} times; last: {}",
                k + 1,
                a.tick,
                a.action,
                args.alarm_after.max(1),
                a.contradiction
            );
            println!(
                "  relearned from {} transitions ({} ticks exploring); recompiled in {:.0} ms{}; verdict: {}",
                a.samples,
                a.exploration_ticks,
                a.compile_ms,
                if a.reused_network {
                    " (the old network still verifies: kept)"
                } else {
                    ""
                },
                a.verdict
            );
            for r in &a.rules_before {
                println!("  - {r}");
            }
            for r in &a.rules_after {
                println!("  + {r}");
            }
        }
        if let Some(why) = &r.gave_up {
            println!("stopped: {why}");
        }
    }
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
        let mut text = String::new();
        for (i, t) in r.run.trace.iter().enumerate() {
            let pos = r.log.trajectory.get(i).map(|p| p.0).unwrap_or(world.start);
            let line = serde_json::json!({
                "tick": t.tick,
                "x": (pos.x * 1000.0).round() / 1000.0,
                "y": (pos.y * 1000.0).round() / 1000.0,
                "state": model.state_text(t.state),
                "behaviour": t.behaviour.map(|b| ran.behaviours[b].name.clone()),
            });
            text.push_str(&line.to_string());
            text.push('\n');
        }
        if let Err(c) = write_file(p, &text) {
            return c;
        }
    }
    u8::from(s.outcome != ranc::exec::Outcome::Success)
}

fn simulate_many(model: &Model, ran: &ranc::ran::Ran, seed: u64, n: u64, args: &SimArgs) -> u8 {
    use rayon::prelude::*;
    use std::sync::atomic::{AtomicU64, Ordering};
    let done = AtomicU64::new(0);
    let show = std::io::stderr().is_terminal();
    let results: Vec<ranc::sim::Summary> = (0..n)
        .into_par_iter()
        .map(|i| {
            let world = ranc::sim::world::World::generate(seed + i, &Default::default());
            let r =
                ranc::sim::simulate_with(model, ran, &world, &args.sim_options(false, seed + i)).expect("bound above");
            let k = done.fetch_add(1, Ordering::Relaxed) + 1;
            if show && (k % (n / 100).max(1) == 0 || k == n) {
                eprint!("\r[{:<40}] {k}/{n}", "#".repeat((k * 40 / n.max(1)) as usize));
            }
            r.summary
        })
        .collect();
    if show {
        eprintln!();
    }
    let successes = results
        .iter()
        .filter(|r| r.outcome == ranc::exec::Outcome::Success)
        .count() as u64;
    let mut ticks: Vec<u64> = results
        .iter()
        .filter(|r| r.outcome == ranc::exec::Outcome::Success)
        .map(|r| r.ticks)
        .collect();
    ticks.sort_unstable();
    let mean = if ticks.is_empty() {
        0.0
    } else {
        ticks.iter().sum::<u64>() as f64 / ticks.len() as f64
    };
    let median = ticks.get(ticks.len() / 2).copied().unwrap_or(0);
    let collisions = results.iter().map(|r| r.collisions).sum::<u64>() as f64 / n.max(1) as f64;
    let unpredicted: u64 = results.iter().map(|r| r.unpredicted).sum();
    let mut by_action: std::collections::BTreeMap<String, u64> = Default::default();
    for r in &results {
        for (a, k) in &r.unpredicted_by_action {
            *by_action.entry(a.clone()).or_insert(0) += k;
        }
    }
    let examples: Vec<&String> = results
        .iter()
        .filter_map(|r| r.first_unpredicted.as_ref())
        .take(3)
        .collect();
    let timeouts = results
        .iter()
        .filter(|r| r.outcome == ranc::exec::Outcome::Timeout)
        .count();
    let stuck = results
        .iter()
        .filter(|r| r.outcome == ranc::exec::Outcome::Stuck)
        .count();
    let gave_up = results
        .iter()
        .filter(|r| r.outcome == ranc::exec::Outcome::GaveUp)
        .count();
    let adapted_runs = results.iter().filter(|r| r.adaptations > 0).count();
    let adaptations: u64 = results.iter().map(|r| r.adaptations).sum();
    let rate = successes as f64 / n.max(1) as f64;
    if args.json {
        println!(
            "{}",
            serde_json::json!({
                "runs": n, "successes": successes, "success_rate": rate, "timeouts": timeouts, "stuck": stuck,
                "mean_ticks": mean, "median_ticks": median, "collisions_per_run": collisions, "unpredicted": unpredicted,
                "unpredicted_by_action": by_action, "gave_up": gave_up, "adapted_runs": adapted_runs,
                "adaptations": adaptations,
            })
        );
    } else {
        println!(
            "runs: {n}; successes: {successes} ({:.1}%); timeouts: {timeouts}; stuck: {stuck}; ticks (successful runs): mean {mean:.0}, median {median}; collisions per run: {collisions:.2}; unpredicted transitions: {unpredicted}",
            rate * 100.0
        );
        if args.adapt || gave_up > 0 {
            println!("adaptations: {adaptations} in {adapted_runs} runs; gave up (no network any more): {gave_up}");
            for why in results.iter().filter_map(|r| r.gave_up.as_ref()).take(3) {
                println!("  e.g. {why}");
            }
        }
        if unpredicted > 0 {
            let parts: Vec<String> = by_action.iter().map(|(a, k)| format!("{a}: {k}")).collect();
            println!("unpredicted by action: {}", parts.join(", "));
            for e in examples {
                println!("  e.g. {e}");
            }
        }
    }
    0
}

#[derive(clap::Args)]
struct LearnArgs {
    spec: String,
    /// Transitions to record in exploration, over all actions.
    #[arg(long, default_value_t = ranc::learn::explore::DEFAULT_SAMPLES)]
    samples: u64,
    /// Seeds the worlds, the start states and the choice of actions.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Write the learned spec here (default: standard output).
    #[arg(short = 'o', long, value_name = "FILE")]
    output: Option<String>,
    /// Overwrite the output file if it exists.
    #[arg(long)]
    force: bool,
    /// Score the learned rules on held-out transitions (a quarter of
    /// --samples, from another seed): precision and recall per action.
    #[arg(long)]
    eval: bool,
    /// With --eval: score this spec (say, the hand-written one) on the same
    /// held-out transitions.
    #[arg(long, value_name = "SPEC", requires = "eval")]
    compare: Option<String>,
    /// With --eval: write the learning curve (samples against recall and
    /// precision) as an SVG plot.
    #[arg(long, value_name = "FILE", requires = "eval")]
    curve: Option<String>,
    /// Print the report as JSON (to standard error when the spec goes to
    /// standard output).
    #[arg(long)]
    json: bool,
}

fn progress_bar(label: &'static str, total: u64) -> impl Fn(u64) + Sync {
    let show = std::io::stderr().is_terminal();
    let step = (total / 100).max(1);
    let last = std::sync::atomic::AtomicU64::new(0);
    move |k: u64| {
        let bucket = k / step;
        if show && last.fetch_max(bucket, std::sync::atomic::Ordering::Relaxed) < bucket {
            eprint!(
                "\r{label} [{:<40}] {}/{total}",
                "#".repeat((k.min(total) * 40 / total.max(1)) as usize),
                k.min(total)
            );
            if k >= total {
                eprintln!();
            }
        }
    }
}

fn cmd_learn(args: &LearnArgs) -> u8 {
    use ranc::learn::{self, explore, render, Accuracy, Tuning};
    let model = match load_model(&args.spec, spec::DEFAULT_MAX_STATES) {
        Ok(m) => m,
        Err(c) => return c,
    };
    let text = match std::fs::read_to_string(&args.spec) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("error: cannot read `{}`: {e}", args.spec);
            return 2;
        }
    };
    if let Err(e) = ranc::sim::plant::bind(&model) {
        eprintln!("error: `{}`: {e}", args.spec);
        eprintln!(
            "hint: `ranc learn` explores the bundled rover simulator; the spec must use its sensor and action names"
        );
        return 2;
    }
    let targets: Vec<ranc::ActionId> = (0..model.actions.len())
        .map(|i| ranc::ActionId(i as u32))
        .filter(|&a| model.action(a).to_learn)
        .collect();
    if targets.is_empty() {
        eprintln!(
            "error: `{}` declares no action to learn\nhint: declare an action without rules, as `action turn_right`, to have it learned",
            args.spec
        );
        return 2;
    }
    if args.samples == 0 {
        eprintln!("error: --samples must be at least 1");
        return 2;
    }
    if let Some(out) = &args.output {
        if std::fs::canonicalize(out).ok() == std::fs::canonicalize(&args.spec).ok() {
            eprintln!("error: `{out}` is the input spec; write the learned spec to another file");
            return 2;
        }
        if std::path::Path::new(out).exists() && !args.force {
            eprintln!("error: `{out}` exists\nhint: pass --force to overwrite it");
            return 2;
        }
    }
    let started = std::time::Instant::now();
    let opts = explore::ExploreOptions {
        samples: args.samples,
        seed: args.seed,
        ..Default::default()
    };
    let samples = match explore::explore_rover(&model, &opts, &progress_bar("exploring", args.samples)) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {e}");
            return 2;
        }
    };
    let explore_secs = started.elapsed().as_secs_f64();
    let tuning = Tuning::default();
    let (_, learned) = learn::learn(&model, &samples, None, &tuning);
    let learn_secs = started.elapsed().as_secs_f64() - explore_secs;
    let header = format!(
        "Learned by `ranc learn {} --samples {} --seed {}`: {} transitions recorded in the rover simulator.\nEvery rule of a learned action below says how many recorded transitions support it.",
        args.spec,
        args.samples,
        args.seed,
        samples.len()
    );
    let out_text = render::learned_spec(&model, &text, &learned, &header);
    // The learned spec must check as it is: re-read it like a user would.
    let name = args.output.clone().unwrap_or("learned.bnet".into());
    let checked = spec::check_text(&name, &out_text, &CheckOptions::default());
    let Some(learned_model) = checked.model.clone().filter(|_| !checked.has_errors()) else {
        let errors: Vec<Diagnostic> = checked.diags.iter().filter(|d| d.is_error()).cloned().collect();
        diag::print_stderr(&checked.source, &errors, color());
        eprintln!("internal error: the learned spec does not check; please report this");
        return 2;
    };
    let mut report = serde_json::json!({
        "samples": samples.len(),
        "seed": args.seed,
        "explore_seconds": explore_secs,
        "learn_seconds": learn_secs,
    });
    let mut lines: Vec<String> = vec![format!(
        "explored: {} transitions in {explore_secs:.1} s; learned in {learn_secs:.2} s",
        samples.len()
    )];
    let mut actions_json = Vec::new();
    for la in &learned {
        let name = &model.action(la.action).name;
        lines.push(format!(
            "{name}: {} rules from {} samples ({} without change, {} by the designer's events, {} unexplained)",
            la.rules.len(),
            la.samples,
            la.no_change,
            la.by_designer,
            la.unexplained
        ));
        actions_json.push(serde_json::json!({
            "action": name, "rules": la.rules.len(), "samples": la.samples, "no_change": la.no_change,
            "by_designer": la.by_designer, "unexplained": la.unexplained,
        }));
    }
    report["actions"] = serde_json::json!(actions_json);
    if args.eval {
        let held_opts = explore::ExploreOptions {
            samples: (args.samples / 4).max(1),
            seed: args.seed ^ 0x00c0_ffee_0000_0000,
            ..Default::default()
        };
        let held = match explore::explore_rover(&model, &held_opts, &progress_bar("held-out", held_opts.samples)) {
            Ok(s) => s,
            Err(e) => {
                eprintln!("error: {e}");
                return 2;
            }
        };
        let compare = match &args.compare {
            Some(p) => match load_model(p, spec::DEFAULT_MAX_STATES) {
                Ok(m) => match same_sensors(&model, &m) {
                    Ok(()) => Some(m),
                    Err(e) => {
                        eprintln!("error: `{p}` cannot be compared: {e}");
                        return 2;
                    }
                },
                Err(c) => return c,
            },
            None => None,
        };
        let score = |m: &Model, held: &[learn::Sample]| -> (Vec<(String, Accuracy)>, Accuracy) {
            let mut total = Accuracy::default();
            let mut per = Vec::new();
            for &a in &targets {
                let name = &model.action(a).name;
                let Some(b) = m.action_by_name(name) else { continue };
                let mapped: Vec<learn::Sample> = held
                    .iter()
                    .filter(|s| s.action == a)
                    .map(|s| learn::Sample { action: b, ..*s })
                    .collect();
                let acc = learn::accuracy(m, b, &mapped);
                total.add(&acc);
                per.push((name.clone(), acc));
            }
            (per, total)
        };
        let (per, total) = score(&learned_model, &held);
        let reference = compare.as_ref().map(|m| score(m, &held));
        lines.push(format!(
            "held-out: {} transitions (seed {:#x}); recall = share of observed changes predicted, precision = share of predicted successors observed (a lower bound)",
            held.len(),
            held_opts.seed
        ));
        let mut eval_json = Vec::new();
        for (k, (name, acc)) in per.iter().enumerate() {
            let mut line = format!(
                "  {name:<14} recall {:.3}  precision {:.3}  ({} changes)",
                acc.recall(),
                acc.precision(),
                acc.transitions
            );
            let mut j = serde_json::json!({"action": name, "recall": acc.recall(), "precision": acc.precision(), "transitions": acc.transitions});
            if let Some((rp, _)) = &reference {
                if let Some((_, r)) = rp.get(k) {
                    line.push_str(&format!(
                        "   hand-written: recall {:.3}  precision {:.3}",
                        r.recall(),
                        r.precision()
                    ));
                    j["hand_recall"] = r.recall().into();
                    j["hand_precision"] = r.precision().into();
                }
            }
            lines.push(line);
            eval_json.push(j);
        }
        let mut line = format!(
            "  {:<14} recall {:.3}  precision {:.3}  ({} changes)",
            "all",
            total.recall(),
            total.precision(),
            total.transitions
        );
        if let Some((_, r)) = &reference {
            line.push_str(&format!(
                "   hand-written: recall {:.3}  precision {:.3}",
                r.recall(),
                r.precision()
            ));
        }
        lines.push(line);
        report["eval"] = serde_json::json!({
            "held_out": held.len(), "per_action": eval_json, "recall": total.recall(), "precision": total.precision(),
            "hand_recall": reference.as_ref().map(|r| r.1.recall()),
            "hand_precision": reference.as_ref().map(|r| r.1.precision()),
        });
        if let Some(path) = &args.curve {
            let mut points = Vec::new();
            let mut budget = args.samples;
            let mut budgets = Vec::new();
            while budget >= 100 && budgets.len() < 8 {
                budgets.push(budget);
                budget /= 2;
            }
            budgets.reverse();
            for &n in &budgets {
                let (m, _) = learn::learn(&model, &samples[..n as usize], None, &tuning);
                let (_, acc) = score(&m, &held);
                lines.push(format!(
                    "  curve: {n:>7} samples: recall {:.3}  precision {:.3}",
                    acc.recall(),
                    acc.precision()
                ));
                points.push(render::CurvePoint {
                    samples: n,
                    recall: acc.recall(),
                    precision: acc.precision(),
                });
            }
            report["curve"] = serde_json::json!(points);
            let svg = render::curve_svg(
                &points,
                reference.as_ref().map(|r| (r.1.recall(), r.1.precision())),
                &format!(
                    "{}: learning curve (seed {}, {} held-out transitions)",
                    model.name,
                    args.seed,
                    held.len()
                ),
            );
            if let Err(c) = write_file(path, &svg) {
                return c;
            }
        }
    }
    match &args.output {
        Some(p) => {
            if let Err(c) = write_file(p, &out_text) {
                return c;
            }
            lines.push(format!("wrote {p}"));
        }
        None => print!("{out_text}"),
    }
    if args.json {
        let j = serde_json::to_string_pretty(&report).expect("serializes");
        if args.output.is_some() {
            println!("{j}");
        } else {
            eprintln!("{j}");
        }
    } else {
        for l in lines {
            if args.output.is_some() {
                println!("{l}");
            } else {
                eprintln!("{l}");
            }
        }
    }
    0
}

/// Two specs over the same sensors (names, types, order).
fn same_sensors(a: &Model, b: &Model) -> Result<(), String> {
    let names = |m: &Model| -> Vec<(String, String)> {
        m.sensors
            .iter()
            .map(|s| (s.name.clone(), s.domain.type_text()))
            .collect()
    };
    if names(a) == names(b) {
        Ok(())
    } else {
        Err("the two specs must declare the same sensors with the same types, in the same order".into())
    }
}
