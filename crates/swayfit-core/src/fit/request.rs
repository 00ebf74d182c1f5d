//! The front door of a fit: one way in for the service, the command line
//! and `batch`. A [`FitRequest`] — all-optional [`FitOverrides`] (the JSON
//! `options`, a CSV upload's query string and the command line's flags all
//! become one), the trials' bytes and how to read them, or reported
//! measures — is checked once, against [`FitLimits`], into a [`FitPlan`]
//! `{target, trials, options}` with the reading warnings and a typed
//! [`FitSummary`]. The plan is what a queued fit stores and what runs.

use super::{
    CancelToken, Engine, FitError, FitInput, FitOptions, FitReport, Method, Objective, Progress,
    SpectralLikelihood, Target, TargetError, Trial, run_fit, validate_fit,
};
use crate::measures::{
    DEFAULT_LAB_FILTER_ORDER, Detrend, LabFilter, MeasureError, MeasureName, PlanarMeasures,
    Protocol, ProtocolInput, ProtocolKind, compute_measures_trials,
};
use crate::model::{Body, ControlParams, ParamName, ParamOverrides};
use crate::norms::{NormsTable, Placeable, ReferenceQuery, Sex, Surface, Vision};
use crate::recording::{
    Axis, MomentUnits, PlateAxes, ReadOptions, Recording, RecordingError, RecordingLimits,
    TimeUnits, Units, UnitsSource, read_recordings_bytes,
};
use serde::{Deserialize, Deserializer, Serialize};
use std::collections::BTreeMap;

/// Longest label kept with a fit, characters.
pub const MAX_LABEL_CHARS: usize = 200;

/// The budget a fit request is held to, checked before the work it causes.
/// The service's limits hold one; the command line has no budget beyond the
/// reader's ([`FitLimits::unbounded`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitLimits {
    /// Each recording's budget: lines, source rate, duration (checked
    /// before rows are split or the record is resampled).
    pub recording: RecordingLimits,
    /// Most recordings (trials) in one request.
    pub max_trials: usize,
    /// Longest sum of the trials' durations in one request, s.
    pub max_total_duration_s: f64,
    /// Longest simulated duration a request may ask for, s.
    pub max_duration_s: f64,
    /// Most replicates per fit.
    pub max_replicates: usize,
    /// Largest evaluation budget per fit.
    pub max_evaluations: usize,
}

impl Default for FitLimits {
    fn default() -> Self {
        FitLimits {
            recording: RecordingLimits::default(),
            max_trials: 32,
            max_total_duration_s: 7200.0,
            max_duration_s: 3600.0,
            max_replicates: 64,
            max_evaluations: 20_000,
        }
    }
}

impl FitLimits {
    /// Only the reader's limits: what one person's own machine runs.
    pub fn unbounded() -> Self {
        FitLimits {
            recording: RecordingLimits::default(),
            max_trials: usize::MAX,
            max_total_duration_s: f64::INFINITY,
            max_duration_s: f64::INFINITY,
            max_replicates: usize::MAX,
            max_evaluations: usize::MAX,
        }
    }
}

/// How to read an uploaded recording (query parameters of a `text/csv`
/// upload, or the `options` part of a multipart upload).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema, utoipa::IntoParams))]
#[serde(deny_unknown_fields)]
#[cfg_attr(feature = "openapi", schema(example = json!({"column": "COPx[cm]", "protocol": "full-record"})))]
#[cfg_attr(feature = "openapi", into_params(parameter_in = Query))]
pub struct RecordingOptions {
    /// AP column: header name or number from 1 (default: auto-detected).
    pub column: Option<String>,
    /// Units of the AP column when the header does not say.
    pub units: Option<Units>,
    /// Units of the time column when its name does not say (`s`, `ms`, `us`).
    pub time_units: Option<TimeUnits>,
    /// Sampling rate, Hz, when there is no time column.
    pub rate: Option<f64>,
    /// Interpolate gaps of up to 0.1 s (skipped samples, blank or NaN
    /// cells), said in the warnings; without it a gap is refused with where it is.
    pub fill_gaps: Option<bool>,
    /// Measurement protocol (default `full-record` for measures, `matched`
    /// for fits): a name, or in JSON options an object `{"name", "segment_s",
    /// "lowpass_hz", "sdf_short_s", "sdf_long_s"}` (a query string names it).
    #[cfg_attr(feature = "openapi", param(value_type = Option<ProtocolKind>))]
    pub protocol: Option<ProtocolInput>,
    /// `matched` segment length, s (default the recording's length).
    pub segment_s: Option<f64>,
    /// `matched` first-order low-pass, Hz.
    pub lowpass_hz: Option<f64>,
    /// What each segment has removed before it is measured: `mean` (the
    /// measures as the literature computes them, the default of measures)
    /// or `line` (the default of a recording's fit: the record as the
    /// spectral fit sees it, so a drift it leaves out is left out of the
    /// comparison too).
    pub detrend: Option<Detrend>,
    /// The axis to analyse: `ap` (default) or `ml` (the same model in the
    /// frontal plane, descriptive there); `column` then names its column.
    pub axis: Option<Axis>,
    /// Which of the plate's axes is AP: `x-ap` (default: AMTI, Kistler,
    /// BDS) or `y-ap` (Bertec); text COP columns, forces and moments and
    /// C3D plates alike. A file whose ML sways clearly more than its AP is
    /// warned about.
    pub axes: Option<PlateAxes>,
    /// Forces-and-moments files: the moments' unit (`Nm`, `Ncm`, `Nmm`)
    /// when neither their header nor a units row says (default N·m, assumed
    /// and said; a refusal names the unit implausible moments look like).
    pub moment_units: Option<MomentUnits>,
    /// Forces-and-moments files: how far below the plate's top surface the
    /// origin of its moments lies, mm (default 0: moments at the surface).
    pub plate_origin_z_mm: Option<f64>,
    /// Text exports of two plates side by side (`Fz1…`, `Fz2…`, a foot on
    /// each): the distance between their centres along ML, mm, plate 1 at
    /// the left (without it only their AP net COP is read).
    pub plate_spacing_mm: Option<f64>,
    /// A headerless file's column names in order, as the reader's own
    /// (`time,fx,fy,fz,mx,my,mz` for an AMTI NetForce/BioAnalysis export).
    pub columns: Option<Vec<String>>,
    /// Four-corner boards (Wii Balance Board: columns TL TR BL BR, TL/TR
    /// at the toes): the sensors' spacing, mm, left–right,front–back
    /// (default 433,238, the Wii board's).
    pub board_size_mm: Option<Vec<f64>>,
    /// Four-corner boards: seconds at the file's start with the board
    /// empty, whose mean per sensor is its tare (the window starts after them).
    pub board_tare_s: Option<f64>,
    /// Four-corner boards: the empty board's readings TL,TR,BL,BR (instead
    /// of board_tare_s).
    pub board_offsets: Option<Vec<f64>>,
    /// Four-corner boards: each sensor's gain TL,TR,BL,BR (a per-board
    /// linear calibration, Leach et al. 2014).
    pub board_gains: Option<Vec<f64>>,
    /// Start of the window of the file kept, s from its first sample
    /// (settling dropped), checked against its length before any other step.
    pub start_s: Option<f64>,
    /// End of the window kept, s from the first sample (default its end).
    pub end_s: Option<f64>,
    /// Split one file into trials on this column (name or number): each
    /// run of one label is a trial, named `file#1`, `file#2`…; with
    /// `split_threshold`, each rising crossing of a trigger channel starts one.
    pub split_on: Option<String>,
    /// The trigger level of `split_on`'s channel: a trial starts at each
    /// rising crossing and ends where it falls if it stayed up ≥ 10 s,
    /// else at the next crossing.
    pub split_threshold: Option<f64>,
    /// Forces-and-moments files split into trials: each trial's channels
    /// less their mean over this many seconds before it (the unloaded
    /// plate's offsets), s.
    pub split_baseline_s: Option<f64>,
    /// C3D files: the force platform to read, from 1, or 0 for the net
    /// COP of all (default: the one that carries the weight, or the net COP
    /// of those that share it).
    pub plate: Option<usize>,
    /// The subject's age, years: with `vision` and `surface`, the result is
    /// placed against people like them (percentiles, z-scores; docs/norms.md).
    pub age: Option<f64>,
    /// The subject's sex (`female`, `male`): a reference of one sex where
    /// its group is large enough.
    pub sex: Option<Sex>,
    /// Eyes `open` (default for the reference) or `closed`.
    pub vision: Option<Vision>,
    /// `firm` (default for the reference) or `foam`.
    pub surface: Option<Surface>,
}

