//! A terminating policy by repair of a fair one.
//!
//! When the search finds no terminating network among those near the fair optimum (its budget is
//! small, since every complete network it meets costs a termination check), the fair network's
//! policy is changed one state at a time: each round takes, among the states in cycles SIEVE
//! cannot break and the actions that keep every outcome where the goal stays reachable, the single
//! change that leaves the fewest such states, until none are left or no change helps. A policy
//! SIEVE accepts, with an action in every state whose outcomes all lie where the goal stays
//! reachable, reaches the goal on every run (docs/semantics.md, "Verdicts"); the compiler then
//! looks for a network that realises it, and the verifier checks that network as always.

use crate::compile::budget::SearchStop;
use crate::verify::sieve::{self, ActionLabels};
use std::time::Instant;

/// Changes a repair makes at most, by default.
pub const MAX_REPAIR_CHANGES: usize = 200;

/// Policies a repair checks at most (each a SIEVE over the whole loop): each round checks one per
/// (state, action) pair of the states left in cycles. On the learned rover a check costs about
/// 0.15 ms, so this is about 1.5 s.
pub const MAX_REPAIR_CHECKS: usize = 10_000;

/// A repair is not started when its first round would take more than this share of the budget: it
/// would stop by the budget after a few changes (the learned rover's stopped after 13 changes with 656
/// states left at 20 000 checks), and the checks would be spent for nothing.
pub const MIN_REPAIR_ROUNDS: usize = 5;

/// A terminating policy, per node of the [`ActionLabels`] it was repaired on (their local order).
#[derive(Clone, Debug)]
pub struct Repaired {
    pub actions: Vec<usize>,
    /// Decisions changed from the starting policy.
    pub changes: usize,
}

/// Why a repair gave no terminating policy.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum RepairFailure {
    /// No single change makes fewer states lie in cycles SIEVE cannot break.
    Stuck { changes: usize, residual: usize },
    /// Its first round alone would take more checks than the budget: too many states are in cycles.
    TooLarge { residual: usize, checks: usize },
    /// The change budget or the deadline ran out.
    Stopped {
        reason: SearchStop,
        changes: usize,
        residual: usize,
    },
}

impl std::fmt::Display for RepairFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RepairFailure::Stuck { changes, residual } => write!(
                f,
                "repairing the fair policy stopped after {changes} changes with {residual} states still in cycles no decreasing quantity breaks: no single change of one decision makes that fewer"
            ),
            RepairFailure::TooLarge { residual, checks } => write!(
                f,
                "the fair policy was not repaired: {residual} states are in cycles no decreasing quantity breaks, and one round of repair would take {checks} termination checks, more than a {MIN_REPAIR_ROUNDS}th of its budget of {MAX_REPAIR_CHECKS}"
            ),
            RepairFailure::Stopped {
                reason,
                changes,
                residual,
            } => write!(
                f,
                "repairing the fair policy stopped by the {reason} (changes or checks) after {changes} changes, with {residual} states still in cycles no decreasing quantity breaks"
            ),
        }
    }
}

