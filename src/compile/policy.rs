//! Phase A of the compiler: the best any policy over the spec's actions can
//! do, state by state, by Bellman fixpoints. It gives the exact optimum of
//! the steps objective and, per state, the set of actions that attain it.

use super::budget::{Budget, SearchStop};
use super::expected::{self, Outcomes};
use crate::bitset::Bitset;
use crate::model::{Model, RuleKernel};

pub const INF: u32 = u32::MAX;

/// Every state's successors under every action, in compressed rows indexed
/// by `state * n_actions + action`. Where the spec has `possible` rules, an action whose outcomes
/// in a state are all `possible` has no row there (nothing need happen, so no policy may take
/// it), and `firm` holds the other rules' successors: the outcomes progress may rely on.
pub struct ActionGraph {
    pub n_states: usize,
    pub n_actions: usize,
    pub off: Vec<u32>,
    pub dst: Vec<u32>,
    /// The firm successors in the same layout, when some rule is `possible` (else they are all).
    firm: Option<(Vec<u32>, Vec<u32>)>,
    /// The probability of each firm successor, in the firm rows' layout, when some rule has a
    /// `rate` (else every firm outcome of an action is equally likely): see [`outcome_weights`].
    weights: Option<Vec<f64>>,
    /// The expected ticks of each (state, action), in [`ActionGraph::succ`]'s indexing, when some
    /// rule has `ticks` (else every step costs 1): see [`outcome_cost`].
    costs: Option<Vec<f64>>,
}

/// The expected cost of one (state, action) whose firm outcomes `to` have probabilities `p`
/// (`None`: equally likely): each outcome costs the mean ticks of the rules that give it (`ticks`
/// of each applying rule in `rules`, outcomes in `parts` as for [`outcome_weights`]), an outcome
/// of rules without ticks the mean of the rules that have them, and 1 where no rule has.
pub fn outcome_cost(to: &[u32], p: Option<&[f64]>, ticks: &[Option<f64>], parts: &[(u32, u32)]) -> f64 {
    let m = to.len();
    if m == 0 {
        return 1.0;
    }
    let ticked: Vec<f64> = ticks.iter().flatten().copied().collect();
    if ticked.is_empty() {
        return 1.0;
    }
    let fallback = ticked.iter().sum::<f64>() / ticked.len() as f64;
    let mut sum = vec![0.0; m];
    let mut count = vec![0u32; m];
    for &(t, r) in parts {
        if let (Some(x), Ok(i)) = (ticks[r as usize], to.binary_search(&t)) {
            sum[i] += x;
            count[i] += 1;
        }
    }
    (0..m)
        .map(|i| {
            let cost = if count[i] == 0 {
                fallback
            } else {
                sum[i] / f64::from(count[i])
            };
            p.map_or(1.0 / m as f64, |p| p[i]) * cost
        })
        .sum()
}

/// One rule as [`ActionGraph::build`] applies it: where, how, and its weights.
struct BuildRule {
    cond: Bitset,
    kernel: RuleKernel,
    possible: bool,
    rate: Option<f64>,
    ticks: Option<f64>,
}

/// The least probability share a firm outcome keeps when rates weigh the outcomes: an outcome the
/// rates leave nothing (a rule without a rate where the rated ones already sum to 1) is still
/// possible, so the expected steps stay finite exactly where the policy is proper. Default 1e-3.
pub const MIN_OUTCOME_SHARE: f64 = 1e-3;

/// The probabilities of one (state, action)'s firm outcomes `to` (sorted, distinct), appended to
/// `out`. `rules` holds each firm rule that applies, with its rate (`None` without one) and its
/// number of outcomes; `parts` each (outcome, position in `rules`). Without any rated rule every
/// outcome is equally likely (the semantics without rates). With some, a rated rule's rate is
/// split evenly over its outcomes, each unrated rule gets an equal part of what the rates leave of
/// 1, every outcome keeps at least [`MIN_OUTCOME_SHARE`] of the total, and the shares are
/// normalised (rates of overlapping rules need not sum to 1).
pub fn outcome_weights(to: &[u32], rules: &[(Option<f64>, u32)], parts: &[(u32, u32)], out: &mut Vec<f64>) {
    let m = to.len();
    if m == 0 {
        return;
    }
    let rated: f64 = rules.iter().filter_map(|r| r.0).sum();
    let start = out.len();
    out.resize(start + m, 0.0);
    let row = &mut out[start..];
    if rated <= 0.0 {
        row.fill(1.0 / m as f64);
        return;
    }
    let n_unrated = rules.iter().filter(|r| r.0.is_none()).count();
    let unrated_share = if n_unrated > 0 {
        (1.0 - rated).max(0.0) / n_unrated as f64
    } else {
        0.0
    };
    for &(t, r) in parts {
        let (rate, n) = rules[r as usize];
        if let Ok(i) = to.binary_search(&t) {
            row[i] += rate.unwrap_or(unrated_share) / f64::from(n.max(1));
        }
    }
    let floor = MIN_OUTCOME_SHARE * row.iter().sum::<f64>();
    row.iter_mut().for_each(|p| *p = p.max(floor));
    let total: f64 = row.iter().sum();
    row.iter_mut().for_each(|p| *p /= total);
}

