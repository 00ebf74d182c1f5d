//! The postural-control model of Maurer & Peterka (2005): an inverted-pendulum
//! body (spec §1), a delayed PID controller with optional passive torque
//! (spec §2), a low-pass filtered noise torque (spec §2), the centre of
//! pressure (spec §3) and the fixed-step simulation that ties them (spec §5).

mod body;
mod config;
mod error;
mod noise;
mod params;
mod simulate;

pub use body::{Body, SUBJECT_HEIGHT_RANGE_M, SUBJECT_MASS_RANGE_KG};
pub use config::{
    ANALYSIS_RATE_HZ, MAX_SEED, MIN_DURATION_S, NOISE_TAU_S, PAPER_DURATION_S, STEP_S, SimConfig,
};
pub use error::ModelError;
pub use noise::NoiseSequence;
pub use params::{
    ControlParams, ParamName, ParamOverrides, Preset, TAU2_MAX_S, TAU2_NEGLIGIBLE_S, TAU2_START_S,
};
pub use simulate::{Simulation, Simulator, simulate, simulate_with_noise};
