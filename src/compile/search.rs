//! Phase B of the compiler: the search for the smallest network that
//! realises an optimal policy, by depth-first branch and bound over
//! decision lists (the priority order, highest first).
//!
//! A node is a prefix of the list and the set `u` of non-goal states no
//! behaviour of the prefix is active in. A child appends a candidate that
//! is active somewhere in `u` and *pure* there: every state it decides gets
//! an optimal action (so the policy is optimal wherever it is decided).
//!
//! Pruning, each rule exact for the objective (behaviours, then literals):
//! - dominance: a child whose decided set is contained in another child's,
//!   with no fewer literals, is skipped (the other child leaves less to do);
//! - bound: the behaviours still needed are at least the minimum cover of
//!   `u` by the candidates' correct sets; its linear relaxation (clarabel)
//!   and a counting bound give lower bounds.

use super::bound::Cover;
use super::candidates::Candidate;
use crate::bitset::Bitset;
use good_lp::{variable, Expression, ProblemVariables, Solution, SolverModel, Variable};
use std::collections::HashMap;
use std::time::{Duration, Instant};

/// The default node budget of the first phase: 200 000.
pub const DEFAULT_MAX_NODES: u64 = 200_000;
/// The default node budget of the second phase: 20 000.
pub const DEFAULT_MAX_SECOND_PHASE_NODES: u64 = 20_000;

/// Search budgets; each has a default and a range.
#[derive(Clone, Debug)]
pub struct SearchOptions {
    /// Use the covering bounds (counting and LP). Default on; off with
    /// `--no-bound` to show what they prune (same optimum, more nodes).
    pub use_bound: bool,
    /// Stop after this many nodes ([`SearchStop`] says so). Default
    /// [`DEFAULT_MAX_NODES`] (200 000); range 1 to any.
    pub max_nodes: u64,
    /// Stop after this long. Default: none.
    pub time_limit: Option<Duration>,
    /// The longest network considered. Default 64; range 1 to 64.
    pub max_behaviours: usize,
    /// Node budget of the second phase (networks with more steps than the
    /// optimum, searched only when no network of the space realises an
    /// optimal policy), whose nodes cost far more. Default
    /// [`DEFAULT_MAX_SECOND_PHASE_NODES`] (20 000); range 1 to any.
    pub max_second_phase_nodes: u64,
}

impl Default for SearchOptions {
    fn default() -> Self {
        SearchOptions {
            use_bound: true,
            max_nodes: DEFAULT_MAX_NODES,
            time_limit: None,
            max_behaviours: 64,
            max_second_phase_nodes: DEFAULT_MAX_SECOND_PHASE_NODES,
        }
    }
}

#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct SearchStats {
    pub nodes: u64,
    pub pruned_by_bound: u64,
    pub pruned_by_dominance: u64,
    pub lp_solves: u64,
    pub incumbents: u64,
    /// Nodes of the second phase (zero when the first found a network).
    pub second_phase_nodes: u64,
}

pub use super::budget::SearchStop;

/// The search's answer.
#[derive(Clone, Debug)]
pub enum Found {
    /// The best list, proven optimal.
    Optimal(Vec<usize>),
    /// The search space holds no list (proven).
    None,
    /// A limit stopped the search: the best list found (if any) and the
    /// lower bound on (behaviours, literals) proven at the root.
    Stopped {
        best: Option<Vec<usize>>,
        lower_bound: usize,
        reason: SearchStop,
    },
}

/// (behaviours, literals): smaller is better.
pub type Cost = (usize, usize);

pub fn cost(cands: &[Candidate], list: &[usize]) -> Cost {
    (list.len(), list.iter().map(|&b| cands[b].n_literals()).sum())
}

struct Search<'a> {
    cands: &'a [Candidate],
    corr: &'a [Bitset],
    opts: &'a SearchOptions,
    start: Instant,
    stats: SearchStats,
    best: Option<(Cost, Vec<usize>)>,
    stopped: Option<SearchStop>,
    /// Undecided sets seen before, with the cheapest prefix that reached
    /// them: a later prefix that costs no less cannot do better from there.
    seen: HashMap<Vec<u64>, Cost>,
    lp_memo: HashMap<Vec<u64>, Option<usize>>,
}

