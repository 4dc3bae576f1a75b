//! `ranc learn`: learn the actions declared without rules by exploring the
//! rover simulator, write the completed spec, and score it.

use super::common::{check_outputs, load_model, progress, read_file, write_file, EXIT_INPUT};
use ranc::diag;
use ranc::learn::session::{self, LearnOptions, Probes, Session};
use ranc::learn::{render, LearnError};
use ranc::model::Model;
use ranc::sim::RoverExplorer;
use ranc::spec;

#[derive(clap::Args)]
pub struct LearnArgs {
    /// The spec whose actions declared without rules are learned.
    spec: String,
    /// What to explore: the rover simulator, or a plant that follows a spec (--plant-spec).
    #[arg(long, value_enum, default_value = "rover")]
    plant: super::simulate::PlantKind,
    /// With --plant spec: the spec the plant follows, the truth to learn (same sensors, in the same
    /// order, and every action with rules).
    #[arg(long, value_name = "FILE")]
    plant_spec: Option<String>,
    /// Transitions to record in exploration, over all actions.
    /// 1 to 10 000 000.
    #[arg(long, default_value_t = ranc::learn::explore::DEFAULT_SAMPLES, value_parser = clap::value_parser!(u64).range(1..=10_000_000))]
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
    /// Learn invariants between sensor values from the recorded states and write them into the
    /// spec (docs/learning.md). The default; kept as a flag for older command lines.
    #[arg(long, conflicts_with = "no_invariants")]
    invariants: bool,
    /// Learn no invariants.
    #[arg(long)]
    no_invariants: bool,
    /// Rounds of on-policy missions after the random exploration: compile what was learned, run it
    /// with random actions mixed in, add those transitions, learn again. 0 to 20.
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u32).range(0..=20))]
    rounds: u32,
    /// Before each round's missions, probe the (state, action) pairs where the last gate's compile
    /// could not build a terminating policy: start the plant in the state and run the action, until
    /// the data holds this many samples of the pair (at most 300 pairs a round). 0 (off) to 1 000.
    #[arg(long, default_value_t = 8, value_parser = clap::value_parser!(u64).range(0..=1_000))]
    probe_samples: u64,
    /// Missions per round. 1 to 100 000.
    #[arg(long, default_value_t = 200, value_parser = clap::value_parser!(u64).range(1..=100_000))]
    round_missions: u64,
    /// Held-out missions of the validation gate after each round (worlds 1 000 001, 1 000 002, ...:
    /// none explored, and none of those `ranc simulate --runs` tests by default); the round that does
    /// best there is kept. 1 to 100 000.
    #[arg(long, default_value_t = 200, value_parser = clap::value_parser!(u64).range(1..=100_000))]
    gate_missions: u64,
    /// Widen a rule's condition into values no sample showed it in (the learner before evidence
    /// was required per value; docs/learning.md compares the two).
    #[arg(long)]
    lenient: bool,
    /// Drop learned rules whose outcomes were seen in fewer than this share of the samples where
    /// they apply (outcomes that rare depend on what the abstract state does not show). 0 to 1.
    #[arg(long, default_value_t = 0.0)]
    min_rate: f64,
    /// A learned rule is firm (a network may rely on its outcomes) only when the lower 95% bound of
    /// its rate, over distinct (episode, state) pairs from states reached by acting, is at least
    /// this; else it is written `possible` (docs/learning.md). 0 to 1.
    #[arg(long, default_value_t = ranc::learn::DEFAULT_MIN_FIRM_RATE)]
    min_firm_rate: f64,
    /// A learned rule is written `possible` when, in more than this share of the (episode, state)
    /// pairs where it was tried so often that missing it by chance is unlikely (below 1 in 1000),
    /// its outcome never came: fairness is refuted for it (docs/learning.md). 0 to 1 (1: off).
    #[arg(long, default_value_t = ranc::learn::DEFAULT_MAX_UNFAIR_SHARE)]
    max_unfair_share: f64,
    /// Judge every rule by all its samples alike: without this, a rule the rounds' missions met in
    /// at least 10 (mission, state) pairs is firm only when its outcome came often enough there
    /// (docs/learning.md, "Evidence from missions").
    #[arg(long)]
    no_mission_evidence: bool,
    /// No second try: where no round passes the validation gate with a `terminating` network, `ranc
    /// learn` otherwise runs the session again from the same exploration with firm rules'
    /// unsupported corners left out too, and keeps the better of the two by the gate
    /// (docs/learning.md).
    #[arg(long)]
    no_second_try: bool,
    /// Run the second try also where a round passes the gate but none with a `terminating`
    /// network: on rover-all, more `terminating` seeds at about twice the learning time for the
    /// others (docs/learning.md).
    #[arg(long, conflicts_with = "no_second_try")]
    second_try_unless_terminating: bool,
    /// Compile the rounds' and the gate's networks without forced progress (docs/compiler.md): where
    /// no firm way to the goal is left, the network is then partial.
    #[arg(long)]
    no_forced_progress: bool,
    /// A rule states a magnitude effect (`dec obj_dist`) only when at least this many of its
    /// samples showed it and none showed otherwise. 1 up.
    #[arg(long, default_value_t = 5, value_parser = clap::value_parser!(u64).range(1..))]
    min_claim_support: u64,
    /// In the rounds, choose the random actions uniformly among all actions, rather than actively
    /// (the learned action tried least often in the state so far).
    #[arg(long)]
    uniform_random_actions: bool,
    /// Write each learned rule's `rate K of N` and mean `ticks T`: the compiler then weighs outcomes
    /// by their rates and counts ticks in its expected objective (docs/learning.md).
    #[arg(long)]
    rates: bool,
    /// Write the spec every round learned (the exploration's as round0.bnet, then round1.bnet, ...)
    /// into this directory, to see what each gate judged (created if missing; existing round files
    /// are overwritten only with --force).
    #[arg(long, value_name = "DIR")]
    round_specs: Option<String>,
    /// Write the network the validation gate ran for the kept round (a RAN file, verified when it
    /// was compiled): the network whose success the spec's header reports. `ranc compile` of the
    /// spec searches longer, and may find another.
    #[arg(long, value_name = "FILE", conflicts_with = "no_gate")]
    network: Option<String>,
    /// No validation gate and no rounds: explore, learn, write (as before the gate existed).
    #[arg(long, conflicts_with_all = ["rounds", "gate_missions"])]
    no_gate: bool,
}

