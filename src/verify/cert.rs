//! Certificates: a rank per state, and a checker that re-checks them in one
//! pass over the edges.
//!
//! **Invariant:** the checker shares nothing with the fixpoint but the
//! model's successor function. It evaluates every formula directly on each
//! state's digits and finds the firing behaviour with [`Ran::firing`].

use super::{Report, Verdict, NO_RANK};
use crate::model::{EdgeLabel, Model, QuantityIndex};
use crate::ran::Ran;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

pub const CERT_FORMAT: &str = "ranc-cert/1";

#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Certificate {
    pub format: String,
    pub spec: String,
    pub spec_hash: String,
    pub ran_hash: String,
    /// `strong`: every successor of a non-goal state has a smaller rank.
    /// `fair`: some successor has a smaller rank.
    pub verdict: String,
    pub n_valuations: u64,
    /// Indexed by valuation (the model's mixed-radix encoding); `null` for
    /// valuations outside the state space.
    pub ranks: Vec<Option<u32>>,
    /// `terminating`: the SIEVE steps in order; each names the quantities that no edge within its
    /// states increases, whose decreasing edges it removes.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub sieve: Vec<CertStep>,
    /// `fair` or `terminating` by forced progress: the unranked states (valuations, ascending)
    /// with no firm way to the goal, which every run leaves; each has a firm outcome, every
    /// outcome is ranked or forced, and `forced_sieve` breaks every cycle among them.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub forced: Vec<u64>,
    /// The SIEVE steps over the forced states alone.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub forced_sieve: Vec<CertStep>,
}

/// One step of a termination proof.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct CertStep {
    pub quantities: Vec<String>,
    pub states: Vec<u64>,
}

impl Certificate {
    /// The certificate of a passing report, or `None` for a failure.
    pub fn from_report(model: &Model, ran: &Ran, report: &Report) -> Option<Certificate> {
        if !report.verdict.is_pass() {
            return None;
        }
        Some(Certificate {
            format: CERT_FORMAT.to_string(),
            spec: model.name.clone(),
            spec_hash: model.spec_hash(),
            ran_hash: ran.hash(model),
            verdict: report.verdict.as_str().to_string(),
            n_valuations: model.n_valuations,
            ranks: report.ranks.iter().map(|&r| (r != NO_RANK).then_some(r)).collect(),
            sieve: cert_steps(model, &report.sieve),
            forced: report.forced.clone(),
            forced_sieve: cert_steps(model, &report.forced_sieve),
        })
    }
}

/// SIEVE steps with their quantities by name.
fn cert_steps(model: &Model, steps: &[super::sieve::SieveStep]) -> Vec<CertStep> {
    match QuantityIndex::new(model) {
        Some(qi) => steps
            .iter()
            .map(|st| CertStep {
                quantities: qi.names(model, st.quantities),
                states: st.states.clone(),
            })
            .collect(),
        None => Vec::new(),
    }
}

/// Why a certificate was rejected: the first offending valuation.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Rejection {
    pub state: Option<u64>,
    pub reason: String,
}

impl std::fmt::Display for Rejection {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.state {
            Some(s) => write!(f, "state {s}: {}", self.reason),
            None => write!(f, "{}", self.reason),
        }
    }
}

/// Why a bounded check ended without an answer, or the rejection it found.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum CheckError {
    Rejected(Rejection),
    /// The deadline passed before every valuation was checked.
    TimeLimit,
}

/// Checks a certificate; on success returns the verdict it proves.
pub fn check(model: &Model, ran: &Ran, cert: &Certificate) -> Result<Verdict, Rejection> {
    match check_within(model, ran, cert, None) {
        Ok(v) => Ok(v),
        Err(CheckError::Rejected(r)) => Err(r),
        Err(CheckError::TimeLimit) => unreachable!("no deadline was given"),
    }
}

/// How many valuations are checked between two looks at the clock.
const CLOCK_STRIDE: u64 = 1 << 12;

