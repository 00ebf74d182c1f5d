//! What a fit reports (spec §8).

use super::measures::objective::Objective;
use super::nelder_mead::StopReason;
use super::options::{Engine, Method, SpectralLikelihood};
use super::residual::Residual;
use super::verdict::Verdict;
use crate::measures::{LabFilter, Protocol};
use crate::model::{Body, ControlParams, ParamName};
use serde::Serialize;
use std::collections::BTreeMap;

/// Spread of one parameter over replicate fits.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(example = json!({"mean": 16.9, "sd": 0.6, "cv": 0.036, "estimates": [16.5, 17.4, 16.8]})))]
pub struct ParamStats {
    pub mean: f64,
    pub sd: f64,
    /// sd / mean.
    pub cv: f64,
    /// One estimate per replicate, in seed order.
    pub estimates: Vec<f64>,
}

/// Refits with independent noise seeds.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(example = json!({"replicates": 3, "requested": 3, "seeds": [1, 2, 3],
    "params": {"kp": {"mean": 16.9, "sd": 0.6, "cv": 0.036, "estimates": [16.5, 17.4, 16.8]}},
    "objectives": [0.012, 0.020, 0.015]})))]
pub struct Uncertainty {
    /// Replicates that ran to their end (a cancelled fit's unfinished ones
    /// are left out).
    pub replicates: usize,
    /// Replicates asked for.
    pub requested: usize,
    /// Seeds used, one per replicate.
    pub seeds: Vec<u64>,
    /// Per free parameter.
    #[cfg_attr(feature = "openapi", schema(value_type = BTreeMap<String, ParamStats>))]
    pub params: BTreeMap<ParamName, ParamStats>,
    /// Final objective of each replicate.
    pub objectives: Vec<f64>,
}

/// A fit's result.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(example = json!({
    "params": {"kp": 16.9, "kd": 5.1, "ki": 0.6, "delay": 0.175, "kn": 455.0, "kpas": 0.0, "bpas": 0.0},
    "body": {"inertia_kg_m2": 66.0, "mass_kg": 76.0, "feet_mass_kg": 2.01, "com_height_m": 0.87, "ankle_height_m": 0.085,
        "feet_com_forward_m": 0.052, "gravity_m_s2": 9.81},
    "kp_over_mgh": 1.49, "kd_over_mgh": 0.45, "quality": "good",
    "units": {"kp": "Nm/deg", "kd": "Nm s/deg", "ki": "Nm/(s deg)", "delay": "s", "kn": "Nm", "kpas": "Nm/deg", "bpas": "Nm s/deg"},
    "free": ["kp", "kd", "delay", "kn"], "method": "measures", "objective": 0.031, "objective_kind": "logratio", "kn_profiled": true,
    "iterations": 160, "evaluations": 290, "converged": true, "stop_reason": "tolerance", "wall_time_s": 1.2,
    "seed": 1, "duration_s": 800.0,
    "protocol": {"name": "matched", "segment_s": 60.0, "lowpass_hz": null, "sdf_short_s": [0.0, 0.5], "sdf_long_s": [2.0, 10.0]},
    "residuals": [{"measure": "MV", "unit": "mm/s", "target": 5.57, "expected": 5.61, "simulated": 5.61, "ratio": 1.007,
        "ln_ratio": 0.0072, "z": null, "weight": 1.0, "share": 0.05, "length_biased": false, "left_out": false}],
    "uncertainty": null, "band_hz": null, "confidence": null, "correlation": null, "goodness_of_fit": null,
    "spectra": [], "trials": [], "notes": []})))]
