//! Expected steps to the goal under a fixed policy: the linear system `v(s) = 1 + mean of v over
//! the successors of s`, the mean weighted by the outcomes' probabilities where the rules have
//! rates (else every outcome of an action equally likely), solved component by component.
//!
//! The policy's transition graph splits into strongly connected components; solved in reverse
//! topological order (Tarjan's order: a component comes after every component it can reach), each
//! component is a small system whose outside values are known. Components of up to
//! [`MAX_DENSE_COMPONENT`] states are solved by LU decomposition (exact up to rounding); larger
//! ones by Gauss-Seidel sweeps, and [`Solve`] says so.

use nalgebra::{DMatrix, DVector};

/// Components of at most this many states are solved by dense LU decomposition. Default 1 500
/// (a solve of that size takes about 0.1 s); range 1 to any (the memory is its square in f64).
pub const MAX_DENSE_COMPONENT: usize = 1500;
/// Sweeps of Gauss-Seidel at most, for a component too large for the dense solve. Default 100 000.
pub const MAX_SWEEPS: u32 = 100_000;
/// A swept component has converged when no value changed by more than this in a sweep. Default
/// 1e-12.
pub const TOLERANCE: f64 = 1e-12;

/// The outcomes of one (state, action): the successors and their probabilities (`None`: equally
/// likely).
#[derive(Clone, Copy, Debug)]
pub struct Outcomes<'a> {
    pub to: &'a [u32],
    pub p: Option<&'a [f64]>,
    /// What taking the action costs: 1 step, or its expected ticks where the rules have `ticks`.
    pub cost: f64,
}

impl<'a> Outcomes<'a> {
    /// Successors equally likely, each step costing 1: the semantics without rates and ticks.
    pub fn equally_likely(to: &'a [u32]) -> Outcomes<'a> {
        Outcomes { to, p: None, cost: 1.0 }
    }

    /// Each successor with its probability.
    pub fn iter(self) -> impl Iterator<Item = (u32, f64)> + 'a {
        let uniform = 1.0 / self.to.len() as f64;
        self.to
            .iter()
            .enumerate()
            .map(move |(i, &t)| (t, self.p.map_or(uniform, |p| p[i])))
    }

    /// The mean of `v` over the successors.
    pub fn mean(self, v: &[f64]) -> f64 {
        match self.p {
            None => self.to.iter().map(|&t| v[t as usize]).sum::<f64>() / self.to.len() as f64,
            Some(p) => self.to.iter().zip(p).map(|(&t, &p)| p * v[t as usize]).sum(),
        }
    }
}

/// How a solve went: exact (every component by LU), or with the components it swept and how their
/// sweeps ended (the stop reason when [`MAX_SWEEPS`] cut them short).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct Solve {
    /// States in the largest strongly connected component of the policy.
    pub largest_component: usize,
    /// Components solved by sweeps (too large for LU).
    pub swept_components: usize,
    /// The most sweeps a swept component took.
    pub sweeps: u32,
    /// The largest change of the last sweep of any swept component (0 when none was swept).
    pub residual: f64,
}

impl Solve {
    /// Every component solved by LU.
    pub fn exact(&self) -> bool {
        self.swept_components == 0
    }

    /// Exact, or every swept component converged to [`TOLERANCE`].
    pub fn converged(&self) -> bool {
        self.exact() || self.residual < TOLERANCE
    }

    fn merge(&mut self, o: Solve) {
        self.largest_component = self.largest_component.max(o.largest_component);
        self.swept_components += o.swept_components;
        self.sweeps = self.sweeps.max(o.sweeps);
        self.residual = self.residual.max(o.residual);
    }
}

/// Solves for `v` on `states` (the non-goal states the policy acts in, each with its successors
/// `succ(s)`, none empty); every other state's value is read from `v` (0 at goals). A component
/// the policy cannot leave and that holds no goal gets infinity.
pub fn solve<'a>(states: &[usize], succ: impl Fn(usize) -> Outcomes<'a>, v: &mut [f64]) -> Solve {
    let n = v.len();
    // Local numbering of the states to solve.
    const NONE: u32 = u32::MAX;
    let mut local = vec![NONE; n];
    for (i, &s) in states.iter().enumerate() {
        local[s] = i as u32;
    }
    let mut out = Solve::default();
    for component in components(states, &local, &succ) {
        out.merge(solve_component(&component, &succ, v));
    }
    out
}

