//! `ranc compile`: the compile-and-verify command.

use super::common::{
    check_outputs, load_model_until, seconds, time_left, write_file, EXIT_FAIL, EXIT_INPUT, EXIT_STOPPED,
};
use ranc::compile::{self, CompileOptions, Compiled, Optimality};
use ranc::model::Model;
use ranc::spec;
use ranc::verify::{cert, render, Verdict};
use std::time::Duration;

#[derive(clap::Args)]
pub struct CompileArgs {
    /// The spec (a .bnet file).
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
    /// The class the network must reach (strong > terminating > fair); a weaker network is an
    /// error (exit 1), with the cycle that makes it weaker. Nothing is written then.
    #[arg(long, value_enum, default_value = "fair")]
    require: super::verify::Require,
    /// Print search statistics: nodes, pruning, LP solves, time per phase.
    #[arg(long)]
    stats: bool,
    /// Turn the covering bounds off (same optimum, more nodes).
    #[arg(long)]
    no_bound: bool,
    /// Literals in a stimulus at most (0 to 6).
    #[arg(long, default_value_t = 2)]
    max_literals: usize,
    /// When a terminating policy exists that no network of --max-literals realises, compile again
    /// with one literal more at a time up to this many (0 to 6; at most --max-literals: off).
    #[arg(long, default_value_t = 3)]
    max_literals_for_termination: usize,
    /// Where a terminating policy exists that no network of --max-literals realises, do not build
    /// a decision list for it with stimuli of any length (docs/compiler.md): widen the search
    /// (--max-literals-for-termination) or stay `fair`.
    #[arg(long)]
    no_exact_realisation: bool,
    /// Stop the search after this many nodes (1 to 10^9).
    #[arg(long, default_value_t = ranc::compile::search::DEFAULT_MAX_NODES, value_parser = clap::value_parser!(u64).range(1..=1_000_000_000))]
    max_nodes: u64,
    /// Stop the search after this many nodes in a row without a better network (1 to 10^9): the
    /// network found is then labelled NOT PROVEN, as at the node limit.
    #[arg(long, default_value_t = ranc::compile::search::DEFAULT_MAX_STALL_NODES, value_parser = clap::value_parser!(u64).range(1..=1_000_000_000))]
    max_stall_nodes: u64,
    /// Node budget of the second phase (the search for the best network
    /// with more steps than the optimum, when no optimal one exists).
    /// 1 to 10^9.
    #[arg(long, default_value_t = ranc::compile::search::DEFAULT_MAX_SECOND_PHASE_NODES, value_parser = clap::value_parser!(u64).range(1..=1_000_000_000))]
    max_second_phase_nodes: u64,
    /// Stop the whole compile (loading and verification included) after this many seconds (more
    /// than 0, at most 1 000 000), exit 3.
    #[arg(long, value_name = "SECONDS", value_parser = seconds)]
    timeout: Option<Duration>,
    /// Stop (exit 3) when the action graph and the candidates would hold more than this (MiB, 1 to
    /// 2^20; also at most three quarters of `ulimit -v`).
    #[arg(long = "max-memory", value_name = "MIB", default_value_t = ranc::verify::DEFAULT_MAX_MEMORY >> 20, value_parser = clap::value_parser!(u64).range(1..=1 << 20))]
    max_memory_mib: u64,
    /// Print the result as JSON.
    #[arg(long)]
    json: bool,
    /// When no network can work from some states, compile one for the
    /// others; the RAN file records its domain.
    #[arg(long)]
    partial: bool,
    /// When the search finds no terminating network near the fair optimum, repair the fair
    /// network's policy into a terminating one (docs/compiler.md; up to about 1.5 s more).
    #[arg(long)]
    repair_terminating: bool,
    /// Keep the fair network's races: decisions that wait on an outcome a deterministic plant can
    /// miss for ever (docs/compiler.md, "Races"). By default they are changed.
    #[arg(long)]
    keep_races: bool,
    /// Repair only the races on firm outcomes, and keep those through a `possible` outcome (the
    /// drive that seldom enters the lander's reach, and the decision that backs out of it; docs/compiler.md,
    /// "Races"). The learner's validation gate compiles so.
    #[arg(long)]
    keep_possible_races: bool,
    /// Compile only what has a firm way to the goal: no forced progress (states where SIEVE, with
    /// fairness where a firm way out is at hand, proves no run can stay; docs/compiler.md).
    #[arg(long)]
    no_forced_progress: bool,
    /// When the network is not `terminating`, find the `possible` rules without which the layers
    /// would build a terminating policy: compiles the spec again without sets of them, shrinking
    /// the set to one from which no rule can be spared (up to 400 compiles, none started after
    /// --timeout; seconds to minutes on a learned rover; docs/compiler.md).
    #[arg(long)]
    explain_termination: bool,
    /// The largest state space (valuations) to build: 1 to 2^32.
    #[arg(long, default_value_t = spec::DEFAULT_MAX_STATES, value_parser = clap::value_parser!(u64).range(1..=spec::HARD_MAX_STATES))]
    max_states: u64,
}

