//! The exact expected periodogram of a tapered, line-removed trial, for the
//! debiased Whittle likelihood (spec §13; Sykulski et al. 2019).
//!
//! The periodogram of §11 is I_k = 2|a_kᵀ P x|²/(f_s Σw²), a_k[t] = w_t e^(−2πikt/n),
//! P the projection that removes a least-squares line. For a stationary x
//! with one-sided spectrum S its expectation is a linear functional of S,
//!
//!   Ē_k = 1/(f_s Σw²) ∫₀^{f_s/2} S(f) (h₊(f)² + h₋(f)²) df,
//!   h±(f) = R_w(k/n ∓ ν) − c_k D(ν) ± a_k D′(ν),   ν = f/f_s,
//!
//! with R_w the (real, centred) transform of the Tukey window, D the
//! Dirichlet kernel of the constant, D′ its slope (the ramp's transform),
//! c_k = R_w(k/n)/n and a_k = Σ_u w_u u sin(2πku/n) / (2π Σu²). (P a_k is
//! real up to a common phase because the window is symmetric.) The kernel
//! vanishes to fourth order at f = 0, as it must after a line is removed.
//!
//! Ē_k differs from S(f_k) only on the lowest lines (at 60 s: −49 % at 1/T,
//! −6 % at 2/T, < 0.3 % from the 30th line), so the kernels are integrated
//! only for the lines below [`EXACT_BELOW_HZ`] (at least [`MIN_EXACT_LINES`],
//! at most [`MAX_EXACT_LINES`]): composite Gauss–Legendre on panels of a
//! half line spacing up to [`KERNEL_REACH_HZ`] above the highest of them,
//! geometric panels below the first; weights precomputed once per trial,
//! so one evaluation costs S at those nodes and a few dot products. Above,
//! Ē_k = S(f_k). The tests check this against the exact time-domain
//! expectation a_kᴴPΣPa_k and against simulated periodograms.

use super::periodogram::{TAPER_SHARE_PER_END, tukey_window};
use crate::measures::LabFilter;
use crate::model::{Body, ControlParams};
use crate::spectral::{Complex, SampledSpectrum, SpectrumError};
use std::cell::RefCell;
use std::f64::consts::PI;

/// Lines below this frequency get their exact expectation, Hz.
pub const EXACT_BELOW_HZ: f64 = 0.5;
/// Fewest lines that get their exact expectation (a 20-s trial's first 0.8 Hz).
pub const MIN_EXACT_LINES: usize = 16;
/// Most lines that get their exact expectation (a 600-s trial's first 0.1 Hz:
/// the kernel's leakage there is already below 1e-3 of S).
pub const MAX_EXACT_LINES: usize = 64;
/// How far above the highest exact line the kernels are integrated, Hz:
/// beyond it their mass times S is below 1e-5 of Ē (tested).
pub const KERNEL_REACH_HZ: f64 = 1.0;

/// 4-point Gauss–Legendre nodes on (0, 1) and weights (summing to 1).
const GAUSS_4_UNIT: [(f64, f64); 4] = [
    (0.069_431_844_202_973_7, 0.173_927_422_568_726_9),
    (0.330_009_478_207_571_9, 0.326_072_577_431_273_1),
    (0.669_990_521_792_428_1, 0.326_072_577_431_273_1),
    (0.930_568_155_797_026_3, 0.173_927_422_568_726_9),
];

/// Σ_{e<m} e^(iθe), by its closed form away from θ ≡ 0 and its Taylor
/// series near it (where the closed form cancels).
fn geometric(theta: f64, m: usize) -> Complex<f64> {
    let mf = m as f64;
    let wrapped = theta - 2.0 * PI * (theta / (2.0 * PI)).round();
    if wrapped.abs() * mf < 1e-3 {
        let s1 = mf * (mf - 1.0) / 2.0;
        let s2 = (mf - 1.0) * mf * (2.0 * mf - 1.0) / 6.0;
        return Complex::new(mf - wrapped * wrapped * s2 / 2.0, wrapped * s1);
    }
    let one = Complex::new(1.0, 0.0);
    (one - Complex::from_polar(1.0, theta * mf)) / (one - Complex::from_polar(1.0, theta))
}