/// Repairs `start` (an action per node of `labels`) into a policy SIEVE accepts, choosing in each
/// node only among the actions whose bit is set in `allowed[node]`.
pub fn repair(
    labels: &ActionLabels,
    start: &[usize],
    allowed: &[u64],
    max_changes: usize,
    deadline: Option<Instant>,
) -> Result<Repaired, RepairFailure> {
    let mut actions = start.to_vec();
    let mut checks = 0usize;
    let residual_of = |actions: &[usize]| -> Vec<u32> {
        let nodes = labels.nodes();
        let g = labels.graph(|s| {
            // `graph` asks by valuation; the nodes are sorted, so a binary search finds the node.
            nodes.binary_search(&s).ok().map(|i| actions[i])
        });
        sieve::residual(&g)
    };
    let mut residual = residual_of(&actions);
    let first_round: usize = residual
        .iter()
        .map(|&v| (allowed[v as usize] & !(1u64 << actions[v as usize])).count_ones() as usize)
        .sum();
    if first_round * MIN_REPAIR_ROUNDS > MAX_REPAIR_CHECKS {
        return Err(RepairFailure::TooLarge {
            residual: residual.len(),
            checks: first_round,
        });
    }
    let mut changes = 0;
    let mut tried: std::collections::BTreeSet<(usize, usize)> = Default::default();
    while !residual.is_empty() {
        if changes >= max_changes {
            return Err(RepairFailure::Stopped {
                reason: SearchStop::NodeLimit,
                changes,
                residual: residual.len(),
            });
        }
        let mut best: Option<(usize, usize, usize)> = None;
        let mut plateau: Option<(usize, usize, usize)> = None;
        for &v in &residual {
            let v = v as usize;
            let old = actions[v];
            for a in (0..64).filter(|&a| allowed[v] >> a & 1 == 1 && a != old) {
                if deadline.is_some_and(|d| Instant::now() >= d) {
                    return Err(RepairFailure::Stopped {
                        reason: SearchStop::TimeLimit,
                        changes,
                        residual: residual.len(),
                    });
                }
                checks += 1;
                if checks > MAX_REPAIR_CHECKS {
                    return Err(RepairFailure::Stopped {
                        reason: SearchStop::NodeLimit,
                        changes,
                        residual: residual.len(),
                    });
                }
                actions[v] = a;
                let left = residual_of(&actions).len();
                actions[v] = old;
                if left < residual.len() && best.is_none_or(|b| left < b.0) {
                    best = Some((left, v, a));
                } else if left == residual.len() && plateau.is_none() && !tried.contains(&(v, a)) {
                    plateau = Some((left, v, a));
                }
            }
        }
        // No change makes it fewer: take a change that keeps it as it is (two decisions may have
        // to change together, as two states that turn each other's way), each at most once.
        let best = best.or_else(|| plateau.take());
        let Some((_, v, a)) = best else {
            return Err(RepairFailure::Stuck {
                changes,
                residual: residual.len(),
            });
        };
        if !tried.insert((v, a)) {
            return Err(RepairFailure::Stuck {
                changes,
                residual: residual.len(),
            });
        }
        actions[v] = a;
        changes += 1;
        residual = residual_of(&actions);
    }
    Ok(Repaired { actions, changes })
}

/// Per node, the actions that can replace the repaired policy's action there, all others kept,
/// with the loop still terminating (the repaired action among them): a network search needs that
/// room, since a policy with one action per state is rarely what a short list of behaviours
/// decides. Any one such change terminates; several together need not, so a network found with
/// these sets is checked again.
pub fn alternatives(labels: &ActionLabels, repaired: &[usize], allowed: &[u64]) -> Vec<u64> {
    let nodes = labels.nodes();
    let mut actions = repaired.to_vec();
    let mut out = Vec::with_capacity(nodes.len());
    for v in 0..nodes.len() {
        let old = actions[v];
        let mut bits = 1u64 << old;
        for a in (0..64).filter(|&a| allowed[v] >> a & 1 == 1 && a != old) {
            actions[v] = a;
            let g = labels.graph(|s| nodes.binary_search(&s).ok().map(|i| actions[i]));
            if sieve::residual(&g).is_empty() {
                bits |= 1 << a;
            }
        }
        actions[v] = old;
        out.push(bits);
    }
    out
}

/// Layers of a terminating policy built bottom up ([`layered`]) go at most this deep: a layer held
/// up by one quantity, inside it a layer held up by another, and so on.
pub const MAX_LAYER_DEPTH: usize = 3;

/// The slacks (expected steps over a state's best action) within which [`layered`] may choose, tried
/// in turn by the compiler.
pub const LAYER_SLACKS: [f64; 4] = [0.5, 2.0, 8.0, f64::INFINITY];

/// Rounds of [`layered`] per slack: after each, a stranded node may take only its preferred action
/// (then, if stranded again, loses it), so that it waits for the action that leads somewhere.
pub const MAX_LAYER_ROUNDS: usize = 6;

/// Edge checks a layered synthesis makes at most; past them it returns what it decided.
pub const MAX_LAYER_CHECKS: u64 = 50_000_000;