impl ActionGraph {
    /// The graph, or the limit of `budget` that stopped its building (checked every 4096 states, with
    /// the bytes of the graph so far, counted as [`ActionGraph::bytes`] does).
    pub fn build(model: &Model, space: &Bitset, goal: &Bitset, budget: &Budget) -> Result<ActionGraph, SearchStop> {
        let n = model.n_valuations as usize;
        let n_actions = model.actions.len();
        // The offsets alone: refuse before allocating them.
        budget.check(Self::bytes_of(n * n_actions + 1, 0))?;
        let any_possible = model.actions.iter().any(|a| a.rules.iter().any(|r| r.possible));
        let any_rated = model.actions.iter().any(|a| a.rules.iter().any(|r| r.rate.is_some()));
        let any_ticked = model.actions.iter().any(|a| a.rules.iter().any(|r| r.ticks.is_some()));
        let weighed = any_rated || any_ticked;
        let rules: Vec<Vec<BuildRule>> = model
            .actions
            .iter()
            .map(|a| {
                a.rules
                    .iter()
                    .map(|r| {
                        let rate = r.rate.map(|(k, n)| k as f64 / n as f64);
                        let ticks = r.ticks.map(|t| t as f64);
                        BuildRule {
                            cond: model.eval_set(&r.cond),
                            kernel: RuleKernel::new(model, r),
                            possible: r.possible,
                            rate,
                            ticks,
                        }
                    })
                    .collect()
            })
            .collect();
        let mut off = Vec::with_capacity(n * n_actions + 1);
        let mut dst: Vec<u32> = Vec::new();
        off.push(0u32);
        let mut firm_off: Vec<u32> = Vec::new();
        let mut firm_dst: Vec<u32> = Vec::new();
        if any_possible {
            firm_off.push(0);
        }
        let mut buf: Vec<u32> = Vec::new();
        let mut firm: Vec<u32> = Vec::new();
        let mut scratch = Vec::new();
        let mut weights: Vec<f64> = Vec::new();
        // Per (state, action), for the weights: the firm rules that apply and their outcomes.
        let mut applying: Vec<(Option<f64>, u32)> = Vec::new();
        let mut applying_ticks: Vec<Option<f64>> = Vec::new();
        let mut parts: Vec<(u32, u32)> = Vec::new();
        let mut costs: Vec<f64> = Vec::new();
        for s in 0..n {
            if s % 4096 == 0 {
                budget.check(Self::bytes_of(off.capacity(), dst.capacity()))?;
            }
            let live = space.get(s as u64) && !goal.get(s as u64);
            for rs in &rules {
                buf.clear();
                firm.clear();
                applying.clear();
                applying_ticks.clear();
                parts.clear();
                if live {
                    for BuildRule {
                        cond,
                        kernel: k,
                        possible,
                        rate,
                        ticks,
                    } in rs
                    {
                        if cond.get(s as u64) {
                            let rule_pos = applying.len() as u32;
                            let mut n_outcomes = 0u32;
                            k.successors(s as u64, |t| space.get(t), &mut scratch, &mut |t| {
                                buf.push(t as u32);
                                if !possible {
                                    firm.push(t as u32);
                                    if weighed {
                                        parts.push((t as u32, rule_pos));
                                        n_outcomes += 1;
                                    }
                                }
                            });
                            if weighed && !possible && n_outcomes > 0 {
                                applying.push((*rate, n_outcomes));
                                applying_ticks.push(*ticks);
                            }
                        }
                    }
                    buf.sort_unstable();
                    buf.dedup();
                    firm.sort_unstable();
                    firm.dedup();
                }
                if any_possible {
                    if firm.is_empty() {
                        buf.clear();
                    }
                    firm_dst.extend_from_slice(&firm);
                    firm_off.push(firm_dst.len() as u32);
                }
                if any_rated {
                    outcome_weights(&firm, &applying, &parts, &mut weights);
                }
                if any_ticked {
                    let p = any_rated.then(|| &weights[weights.len() - firm.len()..]);
                    costs.push(outcome_cost(&firm, p, &applying_ticks, &parts));
                }
                dst.extend_from_slice(&buf);
                // Offsets are 32-bit; a graph with more edges is refused as too large.
                let Ok(end) = u32::try_from(dst.len()) else {
                    return Err(SearchStop::MemoryLimit);
                };
                off.push(end);
            }
        }
        Ok(ActionGraph {
            n_states: n,
            n_actions,
            off,
            dst,
            firm: any_possible.then_some((firm_off, firm_dst)),
            weights: any_rated.then_some(weights),
            costs: any_ticked.then_some(costs),
        })
    }

