//! The clinical 2-D panel: the measures balance labs tabulate first, from a
//! recording with both axes, defined as the Human Balance Evaluation
//! Database's authors compute them (Santos & Duarte 2016; definitions in
//! docs/recordings.md), so a lab can set swayfit's numbers beside its tables.
//!
//! Unlike the 15 model measures (spec §6) these are descriptive: the whole
//! record at the file's own rate, no protocol, no filtering; only the mean
//! is removed (and each Welch segment's mean for the frequency).

use super::MeasureError;
use realfft::RealFftPlanner;
use serde::{Deserialize, Serialize};

/// Probability of the prediction ellipse.
pub const ELLIPSE_PROBABILITY: f64 = 0.95;

/// The 2-D panel of one recording, mm, mm², mm/s and Hz.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(example = json!({"ellipse_area_95_mm2": 94.47, "mean_velocity_mm_s": 6.202,
    "path_length_mm": 372.1, "rms_ap_mm": 2.96, "rms_ml_mm": 1.69, "range_ap_mm": 16.2, "range_ml_mm": 9.1,
    "mean_frequency_hz": 0.2566})))]
pub struct PlanarMeasures {
    /// Area of the 95 % prediction ellipse, mm²: π·√(λ₁λ₂)·F₀.₉₅(2, n−2)·2(n−1)(n+1)/(n(n−2)),
    /// λ the eigenvalues of the AP–ML covariance (n − 1 in its denominator).
    pub ellipse_area_95_mm2: f64,
    /// Resultant mean velocity, mm/s: the path length over n / rate (the
    /// authors' divisor: n samples, not n − 1 intervals).
    pub mean_velocity_mm_s: f64,
    /// Path length, mm: Σ √(Δap² + Δml²).
    pub path_length_mm: f64,
    /// RMS of the mean-removed AP COP, mm.
    pub rms_ap_mm: f64,
    /// RMS of the mean-removed ML COP, mm.
    pub rms_ml_mm: f64,
    /// Range (max − min) of the AP COP, mm.
    pub range_ap_mm: f64,
    /// Range of the ML COP, mm.
    pub range_ml_mm: f64,
    /// Mean frequency, Hz: the power-weighted mean of the AP and ML mean
    /// power frequencies of Welch spectra (periodic Hann window of n/2
    /// samples, n/4 overlap, each segment's mean removed, trapezoidal
    /// integration over 0 to the Nyquist frequency).
    pub mean_frequency_hz: f64,
}

/// The panel of `ap_mm` and `ml_mm` (the same length) sampled at `rate_hz`.
pub fn planar_measures(
    ap_mm: &[f64],
    ml_mm: &[f64],
    rate_hz: f64,
) -> Result<PlanarMeasures, MeasureError> {
    let n = ap_mm.len().min(ml_mm.len());
    check_record(ap_mm, ml_mm, rate_hz)?;
    let (ap, ml) = (&ap_mm[..n], &ml_mm[..n]);
    let path_length_mm = path_length(ap, ml);
    let (ap_power, ap_weighted) = welch_moments(ap, rate_hz);
    let (ml_power, ml_weighted) = welch_moments(ml, rate_hz);
    let total = ap_power + ml_power;
    if total.is_nan() || total <= 0.0 {
        return Err(MeasureError::NoSway);
    }
    Ok(PlanarMeasures {
        ellipse_area_95_mm2: ellipse_area(ap, ml),
        mean_velocity_mm_s: path_length_mm / (n as f64 / rate_hz),
        path_length_mm,
        rms_ap_mm: rms(ap),
        rms_ml_mm: rms(ml),
        range_ap_mm: range(ap),
        range_ml_mm: range(ml),
        mean_frequency_hz: (ap_weighted + ml_weighted) / total,
    })
}

