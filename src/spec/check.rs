//! The checker: resolves names, types values, and lowers the syntax tree
//! into the typed [`Model`], reporting every problem it finds.

use super::ast::{self, CmpOp, EffectKind, Expr, Item, Lit, LitS, Test, TypeExpr};
use crate::diag::{Code, Diagnostic, Span};
use crate::model::{
    Action, ActionId, Direction, Domain, Effect, Formula, Magnitude, Model, Origin, Quantity, Rule, Sensor, SensorId,
    ValueSet,
};
use std::collections::BTreeMap;

/// Checker options; each has a default and a range.
#[derive(Clone, Debug)]
pub struct CheckOptions {
    /// The largest number of valuations (product of the sensors' domain
    /// sizes) the checker builds a state space for. Default 2^26 =
    /// 67 108 864; range 1 to 2^32 (state indices are 32-bit in the verifier).
    pub max_states: u64,
    /// When to give up the checks that scan states rule by rule (dead and no-change rules; warning
    /// W0107 says they were cut). The errors that decide whether a model exists (an empty space, an
    /// unsatisfiable goal) are always computed. Default: none.
    pub deadline: Option<std::time::Instant>,
}

pub const DEFAULT_MAX_STATES: u64 = 1 << 26;
/// The widest integer range a `dec`/`inc` effect takes: its successor lists are built per value.
pub const MAX_MAGNITUDE_RANGE: u64 = 4096;
pub const HARD_MAX_STATES: u64 = 1 << 32;

impl Default for CheckOptions {
    fn default() -> Self {
        CheckOptions {
            max_states: DEFAULT_MAX_STATES,
            deadline: None,
        }
    }
}

pub fn check(
    file: &ast::SpecFile,
    source_name: &str,
    opts: &CheckOptions,
    diags: &mut Vec<Diagnostic>,
) -> Option<Model> {
    let errors_before = diags.iter().filter(|d| d.is_error()).count();
    let (sensors, ty_spans) = declare_sensors(file, diags);
    let limit = opts.max_states.min(HARD_MAX_STATES);
    let (n_valuations, too_large) = size_check(&sensors, &ty_spans, limit, diags);
    let mut strides = Vec::with_capacity(sensors.len());
    let mut acc: u64 = 1;
    for s in &sensors {
        strides.push(acc);
        acc = acc.saturating_mul(s.domain.size());
    }
    let (measures, measure_spans) = declare_measures(file, &sensors, diags);
    let mut lower = Lowerer {
        sensors: &sensors,
        diags: &mut *diags,
        used: vec![false; sensors.len()],
        max_domain: limit,
        measure_decreased: vec![false; measures.len()],
        measures,
    };
    let (invariants, invariant_spans, goal) = lower_invariants_and_goal(file, &mut lower);
    // Actions first, then events join the actions they happen during.
    let (mut actions, mut names) = declare_actions(file, &mut lower);
    join_events(file, &mut lower, &mut actions, &mut names);
    let used = std::mem::take(&mut lower.used);
    let measures = std::mem::take(&mut lower.measures);
    let measure_decreased = std::mem::take(&mut lower.measure_decreased);
    drop(lower);
    for (k, decreased) in measure_decreased.iter().enumerate() {
        if !decreased {
            diags.push(
                Diagnostic::warning(
                    Code::MeasureNeverDecreased,
                    format!("measure `{}` is never decreased", measures[k]),
                )
                .with_label(measure_spans[k], "no rule says `dec` of it")
                .with_note("a measure breaks only the cycles on which some rule decreases it"),
            );
        }
    }
    usage_warnings(file, goal.is_none(), &actions, &sensors, &used, diags);
    let errors_now = diags.iter().filter(|d| d.is_error()).count();
    if errors_now > errors_before || too_large {
        return None;
    }
    let (goal, goal_span) = goal?;
    let model = Model {
        name: file.name.as_ref().map(|n| n.name.clone()).unwrap_or_default(),
        source: source_name.to_string(),
        sensors,
        invariants,
        goal,
        actions,
        strides,
        n_valuations: n_valuations as u64,
        measures,
    };
    space_checks(&model, &invariant_spans, goal_span, opts.deadline, diags).then_some(model)
}

/// The measure declarations, in order, with their spans; a name taken by a sensor or another
/// measure is an error.
fn declare_measures(file: &ast::SpecFile, sensors: &[Sensor], diags: &mut Vec<Diagnostic>) -> (Vec<String>, Vec<Span>) {
    let mut names: Vec<String> = Vec::new();
    let mut spans: Vec<Span> = Vec::new();
    for item in &file.items {
        if let Item::Measure(id, _) = item {
            let taken = sensors
                .iter()
                .find(|s| s.name == id.name)
                .map(|s| s.span)
                .or_else(|| names.iter().position(|n| *n == id.name).map(|k| spans[k]));
            if let Some(prev) = taken {
                diags.push(
                    Diagnostic::error(Code::Duplicate, format!("the name `{}` is declared twice", id.name))
                        .with_label(id.span, "measure declared here")
                        .with_secondary(prev, "the name is taken here"),
                );
                continue;
            }
            names.push(id.name.clone());
            spans.push(id.span);
        }
    }
    (names, spans)
}

