//! Running a fit: the evaluation (simulate → measures → objective), the
//! search, the final report and replicates.

use super::nelder_mead::{NelderMead, NmSettings, StopReason};
use super::objective::Objective;
use super::report::{
    Engine, FitReport, Method, ParamStats, Residual, Uncertainty, default_body_note,
    honest_verdict, measures_quality, normalised_gains, params_at_bound,
};
use super::target::{Target, TargetError};
use super::whittle::SpectralLikelihood;
use crate::measures::LabFilter;
use crate::measures::{SwayMeasures, compute_measures};
use crate::model::{Body, ControlParams, NoiseSequence, ParamName, SimConfig, simulate_with_noise};
use crate::spectral::ExpectedEngine;
use std::collections::BTreeMap;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Instant;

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

    fn sim_config(&self, seed: u64) -> SimConfig {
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

/// Where an evaluation's measures come from.
enum MeasureSource {
    /// One simulation with the fit's noise (common random numbers, spec §8).
    Simulation(NoiseSequence),
    /// The expected measures (spec §12).
    Analytic(Box<ExpectedEngine>),
}

/// One fit's evaluator: fixed target, measure source and settings.
struct Evaluator<'a> {
    target: &'a Target,
    opts: &'a FitOptions,
    cfg: SimConfig,
    source: MeasureSource,
}

impl Evaluator<'_> {
    fn measures(&self, p: &ControlParams) -> Option<SwayMeasures> {
        match &self.source {
            MeasureSource::Analytic(engine) => engine.measures(p).ok(),
            MeasureSource::Simulation(noise) => {
                let sim = simulate_with_noise(p, &self.opts.body, &self.cfg, noise).ok()?;
                if sim.fell() {
                    return None;
                }
                compute_measures(&sim.cop_ap_mm, sim.rate_hz, &self.target.protocol)
                    .ok()
                    .map(|r| r.measures)
            }
        }
    }

    fn objective(&self, m: &SwayMeasures) -> f64 {
        self.target
            .measures
            .iter()
            .map(|(k, t)| t.weight * self.opts.objective.term(m.get(*k), t.value, t.sd))
            .sum()
    }

    /// ln(K_N*/K_N) minimising Σ w (L_i + p_i u)², L_i = ln(s_i/r_i) (spec §8).
    fn best_log_kn_shift(&self, m: &SwayMeasures) -> Option<f64> {
        let (mut num, mut den) = (0.0, 0.0);
        for (k, t) in &self.target.measures {
            let s = m.get(*k);
            if s.is_nan() || s <= 0.0 {
                return None;
            }
            let p = k.kn_exponent() as f64;
            num += t.weight * p * (s / t.value).ln();
            den += t.weight * p * p;
        }
        (den > 0.0).then(|| -num / den)
    }
}

fn params_at(opts: &FitOptions, free: &[ParamName], x: &[f64]) -> ControlParams {
    let mut p = opts.start;
    for (name, xi) in free.iter().zip(x) {
        p.set(*name, xi * opts.start.get(*name));
    }
    p
}

struct SingleFit {
    params: ControlParams,
    iterations: usize,
    evaluations: usize,
    reason: StopReason,
    profiled: bool,
}

impl<'a> Evaluator<'a> {
    fn new(target: &'a Target, opts: &'a FitOptions, seed: u64) -> Result<Self, FitError> {
        let cfg = opts.sim_config(seed);
        let source = match opts.resolved_engine() {
            Engine::Simulation => {
                MeasureSource::Simulation(NoiseSequence::generate(seed, cfg.steps()))
            }
            Engine::Analytic => MeasureSource::Analytic(Box::new(
                ExpectedEngine::new(&target.protocol, &opts.body, &cfg).map_err(|e| {
                    FitError::Options {
                        field: "duration_s",
                        reason: e.to_string(),
                    }
                })?,
            )),
        };
        Ok(Evaluator {
            target,
            opts,
            cfg,
            source,
        })
    }

    /// Whether K_N is solved in closed form rather than searched.
    fn profiles_kn(&self) -> bool {
        self.opts.profile_kn
            && self.opts.objective == Objective::Logratio
            && self.opts.free.contains(&ParamName::Kn)
            && self.target.measures.keys().any(|k| k.kn_exponent() > 0)
    }

