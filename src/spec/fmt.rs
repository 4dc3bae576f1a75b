//! The formatter: prints a parsed spec in canonical form, keeping every
//! comment. Formatting is idempotent, and the output parses to the same model.

use super::ast::*;
use super::lexer::Comment;

pub fn format_spec(text: &str, file: &SpecFile, comments: &[Comment]) -> String {
    let mut f = Formatter {
        text,
        comments,
        next: 0,
        out: String::new(),
        last_end: 0,
        mark: marker(text),
        newlines: text.match_indices('\n').map(|(i, _)| i).collect(),
    };
    if let Some(name) = &file.name {
        f.leading(name.span.start, "");
        f.line("", &format!("spec {}", name.name));
        f.trailing(name.span.end);
        f.last_end = name.span.end;
    }
    let mut prev_block = true; // The spec line is followed by a blank line.
    for item in &file.items {
        let is_block = matches!(item, Item::Event(_) | Item::Action(ActionDecl { rules: Some(_), .. }));
        let start = item.span().start;
        if prev_block || is_block || f.blank_before(start) {
            f.blank();
        }
        f.leading_no_blank_first(start);
        f.item(item);
        prev_block = is_block;
    }
    // Comments after the last item.
    f.leading(text.len() + 1, "");
    if !f.out.ends_with('\n') {
        f.out.push('\n');
    }
    align_trailing(&f.out, f.mark)
}

/// A character the source does not contain, to mark where a trailing
/// comment starts until [`align_trailing`] runs. A fixed marker would
/// collide with a comment that holds it (a control character in a comment
/// once made formatting not idempotent); a private-use character absent from
/// the text always exists, since the text is finite.
fn marker(text: &str) -> char {
    ('\u{E000}'..='\u{F8FF}')
        .chain('\u{F0000}'..='\u{FFFFD}')
        .find(|c| !text.contains(*c))
        .unwrap_or('\u{1}')
}

/// Aligns the trailing comments of consecutive lines into one column, two
/// spaces after the longest code among them.
fn align_trailing(text: &str, mark: char) -> String {
    let lines: Vec<&str> = text.lines().collect();
    let mut out = String::new();
    let mut i = 0;
    while i < lines.len() {
        if !lines[i].contains(mark) {
            out.push_str(lines[i]);
            out.push('\n');
            i += 1;
            continue;
        }
        let mut j = i;
        while j < lines.len() && lines[j].contains(mark) {
            j += 1;
        }
        let width = lines[i..j]
            .iter()
            .map(|l| l.split(mark).next().unwrap_or("").chars().count())
            .max()
            .unwrap_or(0);
        for l in &lines[i..j] {
            let (code, comment) = l.split_once(mark).unwrap_or((l, ""));
            let pad = width - code.chars().count() + 2;
            out.push_str(&format!("{code}{}{comment}\n", " ".repeat(pad)));
        }
        i = j;
    }
    out
}

struct Formatter<'a> {
    text: &'a str,
    comments: &'a [Comment],
    next: usize,
    out: String,
    last_end: usize,
    /// Marks where a trailing comment starts, until [`align_trailing`] runs.
    mark: char,
    /// Offsets of the text's newlines, so that counting the lines between two offsets is two binary
    /// searches (a scan made formatting quadratic in the items before a distant comment).
    newlines: Vec<usize>,
}

