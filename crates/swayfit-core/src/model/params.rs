//! Parameters of the body, the controller and the simulation (spec §1, §2, §4, §5).

use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// Degrees → radians factor; gains on the wire are per degree (spec, units).
pub(crate) const PER_DEG_TO_PER_RAD: f64 = 180.0 / std::f64::consts::PI;

/// Why a parameter set cannot be simulated.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModelError {
    /// A parameter is negative, zero where it must be positive, or not finite.
    #[error("{name} = {value} is invalid: {reason}")]
    InvalidParameter {
        name: &'static str,
        value: f64,
        reason: String,
    },
    /// The requested record is too short to say anything about sway.
    #[error("duration {duration_s} s is too short: at least {min_s} s is needed")]
    DurationTooShort { duration_s: f64, min_s: f64 },
    /// The output rate does not divide the integration grid.
    #[error(
        "output rate {rate_hz} Hz is not compatible with the step {step_s} s: 1/(rate·step) must be a whole number"
    )]
    IncompatibleRate { rate_hz: f64, step_s: f64 },
}

fn check(name: &'static str, value: f64, positive: bool) -> Result<(), ModelError> {
    if !value.is_finite() {
        return Err(ModelError::InvalidParameter {
            name,
            value,
            reason: "must be a finite number".into(),
        });
    }
    if positive && value <= 0.0 {
        return Err(ModelError::InvalidParameter {
            name,
            value,
            reason: "must be greater than zero".into(),
        });
    }
    if value < 0.0 {
        return Err(ModelError::InvalidParameter {
            name,
            value,
            reason: "must not be negative".into(),
        });
    }
    Ok(())
}

/// Heights a body is derived from, m (adults, with a margin).
pub const SUBJECT_HEIGHT_RANGE_M: [f64; 2] = [1.0, 2.5];

/// Masses a body is derived from, kg.
pub const SUBJECT_MASS_RANGE_KG: [f64; 2] = [20.0, 250.0];

/// Anthropometry of the single-link body. Defaults: the paper's adult male.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(default, deny_unknown_fields)]
#[cfg_attr(feature = "openapi", schema(example = json!(Body::default())))]
pub struct Body {
    /// J_B, moment of inertia about the ankle axis, kg·m².
    pub inertia_kg_m2: f64,
    /// m_B, body mass without the feet, kg.
    pub mass_kg: f64,
    /// m_F, mass of both feet, kg.
    pub feet_mass_kg: f64,
    /// d_B, height of the body's centre of mass above the ankle axis, m.
    pub com_height_m: f64,
    /// h_F, height of the ankle axis above the ground, m.
    pub ankle_height_m: f64,
    /// d_F, forward distance from the ankle axis to the feet's centre of mass, m.
    pub feet_com_forward_m: f64,
    /// g, gravitational acceleration, m/s².
    pub gravity_m_s2: f64,
}

impl Default for Body {
    fn default() -> Self {
        Body {
            inertia_kg_m2: 66.0,
            mass_kg: 76.0,
            feet_mass_kg: 2.01,
            com_height_m: 0.87,
            ankle_height_m: 0.085,
            feet_com_forward_m: 0.052,
            gravity_m_s2: 9.81,
        }
    }
}

impl Body {
    /// m_B g d_B in Nm/rad: the gravitational stiffness a controller must beat.
    pub fn gravity_stiffness_nm_per_rad(&self) -> f64 {
        self.mass_kg * self.gravity_m_s2 * self.com_height_m
    }

    /// m_B g d_B in Nm/deg (≈ 11.32 for the default body, spec §4).
    pub fn gravity_stiffness_nm_per_deg(&self) -> f64 {
        self.gravity_stiffness_nm_per_rad() / PER_DEG_TO_PER_RAD
    }

