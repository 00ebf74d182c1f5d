//! The record both sides of a recording's comparison are measured on (spec
//! §7, §12): the line the spectral fit removes (spec §11 step 1) is left out
//! of the recording's measures and of the model's expectation alike, and
//! reported; the raw measures stand beside them, marked raw; each residual's
//! z is scaled by how much one trial's measure scatters under the fitted model.

use super::Trial;
use crate::measures::{
    Detrend, MeasureName, Protocol, SwayMeasures, compute_measures_trials, least_squares_line,
};
use crate::model::{Body, ControlParams, NoiseSequence, SimConfig, simulate_with_noise};
use serde::Serialize;
use std::rc::Rc;

/// A removed line's share of a trial's raw RMS above which the report says
/// the trial drifts (the comparison then differs visibly from the raw one),
/// when the line is also beyond what the fitted model's own slow sway
/// gives ([`DRIFT_CHI2_95`]): at 60 s a stationary model trial's line is
/// typically ~40 % of its RMS, so the share alone would flag most trials.
pub const DRIFT_NOTE_SHARE: f64 = 0.25;
/// The 95 % point of χ²₁: the line's coefficient is Gaussian under a
/// stationary model, so its variance exceeds this many times its expected
/// value in 5 % of the model's trials.
pub const DRIFT_CHI2_95: f64 = 3.841;

/// Simulated trials at the estimate that set each measure's sampling
/// spread: its CV to about ±16 % (1/√(2·19)), for ~14 ms of a 60-s fit.
const SPREAD_TRIALS: u64 = 20;
/// Fewest of them that must stand (not fall) for a spread to be given.
const SPREAD_MIN_STANDING: usize = 12;
/// Simulated before each of them and left out, s: the spec's start (§5)
/// leaves the slow sway short of its stationary variance for a while (the
/// first minute ~8 % at centre-normal).
const SPREAD_SETTLE_S: f64 = 20.0;

/// The shortest trial's length, s: what one simulated trial of the
/// comparison lasts, and the length a residual's bias is judged at.
pub(crate) fn shortest_trial_s(trials: &[Trial]) -> f64 {
    trials
        .iter()
        .map(|t| t.cop_mm.len() as f64 / t.rate_hz)
        .fold(f64::INFINITY, f64::min)
}

/// The least-squares line removed from one trial before it was compared.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(example = json!({"trial": "recording", "slope_mm_per_s": 0.21, "rms_share": 0.12, "rms_mm": 3.6, "beyond_model": false})))]
pub struct RemovedLine {
    pub trial: String,
    /// The line's slope, mm/s (positive: the COP drifts forwards, or to the
    /// right on the ML axis).
    pub slope_mm_per_s: f64,
    /// The line's RMS over the trial's raw (mean-removed) RMS, 0–1.
    pub rms_share: f64,
    /// The line's RMS, mm.
    #[serde(default)]
    pub rms_mm: f64,
    /// Whether the line is larger than the fitted model's own slow sway
    /// gives in 95 % of trials of this length: a drift the model does not
    /// explain (a lean, a plate offset), not a wander of quiet standing.
    #[serde(default)]
    pub beyond_model: bool,
}

/// The RMS over a record of n samples of a line of `slope_per_sample`, mm:
/// the centred index's RMS is √((n² − 1)/12) samples.
fn line_rms_mm(slope_per_sample: f64, n: f64) -> f64 {
    slope_per_sample.abs() * ((n * n - 1.0) / 12.0).max(0.0).sqrt()
}

/// Each trial's removed line, marked beyond the model when its variance
/// exceeds [`DRIFT_CHI2_95`] times the fitted model's mean line variance
/// (`model_line_var_mm2`, when known).
pub(crate) fn removed_lines(trials: &[Trial], model_line_var_mm2: Option<f64>) -> Vec<RemovedLine> {
    trials
        .iter()
        .map(|t| {
            let (slope_per_sample, mean) = least_squares_line(&t.cop_mm);
            let n = t.cop_mm.len() as f64;
            let raw_rms =
                (t.cop_mm.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n.max(1.0)).sqrt();
            let line_rms = line_rms_mm(slope_per_sample, n);
            RemovedLine {
                trial: t.name.clone(),
                slope_mm_per_s: slope_per_sample * t.rate_hz,
                rms_share: if raw_rms > 0.0 {
                    (line_rms / raw_rms).min(1.0)
                } else {
                    0.0
                },
                rms_mm: line_rms,
                beyond_model: model_line_var_mm2
                    .is_some_and(|v| line_rms * line_rms > DRIFT_CHI2_95 * v),
            }
        })
        .collect()
}

