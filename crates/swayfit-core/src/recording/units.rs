//! Length and time units of a recording's columns: from the header, as
//! given, or assumed (spec §7). A leaf: the errors name units, not the reverse.

use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// Length unit of a COP column.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(example = json!("cm")))]
#[serde(rename_all = "lowercase")]
pub enum Units {
    Mm,
    Cm,
    M,
}

impl Units {
    /// Multiplier to millimetres.
    pub fn to_mm(self) -> f64 {
        match self {
            Units::Mm => 1.0,
            Units::Cm => 10.0,
            Units::M => 1000.0,
        }
    }

    /// Wire name.
    pub fn as_str(self) -> &'static str {
        match self {
            Units::Mm => "mm",
            Units::Cm => "cm",
            Units::M => "m",
        }
    }
}

impl fmt::Display for Units {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for Units {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim().to_ascii_lowercase().as_str() {
            "mm" => Ok(Units::Mm),
            "cm" => Ok(Units::Cm),
            "m" => Ok(Units::M),
            _ => Err(format!("unknown units '{s}': expected mm, cm or m")),
        }
    }
}

/// Unit of a time column.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(example = json!("ms")))]
#[serde(rename_all = "lowercase")]
pub enum TimeUnits {
    S,
    Ms,
    Us,
}

impl TimeUnits {
    /// Multiplier to seconds.
    pub fn to_s(self) -> f64 {
        match self {
            TimeUnits::S => 1.0,
            TimeUnits::Ms => 1e-3,
            TimeUnits::Us => 1e-6,
        }
    }

    /// Wire name.
    pub fn as_str(self) -> &'static str {
        match self {
            TimeUnits::S => "s",
            TimeUnits::Ms => "ms",
            TimeUnits::Us => "us",
        }
    }
}

impl fmt::Display for TimeUnits {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for TimeUnits {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim().to_lowercase().as_str() {
            "s" | "sec" | "seconds" => Ok(TimeUnits::S),
            "ms" | "msec" | "milliseconds" => Ok(TimeUnits::Ms),
            "us" | "µs" | "usec" | "microseconds" => Ok(TimeUnits::Us),
            _ => Err(format!("unknown time units '{s}': expected s, ms or us")),
        }
    }
}

/// Time units a column name states: `Time[ms]`, `time_ms`, `t (s)`, `msec`.
pub(super) fn time_units_from_name(name: &str) -> Option<TimeUnits> {
    if let (Some(a), Some(b)) = (name.find(['[', '(']), name.rfind([']', ')']))
        && b > a
        && let Ok(u) = name[a + 1..b].parse()
    {
        return Some(u);
    }
    tokens(name).iter().rev().find_map(|t| match t.as_str() {
        "ms" | "msec" | "milliseconds" => Some(TimeUnits::Ms),
        "us" | "usec" | "microseconds" => Some(TimeUnits::Us),
        "s" | "sec" | "seconds" => Some(TimeUnits::S),
        _ => None,
    })
}

/// Unit of a plate's moment columns (the COP is M / Fz).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(example = json!("Nmm")))]
pub enum MomentUnits {
    Nm,
    Ncm,
    Nmm,
}

impl MomentUnits {
    /// All of them, largest first.
    pub const ALL: [MomentUnits; 3] = [MomentUnits::Nm, MomentUnits::Ncm, MomentUnits::Nmm];

    /// Multiplier to N·mm.
    pub fn to_nmm(self) -> f64 {
        match self {
            MomentUnits::Nm => 1000.0,
            MomentUnits::Ncm => 10.0,
            MomentUnits::Nmm => 1.0,
        }
    }

    /// Wire name (`moment_units=Nmm`).
    pub fn as_str(self) -> &'static str {
        match self {
            MomentUnits::Nm => "Nm",
            MomentUnits::Ncm => "Ncm",
            MomentUnits::Nmm => "Nmm",
        }
    }

    /// As a reader writes it: N·m, N·cm, N·mm.
    pub fn words(self) -> &'static str {
        match self {
            MomentUnits::Nm => "N·m",
            MomentUnits::Ncm => "N·cm",
            MomentUnits::Nmm => "N·mm",
        }
    }
}

impl fmt::Display for MomentUnits {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for MomentUnits {
    type Err = String;
    /// `Nm`, `N.m`, `N·m`, `N*m`, `N m` and the same for cm and mm, any case.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let plain: String = s
            .trim()
            .chars()
            .filter(|c| c.is_ascii_alphanumeric())
            .collect::<String>()
            .to_ascii_lowercase();
        match plain.as_str() {
            "nm" => Ok(MomentUnits::Nm),
            "ncm" => Ok(MomentUnits::Ncm),
            "nmm" => Ok(MomentUnits::Nmm),
            _ => Err(format!(
                "unknown moment units '{s}': expected Nm, Ncm or Nmm"
            )),
        }
    }
}

/// Where the units came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(example = json!("header")))]
#[serde(rename_all = "lowercase")]
pub enum UnitsSource {
    /// The column's header named them.
    Header,
    /// The caller gave them.
    Given,
    /// Nothing said; millimetres were assumed.
    Assumed,
}

/// Units a column name states: `[cm]`, `(mm)` or a trailing `_m` token.
pub(super) fn units_from_name(name: &str) -> Option<Units> {
    if let (Some(a), Some(b)) = (name.find(['[', '(']), name.rfind([']', ')']))
        && b > a
        && let Ok(u) = name[a + 1..b].parse()
    {
        return Some(u);
    }
    let t = tokens(name);
    if t.len() >= 2
        && let Some(u) = t.last().and_then(|s| s.parse().ok())
    {
        return Some(u);
    }
    None
}

/// The units to apply: an explicit choice wins (with a warning when the
/// header disagrees); else the header's name, else a units row, else mm.
pub(super) fn resolve_units(
    given: Option<Units>,
    column: &str,
    units_row: Option<&str>,
    warnings: &mut Vec<String>,
) -> (Units, UnitsSource) {
    let stated = units_from_name(column).or_else(|| units_row.and_then(|u| u.parse().ok()));
    match (given, stated) {
        (Some(g), Some(h)) => {
            if g != h {
                warnings.push(format!(
                    "the header says {h} for '{column}' but units={g} was given; using {g}"
                ));
            }
            (g, UnitsSource::Given)
        }
        (Some(g), None) => (g, UnitsSource::Given),
        (None, Some(h)) => (h, UnitsSource::Header),
        (None, None) => {
            warnings.push(format!(
                "no units in the header of '{column}' and none given; assumed mm"
            ));
            (Units::Mm, UnitsSource::Assumed)
        }
    }
}

/// The alphanumeric tokens of a name, lower case.
pub(super) fn tokens(name: &str) -> Vec<String> {
    name.split(|c: char| !c.is_ascii_alphanumeric())
        .filter(|t| !t.is_empty())
        .map(|t| t.to_ascii_lowercase())
        .collect()
}
