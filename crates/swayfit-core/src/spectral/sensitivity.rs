//! The paper's sensitivity analysis done exactly: the elasticity
//! d ln(measure) / d ln(parameter) of every expected measure (spec §9, §12).
//!
//! The expected measures have no noise, so a central difference in
//! ln(parameter) with a small step is their derivative (to ~1e-6), where the
//! paper's +10 % with one seed mixed the response with simulation noise.

use super::expected::{ExpectedEngine, ExpectedError};
use crate::measures::{MeasureName, Protocol, SwayMeasures};
use crate::model::{Body, ControlParams, ParamName};
use serde::Serialize;
use std::collections::BTreeMap;

/// Step in ln(parameter) of the central difference.
const LOG_STEP: f64 = 1e-3;

/// Elasticities of the expected measures at one parameter set.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(example = json!({"protocol": {"name": "full-record", "segment_s": null,
    "lowpass_hz": null, "sdf_short_s": [0.0, 0.5], "sdf_long_s": [2.0, 10.0]}, "duration_s": 800.0,
    "params": ControlParams::center_normal(), "parameters": ["kp", "kn"],
    "measures": {"MD": 2.27, "RMS": 2.83, "MAXD": 10.0, "MV": 5.89, "RMSV": 7.39, "MFREQ": 0.46,
        "POWER": 8.04, "P50": 0.027, "P95": 0.51, "CFREQ": 0.25, "FREQD": 0.91, "DS": 2.36,
        "DL": 0.46, "TC": 1.13, "XC": 5.04},
    "elasticity": {"MD": {"kp": -1.9, "kn": 1.0}}})))]
pub struct Sensitivity {
    pub protocol: Protocol,
    /// Record length the measures are expected for, s.
    pub duration_s: f64,
    /// The point.
    pub params: ControlParams,
    /// Parameters differentiated (those with a positive value).
    pub parameters: Vec<ParamName>,
    /// The expected measures at the point.
    pub measures: SwayMeasures,
    /// measure → parameter → d ln(measure)/d ln(parameter); null where the
    /// measure is not positive on both sides of the point.
    #[cfg_attr(feature = "openapi", schema(value_type = Object))]
    pub elasticity: BTreeMap<MeasureName, BTreeMap<ParamName, Option<f64>>>,
}

/// The elasticities at `p` of `parameters` (default: every parameter with a
/// positive value; a parameter at 0 has elasticity 0 by definition).
pub fn sensitivity(
    engine: &ExpectedEngine,
    p: &ControlParams,
    parameters: Option<&[ParamName]>,
) -> Result<Sensitivity, ExpectedError> {
    let at = engine.measures(p)?;
    let chosen: Vec<ParamName> = match parameters {
        Some(list) => list.to_vec(),
        None => ParamName::ALL
            .iter()
            .copied()
            .filter(|n| p.get(*n) > 0.0)
            .collect(),
    };
    let mut columns = Vec::with_capacity(chosen.len());
    for name in &chosen {
        columns.push(column(engine, p, *name)?);
    }
    let elasticity = MeasureName::ALL
        .iter()
        .map(|m| {
            let row = chosen
                .iter()
                .zip(&columns)
                .map(|(name, col)| (*name, col.get(m).copied().flatten()))
                .collect();
            (*m, row)
        })
        .collect();
    Ok(Sensitivity {
        protocol: *engine.protocol(),
        duration_s: engine.duration_s(),
        params: *p,
        parameters: chosen,
        measures: at,
        elasticity,
    })
}

/// One parameter's column: d ln(m)/d ln(p) for every measure.
fn column(
    engine: &ExpectedEngine,
    p: &ControlParams,
    name: ParamName,
) -> Result<BTreeMap<MeasureName, Option<f64>>, ExpectedError> {
    let value = p.get(name);
    let shifted = |factor: f64| {
        let mut q = *p;
        q.set(name, value * factor);
        engine.measures(&q)
    };
    let (up, down) = (shifted(LOG_STEP.exp())?, shifted((-LOG_STEP).exp())?);
    Ok(MeasureName::ALL
        .iter()
        .map(|m| {
            let (a, b) = (up.get(*m), down.get(*m));
            let e = (a > 0.0 && b > 0.0 && value > 0.0).then(|| (a / b).ln() / (2.0 * LOG_STEP));
            (*m, e)
        })
        .collect())
}

/// [`sensitivity`] for `body`, `protocol` and a record of `duration_s`.
pub fn sensitivity_at(
    p: &ControlParams,
    body: &Body,
    protocol: &Protocol,
    duration_s: f64,
    parameters: Option<&[ParamName]>,
) -> Result<Sensitivity, ExpectedError> {
    let cfg = crate::model::SimConfig {
        duration_s,
        ..crate::model::SimConfig::default()
    };
    sensitivity(&ExpectedEngine::new(protocol, body, &cfg)?, p, parameters)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kn_elasticity_is_the_measure_s_kn_exponent() {
        let s = sensitivity_at(
            &ControlParams::center_normal(),
            &Body::default(),
            &Protocol::full_record(),
            800.0,
            None,
        )
        .unwrap();
        assert!(!s.parameters.contains(&ParamName::Kpas), "kpas is 0");
        for m in MeasureName::ALL {
            let e = s.elasticity[&m][&ParamName::Kn].unwrap();
            assert!(
                (e - m.kn_exponent() as f64).abs() < 1e-6,
                "{m}: {e} vs {}",
                m.kn_exponent()
            );
        }
    }
}