/// Like [`check`], but gives up with [`CheckError::TimeLimit`] once `deadline` has passed.
pub fn check_within(
    model: &Model,
    ran: &Ran,
    cert: &Certificate,
    deadline: Option<std::time::Instant>,
) -> Result<Verdict, CheckError> {
    let whole = |reason: String| CheckError::Rejected(Rejection { state: None, reason });
    if cert.format != CERT_FORMAT {
        return Err(whole(format!("unsupported certificate format `{}`", cert.format)));
    }
    if cert.spec_hash != model.spec_hash() {
        return Err(whole("the certificate is for another spec (spec_hash differs)".into()));
    }
    if cert.ran_hash != ran.hash(model) {
        return Err(whole(
            "the certificate is for another network (ran_hash differs)".into(),
        ));
    }
    let (strong, terminating) = match cert.verdict.as_str() {
        "strong" => (true, false),
        "terminating" => (false, true),
        "fair" => (false, false),
        v => {
            return Err(whole(format!(
                "unknown verdict `{v}` (expected `strong`, `terminating` or `fair`)"
            )))
        }
    };
    if cert.n_valuations != model.n_valuations || cert.ranks.len() as u64 != model.n_valuations {
        return Err(whole(format!(
            "the certificate has {} ranks; the spec has {} valuations",
            cert.ranks.len(),
            model.n_valuations
        )));
    }
    if cert.forced.windows(2).any(|w| w[0] >= w[1]) {
        return Err(whole("the forced states are not in ascending order".into()));
    }
    if let Some(&s) = cert.forced.iter().find(|&&s| s >= model.n_valuations) {
        return Err(whole(format!(
            "forced state {s} is not a valuation (the spec has {})",
            model.n_valuations
        )));
    }
    if strong && !cert.forced.is_empty() {
        return Err(whole("a strong certificate has forced states".into()));
    }
    let is_forced = |t: u64| cert.forced.binary_search(&t).is_ok();
    let in_space = |t: u64| {
        let mut d = Vec::with_capacity(model.sensors.len());
        model.decode(t, &mut d);
        model.in_space(&d)
    };
    let failure = (0..model.n_valuations).into_par_iter().find_map_first(|s| {
        if s % CLOCK_STRIDE == 0 && deadline.is_some_and(|d| std::time::Instant::now() >= d) {
            return Some(CheckError::TimeLimit);
        }
        let fail = |reason: String| Some(CheckError::Rejected(Rejection { state: Some(s), reason }));
        let mut digits = Vec::with_capacity(model.sensors.len());
        model.decode(s, &mut digits);
        let rank = cert.ranks[s as usize];
        let forced = is_forced(s);
        if !model.in_space(&digits) {
            if forced {
                return fail("is forced but violates an invariant".into());
            }
            return rank.and_then(|_| fail("has a rank but violates an invariant".into()));
        }
        if forced {
            if rank.is_some() {
                return fail("is forced but has a rank".into());
            }
            if model.goal.eval(&digits) {
                return fail("is forced but is a goal state".into());
            }
            let Some(b) = ran.firing(&digits) else {
                return fail("is forced but no behaviour is active".into());
            };
            let action = ran.behaviours[b].action;
            if model.action_firm_successors(action, s, in_space).is_empty() {
                return fail(format!(
                    "is forced but behaviour `{}`'s action has no firm successor",
                    ran.behaviours[b].name
                ));
            }
            let succ = model.action_successors(action, s, in_space);
            return match succ
                .iter()
                .find(|&&t| cert.ranks[t as usize].is_none() && !is_forced(t))
            {
                Some(t) => fail(format!("successor {t} has no rank and is not forced")),
                None => None,
            };
        }
        let Some(rank) = rank else {
            // A partial network need not work outside its domain; states
            // the loop reaches from the domain are ranked, as the successor
            // check below demands.
            let required = ran.domain.as_ref().is_none_or(|d| d.eval(&digits));
            return if required {
                fail("is a state but has no rank".into())
            } else {
                None
            };
        };
        let is_goal = model.goal.eval(&digits);
        if is_goal {
            return if rank == 0 {
                None
            } else {
                fail(format!("is a goal state but has rank {rank}, not 0"))
            };
        }
        if rank == 0 {
            return fail("has rank 0 but is not a goal state".into());
        }
        let Some(b) = ran.firing(&digits) else {
            return fail("no behaviour is active".into());
        };
        let succ = model.action_successors(ran.behaviours[b].action, s, in_space);
        if succ.is_empty() {
            return fail(format!(
                "behaviour `{}` fires but its action has no successor",
                ran.behaviours[b].name
            ));
        }
        let ranks: Vec<Option<u32>> = succ.iter().map(|&t| cert.ranks[t as usize]).collect();
        if let Some(k) = (0..succ.len()).find(|&k| ranks[k].is_none() && !is_forced(succ[k])) {
            return fail(format!("successor {} has no rank and is not forced", succ[k]));
        }
        // Progress only through outcomes the network may rely on: not `possible` ones.
        let firm = model.action_firm_successors(ran.behaviours[b].action, s, in_space);
        if firm.is_empty() {
            return fail(format!(
                "behaviour `{}` fires but its action has only `possible` successors",
                ran.behaviours[b].name
            ));
        }
        let ok = if strong {
            ranks.iter().all(|r| r.is_some_and(|r| r < rank))
        } else {
            firm.iter().any(|&t| cert.ranks[t as usize].is_some_and(|r| r < rank))
        };
        if ok {
            None
        } else if strong {
            fail(format!("rank {rank}, but a successor's rank is not smaller"))
        } else {
            fail(format!("rank {rank}, but no successor has a smaller rank"))
        }
    });
    if let Some(r) = failure {
        return Err(r);
    }
    if !cert.forced.is_empty() {
        // The goal reachable from them (by any outcome): a way out of the forced states, whose
        // successors are ranked or forced (checked above).
        if !escapes(&cert.forced, |s| firing_successors(model, ran, s, false)) {
            return Err(whole("some forced state has no way out of the forced states".into()));
        }
        check_sieve(model, ran, cert.forced.clone(), &cert.forced_sieve, true)
            .map_err(|reason| whole(format!("forced progress proof: {reason}")))?;
    }
    if terminating {
        // The nodes: ranked states that are not goals, and the forced ones.
        let mut digits = Vec::new();
        let mut nodes: Vec<u64> = (0..model.n_valuations)
            .filter(|&s| {
                cert.ranks[s as usize].is_some() && {
                    model.decode(s, &mut digits);
                    !model.goal.eval(&digits)
                }
            })
            .chain(cert.forced.iter().copied())
            .collect();
        nodes.sort_unstable();
        check_sieve(model, ran, nodes, &cert.sieve, false)
            .map_err(|reason| whole(format!("termination proof: {reason}")))?;
        return Ok(Verdict::Terminating);
    }
    Ok(if strong { Verdict::Strong } else { Verdict::Fair })
}

