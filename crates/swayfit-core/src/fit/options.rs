//! What every fit shares: its options (the one home of every default), its
//! errors, progress and cancellation, and the recorded trial.

use super::measures::objective::Objective;
use super::target::{Target, TargetError};
use crate::measures::LabFilter;
use crate::model::{Body, ControlParams, ParamName, SimConfig};
use serde::{Deserialize, Serialize};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// Why a fit cannot start.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FitError {
    #[error(transparent)]
    Target(#[from] TargetError),
    #[error("options.{field}: {reason}")]
    Options { field: &'static str, reason: String },
    /// The start point falls in simulation: the search would have nowhere to go.
    #[error(
        "the start point falls at t = {fell_at_s:.2} s of the simulation; raise options.start.kp (it must exceed about {min_kp:.1} Nm/deg) or choose another start"
    )]
    UnstableStart { fell_at_s: f64, min_kp: f64 },
    /// The start point's loop is unstable (spec §10), so it has no expected measures.
    #[error(
        "the start point is unstable ({roots} right-half-plane roots of the loop): the body falls; raise options.start.kp (it must exceed about {min_kp:.1} Nm/deg) or choose another start"
    )]
    UnstableStartLoop { roots: i64, min_kp: f64 },
    /// A recorded trial the spectral method cannot use.
    #[error("trial '{trial}': {reason}")]
    Trial { trial: String, reason: String },
}

impl FitError {
    /// The part of the request it is about, as the service names it.
    pub fn field(&self) -> Option<String> {
        Some(match self {
            FitError::Target(TargetError::Measure { key, .. }) => format!("target.measures.{key}"),
            FitError::Target(_) => "target".into(),
            FitError::Options { field, .. } => format!("options.{field}"),
            FitError::UnstableStart { .. } | FitError::UnstableStartLoop { .. } => {
                "options.start".into()
            }
            FitError::Trial { .. } => "recording".into(),
        })
    }
}

/// Settings of a fit: the one home of every default (stored with queued fits).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct FitOptions {
    /// Parameters to estimate (default K_P, K_D, τ_d, K_N).
    pub free: Vec<ParamName>,
    /// Start point; fixed parameters keep these values (default centre-normal).
    pub start: ControlParams,
    pub body: Body,
    /// Simulated duration per evaluation, s (default 800).
    pub duration_s: f64,
    /// Noise seed shared by every evaluation (common random numbers, spec §8).
    pub seed: u64,
    pub objective: Objective,
    pub tol_fun: f64,
    pub tol_x: f64,
    /// Iteration budget (default 200 × free parameters).
    pub max_iterations: Option<usize>,
    /// Evaluation budget (default 200 × free parameters).
    pub max_evaluations: Option<usize>,
    /// Solve K_N in closed form inside the search (logratio only, spec §8).
    pub profile_kn: bool,
    /// Independent-seed refits for uncertainty (1 = none).
    pub replicates: usize,
    /// Threads for replicates.
    pub threads: usize,
    /// Restarts of the simplex from its result while they improve the
    /// objective by more than `tol_fun` (0 = plain fminsearch).
    pub restarts: usize,
    /// How to estimate; None: spectral for recordings, measures for measure sets.
    pub method: Option<Method>,
    /// Measures method: expected measures (`analytic`, spec §12) or
    /// simulations; None: analytic, unless replicates > 1 ask for seeds.
    pub engine: Option<Engine>,
    /// Band of the spectral fit, Hz (default: every line from 1/T to 5 Hz
    /// for the debiased likelihood, 0.05–5 for the plain one; spec §11, §13).
    pub band_hz: [f64; 2],
    /// Spectral method: the debiased Whittle likelihood (default, spec §13)
    /// or the plain one (spec §11). Fits stored before the choice ran plain.
    #[serde(default = "SpectralLikelihood::stored_default")]
    pub likelihood: SpectralLikelihood,
    /// The low-pass the lab's software ran over the recording, if declared
    /// (spec §13); the model's measures pass through it too.
    pub lab_filter: Option<LabFilter>,
    /// Let the spectral fit free K_I, K_pas or B_pas, which spontaneous sway
    /// does not determine (spec §11).
    pub allow_unidentifiable: bool,
}

