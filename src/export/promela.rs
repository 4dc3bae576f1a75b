//! Promela (`ranc export --format promela`): the closed loop of network and spec as a SPIN model,
//! so that SPIN can give a second opinion on `ranc verify`'s verdicts.
//!
//! One process: it draws a start state (every state of the space, or of the network's domain),
//! then loops: a goal state ends the run (a `progress` label marks it); otherwise the firing
//! behaviour is chosen by priority (an `if ... else` chain, so exactly one) and the state moves to
//! one of the successors of its action, each rule's successors an `if :: ... fi` choice guarded by
//! the rule's condition, the magnitude effects' sources, the invariants on the new state, and "the
//! state changes" (docs/semantics.md, "Successors"). Two assertions carry the safety verdicts:
//! "no uncovered state" and "no stuck state". The loop's cycles are SPIN's non-progress cycles.
//! docs/interop.md maps each verdict to what SPIN reports.

use super::runs;
use crate::model::{Domain, Formula, Model, Quantity};
use crate::ran::Ran;

/// Successor choices one rule may write at most (the product of its effects' value counts): a
/// bigger rule is refused rather than written as a file SPIN cannot compile in reasonable time.
pub const MAX_CHOICES_PER_RULE: u64 = 100_000;

/// Why a closed loop cannot be exported.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TooLarge {
    pub action: String,
    pub rule: String,
    pub choices: u64,
}

impl std::fmt::Display for TooLarge {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "the rule `{}` of action `{}` has {} successor choices, more than the {} a Promela export writes",
            self.rule, self.action, self.choices, MAX_CHOICES_PER_RULE
        )
    }
}

/// The Promela variable of a sensor: its name, prefixed so that no sensor name is a Promela
/// keyword (`goal`, `timeout`, `len`).
fn var(model: &Model, s: usize) -> String {
    format!("s_{}", model.sensors[s].name)
}

/// A formula as a Promela expression over the sensor variables (each holds its value's index in
/// the domain); where `fixed` gives a sensor a value, that value is used instead of the variable
/// (the guards of a successor choice test the new state before it is assigned).
fn expr(model: &Model, f: &Formula, fixed: &[Option<u32>]) -> String {
    match f {
        Formula::Const(true) => "true".to_string(),
        Formula::Const(false) => "false".to_string(),
        Formula::In(s, set) => {
            let i = s.idx();
            if let Some(v) = fixed[i] {
                return (if set.contains(v) { "true" } else { "false" }).to_string();
            }
            let size = model.sensors[i].domain.size() as u32;
            let x = var(model, i);
            let parts: Vec<String> = runs(set.iter())
                .into_iter()
                .map(|(a, b)| match (a == 0, b + 1 == size) {
                    (true, true) => "true".to_string(),
                    _ if a == b => format!("{x} == {a}"),
                    (true, false) => format!("{x} <= {b}"),
                    (false, true) => format!("{x} >= {a}"),
                    (false, false) => format!("({x} >= {a} && {x} <= {b})"),
                })
                .collect();
            match parts.len() {
                0 => "false".to_string(),
                1 => parts.into_iter().next().unwrap_or_default(),
                _ => format!("({})", parts.join(" || ")),
            }
        }
        Formula::Not(g) => format!("!({})", expr(model, g, fixed)),
        Formula::And(fs) => join(model, fs, fixed, " && ", "true"),
        Formula::Or(fs) => join(model, fs, fixed, " || ", "false"),
        Formula::Implies(a, b) => format!("(!({}) || {})", expr(model, a, fixed), expr(model, b, fixed)),
    }
}

fn join(model: &Model, fs: &[Formula], fixed: &[Option<u32>], op: &str, empty: &str) -> String {
    match fs {
        [] => empty.to_string(),
        [f] => expr(model, f, fixed),
        _ => format!(
            "({})",
            fs.iter().map(|f| expr(model, f, fixed)).collect::<Vec<_>>().join(op)
        ),
    }
}

fn domain_text(d: &Domain) -> String {
    (0..d.size() as u32)
        .map(|v| format!("{}={}", v, d.label(v)))
        .collect::<Vec<_>>()
        .join(" ")
}

