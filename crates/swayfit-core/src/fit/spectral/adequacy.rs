//! The band-wise adequacy test of a spectral fit (spec §11 item 6): the
//! whitened periodogram I_k / E[I_k] averaged over a few fixed bands, each
//! against its own sampling interval. The pooled statistics (variance, KS)
//! cannot see a model that is 2× too high over one band and a little low
//! elsewhere; a band's mean can.

use crate::fit::report::TrialSpectrum;
use crate::fit::verdict::Verdict;
use serde::{Deserialize, Serialize};
use statrs::distribution::{ContinuousCDF, Gamma};

/// The fixed bands, Hz: the slowest sway (from the first line 1/T), the
/// body's sway band, its fall-off, and the fast end up to the default fit's
/// 5 Hz in two halves — a floor or a filter there changes the spectrum's
/// slope, which four free parameters can match in a single band's mean but
/// not in both halves. A band is tested on the fitted lines inside it.
pub const ADEQUACY_BANDS_HZ: [(f64, f64); 5] =
    [(0.0, 0.1), (0.1, 0.5), (0.5, 2.0), (2.0, 3.5), (3.5, 5.0)];

/// Coverage of each band's interval: 99 %, so that a model that fits passes
/// all five bands about 95 % of the time (the Monte Carlo table in
/// docs/methods.md measures it).
pub const BAND_LEVEL: f64 = 0.99;

/// Fewest lines a band needs to be tested (fewer: its mean is too noisy to
/// say anything, and it is skipped).
pub const MIN_BAND_TEST_LINES: usize = 4;

/// One band's whitened mean and its interval under the fitted model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(example = json!({"from_hz": 2.0, "to_hz": 5.0, "lines": 180,
    "data_over_model": 0.62, "lo": 0.82, "hi": 1.2, "inside": false})))]
pub struct BandAdequacy {
    /// The band's edges, Hz (the lines tested lie in [from, to]).
    pub from_hz: f64,
    pub to_hz: f64,
    /// Periodogram lines in the band, over all trials.
    pub lines: usize,
    /// Mean of I_k / E[I_k] over those lines: the data's power over the
    /// model's (1 when the model fits).
    pub data_over_model: f64,
    /// The 99 % interval of that mean when the model is right: a Gamma of
    /// mean 1 and variance taper-inflation / lines (the taper correlates
    /// neighbouring lines).
    pub lo: f64,
    pub hi: f64,
    /// Whether the mean lies inside.
    pub inside: bool,
}

impl BandAdequacy {
    /// "2–5 Hz: data 0.62× the model (99 % range 0.82–1.20)".
    pub fn describe(&self) -> String {
        format!(
            "{}–{} Hz: data {:.2}× the model (its {:.0} % range for {} lines is {:.2}–{:.2})",
            trim(self.from_hz),
            trim(self.to_hz),
            self.data_over_model,
            100.0 * BAND_LEVEL,
            self.lines,
            self.lo,
            self.hi
        )
    }

    /// How far outside its interval the mean lies, on a log scale in units
    /// of the interval's half-width (≤ 1 inside): how the worst band is chosen.
    fn excess(&self) -> f64 {
        let ln = self.data_over_model.ln();
        if ln >= 0.0 {
            ln / self.hi.ln().max(1e-12)
        } else {
            ln / self.lo.ln().min(-1e-12)
        }
    }
}

fn trim(hz: f64) -> String {
    format!("{}", (hz * 1000.0).round() / 1000.0)
}

/// The bands of `spectra` (all trials pooled), from the first fitted line;
/// `taper_inflation` is n Σw⁴/(Σw²)² of the periodograms (≈ 1.12).
pub fn band_adequacy(spectra: &[TrialSpectrum], taper_inflation: f64) -> Vec<BandAdequacy> {
    let last = ADEQUACY_BANDS_HZ.len() - 1;
    ADEQUACY_BANDS_HZ
        .iter()
        .enumerate()
        .filter_map(|(b, &(from_hz, to_hz))| {
            // Each line in one band: [from, to), the last band closed.
            let in_band = |f: f64| f >= from_hz && (f < to_hz || (b == last && f <= to_hz + 1e-9));
            let ratios: Vec<f64> = spectra
                .iter()
                .flat_map(|s| {
                    s.freqs_hz
                        .iter()
                        .zip(s.periodogram_mm2_per_hz.iter().zip(&s.model_mm2_per_hz))
                        .filter(move |(f, _)| in_band(**f))
                        .map(|(_, (i, e))| i / e)
                })
                .filter(|r| r.is_finite())
                .collect();
            let lines = ratios.len();
            if lines < MIN_BAND_TEST_LINES {
                return None;
            }
            let mean = ratios.iter().sum::<f64>() / lines as f64;
            let (lo, hi) = band_interval(lines, taper_inflation)?;
            Some(BandAdequacy {
                from_hz,
                to_hz,
                lines,
                data_over_model: mean,
                lo,
                hi,
                inside: (lo..=hi).contains(&mean),
            })
        })
        .collect()
}

