//! Estimating control parameters: from a recording's spectrum by Whittle
//! likelihood (spec §11, the default for recordings), or by matching sway
//! measures against simulations (spec §8: a target, an objective,
//! Nelder–Mead with fminsearch semantics, common random numbers, K_N profiled
//! out in closed form, and refits over seeds for uncertainty).

mod adequacy;
mod comparison;
mod debiased;
mod entry;
mod lab_filter;
mod measures_fit;
mod nelder_mead;
mod objective;
mod options;
mod periodogram;
mod report;
mod spectral;
mod target;
mod whittle;

pub use adequacy::{
    ADEQUACY_BANDS_HZ, BAND_LEVEL, BandAdequacy, MIN_BAND_TEST_LINES, band_adequacy, band_verdict,
    worst_band,
};
pub use comparison::{DRIFT_NOTE_SHARE, RemovedLine};
pub use debiased::{
    DebiasedLines, EXACT_BELOW_HZ, KERNEL_REACH_HZ, MAX_EXACT_LINES, MIN_EXACT_LINES,
    exact_line_count,
};
pub use entry::{CheckedFit, FitInput, run_fit, validate_fit};
pub use lab_filter::detect_lab_filter;
pub use measures_fit::{fit, fit_with_hooks};
pub use nelder_mead::{NelderMead, NmOutcome, NmSettings, StopReason};
pub use objective::Objective;
pub use options::{CancelToken, FitError, FitOptions, Progress, Trial};
pub use periodogram::{
    Periodogram, TAPER_SHARE_PER_END, detrend_linear, tapered_periodogram, tukey_window,
};
pub use report::{
    Confidence, Correlation, Engine, FitReport, FittedLines, GoodnessOfFit, Interval, KiComparison,
    Method, ModelSdf, ParamStats, RepeatSpread, Residual, SDF_MAX_LAG_S, SpectralEstimate,
    TrialFit, TrialSpectrum, UNBOUNDED_SPAN, Uncertainty, Verdict,
};
pub use target::{Target, TargetError, TargetMeasure};
pub use whittle::{
    CONFIDENCE_LEVEL, DEBIASED_BAND_HZ, DEFAULT_BAND_HZ, Likelihood, LineModel, MIN_BAND_LINES,
    POORLY_DETERMINED_SE_LOG, SpectralLikelihood, UNIDENTIFIABLE, WhittleLikelihood,
    goodness_of_fit, parse_band_hz,
};