/// The transforms of one record length's taper and line removal.
#[derive(Debug, Clone, Copy)]
struct TaperTransforms {
    n: usize,
    /// Samples in each cosine end of the Tukey window.
    m: usize,
}

impl TaperTransforms {
    fn new(n: usize) -> Self {
        TaperTransforms {
            n,
            m: ((TAPER_SHARE_PER_END * n as f64).round() as usize).max(1),
        }
    }

    fn centre(&self) -> f64 {
        (self.n as f64 - 1.0) / 2.0
    }

    /// D(ν) = Σ_u cos(2πνu) = sin(πnν)/sin(πν), u = t − t̄.
    fn dirichlet(&self, nu: f64) -> f64 {
        let n = self.n as f64;
        if (n * nu).abs() < 1e-4 {
            return n * (1.0 - (PI * nu).powi(2) * (n * n - 1.0) / 6.0);
        }
        (PI * n * nu).sin() / (PI * nu).sin()
    }

    /// D′(ν) = −2π Σ_u u sin(2πνu).
    fn dirichlet_slope(&self, nu: f64) -> f64 {
        let n = self.n as f64;
        if (n * nu).abs() < 1e-3 {
            return -PI * PI * nu * n * (n * n - 1.0) / 3.0;
        }
        let (s, c) = (PI * nu).sin_cos();
        let (sn, cn) = (PI * n * nu).sin_cos();
        PI * (n * cn * s - sn * c) / (s * s)
    }

    /// R_w(ν) = Σ_u w_u cos(2πνu): the whole record's Dirichlet kernel less
    /// the two cosine ends' deficits 1 − w (each a sum of three geometric series).
    fn window(&self, nu: f64) -> f64 {
        let m = self.m;
        let theta = -2.0 * PI * nu;
        let half_step = PI / (2.0 * m as f64);
        let deficit = geometric(theta, m) * 0.5
            + Complex::from_polar(0.25, half_step) * geometric(theta + 2.0 * half_step, m)
            + Complex::from_polar(0.25, -half_step) * geometric(theta - 2.0 * half_step, m);
        let deficit = Complex::from_polar(1.0, 2.0 * PI * nu * self.centre()) * deficit;
        self.dirichlet(nu) - 2.0 * deficit.re
    }
}

/// How finely the kernels are integrated: the default, or finer for the
/// tests that check it.
#[derive(Debug, Clone, Copy)]
struct Resolution {
    /// Panels per half line spacing.
    refine: usize,
    reach_hz: f64,
    max_exact: usize,
}

impl Default for Resolution {
    fn default() -> Self {
        Resolution {
            refine: 1,
            reach_hz: KERNEL_REACH_HZ,
            max_exact: MAX_EXACT_LINES,
        }
    }
}

/// The expected periodogram Ē_k of one trial's lines k = `first..first+len`
/// at K_N = 1 (Ē scales as K_N², like S).
#[derive(Debug, Clone)]
pub struct DebiasedLines {
    /// How many of the leading lines take their kernel rows.
    exact: usize,
    /// S at the quadrature nodes.
    nodes: SampledSpectrum,
    /// Row-major: `exact` rows of weights over the nodes.
    rows: Vec<f64>,
    /// S at the lines above the exact ones.
    plain: SampledSpectrum,
    scratch: RefCell<Vec<f64>>,
}

/// How many of the lines `first..first+count` of a `duration_s` record take
/// their exact expectation.
pub fn exact_line_count(first: usize, count: usize, duration_s: f64) -> usize {
    exact_lines_up_to(first, count, duration_s, MAX_EXACT_LINES)
}

fn exact_lines_up_to(first: usize, count: usize, duration_s: f64, max_exact: usize) -> usize {
    let below = (EXACT_BELOW_HZ * duration_s).floor() as usize;
    let last_exact = below.clamp(MIN_EXACT_LINES, max_exact);
    (last_exact + 1).saturating_sub(first).min(count)
}

