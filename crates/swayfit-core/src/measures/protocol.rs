//! The measurement pipelines of spec §7: which segments, which filter, which
//! band, and how segments are combined.
//!
//! Short-record rules (documented in docs/recordings.md):
//! - a segment shorter than [`MIN_SEGMENT_S`] (10 s) is rejected;
//! - the SDF runs to min(long-region end, half the segment): with a segment
//!   under 20 s the long region [2, 10] s ends at half the segment;
//! - `prieto1996` needs at least one whole 20-s segment; a remainder shorter
//!   than 20 s is not used for the frequency measures;
//! - `matched` cuts as many whole segments as fit and drops the remainder.

use super::{remove_line, remove_mean};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// Shortest segment measured, s: the SDF's long region needs lags up to 5 s.
pub const MIN_SEGMENT_S: f64 = 10.0;
/// Segment length of the prieto1996 protocol, s.
pub(super) const PRIETO_SEGMENT_S: f64 = 20.0;
/// Low-pass cut-off of the prieto1996 protocol, Hz.
pub(super) const PRIETO_LOWPASS_HZ: f64 = 5.0;

/// Why measures cannot be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MeasureError {
    /// The record (or a segment) is shorter than the protocol needs.
    #[error(
        "the record is {duration_s:.2} s long but the {protocol} protocol needs at least {min_s} s; record longer or choose a shorter segment_s"
    )]
    TooShort {
        duration_s: f64,
        min_s: f64,
        protocol: ProtocolKind,
    },
    /// A setting of the protocol is unusable.
    #[error("{name} = {value} is invalid: {reason}")]
    InvalidSetting {
        name: &'static str,
        value: f64,
        reason: String,
    },
    /// A setting given both inside the protocol object and beside it.
    #[error(
        "{name} is given twice, {in_protocol} in the protocol object and {beside} beside it; give it once"
    )]
    SettingTwice {
        name: &'static str,
        in_protocol: f64,
        beside: f64,
    },
    /// A choice given both inside the protocol object and beside it.
    #[error(
        "{name} is given twice, {in_protocol} in the protocol object and {beside} beside it; give it once"
    )]
    ChoiceTwice {
        name: &'static str,
        in_protocol: &'static str,
        beside: &'static str,
    },
    /// A sample is NaN or infinite.
    #[error("sample {index} is not a finite number")]
    NonFinite { index: usize },
    /// The trace does not move at all.
    #[error("the record is constant: there is no sway to measure")]
    NoSway,
}

impl MeasureError {
    /// The problem's code, as the service and the Python package name it.
    pub fn code(&self) -> &'static str {
        match self {
            MeasureError::TooShort { .. } => "recording-too-short",
            MeasureError::InvalidSetting { .. }
            | MeasureError::SettingTwice { .. }
            | MeasureError::ChoiceTwice { .. } => "invalid-protocol",
            MeasureError::NonFinite { .. } => "not-finite",
            MeasureError::NoSway => "no-sway",
        }
    }
}

/// The named measurement pipeline.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(example = json!("full-record")))]
#[serde(rename_all = "kebab-case")]
pub enum ProtocolKind {
    /// One segment = the whole record, band (0, 10] Hz.
    FullRecord,
    /// Frequency measures from 20-s, 5-Hz low-passed segments (averaged
    /// spectra, 0.15–5 Hz); time-domain and SDF measures from the whole record.
    Prieto1996,
    /// Segments of the recording's length, optional low-pass, mean over segments.
    Matched,
}

impl ProtocolKind {
    /// Wire name.
    pub fn as_str(self) -> &'static str {
        match self {
            ProtocolKind::FullRecord => "full-record",
            ProtocolKind::Prieto1996 => "prieto1996",
            ProtocolKind::Matched => "matched",
        }
    }
}

