//! What every command shares: loading specs and networks with diagnostics,
//! writing files, option values, progress bars.

use indicatif::{ProgressBar, ProgressStyle};
use ranc::diag::{self, Diagnostic, Source};
use ranc::model::Model;
use ranc::spec::{self, CheckOptions};
use std::io::IsTerminal;
use std::time::Duration;

/// Exit codes: 0 success, 1 errors in the spec or a failing network, 2
/// usage, I/O or input errors, 3 verify stopped by a limit.
pub const EXIT_FAIL: u8 = 1;
pub const EXIT_INPUT: u8 = 2;
pub const EXIT_STOPPED: u8 = 3;

pub fn color() -> bool {
    std::io::stderr().is_terminal()
}

/// Loads and checks a spec, printing diagnostics; `Err(exit code)` on failure.
pub fn load_model(path: &str, max_states: u64) -> Result<Model, u8> {
    let (source, diags) = spec::read_source(path).map_err(|e| {
        eprintln!("error: {e}");
        EXIT_INPUT
    })?;
    let checked = spec::check_source(source, diags, &CheckOptions { max_states });
    let errors: Vec<Diagnostic> = checked.diags.iter().filter(|d| d.is_error()).cloned().collect();
    if !errors.is_empty() {
        diag::print_stderr(&checked.source, &errors, color());
        eprintln!("error: `{path}` has errors; run `ranc check {path}` for all diagnostics");
        return Err(EXIT_INPUT);
    }
    checked.model.ok_or(EXIT_INPUT)
}

pub fn load_ran(model: &Model, path: &str) -> Result<ranc::ran::Ran, u8> {
    let text = read_file(path)?;
    let src = Source::new(path, text);
    ranc::ran::load(model, &src).map_err(|diags| {
        diag::print_stderr(&src, &diags, color());
        EXIT_INPUT
    })
}

pub fn read_file(path: &str) -> Result<String, u8> {
    std::fs::read_to_string(path).map_err(|e| {
        eprintln!("error: cannot read `{path}`: {e}");
        EXIT_INPUT
    })
}

pub fn write_file(path: &str, text: &str) -> Result<(), u8> {
    std::fs::write(path, text).map_err(|e| {
        eprintln!("error: cannot write `{path}`: {e}");
        EXIT_INPUT
    })
}

/// `--timeout SECONDS`: a positive, finite number of seconds.
pub fn timeout(seconds: Option<f64>) -> Result<Option<Duration>, u8> {
    match seconds {
        None => Ok(None),
        Some(t) => match Duration::try_from_secs_f64(t) {
            Ok(d) if t > 0.0 => Ok(Some(d)),
            _ => {
                eprintln!("error: --timeout must be a positive number of seconds");
                Err(EXIT_INPUT)
            }
        },
    }
}

/// A progress bar on standard error, drawn only on a terminal; the
/// returned closure takes the count done so far.
pub fn progress(label: &'static str, total: u64) -> impl Fn(u64) + Sync {
    let bar = if std::io::stderr().is_terminal() {
        let b = ProgressBar::new(total);
        let style = ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} ({eta})")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("#>-");
        b.set_style(style);
        b.set_message(label);
        b
    } else {
        ProgressBar::hidden()
    };
    move |k: u64| {
        bar.set_position(k.min(total));
        if k >= total {
            bar.finish();
        }
    }
}