    /// Objective at `p`; with profiling, also the best K_N for the other parameters.
    fn evaluate(&self, p: &ControlParams, profile: bool) -> (f64, Option<f64>) {
        if p.validate(self.cfg.step_s).is_err() {
            return (f64::INFINITY, None);
        }
        let Some(m) = self.measures(p) else {
            return (f64::INFINITY, None);
        };
        if !profile {
            return (self.objective(&m), None);
        }
        let Some(u) = self.best_log_kn_shift(&m) else {
            return (f64::INFINITY, None);
        };
        let mut scaled = m;
        for k in self.target.measures.keys() {
            scaled.set(*k, m.get(*k) * (k.kn_exponent() as f64 * u).exp());
        }
        (self.objective(&scaled), Some(p.kn * u.exp()))
    }

    fn search(
        &self,
        replicate: usize,
        progress: &(dyn Fn(Progress) + Sync),
        cancel: &CancelToken,
    ) -> SingleFit {
        let opts = self.opts;
        let profiled = self.profiles_kn();
        let free: Vec<ParamName> = opts
            .free
            .iter()
            .copied()
            .filter(|p| !(profiled && *p == ParamName::Kn))
            .collect();
        if free.is_empty() {
            // Only K_N free and solved exactly: one simulation.
            let (_, kn) = self.evaluate(&opts.start, true);
            let mut params = opts.start;
            let reason = match kn {
                Some(kn) => {
                    params.kn = kn;
                    StopReason::Tolerance
                }
                None => StopReason::InfeasibleStart,
            };
            return SingleFit {
                params,
                iterations: 0,
                evaluations: 1,
                reason,
                profiled,
            };
        }
        let n = free.len();
        let settings = NmSettings {
            tol_fun: opts.tol_fun,
            tol_x: opts.tol_x,
            max_iterations: opts.max_iterations.unwrap_or(200 * n),
            max_evaluations: opts.max_evaluations.unwrap_or(200 * n),
        };
        // Restarts: the objective has plateaus (P50, P95 move in whole spectral
        // lines), where a simplex can collapse early; a fresh 5% simplex at
        // the result either confirms it or moves on.
        let mut x0 = vec![1.0; n];
        let (mut iterations, mut evaluations) = (0, 0);
        let mut outcome;
        let mut restarts_left = opts.restarts;
        let mut best_f = f64::INFINITY;
        // K_N solved at the best point seen, so no extra simulation is needed.
        let best_kn = std::cell::Cell::new((f64::INFINITY, opts.start.kn));
        loop {
            outcome = NelderMead { settings }.minimize(
                &x0,
                |x| {
                    if cancel.is_cancelled() {
                        return None;
                    }
                    if x.iter().any(|v| v.is_nan() || *v <= 0.0) {
                        return Some(f64::INFINITY);
                    }
                    let (f, kn) = self.evaluate(&params_at(opts, &free, x), profiled);
                    if let Some(kn) = kn
                        && f < best_kn.get().0
                    {
                        best_kn.set((f, kn));
                    }
                    Some(f)
                },
                |iteration, evals, best| {
                    progress(Progress {
                        replicate,
                        iteration: iterations + iteration,
                        evaluations: evaluations + evals,
                        best_objective: best,
                    })
                },
            );
            iterations += outcome.iterations;
            evaluations += outcome.evaluations;
            let improved = best_f - outcome.f > opts.tol_fun;
            best_f = best_f.min(outcome.f);
            if outcome.reason != StopReason::Tolerance || restarts_left == 0 || !improved {
                break;
            }
            restarts_left -= 1;
            x0 = outcome.x.clone();
        }
        let mut params = params_at(opts, &free, &outcome.x);
        if profiled && best_kn.get().0.is_finite() {
            params.kn = best_kn.get().1;
        }
        SingleFit {
            params,
            iterations,
            evaluations,
            reason: outcome.reason,
            profiled,
        }
    }
}

/// Fits `target` with `opts`.
pub fn fit(target: &Target, opts: &FitOptions) -> Result<FitReport, FitError> {
    fit_with_hooks(target, opts, &|_| {}, &CancelToken::new())
}

