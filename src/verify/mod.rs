//! The independent verifier: decides, by explicit-state search over every
//! abstract state, whether a RAN leads a spec's system to its goal.
//!
//! **Invariant:** nothing here calls the compiler. The verifier re-derives
//! the closed loop from the network and the spec alone: bitsets for the
//! formulas, the model's successor function for the transitions.

pub mod cert;
pub mod render;
pub mod sieve;

use crate::bitset::Bitset;
use crate::model::{Model, RuleKernel};
use crate::ran::Ran;
use rayon::prelude::*;
use serde::Serialize;
use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Verifier options; each has a default and a range.
#[derive(Clone, Debug)]
pub struct VerifyOptions {
    /// Refuse specs with more valuations than this. Default 2^26; range 1
    /// to 2^32.
    pub max_states: u64,
    /// Stop with [`StopReason::TimeLimit`] after this long. Default: none.
    pub time_limit: Option<Duration>,
    /// How many counterexamples to build at most (one per failing region).
    /// Default 1; range 1 to any.
    pub max_counterexamples: usize,
    /// Refuse, before allocating, a verification whose estimated memory
    /// ([`memory_estimate`]) is above this many bytes. Default
    /// [`DEFAULT_MAX_MEMORY`] (8 GiB); range 1 up.
    pub max_memory: u64,
}

/// The default memory budget of a verification: 8 GiB.
pub const DEFAULT_MAX_MEMORY: u64 = 8 << 30;

/// What a verification allocates per valuation, at least: the firing table
/// (2 bytes), the row offsets of the graph and of its reverse (4 + 4), two
/// rank vectors (4 + 4), about 1.5 bitsets of scratch, and one transition
/// each way (4 + 4). Dense specs need more; the transition limit catches
/// those.
const BYTES_PER_VALUATION: u64 = 27;

/// The bytes a verification of `model` needs at least.
pub fn memory_estimate(model: &Model) -> u64 {
    model.n_valuations.saturating_mul(BYTES_PER_VALUATION)
}

impl Default for VerifyOptions {
    fn default() -> Self {
        VerifyOptions {
            max_states: crate::spec::DEFAULT_MAX_STATES,
            time_limit: None,
            max_counterexamples: 1,
            max_memory: DEFAULT_MAX_MEMORY,
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Verdict {
    /// From every state every path reaches the goal.
    Strong,
    /// The loop can cycle, but every cycle is broken by a quantity that decreases on it and
    /// increases nowhere in its component (SIEVE), and no state is a dead end: every run reaches
    /// the goal, given that no quantity decreases forever.
    Terminating,
    /// From every state the goal stays reachable (strong-cyclic), or the state is forced (no run
    /// stays among the states with no firm way to the goal).
    Fair,
    /// A non-goal state where no behaviour is active.
    Uncovered,
    /// The firing action has no successor.
    Stuck,
    /// States the loop cannot leave, none of them a goal.
    Trap,
}

impl Verdict {
    pub fn is_pass(self) -> bool {
        matches!(self, Verdict::Strong | Verdict::Terminating | Verdict::Fair)
    }
    pub fn as_str(self) -> &'static str {
        match self {
            Verdict::Strong => "strong",
            Verdict::Terminating => "terminating",
            Verdict::Fair => "fair",
            Verdict::Uncovered => "uncovered",
            Verdict::Stuck => "stuck",
            Verdict::Trap => "trap",
        }
    }
}

/// Why the verifier stopped without a verdict.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "reason", rename_all = "snake_case")]
pub enum StopReason {
    StateLimit { n_valuations: u64, limit: u64 },
    TimeLimit { seconds: f64, phase: String },
    TransitionLimit { limit: u64 },
    MemoryLimit { estimate: u64, limit: u64 },
}

impl std::fmt::Display for StopReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            StopReason::StateLimit { n_valuations, limit } => write!(
                f,
                "the spec has {n_valuations} valuations, more than the state limit of {limit} (raise it with --max-states)"
            ),
            StopReason::TimeLimit { seconds, phase } => {
                // The limit the verifier was given (the CLI passes its `--timeout` less what loading took).
                let shown = if *seconds >= 1.0 { format!("{seconds:.1}") } else { format!("{seconds:.3}") };
                write!(f, "the time limit ({shown} s) was reached during {phase} (raise it with --timeout)")
            }
            StopReason::MemoryLimit { estimate, limit } => write!(
                f,
                "the verification needs at least {} MiB, more than the memory limit of {} MiB (raise it with --max-memory; it is at most three quarters of `ulimit -v`)",
                estimate >> 20,
                limit >> 20
            ),
            StopReason::TransitionLimit { limit } => {
                write!(f, "the closed loop has more than {limit} transitions, more than the verifier can index")
            }
        }
    }
}

/// What a counterexample shows.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum CexKind {
    Uncovered,
    Stuck,
    Trap,
    /// A loop among non-goal states (what makes a network fair, not strong).
    Cycle,
}

