//! The quadrature every expectation integrates S on: Gauss–Legendre panels
//! refined where the kernels vary, and the segments' lines.

use super::*;

/// 4-point Gauss–Legendre abscissae and weights on [−1, 1].
pub(super) const GAUSS_4: [(f64, f64); 4] = [
    (-0.861_136_311_594_052_6, 0.347_854_845_137_453_9),
    (-0.339_981_043_584_856_3, 0.652_145_154_862_546_1),
    (0.339_981_043_584_856_3, 0.652_145_154_862_546_1),
    (0.861_136_311_594_052_6, 0.347_854_845_137_453_9),
];

/// Panel edges on (0, nyquist): geometric below 0.05 Hz, where S changes on
/// the scale of f itself; 0.05 Hz to 1 Hz (with 4 nodes a panel this
/// resolves the SDF's lag kernels, period f_s/m ≥ 0.1 Hz for lags up to
/// 10 s); coarser above, where S is smooth and small. `breaks` become edges too, so a functional over
/// [a, b] with a, b among them is a whole number of panels.
pub(super) fn panel_edges(nyquist_hz: f64, breaks: &[f64], res: Resolution) -> Vec<f64> {
    let refine = res.refine as f64;
    let mut edges = vec![0.0, 1e-4];
    let ratio = 1.5f64.powf(1.0 / refine);
    let mut f = 1e-4;
    while f * ratio < 0.05 {
        f *= ratio;
        edges.push(f);
    }
    for (from, to, step) in [(0.05, 1.0, 0.05), (1.0, 5.0, 0.2), (5.0, f64::MAX, 1.0)] {
        let step = step / refine;
        let mut k = 0.0;
        loop {
            let e = from + k * step;
            if e >= to.min(nyquist_hz) {
                break;
            }
            edges.push(e);
            k += 1.0;
        }
    }
    edges.push(nyquist_hz);
    edges.extend(breaks.iter().filter(|b| **b > 0.0 && **b < nyquist_hz));
    edges.sort_by(f64::total_cmp);
    edges.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
    edges
}

/// How finely the quadrature resolves S: the default, or finer for the
/// tests that check the default against it.
#[derive(Debug, Clone, Copy)]
pub(super) struct Resolution {
    /// Panels per default panel.
    pub(super) refine: usize,
    /// Alias terms a side in S (beyond the exact tail, spec §10).
    pub(super) alias_terms: usize,
}

impl Default for Resolution {
    /// Within 1e-3 of a 4× finer rule with 6 alias terms (tested below).
    fn default() -> Self {
        Resolution {
            refine: 1,
            alias_terms: 0,
        }
    }
}

/// Edges every 1/(2T) up to the fine region's end (FINE_LINES + FINE_MARGIN)/T.
pub(super) fn fine_edges(duration_s: f64, nyquist_hz: f64, res: Resolution) -> Vec<f64> {
    let per_line = 2 * res.refine;
    (1..=per_line * (FINE_LINES + FINE_MARGIN))
        .map(|k| k as f64 / (per_line as f64 * duration_s))
        .filter(|f| *f < nyquist_hz)
        .collect()
}

/// End of a segment's fine region, Hz.
pub(super) fn fine_end_hz(duration_s: f64, nyquist_hz: f64) -> f64 {
    ((FINE_LINES + FINE_MARGIN) as f64 / duration_s).min(nyquist_hz)
}

/// A composite Gauss–Legendre rule: nodes, weights and each node's panel.
#[derive(Debug, Clone)]
pub(super) struct Quadrature {
    pub(super) freqs_hz: Vec<f64>,
    pub(super) weights: Vec<f64>,
    pub(super) panels: Vec<(f64, f64)>,
}

impl Quadrature {
    pub(super) fn new(edges: &[f64]) -> Self {
        let mut q = Quadrature {
            freqs_hz: Vec::new(),
            weights: Vec::new(),
            panels: Vec::new(),
        };
        for w in edges.windows(2) {
            let (lo, hi) = (w[0], w[1]);
            let (mid, half) = ((lo + hi) / 2.0, (hi - lo) / 2.0);
            for (x, wt) in GAUSS_4 {
                q.freqs_hz.push(mid + half * x);
                q.weights.push(wt * half);
                q.panels.push((lo, hi));
            }
        }
        q
    }

    /// Weights of ∫_a^b kernel(f)·S(f) df over the nodes (zero outside [a, b]).
    pub(super) fn weights_for(&self, a: f64, b: f64, kernel: impl Fn(f64) -> f64) -> Vec<f64> {
        let eps = 1e-9;
        self.freqs_hz
            .iter()
            .zip(&self.weights)
            .zip(&self.panels)
            .map(|((&f, &w), &(lo, hi))| {
                if lo >= a - eps && hi <= b + eps {
                    w * kernel(f)
                } else {
                    0.0
                }
            })
            .collect()
    }
}

