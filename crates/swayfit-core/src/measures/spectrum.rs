//! Power spectrum and the frequency measures POWER, P50, P95, CFREQ, FREQD (spec §6).

use realfft::RealFftPlanner;
use std::cell::RefCell;

use realfft::num_complex::Complex;

/// FFT plans and work buffers kept per thread: a fit computes the same sizes
/// hundreds of times, and fresh megabyte buffers cost page faults each time.
struct FftWork {
    planner: RealFftPlanner<f64>,
    real: Vec<f64>,
    spec: Vec<Complex<f64>>,
    scratch: Vec<Complex<f64>>,
}

thread_local! {
    static WORK: RefCell<FftWork> = RefCell::new(FftWork {
        planner: RealFftPlanner::new(),
        real: Vec::new(),
        spec: Vec::new(),
        scratch: Vec::new(),
    });
}

/// Squared magnitudes |X_k|² of the real DFT of `x` zero-padded to `len`
/// (k = 0..=len/2).
pub(crate) fn dft_power(x: &[f64], len: usize) -> Vec<f64> {
    WORK.with(|w| {
        let w = &mut *w.borrow_mut();
        let fft = w.planner.plan_fft_forward(len);
        w.real.clear();
        w.real.extend_from_slice(x);
        w.real.resize(len, 0.0);
        w.spec.resize(len / 2 + 1, Complex::default());
        w.scratch.resize(fft.get_scratch_len(), Complex::default());
        // Buffer lengths come from the plan itself, so processing cannot fail.
        let _ = fft.process_with_scratch(&mut w.real, &mut w.spec, &mut w.scratch);
        w.spec.iter().map(|c| c.norm_sqr()).collect()
    })
}

/// Inverse real DFT (unnormalised) of a real, even spectrum given as k = 0..=len/2.
pub(crate) fn inverse_real(spectrum: &[f64], len: usize) -> Vec<f64> {
    WORK.with(|w| {
        let w = &mut *w.borrow_mut();
        let ifft = w.planner.plan_fft_inverse(len);
        w.spec.clear();
        w.spec
            .extend(spectrum.iter().map(|&v| Complex::new(v, 0.0)));
        w.spec.resize(len / 2 + 1, Complex::default());
        w.real.resize(len, 0.0);
        w.scratch.resize(ifft.get_scratch_len(), Complex::default());
        let _ = ifft.process_with_scratch(&mut w.spec, &mut w.real, &mut w.scratch);
        w.real.clone()
    })
}

/// One-sided PSD G_k = 2|X_k|² / (n f_s), mm²/Hz, at f_k = k f_s / n, k = 0..=n/2.
pub fn one_sided_psd(x: &[f64], rate_hz: f64) -> Vec<f64> {
    let n = x.len();
    let scale = 2.0 / (n as f64 * rate_hz);
    dft_power(x, n).into_iter().map(|p| p * scale).collect()
}

/// Lines of the spectrum a protocol uses: f_k in [min_hz, max_hz], k ≥ 1, then
/// the `skip_lowest` lowest of those dropped.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Band {
    /// Lowest frequency kept, Hz (0 keeps everything above DC).
    pub min_hz: f64,
    /// Highest frequency kept, Hz.
    pub max_hz: f64,
    /// Lowest lines to drop after the frequency limits.
    pub skip_lowest: usize,
}

impl Band {
    /// (0, 10] Hz: the full-record and matched band.
    pub const FULL: Band = Band {
        min_hz: 0.0,
        max_hz: 10.0,
        skip_lowest: 0,
    };
    /// 0.05–5 Hz without the two lowest lines: the prieto1996 band.
    pub const PRIETO: Band = Band {
        min_hz: 0.05,
        max_hz: 5.0,
        skip_lowest: 2,
    };

    /// Index range of the lines kept for a spectrum with spacing `df_hz` and
    /// `lines` entries (k = 0..lines).
    pub fn lines(&self, df_hz: f64, lines: usize) -> std::ops::Range<usize> {
        let eps = 1e-9;
        let lo = ((self.min_hz / df_hz) - eps).ceil().max(1.0) as usize + self.skip_lowest;
        let hi = ((self.max_hz / df_hz + eps).floor() as usize + 1).min(lines);
        lo.min(hi)..hi
    }
}

