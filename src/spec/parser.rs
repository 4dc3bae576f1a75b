//! A recursive-descent parser with error recovery: it reports every syntax
//! error of a file, resynchronising at the next item or rule.

use super::ast::*;
use super::lexer::{Tok, Token};
use crate::diag::{Code, Diagnostic, Span};

/// Parentheses, `!` and `=>` nest at most this deep; deeper input is an
/// error rather than a stack overflow.
pub const MAX_DEPTH: usize = 256;

struct Parser<'a> {
    toks: &'a [Token],
    pos: usize,
    depth: usize,
    diags: &'a mut Vec<Diagnostic>,
}

/// An error has been reported; the caller recovers.
struct Reported;

type PResult<T> = Result<T, Reported>;

pub fn parse_file(toks: &[Token], diags: &mut Vec<Diagnostic>) -> SpecFile {
    let mut p = Parser {
        toks,
        pos: 0,
        depth: 0,
        diags,
    };
    p.file()
}

/// Parses a lone formula (as in a RAN file's `until` and `stimulus`).
pub fn parse_formula(toks: &[Token], diags: &mut Vec<Diagnostic>) -> Option<Expr> {
    let mut p = Parser {
        toks,
        pos: 0,
        depth: 0,
        diags,
    };
    let e = p.expr().ok()?;
    if p.peek() != &Tok::Eof {
        p.expected("an operator or the end of the formula");
        return None;
    }
    Some(e)
}

impl<'a> Parser<'a> {
    fn peek(&self) -> &Tok {
        &self.toks[self.pos].tok
    }
    fn span(&self) -> Span {
        self.toks[self.pos].span
    }
    fn prev_span(&self) -> Span {
        if self.pos == 0 {
            self.span()
        } else {
            self.toks[self.pos - 1].span
        }
    }
    fn bump(&mut self) -> Token {
        let t = self.toks[self.pos].clone();
        if t.tok != Tok::Eof {
            self.pos += 1;
        }
        t
    }
    fn eat(&mut self, tok: &Tok) -> bool {
        if self.peek() == tok {
            self.bump();
            true
        } else {
            false
        }
    }
    fn expected(&mut self, what: &str) -> Reported {
        let found = self.peek().describe();
        let span = self.span();
        let mut d = Diagnostic::error(Code::Syntax, format!("expected {what}, found {found}"))
            .with_label(span, format!("expected {what}"));
        if let Some(help) = self.slip_hint() {
            d = d.with_note(format!("help: {help}"));
        } else if let Tok::Ident(w) = self.peek() {
            if let Some(kw) = keyword_hint(w) {
                d = d.with_note(format!("help: did you mean the keyword `{kw}`?"));
            }
        }
        self.diags.push(d);
        Reported
    }

    /// A hint for the slips of other languages' syntax, from the token found and the one before.
    fn slip_hint(&self) -> Option<String> {
        let prev = (self.pos > 0).then(|| &self.toks[self.pos - 1].tok);
        match (prev, self.peek()) {
            (Some(Tok::Eq), Tok::Eq) => Some("a test is written with one `=`: `x = 1`".into()),
            (Some(Tok::Amp), Tok::Amp) => Some("`and` is written with one `&`: `a & b`".into()),
            (Some(Tok::Pipe), Tok::Pipe) => Some("`or` is written with one `|`: `a | b`".into()),
            (_, Tok::Ident(w)) => match w.as_str() {
                "and" | "AND" => Some("`and` is written `&`: `a & b`".into()),
                "or" | "OR" => Some("`or` is written `|`: `a | b`".into()),
                "not" | "NOT" => Some("`not` is written `!`: `!a`".into()),
                "int" | "integer" | "i32" | "i64" | "u8" | "u32" | "nat" => {
                    Some("an integer sensor is a range of values: `sensor n: 0..10`".into())
                }
                "boolean" | "Bool" | "Boolean" => Some("the type is written `bool`".into()),
                "float" | "double" | "f32" | "f64" | "number" | "Real" => {
                    Some("a continuous sensor is `real` (abstracted to its sign: -, 0, +) or `real >= 0`".into())
                }
                _ => None,
            },
            _ => None,
        }
    }
    fn expect(&mut self, tok: Tok) -> PResult<Span> {
        if self.peek() == &tok {
            Ok(self.bump().span)
        } else {
            Err(self.expected(&format!("`{}`", tok.text())))
        }
    }
    fn ident(&mut self, what: &str) -> PResult<Ident> {
        match self.peek().clone() {
            Tok::Ident(name) => {
                let span = self.bump().span;
                Ok(Ident { name, span })
            }
            _ => Err(self.expected(what)),
        }
    }