pub fn run(args: &CompileArgs) -> u8 {
    let outputs = [
        ("-o", args.output.as_deref()),
        ("--dot", args.dot.as_deref()),
        ("--certificate", args.certificate.as_deref()),
    ];
    if let Err(c) = check_outputs(&[&args.spec], &outputs) {
        return c;
    }
    let start = std::time::Instant::now();
    let model = match load_model_until(&args.spec, args.max_states, args.timeout.map(|t| start + t)) {
        Ok(m) => m,
        Err(c) => return c,
    };
    if args.max_literals > 6 {
        eprintln!("error: --max-literals takes 0 to 6");
        return EXIT_INPUT;
    }
    if args.max_literals_for_termination > 6 {
        eprintln!("error: --max-literals-for-termination takes 0 to 6");
        return EXIT_INPUT;
    }
    let time_limit = time_left(start, args.timeout);
    let progress = std::sync::Arc::new(compile::search::SearchProgress::default());
    let opts = CompileOptions {
        max_literals: args.max_literals,
        max_literals_for_termination: args.max_literals_for_termination,
        realise_exactly: !args.no_exact_realisation,
        search: compile::search::SearchOptions {
            use_bound: !args.no_bound,
            max_nodes: args.max_nodes.max(1),
            max_stall_nodes: args.max_stall_nodes.max(1),
            max_second_phase_nodes: args.max_second_phase_nodes.max(1),
            time_limit,
            progress: Some(progress.clone()),
            ..Default::default()
        },
        partial: args.partial,
        repair_terminating: args.repair_terminating,
        repair_races: !args.keep_races,
        repair_possible_races: !args.keep_possible_races,
        forced_progress: !args.no_forced_progress,
        max_memory: (args.max_memory_mib << 20).min(super::common::memory_ceiling().unwrap_or(u64::MAX)),
        ..Default::default()
    };
    let spinner = super::common::SearchSpinner::start("compiling", progress, start);
    let result = compile::compile(&model, &opts);
    drop(spinner);
    let c = match result {
        Ok(c) => c,
        Err(f) => {
            let lines = f.details();
            if args.json {
                println!(
                    "{}",
                    serde_json::json!({ "compiled": false, "error": f.to_string(), "detail": lines })
                );
            } else {
                println!("{f}");
                for l in lines {
                    println!("{l}");
                }
            }
            // A limit is not an answer: exit 3, as `verify` does.
            return match f {
                compile::Failure::Stopped { .. } | compile::Failure::Verify(_) => EXIT_STOPPED,
                _ => EXIT_FAIL,
            };
        }
    };
    let file = c.ran.to_file(&model);
    let verdict = c.report.verdict;
    let meets = match args.require {
        super::verify::Require::Strong => verdict == Verdict::Strong,
        super::verify::Require::Terminating => matches!(verdict, Verdict::Strong | Verdict::Terminating),
        super::verify::Require::Fair => verdict.is_pass(),
    };
    let explained =
        (args.explain_termination && !matches!(verdict, Verdict::Strong | Verdict::Terminating)).then(|| {
            compile::explain::possible_rules_in_the_way(
                &model,
                &opts,
                compile::explain::DEFAULT_MAX_COMPILES,
                args.timeout.map(|t| start + t),
            )
        });
    if args.json {
        let j = serde_json::json!({
            "compiled": true,
            "meets_require": meets,
            "class": if verdict.is_pass() { verdict.as_str() } else { compile::class_name(c.class) },
            "searched_class": if matches!(c.optimality, Optimality::FoundByFairSearch { .. }) { "fair" } else { compile::class_name(c.class) },
            "optimality": c.optimality,
            "optimal_steps": c.optimal_steps,
            "steps": c.steps,
            "behaviours": c.n_behaviours,
            "literals": c.n_literals,
            "verdict": c.report.verdict,
            "termination_note": c.termination_note,
            "literals_widened": c.literals_widened.map(|(from, to)| serde_json::json!({"from": from, "to": to})),
            "decision_list": c.decision_list,
            "termination_blockers": c.termination_blockers.as_ref().map(|b| {
                let text = std::fs::read_to_string(&args.spec).unwrap_or_default();
                let src = ranc::diag::Source::new(&args.spec, text);
                serde_json::json!({
                    "undecided_states": b.n_undecided,
                    "rules": b.n_rules,
                    "top": b.top.iter().map(|r| {
                        let span = model.actions[r.action_idx].rules[r.rule_idx].span;
                        serde_json::json!({
                            "action": r.action,
                            "line": src.line_col(span.start).0,
                            "rule": model.rule_text(&model.actions[r.action_idx].rules[r.rule_idx]),
                            "states": r.n_states,
                            "idle_states": r.n_idle,
                            "may_increase": r.may_increase,
                        })
                    }).collect::<Vec<_>>(),
                })
            }),
            "network": file,
            "stats": c.stats,
        });
        let mut j = j;
        if let Some(r) = &c.races {
            j["races"] = serde_json::to_value(r).expect("serializes");
        }
        if let Some(f) = &c.forced {
            j["forced"] = serde_json::to_value(f).expect("serializes");
        }
        if let Some(e) = &explained {
            let text = std::fs::read_to_string(&args.spec).unwrap_or_default();
            j["possible_rules_in_the_way"] = explain_json(&model, e, &text);
        }
        println!("{}", serde_json::to_string_pretty(&j).expect("serializes"));
    } else {
        print_network(&model, &c, args.stats);
        // The spec's text, once, for the lines of the rules named below.
        let text = if c.termination_blockers.is_some() || explained.is_some() {
            std::fs::read_to_string(&args.spec).unwrap_or_default()
        } else {
            String::new()
        };
        if let Some(b) = &c.termination_blockers {
            for l in blocker_lines(&model, b, &text) {
                println!("{l}");
            }
        }
        if let Some(e) = &explained {
            for l in explain_lines(&model, e, &text) {
                println!("{l}");
            }
        }
        if verdict == Verdict::Fair {
            println!("WARNING: this network relies on fairness: a run can cycle forever unless every outcome eventually happens; this cycle is not broken by any decreasing quantity:");
            for (i, cex) in c.report.counterexamples.iter().enumerate() {
                print!("{}", render::counterexample(&model, &c.ran, i + 1, cex));
            }
            println!("  help: state the progress the abstraction hides (`dec`, `keep`, `measure`; docs/language.md), or restructure the rules");
        }
    }
    if !meets {
        let needed = match args.require {
            super::verify::Require::Strong => "strong",
            super::verify::Require::Terminating => "terminating",
            super::verify::Require::Fair => "fair",
        };
        eprintln!(
            "error: --require {needed}, and the best network found is {} (nothing written)",
            verdict.as_str()
        );
        if let Some(n) = &c.termination_note {
            eprintln!("  note: {n}");
        }
        return EXIT_FAIL;
    }
    let ran_text = serde_json::to_string_pretty(&file).expect("RAN serializes") + "\n";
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
    if c.report.verdict.is_pass() {
        0
    } else {
        eprintln!(
            "internal error: the verifier rejects the compiled network ({}); please report this",
            c.report.verdict.as_str()
        );
        EXIT_FAIL
    }
}