pub struct FitReport {
    /// All seven parameters, free and fixed, in the spec's units (see `units`).
    pub params: ControlParams,
    /// The body the fit used (from `subject` when one was given).
    pub body: Body,
    /// K_P per m_B g d_B (K_P·180/π / (m_B g d_B)): must exceed 1 to stand;
    /// compares stiffness across subjects of different size.
    pub kp_over_mgh: f64,
    /// K_D per m_B g d_B, s.
    pub kd_over_mgh: f64,
    /// A plain verdict on how well the model explains the data: for
    /// `spectral` the goodness of fit's; for `measures`, from the typical
    /// residual √(E/Σw): good ≤ 0.1 (10 %), fair ≤ 0.3, else poor (zscore:
    /// ≤ 1 and ≤ 2 SD).
    pub quality: Verdict,
    /// Units of `params`.
    #[cfg_attr(feature = "openapi", schema(value_type = Object))]
    #[serde(skip_deserializing)]
    pub units: BTreeMap<ParamName, &'static str>,
    /// Which parameters were estimated.
    pub free: Vec<ParamName>,
    /// How the parameters were estimated.
    pub method: Method,
    /// Measures method: where the model's measures came from (null for `spectral`).
    pub engine: Option<Engine>,
    /// Final objective: for `measures` from a full simulation at `params`;
    /// for `spectral` the Whittle negative log-likelihood.
    pub objective: f64,
    /// The measures objective used (null for `spectral`).
    pub objective_kind: Option<Objective>,
    /// Whether K_N was solved in closed form inside the search.
    pub kn_profiled: bool,
    pub iterations: usize,
    pub evaluations: usize,
    /// True when the tolerances were met.
    pub converged: bool,
    pub stop_reason: StopReason,
    /// Wall-clock time of the fit, s.
    pub wall_time_s: f64,
    /// Noise seed of the (first) fit.
    pub seed: u64,
    /// Simulated duration per evaluation, s (`spectral`: the recordings'
    /// mean length, which the expected measures are for).
    pub duration_s: f64,
    /// The protocol target and simulations went through.
    pub protocol: Protocol,
    /// Per measure, in the spec's order: the target (for `spectral`, the
    /// recording's own measures) beside the fitted model's: for `measures`
    /// as the engine computed them; for `spectral` its expected measures
    /// (spec §12) for the recording as processed (its length, `protocol`,
    /// `lab_filter`), deterministic.
    pub residuals: Vec<Residual>,
    /// Present when replicates > 1 (measures method).
    pub uncertainty: Option<Uncertainty>,
    /// Band of the spectral fit, Hz [low, high] (null for `measures`).
    pub band_hz: Option<[f64; 2]>,
    /// Fisher 95 % intervals of the free parameters (spectral).
    pub confidence: Option<Confidence>,
    /// Correlations of the log estimates (spectral): K_D and τ_d trade off.
    pub correlation: Option<Correlation>,
    /// The whitened periodogram's statistics (spectral, all trials pooled).
    pub goodness_of_fit: Option<GoodnessOfFit>,
    /// Spectral: the whitened periodogram's mean in fixed bands, each
    /// against its own interval; "good" only when every band is inside.
    #[serde(default)]
    pub band_adequacy: Vec<super::BandAdequacy>,
    /// Each trial's periodogram beside the model's spectrum (spectral).
    pub spectra: Vec<TrialSpectrum>,
    /// Each trial's own fit when several trials were fitted jointly.
    pub trials: Vec<TrialFit>,
    /// Free parameters whose estimate is at, or within 2 % of, a bound of
    /// their valid range: the data pushed them there, and the value is
    /// not an estimate (the quality is then never "good").
    #[serde(default)]
    pub at_bound: Vec<ParamName>,
    /// Spectral: which likelihood compared the periodogram with the model.
    #[serde(default)]
    pub likelihood: Option<SpectralLikelihood>,
    /// Spectral: the periodogram lines the likelihood used.
    #[serde(default)]
    pub lines: Option<FittedLines>,
    /// Debiased spectral fit with K_I free: the likelihood-ratio comparison
    /// with K_I held at its start value (spec §13).
    #[serde(default)]
    pub ki_comparison: Option<KiComparison>,
    /// Spectral fit with τ₂ free: the likelihood-ratio test against the
    /// paper's single noise pole, τ₂ = 0 (docs/model.md).
    #[serde(default)]
    pub tau2_test: Option<SecondPoleTest>,
    /// The lab's low-pass the model's measures were passed through:
    /// declared, or detected from the periodogram above the band (spec §13).
    #[serde(default)]
    pub lab_filter: Option<LabFilter>,
    // The engine leaves it empty; a request's fit has it from the norms
    // table (`norms::FitResult::of`). (A plain comment: the doc comment is
    // the OpenAPI description.)
    /// Spectral: how much estimates of one person move between repeated
    /// trials (the repeat study on the public database, docs/methods.md), to read
    /// beside `confidence`, whose intervals are within-trial.
    #[serde(default)]
    pub repeat_spread: Option<RepeatSpread>,
    /// A measures-method fit of a recording: the spectral estimate of the
    /// same recording beside it (the measures method is exploratory there).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub spectral_estimate: Option<SpectralEstimate>,
    /// The least-squares line removed from each recorded trial before the
    /// comparison (and, by the spectral fit, before the fit).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub removed_lines: Vec<super::RemovedLine>,
    /// What the fit does not determine and how to read it.
    pub notes: Vec<String>,
    /// The fitted model's expected SDF for the (first) trial as processed:
    /// what the report's diffusion figure draws beside the recording's.
    #[serde(default)]
    pub model_sdf: Option<ModelSdf>,
    /// The axis of the recorded trials fitted (absent for reported measures):
    /// `ml` is the same model in the frontal plane, descriptive there.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub axis: Option<crate::recording::Axis>,
}