/// A terminating policy built bottom up, in the order SIEVE takes a loop apart. A state is decided
/// when one of its allowed actions has every outcome already decided
/// (a goal counts as decided) or leaving a layer the way SIEVE removes it. A *layer* is a set of
/// states held up by one quantity q: no transition inside it may increase q, and a transition
/// inside it that decreases q counts as leaving; what is left must again be decided bottom up,
/// possibly with layers of its own (at most [`MAX_LAYER_DEPTH`] deep). A layer is the greatest set
/// for which that works, found by shrinking. Every cycle of the result then contains a transition
/// that decreases a quantity no transition of the cycle's layer increases, so SIEVE accepts it (and
/// the caller checks that, as the verifier will). Returns per node the actions that fit when it was
/// decided (0 for nodes it could not decide): since whether an action fits depends only on the
/// order of decision and the layers, never on the other nodes' choices, any choice among them
/// terminates, which leaves a network more room to realise the policy.
///
/// `firm[i * n_actions + a]` lists the firm outcomes of node `i` under action `a` (local nodes,
/// [`GOAL`] for a goal state). At the end each node keeps only the actions with a firm outcome
/// nearer the goal (by firm outcomes through kept actions), so that the goal is reachable through
/// firm outcomes from every node, as the verifier requires; a node with none is undecided, and
/// returned as *stranded* when the layers had decided it (on actions that fit early but lead
/// nowhere firm: turning in place where a plan is needed).
pub fn layered(
    labels: &ActionLabels,
    allowed: &[u64],
    preference: &[Vec<usize>],
    firm: &[Vec<u32>],
    n_quantities: usize,
) -> (Vec<u64>, Vec<usize>) {
    let n = labels.nodes().len();
    let mut st = Layering {
        labels,
        allowed,
        preference,
        n_quantities,
        decided: vec![false; n],
        fitting: vec![0; n],
        checks: 0,
        firm: None,
    };
    let region = vec![true; n];
    st.attract(&region, &mut Vec::new());
    prune_to_firm_ways(st.fitting, firm, n)
}

/// Forced progress ([`layered`] without its last part, and with fair steps): the actions that fit
/// per node when it was decided (0 where undecided), whether or not they lead anywhere firm. Where
/// SIEVE's layers decide nothing more, a *fair step* decides the greatest set of nodes whose
/// actions fit when the set counts as decided and that have a path of firm outcomes (`firm`, per
/// `node * n_actions + action`, [`GOAL`] for a node outside) through the set into decided nodes:
/// SIEVE may not break the set's cycles, but fairness carries a run out of them. Every run then
/// leaves the nodes (an outcome without a node counts as decided): `compile::forced`.
///
/// `decided` nodes count as decided already (their outcomes as exits); the others are decided if
/// they can be, and only they get fitting actions.
pub fn attracted(
    labels: &ActionLabels,
    allowed: &[u64],
    firm: &[Vec<u32>],
    n_quantities: usize,
    decided: &[bool],
) -> Vec<u64> {
    let n = labels.nodes().len();
    let n_actions = allowed.iter().fold(0u64, |a, &m| a | m);
    let n_actions = 64 - n_actions.leading_zeros() as usize;
    let preference = vec![(0..n_actions).collect::<Vec<usize>>(); n];
    let mut st = Layering {
        labels,
        allowed,
        preference: &preference,
        n_quantities,
        decided: decided.to_vec(),
        fitting: vec![0; n],
        checks: 0,
        firm: Some(firm),
    };
    let region: Vec<bool> = decided.iter().map(|&d| !d).collect();
    st.attract(&region, &mut Vec::new());
    st.fitting
}