impl fmt::Display for ProtocolKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for ProtocolKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim().to_ascii_lowercase().as_str() {
            "full-record" | "full_record" | "fullrecord" => Ok(ProtocolKind::FullRecord),
            "prieto1996" | "prieto-1996" | "prieto" => Ok(ProtocolKind::Prieto1996),
            "matched" => Ok(ProtocolKind::Matched),
            _ => Err(format!(
                "unknown protocol '{s}': expected full-record, prieto1996 or matched"
            )),
        }
    }
}

/// What each segment has removed before it is measured (spec §7).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(example = json!("line")))]
#[serde(rename_all = "kebab-case")]
pub enum Detrend {
    /// The mean: the measures as the literature computes them.
    #[default]
    Mean,
    /// The least-squares line: the record as the spectral fit sees it (spec
    /// §11 step 1), so that a slow drift the fit leaves out is left out of
    /// the comparison too. A recording's fit compares with these.
    Line,
}

impl FromStr for Detrend {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim().to_ascii_lowercase().as_str() {
            "mean" => Ok(Detrend::Mean),
            "line" | "linear" => Ok(Detrend::Line),
            _ => Err(format!("unknown detrend '{s}': expected mean or line")),
        }
    }
}

impl Detrend {
    /// Wire name.
    pub fn as_str(self) -> &'static str {
        match self {
            Detrend::Mean => "mean",
            Detrend::Line => "line",
        }
    }

    /// Removes it from `x` in place.
    pub fn apply(self, x: &mut [f64]) {
        match self {
            Detrend::Mean => remove_mean(x),
            Detrend::Line => remove_line(x),
        }
    }
}

fn default_short() -> [f64; 2] {
    [0.0, 0.5]
}
fn default_long() -> [f64; 2] {
    [2.0, 10.0]
}

/// A protocol with its settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
#[cfg_attr(feature = "openapi", schema(example = json!({"name": "matched", "segment_s": 60.0, "lowpass_hz": null,
    "sdf_short_s": [0.0, 0.5], "sdf_long_s": [2.0, 10.0]})))]
pub struct Protocol {
    /// Which pipeline.
    pub name: ProtocolKind,
    /// `matched`: segment length, s (absent: the whole record is one segment).
    #[serde(default)]
    pub segment_s: Option<f64>,
    /// `matched`: optional first-order low-pass cut-off, Hz.
    #[serde(default)]
    pub lowpass_hz: Option<f64>,
    /// Short-term SDF region, lag s: [from, to].
    #[serde(default = "default_short")]
    #[cfg_attr(feature = "openapi", schema(min_items = 2, max_items = 2))]
    pub sdf_short_s: [f64; 2],
    /// Long-term SDF region, lag s: [from, to].
    #[serde(default = "default_long")]
    #[cfg_attr(feature = "openapi", schema(min_items = 2, max_items = 2))]
    pub sdf_long_s: [f64; 2],
    /// What each segment has removed before it is measured: `mean` (absent)
    /// or `line`; a recording's fit compares with `line` unless told.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub detrend: Option<Detrend>,
}

/// A protocol by name (its default settings) or with its settings: every
/// request that names a protocol takes either form.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(untagged)]
#[cfg_attr(feature = "openapi", schema(example = json!("full-record")))]
pub enum ProtocolInput {
    Name(ProtocolKind),
    Settings(Protocol),
}

impl ProtocolInput {
    /// The protocol, with default settings when only named.
    pub fn resolve(&self) -> Protocol {
        match self {
            ProtocolInput::Name(k) => Protocol::new(*k),
            ProtocolInput::Settings(p) => *p,
        }
    }
}

impl From<ProtocolKind> for ProtocolInput {
    fn from(kind: ProtocolKind) -> Self {
        ProtocolInput::Name(kind)
    }
}

impl Protocol {
    /// A protocol with default settings.
    pub fn new(name: ProtocolKind) -> Self {
        Protocol {
            name,
            segment_s: None,
            lowpass_hz: None,
            sdf_short_s: default_short(),
            sdf_long_s: default_long(),
            detrend: None,
        }
    }

