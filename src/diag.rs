//! Diagnostics: errors and warnings with source spans, codes and hints,
//! rendered like rustc (through codespan-reporting) or as JSON lines.

use codespan_reporting::diagnostic as cs;
use codespan_reporting::files::SimpleFile;
use codespan_reporting::term;
use codespan_reporting::term::termcolor::{Buffer, ColorChoice, StandardStream, WriteColor};
use serde::Serialize;

/// A byte range in one source text.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, serde::Deserialize)]
pub struct Span {
    pub start: usize,
    pub end: usize,
}

impl Span {
    pub fn new(start: usize, end: usize) -> Span {
        Span { start, end }
    }
    /// The smallest span covering both.
    pub fn to(self, other: Span) -> Span {
        Span::new(self.start.min(other.start), self.end.max(other.end))
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Severity {
    Error,
    Warning,
}

/// Every diagnostic ranc emits has a stable code; docs/language.md lists them.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum Code {
    /// E0001: the text is not valid UTF-8 or holds a character the language does not use.
    BadText,
    /// E0002: syntax error.
    Syntax,
    /// E0003: an integer literal that does not fit in 64 bits.
    IntTooLarge,
    /// E0004: nesting deeper than the parser allows.
    TooDeep,
    /// E0010: a name that is not declared.
    Unknown,
    /// E0011: a name declared twice.
    Duplicate,
    /// E0012: a value outside the sensor's domain.
    OutOfDomain,
    /// E0013: a real sensor compared with a number other than 0.
    RealNotZero,
    /// E0014: a value of the wrong type for the sensor.
    TypeMismatch,
    /// E0015: one sensor named twice in one rule's effects.
    EffectTwice,
    /// E0016: no goal, or more than one.
    Goal,
    /// E0017: the invariants exclude every state.
    EmptySpace,
    /// E0018: no state satisfies the goal.
    GoalUnsatisfiable,
    /// E0019: the state space is larger than the limit.
    TooLarge,
    /// E0020: an empty integer range in a sensor type.
    EmptyRange,
    /// E0021: too many diagnostics; the rest are not shown.
    TooMany,
    /// E0022: a network's domain that no state satisfies.
    EmptyDomain,
    /// E0023: `dec`/`inc` of something without a magnitude (a bool, or a too-wide range).
    MagnitudeType,
    /// E0024: `dec` and `inc` of one quantity in one rule.
    MagnitudeConflict,
    /// E0025: a magnitude effect that contradicts the rule's value effect on the same sensor.
    MagnitudeImpossible,
    /// E0026: a network made for another version of the spec (its `spec_hash` differs).
    StaleNetwork,
    /// E0027: a rule's `rate K of N` that no counts can give (K is 0, or more than N), or `ticks 0`.
    BadRate,
    /// W0101: a rule whose condition no state satisfies.
    DeadRule,
    /// W0102: a rule that can never change the state.
    NoChange,
    /// W0103: an action with no rules (to be learned).
    NoRules,
    /// W0104: a sensor that nothing mentions.
    UnusedSensor,
    /// W0105: a comparison that every value, or no value, satisfies.
    Trivial,
    /// W0106: a spec without actions: nothing can change a state.
    NoActions,
    /// W0107: the state-space warnings were cut short by the time limit.
    ChecksStopped,
    /// W0108: a measure that no rule decreases.
    MeasureNeverDecreased,
}

impl Code {
    pub fn as_str(self) -> &'static str {
        match self {
            Code::BadText => "E0001",
            Code::Syntax => "E0002",
            Code::IntTooLarge => "E0003",
            Code::TooDeep => "E0004",
            Code::Unknown => "E0010",
            Code::Duplicate => "E0011",
            Code::OutOfDomain => "E0012",
            Code::RealNotZero => "E0013",
            Code::TypeMismatch => "E0014",
            Code::EffectTwice => "E0015",
            Code::Goal => "E0016",
            Code::EmptySpace => "E0017",
            Code::GoalUnsatisfiable => "E0018",
            Code::TooLarge => "E0019",
            Code::EmptyRange => "E0020",
            Code::TooMany => "E0021",
            Code::EmptyDomain => "E0022",
            Code::MagnitudeType => "E0023",
            Code::MagnitudeConflict => "E0024",
            Code::MagnitudeImpossible => "E0025",
            Code::StaleNetwork => "E0026",
            Code::BadRate => "E0027",
            Code::DeadRule => "W0101",
            Code::NoChange => "W0102",
            Code::NoRules => "W0103",
            Code::UnusedSensor => "W0104",
            Code::Trivial => "W0105",
            Code::NoActions => "W0106",
            Code::ChecksStopped => "W0107",
            Code::MeasureNeverDecreased => "W0108",
        }
    }
}

#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Label {
    pub span: Span,
    pub message: String,
    pub primary: bool,
}

