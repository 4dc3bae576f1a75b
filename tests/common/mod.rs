//! What the integration tests share: a runner for the `ranc` binary, and the reference (oracle): a deliberately
//! simple explicit-graph evaluation of a network, with its own formula
//! evaluation and successor enumeration (no bitsets, no library code beyond
//! the model's data).
#![allow(dead_code)]

use ranc::model::{Direction, Domain, Formula, Model, Quantity};
use ranc::ran::Ran;
use ranc::verify::Verdict;
use std::collections::{BTreeSet, VecDeque};

/// Runs the `ranc` binary with `args`: its exit code, standard output and standard error.
pub fn ranc(args: &[&str]) -> (i32, String, String) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_ranc"))
        .args(args)
        .output()
        .expect("runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

pub fn eval(f: &Formula, v: &[u32]) -> bool {
    match f {
        Formula::Const(b) => *b,
        Formula::In(s, set) => set.contains(v[s.0 as usize]),
        Formula::Not(g) => !eval(g, v),
        Formula::And(gs) => gs.iter().all(|g| eval(g, v)),
        Formula::Or(gs) => gs.iter().any(|g| eval(g, v)),
        Formula::Implies(a, b) => !eval(a, v) || eval(b, v),
    }
}

/// Every valuation as a vector of values, in no particular encoding.
pub fn all_valuations(m: &Model) -> Vec<Vec<u32>> {
    let mut out = vec![vec![]];
    for s in &m.sensors {
        let mut next = Vec::new();
        for v in &out {
            for x in 0..s.domain.size() as u32 {
                let mut w = v.clone();
                w.push(x);
                next.push(w);
            }
        }
        out = next;
    }
    out
}

/// The closed loop, built explicitly: the states, which are goals, the
/// behaviour that decides each non-goal state (none: uncovered), and each
/// state's successors under that behaviour's action.
pub struct Loop {
    pub states: Vec<Vec<u32>>,
    pub goal: Vec<bool>,
    pub decided: Vec<Option<usize>>,
    pub succ: Vec<BTreeSet<usize>>,
    /// The successors of the rules that are not `possible`: the ones progress may rely on.
    pub firm: Vec<BTreeSet<usize>>,
    /// Each transition with the names of the quantities it decreases and of those it may increase.
    pub labelled: Vec<(usize, usize, BTreeSet<String>, BTreeSet<String>)>,
}

/// A value as a number with a sign: reals by their sign class, integers exactly.
fn signed(d: &Domain, v: u32) -> i64 {
    match d {
        Domain::Bool => i64::from(v),
        Domain::Real => i64::from(v) - 1,
        Domain::RealNonNeg => i64::from(v),
        Domain::Int { lo, .. } => lo + i64::from(v),
    }
}

/// Whether `from -> to` can be a change of the magnitude in direction `dir`, from the semantics as
/// docs/semantics.md states it: no crossing of 0; a real may change within its sign class.
fn magnitude_ok(d: &Domain, from: u32, to: u32, dir: Direction) -> bool {
    let (a, b) = (signed(d, from), signed(d, to));
    let same_side = b == 0 || a.signum() == b.signum();
    let exact = matches!(d, Domain::Int { .. });
    match dir {
        Direction::Keep => a == b,
        Direction::Dec if exact => b.abs() < a.abs() && same_side,
        Direction::Dec => a != 0 && same_side,
        Direction::Inc if exact => b.abs() > a.abs() && (a == 0 || a.signum() == b.signum()),
        Direction::Inc => b != 0 && (a == 0 || a.signum() == b.signum()),
    }
}

/// The label of a transition of rule `r` from `v` to `w`.
fn label(m: &Model, r: &ranc::model::Rule, v: &[u32], w: &[u32]) -> (BTreeSet<String>, BTreeSet<String>) {
    let (mut dec, mut inc) = (BTreeSet::new(), BTreeSet::new());
    let mut explicit = BTreeSet::new();
    for mag in &r.magnitudes {
        let name = match mag.quantity {
            Quantity::Sensor(s) => m.sensors[s.0 as usize].name.clone(),
            Quantity::Measure(k) => m.measures[k as usize].clone(),
        };
        explicit.insert(name.clone());
        match mag.dir {
            Direction::Dec => dec.insert(name),
            Direction::Inc => inc.insert(name),
            Direction::Keep => false,
        };
    }
    for (i, s) in m.sensors.iter().enumerate() {
        if s.domain == Domain::Bool || explicit.contains(&s.name) {
            continue;
        }
        let (a, b) = (signed(&s.domain, v[i]).abs(), signed(&s.domain, w[i]).abs());
        let exact = matches!(s.domain, Domain::Int { .. });
        if b < a || (!exact && a != 0 && b == 0) {
            dec.insert(s.name.clone());
        } else if (exact && b > a) || (!exact && b != 0) {
            inc.insert(s.name.clone());
        }
    }
    (dec, inc)
}

pub fn closed_loop(m: &Model, ran: &Ran) -> Loop {
    let states: Vec<Vec<u32>> = all_valuations(m)
        .into_iter()
        .filter(|v| m.invariants.iter().all(|f| eval(f, v)))
        .collect();
    let index = |v: &Vec<u32>| states.iter().position(|w| w == v);
    let goal: Vec<bool> = states.iter().map(|v| eval(&m.goal, v)).collect();
    let mut succ: Vec<BTreeSet<usize>> = vec![BTreeSet::new(); states.len()];
    let mut firm: Vec<BTreeSet<usize>> = vec![BTreeSet::new(); states.len()];
    let mut labelled = BTreeSet::new();
    let mut decided = vec![None; states.len()];
    for (i, v) in states.iter().enumerate() {
        if goal[i] {
            continue;
        }
        let Some(b) = (0..ran.behaviours.len())
            .find(|&b| eval(&ran.behaviours[b].stimulus, v) && !eval(&ran.behaviours[b].until, v))
        else {
            continue;
        };
        decided[i] = Some(b);
        for r in &m.action(ran.behaviours[b].action).rules {
            if !eval(&r.cond, v) {
                continue;
            }
            // All combinations of the effects' values; a sensor with a magnitude effect and no
            // value effect may take any value, then the magnitudes filter.
            let mut outs = vec![v.clone()];
            let mag_sensors: Vec<(usize, Direction)> = r
                .magnitudes
                .iter()
                .filter_map(|mg| match mg.quantity {
                    Quantity::Sensor(s) => Some((s.0 as usize, mg.dir)),
                    Quantity::Measure(_) => None,
                })
                .collect();
            let mut choices: Vec<(usize, Vec<u32>)> = r
                .effects
                .iter()
                .map(|e| (e.sensor.0 as usize, e.values.iter().collect()))
                .collect();
            for &(k, _) in &mag_sensors {
                if !choices.iter().any(|(s, _)| *s == k) {
                    choices.push((k, (0..m.sensors[k].domain.size() as u32).collect()));
                }
            }
            for (k, values) in &choices {
                let mut next = Vec::new();
                for o in &outs {
                    for &x in values {
                        let mut w = o.clone();
                        w[*k] = x;
                        next.push(w);
                    }
                }
                outs = next;
            }
            outs.retain(|w| {
                mag_sensors
                    .iter()
                    .all(|&(k, dir)| magnitude_ok(&m.sensors[k].domain, v[k], w[k], dir))
            });
            for o in outs {
                if o != *v {
                    if let Some(j) = index(&o) {
                        succ[i].insert(j);
                        if !r.possible {
                            firm[i].insert(j);
                        }
                        let (dec, inc) = label(m, r, v, &o);
                        labelled.insert((i, j, dec, inc));
                    }
                }
            }
        }
    }
    Loop {
        states,
        goal,
        decided,
        succ,
        firm,
        labelled: labelled.into_iter().collect(),
    }
}

/// The reference verdict: backward BFS (reachability) and peeling (cycles)
/// over the explicit closed loop.
pub fn reference(m: &Model, ran: &Ran) -> Verdict {
    verdict(&closed_loop(m, ran))
}

/// A `possible` outcome may happen but need not: the goal must be reachable through firm outcomes,
/// or forced (no run can stay where it is not), and a state whose outcomes are all `possible` is
/// stuck.
fn verdict(l: &Loop) -> Verdict {
    let (goal, succ, firm) = (&l.goal, &l.succ, &l.firm);
    let n = l.states.len();
    let mut can_reach = goal.clone();
    let mut queue: VecDeque<usize> = (0..n).filter(|&i| goal[i]).collect();
    while let Some(t) = queue.pop_front() {
        for p in 0..n {
            if !can_reach[p] && firm[p].contains(&t) {
                can_reach[p] = true;
                queue.push_back(p);
            }
        }
    }
    // Forced progress: the states with no firm way to the goal pass when none is uncovered or
    // stuck and no run can stay among them (SIEVE over every outcome among them).
    let unreached: Vec<bool> = (0..n).map(|i| !can_reach[i]).collect();
    let covered = (0..n).all(|i| goal[i] || (l.decided[i].is_some() && !firm[i].is_empty()));
    if unreached.iter().any(|&u| u) && covered && reaches_out(succ, &unreached) && forced(l, &unreached) {
        can_reach = vec![true; n];
    }
    if can_reach.iter().all(|&c| c) {
        // Strong iff no cycle among non-goal states: repeatedly remove
        // non-goal states all of whose successors are removed or goals.
        let mut alive: Vec<bool> = (0..n).map(|i| !goal[i]).collect();
        loop {
            let mut changed = false;
            for i in 0..n {
                if alive[i] && succ[i].iter().all(|&j| !alive[j]) {
                    alive[i] = false;
                    changed = true;
                }
            }
            if !changed {
                break;
            }
        }
        return if !alive.iter().any(|&a| a) {
            Verdict::Strong
        } else if sieve_terminates(l, &alive) {
            Verdict::Terminating
        } else {
            Verdict::Fair
        };
    }
    if (0..n).any(|i| !goal[i] && l.decided[i].is_none()) {
        Verdict::Uncovered
    } else if (0..n).any(|i| !goal[i] && l.decided[i].is_some() && firm[i].is_empty()) {
        Verdict::Stuck
    } else {
        Verdict::Trap
    }
}

/// Naive SIEVE among the states that can cycle: in rounds, every strongly connected component
/// (by pairwise reachability) with an edge inside loses the edges that decrease a quantity no edge
/// inside increases; a component with none fails. Terminates iff no component with an edge is left.
fn sieve_terminates(l: &Loop, cyclic: &[bool]) -> bool {
    sieve_left(l, cyclic).is_empty()
}

/// Whether every state of `among` reaches, by any outcomes, one outside it.
fn reaches_out(succ: &[BTreeSet<usize>], among: &[bool]) -> bool {
    let mut out: Vec<bool> = (0..among.len()).map(|i| !among[i]).collect();
    loop {
        let more: Vec<usize> = (0..among.len())
            .filter(|&i| !out[i] && succ[i].iter().any(|&j| out[j]))
            .collect();
        if more.is_empty() {
            return out.iter().all(|&o| o);
        }
        for i in more {
            out[i] = true;
        }
    }
}

/// Forced progress among `among`: every component naive SIEVE cannot break has, from each of its
/// states, a path of firm outcomes within it to a state with a firm outcome outside it.
fn forced(l: &Loop, among: &[bool]) -> bool {
    sieve_left(l, among).iter().all(|part| {
        let mut out: Vec<usize> = part
            .iter()
            .copied()
            .filter(|&i| l.firm[i].iter().any(|j| !part.contains(j)))
            .collect();
        loop {
            let more: Vec<usize> = part
                .iter()
                .copied()
                .filter(|i| !out.contains(i) && l.firm[*i].iter().any(|j| out.contains(j)))
                .collect();
            if more.is_empty() {
                break;
            }
            out.extend(more);
        }
        out.len() == part.len()
    })
}

/// The components naive SIEVE cannot break (each as its states), in rounds as
/// [`sieve_terminates`] describes, going on past them.
fn sieve_left(l: &Loop, cyclic: &[bool]) -> Vec<Vec<usize>> {
    let n = l.states.len();
    let edges: Vec<&(usize, usize, BTreeSet<String>, BTreeSet<String>)> = l
        .labelled
        .iter()
        .filter(|(i, j, _, _)| cyclic[*i] && cyclic[*j])
        .collect();
    let mut removed = vec![false; edges.len()];
    let mut stuck: Vec<usize> = Vec::new();
    loop {
        let reach: Vec<Vec<bool>> = (0..n)
            .map(|s| {
                let mut seen = vec![false; n];
                let mut queue = VecDeque::from([s]);
                while let Some(u) = queue.pop_front() {
                    for (e, (a, b, _, _)) in edges.iter().enumerate() {
                        if !removed[e] && *a == u && !seen[*b] {
                            seen[*b] = true;
                            queue.push_back(*b);
                        }
                    }
                }
                seen
            })
            .collect();
        let same = |a: usize, b: usize| a == b || (reach[a][b] && reach[b][a]);
        let inside = |e: usize| {
            let (a, b, _, _) = edges[e];
            !removed[e] && same(*a, *b) && reach[*b][*a]
        };
        let inner: Vec<usize> = (0..edges.len())
            .filter(|&e| inside(e) && !stuck.contains(&edges[e].0))
            .collect();
        if inner.is_empty() {
            let mut parts: std::collections::BTreeMap<usize, Vec<usize>> = Default::default();
            for s in stuck {
                let r = (0..n).find(|&t| same(s, t)).unwrap();
                parts.entry(r).or_default().push(s);
            }
            return parts.into_values().collect();
        }
        // Group the inner edges by their component's smallest member.
        let rep = |s: usize| (0..n).find(|&t| same(s, t)).unwrap();
        let mut groups: std::collections::BTreeMap<usize, Vec<usize>> = Default::default();
        for &e in &inner {
            groups.entry(rep(edges[e].0)).or_default().push(e);
        }
        for es in groups.values() {
            let dec: BTreeSet<&String> = es.iter().flat_map(|&e| edges[e].2.iter()).collect();
            let inc: BTreeSet<&String> = es.iter().flat_map(|&e| edges[e].3.iter()).collect();
            let only_dec: BTreeSet<&String> = dec.difference(&inc).copied().collect();
            if only_dec.is_empty() {
                // Left as it is: every state of the component, from now on.
                for &e in es {
                    for s in [edges[e].0, edges[e].1] {
                        if !stuck.contains(&s) {
                            stuck.push(s);
                        }
                    }
                }
                continue;
            }
            for &e in es {
                if edges[e].2.iter().any(|q| only_dec.contains(q)) {
                    removed[e] = true;
                }
            }
        }
    }
}

/// The reference's evaluation of a network: its verdict, the steps
/// objective (worst-case steps summed for strong networks, expected steps
/// with equally likely outcomes summed for fair ones), and which behaviour
/// decides each non-goal state (by the model's state index).
pub struct Evaluation {
    pub verdict: Verdict,
    pub steps: f64,
    pub decided_by: Vec<(u64, usize)>,
}

pub fn evaluate(m: &Model, ran: &Ran) -> Evaluation {
    let l = closed_loop(m, ran);
    let verdict = verdict(&l);
    let n = l.states.len();
    let goal = &l.goal;
    let succ: Vec<Vec<usize>> = l.succ.iter().map(|s| s.iter().copied().collect()).collect();
    let decided_by = (0..n)
        .filter_map(|i| l.decided[i].map(|b| (m.encode(&l.states[i]), b)))
        .collect();
    let steps = match verdict {
        Verdict::Strong => {
            let mut rank: Vec<Option<f64>> = (0..n).map(|i| goal[i].then_some(0.0)).collect();
            loop {
                let mut changed = false;
                for i in 0..n {
                    if rank[i].is_none() && !succ[i].is_empty() && succ[i].iter().all(|&j| rank[j].is_some()) {
                        rank[i] = Some(1.0 + succ[i].iter().map(|&j| rank[j].unwrap()).fold(0.0, f64::max));
                        changed = true;
                    }
                }
                if !changed {
                    break;
                }
            }
            rank.iter().map(|r| r.unwrap_or(f64::INFINITY)).sum()
        }
        Verdict::Terminating | Verdict::Fair => {
            let mut e = vec![0.0f64; n];
            for _ in 0..200_000 {
                let mut delta: f64 = 0.0;
                for i in 0..n {
                    if goal[i] {
                        continue;
                    }
                    let v = 1.0 + l.firm[i].iter().map(|&j| e[j]).sum::<f64>() / l.firm[i].len() as f64;
                    delta = delta.max((v - e[i]).abs());
                    e[i] = v;
                }
                if delta < 1e-12 {
                    break;
                }
            }
            e.iter().sum()
        }
        _ => f64::INFINITY,
    };
    Evaluation {
        verdict,
        steps,
        decided_by,
    }
}