/// Replays a termination proof on the closed loop among `nodes` (ascending), built here from the
/// spec and the network: each step's states must be a union of strongly connected components of
/// what is left, no edge among them may increase a named quantity, and the edges among them that
/// decrease one are removed; at the end no cycle may be left, or, with `fair_exits`, only cycles
/// within components every state of which has a path of firm outcomes out of its component.
fn check_sieve(model: &Model, ran: &Ran, nodes: Vec<u64>, steps: &[CertStep], fair_exits: bool) -> Result<(), String> {
    let qi = QuantityIndex::new(model).ok_or("the spec has too many quantities for a termination proof")?;
    let mut digits = Vec::new();
    let local = |t: u64| nodes.binary_search(&t).ok();
    let in_space = |t: u64| {
        let mut d = Vec::new();
        model.decode(t, &mut d);
        model.in_space(&d)
    };
    // Edges (from, to, label), from every rule of the firing action that applies.
    let mut edges: Vec<(usize, usize, EdgeLabel)> = Vec::new();
    let mut to_digits = Vec::new();
    for (i, &s) in nodes.iter().enumerate() {
        model.decode(s, &mut digits);
        let Some(b) = ran.firing(&digits) else { continue };
        for r in &model.action(ran.behaviours[b].action).rules {
            if !r.cond.eval(&digits) {
                continue;
            }
            let mut succ = Vec::new();
            model.rule_successors(r, s, in_space, &mut succ);
            for t in succ {
                if let Some(j) = local(t) {
                    model.decode(t, &mut to_digits);
                    edges.push((i, j, qi.label(model, r, &digits, &to_digits)));
                }
            }
        }
    }
    let mut alive = vec![true; edges.len()];
    let mut in_step = vec![false; nodes.len()];
    for (k, step) in steps.iter().enumerate() {
        let mut mask = 0u64;
        for name in &step.quantities {
            let p = (0..qi.quantities.len())
                .find(|&p| model.quantity_name(qi.quantities[p]) == name)
                .ok_or_else(|| format!("step {k} names `{name}`, not a quantity of the spec"))?;
            mask |= 1 << p;
        }
        if mask == 0 {
            return Err(format!("step {k} names no quantity"));
        }
        in_step.iter_mut().for_each(|x| *x = false);
        for &s in &step.states {
            let i = local(s).ok_or_else(|| format!("step {k} holds state {s}, not one of the states it is about"))?;
            in_step[i] = true;
        }
        let comp = scc_ids(nodes.len(), &edges, &alive);
        // A union of components: every component meeting the step lies inside it.
        let mut meets = vec![false; nodes.len()];
        for i in 0..nodes.len() {
            if in_step[i] {
                meets[comp[i]] = true;
            }
        }
        if let Some(i) = (0..nodes.len()).find(|&i| meets[comp[i]] && !in_step[i]) {
            return Err(format!(
                "step {k} splits a strongly connected component (state {} is in it but not in the step)",
                nodes[i]
            ));
        }
        for (e, &(u, v, l)) in edges.iter().enumerate() {
            if alive[e] && in_step[u] && in_step[v] && l.inc & mask != 0 {
                return Err(format!(
                    "step {k}: the edge {} -> {} may increase a quantity the step relies on",
                    nodes[u], nodes[v]
                ));
            }
        }
        for (e, &(u, v, l)) in edges.iter().enumerate() {
            if alive[e] && in_step[u] && in_step[v] && l.dec & mask != 0 {
                alive[e] = false;
            }
        }
    }
    let comp = scc_ids(nodes.len(), &edges, &alive);
    let mut size = vec![0usize; nodes.len()];
    for &c in &comp {
        size[c] += 1;
    }
    if fair_exits {
        // Each component left with a cycle: a path of firm outcomes out of it from every state.
        let mut parts: std::collections::BTreeMap<usize, Vec<u64>> = Default::default();
        for i in (0..nodes.len()).filter(|&i| size[comp[i]] > 1) {
            parts.entry(comp[i]).or_default().push(nodes[i]);
        }
        for part in parts.values() {
            if !escapes(part, |s| firing_successors(model, ran, s, true)) {
                return Err(format!(
                    "a cycle through state {} is left after the last step, and not every state of its component has a firm way out",
                    part[0]
                ));
            }
        }
        return Ok(());
    }
    match (0..nodes.len()).find(|&i| size[comp[i]] > 1) {
        Some(i) => Err(format!(
            "a cycle through state {} is left after the last step",
            nodes[i]
        )),
        None => Ok(()),
    }
}

