//! The budget a request is held to (spec: every size, rate and count a
//! request can steer is checked before the work it causes).

use crate::recording::RecordingLimits;

/// Longest label kept with a fit, characters.
pub const MAX_LABEL_CHARS: usize = 200;

/// The budget a fit request is held to, checked before the work it causes.
/// The service's limits hold one; the command line has no budget beyond the
/// reader's ([`FitLimits::unbounded`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitLimits {
    /// Each recording's budget: lines, source rate, duration (checked
    /// before rows are split or the record is resampled).
    pub recording: RecordingLimits,
    /// Most recordings (trials) in one request.
    pub max_trials: usize,
    /// Longest sum of the trials' durations in one request, s.
    pub max_total_duration_s: f64,
    /// Longest simulated duration a request may ask for, s.
    pub max_duration_s: f64,
    /// Most replicates per fit.
    pub max_replicates: usize,
    /// Largest evaluation budget per fit.
    pub max_evaluations: usize,
}

impl Default for FitLimits {
    fn default() -> Self {
        FitLimits {
            recording: RecordingLimits::default(),
            max_trials: 32,
            max_total_duration_s: 7200.0,
            max_duration_s: 3600.0,
            max_replicates: 64,
            max_evaluations: 20_000,
        }
    }
}

impl FitLimits {
    /// Only the reader's limits: what one person's own machine runs.
    pub fn unbounded() -> Self {
        FitLimits {
            recording: RecordingLimits::default(),
            max_trials: usize::MAX,
            max_total_duration_s: f64::INFINITY,
            max_duration_s: f64::INFINITY,
            max_replicates: usize::MAX,
            max_evaluations: usize::MAX,
        }
    }
}
