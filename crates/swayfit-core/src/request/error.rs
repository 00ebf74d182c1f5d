//! Why a request is not a fit or a measurement, in one table: every
//! refusal a request can get from the core, with its code (the last part
//! of the service's problem type `urn:swayfit:problem:<code>`, the Python
//! package's `error.code`), title, HTTP status, field, location in the
//! recording and the limit it broke. The service's own catalogue keeps only
//! what is the service's (keys, idempotency, paging, storage, media types).

use crate::fit::{FitError, TargetError};
use crate::measures::MeasureError;
use crate::model::ModelError;
use crate::norms::{GroupError, SubjectsError};
use crate::recording::RecordingError;
use crate::report::SessionFilesError;
use crate::spectral::ExpectedError;

/// A kind of refusal: its code, title and the HTTP status it is answered with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Refusal {
    pub code: &'static str,
    pub title: &'static str,
    pub status: u16,
}

impl Refusal {
    const fn new(status: u16, code: &'static str, title: &'static str) -> Refusal {
        Refusal {
            code,
            title,
            status,
        }
    }
}

/// The refusals whose code is fixed, by name. Recordings' and measures'
/// refusals take their code from the error (`RecordingError::code`,
/// `MeasureError::code`) and their title and status from their family.
#[rustfmt::skip]
pub mod refusal {
    use super::Refusal;

    pub const MISSING_RECORDING: Refusal = Refusal::new(400, "missing-recording", "No recording");
    pub const TOO_MANY_TRIALS: Refusal = Refusal::new(413, "too-many-trials", "Too large");
    pub const DUPLICATE_TRIALS: Refusal = Refusal::new(422, "duplicate-trials", "The same recording twice");
    pub const RECORDINGS_TOO_LONG: Refusal = Refusal::new(422, "recordings-too-long", "Recordings too long");
    pub const INVALID_OPTIONS: Refusal = Refusal::new(422, "invalid-options", "Invalid fit options");
    pub const INVALID_TARGET: Refusal = Refusal::new(422, "invalid-target", "Invalid target");
    pub const INVALID_PARAMETERS: Refusal = Refusal::new(422, "invalid-parameters", "Invalid model parameters");
    pub const UNSTABLE_PARAMETERS: Refusal = Refusal::new(422, "unstable-parameters", "Unstable parameter set");
    pub const UNSTABLE_START: Refusal = Refusal::new(422, "unstable-start", "Unstable start point");
    pub const INVALID_RECORDING: Refusal = Refusal::new(422, "invalid-recording", "Unusable recording");
    pub const NO_SWAY: Refusal = Refusal::new(422, "no-sway", "No sway to expect");
    pub const NO_FILES: Refusal = Refusal::new(422, "no-files", "No files to fit");
    pub const INVALID_SUBJECTS: Refusal = Refusal::new(422, "invalid-subjects", "Unusable subjects table");
    pub const INTERNAL: Refusal = Refusal::new(500, "internal", "Internal error");

    /// Families: a recording that is too large, malformed text, or
    /// well-formed but unusable; measures that cannot be computed.
    pub(super) const RECORDING_TOO_LARGE: (u16, &str) = (413, "Recording too large");
    pub(super) const MALFORMED_RECORDING: (u16, &str) = (400, "Malformed recording");
    pub(super) const UNUSABLE_RECORDING: (u16, &str) = (422, "Unusable recording");
    pub(super) const MEASURES: (u16, &str) = (422, "Measures cannot be computed");
}

