//! The finishing steps every reader shares (text and C3D): the axes'
//! COP at the analysis rate, the swapped-axes warning, the 2-D panel and
//! the recording assembled.

use super::axis::{Axis, PlateAxes};
use super::error::RecordingError;
use super::plate_columns::AxisColumns;
use super::plausible::{check_plausible, check_plausible_moments};
use super::types::{ReadOptions, Recording};
use super::units::{MomentUnits, Units, UnitsSource};
use super::{ANALYSIS_RATE_HZ, resample::resample};
use crate::measures::{MIN_SEGMENT_S, PlanarMeasures, planar_measures, remove_mean};

/// A recording's axes as read, before the common last stages.
pub(super) struct AxesRead {
    /// The analysed axis in `units`, on the file's sample grid.
    pub analysed: Vec<f64>,
    /// The other axis in mm, when there is one.
    pub other: Option<Vec<f64>>,
    pub rate_hz: f64,
    pub samples: usize,
    pub duration_s: f64,
    pub axis: Axis,
    pub axes_reason: String,
    pub column: String,
    pub column_reason: String,
    pub other_column: String,
    pub units: Units,
    pub units_source: UnitsSource,
    /// The units are the file format's own (a C3D's): an implausible sway
    /// is warned about, not taken for a wrong unit.
    pub units_certain: bool,
    pub time_column: Option<String>,
    /// A text file's COP from its moments: their unit and its source (the
    /// plausibility check then names moment units, not length units).
    pub moment_units: Option<(MomentUnits, UnitsSource)>,
}

/// The stages every reader ends with: long enough, in mm with the mean
/// removed, plausible, the other axis kept when it moves, the 2-D panel at
/// the file's rate, the analysis rate.
pub(super) fn from_axes(
    a: AxesRead,
    opts: &ReadOptions,
    mut warnings: Vec<String>,
) -> Result<Recording, RecordingError> {
    let min_s = opts.min_duration_s.unwrap_or(MIN_SEGMENT_S);
    if a.duration_s + 1e-9 < min_s {
        return Err(RecordingError::TooShort {
            samples: a.samples,
            duration_s: a.duration_s,
            min_s,
        });
    }
    let mut cop: Vec<f64> = a.analysed.iter().map(|v| v * a.units.to_mm()).collect();
    remove_mean(&mut cop);
    let stated = if a.units_certain {
        UnitsSource::Given
    } else {
        a.units_source
    };
    match a.moment_units {
        Some((units, source)) if !a.units_certain => {
            check_plausible_moments(&cop, units, source, &a.column, &mut warnings)?
        }
        _ => check_plausible(&cop, a.units, stated, &a.column, &mut warnings)?,
    }
    let other = a.other.and_then(|mut mm| {
        remove_mean(&mut mm);
        if mm.iter().all(|v| *v == 0.0) {
            warnings.push(format!(
                "the {} column '{}' is constant (a vertical axis?): no 2-D measures",
                a.axis.other().words(),
                a.other_column
            ));
            return None;
        }
        Some(mm)
    });
    if let Some(o) = &other {
        warnings.extend(swapped_axes_warning(
            a.axis,
            &cop,
            o,
            &a.column,
            &a.other_column,
        ));
    }
    let planar = other
        .as_ref()
        .and_then(|o| planar_panel(a.axis, &cop, o, a.rate_hz, &mut warnings));
    let cop = to_analysis_rate(cop, a.rate_hz, &mut warnings)?;
    Ok(Recording {
        cop_mm: cop,
        rate_hz: ANALYSIS_RATE_HZ,
        source_rate_hz: a.rate_hz,
        samples: a.samples,
        duration_s: a.duration_s,
        axis: a.axis,
        axes: opts.axes.unwrap_or_default(),
        axes_reason: a.axes_reason,
        column: a.column,
        column_reason: a.column_reason,
        other_column: other.is_some().then_some(a.other_column),
        units: a.units,
        units_source: a.units_source,
        time_column: a.time_column,
        planar,
        warnings,
        piece: None,
    })
}

