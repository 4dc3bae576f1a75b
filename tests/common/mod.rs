//! The reference (oracle) shared by the integration tests: a deliberately
//! simple explicit-graph evaluation of a network, with its own formula
//! evaluation and successor enumeration (no bitsets, no library code beyond
//! the model's data).
#![allow(dead_code)]

use ranc::model::{Formula, Model};
use ranc::ran::Ran;
use ranc::verify::Verdict;
use std::collections::{BTreeSet, VecDeque};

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
}

pub fn closed_loop(m: &Model, ran: &Ran) -> Loop {
    let states: Vec<Vec<u32>> = all_valuations(m)
        .into_iter()
        .filter(|v| m.invariants.iter().all(|f| eval(f, v)))
        .collect();
    let index = |v: &Vec<u32>| states.iter().position(|w| w == v);
    let goal: Vec<bool> = states.iter().map(|v| eval(&m.goal, v)).collect();
    let mut succ: Vec<BTreeSet<usize>> = vec![BTreeSet::new(); states.len()];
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
            // All combinations of the effects' values.
            let mut outs = vec![v.clone()];
            for e in &r.effects {
                let mut next = Vec::new();
                for o in &outs {
                    for x in e.values.iter() {
                        let mut w = o.clone();
                        w[e.sensor.0 as usize] = x;
                        next.push(w);
                    }
                }
                outs = next;
            }
            for o in outs {
                if o != *v {
                    if let Some(j) = index(&o) {
                        succ[i].insert(j);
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
    }
}

/// The reference verdict: backward BFS (reachability) and peeling (cycles)
/// over the explicit closed loop.
pub fn reference(m: &Model, ran: &Ran) -> Verdict {
    verdict(&closed_loop(m, ran))
}

fn verdict(l: &Loop) -> Verdict {
    let (goal, succ) = (&l.goal, &l.succ);
    let n = l.states.len();
    let mut can_reach = goal.clone();
    let mut queue: VecDeque<usize> = (0..n).filter(|&i| goal[i]).collect();
    while let Some(t) = queue.pop_front() {
        for p in 0..n {
            if !can_reach[p] && succ[p].contains(&t) {
                can_reach[p] = true;
                queue.push_back(p);
            }
        }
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
        return if alive.iter().any(|&a| a) {
            Verdict::Fair
        } else {
            Verdict::Strong
        };
    }
    if (0..n).any(|i| !goal[i] && l.decided[i].is_none()) {
        Verdict::Uncovered
    } else if (0..n).any(|i| !goal[i] && l.decided[i].is_some() && succ[i].is_empty()) {
        Verdict::Stuck
    } else {
        Verdict::Trap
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
        Verdict::Fair => {
            let mut e = vec![0.0f64; n];
            for _ in 0..200_000 {
                let mut delta: f64 = 0.0;
                for i in 0..n {
                    if goal[i] {
                        continue;
                    }
                    let v = 1.0 + succ[i].iter().map(|&j| e[j]).sum::<f64>() / succ[i].len() as f64;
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