impl RecordingOptions {
    /// Who stood and how, for the reference (empty when nothing was said).
    pub fn reference(&self) -> ReferenceQuery {
        ReferenceQuery {
            age: self.age,
            sex: self.sex,
            vision: self.vision,
            surface: self.surface,
        }
    }

    /// The reader's options under `limits`.
    pub fn read_options(&self, limits: RecordingLimits) -> ReadOptions {
        ReadOptions {
            column: self.column.clone(),
            units: self.units,
            rate_hz: self.rate,
            min_duration_s: None,
            time_units: self.time_units,
            limits,
            fill_gaps: self.fill_gaps.unwrap_or(false),
            axis: self.axis.unwrap_or_default(),
            axes: self.axes,
            plate_origin_z_mm: self.plate_origin_z_mm.unwrap_or(0.0),
            plate: self.plate,
            moment_units: self.moment_units,
            plate_spacing_mm: self.plate_spacing_mm,
            column_names: self.columns.clone(),
            board: crate::recording::BoardOptions {
                size_mm: self.board_size_mm.clone(),
                tare_s: self.board_tare_s,
                offsets: self.board_offsets.clone(),
                gains: self.board_gains.clone(),
            },
            segmenting: crate::recording::Segmenting {
                start_s: self.start_s,
                end_s: self.end_s,
                split_on: self.split_on.clone(),
                split_threshold: self.split_threshold,
                baseline_s: self.split_baseline_s,
            },
        }
    }

    /// The protocol recordings are measured with (`default` when none is
    /// asked): the object's settings, with `segment_s` and `lowpass_hz` also
    /// taken from beside it — a setting given in both places is refused.
    pub fn protocol(
        &self,
        default: ProtocolKind,
        recs: &[Recording],
    ) -> Result<Protocol, MeasureError> {
        let chosen = self
            .protocol
            .unwrap_or(ProtocolInput::Name(default))
            .resolve();
        let once = |name, in_protocol: Option<f64>, beside: Option<f64>| match (in_protocol, beside)
        {
            (Some(in_protocol), Some(beside)) if in_protocol != beside => {
                Err(MeasureError::SettingTwice {
                    name,
                    in_protocol,
                    beside,
                })
            }
            (a, b) => Ok(a.or(b)),
        };
        let segment_s = once("segment_s", chosen.segment_s, self.segment_s)?;
        let lowpass_hz = once("lowpass_hz", chosen.lowpass_hz, self.lowpass_hz)?;
        let detrend = match (chosen.detrend, self.detrend) {
            (Some(a), Some(b)) if a != b => {
                return Err(MeasureError::ChoiceTwice {
                    name: "detrend",
                    in_protocol: a.as_str(),
                    beside: b.as_str(),
                });
            }
            (a, b) => a.or(b),
        };
        Ok(Protocol {
            sdf_short_s: chosen.sdf_short_s,
            sdf_long_s: chosen.sdf_long_s,
            detrend,
            ..crate::recording::recording_protocol(chosen.name, segment_s, lowpass_hz, recs)
        })
    }
}

/// A subject's height and mass.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
#[cfg_attr(feature = "openapi", schema(example = json!({"height_m": 1.575, "mass_kg": 54.2})))]
pub struct Subject {
    /// Height, m (1.0–2.5).
    pub height_m: f64,
    /// Mass, kg (20–250).
    pub mass_kg: f64,
}

// The one type the JSON `options`, a CSV upload's query string and the
// command line's flags become; `FitOverrides::resolve` turns it into
// `FitOptions`, whose defaults are the one home of every default. (Plain
// comments: the doc comment is the OpenAPI schema's description.)
/// Fit options, mirroring `swayfit fit`'s flags; each one left out takes its default.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
#[cfg_attr(feature = "openapi", schema(as = FitOptionsInput, example = json!({"free": ["kp", "kd", "delay", "kn"], "fixed": {"ki": 0.6}, "seed": 1,
    "duration_s": 800.0, "replicates": 1, "objective": "logratio"})))]