/// The successors of state `s` under the action of the behaviour firing there (the firm ones only,
/// when `firm`); none where no behaviour fires.
fn firing_successors(model: &Model, ran: &Ran, s: u64, firm: bool) -> Vec<u64> {
    let in_space = |t: u64| {
        let mut d = Vec::new();
        model.decode(t, &mut d);
        model.in_space(&d)
    };
    let mut d = Vec::new();
    model.decode(s, &mut d);
    match ran.firing(&d) {
        Some(b) if firm => model.action_firm_successors(ran.behaviours[b].action, s, in_space),
        Some(b) => model.action_successors(ran.behaviours[b].action, s, in_space),
        None => Vec::new(),
    }
}

/// Whether every state of `part` (ascending) reaches, by the successors `succ_of` gives within
/// it, one with a successor outside it: rounds until nothing changes (written apart from the
/// verifier's search on purpose).
fn escapes(part: &[u64], succ_of: impl Fn(u64) -> Vec<u64>) -> bool {
    let firm: Vec<Vec<u64>> = part.iter().map(|&s| succ_of(s)).collect();
    let mut out: Vec<bool> = firm
        .iter()
        .map(|f| f.iter().any(|t| part.binary_search(t).is_err()))
        .collect();
    loop {
        let mut changed = false;
        for i in 0..part.len() {
            if !out[i] && firm[i].iter().any(|t| part.binary_search(t).is_ok_and(|j| out[j])) {
                out[i] = true;
                changed = true;
            }
        }
        if !changed {
            return out.iter().all(|&o| o);
        }
    }
}

/// Component ids of the alive edges' graph by Kosaraju's two passes (written apart from the
/// verifier's Tarjan on purpose): a forward pass ordering nodes by finish time, then a pass over
/// the reverse graph in reverse finish order.
fn scc_ids(n: usize, edges: &[(usize, usize, EdgeLabel)], alive: &[bool]) -> Vec<usize> {
    let mut fwd = vec![Vec::new(); n];
    let mut rev = vec![Vec::new(); n];
    for (e, &(u, v, _)) in edges.iter().enumerate() {
        if alive[e] {
            fwd[u].push(v);
            rev[v].push(u);
        }
    }
    let mut seen = vec![false; n];
    let mut order = Vec::with_capacity(n);
    for root in 0..n {
        if seen[root] {
            continue;
        }
        seen[root] = true;
        let mut stack = vec![(root, 0usize)];
        while let Some((v, i)) = stack.pop() {
            if i < fwd[v].len() {
                stack.push((v, i + 1));
                let w = fwd[v][i];
                if !seen[w] {
                    seen[w] = true;
                    stack.push((w, 0));
                }
            } else {
                order.push(v);
            }
        }
    }
    let mut comp = vec![usize::MAX; n];
    for &root in order.iter().rev() {
        if comp[root] != usize::MAX {
            continue;
        }
        comp[root] = root;
        let mut stack = vec![root];
        while let Some(v) = stack.pop() {
            for &w in &rev[v] {
                if comp[w] == usize::MAX {
                    comp[w] = root;
                    stack.push(w);
                }
            }
        }
    }
    comp
}
