//! The spectral method (spec §11, §13): a recording's periodogram against
//! the model's spectrum, several trials jointly and each on its own, and
//! the report's comparison with the fitted model's expected measures.

mod adequacy;
mod beyond;
mod debiased;
mod fisher;
mod lab_filter;
mod likelihood;
mod periodogram;
mod profile;
mod search;

pub use adequacy::{
    ADEQUACY_BANDS_HZ, BAND_LEVEL, BandAdequacy, MIN_BAND_TEST_LINES, band_adequacy, band_verdict,
    worst_band,
};
pub use debiased::{
    DebiasedLines, EXACT_BELOW_HZ, KERNEL_REACH_HZ, MAX_EXACT_LINES, MIN_EXACT_LINES,
    exact_line_count,
};
pub(crate) use fisher::spd_inverse;
pub use lab_filter::detect_lab_filter;
pub use likelihood::{
    CONFIDENCE_LEVEL, Likelihood, LineModel, MIN_BAND_LINES, POORLY_DETERMINED_SE_LOG,
    WhittleLikelihood, goodness_of_fit,
};
pub use periodogram::{
    Periodogram, TAPER_SHARE_PER_END, detrend_linear, tapered_periodogram, tukey_window,
};

use self::search::{WhittleEstimate, whittle_fit, whittle_fit_on, whittle_optimum};
use super::nelder_mead::StopReason;
use super::options::Method;
use super::options::UNIDENTIFIABLE;
use super::options::{CancelToken, FitError, FitOptions, Progress, SpectralLikelihood, Trial};
use super::report::{
    Confidence, FitCore, FitReport, FittedLines, KiComparison, ModelSdf, SecondPoleTest, TrialFit,
    default_body_note,
};
use super::residual::residual_rows;
use super::target::Target;
use super::verdict::{Verdict, honest_verdict, params_at_bound};
use crate::measures::{
    LabFilter, LabFilterSource, MeasureName, Protocol, ProtocolKind, SwayMeasures,
};
use crate::model::{
    ANALYSIS_RATE_HZ, Body, ControlParams, NOISE_TAU_S, ParamName, SimConfig, TAU2_MAX_S,
    TAU2_NEGLIGIBLE_S,
};
use crate::spectral::{ExpectedEngine, LinearLoop, stability};
use std::time::Instant;

