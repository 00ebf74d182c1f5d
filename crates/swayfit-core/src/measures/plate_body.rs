//! The body measured by the plate: the horizontal force against the COP.
//!
//! Linearised about upright with the feet still (spec §3), the ground's
//! horizontal force is the body's momentum change, F_x = m_B d_B θ'', and the
//! COP is [m_B g d_B θ − (J_B + h_F m_B d_B) θ''] / (M g) with M = m_B + m_F.
//! At angular frequency ω, then,
//!
//! ```text
//! |F_x / COP| = M ω² / (1 + ω² L / g),   L = (J_B + h_F m_B d_B) / (m_B d_B),
//! ```
//!
//! so with M the weight the plate reads (its mean vertical force over g),
//! the transfer's bend gives L, a length; with the ankle height h_F,
//! J_B/(m_B d_B) = L − h_F: the body's inertia per mass
//! and height that K_P/(m g h) and the COP's dynamics depend on, measured
//! instead of taken from anthropometric tables.
//!
//! The transfer is estimated by Welch cross-spectra over 0.2–1.5 Hz, where
//! force and COP are coherent (median 0.99 on BDS trials); each line's log
//! magnitude has variance (1 − γ²)/(2γ² n_d) (Bendat & Piersol), which
//! weights the least-squares fit of L. M is not fitted: on BDS trials the
//! gain rises again above ~1.7 Hz (the body is not one segment there),
//! which a free M absorbs by coming out ~25 % under the weight.

use realfft::RealFftPlanner;
use std::f64::consts::PI;

/// Band of the transfer fit, Hz: above the drift (coherence falls below
/// 0.2 Hz) and below where the gain rises again (~1.7 Hz on BDS trials:
/// the body is not one segment there). On the BDS firm trials 0.2–1.5 Hz
/// gives a repeat SD of 6.4 % against 7.3 % for 0.1–2 Hz.
pub const PLATE_BODY_BAND_HZ: [f64; 2] = [0.2, 1.5];

/// Welch segment length, s: 0.05-Hz lines, 5 half-overlapping segments in 60 s.
pub const PLATE_BODY_SEGMENT_S: f64 = 20.0;

/// Range searched for L, m (a standing adult's is about 1).
const LENGTH_RANGE_M: [f64; 2] = [0.05, 5.0];

/// g, m/s² (as the body's default).
const GRAVITY_M_S2: f64 = 9.81;

/// Why the body cannot be measured from a trial.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlateBodyError {
    #[error("the force has {force} samples and the COP {cop}: give both channels of one trial")]
    Lengths { force: usize, cop: usize },
    #[error(
        "{duration_s:.1} s is shorter than two {PLATE_BODY_SEGMENT_S}-s segments: the body needs at least {:.0} s of force and COP",
        2.0 * PLATE_BODY_SEGMENT_S
    )]
    TooShort { duration_s: f64 },
    #[error("a sample of the force or the COP is not a finite number")]
    NotFinite,
    #[error(
        "the force and the COP are not coherent in 0.2–1.5 Hz (median coherence {coherence:.2}): the force is not the body's, or it is another axis'"
    )]
    Incoherent { coherence: f64 },
}

/// The body as the plate measures it, from one trial.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct PlateBody {
    /// J_B/(m_B d_B), m: the inertia per mass and height (L − h_F).
    pub inertia_per_mass_height_m: f64,
    /// Its 95 % interval, m.
    pub lo_m: f64,
    pub hi_m: f64,
    /// Median squared coherence of force and COP over the band.
    pub coherence: f64,
    /// Lines fitted.
    pub lines: usize,
}

/// The coherence below which the force is not taken as the body's.
const MIN_COHERENCE: f64 = 0.5;

/// The body of one trial from its horizontal force `force_n` (N) and COP
/// `cop_mm` (mm) on the same axis at `rate_hz`, the weight on the plate
/// `mass_kg` (body and feet) and the ankle height `ankle_height_m` (module doc).
pub fn plate_body(
    cop_mm: &[f64],
    force_n: &[f64],
    rate_hz: f64,
    mass_kg: f64,
    ankle_height_m: f64,
) -> Result<PlateBody, PlateBodyError> {
    if cop_mm.len() != force_n.len() {
        return Err(PlateBodyError::Lengths {
            force: force_n.len(),
            cop: cop_mm.len(),
        });
    }
    if cop_mm.iter().chain(force_n).any(|v| !v.is_finite()) {
        return Err(PlateBodyError::NotFinite);
    }
    let segment = (PLATE_BODY_SEGMENT_S * rate_hz).round() as usize;
    if cop_mm.len() < 2 * segment || segment < 16 {
        return Err(PlateBodyError::TooShort {
            duration_s: cop_mm.len() as f64 / rate_hz,
        });
    }
    let lines = transfer_lines(cop_mm, force_n, rate_hz, segment);
    let coherence = median(lines.iter().map(|l| l.coherence).collect());
    // NaN (no line in the band) is refused too.
    if coherence.is_nan() || coherence < MIN_COHERENCE {
        return Err(PlateBodyError::Incoherent { coherence });
    }
    let fit = TransferFit {
        lines: &lines,
        ln_mass: mass_kg.ln(),
    };
    let length = fit.best_length();
    let (lo, hi) = fit.interval(length);
    Ok(PlateBody {
        inertia_per_mass_height_m: length - ankle_height_m,
        lo_m: lo - ankle_height_m,
        hi_m: hi - ankle_height_m,
        coherence,
        lines: lines.len(),
    })
}