#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct Step {
    pub state: u64,
    /// The firing behaviour, if any (none in goal or uncovered states).
    pub behaviour: Option<usize>,
}

#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct Counterexample {
    pub kind: CexKind,
    /// The path: each step's state and the behaviour that fires in it.
    pub steps: Vec<Step>,
    /// For a lasso: the index of the step the last step returns to.
    pub loop_start: Option<usize>,
    /// For a cycle the termination check could not break: per edge (step i to step i + 1), the
    /// quantities it decreases and those it may increase.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub labels: Vec<EdgeQuantities>,
    /// How many states the failing region has.
    pub region_states: u64,
    /// The region as formulas (a cover by conjunctions), when small enough.
    pub region: Vec<String>,
}

/// The quantities a counterexample's edge decreases and those it may increase, by name.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct EdgeQuantities {
    pub dec: Vec<String>,
    pub inc: Vec<String>,
}

#[derive(Clone, Debug, Serialize)]
pub struct Report {
    pub verdict: Verdict,
    pub n_valuations: u64,
    /// For a partial network: the states its domain and the loop reach
    /// (the states the verdict is about).
    pub n_domain: Option<u64>,
    pub n_states: u64,
    pub n_goal: u64,
    pub n_transitions: u64,
    pub n_uncovered: u64,
    pub n_stuck: u64,
    /// States from which the goal cannot be reached.
    pub n_unreachable: u64,
    /// States with no firm way to the goal that pass by **forced progress**: every run leaves them
    /// (each has a firm outcome, the goal is reachable from each, and SIEVE breaks every cycle among
    /// them but within components fairness carries a run out of), into states with one, so an
    /// outcome that is only `possible` must come (docs/semantics.md).
    pub n_forced: u64,
    /// Of them, the states in cycles SIEVE cannot break, each with a firm way out of its cycles
    /// (where forced progress rests on fairness).
    pub n_forced_fair: u64,
    /// Those states described as formulas (at most a few).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub forced_where: Vec<String>,
    /// Those states (valuations, ascending) and the SIEVE steps that prove no run stays among
    /// them (for the certificate).
    #[serde(skip)]
    pub forced: Vec<u64>,
    #[serde(skip)]
    pub forced_sieve: Vec<sieve::SieveStep>,
    /// States from which some path avoids the goal forever (not strong).
    pub n_not_strong: u64,
    /// For a `fair` network whose loop was checked for termination: how many states lie in cycles
    /// no decreasing quantity breaks (where progress rests on fairness alone), and which on idle
    /// cycles ([`sieve::unbroken`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub unbroken: Option<sieve::Unbroken>,
    /// The largest rank of the certificate (0 when there is none).
    pub max_rank: u32,
    /// Sum of the ranks over all states (strong ranks are worst-case steps).
    pub sum_rank: u64,
    pub counterexamples: Vec<Counterexample>,
    /// Why the termination check did not run, when it did not (the verdict is then `fair` at best).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub termination_unchecked: Option<String>,
    /// The SIEVE steps that prove a `terminating` verdict (for the certificate).
    #[serde(skip)]
    pub sieve: Vec<sieve::SieveStep>,
    #[serde(skip)]
    pub ranks: Vec<u32>,
    pub timings_ms: Vec<(String, f64)>,
}

pub const NO_RANK: u32 = u32::MAX;

/// Cubes at most in the description of the states on idle cycles (the rest is counted).
const IDLE_DESCRIBE_CUBES: usize = 4;
const UNCOVERED: u16 = u16::MAX - 1;
const NOT_FIRING: u16 = u16::MAX;

/// The closed loop as a graph in compressed sparse rows.
struct Graph {
    off: Vec<u32>,
    dst: Vec<u32>,
}

impl Graph {
    #[inline]
    fn succ(&self, s: usize) -> &[u32] {
        &self.dst[self.off[s] as usize..self.off[s + 1] as usize]
    }
}

struct Clock {
    start: Instant,
    limit: Option<Duration>,
    phase_start: Instant,
    timings: Vec<(String, f64)>,
}

impl Clock {
    /// The clock of one verification, once the state space is known to be
    /// within `opts.max_states`.
    fn start(model: &Model, opts: &VerifyOptions) -> Result<Clock, StopReason> {
        let limit = opts.max_states.min(crate::spec::HARD_MAX_STATES);
        if model.n_valuations > limit {
            return Err(StopReason::StateLimit {
                n_valuations: model.n_valuations,
                limit,
            });
        }
        let estimate = memory_estimate(model);
        if estimate > opts.max_memory {
            return Err(StopReason::MemoryLimit {
                estimate,
                limit: opts.max_memory,
            });
        }
        Ok(Clock {
            start: Instant::now(),
            limit: opts.time_limit,
            phase_start: Instant::now(),
            timings: Vec::new(),
        })
    }

