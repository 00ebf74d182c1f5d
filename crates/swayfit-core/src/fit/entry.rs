//! The one entry point of a fit: what it is given, its checks, and the
//! choice between the spectral and the measures method.

use super::comparison::{Comparison, drift_note, removed_lines, shortest_trial_s};
use super::measures::fit_checked;
use super::options::{
    CancelToken, Engine, FitError, FitOptions, Method, Progress, SpectralLikelihood, Trial,
    check_determined,
};
use super::report::{FitReport, ModelSdf, SpectralEstimate};
use super::spectral::{fit_spectral, validate_spectral};
use super::target::Target;
use super::verdict::Verdict;
use crate::measures::{Detrend, LabFilter, Protocol, SwayMeasures};
use crate::model::{ParamName, SimConfig, simulate};
use crate::spectral::{ExpectedEngine, ExpectedError};
use serde::Serialize;

/// What a fit is given.
#[derive(Debug, Clone, Copy)]
pub enum FitInput<'a> {
    /// Reported measures only: the measures method (spec §8).
    Measures(&'a Target),
    /// Recorded trials of one condition and their measures (the comparison
    /// a report shows, and the target of the measures method).
    Recording {
        trials: &'a [Trial],
        measures: &'a Target,
    },
}

impl FitInput<'_> {
    /// The method `opts` asks for, or this input's default.
    pub fn method(&self, opts: &FitOptions) -> Method {
        match (self, opts.method) {
            (_, Some(m)) => m,
            (FitInput::Measures(_), None) => Method::Measures,
            (FitInput::Recording { .. }, None) => Method::Spectral,
        }
    }

    /// This input and `options` checked as one fit (the trials and target
    /// copied into it).
    pub fn checked(self, options: FitOptions) -> Result<CheckedFit, FitError> {
        match self {
            FitInput::Measures(t) => CheckedFit::new(t.clone(), Vec::new(), options),
            FitInput::Recording { trials, measures } => {
                CheckedFit::new(measures.clone(), trials.to_vec(), options)
            }
        }
    }

    /// The measures the measures method would match.
    pub fn measures(&self) -> &Target {
        match self {
            FitInput::Measures(t) | FitInput::Recording { measures: t, .. } => t,
        }
    }
}

/// A fit checked once, the start point included ([`CheckedFit::new`]):
/// the only thing [`run_fit`] runs, so that the methods never check again.
/// Its fields are private; it is built by `new` (a request's door, a stored
/// plan when it loads) and serialises as `{target, trials, options}`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CheckedFit {
    /// Reported measures, or a recording's measures under its protocol.
    target: Target,
    /// Recorded trials (COP, mm, 100 Hz); empty for reported measures.
    trials: Vec<Trial>,
    /// The library options (threads are set by whoever runs it).
    options: FitOptions,
}

impl CheckedFit {
    /// `target`, `trials` and `options` checked as one fit
    /// ([`validate_fit`]): the errors the service answers at submission.
    pub fn new(
        target: Target,
        trials: Vec<Trial>,
        options: FitOptions,
    ) -> Result<CheckedFit, FitError> {
        let fit = CheckedFit {
            target,
            trials,
            options,
        };
        validate_fit(fit.input(), &fit.options)?;
        Ok(fit)
    }

    /// The input the fit runs on.
    pub fn input(&self) -> FitInput<'_> {
        if self.trials.is_empty() {
            FitInput::Measures(&self.target)
        } else {
            FitInput::Recording {
                trials: &self.trials,
                measures: &self.target,
            }
        }
    }

    pub fn target(&self) -> &Target {
        &self.target
    }

    pub fn trials(&self) -> &[Trial] {
        &self.trials
    }

    pub fn options(&self) -> &FitOptions {
        &self.options
    }

    /// The fit with the lab's low-pass `filter` where it declared none,
    /// checked again (it is another fit).
    pub fn with_lab_filter(mut self, filter: LabFilter) -> Result<CheckedFit, FitError> {
        if self.options.lab_filter.is_some() {
            return Ok(self);
        }
        self.options.lab_filter = Some(filter);
        CheckedFit::new(self.target, self.trials, self.options)
    }
}

