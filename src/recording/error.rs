//! What can be wrong with a recording, with the line and column it is at.

use super::units::Units;

/// Why a recording cannot be read. Lines and columns count from 1.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RecordingError {
    #[error("the recording is empty: send a CSV/TSV text with one sample per line")]
    Empty,
    #[error(
        "the recording is not text: a NUL byte at offset {offset} (line {line}); upload the COP as CSV/TSV text"
    )]
    NotText { offset: usize, line: usize },
    #[error(
        "line {line}, column {column} ('{name}'): '{value}' is not a number; every cell of the time and AP columns must be numeric"
    )]
    NotANumber {
        line: usize,
        column: usize,
        name: String,
        value: String,
    },
    #[error("line {line}, column {column} ('{name}') is blank; remove the row or fill the gap")]
    BlankCell {
        line: usize,
        column: usize,
        name: String,
    },
    #[error(
        "line {line}, column {column} ('{name}') is '{value}', not a finite number; gaps in the recording must be removed or filled before upload"
    )]
    NotFinite {
        line: usize,
        column: usize,
        name: String,
        value: String,
    },
    #[error("line {line} has {found} cells but column {needed} is needed")]
    ShortRow {
        line: usize,
        found: usize,
        needed: usize,
    },
    #[error(
        "line {line}: time {value} s does not increase (previous {previous} s); the time column must be strictly increasing"
    )]
    TimeNotIncreasing {
        line: usize,
        previous: f64,
        value: f64,
    },
    #[error(
        "line {line}: time step {step_s} s differs from the usual {expected_s} s; the recording must be sampled at a constant rate without gaps"
    )]
    IrregularTime {
        line: usize,
        step_s: f64,
        expected_s: f64,
    },
    #[error(
        "no time column found and no rate given: add a time column (e.g. 'time_s') or pass rate (Hz)"
    )]
    RateUnknown,
    #[error("rate {given_hz} Hz was given but the time column says {from_time_hz} Hz")]
    RateMismatch { given_hz: f64, from_time_hz: f64 },
    #[error("rate {0} Hz is invalid: it must be a positive number of samples per second")]
    InvalidRate(f64),
    #[error("column '{requested}' not found; the columns are: {available}")]
    ColumnNotFound {
        requested: String,
        available: String,
    },
    #[error(
        "cannot tell which column is anterior-posterior COP among: {available}; pass column (a name or a number from 1)"
    )]
    AmbiguousColumn { available: String },
    #[error(
        "only {samples} samples ({duration_s:.2} s); at least {min_s} s of recording is needed"
    )]
    TooShort {
        samples: usize,
        duration_s: f64,
        min_s: f64,
    },
    #[error(
        "the AP sway has an RMS of {rms_mm:.4} mm taking the column as {units}, implausible for quiet standing (0.5–50 mm); {hint}"
    )]
    ImplausibleSway {
        rms_mm: f64,
        units: Units,
        hint: String,
    },
    #[error(
        "the recording has {lines} lines, more than the {max} one recording may have; send a shorter recording or one at a lower rate"
    )]
    TooManyLines { lines: usize, max: usize },
    #[error("{}", rate_out_of_range(*rate_hz, *min_hz, *max_hz, *from_time))]
    RateOutOfRange {
        rate_hz: f64,
        min_hz: f64,
        max_hz: f64,
        /// Whether the rate came from the time column (else it was given).
        from_time: bool,
    },
    #[error(
        "the recording lasts {duration_s:.1} s, longer than the {max_s} s one recording may last; cut it into trials"
    )]
    TooLong { duration_s: f64, max_s: f64 },
    #[error("{0}")]
    Resampling(String),
}

/// The message of [`RecordingError::RateOutOfRange`]: where the rate came
/// from and what would fix it.
fn rate_out_of_range(rate_hz: f64, min_hz: f64, max_hz: f64, from_time: bool) -> String {
    let source = if from_time {
        "the time column gives"
    } else {
        "the given rate is"
    };
    let hint = if from_time && rate_hz < min_hz {
        "; if the time column is in ms or µs, pass time_units=ms or time_units=us"
    } else if from_time {
        "; if the time column is in minutes or hours, convert it to seconds"
    } else {
        "; pass the rate in samples per second (Hz)"
    };
    format!(
        "{source} {rate_hz} Hz, outside the {min_hz}–{max_hz} Hz a force plate samples quiet stance at{hint}"
    )
}

impl RecordingError {
    /// Stable short code of the error kind (used as the problem type on the API).
    pub fn code(&self) -> &'static str {
        match self {
            RecordingError::Empty => "empty-recording",
            RecordingError::NotText { .. } => "not-text",
            RecordingError::NotANumber { .. } => "not-a-number",
            RecordingError::BlankCell { .. } => "blank-cell",
            RecordingError::NotFinite { .. } => "not-finite",
            RecordingError::ShortRow { .. } => "short-row",
            RecordingError::TimeNotIncreasing { .. } => "time-not-increasing",
            RecordingError::IrregularTime { .. } => "irregular-time",
            RecordingError::RateUnknown => "rate-unknown",
            RecordingError::RateMismatch { .. } => "rate-mismatch",
            RecordingError::InvalidRate(_) => "invalid-rate",
            RecordingError::ColumnNotFound { .. } => "column-not-found",
            RecordingError::AmbiguousColumn { .. } => "ambiguous-column",
            RecordingError::TooShort { .. } => "recording-too-short",
            RecordingError::ImplausibleSway { .. } => "implausible-units",
            RecordingError::TooManyLines { .. } => "too-many-lines",
            RecordingError::RateOutOfRange { .. } => "rate-out-of-range",
            RecordingError::TooLong { .. } => "recording-too-long",
            RecordingError::Resampling(_) => "resampling-failed",
        }
    }

    /// True for syntax errors (malformed text), false for well-formed but unusable data.
    pub fn is_malformed(&self) -> bool {
        matches!(
            self,
            RecordingError::Empty
                | RecordingError::NotText { .. }
                | RecordingError::NotANumber { .. }
                | RecordingError::BlankCell { .. }
                | RecordingError::ShortRow { .. }
        )
    }

    /// The limit the recording broke (a [`super::RecordingLimits`] field), if any.
    pub fn limit(&self) -> Option<&'static str> {
        match self {
            RecordingError::TooManyLines { .. } => Some("max_lines"),
            RecordingError::RateOutOfRange {
                rate_hz, min_hz, ..
            } => Some(if rate_hz < min_hz {
                "min_rate_hz"
            } else {
                "max_rate_hz"
            }),
            RecordingError::TooLong { .. } => Some("max_duration_s"),
            _ => None,
        }
    }

    /// True when the recording is too large to take (answered 413).
    pub fn is_too_large(&self) -> bool {
        matches!(self, RecordingError::TooManyLines { .. })
    }

    /// (line, column) the error points at, both from 1.
    pub fn location(&self) -> (Option<usize>, Option<usize>) {
        match self {
            RecordingError::NotANumber { line, column, .. }
            | RecordingError::BlankCell { line, column, .. }
            | RecordingError::NotFinite { line, column, .. } => (Some(*line), Some(*column)),
            RecordingError::NotText { line, .. }
            | RecordingError::ShortRow { line, .. }
            | RecordingError::TimeNotIncreasing { line, .. }
            | RecordingError::IrregularTime { line, .. } => (Some(*line), None),
            _ => (None, None),
        }
    }
}