/// Some rule has a `rate` or `ticks`, so the expected objective is weighed (docs/semantics.md).
fn weighed(model: &Model) -> bool {
    model
        .actions
        .iter()
        .any(|a| a.rules.iter().any(|r| r.rate.is_some() || r.ticks.is_some()))
}

/// Each rule of `rules` as (line in the spec, its text).
fn rule_lines(model: &Model, rules: &[compile::explain::RuleRef], text: &str) -> Vec<(usize, String, String)> {
    let src = ranc::diag::Source::new(&model.source, text);
    rules
        .iter()
        .map(|&(a, k)| {
            let rule = &model.actions[a].rules[k];
            (
                src.line_col(rule.span.start).0,
                model.actions[a].name.clone(),
                model.rule_text(rule),
            )
        })
        .collect()
}

/// What `--explain-termination` found, as the text output's lines.
fn explain_lines(model: &Model, e: &compile::explain::InTheWay, text: &str) -> Vec<String> {
    use compile::explain::InTheWay;
    match e {
        InTheWay::Nothing => vec!["  explained: the layers build a terminating policy already; no network of the search space realises it (--max-literals-for-termination)".to_string()],
        InTheWay::NotOnlyPossible => vec!["  explained: even without every `possible` rule the layers leave states undecided: firm rules are in the way too".to_string()],
        InTheWay::Stopped(why) => vec![format!("  explained: stopped: {why}")],
        InTheWay::Rules(rules) => {
            let mut out = vec![if rules.len() == 1 {
                "  explained: without this `possible` rule the layers decide every state:".to_string()
            } else {
                format!(
                    "  explained: without these {} `possible` rules the layers decide every state, and without any {} of them they do not:",
                    rules.len(),
                    rules.len() - 1
                )
            }];
            for (line, action, rule) in rule_lines(model, rules, text) {
                out.push(format!("    {}:{line}: {action}: {rule}", model.source));
            }
            out.push("  help: such an outcome must be safe and its cycles broken though no network relies on it; if it cannot happen, take it out (for a plant, make it not happen); if it can, say what it does to a quantity the others decrease".to_string());
            out
        }
    }
}