/// Fits with a progress callback (after every iteration) and a cancellation
/// token (checked before every evaluation).
pub fn fit_with_hooks(
    target: &Target,
    opts: &FitOptions,
    progress: &(dyn Fn(Progress) + Sync),
    cancel: &CancelToken,
) -> Result<FitReport, FitError> {
    target.validate()?;
    opts.validate(target)?;
    check_determined(target, opts)?;
    let started = Instant::now();
    let engine = opts.resolved_engine();
    let k = opts.replicates;
    let seeds: Vec<u64> = (0..k as u64).map(|i| opts.seed.wrapping_add(i)).collect();
    let main_evaluator = Evaluator::new(target, opts, seeds[0])?;
    let fits = run_replicates(&main_evaluator, target, opts, &seeds, progress, cancel);
    let main = fits
        .iter()
        .find(|(s, _)| *s == seeds[0])
        .map(|(_, f)| f)
        .ok_or_else(|| FitError::Options {
            field: "replicates",
            reason: "no replicate finished".into(),
        })?;

    // The true objective and residuals from a full evaluation at the estimate.
    let ev = &main_evaluator;
    let final_measures = ev.measures(&main.params);
    let objective = final_measures
        .as_ref()
        .map_or(f64::INFINITY, |m| ev.objective(m));
    let residuals = residual_rows(
        target,
        final_measures.as_ref(),
        Some(opts.objective),
        objective,
    );

    // Only replicates that ran to their end count (a cancel stops the rest
    // at their start point, which says nothing about the spread).
    let finished: Vec<(u64, &SingleFit)> = fits
        .iter()
        .filter(|(_, f)| f.reason != StopReason::Cancelled)
        .map(|(s, f)| (*s, f))
        .collect();
    let uncertainty =
        (k > 1 && !finished.is_empty()).then(|| replicate_uncertainty(target, opts, &finished, k));

    let reason = if cancel.is_cancelled() {
        StopReason::Cancelled
    } else {
        main.reason
    };
    let (kp_over_mgh, kd_over_mgh) = normalised_gains(&main.params, &opts.body);
    let converged = reason == StopReason::Tolerance;
    let step_s = opts.sim_config(opts.seed).step_s;
    let at_bound = params_at_bound(&main.params, &opts.free, step_s);
    let mut notes = engine_notes(engine, target);
    notes.extend(default_body_note(&opts.body));
    let quality = honest_verdict(
        measures_quality(
            objective,
            opts.objective,
            target.measures.values().map(|m| m.weight).sum(),
        ),
        converged,
        reason,
        &at_bound,
        step_s,
        &mut notes,
    );
    Ok(FitReport {
        params: main.params,
        body: opts.body,
        kp_over_mgh,
        kd_over_mgh,
        quality,
        units: crate::model::ParamName::ALL
            .iter()
            .map(|p| (*p, p.unit()))
            .collect::<BTreeMap<_, _>>(),
        free: opts.free.clone(),
        method: Method::Measures,
        engine: Some(engine),
        objective,
        objective_kind: Some(opts.objective),
        kn_profiled: main.profiled,
        iterations: main.iterations,
        evaluations: main.evaluations,
        converged,
        stop_reason: reason,
        wall_time_s: started.elapsed().as_secs_f64(),
        seed: opts.seed,
        duration_s: opts.duration_s,
        protocol: target.protocol,
        residuals,
        uncertainty,
        band_hz: None,
        confidence: None,
        correlation: None,
        goodness_of_fit: None,
        spectra: Vec::new(),
        trials: Vec::new(),
        at_bound,
        likelihood: None,
        lines: None,
        ki_comparison: None,
        lab_filter: None,
        repeat_spread: None,
        notes,
    })
}