/// Keeps per node only the fitting actions with a firm outcome nearer the goal (by firm outcomes
/// through kept actions); a node with none is undecided, and returned as stranded when it had
/// fitting actions.
fn prune_to_firm_ways(mut fitting: Vec<u64>, firm: &[Vec<u32>], n: usize) -> (Vec<u64>, Vec<usize>) {
    // Firm distances to the goal through fitting actions, by rounds.
    let n_actions = firm.len().checked_div(n).unwrap_or(0);
    let mut round = vec![u32::MAX; n];
    let mut k = 0;
    loop {
        k += 1;
        let mut next = Vec::new();
        for i in (0..n).filter(|&i| round[i] == u32::MAX && fitting[i] != 0) {
            let near = (0..n_actions).any(|a| {
                fitting[i] >> a & 1 == 1
                    && firm[i * n_actions + a]
                        .iter()
                        .any(|&j| j == GOAL || round[j as usize] < k)
            });
            if near {
                next.push(i);
            }
        }
        if next.is_empty() {
            break;
        }
        for i in next {
            round[i] = k;
        }
    }
    let mut stranded = Vec::new();
    for i in 0..n {
        if round[i] == u32::MAX {
            if fitting[i] != 0 {
                stranded.push(i);
            }
            fitting[i] = 0;
            continue;
        }
        for a in 0..n_actions {
            let near = firm[i * n_actions + a]
                .iter()
                .any(|&j| j == GOAL || round[j as usize] < round[i]);
            if !near {
                fitting[i] &= !(1u64 << a);
            }
        }
    }
    (fitting, stranded)
}

/// The firm outcomes of every (node, action), per `node * n_actions + action`, as local nodes of
/// `nodes` (ascending), [`GOAL`] for a state outside them: the `firm` argument of [`layered`] and
/// [`attracted`].
pub fn firm_rows(graph: &super::policy::ActionGraph, nodes: &[u64]) -> Vec<Vec<u32>> {
    nodes
        .iter()
        .flat_map(|&s| {
            (0..graph.n_actions).map(move |a| {
                graph
                    .firm(s as usize, a)
                    .iter()
                    .map(|&t| nodes.binary_search(&u64::from(t)).map_or(GOAL, |j| j as u32))
                    .collect()
            })
        })
        .collect()
}

/// In [`layered`]'s firm outcomes: a goal state.
pub const GOAL: u32 = u32::MAX;

struct Layering<'a> {
    labels: &'a ActionLabels,
    allowed: &'a [u64],
    preference: &'a [Vec<usize>],
    n_quantities: usize,
    decided: Vec<bool>,
    /// Per node, the actions that fit when it was decided.
    fitting: Vec<u64>,
    checks: u64,
    /// For forced progress ([`attracted`]): per `node * n_actions + action`, the firm outcomes
    /// (local nodes, [`GOAL`] for a node outside), and with them the fair step. `None`: a
    /// terminating policy, no fairness.
    firm: Option<&'a [Vec<u32>]>,
}

/// One layer: its quantity's bit and its states.
type Level = (u64, Vec<bool>);

