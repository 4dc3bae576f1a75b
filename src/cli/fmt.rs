//! `ranc fmt`: the canonical form of a spec, comments kept.

use super::common::{color, EXIT_FAIL, EXIT_INPUT};
use ranc::diag;
use ranc::spec;

#[derive(clap::Args)]
pub struct FmtArgs {
    /// The spec file (.bnet) to format.
    file: String,
    /// Rewrite the file in place (left untouched when it has errors).
    #[arg(long)]
    write: bool,
    /// Exit with 1 when the file is not in canonical form.
    #[arg(long, conflicts_with = "write")]
    check: bool,
}

pub fn run(args: &FmtArgs) -> u8 {
    let (path, write, check) = (args.file.as_str(), args.write, args.check);
    let (source, diags) = match spec::read_source(path) {
        Ok(x) => x,
        Err(e) => {
            eprintln!("error: {e}");
            return EXIT_INPUT;
        }
    };
    if !diags.is_empty() {
        diag::print_stderr(&source, &diags, color());
        return EXIT_FAIL;
    }
    match spec::format_text(&source.text) {
        Err(diags) => {
            diag::print_stderr(&source, &diags, color());
            eprintln!("error: `{path}` has syntax errors; it was not formatted");
            EXIT_FAIL
        }
        Ok(text) => {
            if check {
                if text == source.text {
                    0
                } else {
                    eprintln!("`{path}` is not in canonical form (run `ranc fmt --write {path}`)");
                    EXIT_FAIL
                }
            } else if write {
                if text == source.text {
                    return 0;
                }
                // "Left untouched when it has errors": check errors too,
                // not only syntax errors.
                let checked = spec::check_text(
                    path,
                    &source.text,
                    &spec::CheckOptions {
                        max_states: spec::HARD_MAX_STATES,
                        ..Default::default()
                    },
                );
                if checked.has_errors() {
                    let errors: Vec<_> = checked.diags.iter().filter(|d| d.is_error()).cloned().collect();
                    diag::print_stderr(&checked.source, &errors, color());
                    eprintln!("error: `{path}` has errors; it was not rewritten");
                    return EXIT_FAIL;
                }
                match write_keeping_file(path, &text) {
                    Ok(()) => 0,
                    Err(e) => {
                        eprintln!("error: cannot write `{path}`: {e}");
                        EXIT_INPUT
                    }
                }
            } else {
                print!("{text}");
                0
            }
        }
    }
}

/// Replaces the contents of the file `path` leads to, keeping what makes it
/// the user's file: a symlink is written through (the link stays), a file
/// with several hard links is rewritten in place (the links stay), and
/// otherwise a temporary file of ours (created new, never a user's) with
/// the original's permissions and owner is renamed over it, so that a
/// failure midway never leaves the spec half written.
fn write_keeping_file(path: &str, text: &str) -> std::io::Result<()> {
    use std::io::Write;
    let target = std::fs::canonicalize(path)?;
    let meta = std::fs::metadata(&target)?;
    #[cfg(unix)]
    let (links, owner) = {
        use std::os::unix::fs::MetadataExt;
        (meta.nlink(), Some((meta.uid(), meta.gid())))
    };
    #[cfg(not(unix))]
    let (links, owner): (u64, Option<(u32, u32)>) = (1, None);
    if links > 1 {
        return std::fs::write(&target, text);
    }
    let dir = target.parent().unwrap_or(std::path::Path::new("."));
    let name = target
        .file_name()
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_default();
    let mut tmp = None;
    for k in 0..100u32 {
        let candidate = dir.join(format!(".{name}.ranc-fmt.{}.{k}.tmp", std::process::id()));
        match std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&candidate)
        {
            Ok(file) => {
                tmp = Some((candidate, file));
                break;
            }
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(e),
        }
    }
    let Some((tmp_path, mut file)) = tmp else {
        return std::fs::write(&target, text);
    };
    let result = (|| {
        file.write_all(text.as_bytes())?;
        file.sync_all()?;
        std::fs::set_permissions(&tmp_path, meta.permissions())?;
        #[cfg(unix)]
        if let Some((uid, gid)) = owner {
            // Not allowed to give our file the original's owner: write in
            // place instead, which keeps it.
            if std::os::unix::fs::chown(&tmp_path, Some(uid), Some(gid)).is_err() {
                std::fs::remove_file(&tmp_path)?;
                return std::fs::write(&target, text);
            }
        }
        #[cfg(not(unix))]
        let _ = owner;
        std::fs::rename(&tmp_path, &target)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp_path);
    }
    result
}