/// The ML/AP RMS ratio above which the axes look swapped: quiet standing
/// sways more front to back; of 161 BDS trials (feet apart) the largest
/// ratio is 1.72 and one exceeds 1.5, while swapping their axes puts half
/// of them above it.
pub const SWAPPED_AXES_RATIO: f64 = 1.5;

/// A warning when the column read as ML sways clearly more than the AP one
/// (the plate's axes are likely the other way round).
pub(super) fn swapped_axes_warning(
    axis: Axis,
    analysed_mm: &[f64],
    other_mm: &[f64],
    analysed_name: &str,
    other_name: &str,
) -> Option<String> {
    let rms = |v: &[f64]| (v.iter().map(|x| x * x).sum::<f64>() / v.len().max(1) as f64).sqrt();
    let ((ap, ap_name), (ml, ml_name)) = match axis {
        Axis::Ap => (
            (rms(analysed_mm), analysed_name),
            (rms(other_mm), other_name),
        ),
        Axis::Ml => (
            (rms(other_mm), other_name),
            (rms(analysed_mm), analysed_name),
        ),
    };
    let ratio = ml / ap;
    (ap > 0.0 && ratio > SWAPPED_AXES_RATIO).then(|| {
        format!(
            "the column read as ML ('{ml_name}', RMS {ml:.2} mm) sways {ratio:.1}× more than the AP one ('{ap_name}', RMS {ap:.2} mm); quiet standing sways more front to back: if the plate puts AP on its y (Bertec), pass axes=y-ap, or name the columns"
        )
    })
}

/// Why the plate's axes were taken as they were.
pub(super) fn axes_reason(given: Option<PlateAxes>, analysed: &AxisColumns) -> String {
    if analysed.reason.starts_with("its name says")
        || analysed.reason.starts_with("the column option")
    {
        return match given {
            Some(a) => format!("axes={a} given, not needed: the column is named"),
            None => "not needed: the column is named".into(),
        };
    }
    plate_axes_reason(given)
}

/// Given, or the default and how to change it.
pub(super) fn plate_axes_reason(given: Option<PlateAxes>) -> String {
    match given {
        Some(a) => format!("given: axes={a}, {}", a.words()),
        None => "the default; Bertec plates: axes=y-ap".into(),
    }
}

/// The 2-D panel from the analysed axis and the other, at the file's rate.
pub(super) fn planar_panel(
    axis: Axis,
    analysed_mm: &[f64],
    other_mm: &[f64],
    rate_hz: f64,
    warnings: &mut Vec<String>,
) -> Option<PlanarMeasures> {
    let (ap, ml) = match axis {
        Axis::Ap => (analysed_mm, other_mm),
        Axis::Ml => (other_mm, analysed_mm),
    };
    match planar_measures(ap, ml, rate_hz) {
        Ok(p) => Some(p),
        Err(e) => {
            warnings.push(format!("no 2-D measures: {e}"));
            None
        }
    }
}

/// Brings a mean-removed record to the analysis rate (band-limited, spec §7).
pub(super) fn to_analysis_rate(
    cop: Vec<f64>,
    source_rate_hz: f64,
    warnings: &mut Vec<String>,
) -> Result<Vec<f64>, RecordingError> {
    if (source_rate_hz - ANALYSIS_RATE_HZ).abs() <= 1e-9 * ANALYSIS_RATE_HZ {
        return Ok(cop);
    }
    warnings.push(format!(
        "resampled from {source_rate_hz} Hz to {ANALYSIS_RATE_HZ} Hz (band-limited)"
    ));
    let mut y =
        resample(&cop, source_rate_hz, ANALYSIS_RATE_HZ).map_err(RecordingError::Resampling)?;
    remove_mean(&mut y);
    Ok(y)
}
