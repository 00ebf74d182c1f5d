//! The tapered periodogram of a recording (spec §11 steps 1–2): a
//! least-squares line removed, a Tukey window with 10 % cosine ends, and
//! I_k = 2|Σ w_t x_t e^(−2πikt/n)|² / (fs Σ w_t²) on the band's lines.

use crate::measures::one_sided_psd;

/// Share of the record tapered at each end (spec §11: "10 % tapered ends").
pub const TAPER_SHARE_PER_END: f64 = 0.10;

/// One trial's periodogram on a band.
#[derive(Debug, Clone, PartialEq)]
pub struct Periodogram {
    /// Line frequencies f_k = k·fs/n inside the band, Hz.
    pub freqs_hz: Vec<f64>,
    /// I_k, mm²/Hz.
    pub power_mm2_per_hz: Vec<f64>,
    /// n Σw⁴ / (Σw²)²: how much the taper inflates the variance of estimates (≈ 1.12).
    pub taper_inflation: f64,
    /// Record length, s.
    pub duration_s: f64,
    /// Samples in the record (n).
    pub samples: usize,
    /// k of the first line in the band (f = k·fs/n).
    pub first_line: usize,
}

/// Tukey window of `n` points with `share` of the points in each cosine end.
pub fn tukey_window(n: usize, share: f64) -> Vec<f64> {
    let m = ((share * n as f64).round() as usize).max(1);
    (0..n)
        .map(|t| {
            let edge = t.min(n - 1 - t);
            if edge >= m {
                1.0
            } else {
                0.5 * (1.0 - (std::f64::consts::PI * (edge as f64 + 0.5) / m as f64).cos())
            }
        })
        .collect()
}

/// `x` minus its least-squares line.
pub fn detrend_linear(x: &[f64]) -> Vec<f64> {
    let mut out = x.to_vec();
    crate::measures::remove_line(&mut out);
    out
}

/// The tapered periodogram of `x` (mm, `rate_hz`) on the lines in `[lo, hi]` Hz.
pub fn tapered_periodogram(x: &[f64], rate_hz: f64, band_hz: [f64; 2]) -> Periodogram {
    let n = x.len();
    let w = tukey_window(n, TAPER_SHARE_PER_END);
    let tapered: Vec<f64> = detrend_linear(x)
        .iter()
        .zip(&w)
        .map(|(v, w)| v * w)
        .collect();
    let sum_w2: f64 = w.iter().map(|v| v * v).sum();
    let sum_w4: f64 = w.iter().map(|v| v.powi(4)).sum();
    // one_sided_psd is 2|X|²/(n fs); the tapered periodogram divides by Σw² instead of n.
    let rescale = n as f64 / sum_w2;
    let psd = one_sided_psd(&tapered, rate_hz);
    let in_band = |k: usize| {
        let f = k as f64 * rate_hz / n as f64;
        f >= band_hz[0] - 1e-9 && f <= band_hz[1] + 1e-9
    };
    let first_line = (1..psd.len()).find(|k| in_band(*k)).unwrap_or(psd.len());
    let (freqs_hz, power_mm2_per_hz) = psd
        .iter()
        .enumerate()
        .skip(first_line)
        .take_while(|(k, _)| in_band(*k))
        .map(|(k, p)| (k as f64 * rate_hz / n as f64, p * rescale))
        .unzip();
    Periodogram {
        freqs_hz,
        power_mm2_per_hz,
        taper_inflation: n as f64 * sum_w4 / (sum_w2 * sum_w2),
        duration_s: n as f64 / rate_hz,
        samples: n,
        first_line,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn window_is_one_inside_and_symmetric() {
        let w = tukey_window(1000, 0.1);
        assert_eq!(w[500], 1.0);
        assert!(w[0] < 0.01 && w[999] < 0.01);
        for t in 0..1000 {
            assert!((w[t] - w[999 - t]).abs() < 1e-12);
        }
        // 10 % ends: Σw²/n = 0.8 + 0.2·3/8, inflation = (0.8 + 0.2·35/128)/(0.875)² ≈ 1.116.
        let p = tapered_periodogram(&vec![1.0; 6000], 100.0, [0.05, 5.0]);
        assert!(
            (p.taper_inflation - 1.116).abs() < 0.002,
            "{}",
            p.taper_inflation
        );
    }

    #[test]
    fn a_line_is_removed_and_a_sinusoid_keeps_its_power() {
        // x = 3 + 0.01 t + 2 sin(2π·1 Hz·t): the trend vanishes, the tone's
        // power A²/2 = 2 mm² sits on the 1-Hz line (60 s, Δf = 1/60).
        let fs = 100.0;
        let x: Vec<f64> = (0..6000)
            .map(|t| {
                let s = t as f64 / fs;
                3.0 + 0.01 * s + 2.0 * (2.0 * std::f64::consts::PI * s).sin()
            })
            .collect();
        let p = tapered_periodogram(&x, fs, [0.05, 5.0]);
        assert_eq!(p.freqs_hz.len(), 298);
        let total: f64 = p.power_mm2_per_hz.iter().sum::<f64>() / 60.0;
        assert!((total - 2.0).abs() < 0.02, "band power {total}");
        let k = p
            .freqs_hz
            .iter()
            .position(|f| (f - 1.0).abs() < 1e-9)
            .unwrap();
        assert!(p.power_mm2_per_hz[k] / 60.0 > 1.5);
    }

    #[test]
    fn detrend_removes_mean_and_slope() {
        let x: Vec<f64> = (0..100).map(|t| 5.0 - 0.3 * t as f64).collect();
        assert!(detrend_linear(&x).iter().all(|v| v.abs() < 1e-9));
    }
}
