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
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Live counters of the running search, for a progress display (`ranc compile` on a terminal).
/// The search only writes them (relaxed stores, once per node), so what it finds does not depend
/// on whether anyone reads them.
#[derive(Debug, Default)]
pub struct SearchProgress {
    /// Nodes of the search running now (each search of a compile starts from 0).
    pub nodes: AtomicU64,
    /// Second-phase nodes of the search running now.
    pub second_phase_nodes: AtomicU64,
    /// Behaviours of the best list the running search has found (0: none yet).
    pub best_behaviours: AtomicU64,
}

/// The default node budget of the first phase: 200 000.
pub const DEFAULT_MAX_NODES: u64 = 200_000;
/// The default stall budget of the first phase: 20 000 nodes in a row without a better list.
pub const DEFAULT_MAX_STALL_NODES: u64 = 20_000;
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
    /// Stop after this many nodes in a row that found no better list, counted from the last list
    /// found ([`SearchStop::StallLimit`]; before the first list only `max_nodes` counts, since
    /// a class search that stops without a list fails).
    /// A search whose bound cannot close the gap to its incumbent (a learned spec: 12 behaviours
    /// proven at the root, 48 found) otherwise spends its whole node budget after its last
    /// improvement. Default [`DEFAULT_MAX_STALL_NODES`] (20 000); range 1 to any.
    pub max_stall_nodes: u64,
    /// Stop after this long. Default: none.
    pub time_limit: Option<Duration>,
    /// The longest network considered. Default 64; range 1 to 64.
    pub max_behaviours: usize,
    /// Node budget of the second phase (networks with more steps than the
    /// optimum, searched only when no network of the space realises an
    /// optimal policy), whose nodes cost far more. Default
    /// [`DEFAULT_MAX_SECOND_PHASE_NODES`] (20 000); range 1 to any.
    pub max_second_phase_nodes: u64,
    /// Where to report progress. Default none.
    pub progress: Option<Arc<SearchProgress>>,
}