pub struct FitOverrides {
    /// Parameters to estimate (default kp, kd, delay, kn; and ki for a
    /// recording fitted by the debiased spectral likelihood).
    pub free: Option<Vec<ParamName>>,
    /// Values of fixed parameters (overrides `start`; must not be free).
    pub fixed: Option<BTreeMap<ParamName, f64>>,
    /// Start point (default center-normal).
    pub start: Option<ParamOverrides>,
    /// Noise seed shared by every evaluation (default 1, at most 2⁵³ − 1).
    pub seed: Option<u64>,
    /// Simulated duration per evaluation, s (default 800, at most 3600).
    pub duration_s: Option<f64>,
    /// Refits with independent seeds for uncertainty (default 1, at most 64).
    pub replicates: Option<usize>,
    /// logratio (default), relative or zscore.
    pub objective: Option<Objective>,
    /// Body parameters (default the paper's adult male); or give `subject`.
    pub body: Option<Body>,
    /// The subject's height and mass: the body is derived from anthropometric
    /// tables (Winter 2009). Not together with `body`.
    pub subject: Option<Subject>,
    /// Free text kept with the fit and shown in lists (at most 200 characters).
    pub label: Option<String>,
    /// Solve K_N in closed form (default true; logratio only).
    pub profile_kn: Option<bool>,
    /// Recording uploads: which measures to fit (default all 15).
    pub measures: Option<Vec<MeasureName>>,
    /// Evaluation budget (default 200 × free parameters, at most 20000).
    pub max_evaluations: Option<usize>,
    /// `spectral` (default for recordings: Whittle fit of the periodogram,
    /// Fisher 95 % intervals) or `measures` (match the 15 measures with
    /// simulations; the only method for reported measures).
    pub method: Option<Method>,
    /// Measures method: `analytic` (expected measures from the spectrum: no
    /// seed, deterministic, milliseconds; the default unless replicates > 1)
    /// or `simulation` (one simulation per evaluation with `seed`).
    pub engine: Option<Engine>,
    /// Spectral method: `debiased` (default: the exact expected periodogram
    /// on every line from 1/T, ki estimated) or `whittle` (S(f) on
    /// 0.05–5 Hz, ki held).
    pub likelihood: Option<SpectralLikelihood>,
    /// Band of the spectral fit, Hz, `[low, high]` (default [0, 5]: every
    /// line from 1/T for `debiased`; [0.05, 5] for `whittle`).
    pub band_hz: Option<[f64; 2]>,
    /// The low-pass the lab's software ran over the recording, Hz (the
    /// model's measures pass through it too; detected when not given).
    pub lab_lowpass_hz: Option<f64>,
    /// Butterworth order of `lab_lowpass_hz` (default 4; twice it for a
    /// forward–backward filter).
    pub lab_lowpass_order: Option<u32>,
    /// Let the spectral fit free kpas or bpas (and ki with `whittle`),
    /// which spontaneous sway does not determine (default false: refused with 422).
    pub allow_unidentifiable: Option<bool>,
}

/// One uploaded trial: its name (file or part) and its bytes.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialUpload {
    pub name: String,
    pub bytes: Vec<u8>,
}

/// What a fit is of.
#[derive(Debug, Clone, PartialEq)]
pub enum FitSource {
    /// Reported measures (the measures method).
    Measures(Target),
    /// Recorded trials of one condition, read with the request's
    /// [`RecordingOptions`].
    Recordings(Vec<TrialUpload>),
}

/// A fit as asked for, before any check.
#[derive(Debug, Clone, PartialEq)]
pub struct FitRequest {
    pub source: FitSource,
    /// How to read the recordings (ignored for reported measures).
    pub reading: RecordingOptions,
    pub overrides: FitOverrides,
}

/// What was read from the uploaded recording(s).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(example = json!({"trials": 1, "samples": 6000, "source_rate_hz": 100.0, "rate_hz": 100.0,
    "duration_s": 60.0, "column": "COPx[cm]", "units": "cm", "units_source": "header",
    "time_column": "Time[s]", "warnings": []})))]
pub struct RecordingSummary {
    /// Number of recordings (trials of one condition).
    pub trials: usize,
    /// Data rows read, all trials.
    pub samples: usize,
    /// Rate of the file(s), Hz.
    pub source_rate_hz: f64,
    /// Analysis rate, Hz.
    pub rate_hz: f64,
    /// Duration of all trials, s.
    pub duration_s: f64,
    /// The axis analysed (`ap` for summaries stored before the ML axis).
    #[serde(default)]
    pub axis: Axis,
    /// Which of the plate's axes was taken as AP (`x-ap` for summaries
    /// stored before the option).
    #[serde(default)]
    pub axes: PlateAxes,
    /// Why: given, the default, or not needed (the columns are named).
    #[serde(default)]
    pub axes_reason: String,
    /// The column analysed (or the formula of a COP from forces and moments).
    pub column: String,
    /// Why that column: the header, the option or the convention.
    #[serde(default)]
    pub column_reason: String,
    /// The other axis' column, when the file(s) have one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub other_column: Option<String>,
    pub units: Units,
    pub units_source: UnitsSource,
    pub time_column: Option<String>,
    /// The clinical 2-D panel, mean over the trials, when every trial has both axes.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub planar: Option<PlanarMeasures>,
    /// Where each trial lies in its file, when a window or a split was asked.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub pieces: Vec<TrialPiece>,
    /// Things to know (assumed units, resampling…), prefixed by the trial when several.
    pub warnings: Vec<String>,
}

/// A trial cut from a file: its name and where it lies.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(example = json!({"trial": "day.txt#2", "index": 2, "of": 3, "label": "EC", "start_s": 65.0, "end_s": 125.0})))]
pub struct TrialPiece {
    /// The trial's name (`file#index` when the file was split).
    pub trial: String,
    #[serde(flatten)]
    pub piece: crate::recording::Piece,
}

/// A checked fit: everything it runs on. Queued fits store it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FitPlan {
    /// Reported measures, or a recording's measures under its protocol.
    pub target: Target,
    /// Recorded trials (AP COP, mm, 100 Hz); empty for reported measures.
    pub trials: Vec<Trial>,
    /// The library options (threads are set by whoever runs it).
    pub options: FitOptions,
    /// Who stood and how, and the recordings' 2-D panel: the report places
    /// its result against the reference (none when nothing was said).
    pub reference: Option<PlanReference>,
}

