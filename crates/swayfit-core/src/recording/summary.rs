//! What was read from a request's recordings, over all its trials: the
//! rate, the column and why, the units and their source, the axis, the 2-D
//! panel and the warnings, as every answer shows it.

use super::axis::{Axis, PlateAxes};
use super::pieces::Piece;
use super::types::Recording;
use super::units::{Units, UnitsSource};
use crate::measures::PlanarMeasures;
use serde::{Deserialize, Serialize};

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
    pub piece: Piece,
}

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

impl RecordingSummary {
    /// What was read, over all trials (warnings prefixed by the trial when
    /// several; `names` are the trials' names).
    pub fn of(recs: &[Recording], names: &[String]) -> RecordingSummary {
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
}