/// Longest lag of the SDF a report draws, s (spec §6: the long region ends at 10 s).
pub const SDF_MAX_LAG_S: f64 = 10.0;

/// The fitted model's expected stabilogram diffusion function (spec §12),
/// E[D(lag)] at lags 0, `lag_step_s`, 2·`lag_step_s`, … up to 10 s (at most
/// half the trial), for the trial's length and through the lab's filter.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(example = json!({"lag_step_s": 0.01, "sdf_mm2": [0.0, 0.05, 0.18]})))]
pub struct ModelSdf {
    /// Spacing of the lags, s (one sample).
    pub lag_step_s: f64,
    /// E[D] at each lag, mm².
    pub sdf_mm2: Vec<f64>,
}

/// What every fit reports, whichever method estimated it: the part
/// [`FitReport::new`] builds a report from (each method then adds its own).
pub(crate) struct FitCore {
    pub params: ControlParams,
    pub body: Body,
    pub free: Vec<ParamName>,
    pub method: Method,
    pub objective: f64,
    pub kn_profiled: bool,
    pub iterations: usize,
    pub evaluations: usize,
    pub stop_reason: StopReason,
    pub quality: Verdict,
    /// When the fit started (for its wall-clock time).
    pub started: std::time::Instant,
    pub seed: u64,
    pub duration_s: f64,
    pub protocol: Protocol,
    pub residuals: Vec<Residual>,
    pub at_bound: Vec<ParamName>,
    pub notes: Vec<String>,
}

impl FitReport {
    /// Whether the report holds an estimate: not when the search stopped
    /// (cancelled) before its first simplex was evaluated — its `params`
    /// are then only the start point, and no verdict or figure may be
    /// shown as if they were a result.
    pub fn has_estimate(&self) -> bool {
        self.iterations > 0
    }

    /// A spectral report at centre-normal with nothing else in it, for
    /// the tests of what is built from reports.
    #[cfg(test)]
    pub(crate) fn for_tests() -> FitReport {
        FitReport::new(FitCore {
            params: ControlParams::center_normal(),
            body: Body::default(),
            free: vec![ParamName::Kp],
            method: Method::Spectral,
            objective: 0.0,
            kn_profiled: true,
            iterations: 1,
            evaluations: 1,
            stop_reason: StopReason::Tolerance,
            quality: Verdict::Good,
            started: std::time::Instant::now(),
            seed: 1,
            duration_s: 60.0,
            protocol: Protocol::full_record(),
            residuals: Vec::new(),
            at_bound: Vec::new(),
            notes: Vec::new(),
        })
    }

    /// The one constructor: the common part with the gains per m_B g d_B,
    /// the units and the wall time; every method-specific part empty.
    pub(crate) fn new(c: FitCore) -> FitReport {
        let (kp_over_mgh, kd_over_mgh) = normalised_gains(&c.params, &c.body);
        FitReport {
            params: c.params,
            body: c.body,
            kp_over_mgh,
            kd_over_mgh,
            quality: c.quality,
            units: ParamName::ALL.iter().map(|p| (*p, p.unit())).collect(),
            free: c.free,
            method: c.method,
            engine: None,
            objective: c.objective,
            objective_kind: None,
            kn_profiled: c.kn_profiled,
            iterations: c.iterations,
            evaluations: c.evaluations,
            converged: c.stop_reason == StopReason::Tolerance,
            stop_reason: c.stop_reason,
            wall_time_s: c.started.elapsed().as_secs_f64(),
            seed: c.seed,
            duration_s: c.duration_s,
            protocol: c.protocol,
            residuals: c.residuals,
            uncertainty: None,
            band_hz: None,
            confidence: None,
            correlation: None,
            goodness_of_fit: None,
            band_adequacy: Vec::new(),
            spectra: Vec::new(),
            trials: Vec::new(),
            at_bound: c.at_bound,
            likelihood: None,
            lines: None,
            ki_comparison: None,
            tau2_test: None,
            lab_filter: None,
            repeat_spread: None,
            spectral_estimate: None,
            removed_lines: Vec::new(),
            notes: c.notes,
            model_sdf: None,
            axis: None,
        }
    }
}

