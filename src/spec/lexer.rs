//! The lexer: source text to tokens, keeping comments aside for the formatter.

use crate::diag::{Code, Diagnostic, Span};

#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Tok {
    Ident(String),
    Int(i64),
    // Keywords.
    Spec,
    Sensor,
    Virtual,
    Invariant,
    Goal,
    Action,
    Event,
    During,
    When,
    Then,
    In,
    True,
    False,
    // Punctuation.
    Colon,
    DotDot,
    LBrace,
    RBrace,
    LParen,
    RParen,
    Comma,
    Eq,
    Ne,
    Lt,
    Le,
    Gt,
    Ge,
    Bang,
    Amp,
    Pipe,
    Implies,
    Star,
    Eof,
}

/// The keywords, the one list: the lexer, the parser's hints and the
/// token names all read it.
pub const KEYWORDS: [(&str, Tok); 13] = [
    ("spec", Tok::Spec),
    ("sensor", Tok::Sensor),
    ("virtual", Tok::Virtual),
    ("invariant", Tok::Invariant),
    ("goal", Tok::Goal),
    ("action", Tok::Action),
    ("event", Tok::Event),
    ("during", Tok::During),
    ("when", Tok::When),
    ("then", Tok::Then),
    ("in", Tok::In),
    ("true", Tok::True),
    ("false", Tok::False),
];

impl Tok {
    /// How the token is named in "expected X, found Y" messages.
    pub fn describe(&self) -> String {
        match self {
            Tok::Ident(s) => format!("identifier `{s}`"),
            Tok::Int(i) => format!("integer `{i}`"),
            Tok::Eof => "end of file".to_string(),
            other => format!("`{}`", other.text()),
        }
    }

    pub fn text(&self) -> &'static str {
        if let Some((word, _)) = KEYWORDS.iter().find(|(_, t)| t == self) {
            return word;
        }
        match self {
            Tok::Ident(_) => "identifier",
            Tok::Int(_) => "integer",
            // Found in KEYWORDS above.
            Tok::Spec
            | Tok::Sensor
            | Tok::Virtual
            | Tok::Invariant
            | Tok::Goal
            | Tok::Action
            | Tok::Event
            | Tok::During
            | Tok::When
            | Tok::Then
            | Tok::In
            | Tok::True
            | Tok::False => "keyword",
            Tok::Colon => ":",
            Tok::DotDot => "..",
            Tok::LBrace => "{",
            Tok::RBrace => "}",
            Tok::LParen => "(",
            Tok::RParen => ")",
            Tok::Comma => ",",
            Tok::Eq => "=",
            Tok::Ne => "!=",
            Tok::Lt => "<",
            Tok::Le => "<=",
            Tok::Gt => ">",
            Tok::Ge => ">=",
            Tok::Bang => "!",
            Tok::Amp => "&",
            Tok::Pipe => "|",
            Tok::Implies => "=>",
            Tok::Star => "*",
            Tok::Eof => "end of file",
        }
    }

    /// Tokens that start a top-level item; the parser resynchronises on them.
    pub fn starts_item(&self) -> bool {
        matches!(
            self,
            Tok::Spec | Tok::Sensor | Tok::Virtual | Tok::Invariant | Tok::Goal | Tok::Action | Tok::Event
        )
    }
}

#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Token {
    pub tok: Tok,
    pub span: Span,
}

/// A `//` comment: its text (without the slashes' line break) and span.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Comment {
    pub text: String,
    pub span: Span,
}

pub struct Lexed {
    pub tokens: Vec<Token>,
    pub comments: Vec<Comment>,
}

/// The lexer reports at most this many bad characters; binary files would
/// otherwise produce one diagnostic per byte.
const MAX_LEX_ERRORS: usize = 20;

