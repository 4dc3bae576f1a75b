//! `ranc fmt`: the canonical form of a spec, comments kept.

use super::common::{color, EXIT_FAIL, EXIT_INPUT};
use ranc::diag;
use ranc::spec;

#[derive(clap::Args)]
pub struct FmtArgs {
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
                // Write beside the file, then rename, so that a failure
                // midway never leaves the user's spec half written.
                let tmp = format!("{path}.ranc-fmt.tmp");
                match std::fs::write(&tmp, &text).and_then(|_| std::fs::rename(&tmp, path)) {
                    Ok(()) => 0,
                    Err(e) => {
                        let _ = std::fs::remove_file(&tmp);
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