    fn check(&self, phase: &str) -> Result<(), StopReason> {
        match self.limit {
            Some(l) if self.start.elapsed() > l => Err(StopReason::TimeLimit {
                seconds: l.as_secs_f64(),
                phase: phase.to_string(),
            }),
            _ => Ok(()),
        }
    }
    fn lap(&mut self, phase: &str) -> Result<(), StopReason> {
        let now = Instant::now();
        self.timings
            .push((phase.to_string(), (now - self.phase_start).as_secs_f64() * 1000.0));
        self.phase_start = now;
        self.check(phase)
    }
    fn expired(&self) -> bool {
        self.limit.is_some_and(|l| self.start.elapsed() > l)
    }
}

/// Verifies a network against a spec over every abstract state.
pub fn verify(model: &Model, ran: &Ran, opts: &VerifyOptions) -> Result<Report, StopReason> {
    let mut clock = Clock::start(model, opts)?;
    let n = model.n_valuations as usize;

    // Phase 1: the state space, the goal and the firing behaviour of every
    // state, with bitset operations a word at a time.
    let space = model.space_set();
    let mut goal = model.eval_set(&model.goal);
    goal.and_with(&space);
    let firing = firing_table(model, ran, &space, &goal, &clock)?;
    clock.lap("formulas")?;

    // Phase 2: the closed loop's transitions, in parallel.
    let (graph, firm_graph) = build_graph(model, ran, &space, &firing, &clock)?;
    // The transitions a network may rely on: all of them unless some rules are `possible`.
    let firm = firm_graph.as_ref().unwrap_or(&graph);
    clock.lap("transitions")?;

    // The states the verdict is about: all of them, or, for a partial
    // network, its domain and every state the loop reaches from there.
    let scope = match &ran.domain {
        None => space.clone(),
        Some(d) => {
            let mut start = model.eval_set(d);
            start.and_with(&space);
            closure(&graph, &start)
        }
    };
    let n_domain = ran.domain.as_ref().map(|_| scope.count());
    let count = |f: &dyn Fn(usize) -> bool| scope.ones().filter(|&s| f(s as usize)).count() as u64;
    let n_states = scope.count();
    let n_goal = count(&|s| goal.get(s as u64));
    let n_uncovered = count(&|s| firing[s] == UNCOVERED);
    // Stuck: the firing action has no successor, or only `possible` ones (nothing it can be relied
    // on to do).
    let n_stuck = count(&|s| firing[s] < UNCOVERED && firm.succ(s).is_empty());

    // Phase 3: reverse edges, for the backward fixpoints.
    let rev = reverse(&graph, n);
    let firm_rev = firm_graph.as_ref().map(|f| reverse(f, n));
    clock.lap("reverse")?;

    // Phase 4: the strong attractor (Kahn's algorithm on the reverse
    // graph). A state is solved when all its successors are; its rank is
    // one more than the largest successor rank: the worst-case steps. A state
    // with only `possible` successors is never solved: nothing need happen there.
    let strong_rank = strong_ranks(&graph, firm, &rev, &goal, &clock)?;
    let n_strong = scope.ones().filter(|&s| strong_rank[s as usize] != NO_RANK).count() as u64;
    clock.lap("strong fixpoint")?;

    let mut report = Report {
        verdict: Verdict::Strong,
        n_valuations: model.n_valuations,
        n_domain,
        n_states,
        n_goal,
        n_transitions: graph.dst.len() as u64,
        n_uncovered,
        n_stuck,
        n_unreachable: 0,
        n_forced: 0,
        n_forced_fair: 0,
        forced_where: Vec::new(),
        forced: Vec::new(),
        forced_sieve: Vec::new(),
        n_not_strong: n_states - n_strong,
        unbroken: None,
        max_rank: 0,
        sum_rank: 0,
        counterexamples: Vec::new(),
        termination_unchecked: None,
        sieve: Vec::new(),
        ranks: Vec::new(),
        timings_ms: Vec::new(),
    };

    if n_strong == n_states {
        report.ranks = strong_rank;
    } else {
        // Phase 5: backward reachability of the goal; its distances are the
        // certificate of a fair network.
        let dist = goal_distances(firm_rev.as_ref().unwrap_or(&rev), &goal, &clock)?;
        let reached = scope.ones().filter(|&s| dist[s as usize] != NO_RANK).count() as u64;
        clock.lap("fair fixpoint")?;
        report.n_unreachable = n_states - reached;
        // Forced progress: the states with no firm way to the goal still pass when no run can stay
        // among them: each is covered and not stuck (it has a firm outcome), and SIEVE breaks every
        // cycle among them (over all their outcomes, `possible` ones too) but within components
        // that fairness carries a run out of, so every run leaves them, into states with a firm way.
        if reached < n_states && n_uncovered == 0 && n_stuck == 0 {
            let mut unranked = scope.clone();
            for (s, &d) in dist.iter().enumerate() {
                if d != NO_RANK {
                    unranked.clear(s as u64);
                }
            }
            // As in QNPs, termination needs the goal reachable as well (by any outcome): else a
            // model that claims a quantity shrinks on every step would pass states that end nowhere.
            let forced_states: Vec<u64> = unranked.ones().collect();
            let reachable = sieve::way_out(&forced_states, |s| {
                graph.succ(s as usize).iter().map(|&t| u64::from(t)).collect()
            });
            if let Some(f) = reachable
                .then(|| sieve::forced(model, ran, &space, &unranked, &firing).ok())
                .flatten()
            {
                report.n_unreachable = 0;
                report.n_forced = n_states - reached;
                report.n_forced_fair = f.fair_parts.iter().map(|c| c.len() as u64).sum();
                report.forced = unranked.ones().collect();
                report.forced_where = describe(model, &unranked, &space, IDLE_DESCRIBE_CUBES);
                report.forced_sieve = f.steps;
            }
            clock.lap("forced progress")?;
        }
        if report.n_unreachable == 0 {
            // Phase 6: the termination check on the states that can still avoid the goal.
            let mut unsolved = scope.clone();
            unsolved.and_not_with(&goal);
            for s in scope.ones().filter(|&s| strong_rank[s as usize] != NO_RANK) {
                unsolved.clear(s);
            }
            report.ranks = dist;
            let (termination, unbroken) = sieve::check(model, ran, &space, &unsolved, &firing);
            match termination {
                sieve::Termination::Terminates(steps) => {
                    report.verdict = Verdict::Terminating;
                    report.sieve = steps;
                }
                sieve::Termination::Livelock(walk) => {
                    report.verdict = Verdict::Fair;
                    // The idle cycles' and the races' states, each described as a few cubes.
                    let cubes = |states: &[u64]| {
                        let mut set = Bitset::new(model.n_valuations);
                        for &s in states {
                            set.set(s);
                        }
                        describe(model, &set, &space, IDLE_DESCRIBE_CUBES)
                    };
                    report.unbroken = unbroken.map(|mut u| {
                        u.idle_where = cubes(&u.idle);
                        u.races_where = cubes(&u.races);
                        u.possible_races_where = cubes(&u.possible_races);
                        u
                    });
                    report.counterexamples = vec![livelock_counterexample(model, &walk, &firing)];
                }
                sieve::Termination::Unchecked(why) => {
                    report.verdict = Verdict::Fair;
                    report.termination_unchecked = Some(why);
                    report.counterexamples = vec![cycle_counterexample(&graph, &strong_rank, &goal, &scope, &firing)];
                }
                sieve::Termination::NoQuantities => {
                    report.verdict = Verdict::Fair;
                    report.counterexamples = vec![cycle_counterexample(&graph, &strong_rank, &goal, &scope, &firing)];
                }
            }
            clock.lap("termination")?;
        } else {
            report.verdict = if n_uncovered > 0 {
                Verdict::Uncovered
            } else if n_stuck > 0 {
                Verdict::Stuck
            } else {
                Verdict::Trap
            };
            let mut bad = scope.clone();
            for (s, &d) in dist.iter().enumerate() {
                if d != NO_RANK {
                    bad.clear(s as u64);
                }
            }
            report.counterexamples =
                failure_counterexamples(model, firm, &bad, &space, &firing, opts.max_counterexamples, &clock)?;
            clock.lap("counterexamples")?;
        }
    }
    if ran.domain.is_some() {
        for (s, r) in report.ranks.iter_mut().enumerate() {
            if !scope.get(s as u64) {
                *r = NO_RANK;
            }
        }
    }
    if report.verdict.is_pass() {
        let ranked = || report.ranks.iter().filter(|&&r| r != NO_RANK);
        report.max_rank = ranked().max().copied().unwrap_or(0);
        report.sum_rank = ranked().map(|&r| u64::from(r)).sum();
    }
    report.timings_ms = clock.timings;
    Ok(report)
}

