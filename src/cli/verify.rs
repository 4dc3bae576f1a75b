//! `ranc verify` and `ranc check-cert`: the independent verifier and the
//! certificate checker.

use super::common::{
    check_outputs, load_model_until, load_ran, read_file, seconds, time_left, write_file, EXIT_FAIL, EXIT_INPUT,
    EXIT_STOPPED,
};
use clap::ValueEnum;
use ranc::spec;
use ranc::verify::{self, cert, render, Verdict, VerifyOptions};
use std::time::Duration;

#[derive(Clone, Copy, ValueEnum, PartialEq, Eq)]
pub enum Require {
    Strong,
    Terminating,
    Fair,
}

#[derive(clap::Args)]
pub struct VerifyArgs {
    /// The spec (a .bnet file).
    spec: String,
    /// The network (a RAN file, ran/1 JSON).
    ran: String,
    /// Write the certificate (a rank per state) as JSON.
    #[arg(long, value_name = "FILE")]
    certificate: Option<String>,
    /// The verdict needed to pass (strong > terminating > fair): `terminating` fails a network that
    /// relies on fairness, `strong` also one that only terminates.
    #[arg(long, value_enum, default_value = "fair")]
    require: Require,
    /// One counterexample per failing region, not just the shortest.
    #[arg(long)]
    all: bool,
    /// Print the report as JSON.
    #[arg(long)]
    json: bool,
    /// The largest state space (valuations) to build: 1 to 2^32.
    #[arg(long, default_value_t = spec::DEFAULT_MAX_STATES, value_parser = clap::value_parser!(u64).range(1..=spec::HARD_MAX_STATES))]
    max_states: u64,
    /// Refuse, before allocating, a verification that needs more memory
    /// than this (MiB, 1 to 2^20).
    #[arg(long = "max-memory", value_name = "MIB", default_value_t = verify::DEFAULT_MAX_MEMORY >> 20, value_parser = clap::value_parser!(u64).range(1..=1 << 20))]
    max_memory_mib: u64,
    /// Stop after this many seconds, with the stop reason (more than 0, at
    /// most 1 000 000).
    #[arg(long, value_name = "SECONDS", value_parser = seconds)]
    timeout: Option<Duration>,
}

#[derive(clap::Args)]
pub struct CheckCertArgs {
    /// The spec (a .bnet file).
    spec: String,
    /// The network (a RAN file).
    ran: String,
    /// The certificate `ranc verify --certificate` wrote.
    cert: String,
    /// The largest state space (valuations) to check: 1 to 2^32.
    #[arg(long, default_value_t = spec::DEFAULT_MAX_STATES, value_parser = clap::value_parser!(u64).range(1..=spec::HARD_MAX_STATES))]
    max_states: u64,
    /// Stop after this many seconds (more than 0, at most 1 000 000), exit 3.
    #[arg(long, value_name = "SECONDS", value_parser = seconds)]
    timeout: Option<Duration>,
}

pub fn run(args: &VerifyArgs) -> u8 {
    if let Err(c) = check_outputs(
        &[&args.spec, &args.ran],
        &[("--certificate", args.certificate.as_deref())],
    ) {
        return c;
    }
    let start = std::time::Instant::now();
    let deadline = args.timeout.map(|t| start + t);
    let (model, ran) = match load_spec_and_network(&args.spec, &args.ran, args.max_states, deadline) {
        Ok(x) => x,
        Err(c) => return c,
    };
    let time_limit = time_left(start, args.timeout);
    let (require, all, json) = (args.require, args.all, args.json);
    let opts = VerifyOptions {
        max_states: args.max_states,
        time_limit,
        max_counterexamples: if all { 64 } else { 1 },
        max_memory: (args.max_memory_mib << 20).min(super::common::memory_ceiling().unwrap_or(u64::MAX)),
    };
    let report = match verify::verify(&model, &ran, &opts) {
        Ok(r) => r,
        Err(stop) => {
            if json {
                println!("{}", serde_json::json!({ "verdict": null, "stopped": stop }));
            }
            eprintln!("stopped without a verdict: {stop}");
            return EXIT_STOPPED;
        }
    };
    let pass = match require {
        Require::Fair => report.verdict.is_pass(),
        Require::Terminating => matches!(report.verdict, Verdict::Strong | Verdict::Terminating),
        Require::Strong => report.verdict == Verdict::Strong,
    };
    if json {
        println!(
            "{}",
            serde_json::to_string_pretty(
                &serde_json::json!({ "pass": pass, "report": render::report_json(&model, &ran, &report) })
            )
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
        if !pass && report.verdict.is_pass() {
            let needed = if require == Require::Strong {
                "strong"
            } else {
                "terminating"
            };
            println!(
                "fail: --require {needed}, and the network is only {}",
                report.verdict.as_str()
            );
        }
    }
    if let Some(path) = &args.certificate {
        match cert::Certificate::from_report(&model, &ran, &report) {
            Some(c) => {
                let text = serde_json::to_string(&c).expect("certificate serializes");
                if let Err(c) = write_file(path, &(text + "\n")) {
                    return c;
                }
            }
            None => eprintln!("no certificate: the network fails"),
        }
    }
    if pass {
        0
    } else {
        EXIT_FAIL
    }
}

/// The spec and the network on it, with their diagnostics printed.
fn load_spec_and_network(
    spec: &str,
    ran: &str,
    max_states: u64,
    deadline: Option<std::time::Instant>,
) -> Result<(ranc::Model, ranc::ran::Ran), u8> {
    let model = load_model_until(spec, max_states, deadline)?;
    let ran = load_ran(&model, ran)?;
    Ok((model, ran))
}

pub fn check_cert(args: &CheckCertArgs) -> u8 {
    let deadline = args.timeout.map(|t| std::time::Instant::now() + t);
    let (model, ran) = match load_spec_and_network(&args.spec, &args.ran, args.max_states, deadline) {
        Ok(x) => x,
        Err(c) => return c,
    };
    let text = match read_file(&args.cert) {
        Ok(t) => t,
        Err(c) => return c,
    };
    let c: cert::Certificate = match serde_json::from_str(&text) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("error: `{}` is not a certificate: {e}", args.cert);
            return EXIT_INPUT;
        }
    };
    match cert::check_within(&model, &ran, &c, deadline) {
        Ok(v) => {
            println!(
                "certificate accepted: the network is {} ({} valuations checked)",
                v.as_str(),
                model.n_valuations
            );
            0
        }
        Err(cert::CheckError::Rejected(r)) => {
            println!("certificate rejected: {r}");
            EXIT_FAIL
        }
        Err(cert::CheckError::TimeLimit) => {
            eprintln!("stopped without an answer: time limit (while checking the ranks)");
            EXIT_STOPPED
        }
    }
}