/// The closed loop of `ran` and `model` as a Promela model.
pub fn model_text(model: &Model, ran: &Ran) -> Result<String, TooLarge> {
    let n = model.sensors.len();
    let mut out = String::new();
    out.push_str(&format!(
        "/* The closed loop of a network and spec `{}`, exported by ranc for SPIN (docs/interop.md).\n",
        model.name.replace("*/", "* /")
    ));
    out.push_str("   Safety (no uncovered or stuck state):  spin -a FILE && cc -o pan pan.c && ./pan -m100000\n");
    out.push_str(
        "   Cycles that avoid the goal:             spin -a FILE && cc -DNP -o pan pan.c && ./pan -l -m100000\n",
    );
    out.push_str("   Each sensor holds its value's index:\n");
    for (i, s) in model.sensors.iter().enumerate() {
        out.push_str(&format!("     {}: {}\n", var(model, i), domain_text(&s.domain)));
    }
    out.push_str("*/\n\n");
    for (i, s) in model.sensors.iter().enumerate() {
        let ty = if s.domain.size() <= 256 { "byte" } else { "int" };
        out.push_str(&format!("{ty} {};\n", var(model, i)));
    }
    out.push_str("byte fired;   /* the firing behaviour, 1-based; 0 before the choice */\n\n");
    let free = vec![None; n];
    let inv = if model.invariants.is_empty() {
        "true".to_string()
    } else {
        join(model, &model.invariants, &free, " && ", "true")
    };
    out.push_str("active proctype closed_loop() {\n");
    out.push_str("  /* a start state: every valuation, kept when it is in the space");
    out.push_str(if ran.domain.is_some() {
        " and the network's domain */\n"
    } else {
        " */\n"
    });
    for (i, s) in model.sensors.iter().enumerate() {
        let options: Vec<String> = (0..s.domain.size())
            .map(|v| format!(":: {} = {v}", var(model, i)))
            .collect();
        out.push_str(&format!("  if {} fi;\n", options.join(" ")));
    }
    let mut start = inv.clone();
    if let Some(d) = &ran.domain {
        start = format!("({start}) && ({})", expr(model, d, &free));
    }
    out.push_str(&format!("  if :: !({start}) -> goto done :: else -> skip fi;\n"));
    out.push_str("loop:\n");
    out.push_str(&format!(
        "  if :: ({}) -> goto reached :: else -> skip fi;   /* the goal: {} */\n",
        expr(model, &model.goal, &free),
        model.formula_text(&model.goal).replace("*/", "* /")
    ));
    // The firing behaviour: the first active one.
    out.push_str("  d_step {\n");
    let mut depth = 0;
    for (i, b) in ran.behaviours.iter().enumerate() {
        let pad = "  ".repeat(depth + 2);
        let active = format!(
            "({}) && !({})",
            expr(model, &b.stimulus, &free),
            expr(model, &b.until, &free)
        );
        out.push_str(&format!(
            "{pad}if :: {active} -> fired = {}   /* {} */\n{pad}:: else ->\n",
            i + 1,
            b.name.replace("*/", "* /")
        ));
        depth += 1;
    }
    out.push_str(&format!("{}fired = 0\n", "  ".repeat(depth + 2)));
    for d in (0..depth).rev() {
        out.push_str(&format!("{}fi\n", "  ".repeat(d + 2)));
    }
    out.push_str("  };\n");
    out.push_str("  assert(fired != 0);   /* no uncovered state: some behaviour is active */\n");
    // The firing action's successors.
    out.push_str("  atomic {\n    if\n");
    for (i, b) in ran.behaviours.iter().enumerate() {
        let action = model.action(b.action);
        out.push_str(&format!(
            "    :: fired == {} ->   /* {} */\n      if\n",
            i + 1,
            action.name
        ));
        for rule in &action.rules {
            write_rule_choices(model, rule, &action.name, &mut out)?;
        }
        out.push_str("      :: else -> assert(false)   /* no stuck state: the action has a successor */\n");
        out.push_str("      fi\n");
    }
    // (With no behaviour at all the assertion above already failed; the `else` keeps the `if` valid.)
    out.push_str("    :: else -> skip\n    fi;\n    fired = 0\n  };\n");
    out.push_str("  goto loop;\n");
    out.push_str("reached:\n");
    out.push_str("progress:\n");
    out.push_str("  skip;\n");
    out.push_str("done:\n");
    out.push_str("  skip\n");
    out.push_str("}\n");
    Ok(out)
}