/// Everything the spectral method checks before it starts.
pub(crate) fn validate_spectral(
    trials: &[Trial],
    measures: &Target,
    opts: &FitOptions,
) -> Result<(), FitError> {
    opts.validate(measures)?;
    let opt = |field: &'static str, reason: String| FitError::Options { field, reason };
    if !opts.allow_unidentifiable
        && let Some(p) = opts
            .free
            .iter()
            .find(|p| opts.likelihood.unidentifiable().contains(p))
    {
        return Err(opt(
            "free",
            format!(
                "{p} cannot be estimated from spontaneous sway: K_I, K_pas and B_pas leave the sway spectrum nearly unchanged (from a 60-s trial the best possible uncertainty of K_I alone is about 330 %); fix it, or set allow_unidentifiable (CLI: --allow-unidentifiable) to fit it anyway and read its interval"
            ),
        ));
    }
    let [lo, hi] = opts.band_hz;
    let nyquist = 0.5 * ANALYSIS_RATE_HZ;
    if !(lo.is_finite() && hi.is_finite() && lo >= 0.0 && lo < hi && hi < nyquist) {
        return Err(opt(
            "band_hz",
            format!(
                "[{lo}, {hi}] must satisfy 0 ≤ low < high < {nyquist} Hz (default [0, 5] for the debiased likelihood: every line from 1/T; [0.05, 5] for whittle)"
            ),
        ));
    }
    if let Some(f) = opts.lab_filter {
        LabFilter::declared(f.lowpass_hz, f.order, f.form).map_err(|e| opt("lab_lowpass_hz", e))?;
    }
    if trials.is_empty() {
        return Err(opt("recording", "give at least one recorded trial".into()));
    }
    for t in trials {
        let bad = |reason: String| FitError::Trial {
            trial: t.name.clone(),
            reason,
        };
        if (t.rate_hz - ANALYSIS_RATE_HZ).abs() > 1e-9 {
            return Err(bad(format!(
                "sampled at {} Hz; the spectral method needs the model's 100 Hz (the reader resamples)",
                t.rate_hz
            )));
        }
        if let Some(i) = t.cop_mm.iter().position(|v| !v.is_finite()) {
            return Err(bad(format!("sample {} is not a finite number", i + 1)));
        }
        let duration = t.cop_mm.len() as f64 / t.rate_hz;
        let lines = ((hi.min(nyquist) * duration).floor() - (lo * duration).ceil().max(1.0) + 1.0)
            .max(0.0) as usize;
        if lines < MIN_BAND_LINES {
            return Err(bad(format!(
                "{duration:.1} s gives {lines} periodogram lines in {lo}–{hi} Hz; at least {MIN_BAND_LINES} are needed (record longer or widen band_hz)"
            )));
        }
    }
    let start = LinearLoop::new(&opts.start, &opts.body, NOISE_TAU_S);
    if !stability(&start).is_stable() {
        return Err(opt(
            "start",
            format!(
                "the start point is unstable for this body: its linearised loop has a root in the right half-plane (K_P/mgh = {:.2} with mgh = {:.1} Nm/deg; it must exceed 1, and too high a gain with this delay oscillates); choose a start that stands, such as the preset's gains scaled to the body",
                opts.start.kp / opts.body.gravity_stiffness_nm_per_deg(),
                opts.body.gravity_stiffness_nm_per_deg()
            ),
        ));
    }
    Ok(())
}

fn trial_fit(
    name: &str,
    p: &Periodogram,
    opts: &FitOptions,
    cancel: &CancelToken,
) -> Option<TrialFit> {
    let e = whittle_fit(&[(name, p)], opts, &|_| {}, cancel).ok()?;
    Some(TrialFit {
        trial: name.to_string(),
        params: e.params,
        confidence: e.confidence,
        goodness_of_fit: e.goodness_of_fit,
        converged: e.reason == StopReason::Tolerance,
    })
}

/// The debiased fit's comparison with K_I held at its start value (spec §13):
/// 2ΔL against χ²₁.
fn ki_comparison(
    likelihood: &WhittleLikelihood,
    free_fit: &WhittleEstimate,
    opts: &FitOptions,
    cancel: &CancelToken,
) -> Option<KiComparison> {
    if opts.likelihood != SpectralLikelihood::Debiased || !opts.free.contains(&ParamName::Ki) {
        return None;
    }
    let held = FitOptions {
        free: opts
            .free
            .iter()
            .copied()
            .filter(|p| *p != ParamName::Ki)
            .collect(),
        start: ControlParams {
            ki: opts.start.ki,
            ..free_fit.params
        },
        ..opts.clone()
    };
    let (fixed_fit, fixed_neg_log_likelihood) = whittle_optimum(likelihood, &held, cancel);
    let two_delta = (2.0 * (fixed_neg_log_likelihood - free_fit.neg_log_likelihood)).max(0.0);
    two_delta.is_finite().then(|| KiComparison {
        fixed_ki: opts.start.ki,
        two_delta_log_likelihood: two_delta,
        p_value: statrs::function::erf::erfc((two_delta / 2.0).sqrt()),
        fixed_fit,
    })
}

