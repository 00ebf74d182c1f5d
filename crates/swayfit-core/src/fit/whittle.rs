//! Whittle estimation from one or several recordings (spec §11, §13): the
//! negative log-likelihood L(θ) = Σ_k [ln E_k(θ) + I_k/E_k(θ)] of the
//! tapered periodogram, with E_k the exact expected periodogram (debiased,
//! the default, §13) or S(f_k) (plain Whittle, §11); K_N profiled in closed
//! form, Nelder–Mead on log parameters with unstable sets infeasible,
//! Fisher-information intervals and the whitened periodogram as goodness of fit.

use super::debiased::DebiasedLines;
use super::nelder_mead::{NelderMead, NmSettings, StopReason};
use super::options::{CancelToken, FitOptions, Progress};
use super::periodogram::Periodogram;
use super::report::Z_95;
use super::report::{Confidence, Correlation, GoodnessOfFit, Interval, TrialSpectrum, Verdict};
use crate::measures::LabFilter;
use crate::model::{ANALYSIS_RATE_HZ, Body, ControlParams, NOISE_TAU_S, ParamName, SimConfig};
use crate::spectral::{LinearLoop, SampledSpectrum, SpectrumError, stability};
use serde::{Deserialize, Serialize};
use std::cell::RefCell;
use std::collections::BTreeMap;

/// Band of the plain Whittle fit, Hz (spec §11: below 0.05 Hz a 60-s record
/// has 3 lines whose periodogram the taper and line removal bias; above
/// 5 Hz plates add noise and the body is no longer one link).
pub const DEFAULT_BAND_HZ: [f64; 2] = [0.05, 5.0];
/// Band of the debiased fit, Hz (spec §13): every line from 1/T to 5 Hz.
pub const DEBIASED_BAND_HZ: [f64; 2] = [0.0, 5.0];
/// Coverage of the reported intervals.
pub const CONFIDENCE_LEVEL: f64 = 0.95;
/// se_log above which a parameter is flagged as not determined (×/÷ 1.5 at 95 %).
pub const POORLY_DETERMINED_SE_LOG: f64 = 0.2;
/// Parameters that spontaneous sway does not determine (spec §11: the bound
/// on K_I alone is ≈ 330 % at 60 s from 0.05 Hz): freeing them needs an
/// explicit override. The debiased fit reaches the lowest lines, which
/// carry K_I (spec §13), so only the passive terms remain.
pub const UNIDENTIFIABLE: [ParamName; 3] = [ParamName::Ki, ParamName::Kpas, ParamName::Bpas];
/// Fewest periodogram lines a trial must have in the band.
pub const MIN_BAND_LINES: usize = 20;
/// Relative step of the numerical derivatives of ln E in log parameters.
const LOG_STEP: f64 = 1e-4;

/// Which expectation of the periodogram the likelihood compares it with.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(example = json!("debiased")))]
#[serde(rename_all = "lowercase")]
pub enum SpectralLikelihood {
    /// S(f_k) on the band's lines, K_I held (spec §11).
    Whittle,
    /// The exact expected periodogram Ē_k on every line from 1/T, K_I
    /// estimated (spec §13).
    #[default]
    Debiased,
}

impl SpectralLikelihood {
    /// What fits stored before the choice existed ran.
    pub fn stored_default() -> Self {
        SpectralLikelihood::Whittle
    }

    pub fn as_str(self) -> &'static str {
        match self {
            SpectralLikelihood::Whittle => "whittle",
            SpectralLikelihood::Debiased => "debiased",
        }
    }

    /// The band when a request names none.
    pub fn default_band_hz(self) -> [f64; 2] {
        match self {
            SpectralLikelihood::Whittle => DEFAULT_BAND_HZ,
            SpectralLikelihood::Debiased => DEBIASED_BAND_HZ,
        }
    }

    /// Parameters this likelihood refuses to free without an override.
    pub fn unidentifiable(self) -> &'static [ParamName] {
        match self {
            SpectralLikelihood::Whittle => &UNIDENTIFIABLE,
            SpectralLikelihood::Debiased => &UNIDENTIFIABLE[1..],
        }
    }
}