/// Why a batch cannot start (a file that cannot be fitted is a row, not this).
#[derive(Debug, thiserror::Error)]
pub enum BatchError {
    /// The folders cannot be listed or hold nothing to fit.
    #[error(transparent)]
    Files(#[from] SessionFilesError),
    /// The subjects table cannot be read.
    #[error("cannot read {path}: {source}")]
    SubjectsUnreadable {
        path: String,
        source: std::io::Error,
    },
    /// The subjects table is not one, or names no file of the session.
    #[error("{path}: {error}")]
    Subjects { path: String, error: SubjectsError },
}

/// Why two visits cannot be compared.
#[derive(Debug, thiserror::Error)]
pub enum CompareError {
    #[error("{visit} visit: {error}")]
    Batch {
        visit: &'static str,
        error: Box<BatchError>,
    },
    #[error(
        "{visit} visit: {count} trials; a comparison takes at most {max} per visit: give the visit's folder of one person"
    )]
    TooManyTrials {
        visit: &'static str,
        count: usize,
        max: usize,
    },
    #[error("{visit} visit: no trial was fitted ({reason})")]
    NothingFitted { visit: &'static str, reason: String },
    #[error(
        "the subjects table names more than one person among the visits' files ({names}): a comparison is of one person's visits; compare each person's on their own"
    )]
    NotOnePerson { names: String },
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
    /// A parameter set or body out of its range.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// The model's expected measures cannot be computed for the point.
    #[error(transparent)]
    Expected(#[from] ExpectedError),
    /// A session's files or subjects table cannot be used.
    #[error(transparent)]
    Batch(#[from] BatchError),
    /// Two visits that cannot be compared.
    #[error(transparent)]
    Compare(#[from] CompareError),
    /// A study whose effects cannot be estimated.
    #[error(transparent)]
    Group(#[from] GroupError),
    /// A part of the request that is not the JSON it must be (`target`,
    /// the options' objects); `field` names it.
    #[error("{field}: {detail}")]
    Unreadable { field: &'static str, detail: String },
}

impl PlanError {
    /// The refusal's code, title and status.
    pub fn refusal(&self) -> Refusal {
        use refusal::*;
        let family = |(status, title): (u16, &'static str), code| Refusal {
            code,
            title,
            status,
        };
        match self {
            PlanError::Reading { error, .. } => recording_refusal(error),
            PlanError::NoTrials => MISSING_RECORDING,
            PlanError::TooManyTrials { .. } => TOO_MANY_TRIALS,
            PlanError::DuplicateTrials { .. } => DUPLICATE_TRIALS,
            PlanError::TooLong { .. } => RECORDINGS_TOO_LONG,
            PlanError::Option { .. } => INVALID_OPTIONS,
            PlanError::Measures(m) => family(MEASURES, m.code()),
            PlanError::Fit(f) => fit_refusal(f),
            PlanError::Model(_) => INVALID_PARAMETERS,
            PlanError::Expected(e) => match e {
                ExpectedError::Measure(m) => family(MEASURES, m.code()),
                ExpectedError::Model(_) => INVALID_PARAMETERS,
                ExpectedError::Unstable { .. } => UNSTABLE_PARAMETERS,
                ExpectedError::NoSway => NO_SWAY,
                ExpectedError::Spectrum(_) | ExpectedError::NotFinite { .. } => INVALID_PARAMETERS,
            },
            PlanError::Batch(b) => batch_refusal(b),
            PlanError::Compare(c) => match c {
                CompareError::Batch { error, .. } => batch_refusal(error),
                CompareError::TooManyTrials { .. } => TOO_MANY_TRIALS,
                CompareError::NothingFitted { .. } => NO_FILES,
                CompareError::NotOnePerson { .. } => INVALID_SUBJECTS,
            },
            PlanError::Group(_) => INVALID_SUBJECTS,
            PlanError::Unreadable {
                field: "target", ..
            } => INVALID_TARGET,
            PlanError::Unreadable { .. } => INVALID_OPTIONS,
        }
    }

    /// The problem's code: the last part of its type in the service
    /// (`urn:swayfit:problem:<code>`), the Python package's `error.code`.
    pub fn code(&self) -> &'static str {
        self.refusal().code
    }

    /// The option or part of the request it is about, as the service names it.
    pub fn field(&self) -> Option<String> {
        match self {
            PlanError::Option { field, .. } => Some(format!("options.{field}")),
            PlanError::Fit(f) => f.field(),
            PlanError::Measures(MeasureError::InvalidSetting { name, .. }) => {
                Some((*name).to_string())
            }
            PlanError::Model(m) => model_field(m),
            PlanError::Expected(e) => match e {
                ExpectedError::Model(m) => model_field(m).map(|f| format!("params.{f}")),
                ExpectedError::Measure(MeasureError::InvalidSetting { name, .. }) => {
                    Some((*name).to_string())
                }
                ExpectedError::Unstable { .. } => Some("params".into()),
                ExpectedError::NoSway => Some("params.kn".into()),
                _ => None,
            },
            PlanError::Unreadable { field, .. } => Some((*field).to_string()),
            PlanError::Compare(
                CompareError::Batch { visit, .. }
                | CompareError::TooManyTrials { visit, .. }
                | CompareError::NothingFitted { visit, .. },
            ) => Some((*visit).to_string()),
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

/// A batch's refusal: no files, or a subjects table that cannot be used.
fn batch_refusal(e: &BatchError) -> Refusal {
    match e {
        BatchError::Files(_) => refusal::NO_FILES,
        _ => refusal::INVALID_SUBJECTS,
    }
}

/// A refusal of one option, named by its field under `options`.
pub(crate) fn invalid_option(field: &str, detail: String) -> PlanError {
    PlanError::Option {
        field: field.to_string(),
        detail,
    }
}

/// A recording's refusal: its own code, its family's title and status.
fn recording_refusal(e: &RecordingError) -> Refusal {
    let (status, title) = if e.is_too_large() {
        refusal::RECORDING_TOO_LARGE
    } else if e.is_malformed() {
        refusal::MALFORMED_RECORDING
    } else {
        refusal::UNUSABLE_RECORDING
    };
    Refusal {
        code: e.code(),
        title,
        status,
    }
}

fn fit_refusal(e: &FitError) -> Refusal {
    match e {
        FitError::Target(_) => refusal::INVALID_TARGET,
        FitError::Options { .. } => refusal::INVALID_OPTIONS,
        FitError::UnstableStart { .. } | FitError::UnstableStartLoop { .. } => {
            refusal::UNSTABLE_START
        }
        FitError::Trial { .. } => refusal::INVALID_RECORDING,
    }
}

fn model_field(e: &ModelError) -> Option<String> {
    match e {
        ModelError::InvalidParameter { name, .. } => Some((*name).to_string()),
        ModelError::DurationTooShort { .. } => Some("duration_s".to_string()),
        ModelError::IncompatibleRate { .. } => None,
    }
}

/// A recording's refusal reaches a request's caller as one of its trials'.
impl From<RecordingError> for PlanError {
    fn from(error: RecordingError) -> Self {
        PlanError::Reading { trial: None, error }
    }
}

/// `TargetError` reaches a request's caller through the fit's error.
impl From<TargetError> for PlanError {
    fn from(e: TargetError) -> Self {
        PlanError::Fit(FitError::Target(e))
    }
}