/// The sensor declarations, in order, and the span of each one's type.
fn declare_sensors(file: &ast::SpecFile, diags: &mut Vec<Diagnostic>) -> (Vec<Sensor>, Vec<Span>) {
    let mut sensors: Vec<Sensor> = Vec::new();
    let mut sensor_decl_spans: BTreeMap<String, Span> = BTreeMap::new();
    let mut ty_spans: Vec<Span> = Vec::new();

    for item in &file.items {
        if let Item::Sensor(sd) = item {
            if let Some(prev) = sensor_decl_spans.get(&sd.name.name) {
                diags.push(
                    Diagnostic::error(Code::Duplicate, format!("sensor `{}` is declared twice", sd.name.name))
                        .with_label(sd.name.span, "declared again here")
                        .with_secondary(*prev, "first declared here"),
                );
                continue;
            }
            let domain = match sd.ty {
                TypeExpr::Bool => Domain::Bool,
                TypeExpr::Real => Domain::Real,
                TypeExpr::RealNonNeg => Domain::RealNonNeg,
                TypeExpr::Range(lo, hi) => {
                    if lo > hi {
                        diags.push(
                            Diagnostic::error(Code::EmptyRange, format!("the range {lo}..{hi} is empty"))
                                .with_label(sd.ty_span, "the lower bound exceeds the upper bound")
                                .with_note(format!("help: write `{hi}..{lo}`")),
                        );
                        // Still declared (as the range it most likely means), so that its uses
                        // resolve and the one mistake gives one error, not one per use.
                        Domain::Int { lo: hi, hi: lo }
                    } else {
                        Domain::Int { lo, hi }
                    }
                }
            };
            sensor_decl_spans.insert(sd.name.name.clone(), sd.name.span);
            sensors.push(Sensor {
                name: sd.name.name.clone(),
                domain,
                is_virtual: sd.is_virtual,
                span: sd.name.span,
            });
            ty_spans.push(sd.ty_span);
        }
    }

    (sensors, ty_spans)
}

/// The number of valuations (saturating), and whether it passes `limit`
/// (an error, said here).
fn size_check(sensors: &[Sensor], ty_spans: &[Span], limit: u64, diags: &mut Vec<Diagnostic>) -> (u128, bool) {
    // The size of the state space, computed without overflow.
    let n_valuations: u128 = sensors
        .iter()
        .fold(1u128, |acc, s| acc.saturating_mul(u128::from(s.domain.size())));
    let too_large = n_valuations > u128::from(limit);
    if too_large {
        let widest = (0..sensors.len()).rev().max_by_key(|&i| sensors[i].domain.size());
        let shown = if n_valuations == u128::MAX {
            "more than 10^38".to_string()
        } else {
            n_valuations.to_string()
        };
        let mut d = Diagnostic::error(
            Code::TooLarge,
            format!("the state space has {shown} valuations, more than the limit of {limit}"),
        );
        if let Some(i) = widest {
            d = d.with_label(
                ty_spans[i],
                format!("this sensor alone has {} values", sensors[i].domain.size()),
            );
        }
        d = d.with_note(format!(
            "help: raise the limit with `--max-states N` (at most {HARD_MAX_STATES}), or abstract the sensor more coarsely"
        ));
        diags.push(d);
    }

    (n_valuations, too_large)
}

type Invariants = (Vec<Formula>, Vec<Span>, Option<(Formula, Span)>);

/// The invariants with their spans, and the goal.
fn lower_invariants_and_goal(file: &ast::SpecFile, lower: &mut Lowerer<'_>) -> Invariants {
    let mut invariants = Vec::new();
    let mut invariant_spans = Vec::new();
    let mut goal: Option<(Formula, Span)> = None;
    for item in &file.items {
        match item {
            Item::Invariant(e, span) => {
                if let Some(f) = lower.formula(e) {
                    invariants.push(f);
                    invariant_spans.push(*span);
                }
            }
            Item::Goal(e, span) => {
                let f = lower.formula(e);
                if let Some((_, first)) = &goal {
                    lower.diags.push(
                        Diagnostic::error(Code::Goal, "a second goal")
                            .with_label(*span, "the spec has a goal already")
                            .with_secondary(*first, "first goal here")
                            .with_note("help: combine the goals with `&` or `|` into one formula"),
                    );
                } else if let Some(f) = f {
                    goal = Some((f, *span));
                } else {
                    goal = Some((Formula::Const(false), *span));
                }
            }
            _ => {}
        }
    }

    (invariants, invariant_spans, goal)
}

