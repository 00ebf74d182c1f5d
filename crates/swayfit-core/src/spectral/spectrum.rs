//! The one-sided spectrum of the sampled COP (spec §10).
//!
//! With w held over each sample step Δt, the samples are a linear filter of
//! w_k whose pulse response has Laplace transform P(s) = H(s)(1 − e^(−sΔt))/s;
//! its DTFT is the aliased sum G(f) = (1/Δt) Σ_m P(i2π(f + m/Δt)) and the
//! one-sided PSD is S(f) = 2Δt |G(f)|² (mm²/Hz). Because
//! e^(−s_m Δt) = e^(−i2πfΔt) for every m, G = (1 − e^(−i2πfΔt))/Δt · Σ_m H(s_m)/s_m.
//!
//! H(s) ~ h∞/s at high frequency, so the terms fall like 1/m². The sum is
//! taken as Σ_{|m|≤M} [H(s_m)/s_m − h∞/s_m²] + h∞ Σ_{all m} 1/s_m², whose last
//! sum is exact, −Δt²/(4 sin²(πfΔt)); the remainder then falls like 1/m³ and
//! two terms a side reach 1e-5 relative below 10 Hz (tested below).
//!
//! A second noise pole τ₂ multiplies H by 1/(τ₂s + 1). Each term's remainder
//! is divided by it, and the asymptote's exact sum becomes
//! h∞ Σ 1/(s_m²(τ₂s_m + 1)) = h∞ [Σ 1/s_m² + τ₂ (Σ 1/(s_m + 1/τ₂) − Σ 1/s_m)],
//! with Σ 1/(s_m + a) = (Δt/2i) cot(πfΔt − i aΔt/2) (a = 0: the middle sum),
//! so the tail stays exact and τ₂ → 0 returns the single pole's.

use super::transfer::{Complex, LinearLoop};
use crate::model::{Body, ControlParams, SimConfig};
use std::f64::consts::PI;

/// Why a spectrum cannot be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SpectrumError {
    /// A frequency outside (0, fs/2).
    #[error("frequency {freq_hz} Hz is outside (0, {nyquist_hz}) Hz")]
    Frequency { freq_hz: f64, nyquist_hz: f64 },
    /// The output step and the noise hold differ (spec §10 assumes one Δt).
    #[error(
        "the spectrum needs the output rate to equal the noise hold rate ({rate_hz} Hz vs hold {hold_s} s)"
    )]
    Sampling { rate_hz: f64, hold_s: f64 },
}

/// Alias terms on each side used by default: with the exact tail the
/// truncation error is < 2e-5 relative below 10 Hz and < 3e-4 up to fs/2.
pub const DEFAULT_ALIAS_TERMS: usize = 2;

/// Parameter-independent constants of one alias term at one frequency.
#[derive(Debug, Clone, Copy)]
struct AliasTerm {
    s: Complex<f64>,
    s2: Complex<f64>,
    s_inv: Complex<f64>,
    /// c(s) / ((τ_N s + 1) s), mm per rad·(unit of w)·s.
    numerator: Complex<f64>,
    /// h∞₁ / s², the asymptotic part subtracted (K_N = 1).
    asymptote: Complex<f64>,
}

/// One frequency line.
#[derive(Debug, Clone)]
struct Line {
    freq_hz: f64,
    /// 8 sin²(πfΔt)/Δt: the hold's |1 − e^(−i2πfΔt)|² and the 2Δt/Δt².
    scale: f64,
    /// h∞₁ Σ_all 1/s_m² = −h∞₁ Δt² / (4 sin²(πfΔt)).
    tail: f64,
    /// sin 2πfΔt and cos 2πfΔt, for the second pole's cotangents.
    sin_2u: f64,
    cos_2u: f64,
    terms: Vec<AliasTerm>,
}

/// The sampled spectrum on a fixed set of frequencies for one body: the
/// body-dependent constants are computed once, so evaluating a parameter
/// set (as inside a fit) costs a complex division per line and alias term
/// (the delay's phase mostly by rotation along equally spaced lines).
#[derive(Debug, Clone)]
pub struct SampledSpectrum {
    lines: Vec<Line>,
    /// Where the lines are equally spaced `stride` apart (a periodogram's
    /// lines are, 1 apart; the debiased likelihood's Gauss nodes, a panel
    /// apart), the delay's phase advances along them by a fixed rotation.
    advance: Option<Stride>,
    body: Body,
    noise_tau_s: f64,
    sample_step_s: f64,
    alias_terms: usize,
    /// h∞₁ = lim s·H(s) of the single-pole loop at K_N = 1.
    h_inf: f64,
}