/// What `--explain-termination` found, as JSON.
fn explain_json(model: &Model, e: &compile::explain::InTheWay, text: &str) -> serde_json::Value {
    use compile::explain::InTheWay;
    match e {
        InTheWay::Nothing => serde_json::json!({"found": "nothing"}),
        InTheWay::NotOnlyPossible => serde_json::json!({"found": "not_only_possible"}),
        InTheWay::Stopped(why) => serde_json::json!({"found": "stopped", "why": why}),
        InTheWay::Rules(rules) => serde_json::json!({
            "found": "rules",
            "rules": rule_lines(model, rules, text)
                .into_iter()
                .map(|(line, action, rule)| serde_json::json!({"line": line, "action": action, "rule": rule}))
                .collect::<Vec<_>>(),
        }),
    }
}

/// The network table, what is proven of it, the verifier's summary and the
/// statistics.
/// The rules in the way of a terminating policy ([`compile::repair::blockers`]), as the text
/// output's lines: each with its line in the spec (`text`, the spec's source).
pub fn blocker_lines(model: &Model, b: &compile::repair::Blockers, text: &str) -> Vec<String> {
    let src = ranc::diag::Source::new(&model.source, text);
    let mut out = vec![format!(
        "  in the way: of the {} the layers left undecided, the rules of each one's preferred action that lead to another of them ({} in all{}):",
        ranc::text::count(b.n_undecided as u64, "state", "states"),
        ranc::text::count(b.n_rules as u64, "rule", "rules"),
        if b.n_rules > b.top.len() { format!(", the first {} here", b.top.len()) } else { String::new() }
    )];
    for r in &b.top {
        let rule = &model.actions[r.action_idx].rules[r.rule_idx];
        let mut what = Vec::new();
        if !r.may_increase.is_empty() {
            what.push(format!("may increase {}", r.may_increase.join(", ")));
        }
        if r.n_idle > 0 {
            what.push(format!("decreases nothing in {}", r.n_idle));
        }
        let mut rule_text = model.rule_text(rule);
        if rule_text.chars().count() > MAX_RULE_CHARS {
            rule_text = rule_text.chars().take(MAX_RULE_CHARS).collect::<String>() + "...";
        }
        out.push(format!(
            "    {}:{}: {} in {}{}: {rule_text}",
            model.source,
            src.line_col(rule.span.start).0,
            r.action,
            ranc::text::count(r.n_states as u64, "state", "states"),
            if what.is_empty() {
                String::new()
            } else {
                format!(" ({})", what.join("; "))
            },
        ));
    }
    out.push("  help: say what such an outcome does to a quantity the others decrease (`dec`, `keep`), or narrow its condition; the layers are built greedily, so this names where they stopped, not a proof that these rules alone are the cause".to_string());
    out
}