/// The test of τ₂ free against τ₂ = 0 when τ₂ is free: 2ΔL against the
/// boundary's ½χ²₀ + ½χ²₁, and whether the estimate stays inside its range.
fn second_pole_test(
    likelihood: &WhittleLikelihood,
    free_fit: &WhittleEstimate,
    opts: &FitOptions,
    cancel: &CancelToken,
) -> Option<SecondPoleTest> {
    if !opts.free.contains(&ParamName::Tau2) {
        return None;
    }
    let held = without_second_pole(opts, &free_fit.params);
    let (single_pole_fit, single_neg_log_likelihood) = whittle_optimum(likelihood, &held, cancel);
    let two_delta = (2.0 * (single_neg_log_likelihood - free_fit.neg_log_likelihood)).max(0.0);
    let tau2 = free_fit.params.tau2;
    let inside = tau2 > ParamName::Tau2.zero_floor()
        && tau2 < TAU2_MAX_S * (1.0 - super::verdict::AT_BOUND_SHARE);
    two_delta.is_finite().then(|| SecondPoleTest {
        two_delta_log_likelihood: two_delta,
        p_value: 0.5 * statrs::function::erf::erfc((two_delta / 2.0).sqrt()),
        kept: inside && free_fit.neg_log_likelihood.is_finite(),
        single_pole_fit,
    })
}

/// `opts` with τ₂ held at 0, the other free parameters starting from `from`.
fn without_second_pole(opts: &FitOptions, from: &ControlParams) -> FitOptions {
    FitOptions {
        free: opts
            .free
            .iter()
            .copied()
            .filter(|p| *p != ParamName::Tau2)
            .collect(),
        start: ControlParams { tau2: 0.0, ..*from },
        ..opts.clone()
    }
}

/// The single-pole fit's report where τ₂ ran to a bound: the second pole
/// is left out (at 0 the recording does not ask for it; at its upper bound
/// the misfit is not a noise pole, as on a compliant surface).
fn single_pole_instead(
    trials: &[Trial],
    measures: &Target,
    opts: &FitOptions,
    test: SecondPoleTest,
    tau2_s: f64,
    progress: &(dyn Fn(Progress) + Sync),
    cancel: &CancelToken,
) -> Result<FitReport, FitError> {
    let held = FitOptions {
        start: ControlParams {
            tau2: 0.0,
            ..opts.start
        },
        ..without_second_pole(opts, &opts.start)
    };
    let mut report = fit_spectral(trials, measures, &held, progress, cancel)?;
    report.notes.insert(0, second_pole_note(&test, tau2_s));
    report.tau2_test = Some(test);
    Ok(report)
}

/// What the second-pole test says, in the report's words.
fn second_pole_note(t: &SecondPoleTest, tau2_s: f64) -> String {
    let test = format!(
        "against τ₂ = 0, 2ΔL = {:.1} ({}: half χ²₁, the null value being on its bound; approximate)",
        t.two_delta_log_likelihood,
        p_value_text(t.p_value)
    );
    if t.kept {
        format!(
            "tau2 (the noise torque's second pole) estimated at {:.0} ms, a corner at {:.1} Hz above which the sway's spectrum falls faster; {test}.",
            1000.0 * tau2_s,
            1.0 / (2.0 * std::f64::consts::PI * tau2_s)
        )
    } else if tau2_s <= ParamName::Tau2.zero_floor() {
        format!(
            "tau2 left out: it ran to 0 (below {:.0} ms the second pole changes nothing up to 10 Hz), so the recording does not ask for it; the parameters are the single-pole fit's ({test}).",
            1000.0 * TAU2_NEGLIGIBLE_S
        )
    } else {
        format!(
            "tau2 left out: it ran to its bound, {TAU2_MAX_S} s, so the high-frequency misfit is not a noise pole (on a compliant surface such as foam it is the surface, which the model does not include); the parameters are the single-pole fit's ({test})."
        )
    }
}