impl SampledSpectrum {
    /// Prepares `freqs_hz` (each in (0, 1/(2Δt))) for `body`, Δt = `sample_step_s`.
    pub fn new(
        freqs_hz: &[f64],
        body: &Body,
        noise_tau_s: f64,
        sample_step_s: f64,
        alias_terms: usize,
    ) -> Result<Self, SpectrumError> {
        let nyquist_hz = 0.5 / sample_step_s;
        // K_N = 1 loop of any parameters: the constants below depend on the body only.
        let unit = LinearLoop::new(
            &ControlParams {
                kn: 1.0,
                ..ControlParams::center_normal()
            },
            body,
            noise_tau_s,
        );
        let h_inf = unit.transfer_high_frequency();
        let m = alias_terms as i64;
        let mut lines = Vec::with_capacity(freqs_hz.len());
        for &f in freqs_hz {
            if !(f > 0.0 && f < nyquist_hz) {
                return Err(SpectrumError::Frequency {
                    freq_hz: f,
                    nyquist_hz,
                });
            }
            let sin = (PI * f * sample_step_s).sin();
            let terms = (-m..=m)
                .map(|k| {
                    let s = Complex::new(0.0, 2.0 * PI * (f + k as f64 / sample_step_s));
                    let s2 = s * s;
                    AliasTerm {
                        s,
                        s2,
                        s_inv: s.inv(),
                        numerator: unit.cop(s) / ((s * noise_tau_s + 1.0) * s),
                        asymptote: s2.inv() * h_inf,
                    }
                })
                .collect();
            lines.push(Line {
                freq_hz: f,
                scale: 8.0 * sin * sin / sample_step_s,
                tail: -h_inf * sample_step_s * sample_step_s / (4.0 * sin * sin),
                sin_2u: (2.0 * PI * f * sample_step_s).sin(),
                cos_2u: (2.0 * PI * f * sample_step_s).cos(),
                terms,
            });
        }
        let advance = Stride::of(freqs_hz);
        Ok(SampledSpectrum {
            lines,
            advance,
            body: *body,
            noise_tau_s,
            sample_step_s,
            alias_terms,
            h_inf,
        })
    }

