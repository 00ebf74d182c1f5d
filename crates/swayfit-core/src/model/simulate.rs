//! Fixed-step simulation of the delayed-feedback inverted pendulum (spec §5).
//!
//! Classical RK4 (order 4) on (θ, θ', ∫θ(t-τ_d)); the noise filter state n is
//! integrated exactly, since w is constant over a step. Delayed θ and θ' come
//! from cubic Hermite interpolation of the stored history (θ with θ', θ' with
//! θ''). Because the step is fixed, the delay's fractional position inside its
//! history interval is the same at every step: the Hermite weights of the three
//! RK4 stage times are computed once per simulation.

use super::body::PER_DEG_TO_PER_RAD;
use super::noise::NoiseSequence;
use super::{Body, ControlParams, ModelError, SimConfig};
use serde::Serialize;
use std::borrow::Cow;

/// A simulated trace: COP and COM in mm at the output rate.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Simulation {
    /// Output sampling rate, Hz.
    pub rate_hz: f64,
    /// Centre of pressure, anterior-posterior, mm (forward positive, not mean-removed).
    pub cop_ap_mm: Vec<f64>,
    /// Centre of mass, anterior-posterior, mm.
    pub com_ap_mm: Vec<f64>,
    /// Time at which the lean exceeded the fall angle, s; the trace stops there.
    pub fell_at_s: Option<f64>,
    /// Noise seed used.
    pub seed: u64,
}

impl Simulation {
    /// True when the body fell before the end of the requested duration.
    pub fn fell(&self) -> bool {
        self.fell_at_s.is_some()
    }

    /// Duration actually covered by the output, s.
    pub fn duration_s(&self) -> f64 {
        self.cop_ap_mm.len() as f64 / self.rate_hz
    }

    /// Writes the trace as CSV, `time_s,cop_ap_mm,com_ap_mm` (what
    /// `swayfit simulate` prints and the API answers for `text/csv`).
    pub fn write_csv(&self, mut w: impl std::io::Write) -> std::io::Result<()> {
        writeln!(w, "time_s,cop_ap_mm,com_ap_mm")?;
        for (i, (cop, com)) in self.cop_ap_mm.iter().zip(&self.com_ap_mm).enumerate() {
            writeln!(w, "{:.2},{cop:.6},{com:.6}", i as f64 / self.rate_hz)?;
        }
        Ok(())
    }
}

/// Simulates `params` on `body` with the noise drawn from `config.seed`.
pub fn simulate(
    params: &ControlParams,
    body: &Body,
    config: &SimConfig,
) -> Result<Simulation, ModelError> {
    config.validate()?;
    let intervals = config.steps().div_ceil(config.steps_per_noise_value()?);
    let noise = NoiseSequence::generate(config.seed, intervals);
    simulate_with_noise(params, body, config, &noise)
}

/// sin and cos by Taylor polynomials, exact to ~1e-15 for |θ| ≤ 0.3 rad
/// (the fall angle is 15° ≈ 0.26 rad); libm beyond.
#[inline(always)]
fn sin_cos(x: f64) -> (f64, f64) {
    if x.abs() > 0.3 {
        return x.sin_cos();
    }
    let x2 = x * x;
    let s = x
        * (1.0
            + x2 * (-1.0 / 6.0
                + x2 * (1.0 / 120.0
                    + x2 * (-1.0 / 5040.0 + x2 * (1.0 / 362_880.0 - x2 / 39_916_800.0)))));
    let c = 1.0
        + x2 * (-0.5
            + x2 * (1.0 / 24.0
                + x2 * (-1.0 / 720.0
                    + x2 * (1.0 / 40_320.0 + x2 * (-1.0 / 3_628_800.0 + x2 / 479_001_600.0)))));
    (s, c)
}

/// Where one RK4 stage time falls in the delayed history: interval start
/// `offset` steps from the current step, and its Hermite weights.
#[derive(Debug, Clone, Copy)]
struct DelayTap {
    offset: isize,
    /// Weights of (y_j, h y'_j, y_{j+1}, h y'_{j+1}) for the value.
    w: [f64; 4],
}