impl FitPlan {
    /// The plan with a session's lab low-pass (found on most files of its
    /// batch, [`crate::report::SessionLabFilter`]) where it has none of
    /// its own: the fit then treats it as declared and says where it came from.
    pub fn with_session_lab_filter(mut self, filter: Option<LabFilter>) -> Self {
        if self.options.lab_filter.is_none() {
            self.options.lab_filter = filter;
        }
        self
    }
}

/// What a fit's result is placed against the norms with.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanReference {
    pub query: ReferenceQuery,
    /// The recordings' 2-D panel (mean over trials), when they had both axes.
    pub planar: Option<PlanarMeasures>,
    /// Mean length of the trials, s.
    pub duration_s: Option<f64>,
}

/// A checked request: its plan and what is shown of it.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannedFit {
    pub plan: FitPlan,
    pub summary: FitSummary,
}

/// What a request asked for and what was read, as lists and reports show it.
/// Stored beside the fit; every field defaults so that summaries stored by
/// earlier releases read.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct FitSummary {
    /// `measures` (reported measures) or `recording`.
    pub source: String,
    pub method: Option<Method>,
    pub protocol: Option<ProtocolKind>,
    pub measures: Vec<MeasureName>,
    pub free: Vec<ParamName>,
    pub seed: Option<u64>,
    pub duration_s: Option<f64>,
    pub replicates: Option<usize>,
    pub objective: Option<Objective>,
    /// The measures method's engine (null for the spectral method).
    pub engine: Option<Engine>,
    /// The spectral method's band, Hz (null for the measures method).
    pub band_hz: Option<[f64; 2]>,
    /// The spectral method's likelihood (null for the measures method).
    pub likelihood: Option<SpectralLikelihood>,
    /// The lab's filter as declared (a detected one is in the result).
    pub lab_filter: Option<LabFilter>,
    /// The trials' names, in upload order.
    pub trials: Vec<String>,
    pub body: Option<Body>,
    pub label: Option<String>,
    /// What was read (recordings only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub recording: Option<RecordingSummary>,
    /// Measures of the recording left out of the target, and why (recordings only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub warnings: Option<Vec<String>>,
    pub subject: Option<Subject>,
}

/// Why a request is not a fit. Each names what was wrong and what to do.
#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    /// A recording that cannot be read; `trial` names it when there are several.
    #[error("{}{error}", trial.as_ref().map(|t| format!("{t}: ")).unwrap_or_default())]
    Reading {
        trial: Option<String>,
        error: RecordingError,
    },
    /// No recording among the uploads.
    #[error("no recording: give at least one trial")]
    NoTrials,
    /// More trials than one request may fit.
    #[error(
        "more than {max} recordings: one request fits at most that many trials; send the others in another request"
    )]
    TooManyTrials { max: usize },
    /// One recording given twice.
    #[error(
        "'{second}' holds the same samples as '{first}': a trial sent twice would count its information twice and narrow every interval by √2; send each trial once"
    )]
    DuplicateTrials { first: String, second: String },
    /// The trials together are longer than one request may fit.
    #[error(
        "the trials last more than {max_s} s together (reached at {reached_at}); fit fewer or shorter trials per request"
    )]
    TooLong { max_s: f64, reached_at: String },
    /// The recordings' measures cannot be computed under the protocol.
    #[error(transparent)]
    Measures(#[from] MeasureError),
    /// An option out of its range or in conflict with another; `field`
    /// is its name under `options`.
    #[error("{detail}")]
    Option { field: String, detail: String },
    /// The fit itself refuses the combination (checked by the core).
    #[error(transparent)]
    Fit(#[from] FitError),
}

impl PlanError {
    /// The problem's code: the last part of its type in the service
    /// (`urn:swayfit:problem:<code>`), the Python package's `error.code`.
    pub fn code(&self) -> &'static str {
        match self {
            PlanError::Reading { error, .. } => error.code(),
            PlanError::NoTrials => "missing-recording",
            PlanError::TooManyTrials { .. } => "too-many-trials",
            PlanError::DuplicateTrials { .. } => "duplicate-trials",
            PlanError::TooLong { .. } => "recordings-too-long",
            PlanError::Option { .. } => "invalid-options",
            PlanError::Measures(m) => m.code(),
            PlanError::Fit(f) => f.code(),
        }
    }

    /// The option or part of the request it is about, as the service names it.
    pub fn field(&self) -> Option<String> {
        match self {
            PlanError::Option { field, .. } => Some(format!("options.{field}")),
            PlanError::Fit(f) => f.field(),
            _ => None,
        }
    }

    /// Line and column in the recording, where the error has them.
    pub fn location(&self) -> (Option<usize>, Option<usize>) {
        match self {
            PlanError::Reading { error, .. } => error.location(),
            _ => (None, None),
        }
    }

    /// The budget a refusal is about, by its name in the service's limits.
    pub fn limit(&self) -> Option<&'static str> {
        match self {
            PlanError::Reading { error, .. } => error.limit(),
            PlanError::TooManyTrials { .. } => Some("max_trials"),
            PlanError::TooLong { .. } => Some("max_total_duration_s"),
            PlanError::Option { field, .. } => match field.as_str() {
                "duration_s" => Some("max_duration_s"),
                "replicates" => Some("max_replicates"),
                "max_evaluations" => Some("max_evaluations"),
                _ => None,
            },
            _ => None,
        }
    }
}

fn invalid_option(field: &str, detail: String) -> PlanError {
    PlanError::Option {
        field: field.to_string(),
        detail,
    }
}

