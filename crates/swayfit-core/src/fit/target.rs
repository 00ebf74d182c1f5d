//! What a fit aims at: a subset of the 15 measures with optional SDs and
//! weights, and the protocol they were measured under (spec §7, §8).

use crate::measures::{MeasureName, Protocol, ProtocolKind, SwayMeasures};
use serde::de::{self, MapAccess, Visitor};
use serde::{Deserialize, Deserializer, Serialize};
use std::collections::BTreeMap;
use std::fmt;

/// One target measure.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TargetMeasure {
    /// Reported value, in the measure's unit.
    pub value: f64,
    /// Its standard deviation across subjects or trials, same unit.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sd: Option<f64>,
    /// Weight of its term in the objective (default 1).
    pub weight: f64,
}

/// A fit's target.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Target {
    /// The pipeline the measures come from; simulations go through the same.
    pub protocol: Protocol,
    /// The measures, by name.
    pub measures: BTreeMap<MeasureName, TargetMeasure>,
    /// Measures a recording gave as ≤ 0, by name with their value: not
    /// fitted or compared, shown beside the residuals.
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub left_out: BTreeMap<MeasureName, f64>,
}

/// Why a target is unusable: each names the offending key.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TargetError {
    #[error("target: {0}")]
    Json(String),
    #[error("target.measures.{key}: {reason}")]
    Measure { key: String, reason: String },
    #[error("target.measures is empty: give at least one of the 15 measures")]
    Empty,
    #[error("target.protocol: {0}")]
    Protocol(String),
}

impl Target {
    /// A target of every measure of `m` with weight 1 and no SD.
    pub fn from_measures(protocol: Protocol, m: &SwayMeasures) -> Self {
        Target {
            protocol,
            measures: MeasureName::ALL
                .iter()
                .map(|&n| {
                    (
                        n,
                        TargetMeasure {
                            value: m.get(n),
                            sd: None,
                            weight: 1.0,
                        },
                    )
                })
                .collect(),
            left_out: BTreeMap::new(),
        }
    }

    /// Leaves out the measures a recording gave as zero or negative (a long
    /// diffusion slope DL or a critical time TC can come out ≤ 0 on a short
    /// real trial): the fit, or the spectral fit's comparison, uses the
    /// rest. Returns a warning per measure, saying what was done for `method`.
    pub fn without_non_positive(mut self, method: super::Method) -> (Self, Vec<String>) {
        let mut warnings = Vec::new();
        let left_out_of = match method {
            super::Method::Measures => "left out of the measures fit (it must be positive)",
            super::Method::Spectral => {
                "not compared with the fitted model (a ratio needs a positive value); the spectral fit does not use it"
            }
        };
        let left_out = &mut self.left_out;
        self.measures.retain(|k, m| {
            let keep = m.value.is_finite() && m.value > 0.0;
            if m.value.is_finite() && !keep {
                left_out.insert(*k, m.value);
            }
            if !keep {
                warnings.push(format!(
                    "{k} of the recording is {:.4} {}: {left_out_of}",
                    m.value,
                    k.unit()
                ));
            }
            keep
        });
        (self, warnings)
    }

    /// The target a recording's measures make: the `selection` if one is
    /// given, else all of them for the spectral method's comparison and
    /// [`MeasureName::RECORDING_DEFAULT`] for the measures method; measures
    /// the recording gave as ≤ 0 left out, with a warning each.
    pub fn for_recording(
        protocol: Protocol,
        measures: &SwayMeasures,
        selection: Option<&[MeasureName]>,
        method: super::Method,
    ) -> (Self, Vec<String>) {
        let all = Target::from_measures(protocol, measures);
        let chosen = match (selection, method) {
            (Some(names), _) => all.restricted_to(names),
            (None, super::Method::Measures) => all.restricted_to(&MeasureName::RECORDING_DEFAULT),
            (None, super::Method::Spectral) => all,
        };
        chosen.without_non_positive(method)
    }

    /// Distinct pieces of information the measures carry (near-duplicates
    /// such as MD and RMS count once, [`MeasureName::information_group`]).
    pub fn independent_measures(&self) -> usize {
        let mut groups: Vec<MeasureName> = self
            .measures
            .keys()
            .map(|m| m.information_group())
            .collect();
        groups.sort();
        groups.dedup();
        groups.len()
    }