impl std::fmt::Display for SpectralLikelihood {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl std::str::FromStr for SpectralLikelihood {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "whittle" => Ok(SpectralLikelihood::Whittle),
            "debiased" => Ok(SpectralLikelihood::Debiased),
            _ => Err(format!(
                "likelihood '{s}': expected debiased (the default) or whittle"
            )),
        }
    }
}

/// Reads a band written `LO,HI` (Hz), as the CLI and query strings give it.
pub fn parse_band_hz(s: &str) -> Result<[f64; 2], String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    let parsed: Result<Vec<f64>, _> = parts.iter().map(|p| p.parse::<f64>()).collect();
    match parsed.as_deref() {
        Ok([lo, hi]) => Ok([*lo, *hi]),
        _ => Err(format!(
            "band '{s}': expected two numbers LO,HI in Hz, e.g. 0.05,5"
        )),
    }
}

/// What the likelihood compares one trial's periodogram with.
#[derive(Debug)]
pub enum LineModel {
    /// S(f_k) (spec §11).
    Spectrum(SampledSpectrum),
    /// Ē_k (spec §13).
    Debiased(DebiasedLines),
}

impl LineModel {
    /// The model of `p`'s lines for `likelihood`, through the lab's filter.
    pub fn new(
        p: &Periodogram,
        likelihood: SpectralLikelihood,
        body: &Body,
        filter: Option<LabFilter>,
    ) -> Result<Self, SpectrumError> {
        let cfg = SimConfig::default();
        let step_s = 1.0 / cfg.output_rate_hz;
        Ok(match likelihood {
            SpectralLikelihood::Whittle => LineModel::Spectrum(
                SampledSpectrum::new(&p.freqs_hz, body, cfg.noise_tau_s, step_s, 2)?
                    .filtered(|f| filter.map_or(1.0, |lf| lf.power_gain(f))),
            ),
            SpectralLikelihood::Debiased => LineModel::Debiased(DebiasedLines::new(
                p.samples,
                p.samples as f64 / p.duration_s,
                p.first_line,
                p.freqs_hz.len(),
                body,
                cfg.noise_tau_s,
                filter,
            )?),
        })
    }

    /// E_k at K_N = 1, into `out`.
    pub fn unit_noise_into(&self, p: &ControlParams, out: &mut [f64]) {
        match self {
            LineModel::Spectrum(s) => s.unit_noise_into(p, out),
            LineModel::Debiased(d) => d.unit_noise_into(p, out),
        }
    }

    /// E_k with K_N, mm²/Hz.
    pub fn evaluate(&self, p: &ControlParams) -> Vec<f64> {
        match self {
            LineModel::Spectrum(s) => s.evaluate(p),
            LineModel::Debiased(d) => d.evaluate(p),
        }
    }
}

/// The likelihood of a set of trials with shared parameters.
pub struct WhittleLikelihood {
    trials: Vec<(LineModel, Vec<f64>)>,
    body: Body,
    lines: usize,
    step_s: f64,
    scratch: RefCell<Vec<f64>>,
}

/// L and the K_N it implies.
#[derive(Debug, Clone, Copy)]
pub struct Likelihood {
    /// L(θ), dimensionless.
    pub neg_log_likelihood: f64,
    /// K_N at which L was taken (the profiled value when profiling), N·m.
    pub kn: f64,
}

impl WhittleLikelihood {
    /// Prepares the periodograms of one condition for `opts.body`, with the
    /// likelihood and lab filter `opts` name.
    pub fn new(periodograms: &[&Periodogram], opts: &FitOptions) -> Result<Self, SpectrumError> {
        Self::with(periodograms, opts.likelihood, &opts.body, opts.lab_filter)
    }

    /// Prepares the periodograms for `body` under `likelihood` and `filter`.
    pub fn with(
        periodograms: &[&Periodogram],
        likelihood: SpectralLikelihood,
        body: &Body,
        filter: Option<LabFilter>,
    ) -> Result<Self, SpectrumError> {
        let step_s = 1.0 / ANALYSIS_RATE_HZ;
        let mut trials = Vec::with_capacity(periodograms.len());
        let mut widest = 0;
        for p in periodograms {
            widest = widest.max(p.freqs_hz.len());
            trials.push((
                LineModel::new(p, likelihood, body, filter)?,
                p.power_mm2_per_hz.clone(),
            ));
        }
        Ok(WhittleLikelihood {
            lines: trials.iter().map(|(_, i)| i.len()).sum(),
            trials,
            body: *body,
            step_s,
            scratch: RefCell::new(vec![0.0; widest]),
        })
    }

