//! Request and response bodies of the API.

use crate::fit::Target;
use crate::measures::{MeasureName, ProtocolKind, SwayMeasures};
use crate::model::{Body, ControlParams, ParamName};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

use super::problem::Problem;

/// A multipart upload of recordings (for the OpenAPI document; the handler reads the parts).
#[derive(Debug, Clone, utoipa::ToSchema)]
#[schema(example = json!({"recording": ["time_s,cop_ap_mm\n0.00,1.2\n0.01,1.3\n"], "options": "{\"protocol\": \"matched\"}"}))]
pub struct RecordingUpload {
    /// One part per trial: the recording as CSV/TSV text.
    #[schema(value_type = Vec<String>, format = Binary)]
    pub recording: Vec<Vec<u8>>,
    /// JSON options: for measures a RecordingOptions object; for fits the fit
    /// options plus a `recording` object of reading options.
    pub options: Option<String>,
}

/// The results table as a file (a spreadsheet or Parquet), for the OpenAPI
/// document; the handler answers its bytes.
#[derive(Debug, Clone, utoipa::ToSchema)]
#[schema(value_type = String, format = Binary, example = json!("(the xlsx or Parquet file's bytes)"))]
pub struct TableFile(pub Vec<u8>);

/// Response of `POST /v1/measures`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[schema(example = json!({"protocol": "full-record", "segments": 1,
    "measures": {"MD": 2.45, "RMS": 2.96, "MAXD": 9.94, "MV": 5.57, "RMSV": 7.77, "MFREQ": 0.40,
        "POWER": 8.78, "P50": 0.067, "P95": 1.0, "CFREQ": 0.42, "FREQD": 0.87, "DS": 4.80,
        "DL": 0.32, "TC": 1.33, "XC": 12.5},
    "recording": {"trials": 1, "samples": 6000, "source_rate_hz": 100.0, "rate_hz": 100.0,
        "duration_s": 60.0, "column": "COPx[cm]", "units": "cm", "units_source": "header",
        "time_column": "Time[s]", "warnings": []}, "trials": []}))]
pub struct MeasuresResponse {
    pub protocol: ProtocolKind,
    /// Segments averaged.
    pub segments: usize,
    /// The measures of all trials together (every segment of every trial counts once).
    pub measures: SwayMeasures,
    pub recording: RecordingSummary,
    /// Each trial's own measures, in upload order.
    pub trials: Vec<TrialMeasures>,
    /// The 2-D panel placed against people like the subject (options
    /// `age`, `sex`, `vision`, `surface`; absent when none is given).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub norms: Option<crate::norms::Standing>,
}

/// One trial's measures.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[schema(example = json!({"trial": "BDS00001.txt", "measures": {"MD": 2.45, "RMS": 2.96, "MAXD": 9.94, "MV": 5.57,
    "RMSV": 7.77, "MFREQ": 0.40, "POWER": 8.78, "P50": 0.067, "P95": 1.0, "CFREQ": 0.42, "FREQD": 0.87,
    "DS": 4.80, "DL": 0.32, "TC": 1.33, "XC": 12.5}}))]
pub struct TrialMeasures {
    /// The part's file name (or `recording N`).
    pub trial: String,
    pub measures: SwayMeasures,
    /// The trial's clinical 2-D panel, when it has both axes.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub planar: Option<crate::measures::PlanarMeasures>,
}

/// Start point or simulated parameters: a preset, then any parameters given here.
pub use crate::model::ParamOverrides as ParamsInput;

/// Reading options, what was read, the subject and the fit options: the
/// core's request types (`FitOverrides` is the `FitOptionsInput` schema).
pub use crate::recording::RecordingSummary;
pub use crate::request::{FitOverrides, RecordingOptions, Subject};

/// A protocol by name or with its settings: the core's.
pub use crate::measures::ProtocolInput;

/// Body of `POST /v1/expected`: a parameter set, a body, a record length
/// and a protocol.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({"params": {"preset": "center-normal"}, "duration_s": 60.0,
    "protocol": {"name": "matched", "segment_s": 60.0}}))]