/// Finds the list of fewest behaviours (then literals) that decides every
/// state of `u` correctly, `corr[b]` being where candidate `b` is correct.
pub fn search(cands: &[Candidate], corr: &[Bitset], u: &Bitset, opts: &SearchOptions) -> (Found, SearchStats, usize) {
    let mut s = Search {
        cands,
        corr,
        opts,
        start: Instant::now(),
        stats: SearchStats::default(),
        best: None,
        stopped: None,
        seen: HashMap::new(),
        lp_memo: HashMap::new(),
    };
    let root_lb = s.lower_bound(u).unwrap_or(usize::MAX);
    if root_lb == usize::MAX {
        return (Found::None, s.stats, 0);
    }
    let mut prefix = Vec::new();
    s.dfs(u, &mut prefix, 0);
    let found = match (s.stopped.clone(), s.best) {
        (None, Some((_, list))) => Found::Optimal(list),
        (None, None) => Found::None,
        (Some(reason), best) => Found::Stopped {
            best: best.map(|b| b.1),
            lower_bound: root_lb,
            reason,
        },
    };
    (found, s.stats, root_lb)
}

impl Search<'_> {
    /// A lower bound on the behaviours needed to decide all of `u`; `None`
    /// when some state is correct for no candidate (no completion exists).
    fn lower_bound(&mut self, u: &Bitset) -> Option<usize> {
        if u.is_empty() {
            return Some(0);
        }
        let mut max_cover = 0;
        let mut covered = Bitset::new(u.len());
        for c in self.corr {
            let mut x = c.clone();
            x.and_with(u);
            max_cover = max_cover.max(x.count());
            covered.or_with(&x);
        }
        if !u.is_subset_of(&covered) {
            return None;
        }
        if !self.opts.use_bound {
            return Some(1);
        }
        Some(u.count().div_ceil(max_cover.max(1)) as usize)
    }

    fn lp_bound(&mut self, u: &Bitset) -> Option<usize> {
        if let Some(&v) = self.lp_memo.get(u.words()) {
            return v;
        }
        let v = self.lp_solve(u);
        self.lp_memo.insert(u.words().to_vec(), v);
        v
    }

    fn lp_solve(&mut self, u: &Bitset) -> Option<usize> {
        let sets: Vec<&Bitset> = self.corr.iter().collect();
        let cover = Cover::new(u, &sets)?;
        if cover.size() > 400_000 {
            return None;
        }
        self.stats.lp_solves += 1;
        cover.lp_bound()
    }

    fn out_of_budget(&mut self) -> bool {
        if self.stopped.is_some() {
            return true;
        }
        if self.stats.nodes >= self.opts.max_nodes {
            self.stopped = Some(SearchStop::NodeLimit);
        } else if self.opts.time_limit.is_some_and(|l| self.start.elapsed() > l) {
            self.stopped = Some(SearchStop::TimeLimit);
        }
        self.stopped.is_some()
    }

    fn dfs(&mut self, u: &Bitset, prefix: &mut Vec<usize>, lits: usize) {
        if u.is_empty() {
            let c = (prefix.len(), lits);
            if self.best.as_ref().is_none_or(|(b, _)| c < *b) {
                self.stats.incumbents += 1;
                self.best = Some((c, prefix.clone()));
            }
            return;
        }
        if self.out_of_budget() {
            return;
        }
        self.stats.nodes += 1;
        if prefix.len() >= self.opts.max_behaviours {
            return;
        }
        let here = (prefix.len(), lits);
        match self.seen.get_mut(u.words()) {
            Some(c) if *c <= here => {
                self.stats.pruned_by_dominance += 1;
                return;
            }
            Some(c) => *c = here,
            None => {
                self.seen.insert(u.words().to_vec(), here);
            }
        }
        let Some(mut lb) = self.lower_bound(u) else {
            return;
        };
        let beats = |best: &Option<(Cost, Vec<usize>)>, lb: usize| {
            best.as_ref().is_none_or(|(b, _)| (prefix.len() + lb, lits) < *b)
        };
        if !beats(&self.best, lb) {
            self.stats.pruned_by_bound += 1;
            return;
        }
        // The LP is worth solving only when the counting bound is one short.
        if self.opts.use_bound && self.best.is_some() && !beats(&self.best, lb + 1) {
            if let Some(lp) = self.lp_bound(u) {
                lb = lb.max(lp);
                if !beats(&self.best, lb) {
                    self.stats.pruned_by_bound += 1;
                    return;
                }
            }
        }
        // Children: pure candidates that decide something.
        let mut children: Vec<(usize, Bitset, u64)> = Vec::new();
        for (b, c) in self.cands.iter().enumerate() {
            let mut d = c.active.clone();
            d.and_with(u);
            if d.is_empty() || !d.is_subset_of(&self.corr[b]) {
                continue;
            }
            let n = d.count();
            children.push((b, d, n));
        }
        children.sort_by(|x, y| {
            y.2.cmp(&x.2)
                .then(self.cands[x.0].n_literals().cmp(&self.cands[y.0].n_literals()))
                .then(x.0.cmp(&y.0))
        });
        let mut kept: Vec<(usize, Bitset)> = Vec::new();
        for (b, d, _) in children {
            let lb_lits = self.cands[b].n_literals();
            if kept
                .iter()
                .any(|(k, dk)| d.is_subset_of(dk) && self.cands[*k].n_literals() <= lb_lits)
            {
                self.stats.pruned_by_dominance += 1;
                continue;
            }
            kept.push((b, d));
        }
        for (b, d) in kept {
            let mut rest = u.clone();
            rest.and_not_with(&d);
            prefix.push(b);
            self.dfs(&rest, prefix, lits + self.cands[b].n_literals());
            prefix.pop();
            if self.stopped.is_some() {
                return;
            }
        }
    }
}