impl FitRequest {
    /// The checked fit: trials read and measured, options resolved and the
    /// whole fit, start point included, validated by the core once.
    pub fn plan(self, limits: &FitLimits) -> Result<PlannedFit, PlanError> {
        let o = self.overrides;
        let (target, trials, recording, left_out) = match self.source {
            FitSource::Measures(target) => {
                check_reported_target(&target, &o)?;
                (target, Vec::new(), None, None)
            }
            FitSource::Recordings(uploads) => {
                let TrialsRead {
                    names,
                    recordings: recs,
                    summary: read,
                } = read_trials(&uploads, &self.reading, limits)?;
                let (target, left_out) = recording_target(&recs, &self.reading, &o)?;
                let trials = names
                    .into_iter()
                    .zip(recs)
                    .map(|(name, r)| Trial {
                        name,
                        rate_hz: r.rate_hz,
                        cop_ap_mm: r.cop_ap_mm,
                        axis: r.axis,
                    })
                    .collect();
                (target, trials, Some(read), Some(left_out))
            }
        };
        let options = o.resolve(!trials.is_empty(), limits)?;
        let reference = plan_reference(&self.reading, recording.as_ref())?;
        let plan = FitPlan {
            target,
            trials,
            options,
            reference,
        };
        validate_fit(plan.input(), &plan.options)?;
        let summary = FitSummary {
            recording,
            warnings: left_out,
            subject: o.subject,
            ..FitSummary::of(&plan, o.label.as_deref())
        };
        Ok(PlannedFit { plan, summary })
    }
}

/// What the result will be placed against the norms with (none when
/// nothing was said of the person).
fn plan_reference(
    reading: &RecordingOptions,
    read: Option<&RecordingSummary>,
) -> Result<Option<PlanReference>, PlanError> {
    let query = reading.reference();
    query
        .check()
        .map_err(|detail| invalid_option("age", detail))?;
    Ok((!query.is_empty()).then(|| PlanReference {
        query,
        planar: read.and_then(|r| r.planar),
        duration_s: read.map(|r| r.duration_s / r.trials.max(1) as f64),
    }))
}

/// Reported measures are checked before anything else; `measures` selects
/// measures of an upload and has no meaning beside them.
fn check_reported_target(target: &Target, o: &FitOverrides) -> Result<(), PlanError> {
    target.validate().map_err(FitError::Target)?;
    if o.measures.is_some() {
        return Err(invalid_option(
            "measures",
            "options.measures selects measures of an uploaded recording; with reported measures, list them in target.measures".into(),
        ));
    }
    Ok(())
}

/// The recordings' measures under their protocol: the measures method's
/// target and the comparison a spectral report shows (measures that cannot
/// be used are left out, with why). Unless the protocol says otherwise,
/// each segment's line is removed: the record as the spectral fit sees it,
/// so that a drift it leaves out is left out of the comparison too.
fn recording_target(
    recs: &[Recording],
    reading: &RecordingOptions,
    o: &FitOverrides,
) -> Result<(Target, Vec<String>), PlanError> {
    let mut protocol = reading.protocol(ProtocolKind::Matched, recs)?;
    protocol.detrend = protocol.detrend.or(Some(Detrend::Line));
    let slices: Vec<&[f64]> = recs.iter().map(|r| r.cop_ap_mm.as_slice()).collect();
    let m = compute_measures_trials(&slices, recs[0].rate_hz, &protocol)?;
    Ok(Target::for_recording(
        protocol,
        &m.measures,
        o.measures.as_deref(),
        o.method.unwrap_or(Method::Spectral),
    ))
}

/// The trials of a request as read: a file split into several gives
/// each its own name (`file#2`).
#[derive(Debug, Clone, PartialEq)]
pub struct TrialsRead {
    pub names: Vec<String>,
    pub recordings: Vec<Recording>,
    pub summary: RecordingSummary,
}

/// Reads every trial within the budget: errors name the trial when there
/// are several; a trial given twice and trials too long together are
/// refused, and a split file's trials count against `max_trials` one by one.
pub fn read_trials(
    uploads: &[TrialUpload],
    opts: &RecordingOptions,
    limits: &FitLimits,
) -> Result<TrialsRead, PlanError> {
    if uploads.is_empty() {
        return Err(PlanError::NoTrials);
    }
    opts.reference()
        .check()
        .map_err(|detail| invalid_option("age", detail))?;
    if uploads.len() > limits.max_trials {
        return Err(PlanError::TooManyTrials {
            max: limits.max_trials,
        });
    }
    let ro = opts.read_options(limits.recording);
    let several = uploads.len() > 1;
    let split = opts.split_on.is_some();
    let mut recs: Vec<Recording> = Vec::with_capacity(uploads.len());
    let mut names: Vec<String> = Vec::with_capacity(uploads.len());
    let mut total_s = 0.0;
    for upload in uploads {
        let pieces =
            read_recordings_bytes(&upload.bytes, &ro).map_err(|error| PlanError::Reading {
                trial: several.then(|| upload.name.clone()),
                error,
            })?;
        for rec in pieces {
            let name = match &rec.piece {
                Some(p) if split => format!("{}#{}", upload.name, p.index),
                _ => upload.name.clone(),
            };
            if recs.len() == limits.max_trials {
                return Err(PlanError::TooManyTrials {
                    max: limits.max_trials,
                });
            }
            total_s += rec.duration_s;
            if let Some(i) = recs.iter().position(|r| r.cop_ap_mm == rec.cop_ap_mm) {
                return Err(PlanError::DuplicateTrials {
                    first: names[i].clone(),
                    second: name,
                });
            }
            if total_s > limits.max_total_duration_s {
                return Err(PlanError::TooLong {
                    max_s: limits.max_total_duration_s,
                    reached_at: name,
                });
            }
            recs.push(rec);
            names.push(name);
        }
    }
    let summary = recording_summary(&recs, &names);
    Ok(TrialsRead {
        names,
        recordings: recs,
        summary,
    })
}

/// What was read, over all trials (warnings prefixed by the trial when several).
/// The trials' mean 2-D panel, when every trial has one.
fn mean_planar(recs: &[Recording]) -> Option<PlanarMeasures> {
    let panels: Vec<PlanarMeasures> = recs.iter().map(|r| r.planar).collect::<Option<_>>()?;
    let n = panels.len() as f64;
    let mean = |f: fn(&PlanarMeasures) -> f64| panels.iter().map(f).sum::<f64>() / n;
    Some(PlanarMeasures {
        ellipse_area_95_mm2: mean(|p| p.ellipse_area_95_mm2),
        mean_velocity_mm_s: mean(|p| p.mean_velocity_mm_s),
        path_length_mm: mean(|p| p.path_length_mm),
        rms_ap_mm: mean(|p| p.rms_ap_mm),
        rms_ml_mm: mean(|p| p.rms_ml_mm),
        range_ap_mm: mean(|p| p.range_ap_mm),
        range_ml_mm: mean(|p| p.range_ml_mm),
        mean_frequency_hz: mean(|p| p.mean_frequency_hz),
    })
}