    /// Whether some rule is `possible` (the firm rows differ from [`ActionGraph::succ`]).
    pub fn has_possible(&self) -> bool {
        self.firm.is_some()
    }

    /// The graph with some rows changed: per (state, action), [`Row::Keep`] it, [`Row::Drop`] it
    /// (no policy may take the action there), or [`Row::Promote`] every successor to firm, equally
    /// likely (forced progress: `compile::forced`). Costs stay.
    pub fn with_rows(&self, row: impl Fn(usize, usize) -> Row) -> ActionGraph {
        let na = self.n_actions;
        let mut off = Vec::with_capacity(self.off.len());
        let mut dst = Vec::with_capacity(self.dst.len());
        let mut firm_off = vec![0u32];
        let mut firm_dst = Vec::new();
        let mut weights = Vec::new();
        off.push(0u32);
        for s in 0..self.n_states {
            for a in 0..na {
                let (all, firm): (&[u32], &[u32]) = match row(s, a) {
                    Row::Keep => (self.succ(s, a), self.firm(s, a)),
                    Row::Drop => (&[], &[]),
                    Row::Promote => (self.succ(s, a), self.succ(s, a)),
                };
                dst.extend_from_slice(all);
                off.push(dst.len() as u32);
                firm_dst.extend_from_slice(firm);
                firm_off.push(firm_dst.len() as u32);
                if self.weights.is_some() {
                    let promoted = matches!(row(s, a), Row::Promote) && firm.len() != self.firm(s, a).len();
                    match self.outcomes(s, a).p {
                        Some(p) if !promoted && p.len() == firm.len() => weights.extend_from_slice(p),
                        _ => weights.extend(std::iter::repeat_n(1.0 / firm.len().max(1) as f64, firm.len())),
                    }
                }
            }
        }
        ActionGraph {
            n_states: self.n_states,
            n_actions: na,
            off,
            dst,
            firm: self.firm.is_some().then_some((firm_off, firm_dst)),
            weights: self.weights.is_some().then_some(weights),
            costs: self.costs.clone(),
        }
    }

    /// The bytes the graph holds, with its reverse (built by the fair fixpoint: a `(u32, u16)` pair,
    /// 8 bytes, per edge).
    pub fn bytes(&self) -> u64 {
        let weights = self.weights.as_ref().map_or(0, |w| w.len() as u64 * 8)
            + self.costs.as_ref().map_or(0, |c| c.len() as u64 * 8);
        Self::bytes_of(self.off.len(), self.dst.len()).saturating_add(weights)
    }

    fn bytes_of(n_offsets: usize, n_edges: usize) -> u64 {
        (n_offsets as u64)
            .saturating_mul(4)
            .saturating_add((n_edges as u64).saturating_mul(4 + 8))
    }

    #[inline]
    pub fn succ(&self, s: usize, a: usize) -> &[u32] {
        let i = s * self.n_actions + a;
        &self.dst[self.off[i] as usize..self.off[i + 1] as usize]
    }

    /// The successors progress may rely on (all but the `possible` rules'); empty where
    /// [`ActionGraph::succ`] is.
    #[inline]
    pub fn firm(&self, s: usize, a: usize) -> &[u32] {
        match &self.firm {
            None => self.succ(s, a),
            Some((off, dst)) => {
                if self.off[s * self.n_actions + a] == self.off[s * self.n_actions + a + 1] {
                    return &[];
                }
                let i = s * self.n_actions + a;
                &dst[off[i] as usize..off[i + 1] as usize]
            }
        }
    }