/// The successor choices of one rule: every combination of one allowed value per changed sensor,
/// guarded by the rule's condition, the current values a magnitude effect allows it from, the
/// invariants on the new state, and a change.
fn write_rule_choices(
    model: &Model,
    rule: &crate::model::Rule,
    action: &str,
    out: &mut String,
) -> Result<(), TooLarge> {
    let n = model.sensors.len();
    let free = vec![None; n];
    // The changed sensors: the value effects', then the magnitude effects' on other sensors.
    let mut changed: Vec<(usize, Vec<u32>)> = rule
        .effects
        .iter()
        .map(|e| (e.sensor.idx(), e.values.iter().collect()))
        .collect();
    for m in &rule.magnitudes {
        if let Quantity::Sensor(s) = m.quantity {
            if !changed.iter().any(|(i, _)| *i == s.idx()) {
                changed.push((s.idx(), (0..model.sensors[s.idx()].domain.size() as u32).collect()));
            }
        }
    }
    let choices: u64 = changed.iter().map(|(_, vs)| vs.len() as u64).product();
    if choices > MAX_CHOICES_PER_RULE {
        return Err(TooLarge {
            action: action.to_string(),
            rule: model.rule_text(rule),
            choices,
        });
    }
    out.push_str(&format!("      /* {} */\n", model.rule_text(rule).replace("*/", "* /")));
    if changed.iter().any(|(_, vs)| vs.is_empty()) {
        return Ok(());
    }
    let cond = expr(model, &rule.cond, &free);
    let mut pick = vec![0usize; changed.len()];
    loop {
        let mut fixed = vec![None; n];
        for (k, (i, vs)) in changed.iter().enumerate() {
            fixed[*i] = Some(vs[pick[k]]);
        }
        let mut guard = vec![cond.clone()];
        // A magnitude effect allows a new value only from some current values.
        for m in &rule.magnitudes {
            let Quantity::Sensor(s) = m.quantity else { continue };
            let i = s.idx();
            let domain = &model.sensors[i].domain;
            let w = fixed[i].unwrap_or_default();
            let sources: Vec<u32> = (0..domain.size() as u32)
                .filter(|&u| domain.magnitude_successors(u, m.dir).contains(&w))
                .collect();
            let set = crate::model::ValueSet::from_fn(domain.size(), |u| sources.contains(&u));
            guard.push(expr(model, &Formula::In(s, set), &free));
        }
        // The new state is in the space.
        for f in &model.invariants {
            guard.push(expr(model, f, &fixed));
        }
        // The new state differs from the current one.
        let differs: Vec<String> = changed
            .iter()
            .map(|(i, _)| format!("{} != {}", var(model, *i), fixed[*i].unwrap_or_default()))
            .collect();
        guard.push(format!("({})", differs.join(" || ")));
        let guard: Vec<String> = guard.into_iter().filter(|g| g != "true").collect();
        if !guard.iter().any(|g| g == "false") {
            let assign: Vec<String> = changed
                .iter()
                .map(|(i, _)| format!("{} = {}", var(model, *i), fixed[*i].unwrap_or_default()))
                .collect();
            out.push_str(&format!("      :: {} -> {}\n", guard.join(" && "), assign.join("; ")));
        }
        // The next combination (an odometer over the changed sensors' values).
        let mut k = 0;
        loop {
            if k == pick.len() {
                return Ok(());
            }
            pick[k] += 1;
            if pick[k] < changed[k].1.len() {
                break;
            }
            pick[k] = 0;
            k += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spec::{check_text, CheckOptions};

    #[test]
    fn a_rule_becomes_guarded_choices_and_the_priority_an_else_chain() {
        let text = "spec lift
sensor floor: 0..3
sensor door: bool
invariant door => floor = 0
goal floor = 3
action up { when floor < 3 then floor = *, inc floor }
action close { when door then !door }
";
        let model = check_text("lift.bnet", text, &CheckOptions::default())
            .model
            .expect("checks");
        let json = r#"{"format": "ran/1", "spec": "lift", "behaviours": [
            {"name": "close(!door)", "action": "close", "until": "!door", "stimulus": "true"},
            {"name": "up(floor = 3)", "action": "up", "until": "floor = 3", "stimulus": "true"}]}"#;
        let ran = crate::ran::load(&model, &crate::Source::new("lift.ran.json", json.to_string())).expect("loads");
        let pml = model_text(&model, &ran).expect("small enough");
        // `up` from floor 1: `inc floor` allows 2 or 3, each guarded by its source values.
        assert!(pml.contains("-> s_floor = 3"), "{pml}");
        assert!(pml.contains("fired = 2   /* up(floor = 3) */"), "{pml}");
        assert!(pml.contains("assert(fired != 0)"), "{pml}");
        assert!(pml.contains(":: else -> assert(false)"), "{pml}");
        assert!(pml.contains("progress:"), "{pml}");
        // The invariant is tested on the new state: with `floor` set to 2 it needs `!door`.
        assert!(pml.contains("s_door == 0") || pml.contains("!(s_door == 1)"), "{pml}");
    }
}
