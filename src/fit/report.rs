//! What a fit reports (spec §8).

use super::nelder_mead::StopReason;
use super::objective::Objective;
use crate::measures::{MeasureName, Protocol};
use crate::model::{ControlParams, ParamName};
use serde::Serialize;
use std::collections::BTreeMap;

/// How well one measure is explained.
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
#[schema(example = json!({"measure": "MV", "unit": "mm/s", "target": 5.57, "simulated": 5.61,
    "ratio": 1.007, "ln_ratio": 0.0072, "z": null, "weight": 1.0, "share": 0.05}))]
pub struct Residual {
    pub measure: MeasureName,
    /// Unit of `target` and `simulated`.
    pub unit: &'static str,
    pub target: f64,
    /// Simulated value at the estimate (absent if the final simulation fell).
    pub simulated: Option<f64>,
    /// simulated / target.
    pub ratio: Option<f64>,
    /// ln(simulated / target).
    pub ln_ratio: Option<f64>,
    /// (simulated − target) / sd, when an SD was given.
    pub z: Option<f64>,
    /// Weight used.
    pub weight: f64,
    /// This measure's share of the objective (0–1).
    pub share: Option<f64>,
}

/// Spread of one parameter over replicate fits.
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
#[schema(example = json!({"mean": 16.9, "sd": 0.6, "cv": 0.036, "estimates": [16.5, 17.4, 16.8]}))]
pub struct ParamStats {
    pub mean: f64,
    pub sd: f64,
    /// sd / mean.
    pub cv: f64,
    /// One estimate per replicate, in seed order.
    pub estimates: Vec<f64>,
}

/// Refits with independent noise seeds (spec §8).
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
#[schema(example = json!({"replicates": 3, "seeds": [1, 2, 3],
    "params": {"kp": {"mean": 16.9, "sd": 0.6, "cv": 0.036, "estimates": [16.5, 17.4, 16.8]}},
    "objectives": [0.012, 0.020, 0.015]}))]
pub struct Uncertainty {
    pub replicates: usize,
    /// Seeds used, one per replicate.
    pub seeds: Vec<u64>,
    /// Per free parameter.
    #[schema(value_type = Object)]
    pub params: BTreeMap<ParamName, ParamStats>,
    /// Final objective of each replicate.
    pub objectives: Vec<f64>,
}

/// A fit's result.
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
#[schema(example = json!({
    "params": {"kp": 16.9, "kd": 5.1, "ki": 0.6, "delay": 0.175, "kn": 455.0, "kpas": 0.0, "bpas": 0.0},
    "units": {"kp": "Nm/deg", "kd": "Nm s/deg", "ki": "Nm/(s deg)", "delay": "s", "kn": "Nm", "kpas": "Nm/deg", "bpas": "Nm s/deg"},
    "free": ["kp", "kd", "delay", "kn"], "objective": 0.031, "objective_kind": "logratio", "kn_profiled": true,
    "iterations": 160, "evaluations": 290, "converged": true, "stop_reason": "tolerance", "wall_time_s": 1.2,
    "seed": 1, "duration_s": 800.0,
    "protocol": {"name": "matched", "segment_s": 60.0, "lowpass_hz": null, "sdf_short_s": [0.0, 0.5], "sdf_long_s": [2.0, 10.0]},
    "residuals": [{"measure": "MV", "unit": "mm/s", "target": 5.57, "simulated": 5.61, "ratio": 1.007,
        "ln_ratio": 0.0072, "z": null, "weight": 1.0, "share": 0.05}],
    "uncertainty": null}))]
pub struct FitReport {
    /// All seven parameters, free and fixed, in the spec's units (see `units`).
    pub params: ControlParams,
    /// Units of `params`.
    #[schema(value_type = Object)]
    pub units: BTreeMap<ParamName, &'static str>,
    /// Which parameters were estimated.
    pub free: Vec<ParamName>,
    /// Final objective, from a full simulation at `params`.
    pub objective: f64,
    /// The objective function used.
    pub objective_kind: Objective,
    /// Whether K_N was solved in closed form inside the search.
    pub kn_profiled: bool,
    pub iterations: usize,
    pub evaluations: usize,
    /// True when the tolerances were met.
    pub converged: bool,
    pub stop_reason: StopReason,
    /// Wall-clock time of the fit, s.
    pub wall_time_s: f64,
    /// Noise seed of the (first) fit.
    pub seed: u64,
    /// Simulated duration per evaluation, s.
    pub duration_s: f64,
    /// The protocol target and simulations went through.
    pub protocol: Protocol,
    /// Per measure, in the spec's order.
    pub residuals: Vec<Residual>,
    /// Present when replicates > 1.
    pub uncertainty: Option<Uncertainty>,
}