/// The note for trials whose line is a large part of their sway.
pub(crate) fn drift_note(lines: &[RemovedLine]) -> Option<String> {
    let drifting: Vec<String> = lines
        .iter()
        .filter(|l| l.rms_share > DRIFT_NOTE_SHARE && l.beyond_model)
        .map(|l| {
            format!(
                "{} drifts {:+.2} mm/s (the line is {:.0} % of its raw RMS, more than the fitted model's slow sway gives in 95 % of such trials)",
                l.trial,
                l.slope_mm_per_s,
                100.0 * l.rms_share
            )
        })
        .collect();
    (!drifting.is_empty()).then(|| {
        format!(
            "{}: the fit and the residuals leave that line out (the record as the fit saw it); the raw measures, with it, are beside them. A drift this large is often a slow lean or a plate offset, not quiet-standing sway.",
            drifting.join("; ")
        )
    })
}

/// The recordings' measures with only the mean removed, for the residual
/// table's raw column, when the comparison removed the line.
pub(crate) fn raw_measures(trials: &[Trial], protocol: &Protocol) -> Option<SwayMeasures> {
    if trials.is_empty() || protocol.removal() == Detrend::Mean {
        return None;
    }
    let raw = Protocol {
        detrend: Some(Detrend::Mean),
        ..*protocol
    };
    let slices: Vec<&[f64]> = trials.iter().map(|t| t.cop_mm.as_slice()).collect();
    compute_measures_trials(&slices, trials[0].rate_hz, &raw)
        .ok()
        .map(|m| m.measures)
}

/// Each measure's coefficient of variation for one trial of `duration_s`
/// under the fitted model and `protocol`, over simulated trials (fixed
/// seeds from `seed`, each past [`SPREAD_SETTLE_S`] of settling): what the
/// recording's measure scatters by if the model is right. None when too
/// few simulated trials stand.
pub(crate) fn sampling_cv(
    p: &ControlParams,
    body: &Body,
    protocol: &Protocol,
    duration_s: f64,
    seed: u64,
) -> Option<Sampled> {
    let cfg = SimConfig {
        duration_s: duration_s + SPREAD_SETTLE_S,
        ..SimConfig::default()
    };
    let noise = spread_noise(seed, &cfg)?;
    let measured: Vec<(SwayMeasures, f64)> = (0..SPREAD_TRIALS)
        .zip(noise.iter())
        .filter_map(|(i, noise)| {
            let s = simulate_with_noise(
                p,
                body,
                &SimConfig {
                    seed: seed.wrapping_add(i),
                    ..cfg
                },
                noise,
            )
            .ok()
            .filter(|s| !s.fell())?;
            let settle = (SPREAD_SETTLE_S * s.rate_hz).round() as usize;
            let trial = s.cop_ap_mm.get(settle..)?;
            let line_var = removed_line_variance(trial);
            compute_measures_trials(&[trial], s.rate_hz, protocol)
                .ok()
                .map(|m| (m.measures, line_var))
        })
        .collect();
    if measured.len() < SPREAD_MIN_STANDING {
        return None;
    }
    let n = measured.len() as f64;
    let line_var_mm2 = measured.iter().map(|m| m.1).sum::<f64>() / n;
    let measured: Vec<SwayMeasures> = measured.into_iter().map(|m| m.0).collect();
    let mut cv = SwayMeasures::zero();
    for name in MeasureName::ALL {
        let mean = measured.iter().map(|m| m.get(name)).sum::<f64>() / n;
        let var = measured
            .iter()
            .map(|m| (m.get(name) - mean).powi(2))
            .sum::<f64>()
            / (n - 1.0);
        cv.set(name, var.sqrt() / mean.abs());
    }
    Some(Sampled { cv, line_var_mm2 })
}

/// The noise of the spread's simulated trials (seeds `seed`, `seed` + 1, …,
/// as `simulate` draws them), kept by the thread for the last seed and
/// length: every fit of a batch's trials of one length draws the same
/// sequences, and drawing them was a fifth of the spread's cost. None when
/// the configuration does not simulate.
fn spread_noise(seed: u64, cfg: &SimConfig) -> Option<Rc<Vec<NoiseSequence>>> {
    /// The sequences of one first seed and length.
    type Kept = (u64, usize, Rc<Vec<NoiseSequence>>);
    thread_local! {
        static LAST: std::cell::RefCell<Option<Kept>> = const { std::cell::RefCell::new(None) };
    }
    cfg.validate().ok()?;
    let intervals = cfg.steps().div_ceil(cfg.steps_per_noise_value().ok()?);
    let kept = LAST.with(|l| {
        l.borrow()
            .as_ref()
            .filter(|(s, n, _)| *s == seed && *n == intervals)
            .map(|(_, _, noise)| Rc::clone(noise))
    });
    if let Some(noise) = kept {
        return Some(noise);
    }
    let noise: Rc<Vec<NoiseSequence>> = Rc::new(
        (0..SPREAD_TRIALS)
            .map(|i| NoiseSequence::generate(seed.wrapping_add(i), intervals))
            .collect(),
    );
    LAST.with(|l| *l.borrow_mut() = Some((seed, intervals, Rc::clone(&noise))));
    Some(noise)
}