    /// The firm successors with their probabilities (`None`: equally likely).
    #[inline]
    pub fn outcomes(&self, s: usize, a: usize) -> Outcomes<'_> {
        let to = self.firm(s, a);
        let p = self.weights.as_ref().map(|w| {
            if to.is_empty() {
                return &w[0..0];
            }
            let i = s * self.n_actions + a;
            let off = match &self.firm {
                None => &self.off,
                Some((off, _)) => off,
            };
            &w[off[i] as usize..off[i + 1] as usize]
        });
        let cost = self.costs.as_ref().map_or(1.0, |c| c[s * self.n_actions + a]);
        Outcomes { to, p, cost }
    }

    /// For every state, the (predecessor, action) pairs that can lead to it, in compressed rows
    /// (one counting pass, one fill: no allocation per state).
    fn reverse(&self) -> Reverse {
        self.reverse_of(|s, a| self.succ(s, a))
    }

    /// [`ActionGraph::reverse`] of the firm successors.
    fn reverse_firm(&self) -> Reverse {
        self.reverse_of(|s, a| self.firm(s, a))
    }

    fn reverse_of<'a>(&'a self, succ: impl Fn(usize, usize) -> &'a [u32]) -> Reverse {
        // From the state count, not the rows: a spec without actions has
        // states but no rows.
        let n = self.n_states;
        let mut off = vec![0u32; n + 1];
        let mut n_edges = 0;
        for s in 0..n {
            for a in 0..self.n_actions {
                for &t in succ(s, a) {
                    off[t as usize + 1] += 1;
                    n_edges += 1;
                }
            }
        }
        for i in 0..n {
            off[i + 1] += off[i];
        }
        let mut fill = off.clone();
        let mut src = vec![(0u32, 0u16); n_edges];
        for s in 0..n {
            for a in 0..self.n_actions {
                for &t in succ(s, a) {
                    let slot = &mut fill[t as usize];
                    src[*slot as usize] = (s as u32, a as u16);
                    *slot += 1;
                }
            }
        }
        Reverse { off, src }
    }
}

/// What [`ActionGraph::with_rows`] does with one (state, action) row.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Row {
    Keep,
    Drop,
    Promote,
}

/// The action graph reversed: per state, the (predecessor, action) pairs.
struct Reverse {
    off: Vec<u32>,
    src: Vec<(u32, u16)>,
}

impl Reverse {
    #[inline]
    fn preds(&self, t: usize) -> &[(u32, u16)] {
        &self.src[self.off[t] as usize..self.off[t + 1] as usize]
    }
}

/// Whether the network must make every path reach the goal (strong) or only
/// keep the goal reachable (fair).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Class {
    Strong,
    Fair,
}

/// The optimal values and actions for one class.
#[derive(Clone)]
pub struct Optimum {
    pub class: Class,
    /// Per valuation: the optimal rank (worst-case steps for strong, the
    /// shortest distance for fair), or INF where no policy of this class
    /// reaches the goal (and for valuations outside the space).
    pub value: Vec<u32>,
    /// Per valuation, a bit per action: the actions that attain the value.
    pub best: Vec<u64>,
    /// For fair: per valuation, a bit per action that keeps every outcome
    /// inside the solvable region. For strong: the actions with a finite
    /// worst case.
    pub safe: Vec<u64>,
    /// For fair: the expected steps to the goal with every outcome equally
    /// likely, under the best policy (the fair objective). Empty for strong.
    pub expected: Vec<f64>,
    /// For fair: how the policy iteration of `expected` ended.
    pub iteration: Option<PolicyIteration>,
}

impl Optimum {
    pub fn solvable(&self, s: usize) -> bool {
        self.value[s] != INF
    }

    /// One-step lookahead: the rank a state has at least when it takes
    /// action `a` and every other state acts optimally.
    pub fn q(&self, g: &ActionGraph, s: usize, a: usize) -> u32 {
        let succ = g.succ(s, a);
        if succ.is_empty() {
            return INF;
        }
        let vals = succ.iter().map(|&t| self.value[t as usize]);
        let v = match self.class {
            Class::Strong => vals.max().unwrap_or(INF),
            Class::Fair => {
                if self.safe[s] >> a & 1 == 0 {
                    return INF;
                }
                vals.min().unwrap_or(INF)
            }
        };
        v.saturating_add(1)
    }
}

