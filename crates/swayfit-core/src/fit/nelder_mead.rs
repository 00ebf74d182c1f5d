//! Nelder–Mead as Matlab's fminsearch (Lagarias et al. 1998), spec §8:
//! reflection 1, expansion 2, contraction 0.5, shrink 0.5; the first simplex is
//! x0 and x0 with each coordinate raised by 5% (0.00025 where it is zero);
//! stop when max|f_i − f_best| ≤ TolFun and max|x_i − x_best| ≤ TolX, or when
//! the iteration or evaluation budget is spent.
//!
//! Written here rather than taken from argmin: argmin 0.11 pins older nalgebra
//! and rand, and its simplex bookkeeping and stopping rule differ from
//! fminsearch's, which the paper used.

use serde::Serialize;

/// Why the search stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(example = json!("tolerance")))]
#[serde(rename_all = "kebab-case")]
pub enum StopReason {
    /// Both tolerances met.
    Tolerance,
    /// Iteration budget spent.
    MaxIterations,
    /// Evaluation budget spent.
    MaxEvaluations,
    /// Cancelled by the caller.
    Cancelled,
    /// Every point of the first simplex was infeasible (the model fell or a
    /// parameter left its valid range): there is nowhere to go.
    InfeasibleStart,
}

/// Tolerances and budgets.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NmSettings {
    pub tol_fun: f64,
    pub tol_x: f64,
    pub max_iterations: usize,
    pub max_evaluations: usize,
}

impl NmSettings {
    /// fminsearch defaults for `n` free coordinates.
    pub fn fminsearch(n: usize) -> Self {
        NmSettings {
            tol_fun: 1e-4,
            tol_x: 1e-4,
            max_iterations: 200 * n,
            max_evaluations: 200 * n,
        }
    }
}

/// Result of a search.
#[derive(Debug, Clone, PartialEq)]
pub struct NmOutcome {
    pub x: Vec<f64>,
    pub f: f64,
    pub iterations: usize,
    pub evaluations: usize,
    pub reason: StopReason,
}

/// The minimiser. `f` returns `f64::INFINITY` for infeasible points; `None`
/// from `f` means "cancelled" and stops the search at once.
pub struct NelderMead {
    pub settings: NmSettings,
}

impl NelderMead {
    /// The first simplex of fminsearch.
    pub fn initial_simplex(x0: &[f64]) -> Vec<Vec<f64>> {
        let mut v = vec![x0.to_vec()];
        for j in 0..x0.len() {
            let mut y = x0.to_vec();
            y[j] = if y[j] != 0.0 { 1.05 * y[j] } else { 0.00025 };
            v.push(y);
        }
        v
    }

    /// Minimises `f` from `x0`. `on_iteration(iteration, evaluations, best_f)` runs after each iteration.
    pub fn minimize(
        &self,
        x0: &[f64],
        f: impl FnMut(&[f64]) -> Option<f64>,
        on_iteration: impl FnMut(usize, usize, f64),
    ) -> NmOutcome {
        self.minimize_from(Self::initial_simplex(x0), f, on_iteration)
    }

    /// The first simplex of a search in log coordinates (spec §11): x0 and x0
    /// with each coordinate moved by `step` (0.05 ≈ 5 % in the parameter).
    pub fn log_simplex(x0: &[f64], step: f64) -> Vec<Vec<f64>> {
        let mut v = vec![x0.to_vec()];
        for j in 0..x0.len() {
            let mut y = x0.to_vec();
            y[j] += step;
            v.push(y);
        }
        v
    }