    /// The frequencies, Hz.
    pub fn freqs_hz(&self) -> impl Iterator<Item = f64> + '_ {
        self.lines.iter().map(|l| l.freq_hz)
    }

    /// Number of lines.
    pub fn len(&self) -> usize {
        self.lines.len()
    }

    /// True when there are no lines.
    pub fn is_empty(&self) -> bool {
        self.lines.is_empty()
    }

    /// The body the constants were computed for.
    pub fn body(&self) -> &Body {
        &self.body
    }

    /// S(f) in mm²/Hz for `p` at K_N = 1 (S scales as K_N², spec §11), into `out`.
    pub fn unit_noise_into(&self, p: &ControlParams, out: &mut [f64]) {
        let lp = LinearLoop::new(p, &self.body, self.noise_tau_s);
        let tau = lp.delay_s;
        // e^(−s_m τ) = e^(−i2πfτ) · e^(−i2π m τ/Δt): the second factor per term, once.
        let m = self.alias_terms as i64;
        let rotations: Vec<Complex<f64>> = (-m..=m)
            .map(|k| Complex::from_polar(1.0, -2.0 * PI * k as f64 * tau / self.sample_step_s))
            .collect();
        let constant = lp.kpas - lp.gravity_stiffness;
        let advance = self
            .advance
            .map(|a| (a, Complex::from_polar(1.0, -2.0 * PI * a.step_hz * tau)));
        let second_pole = (p.tau2 > 0.0).then(|| SecondPole::new(p.tau2, self.sample_step_s));
        let mut recent = [Complex::new(1.0, 0.0); MAX_STRIDE];
        for (k, (line, slot)) in self.lines.iter().zip(out.iter_mut()).enumerate() {
            // e^(−i2πfτ): from the line a stride back by rotation, exact
            // every 32 along a stride's chain (and before the strides start).
            let base = match advance {
                Some((a, step)) if a.rotates(k) => recent[(k - a.stride) % MAX_STRIDE] * step,
                _ => Complex::from_polar(1.0, -2.0 * PI * line.freq_hz * tau),
            };
            recent[k % MAX_STRIDE] = base;
            let delta = |t: &AliasTerm, rot: &Complex<f64>| {
                let pid = t.s * lp.kd + lp.kp + t.s_inv * lp.ki;
                t.s2 * lp.inertia + t.s * lp.bpas + constant + pid * (base * rot)
            };
            let sum = match &second_pole {
                None => {
                    let mut sum = Complex::new(line.tail, 0.0);
                    for (t, rot) in line.terms.iter().zip(&rotations) {
                        sum += t.numerator / delta(t, rot) - t.asymptote;
                    }
                    sum
                }
                Some(pole) => {
                    let mut sum = pole.tail(line, self.h_inf, self.sample_step_s);
                    for (t, rot) in line.terms.iter().zip(&rotations) {
                        // (numerator/Δ − asymptote)/(τ₂s + 1), with one division.
                        let d = delta(t, rot);
                        sum += (t.numerator - t.asymptote * d) / (d * (t.s * p.tau2 + 1.0));
                    }
                    sum
                }
            };
            *slot = line.scale * sum.norm_sqr();
        }
    }

    /// This spectrum seen through an output filter of power gain `gain(f)`
    /// (a lab's low-pass, spec §13): each line's constant is scaled once, so
    /// evaluations cost the same.
    pub fn filtered(mut self, gain: impl Fn(f64) -> f64) -> Self {
        for line in &mut self.lines {
            line.scale *= gain(line.freq_hz);
        }
        self
    }

    /// S(f) in mm²/Hz for `p` (K_N included).
    pub fn evaluate(&self, p: &ControlParams) -> Vec<f64> {
        let mut out = vec![0.0; self.lines.len()];
        self.unit_noise_into(p, &mut out);
        let k2 = p.kn * p.kn;
        out.iter_mut().for_each(|v| *v *= k2);
        out
    }
}

/// The second noise pole's per-evaluation constants: y = Δt/(2τ₂) enters
/// cot(πfΔt − iy) through tanh 2y and sech 2y, which stay finite however
/// small τ₂ is (cot → i as y → ∞).
#[derive(Debug, Clone, Copy)]
struct SecondPole {
    tau2_s: f64,
    tanh_2y: f64,
    sech_2y: f64,
}

impl SecondPole {
    fn new(tau2_s: f64, step_s: f64) -> Self {
        let two_y = step_s / tau2_s;
        let e = (-2.0 * two_y).exp();
        SecondPole {
            tau2_s,
            tanh_2y: (1.0 - e) / (1.0 + e),
            sech_2y: 2.0 * (-two_y).exp() / (1.0 + e),
        }
    }

    /// h∞₁ Σ_all 1/(s_m²(τ₂s_m + 1)) at one line (module doc).
    fn tail(&self, line: &Line, h_inf: f64, step_s: f64) -> Complex<f64> {
        // cot(u − iy) = (sin 2u + i sinh 2y)/(cosh 2y − cos 2u), divided through by cosh 2y.
        let shifted = Complex::new(line.sin_2u * self.sech_2y, self.tanh_2y)
            / (1.0 - line.cos_2u * self.sech_2y);
        let cot_u = line.sin_2u / (1.0 - line.cos_2u);
        // (Δt/2i)·(cot(u − iy) − cot u) = −i(Δt/2)·(…).
        let diff = shifted - cot_u;
        let pole_part = Complex::new(diff.im, -diff.re) * (0.5 * step_s * self.tau2_s);
        Complex::new(line.tail, 0.0) + pole_part * h_inf
    }
}

/// The longest stride along which lines may be equally spaced.
const MAX_STRIDE: usize = 8;

/// Lines from `from` on that lie `step_hz` above the line `stride` before.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Stride {
    stride: usize,
    step_hz: f64,
    from: usize,
}