/// The actions with their own rules, and the names taken.
fn declare_actions(file: &ast::SpecFile, lower: &mut Lowerer<'_>) -> (Vec<Action>, BTreeMap<String, Span>) {
    let mut actions: Vec<Action> = Vec::new();
    let mut names: BTreeMap<String, Span> = BTreeMap::new();
    for item in &file.items {
        if let Item::Action(ad) = item {
            if let Some(prev) = names.get(&ad.name.name) {
                lower.diags.push(
                    Diagnostic::error(Code::Duplicate, format!("action `{}` is declared twice", ad.name.name))
                        .with_label(ad.name.span, "declared again here")
                        .with_secondary(*prev, "first declared here"),
                );
                continue;
            }
            names.insert(ad.name.name.clone(), ad.name.span);
            let rules = ad
                .rules
                .iter()
                .flatten()
                .filter_map(|r| lower.rule(r, Origin::Action))
                .collect();
            actions.push(Action {
                name: ad.name.name.clone(),
                rules,
                to_learn: ad.rules.is_none(),
                span: ad.name.span,
            });
        }
    }
    (actions, names)
}

/// Each event's rules join the actions it happens during.
fn join_events(
    file: &ast::SpecFile,
    lower: &mut Lowerer<'_>,
    actions: &mut [Action],
    names: &mut BTreeMap<String, Span>,
) {
    for item in &file.items {
        if let Item::Event(ev) = item {
            if let Some(prev) = names.get(&ev.name.name) {
                lower.diags.push(
                    Diagnostic::error(
                        Code::Duplicate,
                        format!("the name `{}` is declared twice", ev.name.name),
                    )
                    .with_label(ev.name.span, "event declared here")
                    .with_secondary(*prev, "the name is taken here"),
                );
                continue;
            }
            names.insert(ev.name.name.clone(), ev.name.span);
            let rules: Vec<Rule> = ev
                .rules
                .iter()
                .filter_map(|r| lower.rule(r, Origin::Event(ev.name.name.clone())))
                .collect();
            let mut seen: Vec<&str> = Vec::new();
            for target in &ev.during {
                let Some(ai) = actions.iter().position(|a| a.name == target.name) else {
                    let d = Diagnostic::error(Code::Unknown, format!("unknown action `{}`", target.name))
                        .with_label(target.span, "no action has this name")
                        .with_suggestion(&target.name, actions.iter().map(|a| a.name.as_str()));
                    lower.diags.push(d);
                    continue;
                };
                if seen.contains(&target.name.as_str()) {
                    lower.diags.push(
                        Diagnostic::warning(Code::Duplicate, format!("`{}` is listed twice", target.name))
                            .with_label(target.span, "listed again here"),
                    );
                    continue;
                }
                seen.push(&target.name);
                actions[ai].rules.extend(rules.iter().cloned());
            }
        }
    }
}

/// A missing goal (an error), actions without rules and unused sensors
/// (warnings).
fn usage_warnings(
    file: &ast::SpecFile,
    no_goal: bool,
    actions: &[Action],
    sensors: &[Sensor],
    used: &[bool],
    diags: &mut Vec<Diagnostic>,
) {
    if no_goal {
        let span = file.name.as_ref().map(|n| n.span).unwrap_or_default();
        diags.push(
            Diagnostic::error(Code::Goal, "the spec has no goal")
                .with_label(span, "this spec needs a `goal FORMULA`")
                .with_note(goal_hint(sensors)),
        );
    }

    // Only for a spec otherwise fine: with errors, the missing actions are
    // seldom the news.
    if actions.is_empty() && !diags.iter().any(|d| d.is_error()) {
        let span = file.name.as_ref().map(|n| n.span).unwrap_or_default();
        diags.push(
            Diagnostic::warning(Code::NoActions, "the spec has no actions")
                .with_label(span, "nothing can change a state of this spec")
                .with_note("help: declare what the robot can do, as `action NAME { when FORMULA then EFFECT }`"),
        );
    }
    for a in actions {
        if a.to_learn && a.rules.is_empty() {
            diags.push(
                Diagnostic::warning(Code::NoRules, format!("action `{}` has no rules", a.name))
                    .with_label(a.span, "declared without rules")
                    .with_note("`ranc learn` fills in the rules of actions declared without braces"),
            );
        }
    }
    for (i, s) in sensors.iter().enumerate() {
        if !used[i] {
            diags.push(
                Diagnostic::warning(Code::UnusedSensor, format!("sensor `{}` is never used", s.name))
                    .with_label(s.span, "no formula or effect mentions it")
                    .with_note("an unused sensor multiplies the state space without changing any behaviour"),
            );
        }
    }
}