fn recording_summary(recs: &[Recording], names: &[String]) -> RecordingSummary {
    let first = &recs[0];
    let several = names.len() > 1;
    RecordingSummary {
        trials: recs.len(),
        samples: recs.iter().map(|r| r.samples).sum(),
        source_rate_hz: first.source_rate_hz,
        rate_hz: first.rate_hz,
        duration_s: recs.iter().map(|r| r.duration_s).sum(),
        axis: first.axis,
        axes: first.axes,
        axes_reason: first.axes_reason.clone(),
        column: first.column.clone(),
        column_reason: first.column_reason.clone(),
        other_column: first.other_column.clone(),
        units: first.units,
        units_source: first.units_source,
        time_column: first.time_column.clone(),
        planar: mean_planar(recs),
        pieces: recs
            .iter()
            .zip(names)
            .filter_map(|(r, name)| {
                r.piece.clone().map(|piece| TrialPiece {
                    trial: name.clone(),
                    piece,
                })
            })
            .collect(),
        warnings: recs
            .iter()
            .zip(names)
            .flat_map(|(r, name)| {
                r.warnings.iter().map(move |w| {
                    if several {
                        format!("{name}: {w}")
                    } else {
                        w.clone()
                    }
                })
            })
            .collect(),
    }
}

impl FitOverrides {
    /// The options these overrides give: each unset one from
    /// [`FitOptions::default`] (or the default for the method and
    /// likelihood), each set one checked against its range and `limits`.
    pub fn resolve(&self, has_trials: bool, limits: &FitLimits) -> Result<FitOptions, PlanError> {
        let defaults = FitOptions::default();
        let likelihood = self.likelihood.unwrap_or(defaults.likelihood);
        let method = self.method.unwrap_or(if has_trials {
            Method::Spectral
        } else {
            Method::Measures
        });
        let free = self
            .free
            .clone()
            .unwrap_or_else(|| FitOptions::default_free(method, likelihood));
        let body = self.body()?;
        let start = self.start_point(&free, &body)?;
        let (duration_s, replicates) = self.budget(limits, &defaults)?;
        self.check_label()?;
        Ok(FitOptions {
            free,
            start,
            body,
            duration_s,
            seed: self.seed.unwrap_or(defaults.seed),
            objective: self.objective.unwrap_or(defaults.objective),
            profile_kn: self.profile_kn.unwrap_or(defaults.profile_kn),
            replicates,
            max_evaluations: self.max_evaluations,
            method: self.method,
            engine: self.engine,
            band_hz: self.band_hz.unwrap_or_else(|| likelihood.default_band_hz()),
            likelihood,
            lab_filter: self.lab_filter()?,
            allow_unidentifiable: self
                .allow_unidentifiable
                .unwrap_or(defaults.allow_unidentifiable),
            ..defaults
        })
    }

    /// The body of `body` or `subject` (not both), else the default.
    pub fn body(&self) -> Result<Body, PlanError> {
        match (self.body, self.subject) {
            (Some(_), Some(_)) => Err(invalid_option(
                "subject",
                "options.subject and options.body both give the body; give one".into(),
            )),
            (Some(b), None) => Ok(b),
            (None, Some(s)) => Body::from_height_mass(s.height_m, s.mass_kg)
                .map_err(|e| invalid_option("subject", format!("options.{e}"))),
            (None, None) => Ok(Body::default()),
        }
    }

    /// The start point with the fixed values set: without an explicit
    /// start, the preset's gains scaled to the body.
    fn start_point(&self, free: &[ParamName], body: &Body) -> Result<ControlParams, PlanError> {
        let mut start = match &self.start {
            Some(s) => s.resolve(),
            None => ParamOverrides::default().resolve().scaled_to(body),
        };
        for (k, v) in self.fixed.iter().flatten() {
            if free.contains(k) {
                return Err(invalid_option(
                    &format!("fixed.{k}"),
                    format!(
                        "options.fixed.{k}: {k} is also listed in options.free; a parameter is either free or fixed"
                    ),
                ));
            }
            start.set(*k, *v);
        }
        Ok(start)
    }

    /// Simulated duration and replicates within the budget, and the
    /// evaluation budget's range.
    fn budget(&self, limits: &FitLimits, defaults: &FitOptions) -> Result<(f64, usize), PlanError> {
        let duration_s = self.duration_s.unwrap_or(defaults.duration_s);
        if !(duration_s.is_finite() && duration_s <= limits.max_duration_s) {
            return Err(invalid_option(
                "duration_s",
                format!(
                    "options.duration_s: {duration_s} s is over the {} s a fit may simulate per evaluation",
                    limits.max_duration_s
                ),
            ));
        }
        if let Some(seed) = self.seed.filter(|&s| s > crate::model::MAX_SEED) {
            return Err(invalid_option(
                "seed",
                format!(
                    "options.seed: {seed} is outside 0–{} (the integers every JSON client carries exactly)",
                    crate::model::MAX_SEED
                ),
            ));
        }
        let replicates = self.replicates.unwrap_or(defaults.replicates);
        if replicates == 0 || replicates > limits.max_replicates {
            return Err(invalid_option(
                "replicates",
                format!(
                    "options.replicates: {replicates} is outside 1–{}",
                    limits.max_replicates
                ),
            ));
        }
        if let Some(m) = self.max_evaluations
            && (m == 0 || m > limits.max_evaluations)
        {
            return Err(invalid_option(
                "max_evaluations",
                format!(
                    "options.max_evaluations: {m} is outside 1–{}",
                    limits.max_evaluations
                ),
            ));
        }
        Ok((duration_s, replicates))
    }

    /// The lab's declared filter (the order alone is no filter).
    fn lab_filter(&self) -> Result<Option<LabFilter>, PlanError> {
        match (self.lab_lowpass_hz, self.lab_lowpass_order) {
            (Some(hz), order) => LabFilter::declared(hz, order.unwrap_or(DEFAULT_LAB_FILTER_ORDER))
                .map(Some)
                .map_err(|e| invalid_option("lab_lowpass_hz", format!("options.{e}"))),
            (None, Some(_)) => Err(invalid_option(
                "lab_lowpass_order",
                "options.lab_lowpass_order: give lab_lowpass_hz too (the order alone is no filter)"
                    .into(),
            )),
            (None, None) => Ok(None),
        }
    }