pub fn lex(text: &str, diags: &mut Vec<Diagnostic>) -> Lexed {
    let bytes = text.as_bytes();
    let mut tokens = Vec::new();
    let mut comments = Vec::new();
    let mut i = 0;
    let mut errors = 0;
    while i < bytes.len() {
        let c = bytes[i];
        if c.is_ascii_whitespace() {
            i += 1;
            continue;
        }
        let start = i;
        if c == b'/' && bytes.get(i + 1) == Some(&b'/') {
            while i < bytes.len() && bytes[i] != b'\n' {
                i += 1;
            }
            let body = text[start + 2..i].trim_end_matches('\r');
            comments.push(Comment {
                text: body.to_string(),
                span: Span::new(start, i),
            });
            continue;
        }
        if c.is_ascii_alphabetic() || c == b'_' {
            while i < bytes.len() && (bytes[i].is_ascii_alphanumeric() || bytes[i] == b'_') {
                i += 1;
            }
            let word = &text[start..i];
            let tok = KEYWORDS
                .iter()
                .find(|(k, _)| *k == word)
                .map(|(_, t)| t.clone())
                .unwrap_or_else(|| Tok::Ident(word.to_string()));
            tokens.push(Token {
                tok,
                span: Span::new(start, i),
            });
            continue;
        }
        if c.is_ascii_digit() || (c == b'-' && bytes.get(i + 1).is_some_and(|d| d.is_ascii_digit())) {
            i = integer(bytes, start, &mut tokens, diags);
            continue;
        }
        let two = bytes.get(i + 1).copied();
        let (tok, len) = match (c, two) {
            (b'.', Some(b'.')) => (Some(Tok::DotDot), 2),
            (b'!', Some(b'=')) => (Some(Tok::Ne), 2),
            (b'<', Some(b'=')) => (Some(Tok::Le), 2),
            (b'>', Some(b'=')) => (Some(Tok::Ge), 2),
            (b'=', Some(b'>')) => (Some(Tok::Implies), 2),
            (b':', _) => (Some(Tok::Colon), 1),
            (b'{', _) => (Some(Tok::LBrace), 1),
            (b'}', _) => (Some(Tok::RBrace), 1),
            (b'(', _) => (Some(Tok::LParen), 1),
            (b')', _) => (Some(Tok::RParen), 1),
            (b',', _) => (Some(Tok::Comma), 1),
            (b'=', _) => (Some(Tok::Eq), 1),
            (b'<', _) => (Some(Tok::Lt), 1),
            (b'>', _) => (Some(Tok::Gt), 1),
            (b'!', _) => (Some(Tok::Bang), 1),
            (b'&', _) => (Some(Tok::Amp), 1),
            (b'|', _) => (Some(Tok::Pipe), 1),
            (b'*', _) => (Some(Tok::Star), 1),
            _ => (None, 1),
        };
        match tok {
            Some(tok) => {
                tokens.push(Token {
                    tok,
                    span: Span::new(start, start + len),
                });
                i += len;
            }
            None => {
                // Skip the whole character (it may be several bytes long).
                let ch = text[start..].chars().next().unwrap_or('\u{FFFD}');
                i += ch.len_utf8().max(1);
                errors += 1;
                bad_character(ch, Span::new(start, i), errors, diags);
            }
        }
    }
    tokens.push(Token {
        tok: Tok::Eof,
        span: Span::new(bytes.len(), bytes.len()),
    });
    Lexed { tokens, comments }
}

/// Lexes the integer at `start` (a digit, or `-` and a digit) and returns
/// the position after it; one that does not fit in 64 bits is an error
/// (and a 0 token, so that parsing goes on).
fn integer(bytes: &[u8], start: usize, tokens: &mut Vec<Token>, diags: &mut Vec<Diagnostic>) -> usize {
    let mut i = start;
    let negative = bytes[i] == b'-';
    if negative {
        i += 1;
    }
    let digits_start = i;
    while i < bytes.len() && bytes[i].is_ascii_digit() {
        i += 1;
    }
    let span = Span::new(start, i);
    // Accumulated with the literal's sign, so that i64::MIN, whose
    // magnitude has no positive i64, is read too.
    let mut value: Option<i64> = Some(0);
    for &d in &bytes[digits_start..i] {
        let digit = i64::from(d - b'0');
        value = value.and_then(|v| v.checked_mul(10)).and_then(|v| {
            if negative {
                v.checked_sub(digit)
            } else {
                v.checked_add(digit)
            }
        });
    }
    match value {
        Some(v) => tokens.push(Token { tok: Tok::Int(v), span }),
        None => {
            diags.push(
                Diagnostic::error(Code::IntTooLarge, "integer literal does not fit in 64 bits")
                    .with_label(span, "too large")
                    .with_note(format!("integers range from {} to {}", i64::MIN, i64::MAX)),
            );
            tokens.push(Token { tok: Tok::Int(0), span });
        }
    }
    i
}

/// The `errors`-th character that is not part of the language: reported
/// up to [`MAX_LEX_ERRORS`], then once "too many".
fn bad_character(ch: char, span: Span, errors: usize, diags: &mut Vec<Diagnostic>) {
    if errors <= MAX_LEX_ERRORS {
        let shown = if ch.is_control() || ch == '\u{FFFD}' {
            format!("{:?}", ch)
        } else {
            format!("`{ch}`")
        };
        diags.push(
            Diagnostic::error(Code::BadText, format!("unexpected character {shown}"))
                .with_label(span, "not part of the language")
                .with_note("a spec holds names, integers, the operators `! & | => = != < <= > >= * ..`, braces, parentheses, commas and `//` comments"),
        );
    } else if errors == MAX_LEX_ERRORS + 1 {
        diags.push(Diagnostic::error(
            Code::TooMany,
            "too many unexpected characters; is this a binary file? the rest are not reported",
        ));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn toks(s: &str) -> Vec<Tok> {
        let mut d = Vec::new();
        lex(s, &mut d).tokens.into_iter().map(|t| t.tok).collect()
    }

    #[test]
    fn lexes_operators_and_ranges() {
        assert_eq!(
            toks("touch in 5..8 => !x != -3"),
            vec![
                Tok::Ident("touch".into()),
                Tok::In,
                Tok::Int(5),
                Tok::DotDot,
                Tok::Int(8),
                Tok::Implies,
                Tok::Bang,
                Tok::Ident("x".into()),
                Tok::Ne,
                Tok::Int(-3),
                Tok::Eof
            ]
        );
    }

    #[test]
    fn huge_integer_is_an_error_not_a_panic() {
        let mut d = Vec::new();
        lex("x = 99999999999999999999999", &mut d);
        assert_eq!(d.len(), 1);
        assert_eq!(d[0].code, Code::IntTooLarge);
    }

    #[test]
    fn comments_are_kept() {
        let mut d = Vec::new();
        let l = lex("a // hi\n b", &mut d);
        assert_eq!(l.comments.len(), 1);
        assert_eq!(l.comments[0].text, " hi");
    }
}
