//! What can be wrong with a recording, with the line and column it is at.

use super::units::{MomentUnits, Units};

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
    #[error(
        "line {line}, column {column} ('{name}') is blank; pass fill_gaps to interpolate gaps of up to 0.1 s, or fill it"
    )]
    BlankCell {
        line: usize,
        column: usize,
        name: String,
    },
    #[error(
        "line {line}, column {column} ('{name}') is '{value}', not a finite number; pass fill_gaps to interpolate gaps of up to 0.1 s, or fill it"
    )]
    NotFinite {
        line: usize,
        column: usize,
        name: String,
        value: String,
    },
    #[error(
        "plate_spacing_mm = {value} cannot be taken: give the distance between the plates' centres, 0 < mm ≤ {max_mm}"
    )]
    InvalidPlateSpacing { value: f64, max_mm: f64 },
    #[error("{option}: {why}")]
    InvalidBoard { option: &'static str, why: String },
    #[error(
        "line {line}: the board holds {total_kg:.1} kg, less than the {min_kg} kg of someone standing on it (empty, stepping on or off, or loads in other units): keep a window where someone stands (start_s, end_s), or check the tare and units"
    )]
    BoardUnloaded {
        line: usize,
        total_kg: f64,
        min_kg: f64,
    },
    #[error("columns: {why}")]
    InvalidColumnNames { why: String },
    #[error("{option} = {value} cannot be taken: give {valid}")]
    InvalidSegmenting {
        option: &'static str,
        value: String,
        valid: String,
    },
    #[error(
        "the window {start_s}–{end_s} s lies outside the record, which is {duration_s} s long: give start_s and end_s within it"
    )]
    WindowOutsideRecord {
        start_s: f64,
        end_s: f64,
        duration_s: f64,
    },
    #[error(
        "the split column '{column}' marks {found} trials, more than the {max} one file may hold: check split_on (and split_threshold: a noisy channel crosses a level near its mean at every sample)"
    )]
    TooManyPieces {
        found: usize,
        max: usize,
        column: String,
    },
    #[error(
        "the split column '{column}' has {how}: nothing to split on; check split_on and split_threshold"
    )]
    NoPieces { column: String, how: String },
    #[error(
        "line {line}, split column '{column}': '{value}' is not a number; a trigger (split_threshold) must be numeric, a label column is split without split_threshold"
    )]
    TriggerNotANumber {
        line: usize,
        column: String,
        value: String,
    },
    #[error(
        "a trial starts {trial_start_s} s into the record, too early for the {baseline_s} s of baseline before it: give a shorter split_baseline_s"
    )]
    BaselineOutsideRecord { trial_start_s: f64, baseline_s: f64 },
    #[error(
        "split_baseline_s takes the unloaded plate's offsets off forces and moments; this file's COP is a column ('{column}'), whose mean is removed anyway: leave split_baseline_s out"
    )]
    BaselineNeedsForces { column: String },
    #[error(
        "{what} applies to text files; a C3D file is windowed with start_s and end_s, and one C3D file is one trial"
    )]
    NotForC3d { what: &'static str },
    #[error(
        "this file splits into {pieces} trials: read it with the reader of several recordings (a fit or measures takes them all)"
    )]
    SeveralPieces { pieces: usize },
    #[error(
        "every trial of the split column '{column}' is shorter than {min_s} s ({pieces} found, the longest {longest_s:.1} s): nothing to measure"
    )]
    PiecesTooShort {
        column: String,
        pieces: usize,
        longest_s: f64,
        min_s: f64,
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
        "line {line}: the time step of {step_s:.6} s is neither the usual {expected_s:.6} s nor a whole number of them; the recording must be sampled at a constant rate"
    )]
    IrregularTime {
        line: usize,
        step_s: f64,
        expected_s: f64,
    },
    #[error(
        "line {line}: {missing} sample(s) missing between t = {from_s} and {to_s} (a gap of {gap_s:.3} s); pass fill_gaps to interpolate gaps of up to {max_s} s, or cut the recording there"
    )]
    Gap {
        line: usize,
        missing: usize,
        from_s: f64,
        to_s: f64,
        gap_s: f64,
        max_s: f64,
    },
    #[error(
        "line {line}: a gap of {gap_s:.3} s ({missing} samples) is longer than the {max_s} s that is interpolated; cut the recording before or after it"
    )]
    GapTooLong {
        line: usize,
        missing: usize,
        gap_s: f64,
        max_s: f64,
    },
    #[error(
        "line {line}: the recording {edge} with missing samples, which cannot be interpolated; cut them off"
    )]
    GapAtEdge { line: usize, edge: &'static str },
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
        "the upload is {kind}, not text: export the sheet as CSV (in Excel: File → Save As → CSV UTF-8) and send that"
    )]
    Spreadsheet { kind: &'static str },
    #[error("the C3D file cannot be read: {reason}")]
    C3d { reason: String },
    #[error("the gzip stream cannot be read ({reason}): send the file whole, or uncompressed")]
    BadGzip { reason: String },
    #[error(
        "the gzip content is larger than the {max_bytes} bytes one recording may have uncompressed; cut it into trials"
    )]
    DecompressedTooLarge { max_bytes: usize },
    #[error(
        "plate_origin_z_mm = {value} is not a depth within ±{max_mm} mm: give how far below the plate's surface the origin of its moments lies"
    )]
    InvalidOriginZ { value: f64, max_mm: f64 },
    #[error(
        "no {axis} COP column among: {available}; pass column (a name or a number from 1) with the axis it holds"
    )]
    NoAxisColumn {
        axis: &'static str,
        available: String,
    },
    #[error(
        "the vertical force '{column}' is {fz_n:.1} N at line {line}, below 10 % of its median ({median_n:.1} N): no one was standing on the plate there; cut the recording to the standing part"
    )]
    OffPlate {
        column: String,
        line: usize,
        fz_n: f64,
        median_n: f64,
    },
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
    #[error(
        "column '{column}' holds {kind}, not a centre-of-pressure position; pass column with the COP column ({available})"
    )]
    NotCop {
        column: String,
        kind: &'static str,
        available: String,
    },
    #[error(
        "no units in the header of '{column}' and none given, and its sway (RMS {rms_mm:.2} if mm, {:.1} if cm) is plausible either way; pass units=mm or units=cm",
        rms_mm * 10.0
    )]
    UnitsAmbiguous { column: String, rms_mm: f64 },
    /// The COP from the moments is implausible in the moment unit used:
    /// names the unit the values look like.
    #[error(
        "with the moments of '{column}' read as {} the sway has an RMS of {rms_mm:.4} mm, implausible for quiet standing (0.5–50 mm); {}",
        units.words(),
        moment_hint(looks_like)
    )]
    ImplausibleMoments {
        column: String,
        rms_mm: f64,
        units: MomentUnits,
        looks_like: Option<MomentUnits>,
    },
    #[error("{0}")]
    Resampling(String),
}

