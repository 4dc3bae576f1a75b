//! Rendering of verifier reports: a summary and counterexamples as tables.

use super::{sieve, CexKind, Counterexample, Report, Verdict};
use crate::model::Model;
use crate::ran::Ran;

pub fn summary(model: &Model, report: &Report) -> String {
    let mut out = String::new();
    let v = report.verdict;
    out.push_str(&format!("verdict: {}\n", v.as_str()));
    if report.n_domain.is_some() {
        out.push_str("partial network: the verdict is about the states of its domain and the states the loop reaches from them\n");
    }
    out.push_str(&format!(
        "states: {} ({} goal) of {}; {}\n",
        report.n_states,
        report.n_goal,
        crate::text::count(report.n_valuations, "valuation", "valuations"),
        crate::text::count(report.n_transitions, "transition", "transitions")
    ));
    if report.n_forced > 0 && v.is_pass() {
        out.push_str(&format!(
            "{} no firm way to the goal (their progress rests on outcomes that are only `possible`), but no run can stay among them: each has a firm outcome and every cycle among them is broken by a quantity that decreases on it and never increases ({}){}, so one of those outcomes must come (forced progress)\n  forced at: {}\n",
            crate::text::count(report.n_forced, "state has", "states have"),
            crate::text::count(report.forced_sieve.len() as u64, "SIEVE step", "SIEVE steps"),
            if report.n_forced_fair > 0 {
                format!(
                    ", but for cycles through {} that fairness carries a run out of (each has a firm way out)",
                    crate::text::count(report.n_forced_fair, "state", "states")
                )
            } else {
                String::new()
            },
            report.forced_where.join("; ")
        ));
    }
    match v {
        Verdict::Strong => out.push_str(&format!(
            "every path reaches the goal from every state, in at most {} steps (sum of worst-case steps over all states: {})\n",
            report.max_rank, report.sum_rank
        )),
        Verdict::Terminating => out.push_str(&format!(
            "every run reaches the goal: {} states can cycle, and every cycle is broken by a quantity that decreases on it and never increases ({} SIEVE steps)\n",
            report.n_not_strong,
            report.sieve.len()
        )),
        Verdict::Fair => {
            out.push_str(&format!(
                "the goal stays reachable from every {}state (shortest path at most {} steps), but {} states can loop without reaching it\n",
                if report.n_forced > 0 { "other " } else { "" },
                report.max_rank,
                report.n_not_strong
            ));
            match &report.termination_unchecked {
                Some(why) => out.push_str(&format!("termination not checked: {why}\n")),
                None => {
                    out.push_str(
                        "not terminating: a cycle that no decreasing quantity breaks; the network relies on fairness (every outcome eventually happens)",
                    );
                    match &report.unbroken {
                        Some(u) => {
                            out.push_str(&format!(" in {} states\n", u.n_states));
                            out.push_str(&format!(
                                "{} on idle cycles of at most {} steps (every quantity one step decreases another may increase): a deterministic plant can repeat such a cycle for ever{}\n",
                                crate::text::count(u.n_idle, "state lies", "states lie"),
                                sieve::IDLE_CYCLE_MAX_LEN,
                                if u.idle_complete { "" } else { " (the search stopped at its step limit: a lower bound)" }
                            ));
                            if !u.idle_where.is_empty() {
                                out.push_str(&format!("  idle cycles pass through: {}\n", u.idle_where.join("; ")));
                            }
                            match u.firm_terminating {
                                Some(true) => out.push_str(
                                    "over its firm outcomes alone every cycle is broken: each cycle no quantity breaks passes through a `possible` outcome, so every run in which `possible` outcomes happen only finitely often reaches the goal\n",
                                ),
                                Some(false) => out.push_str(
                                    "over its firm outcomes alone some cycle is still unbroken: not only `possible` outcomes keep it from terminating\n",
                                ),
                                None => {}
                            }
                            if u.n_races > 0 {
                                out.push_str(&format!(
                                    "{} on a race (an outcome that misses the behaviour's `until` and that the next behaviour undoes at once, changing nothing for good): a deterministic plant can lose it for ever; `ranc compile` takes races out (docs/compiler.md)\n  races at: {}\n",
                                    crate::text::count(u.n_races, "state waits", "states wait"),
                                    u.races_where.join("; ")
                                ));
                            }
                            if u.n_possible_races > 0 {
                                out.push_str(&format!(
                                    "{} on a race through a `possible` outcome (an outcome the rules do not count on, which the next behaviour undoes at once, changing nothing for good: where the plant gives it, it gives it every time); `ranc compile` repairs those where it can (docs/compiler.md)\n  races through a possible outcome at: {}\n",
                                    crate::text::count(u.n_possible_races, "state waits", "states wait"),
                                    u.possible_races_where.join("; ")
                                ));
                            }
                        }
                        None => out.push('\n'),
                    }
                }
            }
        }
        _ => out.push_str(&format!(
            "failure: {} states cannot reach the goal ({} uncovered, {} stuck)\n",
            report.n_unreachable, report.n_uncovered, report.n_stuck
        )),
    }
    let _ = model;
    out
}

fn kind_text(k: CexKind) -> &'static str {
    match k {
        CexKind::Uncovered => "uncovered",
        CexKind::Stuck => "stuck",
        CexKind::Trap => "trap",
        CexKind::Cycle => "cycle",
    }
}

fn has_possible(model: &Model) -> bool {
    model.actions.iter().any(|a| a.rules.iter().any(|r| r.possible))
}