/// Where `--round-specs DIR` writes round `k`'s spec.
fn round_spec_path(dir: &str, k: usize) -> String {
    format!("{dir}/round{k}.bnet")
}

pub fn run(args: &LearnArgs) -> u8 {
    for (flag, v) in [
        ("--min-rate", args.min_rate),
        ("--min-firm-rate", args.min_firm_rate),
        ("--max-unfair-share", args.max_unfair_share),
    ] {
        if !(0.0..=1.0).contains(&v) {
            eprintln!("error: {flag} must be between 0 and 1, not {v}");
            return EXIT_INPUT;
        }
    }
    let model = match load_model(&args.spec, spec::DEFAULT_MAX_STATES) {
        Ok(m) => m,
        Err(c) => return c,
    };
    let text = match read_file(&args.spec) {
        Ok(t) => t,
        Err(c) => return c,
    };
    let truth_owned;
    let spec_episodes;
    let rover;
    let plant: &dyn ranc::exec::Explorable = match args.plant {
        super::simulate::PlantKind::Rover => {
            if args.plant_spec.is_some() {
                eprintln!("error: --plant-spec is for --plant spec");
                return EXIT_INPUT;
            }
            rover = match RoverExplorer::new(&model) {
                Ok(r) => r,
                Err(e) => {
                    eprintln!("error: `{}`: {e}", args.spec);
                    eprintln!(
                        "hint: `ranc learn` explores the bundled rover simulator by default; to learn any spec, explore a plant that follows a spec with the true rules: `--plant spec --plant-spec FILE`"
                    );
                    return EXIT_INPUT;
                }
            };
            &rover
        }
        super::simulate::PlantKind::Spec => {
            let Some(p) = &args.plant_spec else {
                eprintln!("error: --plant spec needs --plant-spec FILE: the spec with the true rules the plant follows (SPEC's own actions to learn have none)");
                return EXIT_INPUT;
            };
            truth_owned = match load_model(p, spec::DEFAULT_MAX_STATES) {
                Ok(m) => m,
                Err(c) => return c,
            };
            match ranc::spec_plant::Binding::new(&model, &truth_owned, &[]) {
                Ok(b) => {
                    spec_episodes = ranc::spec_plant::SpecEpisodes::new(b);
                    &spec_episodes
                }
                Err(e) => {
                    eprintln!("error: {e}");
                    return EXIT_INPUT;
                }
            }
        }
    };
    let inputs: Vec<&str> = [Some(args.spec.as_str()), args.compare.as_deref()]
        .into_iter()
        .flatten()
        .collect();
    if let Err(c) = check_outputs(
        &inputs,
        &[
            ("-o", args.output.as_deref()),
            ("--curve", args.curve.as_deref()),
            ("--network", args.network.as_deref()),
        ],
    ) {
        return c;
    }
    for out in [&args.output, &args.network].into_iter().flatten() {
        if std::path::Path::new(out).exists() && !args.force {
            eprintln!("error: `{out}` exists\nhint: pass --force to overwrite it");
            return EXIT_INPUT;
        }
    }
    if let Some(dir) = &args.round_specs {
        let taken: Vec<String> = (0..=args.rounds)
            .map(|k| round_spec_path(dir, k as usize))
            .filter(|p| std::path::Path::new(p).exists())
            .collect();
        if !taken.is_empty() && !args.force {
            eprintln!(
                "error: `{}` exists\nhint: pass --force to overwrite the round specs, or choose another --round-specs directory",
                taken[0]
            );
            return EXIT_INPUT;
        }
    }
    let search_progress = std::sync::Arc::new(ranc::compile::search::SearchProgress::default());
    let opts = LearnOptions {
        samples: args.samples,
        seed: args.seed,
        command: match (&args.plant, &args.plant_spec) {
            (super::simulate::PlantKind::Spec, Some(p)) => format!(
                "ranc learn {} --plant spec --plant-spec {p} --samples {} --seed {}",
                args.spec, args.samples, args.seed
            ),
            _ => format!(
                "ranc learn {} --samples {} --seed {}",
                args.spec, args.samples, args.seed
            ),
        } + if args.rates { " --rates" } else { "" }
            + if args.no_mission_evidence {
                " --no-mission-evidence"
            } else {
                ""
            }
            + if args.no_forced_progress {
                " --no-forced-progress"
            } else {
                ""
            }
            + &if args.probe_samples == ranc::learn::explore::ProbeOptions::default().per_pair {
                String::new()
            } else {
                format!(" --probe-samples {}", args.probe_samples)
            },
        file_name: args.output.clone().unwrap_or("learned.bnet".into()),
        plant_name: match &args.plant_spec {
            Some(p) if args.plant == super::simulate::PlantKind::Spec => format!("plant that follows {p}"),
            _ => "rover simulator".into(),
        },
        invariants: (args.invariants || !args.no_invariants).then(Default::default),
        rounds: args.rounds,
        probe: ranc::learn::explore::ProbeOptions {
            per_pair: args.probe_samples,
            ..Default::default()
        },
        tuning: ranc::learn::Tuning {
            evidence_per_value: !args.lenient,
            min_rate: args.min_rate,
            min_firm_rate: args.min_firm_rate,
            write_rates: args.rates,
            max_unfair_share: args.max_unfair_share,
            mission_evidence: !args.no_mission_evidence,
            min_magnitude_support: args.min_claim_support,
            ..Default::default()
        },
        on_policy: ranc::learn::explore::OnPolicyOptions {
            missions: args.round_missions,
            active: !args.uniform_random_actions,
            ..Default::default()
        },
        second_try: (!args.no_second_try).then(ranc::learn::Tuning::stricter),
        second_try_when: if args.second_try_unless_terminating {
            ranc::learn::session::SecondTryWhen::NotTerminating
        } else {
            ranc::learn::session::SecondTryWhen::Failed
        },
        gate: (!args.no_gate).then(|| ranc::learn::gate::GateOptions {
            missions: args.gate_missions,
            forced_progress: !args.no_forced_progress,
            progress: Some(search_progress.clone()),
            ..Default::default()
        }),
        ..Default::default()
    };
    let spinner = super::common::SearchSpinner::start(
        "rounds and validation gates",
        search_progress.clone(),
        std::time::Instant::now(),
    );
    let learned = session::learn_spec(&model, &text, plant, &opts, &progress("exploring", args.samples));
    drop(spinner);
    let s = match learned {
        Ok(s) => s,
        Err(LearnError::LearnedSpecInvalid { text, errors }) => {
            let src = diag::Source::new(&opts.file_name, text);
            diag::print_stderr(&src, &errors, super::common::color());
            eprintln!("internal error: the learned spec does not check; please report this");
            return EXIT_INPUT;
        }
        Err(LearnError::NothingToLearn) => {
            eprintln!(
                "error: `{}` declares no action to learn\nhint: declare an action without rules, as `action turn_right`, to have it learned",
                args.spec
            );
            return EXIT_INPUT;
        }
        Err(e) => {
            eprintln!("error: {e}");
            return EXIT_INPUT;
        }
    };
    if let Some(dir) = &args.round_specs {
        let written = std::fs::create_dir_all(dir).and_then(|()| {
            s.rounds
                .iter()
                .enumerate()
                .try_for_each(|(k, r)| std::fs::write(round_spec_path(dir, k), &r.text))
        });
        if let Err(e) = written {
            eprintln!("error: cannot write the round specs into `{dir}`: {e}");
            return EXIT_INPUT;
        }
    }
    let gate_seconds: f64 = s
        .rounds
        .iter()
        .map(|r| r.gate.compile_seconds + r.gate.run_seconds)
        .sum();
    let mut report = serde_json::json!({
        "samples": s.samples.len(),
        "seed": args.seed,
        "explore_seconds": s.explore_seconds,
        "learn_seconds": s.learn_seconds,
        "gate_seconds": gate_seconds,
    });
    let mut lines: Vec<String> = vec![format!(
        "explored: {} transitions in {:.1} s; learned in {:.2} s{}",
        s.samples.len(),
        s.explore_seconds,
        s.learn_seconds,
        if s.rounds.is_empty() {
            String::new()
        } else {
            format!("; validation gates (compiles and missions) {gate_seconds:.1} s")
        }
    )];
    let mut actions_json = Vec::new();
    for la in &s.learned {
        let name = &model.action(la.action).name;
        let n_possible = la.rules.iter().filter(|r| !r.firm).count() as u64;
        lines.push(format!(
            "{name}: {}{} from {} samples ({} without change, {} by the designer's events, {} unexplained)",
            ranc::text::count(la.rules.len() as u64, "rule", "rules"),
            if n_possible > 0 {
                format!(" ({n_possible} possible: too little evidence to rely on)")
            } else {
                String::new()
            },
            la.samples,
            la.no_change,
            la.by_designer,
            la.unexplained
        ));
        actions_json.push(serde_json::json!({
            "action": name, "rules": la.rules.len(), "possible": n_possible, "samples": la.samples, "no_change": la.no_change,
            "by_designer": la.by_designer, "unexplained": la.unexplained,
        }));
    }
    report["actions"] = serde_json::json!(actions_json);
    // How widely the data covers the learned actions: the (state, action) pairs tried, of the
    // states recorded times the learned actions (what the active choice in the rounds widens).
    let states: std::collections::BTreeSet<u64> = s.samples.iter().flat_map(|x| [x.from, x.to]).collect();
    let pairs: std::collections::BTreeSet<(u64, u32)> = s
        .samples
        .iter()
        .filter(|x| s.targets.contains(&x.action))
        .map(|x| (x.from, x.action.0))
        .collect();
    let n_pairs = states.len() as u64 * s.targets.len() as u64;
    lines.push(format!(
        "coverage: {} of {} (state, action) pairs of the learned actions tried ({} states recorded)",
        pairs.len(),
        n_pairs,
        states.len()
    ));
    report["coverage"] = serde_json::json!({"pairs_tried": pairs.len(), "pairs": n_pairs, "states": states.len()});
    if !args.no_invariants {
        let invariant_lines: Vec<String> = s.invariants.iter().map(|i| i.text(&model)).collect();
        lines.push(format!(
            "invariants: {} learned from the recorded states (written at the end of the spec)",
            invariant_lines.len()
        ));
        lines.extend(invariant_lines.iter().map(|l| format!("  {l}")));
        report["invariants"] = serde_json::json!(invariant_lines);
    }
    if !s.rounds.is_empty() {
        for (k, r) in s.rounds.iter().enumerate() {
            let what = if k == 0 {
                "random exploration".to_string()
            } else {
                format!("round {k}")
            };
            let probed = match r.probes {
                Probes { pairs: 0, .. } => String::new(),
                Probes {
                    samples,
                    pairs,
                    unplaced: 0,
                } => format!(", {samples} from probes of {pairs} (state, action) pairs"),
                Probes {
                    samples,
                    pairs,
                    unplaced,
                } => format!(", {samples} from probes of {pairs} (state, action) pairs, {unplaced} of which the plant could not be put in"),
            };
            lines.push(format!(
                "gate after {what} ({} transitions{probed}): {}{}",
                r.samples,
                r.gate.line(),
                if k == s.kept_round { "  <- kept" } else { "" }
            ));
        }
        if let Some(st) = &s.second_try {
            let (first, second) = if st.taken {
                (&st.other_rounds[st.other_kept_round].gate, &s.rounds[s.kept_round].gate)
            } else {
                (&s.rounds[s.kept_round].gate, &st.other_rounds[st.other_kept_round].gate)
            };
            lines.push(format!(
                "second try: no round passed the gate{}, so the session ran again from the same exploration with firm rules' unsupported corners left out too; the first session's best gate: {:.1}% ({}), the second's: {:.1}% ({}); kept: the {}",
                if args.second_try_unless_terminating { " with a terminating network" } else { "" },
                100.0 * first.success_rate,
                first.verdict,
                100.0 * second.success_rate,
                second.verdict,
                if st.taken { "second (the rounds above)" } else { "first (the rounds above)" }
            ));
            report["second_try"] = serde_json::json!({
                "taken": st.taken,
                "other_rounds": st.other_rounds,
                "other_kept_round": st.other_kept_round,
            });
        }
        if let Some(l) = s.gate().and_then(|g| g.most_frequent_loop.as_ref()) {
            lines.push(format!("the kept network at the gate: {}", l.line()));
        }
        if let Some(l) = s.gate().and_then(|g| g.unbroken_loop.as_ref()) {
            lines.push(format!("the kept network is {}", l.line()));
        }
        report["rounds"] = serde_json::json!(s.rounds);
        report["kept_round"] = s.kept_round.into();
        if let Some(g) = s.gate() {
            let passed = g.passed(opts.min_success);
            report["gate_passed"] = passed.into();
            if !passed {
                lines.push(format!(
                    "VALIDATION FAILED: the learned spec's network reached the goal in {:.1}% of {} held-out missions (the gate asks {:.0}%); the spec is written anyway, and its header says so",
                    100.0 * g.success_rate,
                    g.missions,
                    100.0 * opts.min_success
                ));
            }
        }
    }
    if args.eval {
        if let Err(c) = evaluate(&model, plant, &opts, &s, args, &mut lines, &mut report) {
            return c;
        }
    }
    match &args.output {
        Some(p) => {
            if let Err(c) = write_file(p, &s.text) {
                return c;
            }
        }
        None => print!("{}", s.text),
    }
    if let Some(p) = &args.network {
        match &s.ran {
            Some(ran) => {
                let text = serde_json::to_string_pretty(&ran.to_file(&s.model)).expect("RAN serializes") + "\n";
                if let Err(c) = write_file(p, &text) {
                    return c;
                }
            }
            None => lines.push(format!(
                "no network written to {p}: the kept round's spec compiled to none"
            )),
        }
    }
    let to_stdout = args.output.is_some();
    let out = if args.json {
        serde_json::to_string_pretty(&report).expect("serializes")
    } else {
        lines.join("\n")
    };
    if to_stdout {
        println!("{out}");
    } else {
        eprintln!("{out}");
    }
    0
}