    /// Keeps only the named measures.
    pub fn restricted_to(mut self, names: &[MeasureName]) -> Self {
        self.measures.retain(|k, _| names.contains(k));
        self
    }

    /// Checks values, SDs and weights.
    pub fn validate(&self) -> Result<(), TargetError> {
        if self.measures.is_empty() {
            return Err(TargetError::Empty);
        }
        self.protocol
            .validate()
            .map_err(|e| TargetError::Protocol(e.to_string()))?;
        for (k, m) in &self.measures {
            let bad = |reason: &str| TargetError::Measure {
                key: k.to_string(),
                reason: reason.to_string(),
            };
            if !(m.value.is_finite() && m.value > 0.0) {
                return Err(bad(&format!("value {} must be a positive number", m.value)));
            }
            if let Some(sd) = m.sd
                && !(sd.is_finite() && sd > 0.0)
            {
                return Err(bad(&format!("sd {sd} must be a positive number")));
            }
            if !(m.weight.is_finite() && m.weight >= 0.0) {
                return Err(bad(&format!(
                    "weight {} must be zero or positive",
                    m.weight
                )));
            }
        }
        for (k, v) in &self.left_out {
            if !(v.is_finite() && *v <= 0.0) || self.measures.contains_key(k) {
                return Err(TargetError::Measure {
                    key: format!("left_out.{k}"),
                    reason: format!(
                        "{v} is not a left-out value: only a measure the recording gave as ≤ 0, and not also in measures"
                    ),
                });
            }
        }
        if self.measures.values().all(|m| m.weight == 0.0) {
            return Err(TargetError::Measure {
                key: "*".into(),
                reason: "every weight is zero: nothing to fit".into(),
            });
        }
        Ok(())
    }

    /// Parses the target JSON format:
    /// `{"protocol": "full-record", "measures": {"MD": 2.3, "RMS": {"value": 2.9, "sd": 0.4, "weight": 1}}}`.
    pub fn from_json(text: &str) -> Result<Self, TargetError> {
        let t: Target = serde_json::from_str(text).map_err(|e| TargetError::Json(e.to_string()))?;
        t.validate()?;
        Ok(t)
    }
}

/// A protocol by name or with its settings, read in one pass (an untagged
/// enum would buffer the value first, whatever its size).
enum ProtocolIn {
    Name(ProtocolKind),
    Full(Protocol),
}

impl<'de> Deserialize<'de> for ProtocolIn {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = ProtocolIn;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a protocol name or an object of protocol settings")
            }
            fn visit_str<E: de::Error>(self, s: &str) -> Result<ProtocolIn, E> {
                ProtocolKind::deserialize(de::value::StrDeserializer::<E>::new(s))
                    .map(ProtocolIn::Name)
            }
            fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<ProtocolIn, A::Error> {
                Protocol::deserialize(de::value::MapAccessDeserializer::new(map))
                    .map(ProtocolIn::Full)
            }
        }
        d.deserialize_any(V)
    }
}

/// One measure: a number, or `{value, sd, weight}`; anything else is
/// refused where it starts, before it is read (an array of millions of
/// numbers costs nothing).
struct MeasureIn(TargetMeasure);

impl<'de> Deserialize<'de> for MeasureIn {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = MeasureIn;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str(r#"a number or {"value": …, "sd": …, "weight": …}"#)
            }
            fn visit_f64<E: de::Error>(self, value: f64) -> Result<MeasureIn, E> {
                Ok(MeasureIn(TargetMeasure {
                    value,
                    sd: None,
                    weight: 1.0,
                }))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<MeasureIn, E> {
                self.visit_f64(v as f64)
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<MeasureIn, E> {
                self.visit_f64(v as f64)
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<MeasureIn, A::Error> {
                let (mut value, mut sd, mut weight) = (None, None, None);
                while let Some(key) = map.next_key::<String>()? {
                    match key.as_str() {
                        "value" => value = Some(map.next_value::<f64>()?),
                        "sd" => sd = map.next_value::<Option<f64>>()?,
                        "weight" => weight = Some(map.next_value::<f64>()?),
                        other => {
                            return Err(de::Error::unknown_field(
                                other,
                                &["value", "sd", "weight"],
                            ));
                        }
                    }
                }
                Ok(MeasureIn(TargetMeasure {
                    value: value.ok_or_else(|| de::Error::missing_field("value"))?,
                    sd,
                    weight: weight.unwrap_or(1.0),
                }))
            }
        }
        d.deserialize_any(V)
    }
}

struct MeasuresVisitor;

impl<'de> Visitor<'de> for MeasuresVisitor {
    type Value = BTreeMap<MeasureName, TargetMeasure>;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("an object of measure names to numbers or {value, sd, weight}")
    }
    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Self::Value, A::Error> {
        let mut out = BTreeMap::new();
        while let Some(key) = map.next_key::<String>()? {
            let name: MeasureName = key.parse().map_err(de::Error::custom)?;
            let MeasureIn(tm) = map
                .next_value()
                .map_err(|e: A::Error| de::Error::custom(format!("measure '{key}': {e}")))?;
            if out.insert(name, tm).is_some() {
                return Err(de::Error::custom(format!("measure '{key}' is given twice")));
            }
        }
        Ok(out)
    }
}

