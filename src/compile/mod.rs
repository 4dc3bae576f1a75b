//! The compiler: behaviour networks (per-action rules) to the best reflex
//! action network, after the paper's compilation rules (1) to (4).
//!
//! The pipeline, in [`compile`]:
//! 1. policy: the best worst-case (strong) or shortest (fair) number of
//!    steps any policy can achieve from each state, and the actions that
//!    achieve it (Bellman fixpoints); or the proof that no policy reaches
//!    the goal from some states;
//! 2. candidates: behaviour variants "action until X = c" (rule 1),
//!    regression from the goal (rules 2 and 3) for the literal pools,
//!    stimuli as conjunctions of pool literals;
//! 3. search: the fewest behaviours, then literals, in priority order,
//!    whose network realises an optimal policy (rule 4), by branch and
//!    bound with LP bounds;
//! 4. emit and verify: the network goes through the independent verifier.

pub mod bound;
pub mod budget;
pub mod candidates;
pub mod emit;
pub mod exact;
pub mod expected;
pub mod explain;
pub mod forced;
pub mod policy;
pub mod race;
pub mod repair;
pub mod search;

use crate::bitset::Bitset;
use crate::model::Model;
use crate::ran::{Behaviour, Ran};
use crate::verify::{self, Report, VerifyOptions};
pub use budget::Budget;
use candidates::Candidate;
use policy::{ActionGraph, Class, Optimum};
use search::{Found, SearchOptions, SearchStats};
use std::time::Instant;

/// Compiler options; each has a default and a range.
#[derive(Clone, Debug)]
pub struct CompileOptions {
    /// Literals in a stimulus at most. Default 2; range 0 to 6.
    pub max_literals: usize,
    /// When the network relies on fairness and a terminating policy exists (built layer by layer)
    /// that no network of stimuli of `max_literals` literals realises, compile again with one
    /// literal more at a time, up to this many, and take the first network the verifier finds
    /// `terminating`. Default 3; range 0 to 6 (at most `max_literals`: off). The learner's gate
    /// compiles without it (`learn::gate::compile_options`): a widened compile takes several
    /// times as long.
    pub max_literals_for_termination: usize,
    /// When a terminating policy built layer by layer exists that no network of the search space
    /// realises, realise it exactly by a decision list whose stimuli may have any number of
    /// literals (`compile::exact`), before compiling again with wider stimuli. Default on
    /// (`--no-exact-realisation`: off, the widening alone).
    pub realise_exactly: bool,
    /// Literals in a variant's pool at most. Default 16; range 1 to 64.
    pub max_pool: usize,
    pub search: SearchOptions,
    /// When some states have no policy: compile for the others, and mark
    /// the network's domain (`--partial`). Default off.
    pub partial: bool,
    /// When the fair class's best network is not `terminating`, search the fair class again for
    /// the best network that is (every complete network of that search is verified). Default on.
    pub search_terminating: bool,
    /// When that search finds no terminating network, repair the fair policy into one
    /// (`compile::repair`; at most [`repair::MAX_REPAIR_CHECKS`] termination checks). Default off
    /// (`--repair-terminating`): on the specs measured it has not yet given a network, and it can
    /// add 1.5 s to a compile of 0.3 s.
    pub repair_terminating: bool,
    /// When the network is `fair` and relies on fairness, change the decisions that wait on a race a
    /// deterministic plant can lose for ever (`compile::race`) and realise the changed policy.
    /// Default on (`--keep-races`: off).
    pub repair_races: bool,
    /// With `repair_races`, repair the races through a `possible` outcome too (the undoing
    /// decision changes: docs/compiler.md, "Races"); when that repair is not taken, the firm races
    /// are repaired alone. Default on (`--keep-possible-races`: off). The learner's gate compiles
    /// without it (`learn::gate::compile_options`).
    pub repair_possible_races: bool,
    /// Where some states have no firm way to the goal, decide them so that every run must leave
    /// them (forced progress, `compile::forced`). Default on (`--no-forced-progress`: off).
    pub forced_progress: bool,
    /// Stop (with the memory limit) when the action graph and the candidates together would hold
    /// more than this many bytes. Default [`crate::verify::DEFAULT_MAX_MEMORY`] (8 GiB); range 1 up.
    pub max_memory: u64,
}

impl Default for CompileOptions {
    fn default() -> Self {
        CompileOptions {
            max_literals: 2,
            max_literals_for_termination: 3,
            realise_exactly: true,
            max_pool: 16,
            search: SearchOptions::default(),
            partial: false,
            search_terminating: true,
            repair_terminating: false,
            repair_races: true,
            repair_possible_races: true,
            forced_progress: true,
            max_memory: crate::verify::DEFAULT_MAX_MEMORY,
        }
    }
}

/// A network built as a decision list for a policy the search space cannot realise
/// (`compile::exact`).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct ExactList {
    /// Why the search space has no network for the policy.
    pub why: String,
    /// The most literals of a stimulus in the list.
    pub most_literals: usize,
}

/// Whether the optimum was proven.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
#[serde(tag = "status", rename_all = "snake_case")]
pub enum Optimality {
    /// No network of the search space is better.
    Proven,
    /// A limit stopped the search: the network is the best found; no
    /// network has fewer than `lower_bound` behaviours.
    Unproven {
        lower_bound: usize,
        reason: search::SearchStop,
    },
    /// No network of the search space realises an optimal policy; this is
    /// the smallest one (proven, or best found) among the networks whose
    /// every decision is a correct one (its action keeps the goal reachable
    /// and can get closer to it) costing at most `slack` expected steps
    /// more than the optimal decision (`None`: any correct decision).
    Relaxed { slack: Option<u32>, proven: bool },
    /// The strong class's search ended without a network (`strong_search` says why), and the fair
    /// class's search found one that verifies strong: a strong network, not proven the best one.
    FoundByFairSearch { strong_search: String },
    /// The fair class's best network relies on fairness (it is not `terminating`): this is the
    /// network with the fewest expected steps among the terminating ones whose decisions respect
    /// progress (proven, or the best found before `reason` stopped the search).
    Terminating {
        proven: bool,
        reason: Option<search::SearchStop>,
        /// The expected steps of the fair network it replaces.
        fair_steps: f64,
    },
    /// The fair class's best network relies on fairness and the search found no terminating
    /// network near the fair optimum (`searched` says why): this network realises the fair
    /// network's policy with `changes` decisions changed until SIEVE breaks every cycle
    /// (`compile::repair`). Terminating, and not claimed to be the best terminating network.
    Repaired {
        changes: usize,
        searched: String,
        /// The expected steps of the fair network it replaces.
        fair_steps: f64,
    },
    /// The fair class's best network relies on fairness and the search found no terminating
    /// network near the fair optimum (`searched` says why): this network realises a terminating
    /// policy built bottom up, layer by layer as SIEVE takes a loop apart (`compile::repair::
    /// layered`), each state's action the best by expected steps among those that fit. Terminating,
    /// and not claimed to be the best terminating network.
    Layered {
        searched: String,
        /// The expected steps of the fair network it replaces.
        fair_steps: f64,
        /// Where no network of the search space realises that policy, the network is a decision
        /// list built for it (`compile::exact`).
        exact: Option<ExactList>,
    },
    /// The fair class's network relies on fairness and waits on races (`compile::race`): this
    /// network realises its policy with `changes` decisions changed so that it waits on none it
    /// could avoid. Not claimed to be the best such network.
    RaceFree {
        changes: usize,
        /// The expected steps of the fair network it replaces.
        fair_steps: f64,
    },
}

/// The slacks tried, in order, when no network realises an optimal policy.
pub const RELAXED_SLACKS: [Option<u32>; 2] = [Some(2), None];

/// The node budget of each relaxed search.
pub const RELAXED_MAX_NODES: u64 = 2_000;

/// The node budget of the second phase run from the relaxed list (each complete list costs a policy
/// evaluation and each node a pass over every candidate: on the learned rover, 6 686 candidates,
/// about 56 ms a node).
pub const RELAXED_IMPROVE_NODES: u64 = 300;

/// The node budget of the search for a terminating network (each complete network is verified; the
/// nodes cost as above).
pub const TERMINATING_MAX_NODES: u64 = 300;

/// The optimum with its best actions widened to every correct action whose
/// one-step value is within `slack` of the optimal one.
#[allow(clippy::needless_range_loop)] // indexes several per-state tables at once
fn relaxed(graph: &ActionGraph, opt: &Optimum, slack: Option<u32>) -> Optimum {
    let (qa, v) = policy::lookahead(graph, opt);
    let mut r = opt.clone();
    for s in 0..opt.value.len() {
        if !opt.solvable(s) || opt.value[s] == 0 {
            continue;
        }
        for a in 0..graph.n_actions {
            if opt.safe[s] >> a & 1 == 0 || !qa[a][s].is_finite() {
                continue;
            }
            let closer = graph.firm(s, a).iter().any(|&t| opt.value[t as usize] < opt.value[s]);
            let near = slack.is_none_or(|k| qa[a][s] <= v[s] + f64::from(k));
            if closer && near {
                r.best[s] |= 1 << a;
            }
        }
    }
    r
}

