//! The measures method (spec §8): the evaluation (simulate or expected
//! measures → objective), the search, the report and replicates.

use super::nelder_mead::{NelderMead, NmSettings, StopReason};
pub(super) mod objective;

use super::options::{CancelToken, FitError, FitOptions, Progress, check_determined};
use super::options::{Engine, Method};
use super::report::{FitCore, FitReport, ParamStats, Uncertainty, default_body_note};
use super::residual::residual_rows;
use super::target::Target;
use super::verdict::{honest_verdict, measures_quality, params_at_bound};
use crate::measures::{SwayMeasures, compute_measures};
use crate::model::{ControlParams, NoiseSequence, ParamName, SimConfig, Simulator};
use crate::spectral::ExpectedEngine;
pub use objective::Objective;
use std::borrow::Cow;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

/// Where an evaluation's measures come from.
enum MeasureSource {
    /// One simulation with the fit's noise (common random numbers, spec §8).
    Simulation(Simulator<'static>),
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
            MeasureSource::Simulation(simulator) => {
                let sim = simulator.run(p).ok()?;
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
            Engine::Simulation => MeasureSource::Simulation(
                Simulator::new(
                    opts.body,
                    cfg,
                    Cow::Owned(NoiseSequence::generate(seed, cfg.steps())),
                )
                .map_err(|e| FitError::Options {
                    field: "duration_s",
                    reason: e.to_string(),
                })?,
            ),
            Engine::Analytic => {
                let engine =
                    ExpectedEngine::new(&target.protocol, &opts.body, &cfg).map_err(|e| {
                        FitError::Options {
                            field: "duration_s",
                            reason: e.to_string(),
                        }
                    })?;
                // The recording went through the lab's filter: so do the
                // model's expected measures (spec §13).
                let engine = match opts.lab_filter {
                    Some(f) => engine.with_output_filter(move |hz| f.power_gain(hz)),
                    None => engine,
                };
                MeasureSource::Analytic(Box::new(engine))
            }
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
        // K_N solved at the best point seen, so no extra simulation is needed.
        let best_kn = std::cell::Cell::new((f64::INFINITY, opts.start.kn));
        let outcome = NelderMead { settings }.minimize_restarted(
            &vec![1.0; n],
            NelderMead::initial_simplex,
            opts.restarts,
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
            |iteration, evaluations, best_objective| {
                progress(Progress {
                    replicate,
                    iteration,
                    evaluations,
                    best_objective,
                })
            },
        );
        let mut params = params_at(opts, &free, &outcome.x);
        if profiled && best_kn.get().0.is_finite() {
            params.kn = best_kn.get().1;
        }
        SingleFit {
            params,
            iterations: outcome.iterations,
            evaluations: outcome.evaluations,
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
    fit_checked(target, opts, progress, cancel)
}

/// The measures method on a target and options already checked (by
/// [`super::CheckedFit::new`] or [`fit_with_hooks`]).
pub(crate) fn fit_checked(
    target: &Target,
    opts: &FitOptions,
    progress: &(dyn Fn(Progress) + Sync),
    cancel: &CancelToken,
) -> Result<FitReport, FitError> {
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
        engine: Some(engine),
        objective_kind: Some(opts.objective),
        uncertainty,
        ..FitReport::new(FitCore {
            params: main.params,
            body: opts.body,
            free: opts.free.clone(),
            method: Method::Measures,
            objective,
            kn_profiled: main.profiled,
            iterations: main.iterations,
            evaluations: main.evaluations,
            stop_reason: reason,
            quality,
            started,
            seed: opts.seed,
            duration_s: opts.duration_s,
            protocol: target.protocol,
            residuals,
            at_bound,
            notes,
        })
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