/// The same problem as one integer program (microlp), for cross-checking
/// the search on small instances: x[b][k] puts candidate b at position k,
/// y[s][k] decides state s at position k. Returns the optimal cost.
pub fn ilp_optimum(cands: &[Candidate], corr: &[Bitset], u: &Bitset, max_len: usize) -> Option<Cost> {
    let useful: Vec<usize> = (0..cands.len()).filter(|&b| cands[b].active.intersects(u)).collect();
    let states: Vec<u64> = u.ones().collect();
    if states.is_empty() {
        return Some((0, 0));
    }
    let weight = 1000.0;
    let mut vars = ProblemVariables::new();
    let x: Vec<Vec<Variable>> = useful
        .iter()
        .map(|_| (0..max_len).map(|_| vars.add(variable().binary())).collect())
        .collect();
    let y: Vec<Vec<Variable>> = states
        .iter()
        .map(|_| (0..max_len).map(|_| vars.add(variable().binary())).collect())
        .collect();
    let objective: Expression = useful
        .iter()
        .enumerate()
        .flat_map(|(i, &b)| {
            let w = weight + cands[b].n_literals() as f64;
            x[i].iter().map(move |&v| w * v)
        })
        .sum();
    let mut model = vars.minimise(objective.clone()).using(good_lp::microlp);
    for k in 0..max_len {
        let e: Expression = x.iter().map(|xb| xb[k]).sum();
        model = model.with(e.leq(1.0));
    }
    for (si, &s) in states.iter().enumerate() {
        let e: Expression = y[si].iter().copied().sum();
        model = model.with(e.eq(1.0));
        for (k, &yk) in y[si].iter().enumerate() {
            let cover: Expression = useful
                .iter()
                .enumerate()
                .filter(|(_, &b)| corr[b].get(s))
                .map(|(i, _)| x[i][k])
                .sum();
            model = model.with((cover - yk).geq(0.0));
        }
    }
    for (i, &b) in useful.iter().enumerate() {
        for (si, &s) in states.iter().enumerate() {
            if !cands[b].active.get(s) {
                continue;
            }
            let correct = corr[b].get(s);
            for (k, &xk) in x[i].iter().enumerate() {
                let upto = if correct { k + 1 } else { k };
                let decided: Expression = y[si][..upto].iter().copied().sum();
                model = model.with((decided - xk).geq(0.0));
            }
        }
    }
    let sol = model.solve().ok()?;
    let total = sol.eval(&objective).round() as usize;
    Some((total / weight as usize, total % weight as usize))
}

/// The second phase, for when no list of the space realises an optimal
/// policy: the best list by (steps, behaviours, literals) among all lists
/// whose decisions respect progress. `qa[a][s]` is the one-step lower bound
/// of taking action `a` in `s` (infinite where it cannot work), `v[s]` the
/// Bellman optimum, and `evaluate` the steps a complete list achieves (or
/// `None` when its verdict is not of the class being compiled).
pub struct General<'a> {
    pub cands: &'a [Candidate],
    pub progress: &'a [Bitset],
    pub qa: &'a [Vec<f64>],
    pub v: &'a [f64],
    pub evaluate: &'a dyn Fn(&[usize]) -> Option<f64>,
}

pub type GeneralCost = (f64, usize, usize);