pub(super) fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

pub(super) fn dot_squares(w: &[f64], s: &[f64]) -> f64 {
    w.iter().zip(s).map(|(w, s)| w * s * s).sum()
}

/// A spectral sum over the lines and the nodes (here of squares: Σ w S²).
#[derive(Debug, Clone, Default)]
pub(super) struct SpectralSum {
    pub(super) lines: Vec<f64>,
    pub(super) nodes: Vec<f64>,
}

impl SpectralSum {
    pub(super) fn value_of_squares(&self, lines: &[f64], nodes: &[f64]) -> f64 {
        dot_squares(&self.lines, lines) + dot_squares(&self.nodes, nodes)
    }
}

/// The Fourier lines k·Δf, k = 1..=count, of one segment length.
#[derive(Debug, Clone)]
pub(super) struct LineSet {
    pub(super) count: usize,
    pub(super) spectrum: SampledSpectrum,
}

/// One segment length: n samples at f_s, and what each segment has removed.
#[derive(Debug, Clone, Copy)]
pub(super) struct Segment {
    pub(super) samples: usize,
    pub(super) rate_hz: f64,
    pub(super) detrend: Detrend,
}

/// The removed line's share at one frequency (spec §12): with the centred
/// sample index s and φ = πfT, the line's coefficient of e^{2πift} is
/// i·Q(θ)/‖s‖ with Q(θ) = Σ s sin(θs) = a·sin φ + b·cos φ. Stored as Q² and
/// Q·sin φ, Q·cos φ over sin(θ/2) (what the SDF's cross term needs),
/// averaged over φ where the panels do not resolve it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct RampAt {
    pub(super) q2: f64,
    pub(super) q_sin: f64,
    pub(super) q_cos: f64,
}

