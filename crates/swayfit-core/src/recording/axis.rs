//! The two axes of the plate and which of the plate's axes is AP: the
//! types every reader and answer names ([`Axis`], [`PlateAxes`]); which
//! columns hold each axis' COP is [`super::plate_columns`].

use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// The axis a recording's COP is analysed along.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(example = json!("ap")))]
#[serde(rename_all = "lowercase")]
pub enum Axis {
    /// Anterior–posterior: the sagittal plane the model describes (spec §1).
    #[default]
    Ap,
    /// Medio-lateral: the same model in the frontal plane, descriptive there.
    Ml,
}

impl Axis {
    /// Wire name.
    pub fn as_str(self) -> &'static str {
        match self {
            Axis::Ap => "ap",
            Axis::Ml => "ml",
        }
    }

    /// The axis in words, as reports write it.
    pub fn words(self) -> &'static str {
        match self {
            Axis::Ap => "anterior–posterior",
            Axis::Ml => "medio-lateral",
        }
    }

    /// The other axis.
    pub fn other(self) -> Axis {
        match self {
            Axis::Ap => Axis::Ml,
            Axis::Ml => Axis::Ap,
        }
    }

    /// The plate's horizontal axis it lies on under `axes`.
    pub(super) fn plate_letter(self, axes: PlateAxes) -> char {
        match (self, axes) {
            (Axis::Ap, PlateAxes::XAp) | (Axis::Ml, PlateAxes::YAp) => 'x',
            (Axis::Ml, PlateAxes::XAp) | (Axis::Ap, PlateAxes::YAp) => 'y',
        }
    }

    /// The token that names it.
    pub(super) fn token(self) -> &'static str {
        self.as_str()
    }
}

impl fmt::Display for Axis {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for Axis {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim().to_ascii_lowercase().as_str() {
            "ap" => Ok(Axis::Ap),
            "ml" => Ok(Axis::Ml),
            _ => Err(format!("unknown axis '{s}': expected ap or ml")),
        }
    }
}

/// Which of the plate's horizontal axes is anterior–posterior: vendors
/// differ, and a file does not say. `x-ap` (the default): AMTI, Kistler,
/// BDS and most C3D plates; `y-ap`: Bertec, whose y points forward.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(example = json!("x-ap")))]
pub enum PlateAxes {
    /// AP on the plate's x, ML on its y (AMTI, Kistler, BDS).
    #[default]
    #[serde(rename = "x-ap")]
    XAp,
    /// AP on the plate's y, ML on its x (Bertec).
    #[serde(rename = "y-ap")]
    YAp,
}

impl PlateAxes {
    /// Wire name.
    pub fn as_str(self) -> &'static str {
        match self {
            PlateAxes::XAp => "x-ap",
            PlateAxes::YAp => "y-ap",
        }
    }

    /// The convention in words, with the vendors that follow it.
    pub fn words(self) -> &'static str {
        match self {
            PlateAxes::XAp => "AP on the plate's x (AMTI, Kistler, BDS)",
            PlateAxes::YAp => "AP on the plate's y (Bertec)",
        }
    }
}

impl fmt::Display for PlateAxes {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for PlateAxes {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim().to_ascii_lowercase().as_str() {
            "x-ap" => Ok(PlateAxes::XAp),
            "y-ap" => Ok(PlateAxes::YAp),
            _ => Err(format!(
                "unknown axes '{s}': expected x-ap (AMTI, Kistler, BDS) or y-ap (Bertec)"
            )),
        }
    }
}