    /// The body of a subject of `height_m` and `mass_kg` from anthropometric
    /// tables: Winter (2009), *Biomechanics and Motor Control of Human
    /// Movement*, 4th ed., Table 4.1 and Fig. 4.1 (Dempster's segments): both
    /// feet 2 × 1.45 % of the mass, the ankle axis at 0.039 H, the centre of
    /// mass of shanks, thighs and HAT at 0.550 H, so d_B = 0.511 H. The
    /// inertia keeps the paper's ratio J_B = 1.147 m_B d_B², and the feet's
    /// centre of mass lies 0.0305 H ahead of the ankle (it only shifts the
    /// mean COP). A 1.70-m, 78.3-kg subject gets the paper's body to 1 %.
    pub fn from_height_mass(height_m: f64, mass_kg: f64) -> Result<Body, ModelError> {
        let bad = |name: &'static str, value: f64, range: &str| ModelError::InvalidParameter {
            name,
            value,
            reason: format!("must be within {range}"),
        };
        let [h_lo, h_hi] = SUBJECT_HEIGHT_RANGE_M;
        if !(height_m.is_finite() && (h_lo..=h_hi).contains(&height_m)) {
            return Err(bad("subject.height_m", height_m, "1.0–2.5 m"));
        }
        let [m_lo, m_hi] = SUBJECT_MASS_RANGE_KG;
        if !(mass_kg.is_finite() && (m_lo..=m_hi).contains(&mass_kg)) {
            return Err(bad("subject.mass_kg", mass_kg, "20–250 kg"));
        }
        let feet = 2.0 * 0.0145 * mass_kg;
        let body = mass_kg - feet;
        let com = 0.511 * height_m;
        Ok(Body {
            inertia_kg_m2: 1.147 * body * com * com,
            mass_kg: body,
            feet_mass_kg: feet,
            com_height_m: com,
            ankle_height_m: 0.039 * height_m,
            feet_com_forward_m: 0.0305 * height_m,
            gravity_m_s2: Body::default().gravity_m_s2,
        })
    }

    /// Valid ranges, far around any standing adult's (the same in the
    /// OpenAPI schema): (name, value, low, high).
    fn ranges(&self) -> [(&'static str, f64, f64, f64); 7] {
        let values = [
            self.inertia_kg_m2,
            self.mass_kg,
            self.feet_mass_kg,
            self.com_height_m,
            self.ankle_height_m,
            self.feet_com_forward_m,
            self.gravity_m_s2,
        ];
        std::array::from_fn(|i| {
            let (name, lo, hi) = Body::RANGES[i];
            (name, values[i], lo, hi)
        })
    }

    /// Each field's valid range, far around any standing adult's (the
    /// OpenAPI schema's bounds come from here): (field, low, high).
    pub const RANGES: [(&'static str, f64, f64); 7] = [
        ("body.inertia_kg_m2", 1.0, 500.0),
        ("body.mass_kg", 10.0, 300.0),
        ("body.feet_mass_kg", 0.0, 20.0),
        ("body.com_height_m", 0.2, 2.0),
        ("body.ankle_height_m", 0.0, 0.3),
        ("body.feet_com_forward_m", -0.3, 0.3),
        ("body.gravity_m_s2", 1.0, 30.0),
    ];

    /// Checks that every quantity is physical and within its range.
    pub fn validate(&self) -> Result<(), ModelError> {
        for (name, value, lo, hi) in self.ranges() {
            if !(value.is_finite() && (lo..=hi).contains(&value)) {
                return Err(ModelError::InvalidParameter {
                    name,
                    value,
                    reason: format!("must be within {lo}–{hi}"),
                });
            }
        }
        Ok(())
    }
}

/// Controller and disturbance parameters, in the paper's units (gains per degree).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
#[cfg_attr(feature = "openapi", schema(example = json!(ControlParams::center_normal())))]
pub struct ControlParams {
    /// K_P, proportional gain, Nm/deg.
    pub kp: f64,
    /// K_D, derivative gain, Nm·s/deg.
    pub kd: f64,
    /// K_I, integral gain, Nm/(s·deg).
    pub ki: f64,
    /// τ_d, feedback time delay, s.
    pub delay: f64,
    /// K_N, noise-torque gain, Nm (Var(T_d) = K_N² Δt / 2τ_N).
    pub kn: f64,
    /// K_pas, passive (undelayed) stiffness, Nm/deg.
    #[serde(default)]
    pub kpas: f64,
    /// B_pas, passive (undelayed) damping, Nm·s/deg.
    #[serde(default)]
    pub bpas: f64,
}

impl Default for ControlParams {
    fn default() -> Self {
        Self::center_normal()
    }
}

impl ControlParams {
    /// Young adults' centre-normal set (spec §4).
    pub const fn center_normal() -> Self {
        ControlParams {
            kp: 16.7,
            kd: 4.83,
            ki: 0.60,
            delay: 0.171,
            kn: 462.0,
            kpas: 0.0,
            bpas: 0.0,
        }
    }

    /// The paper's estimate for elderly subjects (spec §4).
    pub const fn elderly() -> Self {
        ControlParams {
            kp: 19.7,
            kd: 6.18,
            ki: 0.60,
            delay: 0.165,
            kn: 693.0,
            kpas: 0.0,
            bpas: 0.0,
        }
    }

    /// These gains for another body: K_P, K_D, K_I, K_pas, B_pas and K_N
    /// scaled by its gravitational stiffness m_B g d_B relative to the
    /// paper's body, so K_P/(m g d) and the sway amplitude stay as they are.
    /// (Centre-normal's K_P 16.7 makes a small subject's loop unstable.)
    pub fn scaled_to(&self, body: &Body) -> ControlParams {
        let r =
            body.gravity_stiffness_nm_per_rad() / Body::default().gravity_stiffness_nm_per_rad();
        ControlParams {
            kp: self.kp * r,
            kd: self.kd * r,
            ki: self.ki * r,
            kn: self.kn * r,
            kpas: self.kpas * r,
            bpas: self.bpas * r,
            delay: self.delay,
        }
    }

    /// Value of one named parameter.
    pub fn get(&self, name: ParamName) -> f64 {
        match name {
            ParamName::Kp => self.kp,
            ParamName::Kd => self.kd,
            ParamName::Ki => self.ki,
            ParamName::Delay => self.delay,
            ParamName::Kn => self.kn,
            ParamName::Kpas => self.kpas,
            ParamName::Bpas => self.bpas,
        }
    }

    /// Sets one named parameter.
    pub fn set(&mut self, name: ParamName, value: f64) {
        match name {
            ParamName::Kp => self.kp = value,
            ParamName::Kd => self.kd = value,
            ParamName::Ki => self.ki = value,
            ParamName::Delay => self.delay = value,
            ParamName::Kn => self.kn = value,
            ParamName::Kpas => self.kpas = value,
            ParamName::Bpas => self.bpas = value,
        }
    }

    /// Checks signs and finiteness, and that the delay spans ≥ 2 steps (spec §5).
    /// Stability is not checked here: only a simulation decides it (spec §4).
    pub fn validate(&self, step_s: f64) -> Result<(), ModelError> {
        for name in ParamName::ALL {
            let v = self.get(name);
            check(name.as_str(), v, name == ParamName::Delay)?;
            let max = name.max();
            if v > max {
                return Err(ModelError::InvalidParameter {
                    name: name.as_str(),
                    value: v,
                    reason: format!("must not exceed {max} {} (valid 0–{max})", name.unit()),
                });
            }
        }
        if self.delay < 2.0 * step_s - 1e-12 {
            return Err(ModelError::InvalidParameter {
                name: "delay",
                value: self.delay,
                reason: format!(
                    "must be at least two integration steps ({} s)",
                    2.0 * step_s
                ),
            });
        }
        Ok(())
    }
}

/// The seven model parameters by name, as used on the wire and in `--free`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(example = json!("kp")))]
#[serde(rename_all = "lowercase")]
pub enum ParamName {
    Kp,
    Kd,
    Ki,
    Delay,
    Kn,
    Kpas,
    Bpas,
}

impl ParamName {
    /// All seven, in the spec's order.
    pub const ALL: [ParamName; 7] = [
        ParamName::Kp,
        ParamName::Kd,
        ParamName::Ki,
        ParamName::Delay,
        ParamName::Kn,
        ParamName::Kpas,
        ParamName::Bpas,
    ];

    /// Wire name (`kp`, `delay`, …).
    pub fn as_str(self) -> &'static str {
        match self {
            ParamName::Kp => "kp",
            ParamName::Kd => "kd",
            ParamName::Ki => "ki",
            ParamName::Delay => "delay",
            ParamName::Kn => "kn",
            ParamName::Kpas => "kpas",
            ParamName::Bpas => "bpas",
        }
    }

    /// Largest accepted value (far beyond any standing human's, so a typo or
    /// a fuzzer's 1e308 is refused instead of simulated into NaN).
    pub fn max(self) -> f64 {
        match self {
            ParamName::Kp | ParamName::Kpas => 1000.0,
            ParamName::Kd | ParamName::Bpas => 500.0,
            ParamName::Ki => 100.0,
            ParamName::Delay => 2.0,
            ParamName::Kn => 100_000.0,
        }
    }

    /// The valid range at the model's step (the OpenAPI schema's bounds).
    pub fn range(self) -> [f64; 2] {
        [self.lower_bound(STEP_S), self.max()]
    }

    /// Smallest valid value at a simulation step of `step_s` s: the delay
    /// spans at least two steps (spec §5), the gains may reach zero.
    pub fn lower_bound(self, step_s: f64) -> f64 {
        match self {
            ParamName::Delay => 2.0 * step_s,
            _ => 0.0,
        }
    }

    /// Unit of the parameter on the wire.
    pub fn unit(self) -> &'static str {
        match self {
            ParamName::Kp | ParamName::Kpas => "Nm/deg",
            ParamName::Kd | ParamName::Bpas => "Nm s/deg",
            ParamName::Ki => "Nm/(s deg)",
            ParamName::Delay => "s",
            ParamName::Kn => "Nm",
        }
    }
}