    /// Skips to the next token that starts an item (or the end).
    fn recover_item(&mut self) {
        while !self.peek().starts_item() && self.peek() != &Tok::Eof {
            self.bump();
        }
    }

    fn file(&mut self) -> SpecFile {
        let mut name = None;
        if self.peek() == &Tok::Eof {
            self.diags.push(
                Diagnostic::error(Code::Syntax, "the file is empty")
                    .with_label(self.span(), "expected `spec NAME`")
                    .with_note("a spec starts with `spec NAME`, then declares sensors, a goal and actions"),
            );
            return SpecFile { name, items: vec![] };
        }
        if self.eat(&Tok::Spec) {
            match self.ident("the spec's name") {
                Ok(n) => name = Some(n),
                Err(_) => self.recover_item(),
            }
        } else {
            self.expected("`spec NAME` at the start of the file");
            self.recover_item();
        }
        let mut items = Vec::new();
        while self.peek() != &Tok::Eof {
            let before = self.pos;
            match self.item() {
                Ok(item) => items.push(item),
                Err(_) => {
                    // Make progress even when the error is at an item start.
                    if self.pos == before {
                        self.bump();
                    }
                    self.recover_item();
                }
            }
        }
        SpecFile { name, items }
    }

    fn item(&mut self) -> PResult<Item> {
        let start = self.span();
        match self.peek() {
            Tok::Virtual | Tok::Sensor => {
                let is_virtual = self.eat(&Tok::Virtual);
                self.expect(Tok::Sensor)?;
                let name = self.ident("a sensor name")?;
                self.expect(Tok::Colon)?;
                let (ty, ty_span) = self.type_expr()?;
                Ok(Item::Sensor(SensorDecl {
                    is_virtual,
                    name,
                    ty,
                    ty_span,
                    span: start.to(self.prev_span()),
                }))
            }
            Tok::Invariant => {
                self.bump();
                let e = self.expr()?;
                Ok(Item::Invariant(e, start.to(self.prev_span())))
            }
            Tok::Goal => {
                self.bump();
                let e = self.expr()?;
                Ok(Item::Goal(e, start.to(self.prev_span())))
            }
            Tok::Action => {
                self.bump();
                let name = self.ident("an action name")?;
                let rules = if self.peek() == &Tok::LBrace {
                    Some(self.rule_block())
                } else {
                    None
                };
                Ok(Item::Action(ActionDecl {
                    name,
                    rules,
                    span: start.to(self.prev_span()),
                }))
            }
            Tok::Event => {
                self.bump();
                let name = self.ident("an event name")?;
                self.expect(Tok::During)?;
                let mut during = vec![self.ident("an action name")?];
                while self.eat(&Tok::Comma) {
                    during.push(self.ident("an action name")?);
                }
                if self.peek() != &Tok::LBrace {
                    return Err(self.expected("`{` and the event's rules"));
                }
                let rules = self.rule_block();
                Ok(Item::Event(EventDecl {
                    name,
                    during,
                    rules,
                    span: start.to(self.prev_span()),
                }))
            }
            // `measure` is a contextual keyword: a word like any other unless a name follows it at
            // the start of an item, so that specs using it as a name still read.
            Tok::Ident(w)
                if w == "measure" && matches!(self.toks.get(self.pos + 1).map(|t| &t.tok), Some(Tok::Ident(_))) =>
            {
                self.bump();
                let name = self.ident("a measure name")?;
                Ok(Item::Measure(name, start.to(self.prev_span())))
            }
            Tok::Spec => {
                self.diags.push(
                    Diagnostic::error(Code::Syntax, "a second `spec` line")
                        .with_label(self.span(), "the spec is named once, at the start"),
                );
                Err(Reported)
            }
            _ => Err(self.expected("`sensor`, `invariant`, `goal`, `action`, `event` or `measure`")),
        }
    }