/// For every valuation: the firing behaviour, [`UNCOVERED`], or
/// [`NOT_FIRING`] (goal states and valuations outside the space).
fn firing_table(
    model: &Model,
    ran: &Ran,
    space: &Bitset,
    goal: &Bitset,
    clock: &Clock,
) -> Result<Vec<u16>, StopReason> {
    let n = model.n_valuations;
    let mut table = vec![NOT_FIRING; n as usize];
    // `taken`: states decided already, by a goal, the space, or a
    // higher-priority behaviour.
    let mut taken = space.clone();
    taken.negate();
    taken.or_with(goal);
    for (bi, b) in ran.behaviours.iter().enumerate() {
        let mut active = model.eval_set(&b.stimulus);
        let mut until = model.eval_set(&b.until);
        until.negate();
        active.and_with(&until);
        active.and_not_with(&taken);
        for s in active.ones() {
            table[s as usize] = bi as u16;
        }
        taken.or_with(&active);
        clock.check("formulas")?;
    }
    taken.negate();
    for s in taken.ones() {
        table[s as usize] = UNCOVERED;
    }
    Ok(table)
}

const CHUNK: usize = 1 << 14;

/// The closed loop's transitions, and, when the spec has `possible` rules, its firm transitions (those
/// of the other rules: the outcomes a network may rely on).
fn build_graph(
    model: &Model,
    ran: &Ran,
    space: &Bitset,
    firing: &[u16],
    clock: &Clock,
) -> Result<(Graph, Option<Graph>), StopReason> {
    let n = model.n_valuations as usize;
    let any_possible = model.actions.iter().any(|a| a.rules.iter().any(|r| r.possible));
    // Per action: each rule's condition set, kernel and whether it is `possible`.
    let rules: Vec<Vec<(Bitset, RuleKernel, bool)>> = model
        .actions
        .iter()
        .map(|a| {
            a.rules
                .iter()
                .map(|r| (model.eval_set(&r.cond), RuleKernel::new(model, r), r.possible))
                .collect()
        })
        .collect();
    let actions: Vec<usize> = ran.behaviours.iter().map(|b| b.action.idx()).collect();
    let stop = AtomicBool::new(false);
    type Chunk = (Vec<u32>, Vec<u32>, Vec<u32>, Vec<u32>);
    let chunks: Vec<Chunk> = (0..n.div_ceil(CHUNK))
        .into_par_iter()
        .map(|c| {
            let (lo, hi) = (c * CHUNK, ((c + 1) * CHUNK).min(n));
            let mut counts = Vec::with_capacity(hi - lo);
            let mut dst = Vec::new();
            let mut firm_counts = Vec::new();
            let mut firm_dst = Vec::new();
            if stop.load(Ordering::Relaxed) || clock.expired() {
                stop.store(true, Ordering::Relaxed);
                return (counts, dst, firm_counts, firm_dst);
            }
            let mut buf: Vec<u32> = Vec::new();
            let mut firm: Vec<u32> = Vec::new();
            let mut scratch = Vec::new();
            for (s, &f) in (lo..hi).zip(&firing[lo..hi]) {
                if f >= UNCOVERED {
                    counts.push(0);
                    if any_possible {
                        firm_counts.push(0);
                    }
                    continue;
                }
                buf.clear();
                firm.clear();
                for (cond, kernel, possible) in &rules[actions[f as usize]] {
                    if cond.get(s as u64) {
                        kernel.successors(s as u64, |t| space.get(t), &mut scratch, &mut |t| {
                            buf.push(t as u32);
                            if any_possible && !possible {
                                firm.push(t as u32);
                            }
                        });
                    }
                }
                for list in [&mut buf, &mut firm] {
                    if list.len() > 1 {
                        list.sort_unstable();
                        list.dedup();
                    }
                }
                counts.push(buf.len() as u32);
                dst.extend_from_slice(&buf);
                if any_possible {
                    firm_counts.push(firm.len() as u32);
                    firm_dst.extend_from_slice(&firm);
                }
            }
            (counts, dst, firm_counts, firm_dst)
        })
        .collect();
    if stop.load(Ordering::Relaxed) {
        clock.check("transitions")?;
    }
    let total: u64 = chunks.iter().map(|(_, d, _, _)| d.len() as u64).sum();
    if total >= u64::from(u32::MAX) {
        return Err(StopReason::TransitionLimit {
            limit: u64::from(u32::MAX),
        });
    }
    let join = |parts: Vec<(&Vec<u32>, &Vec<u32>)>| {
        let mut off = Vec::with_capacity(n + 1);
        let mut dst = Vec::new();
        off.push(0u32);
        for (counts, d) in parts {
            for &c in counts {
                let last = *off.last().unwrap_or(&0);
                off.push(last + c);
            }
            dst.extend_from_slice(d);
        }
        Graph { off, dst }
    };
    let all = join(chunks.iter().map(|(c, d, _, _)| (c, d)).collect());
    let firm = any_possible.then(|| join(chunks.iter().map(|(_, _, c, d)| (c, d)).collect()));
    Ok((all, firm))
}

