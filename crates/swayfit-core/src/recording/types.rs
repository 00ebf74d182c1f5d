//! What a reader is given and what it gives: the reading options
//! ([`ReadOptions`], with their limits) and a [`Recording`] (COP in mm at
//! the analysis rate, with what was read and why).

use super::RecordingLimits;
use super::axis::{Axis, PlateAxes};
use super::error::RecordingError;
use super::units::{MomentUnits, TimeUnits, Units, UnitsSource};
use crate::measures::{PlanarMeasures, Protocol, ProtocolKind};
use serde::Serialize;

/// The largest |z₀| a plate's moment origin lies below its surface, mm
/// (plates are some 5–10 cm thick).
pub const MAX_PLATE_ORIGIN_Z_MM: f64 = 500.0;

/// How to read a recording.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ReadOptions {
    /// AP column: a header name (case-insensitive, units optional) or a
    /// column number counted from 1.
    pub column: Option<String>,
    /// Units of the AP column, when the header does not say.
    pub units: Option<Units>,
    /// Sampling rate, Hz, when there is no time column (overrides it otherwise
    /// only if they agree).
    pub rate_hz: Option<f64>,
    /// Shortest accepted duration, s (default 10 s, the shortest measurable segment).
    pub min_duration_s: Option<f64>,
    /// Units of the time column when its name and the units row do not say
    /// (default: seconds, or inferred from implausible steps with a warning).
    pub time_units: Option<TimeUnits>,
    /// The budget the recording is held to before the work it causes.
    pub limits: RecordingLimits,
    /// The axis to analyse (default AP; `column` then names its column).
    pub axis: Axis,
    /// Which of the plate's axes is AP (default x, said; Bertec: y).
    pub axes: Option<PlateAxes>,
    /// z₀, mm: how far below the plate's top surface the origin its moments
    /// are given about lies (COP = (sign·M − z₀·F) / Fz; default 0, moments
    /// at the surface, as BDS exports give them).
    pub plate_origin_z_mm: f64,
    /// C3D files: the force platform to read, from 1, or 0 for the net
    /// COP of all (default: the one that carries the weight, or the net COP
    /// of those that share it).
    pub plate: Option<usize>,
    /// Interpolate gaps of up to [`super::MAX_FILLED_GAP_S`] (samples the
    /// time column skips, blank or NaN cells), with a warning; without it a
    /// gap is an error that says where it is.
    pub fill_gaps: bool,
    /// Unit of the moment columns when neither their header nor a units
    /// row says (default N·m, assumed and said).
    pub moment_units: Option<MomentUnits>,
    /// A window of the file and the trials it holds (default: all of it, one trial).
    pub segmenting: super::pieces::Segmenting,
    /// A text export of two (or more) plates side by side (`Fz1…`,
    /// `Fz2…`): the distance between their centres along ML, mm (plate 1
    /// at the left); without it only their AP net COP is read.
    pub plate_spacing_mm: Option<f64>,
    /// The names of a headerless file's columns, in order, as the reader's
    /// own (`time, fx, fy, fz, mx, my, mz`, `time, cop_ap, cop_ml`).
    pub column_names: Option<Vec<String>>,
    /// A four-corner board's spacing, tare and calibration.
    pub board: super::board::BoardOptions,
}

/// The widest plate spacing taken, mm.
pub const MAX_PLATE_SPACING_MM: f64 = 2000.0;

/// The most names `columns` may give, and the longest name, characters.
pub const MAX_NAMED_COLUMNS: usize = 64;

pub(super) const MAX_COLUMN_NAME_CHARS: usize = 64;

/// A recording read and brought to the analysis rate.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Recording {
    /// Centre of pressure along `axis` (AP unless asked otherwise), mm,
    /// mean removed, at `rate_hz`.
    #[serde(skip)]
    pub cop_mm: Vec<f64>,
    /// Analysis rate of `cop_mm`, Hz.
    pub rate_hz: f64,
    /// Rate of the file, Hz.
    pub source_rate_hz: f64,
    /// Data rows read.
    pub samples: usize,
    /// Duration of the file, s (samples / source rate).
    pub duration_s: f64,
    /// The axis analysed (`cop_mm` holds it).
    pub axis: Axis,
    /// Which of the plate's axes was taken as AP.
    pub axes: PlateAxes,
    /// Why: given, the default, or not needed (the header names the axes).
    pub axes_reason: String,
    /// The column analysed: its header name, or the formula when the COP was
    /// computed from forces and moments (`-My[Nm]/Fz[N]`).
    pub column: String,
    /// Why that column: the header, the option or the convention.
    pub column_reason: String,
    /// The other axis' column, when the file has one (the 2-D panel uses it).
    pub other_column: Option<String>,
    /// Units of that column.
    pub units: Units,
    /// Where the units came from.
    pub units_source: UnitsSource,
    /// The time column used, if any.
    pub time_column: Option<String>,
    /// The clinical 2-D panel, at the file's rate, when both axes were read.
    pub planar: Option<PlanarMeasures>,
    /// Things the caller should know (assumed units, resampling…).
    pub warnings: Vec<String>,
    /// Which part of the file this is, when a window or a split was asked.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub piece: Option<super::pieces::Piece>,
}

/// The protocol recordings are measured with (spec §7): `matched` takes the
/// shortest recording's length as its segment unless one is given.
pub fn recording_protocol(
    kind: ProtocolKind,
    segment_s: Option<f64>,
    lowpass_hz: Option<f64>,
    recordings: &[Recording],
) -> Protocol {
    let shortest = recordings
        .iter()
        .map(|r| r.cop_mm.len() as f64 / r.rate_hz)
        .fold(f64::INFINITY, f64::min);
    let segment_s = match kind {
        ProtocolKind::Matched => segment_s.or(Some(shortest).filter(|s| s.is_finite())),
        _ => segment_s,
    };
    Protocol {
        segment_s,
        lowpass_hz,
        ..Protocol::new(kind)
    }
}

/// A rate given must be a positive number within the limits.
pub(super) fn check_options(opts: &ReadOptions) -> Result<(), RecordingError> {
    if let Some(r) = opts.rate_hz {
        if !(r.is_finite() && r > 0.0) {
            return Err(RecordingError::InvalidRate(r));
        }
        opts.limits.check_rate(r, false)?;
    }
    opts.segmenting.check()?;
    opts.board.check()?;
    if let Some(s) = opts.plate_spacing_mm
        && !(s.is_finite() && s > 0.0 && s <= MAX_PLATE_SPACING_MM)
    {
        return Err(RecordingError::InvalidPlateSpacing {
            value: s,
            max_mm: MAX_PLATE_SPACING_MM,
        });
    }
    let z = opts.plate_origin_z_mm;
    if !(z.is_finite() && z.abs() <= MAX_PLATE_ORIGIN_Z_MM) {
        return Err(RecordingError::InvalidOriginZ {
            value: z,
            max_mm: MAX_PLATE_ORIGIN_Z_MM,
        });
    }
    Ok(())
}