/// "add a goal", with an example made of the spec's own first sensor.
fn goal_hint(sensors: &[Sensor]) -> String {
    let example = match sensors.first() {
        None => "goal true".to_string(),
        Some(s) => match s.domain {
            Domain::Bool => format!("goal {}", s.name),
            Domain::Int { hi, .. } => format!("goal {} = {hi}", s.name),
            Domain::Real | Domain::RealNonNeg => format!("goal {} = 0", s.name),
        },
    };
    format!("help: add a line `goal FORMULA`, such as `{example}`")
}

/// The checks that need the state space: an empty space or an
/// unsatisfiable goal (errors, and `false`), dead rules and rules that
/// never change the state (warnings).
fn space_checks(
    model: &Model,
    invariant_spans: &[Span],
    goal_span: Span,
    deadline: Option<std::time::Instant>,
    diags: &mut Vec<Diagnostic>,
) -> bool {
    const CLOCK_STRIDE: usize = 1 << 12;
    let out_of_time = || deadline.is_some_and(|d| std::time::Instant::now() >= d);
    let space = model.space_set();
    if space.is_empty() {
        let mut d = Diagnostic::error(Code::EmptySpace, "the invariants exclude every state");
        for (k, s) in invariant_spans.iter().enumerate() {
            d = if k == 0 {
                d.with_label(*s, "no valuation satisfies all invariants")
            } else {
                d.with_secondary(*s, "")
            };
        }
        diags.push(d);
        return false;
    }
    let mut goal_set = model.eval_set(&model.goal);
    goal_set.and_with(&space);
    if goal_set.is_empty() {
        diags.push(
            Diagnostic::error(Code::GoalUnsatisfiable, "no state satisfies the goal")
                .with_label(goal_span, "unsatisfiable within the invariants"),
        );
        return false;
    }
    for a in &model.actions {
        for r in &a.rules {
            if out_of_time() {
                diags.push(
                    Diagnostic::warning(Code::ChecksStopped, "the rule checks stopped at the time limit")
                        .with_label(
                            r.span,
                            "rules from here on were not checked for dead or no-change conditions",
                        )
                        .with_note("the model is complete; only these warnings may be missing (raise --timeout)"),
                );
                return true;
            }
            let mut cond = model.eval_set(&r.cond);
            cond.and_with(&space);
            let what = match &r.origin {
                Origin::Action => format!("this rule of `{}`", a.name),
                Origin::Event(e) => format!("this rule of event `{e}` (during `{}`)", a.name),
            };
            if cond.is_empty() {
                diags.push(
                    Diagnostic::warning(Code::DeadRule, "a rule whose condition no state satisfies")
                        .with_label(r.span, format!("{what} can never apply")),
                );
                continue;
            }
            let mut out = Vec::new();
            let mut stopped = false;
            let changes = cond.ones().enumerate().any(|(k, s)| {
                if k % CLOCK_STRIDE == CLOCK_STRIDE - 1 && out_of_time() {
                    stopped = true;
                    return true;
                }
                out.clear();
                model.rule_successors(r, s, |t| space.get(t), &mut out);
                !out.is_empty()
            });
            if stopped {
                diags.push(
                    Diagnostic::warning(Code::ChecksStopped, "the rule checks stopped at the time limit")
                        .with_label(r.span, "rules from here on were not checked for no-change conditions")
                        .with_note("the model is complete; only these warnings may be missing (raise --timeout)"),
                );
                return true;
            }
            if !changes {
                diags.push(
                    Diagnostic::warning(Code::NoChange, "a rule that can never change the state")
                        .with_label(r.span, format!("{what} leads nowhere"))
                        .with_note(
                            "its effects already hold wherever its condition holds, or lead outside the invariants",
                        ),
                );
            }
        }
    }
    true
}

/// Lowers formulas and effects against a sensor table.
pub struct Lowerer<'a> {
    pub sensors: &'a [Sensor],
    pub diags: &'a mut Vec<Diagnostic>,
    pub used: Vec<bool>,
    /// Sensors with larger domains were reported as too large already;
    /// their value sets are not built.
    pub max_domain: u64,
    /// The measures' names, in declaration order (targets of `dec`/`inc` only).
    pub measures: Vec<String>,
    /// Whether some rule decreases each measure (a measure never decreased orders nothing).
    pub measure_decreased: Vec<bool>,
}

