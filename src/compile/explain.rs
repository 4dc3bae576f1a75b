//! Which `possible` rules keep the compiler from building a terminating policy: the counterfactual
//! behind the blockers report. [`super::repair::blockers`] names the rules of each undecided
//! state's preferred action, which in a region the layers leave whole (docs/compiler.md) is every
//! rule there; this asks instead which `possible` rules, taken out of the spec, let the layers
//! decide every state, and shrinks that set by delta debugging (Zeller's ddmin) to one from which
//! no single rule can be spared. On 10 of 13 learned rovers of docs/learning.md (session 21) it is one
//! to four rules, most often a drive over the lander, in three a contact on a valid plan that teaches
//! the map nothing.
//!
//! Each test is a whole compile of the spec without some rules (seconds on a learned rover), so
//! this is a tool to run on purpose (`ranc compile --explain-termination`), not part of every
//! compile.

use super::{compile, CompileOptions};
use crate::model::Model;
use crate::verify::Verdict;

/// A `possible` rule, by its action's index and its index among that action's rules.
pub type RuleRef = (usize, usize);

/// What [`possible_rules_in_the_way`] found.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum InTheWay {
    /// The layers decide every state already (or the network verifies `terminating`): nothing is
    /// in the way.
    Nothing,
    /// Without these rules the layers decide every state; with any one of them put back they do not
    /// (1-minimal, not necessarily the smallest such set).
    Rules(Vec<RuleRef>),
    /// Even without every `possible` rule the layers leave states undecided: firm rules are in
    /// the way too.
    NotOnlyPossible,
    /// A compile failed or the budget of compiles ran out: the reason.
    Stopped(String),
}

/// Compiles at most this many specs by default. Seed 1's learned rover-all spec (56 `possible` rules
/// of the motor actions) takes 11.8 s CPU in all (docs/learning.md, session 21).
pub const DEFAULT_MAX_COMPILES: usize = 400;

/// Whether the layers decide every state of `model`'s space: the network verifies `terminating`
/// (or `strong`), or a terminating policy exists that no network realised.
fn layers_decide(model: &Model, opts: &CompileOptions) -> Result<bool, String> {
    match compile(model, opts) {
        Ok(c) => {
            Ok(matches!(c.report.verdict, Verdict::Terminating | Verdict::Strong) || c.terminating_policy_unrealised)
        }
        Err(f) => Err(f.one_line()),
    }
}

/// `model` without the rules of `drop`.
fn without(model: &Model, drop: &[RuleRef]) -> Model {
    let mut m = model.clone();
    for (a, action) in m.actions.iter_mut().enumerate() {
        let mut k = 0;
        action.rules.retain(|_| {
            let keep = !drop.contains(&(a, k));
            k += 1;
            keep
        });
    }
    m
}

/// The `possible` rules in the way of a terminating policy (see the module's text), compiling with
/// `opts` (the widening of stimuli is turned off: only the layers' verdict is asked), at most
/// `max_compiles` times and, with a `deadline`, none started after it.
pub fn possible_rules_in_the_way(
    model: &Model,
    opts: &CompileOptions,
    max_compiles: usize,
    deadline: Option<std::time::Instant>,
) -> InTheWay {
    let opts = CompileOptions {
        max_literals_for_termination: 0,
        ..opts.clone()
    };
    let mut compiles = 0;
    let mut test = |drop: &[RuleRef]| -> Result<bool, String> {
        if compiles >= max_compiles {
            return Err(format!("stopped after {max_compiles} compiles"));
        }
        if deadline.is_some_and(|d| std::time::Instant::now() >= d) {
            return Err(format!("stopped by the time limit after {compiles} compiles"));
        }
        compiles += 1;
        layers_decide(&without(model, drop), &opts)
    };
    let candidates: Vec<RuleRef> = (model.actions.iter().enumerate())
        .flat_map(|(a, action)| {
            (action.rules.iter().enumerate())
                .filter(|(_, r)| r.possible)
                .map(move |(k, _)| (a, k))
        })
        .collect();
    match test(&[]) {
        Ok(true) => return InTheWay::Nothing,
        Ok(false) => {}
        Err(e) => return InTheWay::Stopped(e),
    }
    match test(&candidates) {
        Ok(true) => {}
        Ok(false) => return InTheWay::NotOnlyPossible,
        Err(e) => return InTheWay::Stopped(e),
    }
    // ddmin on the set of rules taken out: try to put back one chunk at a time; where the layers
    // still decide every state without the rest, the chunk was not needed.
    let mut drop = candidates;
    let mut n = 2;
    while !drop.is_empty() {
        let chunk = drop.len().div_ceil(n);
        let mut reduced = false;
        let mut start = 0;
        while start < drop.len() {
            let rest: Vec<RuleRef> = drop[..start]
                .iter()
                .chain(&drop[(start + chunk).min(drop.len())..])
                .copied()
                .collect();
            match test(&rest) {
                Ok(true) => {
                    drop = rest;
                    n = (n - 1).max(2);
                    reduced = true;
                    break;
                }
                Ok(false) => start += chunk,
                Err(e) => return InTheWay::Stopped(e),
            }
        }
        if !reduced {
            if chunk == 1 {
                break;
            }
            n = (n * 2).min(drop.len());
        }
    }
    InTheWay::Rules(drop)
}