/// The states reachable from `start` in the closed loop (start included).
fn closure(g: &Graph, start: &Bitset) -> Bitset {
    let mut seen = start.clone();
    let mut stack: Vec<u32> = start.ones().map(|s| s as u32).collect();
    while let Some(s) = stack.pop() {
        for &t in g.succ(s as usize) {
            if !seen.get(u64::from(t)) {
                seen.set(u64::from(t));
                stack.push(t);
            }
        }
    }
    seen
}

fn reverse(g: &Graph, n: usize) -> Graph {
    let mut indeg = vec![0u32; n + 1];
    for &t in &g.dst {
        indeg[t as usize + 1] += 1;
    }
    for i in 0..n {
        indeg[i + 1] += indeg[i];
    }
    let off = indeg;
    let mut fill = off.clone();
    let mut dst = vec![0u32; g.dst.len()];
    for s in 0..n {
        for &t in g.succ(s) {
            let slot = &mut fill[t as usize];
            dst[*slot as usize] = s as u32;
            *slot += 1;
        }
    }
    Graph { off, dst }
}

/// Walks backward from the goal one round at a time, in parallel: each
/// predecessor `p` of a state reached in round k-1 is offered to `claim(p,
/// k)`, which says whether `p` is reached in round k. Rounds are the
/// result, so the visiting order within a round (and the number of
/// threads) does not matter.
fn backward_rounds(
    rev: &Graph,
    goal: &Bitset,
    clock: &Clock,
    phase: &str,
    claim: impl Fn(usize, u32) -> bool + Sync,
) -> Result<(), StopReason> {
    let mut frontier: Vec<u32> = goal.ones().map(|s| s as u32).collect();
    let mut round = 0u32;
    while !frontier.is_empty() {
        clock.check(phase)?;
        round += 1;
        let next: Vec<Vec<u32>> = frontier
            .par_chunks(4096)
            .map(|chunk| {
                let mut local = Vec::new();
                for &t in chunk {
                    for &p in rev.succ(t as usize) {
                        if claim(p as usize, round) {
                            local.push(p);
                        }
                    }
                }
                local
            })
            .collect();
        frontier = next.concat();
        // Visiting a round in index order keeps the reverse lists' reads
        // close together.
        frontier.par_sort_unstable();
    }
    Ok(())
}

