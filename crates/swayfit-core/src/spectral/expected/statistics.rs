//! Expectations of nonlinear functionals: second-order bias, the
//! saddlepoint of P50/P95 and the expected extreme (MAXD).

use super::*;

/// Entries (lines) whose own distribution enters P(P_q ≤ f_i) for a crossing
/// at one of them: the first lines of a short segment carry most of its
/// power, and a Gamma with their mean and variance has too little mass near
/// zero (it put E[P50] of a 60-s segment 12–23 % high).
pub(super) const SADDLEPOINT_LINES: usize = 16;

/// P((1 − q)·C_i ≥ q·R_i) with the first [`SADDLEPOINT_LINES`] lines each
/// Gamma(ν, mean/ν) (ν spectra averaged) and the rest one moment-matched
/// Gamma, by the Lugannani–Rice saddlepoint formula on Y = (1 − q)C − qR.
pub(super) fn saddlepoint_below(
    first: &[(f64, f64, f64)],
    (rest, rest_var): (f64, f64),
    averaged: f64,
    i: usize,
    q: f64,
) -> f64 {
    // Terms (shape k, scale b) of Y's cumulant generating function
    // K(s) = −Σ k ln(1 − b s).
    let mut terms: Vec<(f64, f64)> = first
        .iter()
        .enumerate()
        .filter(|(_, m)| m.1 > 0.0)
        .map(|(j, m)| {
            let c = if j <= i { 1.0 - q } else { -q };
            (averaged, c * m.1 / averaged)
        })
        .collect();
    if rest > 0.0 && rest_var > 0.0 {
        terms.push((rest * rest / rest_var, -q * rest_var / rest));
    }
    let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
    for &(_, b) in &terms {
        if b > 0.0 {
            hi = hi.min(1.0 / b);
        } else if b < 0.0 {
            lo = lo.max(1.0 / b);
        }
    }
    if hi.is_infinite() {
        return 0.0; // no line on the cumulative side
    }
    if lo.is_infinite() {
        return 1.0;
    }
    let derivatives = |s: f64| {
        terms.iter().fold((0.0, 0.0), |(d1, d2), (k, b)| {
            let r = 1.0 / (1.0 - b * s);
            (d1 + k * b * r, d2 + k * b * b * r * r)
        })
    };
    // K' rises on (lo, hi) from −∞ to +∞: Newton for K'(ŝ) = 0, kept
    // inside a bracket that bisection narrows when a step leaves it.
    let (mut a, mut z) = (lo, hi);
    let mut sh = 0.0;
    for _ in 0..100 {
        let (d1, d2) = derivatives(sh);
        if d1 > 0.0 {
            z = sh;
        } else {
            a = sh;
        }
        let newton = sh - d1 / d2;
        let next = if newton > a && newton < z {
            newton
        } else {
            0.5 * (a + z)
        };
        if (next - sh).abs() <= 1e-12 * (1.0 + sh.abs()) {
            sh = next;
            break;
        }
        sh = next;
    }
    let k0: f64 = terms.iter().map(|(k, b)| -k * (1.0 - b * sh).ln()).sum();
    let k2: f64 = terms
        .iter()
        .map(|(k, b)| k * b * b / (1.0 - b * sh).powi(2))
        .sum();
    let normal_cdf = |x: f64| 0.5 * statrs::function::erf::erfc(-x / std::f64::consts::SQRT_2);
    let w = sh.signum() * (-2.0 * k0).max(0.0).sqrt();
    let u = sh * k2.sqrt();
    if w.abs() < 1e-6 || u.abs() < 1e-12 {
        // At the mean: ½ less the skewness term.
        let (c2, c3) = terms.iter().fold((0.0, 0.0), |(c2, c3), (k, b)| {
            (c2 + k * b * b, c3 + 2.0 * k * b * b * b)
        });
        return (0.5 - c3 / (6.0 * (2.0 * PI).sqrt() * f64::powf(c2, 1.5))).clamp(0.0, 1.0);
    }
    let density = (-0.5 * w * w).exp() / (2.0 * PI).sqrt();
    (1.0 - normal_cdf(w) + density * (1.0 / u - 1.0 / w)).clamp(0.0, 1.0)
}

/// E[g(X)] ≈ g(µ) + ½ Σ ∂²g/∂x_i∂x_j C_ij for a random vector with mean µ and
/// covariance C: the second-order bias a nonlinear measure of a noisy
/// segment has (the Hessian by central differences).
pub(super) fn second_order_mean<const N: usize>(
    g: impl Fn([f64; N]) -> f64,
    mean: [f64; N],
    cov: [[f64; N]; N],
) -> f64 {
    let g0 = g(mean);
    let h: [f64; N] = mean.map(|m| 1e-3 * m.abs().max(1e-300));
    let at = |di: usize, si: f64, dj: usize, sj: f64| {
        let mut x = mean;
        x[di] += si * h[di];
        x[dj] += sj * h[dj];
        g(x)
    };
    let mut correction = 0.0;
    for i in 0..N {
        for j in 0..N {
            let d2 = if i == j {
                (at(i, 1.0, i, 0.0) - 2.0 * g0 + at(i, -1.0, i, 0.0)) / (h[i] * h[i])
            } else {
                (at(i, 1.0, j, 1.0) - at(i, 1.0, j, -1.0) - at(i, -1.0, j, 1.0)
                    + at(i, -1.0, j, -1.0))
                    / (4.0 * h[i] * h[j])
            };
            correction += 0.5 * d2 * cov[i][j];
        }
    }
    g0 + correction
}

/// E[max |x|] over `duration_s` of a zero-mean Gaussian process with SD
/// `sigma` and zero up-crossing rate `rate_hz`: P(max < u) ≈
/// P(|x₀| < u)·exp(−2 ν T e^{−u²/2σ²}) (Rice's formula with Poisson
/// crossings of ±u), integrated over u.
pub(super) fn expected_abs_maximum(sigma: f64, rate_hz: f64, duration_s: f64) -> f64 {
    if sigma.is_nan() || sigma <= 0.0 {
        return 0.0;
    }
    let crossings = 2.0 * rate_hz * duration_s;
    // Midpoint rule on [0, 9σ]: the integrand is smooth and ~0 beyond.
    let steps = 180;
    let du = 9.0 / steps as f64;
    let sum: f64 = (0..steps)
        .map(|i| {
            let u = (i as f64 + 0.5) * du;
            let inside = statrs::function::erf::erf(u / std::f64::consts::SQRT_2);
            1.0 - inside * (-crossings * (-u * u / 2.0).exp()).exp()
        })
        .sum();
    sigma * sum * du
}