/// The spectral method's estimate of a recording that was fitted by the
/// measures method: the physiology the recording's spectrum gives.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(example = json!({
    "params": {"kp": 24.7, "kd": 5.9, "ki": 2.1, "delay": 0.129, "kn": 610.0, "kpas": 0.0, "bpas": 0.0},
    "confidence": {"level": 0.95, "params": {"kp": {"se_log": 0.063, "lo": 21.8, "hi": 27.9, "poorly_determined": false}}},
    "quality": "fair"})))]
pub struct SpectralEstimate {
    pub params: ControlParams,
    /// Its Fisher 95 % intervals.
    pub confidence: Option<Confidence>,
    pub quality: Verdict,
}

/// The periodogram lines a spectral fit used.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(example = json!({"count": 300, "first_hz": 0.0167, "last_hz": 5.0, "exact": 30})))]
pub struct FittedLines {
    /// Lines over all trials.
    pub count: usize,
    /// Lowest and highest line frequency, Hz.
    pub first_hz: f64,
    pub last_hz: f64,
    /// Lines (per trial, the lowest) compared with their exact expected
    /// periodogram; above them Ē = S (0 for the plain likelihood).
    pub exact: usize,
}

/// The likelihood-ratio test of K_I free against K_I fixed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(example = json!({"fixed_ki": 0.6, "two_delta_log_likelihood": 7.0, "p_value": 0.008,
    "fixed_fit": {"kp": 17.0, "kd": 7.4, "ki": 0.6, "delay": 0.145, "kn": 990.0, "kpas": 0.0, "bpas": 0.0}})))]
pub struct KiComparison {
    /// The value K_I was held at in the comparison fit, Nm/(s deg).
    pub fixed_ki: f64,
    /// 2(L_fixed − L_free): twice the log-likelihood K_I's freedom gains.
    pub two_delta_log_likelihood: f64,
    /// P(χ²₁ > 2ΔL): small when the data reject the fixed K_I.
    pub p_value: f64,
    /// K_P, K_D, τ_d, K_N of the fit with K_I fixed.
    pub fixed_fit: ControlParams,
}

/// The likelihood-ratio test of a second noise pole (τ₂ free) against none.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(example = json!({"two_delta_log_likelihood": 31.0, "p_value": 1.1e-8, "kept": true,
    "single_pole_fit": {"kp": 17.0, "kd": 5.1, "ki": 0.6, "delay": 0.16, "kn": 480.0, "kpas": 0.0, "bpas": 0.0, "tau2": 0.0}})))]
pub struct SecondPoleTest {
    /// 2(L at τ₂ = 0 − L with τ₂ free): twice the log-likelihood the second pole gains.
    pub two_delta_log_likelihood: f64,
    /// ½ P(χ²₁ > 2ΔL): τ₂ = 0 lies on the boundary, so the null is the
    /// half-and-half mixture of χ²₀ and χ²₁ (size checked by Monte Carlo,
    /// docs/methods.md).
    pub p_value: f64,
    /// Whether the result keeps τ₂: false where it ran to a bound (0 or
    /// TAU2_MAX_S, as on a compliant surface), when the parameters are the
    /// single-pole fit's.
    pub kept: bool,
    /// The fit with τ₂ = 0.
    pub single_pole_fit: ControlParams,
}

/// Between-trial spread of the estimates of one person in one condition.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(example = json!({"sd_log": {"kp": 0.066, "kd": 0.076}, "source": "docs/methods.md, repeat study"})))]
pub struct RepeatSpread {
    /// Within-subject SD of the log estimates over repeats.
    #[cfg_attr(feature = "openapi", schema(value_type = BTreeMap<String, f64>))]
    pub sd_log: BTreeMap<ParamName, f64>,
    /// Where the figures come from.
    pub source: String,
}