impl DelayTap {
    /// Tap for the stage at `c`·h after the step start, delay = (m + f) h.
    fn new(c: f64, m: usize, f: f64, h: f64) -> Self {
        let q = c - f;
        let fl = q.floor();
        let s = q - fl;
        let s2 = s * s;
        let s3 = s2 * s;
        let h00 = 2.0 * s3 - 3.0 * s2 + 1.0;
        let h10 = s3 - 2.0 * s2 + s;
        let h01 = -2.0 * s3 + 3.0 * s2;
        let h11 = s3 - s2;
        DelayTap {
            offset: fl as isize - m as isize,
            w: [h00, h10 * h, h01, h11 * h],
        }
    }
}

/// Simulates with a given noise sequence (a fit draws it once and reuses it
/// for every evaluation: common random numbers, spec §8).
pub fn simulate_with_noise(
    params: &ControlParams,
    body: &Body,
    config: &SimConfig,
    noise: &NoiseSequence,
) -> Result<Simulation, ModelError> {
    Simulator::new(*body, *config, Cow::Borrowed(noise))?.run(params)
}

/// A body, a configuration and a noise sequence, checked once, with what
/// every run of them shares precomputed: a fit simulates thousands of
/// parameter sets on one of these.
#[derive(Debug, Clone)]
pub struct Simulator<'a> {
    body: Body,
    config: SimConfig,
    noise: Cow<'a, NoiseSequence>,
    /// Integration steps of the record.
    steps: usize,
    /// Steps per output sample and per noise value.
    steps_per_output: usize,
    steps_per_noise: usize,
    /// The noise filter's decay over half a step and a whole one.
    decay_half: f64,
    decay_full: f64,
}

impl<'a> Simulator<'a> {
    /// Checks the body and configuration and that `noise` covers the record.
    /// A fit keeps one with its own noise (`Cow::Owned`); a single run borrows it.
    pub fn new(
        body: Body,
        config: SimConfig,
        noise: Cow<'a, NoiseSequence>,
    ) -> Result<Self, ModelError> {
        config.validate()?;
        body.validate()?;
        let steps = config.steps();
        let steps_per_output = config.steps_per_output()?;
        let steps_per_noise = config.steps_per_noise_value()?;
        if noise.len() * steps_per_noise < steps {
            return Err(ModelError::InvalidParameter {
                name: "noise",
                value: noise.len() as f64,
                reason: format!("covers fewer than the {steps} steps simulated"),
            });
        }
        Ok(Simulator {
            body,
            config,
            noise,
            steps,
            steps_per_output,
            steps_per_noise,
            decay_half: (-0.5 * config.step_s / config.noise_tau_s).exp(),
            decay_full: (-config.step_s / config.noise_tau_s).exp(),
        })
    }

    /// The configuration runs use.
    pub fn config(&self) -> &SimConfig {
        &self.config
    }

