//! Estimating control parameters from sway measures (spec §8): a target, an
//! objective, Nelder–Mead with fminsearch semantics, common random numbers,
//! K_N profiled out in closed form, and refits over seeds for uncertainty.

mod nelder_mead;
mod objective;
mod report;
mod run;
mod target;

pub use nelder_mead::{NelderMead, NmOutcome, NmSettings, StopReason};
pub use objective::Objective;
pub use report::{FitReport, ParamStats, Residual, Uncertainty};
pub use run::{CancelToken, FitError, FitOptions, Progress, fit, fit_with_hooks};
pub use target::{Target, TargetError, TargetMeasure};