/// The frequency-domain measures.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpectrumMeasures {
    /// µ0, mm².
    pub power: f64,
    /// 50% power frequency, Hz.
    pub p50: f64,
    /// 95% power frequency, Hz.
    pub p95: f64,
    /// sqrt(µ2/µ0), Hz.
    pub cfreq: f64,
    /// sqrt(1 − µ1²/(µ0 µ2)).
    pub freqd: f64,
}

/// Measures from a one-sided PSD `g` with line spacing `df_hz`, over `band`.
pub fn spectrum_measures(g: &[f64], df_hz: f64, band: Band) -> SpectrumMeasures {
    let range = band.lines(df_hz, g.len());
    let (mut m0, mut m1, mut m2) = (0.0, 0.0, 0.0);
    for k in range.clone() {
        let f = k as f64 * df_hz;
        let p = g[k] * df_hz;
        m0 += p;
        m1 += f * p;
        m2 += f * f * p;
    }
    let quantile = |q: f64| -> f64 {
        let target = q * m0;
        let mut acc = 0.0;
        for k in range.clone() {
            acc += g[k] * df_hz;
            if acc >= target * (1.0 - 1e-12) {
                return k as f64 * df_hz;
            }
        }
        range.end.saturating_sub(1) as f64 * df_hz
    };
    let disp = 1.0 - m1 * m1 / (m0 * m2);
    SpectrumMeasures {
        power: m0,
        p50: quantile(0.50),
        p95: quantile(0.95),
        cfreq: (m2 / m0).sqrt(),
        // Rounding can make 1 − µ1²/(µ0µ2) a hair negative for a pure tone.
        freqd: disp.max(0.0).sqrt(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn band_lines() {
        // 20-s segment: Δf = 0.05; prieto keeps 0.15 … 5 Hz.
        let r = Band::PRIETO.lines(0.05, 1001);
        assert_eq!(r, 3..101);
        // 800-s record: (0, 10] Hz = lines 1..=8000.
        let r = Band::FULL.lines(1.0 / 800.0, 40_001);
        assert_eq!(r, 1..8001);
    }

    #[test]
    fn psd_of_a_sinusoid_on_a_bin() {
        let (fs, n, a) = (100.0, 6000, 3.0);
        let f = 0.5; // bin 30 of a 60-s record
        let x: Vec<f64> = (0..n)
            .map(|i| a * (2.0 * PI * f * i as f64 / fs).sin())
            .collect();
        let g = one_sided_psd(&x, fs);
        let m = spectrum_measures(&g, fs / n as f64, Band::FULL);
        assert!((m.power - a * a / 2.0).abs() < 1e-9);
        assert!((m.p50 - f).abs() < 1e-12);
        assert!((m.p95 - f).abs() < 1e-12);
        assert!((m.cfreq - f).abs() < 1e-9);
        assert!(m.freqd < 1e-5);
    }

    #[test]
    fn two_tones_hand_computed() {
        // Unit tones at 1 and 3 Hz: µ0 = 1, µ1 = 0.5·1 + 0.5·3 = 2, µ2 = 0.5·1 + 0.5·9 = 5.
        let (fs, n) = (100.0, 1000);
        let x: Vec<f64> = (0..n)
            .map(|i| {
                let t = i as f64 / fs;
                (2.0 * PI * t).sin() + (2.0 * PI * 3.0 * t).cos()
            })
            .collect();
        let g = one_sided_psd(&x, fs);
        let m = spectrum_measures(&g, fs / n as f64, Band::FULL);
        assert!((m.power - 1.0).abs() < 1e-9);
        assert!((m.cfreq - 5.0f64.sqrt()).abs() < 1e-9);
        assert!((m.freqd - (1.0 - 4.0 / 5.0f64).sqrt()).abs() < 1e-9);
        assert!((m.p50 - 1.0).abs() < 1e-12);
        assert!((m.p95 - 3.0).abs() < 1e-12);
    }
}
