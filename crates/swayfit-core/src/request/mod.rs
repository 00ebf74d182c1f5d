//! What was asked, apart from the engine that answers it: the one room
//! every face (the service, the command line, Python) goes through. A
//! request's options are spelled once here ([`RecordingOptions`],
//! [`FitOverrides`], their flat `name=value` spelling), held to one budget
//! ([`FitLimits`]), and taken through one of three doors: a fit
//! ([`FitRequest::plan`] → a checked [`FitPlan`]), measures
//! ([`MeasuresRequest::measure`]) and a session's batch ([`run_batch`]).
//! Every refusal a request can get is in one table ([`error`]).
//!
//! This room sits above `fit/`, `norms/` and `report/`: the engine never
//! reads a request, and a result is placed against the norms here.

mod batch;
mod compare;
pub mod error;
mod fit;
mod flat;
mod group;
mod limits;
mod measures;
mod options;
mod stored;
mod trials;

pub use batch::{BatchRequest, MAX_SHARDS, Shard, ShardError, fit_session_file, run_batch};
pub use compare::{CompareRequest, VisitFit, compare_fits, run_compare};
pub use error::{BatchError, CompareError, PlanError};
pub use fit::{FitPlan, FitRequest, FitSource, FitSummary, PlanReference, PlannedFit};
pub use flat::{FlatOptionError, FlatOptions, split_flat_option};
pub use group::{GroupRequest, group_trials, run_group, run_group_study};
pub use limits::{FitLimits, MAX_LABEL_CHARS};
pub use measures::{MeasuredTrial, MeasuresAnswer, MeasuresRequest};
pub use options::{
    DEFAULT_FIT_PROTOCOL, DEFAULT_MEASURES_PROTOCOL, FitOverrides, RecordingOptions, Subject,
};
pub use stored::stored_trials;
pub use trials::{MAX_UPLOAD_NAME_CHARS, TrialUpload, TrialsRead, read_trials};
