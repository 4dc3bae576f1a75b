//! The syntax tree of a spec file, as written (names unresolved).

use crate::diag::Span;

#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Ident {
    pub name: String,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SpecFile {
    pub name: Option<Ident>,
    pub items: Vec<Item>,
}

#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Item {
    Sensor(SensorDecl),
    Invariant(Expr, Span),
    Goal(Expr, Span),
    Action(ActionDecl),
    Event(EventDecl),
    /// `measure NAME`: a quantity no stimulus reads, ordered by `dec NAME` / `inc NAME` effects.
    Measure(Ident, Span),
}

impl Item {
    pub fn span(&self) -> Span {
        match self {
            Item::Sensor(s) => s.span,
            Item::Invariant(_, s) | Item::Goal(_, s) => *s,
            Item::Action(a) => a.span,
            Item::Event(e) => e.span,
            Item::Measure(_, s) => *s,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Eq)]
pub enum TypeExpr {
    Bool,
    Range(i64, i64),
    Real,
    RealNonNeg,
}

#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SensorDecl {
    pub is_virtual: bool,
    pub name: Ident,
    pub ty: TypeExpr,
    pub ty_span: Span,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ActionDecl {
    pub name: Ident,
    /// `None` for `action NAME` without braces: the rules are to be learned.
    pub rules: Option<Vec<Rule>>,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq, Eq)]
pub struct EventDecl {
    pub name: Ident,
    pub during: Vec<Ident>,
    pub rules: Vec<Rule>,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Rule {
    /// `possible when ...`: the outcome may happen, but no network may rely on it for progress.
    pub possible: bool,
    pub cond: Expr,
    pub effects: Vec<Effect>,
    /// `rate K of N`: the outcome was seen K times in N tries where the rule applies.
    pub rate: Option<Rate>,
    /// `ticks T`: the outcome takes T ticks on average.
    pub ticks: Option<(i64, Span)>,
    pub span: Span,
}

/// `rate K of N` after a rule's effects: how often its outcome happens where it applies (the
/// learner writes its counts). It weights the compiler's expected steps and changes no verdict.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Rate {
    pub seen: i64,
    pub tries: i64,
    pub span: Span,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CmpOp {
    Eq,
    Ne,
    Lt,
    Le,
    Gt,
    Ge,
}

impl CmpOp {
    pub fn text(self) -> &'static str {
        match self {
            CmpOp::Eq => "=",
            CmpOp::Ne => "!=",
            CmpOp::Lt => "<",
            CmpOp::Le => "<=",
            CmpOp::Gt => ">",
            CmpOp::Ge => ">=",
        }
    }
}

#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Lit {
    Int(i64),
    Bool(bool),
}

#[derive(Clone, Debug, PartialEq, Eq)]
pub struct LitS {
    pub lit: Lit,
    pub span: Span,
}

/// The right-hand side of a comparison with one sensor.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Test {
    /// `x` alone: a bool sensor is true.
    Holds,
    Cmp(CmpOp, LitS),
    InRange(LitS, LitS),
    InSet(Vec<LitS>),
}

#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Expr {
    Const(bool, Span),
    Atom {
        sensor: Ident,
        test: Test,
        span: Span,
    },
    Not(Box<Expr>, Span),
    /// n-ary, so that a long chain `a & b & c ...` does not make a deep tree.
    And(Vec<Expr>),
    Or(Vec<Expr>),
    Implies(Box<Expr>, Box<Expr>),
    Paren(Box<Expr>, Span),
}

impl Expr {
    pub fn span(&self) -> Span {
        match self {
            Expr::Const(_, s) | Expr::Atom { span: s, .. } | Expr::Not(_, s) | Expr::Paren(_, s) => *s,
            Expr::And(xs) | Expr::Or(xs) => xs[0].span().to(xs[xs.len() - 1].span()),
            Expr::Implies(a, b) => a.span().to(b.span()),
        }
    }
}

#[derive(Clone, Debug, PartialEq, Eq)]
pub enum EffectKind {
    /// `x`, `!x` for bool sensors, or any comparison.
    Test(Test),
    /// `!x`.
    NotHolds,
    /// `x = *`.
    Any,
    /// `dec x`: the magnitude of a numeric sensor (or a measure) strictly decreases.
    Dec,
    /// `inc x`: it strictly increases.
    Inc,
    /// `keep x`: its magnitude (and so its value class) does not change.
    Keep,
}

#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Effect {
    pub sensor: Ident,
    pub kind: EffectKind,
    pub span: Span,
}