/// A compiled network with its proof obligations and numbers.
pub struct Compiled {
    pub ran: Ran,
    pub class: Class,
    pub optimality: Optimality,
    /// The steps objective summed over all states, as achieved by the
    /// network and proven the least any policy achieves: worst-case steps
    /// for strong networks, expected steps with equally likely outcomes for
    /// fair ones.
    pub optimal_steps: f64,
    /// The steps the network achieves: equal to `optimal_steps` unless no
    /// network of the space realises an optimal policy (the second phase).
    pub steps: f64,
    pub n_behaviours: usize,
    pub n_literals: usize,
    pub report: Report,
    pub stats: Stats,
    /// Why the strong class was not used, when the network is fair.
    pub strong_note: Option<String>,
    /// Why no terminating network replaced a fair one that relies on fairness, when none did.
    pub termination_note: Option<String>,
    /// The rules in the way of a terminating policy, when the layers left states undecided.
    pub termination_blockers: Option<repair::Blockers>,
    /// A terminating policy was built layer by layer, but no network of the search space realised
    /// it (the space may be too narrow: [`CompileOptions::max_literals_for_termination`]).
    pub terminating_policy_unrealised: bool,
    /// The stimuli's literal limit was raised from `.0` to `.1` to realise a terminating policy
    /// ([`CompileOptions::max_literals_for_termination`]).
    pub literals_widened: Option<(usize, usize)>,
    /// The network is a decision list built for the layers' terminating policy, beyond the search
    /// space ([`CompileOptions::realise_exactly`]; also where it then verifies `strong`).
    pub decision_list: Option<ExactList>,
    /// The race repair, when the network relied on fairness and had races (`compile::race`).
    pub races: Option<RaceRepair>,
    /// The states the fair class reaches only by forced progress, when there are any
    /// (`compile::forced`).
    pub forced: Option<forced::ForcedRegion>,
}

#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct Stats {
    pub n_variants: usize,
    pub n_candidates: usize,
    pub search: SearchStats,
    pub root_lower_bound: usize,
    pub timings_ms: Vec<(String, f64)>,
    /// How the policy iteration of the fair expected steps ended (its stop reason, when it hit
    /// [`policy::MAX_POLICY_ROUNDS`] or a component too large for the exact solve did not
    /// converge).
    pub expected_steps: Option<policy::PolicyIteration>,
}

/// Why no network came out. `Display` is the one wording of each failure
/// (the CLI and adaptation both print it); [`Failure::details`] gives the
/// evidence and hints, one line each.
#[derive(Debug, thiserror::Error)]
pub enum Failure {
    /// From these states no policy over the spec's actions keeps the goal
    /// reachable: no network of any shape can work there.
    #[error(
        "no network exists: from {} no policy over these actions keeps the goal reachable",
        crate::text::count(*n_states, "state", "states")
    )]
    NoPolicy {
        n_states: u64,
        region: Vec<String>,
        /// The spec has `possible` rules, whose outcomes no policy may rely on.
        possible: bool,
        /// Why forced progress gave no network, when it gave one the verifier rejected (the compile
        /// then ran without it).
        forced_rejected: Option<String>,
    },
    /// A policy exists, but no network of the search space realises an
    /// optimal one; `uncovered` lists states no candidate handles.
    #[error("no network found in the search space: {detail}")]
    NoNetworkInSpace { uncovered: Vec<String>, detail: String },
    /// A limit stopped the search before any network was found.
    #[error("stopped by the {reason} during {phase} before any network was found{}", needed(*lower_bound))]
    Stopped {
        reason: search::SearchStop,
        /// The phase the limit stopped, as `the policy phase` or `the search`.
        phase: &'static str,
        lower_bound: usize,
    },
    /// The verifier could not run (a limit of its own).
    #[error("the verifier stopped: {0}")]
    Verify(verify::StopReason),
    /// The spec is outside what the compiler handles.
    #[error("{0}")]
    Unsupported(String),
}

/// "(at least N behaviours are needed)", when a bound is known.
fn needed(lower_bound: usize) -> String {
    if lower_bound == 0 {
        String::new()
    } else {
        format!(" (at least {lower_bound} behaviours are needed)")
    }
}

impl Failure {
    /// The evidence and the hint, as indented lines.
    pub fn details(&self) -> Vec<String> {
        match self {
            Failure::NoPolicy {
                region,
                possible,
                forced_rejected,
                ..
            } => region
                .iter()
                .map(|r| format!("  from: {r}"))
                .chain(possible.then(|| {
                    "  note: `possible` outcomes are never relied on, but by forced progress (where no run can stay without one: docs/semantics.md)"
                        .to_string()
                }))
                .chain(forced_rejected.as_ref().map(|why| format!("  note: {why}")))
                .chain(std::iter::once(
                    "  help: --partial compiles a network for the other states".to_string(),
                ))
                .collect(),
            Failure::NoNetworkInSpace { uncovered, .. } => uncovered
                .iter()
                .map(|r| format!("  no candidate handles: {r}"))
                .chain(std::iter::once(
                    "  help: allow longer stimuli with --max-literals".to_string(),
                ))
                .collect(),
            Failure::Stopped { reason, .. } => vec![match reason {
                search::SearchStop::NodeLimit => "  help: raise --max-nodes (or --max-second-phase-nodes)",
                search::SearchStop::StallLimit => "  help: raise --max-stall-nodes",
                search::SearchStop::TimeLimit => "  help: raise --timeout",
                search::SearchStop::MemoryLimit => "  help: raise --max-memory, or shrink the state space",
            }
            .to_string()],
            Failure::Verify(_) | Failure::Unsupported(_) => Vec::new(),
        }
    }

    /// The failure in one line, with the states it concerns: for logs.
    pub fn one_line(&self) -> String {
        match self {
            Failure::NoPolicy { region, .. } if !region.is_empty() => format!("{self} (from: {})", region.join("; ")),
            _ => self.to_string(),
        }
    }
}

/// What every phase after the policy reads: the spec's states and the
/// candidates.
struct Problem<'a> {
    model: &'a Model,
    opts: &'a CompileOptions,
    /// When `--timeout` runs out: one deadline for the whole compile, so
    /// that every phase and every search gets only what is left.
    deadline: Option<Instant>,
    space: Bitset,
    goal: Bitset,
    graph: ActionGraph,
    cands: Vec<Candidate>,
    /// The states the network must handle (all, or the domain of a partial
    /// network), and of them the non-goal ones.
    solvable: Bitset,
    live: Bitset,
}

impl Problem<'_> {
    /// The search budgets with the time that is left.
    fn search_options(&self) -> search::SearchOptions {
        search::SearchOptions {
            time_limit: self.deadline.map(|d| {
                d.saturating_duration_since(Instant::now())
                    .max(std::time::Duration::from_millis(1))
            }),
            ..self.opts.search.clone()
        }
    }
}

/// Fails with the time limit when the deadline has passed, in `phase`.
fn check_deadline(deadline: Option<Instant>, phase: &'static str) -> Result<(), Failure> {
    match deadline {
        Some(d) if Instant::now() >= d => Err(Failure::Stopped {
            reason: search::SearchStop::TimeLimit,
            phase,
            lower_bound: 0,
        }),
        _ => Ok(()),
    }
}

/// Why one class gave no network: the failure to report if no class does,
/// and, for the strong class, the note to print.
struct ClassMiss {
    failure: Failure,
    strong_note: Option<String>,
}

/// The pipeline: policy (Bellman fixpoints), candidates, search per class
/// (strong before fair), then the independent verifier on the emitted
/// network.
pub fn compile(model: &Model, opts: &CompileOptions) -> Result<Compiled, Failure> {
    let started = Instant::now();
    let mut result = compile_once(model, opts);
    // A terminating policy that the space's networks cannot realise: more literals per stimulus
    // give a finer partition of the states (a network of one behaviour per state realises any
    // policy), at the price of a larger search.
    let mut widened = opts.max_literals;
    let mut stopped = None;
    while widened < opts.max_literals_for_termination.min(6) {
        let Ok(c) = &result else { break };
        if !c.terminating_policy_unrealised {
            break;
        }
        // The time limit is the whole compile's: a wider compile gets what is left of it.
        let mut wider_opts = CompileOptions {
            max_literals: widened + 1,
            ..opts.clone()
        };
        if let Some(limit) = opts.search.time_limit {
            match limit.checked_sub(started.elapsed()) {
                Some(left) if !left.is_zero() => wider_opts.search.time_limit = Some(left),
                _ => break,
            }
        }
        widened += 1;
        let wider = compile_once(model, &wider_opts);
        match wider {
            Ok(mut w) if matches!(w.report.verdict, verify::Verdict::Terminating | verify::Verdict::Strong) => {
                w.literals_widened = Some((opts.max_literals, widened));
                return Ok(w);
            }
            Ok(w) if w.terminating_policy_unrealised => {}
            Ok(_) => break,
            Err(e) => {
                stopped = Some(e.one_line());
                break;
            }
        }
    }
    if widened > opts.max_literals {
        if let Ok(c) = &mut result {
            c.termination_note = c.termination_note.take().map(|n| match &stopped {
                Some(why) => format!("{n}; compiled again with stimuli of up to {widened} literals, which ended without a network: {why}"),
                None => format!("{n}; compiled again with stimuli of up to {widened} literals: no terminating network either"),
            });
        }
    }
    result
}