/// Tarjan's strongly connected components of the policy's graph on `states`, iteratively, in
/// reverse topological order (every component after the components it reaches).
fn components<'a>(states: &[usize], local: &[u32], succ: &impl Fn(usize) -> Outcomes<'a>) -> Vec<Vec<usize>> {
    const UNSEEN: u32 = u32::MAX;
    let m = states.len();
    let mut index = vec![UNSEEN; m];
    let mut low = vec![0u32; m];
    let mut on_stack = vec![false; m];
    let mut stack: Vec<u32> = Vec::new();
    let mut out = Vec::new();
    let mut next = 0u32;
    // The call stack: (local state, position in its successor list).
    let mut calls: Vec<(u32, usize)> = Vec::new();
    for root in 0..m as u32 {
        if index[root as usize] != UNSEEN {
            continue;
        }
        calls.push((root, 0));
        index[root as usize] = next;
        low[root as usize] = next;
        next += 1;
        stack.push(root);
        on_stack[root as usize] = true;
        while let Some(&mut (x, ref mut pos)) = calls.last_mut() {
            let ss = succ(states[x as usize]).to;
            if *pos < ss.len() {
                let t = local[ss[*pos] as usize];
                *pos += 1;
                if t == u32::MAX {
                    continue; // outside: a goal or a state already known
                }
                if index[t as usize] == UNSEEN {
                    index[t as usize] = next;
                    low[t as usize] = next;
                    next += 1;
                    stack.push(t);
                    on_stack[t as usize] = true;
                    calls.push((t, 0));
                } else if on_stack[t as usize] {
                    low[x as usize] = low[x as usize].min(index[t as usize]);
                }
                continue;
            }
            calls.pop();
            if let Some(&(parent, _)) = calls.last() {
                low[parent as usize] = low[parent as usize].min(low[x as usize]);
            }
            if low[x as usize] == index[x as usize] {
                let mut comp = Vec::new();
                while let Some(y) = stack.pop() {
                    on_stack[y as usize] = false;
                    comp.push(states[y as usize]);
                    if y == x {
                        break;
                    }
                }
                comp.sort_unstable();
                out.push(comp);
            }
        }
    }
    out
}