/// Minimax worst-case steps, by rounds: a state is solved in round k when
/// one of its actions has all successors solved and the last was solved in
/// round k-1.
pub fn strong(model: &Model, g: &ActionGraph, space: &Bitset, goal: &Bitset) -> Optimum {
    let n = model.n_valuations as usize;
    let na = g.n_actions;
    let rev = g.reverse();
    let mut pending: Vec<u32> = (0..n * na).map(|i| g.off[i + 1] - g.off[i]).collect();
    let value = backward_rounds(n, goal, &mut pending, |t, visit| {
        for &(p, a) in rev.preds(t) {
            visit(p as usize * na + a as usize, p as usize);
        }
    });
    let mut opt = Optimum {
        class: Class::Strong,
        value,
        best: vec![0; n],
        safe: vec![0; n],
        expected: Vec::new(),
        iteration: None,
    };
    for s in space.ones() {
        let s = s as usize;
        for a in 0..na {
            let q = opt.q(g, s, a);
            if q != INF {
                opt.safe[s] |= 1 << a;
                if q == opt.value[s] {
                    opt.best[s] |= 1 << a;
                }
            }
        }
    }
    opt
}

/// Strong-cyclic solutions: the largest region from which some policy keeps
/// the goal reachable, the actions that never leave it, and the shortest
/// distance to the goal with them.
pub fn fair(model: &Model, g: &ActionGraph, space: &Bitset, goal: &Bitset) -> Optimum {
    fair_expected(g, fair_region(model, g, space, goal), goal)
}

/// The strong-cyclic region, its safe actions and shortest distances: [`fair`] without the
/// expected steps (and so without the optimal actions), all that the strong class and the
/// solvable region need.
pub fn fair_region(model: &Model, g: &ActionGraph, space: &Bitset, goal: &Bitset) -> Optimum {
    let n = model.n_valuations as usize;
    let na = g.n_actions;
    let mut region = space.clone();
    let mut safe: Vec<u64> = vec![0; n];
    for s in space.ones() {
        let s = s as usize;
        for a in 0..na {
            if !g.succ(s, a).is_empty() {
                safe[s] |= 1 << a;
            }
        }
    }
    // Progress goes through firm outcomes only; safety (below) through every outcome.
    let rev = g.reverse_firm();
    let mut dist;
    loop {
        // Backward reachability of the goal through safe actions.
        dist = vec![INF; n];
        let mut frontier: Vec<u32> = goal.ones().filter(|&s| region.get(s)).map(|s| s as u32).collect();
        for &s in &frontier {
            dist[s as usize] = 0;
        }
        let mut round = 0;
        while !frontier.is_empty() {
            round += 1;
            let mut next = Vec::new();
            for &t in &frontier {
                for &(p, a) in rev.preds(t as usize) {
                    let p = p as usize;
                    if dist[p] == INF && region.get(p as u64) && safe[p] >> a & 1 == 1 {
                        dist[p] = round;
                        next.push(p as u32);
                    }
                }
            }
            next.sort_unstable();
            frontier = next;
        }
        let mut changed = false;
        for s in region.clone().ones() {
            if dist[s as usize] == INF {
                region.clear(s);
                changed = true;
            }
        }
        // Actions with an outcome outside the region are no longer safe.
        for s in region.ones() {
            let s = s as usize;
            for a in 0..na {
                if safe[s] >> a & 1 == 1 && g.succ(s, a).iter().any(|&t| !region.get(u64::from(t))) {
                    safe[s] &= !(1 << a);
                    changed = true;
                }
            }
        }
        if !changed {
            break;
        }
    }
    // The steps objective for fair networks: the expected number of steps
    // when every outcome of an action is equally likely (a stochastic
    // shortest path), by policy iteration over the region.
    Optimum {
        class: Class::Fair,
        value: dist,
        best: vec![0; n],
        safe,
        expected: Vec::new(),
        iteration: None,
    }
}