    fn type_expr(&mut self) -> PResult<(TypeExpr, Span)> {
        let start = self.span();
        match self.peek().clone() {
            Tok::Ident(w) if w == "bool" => {
                self.bump();
                Ok((TypeExpr::Bool, start))
            }
            Tok::Ident(w) if w == "real" => {
                self.bump();
                if self.eat(&Tok::Ge) {
                    let t = self.bump();
                    if t.tok != Tok::Int(0) {
                        self.diags.push(
                            Diagnostic::error(Code::RealNotZero, "a real sensor's bound must be `>= 0`")
                                .with_label(t.span, "expected `0`")
                                .with_note(
                                    "real sensors are abstracted to their sign, so the only bound is `real >= 0`",
                                ),
                        );
                        return Err(Reported);
                    }
                    Ok((TypeExpr::RealNonNeg, start.to(t.span)))
                } else {
                    Ok((TypeExpr::Real, start))
                }
            }
            Tok::Int(lo) => {
                self.bump();
                self.expect(Tok::DotDot)?;
                match self.peek().clone() {
                    Tok::Int(hi) => {
                        let end = self.bump().span;
                        Ok((TypeExpr::Range(lo, hi), start.to(end)))
                    }
                    _ => Err(self.expected("the range's upper bound")),
                }
            }
            _ => Err(self.expected("a sensor type (`bool`, `real`, `real >= 0` or `A..B`)")),
        }
    }

    /// `{ RULE... }`; errors inside are reported and skipped rule by rule.
    fn rule_block(&mut self) -> Vec<Rule> {
        let open = self.bump().span;
        let mut rules = Vec::new();
        loop {
            match self.peek() {
                Tok::RBrace => {
                    self.bump();
                    return rules;
                }
                Tok::When => match self.rule() {
                    Ok(r) => rules.push(r),
                    Err(_) => self.recover_rule(),
                },
                // `possible`: a contextual word, a rule's marker only where `when` follows.
                Tok::Ident(w) if w == "possible" && self.next_is(&Tok::When) => {
                    let start = self.bump().span;
                    match self.rule() {
                        Ok(mut r) => {
                            r.possible = true;
                            r.span = start.to(r.span);
                            rules.push(r);
                        }
                        Err(_) => self.recover_rule(),
                    }
                }
                Tok::Eof => {
                    self.diags.push(
                        Diagnostic::error(Code::Syntax, "unclosed `{`")
                            .with_label(self.span(), "expected `}`")
                            .with_secondary(open, "opened here"),
                    );
                    return rules;
                }
                t if t.starts_item() => {
                    self.diags.push(
                        Diagnostic::error(Code::Syntax, format!("expected `when` or `}}`, found {}", t.describe()))
                            .with_label(self.span(), "expected `}` before the next item")
                            .with_secondary(open, "this block is not closed"),
                    );
                    return rules;
                }
                _ => {
                    self.expected("`when`, `possible when` or `}`");
                    self.bump();
                    self.recover_rule();
                }
            }
        }
    }

    fn next_is(&self, tok: &Tok) -> bool {
        self.toks.get(self.pos + 1).map(|t| &t.tok) == Some(tok)
    }

    fn recover_rule(&mut self) {
        while !matches!(self.peek(), Tok::When | Tok::RBrace | Tok::Eof) && !self.peek().starts_item() {
            if matches!(self.peek(), Tok::Ident(w) if w == "possible") && self.next_is(&Tok::When) {
                break;
            }
            self.bump();
        }
    }

    fn rule(&mut self) -> PResult<Rule> {
        let start = self.expect(Tok::When)?;
        let cond = self.expr()?;
        self.expect(Tok::Then)?;
        let mut effects = vec![self.effect()?];
        while self.eat(&Tok::Comma) {
            effects.push(self.effect()?);
        }
        if self.peek() == &Tok::Amp {
            self.diags.push(
                Diagnostic::error(Code::Syntax, "effects are separated by `,`, not `&`")
                    .with_label(self.span(), "write `,` here")
                    .with_note("help: `then a = 2, b = 0` sets both; `&` joins the tests of a condition"),
            );
            return Err(Reported);
        }
        let rate = self.rate()?;
        let ticks = self.ticks()?;
        Ok(Rule {
            possible: false,
            cond,
            effects,
            rate,
            ticks,
            span: start.to(self.prev_span()),
        })
    }