impl Layering<'_> {
    /// Whether node `i` may take action `a` now: every outcome is decided or leaves a layer by a
    /// decrease, and none inside a layer increases that layer's quantity.
    fn fits(&mut self, i: usize, a: usize, levels: &[Level]) -> bool {
        self.fits_with(i, a, levels, None)
    }

    /// [`Layering::fits`], where an outcome in `with` counts as decided too.
    fn fits_with(&mut self, i: usize, a: usize, levels: &[Level], with: Option<&[bool]>) -> bool {
        for (j, l) in self.labels.row(i, a) {
            self.checks += 1;
            let j = j as usize;
            let mut leaves = false;
            for (q, region) in levels {
                if region[j] {
                    if l.inc & q != 0 {
                        return false;
                    }
                    leaves |= l.dec & q != 0;
                }
            }
            if !self.decided[j] && !leaves && !with.is_some_and(|w| w[j]) {
                return false;
            }
        }
        true
    }

    /// [`Layering::fair_step`], its nodes added to `added`: whether there were any.
    fn more_by_fairness(&mut self, region: &[bool], levels: &[Level], added: &mut Vec<usize>) -> bool {
        let fair = self.fair_step(region, levels);
        let any = !fair.is_empty();
        added.extend(fair);
        any
    }

    /// The fair step (forced progress only): the greatest set of undecided nodes of `region` with
    /// actions that fit when the set counts as decided and from each a path of firm outcomes
    /// through the set out of it (into a decided node, or by leaving a layer: an action that fits
    /// has no other outcome outside). Fairness carries a run along that path out of any cycle the
    /// set has, and nothing leads back into it but by leaving a layer, which SIEVE removes first.
    /// Decides them, each with the actions that fit and have a firm outcome nearer the way out.
    fn fair_step(&mut self, region: &[bool], levels: &[Level]) -> Vec<usize> {
        let Some(firm) = self.firm else { return Vec::new() };
        let n = region.len();
        let n_actions = firm.len().checked_div(n).unwrap_or(0);
        let mut inside: Vec<bool> = (0..n).map(|i| region[i] && !self.decided[i]).collect();
        // Per (node, action): the outcomes that leave a layer, a way out even into the set (SIEVE
        // removes those edges before it looks at the set's cycles).
        let leaving: Vec<Vec<u32>> = (0..n * n_actions)
            .map(|r| {
                let (i, a) = (r / n_actions, r % n_actions);
                if !inside[i] {
                    return Vec::new();
                }
                let mut out: Vec<u32> = self
                    .labels
                    .row(i, a)
                    .filter(|&(j, l)| levels.iter().any(|(q, reg)| reg[j as usize] && l.dec & q != 0))
                    .map(|(j, _)| j)
                    .collect();
                out.dedup();
                out
            })
            .collect();
        let mut safe = vec![0u64; n];
        let mut round = vec![u32::MAX; n];
        loop {
            for i in (0..n).filter(|&i| inside[i]) {
                safe[i] = 0;
                for a in 0..n_actions {
                    if self.allowed[i] >> a & 1 == 1 && self.fits_with(i, a, levels, Some(&inside)) {
                        safe[i] |= 1 << a;
                    }
                }
            }
            round.iter_mut().for_each(|r| *r = u32::MAX);
            let mut k = 0;
            loop {
                k += 1;
                let next: Vec<usize> = (0..n)
                    .filter(|&i| inside[i] && round[i] == u32::MAX)
                    .filter(|&i| {
                        (0..n_actions).any(|a| {
                            safe[i] >> a & 1 == 1
                                && firm[i * n_actions + a].iter().any(|&j| {
                                    j == GOAL
                                        || !inside[j as usize]
                                        || round[j as usize] < k
                                        || leaving[i * n_actions + a].contains(&j)
                                })
                        })
                    })
                    .collect();
                if next.is_empty() {
                    break;
                }
                for i in next {
                    round[i] = k;
                }
            }
            let reached: Vec<bool> = (0..n).map(|i| inside[i] && round[i] != u32::MAX).collect();
            if reached == inside {
                break;
            }
            inside = reached;
        }
        let mut added = Vec::new();
        for i in (0..n).filter(|&i| inside[i]) {
            let mask = (0..n_actions)
                .filter(|&a| {
                    safe[i] >> a & 1 == 1
                        && firm[i * n_actions + a].iter().any(|&j| {
                            j == GOAL
                                || !inside[j as usize]
                                || round[j as usize] < round[i]
                                || leaving[i * n_actions + a].contains(&j)
                        })
                })
                .fold(0u64, |m, a| m | 1 << a);
            added.push((i, mask));
        }
        for &(i, mask) in &added {
            self.decided[i] = true;
            self.fitting[i] = mask;
        }
        added.into_iter().map(|(i, _)| i).collect()
    }

    /// Decides what it can of `region`, bottom up, with layers inside; returns the nodes decided.
    fn attract(&mut self, region: &[bool], levels: &mut Vec<Level>) -> Vec<usize> {
        let mut added = Vec::new();
        loop {
            // Decide every state whose outcomes are decided or leave a layer, until none is left.
            loop {
                let mut changed = false;
                for (i, &inside) in region.iter().enumerate() {
                    if !inside || self.decided[i] || self.checks > MAX_LAYER_CHECKS {
                        continue;
                    }
                    let mut mask = 0u64;
                    for k in 0..self.preference[i].len() {
                        let a = self.preference[i][k];
                        if self.allowed[i] >> a & 1 == 1 && self.fits(i, a, levels) {
                            mask |= 1 << a;
                        }
                    }
                    if mask != 0 {
                        self.decided[i] = true;
                        self.fitting[i] = mask;
                        added.push(i);
                        changed = true;
                    }
                }
                if !changed {
                    break;
                }
            }
            // A firm way into what is decided (forced progress only) before a new layer: a layer
            // proves that no run goes on for ever, not that one ends anywhere, and where a firm way
            // is at hand the layers' decisions would go nowhere (turning for ever in a model that
            // claims the bearing shrinks on each turn).
            if self.more_by_fairness(region, levels, &mut added) {
                continue;
            }
            let rest: Vec<bool> = (0..region.len()).map(|i| region[i] && !self.decided[i]).collect();
            if !rest.iter().any(|&r| r) || levels.len() >= MAX_LAYER_DEPTH || self.checks > MAX_LAYER_CHECKS {
                return added;
            }
            // A layer over what is left: the quantity giving the largest one (the first of equals).
            let used: u64 = levels.iter().map(|(q, _)| q).fold(0, |a, b| a | b);
            let mut best: Option<(usize, Vec<bool>, u64)> = None;
            for k in 0..self.n_quantities {
                let q = 1u64 << k;
                if used & q != 0 {
                    continue;
                }
                let layer = self.layer(q, rest.clone(), levels);
                let size = layer.iter().filter(|&&x| x).count();
                if size > 0 && best.as_ref().is_none_or(|(b, _, _)| size > *b) {
                    best = Some((size, layer, q));
                    // Inside a layer the first quantity that holds one up will do: trying every
                    // one at every depth multiplies the work.
                    if !levels.is_empty() {
                        break;
                    }
                }
            }
            let Some((_, layer, q)) = best else { return added };
            // Decide it for real (the search above undid its decisions).
            levels.push((q, layer.clone()));
            let inner = self.attract(&layer, levels);
            levels.pop();
            if inner.is_empty() {
                return added;
            }
            added.extend(inner);
        }
    }

    /// The greatest layer held up by `q` within `candidates`: decide bottom up inside it; while
    /// some candidate stays undecided, drop those and try again. Undoes its decisions.
    fn layer(&mut self, q: u64, mut candidates: Vec<bool>, levels: &mut Vec<Level>) -> Vec<bool> {
        loop {
            levels.push((q, candidates.clone()));
            let got = self.attract(&candidates, levels);
            levels.pop();
            for &i in &got {
                self.decided[i] = false;
                self.fitting[i] = 0;
            }
            let mut inside = vec![false; candidates.len()];
            for &i in &got {
                inside[i] = true;
            }
            if inside == candidates || got.is_empty() || self.checks > MAX_LAYER_CHECKS {
                return if got.is_empty() {
                    vec![false; candidates.len()]
                } else {
                    inside
                };
            }
            candidates = inside;
        }
    }
}