impl<'a> Lowerer<'a> {
    pub fn new(sensors: &'a [Sensor], diags: &'a mut Vec<Diagnostic>) -> Lowerer<'a> {
        Lowerer {
            sensors,
            diags,
            used: vec![false; sensors.len()],
            max_domain: u64::MAX,
            measures: Vec::new(),
            measure_decreased: Vec::new(),
        }
    }

    fn resolve(&mut self, id: &ast::Ident) -> Option<SensorId> {
        match self.sensors.iter().position(|s| s.name == id.name) {
            Some(i) => {
                self.used[i] = true;
                Some(SensorId(i as u32))
            }
            None if self.measures.contains(&id.name) => {
                let d = Diagnostic::error(Code::Unknown, format!("`{}` is a measure, not a sensor", id.name))
                    .with_label(id.span, "a measure cannot be read or set")
                    .with_note(format!(
                        "a measure only orders cycles: write `dec {0}` or `inc {0}` among a rule's effects",
                        id.name
                    ));
                self.diags.push(d);
                None
            }
            None => {
                let d = Diagnostic::error(Code::Unknown, format!("unknown sensor `{}`", id.name))
                    .with_label(id.span, "not declared")
                    .with_suggestion(&id.name, self.sensors.iter().map(|s| s.name.as_str()));
                self.diags.push(d);
                None
            }
        }
    }

    /// Lowers a formula; `None` when it had errors (all reported).
    pub fn formula(&mut self, e: &Expr) -> Option<Formula> {
        Some(match e {
            Expr::Const(b, _) => Formula::Const(*b),
            Expr::Paren(inner, _) => return self.formula(inner),
            Expr::Not(inner, _) => Formula::Not(Box::new(self.formula(inner)?)),
            Expr::And(xs) | Expr::Or(xs) => {
                let parts: Vec<Option<Formula>> = xs.iter().map(|x| self.formula(x)).collect();
                let parts: Option<Vec<Formula>> = parts.into_iter().collect();
                if matches!(e, Expr::And(_)) {
                    Formula::And(parts?)
                } else {
                    Formula::Or(parts?)
                }
            }
            Expr::Implies(a, b) => {
                let (a, b) = (self.formula(a), self.formula(b));
                Formula::Implies(Box::new(a?), Box::new(b?))
            }
            Expr::Atom { sensor, test, span } => {
                let id = self.resolve(sensor)?;
                let vs = self.test(id, test, *span)?;
                self.warn_trivial(id, &vs, *span);
                Formula::In(id, vs)
            }
        })
    }

    fn warn_trivial(&mut self, id: SensorId, vs: &ValueSet, span: Span) {
        if vs.is_empty() || (vs.is_full() && self.sensors[id.idx()].domain != Domain::Bool) {
            let what = if vs.is_empty() { "no value" } else { "every value" };
            self.diags.push(
                Diagnostic::warning(
                    Code::Trivial,
                    format!("{what} of `{}` satisfies this test", self.sensors[id.idx()].name),
                )
                .with_label(span, format!("always {}", vs.is_full()))
                .with_note(format!(
                    "`{}` is of type `{}`",
                    self.sensors[id.idx()].name,
                    self.sensors[id.idx()].domain.type_text()
                )),
            );
        }
    }

    fn rule(&mut self, r: &ast::Rule, origin: Origin) -> Option<Rule> {
        let cond = self.formula(&r.cond);
        let mut effects: Vec<Effect> = Vec::new();
        let mut effect_spans: Vec<Span> = Vec::new();
        let mut magnitudes: Vec<(Magnitude, Span)> = Vec::new();
        let mut ok = true;
        for eff in &r.effects {
            if let EffectKind::Dec | EffectKind::Inc | EffectKind::Keep = eff.kind {
                ok &= self.magnitude(eff, &mut magnitudes);
                continue;
            }
            let Some(id) = self.resolve(&eff.sensor) else {
                ok = false;
                continue;
            };
            if let Some(k) = effects.iter().position(|e| e.sensor == id) {
                self.diags.push(
                    Diagnostic::error(
                        Code::EffectTwice,
                        format!("sensor `{}` is named twice in one rule's effects", eff.sensor.name),
                    )
                    .with_label(eff.span, "named again here")
                    .with_secondary(effect_spans[k], "first named here")
                    .with_note("help: give the sensor's possible next values in one effect, e.g. `x in {1, 2}`"),
                );
                ok = false;
                continue;
            }
            let domain = &self.sensors[id.idx()].domain;
            if domain.size() > self.max_domain {
                ok = false;
                continue;
            }
            let values = match &eff.kind {
                EffectKind::Any => Some(ValueSet::full(domain.size())),
                EffectKind::NotHolds => {
                    if *domain == Domain::Bool {
                        Some(ValueSet::single(2, 0))
                    } else {
                        self.diags.push(self.not_bool(id, eff.span));
                        None
                    }
                }
                EffectKind::Test(t) => self.test(id, t, eff.span),
                EffectKind::Dec | EffectKind::Inc | EffectKind::Keep => {
                    unreachable!("magnitude effects are lowered above")
                }
            };
            match values {
                Some(values) => {
                    if values.is_empty() {
                        self.warn_trivial(id, &values, eff.span);
                    }
                    effects.push(Effect { sensor: id, values });
                    effect_spans.push(eff.span);
                }
                None => ok = false,
            }
        }
        if !ok {
            return None;
        }
        for (m, span) in &magnitudes {
            ok &= self.check_possible(m, span, &effects);
        }
        let rate = r.rate.and_then(|rate| self.rate(&rate));
        ok &= r.rate.is_none() || rate.is_some();
        let ticks = r.ticks.and_then(|(t, span)| self.ticks(t, span));
        ok &= r.ticks.is_none() || ticks.is_some();
        if !ok {
            return None;
        }
        Some(Rule {
            possible: r.possible,
            rate,
            ticks,
            cond: cond?,
            effects,
            magnitudes: magnitudes.into_iter().map(|(m, _)| m).collect(),
            origin,
            span: r.span,
        })
    }

    /// `ticks T` with T at least 1, or `None` (reported).
    fn ticks(&mut self, t: i64, span: Span) -> Option<u64> {
        if t >= 1 {
            return Some(t as u64);
        }
        self.diags.push(
            Diagnostic::error(Code::BadRate, format!("`ticks {t}`: an outcome takes at least 1 tick"))
                .with_label(span, "expected `ticks T` with T >= 1")
                .with_note("help: T is the mean number of ticks the outcome took (`ticks 12`)"),
        );
        None
    }

    /// `rate K of N` as counts, or `None` (reported) when no counts can give it.
    fn rate(&mut self, rate: &ast::Rate) -> Option<(u64, u64)> {
        if rate.seen >= 1 && rate.seen <= rate.tries {
            return Some((rate.seen as u64, rate.tries as u64));
        }
        let what = if rate.seen < 1 {
            "an outcome seen 0 times has no rate: the rule would never fire"
        } else {
            "an outcome cannot be seen more often than its rule applied"
        };
        self.diags.push(
            Diagnostic::error(Code::BadRate, format!("`rate {} of {}`: {what}", rate.seen, rate.tries))
                .with_label(rate.span, "expected `rate K of N` with 1 <= K <= N")
                .with_note(
                    "help: K counts the times the outcome was seen, N the times the rule applied (`rate 3 of 40`)",
                ),
        );
        None
    }

    /// Lowers `dec x` / `inc x` into `out`; false (with the error reported) when it cannot be.
    fn magnitude(&mut self, eff: &ast::Effect, out: &mut Vec<(Magnitude, Span)>) -> bool {
        let dir = match eff.kind {
            EffectKind::Dec => Direction::Dec,
            EffectKind::Inc => Direction::Inc,
            _ => Direction::Keep,
        };
        let word = dir.word();
        let quantity = match self.measures.iter().position(|m| *m == eff.sensor.name) {
            Some(k) => {
                if dir == Direction::Dec {
                    self.measure_decreased[k] = true;
                }
                Quantity::Measure(k as u32)
            }
            None => {
                let Some(id) = self.resolve(&eff.sensor) else {
                    return false;
                };
                let s = &self.sensors[id.idx()];
                let too_wide = matches!(s.domain, Domain::Int { .. }) && s.domain.size() > MAX_MAGNITUDE_RANGE;
                if s.domain == Domain::Bool || too_wide {
                    let why = if too_wide {
                        format!(
                            "`{}` has {} values; `{word}` takes ranges of at most {MAX_MAGNITUDE_RANGE}",
                            s.name,
                            s.domain.size()
                        )
                    } else {
                        format!("`{}` is a bool: it has no magnitude", s.name)
                    };
                    self.diags.push(
                        Diagnostic::error(
                            Code::MagnitudeType,
                            format!("`{word}` needs a numeric sensor or a measure"),
                        )
                        .with_label(eff.span, why)
                        .with_note(
                            "magnitudes are for `real`, `real >= 0` and integer-range sensors, and for measures",
                        ),
                    );
                    return false;
                }
                Quantity::Sensor(id)
            }
        };
        if let Some((prev, span)) = out.iter().find(|(m, _)| m.quantity == quantity) {
            let (code, msg, help) = if prev.dir == dir {
                (
                    Code::EffectTwice,
                    format!("`{word} {}` is written twice in one rule", eff.sensor.name),
                    "help: write it once",
                )
            } else {
                (
                    Code::MagnitudeConflict,
                    format!("`{}` is given two magnitude directions in one rule", eff.sensor.name),
                    "help: one rule states one direction; write two rules for two outcomes",
                )
            };
            self.diags.push(
                Diagnostic::error(code, msg)
                    .with_label(eff.span, "here")
                    .with_secondary(*span, "and here")
                    .with_note(help),
            );
            return false;
        }
        out.push((Magnitude { quantity, dir }, eff.span));
        true
    }

    /// A magnitude effect that no current value allows together with the rule's value effect on the
    /// same sensor (`dist = 0, inc dist`) is an error: the rule could never apply.
    fn check_possible(&mut self, m: &Magnitude, span: &Span, effects: &[Effect]) -> bool {
        let Quantity::Sensor(id) = m.quantity else { return true };
        let Some(e) = effects.iter().find(|e| e.sensor == id) else {
            return true;
        };
        let domain = &self.sensors[id.idx()].domain;
        let possible = (0..domain.size() as u32).any(|v| {
            domain
                .magnitude_successors(v, m.dir)
                .iter()
                .any(|&w| e.values.contains(w))
        });
        if !possible {
            let word = m.dir.word();
            self.diags.push(
                Diagnostic::error(
                    Code::MagnitudeImpossible,
                    format!(
                        "`{word} {}` contradicts the rule's value for it",
                        self.sensors[id.idx()].name
                    ),
                )
                .with_label(*span, "no value can change this way into the values the rule allows")
                .with_note("the rule would never apply; drop one of the two effects"),
            );
            return false;
        }
        true
    }

    fn not_bool(&self, id: SensorId, span: Span) -> Diagnostic {
        let s = &self.sensors[id.idx()];
        let hint = match s.domain {
            Domain::Int { lo, .. } => format!("help: compare it with a value, e.g. `{} != {lo}`", s.name),
            _ => format!("help: compare it with 0, e.g. `{} > 0`", s.name),
        };
        Diagnostic::error(
            Code::TypeMismatch,
            format!("`{}` is of type `{}`, not bool", s.name, s.domain.type_text()),
        )
        .with_label(span, "a bare name (or `!name`) tests a bool sensor")
        .with_note(hint)
    }

    /// The value set a test denotes on one sensor.
    fn test(&mut self, id: SensorId, t: &Test, span: Span) -> Option<ValueSet> {
        let sensor = &self.sensors[id.idx()];
        let domain = sensor.domain.clone();
        let size = domain.size();
        if size > self.max_domain {
            return None;
        }
        match t {
            Test::Holds => {
                if domain == Domain::Bool {
                    Some(ValueSet::single(2, 1))
                } else {
                    let d = self.not_bool(id, span);
                    self.diags.push(d);
                    None
                }
            }
            Test::Cmp(op, lit) => {
                let v = self.value(id, lit, matches!(op, CmpOp::Eq | CmpOp::Ne))?;
                if domain == Domain::Bool && !matches!(op, CmpOp::Eq | CmpOp::Ne) {
                    self.diags.push(
                        Diagnostic::error(
                            Code::TypeMismatch,
                            format!("bool sensor `{}` has no order", sensor.name),
                        )
                        .with_label(span, format!("`{}` needs a number", op.text()))
                        .with_note("help: use `=`, `!=`, or the name alone"),
                    );
                    return None;
                }
                // `v` is the literal as a position on the sensor's number line.
                let pos = |k: u32| position(&domain, k);
                Some(ValueSet::from_fn(size, |k| {
                    let p = pos(k);
                    match op {
                        CmpOp::Eq => p == v,
                        CmpOp::Ne => p != v,
                        CmpOp::Lt => p < v,
                        CmpOp::Le => p <= v,
                        CmpOp::Gt => p > v,
                        CmpOp::Ge => p >= v,
                    }
                }))
            }
            Test::InRange(lo, hi) => {
                if !matches!(domain, Domain::Int { .. }) {
                    self.diags.push(self.range_not_int(id, span));
                    return None;
                }
                let a = self.value(id, lo, true)?;
                let b = self.value(id, hi, true)?;
                if a > b {
                    self.diags.push(
                        Diagnostic::error(Code::EmptyRange, "the range is empty")
                            .with_label(lo.span.to(hi.span), "the lower bound exceeds the upper bound"),
                    );
                    return None;
                }
                Some(ValueSet::from_fn(size, |k| {
                    let p = position(&domain, k);
                    a <= p && p <= b
                }))
            }
            Test::InSet(lits) => {
                if matches!(domain, Domain::Real | Domain::RealNonNeg) {
                    self.diags.push(self.range_not_int(id, span));
                    return None;
                }
                let mut vs = ValueSet::empty(size);
                let mut ok = true;
                for l in lits {
                    match self.value(id, l, true) {
                        Some(v) => {
                            if let Some(k) = (0..size as u32).find(|&k| position(&domain, k) == v) {
                                vs.insert(k);
                            }
                        }
                        None => ok = false,
                    }
                }
                ok.then_some(vs)
            }
        }
    }

    fn range_not_int(&self, id: SensorId, span: Span) -> Diagnostic {
        let s = &self.sensors[id.idx()];
        Diagnostic::error(
            Code::TypeMismatch,
            format!(
                "`in` needs an integer sensor; `{}` is of type `{}`",
                s.name,
                s.domain.type_text()
            ),
        )
        .with_label(span, "not an integer sensor")
        .with_note(match s.domain {
            Domain::Bool => format!("help: write `{}` or `!{}`", s.name, s.name),
            _ => format!("help: compare it with 0, e.g. `{} != 0`", s.name),
        })
    }

    /// Checks a literal against the sensor's type; returns its position on
    /// the number line used by [`position`]. `exact` asks that the value be
    /// in the domain (for `=`, `!=`, `in`).
    fn value(&mut self, id: SensorId, lit: &LitS, exact: bool) -> Option<i64> {
        let s = &self.sensors[id.idx()];
        match (&s.domain, &lit.lit) {
            (Domain::Bool, Lit::Bool(b)) => Some(i64::from(*b)),
            (Domain::Bool, Lit::Int(i)) => {
                self.diags.push(
                    Diagnostic::error(
                        Code::TypeMismatch,
                        format!("`{}` is bool, but is compared with `{i}`", s.name),
                    )
                    .with_label(lit.span, "expected `true` or `false`")
                    .with_note(format!("help: write `{}` or `!{}`", s.name, s.name)),
                );
                None
            }
            (Domain::Int { lo, hi }, Lit::Int(i)) => {
                if exact && (*i < *lo || *i > *hi) {
                    self.diags.push(
                        Diagnostic::error(Code::OutOfDomain, format!("{i} is outside the domain of `{}`", s.name))
                            .with_label(lit.span, format!("`{}` takes values {lo}..{hi}", s.name)),
                    );
                    return None;
                }
                Some(*i)
            }
            (Domain::Real | Domain::RealNonNeg, Lit::Int(0)) => Some(0),
            (Domain::Real | Domain::RealNonNeg, Lit::Int(i)) => {
                self.diags.push(
                    Diagnostic::error(
                        Code::RealNotZero,
                        format!("real sensor `{}` is compared with {i}", s.name),
                    )
                    .with_label(lit.span, "real sensors are compared with 0 only")
                    .with_note(
                        "a real sensor is abstracted to its sign (-, 0, +), so only comparisons with 0 have a meaning",
                    ),
                );
                None
            }
            (d, Lit::Bool(b)) => {
                self.diags.push(
                    Diagnostic::error(
                        Code::TypeMismatch,
                        format!(
                            "`{}` is of type `{}`, but is compared with `{b}`",
                            s.name,
                            d.type_text()
                        ),
                    )
                    .with_label(lit.span, "expected a number"),
                );
                None
            }
        }
    }
}