impl fmt::Display for ParamName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for ParamName {
    type Err = String;
    /// Accepts `kp`, `KP`, `K_P`, `tau_d`, `delay`, … case-insensitively.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let k: String = s
            .chars()
            .filter(|c| *c != '_' && *c != '-')
            .collect::<String>()
            .to_ascii_lowercase();
        Ok(match k.as_str() {
            "kp" => ParamName::Kp,
            "kd" => ParamName::Kd,
            "ki" => ParamName::Ki,
            "delay" | "taud" | "tau" | "td" => ParamName::Delay,
            "kn" => ParamName::Kn,
            "kpas" => ParamName::Kpas,
            "bpas" => ParamName::Bpas,
            _ => {
                return Err(format!(
                    "unknown parameter '{s}': expected one of kp, kd, ki, delay, kn, kpas, bpas"
                ));
            }
        })
    }
}

/// Named parameter sets (Maurer & Peterka 2005).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(example = json!("center-normal")))]
#[serde(rename_all = "kebab-case")]
pub enum Preset {
    CenterNormal,
    Elderly,
}

impl Preset {
    /// The preset's parameters.
    pub fn params(self) -> ControlParams {
        match self {
            Preset::CenterNormal => ControlParams::center_normal(),
            Preset::Elderly => ControlParams::elderly(),
        }
    }

