//! What every command shares: loading specs and networks with diagnostics,
//! writing files, option values, progress bars.

use indicatif::{ProgressBar, ProgressStyle};
use ranc::diag::{self, Diagnostic, Source};
use ranc::model::Model;
use ranc::spec::{self, CheckOptions};
use std::io::IsTerminal;
use std::time::{Duration, Instant};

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
    load_model_until(path, max_states, None)
}

/// [`load_model`] whose rule-by-rule checks stop at `deadline` (the command's `--timeout`, which
/// counts from the command's start, loading included).
pub fn load_model_until(path: &str, max_states: u64, deadline: Option<Instant>) -> Result<Model, u8> {
    let (source, diags) = spec::read_source(path).map_err(|e| {
        eprintln!("error: {e}");
        EXIT_INPUT
    })?;
    let checked = spec::check_source(source, diags, &CheckOptions { max_states, deadline });
    let errors: Vec<Diagnostic> = checked.diags.iter().filter(|d| d.is_error()).cloned().collect();
    if !errors.is_empty() {
        diag::print_stderr(&checked.source, &errors, color());
        eprintln!("error: `{path}` has errors; run `ranc check {path}` for all diagnostics");
        return Err(EXIT_FAIL);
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

/// The time left of a budget that started at `start`: never zero, so that a budget spent while loading
/// still stops the next phase at its first look at the clock rather than meaning "no limit".
pub fn time_left(start: Instant, limit: Option<Duration>) -> Option<Duration> {
    limit.map(|l| l.saturating_sub(start.elapsed()).max(Duration::from_nanos(1)))
}

pub fn read_file(path: &str) -> Result<String, u8> {
    std::fs::read_to_string(path).map_err(|e| {
        eprintln!("error: cannot read `{path}`: {e}");
        EXIT_INPUT
    })
}

/// Writes an output file and says so on standard error (`wrote PATH`), as every command does for
/// every file it writes.
pub fn write_file(path: &str, text: &str) -> Result<(), u8> {
    std::fs::write(path, text).map_err(|e| {
        eprintln!("error: cannot write `{path}`: {e}");
        EXIT_INPUT
    })?;
    eprintln!("wrote {path}");
    Ok(())
}

/// The longest `--timeout` accepted, in seconds (about 11.6 days).
pub const MAX_TIMEOUT_SECONDS: f64 = 1_000_000.0;

/// `--timeout SECONDS`: a finite number of seconds above 0 and at most
/// [`MAX_TIMEOUT_SECONDS`].
pub fn seconds(text: &str) -> Result<Duration, String> {
    let t: f64 = text
        .trim()
        .parse()
        .map_err(|_| format!("`{text}` is not a number of seconds"))?;
    if !(t.is_finite() && t > 0.0 && t <= MAX_TIMEOUT_SECONDS) {
        return Err(format!(
            "a timeout is more than 0 and at most {MAX_TIMEOUT_SECONDS} seconds, got `{text}`"
        ));
    }
    Ok(Duration::from_secs_f64(t))
}

/// Where a path leads: the file itself when it exists (through links:
/// device and inode on Unix, else the canonical path), or the canonical
/// parent joined with the name for a file still to be written.
fn identity(path: &str) -> Option<(std::path::PathBuf, Option<(u64, u64)>)> {
    let p = std::path::Path::new(path);
    if let Ok(meta) = std::fs::metadata(p) {
        #[cfg(unix)]
        let inode = {
            use std::os::unix::fs::MetadataExt;
            Some((meta.dev(), meta.ino()))
        };
        #[cfg(not(unix))]
        let inode = {
            let _ = meta;
            None
        };
        return Some((std::fs::canonicalize(p).ok()?, inode));
    }
    let parent = match p.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => std::path::Path::new("."),
    };
    Some((std::fs::canonicalize(parent).ok()?.join(p.file_name()?), None))
}

/// Refuses outputs that would overwrite one of the command's inputs (also
/// through a symlink or a hard link) or that name one path twice.
/// `outputs` pairs each flag with its path, when given.
pub fn check_outputs(inputs: &[&str], outputs: &[(&str, Option<&str>)]) -> Result<(), u8> {
    let same = |a: &(std::path::PathBuf, Option<(u64, u64)>), b: &(std::path::PathBuf, Option<(u64, u64)>)| {
        a.0 == b.0 || (a.1.is_some() && a.1 == b.1)
    };
    let ins: Vec<(&str, _)> = inputs.iter().filter_map(|p| Some((*p, identity(p)?))).collect();
    let mut seen: Vec<(&str, _)> = Vec::new();
    for &(flag, path) in outputs {
        let Some(path) = path else { continue };
        let Some(id) = identity(path) else { continue };
        if let Some((input, _)) = ins.iter().find(|(_, i)| same(i, &id)) {
            eprintln!("error: {flag} `{path}` is the input `{input}`; it would be overwritten");
            eprintln!("hint: write the output to another file");
            return Err(EXIT_INPUT);
        }
        if let Some((other, _)) = seen.iter().find(|(_, i)| same(i, &id)) {
            eprintln!("error: {flag} `{path}` and {other} name the same file; one output would replace the other");
            return Err(EXIT_INPUT);
        }
        seen.push((flag, id));
    }
    Ok(())
}

/// Three quarters of the address space the process may use (`ulimit -v`),
/// when it is limited: memory budgets never exceed it, so that a limit is
/// a clear stop and never an allocation abort.
pub fn memory_ceiling() -> Option<u64> {
    #[cfg(unix)]
    {
        let mut lim = libc::rlimit {
            rlim_cur: 0,
            rlim_max: 0,
        };
        // SAFETY: getrlimit writes the struct we own and has no other
        // effect.
        let ok = unsafe { libc::getrlimit(libc::RLIMIT_AS, &mut lim) } == 0;
        if ok && lim.rlim_cur != libc::RLIM_INFINITY {
            // rlim_t is u64 on Linux, not on every Unix.
            #[allow(clippy::unnecessary_cast)]
            return Some((lim.rlim_cur as u64) / 4 * 3);
        }
    }
    None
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

/// The compiler's progress on standard error while it searches, redrawn five times a second: the
/// nodes of the search running now and the best network found so far. Drawn only on a terminal
/// (quiet when piped); cleared when dropped.
pub struct SearchSpinner {
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl SearchSpinner {
    /// Draws `label: ...` once a search has started (nothing before: a bar of its own may be showing).
    pub fn start(
        label: &'static str,
        progress: std::sync::Arc<ranc::compile::search::SearchProgress>,
        start: Instant,
    ) -> SearchSpinner {
        use std::sync::atomic::{AtomicBool, Ordering};
        let stop = std::sync::Arc::new(AtomicBool::new(false));
        if !std::io::stderr().is_terminal() {
            return SearchSpinner { stop, thread: None };
        }
        let flag = stop.clone();
        let thread = std::thread::spawn(move || {
            let bar = ProgressBar::new_spinner();
            // Nothing for the first second: a quick compile shows no flicker.
            let mut waited = 0;
            while !flag.load(Ordering::Relaxed) {
                std::thread::sleep(std::time::Duration::from_millis(200));
                waited += 1;
                let nodes = progress.nodes.load(Ordering::Relaxed);
                if waited < 5 || nodes == 0 {
                    continue;
                }
                let best = progress.best_behaviours.load(Ordering::Relaxed);
                bar.set_message(format!(
                    "{label}: {:.0} s; search nodes {} (second phase {}); best so far: {}",
                    start.elapsed().as_secs_f64(),
                    nodes,
                    progress.second_phase_nodes.load(Ordering::Relaxed),
                    if best == 0 {
                        "none yet".to_string()
                    } else {
                        ranc::text::count(best, "behaviour", "behaviours")
                    }
                ));
                bar.tick();
            }
            bar.finish_and_clear();
        });
        SearchSpinner {
            stop,
            thread: Some(thread),
        }
    }
}

impl Drop for SearchSpinner {
    fn drop(&mut self) {
        self.stop.store(true, std::sync::atomic::Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}