/// What the simulated trials at the estimate say: each measure's CV, and
/// the mean variance of their least-squares line, mm².
pub(crate) struct Sampled {
    pub cv: SwayMeasures,
    pub line_var_mm2: f64,
}

/// The variance of a record's least-squares line over the record, mm².
fn removed_line_variance(x: &[f64]) -> f64 {
    let (slope, _) = least_squares_line(x);
    line_rms_mm(slope, x.len() as f64).powi(2)
}

/// What a residual row is set against beyond the target: the raw measures
/// and the sampling SD per measure (for the trials' mean).
#[derive(Debug, Clone, Default)]
pub(crate) struct Comparison {
    pub raw: Option<SwayMeasures>,
    pub sampling_sd: Option<SwayMeasures>,
    /// The fitted model's mean line variance for such a trial, mm².
    pub model_line_var_mm2: Option<f64>,
}

impl Comparison {
    /// The comparison of recorded `trials` with the model at `p` whose
    /// expected measures are `model`: raw measures when the line was
    /// removed, and each measure's sampling SD (CV × the model's value,
    /// over √trials for their mean).
    pub(crate) fn of_trials(
        trials: &[Trial],
        protocol: &Protocol,
        p: &ControlParams,
        body: &Body,
        model: &SwayMeasures,
        seed: u64,
    ) -> Comparison {
        if trials.is_empty() {
            return Comparison::default();
        }
        let duration_s = shortest_trial_s(trials);
        let sampled = sampling_cv(p, body, protocol, duration_s, seed);
        let sampling_sd = sampled.as_ref().map(|s| {
            let mut sd = SwayMeasures::zero();
            for name in MeasureName::ALL {
                sd.set(
                    name,
                    s.cv.get(name) * model.get(name).abs() / (trials.len() as f64).sqrt(),
                );
            }
            sd
        });
        Comparison {
            raw: raw_measures(trials, protocol),
            sampling_sd,
            model_line_var_mm2: sampled.map(|s| s.line_var_mm2),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::recording::Axis;

    fn trial(cop: Vec<f64>) -> Trial {
        Trial {
            name: "t".into(),
            rate_hz: 100.0,
            cop_mm: cop,
            axis: Axis::Ap,
        }
    }

    #[test]
    fn a_pure_ramp_is_all_line_and_a_sine_none() {
        // 0.5 mm/s over 20 s.
        let ramp = trial((0..2000).map(|t| 0.005 * t as f64).collect());
        let mut l = removed_lines(&[ramp], None)[0].clone();
        assert!((l.slope_mm_per_s - 0.5).abs() < 1e-9, "{l:?}");
        assert!((l.rms_share - 1.0).abs() < 1e-9, "{l:?}");
        // 0.5 mm/s × 20 s: a 10-mm span, RMS 10/√12 mm.
        assert!((l.rms_mm - 10.0 / 12f64.sqrt()).abs() < 1e-3, "{l:?}");
        assert!(drift_note(std::slice::from_ref(&l)).is_none());
        l.beyond_model = true;
        assert!(drift_note(std::slice::from_ref(&l)).is_some());
        let sine = trial(
            (0..2000)
                .map(|t| (2.0 * std::f64::consts::PI * t as f64 / 100.0).cos())
                .collect(),
        );
        let l = &removed_lines(&[sine], None)[0];
        assert!(l.rms_share < 0.01, "{l:?}");
        assert!(drift_note(std::slice::from_ref(l)).is_none());
    }

    #[test]
    fn raw_measures_only_when_the_line_was_removed() {
        let t = trial(
            (0..2000)
                .map(|t| (t as f64 / 37.0).sin() + 0.002 * t as f64)
                .collect(),
        );
        assert!(raw_measures(std::slice::from_ref(&t), &Protocol::full_record()).is_none());
        let line = Protocol {
            detrend: Some(Detrend::Line),
            ..Protocol::full_record()
        };
        let raw = raw_measures(std::slice::from_ref(&t), &line).unwrap();
        let removed = compute_measures_trials(&[&t.cop_mm], 100.0, &line)
            .unwrap()
            .measures;
        assert!(raw.get(MeasureName::RMS) > removed.get(MeasureName::RMS));
    }
}