    /// A label both stores keep as given: printable, at most
    /// [`MAX_LABEL_CHARS`] characters (PostgreSQL refuses NUL).
    fn check_label(&self) -> Result<(), PlanError> {
        let Some(l) = &self.label else {
            return Ok(());
        };
        if l.chars().count() > MAX_LABEL_CHARS {
            return Err(invalid_option(
                "label",
                format!("options.label: at most {MAX_LABEL_CHARS} characters"),
            ));
        }
        if let Some((i, c)) = l.chars().enumerate().find(|(_, c)| c.is_control()) {
            return Err(invalid_option(
                "label",
                format!(
                    "options.label: character {} is a control character (U+{:04X}); use printable text",
                    i + 1,
                    c as u32
                ),
            ));
        }
        Ok(())
    }
}

impl FitPlan {
    /// The input the fit runs on.
    pub fn input(&self) -> FitInput<'_> {
        if self.trials.is_empty() {
            FitInput::Measures(&self.target)
        } else {
            FitInput::Recording {
                trials: &self.trials,
                measures: &self.target,
            }
        }
    }

    /// The library options for this plan, run on `threads` threads.
    pub fn options(&self, threads: usize) -> FitOptions {
        FitOptions {
            threads,
            ..self.options.clone()
        }
    }

    /// Runs the fit on `threads` threads.
    pub fn run(
        &self,
        threads: usize,
        progress: &(dyn Fn(Progress) + Sync),
        cancel: &CancelToken,
    ) -> Result<FitReport, FitError> {
        let mut report = run_fit(self.input(), &self.options(threads), progress, cancel)?;
        report.norms = self.standing(&report, NormsTable::bundled());
        Ok(report)
    }

    /// `report` placed against `table` in the group the request named.
    pub fn standing(
        &self,
        report: &FitReport,
        table: &NormsTable,
    ) -> Option<crate::norms::Standing> {
        let r = self.reference.as_ref()?;
        table.standing(
            &r.query,
            &Placeable {
                planar: r.planar.as_ref(),
                fit: Some(report),
                trials: self.trials.len().max(1),
                duration_s: r.duration_s,
            },
        )
    }
}

impl FitSummary {
    /// A stored summary as far as it reads (one stored by an earlier
    /// release may lack fields or hold others): nothing when it does not.
    pub fn from_stored(stored: &serde_json::Value) -> FitSummary {
        serde_json::from_value(stored.clone()).unwrap_or_default()
    }

    /// The summary of a plan: method, protocol, measures, free parameters,
    /// seed, duration, replicates, objective, engine, band, trials.
    pub fn of(plan: &FitPlan, label: Option<&str>) -> FitSummary {
        let o = &plan.options;
        let method = plan.input().method(o);
        FitSummary {
            source: if plan.trials.is_empty() {
                "measures"
            } else {
                "recording"
            }
            .into(),
            method: Some(method),
            protocol: Some(plan.target.protocol.name),
            measures: plan.target.measures.keys().copied().collect(),
            free: o.free.clone(),
            seed: Some(o.seed),
            duration_s: Some(o.duration_s),
            replicates: Some(o.replicates),
            objective: Some(o.objective),
            engine: (method == Method::Measures).then(|| o.resolved_engine()),
            band_hz: (method == Method::Spectral).then_some(o.band_hz),
            likelihood: (method == Method::Spectral).then_some(o.likelihood),
            lab_filter: o.lab_filter,
            trials: plan.trials.iter().map(|t| t.name.clone()).collect(),
            body: Some(o.body),
            label: label.map(str::to_string),
            recording: None,
            warnings: None,
            subject: None,
        }
    }
}

/// The stored shape, current or as written before trials and options were kept.
#[derive(Deserialize)]
#[serde(untagged)]
enum StoredPlan {
    Current {
        target: Target,
        #[serde(default)]
        trials: Vec<Trial>,
        options: FitOptions,
        #[serde(default)]
        reference: Option<Box<PlanReference>>,
    },
    Flat(FlatPlan),
}

/// Fits queued by earlier releases kept their options flat beside the target.
#[derive(Deserialize)]
struct FlatPlan {
    target: Target,
    free: Vec<ParamName>,
    start: ControlParams,
    body: Body,
    duration_s: f64,
    seed: u64,
    objective: Objective,
    profile_kn: bool,
    replicates: usize,
    max_evaluations: Option<usize>,
}

impl<'de> Deserialize<'de> for FitPlan {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        Ok(match StoredPlan::deserialize(d)? {
            StoredPlan::Current {
                target,
                trials,
                options,
                reference,
            } => FitPlan {
                target,
                trials,
                options,
                reference: reference.map(|r| *r),
            },
            StoredPlan::Flat(f) => FitPlan {
                target: f.target,
                trials: Vec::new(),
                options: FitOptions {
                    free: f.free,
                    start: f.start,
                    body: f.body,
                    duration_s: f.duration_s,
                    seed: f.seed,
                    objective: f.objective,
                    profile_kn: f.profile_kn,
                    replicates: f.replicates,
                    max_evaluations: f.max_evaluations,
                    ..FitOptions::default()
                },
                reference: None,
            },
        })
    }
}

/// `TargetError` reaches a request's caller through the fit's error.
impl From<TargetError> for PlanError {
    fn from(e: TargetError) -> Self {
        PlanError::Fit(FitError::Target(e))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{SimConfig, simulate};

    #[test]
    fn a_plan_stored_by_an_earlier_release_still_reads() {
        let old = r#"{"target": {"protocol": {"name": "full-record"}, "measures": {"MV": 5.9}},
            "free": ["kp", "kn"], "start": {"kp": 16.7, "kd": 4.83, "ki": 0.6, "delay": 0.171, "kn": 462.0},
            "body": {}, "duration_s": 200.0, "seed": 3, "objective": "logratio", "profile_kn": true,
            "replicates": 2, "max_evaluations": null}"#;
        let plan: FitPlan = serde_json::from_str(old).unwrap();
        assert_eq!(plan.options.free, vec![ParamName::Kp, ParamName::Kn]);
        assert_eq!(plan.options.seed, 3);
        assert_eq!(plan.options.replicates, 2);
        assert!(plan.trials.is_empty());
        let again: FitPlan = serde_json::from_str(&serde_json::to_string(&plan).unwrap()).unwrap();
        assert_eq!(again, plan);
    }

