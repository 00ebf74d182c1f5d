//! Length units of the COP column: from the header, as given, or assumed;
//! and the plausibility check that catches a wrong guess (spec §7).

use super::columns::tokens;
use super::error::RecordingError;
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

/// Quiet-stance sway RMS, mm: rarely below 0.5 (a cm file read as mm is
/// 10× too small) and never above 50.
pub const PLAUSIBLE_RMS_MM: (f64, f64) = (0.5, 50.0);

/// Sway RMS outside [`PLAUSIBLE_RMS_MM`] means the units are wrong: an error
/// that names the units under which it would be plausible, or, when the
/// caller chose the units, a warning (an explicit choice wins). Units that
/// were assumed must also be the only plausible reading.
pub(super) fn check_plausible(
    cop_mm: &[f64],
    units: Units,
    source: UnitsSource,
    column: &str,
    warnings: &mut Vec<String>,
) -> Result<(), RecordingError> {
    let rms = (cop_mm.iter().map(|v| v * v).sum::<f64>() / cop_mm.len() as f64).sqrt();
    let (lo, hi) = PLAUSIBLE_RMS_MM;
    let plausible = |r: f64| (lo..=hi).contains(&r);
    // Assumed mm that would be as plausible in cm is a guess, not a reading:
    // a wrong guess changes K_N tenfold, so ask (a warning is not seen by a script).
    if source == UnitsSource::Assumed && plausible(rms) && plausible(rms * 10.0) {
        return Err(RecordingError::UnitsAmbiguous {
            column: column.to_string(),
            rms_mm: rms,
        });
    }
    if plausible(rms) {
        return Ok(());
    }
    if source == UnitsSource::Given {
        warnings.push(format!(
            "the AP sway has an RMS of {rms:.4} mm in the given units ({units}), outside the {lo}–{hi} mm of quiet standing"
        ));
        return Ok(());
    }
    let scale = units.to_mm();
    let fits: Vec<Units> = [Units::Mm, Units::Cm, Units::M]
        .into_iter()
        .filter(|u| (lo..=hi).contains(&(rms / scale * u.to_mm())))
        .collect();
    let hint = match fits.first() {
        Some(u) if *u != units => format!("if the column is in {u}, pass units={u}"),
        _ => "check that the column is the COP in mm, cm or m and pass units".into(),
    };
    Err(RecordingError::ImplausibleSway {
        rms_mm: rms,
        units,
        hint,
    })
}