    /// `ticks T` after the effects (and the rate): a contextual word, as `rate` is.
    fn ticks(&mut self) -> PResult<Option<(i64, Span)>> {
        if !matches!(self.peek(), Tok::Ident(w) if w == "ticks") {
            return Ok(None);
        }
        let start = self.bump().span;
        match self.peek().clone() {
            Tok::Int(t) => {
                let end = self.bump().span;
                Ok(Some((t, start.to(end))))
            }
            _ => Err(self.expected("the outcome's mean ticks, as in `ticks 12`")),
        }
    }

    /// `rate K of N` after the effects (`rate`, and `of` after it, are contextual words: a sensor
    /// may still be called `rate`, since an effect never follows another without a comma).
    fn rate(&mut self) -> PResult<Option<Rate>> {
        if !matches!(self.peek(), Tok::Ident(w) if w == "rate") {
            return Ok(None);
        }
        let start = self.bump().span;
        let seen = match self.peek().clone() {
            Tok::Int(k) => {
                self.bump();
                k
            }
            _ => return Err(self.expected("the times the outcome was seen, as in `rate 3 of 40`")),
        };
        if !matches!(self.peek(), Tok::Ident(w) if w == "of") {
            return Err(self.expected("`of` and the times the rule applied, as in `rate 3 of 40`"));
        }
        self.bump();
        match self.peek().clone() {
            Tok::Int(n) => {
                let end = self.bump().span;
                Ok(Some(Rate {
                    seen,
                    tries: n,
                    span: start.to(end),
                }))
            }
            _ => Err(self.expected("the times the rule applied, as in `rate 3 of 40`")),
        }
    }

    fn effect(&mut self) -> PResult<Effect> {
        let start = self.span();
        if self.eat(&Tok::Bang) {
            let sensor = self.ident("a sensor name")?;
            return Ok(Effect {
                span: start.to(sensor.span),
                sensor,
                kind: EffectKind::NotHolds,
            });
        }
        // `dec x`, `inc x` and `keep x`: contextual keywords, recognised only when a name follows.
        if let Tok::Ident(w) = self.peek() {
            let kind = match w.as_str() {
                "dec" => Some(EffectKind::Dec),
                "inc" => Some(EffectKind::Inc),
                "keep" => Some(EffectKind::Keep),
                _ => None,
            };
            if let Some(kind) = kind {
                if matches!(self.toks.get(self.pos + 1).map(|t| &t.tok), Some(Tok::Ident(_))) {
                    self.bump();
                    let sensor = self.ident("a sensor or measure name")?;
                    return Ok(Effect {
                        span: start.to(sensor.span),
                        sensor,
                        kind,
                    });
                }
            }
        }
        let sensor = self.ident("an effect (`x`, `!x`, `x = v`, `x in ...`, `x = *`, `dec x` or `inc x`)")?;
        if self.peek() == &Tok::Eq && self.toks.get(self.pos + 1).map(|t| &t.tok) == Some(&Tok::Star) {
            self.bump();
            let end = self.bump().span;
            return Ok(Effect {
                sensor,
                kind: EffectKind::Any,
                span: start.to(end),
            });
        }
        let test = self.test()?;
        Ok(Effect {
            sensor,
            kind: EffectKind::Test(test),
            span: start.to(self.prev_span()),
        })
    }

    /// What follows a sensor name in an atom or effect.
    fn test(&mut self) -> PResult<Test> {
        let op = match self.peek() {
            Tok::Eq => CmpOp::Eq,
            Tok::Ne => CmpOp::Ne,
            Tok::Lt => CmpOp::Lt,
            Tok::Le => CmpOp::Le,
            Tok::Gt => CmpOp::Gt,
            Tok::Ge => CmpOp::Ge,
            Tok::In => {
                self.bump();
                if self.peek() == &Tok::LBrace {
                    self.bump();
                    let mut lits = vec![self.lit()?];
                    while self.eat(&Tok::Comma) {
                        lits.push(self.lit()?);
                    }
                    self.expect(Tok::RBrace)?;
                    return Ok(Test::InSet(lits));
                }
                let lo = self.lit()?;
                self.expect(Tok::DotDot)?;
                let hi = self.lit()?;
                return Ok(Test::InRange(lo, hi));
            }
            _ => return Ok(Test::Holds),
        };
        self.bump();
        let lit = self.lit()?;
        Ok(Test::Cmp(op, lit))
    }