pub struct ExpectedRequest {
    /// Parameters (default center-normal).
    #[serde(default)]
    pub params: ParamsInput,
    /// Record length, s (default 800, at most the service's duration limit).
    pub duration_s: Option<f64>,
    /// A protocol name, or an object `{"name", "segment_s", "lowpass_hz"}` (default full-record).
    pub protocol: Option<ProtocolInput>,
    /// Body parameters (default the paper's adult male).
    pub body: Option<Body>,
}

/// Body of `POST /v1/sensitivity`: as `POST /v1/expected`, and which
/// parameters to differentiate.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({"params": {"preset": "center-normal"}, "duration_s": 800.0,
    "protocol": "full-record", "parameters": ["kp", "kd", "delay", "kn"]}))]
pub struct SensitivityRequest {
    /// Parameters (default center-normal).
    #[serde(default)]
    pub params: ParamsInput,
    /// Record length, s (default 800).
    pub duration_s: Option<f64>,
    /// Protocol (default full-record).
    pub protocol: Option<ProtocolInput>,
    /// Body parameters (default the paper's adult male).
    pub body: Option<Body>,
    /// Parameters to differentiate (default every one with a positive value).
    pub parameters: Option<Vec<ParamName>>,
}

/// Expected measures (answer of `POST /v1/expected`), shaped as a
/// recording's measures.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[schema(example = json!({"protocol": "matched", "segments": 1, "duration_s": 60.0,
    "params": ControlParams::center_normal(),
    "measures": {"MD": 2.07, "RMS": 2.54, "MAXD": 7.04, "MV": 5.89, "RMSV": 7.39, "MFREQ": 0.53,
        "POWER": 6.73, "P50": 0.057, "P95": 0.57, "CFREQ": 0.32, "FREQD": 0.88, "DS": 2.36,
        "DL": 0.46, "TC": 1.13, "XC": 5.04},
    "approximate": ["MAXD", "P50", "P95", "TC", "XC"]}))]
pub struct ExpectedResponse {
    pub protocol: ProtocolKind,
    /// Segments the protocol cuts from the record.
    pub segments: usize,
    /// Record length, s.
    pub duration_s: f64,
    pub params: ControlParams,
    /// The expected measures of the linearised model (spec §12).
    pub measures: SwayMeasures,
    /// Measures whose expectation is an approximation (the agreement table in docs/methods.md).
    pub approximate: Vec<MeasureName>,
}

/// A target of reported measures, as in `swayfit fit --target`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[schema(example = json!({"protocol": "full-record", "measures": {"MD": 2.3, "RMS": {"value": 2.9, "sd": 0.4, "weight": 1}}}))]
pub struct TargetInput {
    /// A protocol name, or an object `{"name", "segment_s", "lowpass_hz"}` (default full-record).
    pub protocol: Option<ProtocolInput>,
    /// Measure name → number, or `{"value", "sd", "weight"}`.
    #[schema(value_type = Object)]
    pub measures: serde_json::Value,
}

/// JSON body of `POST /v1/fits`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({"target": {"protocol": "full-record", "measures": {"RMS": 2.9, "MV": 6.0, "DS": 2.4, "MFREQ": 0.47}},
    "options": {"free": ["kp", "kn"], "duration_s": 200.0}}))]
pub struct FitRequest {
    #[schema(value_type = TargetInput)]
    pub target: Target,
    #[serde(default)]
    pub options: FitOverrides,
}

/// Progress of a running fit.
pub use crate::jobs::FitProgress;

/// Lifecycle of a fit.
pub use crate::jobs::FitStatus;

/// A fit, as stored and as answered.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[schema(example = json!({"id": "0b7f4c0e-3d1a-4f0e-9a43-0c8f6b1d2e11", "status": "running",
    "created_at": "2026-12-14T09:30:00.000Z", "started_at": "2026-12-14T09:30:00.120Z", "finished_at": null,
    "progress": {"replicate": 0, "iteration": 42, "evaluations": 80, "best_objective": 0.012},
    "request": {"source": "measures", "protocol": "full-record", "measures": ["RMS", "MV"], "free": ["kp", "kn"],
        "seed": 1, "duration_s": 200.0, "replicates": 1, "objective": "logratio"},
    "result": null, "error": null}))]