/// [`compile`] with the options' literal limit, the verifier's last word on forced progress
/// included.
fn compile_once(model: &Model, opts: &CompileOptions) -> Result<Compiled, Failure> {
    let result = compile_with(model, opts);
    // The verifier has the last word on forced progress too: a network it rejects is not emitted,
    // and the compile runs again without it (the construction is meant to make that never happen).
    let rejected = match &result {
        Ok(c) if c.forced.is_some() && !c.report.verdict.is_pass() => Some(format!(
            "forced progress gave a network the verifier finds {} (not taken; compiled without forced progress)",
            c.report.verdict.as_str()
        )),
        _ => None,
    };
    let Some(why) = rejected else { return result };
    let again = compile_with(
        model,
        &CompileOptions {
            forced_progress: false,
            ..opts.clone()
        },
    );
    match again {
        Ok(mut c) => {
            c.termination_note = Some(match c.termination_note {
                Some(n) => format!("{n}; {why}"),
                None => why,
            });
            Ok(c)
        }
        Err(Failure::NoPolicy {
            n_states,
            region,
            possible,
            ..
        }) => Err(Failure::NoPolicy {
            n_states,
            region,
            possible,
            forced_rejected: Some(why),
        }),
        Err(e) => Err(e),
    }
}

fn compile_with(model: &Model, opts: &CompileOptions) -> Result<Compiled, Failure> {
    let mut lap = {
        let mut last = Instant::now();
        move |stats: &mut Stats, name: &str| {
            let now = Instant::now();
            stats
                .timings_ms
                .push((name.to_string(), (now - last).as_secs_f64() * 1000.0));
            last = now;
        }
    };
    let mut stats = Stats::default();
    if model.actions.len() > 64 {
        return Err(Failure::Unsupported(format!(
            "the spec has {} actions; the compiler handles at most 64",
            model.actions.len()
        )));
    }
    let deadline = opts.search.time_limit.map(|l| Instant::now() + l);
    let budget = Budget {
        deadline,
        max_bytes: opts.max_memory,
    };
    let stopped = |phase: &'static str| {
        move |reason| Failure::Stopped {
            reason,
            phase,
            lower_bound: 0,
        }
    };
    let space = model.space_set();
    let mut goal = model.eval_set(&model.goal);
    goal.and_with(&space);
    let graph = ActionGraph::build(model, &space, &goal, &budget).map_err(stopped("the policy phase"))?;
    check_deadline(deadline, "the policy phase")?;
    let strong = policy::strong(model, &graph, &space, &goal);
    check_deadline(deadline, "the policy phase")?;
    // The fair class's expected steps are solved only when that class is searched.
    let fair_region = policy::fair_region(model, &graph, &space, &goal);
    lap(&mut stats, "policy");
    check_deadline(deadline, "the policy phase")?;
    // The candidates' bitsets share the budget with the action graph, which is kept.
    let cand_budget = Budget {
        max_bytes: budget.max_bytes.saturating_sub(graph.bytes()),
        ..budget
    };
    let cands = candidates::candidates(model, &space, &goal, opts.max_literals, opts.max_pool, &cand_budget)
        .map_err(stopped("the candidate phase"))?;
    stats.n_variants = candidates::variants(model).len();
    stats.n_candidates = cands.len();
    lap(&mut stats, "candidates");
    check_deadline(deadline, "the candidate phase")?;
    // States with no firm way to the goal: decide what can be decided so that no run stays there.
    let extended = opts
        .forced_progress
        .then(|| forced::extend(model, &graph, &space, &goal, &fair_region, &takeable_of(model, &cands)))
        .flatten();
    let (graph, fair_region, forced) = match extended {
        Some((g, f, found)) => {
            lap(&mut stats, "forced progress");
            (g, f, Some(found))
        }
        None => (graph, fair_region, None),
    };
    let (solvable, domain) = solvable_region(model, opts, &space, &fair_region)?;
    let mut live = solvable.clone();
    live.and_not_with(&goal);
    let mut p = Problem {
        model,
        opts,
        deadline,
        space,
        goal,
        graph,
        cands,
        solvable,
        live,
    };
    let mut strong_note = no_strong_note(&p, &strong);
    let classes: Vec<Class> = if strong_note.is_none() {
        vec![Class::Strong, Class::Fair]
    } else {
        vec![Class::Fair]
    };
    let fair_cell = std::cell::OnceCell::new();
    let mut last_failure = None;
    for class in classes {
        let opt = match class {
            Class::Strong => &strong,
            Class::Fair => fair_cell.get_or_init(|| {
                let f = policy::fair_expected(&p.graph, fair_region.clone(), &p.goal);
                lap(&mut stats, "policy (expected steps)");
                f
            }),
        };
        let (list, optimality) = match search_class(&p, opt, &mut stats, &mut lap) {
            Ok(found) => found,
            Err(miss) => {
                strong_note = miss.strong_note.or(strong_note);
                last_failure = Some(miss.failure);
                continue;
            }
        };
        // A list as the network it is, with the domain, through the independent verifier.
        let emit = |cands: &[Candidate], list: &[usize]| -> Result<(Ran, Report), Failure> {
            let mut ran = to_ran(model, cands, list);
            ran.domain = domain.clone();
            let report = verify::verify(model, &ran, &VerifyOptions::default()).map_err(Failure::Verify)?;
            Ok((ran, report))
        };
        let (mut ran, mut report) = emit(&p.cands, &list)?;
        lap(&mut stats, "verify");
        // Class order strong > terminating > fair: a fair network that relies on fairness gives way
        // to the best terminating one, if the space has one.
        let (mut list, mut optimality, mut termination_note) = (list, optimality, None);
        let mut termination_blockers = None;
        let mut terminating_policy_unrealised = false;
        let mut races: Option<RaceRepair> = None;
        let mut decision_list: Option<ExactList> = None;
        let relies_on_fairness = report.verdict == verify::Verdict::Fair && report.termination_unchecked.is_none();
        let has_quantities = crate::model::QuantityIndex::new(model).is_some_and(|q| !q.quantities.is_empty());
        if opt.class == Class::Fair && relies_on_fairness {
            let fair_steps = policy::evaluate(
                &p.graph,
                opt.class,
                &actions_of(&p.cands, &list, &p.live),
                &p.live,
                &p.goal,
            )
            .unwrap_or(f64::INFINITY);
            if !opts.search_terminating {
                termination_note = Some("the search for a terminating network is off".to_string());
            } else if !has_quantities {
                termination_note =
                    Some("the spec has no numeric sensor and no measure, so no network of it terminates".to_string());
            } else {
                match terminating_search(&p, opt, &list, &mut stats, &mut lap) {
                    Ok((better, mut how)) => {
                        // A decision list beyond the space: its behaviours join the candidates
                        // (after every index a list so far holds) once the verifier takes it.
                        let extra = match &mut how {
                            TerminatingFound::Layered {
                                exact: Some((extra, _)),
                                ..
                            } => std::mem::take(extra),
                            _ => Vec::new(),
                        };
                        let (better_ran, better_report) = if extra.is_empty() {
                            emit(&p.cands, &better)?
                        } else {
                            let all: Vec<Candidate> = p.cands.iter().chain(&extra).cloned().collect();
                            emit(&all, &better)?
                        };
                        // The verifier has the last word: a network it does not find terminating
                        // is not taken (and the note says so).
                        if matches!(
                            better_report.verdict,
                            verify::Verdict::Terminating | verify::Verdict::Strong
                        ) {
                            (list, ran, report) = (better, better_ran, better_report);
                            let most_literals = extra.iter().map(Candidate::n_literals).max().unwrap_or(0);
                            p.cands.extend(extra);
                            if let TerminatingFound::Layered {
                                exact: Some((_, why)), ..
                            } = &how
                            {
                                decision_list = Some(ExactList {
                                    why: why.clone(),
                                    most_literals,
                                });
                            }
                            let layered_exact = decision_list.clone();
                            optimality = match how {
                                TerminatingFound::Searched { proven, reason } => Optimality::Terminating {
                                    proven,
                                    reason,
                                    fair_steps,
                                },
                                TerminatingFound::Repaired { changes, searched } => Optimality::Repaired {
                                    changes,
                                    searched,
                                    fair_steps,
                                },
                                TerminatingFound::Layered { searched, exact } => Optimality::Layered {
                                    searched,
                                    fair_steps,
                                    exact: exact.and(layered_exact),
                                },
                            };
                        } else {
                            termination_note = Some(format!(
                                "the search's termination check accepted a network the verifier finds {} (not taken)",
                                better_report.verdict.as_str()
                            ));
                        }
                    }
                    Err(none) => {
                        termination_note = Some(none.note);
                        termination_blockers = none.blockers;
                        terminating_policy_unrealised = none.unrealised;
                    }
                }
            }
            // A fair network that still relies on fairness: take out the races it waits on.
            if opts.repair_races && report.verdict == verify::Verdict::Fair {
                // The least change first: both kinds of race, the undoing decisions changed only
                // where that leaves no race there; then where it may leave a firm one for the next
                // round; when neither is taken (none realises it, or the verifier rejects it), the
                // firm races alone, as before the other kind; then the races through `possible`
                // outcomes alone, strict, then not. The first taken is kept; when none is, the firm
                // races' failure is the one reported.
                let kinds: &[(bool, bool, bool)] = if opts.repair_possible_races {
                    &[
                        (true, true, true),
                        (true, true, false),
                        (true, false, true),
                        (false, true, true),
                        (false, true, false),
                    ]
                } else {
                    &[(true, false, true)]
                };
                let mut taken = None;
                let mut failure: Option<RaceRepair> = None;
                for &(firm, possible, strict) in kinds {
                    let repaired = race_free(&p, opt, &list, RaceKinds { firm, possible, strict });
                    lap(&mut stats, "races");
                    match repaired {
                        Ok(None) => {}
                        Ok(Some((better, found))) => {
                            let (better_ran, better_report) = emit(&p.cands, &better)?;
                            lap(&mut stats, "verify");
                            // The verifier has the last word, as for the terminating network.
                            if matches!(
                                better_report.verdict,
                                verify::Verdict::Fair | verify::Verdict::Terminating | verify::Verdict::Strong
                            ) {
                                taken = Some((better, better_ran, better_report, found));
                                break;
                            }
                            let found = RaceRepair {
                                not_taken: Some(format!(
                                    "the verifier finds the repaired network {}",
                                    better_report.verdict.as_str()
                                )),
                                ..found
                            };
                            if failure.is_none() || (firm && !possible) {
                                failure = Some(found);
                            }
                        }
                        Err(found) => {
                            if failure.is_none() || (firm && !possible) {
                                failure = Some(found);
                            }
                        }
                    }
                }
                let outcome = match taken {
                    Some(t) => Some(Ok(t)),
                    None => failure.map(Err),
                };
                match outcome {
                    None => {}
                    Some(Ok((better, better_ran, better_report, found))) => {
                        (list, ran, report) = (better, better_ran, better_report);
                        optimality = Optimality::RaceFree {
                            changes: found.changes,
                            fair_steps,
                        };
                        races = Some(RaceRepair { fair_steps, ..found });
                    }
                    Some(Err(found)) => races = Some(RaceRepair { fair_steps, ..found }),
                }
            }
        }
        // A network the fair class's search found may verify strong, when the strong class's search
        // ended without one (a limit stopped it): it is then a strong network, measured by
        // worst-case steps, and not proven the best of its class.
        let mut class = opt.class;
        let mut class_opt = opt;
        if opt.class == Class::Fair && report.verdict == verify::Verdict::Strong {
            class = Class::Strong;
            class_opt = &strong;
            optimality = Optimality::FoundByFairSearch {
                strong_search: last_failure.as_ref().map(|f| f.one_line()).unwrap_or_default(),
            };
            // The optimality line says why the strong search gave nothing; the note would contradict
            // a strong result.
            strong_note = None;
        }
        let (n_behaviours, n_literals) = search::cost(&p.cands, &list);
        let optimal_steps = match class {
            Class::Strong => p.solvable.ones().map(|s| f64::from(class_opt.value[s as usize])).sum(),
            Class::Fair => p.solvable.ones().map(|s| class_opt.expected[s as usize]).sum(),
        };
        let steps = policy::evaluate(&p.graph, class, &actions_of(&p.cands, &list, &p.live), &p.live, &p.goal)
            .unwrap_or(f64::INFINITY);
        stats.expected_steps = fair_cell.get().and_then(|f| f.iteration);
        return Ok(Compiled {
            ran,
            class,
            optimality,
            optimal_steps,
            steps,
            n_behaviours,
            n_literals,
            report,
            stats,
            strong_note,
            termination_note,
            termination_blockers,
            terminating_policy_unrealised,
            literals_widened: None,
            decision_list,
            races,
            forced,
        });
    }
    Err(last_failure.unwrap_or(Failure::Unsupported("no class to compile".into())))
}

