//! The controller's parameters (spec §2, §4): values, names, presets and
//! the overrides a request gives.

use super::body::Body;
use super::config::STEP_S;
use super::error::{ModelError, check};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// Largest τ₂, s: a 0.64-Hz corner, below which the noise pole would be
/// the sway itself rather than its high-frequency fall (docs/model.md).
pub const TAU2_MAX_S: f64 = 0.25;

/// Where a free τ₂ starts when the start point has none, s: the median of
/// the subject-shared τ₂ on the firm BDS trials (docs/model.md).
pub const TAU2_START_S: f64 = 0.035;

/// A τ₂ below which the second pole is negligible, s: its corner is above
/// 80 Hz and it changes the power at 10 Hz by under 2 %; a fit that ends
/// there has found no second pole (its lower bound, 0, in effect).
pub const TAU2_NEGLIGIBLE_S: f64 = 0.002;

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
    /// τ₂, the noise torque's second time constant, s: n(s) = w / ((τ_N s + 1)(τ₂ s + 1)),
    /// what muscle activation does to a motor-noise torque (0: the paper's
    /// single pole; docs/model.md).
    #[serde(default)]
    pub tau2: f64,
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
            tau2: 0.0,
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
            tau2: 0.0,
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
            tau2: self.tau2,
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
            ParamName::Tau2 => self.tau2,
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
            ParamName::Tau2 => self.tau2 = value,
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

/// The eight model parameters by name, as used on the wire and in `--free`.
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
    Tau2,
}

impl ParamName {
    /// All eight, in the spec's order (τ₂ last: added after the paper's seven).
    pub const ALL: [ParamName; 8] = [
        ParamName::Kp,
        ParamName::Kd,
        ParamName::Ki,
        ParamName::Delay,
        ParamName::Kn,
        ParamName::Kpas,
        ParamName::Bpas,
        ParamName::Tau2,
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
            ParamName::Tau2 => "tau2",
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
            ParamName::Tau2 => TAU2_MAX_S,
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

    /// Below this a parameter whose lower bound is 0 is at it: where its
    /// effect on the sway vanishes (τ₂), else 1e-9 of its range.
    pub fn zero_floor(self) -> f64 {
        match self {
            ParamName::Tau2 => TAU2_NEGLIGIBLE_S,
            _ => 1e-9 * self.max(),
        }
    }

    /// Unit of the parameter on the wire.
    pub fn unit(self) -> &'static str {
        match self {
            ParamName::Kp | ParamName::Kpas => "Nm/deg",
            ParamName::Kd | ParamName::Bpas => "Nm s/deg",
            ParamName::Ki => "Nm/(s deg)",
            ParamName::Delay | ParamName::Tau2 => "s",
            ParamName::Kn => "Nm",
        }
    }

    /// The unit as a column name's suffix (`kp_nm_per_deg`).
    pub fn unit_suffix(self) -> &'static str {
        match self {
            ParamName::Kp | ParamName::Kpas => "nm_per_deg",
            ParamName::Kd | ParamName::Bpas => "nms_per_deg",
            ParamName::Ki => "nm_per_deg_s",
            ParamName::Delay | ParamName::Tau2 => "s",
            ParamName::Kn => "nm",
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
            "tau2" | "taun2" => ParamName::Tau2,
            _ => {
                return Err(format!(
                    "unknown parameter '{s}': expected one of kp, kd, ki, delay, kn, kpas, bpas, tau2"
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
    /// The noise torque's second time constant τ₂, s.
    pub tau2: Option<f64>,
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
            (ParamName::Tau2, self.tau2),
        ] {
            if let Some(v) = v {
                p.set(name, v);
            }
        }
        p
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::SimConfig;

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