/// What a reader of a measures fit should know about its engine.
fn engine_notes(engine: Engine, target: &Target) -> Vec<String> {
    match engine {
        Engine::Simulation => Vec::new(),
        Engine::Analytic => {
            let approximate: Vec<&str> = target
                .measures
                .keys()
                .filter(|m| !m.expectation_is_exact())
                .map(|m| m.as_str())
                .collect();
            let mut notes = vec![
                "engine analytic: the model's measures are their expectations from the spectrum (spec §12), so the fit has no seed (the seed option is not used) and repeats exactly; set engine to simulation to match simulated measures instead".to_string(),
            ];
            if !approximate.is_empty() {
                notes.push(format!(
                    "{} have approximate expectations (within 10 % of the mean of long simulations): see the agreement table in docs/methods.md",
                    approximate.join(", ")
                ));
            }
            notes
        }
    }
}

/// The main fit and its replicates (one seed each), on up to `opts.threads` threads.
fn run_replicates(
    main: &Evaluator<'_>,
    target: &Target,
    opts: &FitOptions,
    seeds: &[u64],
    progress: &(dyn Fn(Progress) + Sync),
    cancel: &CancelToken,
) -> Vec<(u64, SingleFit)> {
    let k = seeds.len();
    if k == 1 {
        return vec![(seeds[0], main.search(0, progress, cancel))];
    }
    let next = AtomicUsize::new(0);
    let threads = opts.threads.clamp(1, k);
    let slots: Vec<std::sync::Mutex<Option<SingleFit>>> =
        (0..k).map(|_| std::sync::Mutex::new(None)).collect();
    std::thread::scope(|scope| {
        for _ in 0..threads {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::SeqCst);
                    if i >= k {
                        break;
                    }
                    let r = if i == 0 {
                        Some(main.search(i, progress, cancel))
                    } else {
                        Evaluator::new(target, opts, seeds[i])
                            .ok()
                            .map(|e| e.search(i, progress, cancel))
                    };
                    if let Ok(mut slot) = slots[i].lock() {
                        *slot = r;
                    }
                }
            });
        }
    });
    seeds
        .iter()
        .zip(slots)
        .filter_map(|(s, slot)| Some((*s, slot.into_inner().ok().flatten()?)))
        .collect()
}

/// Mean, SD and CV of each free parameter over the replicates (spec §8).
fn replicate_uncertainty(
    target: &Target,
    opts: &FitOptions,
    fits: &[(u64, &SingleFit)],
    requested: usize,
) -> Uncertainty {
    let params = opts
        .free
        .iter()
        .map(|p| {
            let estimates: Vec<f64> = fits.iter().map(|(_, f)| f.params.get(*p)).collect();
            let n = estimates.len() as f64;
            let mean = estimates.iter().sum::<f64>() / n;
            let sd = if n > 1.0 {
                (estimates.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
            } else {
                0.0
            };
            (
                *p,
                ParamStats {
                    mean,
                    sd,
                    cv: sd / mean,
                    estimates,
                },
            )
        })
        .collect();
    let objectives = fits
        .iter()
        .map(|(s, f)| {
            Evaluator::new(target, opts, *s)
                .ok()
                .and_then(|e| e.measures(&f.params).map(|m| e.objective(&m)))
                .unwrap_or(f64::INFINITY)
        })
        .collect();
    Uncertainty {
        replicates: fits.len(),
        requested,
        seeds: fits.iter().map(|(s, _)| *s).collect(),
        params,
        objectives,
    }
}

/// Per measure: the target beside the model's value at the estimate, and
/// (when an objective was fitted) each term's share of it.
pub(crate) fn residual_rows(
    target: &Target,
    model: Option<&SwayMeasures>,
    objective_kind: Option<Objective>,
    objective: f64,
) -> Vec<Residual> {
    target
        .measures
        .iter()
        .map(|(name, t)| {
            let s = model.map(|m| m.get(*name)).filter(|v| v.is_finite());
            let term = s
                .zip(objective_kind)
                .map(|(s, kind)| t.weight * kind.term(s, t.value, t.sd));
            Residual {
                measure: *name,
                unit: name.unit(),
                target: t.value,
                simulated: s,
                ratio: s.map(|s| s / t.value),
                ln_ratio: s.filter(|s| *s > 0.0).map(|s| (s / t.value).ln()),
                z: s.zip(t.sd).map(|(s, sd)| (s - t.value) / sd),
                weight: t.weight,
                share: term
                    .filter(|_| objective > 0.0 && objective.is_finite())
                    .map(|v| v / objective),
            }
        })
        .collect()
}