fn measures_de<'de, D: Deserializer<'de>>(
    d: D,
) -> Result<BTreeMap<MeasureName, TargetMeasure>, D::Error> {
    d.deserialize_map(MeasuresVisitor)
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TargetIn {
    #[serde(default)]
    protocol: Option<ProtocolIn>,
    #[serde(deserialize_with = "measures_de")]
    measures: BTreeMap<MeasureName, TargetMeasure>,
    /// A stored fit's measures left out (read back with its plan).
    #[serde(default)]
    left_out: BTreeMap<MeasureName, f64>,
}

impl<'de> Deserialize<'de> for Target {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let t = TargetIn::deserialize(d)?;
        let protocol = match t.protocol {
            None => Protocol::full_record(),
            Some(ProtocolIn::Name(k)) => Protocol::new(k),
            Some(ProtocolIn::Full(p)) => p,
        };
        Ok(Target {
            protocol,
            left_out: t.left_out,
            measures: t.measures,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_target_with_its_left_out_measures_round_trips() {
        let mut recorded = SwayMeasures::zero();
        for name in MeasureName::ALL {
            recorded.set(name, 1.0);
        }
        recorded.set(MeasureName::DL, -0.3);
        let (t, _) = Target::for_recording(
            Protocol::full_record(),
            &recorded,
            None,
            super::super::Method::Spectral,
        );
        assert_eq!(t.left_out[&MeasureName::DL], -0.3);
        let back: Target = serde_json::from_value(serde_json::to_value(&t).unwrap()).unwrap();
        assert_eq!(back, t);
        assert!(back.validate().is_ok());
        let bad =
            Target::from_json(r#"{"measures": {"MD": 2.3}, "left_out": {"MD": -1}}"#).unwrap_err();
        assert!(bad.to_string().contains("left_out.MD"), "{bad}");
    }

    #[test]
    fn parses_the_documented_format() {
        let t = Target::from_json(
            r#"{"protocol": "full-record", "measures": {"MD": 2.3, "RMS": {"value": 2.9, "sd": 0.4, "weight": 1}}}"#,
        )
        .unwrap();
        assert_eq!(t.protocol, Protocol::full_record());
        assert_eq!(t.measures[&MeasureName::MD].value, 2.3);
        assert_eq!(t.measures[&MeasureName::RMS].sd, Some(0.4));
    }

    #[test]
    fn errors_name_the_key() {
        let e = Target::from_json(r#"{"measures": {"SPEED": 1}}"#)
            .unwrap_err()
            .to_string();
        assert!(e.contains("SPEED"), "{e}");
        let e = Target::from_json(r#"{"measures": {"MD": -1}}"#)
            .unwrap_err()
            .to_string();
        assert!(e.contains("MD") && e.contains("positive"), "{e}");
        let e = Target::from_json(r#"{"measures": {"MD": 1, "md": 2}}"#)
            .unwrap_err()
            .to_string();
        assert!(e.contains("twice"), "{e}");
        let e = Target::from_json(r#"{"measures": {}}"#).unwrap_err();
        assert_eq!(e, TargetError::Empty);
        let e = Target::from_json(r#"{"measures": {"RMS": {"value": 2, "sd": 0}}}"#)
            .unwrap_err()
            .to_string();
        assert!(e.contains("RMS") && e.contains("sd"), "{e}");
    }
}