/// Both axes finite, of one length, long enough for a Welch estimate.
fn check_record(ap: &[f64], ml: &[f64], rate_hz: f64) -> Result<(), MeasureError> {
    if !(rate_hz.is_finite() && rate_hz > 0.0) {
        return Err(MeasureError::InvalidSetting {
            name: "rate_hz",
            value: rate_hz,
            reason: "must be a positive number".into(),
        });
    }
    if ap.len() != ml.len() {
        return Err(MeasureError::InvalidSetting {
            name: "ml samples",
            value: ml.len() as f64,
            reason: format!("the AP axis has {} samples", ap.len()),
        });
    }
    // Four samples per Welch segment and an ellipse with n − 2 > 0.
    if ap.len() < 8 {
        return Err(MeasureError::TooShort {
            duration_s: ap.len() as f64 / rate_hz,
            min_s: 8.0 / rate_hz,
            protocol: super::ProtocolKind::FullRecord,
        });
    }
    if let Some(index) = ap.iter().chain(ml).position(|v| !v.is_finite()) {
        return Err(MeasureError::NonFinite {
            index: index % ap.len(),
        });
    }
    Ok(())
}

fn mean(x: &[f64]) -> f64 {
    x.iter().sum::<f64>() / x.len() as f64
}

fn rms(x: &[f64]) -> f64 {
    let m = mean(x);
    (x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / x.len() as f64).sqrt()
}

fn range(x: &[f64]) -> f64 {
    let (lo, hi) = x
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
            (lo.min(v), hi.max(v))
        });
    hi - lo
}

fn path_length(ap: &[f64], ml: &[f64]) -> f64 {
    ap.windows(2)
        .zip(ml.windows(2))
        .map(|(a, m)| (a[1] - a[0]).hypot(m[1] - m[0]))
        .sum()
}

/// Area of the prediction ellipse at [`ELLIPSE_PROBABILITY`], from the
/// sample covariance (n − 1) and the F quantile with 2 and n − 2 degrees of
/// freedom, which has the closed form d/2·((1 − p)^(−2/d) − 1).
fn ellipse_area(ap: &[f64], ml: &[f64]) -> f64 {
    let n = ap.len() as f64;
    let (ma, mm) = (mean(ap), mean(ml));
    let (mut saa, mut smm, mut sam) = (0.0, 0.0, 0.0);
    for (a, m) in ap.iter().zip(ml) {
        let (da, dm) = (a - ma, m - mm);
        saa += da * da;
        smm += dm * dm;
        sam += da * dm;
    }
    let (caa, cmm, cam) = (saa / (n - 1.0), smm / (n - 1.0), sam / (n - 1.0));
    let det = (caa * cmm - cam * cam).max(0.0);
    let d = n - 2.0;
    let f_quantile = d / 2.0 * ((1.0 - ELLIPSE_PROBABILITY).powf(-2.0 / d) - 1.0);
    let scale = f_quantile * (n - 1.0) * 2.0 * (n + 1.0) / n / d;
    std::f64::consts::PI * scale * det.sqrt()
}