    fn csv_of(seed: u64, duration_s: f64) -> Vec<u8> {
        let sim = simulate(
            &crate::model::Preset::CenterNormal.params(),
            &Body::default(),
            &SimConfig {
                duration_s,
                seed,
                ..SimConfig::default()
            },
        )
        .unwrap();
        let mut s = String::from("time_s,cop_ap_mm\n");
        for (i, x) in sim.cop_ap_mm.iter().enumerate() {
            s.push_str(&format!("{:.2},{x:.4}\n", i as f64 / sim.rate_hz));
        }
        s.into_bytes()
    }

    fn upload(name: &str, bytes: Vec<u8>) -> TrialUpload {
        TrialUpload {
            name: name.into(),
            bytes,
        }
    }

    fn request(uploads: Vec<TrialUpload>, overrides: FitOverrides) -> FitRequest {
        FitRequest {
            source: FitSource::Recordings(uploads),
            reading: RecordingOptions::default(),
            overrides,
        }
    }

    #[test]
    fn a_recording_request_becomes_a_spectral_plan_with_the_defaults() {
        let planned = request(
            vec![upload("a.csv", csv_of(1, 30.0))],
            FitOverrides::default(),
        )
        .plan(&FitLimits::default())
        .unwrap();
        let o = &planned.plan.options;
        assert_eq!(
            o.free,
            FitOptions::default_free(Method::Spectral, SpectralLikelihood::Debiased)
        );
        assert_eq!(o.band_hz, SpectralLikelihood::Debiased.default_band_hz());
        assert_eq!(planned.plan.trials.len(), 1);
        assert_eq!(planned.summary.source, "recording");
        assert_eq!(planned.summary.method, Some(Method::Spectral));
        assert_eq!(planned.summary.trials, vec!["a.csv".to_string()]);
        let read = planned.summary.recording.as_ref().unwrap();
        assert_eq!(read.samples, 3000);
        assert_eq!(read.rate_hz, 100.0);
    }

    #[test]
    fn each_budget_is_checked_before_the_work() {
        let limits = FitLimits {
            max_trials: 1,
            ..FitLimits::default()
        };
        let two = vec![upload("a", csv_of(1, 20.0)), upload("b", csv_of(2, 20.0))];
        let e = request(two.clone(), FitOverrides::default())
            .plan(&limits)
            .unwrap_err();
        assert!(matches!(e, PlanError::TooManyTrials { max: 1 }), "{e}");
        assert_eq!(e.limit(), Some("max_trials"));

        let limits = FitLimits {
            max_total_duration_s: 30.0,
            ..FitLimits::default()
        };
        let e = request(two, FitOverrides::default())
            .plan(&limits)
            .unwrap_err();
        assert!(
            matches!(&e, PlanError::TooLong { reached_at, .. } if reached_at == "b"),
            "{e}"
        );

        let same = vec![upload("a", csv_of(1, 20.0)), upload("b", csv_of(1, 20.0))];
        let e = request(same, FitOverrides::default())
            .plan(&FitLimits::default())
            .unwrap_err();
        assert!(
            e.to_string()
                .starts_with("'b' holds the same samples as 'a'"),
            "{e}"
        );

        let e = request(
            vec![upload("a", csv_of(1, 20.0))],
            FitOverrides {
                replicates: Some(65),
                ..FitOverrides::default()
            },
        )
        .plan(&FitLimits::default())
        .unwrap_err();
        assert_eq!(e.to_string(), "options.replicates: 65 is outside 1–64");
        assert_eq!(e.limit(), Some("max_replicates"));
    }

    #[test]
    fn a_reading_error_names_the_trial_when_there_are_several() {
        let bad = b"time_s,cop_ap_mm\n0.00,1.0\n0.01,oops\n".to_vec();
        let e = request(
            vec![upload("good.csv", csv_of(1, 20.0)), upload("bad.csv", bad)],
            FitOverrides::default(),
        )
        .plan(&FitLimits::default())
        .unwrap_err();
        assert!(e.to_string().starts_with("bad.csv: line 3"), "{e}");
    }

    #[test]
    fn conflicting_options_name_their_field() {
        let cases = [
            (
                FitOverrides {
                    free: Some(vec![ParamName::Kp, ParamName::Kn]),
                    fixed: Some(BTreeMap::from([(ParamName::Kp, 15.0)])),
                    ..FitOverrides::default()
                },
                "fixed.kp",
            ),
            (
                FitOverrides {
                    body: Some(Body::default()),
                    subject: Some(Subject {
                        height_m: 1.7,
                        mass_kg: 70.0,
                    }),
                    ..FitOverrides::default()
                },
                "subject",
            ),
            (
                FitOverrides {
                    lab_lowpass_order: Some(2),
                    ..FitOverrides::default()
                },
                "lab_lowpass_order",
            ),
            (
                FitOverrides {
                    label: Some("a\u{0}b".into()),
                    ..FitOverrides::default()
                },
                "label",
            ),
        ];
        for (o, field) in cases {
            match o.resolve(true, &FitLimits::default()) {
                Err(PlanError::Option { field: f, detail }) => {
                    assert_eq!(f, field);
                    assert!(detail.starts_with(&format!("options.{field}")), "{detail}");
                }
                other => panic!("{field}: {other:?}"),
            }
        }
    }

    #[test]
    fn reported_measures_refuse_a_measure_selection() {
        let target = Target::from_json(
            r#"{"protocol": "full-record", "measures": {"MD": 2.2, "RMS": 2.8, "MV": 5.9, "DS": 2.35, "MFREQ": 0.47}}"#,
        )
        .unwrap();
        let e = FitRequest {
            source: FitSource::Measures(target),
            reading: RecordingOptions::default(),
            overrides: FitOverrides {
                measures: Some(vec![MeasureName::MD]),
                ..FitOverrides::default()
            },
        }
        .plan(&FitLimits::default())
        .unwrap_err();
        assert!(
            matches!(&e, PlanError::Option { field, .. } if field == "measures"),
            "{e}"
        );
    }
}