    /// Simulates `params` (the simulation kernel: RK4 with the delayed
    /// history, spec §5).
    pub fn run(&self, params: &ControlParams) -> Result<Simulation, ModelError> {
        let (body, config, noise) = (&self.body, &self.config, self.noise.as_ref());
        params.validate(config.step_s)?;
        let h = config.step_s;
        let n_steps = self.steps;
        let spo = self.steps_per_output;
        let spn = self.steps_per_noise;

        // Gains per radian.
        let kp = params.kp * PER_DEG_TO_PER_RAD;
        let kd = params.kd * PER_DEG_TO_PER_RAD;
        let ki = params.ki * PER_DEG_TO_PER_RAD;
        let kpas = params.kpas * PER_DEG_TO_PER_RAD;
        let bpas = params.bpas * PER_DEG_TO_PER_RAD;
        let kn = params.kn;
        let inv_j = 1.0 / body.inertia_kg_m2;
        let grav = body.gravity_stiffness_nm_per_rad();

        let (taps, pad) = delay_taps(params.delay, h);

        // Initial state: equilibrium for n(0) drawn from its stationary law (spec §5).
        let n0 = noise.initial_z * (config.noise_hold_s / (2.0 * config.noise_tau_s)).sqrt();
        let (theta0, integral0) = equilibrium(n0, [kp + kpas, ki, kn], grav);

        // History of (θ, θ', θ'') at every grid point, t < 0 padded with the start.
        let len = pad + n_steps + 1;
        let mut hist = vec![[theta0, 0.0, 0.0]; len];

        let n_out = n_steps.div_ceil(spo);
        let mut cop = Vec::with_capacity(n_out);
        let mut com = Vec::with_capacity(n_out);

        let (e_half, e_full) = (self.decay_half, self.decay_full);
        let fall_rad = config.fall_angle_deg.to_radians();

        let (mb, mf, db) = (body.mass_kg, body.feet_mass_kg, body.com_height_m);
        let (g, jb, hf, dfw) = (
            body.gravity_m_s2,
            body.inertia_kg_m2,
            body.ankle_height_m,
            body.feet_com_forward_m,
        );
        let rz0 = (mb + mf) * g;
        let feet_moment = mf * g * dfw;

        // Torques divided by J_B once, so each stage is a handful of fused ops.
        let (gj, kpj, kdj, kij, kpasj, bpasj, knj) = (
            grav * inv_j,
            kp * inv_j,
            kd * inv_j,
            ki * inv_j,
            kpas * inv_j,
            bpas * inv_j,
            kn * inv_j,
        );

        let mut theta = theta0;
        let mut omega = 0.0;
        let mut integ = integral0;
        let mut n = n0;
        // The second pole's state starts at n(0): n − n₂ is the part of n
        // above 1/(2πτ₂), an SD of √(τ₂/τ_N) ≈ 2 % of n's at τ₂ = 45 ms,
        // gone within τ₂ of the start.
        let second_pole =
            (params.tau2 > 0.0).then(|| CascadeStep::new(config.noise_tau_s, params.tau2, h));
        let mut n2 = n0;
        let mut fell_at_s = None;
        let (mut noise_idx, mut noise_left) = (0usize, spn);
        let mut out_left = 0usize;
        let half_h = 0.5 * h;
        let h6 = h / 6.0;
        let mut sc = sin_cos(theta);
        let mut sync_left = 64usize;

        for k in 0..n_steps {
            let base = pad + k;
            // Delayed θ, θ' at the three stage times (weights fixed per simulation).
            let mut thd = [0.0; 3];
            let mut omd = [0.0; 3];
            for (i, tap) in taps.iter().enumerate() {
                let j = (base as isize + tap.offset) as usize;
                let (a, b) = (hist[j], hist[j + 1]);
                let w = &tap.w;
                thd[i] = w[0] * a[0] + w[1] * a[1] + w[2] * b[0] + w[3] * b[1];
                omd[i] = w[0] * a[1] + w[1] * a[2] + w[2] * b[1] + w[3] * b[2];
            }
            let wk = noise.values[noise_idx];
            noise_left -= 1;
            if noise_left == 0 {
                noise_left = spn;
                noise_idx += 1;
            }
            let n_half = wk + (n - wk) * e_half;
            let n_next = wk + (n - wk) * e_full;
            // The torque's drive: n itself, or n through the second pole.
            let (drive, drive_half, drive_next) = match &second_pole {
                None => (n, n_half, n_next),
                Some(c) => {
                    let (half, next) = c.advance(n, n2, wk);
                    let now = n2;
                    n2 = next;
                    (now, half, next)
                }
            };

            // sin θ at the stage angles θ + δ from sin θ, cos θ of the step start:
            // sin(θ+δ) = s(1 − δ²/2 + δ⁴/24) + c δ(1 − δ²/6), exact to O(δ⁵) with
            // δ ≈ h θ' ≲ 1e-3. Keeps the polynomial off the step-to-step chain.
            let (s0, c0) = (sc.0, sc.1);
            let sin_at = |d: f64| -> f64 {
                let d2 = d * d;
                s0 * (1.0 - 0.5 * d2 + d2 * d2 * (1.0 / 24.0)) + c0 * d * (1.0 - d2 * (1.0 / 6.0))
            };
            // Terms of each stage that do not wait for the previous stage's result:
            // delayed feedback, integral, noise, passive stiffness.
            let pre1 = knj * drive
                - kpj * thd[0]
                - kdj * omd[0]
                - kij * integ
                - kpasj * theta
                - bpasj * omega;
            let a1 = pre1 + gj * s0;
            hist[base][2] = a1;
            if out_left == 0 {
                out_left = spo;
                let w2 = omega * omega;
                let rx = mb * db * (a1 * c0 - w2 * s0);
                let rz = rz0 - mb * db * (a1 * s0 + w2 * c0);
                cop.push(1000.0 * (grav * s0 + feet_moment - jb * a1 - hf * rx) / rz);
                com.push(1000.0 * db * s0);
            }
            out_left -= 1;

            // Stage 2: θ + hθ'/2 does not depend on a1.
            let d2 = half_h * omega;
            let i2 = integ + half_h * thd[0];
            let pre2 = knj * drive_half
                - kpj * thd[1]
                - kdj * omd[1]
                - kij * i2
                - kpasj * (theta + d2)
                - bpasj * omega
                + gj * sin_at(d2);
            let a2 = pre2 - bpasj * half_h * a1;
            // Stage 3: angle θ + (h/2)(θ' + (h/2) a1).
            let d3 = d2 + half_h * half_h * a1;
            let i3 = integ + half_h * thd[1];
            let pre3 = knj * drive_half - kpj * thd[1] - kdj * omd[1] - kij * i3 - bpasj * omega;
            let a3 = pre3 - bpasj * half_h * a2 - kpasj * (theta + d3) + gj * sin_at(d3);
            // Stage 4: angle θ + h(θ' + (h/2) a2).
            let d4 = 2.0 * d2 + h * half_h * a2;
            let i4 = integ + h * thd[1];
            let pre4 = knj * drive_next - kpj * thd[2] - kdj * omd[2] - kij * i4 - bpasj * omega;
            let a4 = pre4 - bpasj * h * a3 - kpasj * (theta + d4) + gj * sin_at(d4);

            // θ_{k+1} = θ + hθ' + h²/6 (a1 + a2 + a3); θ'_{k+1} = θ' + h/6 (a1 + 2a2 + 2a3 + a4).
            let dtheta = 2.0 * d2 + h * h6 * (a1 + a2 + a3);
            theta += dtheta;
            omega += h6 * (a1 + 2.0 * (a2 + a3) + a4);
            integ += h6 * (thd[0] + 4.0 * thd[1] + thd[2]);
            n = n_next;
            hist[base + 1][0] = theta;
            hist[base + 1][1] = omega;
            // Advance sin/cos by the same addition formula; recompute exactly every
            // 64 steps so rounding cannot accumulate.
            sync_left -= 1;
            sc = if sync_left == 0 || dtheta.abs() > 1e-2 {
                sync_left = 64;
                sin_cos(theta)
            } else {
                let d2 = dtheta * dtheta;
                let cd = 1.0 - 0.5 * d2 + d2 * d2 * (1.0 / 24.0);
                let sd = dtheta * (1.0 - d2 * (1.0 / 6.0) + d2 * d2 * (1.0 / 120.0));
                (s0 * cd + c0 * sd, c0 * cd - s0 * sd)
            };

            if theta.is_nan() || theta.abs() > fall_rad || !omega.is_finite() {
                fell_at_s = Some((k + 1) as f64 * h);
                break;
            }
        }

        Ok(Simulation {
            rate_hz: config.output_rate_hz,
            cop_ap_mm: cop,
            com_ap_mm: com,
            fell_at_s,
            seed: noise.seed,
        })
    }
}