    /// L at `p` (K_N profiled when `profile_kn`, else `p.kn`); None where the
    /// set is invalid or unstable (spec §11 item 4: infeasible).
    pub fn evaluate(&self, p: &ControlParams, profile_kn: bool) -> Option<Likelihood> {
        if p.validate(self.step_s).is_err() {
            return None;
        }
        let lp = LinearLoop::new(p, &self.body, NOISE_TAU_S);
        if !stability(&lp).is_stable() {
            return None;
        }
        let mut scratch = self.scratch.borrow_mut();
        let (mut sum_ln, mut sum_ratio) = (0.0, 0.0);
        for (spectrum, power) in &self.trials {
            let s1 = &mut scratch[..power.len()];
            spectrum.unit_noise_into(p, s1);
            sum_ln += sum_of_logs(s1);
            sum_ratio += s1.iter().zip(power).map(|(s, i)| i / s).sum::<f64>();
        }
        let n = self.lines as f64;
        let (neg_log_likelihood, kn2) = if profile_kn {
            let kn2 = sum_ratio / n;
            (sum_ln + n * kn2.ln() + n, kn2)
        } else {
            let kn2 = p.kn * p.kn;
            (sum_ln + n * kn2.ln() + sum_ratio / kn2, kn2)
        };
        (neg_log_likelihood.is_finite() && kn2 > 0.0).then(|| Likelihood {
            neg_log_likelihood,
            kn: kn2.sqrt(),
        })
    }

    /// E₁_k, every trial's lines at unit noise (K_N = 1) concatenated, at a
    /// valid, stable `p` where they are finite and positive: what Fisher
    /// scoring differentiates (the lines computed once, not twice).
    pub(crate) fn unit_lines(&self, p: &ControlParams) -> Option<Vec<f64>> {
        if p.validate(self.step_s).is_err() {
            return None;
        }
        if !stability(&LinearLoop::new(p, &self.body, NOISE_TAU_S)).is_stable() {
            return None;
        }
        let mut out = vec![0.0; self.lines];
        let mut at = 0;
        for (spectrum, power) in &self.trials {
            spectrum.unit_noise_into(p, &mut out[at..at + power.len()]);
            at += power.len();
        }
        out.iter().all(|e| e.is_finite() && *e > 0.0).then_some(out)
    }

    /// E_k at `p` per trial, mm²/Hz.
    pub fn model(&self, p: &ControlParams) -> Vec<Vec<f64>> {
        self.trials.iter().map(|(s, _)| s.evaluate(p)).collect()
    }

    /// Fisher information in log parameters, F_ij = Σ ∂_i ln E ∂_j ln E (spec §11 item 5, §13).
    fn fisher(&self, p: &ControlParams, free: &[ParamName]) -> Vec<Vec<f64>> {
        let grads: Vec<Vec<f64>> = free
            .iter()
            .map(|name| {
                if *name == ParamName::Kn {
                    return vec![2.0; self.lines];
                }
                let at = |factor: f64| {
                    let mut q = *p;
                    q.set(*name, p.get(*name) * factor);
                    self.model(&q).concat()
                };
                let (up, down) = (at(LOG_STEP.exp()), at((-LOG_STEP).exp()));
                up.iter()
                    .zip(&down)
                    .map(|(u, d)| (u.ln() - d.ln()) / (2.0 * LOG_STEP))
                    .collect()
            })
            .collect();
        grads
            .iter()
            .map(|gi| {
                grads
                    .iter()
                    .map(|gj| gi.iter().zip(gj).map(|(a, b)| a * b).sum())
                    .collect()
            })
            .collect()
    }
}

