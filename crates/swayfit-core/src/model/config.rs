//! The simulation's configuration (spec §5) and the model's fixed rates.

use super::error::{ModelError, check};
use serde::{Deserialize, Serialize};

/// Duration the paper simulates, s: the default of every simulation and fit.
pub const PAPER_DURATION_S: f64 = 800.0;

/// The rate the model's output and every analysis run at, Hz (spec §5, §7:
/// the paper's 100 Hz; recordings at other rates are resampled to it).
pub const ANALYSIS_RATE_HZ: f64 = 100.0;

/// τ_N, the time constant of the disturbance's low-pass, s (spec §2).
pub const NOISE_TAU_S: f64 = 100.0;

/// Integration step and hold time of the band-limited white noise, s
/// (spec §2, §5: Simulink's correlation time 0.01 s).
pub const STEP_S: f64 = 0.01;

/// The largest noise seed a request may give: 2⁵³ − 1, the largest integer
/// every JSON client (JavaScript's numbers among them) carries exactly, so
/// a seed read back from a result reruns the same noise.
pub const MAX_SEED: u64 = (1 << 53) - 1;

/// Integration and output settings (spec §5).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SimConfig {
    /// Simulated duration, s (the paper: 800).
    pub duration_s: f64,
    /// Fixed integration step h, s (the paper: 0.01).
    pub step_s: f64,
    /// Output sampling rate, Hz (the paper: 100).
    pub output_rate_hz: f64,
    /// Seed of the noise sequence.
    pub seed: u64,
    /// Hold time of the band-limited white noise, s (Simulink's correlation time: 0.01).
    pub noise_hold_s: f64,
    /// τ_N, time constant of the noise low-pass, s.
    pub noise_tau_s: f64,
    /// Lean beyond which the body is taken to have fallen, deg.
    pub fall_angle_deg: f64,
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig {
            duration_s: PAPER_DURATION_S,
            step_s: STEP_S,
            output_rate_hz: ANALYSIS_RATE_HZ,
            seed: 1,
            noise_hold_s: STEP_S,
            noise_tau_s: NOISE_TAU_S,
            fall_angle_deg: 15.0,
        }
    }
}

/// Shortest simulation accepted, s: the SDF's long region alone spans 10 s.
pub const MIN_DURATION_S: f64 = 1.0;

impl SimConfig {
    /// Integration steps per output sample.
    pub fn steps_per_output(&self) -> Result<usize, ModelError> {
        let r = 1.0 / (self.output_rate_hz * self.step_s);
        let k = r.round();
        if !r.is_finite() || k < 1.0 || (r - k).abs() > 1e-6 {
            return Err(ModelError::IncompatibleRate {
                rate_hz: self.output_rate_hz,
                step_s: self.step_s,
            });
        }
        Ok(k as usize)
    }

    /// Integration steps per noise value.
    pub fn steps_per_noise_value(&self) -> Result<usize, ModelError> {
        let r = self.noise_hold_s / self.step_s;
        let k = r.round();
        if !r.is_finite() || k < 1.0 || (r - k).abs() > 1e-6 {
            return Err(ModelError::InvalidParameter {
                name: "noise_hold_s",
                value: self.noise_hold_s,
                reason: format!("must be a whole multiple of the step {} s", self.step_s),
            });
        }
        Ok(k as usize)
    }

    /// Number of integration steps.
    pub fn steps(&self) -> usize {
        (self.duration_s / self.step_s).round() as usize
    }

    /// Checks the settings.
    pub fn validate(&self) -> Result<(), ModelError> {
        check("step_s", self.step_s, true)?;
        if self.step_s > 0.05 {
            return Err(ModelError::InvalidParameter {
                name: "step_s",
                value: self.step_s,
                reason: "must not exceed 0.05 s".into(),
            });
        }
        check("output_rate_hz", self.output_rate_hz, true)?;
        check("noise_tau_s", self.noise_tau_s, true)?;
        check("fall_angle_deg", self.fall_angle_deg, true)?;
        check("duration_s", self.duration_s, false)?;
        if self.duration_s < MIN_DURATION_S {
            return Err(ModelError::DurationTooShort {
                duration_s: self.duration_s,
                min_s: MIN_DURATION_S,
            });
        }
        if self.duration_s > 100_000.0 {
            return Err(ModelError::InvalidParameter {
                name: "duration_s",
                value: self.duration_s,
                reason: "must not exceed 100000 s".into(),
            });
        }
        self.steps_per_output()?;
        self.steps_per_noise_value()?;
        Ok(())
    }
}