/// A rule in the way of a terminating policy ([`blockers`]).
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize)]
pub struct Blocker {
    /// The action, by name and index, and the rule's index among its rules (events included).
    pub action: String,
    pub action_idx: usize,
    pub rule_idx: usize,
    /// The undecided states where it is a rule of the state's preferred action that leads to
    /// another undecided state.
    pub n_states: usize,
    /// Of those, the states where every such outcome of it decreases no quantity at all.
    pub n_idle: usize,
    /// The quantities those outcomes may increase.
    pub may_increase: Vec<String>,
}

/// What kept [`layered`] from deciding some states, as data for the reporter: the rules of their
/// preferred actions that lead from one undecided state to another, most states first.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize)]
pub struct Blockers {
    pub n_undecided: usize,
    /// How many rules are in the way in all.
    pub n_rules: usize,
    /// The first [`MAX_BLOCKERS`] of them.
    pub top: Vec<Blocker>,
    /// Every undecided state with its preferred action, in state order: where a learner's probes
    /// tell most (`learn::explore::probe`). Not in the report: there can be thousands.
    #[serde(skip)]
    pub undecided: Vec<(u64, usize)>,
}

/// At most this many rules are named in [`Blockers::top`].
pub const MAX_BLOCKERS: usize = 5;