/// The second phase's search over the lists that respect progress, bounded by the Bellman optimum
/// of `opt`, keeping the complete lists `evaluate` accepts (with their steps): at most
/// `max_nodes` second-phase nodes (when given), from `incumbent` (when given). Returns the best
/// list and the limit that stopped the search; its nodes are counted in `gstats`.
fn general_search(
    p: &Problem<'_>,
    opt: &Optimum,
    evaluate: &dyn Fn(&[usize]) -> Option<f64>,
    accept: Option<search::Accept<'_>>,
    max_nodes: Option<u64>,
    incumbent: Option<(search::GeneralCost, Vec<usize>)>,
    gstats: &mut SearchStats,
) -> (Option<(search::GeneralCost, Vec<usize>)>, Option<search::SearchStop>) {
    let progress = progress_sets(p);
    let (qa, v) = policy::lookahead(&p.graph, opt);
    // The strong class's bound: the minimax optimum with the decided states' actions fixed.
    let partial_strong = (opt.class == Class::Strong).then(|| policy::PartialStrong::new(&p.graph, &p.goal, &p.live));
    let partial = partial_strong.as_ref().map(|ps| move |fixed: &[u16]| ps.bound(fixed));
    let general = search::General {
        cands: &p.cands,
        progress: &progress,
        qa: &qa,
        v: &v,
        evaluate,
        accept,
        refine: partial.as_ref().map(|f| f as &dyn Fn(&[u16]) -> Option<f64>),
    };
    let mut budget = p.search_options();
    if let Some(n) = max_nodes {
        budget.max_second_phase_nodes = budget.max_second_phase_nodes.min(n);
    }
    search::search_general_from(&general, &p.live, &budget, gstats, incumbent)
}

/// A lower bound on the behaviours of any list of the second phase's space (decisions that respect
/// progress): the first phase's bounds with the progress sets as the correct sets. The phase-1
/// bound does not hold there (its correct sets are smaller).
fn second_phase_lower_bound(p: &Problem<'_>) -> usize {
    search::lower_bound(&p.cands, &progress_sets(p), &p.live).unwrap_or(0)
}

/// Per candidate, where it is active and can make progress: the states it may decide in the
/// second phase's space.
fn progress_sets(p: &Problem<'_>) -> Vec<Bitset> {
    progress_sets_of(&p.cands)
}

/// [`progress_sets`] of a list of candidates.
fn progress_sets_of(cands: &[Candidate]) -> Vec<Bitset> {
    cands
        .iter()
        .map(|c| {
            let mut pr = c.active.clone();
            pr.and_with(&c.progress);
            pr
        })
        .collect()
}

/// Why [`terminating_search`] found no network: the note the output prints, and the rules in the
/// way when the layers left states undecided.
struct NoTerminating {
    note: String,
    blockers: Option<repair::Blockers>,
    /// A terminating policy exists (built layer by layer), but no network of the space realises it.
    unrealised: bool,
}

impl NoTerminating {
    fn note(note: &str) -> NoTerminating {
        NoTerminating {
            note: note.to_string(),
            blockers: None,
            unrealised: false,
        }
    }
}