impl DebiasedLines {
    /// Prepares lines `first..first+count` of an `n`-sample trial at
    /// `rate_hz` for `body`, through the lab's `filter` if there is one.
    pub fn new(
        n: usize,
        rate_hz: f64,
        first: usize,
        count: usize,
        body: &Body,
        noise_tau_s: f64,
        filter: Option<LabFilter>,
    ) -> Result<Self, SpectrumError> {
        Self::with_resolution(
            n,
            rate_hz,
            (first, count),
            body,
            noise_tau_s,
            filter,
            Resolution::default(),
        )
    }

    /// As [`DebiasedLines::new`], from this thread's last prepared lines
    /// when they were prepared for the same trial shape, body and filter:
    /// the kernels' weights depend on nothing else, and a batch's trials of
    /// one length would otherwise integrate them again for every file. The
    /// same weights, so the same likelihood to the bit.
    pub fn prepared(
        n: usize,
        rate_hz: f64,
        (first, count): (usize, usize),
        body: &Body,
        noise_tau_s: f64,
        filter: Option<LabFilter>,
    ) -> Result<Self, SpectrumError> {
        thread_local! {
            static PREPARED: crate::spectral::Kept<DebiasedLines> = const { RefCell::new(Vec::new()) };
        }
        let key = format!("{n}|{rate_hz:?}|{first}|{count}|{body:?}|{noise_tau_s:?}|{filter:?}");
        crate::spectral::kept_or_made(&PREPARED, key, || {
            Self::new(n, rate_hz, first, count, body, noise_tau_s, filter)
        })
    }

    fn with_resolution(
        n: usize,
        rate_hz: f64,
        (first, count): (usize, usize),
        body: &Body,
        noise_tau_s: f64,
        filter: Option<LabFilter>,
        res: Resolution,
    ) -> Result<Self, SpectrumError> {
        let step_s = 1.0 / rate_hz;
        let duration_s = n as f64 * step_s;
        let first = first.max(1);
        let exact = exact_lines_up_to(first, count, duration_s, res.max_exact);
        let gain = |f: f64| filter.map_or(1.0, |lf| lf.power_gain(f));
        let spectrum = |freqs: &[f64]| -> Result<SampledSpectrum, SpectrumError> {
            Ok(SampledSpectrum::new(freqs, body, noise_tau_s, step_s, 2)?.filtered(gain))
        };
        let plain_freqs: Vec<f64> = (first + exact..first + count)
            .map(|k| k as f64 / duration_s)
            .collect();
        let plain = spectrum(&plain_freqs)?;
        let (node_freqs, rows) = if exact > 0 {
            kernel_rows(n, rate_hz, first..first + exact, res)
        } else {
            (Vec::new(), Vec::new())
        };
        // Far below the alias frequencies, each alias is its asymptote (the
        // sampled spectrum's exact tail): no explicit alias terms needed.
        let nodes = SampledSpectrum::new(&node_freqs, body, noise_tau_s, step_s, 0)?.filtered(gain);
        Ok(DebiasedLines {
            exact,
            scratch: RefCell::new(vec![0.0; nodes.len()]),
            nodes,
            rows,
            plain,
        })
    }

    /// Number of lines.
    pub fn len(&self) -> usize {
        self.exact + self.plain.len()
    }

    /// True when there are no lines.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Lines that take their exact expectation (the rest take S(f_k)).
    pub fn exact_lines(&self) -> usize {
        self.exact
    }

    /// Frequencies at which one evaluation computes S (its cost).
    pub fn frequencies(&self) -> usize {
        self.nodes.len() + self.plain.len()
    }

    /// Ē_k at K_N = 1 for `p`, mm²/Hz, into `out` (one value per line).
    pub fn unit_noise_into(&self, p: &ControlParams, out: &mut [f64]) {
        let (low, high) = out.split_at_mut(self.exact.min(out.len()));
        self.plain.unit_noise_into(p, high);
        if self.exact == 0 {
            return;
        }
        let mut s = self.scratch.borrow_mut();
        self.nodes.unit_noise_into(p, &mut s);
        for (slot, row) in low.iter_mut().zip(self.rows.chunks_exact(s.len())) {
            *slot = dot(row, &s);
        }
    }