    fn lit(&mut self) -> PResult<LitS> {
        let lit = match self.peek() {
            Tok::Int(i) => Lit::Int(*i),
            Tok::True => Lit::Bool(true),
            Tok::False => Lit::Bool(false),
            Tok::Star => {
                self.diags.push(
                    Diagnostic::error(Code::Syntax, "`*` is only allowed as `x = *` in an effect")
                        .with_label(self.span(), "not a value here")
                        .with_note("in a condition, leave the sensor out to mean any value"),
                );
                return Err(Reported);
            }
            _ => return Err(self.expected("a value (an integer, `true` or `false`)")),
        };
        let span = self.bump().span;
        Ok(LitS { lit, span })
    }

    fn enter(&mut self) -> PResult<()> {
        self.depth += 1;
        if self.depth > MAX_DEPTH {
            self.diags.push(
                Diagnostic::error(Code::TooDeep, format!("formula nested deeper than {MAX_DEPTH} levels"))
                    .with_label(self.span(), "too deep")
                    .with_note("split the formula, or remove redundant parentheses and negations"),
            );
            return Err(Reported);
        }
        Ok(())
    }

    pub fn expr(&mut self) -> PResult<Expr> {
        self.enter()?;
        let r = self.implies();
        self.depth -= 1;
        r
    }

    fn implies(&mut self) -> PResult<Expr> {
        let lhs = self.or()?;
        if self.eat(&Tok::Implies) {
            let rhs = self.expr()?;
            return Ok(Expr::Implies(Box::new(lhs), Box::new(rhs)));
        }
        Ok(lhs)
    }

    fn or(&mut self) -> PResult<Expr> {
        let mut xs = vec![self.and()?];
        while self.eat(&Tok::Pipe) {
            xs.push(self.and()?);
        }
        Ok(if xs.len() == 1 { xs.pop().unwrap() } else { Expr::Or(xs) })
    }

    fn and(&mut self) -> PResult<Expr> {
        let mut xs = vec![self.unary()?];
        while self.eat(&Tok::Amp) {
            xs.push(self.unary()?);
        }
        Ok(if xs.len() == 1 {
            xs.pop().unwrap()
        } else {
            Expr::And(xs)
        })
    }

    fn unary(&mut self) -> PResult<Expr> {
        let start = self.span();
        if self.eat(&Tok::Bang) {
            self.enter()?;
            let inner = self.unary();
            self.depth -= 1;
            let inner = inner?;
            let span = start.to(inner.span());
            return Ok(Expr::Not(Box::new(inner), span));
        }
        self.primary()
    }

    fn primary(&mut self) -> PResult<Expr> {
        let start = self.span();
        match self.peek().clone() {
            Tok::True => Ok(Expr::Const(true, self.bump().span)),
            Tok::False => Ok(Expr::Const(false, self.bump().span)),
            Tok::LParen => {
                self.bump();
                let inner = self.expr()?;
                let end = self.expect(Tok::RParen)?;
                Ok(Expr::Paren(Box::new(inner), start.to(end)))
            }
            Tok::Ident(name) => {
                let span = self.bump().span;
                let sensor = Ident { name, span };
                let test = self.test()?;
                Ok(Expr::Atom {
                    sensor,
                    test,
                    span: start.to(self.prev_span()),
                })
            }
            _ => Err(self.expected("a formula (a sensor test, `true`, `false`, `!` or `(`)")),
        }
    }
}

fn keyword_hint(w: &str) -> Option<&'static str> {
    crate::diag::suggest(w, crate::spec::lexer::KEYWORDS.iter().map(|(k, _)| *k)).filter(|k| *k != w)
}