/// The strong attractor: a state is reached in round k when its last
/// unsolved successor was reached in round k-1, so its rank (the round) is
/// one more than its largest successor rank: the worst-case number of steps.
fn strong_ranks(g: &Graph, firm: &Graph, rev: &Graph, goal: &Bitset, clock: &Clock) -> Result<Vec<u32>, StopReason> {
    use std::sync::atomic::AtomicU32;
    let n = g.off.len() - 1;
    let pending: Vec<AtomicU32> = (0..n)
        .map(|s| {
            let never = firm.succ(s).is_empty() && !g.succ(s).is_empty();
            AtomicU32::new(if never { u32::MAX } else { g.off[s + 1] - g.off[s] })
        })
        .collect();
    let rank: Vec<AtomicU32> = (0..n).map(|_| AtomicU32::new(NO_RANK)).collect();
    for s in goal.ones() {
        rank[s as usize].store(0, Ordering::Relaxed);
    }
    backward_rounds(rev, goal, clock, "the strong fixpoint", |p, round| {
        let last = pending[p].fetch_sub(1, Ordering::Relaxed) == 1;
        if last {
            rank[p].store(round, Ordering::Relaxed);
        }
        last
    })?;
    Ok(rank.into_iter().map(AtomicU32::into_inner).collect())
}

/// Breadth-first distances to the goal along reverse edges.
fn goal_distances(rev: &Graph, goal: &Bitset, clock: &Clock) -> Result<Vec<u32>, StopReason> {
    use std::sync::atomic::AtomicU32;
    let n = rev.off.len() - 1;
    let dist: Vec<AtomicU32> = (0..n).map(|_| AtomicU32::new(NO_RANK)).collect();
    for s in goal.ones() {
        dist[s as usize].store(0, Ordering::Relaxed);
    }
    backward_rounds(rev, goal, clock, "the fair fixpoint", |p, round| {
        dist[p]
            .compare_exchange(NO_RANK, round, Ordering::Relaxed, Ordering::Relaxed)
            .is_ok()
    })?;
    Ok(dist.into_iter().map(AtomicU32::into_inner).collect())
}

fn step(firing: &[u16], s: usize) -> Step {
    Step {
        state: s as u64,
        behaviour: (firing[s] < UNCOVERED).then_some(usize::from(firing[s])),
    }
}

/// A lasso among states outside the strong attractor: each has a successor
/// outside it too (otherwise it would be solved), so following the first
/// such successor must repeat a state.
/// The termination check's closed walk as a counterexample, with each edge's quantities by name.
fn livelock_counterexample(model: &Model, walk: &sieve::Livelock, firing: &[u16]) -> Counterexample {
    let qi = crate::model::QuantityIndex::new(model).expect("the check ran, so the index exists");
    Counterexample {
        kind: CexKind::Cycle,
        steps: walk.states.iter().map(|&s| step(firing, s as usize)).collect(),
        loop_start: Some(0),
        labels: walk
            .labels
            .iter()
            .map(|l| EdgeQuantities {
                dec: qi.names(model, l.dec),
                inc: qi.names(model, l.inc),
            })
            .collect(),
        region_states: walk.component_states,
        region: Vec::new(),
    }
}