#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Diagnostic {
    pub severity: Severity,
    pub code: Code,
    pub message: String,
    pub labels: Vec<Label>,
    pub notes: Vec<String>,
}

impl Diagnostic {
    pub fn error(code: Code, message: impl Into<String>) -> Diagnostic {
        Diagnostic {
            severity: Severity::Error,
            code,
            message: message.into(),
            labels: Vec::new(),
            notes: Vec::new(),
        }
    }
    pub fn warning(code: Code, message: impl Into<String>) -> Diagnostic {
        Diagnostic {
            severity: Severity::Warning,
            ..Diagnostic::error(code, message)
        }
    }
    pub fn with_label(mut self, span: Span, message: impl Into<String>) -> Diagnostic {
        self.labels.push(Label {
            span,
            message: message.into(),
            primary: self.labels.is_empty(),
        });
        self
    }
    pub fn with_secondary(mut self, span: Span, message: impl Into<String>) -> Diagnostic {
        self.labels.push(Label {
            span,
            message: message.into(),
            primary: false,
        });
        self
    }
    pub fn with_note(mut self, note: impl Into<String>) -> Diagnostic {
        self.notes.push(note.into());
        self
    }
    pub fn is_error(&self) -> bool {
        self.severity == Severity::Error
    }
    pub fn primary_span(&self) -> Option<Span> {
        self.labels.iter().find(|l| l.primary).map(|l| l.span)
    }
}

/// A source text with its name, as diagnostics refer to it.
#[derive(Clone, Debug)]
pub struct Source {
    pub name: String,
    pub text: String,
    /// Byte offset of the start of every line, so that `line_col` is a binary search rather than a scan
    /// of the text (JSON diagnostics call it once per label).
    line_starts: Vec<usize>,
}

impl Source {
    pub fn new(name: impl Into<String>, text: impl Into<String>) -> Source {
        let text = text.into();
        let line_starts = std::iter::once(0)
            .chain(text.match_indices('\n').map(|(i, _)| i + 1))
            .collect();
        Source {
            name: name.into(),
            text,
            line_starts,
        }
    }

    /// 1-based line and column (in characters) of a byte offset.
    pub fn line_col(&self, offset: usize) -> (usize, usize) {
        let offset = offset.min(self.text.len());
        let offset = floor_char_boundary(&self.text, offset);
        // The last line start at or before the offset; line 0 starts at 0, so there is always one.
        let line_idx = self.line_starts.partition_point(|&start| start <= offset) - 1;
        let line_start = self.line_starts[line_idx];
        let col = self.text[line_start..offset].chars().count() + 1;
        (line_idx + 1, col)
    }
}

fn floor_char_boundary(s: &str, mut i: usize) -> usize {
    while i > 0 && !s.is_char_boundary(i) {
        i -= 1;
    }
    i
}

fn to_codespan(d: &Diagnostic, text_len: usize) -> cs::Diagnostic<()> {
    let sev = match d.severity {
        Severity::Error => cs::Severity::Error,
        Severity::Warning => cs::Severity::Warning,
    };
    let clamp = |s: Span| s.start.min(text_len)..s.end.min(text_len).max(s.start.min(text_len));
    cs::Diagnostic::new(sev)
        .with_code(d.code.as_str())
        .with_message(&d.message)
        .with_labels(
            d.labels
                .iter()
                .map(|l| {
                    let style = if l.primary {
                        cs::LabelStyle::Primary
                    } else {
                        cs::LabelStyle::Secondary
                    };
                    cs::Label::new(style, (), clamp(l.span)).with_message(&l.message)
                })
                .collect(),
        )
        .with_notes(d.notes.clone())
}

/// Source lines longer than this are not drawn as snippets: each
/// diagnostic would repeat the whole line (100 diagnostics on a 30 KB line
/// were 3 MB of output). Such diagnostics get one `file:line:col` line.
pub const MAX_SNIPPET_LINE: usize = 300;

fn emit_all(writer: &mut dyn WriteColor, src: &Source, diags: &[Diagnostic]) {
    let file = SimpleFile::new(src.name.as_str(), src.text.as_str());
    let config = term::Config::default();
    // Line starts once, so that locating every label is a binary search.
    let starts: Vec<usize> = std::iter::once(0)
        .chain(src.text.match_indices('\n').map(|(i, _)| i + 1))
        .collect();
    let line_of = |offset: usize| starts.partition_point(|&s| s <= offset).saturating_sub(1);
    let line_len = |line: usize| {
        let end = starts.get(line + 1).copied().unwrap_or(src.text.len() + 1) - 1;
        end.saturating_sub(starts[line])
    };
    for d in diags {
        // Writing to a terminal or a buffer can only fail on I/O errors, which
        // a diagnostics printer has no better place to report.
        let long = d
            .labels
            .iter()
            .any(|l| line_len(line_of(l.span.start.min(src.text.len()))) > MAX_SNIPPET_LINE);
        if !long {
            let _ = term::emit(writer, &config, &file, &to_codespan(d, src.text.len()));
            continue;
        }
        let severity = match d.severity {
            Severity::Error => "error",
            Severity::Warning => "warning",
        };
        let mut text = format!("{severity}[{}]: {}\n", d.code.as_str(), d.message);
        for l in &d.labels {
            let offset = floor_char_boundary(&src.text, l.span.start.min(src.text.len()));
            let line = line_of(offset);
            let col = src.text[starts[line]..offset].chars().count() + 1;
            text.push_str(&format!("  --> {}:{}:{}: {}\n", src.name, line + 1, col, l.message));
        }
        for n in &d.notes {
            text.push_str(&format!("  = {n}\n"));
        }
        text.push('\n');
        let _ = writer.write_all(text.as_bytes());
    }
}