/// [`fair_region`]'s optimum completed with the expected steps (policy iteration) and the actions
/// that attain them.
pub fn fair_expected(g: &ActionGraph, opt: Optimum, goal: &Bitset) -> Optimum {
    let Optimum { value: dist, safe, .. } = opt;
    let n = dist.len();
    let na = g.n_actions;
    let mut region = Bitset::new(n as u64);
    for (s, &d) in dist.iter().enumerate() {
        if d != INF {
            region.set(s as u64);
        }
    }
    let (expected, iteration) = expected_steps(g, &region, goal, &safe, &dist);
    let mut best = vec![0u64; n];
    for s in region.ones() {
        let s = s as usize;
        if goal.get(s as u64) {
            continue;
        }
        for a in 0..na {
            if safe[s] >> a & 1 == 1 {
                let q = q_expected(g, &expected, s, a);
                if (q - expected[s]).abs() <= 1e-7 * expected[s].max(1.0) {
                    best[s] |= 1 << a;
                }
            }
        }
    }
    Optimum {
        class: Class::Fair,
        value: dist,
        best,
        safe,
        expected,
        iteration: Some(iteration),
    }
}

/// One more than the mean over the firm outcomes: a `possible` outcome is taken to have no
/// probability worth counting.
fn q_expected(g: &ActionGraph, v: &[f64], s: usize, a: usize) -> f64 {
    let out = g.outcomes(s, a);
    out.cost + out.mean(v)
}

/// Rounds of policy iteration at most. Default 1 000 (a round is one exact solve and one
/// improvement; the rover needs a handful).
pub const MAX_POLICY_ROUNDS: u32 = 1000;

/// How the policy iteration of the fair expected steps ended: the rounds it took, whether it
/// stopped because no state could improve (`converged`) or by [`MAX_POLICY_ROUNDS`], and how the
/// last exact solve went.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct PolicyIteration {
    pub rounds: u32,
    /// No state's action could be improved: the values are the optimum.
    pub stable: bool,
    pub solve: expected::Solve,
}

impl PolicyIteration {
    /// Stable, and the last solve exact or converged.
    pub fn converged(&self) -> bool {
        self.stable && self.solve.converged()
    }
}

/// Policy iteration for the stochastic shortest path over the region: start from a proper policy
/// (an action that can get closer to the goal, by the distances of the fair fixpoint), solve its
/// expected steps exactly, switch every state to a strictly better action, until none is better.
/// Each policy is proper (it reaches the goal with probability 1), so each solve is finite.
fn expected_steps(
    g: &ActionGraph,
    region: &Bitset,
    goal: &Bitset,
    safe: &[u64],
    dist: &[u32],
) -> (Vec<f64>, PolicyIteration) {
    let n = safe.len();
    let states: Vec<usize> = region
        .ones()
        .map(|s| s as usize)
        .filter(|&s| !goal.get(s as u64))
        .collect();
    let mut policy = vec![0u16; n];
    for &s in &states {
        let closer = (0..g.n_actions)
            .find(|&a| safe[s] >> a & 1 == 1 && g.firm(s, a).iter().any(|&t| dist[t as usize] < dist[s]));
        policy[s] = closer.unwrap_or(0) as u16;
    }
    let mut v = vec![f64::INFINITY; n];
    let mut report = PolicyIteration {
        rounds: 0,
        stable: false,
        solve: expected::Solve::default(),
    };
    while report.rounds < MAX_POLICY_ROUNDS {
        report.rounds += 1;
        for s in region.ones() {
            v[s as usize] = 0.0;
        }
        report.solve = expected::solve(&states, |s| g.outcomes(s, policy[s] as usize), &mut v);
        let mut changed = false;
        for &s in &states {
            let current = q_expected(g, &v, s, policy[s] as usize);
            let mut best = (current, policy[s]);
            for a in 0..g.n_actions {
                if safe[s] >> a & 1 == 1 {
                    let q = q_expected(g, &v, s, a);
                    if q < best.0 {
                        best = (q, a as u16);
                    }
                }
            }
            // Only a clear improvement switches: rounding must not make two equal actions trade
            // places forever.
            if best.0 < current - 1e-9 * current.max(1.0) {
                policy[s] = best.1;
                changed = true;
            }
        }
        if !changed {
            report.stable = true;
            break;
        }
    }
    (v, report)
}

/// A lower bound on the worst-case steps of every completion of a partly fixed policy: the minimax
/// optimum when the fixed states must take their action and the others may take any. Each state's
/// worst case under a completion is at least this (the optimum of the restricted game is attained
/// by one policy in every state at once), so the sum bounds the strong objective of any
/// completion; `None` when some state of `live` cannot reach the goal at all.
pub struct PartialStrong<'g> {
    g: &'g ActionGraph,
    rev: Reverse,
    goal: Bitset,
    live: Bitset,
}

