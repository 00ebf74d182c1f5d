//! The budget a recording is held to before the work it causes: how many
//! rows are parsed, what source rate is believed, and how long the record
//! at the analysis rate may become. A 56-kB file with a rate of 0.01 Hz
//! would otherwise be resampled to 60 M samples (spec §7: every record is
//! brought to 100 Hz), and a microsecond time column read as seconds to 57 GB.

use super::ANALYSIS_RATE_HZ;
use super::error::RecordingError;

/// Bounds on one recording; checked in the order the reader meets them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RecordingLimits {
    /// Most lines of text (data rows with the header and preamble).
    pub max_lines: usize,
    /// Slowest source rate believed, Hz: below it a time column is almost
    /// certainly in other units than stated (sway needs ≥ 5 Hz, spec §6).
    pub min_rate_hz: f64,
    /// Fastest source rate believed, Hz (force plates sample at ≤ 2 kHz;
    /// 20 kHz leaves room and bounds the resampler's work).
    pub max_rate_hz: f64,
    /// Longest recording, s: bounds the record at the analysis rate
    /// (3600 s × 100 Hz = 360,000 samples).
    pub max_duration_s: f64,
    /// Largest text a recording may be once decompressed, bytes (a gzip
    /// upload is refused as soon as its content passes it).
    pub max_text_bytes: usize,
    /// Most trials one file may be split into (`split_on`), counted
    /// before one is built.
    pub max_trials_per_file: usize,
}

impl Default for RecordingLimits {
    fn default() -> Self {
        RecordingLimits {
            max_lines: 2_000_000,
            min_rate_hz: 5.0,
            max_rate_hz: 20_000.0,
            max_duration_s: 3600.0,
            max_text_bytes: 200_000_000,
            max_trials_per_file: 64,
        }
    }
}

impl RecordingLimits {
    /// Most samples a recording has at the analysis rate.
    pub fn max_analysis_samples(&self) -> usize {
        (self.max_duration_s * ANALYSIS_RATE_HZ).ceil() as usize
    }

    /// The text's line count against `max_lines`, counted before any line is split.
    pub(super) fn check_lines(&self, text: &str) -> Result<(), RecordingError> {
        let lines = text.bytes().filter(|&b| b == b'\n').count() + 1;
        if lines > self.max_lines {
            return Err(RecordingError::TooManyLines {
                lines,
                max: self.max_lines,
            });
        }
        Ok(())
    }

    /// A rate (given or from the time column) within the believed range.
    pub(super) fn check_rate(&self, rate_hz: f64, from_time: bool) -> Result<(), RecordingError> {
        if (self.min_rate_hz..=self.max_rate_hz).contains(&rate_hz) {
            return Ok(());
        }
        Err(RecordingError::RateOutOfRange {
            rate_hz,
            min_hz: self.min_rate_hz,
            max_hz: self.max_rate_hz,
            from_time,
        })
    }

    /// The recording's duration against `max_duration_s`, before resampling.
    pub(super) fn check_duration(&self, duration_s: f64) -> Result<(), RecordingError> {
        if duration_s <= self.max_duration_s {
            return Ok(());
        }
        Err(RecordingError::TooLong {
            duration_s,
            max_s: self.max_duration_s,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bounds_are_inclusive_and_name_the_limit() {
        let l = RecordingLimits::default();
        assert!(l.check_rate(5.0, false).is_ok());
        assert!(l.check_rate(20_000.0, true).is_ok());
        assert!(matches!(
            l.check_rate(0.01, false),
            Err(RecordingError::RateOutOfRange { min_hz: 5.0, .. })
        ));
        assert!(l.check_rate(f64::NAN, false).is_err());
        assert!(l.check_duration(3600.0).is_ok());
        assert!(l.check_duration(3600.01).is_err());
        assert_eq!(l.max_analysis_samples(), 360_000);
        let small = RecordingLimits { max_lines: 3, ..l };
        assert!(small.check_lines("a\nb\nc").is_ok());
        assert_eq!(
            small.check_lines("a\nb\nc\nd"),
            Err(RecordingError::TooManyLines { lines: 4, max: 3 })
        );
    }
}