    /// Minimises `f` from `x0` and restarts from each result while it keeps
    /// improving (by more than `tol_fun`), at most `max_restarts` times: the
    /// one restart executor of both fits. An objective with plateaus (P50 and
    /// P95 move in whole spectral lines) can collapse a simplex early; a
    /// fresh one at the result either confirms it or moves on. `simplex`
    /// builds each start's simplex; `on_iteration` sees the iterations and
    /// evaluations summed over the restarts.
    pub fn minimize_restarted(
        &self,
        x0: &[f64],
        simplex: impl Fn(&[f64]) -> Vec<Vec<f64>>,
        max_restarts: usize,
        mut f: impl FnMut(&[f64]) -> Option<f64>,
        mut on_iteration: impl FnMut(usize, usize, f64),
    ) -> NmOutcome {
        let (mut iterations, mut evaluations) = (0, 0);
        let mut start = x0.to_vec();
        let mut best: Option<NmOutcome> = None;
        for round in 0..=max_restarts {
            let out = self.minimize_from(simplex(&start), &mut f, |it, ev, fb| {
                on_iteration(iterations + it, evaluations + ev, fb)
            });
            iterations += out.iterations;
            evaluations += out.evaluations;
            let best_f = best.as_ref().map_or(f64::INFINITY, |b| b.f);
            let improved = best_f - out.f > self.settings.tol_fun;
            let stop = out.reason != StopReason::Tolerance || !improved || round == max_restarts;
            let reason = out.reason;
            // A restart starts at the best point, so it ends no worse; on a
            // tie the later point is kept.
            if out.f <= best_f || best.is_none() {
                start.clone_from(&out.x);
                best = Some(out);
            }
            if let Some(b) = best.as_mut() {
                b.reason = reason;
            }
            if stop {
                break;
            }
        }
        let mut out = best.unwrap_or(NmOutcome {
            x: start,
            f: f64::INFINITY,
            iterations: 0,
            evaluations: 0,
            reason: StopReason::Tolerance,
        });
        out.iterations = iterations;
        out.evaluations = evaluations;
        out
    }

    /// Minimises `f` from the simplex `v` (n + 1 vertices of n coordinates).
    pub fn minimize_from(
        &self,
        v: Vec<Vec<f64>>,
        f: impl FnMut(&[f64]) -> Option<f64>,
        mut on_iteration: impl FnMut(usize, usize, f64),
    ) -> NmOutcome {
        let mut search = Simplex {
            n: v.len().saturating_sub(1),
            fv: Vec::with_capacity(v.len()),
            v,
            f,
            evals: 0,
        };
        let s = self.settings;
        if search.evaluate_vertices().is_err() {
            return search.outcome(0, StopReason::Cancelled);
        }
        let mut it = 1usize;
        on_iteration(it, search.evals, search.fv[0]);
        if search.fv.iter().all(|y| !y.is_finite()) {
            return search.outcome(it, StopReason::InfeasibleStart);
        }
        loop {
            if search.converged(s.tol_fun, s.tol_x) {
                return search.outcome(it, StopReason::Tolerance);
            }
            if it >= s.max_iterations {
                return search.outcome(it, StopReason::MaxIterations);
            }
            if search.evals >= s.max_evaluations {
                return search.outcome(it, StopReason::MaxEvaluations);
            }
            if search.iterate().is_err() {
                return search.outcome(it, StopReason::Cancelled);
            }
            it += 1;
            on_iteration(it, search.evals, search.fv[0]);
        }
    }
}

/// The objective returned None: the caller cancelled.
struct Cancelled;

/// The simplex, its values and the objective, during one search.
struct Simplex<F> {
    n: usize,
    v: Vec<Vec<f64>>,
    fv: Vec<f64>,
    f: F,
    evals: usize,
}

impl<F: FnMut(&[f64]) -> Option<f64>> Simplex<F> {
    fn eval(&mut self, x: &[f64]) -> Result<f64, Cancelled> {
        self.evals += 1;
        (self.f)(x).ok_or(Cancelled)
    }

    /// The first simplex's values, sorted.
    fn evaluate_vertices(&mut self) -> Result<(), Cancelled> {
        for i in 0..self.v.len() {
            let x = self.v[i].clone();
            match self.eval(&x) {
                Ok(y) => self.fv.push(y),
                Err(c) => {
                    self.fv.resize(self.v.len(), f64::INFINITY);
                    return Err(c);
                }
            }
        }
        sort(&mut self.v, &mut self.fv);
        Ok(())
    }

