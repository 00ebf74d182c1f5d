//! Stability of the closed loop (spec §10) by the argument principle.
//!
//! The loop is stable iff every root of q(s) = s·Δ(s) (or Δ(s) itself when
//! K_I = 0) lies in the open left half-plane. On a contour around the right
//! half-plane the large semicircle adds the phase of the leading term J s^n
//! (nπ), and by symmetry the imaginary axis adds twice the phase change Φ of
//! q(iω) over ω ∈ (0, ∞), so the number of right-half-plane roots is
//! N = (nπ − 2Φ) / 2π. Φ is unwrapped on an adaptive grid up to the
//! frequency Ω beyond which |q − J s^n| < |J s^n|/4, where the remaining phase
//! is that of J s^n.

use super::transfer::{Complex, LinearLoop};

/// Whether a parameter set stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Stability {
    /// Roots of the characteristic quasi-polynomial in the closed right half-plane.
    pub unstable_roots: i64,
}

impl Stability {
    /// True when no root lies in the right half-plane.
    pub fn is_stable(&self) -> bool {
        self.unstable_roots == 0
    }
}

/// Largest phase step accepted between grid points, rad.
const MAX_PHASE_STEP: f64 = 0.3;

/// Counts the right-half-plane roots of the loop's characteristic function.
pub fn stability(lp: &LinearLoop) -> Stability {
    let with_integral = lp.ki != 0.0;
    let order = if with_integral { 3 } else { 2 };
    let q = |w: f64| -> Complex<f64> {
        let s = Complex::new(0.0, w);
        let d = lp.characteristic(s);
        if with_integral { d * s } else { d }
    };
    let q0 = if with_integral {
        Complex::new(lp.ki, 0.0)
    } else {
        Complex::new(lp.kp + lp.kpas - lp.gravity_stiffness, 0.0)
    };
    if q0.re == 0.0 {
        // A root at s = 0: marginal, treated as unstable.
        return Stability { unstable_roots: 1 };
    }
    let omega_max = asymptotic_frequency(lp, order);
    let mut w = 0.0;
    let mut prev = q0;
    let mut phase = 0.0;
    let mut h = (0.05f64).min(0.2 / lp.delay_s.max(1e-3));
    while w < omega_max {
        let mut step = h.min(omega_max - w).max(1e-9);
        let (next, d) = loop {
            let next = q(w + step);
            let d = (next / prev).arg();
            if d.abs() <= MAX_PHASE_STEP || step < 1e-7 {
                break (next, d);
            }
            step *= 0.5;
        };
        phase += d;
        w += step;
        prev = next;
        h = if d.abs() < 0.05 {
            (step * 2.0).min(0.25)
        } else {
            step
        };
    }
    let s = Complex::new(0.0, omega_max);
    let leading = s.powi(order) * lp.inertia;
    phase += (leading / prev).arg();
    let n = (order as f64 * std::f64::consts::PI - 2.0 * phase) / (2.0 * std::f64::consts::PI);
    Stability {
        unstable_roots: n.round() as i64,
    }
}

/// Ω with J Ω^n ≥ 4 × (a bound on the other terms of q at Ω), rad/s.
fn asymptotic_frequency(lp: &LinearLoop, order: i32) -> f64 {
    let stiffness = (lp.gravity_stiffness - lp.kpas).abs();
    let bound = |w: f64| -> f64 {
        if order == 3 {
            (lp.bpas + lp.kd) * w * w + (stiffness + lp.kp) * w + lp.ki
        } else {
            (lp.bpas + lp.kd) * w + stiffness + lp.kp
        }
    };
    let mut w: f64 = 1.0;
    while lp.inertia * w.powi(order) < 4.0 * bound(w) && w < 1e7 {
        w *= 1.25;
    }
    w
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{Body, ControlParams};

    fn stable(p: &ControlParams) -> bool {
        stability(&LinearLoop::new(p, &Body::default(), 100.0)).is_stable()
    }

    #[test]
    fn center_normal_and_elderly_stand() {
        assert!(stable(&ControlParams::center_normal()));
        assert!(stable(&ControlParams::elderly()));
    }

    #[test]
    fn proportional_limit_is_spec_s_11_53() {
        // Spec §4/§10: with K_I 0.6 and centre-normal K_D, τ_d the limit is K_P ≈ 11.527.
        let mut p = ControlParams::center_normal();
        let (mut lo, mut hi) = (10.0, 16.7);
        for _ in 0..40 {
            let mid = 0.5 * (lo + hi);
            p.kp = mid;
            if stable(&p) { hi = mid } else { lo = mid }
        }
        assert!((hi - 11.527).abs() < 0.01, "limit {hi}");
    }

    #[test]
    fn too_little_damping_or_too_much_delay_falls() {
        let mut p = ControlParams::center_normal();
        p.kd = 0.5;
        assert!(!stable(&p));
        let mut p = ControlParams::center_normal();
        p.delay = 0.5;
        assert!(!stable(&p));
        let mut p = ControlParams::center_normal();
        p.ki = 0.0;
        assert!(stable(&p));
        p.kp = 11.0;
        assert!(!stable(&p));
    }

    #[test]
    fn known_rightmost_root_case_is_unstable() {
        // Spec §10: K_P 28, K_D 3, τ_d 0.1 has its rightmost root at +0.0012 ± 4.08i.
        let p = ControlParams {
            kp: 28.0,
            kd: 3.0,
            delay: 0.1,
            ..ControlParams::center_normal()
        };
        let s = stability(&LinearLoop::new(&p, &Body::default(), 100.0));
        assert_eq!(s.unstable_roots, 2);
    }
}
