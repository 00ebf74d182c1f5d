//! The postural-control model of Maurer & Peterka (2005): an inverted-pendulum
//! body (spec §1), a delayed PID controller with optional passive torque
//! (spec §2), a low-pass filtered noise torque (spec §2), the centre of
//! pressure (spec §3) and the fixed-step simulation that ties them (spec §5).

mod noise;
mod params;
mod simulate;

pub use noise::NoiseSequence;
pub use params::{
    ANALYSIS_RATE_HZ, Body, ControlParams, MIN_DURATION_S, ModelError, NOISE_TAU_S,
    PAPER_DURATION_S, ParamName, ParamOverrides, Preset, STEP_S, SUBJECT_HEIGHT_RANGE_M,
    SUBJECT_MASS_RANGE_KG, SimConfig,
};
pub use simulate::{Simulation, Simulator, simulate, simulate_with_noise};