impl Default for SearchOptions {
    fn default() -> Self {
        SearchOptions {
            use_bound: true,
            max_nodes: DEFAULT_MAX_NODES,
            max_stall_nodes: DEFAULT_MAX_STALL_NODES,
            time_limit: None,
            max_behaviours: 64,
            max_second_phase_nodes: DEFAULT_MAX_SECOND_PHASE_NODES,
            progress: None,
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
    /// The first phase's node count when it found its last incumbent (0: none found).
    pub last_incumbent_node: u64,
    /// Nodes of the second phase (zero when the first found a network).
    pub second_phase_nodes: u64,
    /// Candidates the first phase searched: correct somewhere, one of each group that acts alike.
    pub distinct_candidates: u64,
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
    /// The root's lower bound with no literals: an incumbent this cheap is proven optimal, and the
    /// search ends there.
    floor: Cost,
    /// The root's undecided states, those the fewest candidates are correct in first: the packing
    /// bound's third order (empty above [`MAX_DEGREE_ORDER_STATES`]).
    by_degree: Vec<u64>,
    /// Undecided sets seen before, with the cheapest prefix that reached them: a later prefix
    /// that costs no less cannot do better from there.
    seen: HashMap<Vec<u64>, Cost>,
    lp_memo: HashMap<Vec<u64>, Option<usize>>,
}

/// What one pass over a candidate's words tells about it at a node.
#[derive(Clone, Copy)]
struct Probe {
    /// States of `u` it may decide.
    n_correct: u64,
    /// Correct wherever it is active in `u` (so it decides `n_correct` states there).
    pure: bool,
}

/// The candidate's correct states in `u` counted and ORed into `covered`, and whether it is pure;
/// the active set is read only until a state it is active but not correct in shows up (the
/// correct set is part of the active set).
#[inline]
fn probe(active: &Bitset, corr: &Bitset, u: &Bitset, nonzero: &[u32], covered: &mut [u64]) -> Probe {
    let mut n_correct = 0u64;
    let (aw, cw, uw) = (active.words(), corr.words(), u.words());
    for &i in nonzero {
        let i = i as usize;
        let c = cw[i] & uw[i];
        n_correct += u64::from(c.count_ones());
        covered[i] |= c;
    }
    let pure = nonzero.iter().all(|&i| {
        let i = i as usize;
        aw[i] & !cw[i] & uw[i] == 0
    });
    Probe { n_correct, pure }
}

/// The indices of the words of `u` that are not zero: deep in the search most are, and every pass
/// over a candidate skips them.
fn nonzero_words(u: &Bitset) -> Vec<u32> {
    u.words()
        .iter()
        .enumerate()
        .filter(|(_, &w)| w != 0)
        .map(|(i, _)| i as u32)
        .collect()
}

/// Whether `x ∩ u` is contained in `y`, without building the intersection.
#[inline]
fn subset_within(x: &Bitset, y: &Bitset, u: &Bitset) -> bool {
    x.words()
        .iter()
        .zip(y.words())
        .zip(u.words())
        .all(|((x, y), w)| x & w & !y == 0)
}

/// The candidates correct somewhere in `u`, and of those that act alike there (the same active
/// and the same correct states, and with `by_action` the same action) only the first with the
/// fewest literals: the others can at best tie with it, and the search would try it first anyway
/// (children are ordered by states decided, then literals, then index). The first phase's search
/// only asks where a candidate decides; the second phase's also asks what it does there.
fn distinct_candidates(cands: &[Candidate], corr: &[Bitset], u: &Bitset, by_action: bool) -> Vec<u32> {
    let mix = |h: u64, w: u64| (h ^ w).wrapping_mul(0x9E37_79B9_7F4A_7C15).rotate_left(29);
    let alike = |b: usize, c: usize| {
        let same = |x: &Bitset, y: &Bitset| {
            x.words()
                .iter()
                .zip(y.words())
                .zip(u.words())
                .all(|((x, y), w)| x & w == y & w)
        };
        same(&cands[b].active, &cands[c].active)
            && same(&corr[b], &corr[c])
            && (!by_action || cands[b].variant.action == cands[c].variant.action)
    };
    // Buckets by a hash of the two sets, checked exactly within a bucket.
    let mut buckets: HashMap<u64, Vec<u32>> = HashMap::new();
    let mut order: Vec<u64> = Vec::new();
    for b in 0..cands.len() {
        if !corr[b].intersects(u) {
            continue;
        }
        let mut h = if by_action {
            mix(0, u64::from(cands[b].variant.action.0) + 1)
        } else {
            0
        };
        for ((a, c), w) in cands[b].active.words().iter().zip(corr[b].words()).zip(u.words()) {
            h = mix(mix(h, a & w), c & w);
        }
        let bucket = buckets.entry(h).or_insert_with(|| {
            order.push(h);
            Vec::new()
        });
        match bucket.iter_mut().find(|k| alike(**k as usize, b)) {
            Some(k) if cands[b].n_literals() < cands[*k as usize].n_literals() => *k = b as u32,
            Some(_) => {}
            None => bucket.push(b as u32),
        }
    }
    let mut out: Vec<u32> = order.iter().flat_map(|h| buckets[h].iter().copied()).collect();
    out.sort_unstable();
    out
}

/// Finds the list of fewest behaviours (then literals) that decides every
/// state of `u` correctly, `corr[b]` being where candidate `b` is correct.
pub fn search(cands: &[Candidate], corr: &[Bitset], u: &Bitset, opts: &SearchOptions) -> (Found, SearchStats, usize) {
    let (mut s, alive, root_lb) = Search::at_root(cands, corr, u, opts);
    // No list of any length, or none within the length limit.
    let Some(root_lb) = root_lb.filter(|&lb| lb <= opts.max_behaviours) else {
        return (Found::None, s.stats, 0);
    };
    s.floor = (root_lb, 0);
    let mut prefix = Vec::new();
    s.dfs(u, &alive, &mut prefix, 0);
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

/// Root sets of at most this many states get the packing bound's third order ([`by_degree`]),
/// which costs a pass over every correct state of every candidate. Default 16 384.
pub const MAX_DEGREE_ORDER_STATES: u64 = 16_384;

/// The states of `u`, those the fewest `alive` candidates are correct in first (then by index): a
/// state few candidates can decide is the likeliest to need a behaviour of its own.
fn by_degree(corr: &[Bitset], u: &Bitset, alive: &[u32]) -> Vec<u64> {
    if u.count() > MAX_DEGREE_ORDER_STATES {
        return Vec::new();
    }
    let mut degree = vec![0u32; u.len() as usize];
    for &b in alive {
        for (i, (&c, &w)) in corr[b as usize].words().iter().zip(u.words()).enumerate() {
            let mut x = c & w;
            while x != 0 {
                degree[i * 64 + x.trailing_zeros() as usize] += 1;
                x &= x - 1;
            }
        }
    }
    let mut states: Vec<u64> = u.ones().collect();
    states.sort_by_key(|&s| (degree[s as usize], s));
    states
}

/// The root's lower bound on the behaviours of a list that decides all of `u`, `corr[b]` being where
/// candidate `b` may decide: the counting and the packing bound; `None` when no list of any length
/// exists.
pub fn lower_bound(cands: &[Candidate], corr: &[Bitset], u: &Bitset) -> Option<usize> {
    Search::at_root(cands, corr, u, &SearchOptions::default()).2
}

impl<'a> Search<'a> {
    /// The search set up at the root: the distinct candidates, the packing bound's third order,
    /// and the root's lower bound (`None` when no list of any length exists).
    fn at_root(
        cands: &'a [Candidate],
        corr: &'a [Bitset],
        u: &Bitset,
        opts: &'a SearchOptions,
    ) -> (Search<'a>, Vec<u32>, Option<usize>) {
        let mut s = Search::new(cands, corr, opts);
        let alive = distinct_candidates(cands, corr, u, false);
        s.stats.distinct_candidates = alive.len() as u64;
        s.by_degree = by_degree(corr, u, &alive);
        let root_lb = match s.lower_bound(u, &alive, &mut Vec::new()) {
            Some(_) if !s.completable(u, &alive) => None,
            Some(lb) if opts.use_bound => Some(lb.max(s.packing_bound(u, &alive))),
            other => other,
        };
        (s, alive, root_lb)
    }

    fn new(cands: &'a [Candidate], corr: &'a [Bitset], opts: &'a SearchOptions) -> Search<'a> {
        Search {
            cands,
            corr,
            opts,
            start: Instant::now(),
            stats: SearchStats::default(),
            best: None,
            stopped: None,
            floor: (0, 0),
            by_degree: Vec::new(),
            seen: HashMap::new(),
            lp_memo: HashMap::new(),
        }
    }

    /// A lower bound on the behaviours needed to decide all of `u` with the `alive` candidates
    /// (the counting bound); `None` when some state is
    /// correct for none of them (no completion exists). Each candidate's counts go to `probes`.
    fn lower_bound(&mut self, u: &Bitset, alive: &[u32], probes: &mut Vec<Probe>) -> Option<usize> {
        probes.clear();
        if u.is_empty() {
            return Some(0);
        }
        let mut max_cover = 0;
        let mut covered = vec![0u64; u.words().len()];
        let nonzero = nonzero_words(u);
        for &b in alive {
            let b = b as usize;
            let p = probe(&self.cands[b].active, &self.corr[b], u, &nonzero, &mut covered);
            max_cover = max_cover.max(p.n_correct);
            probes.push(p);
        }
        if u.words().iter().zip(&covered).any(|(w, c)| w & !c != 0) {
            return None;
        }
        if !self.opts.use_bound {
            return Some(1);
        }
        Some(u.count().div_ceil(max_cover.max(1)) as usize)
    }

    /// Whether some list of the `alive` candidates decides all of `u`, of any length: the fixpoint
    /// that adds a candidate once every state it is active but not correct in is decided, and
    /// then counts its correct states as decided. It is exact both ways: every list decides
    /// only states the fixpoint reaches (each of its behaviours fires only where the earlier ones
    /// left it correct), and the candidates in the order the fixpoint adds them are such a list.
    /// Any child of a completable node is completable (the same order works on a subset), so the
    /// root is the only node that needs the check.
    fn completable(&self, u: &Bitset, alive: &[u32]) -> bool {
        let mut decided = Bitset::new(u.len());
        let mut waiting: Vec<u32> = alive.to_vec();
        loop {
            let before = waiting.len();
            waiting.retain(|&b| {
                let (active, corr) = (&self.cands[b as usize].active, &self.corr[b as usize]);
                let ready = active
                    .words()
                    .iter()
                    .zip(corr.words())
                    .zip(u.words())
                    .zip(decided.words())
                    .all(|(((a, c), w), d)| a & !c & w & !d == 0);
                if ready {
                    for ((d, c), w) in decided.words_mut().iter_mut().zip(corr.words()).zip(u.words()) {
                        *d |= c & w;
                    }
                }
                !ready
            });
            if u.is_subset_of(&decided) {
                return true;
            }
            if waiting.len() == before {
                return false;
            }
        }
    }

    /// The packing bound: states of `u` no two of which one candidate can decide together each
    /// need a behaviour of their own. Picked greedily in index order (and in reverse, the larger
    /// count wins); every candidate correct at a picked state blocks the states it is correct at.
    fn packing_bound(&self, u: &Bitset, alive: &[u32]) -> usize {
        let mut best = 0;
        for order in 0..3 {
            if order == 2 && self.by_degree.is_empty() {
                break;
            }
            let mut open = u.clone();
            let mut picked = 0;
            let mut next = self.by_degree.iter().copied();
            loop {
                let s = match order {
                    0 => open.first_one(),
                    1 => open.last_one(),
                    _ => next.by_ref().find(|&s| open.get(s)),
                };
                let Some(s) = s else { break };
                picked += 1;
                open.clear(s);
                for &b in alive {
                    let c = &self.corr[b as usize];
                    if c.get(s) {
                        open.and_not_with(c);
                    }
                }
            }
            best = best.max(picked);
        }
        best
    }

    fn lp_bound(&mut self, u: &Bitset, alive: &[u32]) -> Option<usize> {
        // The alive candidates are a function of `u` (those correct somewhere in it), so `u` is
        // the key.
        if let Some(&v) = self.lp_memo.get(u.words()) {
            return v;
        }
        let sets: Vec<&Bitset> = alive.iter().map(|&b| &self.corr[b as usize]).collect();
        let v = match Cover::new(u, &sets) {
            Some(cover) if cover.size() <= 400_000 => {
                self.stats.lp_solves += 1;
                cover.lp_bound()
            }
            _ => None,
        };
        self.lp_memo.insert(u.words().to_vec(), v);
        v
    }

    /// The incumbent meets the root's bound: nothing is left to prove.
    fn at_floor(&self) -> bool {
        self.best.as_ref().is_some_and(|(c, _)| *c <= self.floor)
    }

    fn out_of_budget(&mut self) -> bool {
        if self.stopped.is_some() {
            return true;
        }
        if let Some(p) = &self.opts.progress {
            p.nodes.store(self.stats.nodes, Ordering::Relaxed);
        }
        if self.stats.nodes >= self.opts.max_nodes {
            self.stopped = Some(SearchStop::NodeLimit);
        } else if self.best.is_some() && self.stats.nodes - self.stats.last_incumbent_node >= self.opts.max_stall_nodes
        {
            self.stopped = Some(SearchStop::StallLimit);
        } else if self.opts.time_limit.is_some_and(|l| self.start.elapsed() > l) {
            self.stopped = Some(SearchStop::TimeLimit);
        }
        self.stopped.is_some()
    }

    /// The best completion of `prefix` that decides `u`; `parent_alive` holds the candidates
    /// correct somewhere in the parent's undecided set (the others can never decide anything
    /// below it).
    fn dfs(&mut self, u: &Bitset, parent_alive: &[u32], prefix: &mut Vec<usize>, lits: usize) {
        if u.is_empty() {
            let c = (prefix.len(), lits);
            if self.best.as_ref().is_none_or(|(b, _)| c < *b) {
                self.stats.incumbents += 1;
                self.stats.last_incumbent_node = self.stats.nodes;
                self.best = Some((c, prefix.clone()));
                if let Some(p) = &self.opts.progress {
                    p.best_behaviours.store(prefix.len() as u64, Ordering::Relaxed);
                }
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
        let mut probes = Vec::with_capacity(parent_alive.len());
        let Some(mut lb) = self.lower_bound(u, parent_alive, &mut probes) else {
            return;
        };
        // The parent's candidates that are still correct somewhere here.
        let (alive, probes): (Vec<u32>, Vec<Probe>) = parent_alive
            .iter()
            .zip(probes)
            .filter(|(_, p)| p.n_correct > 0)
            .map(|(&b, p)| (b, p))
            .unzip();
        let alive = &alive[..];
        let beats = |best: &Option<(Cost, Vec<usize>)>, lb: usize| {
            best.as_ref().is_none_or(|(b, _)| (prefix.len() + lb, lits) < *b)
        };
        if !beats(&self.best, lb) {
            self.stats.pruned_by_bound += 1;
            return;
        }
        if self.opts.use_bound && self.best.is_some() {
            lb = lb.max(self.packing_bound(u, alive));
            if !beats(&self.best, lb) {
                self.stats.pruned_by_bound += 1;
                return;
            }
        }
        // The LP is worth solving only when the counting bound is one short.
        if self.opts.use_bound && self.best.is_some() && !beats(&self.best, lb + 1) {
            if let Some(lp) = self.lp_bound(u, alive) {
                lb = lb.max(lp);
                if !beats(&self.best, lb) {
                    self.stats.pruned_by_bound += 1;
                    return;
                }
            }
        }
        // Children: pure candidates that decide something, the most states first.
        let mut children: Vec<(usize, u64)> = alive
            .iter()
            .zip(&probes)
            .filter(|(_, p)| p.n_correct > 0 && p.pure)
            .map(|(&b, p)| (b as usize, p.n_correct))
            .collect();
        children.sort_by(|x, y| {
            y.1.cmp(&x.1)
                .then(self.cands[x.0].n_literals().cmp(&self.cands[y.0].n_literals()))
                .then(x.0.cmp(&y.0))
        });
        // Dominance: a child that decides a subset of what an earlier (no smaller) child decides,
        // with no fewer literals, leaves more to do for no saving.
        let mut kept: Vec<usize> = Vec::new();
        for (b, _) in children {
            let lits_b = self.cands[b].n_literals();
            let active_b = &self.cands[b].active;
            if kept
                .iter()
                .any(|&k| self.cands[k].n_literals() <= lits_b && subset_within(active_b, &self.cands[k].active, u))
            {
                self.stats.pruned_by_dominance += 1;
                continue;
            }
            kept.push(b);
        }
        for b in kept {
            let mut rest = u.clone();
            rest.and_not_with(&self.cands[b].active);
            prefix.push(b);
            self.dfs(&rest, alive, prefix, lits + self.cands[b].n_literals());
            prefix.pop();
            if self.stopped.is_some() || self.at_floor() {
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
/// `None` when its verdict is not of the class being compiled). `accept`, when
/// given, is a costlier test run only on a complete list that would become the
/// best so far (the terminating search verifies it there).
pub struct General<'a> {
    pub cands: &'a [Candidate],
    pub progress: &'a [Bitset],
    pub qa: &'a [Vec<f64>],
    pub v: &'a [f64],
    pub evaluate: &'a dyn Fn(&[usize]) -> Option<f64>,
    pub accept: Option<Accept<'a>>,
    /// A lower bound on the steps of every completion given the actions fixed so far (per state,
    /// or [`super::policy::UNFIXED`]), tighter than the one-step bound; `None` when no completion
    /// reaches the goal. Given for the strong class ([`super::policy::PartialStrong`]).
    pub refine: Option<Refine<'a>>,
}

pub type GeneralCost = (f64, usize, usize);

/// A test of a complete list (see [`General::accept`]).
pub type Accept<'a> = &'a dyn Fn(&[usize]) -> bool;

/// A bound on the steps of the completions of fixed actions (see [`General::refine`]).
pub type Refine<'a> = &'a dyn Fn(&[u16]) -> Option<f64>;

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
    let alive = distinct_candidates(g.cands, g.progress, u, true);
    let mut ctx = GeneralSearch {
        g,
        opts,
        stats,
        start,
        best: &mut best,
        stop: &mut stop,
        fixed: vec![super::policy::UNFIXED; u.len() as usize],
    };
    ctx.dfs(u, &alive, None, &mut prefix, 0, base);
    (best, stop)
}

/// A child of the second phase: (candidate, states it decides, the one-step steps it adds).
type ChildKey = (usize, u64, f64);

/// The order children are tried in: cheapest per decided state first, then the widest (a
/// behaviour that decides many states at little extra cost leads to a complete list, an incumbent
/// for the bound, in few levels), then by index.
fn child_order(x: &ChildKey, y: &ChildKey) -> std::cmp::Ordering {
    let per_state = |c: &ChildKey| c.2 / c.1 as f64;
    per_state(x)
        .partial_cmp(&per_state(y))
        .unwrap_or(std::cmp::Ordering::Equal)
        .then(y.1.cmp(&x.1))
        .then(x.0.cmp(&y.0))
}

/// The one-step steps candidate `b` adds over the optimum where it decides (`active` within
/// `u`), or `None` where its action cannot work in one of them.
fn delta_of(g: &General, active: &Bitset, u: &Bitset, b: usize) -> Option<f64> {
    let act = g.cands[b].variant.action.idx();
    let mut delta = 0.0;
    for (i, (a, w)) in active.words().iter().zip(u.words()).enumerate() {
        let mut x = a & w;
        while x != 0 {
            let s = i * 64 + x.trailing_zeros() as usize;
            x &= x - 1;
            let q = g.qa[act][s];
            if !q.is_finite() {
                return None;
            }
            delta += q - g.v[s];
        }
    }
    Some(delta)
}

/// The second phase's search state, borrowed for one run.
struct GeneralSearch<'g, 'a> {
    g: &'g General<'a>,
    opts: &'g SearchOptions,
    stats: &'g mut SearchStats,
    start: Instant,
    best: &'g mut Option<(GeneralCost, Vec<usize>)>,
    stop: &'g mut Option<SearchStop>,
    /// The action each state decided so far takes (for [`General::refine`]).
    fixed: Vec<u16>,
}

impl GeneralSearch<'_, '_> {
    /// The best completion of `prefix` for `u`; `parent_alive` holds the candidates that can make
    /// progress somewhere in the parent's undecided set (only they can be children below it), and
    /// `last` the last behaviour of the prefix with the states it decided.
    ///
    /// Two behaviours whose decided sets do not meet make the same decisions in either order, so
    /// the same network: of the two orders only the one the parent tries first is searched (a
    /// child disjoint from the last behaviour that the parent ordered before it was searched
    /// there, with the last behaviour below it).
    fn dfs(
        &mut self,
        u: &Bitset,
        parent_alive: &[u32],
        last: Option<(ChildKey, &Bitset)>,
        prefix: &mut Vec<usize>,
        lits: usize,
        lb_steps: f64,
    ) {
        let g = self.g;
        if self.stop.is_some() {
            return;
        }
        if u.is_empty() {
            // A complete list costs an evaluation: count it against the budget.
            self.stats.second_phase_nodes += 1;
            // Its steps are at least the one-step bound: no evaluation when that cannot win.
            let bound = (lb_steps, prefix.len(), lits);
            if self.best.as_ref().is_some_and(|(b, _)| !general_better(&bound, b)) {
                self.stats.pruned_by_bound += 1;
                return;
            }
            // With no incumbent yet every list that passes would become it, so the test comes
            // first there (it is cheaper than the evaluation and rejects most lists); later the
            // evaluation decides whether the test is needed at all.
            if self.best.is_none() && g.accept.is_some_and(|accept| !accept(prefix)) {
                return;
            }
            if let Some(steps) = (g.evaluate)(prefix) {
                let c = (steps, prefix.len(), lits);
                let better = self.best.as_ref().is_none_or(|(b, _)| general_better(&c, b));
                let tested = self.best.is_none();
                if better && (tested || g.accept.is_none_or(|accept| accept(prefix))) {
                    self.stats.incumbents += 1;
                    *self.best = Some((c, prefix.clone()));
                    if let Some(p) = &self.opts.progress {
                        p.best_behaviours.store(prefix.len() as u64, Ordering::Relaxed);
                    }
                }
            }
            return;
        }
        if let Some(p) = &self.opts.progress {
            p.second_phase_nodes
                .store(self.stats.second_phase_nodes, Ordering::Relaxed);
        }
        if self.stats.second_phase_nodes >= self.opts.max_second_phase_nodes.min(self.opts.max_nodes) {
            *self.stop = Some(SearchStop::NodeLimit);
            return;
        }
        if self.opts.time_limit.is_some_and(|l| self.start.elapsed() > l) {
            *self.stop = Some(SearchStop::TimeLimit);
            return;
        }
        self.stats.second_phase_nodes += 1;
        if prefix.len() >= self.opts.max_behaviours {
            return;
        }
        // The bound: steps can only grow from the one-step lower bounds, and at
        // least one more behaviour is needed.
        let bound = (lb_steps, prefix.len() + 1, lits);
        if self.best.as_ref().is_some_and(|(b, _)| !general_better(&bound, b)) {
            self.stats.pruned_by_bound += 1;
            return;
        }
        if let Some(refine) = g.refine.filter(|_| !prefix.is_empty()) {
            let Some(steps) = refine(&self.fixed) else {
                self.stats.pruned_by_bound += 1;
                return;
            };
            let bound = (steps.max(lb_steps), prefix.len() + 1, lits);
            if self.best.as_ref().is_some_and(|(b, _)| !general_better(&bound, b)) {
                self.stats.pruned_by_bound += 1;
                return;
            }
        }
        // One pass per candidate: whether it can still make progress somewhere here (alive),
        // and whether it is a child (active somewhere, and only where it makes progress).
        let mut alive: Vec<u32> = Vec::with_capacity(parent_alive.len());
        let mut children: Vec<(usize, u64, f64)> = Vec::new();
        for &b in parent_alive {
            let (active, progress) = (&g.cands[b as usize].active, &g.progress[b as usize]);
            let (mut any_progress, mut pure, mut n_active) = (false, true, 0u64);
            for ((a, p), w) in active.words().iter().zip(progress.words()).zip(u.words()) {
                let (a, p) = (a & w, p & w);
                any_progress |= p != 0;
                pure &= a & !p == 0;
                n_active += u64::from(a.count_ones());
            }
            if !any_progress {
                continue;
            }
            alive.push(b);
            if !pure || n_active == 0 {
                continue;
            }
            let Some(delta) = delta_of(g, active, u, b as usize) else {
                continue;
            };
            let child = (b as usize, n_active, delta);
            if let Some((key, decided)) = last {
                if !active.intersects(decided) && child_order(&child, &key) == std::cmp::Ordering::Less {
                    self.stats.pruned_by_dominance += 1;
                    continue;
                }
            }
            children.push(child);
        }
        children.sort_by(child_order);
        for (b, n, delta) in children {
            let mut rest = u.clone();
            rest.and_not_with(&g.cands[b].active);
            let mut decided = u.clone();
            decided.and_with(&g.cands[b].active);
            let action = g.cands[b].variant.action.0 as u16;
            for st in decided.ones() {
                self.fixed[st as usize] = action;
            }
            prefix.push(b);
            self.dfs(
                &rest,
                &alive,
                Some(((b, n, delta), &decided)),
                prefix,
                lits + g.cands[b].n_literals(),
                lb_steps + delta,
            );
            prefix.pop();
            for st in decided.ones() {
                self.fixed[st as usize] = super::policy::UNFIXED;
            }
            if self.stop.is_some() {
                return;
            }
        }
    }
}
