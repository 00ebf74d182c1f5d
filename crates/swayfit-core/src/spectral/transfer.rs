//! Δ(s), c(s) and H(s) of spec §10, with gains converted to N·m/rad.

use crate::model::{Body, ControlParams};
pub use realfft::num_complex::Complex;

/// Per-degree → per-radian factor (the wire's gains are per degree, spec §2).
const PER_RAD: f64 = 180.0 / std::f64::consts::PI;

/// The closed loop of one parameter set and body, linearised about upright
/// (spec §10). Gains are per radian, the COP in mm per radian.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinearLoop {
    /// J_B, kg·m².
    pub inertia: f64,
    /// m_B g d_B, N·m/rad.
    pub gravity_stiffness: f64,
    /// K_P, K_D, K_I, K_pas, B_pas per radian.
    pub kp: f64,
    pub kd: f64,
    pub ki: f64,
    pub kpas: f64,
    pub bpas: f64,
    /// τ_d, s.
    pub delay_s: f64,
    /// K_N, N·m.
    pub kn: f64,
    /// τ_N, s.
    pub noise_tau_s: f64,
    /// τ₂, the noise torque's second pole, s (0: none).
    pub noise_tau2_s: f64,
    /// c(s) = (c0 − c2 s²): c0 = 1000 m_B g d_B / ((m_B+m_F) g), mm/rad.
    pub cop_c0: f64,
    /// c2 = 1000 (J_B + h_F m_B d_B) / ((m_B+m_F) g), mm·s²/rad.
    pub cop_c2: f64,
}

impl LinearLoop {
    /// The loop of `p` on `body`, with the disturbance's time constant `noise_tau_s`.
    pub fn new(p: &ControlParams, body: &Body, noise_tau_s: f64) -> Self {
        let weight = (body.mass_kg + body.feet_mass_kg) * body.gravity_m_s2;
        LinearLoop {
            inertia: body.inertia_kg_m2,
            gravity_stiffness: body.gravity_stiffness_nm_per_rad(),
            kp: p.kp * PER_RAD,
            kd: p.kd * PER_RAD,
            ki: p.ki * PER_RAD,
            kpas: p.kpas * PER_RAD,
            bpas: p.bpas * PER_RAD,
            delay_s: p.delay,
            kn: p.kn,
            noise_tau_s,
            noise_tau2_s: p.tau2,
            cop_c0: 1000.0 * body.gravity_stiffness_nm_per_rad() / weight,
            cop_c2: 1000.0
                * (body.inertia_kg_m2 + body.ankle_height_m * body.mass_kg * body.com_height_m)
                / weight,
        }
    }

    /// The undelayed part J s² + B_pas s − (m_B g d_B − K_pas).
    #[inline]
    pub fn plant(&self, s: Complex<f64>) -> Complex<f64> {
        s * s * self.inertia + s * self.bpas + (self.kpas - self.gravity_stiffness)
    }

    /// The PID part K_P + K_D s + K_I / s (before the delay).
    #[inline]
    pub fn controller(&self, s: Complex<f64>) -> Complex<f64> {
        let mut c = s * self.kd + self.kp;
        if self.ki != 0.0 {
            c += s.inv() * self.ki;
        }
        c
    }

    /// Δ(s) = plant(s) + controller(s)·e^(−sτ_d) (spec §10).
    #[inline]
    pub fn characteristic(&self, s: Complex<f64>) -> Complex<f64> {
        self.plant(s) + self.controller(s) * (-s * self.delay_s).exp()
    }

    /// c(s), COP per body angle, mm/rad (spec §10).
    #[inline]
    pub fn cop(&self, s: Complex<f64>) -> Complex<f64> {
        -(s * s) * self.cop_c2 + self.cop_c0
    }

    /// H(s) = K_N c(s) / ((τ_N s + 1)(τ₂ s + 1) Δ(s)): COP (mm) per unit of w.
    pub fn transfer(&self, s: Complex<f64>) -> Complex<f64> {
        self.cop(s) * self.kn
            / ((s * self.noise_tau_s + 1.0)
                * (s * self.noise_tau2_s + 1.0)
                * self.characteristic(s))
    }

    /// lim_{s→∞} s·H(s) of the single-pole loop (τ₂ left out) = −K_N c2 / (τ_N J_B):
    /// the COP contains the noise torque itself, so H falls only like 1/s
    /// (spec §10); a second pole's factor is applied by the sampled spectrum.
    pub fn transfer_high_frequency(&self) -> f64 {
        -self.kn * self.cop_c2 / (self.noise_tau_s * self.inertia)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn characteristic_at_zero_frequency_without_integral() {
        let mut p = ControlParams::center_normal();
        p.ki = 0.0;
        let l = LinearLoop::new(&p, &Body::default(), 100.0);
        let d = l.characteristic(Complex::new(1e-12, 0.0));
        // K_P − m_B g d_B per radian: (16.7 − 11.32) · 180/π ≈ 308 N·m/rad.
        assert!((d.re - (16.7 * PER_RAD - 76.0 * 9.81 * 0.87)).abs() < 1e-6);
    }

    #[test]
    fn transfer_approaches_its_high_frequency_limit() {
        let l = LinearLoop::new(&ControlParams::center_normal(), &Body::default(), 100.0);
        let s = Complex::new(0.0, 2.0 * std::f64::consts::PI * 1e5);
        let sh = s * l.transfer(s);
        let lim = l.transfer_high_frequency();
        assert!((sh.re - lim).abs() < 1e-3 * lim.abs(), "{sh} vs {lim}");
        assert!(sh.im.abs() < 1e-2 * lim.abs());
    }
}