fn cycle_counterexample(
    g: &Graph,
    strong_rank: &[u32],
    goal: &Bitset,
    space: &Bitset,
    firing: &[u16],
) -> Counterexample {
    let unsolved = |s: usize| strong_rank[s] == NO_RANK && space.get(s as u64) && !goal.get(s as u64);
    let region_states = (0..firing.len()).filter(|&s| unsolved(s)).count() as u64;
    let start = (0..firing.len()).find(|&s| unsolved(s)).unwrap_or(0);
    let mut seen: HashMap<usize, usize> = HashMap::new();
    let mut steps = Vec::new();
    let mut s = start;
    loop {
        if let Some(&at) = seen.get(&s) {
            steps.push(step(firing, s));
            return Counterexample {
                kind: CexKind::Cycle,
                steps,
                loop_start: Some(at),
                labels: Vec::new(),
                region_states,
                region: Vec::new(),
            };
        }
        seen.insert(s, steps.len());
        steps.push(step(firing, s));
        match g.succ(s).iter().map(|&t| t as usize).find(|&t| unsolved(t)) {
            Some(t) => s = t,
            None => {
                // Cannot happen for a state outside the attractor; return the
                // path so far rather than panic.
                return Counterexample {
                    kind: CexKind::Cycle,
                    steps,
                    loop_start: None,
                    labels: Vec::new(),
                    region_states,
                    region: Vec::new(),
                };
            }
        }
    }
}

/// One counterexample per failing region of the states that cannot reach
/// the goal: each group of dead ends (uncovered, or stuck under one
/// behaviour) and each bottom strongly connected component (a trap).
fn failure_counterexamples(
    model: &Model,
    g: &Graph,
    bad: &Bitset,
    space: &Bitset,
    firing: &[u16],
    max: usize,
    clock: &Clock,
) -> Result<Vec<Counterexample>, StopReason> {
    let mut out = Vec::new();
    // Dead ends, grouped by kind and behaviour, smallest state first.
    let mut groups: Vec<(CexKind, u16, Bitset)> = Vec::new();
    for s in bad.ones() {
        let su = s as usize;
        let kind = if firing[su] == UNCOVERED {
            CexKind::Uncovered
        } else if g.succ(su).is_empty() {
            CexKind::Stuck
        } else {
            continue;
        };
        match groups.iter_mut().find(|(k, f, _)| *k == kind && *f == firing[su]) {
            Some((_, _, set)) => set.set(s),
            None => {
                let mut set = Bitset::new(model.n_valuations);
                set.set(s);
                groups.push((kind, firing[su], set));
            }
        }
    }
    for (kind, _, set) in &groups {
        let first = set.first_one().unwrap_or(0) as usize;
        out.push(Counterexample {
            kind: *kind,
            steps: vec![step(firing, first)],
            loop_start: None,
            labels: Vec::new(),
            region_states: set.count(),
            region: describe(model, set, space, 4),
        });
    }
    clock.check("counterexamples")?;
    // Traps: bottom SCCs of the bad subgraph with more than one state.
    for comp in bottom_sccs(g, bad) {
        if comp.len() < 2 {
            continue;
        }
        let mut set = Bitset::new(model.n_valuations);
        for &s in &comp {
            set.set(s as u64);
        }
        let start = comp[0] as usize;
        let cycle = shortest_cycle(g, &set, start);
        let steps: Vec<Step> = cycle.iter().map(|&s| step(firing, s)).collect();
        out.push(Counterexample {
            kind: CexKind::Trap,
            steps,
            loop_start: Some(0),
            labels: Vec::new(),
            region_states: set.count(),
            region: describe(model, &set, space, 4),
        });
        if out.len() >= max.max(1) * 4 {
            break;
        }
    }
    out.sort_by_key(|c| (c.steps.len(), c.kind, c.steps[0].state));
    out.truncate(max.max(1));
    Ok(out)
}

/// The shortest cycle through `start` inside `set`, as a path that ends
/// back at `start`.
fn shortest_cycle(g: &Graph, set: &Bitset, start: usize) -> Vec<usize> {
    let mut parent: HashMap<usize, usize> = HashMap::new();
    let mut queue = std::collections::VecDeque::new();
    for &t in g.succ(start) {
        let t = t as usize;
        if set.get(t as u64) && !parent.contains_key(&t) {
            parent.insert(t, start);
            queue.push_back(t);
        }
    }
    while let Some(s) = queue.pop_front() {
        if s == start {
            break;
        }
        for &t in g.succ(s) {
            let t = t as usize;
            if set.get(t as u64) && !parent.contains_key(&t) {
                parent.insert(t, s);
                queue.push_back(t);
            }
        }
    }
    let mut path = vec![start];
    let mut s = start;
    while let Some(&p) = parent.get(&s) {
        path.push(p);
        if p == start {
            break;
        }
        s = p;
        if path.len() > parent.len() + 2 {
            break;
        }
    }
    path.reverse();
    path
}