    /// fminsearch's rule: both the value spread and the vertex spread within tolerance.
    fn converged(&self, tol_fun: f64, tol_x: f64) -> bool {
        let fspread = self.fv[1..]
            .iter()
            .map(|y| (y - self.fv[0]).abs())
            .fold(0.0, f64::max);
        let xspread = self.v[1..]
            .iter()
            .flat_map(|p| p.iter().zip(&self.v[0]).map(|(a, b)| (a - b).abs()))
            .fold(0.0, f64::max);
        fspread <= tol_fun && xspread <= tol_x
    }

    /// x̄ + t (x_worst − x̄), x̄ the centroid of all but the worst vertex.
    fn along(&self, t: f64) -> Vec<f64> {
        let n = self.n;
        (0..n)
            .map(|j| {
                let xbar = self.v[..n].iter().map(|p| p[j]).sum::<f64>() / n as f64;
                xbar + t * (self.v[n][j] - xbar)
            })
            .collect()
    }

    fn replace_worst(&mut self, x: Vec<f64>, fx: f64) {
        let n = self.n;
        self.v[n] = x;
        self.fv[n] = fx;
    }

    /// One iteration: reflect, then expand, accept, contract or shrink.
    fn iterate(&mut self) -> Result<(), Cancelled> {
        let n = self.n;
        let xr = self.along(-1.0);
        let fxr = self.eval(&xr)?;
        if fxr < self.fv[0] {
            self.expand(xr, fxr)?;
        } else if fxr < self.fv[n - 1] {
            self.replace_worst(xr, fxr);
        } else if !self.contract(fxr)? {
            self.shrink()?;
        }
        sort(&mut self.v, &mut self.fv);
        Ok(())
    }

    /// The reflection beat the best point: try twice as far.
    fn expand(&mut self, xr: Vec<f64>, fxr: f64) -> Result<(), Cancelled> {
        let xe = self.along(-2.0);
        let fxe = self.eval(&xe)?;
        if fxe < fxr {
            self.replace_worst(xe, fxe);
        } else {
            self.replace_worst(xr, fxr);
        }
        Ok(())
    }

    /// Outside contraction (the reflection beat the worst) or inside; false
    /// when neither helps and the simplex must shrink.
    fn contract(&mut self, fxr: f64) -> Result<bool, Cancelled> {
        let n = self.n;
        if fxr < self.fv[n] {
            let xc = self.along(-0.5);
            let fxc = self.eval(&xc)?;
            if fxc <= fxr {
                self.replace_worst(xc, fxc);
                return Ok(true);
            }
        } else {
            let xcc = self.along(0.5);
            let fxcc = self.eval(&xcc)?;
            if fxcc < self.fv[n] {
                self.replace_worst(xcc, fxcc);
                return Ok(true);
            }
        }
        Ok(false)
    }

    /// Every vertex halfway to the best.
    fn shrink(&mut self) -> Result<(), Cancelled> {
        for i in 1..=self.n {
            let p: Vec<f64> = (0..self.n)
                .map(|j| self.v[0][j] + 0.5 * (self.v[i][j] - self.v[0][j]))
                .collect();
            self.fv[i] = self.eval(&p)?;
            self.v[i] = p;
        }
        Ok(())
    }

    /// The best vertex and the counts.
    fn outcome(&self, iterations: usize, reason: StopReason) -> NmOutcome {
        let (i, _) = self
            .fv
            .iter()
            .enumerate()
            .fold(
                (0, f64::INFINITY),
                |acc, (i, &x)| if x < acc.1 { (i, x) } else { acc },
            );
        NmOutcome {
            x: self.v[i].clone(),
            f: self.fv.get(i).copied().unwrap_or(f64::INFINITY),
            iterations,
            evaluations: self.evals,
            reason,
        }
    }
}