/// The best terminating network of the fair class: the second phase's search (decisions that
/// respect progress, bounded by the Bellman optimum), with every complete network verified and
/// kept only when it is `terminating` or `strong`. The list, whether the search finished, and the
/// limit that stopped it; or, when none is found, why.
fn terminating_search(
    p: &Problem<'_>,
    opt: &Optimum,
    fair_list: &[usize],
    stats: &mut Stats,
    lap: &mut dyn FnMut(&mut Stats, &str),
) -> Result<(Vec<usize>, TerminatingFound), NoTerminating> {
    let memo = PolicyMemo::default();
    let evaluate = |list: &[usize]| memo.steps(p, Class::Fair, list);
    // The termination check runs only on a list that would be the best so far: SIEVE on the
    // labelled loop of its policy, the labelled successors of every state and action built once.
    // (The network returned goes through the independent verifier as always.)
    let Some(qi) = crate::model::QuantityIndex::new(p.model) else {
        return Err(NoTerminating::note(
            "the spec has too many numeric sensors and measures for the termination check",
        ));
    };
    let labels = verify::sieve::ActionLabels::build(p.model, &qi, &p.live, |t| p.space.get(t));
    let terminates = |list: &[usize]| {
        memo.terminates(p, list, |actions| {
            let g = labels.graph(|s| Some(actions[s as usize] as usize));
            matches!(verify::sieve::sieve(&g), verify::sieve::Termination::Terminates(_))
        })
    };
    let mut gstats = SearchStats::default();
    let (best, stop) = general_search(
        p,
        opt,
        &evaluate,
        Some(&terminates),
        Some(TERMINATING_MAX_NODES),
        None,
        &mut gstats,
    );
    stats.search.second_phase_nodes += gstats.second_phase_nodes;
    lap(stats, "search (terminating)");
    let searched = match (best, stop) {
        (Some((_, list)), reason) => {
            return Ok((
                list,
                TerminatingFound::Searched {
                    proven: reason.is_none(),
                    reason,
                },
            ))
        }
        (None, Some(reason)) => format!(
            "the search for a terminating network stopped by the {reason} after {} nodes before finding one",
            gstats.second_phase_nodes
        ),
        (None, None) => format!(
            "no network of the search space terminates ({} nodes searched)",
            gstats.second_phase_nodes
        ),
    };
    let nodes = labels.nodes();
    let allowed: Vec<u64> = nodes.iter().map(|&s| opt.safe[s as usize]).collect();
    // A network that realises a policy exactly, else one whose decisions each keep it terminating
    // (checked again, since such changes need not combine).
    // `choices`: the sets of actions per node to try in turn, each any combination of which the
    // policy allows.
    let realise =
        |stats: &mut Stats, lap: &mut dyn FnMut(&mut Stats, &str), choices: &[u64]| -> Result<Vec<usize>, String> {
            let found = realise_choices(p, opt, nodes, choices, u64::MAX);
            lap(stats, "search (terminating policy)");
            match found {
                Ok(list) if terminates(&list) => Ok(list),
                Ok(_) => Err("the network found for it does not terminate".to_string()),
                Err(why) => Err(why),
            }
        };
    // No terminating network near the fair optimum: build a terminating policy bottom up, layer by
    // layer, each state's action the best by the fair lookahead among those that fit.
    let (qa, _) = policy::lookahead(&p.graph, opt);
    let preference: Vec<Vec<usize>> = nodes
        .iter()
        .map(|&s| {
            let mut acts: Vec<usize> = (0..p.graph.n_actions).collect();
            acts.sort_by(|&x, &y| qa[x][s as usize].total_cmp(&qa[y][s as usize]).then(x.cmp(&y)));
            acts
        })
        .collect();
    // Only actions some candidate can take there (active, and able to make progress to its
    // `until`): a policy using another could not be realised by any network of the space.
    let takeable = takeable(p);
    let firm_rows = repair::firm_rows(&p.graph, nodes);
    let base_allowed: Vec<u64> = nodes
        .iter()
        .zip(&allowed)
        .map(|(&st, &a)| a & takeable[st as usize])
        .collect();
    // Each state's actions within `slack` expected steps of its best one: with a small slack the
    // layers cannot settle a state early on a poor action (turning in place where a plan is
    // needed) that later leaves it without a firm way to the goal; wider slacks come after.
    let mut layered_note = String::new();
    let mut last_layered = Vec::new();
    let mut unrealised = false;
    for slack in repair::LAYER_SLACKS {
        let mut layer_allowed: Vec<u64> = nodes
            .iter()
            .zip(&base_allowed)
            .map(|(&st, &m)| {
                let q = |a: usize| qa[a][st as usize];
                let best = (0..p.graph.n_actions)
                    .filter(|&a| m >> a & 1 == 1)
                    .map(q)
                    .fold(f64::INFINITY, f64::min);
                (0..p.graph.n_actions)
                    .filter(|&a| m >> a & 1 == 1 && q(a) <= best + slack)
                    .fold(0u64, |acc, a| acc | 1 << a)
            })
            .collect();
        if p.deadline.is_some_and(|d| std::time::Instant::now() >= d) {
            layered_note = "building a terminating policy layer by layer stopped by the time limit".to_string();
            break;
        }
        let mut layered = Vec::new();
        for _ in 0..repair::MAX_LAYER_ROUNDS {
            let (fitting, stranded) =
                repair::layered(&labels, &layer_allowed, &preference, &firm_rows, qi.quantities.len());
            layered = fitting;
            if stranded.is_empty() {
                break;
            }
            for i in stranded {
                let m = layer_allowed[i];
                let first = preference[i].iter().copied().find(|&a| m >> a & 1 == 1);
                layer_allowed[i] = match first {
                    Some(a) if m != 1 << a => 1 << a,
                    Some(a) => m & !(1u64 << a),
                    None => 0,
                };
            }
        }
        lap(stats, "layers (terminating)");
        let undecided = layered.iter().filter(|&&m| m == 0).count();
        last_layered.clone_from(&layered);
        if undecided == 0 {
            match realise(stats, lap, &layered) {
                Ok(list) => return Ok((list, TerminatingFound::Layered { searched, exact: None })),
                Err(why) if p.opts.realise_exactly => match exact_list(p, nodes, &layered, &labels) {
                    Ok(extra) => {
                        lap(stats, "decision list (terminating policy)");
                        let list = (p.cands.len()..p.cands.len() + extra.len()).collect();
                        return Ok((
                            list,
                            TerminatingFound::Layered {
                                searched,
                                exact: Some((extra, why)),
                            },
                        ));
                    }
                    Err(e) => {
                        lap(stats, "decision list (terminating policy)");
                        unrealised = true;
                        layered_note = format!("a terminating policy built layer by layer exists, but {why}, and {e}");
                    }
                },
                Err(why) => {
                    unrealised = true;
                    layered_note = format!("a terminating policy built layer by layer exists, but {why}");
                }
            }
        } else if layered_note.is_empty() || slack.is_infinite() {
            layered_note = format!(
                "building a terminating policy layer by layer left {} undecided",
                crate::text::count(undecided as u64, "state", "states")
            );
        }
    }
    let searched = format!("{searched}; {layered_note}");
    // What kept the layers from deciding the states they left (the widest slack's run), for the
    // reporter.
    let blockers = (!last_layered.is_empty() && last_layered.contains(&0)).then(|| {
        let undecided: Vec<bool> = last_layered.iter().map(|&m| m == 0).collect();
        let preferred: Vec<Option<usize>> = (0..nodes.len())
            .map(|i| preference[i].iter().copied().find(|&a| base_allowed[i] >> a & 1 == 1))
            .collect();
        repair::blockers(p.model, &qi, nodes, &undecided, &preferred, |t| p.space.get(t))
    });
    if !p.opts.repair_terminating {
        return Err(NoTerminating {
            note: searched,
            blockers,
            unrealised,
        });
    }
    // Repair the fair network's policy until SIEVE accepts it, then look for a network that
    // realises the repaired policy.
    let fair_actions = actions_of(&p.cands, fair_list, &p.live);
    let start: Vec<usize> = nodes.iter().map(|&s| usize::from(fair_actions[s as usize])).collect();
    let repaired = repair::repair(&labels, &start, &allowed, repair::MAX_REPAIR_CHANGES, p.deadline);
    lap(stats, "repair (terminating)");
    let repaired = match repaired {
        Ok(r) => r,
        Err(e) => {
            return Err(NoTerminating {
                note: format!("{searched}; {e}"),
                blockers,
                unrealised,
            })
        }
    };
    // The repaired policy exactly, else with each decision widened to the changes that alone keep
    // it terminating.
    let exact: Vec<u64> = repaired.actions.iter().map(|&a| 1u64 << a).collect();
    let found = realise(stats, lap, &exact).or_else(|_| {
        let wide = repair::alternatives(&labels, &repaired.actions, &allowed);
        realise(stats, lap, &wide)
    });
    match found {
        Ok(list) => Ok((
            list,
            TerminatingFound::Repaired {
                changes: repaired.changes,
                searched,
            },
        )),
        Err(why) => Err(NoTerminating {
            note: format!(
                "{searched}; the repaired policy ({} decisions changed) terminates, but {why}",
                repaired.changes
            ),
            blockers,
            unrealised,
        }),
    }
}

/// The actions some candidate can take in each valuation (active, and able to make progress to its
/// `until`), a bit per action: a policy using another could not be realised by any network.
fn takeable(p: &Problem<'_>) -> Vec<u64> {
    takeable_of(p.model, &p.cands)
}

/// [`takeable`] before there is a problem.
fn takeable_of(model: &Model, cands: &[Candidate]) -> Vec<u64> {
    let mut takeable = vec![0u64; model.n_valuations as usize];
    for (c, set) in cands.iter().zip(progress_sets_of(cands)) {
        for st in set.ones() {
            takeable[st as usize] |= 1 << c.variant.action.idx();
        }
    }
    takeable
}

/// A decision list beyond the search space's candidates that takes, in each state of `nodes`, one
/// of the actions of `choices` (a bit per action; [`exact::decision_list`]), checked to terminate
/// by SIEVE on `labels` (the verifier checks the network again, as every network).
fn exact_list(
    p: &Problem<'_>,
    nodes: &[u64],
    choices: &[u64],
    labels: &verify::sieve::ActionLabels,
) -> Result<Vec<Candidate>, String> {
    // Every candidate of a variant has the variant's progress set.
    let mut by_variant: std::collections::BTreeMap<candidates::Variant, &Bitset> = std::collections::BTreeMap::new();
    for c in &p.cands {
        by_variant.entry(c.variant).or_insert(&c.progress);
    }
    let variants: Vec<(candidates::Variant, Bitset)> = by_variant.into_iter().map(|(v, b)| (v, b.clone())).collect();
    let mut allowed = vec![0u64; p.model.n_valuations as usize];
    for (&s, &m) in nodes.iter().zip(choices) {
        allowed[s as usize] = m;
    }
    let list = exact::decision_list(p.model, &p.space, &p.goal, &variants, &p.live, &|s| allowed[s as usize]).map_err(
        |e| {
            format!(
                "no variant may decide {} with an action the policy allows there",
                p.model.state_text(e.state)
            )
        },
    )?;
    let all: Vec<usize> = (0..list.len()).collect();
    let actions = actions_of(&list, &all, &p.live);
    let g = labels.graph(|s| Some(actions[s as usize] as usize));
    if matches!(verify::sieve::sieve(&g), verify::sieve::Termination::Terminates(_)) {
        Ok(list)
    } else {
        Err("the decision list built for it does not terminate".to_string())
    }
}