impl RepeatSpread {
    /// The factor of the 95 % repeat band, exp(1.96·s_w): a repeat of this
    /// trial by the same person in the same condition lies within ×/÷ it of
    /// the estimate in 95 % of cases — the like of a 95 % interval, which
    /// 1 SD of ln is not.
    pub fn band_factor_95(&self, p: ParamName) -> Option<f64> {
        self.sd_log
            .get(&p)
            .filter(|s| s.is_finite() && **s >= 0.0)
            .map(|s| (Z_95 * s).exp())
    }

    /// The 95 % repeat band around `estimate`: [estimate / f, estimate · f].
    pub fn band_95(&self, p: ParamName, estimate: f64) -> Option<[f64; 2]> {
        self.band_factor_95(p).map(|f| [estimate / f, estimate * f])
    }
}

/// The note a fit with the default body carries.
pub(crate) fn default_body_note(body: &Body) -> Option<String> {
    (*body == Body::default()).then(|| {
        format!(
            "the default body was used ({} kg, centre of mass {} m above the ankle): give the subject's height and mass (options.subject; --height-m and --mass-kg) for gains scaled to them",
            body.mass_kg + body.feet_mass_kg,
            body.com_height_m
        )
    })
}

/// K_P and K_D per m_B g d_B (gains per radian over the gravitational stiffness).
pub(crate) fn normalised_gains(p: &ControlParams, body: &Body) -> (f64, f64) {
    let mgh = body.gravity_stiffness_nm_per_deg();
    (p.kp / mgh, p.kd / mgh)
}

/// A free parameter's 95 % interval from the Fisher information.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(example = json!({"se_log": 0.05, "lo": 15.1, "hi": 18.4, "poorly_determined": false})))]
pub struct Interval {
    /// Standard error of ln(parameter); 0.05 ≈ 5 %.
    pub se_log: f64,
    /// Lower end, estimate · exp(−z·se_log), in the parameter's unit.
    pub lo: f64,
    /// Upper end, estimate · exp(z·se_log).
    pub hi: f64,
    /// True when se_log > 0.2 (the interval spans more than ×/÷ 1.5): the
    /// trial does not determine this parameter.
    pub poorly_determined: bool,
    /// The profile-likelihood interval, given where the Fisher one cannot
    /// be trusted (se_log > 0.3; spectral/profile.rs): read it instead.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub profile: Option<ProfileInterval>,
}

/// A 95 % profile-likelihood interval: where −log L, every other free
/// parameter re-fitted, rises 1.92 (× the taper's inflation) above its
/// minimum. An end is null where the profile does not rise that far before
/// the parameter's range ends (0, or 10⁴ times below the estimate; its
/// maximum): the trial does not determine the parameter on that side.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(example = json!({"lo": null, "hi": 3.1})))]
pub struct ProfileInterval {
    pub lo: Option<f64>,
    pub hi: Option<f64>,
}

impl ProfileInterval {
    /// Both ends found: the trial determines the parameter.
    pub fn closed(&self) -> bool {
        self.lo.is_some() && self.hi.is_some()
    }

    /// Whether `v` lies inside (an open end reaches the range's end).
    pub fn covers(&self, v: f64) -> bool {
        self.lo.is_none_or(|lo| lo <= v) && self.hi.is_none_or(|hi| v <= hi)
    }
}

/// Where an interval to read comes from ([`Interval::to_read`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IntervalSource {
    /// ±1.96 se_log on the log scale, from the Fisher information.
    Fisher,
    /// The profile likelihood's (spectral/profile.rs).
    Profile,
}

impl IntervalSource {
    /// `fisher` or `profile`, as tables spell it.
    pub fn as_str(self) -> &'static str {
        match self {
            IntervalSource::Fisher => "fisher",
            IntervalSource::Profile => "profile",
        }
    }
}

/// The standard normal's 97.5 % point: the 95 % intervals' z.
pub const Z_95: f64 = 1.959_963_985;