/// The delay as whole steps m plus a fraction f of a step: the three
/// stage times' taps into the history (spec §5) and the history's padding
/// before t = 0.
/// One integration step of the noise cascade τ₂ n₂' = n − n₂ behind
/// τ_N n' = w − n with w held (docs/model.md): exact, as n's own update.
/// Over t, n₂ − w = A e^(−t/τ_N) + (n₂(0) − w − A) e^(−t/τ₂) with
/// A = (n(0) − w) τ_N/(τ_N − τ₂); equal time constants take the confluent form.
#[derive(Debug, Clone, Copy)]
struct CascadeStep {
    /// e^(−t/τ₂) at t = h/2 and h.
    second: [f64; 2],
    /// A/(n(0) − w) at both times: τ_N/(τ_N − τ₂)·(e^(−t/τ_N) − e^(−t/τ₂)),
    /// or (t/τ)·e^(−t/τ) when τ₂ = τ_N.
    cross: [f64; 2],
}

impl CascadeStep {
    fn new(tau_n: f64, tau2: f64, h: f64) -> Self {
        let times = [0.5 * h, h];
        let first = times.map(|t| (-t / tau_n).exp());
        let second = times.map(|t| (-t / tau2).exp());
        let cross = if (tau_n - tau2).abs() > 1e-9 * tau_n {
            let a = tau_n / (tau_n - tau2);
            [0, 1].map(|i| a * (first[i] - second[i]))
        } else {
            [0, 1].map(|i| times[i] / tau_n * first[i])
        };
        CascadeStep { second, cross }
    }