impl Default for FitOptions {
    fn default() -> Self {
        FitOptions {
            free: vec![
                ParamName::Kp,
                ParamName::Kd,
                ParamName::Delay,
                ParamName::Kn,
            ],
            start: ControlParams::center_normal(),
            body: Body::default(),
            duration_s: SimConfig::default().duration_s,
            seed: SimConfig::default().seed,
            objective: Objective::Logratio,
            tol_fun: 1e-4,
            tol_x: 1e-4,
            max_iterations: None,
            max_evaluations: None,
            profile_kn: true,
            replicates: 1,
            threads: 1,
            restarts: 3,
            method: None,
            engine: None,
            band_hz: SpectralLikelihood::default().default_band_hz(),
            likelihood: SpectralLikelihood::default(),
            lab_filter: None,
            allow_unidentifiable: false,
        }
    }
}

impl FitOptions {
    /// The parameters a fit estimates when the request names none: K_P, K_D,
    /// τ_d and K_N; with the debiased spectral likelihood also K_I, which
    /// the lowest lines determine (spec §13).
    pub fn default_free(method: Method, likelihood: SpectralLikelihood) -> Vec<ParamName> {
        let mut free = FitOptions::default().free;
        if method == Method::Spectral && likelihood == SpectralLikelihood::Debiased {
            free.insert(3, ParamName::Ki);
        }
        free
    }
}

/// Progress of a running fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Progress {
    /// Replicate index (0 = the main fit).
    pub replicate: usize,
    pub iteration: usize,
    pub evaluations: usize,
    pub best_objective: f64,
}

/// Cooperative cancellation, checked before every evaluation.
#[derive(Debug, Clone, Default)]
pub struct CancelToken(Arc<AtomicBool>);

impl CancelToken {
    pub fn new() -> Self {
        Self::default()
    }
    pub fn cancel(&self) {
        self.0.store(true, Ordering::SeqCst);
    }
    pub fn is_cancelled(&self) -> bool {
        self.0.load(Ordering::SeqCst)
    }
}

impl FitOptions {
    /// Checks the options against `target` (everything a fit checks before it starts).
    pub fn validate(&self, target: &Target) -> Result<(), FitError> {
        let opt = |field: &'static str, reason: String| FitError::Options { field, reason };
        if self.free.is_empty() {
            return Err(opt(
                "free",
                "name at least one parameter to estimate".into(),
            ));
        }
        for (i, p) in self.free.iter().enumerate() {
            if self.free[..i].contains(p) {
                return Err(opt("free", format!("{p} is listed twice")));
            }
            if self.start.get(*p) <= 0.0 {
                return Err(opt(
                    "start",
                    format!(
                        "{p} is free but starts at {}: a free parameter needs a positive start (the search scales by it)",
                        self.start.get(*p)
                    ),
                ));
            }
        }
        let cfg = self.sim_config(self.seed);
        cfg.validate()
            .map_err(|e| opt("duration_s", e.to_string()))?;
        self.body
            .validate()
            .map_err(|e| opt("body", e.to_string()))?;
        self.start
            .validate(cfg.step_s)
            .map_err(|e| opt("start", e.to_string()))?;
        if self.duration_s + 1e-9 < target.protocol.min_duration_s() {
            return Err(opt(
                "duration_s",
                format!(
                    "{} s is shorter than the target's protocol needs ({} s)",
                    self.duration_s,
                    target.protocol.min_duration_s()
                ),
            ));
        }
        if self.objective == Objective::Zscore
            && let Some((k, _)) = target.measures.iter().find(|(_, m)| m.sd.is_none())
        {
            return Err(FitError::Target(TargetError::Measure {
                key: k.to_string(),
                reason: "the zscore objective needs an sd for every measure".into(),
            }));
        }
        if !(self.tol_fun > 0.0 && self.tol_x > 0.0) {
            return Err(opt(
                "tolerances",
                "tol_fun and tol_x must be positive".into(),
            ));
        }
        if self.replicates == 0 || self.replicates > 1000 {
            return Err(opt("replicates", "must be between 1 and 1000".into()));
        }
        if self.engine == Some(Engine::Analytic) && self.replicates > 1 {
            return Err(opt(
                "replicates",
                "the analytic engine has no seed, so replicates would repeat one fit; set engine to simulation for seed replicates".into(),
            ));
        }
        Ok(())
    }

