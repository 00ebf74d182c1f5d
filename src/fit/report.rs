//! What a fit reports (spec §8).

use super::nelder_mead::StopReason;
use super::objective::Objective;
use crate::measures::{MeasureName, Protocol};
use crate::model::{ControlParams, ParamName};
use serde::Serialize;
use std::collections::BTreeMap;

/// How well one measure is explained.
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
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
