//! Stabilogram diffusion function and its two-line fit: DS, DL, TC, XC (spec §6).
//!
//! D(m) = mean_i (x_{i+m} − x_i)² = [Σ_{i≥m} x_i² + Σ_{i<n−m} x_i² − 2 r(m)] / (n − m),
//! with the autocorrelation r from one zero-padded real FFT and the squares
//! from prefix sums: O(n log n) instead of the O(n·M) double loop.

use super::spectrum::{dft_power, inverse_real};

/// Smallest even length ≥ `n` whose only prime factors are 2, 3 and 5 (fast FFT sizes).
fn smooth_len(n: usize) -> usize {
    let mut m = n.max(2);
    loop {
        if m.is_multiple_of(2) {
            let mut r = m;
            for p in [2, 3, 5] {
                while r.is_multiple_of(p) {
                    r /= p;
                }
            }
            if r == 1 {
                return m;
            }
        }
        m += 1;
    }
}

/// D(m) for m = 0..=max_lag by FFT autocorrelation plus prefix sums.
pub fn sdf_fast(x: &[f64], max_lag: usize) -> Vec<f64> {
    let n = x.len();
    let max_lag = max_lag.min(n.saturating_sub(1));
    let len = smooth_len(n + max_lag);
    let power = dft_power(x, len);
    let r = inverse_real(&power, len);
    let scale = 1.0 / len as f64;
    let mut prefix = Vec::with_capacity(n + 1);
    let mut acc = 0.0;
    prefix.push(0.0);
    for &v in x {
        acc += v * v;
        prefix.push(acc);
    }
    let total = prefix[n];
    (0..=max_lag)
        .map(|m| {
            if m == 0 {
                return 0.0;
            }
            let s = (total - prefix[m]) + prefix[n - m] - 2.0 * r[m] * scale;
            (s / (n - m) as f64).max(0.0)
        })
        .collect()
}

/// D(m) by the direct O(n·M) loop: the reference for [`sdf_fast`].
pub fn sdf_direct(x: &[f64], max_lag: usize) -> Vec<f64> {
    let n = x.len();
    let max_lag = max_lag.min(n.saturating_sub(1));
    (0..=max_lag)
        .map(|m| {
            if m == 0 {
                return 0.0;
            }
            let s: f64 = (0..n - m).map(|i| (x[i + m] - x[i]).powi(2)).sum();
            s / (n - m) as f64
        })
        .collect()
}

/// The two regression lines of the SDF and the quantities derived from them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SdfLines {
    /// ½ slope of the short-term line, mm²/s.
    pub ds: f64,
    /// ½ slope of the long-term line, mm²/s.
    pub dl: f64,
    /// Lag of the lines' intersection, s.
    pub tc: f64,
    /// SDF value of the intersection, mm².
    pub xc: f64,
}

/// Least-squares line weights over the lags m/f_s in [a, b] of an SDF with
/// `len` lags: intercept = Σ intercept_m D(lo + m'), slope likewise. The fit is
/// linear in D, which is why the expected DS and DL are exact (spec §12).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct LineWeights {
    /// First lag used.
    pub first_lag: usize,
    pub intercept: Vec<f64>,
    pub slope: Vec<f64>,
}

impl LineWeights {
    pub fn new(len: usize, rate_hz: f64, a_s: f64, b_s: f64) -> Self {
        let eps = 1e-9;
        let lo = (a_s * rate_hz - eps).ceil().max(0.0) as usize;
        let hi = ((b_s * rate_hz + eps).floor() as usize).min(len.saturating_sub(1));
        let lags = lo..hi + 1;
        let cnt = lags.len() as f64;
        let t = |m: usize| m as f64 / rate_hz;
        let st: f64 = lags.clone().map(t).sum();
        let stt: f64 = lags.clone().map(|m| t(m) * t(m)).sum();
        let den = cnt * stt - st * st;
        let slope: Vec<f64> = lags.clone().map(|m| (cnt * t(m) - st) / den).collect();
        let intercept = slope.iter().map(|b| (1.0 - b * st) / cnt).collect();
        LineWeights {
            first_lag: lo,
            intercept,
            slope,
        }
    }

    /// (intercept, slope) of the line through `d`.
    pub fn apply(&self, d: &[f64]) -> (f64, f64) {
        let d = &d[self.first_lag..];
        let dot = |w: &[f64]| w.iter().zip(d).map(|(w, y)| w * y).sum::<f64>();
        (dot(&self.intercept), dot(&self.slope))
    }
}

/// Least-squares line (intercept, slope) through D(m) for lags m/f_s in [a, b].
fn line_fit(d: &[f64], rate_hz: f64, a_s: f64, b_s: f64) -> (f64, f64) {
    LineWeights::new(d.len(), rate_hz, a_s, b_s).apply(d)
}

impl SdfLines {
    /// Fits the short region `short_s` and long region `long_s` (lag seconds) of `d`.
    /// The caller guarantees both regions hold at least three lags.
    pub fn fit(d: &[f64], rate_hz: f64, short_s: (f64, f64), long_s: (f64, f64)) -> SdfLines {
        let short = line_fit(d, rate_hz, short_s.0, short_s.1);
        let long = line_fit(d, rate_hz, long_s.0, long_s.1);
        Self::from_lines(short, long)
    }

    /// DS, DL, TC, XC from the (intercept, slope) of the short and long lines.
    pub fn from_lines((a1, b1): (f64, f64), (a2, b2): (f64, f64)) -> SdfLines {
        let tc = (a2 - a1) / (b1 - b2);
        SdfLines {
            ds: b1 / 2.0,
            dl: b2 / 2.0,
            tc,
            xc: a1 + b1 * tc,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn smooth_lengths() {
        assert_eq!(smooth_len(81_000), 81_000);
        assert_eq!(smooth_len(7), 8);
        assert_eq!(smooth_len(6001 + 1000), 7200);
    }

    #[test]
    fn fast_equals_direct() {
        // A deterministic, irregular signal with a large mean offset and drift.
        let x: Vec<f64> = (0..5000)
            .map(|i| {
                let t = i as f64 * 0.01;
                3.0 + (1.3 * t).sin() * 2.0
                    + (7.1 * t).cos() * 0.3
                    + ((i * 7919) % 101) as f64 * 0.01
            })
            .collect();
        let a = sdf_fast(&x, 1000);
        let b = sdf_direct(&x, 1000);
        assert_eq!(a.len(), 1001);
        for m in 1..=1000 {
            let rel = (a[m] - b[m]).abs() / b[m];
            assert!(rel < 1e-9, "lag {m}: {} vs {} ({rel})", a[m], b[m]);
        }
    }

    #[test]
    fn line_fit_is_exact_on_a_broken_line() {
        // D = 10 t below 1 s, 9 + t above: DS = 5, DL = 0.5, crossing (1, 10).
        let fs = 100.0;
        let d: Vec<f64> = (0..=1000)
            .map(|m| {
                let t = m as f64 / fs;
                if t <= 1.0 { 10.0 * t } else { 9.0 + t }
            })
            .collect();
        let l = SdfLines::fit(&d, fs, (0.0, 0.5), (2.0, 10.0));
        assert!((l.ds - 5.0).abs() < 1e-9);
        assert!((l.dl - 0.5).abs() < 1e-9);
        assert!((l.tc - 1.0).abs() < 1e-9);
        assert!((l.xc - 10.0).abs() < 1e-9);
    }
}