/// In [`PartialStrong::bound`]: a state whose action is not fixed.
pub const UNFIXED: u16 = u16::MAX;

impl<'g> PartialStrong<'g> {
    pub fn new(g: &'g ActionGraph, goal: &Bitset, live: &Bitset) -> PartialStrong<'g> {
        PartialStrong {
            g,
            rev: g.reverse(),
            goal: goal.clone(),
            live: live.clone(),
        }
    }

    /// `fixed[s]`: the action state `s` takes, or [`UNFIXED`].
    pub fn bound(&self, fixed: &[u16]) -> Option<f64> {
        let (g, na) = (self.g, self.g.n_actions);
        let allowed = |s: usize, a: usize| fixed[s] == UNFIXED || fixed[s] as usize == a;
        let mut pending: Vec<u32> = (0..g.n_states * na)
            .map(|i| {
                let (s, a) = (i / na, i % na);
                if self.live.get(s as u64) && allowed(s, a) {
                    g.off[i + 1] - g.off[i]
                } else {
                    0
                }
            })
            .collect();
        let rank = backward_rounds(g.n_states, &self.goal, &mut pending, |t, visit| {
            for &(p, a) in self.rev.preds(t) {
                let (p, a) = (p as usize, a as usize);
                if self.live.get(p as u64) && allowed(p, a) {
                    visit(p * na + a, p);
                }
            }
        });
        let mut sum = 0.0;
        for s in self.live.ones() {
            let r = rank[s as usize];
            if r == INF {
                return None;
            }
            sum += f64::from(r);
        }
        Some(sum)
    }
}

/// The one backward-rounds walk of the strong fixpoints: a state gets rank
/// k when the last unranked successor of one of its choices got rank k-1.
/// `preds(t, visit)` calls `visit(choice, state)` for every choice (a
/// state's action, or its one fixed action) that has `t` among its
/// successors; `pending[choice]` counts that choice's unranked successors.
/// Goals have rank 0; states never ranked keep [`INF`].
fn backward_rounds(
    n: usize,
    goal: &Bitset,
    pending: &mut [u32],
    preds: impl Fn(usize, &mut dyn FnMut(usize, usize)),
) -> Vec<u32> {
    let mut rank = vec![INF; n];
    let mut frontier: Vec<u32> = goal.ones().map(|s| s as u32).collect();
    for &s in &frontier {
        rank[s as usize] = 0;
    }
    let mut round = 0;
    while !frontier.is_empty() {
        round += 1;
        let mut next = Vec::new();
        for &t in &frontier {
            preds(t as usize, &mut |choice, p| {
                pending[choice] -= 1;
                if pending[choice] == 0 && rank[p] == INF {
                    rank[p] = round;
                    next.push(p as u32);
                }
            });
        }
        next.sort_unstable();
        frontier = next;
    }
    rank
}

/// The steps objective a fixed policy achieves (`action[s]` for every
/// non-goal state of `live`), or `None` when the policy is not of the
/// class: strong needs every path to reach the goal, fair needs the goal
/// to stay reachable. This is the compiler's own evaluation; the emitted
/// network is checked again by the independent verifier.
pub fn evaluate(g: &ActionGraph, class: Class, action: &[u16], live: &Bitset, goal: &Bitset) -> Option<f64> {
    let n = action.len();
    let succ = |s: usize| g.succ(s, action[s] as usize);
    let mut rev: Vec<Vec<u32>> = vec![Vec::new(); n];
    for s in live.ones() {
        let s = s as usize;
        if succ(s).is_empty() {
            return None;
        }
        for &t in succ(s) {
            rev[t as usize].push(s as u32);
        }
    }
    match class {
        Class::Strong => {
            let mut pending: Vec<u32> = (0..n)
                .map(|s| if live.get(s as u64) { succ(s).len() as u32 } else { 0 })
                .collect();
            let rank = backward_rounds(n, goal, &mut pending, |t, visit| {
                for &p in &rev[t] {
                    visit(p as usize, p as usize);
                }
            });
            let mut sum = 0.0;
            for s in live.ones() {
                let r = rank[s as usize];
                if r == INF {
                    return None;
                }
                sum += f64::from(r);
            }
            Some(sum)
        }
        Class::Fair => {
            // Progress through firm outcomes only.
            let firm = |s: usize| g.firm(s, action[s] as usize);
            let mut firm_rev: Vec<Vec<u32>> = vec![Vec::new(); n];
            for s in live.ones() {
                for &t in firm(s as usize) {
                    firm_rev[t as usize].push(s as u32);
                }
            }
            let mut reach = goal.clone();
            let mut frontier: Vec<u32> = goal.ones().map(|s| s as u32).collect();
            while let Some(t) = frontier.pop() {
                for &p in &firm_rev[t as usize] {
                    if !reach.get(u64::from(p)) {
                        reach.set(u64::from(p));
                        frontier.push(p);
                    }
                }
            }
            if !live.is_subset_of(&reach) {
                return None;
            }
            let states: Vec<usize> = live.ones().map(|s| s as usize).collect();
            let mut e = vec![0.0f64; n];
            expected::solve(&states, |s| g.outcomes(s, action[s] as usize), &mut e);
            Some(states.iter().map(|&s| e[s]).sum())
        }
    }
}

/// One-step lower bounds for every action and state, and the optimum as
/// floats: the inputs of the search's second phase.
pub fn lookahead(g: &ActionGraph, opt: &Optimum) -> (Vec<Vec<f64>>, Vec<f64>) {
    let n = opt.value.len();
    let v: Vec<f64> = match opt.class {
        Class::Strong => opt
            .value
            .iter()
            .map(|&x| if x == INF { f64::INFINITY } else { f64::from(x) })
            .collect(),
        Class::Fair => opt.expected.clone(),
    };
    let qa = (0..g.n_actions)
        .map(|a| {
            (0..n)
                .map(|s| {
                    if g.succ(s, a).is_empty() {
                        return f64::INFINITY;
                    }
                    match opt.class {
                        Class::Strong => {
                            let q = opt.q(g, s, a);
                            if q == INF {
                                f64::INFINITY
                            } else {
                                f64::from(q)
                            }
                        }
                        Class::Fair => {
                            if opt.safe[s] >> a & 1 == 0 {
                                f64::INFINITY
                            } else {
                                q_expected(g, &v, s, a)
                            }
                        }
                    }
                })
                .collect()
        })
        .collect();
    (qa, v)
}

#[cfg(test)]
mod weight_tests {
    use super::*;