/// The rules in the way of a terminating policy. A state the layers leave undecided has, under
/// each action, an outcome that is neither decided nor leaves a layer by a decrease; its
/// preferred action (`preferred`, per local node of `nodes`, ascending) is the one a network would
/// take there, so the rules of that action that lead to another undecided state are the ones a
/// spec's author (or the learner) would have to make say more: a `dec` or `keep` the outcome
/// really has, or a narrower condition. Heuristic attribution, not a proof that changing them
/// suffices: the layers are built greedily.
pub fn blockers(
    model: &crate::model::Model,
    qi: &crate::model::QuantityIndex,
    nodes: &[u64],
    undecided: &[bool],
    preferred: &[Option<usize>],
    in_space: impl Fn(u64) -> bool + Copy,
) -> Blockers {
    // Per (action, rule): states, idle states, may-increase mask.
    let mut tally: std::collections::BTreeMap<(usize, usize), (usize, usize, u64)> = Default::default();
    let (mut digits, mut succ) = (Vec::new(), Vec::new());
    for (i, &s) in nodes.iter().enumerate() {
        let Some(a) = preferred[i].filter(|_| undecided[i]) else {
            continue;
        };
        model.decode(s, &mut digits);
        for (r, rule) in model.actions[a].rules.iter().enumerate() {
            if !rule.cond.eval(&digits) {
                continue;
            }
            succ.clear();
            model.rule_successors(rule, s, in_space, &mut succ);
            let label = qi.rule_label(rule);
            let (mut any, mut idle, mut inc) = (false, true, 0u64);
            for &t in &succ {
                if nodes.binary_search(&t).is_ok_and(|j| undecided[j]) {
                    let l = qi.label_states(model, &label, s, t);
                    any = true;
                    idle &= l.dec == 0;
                    inc |= l.inc;
                }
            }
            if any {
                let e = tally.entry((a, r)).or_insert((0, 0, 0));
                e.0 += 1;
                e.1 += usize::from(idle);
                e.2 |= inc;
            }
        }
    }
    let mut rows: Vec<_> = tally.into_iter().collect();
    // Most states first; the spec's order among equals.
    rows.sort_by(|x, y| y.1 .0.cmp(&x.1 .0).then(x.0.cmp(&y.0)));
    Blockers {
        undecided: (nodes.iter().zip(undecided).zip(preferred))
            .filter_map(|((&s, &u), &a)| Some((s, a.filter(|_| u)?)))
            .collect(),
        n_undecided: undecided.iter().filter(|&&u| u).count(),
        n_rules: rows.len(),
        top: rows
            .into_iter()
            .take(MAX_BLOCKERS)
            .map(|((a, r), (n_states, n_idle, inc))| Blocker {
                action: model.actions[a].name.clone(),
                action_idx: a,
                rule_idx: r,
                n_states,
                n_idle,
                may_increase: qi.names(model, inc),
            })
            .collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::QuantityIndex;

    /// `wait` blinks the lamp and now and then arrives; `step` blinks it too but closes in each time.
    /// Under `wait` everywhere the lamp's cycle decreases nothing; one state changed to `step` still
    /// leaves a cycle on which the distance may grow again (a change that keeps the count, taken
    /// once); both changed terminate.
    const BLINK: &str = "spec blink
sensor d: real >= 0
sensor lamp: bool
goal d = 0
action wait {
  when d > 0 & !lamp then lamp
  when d > 0 & lamp then !lamp
  when d > 0 & lamp then d = 0
}
action step {
  when d > 0 & !lamp then lamp, d > 0, dec d
  when d > 0 & lamp then !lamp, d > 0, dec d
  when d > 0 then d = 0
}
";

    /// The blinking lamp's model, space, quantities and labelled rows over its two non-goal states.
    fn blink() -> (crate::model::Model, crate::bitset::Bitset, QuantityIndex, ActionLabels) {
        sieve::labelled_rows("blink.bnet", BLINK)
    }

    #[test]
    fn two_decisions_that_must_change_together_are_repaired() {
        let (m, _, _, labels) = blink();
        assert_eq!(labels.nodes().len(), 2);
        let wait = m.action_by_name("wait").unwrap().idx();
        let step = m.action_by_name("step").unwrap().idx();
        let start = vec![wait; 2];
        let both = vec![(1u64 << wait) | (1 << step); 2];
        let r = repair(&labels, &start, &both, MAX_REPAIR_CHANGES, None).expect("repaired");
        assert_eq!(r.actions, vec![step, step]);
        assert_eq!(r.changes, 2);
        // Each decision may go back to `wait` only if the other stays... neither may alone.
        assert_eq!(alternatives(&labels, &r.actions, &both), vec![1u64 << step; 2]);
        // Without `step` there is nothing to repair with.
        let only_wait = vec![1u64 << wait; 2];
        assert_eq!(
            repair(&labels, &start, &only_wait, MAX_REPAIR_CHANGES, None).unwrap_err(),
            RepairFailure::Stuck {
                changes: 0,
                residual: 2
            }
        );
    }

    /// The layers decide both states with `step` (a layer held up by `d`, the lamp's blinking
    /// leaving it by a decrease), whatever the preference; `wait` never fits, since its blinking
    /// may lengthen `d` (a real no magnitude effect names may grow). Any choice among what fits
    /// terminates, by SIEVE. Without `step` nothing is decided, and a node with no firm way to the
    /// goal is left undecided.
    #[test]
    fn layers_decide_a_terminating_policy_bottom_up() {
        let (m, space, qi, labels) = blink();
        let wait = m.action_by_name("wait").unwrap().idx();
        let step = m.action_by_name("step").unwrap().idx();
        let both = vec![(1u64 << wait) | (1 << step); 2];
        let prefer_wait = vec![vec![wait, step]; 2];
        // Firm outcomes as local nodes (0: lamp off, 1: lamp on) or GOAL.
        let firm_of = |node: usize, a: usize| -> Vec<u32> {
            let st = labels.nodes()[node];
            m.action_firm_successors(crate::model::ActionId(a as u32), st, |t| space.get(t))
                .iter()
                .map(|t| labels.nodes().binary_search(t).map_or(GOAL, |j| j as u32))
                .collect()
        };
        let firm: Vec<Vec<u32>> = (0..2)
            .flat_map(|i| (0..2).map(move |a| (i, a)))
            .map(|(i, a)| firm_of(i, a))
            .collect();
        let (fitting, stranded) = layered(&labels, &both, &prefer_wait, &firm, qi.quantities.len());
        assert!(stranded.is_empty());
        assert_eq!(fitting, vec![1u64 << step; 2]);
        let g = labels.graph(|s| labels.nodes().binary_search(&s).ok().map(|_| step));
        assert!(sieve::residual(&g).is_empty());
        let only_wait = vec![1u64 << wait; 2];
        assert_eq!(
            layered(&labels, &only_wait, &prefer_wait, &firm, qi.quantities.len()).0,
            vec![0; 2]
        );
        // With the arrival gone from the firm outcomes, `step` leads nowhere firm.
        let nowhere: Vec<Vec<u32>> = firm
            .iter()
            .map(|f| f.iter().copied().filter(|&j| j != GOAL).collect())
            .collect();
        assert_eq!(
            layered(&labels, &both, &prefer_wait, &nowhere, qi.quantities.len()).0,
            vec![0; 2]
        );
    }

    /// With only `wait` both states stay undecided, and the rules in the way are the lamp's two
    /// blinks (each in one state, decreasing nothing, `d` free to grow); the arrival leads to the
    /// goal and is not named.
    #[test]
    fn blockers_name_the_rules_between_undecided_states() {
        let (m, space, qi, labels) = blink();
        let wait = m.action_by_name("wait").unwrap().idx();
        let nodes = labels.nodes().to_vec();
        let b = blockers(&m, &qi, &nodes, &[true, true], &[Some(wait); 2], |t| space.get(t));
        assert_eq!(b.n_undecided, 2);
        assert_eq!(b.n_rules, 2);
        let named: Vec<_> = b
            .top
            .iter()
            .map(|x| (x.action.as_str(), x.rule_idx, x.n_states, x.n_idle))
            .collect();
        assert_eq!(named, vec![("wait", 0, 1, 1), ("wait", 1, 1, 1)]);
        assert!(b.top.iter().all(|x| x.may_increase == vec!["d".to_string()]));
        // A decided state contributes nothing, and a state with no preferred action neither.
        let one = blockers(&m, &qi, &nodes, &[true, false], &[Some(wait), Some(wait)], |t| {
            space.get(t)
        });
        assert_eq!((one.n_undecided, one.n_rules), (1, 0));
        let none = blockers(&m, &qi, &nodes, &[true, true], &[None, None], |t| space.get(t));
        assert_eq!(none.n_rules, 0);
    }
}