    /// What each segment has removed (the mean unless told).
    pub fn removal(&self) -> Detrend {
        self.detrend.unwrap_or_default()
    }

    /// The paper's default pipeline.
    pub fn full_record() -> Self {
        Self::new(ProtocolKind::FullRecord)
    }

    /// Prieto et al. (1996) as replicated by the paper.
    pub fn prieto1996() -> Self {
        Self::new(ProtocolKind::Prieto1996)
    }

    /// Segments of `segment_s` seconds, optionally low-passed.
    pub fn matched(segment_s: f64, lowpass_hz: Option<f64>) -> Self {
        Protocol {
            segment_s: Some(segment_s),
            lowpass_hz,
            ..Self::new(ProtocolKind::Matched)
        }
    }

    /// Checks the settings.
    pub fn validate(&self) -> Result<(), MeasureError> {
        if let Some(s) = self.segment_s {
            if !(s.is_finite() && s >= MIN_SEGMENT_S) {
                return Err(MeasureError::InvalidSetting {
                    name: "segment_s",
                    value: s,
                    reason: format!("must be at least {MIN_SEGMENT_S} s"),
                });
            }
            if self.name != ProtocolKind::Matched {
                return Err(MeasureError::InvalidSetting {
                    name: "segment_s",
                    value: s,
                    reason: format!(
                        "only the matched protocol takes a segment length, not {}",
                        self.name
                    ),
                });
            }
        }
        if let Some(f) = self.lowpass_hz {
            if !(f.is_finite() && f > 0.0) {
                return Err(MeasureError::InvalidSetting {
                    name: "lowpass_hz",
                    value: f,
                    reason: "must be a positive frequency".into(),
                });
            }
            if self.name != ProtocolKind::Matched {
                return Err(MeasureError::InvalidSetting {
                    name: "lowpass_hz",
                    value: f,
                    reason: format!(
                        "only the matched protocol takes a low-pass, not {}",
                        self.name
                    ),
                });
            }
        }
        let [s0, s1] = self.sdf_short_s;
        let [l0, l1] = self.sdf_long_s;
        let ok = [s0, s1, l0, l1].iter().all(|v| v.is_finite() && *v >= 0.0)
            && s1 > s0
            && l1 > l0
            && l0 >= s1;
        if !ok {
            return Err(MeasureError::InvalidSetting {
                name: "sdf regions",
                value: l0,
                reason: "need 0 ≤ short start < short end ≤ long start < long end".into(),
            });
        }
        Ok(())
    }

    /// Shortest record this protocol can measure, s.
    pub fn min_duration_s(&self) -> f64 {
        match self.name {
            ProtocolKind::FullRecord => MIN_SEGMENT_S,
            ProtocolKind::Prieto1996 => PRIETO_SEGMENT_S,
            ProtocolKind::Matched => self.segment_s.unwrap_or(MIN_SEGMENT_S),
        }
    }
}

impl From<ProtocolKind> for Protocol {
    fn from(k: ProtocolKind) -> Self {
        Protocol::new(k)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn protocol_parses_from_string_or_object() {
        let p: Protocol = serde_json::from_str(r#"{"name":"matched","segment_s":60}"#).unwrap();
        assert_eq!(p, Protocol::matched(60.0, None));
        let i: ProtocolInput =
            serde_json::from_str(r#"{"name":"matched","segment_s":60}"#).unwrap();
        assert_eq!(i.resolve(), Protocol::matched(60.0, None));
        let i: ProtocolInput = serde_json::from_str(r#""matched""#).unwrap();
        assert_eq!(i, ProtocolInput::Name(ProtocolKind::Matched));
        let k: ProtocolKind = serde_json::from_str(r#""prieto1996""#).unwrap();
        assert_eq!(k, ProtocolKind::Prieto1996);
    }
}