    /// Wire name.
    pub fn as_str(self) -> &'static str {
        match self {
            Preset::CenterNormal => "center-normal",
            Preset::Elderly => "elderly",
        }
    }
}

impl FromStr for Preset {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "center-normal" | "center_normal" | "centre-normal" => Ok(Preset::CenterNormal),
            "elderly" => Ok(Preset::Elderly),
            _ => Err(format!(
                "unknown preset '{s}': expected center-normal or elderly"
            )),
        }
    }
}

/// Parameters as a preset plus any that differ from it (the CLI's
/// `--preset --kp …` flags, the API's `start` and `params`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
#[cfg_attr(feature = "openapi", schema(as = ParamsInput, example = json!({"preset": "center-normal", "kp": 18.0})))]
pub struct ParamOverrides {
    /// Preset the unset parameters come from (default center-normal).
    pub preset: Option<Preset>,
    /// K_P, Nm/deg.
    pub kp: Option<f64>,
    /// K_D, Nm s/deg.
    pub kd: Option<f64>,
    /// K_I, Nm/(s deg).
    pub ki: Option<f64>,
    /// Time delay τ_d, s.
    pub delay: Option<f64>,
    /// Noise gain K_N, Nm.
    pub kn: Option<f64>,
    /// Passive stiffness K_pas, Nm/deg.
    pub kpas: Option<f64>,
    /// Passive damping B_pas, Nm s/deg.
    pub bpas: Option<f64>,
}