impl Stride {
    /// The stride (1…[`MAX_STRIDE`]) whose equal spacing starts earliest
    /// in `freqs` (to 1e-9 relative), if any covers a few steps.
    fn of(freqs: &[f64]) -> Option<Stride> {
        (1..=MAX_STRIDE)
            .filter_map(|stride| Self::with(freqs, stride))
            .min_by_key(|s| (s.from, s.stride))
    }

    fn with(freqs: &[f64], stride: usize) -> Option<Stride> {
        let n = freqs.len();
        if n < 3 * stride {
            return None;
        }
        let step_hz = freqs[n - 1] - freqs[n - 1 - stride];
        let equal = |k: usize| {
            let d = freqs[k] - freqs[k - stride];
            step_hz > 0.0 && (d - step_hz).abs() <= 1e-9 * step_hz.max(freqs[k].abs())
        };
        let first = (stride..n).rev().take_while(|&k| equal(k)).last()?;
        let from = first - stride;
        (n - from >= 3 * stride).then_some(Stride {
            stride,
            step_hz,
            from,
        })
    }

    /// Whether line `k`'s phase comes from the line a stride back: past
    /// the chain's first line, and not on every 32nd (exact there, so the
    /// rotation's rounding never accumulates beyond 32 products).
    fn rotates(&self, k: usize) -> bool {
        k >= self.from + self.stride && !((k - self.from) / self.stride).is_multiple_of(32)
    }
}

