//! The spec language: lexer, parser, syntax tree, checker and formatter.
//!
//! [`check_text`] runs the whole front end on one source text.

pub mod ast;
pub mod check;
pub mod fmt;
pub mod lexer;
pub mod parser;

pub use check::{CheckOptions, DEFAULT_MAX_STATES, HARD_MAX_STATES};

use crate::diag::{Code, Diagnostic, Source, Span};
use crate::model::{Formula, Model};

/// At most this many diagnostics are reported per file.
pub const MAX_DIAGNOSTICS: usize = 100;

/// What the front end made of one source text.
pub struct Checked {
    pub source: Source,
    pub model: Option<Model>,
    pub diags: Vec<Diagnostic>,
}

impl Checked {
    pub fn has_errors(&self) -> bool {
        self.diags.iter().any(|d| d.is_error())
    }
}

/// Reads a spec file. Invalid UTF-8 is reported at its position; I/O errors
/// are returned as text for the caller's usage-error path.
pub fn read_source(path: &str) -> Result<(Source, Vec<Diagnostic>), String> {
    let bytes = std::fs::read(path).map_err(|e| format!("cannot read `{path}`: {e}"))?;
    Ok(source_from_bytes(path, bytes))
}

pub fn source_from_bytes(name: &str, bytes: Vec<u8>) -> (Source, Vec<Diagnostic>) {
    match String::from_utf8(bytes) {
        Ok(text) => (Source::new(name, text), Vec::new()),
        Err(e) => {
            let at = e.utf8_error().valid_up_to();
            let text = String::from_utf8_lossy(e.as_bytes()).into_owned();
            let d = Diagnostic::error(Code::BadText, "the file is not valid UTF-8")
                .with_label(Span::new(at, at + 1), "invalid byte sequence here")
                .with_note("spec files are UTF-8 text; is this a binary file?");
            (Source::new(name, text), vec![d])
        }
    }
}

/// Lexes, parses and checks one spec.
pub fn check_source(source: Source, mut diags: Vec<Diagnostic>, opts: &CheckOptions) -> Checked {
    let utf8_ok = diags.is_empty();
    let mut model = None;
    if utf8_ok {
        let lexed = lexer::lex(&source.text, &mut diags);
        let file = parser::parse_file(&lexed.tokens, &mut diags);
        let syntax_ok = !diags.iter().any(|d| d.is_error());
        if syntax_ok {
            model = check::check(&file, &source.name, opts, &mut diags);
        }
    }
    // In source order, as a reader goes through the file (the checker finds them pass by pass);
    // the ones about the whole file, without a place, last.
    diags.sort_by_key(|d| d.primary_span().map_or(usize::MAX, |s| s.start));
    cap(&mut diags);
    Checked { source, model, diags }
}

pub fn check_text(name: &str, text: &str, opts: &CheckOptions) -> Checked {
    check_source(Source::new(name, text), Vec::new(), opts)
}

fn cap(diags: &mut Vec<Diagnostic>) {
    if diags.len() > MAX_DIAGNOSTICS {
        let rest = diags.len() - MAX_DIAGNOSTICS;
        diags.truncate(MAX_DIAGNOSTICS);
        diags.push(Diagnostic::error(
            Code::TooMany,
            format!("{rest} more diagnostics are not shown; fix the ones above first"),
        ));
    }
}

/// The canonical form of a spec, or the errors that prevent formatting.
pub fn format_text(text: &str) -> Result<String, Vec<Diagnostic>> {
    let mut diags = Vec::new();
    let lexed = lexer::lex(text, &mut diags);
    let file = parser::parse_file(&lexed.tokens, &mut diags);
    if diags.iter().any(|d| d.is_error()) {
        cap(&mut diags);
        return Err(diags);
    }
    Ok(fmt::format_spec(text, &file, &lexed.comments))
}

/// Parses and checks a formula written against a model's sensors (as in a
/// RAN file). Diagnostics have spans into `text`.
pub fn formula_for(model: &Model, text: &str, diags: &mut Vec<Diagnostic>) -> Option<Formula> {
    let before = diags.iter().filter(|d| d.is_error()).count();
    let lexed = lexer::lex(text, diags);
    if lexed.tokens.len() == 1 {
        diags.push(
            Diagnostic::error(Code::Syntax, "the formula is empty")
                .with_label(Span::new(0, 0), "expected a formula")
                .with_note("help: write `true` for a formula that always holds"),
        );
        return None;
    }
    let expr = parser::parse_formula(&lexed.tokens, diags)?;
    let mut lower = check::Lowerer::new(&model.sensors, diags);
    let f = lower.formula(&expr);
    let after = diags.iter().filter(|d| d.is_error()).count();
    if after > before {
        None
    } else {
        f
    }
}