/// The [`BAND_LEVEL`] interval of the mean of `lines` whitened lines.
fn band_interval(lines: usize, taper_inflation: f64) -> Option<(f64, f64)> {
    let shape = lines as f64 / taper_inflation.max(1.0);
    let g = Gamma::new(shape, shape).ok()?;
    let tail = 0.5 * (1.0 - BAND_LEVEL);
    Some((g.inverse_cdf(tail), g.inverse_cdf(1.0 - tail)))
}

/// The band outside its interval by the most, if any: the one the note
/// names and the spectrum figure shades.
pub fn worst_band(bands: &[BandAdequacy]) -> Option<&BandAdequacy> {
    bands
        .iter()
        .filter(|b| !b.inside)
        .max_by(|a, b| a.excess().total_cmp(&b.excess()))
}

/// The verdict with the bands: never "good" when a band is outside its
/// interval, and the worst band named in a note.
pub fn band_verdict(verdict: Verdict, bands: &[BandAdequacy], notes: &mut Vec<String>) -> Verdict {
    let Some(worst) = worst_band(bands) else {
        return verdict;
    };
    let outside = bands.iter().filter(|b| !b.inside).count();
    notes.push(format!(
        "The model's spectrum misses the data in {outside} of {} bands; the worst is {}: the parameters explain the spectrum as a whole but not this band, so the fit is not rated good.",
        bands.len(),
        worst.describe()
    ));
    verdict.max(Verdict::Fair)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A spectrum whose data are the model's exact exponential quantiles on
    /// every band (so each band's mean is ≈ 1), scaled by `gain` above 2 Hz.
    fn spectrum(gain_above_2_hz: f64) -> TrialSpectrum {
        let freqs: Vec<f64> = (1..=300).map(|k| k as f64 / 60.0).collect();
        let model: Vec<f64> = freqs.iter().map(|f| 10.0 / (1.0 + f * f)).collect();
        // Quantiles of Exp(1) interleaved so every band sees the whole spread.
        let q = |k: usize| {
            let u = ((k * 37) % 300) as f64 / 300.0 + 0.5 / 300.0;
            -(1.0 - u).ln()
        };
        let data = freqs
            .iter()
            .zip(&model)
            .enumerate()
            .map(|(k, (f, m))| m * q(k) * if *f >= 2.0 { gain_above_2_hz } else { 1.0 })
            .collect();
        TrialSpectrum {
            trial: "t".into(),
            freqs_hz: freqs,
            periodogram_mm2_per_hz: data,
            model_mm2_per_hz: model,
            beyond_band: None,
        }
    }

    #[test]
    fn the_interval_of_a_band_mean_is_the_gammas() {
        // 100 independent exponential lines: the mean's SD is 0.1, so the
        // 99 % interval is about 1 ± 2.576·0.1 (a little skewed right).
        let (lo, hi) = band_interval(100, 1.0).unwrap();
        assert!(
            (lo - 0.76).abs() < 0.02 && (hi - 1.28).abs() < 0.03,
            "{lo} {hi}"
        );
        // The taper's inflation widens it.
        let (lo2, hi2) = band_interval(100, 1.12).unwrap();
        assert!(lo2 < lo && hi2 > hi);
    }

    #[test]
    fn a_model_that_fits_passes_every_band_and_a_band_misfit_is_named() {
        let good = band_adequacy(&[spectrum(1.0)], 1.12);
        assert_eq!(good.len(), 5);
        assert!(good.iter().all(|b| b.inside), "{good:?}");
        assert_eq!(good[0].lines, 5, "1/60 to 0.1 Hz (exclusive)");
        let mut notes = Vec::new();
        assert_eq!(
            band_verdict(Verdict::Good, &good, &mut notes),
            Verdict::Good
        );
        assert!(notes.is_empty());

        let low = band_adequacy(&[spectrum(0.43)], 1.12);
        let fast = low.last().unwrap();
        assert!(
            !fast.inside && (fast.data_over_model - 0.43).abs() < 0.05,
            "{fast:?}"
        );
        let between = &low[3];
        assert!(
            !between.inside && (between.data_over_model - 0.43).abs() < 0.06,
            "{between:?}"
        );
        assert!(low[..3].iter().all(|b| b.inside));
        let mut notes = Vec::new();
        assert_eq!(band_verdict(Verdict::Good, &low, &mut notes), Verdict::Fair);
        assert!(
            notes[0].contains("2 of 5 bands") && notes[0].contains("Hz: data 0.4"),
            "{notes:?}"
        );
        // A poor fit stays poor.
        assert_eq!(
            band_verdict(Verdict::Poor, &low, &mut Vec::new()),
            Verdict::Poor
        );
    }
}