/// One line of the estimated transfer.
#[derive(Debug, Clone, Copy)]
struct TransferLine {
    omega: f64,
    /// ln |F_x / COP| with the COP in m.
    ln_gain: f64,
    coherence: f64,
    /// 1 / Var(ln |Ĥ|).
    weight: f64,
}

/// Welch cross-spectra of half-overlapping Hann segments, the lines in
/// [`PLATE_BODY_BAND_HZ`].
fn transfer_lines(
    cop_mm: &[f64],
    force_n: &[f64],
    rate_hz: f64,
    segment: usize,
) -> Vec<TransferLine> {
    let fft = RealFftPlanner::<f64>::new().plan_fft_forward(segment);
    let window: Vec<f64> = (0..segment)
        .map(|i| 0.5 - 0.5 * (2.0 * PI * i as f64 / segment as f64).cos())
        .collect();
    let bins = segment / 2 + 1;
    let (mut scc, mut sff) = (vec![0.0; bins], vec![0.0; bins]);
    let mut scf = vec![realfft::num_complex::Complex::new(0.0, 0.0); bins];
    let spectrum = |x: &[f64]| {
        let m = x.iter().sum::<f64>() / x.len() as f64;
        let mut input: Vec<f64> = x.iter().zip(&window).map(|(v, w)| (v - m) * w).collect();
        let mut out = fft.make_output_vec();
        // Lengths match the plan, so the transform cannot fail.
        let _ = fft.process(&mut input, &mut out);
        out
    };
    let step = segment / 2;
    let mut segments = 0usize;
    let mut start = 0;
    while start + segment <= cop_mm.len() {
        let c = spectrum(&cop_mm[start..start + segment]);
        let f = spectrum(&force_n[start..start + segment]);
        for k in 0..bins {
            scc[k] += c[k].norm_sqr();
            sff[k] += f[k].norm_sqr();
            scf[k] += c[k].conj() * f[k];
        }
        segments += 1;
        start += step;
    }
    // Half-overlapping Hann segments are nearly independent: n_d ≈ segments.
    let n_d = segments as f64;
    let df = rate_hz / segment as f64;
    (1..bins)
        .filter(|k| {
            let f = *k as f64 * df;
            (PLATE_BODY_BAND_HZ[0]..=PLATE_BODY_BAND_HZ[1]).contains(&f)
        })
        .filter(|k| scc[*k] > 0.0 && sff[*k] > 0.0)
        .map(|k| {
            let gamma2 = (scf[k].norm_sqr() / (scc[k] * sff[k])).min(1.0 - 1e-9);
            // COP in mm: ×1000 for N per m.
            let gain = 1000.0 * scf[k].norm() / scc[k];
            TransferLine {
                omega: 2.0 * PI * k as f64 * df,
                ln_gain: gain.ln(),
                coherence: gamma2,
                weight: 2.0 * gamma2 * n_d / (1.0 - gamma2),
            }
        })
        .collect()
}

/// Weighted least squares of ln|H| = ln M + ln ω² − ln(1 + ω² L/g), M given.
struct TransferFit<'a> {
    lines: &'a [TransferLine],
    ln_mass: f64,
}

