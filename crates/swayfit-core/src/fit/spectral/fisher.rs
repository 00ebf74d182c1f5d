//! Fisher scoring and Fisher-information intervals of the Whittle
//! estimate (spec §11): the information matrix inverted, intervals and
//! correlations on log parameters, and the scoring iteration that polishes
//! the search's optimum.

use super::likelihood::{
    CONFIDENCE_LEVEL, LOG_STEP, POORLY_DETERMINED_SE_LOG, WhittleLikelihood, params_at, sum_of_logs,
};
use crate::fit::options::{CancelToken, FitOptions, Progress};
use crate::fit::report::{Confidence, Correlation, Interval, Z_95};
use crate::model::{ControlParams, ParamName};
use std::collections::BTreeMap;

/// The inverse of a symmetric positive-definite matrix by Cholesky; None if
/// it is not positive definite (a parameter the data do not inform at all).
pub(crate) fn spd_inverse(a: &[Vec<f64>]) -> Option<Vec<Vec<f64>>> {
    let n = a.len();
    let mut l = vec![vec![0.0; n]; n];
    for i in 0..n {
        for j in 0..=i {
            let s: f64 = a[i][j] - (0..j).map(|k| l[i][k] * l[j][k]).sum::<f64>();
            if i == j {
                let floor = 1e-12 * a[i][i].abs().max(f64::MIN_POSITIVE);
                if s.is_nan() || s <= floor {
                    return None;
                }
                l[i][i] = s.sqrt();
            } else {
                l[i][j] = s / l[j][j];
            }
        }
    }
    // Solve L Lᵀ X = I column by column.
    let mut inv = vec![vec![0.0; n]; n];
    #[allow(clippy::needless_range_loop)] // triangular solves read best with indices
    for c in 0..n {
        let mut y = vec![0.0; n];
        for i in 0..n {
            let e = if i == c { 1.0 } else { 0.0 };
            y[i] = (e - (0..i).map(|k| l[i][k] * y[k]).sum::<f64>()) / l[i][i];
        }
        for i in (0..n).rev() {
            let s: f64 = (i + 1..n).map(|k| l[k][i] * inv[k][c]).sum();
            inv[i][c] = (y[i] - s) / l[i][i];
        }
    }
    Some(inv)
}

/// Intervals and correlations of `free` at `p` from the Fisher information,
/// inflated by the taper (spec §11 item 5).
pub(crate) fn fisher_uncertainty(
    w: &WhittleLikelihood,
    p: &ControlParams,
    free: &[ParamName],
    taper_inflation: f64,
) -> Option<(Confidence, Correlation)> {
    let cov = spd_inverse(&w.fisher(p, free))?;
    let se: Vec<f64> = (0..free.len())
        .map(|i| (taper_inflation * cov[i][i]).sqrt())
        .collect();
    let params = free
        .iter()
        .zip(&se)
        .map(|(name, s)| {
            let v = p.get(*name);
            (
                *name,
                Interval {
                    se_log: *s,
                    lo: v * (-Z_95 * s).exp(),
                    hi: v * (Z_95 * s).exp(),
                    poorly_determined: *s > POORLY_DETERMINED_SE_LOG,
                    profile: None,
                },
            )
        })
        .collect::<BTreeMap<_, _>>();
    let matrix = (0..free.len())
        .map(|i| {
            (0..free.len())
                .map(|j| cov[i][j] / (cov[i][i] * cov[j][j]).sqrt())
                .collect()
        })
        .collect();
    Some((
        Confidence {
            level: CONFIDENCE_LEVEL,
            params,
        },
        Correlation {
            names: free.to_vec(),
            matrix,
        },
    ))
}

/// Where Fisher scoring ended.
pub(super) struct Scored {
    pub(super) x: Vec<f64>,
    pub(super) iterations: usize,
    pub(super) evaluations: usize,
    pub(super) converged: bool,
}

/// Most Fisher-scoring iterations before Nelder–Mead takes over.
const MAX_SCORING_ITERATIONS: usize = 40;
/// Largest step in any log parameter (a factor e): far from the optimum the
/// quadratic model is not to be trusted further.
const MAX_LOG_STEP: f64 = 1.0;

/// The profiled likelihood as Fisher scoring sees it: the searched log
/// parameters x around `start`, the pooled periodogram lines.
struct Scoring<'a> {
    w: &'a WhittleLikelihood,
    start: &'a ControlParams,
    searched: &'a [ParamName],
    power: Vec<f64>,
    lines: f64,
}