/// Renders diagnostics as plain text (no colour), as used by snapshot tests.
pub fn render_plain(src: &Source, diags: &[Diagnostic]) -> String {
    let mut buf = Buffer::no_color();
    emit_all(&mut buf, src, diags);
    String::from_utf8_lossy(buf.as_slice()).into_owned()
}

/// Prints diagnostics to standard error, coloured when it is a terminal.
pub fn print_stderr(src: &Source, diags: &[Diagnostic], color: bool) {
    let choice = if color { ColorChoice::Auto } else { ColorChoice::Never };
    let mut stream = StandardStream::stderr(choice);
    emit_all(&mut stream, src, diags);
}

#[derive(Serialize)]
struct JsonLabel<'a> {
    line: usize,
    column: usize,
    end_line: usize,
    end_column: usize,
    message: &'a str,
    primary: bool,
}

#[derive(Serialize)]
struct JsonDiag<'a> {
    file: &'a str,
    severity: Severity,
    code: &'static str,
    message: &'a str,
    line: Option<usize>,
    column: Option<usize>,
    labels: Vec<JsonLabel<'a>>,
    notes: &'a [String],
}

/// One JSON object per diagnostic, one per line.
pub fn render_json(src: &Source, diags: &[Diagnostic]) -> String {
    let mut out = String::new();
    for d in diags {
        let labels: Vec<JsonLabel> = d
            .labels
            .iter()
            .map(|l| {
                let (line, column) = src.line_col(l.span.start);
                let (end_line, end_column) = src.line_col(l.span.end);
                JsonLabel {
                    line,
                    column,
                    end_line,
                    end_column,
                    message: &l.message,
                    primary: l.primary,
                }
            })
            .collect();
        let primary = d.primary_span().map(|s| src.line_col(s.start));
        let j = JsonDiag {
            file: &src.name,
            severity: d.severity,
            code: d.code.as_str(),
            message: &d.message,
            line: primary.map(|p| p.0),
            column: primary.map(|p| p.1),
            labels,
            notes: &d.notes,
        };
        out.push_str(&serde_json::to_string(&j).expect("diagnostic serializes"));
        out.push('\n');
    }
    out
}

impl Diagnostic {
    /// Adds "help: did you mean `X`?" when one of `candidates` is close to
    /// `name`: the one wording of that hint.
    pub fn with_suggestion<'a>(self, name: &str, candidates: impl IntoIterator<Item = &'a str>) -> Diagnostic {
        match suggest(name, candidates) {
            Some(s) => self.with_note(format!("help: did you mean `{s}`?")),
            None => self,
        }
    }
}

/// Levenshtein distance, for "did you mean" hints.
pub fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut cur = vec![i + 1; b.len() + 1];
        for (j, &cb) in b.iter().enumerate() {
            let sub = prev[j] + usize::from(ca != cb);
            cur[j + 1] = sub.min(prev[j + 1] + 1).min(cur[j] + 1);
        }
        prev = cur;
    }
    prev[b.len()]
}

/// The closest candidate within a distance that scales with the name's length.
pub fn suggest<'a>(name: &str, candidates: impl IntoIterator<Item = &'a str>) -> Option<&'a str> {
    let limit = (name.chars().count() / 3).max(1);
    candidates
        .into_iter()
        .map(|c| (edit_distance(name, c), c))
        .filter(|(d, _)| *d <= limit)
        .min()
        .map(|(_, c)| c)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_col_counts_characters() {
        let s = Source::new("x", "ab\ncé d");
        assert_eq!(s.line_col(0), (1, 1));
        assert_eq!(s.line_col(3), (2, 1));
        assert_eq!(s.line_col(6), (2, 3));
    }

    #[test]
    fn suggestion_finds_near_names() {
        assert_eq!(suggest("goal_dst", ["goal_dist", "obj_dist"]), Some("goal_dist"));
        assert_eq!(suggest("zzz", ["goal_dist"]), None);
    }
}