impl Formatter<'_> {
    fn newlines_between(&self, a: usize, b: usize) -> usize {
        let (a, b) = (a.min(self.text.len()), b.min(self.text.len()));
        if a >= b {
            return 0;
        }
        self.newlines.partition_point(|&i| i < b) - self.newlines.partition_point(|&i| i < a)
    }

    /// Whether the source had a blank line before the next comment or `pos`.
    fn blank_before(&self, pos: usize) -> bool {
        let upto = self
            .comments
            .get(self.next)
            .map(|c| c.span.start.min(pos))
            .unwrap_or(pos);
        self.newlines_between(self.last_end, upto) >= 2
    }

    /// Ends the current line and leaves one blank line.
    fn blank(&mut self) {
        if self.out.is_empty() {
            return;
        }
        if !self.out.ends_with('\n') {
            self.out.push('\n');
        }
        if !self.out.ends_with("\n\n") {
            self.out.push('\n');
        }
    }

    fn line(&mut self, indent: &str, s: &str) {
        if !self.out.is_empty() && !self.out.ends_with('\n') {
            self.out.push('\n');
        }
        self.out.push_str(indent);
        self.out.push_str(s);
    }

    /// Emits the comments that stand before `pos` on lines of their own.
    fn leading(&mut self, pos: usize, indent: &str) {
        while let Some(c) = self.comments.get(self.next) {
            if c.span.start >= pos {
                break;
            }
            if self.newlines_between(self.last_end, c.span.start) >= 2 {
                self.blank();
            }
            self.line(indent, &format!("//{}", c.text.trim_end()));
            self.last_end = c.span.end;
            self.next += 1;
        }
    }

    /// Like `leading`, but the blank line before the first comment has been
    /// decided by the caller already.
    fn leading_no_blank_first(&mut self, pos: usize) {
        if let Some(c) = self.comments.get(self.next) {
            if c.span.start < pos {
                self.line("", &format!("//{}", c.text.trim_end()));
                self.last_end = c.span.end;
                self.next += 1;
            }
        }
        self.leading(pos, "");
    }

    /// Appends a comment that stands on the same source line as `end`.
    fn trailing(&mut self, end: usize) {
        self.trailing_before(end, usize::MAX);
    }

    /// Like `trailing`, for a comment that starts before `limit` (so that a
    /// block header does not take the comment of a rule on its line).
    fn trailing_before(&mut self, end: usize, limit: usize) {
        if let Some(c) = self.comments.get(self.next) {
            if c.span.start >= end && c.span.start < limit && self.newlines_between(end, c.span.start) == 0 {
                self.out.push_str(&format!("{}//{}", self.mark, c.text.trim_end()));
                self.last_end = c.span.end;
                self.next += 1;
            }
        }
        self.last_end = self.last_end.max(end);
    }

    fn item(&mut self, item: &Item) {
        match item {
            Item::Sensor(s) => {
                let v = if s.is_virtual { "virtual " } else { "" };
                let ty = match s.ty {
                    TypeExpr::Bool => "bool".to_string(),
                    TypeExpr::Real => "real".to_string(),
                    TypeExpr::RealNonNeg => "real >= 0".to_string(),
                    TypeExpr::Range(a, b) => format!("{a}..{b}"),
                };
                self.line("", &format!("{v}sensor {}: {ty}", s.name.name));
                self.trailing(s.span.end);
            }
            Item::Measure(name, span) => {
                self.line("", &format!("measure {}", name.name));
                self.trailing(span.end);
            }
            Item::Invariant(e, span) => {
                self.line("", &format!("invariant {}", expr_text(e)));
                self.trailing(span.end);
            }
            Item::Goal(e, span) => {
                self.line("", &format!("goal {}", expr_text(e)));
                self.trailing(span.end);
            }
            Item::Action(a) => match &a.rules {
                None => {
                    self.line("", &format!("action {}", a.name.name));
                    self.trailing(a.span.end);
                }
                Some(rules) => {
                    self.line("", &format!("action {} {{", a.name.name));
                    let limit = rules
                        .first()
                        .map(|r| r.span.start)
                        .unwrap_or(a.span.end.saturating_sub(1));
                    self.trailing_before(a.name.span.end, limit);
                    self.rules(rules, a.span.end);
                }
            },
            Item::Event(e) => {
                let during: Vec<&str> = e.during.iter().map(|d| d.name.as_str()).collect();
                self.line("", &format!("event {} during {} {{", e.name.name, during.join(", ")));
                let limit = e
                    .rules
                    .first()
                    .map(|r| r.span.start)
                    .unwrap_or(e.span.end.saturating_sub(1));
                self.trailing_before(e.during.last().map(|d| d.span.end).unwrap_or(e.name.span.end), limit);
                self.rules(&e.rules, e.span.end);
            }
        }
    }

    fn rules(&mut self, rules: &[Rule], block_end: usize) {
        for r in rules {
            if self.blank_before(r.span.start) {
                self.blank();
            }
            self.leading(r.span.start, "  ");
            let effects: Vec<String> = r.effects.iter().map(effect_text).collect();
            self.line(
                "  ",
                &format!(
                    "{}when {} then {}{}{}",
                    if r.possible { "possible " } else { "" },
                    expr_text(&r.cond),
                    effects.join(", "),
                    r.rate
                        .map(|r| format!(" rate {} of {}", r.seen, r.tries))
                        .unwrap_or_default(),
                    r.ticks.map(|(t, _)| format!(" ticks {t}")).unwrap_or_default()
                ),
            );
            self.trailing(r.span.end);
        }
        let close = block_end.saturating_sub(1);
        self.leading(close, "  ");
        self.line("", "}");
        self.trailing(block_end);
    }
}