impl ParamOverrides {
    /// The preset's parameters with the given ones set.
    pub fn resolve(&self) -> ControlParams {
        let mut p = self.preset.unwrap_or(Preset::CenterNormal).params();
        for (name, v) in [
            (ParamName::Kp, self.kp),
            (ParamName::Kd, self.kd),
            (ParamName::Ki, self.ki),
            (ParamName::Delay, self.delay),
            (ParamName::Kn, self.kn),
            (ParamName::Kpas, self.kpas),
            (ParamName::Bpas, self.bpas),
        ] {
            if let Some(v) = v {
                p.set(name, v);
            }
        }
        p
    }
}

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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn anthropometry_reproduces_the_paper_s_body() {
        let b = Body::from_height_mass(1.70, 78.3).unwrap();
        let d = Body::default();
        for (x, y) in [
            (b.mass_kg, d.mass_kg),
            (b.com_height_m, d.com_height_m),
            (b.inertia_kg_m2, d.inertia_kg_m2),
        ] {
            assert!((x / y - 1.0).abs() < 0.01, "{x} vs {y}");
        }
        assert!(matches!(
            Body::from_height_mass(0.5, 70.0),
            Err(ModelError::InvalidParameter {
                name: "subject.height_m",
                ..
            })
        ));
        // The BDS subject 1 (157.5 cm, 54.2 kg) is a smaller body.
        let s = Body::from_height_mass(1.575, 54.2).unwrap();
        assert!(s.gravity_stiffness_nm_per_deg() < 0.7 * d.gravity_stiffness_nm_per_deg());
    }

    #[test]
    fn gravity_stiffness_matches_spec() {
        let b = Body::default();
        assert!((b.gravity_stiffness_nm_per_deg() - 11.32).abs() < 0.01);
    }

    #[test]
    fn validation_names_the_parameter() {
        let mut p = ControlParams::center_normal();
        p.kd = -1.0;
        let e = p.validate(0.01).unwrap_err();
        assert!(matches!(e, ModelError::InvalidParameter { name: "kd", .. }));
        p.kd = 4.0;
        p.delay = 0.015;
        assert!(matches!(
            p.validate(0.01),
            Err(ModelError::InvalidParameter { name: "delay", .. })
        ));
        p.delay = 0.02;
        assert!(p.validate(0.01).is_ok());
        p.kn = f64::NAN;
        assert!(p.validate(0.01).is_err());
    }

    #[test]
    fn sim_config_checks() {
        let c = SimConfig {
            duration_s: 0.5,
            ..SimConfig::default()
        };
        assert!(matches!(
            c.validate(),
            Err(ModelError::DurationTooShort { .. })
        ));
        let c = SimConfig {
            output_rate_hz: 30.0,
            ..SimConfig::default()
        };
        assert!(matches!(
            c.validate(),
            Err(ModelError::IncompatibleRate { .. })
        ));
        let c = SimConfig {
            output_rate_hz: 50.0,
            ..SimConfig::default()
        };
        assert_eq!(c.steps_per_output().unwrap(), 2);
    }

    #[test]
    fn param_names_parse() {
        assert_eq!("K_P".parse::<ParamName>().unwrap(), ParamName::Kp);
        assert_eq!("tau_d".parse::<ParamName>().unwrap(), ParamName::Delay);
        assert!("kx".parse::<ParamName>().is_err());
    }
}