/// Runs `fit` on `threads` threads (whoever runs a fit sets them; they
/// change no result) with the method its options name
/// (default: spectral for recordings, measures for measure sets).
pub fn run_fit(
    fit: &CheckedFit,
    threads: usize,
    progress: &(dyn Fn(Progress) + Sync),
    cancel: &CancelToken,
) -> Result<FitReport, FitError> {
    let input = fit.input();
    let opts = &FitOptions {
        threads,
        ..fit.options.clone()
    };
    let mut report = match (input.method(opts), input) {
        (Method::Measures, FitInput::Measures(t)) => fit_checked(t, opts, progress, cancel),
        (Method::Measures, FitInput::Recording { trials, measures }) => {
            fit_checked(measures, opts, progress, cancel)
                .map(|r| beside_the_spectral_estimate(r, trials, measures, opts, cancel))
        }
        (Method::Spectral, FitInput::Measures(_)) => Err(FitError::Options {
            field: "method",
            reason: "the spectral method fits a recording; reported measures can only be fitted with method measures".into(),
        }),
        (Method::Spectral, FitInput::Recording { trials, measures }) => {
            fit_spectral(trials, measures, opts, progress, cancel)
        }
    }?;
    let first = match input {
        FitInput::Recording { trials, .. } => trials.first(),
        FitInput::Measures(_) => None,
    };
    if report.method == Method::Measures {
        // The declared lab filter went into the analytic engine's measures.
        report.lab_filter = opts.lab_filter;
    }
    if report.model_sdf.is_none() {
        report.model_sdf = model_sdf(&report, first);
    }
    report.axis = first.map(|t| t.axis);
    if let FitInput::Recording { trials, .. } = input {
        compare_with_the_record(&mut report, trials, opts.seed);
    }
    Ok(report)
}

/// The residuals of a recording's fit against the record as it was
/// compared (spec §7): each trial's removed line reported (and noted when
/// large), the raw measures beside the line-removed ones, and each
/// residual's z on the measure's sampling spread when no SD was given.
fn compare_with_the_record(r: &mut FitReport, trials: &[Trial], seed: u64) {
    if trials.is_empty() || !r.has_estimate() {
        return;
    }
    let mut model = SwayMeasures::zero();
    for row in &r.residuals {
        model.set(row.measure, row.expected.unwrap_or(0.0));
    }
    let shortest_s = shortest_trial_s(trials);
    let c = Comparison::of_trials(trials, &r.protocol, &r.params, &r.body, &model, seed);
    r.removed_lines = removed_lines(trials, c.model_line_var_mm2);
    if r.protocol.removal() == Detrend::Line {
        r.notes.extend(drift_note(&r.removed_lines));
    }
    for row in &mut r.residuals {
        row.raw = c.raw.map(|m| m.get(row.measure));
        row.sampling_sd = c
            .sampling_sd
            .map(|m| m.get(row.measure))
            .filter(|sd| sd.is_finite() && *sd > 0.0);
        row.length_biased = super::residual::length_biased(row.measure, shortest_s);
        if row.z.is_none() && !row.left_out {
            row.z = row
                .expected
                .zip(row.sampling_sd)
                .map(|(s, sd)| (s - row.target) / sd);
        }
    }
}

/// A measures-method fit of a recording with the spectral estimate of the
/// same trials beside it: labelled exploratory, and never "good" when its
/// K_P or τ_d lies farther from the spectral 95 % interval than that
/// interval is wide (two methods, two physiologies, said).
fn beside_the_spectral_estimate(
    mut r: FitReport,
    trials: &[Trial],
    measures: &Target,
    opts: &FitOptions,
    cancel: &CancelToken,
) -> FitReport {
    let likelihood = SpectralLikelihood::Debiased;
    let spectral = FitOptions {
        method: Some(Method::Spectral),
        likelihood,
        band_hz: likelihood.default_band_hz(),
        free: FitOptions::default_free(Method::Spectral, likelihood),
        replicates: 1,
        ..opts.clone()
    };
    r.notes.push("Fitted by the measures method, exploratory for a recording: a handful of sway measures determine K_P, K_D and τ_d far less than the recording's spectrum does. The spectral method (the default) is recommended; its estimate of the same recording is under spectral_estimate.".into());
    // Another fit than the one checked: it is checked on its own.
    let checked = validate_spectral(trials, measures, &spectral);
    let s = match checked.and_then(|()| fit_spectral(trials, measures, &spectral, &|_| {}, cancel))
    {
        Ok(s) => s,
        Err(e) => {
            r.notes.push(format!(
                "The spectral estimate of the same recording could not be made: {e}"
            ));
            return r;
        }
    };
    for p in [ParamName::Kp, ParamName::Delay] {
        let Some(i) = s.confidence.as_ref().and_then(|c| c.params.get(&p)) else {
            continue;
        };
        let v = r.params.get(p);
        let off = (i.lo - v).max(v - i.hi).max(0.0);
        if off > i.hi - i.lo {
            r.notes.push(format!(
                "{p} is {v:.3} {unit} here but {:.3} [{:.3}, {:.3}] {unit} by the spectral method: the two methods disagree by more than the spectral interval is wide, so this fit is not rated good.",
                s.params.get(p),
                i.lo,
                i.hi,
                unit = p.unit()
            ));
            r.quality = r.quality.max(Verdict::Fair);
        }
    }
    r.spectral_estimate = Some(SpectralEstimate {
        params: s.params,
        confidence: s.confidence,
        quality: s.quality,
    });
    r
}