/// The fewest behaviours whose network takes, in each state of `nodes`, one of the actions of
/// `choices` (a bit per action).
fn realise_choices(
    p: &Problem<'_>,
    opt: &Optimum,
    nodes: &[u64],
    choices: &[u64],
    max_nodes: u64,
) -> Result<Vec<usize>, String> {
    let mut target = opt.clone();
    for (i, &s) in nodes.iter().enumerate() {
        target.best[s as usize] = choices[i];
    }
    let corr = correct_sets(&p.cands, &target);
    let mut budget = p.search_options();
    budget.max_nodes = budget.max_nodes.min(max_nodes);
    let (found, _, _) = search::search(&p.cands, &corr, &p.live, &budget);
    match found {
        Found::Optimal(list) | Found::Stopped { best: Some(list), .. } => Ok(list),
        Found::Stopped { best: None, reason, .. } => Err(format!(
            "the search for a network that realises it stopped by the {reason}"
        )),
        Found::None => Err("no network of the search space realises it".to_string()),
    }
}

/// Whether a firm rule of action `a` itself (not an event during it) gives state `s` a successor:
/// a decision that only an event (a bump) makes progress from counts on hitting something.
fn own_firm(p: &Problem<'_>, s: u64, a: usize) -> bool {
    let mut scratch = Vec::new();
    let mut digits = Vec::new();
    p.model.decode(s, &mut digits);
    p.model.actions[a].rules.iter().any(|r| {
        if r.possible || r.origin != crate::model::Origin::Action || !r.cond.eval(&digits) {
            return false;
        }
        let mut any = false;
        crate::model::RuleKernel::new(p.model, r).successors(s, |t| p.space.get(t), &mut scratch, &mut |_| any = true);
        any
    })
}

/// Which races one attempt of the race repair takes out: the firm ones, those through a `possible`
/// outcome, and whether the latter's undoing decision must leave no firm race where it changes
/// (`strict`) or may leave one for the next round.
#[derive(Clone, Copy, Debug)]
struct RaceKinds {
    firm: bool,
    possible: bool,
    strict: bool,
}

/// The fair network with the races `kinds` names taken out ([`race`]): round by round (at most
/// [`MAX_RACE_ROUNDS`]), each firm race's decision is changed to the best other action by the fair
/// lookahead that is no race there and that a firm rule of the action itself moves on from there
/// ([`own_firm`]; else the decision on the other side, [`undo_side`]), each race through a
/// `possible` outcome has its undoing decision changed, and the changed policy is realised by the
/// first phase's search. `Ok(None)`: the network has no race of those kinds. `Err`: the races
/// found, and why no network was taken (`not_taken`).
fn race_free(
    p: &Problem<'_>,
    opt: &Optimum,
    list: &[usize],
    RaceKinds { firm, possible, strict }: RaceKinds,
) -> Result<Option<(Vec<usize>, RaceRepair)>, RaceRepair> {
    let Some(qi) = crate::model::QuantityIndex::new(p.model) else {
        return Ok(None);
    };
    let labels = verify::sieve::ActionLabels::build(p.model, &qi, &p.live, |t| p.space.get(t));
    let nodes = labels.nodes().to_vec();
    let (qa, _) = policy::lookahead(&p.graph, opt);
    let takeable = takeable(p);
    let live_states: Vec<usize> = p.live.ones().map(|s| s as usize).collect();
    // Per node, the actions a repair has taken away (the races' decisions so far).
    let mut banned = vec![0u64; nodes.len()];
    let mut found = RaceRepair::default();
    let mut current = list.to_vec();
    let mut firm_at_start = 0;
    for round in 0..MAX_RACE_ROUNDS {
        let actions = actions_of(&p.cands, &current, &p.live);
        let mut steps = vec![0.0f64; p.model.n_valuations as usize];
        expected::solve(
            &live_states,
            |s| p.graph.outcomes(s, usize::from(actions[s])),
            &mut steps,
        );
        let local: Vec<usize> = nodes.iter().map(|&s| usize::from(actions[s as usize])).collect();
        let policy = race::Policy {
            model: p.model,
            labels: &labels,
            graph: &p.graph,
            action: &local,
            steps: &steps,
        };
        let firm_races = policy.races();
        if round == 0 {
            firm_at_start = firm_races.len();
        }
        // A repair of the races through `possible` outcomes alone changes undoing decisions,
        // which may make firm races of their own that no later round looks at: such a network is
        // not taken (seed 14 of specs/learn/rover-all.bnet in session 22: the repair made one on
        // the turns beside the lander, and 41% of the missions livelocked there).
        if !firm && round > 0 && firm_races.len() > firm_at_start {
            return Err(RaceRepair {
                not_taken: Some(format!(
                    "repairing the races through `possible` outcomes alone would leave {} firm race(s) where the fair network had {firm_at_start}",
                    firm_races.len()
                )),
                ..found
            });
        }
        let races = if firm { firm_races } else { Vec::new() };
        if round == 0 {
            found.races = races.len();
            found.race_states = races.iter().map(|&i| nodes[i]).collect();
        }
        let mut choices: Vec<u64> = local.iter().map(|&a| 1u64 << a).collect();
        let mut changed = 0;
        let mut left = 0;
        // The decisions changed on the other side of a race, and the bans that added.
        let mut undone: Vec<(usize, u64)> = Vec::new();
        for &i in &races {
            let s = nodes[i] as usize;
            if banned[i] >> local[i] & 1 == 1 {
                // Taken away before, and the realised network took it again: leave it.
                left += 1;
                continue;
            }
            banned[i] |= 1 << local[i];
            let allowed = opt.safe[s] & takeable[s] & !banned[i];
            let mut alternatives: Vec<usize> = (0..p.graph.n_actions)
                .filter(|&a| allowed >> a & 1 == 1 && own_firm(p, s as u64, a))
                .collect();
            alternatives.sort_by(|&x, &y| qa[x][s].total_cmp(&qa[y][s]).then(x.cmp(&y)));
            match alternatives.into_iter().find(|&a| policy.race(i, a).is_none()) {
                Some(a) => {
                    choices[i] = 1 << a;
                    changed += 1;
                }
                // No action here is free of races: change the decision that undoes the losing
                // outcome instead, to one that leaves a race neither there nor here.
                None => match undo_side(p, opt, &policy, &takeable, &qa, (i, local[i]), &banned) {
                    Some((j, b)) => {
                        undone.push((j, (1 << local[j]) & !banned[j]));
                        banned[j] |= 1 << local[j];
                        choices[j] = 1 << b;
                        changed += 1;
                    }
                    None => left += 1,
                },
            }
        }
        // Races on a `possible` outcome: only the decision that undoes it changes, to one with
        // which neither state is a race of either kind (`race::Policy::possible_races`).
        let on_possible = if possible { policy.possible_races() } else { Vec::new() };
        if round == 0 {
            found.on_possible = on_possible.len();
            found.race_states.extend(on_possible.iter().map(|&i| nodes[i]));
            found.race_states.sort_unstable();
        }
        for &i in &on_possible {
            let Some(j) = policy.possible_race(i, local[i]) else {
                continue;
            };
            if choices[j] != 1 << local[j] || banned[j] >> local[j] & 1 == 1 {
                // Changed already this round, or taken away before and taken again: leave it.
                left += 1;
                continue;
            }
            let alternatives = undo_alternatives(p, opt, &policy, &takeable, &qa, j, &banned);
            // The best action with which neither state is a race of either kind; else the best
            // with which the waiting state is none and the undoing one no race through a
            // `possible` outcome: a firm race it makes there is the next round's to repair.
            let clean = |b: usize, firm_too: bool| {
                policy.with_decision(j, b, |changed| {
                    changed.race(i, local[i]).is_none()
                        && changed.possible_race(i, local[i]).is_none()
                        && changed.possible_race(j, b).is_none()
                        && (!firm_too || changed.race(j, b).is_none())
                })
            };
            let free = alternatives
                .iter()
                .copied()
                .find(|&b| clean(b, true))
                .or_else(|| alternatives.iter().copied().find(|&b| !strict && clean(b, false)));
            match free {
                Some(b) => {
                    undone.push((j, (1 << local[j]) & !banned[j]));
                    banned[j] |= 1 << local[j];
                    choices[j] = 1 << b;
                    changed += 1;
                }
                None => left += 1,
            }
        }
        found.left = left;
        if changed == 0 {
            return match (round, races.is_empty() && on_possible.is_empty()) {
                (0, true) => Ok(None),
                (0, false) => Err(RaceRepair {
                    not_taken: Some("no other action there is free of races".to_string()),
                    ..found
                }),
                _ => Ok(Some((current, found))),
            };
        }
        found.changes += changed;
        found.rounds = round + 1;
        let not_taken = |why: String, found: &RaceRepair| RaceRepair {
            not_taken: Some(format!("for the policy with the races' decisions changed, {why}")),
            ..found.clone()
        };
        current = match realise_choices(p, opt, &nodes, &choices, RACE_MAX_NODES) {
            Ok(list) => list,
            // No list realises the policy with the other sides changed (within the budget): the
            // repair goes on without those changes, as it would have without `undo_side`.
            Err(_) if !undone.is_empty() => {
                for &(j, bit) in &undone {
                    choices[j] = 1 << local[j];
                    banned[j] &= !bit;
                }
                changed -= undone.len();
                found.changes -= undone.len();
                found.left += undone.len();
                if changed == 0 {
                    found.rounds = round;
                    return match round {
                        0 => Err(RaceRepair {
                            not_taken: Some("no other action there is free of races".to_string()),
                            ..found
                        }),
                        _ => Ok(Some((current, found))),
                    };
                }
                realise_choices(p, opt, &nodes, &choices, RACE_MAX_NODES).map_err(|why| not_taken(why, &found))?
            }
            Err(why) => return Err(not_taken(why, &found)),
        };
    }
    Ok(Some((current, found)))
}