    /// Two rules in one state: a rated one (1 of 4, two outcomes) and an unrated one (one outcome,
    /// shared with the first). The unrated rule gets what the rate leaves (3/4); the shared
    /// outcome sums both parts.
    #[test]
    fn rates_split_over_outcomes_and_unrated_rules_share_the_rest() {
        let to = [3, 7];
        let rules = [(Some(0.25), 2), (None, 1)];
        let parts = [(3, 0), (7, 0), (7, 1)];
        let mut w = Vec::new();
        outcome_weights(&to, &rules, &parts, &mut w);
        assert!((w[0] - 0.125).abs() < 1e-12 && (w[1] - 0.875).abs() < 1e-12, "{w:?}");
        // Without rates the outcomes are equally likely, as without the feature.
        let mut u = Vec::new();
        outcome_weights(&to, &[(None, 2)], &[(3, 0), (7, 0)], &mut u);
        assert_eq!(u, vec![0.5, 0.5]);
    }

    /// Rated rules summing to 1 leave an unrated rule nothing: its outcome keeps the floor share,
    /// so it stays possible (and the expected steps finite where the policy is proper).
    #[test]
    fn an_outcome_the_rates_leave_nothing_keeps_the_floor() {
        let to = [1, 2];
        let rules = [(Some(1.0), 1), (None, 1)];
        let mut w = Vec::new();
        outcome_weights(&to, &rules, &[(1, 0), (2, 1)], &mut w);
        assert!(w[1] > 0.0 && w[1] < 2.0 * MIN_OUTCOME_SHARE, "{w:?}");
        assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    }

    /// The cost is the probability-weighted mean of the outcomes' ticks; outcomes of rules without
    /// ticks cost the mean of the rules with them; no ticks at all cost 1 step.
    #[test]
    fn ticks_give_the_expected_cost() {
        let to = [1, 2];
        let p = [0.25, 0.75];
        let parts = [(1, 0), (2, 1)];
        assert_eq!(outcome_cost(&to, Some(&p), &[Some(8.0), Some(4.0)], &parts), 5.0);
        assert_eq!(outcome_cost(&to, None, &[Some(8.0), None], &parts), 8.0);
        assert_eq!(outcome_cost(&to, Some(&p), &[None, None], &parts), 1.0);
    }
}