/// The fitted model's expected SDF (spec §12) for the first trial's length
/// (a measures fit without one: its simulated duration), at the analysis
/// rate and through the lab's filter; none for a set without expectations.
fn model_sdf(r: &FitReport, trial: Option<&Trial>) -> Option<ModelSdf> {
    let duration_s = trial
        .map_or(r.duration_s, |t| t.cop_mm.len() as f64 / t.rate_hz)
        .max(20.0);
    let config = SimConfig {
        duration_s,
        ..SimConfig::default()
    };
    // The whole trial, with what the comparison removed from it.
    let protocol = Protocol {
        detrend: r.protocol.detrend,
        ..Protocol::full_record()
    };
    let engine = ExpectedEngine::prepared(&protocol, &r.body, &config).ok()?;
    let engine = match r.lab_filter {
        Some(f) => engine.with_output_filter(move |hz| f.power_gain(hz)),
        None => engine,
    };
    ModelSdf::of(
        &engine,
        &r.params,
        trial.map_or(usize::MAX, |t| t.cop_mm.len()),
    )
}

/// Everything a fit of `input` checks before it is queued or run, the start
/// point included: for the measures method with simulations it must stand in
/// a simulation of `duration_s` (spec §8); with the analytic engine and for
/// the spectral method its linearised loop must be stable (spec §10).
pub fn validate_fit(input: FitInput<'_>, opts: &FitOptions) -> Result<(), FitError> {
    match (input.method(opts), input) {
        // The spectral method checks the start by the argument principle.
        (Method::Spectral, FitInput::Recording { trials, measures }) => {
            return validate_spectral(trials, measures, opts);
        }
        (Method::Spectral, FitInput::Measures(_)) => {
            return Err(FitError::Options {
                field: "method",
                reason: "the spectral method fits a recording; reported measures can only be fitted with method measures".into(),
            });
        }
        (Method::Measures, FitInput::Measures(t) | FitInput::Recording { measures: t, .. }) => {
            t.validate()?;
            opts.validate(t)?;
            check_determined(t, opts)?;
            if opts.lab_filter.is_some() && opts.resolved_engine() == Engine::Simulation {
                return Err(FitError::Options {
                    field: "lab_lowpass_hz",
                    reason: "the simulation engine does not pass the model's sway through the lab's filter; use engine analytic (the default without replicates), whose expected measures go through it, or the spectral method".into(),
                });
            }
        }
    }
    let cfg = SimConfig {
        duration_s: opts.duration_s,
        seed: opts.seed,
        ..SimConfig::default()
    };
    if opts.resolved_engine() == Engine::Analytic {
        return validate_analytic_start(input.measures(), opts, &cfg);
    }
    let sim = simulate(&opts.start, &opts.body, &cfg).map_err(|e| FitError::Options {
        field: "start",
        reason: e.to_string(),
    })?;
    match sim.fell_at_s {
        Some(t) => Err(FitError::UnstableStart {
            fell_at_s: t,
            min_kp: opts.body.gravity_stiffness_nm_per_deg(),
        }),
        None => Ok(()),
    }
}

/// The analytic engine's start check: the protocol fits the record length,
/// and the start's loop is stable (it has expected measures, spec §10).
fn validate_analytic_start(
    target: &Target,
    opts: &FitOptions,
    cfg: &SimConfig,
) -> Result<(), FitError> {
    let engine =
        ExpectedEngine::new(&target.protocol, &opts.body, cfg).map_err(|e| FitError::Options {
            field: "duration_s",
            reason: e.to_string(),
        })?;
    match engine.measures(&opts.start) {
        Ok(_) => Ok(()),
        Err(ExpectedError::Unstable { roots }) => Err(FitError::UnstableStartLoop {
            roots,
            min_kp: opts.body.gravity_stiffness_nm_per_deg(),
        }),
        Err(e) => Err(FitError::Options {
            field: "start",
            reason: e.to_string(),
        }),
    }
}
