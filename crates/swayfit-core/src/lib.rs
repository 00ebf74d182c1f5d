//! swayfit's scientific core: a model of human postural control (Maurer &
//! Peterka 2005) fitted to centre-of-pressure sway.
//!
//! [`model`] simulates the delayed-PID inverted pendulum, [`spectral`] gives
//! its closed-form spectrum and expected measures, [`measures`] computes the
//! sway measures of a trace, [`recording`] reads a lab's file, [`fit`] runs
//! both estimation methods and [`report`] renders a fit as a self-contained
//! HTML page. Plain synchronous Rust: this crate depends on no HTTP, async,
//! database or command-line crate, so the service, the command line and
//! other front ends build on it without bringing their own layers in here.
//!
//! "spec §N" in the documentation refers to section N of `docs/model.md`.
//!
//! A 60-s trial of the centre-normal model, fitted by its spectrum (the
//! debiased Whittle likelihood, spec §13):
//!
//! ```
//! use swayfit_core::fit::{CancelToken, FitInput, FitOptions, Target, Trial, run_fit};
//! use swayfit_core::measures::{Protocol, compute_measures};
//! use swayfit_core::model::{Body, ParamName, Preset, SimConfig, simulate};
//! use swayfit_core::recording::Axis;
//!
//! let truth = Preset::CenterNormal.params();
//! let config = SimConfig { duration_s: 60.0, seed: 7, ..SimConfig::default() };
//! let sim = simulate(&truth, &Body::default(), &config)?;
//! let trial = Trial { name: "trial 1".into(), rate_hz: sim.rate_hz, cop_mm: sim.cop_ap_mm, axis: Axis::Ap };
//!
//! // The recording's own measures: the comparison the report shows.
//! let protocol = Protocol::matched(60.0, None);
//! let measures = compute_measures(&trial.cop_mm, trial.rate_hz, &protocol)?;
//! let target = Target::from_measures(protocol, &measures.measures);
//!
//! let input = FitInput::Recording { trials: std::slice::from_ref(&trial), measures: &target };
//! let checked = input.checked(FitOptions::default())?;
//! let fit = run_fit(&checked, 1, &|_| {}, &CancelToken::new())?;
//! let kp = fit.params.get(ParamName::Kp);
//! assert!((kp / truth.get(ParamName::Kp) - 1.0).abs() < 0.25, "K_P {kp}");
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod fit;
pub mod measures;
pub mod model;
pub mod norms;
pub mod recording;
pub mod report;
pub mod request;
pub mod spectral;