/// Orders the vertices by value, stably (fminsearch sorts with ties kept in place).
fn sort(v: &mut Vec<Vec<f64>>, fv: &mut Vec<f64>) {
    let mut idx: Vec<usize> = (0..fv.len()).collect();
    idx.sort_by(|&a, &b| fv[a].total_cmp(&fv[b]));
    *v = idx.iter().map(|&i| v[i].clone()).collect();
    *fv = idx.iter().map(|&i| fv[i]).collect();
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(x0: &[f64], f: impl Fn(&[f64]) -> f64, s: NmSettings) -> NmOutcome {
        NelderMead { settings: s }.minimize(x0, |x| Some(f(x)), |_, _, _| {})
    }

    #[test]
    fn first_simplex_is_fminsearch_s() {
        let v = NelderMead::initial_simplex(&[1.0, 2.0, 0.0]);
        assert_eq!(v[0], vec![1.0, 2.0, 0.0]);
        assert_eq!(v[1], vec![1.05, 2.0, 0.0]);
        assert_eq!(v[2], vec![1.0, 2.1, 0.0]);
        assert_eq!(v[3], vec![1.0, 2.0, 0.00025]);
    }

    #[test]
    fn shifted_quadratic() {
        let f = |x: &[f64]| {
            (x[0] - 1.3).powi(2) + 2.0 * (x[1] + 0.7).powi(2) + 0.5 * (x[2] - 2.0).powi(2)
        };
        let s = NmSettings {
            tol_fun: 1e-10,
            tol_x: 1e-8,
            max_iterations: 5000,
            max_evaluations: 5000,
        };
        let o = run(&[1.0, 1.0, 1.0], f, s);
        assert_eq!(o.reason, StopReason::Tolerance);
        assert!(
            (o.x[0] - 1.3).abs() < 1e-6
                && (o.x[1] + 0.7).abs() < 1e-6
                && (o.x[2] - 2.0).abs() < 1e-6,
            "{:?}",
            o.x
        );
    }

    #[test]
    fn rosenbrock_matches_fminsearch() {
        // fminsearch(@rosen, [-1.2 1]) reaches [1 1] with defaults; Matlab
        // reports about 85 iterations and 159 evaluations.
        let f = |x: &[f64]| 100.0 * (x[1] - x[0] * x[0]).powi(2) + (1.0 - x[0]).powi(2);
        let o = run(&[-1.2, 1.0], f, NmSettings::fminsearch(2));
        assert_eq!(o.reason, StopReason::Tolerance);
        assert!(
            (o.x[0] - 1.0).abs() < 1e-3 && (o.x[1] - 1.0).abs() < 2e-3,
            "{:?}",
            o.x
        );
        assert!(o.f < 1e-7);
        assert!(
            (60..=120).contains(&o.iterations),
            "{} iterations",
            o.iterations
        );
        assert!(o.evaluations < 250, "{} evaluations", o.evaluations);
    }

    #[test]
    fn stopping_rule_is_both_tolerances() {
        // A flat function meets TolFun at once but must also meet TolX: the
        // simplex keeps shrinking until its size is ≤ TolX.
        let o = run(&[1.0, 1.0], |_| 0.0, NmSettings::fminsearch(2));
        assert_eq!(o.reason, StopReason::Tolerance);
        assert!(o.iterations > 1);
        // Budgets stop a search that cannot converge.
        let s = NmSettings {
            max_iterations: 10,
            ..NmSettings::fminsearch(2)
        };
        let o = run(
            &[-1.2, 1.0],
            |x| 100.0 * (x[1] - x[0] * x[0]).powi(2) + (1.0 - x[0]).powi(2),
            s,
        );
        assert_eq!(o.reason, StopReason::MaxIterations);
        assert_eq!(o.iterations, 10);
    }

    #[test]
    fn cancel_and_infeasible() {
        let mut calls = 0;
        let o = NelderMead {
            settings: NmSettings::fminsearch(2),
        }
        .minimize(
            &[1.0, 1.0],
            |x| {
                calls += 1;
                if calls > 5 {
                    None
                } else {
                    Some(x[0] * x[0] + x[1] * x[1])
                }
            },
            |_, _, _| {},
        );
        assert_eq!(o.reason, StopReason::Cancelled);
        assert_eq!(o.evaluations, 6);
        let o = run(&[1.0, 1.0], |_| f64::INFINITY, NmSettings::fminsearch(2));
        assert_eq!(o.reason, StopReason::InfeasibleStart);
    }
}