/// What the values of an implausible moment COP look like.
fn moment_hint(looks_like: &Option<MomentUnits>) -> String {
    match looks_like {
        Some(u) => format!(
            "the moments look like {}: pass moment_units={u}",
            u.words()
        ),
        None => "check that the columns are the plate's moments and vertical force, or pass moment_units (Nm, Ncm or Nmm)".into(),
    }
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
            RecordingError::Gap { .. } => "gap",
            RecordingError::GapTooLong { .. } => "gap-too-long",
            RecordingError::GapAtEdge { .. } => "gap-at-edge",
            RecordingError::RateUnknown => "rate-unknown",
            RecordingError::RateMismatch { .. } => "rate-mismatch",
            RecordingError::InvalidRate(_) => "invalid-rate",
            RecordingError::ColumnNotFound { .. } => "column-not-found",
            RecordingError::AmbiguousColumn { .. } => "ambiguous-column",
            RecordingError::NoAxisColumn { .. } => "no-axis-column",
            RecordingError::InvalidOriginZ { .. } => "invalid-plate-origin",
            RecordingError::Spreadsheet { .. } => "spreadsheet-not-text",
            RecordingError::BadGzip { .. } => "bad-gzip",
            RecordingError::C3d { .. } => "bad-c3d",
            RecordingError::DecompressedTooLarge { .. } => "decompressed-too-large",
            RecordingError::OffPlate { .. } => "off-plate",
            RecordingError::TooShort { .. } => "recording-too-short",
            RecordingError::ImplausibleSway { .. } | RecordingError::ImplausibleMoments { .. } => {
                "implausible-units"
            }
            RecordingError::TooManyLines { .. } => "too-many-lines",
            RecordingError::RateOutOfRange { .. } => "rate-out-of-range",
            RecordingError::TooLong { .. } => "recording-too-long",
            RecordingError::NotCop { .. } => "not-cop-column",
            RecordingError::UnitsAmbiguous { .. } => "units-unknown",
            RecordingError::Resampling(_) => "resampling-failed",
            RecordingError::InvalidSegmenting { .. } => "invalid-segmenting",
            RecordingError::InvalidPlateSpacing { .. } => "invalid-plate-spacing",
            RecordingError::InvalidColumnNames { .. } => "invalid-column-names",
            RecordingError::InvalidBoard { .. } => "invalid-board",
            RecordingError::BoardUnloaded { .. } => "board-unloaded",
            RecordingError::WindowOutsideRecord { .. } => "window-outside-record",
            RecordingError::TooManyPieces { .. } => "too-many-trials-in-file",
            RecordingError::NoPieces { .. } | RecordingError::PiecesTooShort { .. } => {
                "no-trials-in-file"
            }
            RecordingError::TriggerNotANumber { .. } => "not-a-number",
            RecordingError::BaselineOutsideRecord { .. }
            | RecordingError::BaselineNeedsForces { .. } => "invalid-baseline",
            RecordingError::NotForC3d { .. } => "not-for-c3d",
            RecordingError::SeveralPieces { .. } => "several-trials-in-file",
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
            RecordingError::DecompressedTooLarge { .. } => Some("max_text_bytes"),
            RecordingError::TooManyPieces { .. } => Some("max_trials_per_file"),
            _ => None,
        }
    }

    /// True when the recording is too large to take (answered 413).
    pub fn is_too_large(&self) -> bool {
        matches!(
            self,
            RecordingError::TooManyLines { .. } | RecordingError::DecompressedTooLarge { .. }
        )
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
            | RecordingError::IrregularTime { line, .. }
            | RecordingError::Gap { line, .. }
            | RecordingError::GapTooLong { line, .. }
            | RecordingError::GapAtEdge { line, .. }
            | RecordingError::OffPlate { line, .. }
            | RecordingError::TriggerNotANumber { line, .. }
            | RecordingError::BoardUnloaded { line, .. } => (Some(*line), None),
            _ => (None, None),
        }
    }
}
