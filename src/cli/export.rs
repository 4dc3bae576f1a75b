//! `ranc export`: a verified network in the formats other tools read (BehaviorTree.CPP v4 XML,
//! Promela for SPIN, Graphviz, the RAN file itself, the per-state table).

use super::common::{check_outputs, load_model, load_ran, write_file, EXIT_FAIL, EXIT_INPUT};
use clap::ValueEnum;
use ranc::spec;
use ranc::verify::{self, VerifyOptions};

#[derive(Clone, Copy, ValueEnum, PartialEq, Eq)]
pub enum Format {
    /// BehaviorTree.CPP v4 XML, with a TreeNodesModel for Groot2.
    Btcpp,
    /// The closed loop as a Promela model for SPIN.
    Promela,
    /// Graphviz: the behaviours and their suppressions (what `ranc compile --dot` writes).
    Dot,
    /// The RAN file (`ran/1` JSON).
    Json,
    /// Every state with the behaviour that fires there and its action's successors, one JSON
    /// object per line.
    States,
}

#[derive(clap::Args)]
pub struct ExportArgs {
    /// The spec the network was compiled for.
    spec: String,
    /// The network (a RAN file).
    ran: String,
    /// The output format.
    #[arg(long, value_enum)]
    format: Format,
    /// The file to write (default: standard output).
    #[arg(short = 'o', long = "output", value_name = "FILE")]
    output: Option<String>,
    /// Overwrite the output file if it exists.
    #[arg(long)]
    force: bool,
    /// The largest state space (valuations) to build: 1 to 2^32.
    #[arg(long, default_value_t = spec::DEFAULT_MAX_STATES, value_parser = clap::value_parser!(u64).range(1..=spec::HARD_MAX_STATES))]
    max_states: u64,
}

pub fn run(args: &ExportArgs) -> u8 {
    if check_outputs(&[&args.spec, &args.ran], &[("-o", args.output.as_deref())]).is_err() {
        return EXIT_INPUT;
    }
    if let Some(out) = &args.output {
        if std::path::Path::new(out).exists() && !args.force {
            eprintln!("error: `{out}` exists; not overwriting it (nothing was written)");
            eprintln!("hint: pass --force to overwrite it");
            return EXIT_INPUT;
        }
    }
    let model = match load_model(&args.spec, args.max_states) {
        Ok(m) => m,
        Err(code) => return code,
    };
    let ran = match load_ran(&model, &args.ran) {
        Ok(r) => r,
        Err(code) => return code,
    };
    // An export hands the network to other tools: say what ranc's verifier thinks of it first.
    let verdict = match verify::verify(&model, &ran, &VerifyOptions::default()) {
        Ok(report) => report.verdict,
        Err(stop) => {
            eprintln!("error: the network could not be verified: {stop}");
            return EXIT_FAIL;
        }
    };
    let text = match args.format {
        Format::Btcpp => ranc::export::btcpp::xml(&model, &ran),
        Format::Promela => match ranc::export::promela::model_text(&model, &ran) {
            Ok(t) => t,
            Err(e) => {
                eprintln!("error: {e}");
                return EXIT_INPUT;
            }
        },
        Format::Dot => ranc::compile::emit::dot(&model, &ran),
        Format::Json => {
            let mut t = serde_json::to_string_pretty(&ran.to_file(&model)).expect("a RAN file serializes");
            t.push('\n');
            t
        }
        Format::States => ranc::export::states(&model, &ran),
    };
    match &args.output {
        Some(out) => {
            if let Err(code) = write_file(out, &text) {
                return code;
            }
            eprintln!("the network verifies as `{}`", verdict.as_str());
        }
        None => print!("{text}"),
    }
    if !verdict.is_pass() {
        eprintln!(
            "warning: the network fails verification (`{}`); the export says what it does, not that it works",
            verdict.as_str()
        );
    }
    0
}