/// A counterexample as a table: one row per step, one column per sensor;
/// a value that changed from the row above is marked with `*`.
pub fn counterexample(model: &Model, ran: &Ran, number: usize, c: &Counterexample) -> String {
    let mut out = String::new();
    let what = match c.kind {
        CexKind::Uncovered => "a non-goal state where no behaviour is active".to_string(),
        CexKind::Stuck if has_possible(model) => "the firing action has no successor it can rely on".to_string(),
        CexKind::Stuck => "the firing action has no successor".to_string(),
        CexKind::Trap => "a loop the network cannot leave, with no goal state in reach".to_string(),
        CexKind::Cycle => {
            "a loop among non-goal states (the goal stays reachable, so the network is fair, not strong)".to_string()
        }
    };
    out.push_str(&format!(
        "counterexample {number} ({}): {what}; region of {} state{}\n",
        kind_text(c.kind),
        c.region_states,
        if c.region_states == 1 { "" } else { "s" }
    ));
    for r in &c.region {
        out.push_str(&format!("  region: {r}\n"));
    }
    let mut header = vec!["step".to_string(), "behaviour".to_string(), "action".to_string()];
    header.extend(model.sensors.iter().map(|s| s.name.clone()));
    let labelled = !c.labels.is_empty();
    if labelled {
        header.push("next edge: dec / may inc".to_string());
    }
    let mut rows: Vec<Vec<String>> = vec![header];
    let mut digits = Vec::new();
    let mut prev: Option<Vec<u32>> = None;
    for (i, st) in c.steps.iter().enumerate() {
        model.decode(st.state, &mut digits);
        let (b, a) = match st.behaviour {
            Some(b) => (
                ran.behaviours[b].name.clone(),
                model.action(ran.behaviours[b].action).name.clone(),
            ),
            None => ("-".to_string(), "-".to_string()),
        };
        let step = match c.loop_start {
            Some(ls) if i == c.steps.len() - 1 && c.steps.len() > 1 => format!("{i} = {ls}"),
            _ => i.to_string(),
        };
        let mut row = vec![step, b, a];
        for (k, s) in model.sensors.iter().enumerate() {
            let changed = prev.as_ref().is_some_and(|p| p[k] != digits[k]);
            row.push(format!(
                "{}{}",
                s.domain.label(digits[k]),
                if changed { "*" } else { "" }
            ));
        }
        if labelled {
            row.push(match c.labels.get(i) {
                Some(l) => format!(
                    "{} / {}",
                    if l.dec.is_empty() {
                        "-".to_string()
                    } else {
                        l.dec.join(" ")
                    },
                    if l.inc.is_empty() {
                        "-".to_string()
                    } else {
                        l.inc.join(" ")
                    }
                ),
                None => String::new(),
            });
        }
        rows.push(row);
        prev = Some(digits.clone());
    }
    out.push_str(&crate::text::table(&rows));
    let end = match c.kind {
        CexKind::Uncovered => "no behaviour is active in the last state, and it is not a goal".to_string(),
        CexKind::Stuck if has_possible(model) => {
            "the last state's action has no successor, or only `possible` ones: nothing need happen any more".to_string()
        }
        CexKind::Stuck => "the last state's action has no successor: nothing can happen any more".to_string(),
        CexKind::Trap | CexKind::Cycle => match c.loop_start {
            Some(ls) if labelled && c.labels.iter().all(|l| l.dec.is_empty()) => format!(
                "the last step returns to step {ls}; no quantity decreases on this walk, so nothing stops it from repeating"
            ),
            Some(ls) if labelled => format!(
                "the last step returns to step {ls}; every quantity this walk decreases it may also increase, so SIEVE cannot break it"
            ),
            Some(ls) => format!("the last step returns to step {ls}"),
            None => String::new(),
        },
    };
    if !end.is_empty() {
        out.push_str(&format!("  {end}\n"));
    }
    out
}

/// The report as JSON for machines (`ranc verify --json`): the report's fields, with each
/// counterexample step decoded: the state as `{"index", "values": {sensor: value}}` and the firing
/// behaviour as `{"index": 1-based, "name", "action"}` (or null). Regions stay formulas.
pub fn report_json(model: &Model, ran: &Ran, report: &Report) -> serde_json::Value {
    let mut v = serde_json::to_value(report).expect("a report serializes");
    let mut digits = Vec::new();
    let decode_step = |step: &crate::verify::Step, digits: &mut Vec<u32>| {
        model.decode(step.state, digits);
        let values: serde_json::Map<String, serde_json::Value> = model
            .sensors
            .iter()
            .zip(digits.iter())
            .map(|(s, &d)| (s.name.clone(), serde_json::Value::String(s.domain.label(d))))
            .collect();
        serde_json::json!({
            "state": { "index": step.state, "values": values },
            "behaviour": step.behaviour.map(|b| serde_json::json!({
                "index": b + 1,
                "name": ran.behaviours[b].name,
                "action": model.action(ran.behaviours[b].action).name,
            })),
        })
    };
    if let Some(cexs) = v.get_mut("counterexamples").and_then(|c| c.as_array_mut()) {
        for (cex, original) in cexs.iter_mut().zip(&report.counterexamples) {
            let steps: Vec<serde_json::Value> = original.steps.iter().map(|s| decode_step(s, &mut digits)).collect();
            cex["steps"] = serde_json::Value::Array(steps);
        }
    }
    v
}