/// A domain value's place on the number line that comparisons use: the
/// integer itself, 0/1 for bools, and -1/0/+1 for the sign classes of reals.
fn position(d: &Domain, k: u32) -> i64 {
    match d {
        Domain::Bool => i64::from(k),
        Domain::Int { lo, .. } => lo + i64::from(k),
        Domain::Real => i64::from(k) - 1,
        Domain::RealNonNeg => i64::from(k),
    }
}

/// Resolves an action name for RAN files and other consumers.
pub fn resolve_action(model: &Model, id: &str, span: Span, diags: &mut Vec<Diagnostic>) -> Option<ActionId> {
    match model.action_by_name(id) {
        Some(a) => Some(a),
        None => {
            let d = Diagnostic::error(Code::Unknown, format!("unknown action `{id}`"))
                .with_label(span, "not an action of the spec")
                .with_suggestion(id, model.actions.iter().map(|a| a.name.as_str()));
            diags.push(d);
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::spec::{check_text, CheckOptions};

    #[test]
    fn a_passed_deadline_cuts_only_the_rule_warnings() {
        let text = "spec t\nsensor a: bool\ngoal a\naction go {\n  when !a then a\n}\naction never {\n  when a & !a then a\n}\n";
        let opts = CheckOptions {
            deadline: Some(std::time::Instant::now()),
            ..Default::default()
        };
        let checked = check_text("t.bnet", text, &opts);
        assert!(checked.model.is_some(), "the model is complete");
        let codes: Vec<&str> = checked.diags.iter().map(|d| d.code.as_str()).collect();
        assert!(codes.contains(&"W0107"), "{codes:?}");
        assert!(!codes.contains(&"W0101"), "the dead rule was not reached: {codes:?}");
        let unlimited = check_text("t.bnet", text, &CheckOptions::default());
        let codes: Vec<&str> = unlimited.diags.iter().map(|d| d.code.as_str()).collect();
        assert!(codes.contains(&"W0101") && !codes.contains(&"W0107"), "{codes:?}");
    }
}