/// The bottom strongly connected components of the subgraph on `set`
/// (which is closed under successors), by an iterative Tarjan.
fn bottom_sccs(g: &Graph, set: &Bitset) -> Vec<Vec<u32>> {
    const NONE: u32 = u32::MAX;
    let n = g.off.len() - 1;
    let mut index = vec![NONE; n];
    let mut low = vec![0u32; n];
    let mut on_stack = Bitset::new(n as u64);
    let mut stack: Vec<u32> = Vec::new();
    let mut comp_of = vec![NONE; n];
    let mut comps: Vec<Vec<u32>> = Vec::new();
    let mut next = 0u32;
    for root in set.ones() {
        let root = root as usize;
        if index[root] != NONE {
            continue;
        }
        let mut call: Vec<(usize, usize)> = vec![(root, 0)];
        index[root] = next;
        low[root] = next;
        next += 1;
        stack.push(root as u32);
        on_stack.set(root as u64);
        while let Some(&mut (v, ref mut ei)) = call.last_mut() {
            let succ = g.succ(v);
            if *ei < succ.len() {
                let w = succ[*ei] as usize;
                *ei += 1;
                if index[w] == NONE {
                    index[w] = next;
                    low[w] = next;
                    next += 1;
                    stack.push(w as u32);
                    on_stack.set(w as u64);
                    call.push((w, 0));
                } else if on_stack.get(w as u64) {
                    low[v] = low[v].min(index[w]);
                }
            } else {
                call.pop();
                if let Some(&(u, _)) = call.last() {
                    low[u] = low[u].min(low[v]);
                }
                if low[v] == index[v] {
                    let id = comps.len() as u32;
                    let mut comp = Vec::new();
                    while let Some(w) = stack.pop() {
                        on_stack.clear(u64::from(w));
                        comp_of[w as usize] = id;
                        comp.push(w);
                        if w as usize == v {
                            break;
                        }
                    }
                    comp.sort_unstable();
                    comps.push(comp);
                }
            }
        }
    }
    comps
        .into_iter()
        .enumerate()
        .filter(|(id, comp)| {
            comp.iter()
                .all(|&s| g.succ(s as usize).iter().all(|&t| comp_of[t as usize] == *id as u32))
        })
        .map(|(_, c)| c)
        .collect()
}

/// A cover of `set` by at most `max` conjunctions (cubes), each grown
/// greedily sensor by sensor while it stays inside `set` (valuations outside
/// the space are don't-cares). Returns the formulas as text, with a last
/// line saying how many states are left when the cover is cut short.
pub fn describe(model: &Model, set: &Bitset, space: &Bitset, max: usize) -> Vec<String> {
    if model.n_valuations > 1 << 22 {
        return vec![format!("({} states; too many to describe)", set.count())];
    }
    let (cubes, rest) = cover(model, set, space, max);
    let mut out: Vec<String> = cubes.iter().map(|f| model.formula_text(f)).collect();
    if rest > 0 {
        out.push(format!("... and {rest} more states"));
    }
    out
}

/// The cubes of [`describe`] as formulas, and how many states of `set`
/// they leave out (0 when the cover is complete).
pub fn cover(model: &Model, set: &Bitset, space: &Bitset, max: usize) -> (Vec<crate::model::Formula>, u64) {
    use crate::model::{Formula, SensorId, ValueSet};
    let mut allowed = space.clone();
    allowed.negate();
    allowed.or_with(set);
    let mut rest = set.clone();
    let mut out = Vec::new();
    let mut digits = Vec::new();
    while let Some(s) = rest.first_one() {
        if out.len() == max {
            return (out, rest.count());
        }
        model.decode(s, &mut digits);
        let mut cube: Vec<ValueSet> = model
            .sensors
            .iter()
            .zip(&digits)
            .map(|(sn, &v)| ValueSet::single(sn.domain.size(), v))
            .collect();
        let cube_set = |cube: &[ValueSet]| {
            let mut b = Bitset::full(model.n_valuations);
            for (i, vs) in cube.iter().enumerate() {
                if !vs.is_full() {
                    b.and_with(&model.atom_set(SensorId(i as u32), vs));
                }
            }
            b
        };
        for i in 0..cube.len() {
            for v in 0..model.sensors[i].domain.size() as u32 {
                if cube[i].contains(v) {
                    continue;
                }
                let mut trial = cube.clone();
                trial[i].insert(v);
                if cube_set(&trial).is_subset_of(&allowed) {
                    cube = trial;
                }
            }
        }
        let covered = cube_set(&cube);
        rest.and_not_with(&covered);
        out.push(Formula::and(
            cube.into_iter()
                .enumerate()
                .filter(|(_, vs)| !vs.is_full())
                .map(|(i, vs)| Formula::In(SensorId(i as u32), vs))
                .collect(),
        ));
    }
    (out, 0)
}