    /// Ē_k for `p` (K_N included), mm²/Hz.
    pub fn evaluate(&self, p: &ControlParams) -> Vec<f64> {
        let mut out = vec![0.0; self.len()];
        self.unit_noise_into(p, &mut out);
        let k2 = p.kn * p.kn;
        out.iter_mut().for_each(|v| *v *= k2);
        out
    }
}

/// Σ aᵢbᵢ in four running sums, so the compiler can keep them in one
/// vector register (a single running sum must add in order, one at a time).
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let (a4, b4) = (a.chunks_exact(4), b.chunks_exact(4));
    let tail: f64 = a4
        .remainder()
        .iter()
        .zip(b4.remainder())
        .map(|(x, y)| x * y)
        .sum();
    let mut acc = [0.0f64; 4];
    for (x, y) in a4.zip(b4) {
        for ((sum, x), y) in acc.iter_mut().zip(x).zip(y) {
            *sum += x * y;
        }
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

/// One quadrature node.
struct Node {
    freq_hz: f64,
    weight_hz: f64,
    /// (panel, Gauss point) on the uniform grid, whose κ ± ν fall on R_w's lattice.
    lattice: Option<(i64, usize)>,
}

/// The quadrature nodes (Hz) and, per line in `lines`, the weights of
/// ∫ S(f) (h₊² + h₋²)/(f_s Σw²) df over them.
fn kernel_rows(
    n: usize,
    rate_hz: f64,
    lines: std::ops::Range<usize>,
    res: Resolution,
) -> (Vec<f64>, Vec<f64>) {
    let taper = TaperTransforms::new(n);
    let nyquist = rate_hz / 2.0;
    // Uniform panels of width Δ = f_s/N, N = 2n·refine (half a line spacing).
    let big_n = (2 * n * res.refine) as f64;
    let panel_hz = rate_hz / big_n;
    let top_hz = ((lines.end - 1) as f64 * rate_hz / n as f64 + res.reach_hz).min(nyquist);
    let panels = ((top_hz / panel_hz).floor() as usize).max(1);
    // Below the first panel: geometric panels, where S varies on the scale of f.
    let mut low_edges = vec![0.0];
    let mut e = (1e-4f64).min(panel_hz / 4.0);
    while e < panel_hz / 1.4 {
        low_edges.push(e);
        e *= 1.5;
    }
    low_edges.push(panel_hz);
    let mut nodes: Vec<Node> = Vec::new();
    for w in low_edges.windows(2) {
        for (x, wt) in GAUSS_4_UNIT {
            nodes.push(Node {
                freq_hz: w[0] + x * (w[1] - w[0]),
                weight_hz: wt * (w[1] - w[0]),
                lattice: None,
            });
        }
    }
    for p in 1..panels {
        for (i, (x, wt)) in GAUSS_4_UNIT.into_iter().enumerate() {
            nodes.push(Node {
                freq_hz: (p as f64 + x) * panel_hz,
                weight_hz: wt * panel_hz,
                lattice: Some((p as i64, i)),
            });
        }
    }
    // R_w on the lattice (q + x_i)/N: κ ± ν of every uniform node and line falls on it.
    let lattice_len = (2 * res.refine * lines.end + panels + 2) as i64;
    let table: Vec<[f64; 4]> = (0..lattice_len)
        .map(|q| {
            let mut row = [0.0; 4];
            for (i, (x, _)) in GAUSS_4_UNIT.into_iter().enumerate() {
                row[i] = taper.window((q as f64 + x) / big_n);
            }
            row
        })
        .collect();
    // R_w is even: a negative lattice point q + x_i is −((−q−1) + x_{3−i}).
    let lattice = |q: i64, i: usize| -> f64 {
        if q >= 0 {
            table[q as usize][i]
        } else {
            table[(-q - 1) as usize][3 - i]
        }
    };
    let sum_w2: f64 = tukey_window(n, TAPER_SHARE_PER_END)
        .iter()
        .map(|w| w * w)
        .sum();
    let slopes = ramp_coefficients(n, lines.clone());
    let sxx = n as f64 * ((n * n) as f64 - 1.0) / 12.0;
    let norm = 1.0 / (rate_hz * sum_w2);
    let mut rows = Vec::with_capacity(lines.len() * nodes.len());
    for (k, a1) in lines.zip(slopes) {
        let kappa = k as f64 / n as f64;
        let c_k = taper.window(kappa) / n as f64;
        let a_k = a1 / (2.0 * PI * sxx);
        let big_k = (2 * res.refine * k) as i64;
        for node in &nodes {
            let nu = node.freq_hz / rate_hz;
            let (r_minus, r_plus) = match node.lattice {
                // κ − ν = ((K − p − 1) + x_{3−i})/N, κ + ν = (K + p + x_i)/N.
                Some((p, i)) => (lattice(big_k - p - 1, 3 - i), lattice(big_k + p, i)),
                None => (taper.window(kappa - nu), taper.window(kappa + nu)),
            };
            let (d, slope) = (taper.dirichlet(nu), taper.dirichlet_slope(nu));
            let h_plus = r_minus - c_k * d + a_k * slope;
            let h_minus = r_plus - c_k * d - a_k * slope;
            rows.push(node.weight_hz * norm * (h_plus * h_plus + h_minus * h_minus));
        }
    }
    (nodes.into_iter().map(|n| n.freq_hz).collect(), rows)
}

/// A₁(k) = Σ_u w_u u sin(2πku/n), u = t − t̄, for each line (by rotation).
fn ramp_coefficients(n: usize, lines: std::ops::Range<usize>) -> Vec<f64> {
    let w = tukey_window(n, TAPER_SHARE_PER_END);
    let centre = (n as f64 - 1.0) / 2.0;
    lines
        .map(|k| {
            let step = Complex::from_polar(1.0, 2.0 * PI * k as f64 / n as f64);
            let mut z = Complex::from_polar(1.0, -2.0 * PI * k as f64 * centre / n as f64);
            let mut sum = 0.0;
            for (t, wt) in w.iter().enumerate() {
                if t % 256 == 0 {
                    z = Complex::from_polar(
                        1.0,
                        2.0 * PI * k as f64 * (t as f64 - centre) / n as f64,
                    );
                }
                sum += wt * (t as f64 - centre) * z.im;
                z *= step;
            }
            sum
        })
        .collect()
}

#[cfg(test)]
mod tests {
    #[test]
    fn four_running_sums_give_the_dot_product() {
        for n in 0..11 {
            let a: Vec<f64> = (0..n).map(|i| 1.0 + i as f64).collect();
            let b: Vec<f64> = (0..n).map(|i| 0.5 - i as f64).collect();
            let direct: f64 = a.iter().zip(&b).map(|(x, y)| x * y).sum();
            assert_eq!(super::dot(&a, &b), direct, "n = {n}");
        }
    }

    use super::super::periodogram::tapered_periodogram;
    use super::*;
    use crate::model::NOISE_TAU_S;

    const RATE: f64 = 100.0;

    fn body() -> Body {
        Body::default()
    }

    fn tau() -> f64 {
        NOISE_TAU_S
    }

    /// Kept lines are the lines: the same Ē to the bit for the same trial
    /// shape, and other lines for another length or filter.
    #[test]
    fn prepared_lines_are_the_new_ones() {
        let p = ControlParams::center_normal();
        let lines = |n: usize, filter: Option<LabFilter>| {
            let kept = DebiasedLines::prepared(n, RATE, (1, 300), &body(), tau(), filter).unwrap();
            let again = DebiasedLines::prepared(n, RATE, (1, 300), &body(), tau(), filter).unwrap();
            let fresh = DebiasedLines::new(n, RATE, 1, 300, &body(), tau(), filter).unwrap();
            let e = fresh.evaluate(&p);
            assert_eq!(kept.evaluate(&p), e);
            assert_eq!(again.evaluate(&p), e);
            e
        };
        let filter = LabFilter {
            lowpass_hz: 10.0,
            order: 4,
            form: Default::default(),
            source: crate::measures::LabFilterSource::Declared,
        };
        let a = lines(6000, None);
        assert_ne!(lines(5000, None), a);
        assert_ne!(lines(6000, Some(filter)), a);
        assert_eq!(lines(6000, None), a);
    }

    /// The integral gain real trials give (spec §13: 1.8–7.5 on the BDS files).
    fn real_like() -> ControlParams {
        ControlParams {
            ki: 4.0,
            ..ControlParams::center_normal()
        }
    }

    #[test]
    fn window_transform_matches_its_sum() {
        for n in [200usize, 1001, 6000] {
            let taper = TaperTransforms::new(n);
            let w = tukey_window(n, TAPER_SHARE_PER_END);
            let c = taper.centre();
            for nu in [
                0.0,
                1e-7,
                0.3 / n as f64,
                1.0 / n as f64,
                0.0123,
                0.2,
                0.4999,
            ] {
                let direct: f64 = w
                    .iter()
                    .enumerate()
                    .map(|(t, wt)| wt * (2.0 * PI * nu * (t as f64 - c)).cos())
                    .sum();
                let closed = taper.window(nu);
                assert!(
                    (closed - direct).abs() < 1e-9 * n as f64,
                    "n {n} ν {nu}: {closed} vs {direct}"
                );
                let slope: f64 = -2.0
                    * PI
                    * (0..n)
                        .map(|t| (t as f64 - c) * (2.0 * PI * nu * (t as f64 - c)).sin())
                        .sum::<f64>();
                let closed_slope = taper.dirichlet_slope(nu);
                assert!(
                    (closed_slope - slope).abs() < 1e-7 * (n * n) as f64,
                    "n {n} ν {nu}: D′ {closed_slope} vs {slope}"
                );
            }
        }
    }

    /// c(τ) = ∫₀^{f_s/2} S(f) cos(2πfτ/f_s) df by the midpoint rule on
    /// `lines` lines over f_s (the grid's period lines/f_s must exceed the
    /// correlation time, which the 100-s noise filter makes long).
    fn autocovariance(p: &ControlParams, lines: usize, lags: usize) -> Vec<f64> {
        let df = RATE / lines as f64;
        let freqs: Vec<f64> = (0..lines / 2).map(|j| (j as f64 + 0.5) * df).collect();
        let s = SampledSpectrum::new(&freqs, &body(), tau(), 1.0 / RATE, 2)
            .unwrap()
            .evaluate(p);
        (0..lags)
            .map(|lag| {
                freqs
                    .iter()
                    .zip(&s)
                    .map(|(f, s)| s * (2.0 * PI * f * lag as f64 / RATE).cos() * df)
                    .sum()
            })
            .collect()
    }

    /// The exact expectation 2/(f_s Σw²)·bᴴΣb, b = P a_k, from c(τ).
    fn time_domain_expectation(c: &[f64], n: usize, k: usize) -> f64 {
        let w = tukey_window(n, TAPER_SHARE_PER_END);
        let mut b: Vec<Complex<f64>> = w
            .iter()
            .enumerate()
            .map(|(t, wt)| Complex::from_polar(*wt, -2.0 * PI * (k * t) as f64 / n as f64))
            .collect();
        // Remove the projections on the orthonormal constant and ramp.
        let centre = (n as f64 - 1.0) / 2.0;
        let ramp_norm = (n as f64 * ((n * n) as f64 - 1.0) / 12.0).sqrt();
        let basis: [Vec<f64>; 2] = [
            vec![1.0 / (n as f64).sqrt(); n],
            (0..n).map(|t| (t as f64 - centre) / ramp_norm).collect(),
        ];
        for q in &basis {
            let proj: Complex<f64> = b.iter().zip(q).map(|(b, q)| b * q).sum();
            b.iter_mut().zip(q).for_each(|(b, q)| *b -= proj * q);
        }
        // Σ_τ c(τ) ρ_b(τ), ρ_b(τ) = Σ_t b_t conj(b_{t+τ}).
        let mut total = 0.0;
        for tau in 0..n {
            let rho: Complex<f64> = (0..n - tau).map(|t| b[t] * b[t + tau].conj()).sum();
            let weight = if tau == 0 { 1.0 } else { 2.0 };
            total += weight * c[tau] * rho.re;
        }
        let sum_w2: f64 = w.iter().map(|v| v * v).sum();
        2.0 * total / (RATE * sum_w2)
    }

    #[test]
    fn quadrature_matches_the_time_domain_expectation() {
        // 20 s: n = 2000, the time-domain sum is O(n²) per line.
        let n = 2000;
        let p = real_like();
        let fine = autocovariance(&p, 1 << 15, n);
        let finer = autocovariance(&p, 1 << 16, n);
        let lines = DebiasedLines::new(n, RATE, 1, 40, &body(), tau(), None).unwrap();
        let e = lines.evaluate(&p);
        for k in [1usize, 2, 3, 5, 10, 16] {
            let a = time_domain_expectation(&fine, n, k);
            let b = time_domain_expectation(&finer, n, k);
            // The autocovariance grid's truncation: 2^15 lines are within 1e-3 of 2^16.
            assert!((a / b - 1.0).abs() < 1e-3, "k {k}: grid {a} vs {b}");
            assert!(
                (e[k - 1] / b - 1.0).abs() < 2e-3,
                "k {k}: quadrature {} vs time domain {b}",
                e[k - 1]
            );
        }
    }

    #[test]
    fn finer_panels_and_longer_reach_change_nothing() {
        let p = real_like();
        let n = 6000;
        let base = DebiasedLines::new(n, RATE, 1, 60, &body(), tau(), None).unwrap();
        let fine = DebiasedLines::with_resolution(
            n,
            RATE,
            (1, 60),
            &body(),
            tau(),
            None,
            Resolution {
                refine: 3,
                reach_hz: 4.0,
                max_exact: MAX_EXACT_LINES,
            },
        )
        .unwrap();
        let (a, b) = (base.evaluate(&p), fine.evaluate(&p));
        for k in 0..base.exact_lines() {
            assert!(
                (a[k] / b[k] - 1.0).abs() < 1e-4,
                "line {}: {} vs {}",
                k + 1,
                a[k],
                b[k]
            );
        }
    }

    #[test]
    fn lowest_lines_differ_from_s_and_higher_ones_tend_to_it() {
        // Center-normal at 60 s (spec §13: S(1/T) = 145, Ē = 73.9 mm²/Hz; at 2/T 63.9 and 60.1).
        let p = ControlParams::center_normal();
        let n = 6000;
        let all_exact = DebiasedLines::with_resolution(
            n,
            RATE,
            (1, 120),
            &body(),
            tau(),
            None,
            Resolution {
                max_exact: 120,
                ..Resolution::default()
            },
        )
        .unwrap();
        let e = all_exact.evaluate(&p);
        let freqs: Vec<f64> = (1..=120).map(|k| k as f64 / 60.0).collect();
        let s = SampledSpectrum::new(&freqs, &body(), tau(), 0.01, 2)
            .unwrap()
            .evaluate(&p);
        eprintln!(
            "Ē₁ {:.1} S₁ {:.1}  Ē₂ {:.1} S₂ {:.1}",
            e[0], s[0], e[1], s[1]
        );
        assert!(
            (e[0] / s[0] - 73.9 / 145.0).abs() < 0.03,
            "{} vs {}",
            e[0],
            s[0]
        );
        assert!(
            (e[1] / s[1] - 60.1 / 63.9).abs() < 0.03,
            "{} vs {}",
            e[1],
            s[1]
        );
        // From the default's first plain line (0.5 Hz at 60 s) S is within 0.5 %.
        let first_plain = exact_line_count(1, 120, 60.0);
        for k in first_plain..120 {
            assert!(
                (e[k] / s[k] - 1.0).abs() < 5e-3,
                "line {}: Ē/S = {}",
                k + 1,
                e[k] / s[k]
            );
        }
    }

    #[test]
    fn kn_scales_exactly_and_the_filter_multiplies() {
        let p = real_like();
        let lines = DebiasedLines::new(6000, RATE, 1, 300, &body(), tau(), None).unwrap();
        let a = lines.evaluate(&p);
        let b = lines.evaluate(&ControlParams {
            kn: 3.0 * p.kn,
            ..p
        });
        assert!(a.iter().zip(&b).all(|(a, b)| (b / a - 9.0).abs() < 1e-12));
        let filter = LabFilter::declared(2.0, 4, Default::default()).unwrap();
        let filtered =
            DebiasedLines::new(6000, RATE, 1, 300, &body(), tau(), Some(filter)).unwrap();
        let f = filtered.evaluate(&p);
        // Above the exact lines the filter is the gain at the line.
        let k = 240; // 4 Hz
        assert!((f[k - 1] / a[k - 1] - filter.power_gain(k as f64 / 60.0)).abs() < 1e-12);
        // On the lowest lines the 2-Hz filter hardly matters.
        assert!((f[0] / a[0] - 1.0).abs() < 1e-3);
    }

    /// A stationary Gaussian record with spectrum S: a circular process
    /// synthesised from independent Fourier coefficients (exact for S).
    fn synthesised_record(s_at: &[f64], len: usize, seed: u64) -> Vec<f64> {
        let z = crate::model::NoiseSequence::generate(seed, len).values;
        let mut planner = realfft::RealFftPlanner::<f64>::new();
        let fft = planner.plan_fft_inverse(len);
        let mut spec = fft.make_input_vec();
        let mut out = fft.make_output_vec();
        spec.iter_mut().for_each(|c| *c = Complex::new(0.0, 0.0));
        // x_t = 2 Re Σ_j X_j e^(2πijt/N): a line's variance 4·sd² = S(f_j) Δf.
        let df = RATE / len as f64;
        for (j, slot) in spec.iter_mut().enumerate().skip(1).take(len / 2 - 1) {
            let sd = (s_at[j - 1] * df / 4.0).sqrt();
            *slot = Complex::new(z[2 * j] * sd, z[2 * j + 1] * sd);
        }
        let _ = fft.process(&mut spec, &mut out);
        out
    }

    #[test]
    fn expectation_is_the_mean_of_simulated_periodograms() {
        let p = ControlParams::center_normal();
        let (n, record) = (6000usize, 1usize << 19);
        let freqs: Vec<f64> = (1..record / 2)
            .map(|j| j as f64 * RATE / record as f64)
            .collect();
        let s = SampledSpectrum::new(&freqs, &body(), tau(), 0.01, 2)
            .unwrap()
            .evaluate(&p);
        let mut sums = [0.0; 3];
        let mut squares = [0.0; 3];
        let mut trials = 0.0;
        for seed in 0..3 {
            let x = synthesised_record(&s, record, seed);
            for piece in x.chunks_exact(n).take(80) {
                let pg = tapered_periodogram(piece, RATE, [0.0, 0.06]);
                for k in 0..3 {
                    sums[k] += pg.power_mm2_per_hz[k];
                    squares[k] += pg.power_mm2_per_hz[k].powi(2);
                }
                trials += 1.0;
            }
        }
        let e = DebiasedLines::new(n, RATE, 1, 3, &body(), tau(), None)
            .unwrap()
            .evaluate(&p);
        let plain = SampledSpectrum::new(&[1.0 / 60.0], &body(), tau(), 0.01, 2)
            .unwrap()
            .evaluate(&p)[0];
        for k in 0..3 {
            let mean = sums[k] / trials;
            let se = ((squares[k] / trials - mean * mean) / trials).sqrt();
            eprintln!(
                "line {}: mean of {trials} periodograms {mean:.1} ± {se:.1}, Ē {:.1}",
                k + 1,
                e[k]
            );
            assert!(
                (mean - e[k]).abs() < 3.0 * se,
                "line {}: mean {mean} ± {se}, Ē {}",
                k + 1,
                e[k]
            );
            if k == 0 {
                // S(1/T) itself is far outside.
                assert!(
                    (mean - plain).abs() > 5.0 * se,
                    "S(1/T) {plain} vs {mean} ± {se}"
                );
            }
        }
    }
}