/// An interval spanning more than this factor either way of its estimate
/// has no upper end worth a number: K_I on a short trial can reach
/// se_log ≈ 80, an upper end of 10^60 Nm/(s deg).
pub const UNBOUNDED_SPAN: f64 = 1000.0;

impl Interval {
    /// The upper end, or None when the interval is unbounded for practical
    /// purposes (wider than ×[`UNBOUNDED_SPAN`]).
    pub fn bounded_hi(&self) -> Option<f64> {
        (self.hi.is_finite() && Z_95 * self.se_log <= UNBOUNDED_SPAN.ln()).then_some(self.hi)
    }

    /// The interval a reader should take, and which it is: the profile's
    /// where one was computed (an end none where the trial does not
    /// determine that side), else the Fisher interval (its upper end none
    /// where unbounded). One rule for every table that prints an interval.
    pub fn to_read(&self) -> (Option<f64>, Option<f64>, IntervalSource) {
        match self.profile {
            Some(p) => (p.lo, p.hi, IntervalSource::Profile),
            None => (Some(self.lo), self.bounded_hi(), IntervalSource::Fisher),
        }
    }

    /// "15.100–18.400", or "0.000–unbounded" (three decimals).
    pub fn text(&self) -> String {
        match self.bounded_hi() {
            Some(hi) => format!("{:.3}–{hi:.3}", self.lo),
            None => format!("{:.3}–unbounded", self.lo),
        }
    }
}

/// Confidence intervals of the free parameters.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(example = json!({"level": 0.95, "kp": {"se_log": 0.05, "lo": 15.1, "hi": 18.4, "poorly_determined": false}})))]
pub struct Confidence {
    /// Coverage the intervals aim at.
    pub level: f64,
    /// One interval per free parameter, by name.
    #[serde(flatten)]
    #[cfg_attr(feature = "openapi", schema(value_type = BTreeMap<String, Interval>))]
    pub params: BTreeMap<ParamName, Interval>,
}

/// Correlations of the log estimates (from the inverse Fisher information).
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(example = json!({"names": ["kp", "kd"], "matrix": [[1.0, 0.2], [0.2, 1.0]]})))]
pub struct Correlation {
    /// Row and column order.
    pub names: Vec<ParamName>,
    /// Symmetric, ones on the diagonal.
    pub matrix: Vec<Vec<f64>>,
}

/// How well the model's spectrum explains the periodogram:
/// I_k/S(f_k) is Exp(1)-distributed when the model fits.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(example = json!({"lines": 298, "whitened_variance": 1.08, "share_above_3": 0.05,
    "ks_distance": 0.04, "verdict": "good"})))]
pub struct GoodnessOfFit {
    /// Periodogram lines compared.
    pub lines: usize,
    /// Variance of I/S (1 ideal).
    pub whitened_variance: f64,
    /// Share of lines with I/S > 3 (e^(−3) ≈ 0.05 ideal).
    pub share_above_3: f64,
    /// Kolmogorov–Smirnov distance of I/S from Exp(1).
    pub ks_distance: f64,
    /// good: KS ≤ 1.63/√lines and variance ≤ 1.5; poor: KS > 3/√lines or
    /// variance > 2.5; fair otherwise.
    pub verdict: Verdict,
}

/// A trial's periodogram beside the fitted model's spectrum, on the band.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(example = json!({"trial": "recording", "freqs_hz": [0.05, 0.0667], "periodogram_mm2_per_hz": [40.1, 22.7],
    "model_mm2_per_hz": [35.2, 30.0]})))]
pub struct TrialSpectrum {
    /// The trial's name (upload part or file name).
    pub trial: String,
    pub freqs_hz: Vec<f64>,
    /// Tapered periodogram I_k, mm²/Hz.
    pub periodogram_mm2_per_hz: Vec<f64>,
    /// S(f_k) at the estimate, mm²/Hz.
    pub model_mm2_per_hz: Vec<f64>,
    /// Above the band to the Nyquist frequency: what the fit did not use,
    /// drawn so that the reader sees how the model continues.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub beyond_band: Option<BeyondBand>,
}

/// A trial's lines above the fitted band up to the Nyquist frequency,
/// averaged in log-spaced bins (a few per octave): the tapered periodogram's
/// mean and the model's spectrum S(f) through the lab's filter (not the
/// debiased expectation: the fit prepared that for its band only), mean
/// over the same lines.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(example = json!({"freqs_hz": [5.4, 6.1], "periodogram_mm2_per_hz": [0.012, 0.008],
    "model_mm2_per_hz": [0.02, 0.015], "lines": [40, 45]})))]
