//! Reading COP recordings from CSV/TSV text and bringing them to the
//! analysis rate with a band-limited resampler (spec §7), in named stages:
//! layout (delimiter, header), columns (time, AP), rows, source rate, units
//! and plausibility, analysis rate.

mod axis;
mod board;
pub mod c3d;
mod columns;
mod container;
mod error;
mod file_rows;
mod finish;
mod gaps;
mod layout;
mod limits;
mod pieces;
mod plate_columns;
mod plausible;
mod rate;
mod read;
mod resample;
mod rows;
mod standing;
mod summary;
mod text;
mod types;
mod units;

pub use axis::{Axis, PlateAxes};
pub use board::{BoardOptions, MIN_BOARD_LOAD_KG, WII_BOARD_SIZE_MM};
pub use container::{gunzip, unwrap_container};
pub use error::RecordingError;
pub use finish::SWAPPED_AXES_RATIO;
pub use gaps::MAX_FILLED_GAP_S;
pub use layout::decode_text;
pub use limits::RecordingLimits;
pub use pieces::{MAX_BASELINE_S, Piece, Segmenting};
pub use plausible::PLAUSIBLE_RMS_MM;
pub use read::{read_recording, read_recording_bytes, read_recordings, read_recordings_bytes};
pub use resample::resample;
pub use summary::{RecordingSummary, TrialPiece};
pub use types::{
    MAX_NAMED_COLUMNS, MAX_PLATE_ORIGIN_Z_MM, MAX_PLATE_SPACING_MM, ReadOptions, Recording,
    recording_protocol,
};
pub use units::{MomentUnits, TimeUnits, Units, UnitsSource};

/// The first two recordings that are the same samples (the same file sent
/// twice would count one trial's information twice and narrow every
/// interval by √2), as indices.
pub fn first_duplicate(trials: &[&[f64]]) -> Option<(usize, usize)> {
    (0..trials.len()).find_map(|j| (0..j).find(|&i| trials[i] == trials[j]).map(|i| (i, j)))
}

/// The rate every analysis runs at (the model's, spec §7).
pub use crate::model::ANALYSIS_RATE_HZ;
