//! The single-link body (spec §1): the paper's adult, or one derived from a
//! subject's height and mass, and its valid ranges.

use super::error::ModelError;
use serde::{Deserialize, Serialize};

/// Degrees → radians factor; gains on the wire are per degree (spec, units).
pub(crate) const PER_DEG_TO_PER_RAD: f64 = 180.0 / std::f64::consts::PI;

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
