//! Lower bounds for the search: the linear relaxation of covering the
//! undecided states (clarabel). The exact covering integer program
//! (microlp) is not used by the search; the tests use it to check that the
//! relaxation never exceeds the exact minimum.

use crate::bitset::Bitset;
use good_lp::{variable, Expression, ProblemVariables, Solution, SolverModel, Variable};

/// A covering instance: the states to cover and, per column, the states a
/// column covers (only the columns that cover something and are not
/// contained in another).
pub struct Cover {
    /// Rows: for each distinct row, the columns that cover it.
    rows: Vec<Vec<usize>>,
    n_cols: usize,
}

impl Cover {
    /// Builds the instance of covering `u` by `sets[i] ∩ u`. Returns `None`
    /// when some state of `u` is in no set (no cover exists).
    pub fn new(u: &Bitset, sets: &[&Bitset]) -> Option<Cover> {
        let mut cols: Vec<Bitset> = Vec::new();
        for s in sets {
            let mut c = (*s).clone();
            c.and_with(u);
            if !c.is_empty() {
                cols.push(c);
            }
        }
        // Keep the maximal columns: a contained column never helps a cover. (Each count once, not
        // at every comparison.)
        cols.sort_by_cached_key(|c| std::cmp::Reverse(c.count()));
        let mut kept: Vec<Bitset> = Vec::new();
        for c in cols {
            if !kept.iter().any(|k| c.is_subset_of(k)) {
                kept.push(c);
            }
        }
        let mut rows: Vec<Vec<usize>> = Vec::new();
        for s in u.ones() {
            let r: Vec<usize> = (0..kept.len()).filter(|&j| kept[j].get(s)).collect();
            if r.is_empty() {
                return None;
            }
            rows.push(r);
        }
        rows.sort();
        rows.dedup();
        Some(Cover {
            rows,
            n_cols: kept.len(),
        })
    }

    pub fn size(&self) -> usize {
        self.rows.len() * self.n_cols
    }

    fn program(&self, integer: bool) -> (ProblemVariables, Vec<Variable>, Expression) {
        let mut vars = ProblemVariables::new();
        let x: Vec<Variable> = (0..self.n_cols)
            .map(|_| {
                if integer {
                    vars.add(variable().binary())
                } else {
                    vars.add(variable().min(0.0).max(1.0))
                }
            })
            .collect();
        let objective: Expression = x.iter().copied().sum();
        (vars, x, objective)
    }

    /// The optimum of the linear relaxation, rounded up: a lower bound on
    /// the number of columns of any cover. `None` if the solver fails.
    pub fn lp_bound(&self) -> Option<usize> {
        let (vars, x, objective) = self.program(false);
        let mut model = vars.minimise(objective.clone()).using(good_lp::clarabel);
        for r in &self.rows {
            let e: Expression = r.iter().map(|&j| x[j]).sum();
            model = model.with(e.geq(1.0));
        }
        let sol = model.solve().ok()?;
        let v = sol.eval(&objective);
        Some((v - 1e-6).ceil().max(0.0) as usize)
    }

    /// The exact minimum cover, by integer programming: the reference the
    /// LP bound is tested against.
    pub fn ilp_optimum(&self) -> Option<usize> {
        let (vars, x, objective) = self.program(true);
        let mut model = vars.minimise(objective.clone()).using(good_lp::microlp);
        for r in &self.rows {
            let e: Expression = r.iter().map(|&j| x[j]).sum();
            model = model.with(e.geq(1.0));
        }
        let sol = model.solve().ok()?;
        Some(sol.eval(&objective).round() as usize)
    }
}

#[cfg(test)]
mod tests {
    use super::Cover;
    use crate::bitset::Bitset;
    use crate::rng::Rng;

    /// On random covering instances the rounded-up relaxation is a lower
    /// bound of the exact minimum, and reaches it on some.
    #[test]
    fn the_lp_bound_never_exceeds_the_exact_cover() {
        let mut rng = Rng::new(11);
        let (mut checked, mut tight) = (0, 0);
        for _ in 0..60 {
            let n = 6 + rng.below(10);
            let mut u = Bitset::new(n);
            for s in 0..n {
                u.set(s);
            }
            let sets: Vec<Bitset> = (0..3 + rng.below(6))
                .map(|_| {
                    let mut b = Bitset::new(n);
                    for s in 0..n {
                        if rng.chance(1, 3) {
                            b.set(s);
                        }
                    }
                    b
                })
                .collect();
            let refs: Vec<&Bitset> = sets.iter().collect();
            let Some(cover) = Cover::new(&u, &refs) else { continue };
            let lp = cover.lp_bound().expect("the LP solves");
            let exact = cover.ilp_optimum().expect("the ILP solves");
            assert!(lp <= exact, "LP bound {lp} above the exact cover {exact}");
            checked += 1;
            tight += usize::from(lp == exact);
        }
        assert!(checked >= 10, "only {checked} coverable instances");
        assert!(tight >= 1);
    }
}