    /// The engine a measures fit uses: the one asked for, else analytic
    /// unless replicates > 1 ask for independent seeds (spec §12).
    pub fn resolved_engine(&self) -> Engine {
        self.engine.unwrap_or(if self.replicates > 1 {
            Engine::Simulation
        } else {
            Engine::Analytic
        })
    }

    pub(crate) fn sim_config(&self, seed: u64) -> SimConfig {
        SimConfig {
            duration_s: self.duration_s,
            seed,
            ..SimConfig::default()
        }
    }
}

/// A measures fit needs at least as many measures as free parameters.
pub(crate) fn check_determined(target: &Target, opts: &FitOptions) -> Result<(), FitError> {
    let independent = target.independent_measures();
    if independent < opts.free.len() {
        let twins = if independent < target.measures.len() {
            " (MD and RMS count as one, as do MV and RMSV: they carry nearly the same information)"
        } else {
            ""
        };
        return Err(FitError::Options {
            field: "free",
            reason: format!(
                "{} independent measures{twins} cannot determine {} free parameters ({}); give at least as many measures as free parameters, or fix some",
                independent,
                opts.free.len(),
                opts.free
                    .iter()
                    .map(|p| p.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        });
    }
    Ok(())
}

/// One recorded trial: COP in mm at the model's 100 Hz (the reader
/// resamples other rates, spec §7), anterior–posterior unless `axis` says.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Trial {
    /// Its name (file or upload part), as reports show it.
    pub name: String,
    /// Sampling rate of `cop_mm`, Hz.
    pub rate_hz: f64,
    /// COP along `axis`, mm (plans stored before the ML axis named it
    /// `cop_ap_mm`).
    #[serde(alias = "cop_ap_mm")]
    pub cop_mm: Vec<f64>,
    /// The axis of `cop_mm` (AP for plans stored before the ML axis).
    #[serde(default)]
    pub axis: crate::recording::Axis,
}

/// How a fit estimates: from the recording's spectrum or by
/// matching summary measures with simulations.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(example = json!("spectral")))]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// Whittle likelihood of the tapered periodogram (recordings only).
    Spectral,
    /// Match the 15 sway measures against simulations.
    Measures,
}

impl Method {
    /// Wire name.
    pub fn as_str(self) -> &'static str {
        match self {
            Method::Spectral => "spectral",
            Method::Measures => "measures",
        }
    }
}

impl std::str::FromStr for Method {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "spectral" => Ok(Method::Spectral),
            "measures" => Ok(Method::Measures),
            _ => Err(format!(
                "unknown method '{s}': expected spectral or measures"
            )),
        }
    }
}

/// How a measures fit gets the model's measures at a parameter set (spec §8, §12).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(example = json!("analytic")))]
#[serde(rename_all = "kebab-case")]
pub enum Engine {
    /// Expected measures from the spectrum: no seed, no noise, microseconds.
    Analytic,
    /// Measures of one simulation per evaluation, with the fit's seed.
    Simulation,
}

impl Engine {
    /// Wire name.
    pub fn as_str(self) -> &'static str {
        match self {
            Engine::Analytic => "analytic",
            Engine::Simulation => "simulation",
        }
    }
}

impl std::str::FromStr for Engine {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim().to_ascii_lowercase().as_str() {
            "analytic" => Ok(Engine::Analytic),
            "simulation" => Ok(Engine::Simulation),
            _ => Err(format!(
                "unknown engine '{s}': expected analytic or simulation"
            )),
        }
    }
}

/// Band of the plain Whittle fit, Hz (spec §11: below 0.05 Hz a 60-s record
/// has 3 lines whose periodogram the taper and line removal bias; above
/// 5 Hz plates add noise and the body is no longer one link).
pub const DEFAULT_BAND_HZ: [f64; 2] = [0.05, 5.0];
/// Band of the debiased fit, Hz (spec §13): every line from 1/T to 5 Hz.
pub const DEBIASED_BAND_HZ: [f64; 2] = [0.0, 5.0];
/// Parameters that spontaneous sway does not determine (spec §11: the bound
/// on K_I alone is ≈ 330 % at 60 s from 0.05 Hz): freeing them needs an
/// explicit override. The debiased fit reaches the lowest lines, which
/// carry K_I (spec §13), so only the passive terms remain.
pub const UNIDENTIFIABLE: [ParamName; 3] = [ParamName::Ki, ParamName::Kpas, ParamName::Bpas];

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
