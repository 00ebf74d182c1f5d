//! The lines above the fitted band, to the Nyquist frequency, for the
//! report's spectrum figure (spec §11): where the model's high-frequency
//! misfit shows, which the band's own lines cannot.

use super::periodogram::tapered_periodogram;
use crate::fit::{BeyondBand, Trial};
use crate::measures::LabFilter;
use crate::model::{Body, ControlParams, SimConfig};
use crate::spectral::SampledSpectrum;

/// Bins per octave: enough to follow the slope, few enough that each
/// bin's mean of ~10+ lines is steady.
const BINS_PER_OCTAVE: f64 = 4.0;
/// Alias terms of S(f) near the Nyquist frequency (spec §10).
const ALIAS_TERMS: usize = 2;

/// `trial`'s lines above `band_hi_hz` (exclusive) to just below the
/// Nyquist frequency in log bins, with S(f) at `p` through `filter`; none
/// when no line lies there or the spectrum cannot be sampled.
pub(crate) fn beyond_band(
    trial: &Trial,
    band_hi_hz: f64,
    p: &ControlParams,
    body: &Body,
    filter: Option<LabFilter>,
) -> Option<BeyondBand> {
    let nyquist_hz = trial.rate_hz / 2.0;
    let line_hz = trial.rate_hz / trial.cop_mm.len() as f64;
    let from_hz = band_hi_hz + 0.5 * line_hz;
    let to_hz = nyquist_hz - 0.5 * line_hz;
    if from_hz.is_nan() || to_hz.is_nan() || from_hz >= to_hz {
        return None;
    }
    let lines = tapered_periodogram(&trial.cop_mm, trial.rate_hz, [from_hz, to_hz]);
    if lines.freqs_hz.is_empty() {
        return None;
    }
    let cfg = SimConfig::default();
    let model = SampledSpectrum::new(
        &lines.freqs_hz,
        body,
        cfg.noise_tau_s,
        1.0 / trial.rate_hz,
        ALIAS_TERMS,
    )
    .ok()?
    .filtered(|f| filter.map_or(1.0, |lf| lf.power_gain(f)))
    .evaluate(p);
    Some(binned(
        &lines.freqs_hz,
        &lines.power_mm2_per_hz,
        &model,
        from_hz,
    ))
}

/// Means of the lines in log bins of [`BINS_PER_OCTAVE`] from `from_hz`.
fn binned(freqs_hz: &[f64], periodogram: &[f64], model: &[f64], from_hz: f64) -> BeyondBand {
    let mut out = BeyondBand {
        freqs_hz: Vec::new(),
        periodogram_mm2_per_hz: Vec::new(),
        model_mm2_per_hz: Vec::new(),
        lines: Vec::new(),
    };
    let bin_of = |f: f64| ((f / from_hz).log2() * BINS_PER_OCTAVE).floor().max(0.0) as usize;
    let mut k = 0;
    while k < freqs_hz.len() {
        let bin = bin_of(freqs_hz[k]);
        let end = (k..freqs_hz.len())
            .find(|&j| bin_of(freqs_hz[j]) != bin)
            .unwrap_or(freqs_hz.len());
        let n = (end - k) as f64;
        let mean = |v: &[f64]| v[k..end].iter().sum::<f64>() / n;
        out.freqs_hz.push(mean(freqs_hz));
        out.periodogram_mm2_per_hz.push(mean(periodogram));
        out.model_mm2_per_hz.push(mean(model));
        out.lines.push(end - k);
        k = end;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::recording::Axis;

    #[test]
    fn bins_cover_every_line_once_and_average_it() {
        let freqs: Vec<f64> = (300..3000).map(|k| k as f64 / 60.0).collect();
        let flat = vec![2.0; freqs.len()];
        let slope: Vec<f64> = freqs.iter().map(|f| 1.0 / (f * f)).collect();
        let b = binned(&freqs, &flat, &slope, 5.0);
        assert_eq!(b.lines.iter().sum::<usize>(), freqs.len());
        // 5 to 50 Hz is 3.32 octaves: 14 bins of a quarter octave.
        assert_eq!(b.freqs_hz.len(), 14, "{:?}", b.freqs_hz);
        assert!(
            b.periodogram_mm2_per_hz
                .iter()
                .all(|v| (v - 2.0).abs() < 1e-12)
        );
        assert!(b.freqs_hz.windows(2).all(|w| w[1] > w[0]));
        // A 1/f² model's bin mean lies between its edges' values.
        let first = 1.0 / (5.0f64 * 5.0);
        assert!(b.model_mm2_per_hz[0] < first && b.model_mm2_per_hz[0] > first / 2f64.sqrt());
    }

    #[test]
    fn a_trial_has_lines_to_just_below_the_nyquist_frequency() {
        let cop: Vec<f64> = (0..6000).map(|t| (t as f64 * 0.37).sin()).collect();
        let trial = Trial {
            name: "t".into(),
            rate_hz: 100.0,
            cop_mm: cop,
            axis: Axis::Ap,
        };
        let b = beyond_band(
            &trial,
            5.0,
            &ControlParams::center_normal(),
            &Body::default(),
            None,
        )
        .unwrap();
        assert_eq!(
            b.lines.iter().sum::<usize>(),
            3000 - 300 - 1,
            "5 Hz excluded, 50 Hz excluded"
        );
        assert!(*b.freqs_hz.last().unwrap() < 50.0);
        assert!(b.model_mm2_per_hz.iter().all(|v| v.is_finite() && *v > 0.0));
        assert!(
            beyond_band(
                &trial,
                50.0,
                &ControlParams::center_normal(),
                &Body::default(),
                None
            )
            .is_none()
        );
    }
}