impl Scoring<'_> {
    /// E₁ at x (None where infeasible).
    fn unit(&self, x: &[f64]) -> Option<Vec<f64>> {
        self.w.unit_lines(&params_at(self.start, self.searched, x))
    }

    /// K_N² profiled at E₁.
    fn kn2(&self, e1: &[f64]) -> f64 {
        self.power.iter().zip(e1).map(|(i, e)| i / e).sum::<f64>() / self.lines
    }

    /// The profiled negative log-likelihood at E₁.
    fn value(&self, e1: &[f64]) -> f64 {
        sum_of_logs(e1) + self.lines * self.kn2(e1).ln() + self.lines
    }

    /// d_kj = ∂ ln E₁_k/∂x_j by forward differences (backward where the
    /// forward step is infeasible); `evaluations` counts the E₁ computed.
    fn log_derivatives(
        &self,
        x: &[f64],
        e1: &[f64],
        evaluations: &mut usize,
    ) -> Option<Vec<Vec<f64>>> {
        (0..x.len())
            .map(|j| {
                let mut xs = x.to_vec();
                xs[j] += LOG_STEP;
                *evaluations += 1;
                let (e, sign) = match self.unit(&xs) {
                    Some(e) => (e, 1.0),
                    None => {
                        xs[j] -= 2.0 * LOG_STEP;
                        *evaluations += 1;
                        (self.unit(&xs)?, -1.0)
                    }
                };
                Some(
                    e.iter()
                        .zip(e1)
                        .map(|(a, b)| sign * (a.ln() - b.ln()) / LOG_STEP)
                        .collect(),
                )
            })
            .collect()
    }

    /// The scoring step −F⁻¹g (its longest component at most
    /// [`MAX_LOG_STEP`]) and the slope gᵀstep along it.
    fn step(&self, d: &[Vec<f64>], e1: &[f64]) -> Option<(Vec<f64>, f64)> {
        let np = d.len();
        let kn2 = self.kn2(e1);
        let r: Vec<f64> = self
            .power
            .iter()
            .zip(e1)
            .map(|(i, e)| 1.0 - i / (kn2 * e))
            .collect();
        let g: Vec<f64> = d
            .iter()
            .map(|dj| dj.iter().zip(&r).map(|(a, b)| a * b).sum())
            .collect();
        let sums: Vec<f64> = d.iter().map(|dj| dj.iter().sum()).collect();
        let fisher: Vec<Vec<f64>> = (0..np)
            .map(|a| {
                (0..np)
                    .map(|b| {
                        d[a].iter().zip(&d[b]).map(|(x, y)| x * y).sum::<f64>()
                            - sums[a] * sums[b] / self.lines
                    })
                    .collect()
            })
            .collect();
        let inv = spd_inverse(&fisher)?;
        let mut step: Vec<f64> = (0..np)
            .map(|a| -(0..np).map(|b| inv[a][b] * g[b]).sum::<f64>())
            .collect();
        let longest = step.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        if longest > MAX_LOG_STEP {
            step.iter_mut().for_each(|v| *v *= MAX_LOG_STEP / longest);
        }
        let slope = g.iter().zip(&step).map(|(a, b)| a * b).sum();
        Some((step, slope))
    }

    /// Backtracking (Armijo) along `step` from x, where the value is `f`:
    /// the accepted point, its E₁, value and step fraction.
    fn line_search(
        &self,
        x: &[f64],
        step: &[f64],
        slope: f64,
        f: f64,
        evaluations: &mut usize,
    ) -> Option<(Vec<f64>, Vec<f64>, f64, f64)> {
        let mut t = 1.0;
        for _ in 0..12 {
            let trial: Vec<f64> = x.iter().zip(step).map(|(x, s)| x + t * s).collect();
            *evaluations += 1;
            if let Some(e) = self.unit(&trial) {
                let ft = self.value(&e);
                if ft <= f + 1e-4 * t * slope {
                    return Some((trial, e, ft, t));
                }
            }
            t /= 2.0;
        }
        None
    }
}

/// Fisher scoring on the profiled likelihood in log parameters: with d_k =
/// ∂ ln E₁_k/∂x (forward differences), r_k = 1 − I_k/(K_N² E₁_k), the
/// gradient is g = Σ r_k d_k and the expected Hessian the centred
/// F = Σ d_k d_kᵀ − (Σd_k)(Σd_k)ᵀ/n (K_N profiled); steps −F⁻¹g with
/// backtracking, unstable points infeasible (spec §11, §13).
pub(super) fn fisher_scoring(
    w: &WhittleLikelihood,
    start: &ControlParams,
    searched: &[ParamName],
    opts: &FitOptions,
    progress: &(dyn Fn(Progress) + Sync),
    cancel: &CancelToken,
) -> Scored {
    let power: Vec<f64> = w
        .trials
        .iter()
        .flat_map(|(_, i)| i.iter().copied())
        .collect();
    let problem = Scoring {
        w,
        start,
        searched,
        lines: power.len() as f64,
        power,
    };
    let mut out = Scored {
        x: vec![0.0; searched.len()],
        iterations: 0,
        evaluations: 0,
        converged: false,
    };
    let Some(mut e1) = problem.unit(&out.x) else {
        return out;
    };
    out.evaluations += 1;
    let mut f = problem.value(&e1);
    while out.iterations < MAX_SCORING_ITERATIONS && !cancel.is_cancelled() {
        out.iterations += 1;
        let Some(d) = problem.log_derivatives(&out.x, &e1, &mut out.evaluations) else {
            return out;
        };
        let Some((step, slope)) = problem.step(&d, &e1) else {
            return out;
        };
        // Predicted decrease below the tolerance: at the optimum.
        if -slope / 2.0 < 0.01 * opts.tol_fun {
            out.converged = true;
            return out;
        }
        let Some((x, e, ft, t)) =
            problem.line_search(&out.x, &step, slope, f, &mut out.evaluations)
        else {
            return out;
        };
        let moved = step.iter().fold(0.0f64, |m, v| m.max((t * v).abs()));
        let gained = f - ft;
        (out.x, e1, f) = (x, e, ft);
        progress(Progress {
            replicate: 0,
            iteration: out.iterations,
            evaluations: out.evaluations,
            best_objective: f,
        });
        if gained < 0.01 * opts.tol_fun && moved < opts.tol_x {
            out.converged = true;
            return out;
        }
    }
    out
}
