//! Exports of a verified network for the tools robot people already use: BehaviorTree.CPP v4 XML
//! (`btcpp`), a Promela model of the closed loop for SPIN (`promela`), and the per-state table of
//! what fires (`states`), which both exports' tests compare against. docs/interop.md is the
//! reference for each mapping.

pub mod btcpp;
pub mod promela;

use crate::model::{Domain, Model};
use crate::ran::Ran;
use serde::Serialize;
use std::collections::BTreeMap;

/// A sensor's value as an integer, as the exports write it: a bool is 0 or 1, a real's sign
/// class -1, 0 or 1 (`real >= 0`: 0 or 1), an integer itself. Both the BehaviorTree.CPP
/// blackboard and the state table use it.
pub fn value_number(domain: &Domain, digit: u32) -> i64 {
    match domain {
        Domain::Bool | Domain::RealNonNeg => i64::from(digit),
        Domain::Real => i64::from(digit) - 1,
        Domain::Int { lo, .. } => lo + i64::from(digit),
    }
}

/// One state of the space in the state table.
#[derive(Serialize)]
pub struct StateRow {
    /// The state's index (mixed radix, docs/semantics.md).
    pub index: u64,
    /// Each sensor's value as its text (`-`, `0`, `+`, `true`, `3`).
    pub values: BTreeMap<String, String>,
    /// Each sensor's value as [`value_number`] gives it: what a blackboard holds.
    pub blackboard: BTreeMap<String, i64>,
    pub goal: bool,
    /// The firing behaviour (`None` in goal states and uncovered ones).
    pub fires: Option<Firing>,
}

#[derive(Serialize)]
pub struct Firing {
    /// 1-based, as the network table numbers behaviours.
    pub behaviour: usize,
    pub name: String,
    pub action: String,
    /// The successors of the action in this state, as state indices.
    pub successors: Vec<u64>,
}

/// The state table: every state of the space (or, for a partial network, every state, with
/// the network's choice in each) in index order, one JSON object per line.
pub fn states(model: &Model, ran: &Ran) -> String {
    let space = model.space_set();
    let mut digits = Vec::new();
    let mut out = String::new();
    for s in space.ones() {
        model.decode(s, &mut digits);
        let goal = model.goal.eval(&digits);
        let fires = if goal {
            None
        } else {
            ran.firing(&digits).map(|b| {
                let beh = &ran.behaviours[b];
                Firing {
                    behaviour: b + 1,
                    name: beh.name.clone(),
                    action: model.action(beh.action).name.clone(),
                    successors: model.action_successors(beh.action, s, |t| space.get(t)),
                }
            })
        };
        let row = StateRow {
            index: s,
            values: model
                .sensors
                .iter()
                .zip(&digits)
                .map(|(x, &v)| (x.name.clone(), x.domain.label(v)))
                .collect(),
            blackboard: model
                .sensors
                .iter()
                .zip(&digits)
                .map(|(x, &v)| (x.name.clone(), value_number(&x.domain, v)))
                .collect(),
            goal,
            fires,
        };
        out.push_str(&serde_json::to_string(&row).expect("a state row serializes"));
        out.push('\n');
    }
    out
}

/// Escapes text for an XML attribute or element.
pub(crate) fn xml_escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            c => out.push(c),
        }
    }
    out
}

/// The runs of consecutive values in a set of digits: `[0, 1, 3]` gives `[(0, 1), (3, 3)]`.
pub(crate) fn runs(values: impl IntoIterator<Item = u32>) -> Vec<(u32, u32)> {
    let mut out: Vec<(u32, u32)> = Vec::new();
    for v in values {
        match out.last_mut() {
            Some((_, hi)) if *hi + 1 == v => *hi = v,
            _ => out.push((v, v)),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_are_numbered_as_the_docs_say() {
        assert_eq!(value_number(&Domain::Real, 0), -1);
        assert_eq!(value_number(&Domain::Real, 2), 1);
        assert_eq!(value_number(&Domain::RealNonNeg, 1), 1);
        assert_eq!(value_number(&Domain::Bool, 0), 0);
        assert_eq!(value_number(&Domain::Int { lo: -2, hi: 3 }, 0), -2);
    }

    #[test]
    fn runs_join_consecutive_values() {
        assert_eq!(runs([0, 1, 3]), vec![(0, 1), (3, 3)]);
        assert_eq!(runs([]), vec![]);
        assert_eq!(runs([2, 3, 4]), vec![(2, 4)]);
    }

    #[test]
    fn xml_special_characters_are_escaped() {
        assert_eq!(
            xml_escape("a < b && c > \"d\""),
            "a &lt; b &amp;&amp; c &gt; &quot;d&quot;"
        );
    }
}