/// The lines the likelihood used, over all trials.
fn fitted_lines(periodograms: &[Periodogram], opts: &FitOptions) -> Option<FittedLines> {
    let first = periodograms
        .iter()
        .filter_map(|p| p.freqs_hz.first())
        .copied()
        .fold(f64::INFINITY, f64::min);
    let last = periodograms
        .iter()
        .filter_map(|p| p.freqs_hz.last())
        .copied()
        .fold(0.0, f64::max);
    let exact = match opts.likelihood {
        SpectralLikelihood::Whittle => 0,
        SpectralLikelihood::Debiased => periodograms
            .iter()
            .map(|p| exact_line_count(p.first_line, p.freqs_hz.len(), p.duration_s))
            .min()
            .unwrap_or(0),
    };
    first.is_finite().then(|| FittedLines {
        count: periodograms.iter().map(|p| p.freqs_hz.len()).sum(),
        first_hz: first,
        last_hz: last,
        exact,
    })
}

/// The spectral fit of `trials` with the report's comparison measures.
pub(crate) fn fit_spectral(
    trials: &[Trial],
    measures: &Target,
    opts: &FitOptions,
    progress: &(dyn Fn(Progress) + Sync),
    cancel: &CancelToken,
) -> Result<FitReport, FitError> {
    let started = Instant::now();
    let periodograms: Vec<Periodogram> = trials
        .iter()
        .map(|t| tapered_periodogram(&t.cop_mm, t.rate_hz, opts.band_hz))
        .collect();
    let named: Vec<(&str, &Periodogram)> = trials
        .iter()
        .map(|t| t.name.as_str())
        .zip(&periodograms)
        .collect();
    let spectral_error = |e: crate::spectral::SpectrumError| FitError::Options {
        field: "band_hz",
        reason: e.to_string(),
    };
    let refs: Vec<&Periodogram> = periodograms.iter().collect();
    let likelihood = WhittleLikelihood::new(&refs, opts).map_err(spectral_error)?;
    let joint = whittle_fit_on(&likelihood, &named, opts, progress, cancel);
    let tau2_test = second_pole_test(&likelihood, &joint, opts, cancel);
    if let Some(test) = tau2_test.filter(|t| !t.kept) {
        return single_pole_instead(
            trials,
            measures,
            opts,
            test,
            joint.params.tau2,
            progress,
            cancel,
        );
    }
    let per_trial = per_trial_fits(&named, opts, &joint.params, cancel);
    let ki_comparison = ki_comparison(&likelihood, &joint, opts, cancel);
    let reason = if cancel.is_cancelled() {
        StopReason::Cancelled
    } else {
        joint.reason
    };
    let taper_inflation = periodograms.iter().map(|p| p.taper_inflation).sum::<f64>()
        / periodograms.len().max(1) as f64;
    let step_s = 1.0 / trials.first().map_or(100.0, |t| t.rate_hz);
    let confidence =
        profile::with_profiles(&likelihood, &joint, opts, taper_inflation, step_s, cancel);
    let lab_filter = opts
        .lab_filter
        .or_else(|| detected_lab_filter(trials, &joint.params, opts));
    let (model_measures, model_sdf) =
        expected_measures(&joint.params, &opts.body, trials, measures, lab_filter);
    let mut notes = report_notes(
        &joint,
        opts,
        trials.len(),
        ki_comparison.as_ref(),
        lab_filter,
        (model_measures.as_ref(), measures),
    );
    notes.extend(tau2_test.map(|t| second_pole_note(&t, joint.params.tau2)));
    notes.extend(profile_notes(confidence.as_ref()));
    let converged = reason == StopReason::Tolerance;
    let at_bound = params_at_bound(&joint.params, &opts.free, step_s);
    let quality = honest_verdict(
        joint.goodness_of_fit.verdict,
        converged,
        reason,
        &at_bound,
        step_s,
        &mut notes,
    );
    let bands = band_adequacy(&joint.spectra, taper_inflation);
    let quality = band_verdict(quality, &bands, &mut notes);
    let mut spectra = joint.spectra;
    for (s, t) in spectra.iter_mut().zip(trials) {
        s.beyond_band =
            beyond::beyond_band(t, opts.band_hz[1], &joint.params, &opts.body, lab_filter);
    }
    Ok(FitReport {
        band_hz: Some(opts.band_hz),
        confidence,
        correlation: joint.correlation,
        goodness_of_fit: Some(joint.goodness_of_fit),
        band_adequacy: bands,
        spectra,
        trials: per_trial,
        likelihood: Some(opts.likelihood),
        lines: fitted_lines(&periodograms, opts),
        ki_comparison,
        tau2_test,
        lab_filter,
        model_sdf,
        ..FitReport::new(FitCore {
            params: joint.params,
            body: opts.body,
            free: opts.free.clone(),
            method: Method::Spectral,
            objective: joint.neg_log_likelihood,
            kn_profiled: opts.free.contains(&ParamName::Kn),
            iterations: joint.iterations,
            evaluations: joint.evaluations,
            stop_reason: reason,
            quality,
            started,
            seed: opts.seed,
            duration_s: recorded_duration_s(trials),
            protocol: measures.protocol,
            residuals: residual_rows(measures, model_measures.as_ref(), None, f64::NAN),
            at_bound,
            notes,
        })
    })
}