pub struct FitResource {
    pub id: String,
    pub status: FitStatus,
    /// RFC 3339, UTC.
    pub created_at: String,
    pub started_at: Option<String>,
    pub finished_at: Option<String>,
    pub progress: Option<FitProgress>,
    /// Summary of the request: source, protocol, measures, free parameters, seed, duration, replicates.
    #[schema(value_type = Object)]
    pub request: serde_json::Value,
    /// The report when finished (also for a cancelled fit: its best point so far).
    #[schema(value_type = Option<crate::norms::FitResult>)]
    pub result: Option<serde_json::Value>,
    /// Why it failed.
    pub error: Option<Problem>,
}

/// A page of fits, newest first.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[schema(example = json!({"fits": [], "next_page_token": null}))]
pub struct FitList {
    /// Fits without their `result` (GET the fit for it).
    pub fits: Vec<FitResource>,
    /// Pass as `page_token` for the next page; absent on the last page.
    pub next_page_token: Option<String>,
}

/// Query of `GET /v1/fits`.
#[derive(Debug, Clone, Default, Deserialize, utoipa::IntoParams)]
#[serde(deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub struct ListQuery {
    /// Only fits with this status.
    #[param(value_type = Option<FitStatus>)]
    pub status: Option<String>,
    /// Fits per page, 1–100 (default 20).
    pub page_size: Option<i64>,
    /// `next_page_token` of the previous page.
    pub page_token: Option<String>,
    /// `json` (default), or the page as the results table, one row per fit
    /// with every parameter, its 95 % interval, the fit's quality, RMS, MV,
    /// the subject and the standing: `csv` (as `Accept: text/csv`),
    /// `xlsx` (a spreadsheet, as its media type in `Accept`) or `parquet`.
    pub format: Option<String>,
}

/// Body of `POST /v1/simulations`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({"params": {"preset": "center-normal", "kp": 18.0}, "duration_s": 60.0, "seed": 1}))]
pub struct SimulationRequest {
    /// Parameters (default center-normal).
    #[serde(default)]
    pub params: ParamsInput,
    /// Duration, s (default 60, at most 3600).
    pub duration_s: Option<f64>,
    /// Noise seed (default 1, at most 2⁵³ − 1).
    pub seed: Option<u64>,
    /// Body parameters.
    pub body: Option<Body>,
}

/// A simulated trace (JSON answer of `POST /v1/simulations`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[schema(example = json!({"rate_hz": 100.0, "seed": 1, "fell_at_s": null, "params": ControlParams::center_normal(),
    "cop_ap_mm": [1.34, 1.33], "com_ap_mm": [0.0, 0.0], "measures": null}))]
pub struct SimulationResponse {
    pub rate_hz: f64,
    pub seed: u64,
    /// When the model fell, s (the trace stops there).
    pub fell_at_s: Option<f64>,
    pub params: ControlParams,
    /// COP, mm, sample i at time i / rate_hz.
    pub cop_ap_mm: Vec<f64>,
    /// COM, mm.
    pub com_ap_mm: Vec<f64>,
    /// The 15 full-record measures (absent if it fell or is shorter than 10 s).
    pub measures: Option<SwayMeasures>,
}

/// Answer of `GET /v1/presets`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[schema(example = json!({"presets": {"center-normal": ControlParams::center_normal(), "elderly": ControlParams::elderly()},
    "body": Body::default(), "units": {"kp": "Nm/deg"}}))]
pub struct Presets {
    #[schema(value_type = Object)]
    pub presets: BTreeMap<String, ControlParams>,
    pub body: Body,
    #[schema(value_type = Object)]
    pub units: BTreeMap<ParamName, String>,
}

/// Liveness / readiness answer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[schema(example = json!({"status": "ok"}))]
pub struct Health {
    pub status: String,
}