impl Segment {
    pub(super) fn duration_s(self) -> f64 {
        self.samples as f64 / self.rate_hz
    }
    pub(super) fn df_hz(self) -> f64 {
        self.rate_hz / self.samples as f64
    }
    pub(super) fn nyquist_hz(self) -> f64 {
        self.rate_hz / 2.0
    }
    pub(super) fn csc2(self, f: f64) -> f64 {
        1.0 / (PI * f / self.rate_hz).sin().powi(2)
    }
    /// sin²(πfT), or its mean ½ where the panels do not resolve it.
    pub(super) fn oscillation(self, f: f64, resolved: bool) -> f64 {
        if resolved {
            (PI * f * self.duration_s()).sin().powi(2)
        } else {
            0.5
        }
    }
    /// Σ s² over the centred sample index: n(n² − 1)/12.
    pub(super) fn ramp_norm2(self) -> f64 {
        let n = self.samples as f64;
        n * (n * n - 1.0) / 12.0
    }
    /// (a, b) of Q(θ) = a·sin φ + b·cos φ: a = cos(θ/2)/(2 sin²(θ/2)),
    /// b = −n/(2 sin(θ/2)), θ = 2πf/f_s.
    fn ramp_parts(self, f: f64) -> (f64, f64) {
        let half = PI * f / self.rate_hz;
        let (sh, ch) = half.sin_cos();
        (ch / (2.0 * sh * sh), -(self.samples as f64) / (2.0 * sh))
    }
    /// Q(θ) itself: the closed form, or its Taylor series where nθ is small
    /// and the closed form's two terms cancel.
    pub(super) fn ramp_q(self, f: f64) -> f64 {
        let n = self.samples as f64;
        let theta = 2.0 * PI * f / self.rate_hz;
        let phi = PI * f * self.duration_s();
        if phi < 0.05 {
            // Σ s² θ − Σ s⁴ θ³/6 + Σ s⁶ θ⁵/120, power sums of the centred index.
            let s2 = self.ramp_norm2();
            let s4 = n * (n * n - 1.0) * (3.0 * n * n - 7.0) / 240.0;
            let s6 = n * (n * n - 1.0) * (3.0 * n.powi(4) - 18.0 * n * n + 31.0) / 1344.0;
            return theta * s2 - theta.powi(3) * s4 / 6.0 + theta.powi(5) * s6 / 120.0;
        }
        let (a, b) = self.ramp_parts(f);
        let (sp, cp) = phi.sin_cos();
        a * sp + b * cp
    }
    /// The line's share at `f` (zero when only the mean is removed).
    pub(super) fn ramp_at(self, f: f64, resolved: bool) -> RampAt {
        if self.detrend == Detrend::Mean {
            return RampAt {
                q2: 0.0,
                q_sin: 0.0,
                q_cos: 0.0,
            };
        }
        let sh = (PI * f / self.rate_hz).sin();
        if resolved {
            let q = self.ramp_q(f);
            let (sp, cp) = (PI * f * self.duration_s()).sin_cos();
            RampAt {
                q2: q * q,
                q_sin: q * sp / sh,
                q_cos: q * cp / sh,
            }
        } else {
            let (a, b) = self.ramp_parts(f);
            RampAt {
                q2: (a * a + b * b) / 2.0,
                q_sin: a / (2.0 * sh),
                q_cos: b / (2.0 * sh),
            }
        }
    }
    /// What the segment's removal leaves of the power at f: 1 − F_n(f)
    /// (the mean, F_n its variance kernel), less Q²/(nΣs²) where the line
    /// goes too.
    pub(super) fn removal_kernel(self, f: f64, resolved: bool) -> f64 {
        let n = self.samples as f64;
        let line = self.ramp_at(f, resolved).q2 / (n * self.ramp_norm2());
        1.0 - self.oscillation(f, resolved) * self.csc2(f) / (n * n) - line
    }
    /// E[D(m)]'s kernel at lag m: 2(1 − cos mθ) = 4 sin²(mθ/2), less the
    /// removed line's increments m·b (b its slope per sample):
    /// − 4m/(Σs²(n − m))·Q·sin(mθ/2)·D_{n−m} + m²Q²/(Σs²)², where D_{n−m}(θ) =
    /// sin((n − m)θ/2)/sin(θ/2) is the transform of the mean increment.
    /// `half` is (sin, cos) of mθ/2.
    pub(super) fn sdf_kernel(self, m: usize, half: (f64, f64), ramp: RampAt) -> f64 {
        let plain = 4.0 * half.0 * half.0;
        if self.detrend == Detrend::Mean || m == 0 {
            return plain;
        }
        let (mf, n, s2) = (m as f64, self.samples as f64, self.ramp_norm2());
        let cross = half.0 * (ramp.q_sin * half.1 - ramp.q_cos * half.0);
        plain - 4.0 * mf / (s2 * (n - mf)) * cross + mf * mf * ramp.q2 / (s2 * s2)
    }
    /// K_k(f), the kernel of line k's expected periodogram (∫₀^{f_s/2} K_k
    /// = [`Segment::line_mass`]): the Fejér kernel where the mean is removed;
    /// with the line removed too, each side's amplitude
    /// (−1)^k sin φ / sin(π(f ∓ f_k)/f_s) ∓ c_k Q, c_k = Q(θ_k)/Σs².
    pub(super) fn line_kernel(self, k: usize, f: f64, resolved: bool) -> f64 {
        let fk = k as f64 * self.df_hz();
        let scale = self.samples as f64 * self.rate_hz;
        if self.detrend == Detrend::Mean {
            return self.oscillation(f, resolved) * (self.csc2(fk - f) + self.csc2(fk + f)) / scale;
        }
        let sign = if k.is_multiple_of(2) { 1.0 } else { -1.0 };
        let ck = self.ramp_q(fk) / self.ramp_norm2();
        let lobe = |g: f64| sign / (PI * g / self.rate_hz).sin();
        let (minus, plus) = (lobe(f - fk), lobe(f + fk));
        if resolved {
            let sp = (PI * f * self.duration_s()).sin();
            let q = self.ramp_q(f);
            ((minus * sp - ck * q).powi(2) + (plus * sp + ck * q).powi(2)) / scale
        } else {
            let (a, b) = self.ramp_parts(f);
            let side = |alpha: f64, beta: f64| (alpha * alpha + beta * beta) / 2.0;
            (side(minus - ck * a, -ck * b) + side(plus + ck * a, ck * b)) / scale
        }
    }
    /// ∫₀^{f_s/2} K_k: 1 where the mean is removed (line k ≥ 1 does not see
    /// it); 1 − Q(θ_k)²/(nΣs²) with the line (at 60 s, 0.70 for the first
    /// line, 0.92 for the second), by Parseval.
    pub(super) fn line_mass(self, k: usize) -> f64 {
        if self.detrend == Detrend::Mean {
            return 1.0;
        }
        let q = self.ramp_q(k as f64 * self.df_hz());
        1.0 - q * q / (self.samples as f64 * self.ramp_norm2())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spectral::transfer::Complex;

    /// (I − P)e_f for a complex exponential e_f(t) = e^{iθt}: what a
    /// segment's removal leaves of it, by brute force.
    fn removed(n: usize, theta: f64, detrend: Detrend) -> Vec<Complex<f64>> {
        let e: Vec<Complex<f64>> = (0..n)
            .map(|t| Complex::from_polar(1.0, theta * t as f64))
            .collect();
        let mean = e.iter().copied().sum::<Complex<f64>>() / n as f64;
        let c = (n as f64 - 1.0) / 2.0;
        let s2: f64 = (0..n).map(|t| (t as f64 - c).powi(2)).sum();
        let slope = e
            .iter()
            .enumerate()
            .map(|(t, v)| *v * (t as f64 - c))
            .sum::<Complex<f64>>()
            / s2;
        e.iter()
            .enumerate()
            .map(|(t, v)| match detrend {
                Detrend::Mean => *v - mean,
                Detrend::Line => *v - mean - slope * (t as f64 - c),
            })
            .collect()
    }

    /// Every kernel equals the quadratic form it stands for, evaluated on
    /// (I − P)e_f directly: the variance, the SDF at several lags and the
    /// periodogram's lines (both signs of f).
    #[test]
    fn the_kernels_are_the_quadratic_forms_of_the_removed_exponential() {
        for detrend in [Detrend::Mean, Detrend::Line] {
            for n in [200usize, 201] {
                let seg = Segment {
                    samples: n,
                    rate_hz: 100.0,
                    detrend,
                };
                for f in [0.003, 0.21, 0.5 + 0.173, 3.9, 27.0] {
                    let theta = 2.0 * PI * f / 100.0;
                    let r = removed(n, theta, detrend);
                    let variance = r.iter().map(|v| v.norm_sqr()).sum::<f64>() / n as f64;
                    let k = seg.removal_kernel(f, true);
                    assert!(
                        (k - variance).abs() < 1e-9 * variance.max(1e-6),
                        "{detrend:?} n {n} f {f}: variance {k} vs {variance}"
                    );
                    let ramp = seg.ramp_at(f, true);
                    for m in [1usize, 7, 60, 150] {
                        let d = (0..n - m)
                            .map(|t| (r[t + m] - r[t]).norm_sqr())
                            .sum::<f64>()
                            / (n - m) as f64;
                        let half = (0.5 * theta * m as f64).sin_cos();
                        let k = seg.sdf_kernel(m, half, ramp);
                        assert!(
                            (k - d).abs() < 1e-9 * d.max(1e-6),
                            "{detrend:?} n {n} f {f} lag {m}: {k} vs {d}"
                        );
                    }
                    for line in [1usize, 2, 5, 40] {
                        let dft = |x: &[Complex<f64>]| {
                            let wk = 2.0 * PI * line as f64 / n as f64;
                            x.iter()
                                .enumerate()
                                .map(|(t, v)| *v * Complex::from_polar(1.0, -wk * t as f64))
                                .sum::<Complex<f64>>()
                                .norm_sqr()
                        };
                        let conj: Vec<Complex<f64>> = r.iter().map(|v| v.conj()).collect();
                        let direct = (dft(&r) + dft(&conj)) / (n as f64 * 100.0);
                        let k = seg.line_kernel(line, f, true);
                        assert!(
                            (k - direct).abs() < 1e-8 * direct.max(1e-9),
                            "{detrend:?} n {n} f {f} line {line}: {k} vs {direct}"
                        );
                    }
                }
            }
        }
    }

    /// The line's mass by Parseval is the kernel's integral, and the
    /// averaged (unresolved) forms are the mean over the fast phase.
    #[test]
    fn the_line_kernels_integrate_to_their_mass_and_average_over_the_phase() {
        let seg = Segment {
            samples: 400,
            rate_hz: 100.0,
            detrend: Detrend::Line,
        };
        for k in [1usize, 2, 3, 10] {
            let steps = 200_000;
            let h = 50.0 / steps as f64;
            let integral: f64 = (0..steps)
                .map(|i| seg.line_kernel(k, (i as f64 + 0.5) * h, true) * h)
                .sum();
            assert!(
                (integral - seg.line_mass(k)).abs() < 1e-4,
                "line {k}: {integral} vs {}",
                seg.line_mass(k)
            );
        }
        assert!(
            (seg.line_mass(1) - 0.696).abs() < 0.01,
            "{}",
            seg.line_mass(1)
        );
        // Over one period of φ near 20 Hz, the exact kernels average to the
        // unresolved ones (S and the slow factors barely move over 1/T).
        let (f0, df) = (20.0, seg.df_hz());
        let steps = 2000;
        let mean = |g: &dyn Fn(f64) -> f64| {
            (0..steps)
                .map(|i| g(f0 + (i as f64 + 0.5) / steps as f64 * df))
                .sum::<f64>()
                / steps as f64
        };
        let exact = mean(&|f| seg.removal_kernel(f, true));
        let avg = mean(&|f| seg.removal_kernel(f, false));
        assert!((exact - avg).abs() < 1e-7, "{exact} vs {avg}");
        let exact = mean(&|f| seg.line_kernel(3, f, true));
        let avg = mean(&|f| seg.line_kernel(3, f, false));
        assert!((exact / avg - 1.0).abs() < 1e-3, "{exact} vs {avg}");
    }
}