/// What a profile that does not close says: the trial does not determine
/// the parameter on that side (spectral/profile.rs).
fn profile_notes(c: Option<&Confidence>) -> Vec<String> {
    let Some(c) = c else { return Vec::new() };
    c.params
        .iter()
        .filter_map(|(name, i)| {
            let p = i.profile?;
            let side = match (p.lo, p.hi) {
                (Some(_), Some(_)) => return None,
                (None, Some(hi)) => format!("any value below {hi:.3} fits about as well (no lower end)"),
                (Some(lo), None) => format!("any value above {lo:.3} fits about as well (no upper end)"),
                (None, None) => "the profile likelihood stays flat across its whole range".into(),
            };
            Some(format!(
                "{name} is not determined by this recording: {side}; its Fisher interval is not to be read (se_log {:.2})",
                i.se_log
            ))
        })
        .collect()
}

/// Each trial's own fit, when several were fitted jointly. A free τ₂ is
/// held at the joint estimate: one trial does not pin it down apart from
/// τ_d, a person's trials share it (docs/methods.md, the second pole).
fn per_trial_fits(
    named: &[(&str, &Periodogram)],
    opts: &FitOptions,
    joint: &ControlParams,
    cancel: &CancelToken,
) -> Vec<TrialFit> {
    if named.len() < 2 {
        return Vec::new();
    }
    let held;
    let opts = if opts.free.contains(&ParamName::Tau2) {
        held = FitOptions {
            start: ControlParams {
                tau2: joint.tau2,
                ..opts.start
            },
            ..without_second_pole(opts, &opts.start)
        };
        &held
    } else {
        opts
    };
    named
        .iter()
        .filter_map(|(n, p)| trial_fit(n, p, opts, cancel))
        .collect()
}

/// What the spectral report says of its fit before its verdict: what the
/// trial determines, the K_I comparison, the lab's filter, a missing
/// comparison and the default body.
fn report_notes(
    joint: &WhittleEstimate,
    opts: &FitOptions,
    trials: usize,
    ki: Option<&KiComparison>,
    lab_filter: Option<LabFilter>,
    (model, measures): (Option<&SwayMeasures>, &Target),
) -> Vec<String> {
    let mut notes = notes(joint, opts, trials);
    notes.extend(ki_note(ki, joint));
    notes.push(lab_filter_note(lab_filter, velocity_gap(model, measures)));
    if model.is_none() {
        notes.push("The fitted model has no expected measures for this protocol and record length (an unstable or edge parameter set): the residuals show the recording's measures only.".into());
    }
    notes.extend(default_body_note(&opts.body));
    notes
}

