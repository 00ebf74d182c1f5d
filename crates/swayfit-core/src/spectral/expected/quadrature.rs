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

/// One segment length: n samples at f_s.
#[derive(Debug, Clone, Copy)]
pub(super) struct Segment {
    pub(super) samples: usize,
    pub(super) rate_hz: f64,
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
    /// 1 − F_n(f): what the segment's mean removal leaves of the power at f.
    pub(super) fn mean_removal_kernel(self, f: f64, resolved: bool) -> f64 {
        let n = self.samples as f64;
        1.0 - self.oscillation(f, resolved) * self.csc2(f) / (n * n)
    }
    /// K_k(f), the Fejér kernel of line k (∫₀^{f_s/2} K_k = 1).
    pub(super) fn line_kernel(self, k: usize, f: f64, resolved: bool) -> f64 {
        let fk = k as f64 * self.df_hz();
        self.oscillation(f, resolved) * (self.csc2(fk - f) + self.csc2(fk + f))
            / (self.samples as f64 * self.rate_hz)
    }
}