/// A rule's text in [`blocker_lines`] is cut after this many characters.
const MAX_RULE_CHARS: usize = 100;

fn print_network(model: &Model, c: &Compiled, stats: bool) {
    println!(
        "network for spec `{}`: {}, {} (highest priority first)",
        model.name,
        ranc::text::count(c.n_behaviours as u64, "behaviour", "behaviours"),
        ranc::text::count(c.n_literals as u64, "stimulus literal", "stimulus literals")
    );
    if let Some(d) = &c.ran.domain {
        println!(
            "partial: for the states where some policy works: {}",
            model.formula_text(d)
        );
    }
    print!("{}", compile::emit::table(model, &c.ran));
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
            if c.class == compile::policy::Class::Strong {
                "worst-case"
            } else if weighed(model) {
                "expected (outcomes weighed by the rules' rates)"
            } else {
                "expected (outcomes equally likely)"
            },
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
        Optimality::Terminating { proven, reason, fair_steps } => println!(
            "the fair class's best network ({fair_steps:.3} expected steps summed over all states) relies on fairness; this is the {} terminating network: {:.3} expected steps{}",
            if *proven { "best" } else { "best found (NOT PROVEN)" },
            c.steps,
            match reason {
                Some(r) => format!(" (the search stopped by the {r})"),
                None => String::new(),
            }
        ),
        Optimality::Repaired { changes, searched, fair_steps } => println!(
            "the fair class's best network ({fair_steps:.3} expected steps summed over all states) relies on fairness, and {searched}; this network realises its policy with {changes} {} changed until every cycle is broken by a decreasing quantity: terminating, {:.3} expected steps (NOT PROVEN the best terminating network)",
            if *changes == 1 { "decision" } else { "decisions" },
            c.steps
        ),
        Optimality::Layered { searched, fair_steps, exact } => println!(
            "the fair class's best network ({fair_steps:.3} expected steps summed over all states) relies on fairness, and {searched}; this network realises a policy built layer by layer so that every cycle is broken by a decreasing quantity{}: terminating, {:.3} expected steps (NOT PROVEN the best terminating network)",
            match exact {
                Some(e) => format!(" ({}; this network is {})", e.why, decision_list_text(c, e)),
                None => String::new(),
            },
            c.steps
        ),
        Optimality::RaceFree { changes, fair_steps } => println!(
            "the fair class's network ({fair_steps:.3} expected steps summed over all states) relies on fairness and waits on races (below); this network realises its policy with {} changed: fair, {:.3} expected steps (NOT PROVEN the best network without races)",
            ranc::text::count(*changes as u64, "decision", "decisions"),
            c.steps
        ),
        Optimality::FoundByFairSearch { strong_search } => println!(
            "NOT PROVEN OPTIMAL: a strong network ({:.3} worst-case steps summed over all states; the least any policy takes is {:.3}), found by the fair class's search after the strong class's search ended without one ({strong_search})",
            c.steps, c.optimal_steps
        ),
        Optimality::Unproven { lower_bound, reason } => println!(
            "NOT PROVEN OPTIMAL: stopped by the {reason}; best found has {}, at least {lower_bound} are needed (gap {})",
            ranc::text::count(c.n_behaviours as u64, "behaviour", "behaviours"),
            c.n_behaviours.saturating_sub(*lower_bound)
        ),
    }
    if let Some(n) = &c.strong_note {
        println!("{n}");
    }
    if let (Some(e), false) = (&c.decision_list, matches!(c.optimality, Optimality::Layered { .. })) {
        // The layered text says it; a decision list that verified `strong` is said here.
        println!(
            "this network is {} (the layers' terminating policy: {})",
            decision_list_text(c, e),
            e.why
        );
    }
    if let Some((from, to)) = c.literals_widened {
        println!(
            "stimuli of up to {}: with {from} (--max-literals) no network realised the terminating policy, so the compile ran again with more (--max-literals-for-termination)",
            ranc::text::count(to as u64, "literal", "literals")
        );
    }
    if let Some(n) = &c.termination_note {
        println!("no terminating network: {n}");
    }
    if let Some(r) = &c.races {
        print_races(model, r, c.steps);
    }
    if let Some(f) = &c.forced {
        println!(
            "forced progress: {} no firm way to the goal; the network decides {} so that no run can stay there (SIEVE, and fairness only where a firm way out is at hand; the expected steps count every outcome there as equally likely, `possible` ones too){}",
            ranc::text::count(f.n_states + f.n_left, "state has", "states have"),
            if f.n_left == 0 { "all of them".to_string() } else { ranc::text::count(f.n_states, "of them", "of them") },
            if f.n_left == 0 { String::new() } else { format!("; {} left without a policy", ranc::text::count(f.n_left, "state is", "states are")) }
        );
        println!("  forced at: {}", f.region.join("; "));
    }
    if c.class != compile::policy::Class::Strong && weighed(model) {
        println!(
            "note: the expected steps weigh each outcome by its rule's `rate` where rules have one{}",
            if model.actions.iter().any(|a| a.rules.iter().any(|r| r.ticks.is_some())) {
                ", and count ticks (`ticks`) instead of steps: the figures are expected ticks"
            } else {
                ""
            }
        );
    }
    if let Some(pi) = c.stats.expected_steps.filter(|pi| !pi.converged()) {
        if !pi.stable {
            println!(
                "note: the expected steps may not be the optimum: policy iteration stopped after {} rounds (the limit)",
                pi.rounds
            );
        } else {
            println!(
                "note: the expected steps are lower bounds: a component of {} states was solved by sweeps, stopped after {} sweeps (the limit) with a last change of {:e}",
                pi.solve.largest_component, pi.solve.sweeps, pi.solve.residual
            );
        }
    }
    println!("verified independently:");
    print!("{}", render::summary(model, &c.report));
    if stats {
        let s = &c.stats;
        println!("stats: {} variants, {} candidates ({} distinct); {} nodes, {} pruned by bound, {} pruned by dominance, {} LP solves, {} incumbents (the last at node {}); root lower bound {}; second phase: {} nodes",
            s.n_variants, s.n_candidates, s.search.distinct_candidates, s.search.nodes, s.search.pruned_by_bound, s.search.pruned_by_dominance, s.search.lp_solves, s.search.incumbents, s.search.last_incumbent_node, s.root_lower_bound, s.search.second_phase_nodes);
        for (phase, ms) in &s.timings_ms {
            println!("  {phase}: {ms:.1} ms");
        }
    }
}