/// The lab's filter as the recordings show it above the fitted band, at
/// the fitted parameters (spec §13), when none was declared.
fn detected_lab_filter(
    trials: &[Trial],
    p: &ControlParams,
    opts: &FitOptions,
) -> Option<LabFilter> {
    let records: Vec<&[f64]> = trials.iter().map(|t| t.cop_mm.as_slice()).collect();
    let rate_hz = trials.first().map_or(ANALYSIS_RATE_HZ, |t| t.rate_hz);
    detect_lab_filter(&records, rate_hz, p, &opts.body, opts.band_hz[1])
}

/// The trials' mean length, s (what the model's expected measures are for).
fn recorded_duration_s(trials: &[Trial]) -> f64 {
    trials
        .iter()
        .map(|t| t.cop_mm.len() as f64 / t.rate_hz)
        .sum::<f64>()
        / trials.len().max(1) as f64
}

/// The fitted model's expected measures (spec §12) for the recordings as
/// processed: each trial's length under the protocol, through the lab's
/// filter, averaged over the trials like their measures. Deterministic.
fn expected_measures(
    p: &ControlParams,
    body: &Body,
    trials: &[Trial],
    measures: &Target,
    lab_filter: Option<LabFilter>,
) -> (Option<SwayMeasures>, Option<ModelSdf>) {
    let mut total = SwayMeasures::zero();
    let mut sdf = None;
    for (i, t) in trials.iter().enumerate() {
        let duration_s = t.cop_mm.len() as f64 / t.rate_hz;
        let cfg = SimConfig {
            duration_s,
            ..SimConfig::default()
        };
        let Ok(mut engine) = ExpectedEngine::prepared(&measures.protocol, body, &cfg) else {
            return (None, sdf);
        };
        if let Some(f) = lab_filter {
            engine = engine.with_output_filter(move |hz| f.power_gain(hz));
        }
        if i == 0 && whole_trial_unfiltered(&measures.protocol, duration_s) {
            sdf = ModelSdf::of(&engine, p, t.cop_mm.len());
        }
        let Ok(m) = engine.measures(p) else {
            return (None, sdf);
        };
        for name in MeasureName::ALL {
            total.set(name, total.get(name) + m.get(name) / trials.len() as f64);
        }
    }
    ((!trials.is_empty()).then_some(total), sdf)
}

/// Whether a protocol's time domain is the whole trial, unfiltered: then
/// its engine's SDF is the one the report draws (and need not be prepared again).
fn whole_trial_unfiltered(protocol: &Protocol, duration_s: f64) -> bool {
    protocol.name == ProtocolKind::Matched
        && protocol.lowpass_hz.is_none()
        && protocol.segment_s.is_none_or(|s| s >= duration_s - 1e-9)
}

/// What a rejection of the held K_I means, and only that: the few lowest
/// lines, where the integral gain shows, do not look like it. The χ²₁ null
/// is approximate (K_I is bounded below and shows in a handful of lines).
pub const KI_REJECTED: &str = "the lowest lines do not look like the held value (a rejection says only that, not that the estimate is determined)";
/// The comparison's verdict when the held value fits as well.
pub const KI_NOT_DISTINGUISHED: &str = "the recording does not distinguish them";

/// What the comparison with K_I fixed says (spec §13).
fn ki_note(c: Option<&KiComparison>, e: &WhittleEstimate) -> Option<String> {
    let c = c?;
    let ki = e.params.ki;
    let verdict = if c.p_value < 0.05 {
        KI_REJECTED
    } else {
        KI_NOT_DISTINGUISHED
    };
    let poorly = e
        .confidence
        .as_ref()
        .and_then(|conf| conf.params.get(&ParamName::Ki))
        .is_some_and(|i| i.poorly_determined);
    Some(format!(
        "ki estimated at {ki:.2} Nm/(s deg){}; held at {:.2} instead (the start value: the preset's K_I scaled to the body), the likelihood is worse by 2ΔL = {:.1} (χ²₁ {}, approximate): {verdict}.",
        if poorly {
            ", poorly determined (the integral gain shows only in the few lowest lines)"
        } else {
            ""
        },
        c.fixed_ki,
        c.two_delta_log_likelihood,
        p_value_text(c.p_value)
    ))
}