impl TransferFit<'_> {
    fn shape(omega: f64, length: f64) -> f64 {
        (omega * omega).ln() - (1.0 + omega * omega * length / GRAVITY_M_S2).ln()
    }

    /// χ² at `length`.
    fn chi2(&self, length: f64) -> f64 {
        let ln_m = self.ln_mass;
        self.lines
            .iter()
            .map(|l| l.weight * (l.ln_gain - ln_m - Self::shape(l.omega, length)).powi(2))
            .sum()
    }

    /// The L of least χ²: a log grid, then golden-section refinement.
    fn best_length(&self) -> f64 {
        let [lo, hi] = LENGTH_RANGE_M;
        let grid: Vec<f64> = (0..=200)
            .map(|i| lo * (hi / lo).powf(i as f64 / 200.0))
            .collect();
        let k = (0..grid.len())
            .min_by(|a, b| self.chi2(grid[*a]).total_cmp(&self.chi2(grid[*b])))
            .unwrap_or(0);
        let (mut a, mut b) = (grid[k.saturating_sub(1)], grid[(k + 1).min(grid.len() - 1)]);
        let ratio = 0.5 * (5f64.sqrt() - 1.0);
        for _ in 0..60 {
            let (c, d) = (b - ratio * (b - a), a + ratio * (b - a));
            if self.chi2(c) < self.chi2(d) {
                b = d;
            } else {
                a = c;
            }
        }
        0.5 * (a + b)
    }

    /// Where χ² rises 3.84 × max(1, χ²_min/(n − 1)) above its minimum: the
    /// profile's 95 % interval, widened when the lines scatter more than
    /// their coherence says. An end at the search range where it does not close.
    fn interval(&self, best: f64) -> (f64, f64) {
        let n = self.lines.len() as f64;
        let min = self.chi2(best);
        let threshold = min + 3.84 * (min / (n - 1.0).max(1.0)).max(1.0);
        let crossing = |outer: f64| {
            if self.chi2(outer) <= threshold {
                return outer;
            }
            let (mut inside, mut out) = (best, outer);
            for _ in 0..60 {
                let mid = (inside * out).sqrt();
                if self.chi2(mid) > threshold {
                    out = mid;
                } else {
                    inside = mid;
                }
            }
            0.5 * (inside + out)
        };
        (crossing(LENGTH_RANGE_M[0]), crossing(LENGTH_RANGE_M[1]))
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.retain(|x| x.is_finite());
    v.sort_by(f64::total_cmp);
    match v.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => v[n / 2],
        n => 0.5 * (v[n / 2 - 1] + v[n / 2]),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{Body, ControlParams, SimConfig, simulate};

    /// The body's true L and J/(m d).
    fn truth(b: &Body) -> (f64, f64) {
        let md = b.mass_kg * b.com_height_m;
        let j_per = b.inertia_kg_m2 / md;
        (j_per + b.ankle_height_m, j_per)
    }

    /// F_x = m_B ẍ_COM from a simulation's COM (second differences: 0.13 %
    /// low at 2 Hz, the band's top).
    fn simulated(seed: u64, body: &Body) -> (Vec<f64>, Vec<f64>) {
        let cfg = SimConfig {
            duration_s: 60.0,
            seed,
            ..SimConfig::default()
        };
        let p = ControlParams::center_normal().scaled_to(body);
        let s = simulate(&p, body, &cfg).unwrap();
        let dt = 1.0 / s.rate_hz;
        let com_m: Vec<f64> = s.com_ap_mm.iter().map(|x| x / 1000.0).collect();
        let n = com_m.len();
        let force: Vec<f64> = (0..n)
            .map(|i| {
                let (a, b, c) = (
                    com_m[i.saturating_sub(1)],
                    com_m[i],
                    com_m[(i + 1).min(n - 1)],
                );
                body.mass_kg * (a - 2.0 * b + c) / (dt * dt)
            })
            .collect();
        (s.cop_ap_mm, force)
    }

    #[test]
    fn a_simulated_body_is_recovered_from_its_force_and_cop() {
        for body in [
            Body::default(),
            Body::from_height_mass(1.575, 54.2).unwrap(),
        ] {
            let (_, j_per) = truth(&body);
            for seed in [1, 2, 3] {
                let (cop, force) = simulated(seed, &body);
                let m = body.mass_kg + body.feet_mass_kg;
                let b = plate_body(&cop, &force, 100.0, m, body.ankle_height_m).unwrap();
                let off = b.inertia_per_mass_height_m / j_per - 1.0;
                // Force and COP of the simulation are coherent to 1e-4, so the
                // interval is narrow; what is left is the linearisation.
                assert!(off.abs() < 0.01, "seed {seed}: {b:?} against {j_per}");
                assert!(b.coherence > 0.95, "{b:?}");
            }
        }
    }

    #[test]
    fn a_force_unrelated_to_the_cop_is_refused() {
        let (cop, _) = simulated(1, &Body::default());
        let (_, other) = simulated(9, &Body::default());
        assert!(matches!(
            plate_body(&cop, &other, 100.0, 80.0, 0.08),
            Err(PlateBodyError::Incoherent { .. })
        ));
        assert!(matches!(
            plate_body(&cop[..3000], &other[..3000], 100.0, 80.0, 0.08),
            Err(PlateBodyError::TooShort { .. })
        ));
        assert!(matches!(
            plate_body(&cop, &other[..10], 100.0, 80.0, 0.08),
            Err(PlateBodyError::Lengths { .. })
        ));
    }
}
