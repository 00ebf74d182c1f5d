//! Distance and velocity measures (spec §6): MD, RMS, MAXD, MV, RMSV, MFREQ.

/// Time-domain measures of one mean-removed segment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimeDomain {
    /// Mean |x|, mm.
    pub md: f64,
    /// sqrt(mean x²), mm.
    pub rms: f64,
    /// max |x|, mm.
    pub maxd: f64,
    /// Σ|Δx| / T with T = n / f_s, mm/s.
    pub mv: f64,
    /// sqrt(mean v²) over the n−1 differences, v = Δx f_s, mm/s.
    pub rmsv: f64,
    /// MV / (4√2 MD), Hz (Prieto's Eq. 8).
    pub mfreq: f64,
}

/// Computes the time-domain measures of `x` (already mean-removed) sampled at `rate_hz`.
pub fn time_domain(x: &[f64], rate_hz: f64) -> TimeDomain {
    let n = x.len();
    let nf = n as f64;
    let (mut abs_sum, mut sq_sum, mut maxd) = (0.0, 0.0, 0.0f64);
    for &v in x {
        let a = v.abs();
        abs_sum += a;
        sq_sum += v * v;
        maxd = maxd.max(a);
    }
    let (mut path, mut dsq) = (0.0, 0.0);
    for w in x.windows(2) {
        let d = w[1] - w[0];
        path += d.abs();
        dsq += d * d;
    }
    let md = abs_sum / nf;
    let mv = path / (nf / rate_hz);
    let rmsv = if n > 1 {
        (dsq / (nf - 1.0)).sqrt() * rate_hz
    } else {
        0.0
    };
    TimeDomain {
        md,
        rms: (sq_sum / nf).sqrt(),
        maxd,
        mv,
        rmsv,
        mfreq: mv / (4.0 * std::f64::consts::SQRT_2 * md),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hand_computed_values() {
        // x = [1, -1, 2, -2] (mean 0), f_s = 2 Hz, T = 2 s.
        let x = [1.0, -1.0, 2.0, -2.0];
        let t = time_domain(&x, 2.0);
        assert!((t.md - 1.5).abs() < 1e-15);
        assert!((t.rms - (10.0f64 / 4.0).sqrt()).abs() < 1e-15);
        assert_eq!(t.maxd, 2.0);
        // |Δx| = 2, 3, 4 → 9 mm over 2 s.
        assert!((t.mv - 4.5).abs() < 1e-15);
        // v = 2·(-2, 3, -4) → mean v² = 4·29/3.
        assert!((t.rmsv - (4.0 * 29.0f64 / 3.0).sqrt()).abs() < 1e-12);
        assert!((t.mfreq - 4.5 / (4.0 * 2f64.sqrt() * 1.5)).abs() < 1e-15);
    }
}