fn general_better(a: &GeneralCost, b: &GeneralCost) -> bool {
    if (a.0 - b.0).abs() > 1e-9 {
        return a.0 < b.0;
    }
    (a.1, a.2) < (b.1, b.2)
}

pub fn search_general(
    g: &General,
    u: &Bitset,
    opts: &SearchOptions,
    stats: &mut SearchStats,
) -> (Option<(GeneralCost, Vec<usize>)>, Option<SearchStop>) {
    search_general_from(g, u, opts, stats, None)
}

/// [`search_general`] starting from a known list and its cost (say, the relaxed search's): the
/// bound prunes against it from the first node, and the result is never worse.
pub fn search_general_from(
    g: &General,
    u: &Bitset,
    opts: &SearchOptions,
    stats: &mut SearchStats,
    incumbent: Option<(GeneralCost, Vec<usize>)>,
) -> (Option<(GeneralCost, Vec<usize>)>, Option<SearchStop>) {
    let start = Instant::now();
    let mut best: Option<(GeneralCost, Vec<usize>)> = incumbent;
    let mut stop = None;
    let base: f64 = u.ones().map(|s| g.v[s as usize]).sum();
    let mut prefix = Vec::new();
    general_dfs(g, u, &mut prefix, 0, base, opts, stats, &start, &mut best, &mut stop);
    (best, stop)
}

#[allow(clippy::too_many_arguments)]
fn general_dfs(
    g: &General,
    u: &Bitset,
    prefix: &mut Vec<usize>,
    lits: usize,
    lb_steps: f64,
    opts: &SearchOptions,
    stats: &mut SearchStats,
    start: &Instant,
    best: &mut Option<(GeneralCost, Vec<usize>)>,
    stop: &mut Option<SearchStop>,
) {
    if stop.is_some() {
        return;
    }
    if u.is_empty() {
        // A complete list costs an evaluation: count it against the budget.
        stats.second_phase_nodes += 1;
        if let Some(steps) = (g.evaluate)(prefix) {
            let c = (steps, prefix.len(), lits);
            if best.as_ref().is_none_or(|(b, _)| general_better(&c, b)) {
                stats.incumbents += 1;
                *best = Some((c, prefix.clone()));
            }
        }
        return;
    }
    if stats.second_phase_nodes >= opts.max_second_phase_nodes.min(opts.max_nodes) {
        *stop = Some(SearchStop::NodeLimit);
        return;
    }
    if opts.time_limit.is_some_and(|l| start.elapsed() > l) {
        *stop = Some(SearchStop::TimeLimit);
        return;
    }
    stats.second_phase_nodes += 1;
    if prefix.len() >= opts.max_behaviours {
        return;
    }
    // The bound: steps can only grow from the one-step lower bounds, and at
    // least one more behaviour is needed.
    let bound = (lb_steps, prefix.len() + 1, lits);
    if best.as_ref().is_some_and(|(b, _)| !general_better(&bound, b)) {
        stats.pruned_by_bound += 1;
        return;
    }
    let mut children: Vec<(usize, Bitset, f64)> = Vec::new();
    for (b, c) in g.cands.iter().enumerate() {
        let mut d = c.active.clone();
        d.and_with(u);
        if d.is_empty() || !d.is_subset_of(&g.progress[b]) {
            continue;
        }
        let a = c.variant.action.idx();
        let mut delta = 0.0;
        let mut finite = true;
        for s in d.ones() {
            let q = g.qa[a][s as usize];
            if !q.is_finite() {
                finite = false;
                break;
            }
            delta += q - g.v[s as usize];
        }
        if finite {
            children.push((b, d, delta));
        }
    }
    // Cheapest per decided state first, then the widest: a behaviour that
    // decides many states at little extra cost leads to a complete list
    // (an incumbent for the bound) in few levels.
    let per_state = |c: &(usize, Bitset, f64)| c.2 / c.1.count() as f64;
    children.sort_by(|x, y| {
        per_state(x)
            .partial_cmp(&per_state(y))
            .unwrap_or(std::cmp::Ordering::Equal)
            .then(y.1.count().cmp(&x.1.count()))
            .then(x.0.cmp(&y.0))
    });
    for (b, d, delta) in children {
        let mut rest = u.clone();
        rest.and_not_with(&d);
        prefix.push(b);
        general_dfs(
            g,
            &rest,
            prefix,
            lits + g.cands[b].n_literals(),
            lb_steps + delta,
            opts,
            stats,
            start,
            best,
            stop,
        );
        prefix.pop();
        if stop.is_some() {
            return;
        }
    }
}