/// ∫P df and ∫f·P df (trapezoidal, 0 to Nyquist) of the one-sided Welch
/// spectrum: periodic Hann segments of ⌊n/2⌋ samples, ⌊n/4⌋ overlap, FFT of
/// the segment's length, each segment's mean removed. The density's scale
/// is left out: only ratios of these are used.
fn welch_moments(x: &[f64], rate_hz: f64) -> (f64, f64) {
    let segment = x.len() / 2;
    let step = segment - x.len() / 4;
    let window: Vec<f64> = (0..segment)
        .map(|i| 0.5 - 0.5 * (2.0 * std::f64::consts::PI * i as f64 / segment as f64).cos())
        .collect();
    let fft = RealFftPlanner::<f64>::new().plan_fft_forward(segment);
    let mut input = fft.make_input_vec();
    let mut spectrum = fft.make_output_vec();
    let mut power = vec![0.0; spectrum.len()];
    let mut start = 0;
    while start + segment <= x.len() {
        let seg = &x[start..start + segment];
        let m = mean(seg);
        for ((slot, v), w) in input.iter_mut().zip(seg).zip(&window) {
            *slot = (v - m) * w;
        }
        if fft.process(&mut input, &mut spectrum).is_err() {
            break;
        }
        for (p, c) in power.iter_mut().zip(&spectrum) {
            *p += c.norm_sqr();
        }
        start += step;
    }
    // One-sided: every line but DC (and Nyquist for an even length) counts twice.
    let last = power.len() - 1;
    let doubled_to = if segment.is_multiple_of(2) {
        last
    } else {
        last + 1
    };
    for p in &mut power[1..doubled_to] {
        *p *= 2.0;
    }
    let df = rate_hz / segment as f64;
    let trapezoid = |g: &dyn Fn(usize) -> f64| {
        let inner: f64 = (1..last).map(g).sum();
        df * (inner + 0.5 * (g(0) + g(last)))
    };
    let total = trapezoid(&|k| power[k]);
    let weighted = trapezoid(&|k| k as f64 * df * power[k]);
    (total, weighted)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_circle_walked_at_constant_speed() {
        // 1000 samples around a circle of radius 5 mm at 100 Hz.
        let n = 1000;
        let theta = |i: usize| 2.0 * std::f64::consts::PI * i as f64 / n as f64;
        let ap: Vec<f64> = (0..n).map(|i| 5.0 * theta(i).cos()).collect();
        let ml: Vec<f64> = (0..n).map(|i| 5.0 * theta(i).sin()).collect();
        let p = planar_measures(&ap, &ml, 100.0).unwrap();
        let chord = 2.0 * 5.0 * (std::f64::consts::PI / n as f64).sin();
        assert!((p.path_length_mm - chord * (n - 1) as f64).abs() < 1e-9);
        assert!((p.mean_velocity_mm_s - p.path_length_mm / 10.0).abs() < 1e-12);
        assert!((p.rms_ap_mm - 5.0 / 2f64.sqrt()).abs() < 1e-9);
        assert!((p.range_ml_mm - 10.0).abs() < 1e-3);
        // Covariance 12.5·n/(n−1) on each axis, none between them; the F
        // quantile (2, ∞) of a large sample tends to χ²₂/2 = −ln 0.05.
        let var = 12.5 * n as f64 / (n - 1) as f64;
        let f = 998.0 / 2.0 * (0.05f64.powf(-2.0 / 998.0) - 1.0);
        let scale = f * 999.0 * 2.0 * 1001.0 / 1000.0 / 998.0;
        assert!((p.ellipse_area_95_mm2 - std::f64::consts::PI * scale * var).abs() < 1e-9);
        assert!((f - 20f64.ln()).abs() < 0.02, "{f}");
    }

    #[test]
    fn a_sine_has_its_frequency() {
        // 2 Hz on both axes, an exact number of cycles per Welch segment.
        let ap: Vec<f64> = (0..4000)
            .map(|i| (2.0 * std::f64::consts::PI * 2.0 * i as f64 / 100.0).sin())
            .collect();
        let p = planar_measures(&ap, &ap, 100.0).unwrap();
        assert!(
            (p.mean_frequency_hz - 2.0).abs() < 0.01,
            "{}",
            p.mean_frequency_hz
        );
    }

    #[test]
    fn bad_records_are_refused() {
        let x = vec![0.0, 1.0, 0.5, 0.2, 0.1, 0.3, 0.7, 0.9, 0.4];
        assert!(planar_measures(&x, &x[..8], 100.0).is_err());
        assert!(matches!(
            planar_measures(&x[..4], &x[..4], 100.0),
            Err(MeasureError::TooShort { .. })
        ));
        let mut y = x.clone();
        y[3] = f64::NAN;
        assert!(matches!(
            planar_measures(&x, &y, 100.0),
            Err(MeasureError::NonFinite { index: 3 })
        ));
        assert!(matches!(
            planar_measures(&[1.0; 9], &[1.0; 9], 100.0),
            Err(MeasureError::NoSway)
        ));
    }
}
