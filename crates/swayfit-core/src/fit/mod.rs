//! Estimating control parameters: from a recording's spectrum by Whittle
//! likelihood (spec §11, the default for recordings), or by matching sway
//! measures against simulations (spec §8: a target, an objective,
//! Nelder–Mead with fminsearch semantics, common random numbers, K_N profiled
//! out in closed form, and refits over seeds for uncertainty).

mod comparison;
mod entry;
mod measures;
mod nelder_mead;
mod options;
mod report;
mod residual;
mod spectral;
mod target;
mod verdict;

pub use comparison::{DRIFT_NOTE_SHARE, RemovedLine};
pub use entry::{CheckedFit, FitInput, run_fit, validate_fit};
pub use measures::{Objective, fit, fit_with_hooks};
pub use nelder_mead::{NelderMead, NmOutcome, NmSettings, StopReason};
pub use options::{
    CancelToken, DEBIASED_BAND_HZ, DEFAULT_BAND_HZ, Engine, FitError, FitOptions, Method, Progress,
    SpectralLikelihood, Trial, UNIDENTIFIABLE, parse_band_hz,
};
pub use report::{
    BeyondBand, Confidence, Correlation, FitReport, FittedLines, GoodnessOfFit, Interval,
    IntervalSource, KiComparison, ModelSdf, ParamStats, ProfileInterval, RepeatSpread,
    SDF_MAX_LAG_S, SecondPoleTest, SpectralEstimate, TrialFit, TrialSpectrum, UNBOUNDED_SPAN,
    Uncertainty, Z_95,
};
pub use residual::{LENGTH_BIASED_BELOW_S, Residual, length_biased};
pub(crate) use spectral::spd_inverse;
pub use spectral::{
    ADEQUACY_BANDS_HZ, BAND_LEVEL, BandAdequacy, CONFIDENCE_LEVEL, DebiasedLines, EXACT_BELOW_HZ,
    KERNEL_REACH_HZ, KI_NOT_DISTINGUISHED, KI_REJECTED, Likelihood, LineModel, MAX_EXACT_LINES,
    MIN_BAND_LINES, MIN_BAND_TEST_LINES, MIN_EXACT_LINES, POORLY_DETERMINED_SE_LOG, Periodogram,
    TAPER_SHARE_PER_END, WhittleLikelihood, band_adequacy, band_verdict, detect_lab_filter,
    detrend_linear, exact_line_count, goodness_of_fit, tapered_periodogram, tukey_window,
    worst_band,
};
pub use target::{Target, TargetError, TargetMeasure};
pub use verdict::Verdict;