    /// n₂ at half a step and a whole one from n, n₂ at the step's start.
    #[inline]
    fn advance(&self, n: f64, n2: f64, w: f64) -> (f64, f64) {
        let at = |i: usize| w + (n - w) * self.cross[i] + (n2 - w) * self.second[i];
        (at(0), at(1))
    }
}

fn delay_taps(delay_s: f64, h: f64) -> ([DelayTap; 3], usize) {
    let d = delay_s / h;
    let mut m = (d + 1e-9).floor() as usize;
    let mut f = d - m as f64;
    if f < 1e-9 {
        f = 0.0;
    }
    if f > 1.0 - 1e-9 {
        m += 1;
        f = 0.0;
    }
    let taps = [
        DelayTap::new(0.0, m, f, h),
        DelayTap::new(0.5, m, f, h),
        DelayTap::new(1.0, m, f, h),
    ];
    (taps, m + 2)
}

/// The equilibrium (θ₀, ∫θ) for the noise's first value `n0`: with K_I the
/// integral holds the noise torque; without it the body leans where the
/// stiffness `[K_P + K_pas, K_I, K_N]` (per radian) balances it against
/// gravity `grav` (Newton on K θ − G sin θ = K_N n0, the exact static lean).
fn equilibrium(n0: f64, [k_total, ki, kn]: [f64; 3], grav: f64) -> (f64, f64) {
    if ki > 0.0 {
        return (0.0, kn * n0 / ki);
    }
    let mut th = 0.0;
    if k_total > grav {
        th = kn * n0 / (k_total - grav);
        for _ in 0..3 {
            let g = k_total * th - grav * th.sin() - kn * n0;
            let dg = k_total - grav * th.cos();
            th -= g / dg;
        }
    }
    (th, 0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn short(seed: u64, duration_s: f64) -> SimConfig {
        SimConfig {
            duration_s,
            seed,
            ..SimConfig::default()
        }
    }

    #[test]
    fn polynomial_sin_cos_match_libm() {
        for i in -300..=300 {
            let x = i as f64 * 0.001;
            let (s, c) = sin_cos(x);
            assert!((s - x.sin()).abs() < 1e-15, "{x}");
            assert!((c - x.cos()).abs() < 1e-15, "{x}");
        }
    }

    #[test]
    fn hermite_taps_reproduce_cubics() {
        // A cubic and its derivative are reproduced exactly by cubic Hermite.
        let h = 0.01;
        let y = |t: f64| 1.0 + 2.0 * t - 3.0 * t * t + 5.0 * t * t * t;
        let dy = |t: f64| 2.0 - 6.0 * t + 15.0 * t * t;
        let (m, f) = (17usize, 0.1);
        for c in [0.0, 0.5, 1.0] {
            let tap = DelayTap::new(c, m, f, h);
            let k = 100isize;
            let j = k + tap.offset;
            let tj = j as f64 * h;
            let v =
                tap.w[0] * y(tj) + tap.w[1] * dy(tj) + tap.w[2] * y(tj + h) + tap.w[3] * dy(tj + h);
            let t_delayed = (k as f64 + c) * h - (m as f64 + f) * h;
            assert!(
                (v - y(t_delayed)).abs() < 1e-12,
                "c={c}: {v} vs {}",
                y(t_delayed)
            );
        }
    }

    #[test]
    fn output_length_and_rate() {
        let s = simulate(
            &ControlParams::center_normal(),
            &Body::default(),
            &short(1, 30.0),
        )
        .unwrap();
        assert_eq!(s.cop_ap_mm.len(), 3000);
        assert!(!s.fell());
        let half = SimConfig {
            output_rate_hz: 50.0,
            ..short(1, 30.0)
        };
        let s2 = simulate(&ControlParams::center_normal(), &Body::default(), &half).unwrap();
        assert_eq!(s2.cop_ap_mm.len(), 1500);
        // Decimated output is a subsequence of the full-rate one.
        assert_eq!(s2.cop_ap_mm[10], s.cop_ap_mm[20]);
    }

    #[test]
    fn reproducible_and_seed_dependent() {
        let p = ControlParams::center_normal();
        let a = simulate(&p, &Body::default(), &short(3, 20.0)).unwrap();
        let b = simulate(&p, &Body::default(), &short(3, 20.0)).unwrap();
        let c = simulate(&p, &Body::default(), &short(4, 20.0)).unwrap();
        assert_eq!(a.cop_ap_mm, b.cop_ap_mm);
        assert_ne!(a.cop_ap_mm, c.cop_ap_mm);
    }

    #[test]
    fn low_stiffness_falls_and_reports_when() {
        let p = ControlParams {
            kp: 0.9 * Body::default().gravity_stiffness_nm_per_deg(),
            ..ControlParams::center_normal()
        };
        let s = simulate(&p, &Body::default(), &short(1, 100.0)).unwrap();
        let t = s.fell_at_s.expect("must fall");
        assert!(t > 0.0 && t < 100.0);
        assert!(s.cop_ap_mm.iter().all(|x| x.is_finite()));
        assert!(s.duration_s() <= t + 0.01);
    }

    #[test]
    fn no_noise_means_no_sway() {
        let p = ControlParams {
            kn: 0.0,
            ..ControlParams::center_normal()
        };
        let s = simulate(&p, &Body::default(), &short(1, 10.0)).unwrap();
        let expected = 1000.0 * 2.01 * 9.81 * 0.052 / ((76.0 + 2.01) * 9.81);
        for x in &s.cop_ap_mm {
            assert!((x - expected).abs() < 1e-12);
        }
    }

    #[test]
    fn starts_at_equilibrium_without_integral() {
        let p = ControlParams {
            ki: 0.0,
            ..ControlParams::center_normal()
        };
        // With the noise frozen at n(0) the body must stay at its initial lean.
        let mut noise = NoiseSequence::generate(5, 1000);
        let n0 = noise.initial_z * (0.01f64 / 200.0).sqrt();
        for v in noise.values.iter_mut() {
            *v = n0;
        }
        let cfg = short(5, 10.0);
        let s = simulate_with_noise(&p, &Body::default(), &cfg, &noise).unwrap();
        let first = s.com_ap_mm[0];
        assert!(first.abs() > 0.0);
        for x in &s.com_ap_mm {
            assert!((x - first).abs() < 1e-9 * first.abs().max(1e-6));
        }
    }

    #[test]
    fn starts_at_equilibrium_with_integral() {
        let p = ControlParams::center_normal();
        let mut noise = NoiseSequence::generate(6, 1000);
        let n0 = noise.initial_z * (0.01f64 / 200.0).sqrt();
        for v in noise.values.iter_mut() {
            *v = n0;
        }
        let s = simulate_with_noise(&p, &Body::default(), &short(6, 10.0), &noise).unwrap();
        for x in &s.com_ap_mm {
            assert!(x.abs() < 1e-9);
        }
    }
}
