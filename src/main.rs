//! The `ranc` command line: a thin layer over the library. Each command
//! lives in `cli/` (argument handling and printing only); this file
//! dispatches.

mod cli;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "ranc",
    version,
    about = "Compile robot behaviour rules into a verified reflex action network",
    after_help = "Exit codes, the same for every command:\n  0  success (check: no errors; verify: the verdict required; simulate: the goal reached, by at least one run of a batch)\n  1  a negative answer (a failing network, no network exists, the goal not reached) or errors in a spec\n  2  usage, I/O or input errors (a bad flag value, a missing file, a file that does not load, an output that would overwrite an input)\n  3  stopped by a limit (--timeout, --max-nodes, --max-memory), with the limit and the phase named (a spec over --max-states is an error in the spec: exit 1)\n\nDocumentation: README.md and docs/ (language.md, semantics.md, interop.md, ...)."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Parse and check spec files; report every error and warning.
    Check(cli::check::CheckArgs),
    /// Print a spec in canonical form.
    Fmt(cli::fmt::FmtArgs),
    /// Verify a network against a spec over every abstract state.
    Verify(cli::verify::VerifyArgs),
    /// Compile a spec into the best network, and verify it.
    Compile(cli::compile::CompileArgs),
    /// Run a network in the bundled rover simulator (compiling the spec when
    /// no network is given).
    Simulate(cli::simulate::SimArgs),
    /// Learn the rules of every action declared without rules, by exploring
    /// the bundled rover simulator, and write the completed spec.
    Learn(cli::learn::LearnArgs),
    /// Write a network for other tools: BehaviorTree.CPP v4 XML, Promela for SPIN, Graphviz,
    /// the RAN file, or the per-state table.
    Export(cli::export::ExportArgs),
    /// Re-check a certificate written by `ranc verify --certificate`.
    CheckCert(cli::verify::CheckCertArgs),
    /// Write a generated spec (and, for the chain family, its network).
    Gen {
        #[command(subcommand)]
        family: cli::gen::GenFamily,
    },
}

fn main() -> ExitCode {
    restore_sigpipe();
    let code = match Cli::parse().command {
        Command::Check(args) => cli::check::run(&args),
        Command::Fmt(args) => cli::fmt::run(&args),
        Command::Verify(args) => cli::verify::run(&args),
        Command::CheckCert(args) => cli::verify::check_cert(&args),
        Command::Gen { family } => cli::gen::run(family),
        Command::Simulate(args) => cli::simulate::run(&args),
        Command::Compile(args) => cli::compile::run(&args),
        Command::Learn(args) => cli::learn::run(&args),
        Command::Export(args) => cli::export::run(&args),
    };
    ExitCode::from(code)
}

/// A closed pipe (`ranc verify ... | head -1`) ends the output quietly, as
/// for any Unix tool: Rust ignores SIGPIPE by default, which turns every
/// later `println!` into a panic.
fn restore_sigpipe() {
    #[cfg(unix)]
    // SAFETY: setting a signal's disposition to the default has no
    // preconditions; nothing else in the process handles SIGPIPE.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}