fn lit_text(l: &LitS) -> String {
    match l.lit {
        Lit::Int(i) => i.to_string(),
        Lit::Bool(b) => b.to_string(),
    }
}

fn test_text(name: &str, t: &Test) -> String {
    match t {
        Test::Holds => name.to_string(),
        Test::Cmp(op, l) => format!("{name} {} {}", op.text(), lit_text(l)),
        Test::InRange(a, b) => format!("{name} in {}..{}", lit_text(a), lit_text(b)),
        Test::InSet(ls) => {
            let items: Vec<String> = ls.iter().map(lit_text).collect();
            format!("{name} in {{{}}}", items.join(", "))
        }
    }
}

fn effect_text(e: &Effect) -> String {
    match &e.kind {
        EffectKind::Any => format!("{} = *", e.sensor.name),
        EffectKind::NotHolds => format!("!{}", e.sensor.name),
        EffectKind::Test(t) => test_text(&e.sensor.name, t),
        EffectKind::Dec => format!("dec {}", e.sensor.name),
        EffectKind::Inc => format!("inc {}", e.sensor.name),
        EffectKind::Keep => format!("keep {}", e.sensor.name),
    }
}

/// A formula with the fewest parentheses that keep its tree.
pub fn expr_text(e: &Expr) -> String {
    let mut out = String::new();
    write_expr(e, 0, &mut out);
    out
}

fn prec(e: &Expr) -> u8 {
    match e {
        Expr::Paren(inner, _) => prec(inner),
        Expr::Implies(..) => 0,
        Expr::Or(_) => 1,
        Expr::And(_) => 2,
        Expr::Const(..) | Expr::Atom { .. } | Expr::Not(..) => 3,
    }
}

fn write_expr(e: &Expr, min_prec: u8, out: &mut String) {
    if let Expr::Paren(inner, _) = e {
        return write_expr(inner, min_prec, out);
    }
    let p = prec(e);
    let paren = p < min_prec;
    if paren {
        out.push('(');
    }
    match e {
        Expr::Const(b, _) => out.push_str(&b.to_string()),
        Expr::Atom { sensor, test, .. } => out.push_str(&test_text(&sensor.name, test)),
        Expr::Not(inner, _) => {
            out.push('!');
            write_expr(inner, 3, out);
        }
        Expr::And(xs) | Expr::Or(xs) => {
            // A nested conjunction inside a conjunction keeps its parentheses,
            // so that the tree (and the model) stays the same.
            let (sep, child) = if matches!(e, Expr::And(_)) {
                (" & ", 3)
            } else {
                (" | ", 2)
            };
            for (i, x) in xs.iter().enumerate() {
                if i > 0 {
                    out.push_str(sep);
                }
                write_expr(x, child, out);
            }
        }
        Expr::Implies(a, b) => {
            write_expr(a, 1, out);
            out.push_str(" => ");
            write_expr(b, 0, out);
        }
        Expr::Paren(..) => unreachable!("parentheses are unwrapped above"),
    }
    if paren {
        out.push(')');
    }
}