/// The race repair's lines: how many races, what was changed, where they were.
fn print_races(model: &ranc::Model, r: &compile::RaceRepair, steps: f64) {
    let states = |n: usize| ranc::text::count(n as u64, "state", "states");
    let mut kinds = Vec::new();
    if r.races > 0 || r.on_possible == 0 {
        kinds.push(format!("{} on a race a deterministic plant can lose for ever (an outcome no nearer the goal that the next decision undoes at once, changing nothing for good)", states(r.races)));
    }
    if r.on_possible > 0 {
        kinds.push(format!("{} on a race through a `possible` outcome (where the plant gives it, it gives it every time; the decision that undoes it is what changes)", states(r.on_possible)));
    }
    let waited = format!("races: the fair network waited in {}", kinds.join(", and in "));
    match &r.not_taken {
        None => println!(
            "{waited}; {} changed in {}, to an action whose own firm rules move on from there; {} left; this network takes {steps:.3} expected steps summed over all states, the fair network {:.3}",
            ranc::text::count(r.changes as u64, "decision", "decisions"),
            ranc::text::count(r.rounds as u64, "round", "rounds"),
            r.left,
            r.fair_steps
        ),
        Some(why) => println!("{waited}; not repaired: {why}"),
    }
    let mut set = ranc::bitset::Bitset::new(model.n_valuations);
    for &s in &r.race_states {
        set.set(s);
    }
    let space = model.space_set();
    println!(
        "  races at: {}",
        ranc::verify::describe(model, &set, &space, 4).join("; ")
    );
}

/// "a decision list built for it, N behaviours with stimuli of up to K literals, beyond
/// --max-literals": what the output says of a network `compile::exact` built.
fn decision_list_text(c: &ranc::compile::Compiled, e: &ranc::compile::ExactList) -> String {
    format!(
        "a decision list built for it, {} with stimuli of up to {}, beyond --max-literals",
        ranc::text::count(c.n_behaviours as u64, "behaviour", "behaviours"),
        ranc::text::count(e.most_literals as u64, "literal", "literals"),
    )
}