pub struct BeyondBand {
    /// Each bin's mean line frequency, Hz.
    pub freqs_hz: Vec<f64>,
    /// Each bin's mean periodogram, mm²/Hz.
    pub periodogram_mm2_per_hz: Vec<f64>,
    /// Each bin's mean S(f) at the estimate, mm²/Hz.
    pub model_mm2_per_hz: Vec<f64>,
    /// Lines in each bin.
    pub lines: Vec<usize>,
}

/// One trial's own spectral fit, beside the joint fit of several trials.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(example = json!({"trial": "trial-1.csv",
    "params": {"kp": 16.9, "kd": 5.1, "ki": 0.6, "delay": 0.175, "kn": 455.0, "kpas": 0.0, "bpas": 0.0},
    "confidence": {"level": 0.95, "kp": {"se_log": 0.05, "lo": 15.1, "hi": 18.4, "poorly_determined": false}},
    "goodness_of_fit": {"lines": 298, "whitened_variance": 1.08, "share_above_3": 0.05, "ks_distance": 0.04, "verdict": "good"},
    "converged": true})))]
pub struct TrialFit {
    pub trial: String,
    pub params: ControlParams,
    pub confidence: Option<Confidence>,
    pub goodness_of_fit: GoodnessOfFit,
    pub converged: bool,
}

impl ModelSdf {
    /// `engine`'s SDF of `p` up to [`SDF_MAX_LAG_S`] (at most half of a
    /// trial of `samples` samples), as a report stores it.
    pub(crate) fn of(
        engine: &crate::spectral::ExpectedEngine,
        p: &ControlParams,
        samples: usize,
    ) -> Option<ModelSdf> {
        let rate_hz = crate::model::ANALYSIS_RATE_HZ;
        let max_lag = ((SDF_MAX_LAG_S * rate_hz) as usize).min(samples / 2);
        let sdf_mm2 = engine.sdf(p, max_lag).ok()?;
        Some(ModelSdf {
            lag_step_s: 1.0 / rate_hz,
            sdf_mm2,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_repeat_band_is_the_like_of_a_95_percent_interval() {
        let spread = RepeatSpread {
            sd_log: [(ParamName::Ki, 0.64), (ParamName::Kp, 0.066)]
                .into_iter()
                .collect(),
            source: "t".into(),
        };
        // exp(1.96 · 0.64) = 3.506: K_I's "±64 %" SD is a ×/÷ 3.5 band.
        let f = spread.band_factor_95(ParamName::Ki).unwrap();
        assert!((f - 3.5056).abs() < 1e-3, "{f}");
        // exp(1.96 · 0.066) = 1.1381, symmetric on the log scale.
        let [lo, hi] = spread.band_95(ParamName::Kp, 16.9).unwrap();
        assert!((hi / 16.9 - 1.1381).abs() < 1e-3, "{hi}");
        assert!((lo * hi - 16.9 * 16.9).abs() < 1e-9);
        assert!(spread.band_factor_95(ParamName::Delay).is_none());
    }

    #[test]
    fn an_open_profile_end_reaches_the_range_and_is_not_closed() {
        let p = ProfileInterval {
            lo: None,
            hi: Some(3.0),
        };
        assert!(!p.closed());
        assert!(p.covers(1e-9) && p.covers(3.0) && !p.covers(3.1));
        let closed = ProfileInterval {
            lo: Some(0.5),
            hi: Some(3.0),
        };
        assert!(closed.closed() && !closed.covers(0.4));
    }

    #[test]
    fn an_interval_wider_than_a_thousandfold_has_no_upper_number() {
        let kp = Interval {
            se_log: 0.05,
            lo: 15.1,
            hi: 18.4,
            poorly_determined: false,
            profile: None,
        };
        assert_eq!(kp.text(), "15.100–18.400");
        let ki = Interval {
            se_log: 80.0,
            lo: 0.0,
            hi: 2.65e66,
            poorly_determined: true,
            profile: None,
        };
        assert_eq!(ki.bounded_hi(), None);
        assert_eq!(ki.text(), "0.000–unbounded");
    }
}