/// Σ ln v as the logs of products of 16 (one logarithm instead of 16; a
/// product that leaves the normal range falls back to the plain sum).
fn sum_of_logs(v: &[f64]) -> f64 {
    v.chunks(16)
        .map(|c| {
            let prod: f64 = c.iter().product();
            if prod.is_normal() && prod > 0.0 {
                prod.ln()
            } else {
                c.iter().map(|x| x.ln()).sum()
            }
        })
        .sum()
}

/// The inverse of a symmetric positive-definite matrix by Cholesky; None if
/// it is not positive definite (a parameter the data do not inform at all).
fn spd_inverse(a: &[Vec<f64>]) -> Option<Vec<Vec<f64>>> {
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

/// The whitened periodogram's statistics (spec §11 item 6).
pub fn goodness_of_fit(periodogram: &[f64], model: &[f64]) -> GoodnessOfFit {
    let mut r: Vec<f64> = periodogram.iter().zip(model).map(|(i, s)| i / s).collect();
    let n = r.len().max(1) as f64;
    let mean = r.iter().sum::<f64>() / n;
    let whitened_variance = r.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
    let share_above_3 = r.iter().filter(|v| **v > 3.0).count() as f64 / n;
    r.sort_by(f64::total_cmp);
    let ks_distance = r
        .iter()
        .enumerate()
        .map(|(i, v)| {
            let cdf = 1.0 - (-v).exp();
            ((i as f64 + 1.0) / n - cdf).max(cdf - i as f64 / n)
        })
        .fold(0.0, f64::max);
    let root_n = n.sqrt();
    let verdict = if ks_distance <= 1.63 / root_n && whitened_variance <= 1.5 {
        Verdict::Good
    } else if ks_distance > 3.0 / root_n || whitened_variance > 2.5 {
        Verdict::Poor
    } else {
        Verdict::Fair
    };
    GoodnessOfFit {
        lines: r.len(),
        whitened_variance,
        share_above_3,
        ks_distance,
        verdict,
    }
}

/// Where Fisher scoring ended.
struct Scored {
    x: Vec<f64>,
    iterations: usize,
    evaluations: usize,
    converged: bool,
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
fn fisher_scoring(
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

/// The result of one Whittle search.
#[derive(Debug, Clone)]
pub(crate) struct WhittleEstimate {
    pub params: ControlParams,
    pub neg_log_likelihood: f64,
    pub iterations: usize,
    pub evaluations: usize,
    pub reason: StopReason,
    pub confidence: Option<Confidence>,
    pub correlation: Option<Correlation>,
    pub spectra: Vec<TrialSpectrum>,
    pub goodness_of_fit: GoodnessOfFit,
}

fn params_at(start: &ControlParams, free: &[ParamName], x: &[f64]) -> ControlParams {
    let mut p = *start;
    for (name, xi) in free.iter().zip(x) {
        p.set(*name, start.get(*name) * xi.exp());
    }
    p
}

/// Fits the trials (name, periodogram) jointly: shared parameters, summed L.
pub(crate) fn whittle_fit(
    trials: &[(&str, &Periodogram)],
    opts: &FitOptions,
    progress: &(dyn Fn(Progress) + Sync),
    cancel: &CancelToken,
) -> Result<WhittleEstimate, SpectrumError> {
    let periodograms: Vec<&Periodogram> = trials.iter().map(|(_, p)| *p).collect();
    let w = WhittleLikelihood::new(&periodograms, opts)?;
    Ok(whittle_fit_on(&w, trials, opts, progress, cancel))
}

/// Where a search ended: its log coordinates and its counts.
struct SearchEnd {
    x: Vec<f64>,
    iterations: usize,
    evaluations: usize,
    reason: StopReason,
}

/// Fits the trials with the likelihood `w` prepared for them (and `opts`'
/// likelihood, body and filter): several searches share one preparation.
pub(crate) fn whittle_fit_on(
    w: &WhittleLikelihood,
    trials: &[(&str, &Periodogram)],
    opts: &FitOptions,
    progress: &(dyn Fn(Progress) + Sync),
    cancel: &CancelToken,
) -> WhittleEstimate {
    let profile = opts.free.contains(&ParamName::Kn);
    let searched: Vec<ParamName> = opts
        .free
        .iter()
        .copied()
        .filter(|p| *p != ParamName::Kn)
        .collect();
    let end = search(w, &searched, profile, opts, progress, cancel);
    estimate_at(w, trials, &searched, profile, opts, end)
}

/// The search over the log parameters: Fisher scoring for the debiased
/// likelihood (a handful of iterations), then, unless it converged,
/// Nelder–Mead from where it stopped, restarted from its result.
fn search(
    w: &WhittleLikelihood,
    searched: &[ParamName],
    profile: bool,
    opts: &FitOptions,
    progress: &(dyn Fn(Progress) + Sync),
    cancel: &CancelToken,
) -> SearchEnd {
    let n = searched.len();
    let mut end = SearchEnd {
        x: vec![0.0; n],
        iterations: 0,
        evaluations: 0,
        reason: StopReason::Tolerance,
    };
    if n == 0 {
        end.evaluations = 1;
        return end;
    }
    let scored = (opts.likelihood == SpectralLikelihood::Debiased && profile)
        .then(|| fisher_scoring(w, &opts.start, searched, opts, progress, cancel));
    if let Some(sc) = &scored {
        end.x.clone_from(&sc.x);
        end.iterations = sc.iterations;
        end.evaluations = sc.evaluations;
        if cancel.is_cancelled() {
            end.reason = StopReason::Cancelled;
        }
    }
    if scored.as_ref().is_some_and(|sc| sc.converged) || cancel.is_cancelled() {
        return end;
    }
    let settings = NmSettings {
        tol_fun: opts.tol_fun,
        tol_x: opts.tol_x,
        max_iterations: opts.max_iterations.unwrap_or(200 * n),
        max_evaluations: opts.max_evaluations.unwrap_or(200 * n),
    };
    let objective = |x: &[f64]| -> Option<f64> {
        if cancel.is_cancelled() {
            return None;
        }
        Some(
            w.evaluate(&params_at(&opts.start, searched, x), profile)
                .map_or(f64::INFINITY, |l| l.neg_log_likelihood),
        )
    };
    let (offset_it, offset_ev) = (end.iterations, end.evaluations);
    let out = NelderMead { settings }.minimize_restarted(
        &end.x,
        |x| NelderMead::log_simplex(x, 0.05),
        opts.restarts.min(2),
        objective,
        |it, ev, f| {
            progress(Progress {
                replicate: 0,
                iteration: offset_it + it,
                evaluations: offset_ev + ev,
                best_objective: f,
            })
        },
    );
    SearchEnd {
        x: out.x,
        iterations: offset_it + out.iterations,
        evaluations: offset_ev + out.evaluations,
        reason: out.reason,
    }
}

/// The estimate where the search ended: K_N profiled there, the Fisher
/// intervals, each trial's periodogram beside the model and the goodness of fit.
fn estimate_at(
    w: &WhittleLikelihood,
    trials: &[(&str, &Periodogram)],
    searched: &[ParamName],
    profile: bool,
    opts: &FitOptions,
    end: SearchEnd,
) -> WhittleEstimate {
    let mut reason = end.reason;
    let mut params = params_at(&opts.start, searched, &end.x);
    let at_estimate = w.evaluate(&params, profile);
    if at_estimate.is_none() && reason != StopReason::Cancelled {
        reason = StopReason::InfeasibleStart;
    }
    if let (true, Some(l)) = (profile, at_estimate) {
        params.kn = l.kn;
    }
    let inflation =
        trials.iter().map(|(_, p)| p.taper_inflation).sum::<f64>() / trials.len().max(1) as f64;
    let uncertainty =
        at_estimate.and_then(|_| fisher_uncertainty(w, &params, &opts.free, inflation));
    let model = w.model(&params);
    let spectra: Vec<TrialSpectrum> = trials
        .iter()
        .zip(&model)
        .map(|((name, p), s)| TrialSpectrum {
            trial: name.to_string(),
            freqs_hz: p.freqs_hz.clone(),
            periodogram_mm2_per_hz: p.power_mm2_per_hz.clone(),
            model_mm2_per_hz: s.clone(),
        })
        .collect();
    let all_i: Vec<f64> = trials
        .iter()
        .flat_map(|(_, p)| p.power_mm2_per_hz.iter().copied())
        .collect();
    let (confidence, correlation) = uncertainty.unzip();
    WhittleEstimate {
        params,
        neg_log_likelihood: at_estimate.map_or(f64::INFINITY, |l| l.neg_log_likelihood),
        iterations: end.iterations,
        evaluations: end.evaluations,
        reason,
        confidence,
        correlation,
        goodness_of_fit: goodness_of_fit(&all_i, &model.concat()),
        spectra,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Options of the plain Whittle fit (spec §11).
    fn plain() -> FitOptions {
        FitOptions {
            likelihood: SpectralLikelihood::Whittle,
            band_hz: DEFAULT_BAND_HZ,
            ..FitOptions::default()
        }
    }

    /// A "periodogram" equal to the model's expectation at `truth` under `opts`.
    fn expected_periodogram(
        truth: &ControlParams,
        duration_s: f64,
        opts: &FitOptions,
    ) -> Periodogram {
        let n = (duration_s * 100.0).round() as usize;
        let band = opts.band_hz;
        let first_line = (1..)
            .find(|k| *k as f64 / duration_s >= band[0] - 1e-9)
            .unwrap_or(1);
        let freqs_hz: Vec<f64> = (first_line..)
            .map(|k| k as f64 / duration_s)
            .take_while(|f| *f <= band[1])
            .collect();
        let mut p = Periodogram {
            power_mm2_per_hz: vec![1.0; freqs_hz.len()],
            freqs_hz,
            taper_inflation: 1.116,
            duration_s,
            samples: n,
            first_line,
        };
        p.power_mm2_per_hz = LineModel::new(&p, opts.likelihood, &opts.body, None)
            .unwrap()
            .evaluate(truth);
        p
    }

    fn assert_recovered(e: &WhittleEstimate, truth: &ControlParams, names: &[ParamName]) {
        assert_eq!(e.reason, StopReason::Tolerance);
        for name in names {
            let rel = e.params.get(*name) / truth.get(*name) - 1.0;
            assert!(
                rel.abs() < 1e-3,
                "{name}: {} vs {}",
                e.params.get(*name),
                truth.get(*name)
            );
        }
        // I = E exactly: the whitened periodogram is 1 everywhere.
        assert!(e.goodness_of_fit.whitened_variance < 1e-9);
        let c = e.confidence.as_ref().unwrap();
        assert_eq!(c.params.len(), names.len());
        assert!(c.params.values().all(|i| i.se_log > 0.0 && i.lo < i.hi));
    }

    #[test]
    fn same_spectrum_recovery_is_exact() {
        let c = ControlParams::center_normal();
        let truth = ControlParams {
            kp: c.kp * 1.1,
            kd: c.kd * 0.9,
            delay: c.delay * 1.1,
            kn: c.kn * 1.2,
            ..c
        };
        let opts = FitOptions {
            tol_fun: 1e-10,
            tol_x: 1e-8,
            ..plain()
        };
        let p = expected_periodogram(&truth, 60.0, &opts);
        let e = whittle_fit(&[("truth", &p)], &opts, &|_| {}, &CancelToken::new()).unwrap();
        let names = [
            ParamName::Kp,
            ParamName::Kd,
            ParamName::Delay,
            ParamName::Kn,
        ];
        assert_recovered(&e, &truth, &names);
    }

    #[test]
    fn debiased_recovery_with_ki_free_is_exact() {
        let truth = ControlParams {
            ki: 4.0,
            kp: 17.0,
            ..ControlParams::center_normal()
        };
        let names = [
            ParamName::Kp,
            ParamName::Kd,
            ParamName::Delay,
            ParamName::Ki,
            ParamName::Kn,
        ];
        let opts = FitOptions {
            tol_fun: 1e-12,
            tol_x: 1e-9,
            free: names.to_vec(),
            ..FitOptions::default()
        };
        let p = expected_periodogram(&truth, 60.0, &opts);
        assert_eq!(p.first_line, 1);
        let e = whittle_fit(&[("truth", &p)], &opts, &|_| {}, &CancelToken::new()).unwrap();
        assert_recovered(&e, &truth, &names);
        // K_I is determined by the lowest lines, but far less well than the gains.
        let c = e.confidence.unwrap();
        assert!(c.params[&ParamName::Ki].se_log > 2.0 * c.params[&ParamName::Kp].se_log);
    }

    #[test]
    fn unstable_points_are_infeasible() {
        let p = expected_periodogram(&ControlParams::center_normal(), 60.0, &plain());
        let w = WhittleLikelihood::new(&[&p], &plain()).unwrap();
        assert!(w.evaluate(&ControlParams::center_normal(), true).is_some());
        let falls = ControlParams {
            kp: 11.0,
            ..ControlParams::center_normal()
        };
        assert!(w.evaluate(&falls, true).is_none());
    }

    #[test]
    fn profiled_kn_is_the_mean_whitened_power() {
        let truth = ControlParams::center_normal();
        let p = expected_periodogram(&truth, 60.0, &FitOptions::default());
        let w = WhittleLikelihood::new(&[&p], &FitOptions::default()).unwrap();
        let l = w
            .evaluate(&ControlParams { kn: 1.0, ..truth }, true)
            .unwrap();
        assert!((l.kn / truth.kn - 1.0).abs() < 1e-12);
        // Profiling gives the same L as evaluating at the profiled K_N.
        let fixed = w
            .evaluate(&ControlParams { kn: l.kn, ..truth }, false)
            .unwrap();
        assert!(
            (fixed.neg_log_likelihood - l.neg_log_likelihood).abs()
                < 1e-9 * l.neg_log_likelihood.abs()
        );
    }

    #[test]
    fn sum_of_logs_matches_the_plain_sum_and_survives_extremes() {
        let v: Vec<f64> = (1..300)
            .map(|k| 1e-3 * k as f64 * (k as f64).sin().abs().max(0.01))
            .collect();
        let plain: f64 = v.iter().map(|x| x.ln()).sum();
        assert!((sum_of_logs(&v) - plain).abs() < 1e-9 * plain.abs());
        let tiny = vec![1e-30; 40];
        assert!((sum_of_logs(&tiny) - 40.0 * (1e-30f64).ln()).abs() < 1e-9);
    }

    #[test]
    fn the_debiased_likelihood_frees_ki_but_not_the_passive_terms() {
        let debiased = SpectralLikelihood::Debiased.unidentifiable();
        assert!(!debiased.contains(&ParamName::Ki));
        assert!(debiased.contains(&ParamName::Kpas) && debiased.contains(&ParamName::Bpas));
        assert!(
            SpectralLikelihood::Whittle
                .unidentifiable()
                .contains(&ParamName::Ki)
        );
        assert_eq!("whittle".parse(), Ok(SpectralLikelihood::Whittle));
        assert!("exact".parse::<SpectralLikelihood>().is_err());
    }

    #[test]
    fn spd_inverse_of_a_known_matrix() {
        let a = vec![vec![4.0, 2.0], vec![2.0, 3.0]];
        let inv = spd_inverse(&a).unwrap();
        // (1/8)·[[3, −2], [−2, 4]]
        assert!((inv[0][0] - 0.375).abs() < 1e-12);
        assert!((inv[0][1] + 0.25).abs() < 1e-12);
        assert!((inv[1][1] - 0.5).abs() < 1e-12);
        assert!(spd_inverse(&[vec![1.0, 1.0], vec![1.0, 1.0]]).is_none());
    }

    #[test]
    fn goodness_of_fit_of_exact_exponential_quantiles_is_good() {
        let n = 300;
        let model = vec![2.0; n];
        let data: Vec<f64> = (0..n)
            .map(|i| -2.0 * (1.0 - (i as f64 + 0.5) / n as f64).ln())
            .collect();
        let g = goodness_of_fit(&data, &model);
        assert!(g.ks_distance < 0.01, "{g:?}");
        assert!((g.whitened_variance - 1.0).abs() < 0.1, "{g:?}");
        assert!((g.share_above_3 - (-3.0f64).exp()).abs() < 0.01);
        assert_eq!(g.verdict, Verdict::Good);
        // A model a factor 3 too low is poor.
        let low = vec![2.0 / 3.0; n];
        assert_eq!(goodness_of_fit(&data, &low).verdict, Verdict::Poor);
    }
}
