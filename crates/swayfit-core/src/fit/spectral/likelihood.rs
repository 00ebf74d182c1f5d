//! Whittle estimation from one or several recordings (spec §11, §13): the
//! negative log-likelihood L(θ) = Σ_k [ln E_k(θ) + I_k/E_k(θ)] of the
//! tapered periodogram, with E_k the exact expected periodogram (debiased,
//! the default, §13) or S(f_k) (plain Whittle, §11); K_N profiled in closed
//! form, Nelder–Mead on log parameters with unstable sets infeasible,
//! Fisher-information intervals and the whitened periodogram as goodness of fit.

use super::debiased::DebiasedLines;
use super::periodogram::Periodogram;
use crate::fit::options::{FitOptions, SpectralLikelihood};
use crate::fit::report::GoodnessOfFit;
use crate::fit::verdict::Verdict;
use crate::measures::LabFilter;
use crate::model::{ANALYSIS_RATE_HZ, Body, ControlParams, NOISE_TAU_S, ParamName, SimConfig};
use crate::spectral::{LinearLoop, SampledSpectrum, SpectrumError, stability};
use std::cell::RefCell;

/// Coverage of the reported intervals.
pub const CONFIDENCE_LEVEL: f64 = 0.95;
/// se_log above which a parameter is flagged as not determined (×/÷ 1.5 at 95 %).
pub const POORLY_DETERMINED_SE_LOG: f64 = 0.2;
/// Fewest periodogram lines a trial must have in the band.
pub const MIN_BAND_LINES: usize = 20;
/// Relative step of the numerical derivatives of ln E in log parameters.
pub(super) const LOG_STEP: f64 = 1e-4;

/// What the likelihood compares one trial's periodogram with.
#[derive(Debug)]
pub enum LineModel {
    /// S(f_k) (spec §11).
    Spectrum(SampledSpectrum),
    /// Ē_k (spec §13); boxed, being twice the plain model's size.
    Debiased(Box<DebiasedLines>),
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
            SpectralLikelihood::Debiased => LineModel::Debiased(Box::new(DebiasedLines::prepared(
                p.samples,
                p.samples as f64 / p.duration_s,
                (p.first_line, p.freqs_hz.len()),
                body,
                cfg.noise_tau_s,
                filter,
            )?)),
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
    pub(super) trials: Vec<(LineModel, Vec<f64>)>,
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
    pub(super) fn fisher(&self, p: &ControlParams, free: &[ParamName]) -> Vec<Vec<f64>> {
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
pub(super) fn sum_of_logs(v: &[f64]) -> f64 {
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

pub(super) fn params_at(start: &ControlParams, free: &[ParamName], x: &[f64]) -> ControlParams {
    let mut p = *start;
    for (name, xi) in free.iter().zip(x) {
        p.set(*name, start.get(*name) * xi.exp());
    }
    p
}