/// "p = 0.05" to two significant digits ("p < 1e-6" below that).
fn p_value_text(p: f64) -> String {
    if p < 1e-6 {
        "p < 1e-6".into()
    } else if p < 0.01 {
        format!("p = {p:.1e}")
    } else {
        format!("p = {p:.2}")
    }
}

/// What the residuals' filter is (spec §13).
fn lab_filter_note(f: Option<LabFilter>, velocity_gap: Option<f64>) -> String {
    match f {
        Some(LabFilter {
            lowpass_hz,
            order,
            form,
            source: LabFilterSource::Declared,
        }) => format!(
            "The model's measures passed through the declared lab low-pass ({lowpass_hz:.3} Hz, order {order}, {}), like the recording.",
            form.as_str()
        ),
        Some(LabFilter {
            lowpass_hz,
            order,
            form,
            source: LabFilterSource::Detected,
        }) => format!(
            "A lab low-pass near {lowpass_hz:.1} Hz (order about {order}, {}) was detected: above the fitted band the recording's power falls below the model's from there. The model's measures passed through it; declare lab_lowpass_hz (CLI --lab-lowpass-hz, with --lab-lowpass-form zero-lag for a forward–backward filter) if the lab's filter is known.",
            form.as_str()
        ),
        Some(LabFilter {
            lowpass_hz,
            order,
            form,
            source: LabFilterSource::Session,
        }) => format!(
            "A lab low-pass near {lowpass_hz:.1} Hz (order about {order}, {}), detected on most files of this session, was applied here, where this file's own periodogram did not show it clearly (one lab, one filter). Declare lab_lowpass_hz (CLI --lab-lowpass-hz) if the lab's filter is known.",
            form.as_str()
        ),
        None => match velocity_gap {
            Some(gap) if gap.abs() > VELOCITY_GAP_NOTE.ln() => format!(
                "No lab low-pass was declared or detected, and the model's velocity measures are ×{:.2} the recording's: if the lab's software filtered the COP before export, declare lab_lowpass_hz (and lab_lowpass_order; CLI --lab-lowpass-hz) — a filter lowers the recording's velocity and not its sway.",
                gap.exp()
            ),
            _ => "No lab low-pass was declared or detected: if the lab's software filtered the COP, the velocity measures (MV, RMSV, MFREQ) of the unfiltered model may exceed the recording's; declare it with lab_lowpass_hz (CLI --lab-lowpass-hz).".into(),
        },
    }
}

/// Model over recording for MV and RMSV above which (or below its
/// inverse), with no lab filter known, the note asks for one.
pub const VELOCITY_GAP_NOTE: f64 = 1.3;

/// The larger |ln(model / recording)| of MV and RMSV, signed.
fn velocity_gap(model: Option<&SwayMeasures>, measures: &Target) -> Option<f64> {
    let model = model?;
    [MeasureName::MV, MeasureName::RMSV]
        .into_iter()
        .filter_map(|m| {
            let t = measures.measures.get(&m)?.value;
            let v = model.get(m);
            (t > 0.0 && v > 0.0).then(|| (v / t).ln())
        })
        .max_by(|a, b| a.abs().total_cmp(&b.abs()))
}

