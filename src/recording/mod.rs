//! Reading COP recordings from CSV/TSV text (delimiters, header, time column
//! or rate, AP column, units) and bringing them to the analysis rate with a
//! band-limited resampler (spec §7).

mod parse;
mod resample;

pub use parse::{
    ReadOptions, Recording, RecordingError, Units, UnitsSource, read_recording, recording_protocol,
};
pub use resample::resample;

/// The rate every analysis runs at, Hz (spec §7: simulations are output at 100 Hz).
pub const ANALYSIS_RATE_HZ: f64 = 100.0;