fn solve_component<'a>(comp: &[usize], succ: &impl Fn(usize) -> Outcomes<'a>, v: &mut [f64]) -> Solve {
    let k = comp.len();
    let mut report = Solve {
        largest_component: k,
        ..Solve::default()
    };
    if k == 1 {
        // One state: its self-loops and its known successors.
        let s = comp[0];
        let out = succ(s);
        if out.p.is_none() && out.cost == 1.0 {
            // Equally likely outcomes, in the arithmetic used before rates (the same rounding).
            let ss = out.to;
            let selfs = ss.iter().filter(|&&t| t as usize == s).count() as f64;
            let rest: f64 = ss.iter().filter(|&&t| t as usize != s).map(|&t| v[t as usize]).sum();
            let n = ss.len() as f64;
            v[s] = if selfs == n {
                f64::INFINITY
            } else {
                (1.0 + rest / n) / (1.0 - selfs / n)
            };
            return report;
        }
        let (mut selfs, mut rest) = (0.0, 0.0);
        let mut leaves = false;
        for (t, p) in out.iter() {
            if t as usize == s {
                selfs += p;
            } else {
                rest += p * v[t as usize];
                leaves = true;
            }
        }
        v[s] = if !leaves {
            f64::INFINITY
        } else {
            (out.cost + rest) / (1.0 - selfs)
        };
        return report;
    }
    // Position of each state in the component (the component's states are sorted).
    let pos = |t: usize| comp.binary_search(&t).ok();
    if k <= MAX_DENSE_COMPONENT {
        let mut a = DMatrix::<f64>::identity(k, k);
        let mut b = DVector::<f64>::from_element(k, 1.0);
        for (i, &s) in comp.iter().enumerate() {
            let out = succ(s);
            b[i] = out.cost;
            for (t, p) in out.iter() {
                match pos(t as usize) {
                    Some(j) => a[(i, j)] -= p,
                    None => b[i] += p * v[t as usize],
                }
            }
        }
        match a.lu().solve(&b) {
            Some(x) if x.iter().all(|y| y.is_finite() && *y >= 1.0 - 1e-9) => {
                for (i, &s) in comp.iter().enumerate() {
                    v[s] = x[i];
                }
            }
            // Singular: the component cannot reach the goal.
            _ => comp.iter().for_each(|&s| v[s] = f64::INFINITY),
        }
        return report;
    }
    // Too large for LU: Gauss-Seidel from below (values rise to the solution).
    for &s in comp {
        v[s] = 0.0;
    }
    report.swept_components = 1;
    report.residual = f64::INFINITY;
    for sweep in 1..=MAX_SWEEPS {
        let mut residual: f64 = 0.0;
        for &s in comp {
            let out = succ(s);
            let new = out.cost + out.mean(v);
            residual = residual.max((new - v[s]).abs());
            v[s] = new;
        }
        report.sweeps = sweep;
        report.residual = residual;
        if residual < TOLERANCE {
            break;
        }
    }
    report
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A walk on a line 0..=n with the goal at 0, stepping left or right (reflected at n): the
    /// expected steps from i are i(2n - i + 1) by the textbook formula for a reflecting walk.
    #[test]
    fn the_reflecting_walk_matches_its_closed_form() {
        let n = 30usize;
        let succs: Vec<Vec<u32>> = (0..=n)
            .map(|i| {
                if i == 0 {
                    vec![]
                } else if i == n {
                    vec![(n - 1) as u32, n as u32]
                } else {
                    vec![(i - 1) as u32, (i + 1) as u32]
                }
            })
            .collect();
        let states: Vec<usize> = (1..=n).collect();
        let mut v = vec![0.0; n + 1];
        let r = solve(&states, |s| Outcomes::equally_likely(&succs[s]), &mut v);
        assert!(r.exact());
        assert_eq!(r.largest_component, n);
        for (i, &x) in v.iter().enumerate() {
            let want = (i * (2 * n - i + 1)) as f64;
            assert!((x - want).abs() < 1e-6 * want.max(1.0), "v[{i}] = {x}, want {want}");
        }
    }

    /// Components in a chain: each state steps to itself or the next; two steps each on average.
    #[test]
    fn self_loops_and_chains_of_components() {
        let succs: Vec<Vec<u32>> = vec![vec![], vec![0, 1], vec![1, 2], vec![2, 3]];
        let mut v = vec![0.0; 4];
        let r = solve(&[1, 2, 3], |s| Outcomes::equally_likely(&succs[s]), &mut v);
        assert_eq!(r.largest_component, 1);
        assert_eq!(v, vec![0.0, 2.0, 4.0, 6.0]);
    }

    /// A component that never leaves gets infinity, the dense path and the one-state path alike.
    #[test]
    fn a_closed_component_without_goal_is_infinite() {
        let succs: Vec<Vec<u32>> = vec![vec![], vec![2], vec![1], vec![3]];
        let mut v = vec![0.0; 4];
        solve(&[1, 2, 3], |s| Outcomes::equally_likely(&succs[s]), &mut v);
        assert!(v[1].is_infinite() && v[2].is_infinite() && v[3].is_infinite());
    }

    /// Weighted outcomes: a state that reaches the goal with probability 1/4 and stays otherwise
    /// takes 4 steps; a pair that leaves with 1/10 (1 -> 0 or 2, 2 -> 1) takes 19 and 20.
    #[test]
    fn probabilities_weigh_the_outcomes() {
        let succs: Vec<Vec<u32>> = vec![vec![], vec![0, 1], vec![0, 2], vec![1]];
        let probs: Vec<Vec<f64>> = vec![vec![], vec![0.25, 0.75], vec![0.1, 0.9], vec![1.0]];
        let at = |s: usize| Outcomes {
            to: &succs[s],
            p: Some(&probs[s]),
            cost: 1.0,
        };
        let mut v = vec![0.0; 4];
        solve(&[1], at, &mut v);
        assert!((v[1] - 4.0).abs() < 1e-9, "{}", v[1]);
        let pair: Vec<Vec<u32>> = vec![vec![], vec![0, 2], vec![1]];
        let pair_p: Vec<Vec<f64>> = vec![vec![], vec![0.1, 0.9], vec![1.0]];
        let mut v = vec![0.0; 3];
        solve(
            &[1, 2],
            |s| Outcomes {
                to: &pair[s],
                p: Some(&pair_p[s]),
                cost: 1.0,
            },
            &mut v,
        );
        assert!((v[1] - 19.0).abs() < 1e-9 && (v[2] - 20.0).abs() < 1e-9, "{v:?}");
    }
}