/// What the reader of a spectral fit should know.
fn notes(e: &WhittleEstimate, opts: &FitOptions, trials: usize) -> Vec<String> {
    let mut notes = Vec::new();
    let held: Vec<String> = UNIDENTIFIABLE
        .iter()
        .filter(|p| !opts.free.contains(p))
        .map(|p| format!("{p} = {}", opts.start.get(*p)))
        .collect();
    if !held.is_empty() {
        notes.push(format!(
            "{} held fixed: spontaneous sway does not determine them (the passive terms; and the integral gain without the lowest lines).",
            held.join(", ")
        ));
    }
    if let Some(c) = &e.confidence {
        for (p, i) in &c.params {
            if i.poorly_determined {
                notes.push(format!(
                    "{p} is poorly determined by this recording: its 95 % interval is {} {}.",
                    i.text(),
                    p.unit()
                ));
            }
        }
    }
    if let Some(r) = &e.correlation {
        let at = |p: ParamName| r.names.iter().position(|n| *n == p);
        if let (Some(i), Some(j)) = (at(ParamName::Kd), at(ParamName::Delay)) {
            let rho = r.matrix[i][j];
            if rho.abs() > 0.5 {
                notes.push(format!(
                    "kd and delay trade off (correlation {rho:+.2}): a longer delay with more damping explains the spectrum almost as well."
                ));
            }
        }
    }
    if e.confidence.is_none() {
        notes.push(
            "The Fisher information is singular at the estimate: no intervals can be given.".into(),
        );
    }
    let [lo, hi] = opts.band_hz;
    match opts.likelihood {
        SpectralLikelihood::Debiased => notes.push(format!(
            "Fitted by the debiased Whittle likelihood (spec §13) on every periodogram line from {} to {hi} Hz, each compared with its exact expectation for the tapered, line-removed record.",
            if lo > 0.0 { format!("{lo} Hz") } else { "1/T".to_string() }
        )),
        SpectralLikelihood::Whittle => notes.push(format!(
            "Fitted by the plain Whittle likelihood on {lo}–{hi} Hz. Below {lo} Hz the model puts much of its power, so its expected slow-sway measures (RMS, MD, POWER, P50, DL) can differ from the recording's; the debiased likelihood (the default) fits every line from 1/T."
        )),
    }
    notes.push("The 95 % intervals are within-trial (what this recording determines); repeat trials of one person vary more (repeat_spread).".into());
    match e.goodness_of_fit.verdict {
        Verdict::Good => {}
        Verdict::Fair => notes.push("The model's spectrum explains the periodogram only fairly (see goodness_of_fit).".into()),
        Verdict::Poor => notes.push("The model's spectrum does not explain the periodogram (goodness_of_fit verdict poor): read the parameters with caution.".into()),
    }
    if opts.replicates > 1 {
        notes.push(format!(
            "replicates = {} applies to the measures method; the spectral intervals come from the Fisher information.",
            opts.replicates
        ));
    }
    if trials > 1 {
        notes.push(format!("{trials} trials fitted jointly (shared parameters); each trial's own fit is under trials."));
    }
    notes
}

#[cfg(test)]
mod tests {
    use super::*;

    /// With no filter known, a velocity gap beyond 30 % asks for the
    /// lab's filter by name; a small one gets the general hint.
    #[test]
    fn a_velocity_gap_without_a_filter_asks_for_lab_lowpass_hz() {
        let mut target = Target::from_measures(Protocol::full_record(), &SwayMeasures::zero());
        for (m, v) in [(MeasureName::MV, 10.0), (MeasureName::RMSV, 12.0)] {
            target.measures.get_mut(&m).unwrap().value = v;
        }
        let mut model = SwayMeasures::zero();
        model.set(MeasureName::MV, 16.0);
        model.set(MeasureName::RMSV, 13.0);
        let gap = velocity_gap(Some(&model), &target);
        assert!((gap.unwrap() - 1.6f64.ln()).abs() < 1e-12);
        let note = lab_filter_note(None, gap);
        assert!(
            note.contains("×1.60") && note.contains("declare lab_lowpass_hz"),
            "{note}"
        );
        model.set(MeasureName::MV, 11.0);
        let small = lab_filter_note(None, velocity_gap(Some(&model), &target));
        assert!(!small.contains("×"), "{small}");
        let session = LabFilter {
            lowpass_hz: 10.0,
            order: 8,
            form: Default::default(),
            source: LabFilterSource::Session,
        };
        assert!(lab_filter_note(Some(session), gap).contains("most files of this session"));
    }
}