/// Where no action of race `i` (taking `a`) is free of races: the state its losing outcome leads
/// to, as a local node `j`, and the best action for `j` by the fair lookahead that a firm rule of
/// its own moves on from, that is no race at `j`, and with which `i` is no race either.
fn undo_side(
    p: &Problem<'_>,
    opt: &Optimum,
    policy: &race::Policy<'_>,
    takeable: &[u64],
    qa: &[Vec<f64>],
    (i, a): (usize, usize),
    banned: &[u64],
) -> Option<(usize, usize)> {
    let j = policy.race(i, a)?;
    undo_alternatives(p, opt, policy, takeable, qa, j, banned)
        .into_iter()
        .find(|&b| {
            policy.with_decision(j, b, |changed| {
                changed.race(j, b).is_none() && changed.race(i, a).is_none()
            })
        })
        .map(|b| (j, b))
}

/// The actions node `j` may change to on the undoing side of a race, best first by the fair
/// lookahead: safe, takeable, not taken away before, not its present one, and moved on from by a
/// firm rule of its own.
fn undo_alternatives(
    p: &Problem<'_>,
    opt: &Optimum,
    policy: &race::Policy<'_>,
    takeable: &[u64],
    qa: &[Vec<f64>],
    j: usize,
    banned: &[u64],
) -> Vec<usize> {
    let t = policy.labels.nodes()[j] as usize;
    let allowed = opt.safe[t] & takeable[t] & !banned[j] & !(1u64 << policy.action[j]);
    let mut alternatives: Vec<usize> = (0..p.graph.n_actions)
        .filter(|&b| allowed >> b & 1 == 1 && own_firm(p, t as u64, b))
        .collect();
    alternatives.sort_by(|&x, &y| qa[x][t].total_cmp(&qa[y][t]).then(x.cmp(&y)));
    alternatives
}

/// Rounds of the race repair at most (each a search that realises the changed policy). Default 8;
/// the learned rover of docs/learning.md needs 1.
pub const MAX_RACE_ROUNDS: usize = 8;

/// The node budget of each search that realises a policy the race repair changed: the best
/// network found within it is taken. Default 2 000: on the learned rover (docs/learning.md) the
/// network found within it reaches the goal as often as the one the default 200 000 nodes give
/// (990 of 1000 worlds each), in 0.6 s instead of 134 s.
pub const RACE_MAX_NODES: u64 = 2_000;

/// What the race repair found and did (`Compiled::races`).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct RaceRepair {
    /// The firm races of the fair network, and the states of both kinds (ascending).
    pub races: usize,
    #[serde(skip)]
    pub race_states: Vec<u64>,
    /// The races through a `possible` outcome (their undoing decision is what changes): in
    /// `race_states` too, not in `races`.
    pub on_possible: usize,
    /// Decisions changed, over `rounds` rounds; races left in the last round's network (no action
    /// without a race there, or the search took the same decision again).
    pub changes: usize,
    pub rounds: usize,
    pub left: usize,
    /// The expected steps of the fair network before the repair.
    pub fair_steps: f64,
    /// Why the repaired network was not taken (then the network is the fair one).
    pub not_taken: Option<String>,
}

/// How the terminating network was found.
enum TerminatingFound {
    /// By the search near the fair optimum: the best terminating network there (proven), or the
    /// best found before `reason` stopped it.
    Searched {
        proven: bool,
        reason: Option<search::SearchStop>,
    },
    /// That search found none (`searched` says why); the fair policy was repaired (`changes`
    /// decisions) and this network realises the repaired policy.
    Repaired { changes: usize, searched: String },
    /// That search found none (`searched` says why); this network realises a policy built layer by
    /// layer ([`repair::layered`]).
    Layered {
        searched: String,
        /// Behaviours beyond the search space's candidates that the list's indices from
        /// `p.cands.len()` on refer to (a decision list, `compile::exact`), and why the space has
        /// no network for the policy.
        exact: Option<(Vec<Candidate>, String)>,
    },
}

/// The states some policy keeps the goal reachable from, and the domain of
/// a partial network; or, when that is not every state and `--partial` is
/// off, the failure that says from where no policy works.
fn solvable_region(
    model: &Model,
    opts: &CompileOptions,
    space: &Bitset,
    fair: &Optimum,
) -> Result<(Bitset, Option<crate::model::Formula>), Failure> {
    let mut hopeless = space.clone();
    for s in space.ones() {
        if fair.solvable(s as usize) {
            hopeless.clear(s);
        }
    }
    let mut solvable = space.clone();
    if hopeless.is_empty() {
        return Ok((solvable, None));
    }
    if !opts.partial {
        return Err(Failure::NoPolicy {
            n_states: hopeless.count(),
            region: verify::describe(model, &hopeless, space, 6),
            possible: model.actions.iter().any(|a| a.rules.iter().any(|r| r.possible)),
            forced_rejected: None,
        });
    }
    solvable.and_not_with(&hopeless);
    let (cubes, rest) = verify::cover(model, &solvable, space, 32);
    if rest > 0 || model.n_valuations > 1 << 22 {
        return Err(Failure::Unsupported(
            "--partial: the solvable states need more than 32 conjunctions to describe".into(),
        ));
    }
    let domain = match cubes.len() {
        1 => cubes.into_iter().next().unwrap_or(crate::model::Formula::Const(true)),
        _ => crate::model::Formula::Or(cubes),
    };
    Ok((solvable, Some(domain)))
}

/// Why no strong network can exist, when some state has no strong policy.
fn no_strong_note(p: &Problem<'_>, strong: &Optimum) -> Option<String> {
    let mut unsolved = p.solvable.clone();
    for s in p.solvable.ones() {
        if strong.solvable(s as usize) {
            unsolved.clear(s);
        }
    }
    if unsolved.is_empty() {
        return None;
    }
    Some(format!(
        "no strong network exists: from {} states every policy can loop without reaching the goal ({})",
        unsolved.count(),
        verify::describe(p.model, &unsolved, &p.space, 3).join("; ")
    ))
}

/// The best list of one class: the branch and bound for an optimal
/// network, then the relaxed search (fair), then the second phase.
fn search_class(
    p: &Problem<'_>,
    opt: &Optimum,
    stats: &mut Stats,
    lap: &mut dyn FnMut(&mut Stats, &str),
) -> Result<(Vec<usize>, Optimality), ClassMiss> {
    let corr = correct_sets(&p.cands, opt);
    let (found, sstats, root_lb) = search::search(&p.cands, &corr, &p.live, &p.search_options());
    stats.search = sstats;
    stats.root_lower_bound = root_lb;
    lap(stats, &format!("search ({})", class_name(opt.class)));
    // No list realises an optimal policy: look for the smallest one that
    // realises a near-optimal correct policy before the costlier second
    // phase.
    let relaxed_found = match found {
        Found::None | Found::Stopped { best: None, .. } if opt.class == Class::Fair => {
            relaxed_list(&p.cands, &p.live, opt, &p.graph, &p.goal, &p.search_options())
        }
        _ => None,
    };
    lap(stats, "relaxed search");
    if let Some((list, relaxed)) = relaxed_found {
        return Ok(improve_relaxed(p, opt, list, relaxed, stats, lap));
    }
    match found {
        Found::Optimal(list) => Ok((list, Optimality::Proven)),
        Found::Stopped {
            best: Some(list),
            lower_bound,
            reason,
        } => Ok((list, Optimality::Unproven { lower_bound, reason })),
        Found::Stopped {
            best: None,
            lower_bound,
            reason,
        } => Err(ClassMiss {
            failure: Failure::Stopped {
                reason,
                phase: "the search",
                lower_bound,
            },
            strong_note: None,
        }),
        Found::None => second_phase(p, opt, &corr, stats, lap),
    }
}