/// `--eval`, `--compare`, `--curve`: held-out scores and the learning curve.
fn evaluate(
    model: &Model,
    plant: &dyn ranc::exec::Explorable,
    opts: &LearnOptions,
    s: &Session,
    args: &LearnArgs,
    lines: &mut Vec<String>,
    report: &mut serde_json::Value,
) -> Result<(), u8> {
    let held_n = (args.samples / 4).max(1);
    let (held, held_seed) = session::held_out(model, plant, opts, &progress("held-out", held_n)).map_err(|e| {
        eprintln!("error: {e}");
        EXIT_INPUT
    })?;
    let compare = match &args.compare {
        Some(p) => {
            let m = load_model(p, spec::DEFAULT_MAX_STATES)?;
            session::same_sensors(model, &m).map_err(|e| {
                eprintln!("error: `{p}` cannot be compared: {e}");
                EXIT_INPUT
            })?;
            Some(m)
        }
        None => None,
    };
    let (per, total) = session::score(model, &s.targets, &s.model, &held);
    let reference = compare.as_ref().map(|m| session::score(model, &s.targets, m, &held));
    lines.push(format!(
        "held-out: {} transitions (seed {held_seed:#x}); recall = share of observed changes predicted, precision = share of predicted successors observed (a lower bound)",
        held.len()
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
        if let Some((_, r)) = reference.as_ref().and_then(|(rp, _)| rp.get(k)) {
            line.push_str(&format!(
                "   hand-written: recall {:.3}  precision {:.3}",
                r.recall(),
                r.precision()
            ));
            j["hand_recall"] = r.recall().into();
            j["hand_precision"] = r.precision().into();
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
        let points = session::curve(model, s, &held, &opts.tuning);
        for p in &points {
            lines.push(format!(
                "  curve: {:>7} samples: recall {:.3}  precision {:.3}",
                p.samples, p.recall, p.precision
            ));
        }
        report["curve"] = serde_json::json!(points);
        let closed_loop: Vec<(u64, f64)> = s
            .rounds
            .iter()
            .filter(|r| r.gate.missions > 0)
            .map(|r| (r.samples, r.gate.success_rate))
            .collect();
        let svg = render::curve_svg(
            &points,
            reference.as_ref().map(|r| (r.1.recall(), r.1.precision())),
            &closed_loop,
            &format!(
                "{}: learning curve (seed {}, {} held-out transitions)",
                model.name,
                args.seed,
                held.len()
            ),
        );
        write_file(path, &svg)?;
    }
    Ok(())
}
