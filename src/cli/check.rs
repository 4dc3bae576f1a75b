//! `ranc check`: parse and check spec files, report every diagnostic.

use super::common::{check_outputs, color, EXIT_FAIL, EXIT_INPUT};
use clap::ValueEnum;
use ranc::diag::{self, Diagnostic, Source};
use ranc::spec::{self, CheckOptions};
use ranc::text::count;

#[derive(Clone, Copy, ValueEnum, PartialEq, Eq)]
pub enum Format {
    Human,
    Json,
}

#[derive(clap::Args)]
pub struct CheckArgs {
    #[arg(required = true)]
    /// The spec files (.bnet) to check.
    files: Vec<String>,
    /// How to print diagnostics.
    #[arg(long, value_enum, default_value = "human")]
    format: Format,
    /// Write the checked model as JSON (one spec only).
    #[arg(long, value_name = "FILE")]
    emit_model: Option<String>,
    /// The largest state space (valuations) to build: 1 to 2^32.
    #[arg(long, default_value_t = spec::DEFAULT_MAX_STATES, value_parser = clap::value_parser!(u64).range(1..=spec::HARD_MAX_STATES))]
    max_states: u64,
}

fn print_diags(src: &Source, diags: &[Diagnostic], format: Format) {
    match format {
        Format::Human => diag::print_stderr(src, diags, color()),
        Format::Json => print!("{}", diag::render_json(src, diags)),
    }
}

pub fn run(args: &CheckArgs) -> u8 {
    let inputs: Vec<&str> = args.files.iter().map(|f| f.as_str()).collect();
    if let Err(c) = check_outputs(&inputs, &[("--emit-model", args.emit_model.as_deref())]) {
        return c;
    }
    let (files, format, emit_model, max_states) =
        (&args.files, args.format, args.emit_model.as_deref(), args.max_states);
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
                worst = EXIT_INPUT;
                continue;
            }
        };
        let checked = spec::check_source(
            source,
            diags,
            &CheckOptions {
                max_states,
                ..Default::default()
            },
        );
        print_diags(&checked.source, &checked.diags, format);
        if checked.has_errors() {
            if format == Format::Human {
                let errors = checked.diags.iter().filter(|d| d.is_error()).count() as u64;
                let warnings = checked.diags.len() as u64 - errors;
                let mut line = format!("{path}: {}", count(errors, "error", "errors"));
                if warnings > 0 {
                    line.push_str(&format!(", {}", count(warnings, "warning", "warnings")));
                }
                eprintln!("{line}");
            }
            worst = worst.max(EXIT_FAIL);
            continue;
        }
        if let Some(model) = &checked.model {
            if format == Format::Human {
                let n_states = model.space_set().count();
                let n_rules: usize = model.actions.iter().map(|a| a.rules.len()).sum();
                let warnings = checked.diags.len();
                println!(
                    "{path}: ok: spec `{}`, {}, {} ({}), {}, {}{}",
                    model.name,
                    count(model.sensors.len() as u64, "sensor", "sensors"),
                    count(n_states, "state", "states"),
                    count(model.n_valuations, "valuation", "valuations"),
                    count(model.actions.len() as u64, "action", "actions"),
                    count(n_rules as u64, "rule", "rules"),
                    if warnings > 0 {
                        format!(", {}", count(warnings as u64, "warning", "warnings"))
                    } else {
                        String::new()
                    }
                );
            }
            if let Some(out) = emit_model {
                let json = serde_json::to_string_pretty(model).expect("model serializes");
                if let Err(e) = std::fs::write(out, json + "\n") {
                    eprintln!("error: cannot write `{out}`: {e}");
                    return EXIT_INPUT;
                }
            }
        }
    }
    worst
}