/// The relaxed search's list ranks size before steps; the objective ranks steps first. So the
/// second phase's search runs from it as the incumbent: if it finishes, its best list is the
/// optimum of the space of lists that respect progress (proven); if a limit stops it, the better
/// of the two lists is returned, labelled as not proven.
fn improve_relaxed(
    p: &Problem<'_>,
    opt: &Optimum,
    list: Vec<usize>,
    relaxed: Optimality,
    stats: &mut Stats,
    lap: &mut dyn FnMut(&mut Stats, &str),
) -> (Vec<usize>, Optimality) {
    let actions = actions_of(&p.cands, &list, &p.live);
    let Some(steps) = policy::evaluate(&p.graph, opt.class, &actions, &p.live, &p.goal) else {
        return (list, relaxed);
    };
    let (n_behaviours, n_literals) = search::cost(&p.cands, &list);
    let class = opt.class;
    let memo = PolicyMemo::default();
    let evaluate = |l: &[usize]| memo.steps(p, class, l);
    let mut gstats = SearchStats::default();
    let incumbent = ((steps, n_behaviours, n_literals), list.clone());
    let (best, stop) = general_search(
        p,
        opt,
        &evaluate,
        None,
        Some(RELAXED_IMPROVE_NODES),
        Some(incumbent),
        &mut gstats,
    );
    stats.search.second_phase_nodes += gstats.second_phase_nodes;
    lap(
        stats,
        &format!("second phase from the relaxed list ({})", class_name(opt.class)),
    );
    let best = best.map(|(_, l)| l).unwrap_or_else(|| list.clone());
    match stop {
        None => (best, Optimality::Proven),
        Some(_) if best == list => (list, relaxed),
        Some(reason) => (
            best,
            Optimality::Unproven {
                lower_bound: second_phase_lower_bound(p),
                reason,
            },
        ),
    }
}

/// Second phase: the best list with more steps than the optimum, when no
/// list realises an optimal policy.
fn second_phase(
    p: &Problem<'_>,
    opt: &Optimum,
    corr: &[Bitset],
    stats: &mut Stats,
    lap: &mut dyn FnMut(&mut Stats, &str),
) -> Result<(Vec<usize>, Optimality), ClassMiss> {
    let class = opt.class;
    let memo = PolicyMemo::default();
    let evaluate = |list: &[usize]| memo.steps(p, class, list);
    let mut gstats = stats.search.clone();
    let (best, stop) = general_search(p, opt, &evaluate, None, None, None, &mut gstats);
    stats.search = gstats;
    lap(stats, &format!("second phase ({})", class_name(opt.class)));
    match (best, stop) {
        (Some((_, list)), None) => Ok((list, Optimality::Proven)),
        (Some((_, list)), Some(reason)) => Ok((
            list,
            Optimality::Unproven {
                lower_bound: second_phase_lower_bound(p),
                reason,
            },
        )),
        // A limit, not the space, ended the search: say so.
        (None, Some(reason)) => Err(ClassMiss {
            strong_note: (opt.class == Class::Strong)
                .then(|| format!("no strong network found: the search stopped (by the {reason}) before finding one")),
            failure: Failure::Stopped {
                reason,
                phase: "the second phase",
                lower_bound: second_phase_lower_bound(p),
            },
        }),
        (None, None) => {
            let mut uncovered = p.live.clone();
            for c in corr {
                uncovered.and_not_with(c);
            }
            let detail = format!(
                "no list of the {} candidates (at most {} behaviours) leads to the goal as a {} network",
                p.cands.len(),
                p.opts.search.max_behaviours,
                class_name(opt.class)
            );
            Err(ClassMiss {
                strong_note: (opt.class == Class::Strong)
                    .then(|| format!("no strong network in the search space: {detail}")),
                failure: Failure::NoNetworkInSpace {
                    uncovered: if uncovered.is_empty() {
                        Vec::new()
                    } else {
                        verify::describe(p.model, &uncovered, &p.space, 6)
                    },
                    detail,
                },
            })
        }
    }
}

/// The relaxed search: the smallest list whose decisions are all correct
/// and near-optimal, for the slacks of [`RELAXED_SLACKS`] in turn.
fn relaxed_list(
    cands: &[Candidate],
    live: &Bitset,
    opt: &Optimum,
    graph: &ActionGraph,
    goal: &Bitset,
    search_opts: &search::SearchOptions,
) -> Option<(Vec<usize>, Optimality)> {
    for slack in RELAXED_SLACKS {
        let r = relaxed(graph, opt, slack);
        let corr = correct_sets(cands, &r);
        // Its own, smaller budget: this is a fallback before the second phase.
        let budget = search::SearchOptions {
            max_nodes: search_opts.max_nodes.min(RELAXED_MAX_NODES),
            ..search_opts.clone()
        };
        let (found, _, _) = search::search(cands, &corr, live, &budget);
        let (list, proven) = match found {
            Found::Optimal(list) => (list, true),
            Found::Stopped { best: Some(list), .. } => (list, false),
            _ => continue,
        };
        if policy::evaluate(graph, opt.class, &actions_of(cands, &list, live), live, goal).is_some() {
            return Some((list, Optimality::Relaxed { slack, proven }));
        }
    }
    None
}

pub fn class_name(c: Class) -> &'static str {
    match c {
        Class::Strong => "strong",
        Class::Fair => "fair",
    }
}

/// Where a candidate may decide a state: it is active, its action can make
/// progress to its `until`, and the action is optimal there.
pub fn correct_set(c: &Candidate, opt: &Optimum, _model: &Model) -> Bitset {
    correct_sets(std::slice::from_ref(c), opt)
        .pop()
        .unwrap_or_else(|| Bitset::new(0))
}

/// [`correct_set`] of every candidate, with the states where each action is optimal built once.
pub fn correct_sets(cands: &[Candidate], opt: &Optimum) -> Vec<Bitset> {
    let n = opt.best.len() as u64;
    let mut optimal_for: Vec<Option<Bitset>> = Vec::new();
    cands
        .iter()
        .map(|c| {
            let a = c.variant.action.idx();
            if optimal_for.len() <= a {
                optimal_for.resize(a + 1, None);
            }
            let best = optimal_for[a].get_or_insert_with(|| {
                let mut b = Bitset::new(n);
                for (s, &bits) in opt.best.iter().enumerate() {
                    if bits >> a & 1 == 1 {
                        b.set(s as u64);
                    }
                }
                b
            });
            let mut s = c.active.clone();
            s.and_with(&c.progress);
            s.and_with(best);
            s
        })
        .collect()
}

/// Evaluations of complete lists by the policy they realise: in the second phase most complete lists
/// differ from an earlier one only in literals or in which behaviour decides alike (on the learned
/// rover 158 of 160 evaluations were of one policy), and each evaluation is an exact solve. Looked
/// up only, never iterated.
#[derive(Default)]
struct PolicyMemo {
    steps: std::cell::RefCell<std::collections::HashMap<Vec<u16>, Option<f64>>>,
    terminates: std::cell::RefCell<std::collections::HashMap<Vec<u16>, bool>>,
}

impl PolicyMemo {
    fn steps(&self, p: &Problem<'_>, class: Class, list: &[usize]) -> Option<f64> {
        let actions = actions_of(&p.cands, list, &p.live);
        if let Some(&v) = self.steps.borrow().get(&actions) {
            return v;
        }
        let v = policy::evaluate(&p.graph, class, &actions, &p.live, &p.goal);
        self.steps.borrow_mut().insert(actions, v);
        v
    }

    fn terminates(&self, p: &Problem<'_>, list: &[usize], check: impl Fn(&[u16]) -> bool) -> bool {
        let actions = actions_of(&p.cands, list, &p.live);
        if let Some(&v) = self.terminates.borrow().get(&actions) {
            return v;
        }
        let v = check(&actions);
        self.terminates.borrow_mut().insert(actions, v);
        v
    }
}

/// The action a list of candidates takes in each state of `live` (the
/// first active candidate's); 0 elsewhere.
fn actions_of(cands: &[Candidate], list: &[usize], live: &Bitset) -> Vec<u16> {
    let mut action = vec![0u16; live.len() as usize];
    let mut left = live.clone();
    for &b in list {
        let mut d = cands[b].active.clone();
        d.and_with(&left);
        for s in d.ones() {
            action[s as usize] = cands[b].variant.action.0 as u16;
        }
        left.and_not_with(&d);
    }
    action
}

fn to_ran(model: &Model, cands: &[Candidate], list: &[usize]) -> Ran {
    let mut names: Vec<String> = Vec::new();
    let behaviours = list
        .iter()
        .map(|&b| {
            let c = &cands[b];
            let base = c.name(model);
            let k = names.iter().filter(|n| **n == base).count();
            names.push(base.clone());
            Behaviour {
                name: if k == 0 { base } else { format!("{base} #{}", k + 1) },
                action: c.variant.action,
                until: c.until_formula(model),
                stimulus: c.stimulus_formula(),
            }
        })
        .collect();
    Ran {
        behaviours,
        domain: None,
    }
}