/// S(f) (mm²/Hz) of the COP sampled as `cfg` simulates it, at `freqs_hz`.
pub fn sampled_spectrum(
    p: &ControlParams,
    body: &Body,
    cfg: &SimConfig,
    freqs_hz: &[f64],
) -> Result<Vec<f64>, SpectrumError> {
    let dt = 1.0 / cfg.output_rate_hz;
    if (dt - cfg.noise_hold_s).abs() > 1e-12 {
        return Err(SpectrumError::Sampling {
            rate_hz: cfg.output_rate_hz,
            hold_s: cfg.noise_hold_s,
        });
    }
    let s = SampledSpectrum::new(freqs_hz, body, cfg.noise_tau_s, dt, DEFAULT_ALIAS_TERMS)?;
    Ok(s.evaluate(p))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(n: usize, df: f64) -> Vec<f64> {
        (1..n).map(|k| k as f64 * df).collect()
    }

    #[test]
    fn alias_sum_converges_and_the_tail_makes_it_fast() {
        let f = grid(500, 0.1); // 0.1 … 49.9 Hz
        let body = Body::default();
        let p = ControlParams::center_normal();
        let reference = SampledSpectrum::new(&f, &body, 100.0, 0.01, 400)
            .unwrap()
            .evaluate(&p);
        let fast = SampledSpectrum::new(&f, &body, 100.0, 0.01, DEFAULT_ALIAS_TERMS)
            .unwrap()
            .evaluate(&p);
        let worst_below = |f_max: f64| {
            f.iter()
                .zip(reference.iter().zip(&fast))
                .filter(|(fr, _)| **fr <= f_max)
                .map(|(_, (r, s))| ((s - r) / r).abs())
                .fold(0.0, f64::max)
        };
        // Up to the Nyquist frequency the truncation stays far below the
        // periodogram's own scatter (100 %); inside 0–10 Hz it is negligible.
        assert!(worst_below(50.0) < 3e-4, "to 50 Hz: {}", worst_below(50.0));
        assert!(worst_below(10.0) < 2e-5, "to 10 Hz: {}", worst_below(10.0));
        // In the fitting band the aliases themselves are small (≤ 1–2 %, spec §10).
        let in_band: Vec<f64> = grid(300, 0.0166)
            .into_iter()
            .filter(|f| *f >= 0.05)
            .collect();
        let with = SampledSpectrum::new(&in_band, &body, 100.0, 0.01, 2)
            .unwrap()
            .evaluate(&p);
        let lp = LinearLoop::new(&p, &body, 100.0);
        for (fr, s) in in_band.iter().zip(&with) {
            let x = PI * fr * 0.01;
            let sinc = x.sin() / x;
            let h = lp.transfer(Complex::new(0.0, 2.0 * PI * fr)).norm_sqr();
            let approx = 2.0 * 0.01 * sinc * sinc * h;
            assert!(((approx - s) / s).abs() < 0.02, "{fr} Hz: {approx} vs {s}");
        }
    }

    #[test]
    fn rotation_on_a_uniform_grid_matches_the_direct_phase() {
        let body = Body::default();
        let uniform = grid(400, 1.0 / 60.0);
        let mut jittered = uniform.clone();
        jittered[1] += 1e-6; // not uniform: every phase computed directly
        let p = ControlParams::center_normal();
        let a = SampledSpectrum::new(&uniform, &body, 100.0, 0.01, 2).unwrap();
        let b = SampledSpectrum::new(&jittered, &body, 100.0, 0.01, 2).unwrap();
        assert_eq!(a.advance.map(|s| (s.stride, s.from)), Some((1, 0)));
        // the jittered line breaks the chain: it starts after it
        assert_eq!(b.advance.map(|s| (s.stride, s.from)), Some((1, 2)));
        let (sa, sb) = (a.evaluate(&p), b.evaluate(&p));
        for k in (0..sa.len()).filter(|k| *k != 1) {
            assert!(((sa[k] - sb[k]) / sb[k]).abs() < 1e-12, "line {k}");
        }
    }

    #[test]
    fn rotation_along_gauss_panels_matches_the_direct_phase() {
        // A few irregular low nodes, then 4 Gauss points on each of 60
        // uniform panels (the debiased likelihood's quadrature, spectral/debiased.rs).
        let panel = 1.0 / 120.0;
        let gauss = [0.069_431_844, 0.330_009_478, 0.669_990_522, 0.930_568_156];
        let mut nodes = vec![0.0011, 0.0023, 0.0051];
        nodes.extend((1..61).flat_map(|p| gauss.map(|x| (p as f64 + x) * panel)));
        let body = Body::default();
        let sp = SampledSpectrum::new(&nodes, &body, 100.0, 0.01, 0).unwrap();
        assert_eq!(sp.advance.map(|s| (s.stride, s.from)), Some((4, 3)));
        let p = ControlParams::center_normal();
        let chained = sp.evaluate(&p);
        for (k, f) in nodes.iter().enumerate() {
            let alone = SampledSpectrum::new(&[*f], &body, 100.0, 0.01, 0).unwrap();
            assert!(alone.advance.is_none());
            let direct = alone.evaluate(&p)[0];
            assert!(((chained[k] - direct) / direct).abs() < 1e-12, "node {k}");
        }
    }

    /// S(f) by the definition: (1/Δt)·|1 − e^(−i2πfΔt)|²·2Δt·|Σ_m H(s_m)/s_m|²
    /// over ±`terms`, no asymptote taken out (H of τ₂ > 0 falls like 1/s²).
    fn by_definition(p: &ControlParams, body: &Body, f: f64, dt: f64, terms: i64) -> f64 {
        let lp = LinearLoop::new(p, body, 100.0);
        let sum: Complex<f64> = (-terms..=terms)
            .map(|m| {
                let s = Complex::new(0.0, 2.0 * PI * (f + m as f64 / dt));
                lp.transfer(s) / s
            })
            .sum();
        let hold = (Complex::new(1.0, 0.0) - Complex::from_polar(1.0, -2.0 * PI * f * dt)) / dt;
        2.0 * dt * (hold * sum).norm_sqr()
    }

    #[test]
    fn a_second_noise_pole_matches_the_alias_sum_by_definition() {
        let body = Body::default();
        let f = grid(50, 0.97); // 0.97 … 47.5 Hz
        for tau2 in [0.002, 0.045, 0.25] {
            let p = ControlParams {
                tau2,
                ..ControlParams::center_normal()
            };
            for alias in [0, DEFAULT_ALIAS_TERMS] {
                let fast = SampledSpectrum::new(&f, &body, 100.0, 0.01, alias)
                    .unwrap()
                    .evaluate(&p);
                for (fr, s) in f.iter().zip(&fast) {
                    let exact = by_definition(&p, &body, *fr, 0.01, 20_000);
                    // As the single pole's truncation (the test above); with no
                    // alias terms (the debiased likelihood's nodes) 1e-4 below 10 Hz.
                    let tol = match (alias, *fr <= 10.0) {
                        (0, true) => 2e-4,
                        (0, false) => 0.05,
                        (_, true) => 2e-5,
                        (_, false) => 3e-4,
                    };
                    assert!(
                        ((s - exact) / exact).abs() < tol,
                        "τ₂ {tau2}, {alias} terms, {fr} Hz: {s} vs {exact}"
                    );
                }
            }
        }
    }

    #[test]
    fn a_vanishing_second_pole_is_the_single_pole_and_a_finite_one_is_its_gain() {
        let body = Body::default();
        let f = grid(300, 1.0 / 30.0);
        let sp = SampledSpectrum::new(&f, &body, 100.0, 0.01, 2).unwrap();
        let p0 = ControlParams::center_normal();
        let single = sp.evaluate(&p0);
        let tiny = sp.evaluate(&ControlParams { tau2: 1e-12, ..p0 });
        let tau2 = 0.045;
        let pole = sp.evaluate(&ControlParams { tau2, ..p0 });
        for (k, fr) in f.iter().enumerate() {
            let r = (tiny[k] - single[k]) / single[k];
            assert!(r.abs() < 1e-9, "{fr} Hz: {r}");
            // Below 5 Hz the aliases (which the pole cuts far more) are
            // ≤ 2 %: the ratio is the pole's power gain 1/(1 + (2πfτ₂)²).
            if *fr > 5.0 {
                continue;
            }
            let gain = 1.0 / (1.0 + (2.0 * PI * fr * tau2).powi(2));
            let off = (pole[k] / single[k]) / gain - 1.0;
            assert!(off.abs() < 0.02, "{fr} Hz: {off}");
        }
    }

    #[test]
    fn the_simulator_s_second_pole_is_the_spectrum_s() {
        // Same seed, τ₂ = 0.045 s against none: the periodograms' band ratio
        // is the spectra's (common noise, so the scatter cancels).
        use crate::fit::tapered_periodogram;
        use crate::model::simulate;
        let body = Body::default();
        let cfg = SimConfig {
            duration_s: 300.0,
            seed: 11,
            ..SimConfig::default()
        };
        let p0 = ControlParams::center_normal();
        let p2 = ControlParams { tau2: 0.045, ..p0 };
        let band = |p: &ControlParams| {
            let x = simulate(p, &body, &cfg).unwrap().cop_ap_mm;
            tapered_periodogram(&x, 100.0, [0.2, 12.0])
        };
        let (i0, i2) = (band(&p0), band(&p2));
        let s0 = sampled_spectrum(&p0, &body, &cfg, &i0.freqs_hz).unwrap();
        let s2 = sampled_spectrum(&p2, &body, &cfg, &i0.freqs_hz).unwrap();
        for [lo, hi] in [[0.2, 1.0], [1.0, 3.0], [3.0, 6.0], [6.0, 9.0], [9.0, 12.0]] {
            let sum = |v: &[f64]| -> f64 {
                i0.freqs_hz
                    .iter()
                    .zip(v)
                    .filter(|(f, _)| **f >= lo && **f < hi)
                    .map(|(_, v)| v)
                    .sum()
            };
            let measured = sum(&i2.power_mm2_per_hz) / sum(&i0.power_mm2_per_hz);
            let model = sum(&s2) / sum(&s0);
            assert!(
                (measured / model - 1.0).abs() < 0.02,
                "{lo}–{hi} Hz: simulated ratio {measured}, spectrum's {model}"
            );
        }
    }

    #[test]
    fn spectrum_scales_with_kn_squared() {
        let f = grid(100, 0.05);
        let body = Body::default();
        let sp = SampledSpectrum::new(&f, &body, 100.0, 0.01, 2).unwrap();
        let mut p = ControlParams::center_normal();
        let a = sp.evaluate(&p);
        p.kn *= 3.0;
        let b = sp.evaluate(&p);
        for (x, y) in a.iter().zip(&b) {
            assert!((y / x - 9.0).abs() < 1e-12);
        }
    }

    #[test]
    fn frequencies_outside_the_band_are_refused() {
        let e = SampledSpectrum::new(&[50.0], &Body::default(), 100.0, 0.01, 2).unwrap_err();
        assert!(matches!(e, SpectrumError::Frequency { .. }));
    }
}
