//! The postural-control model of Maurer & Peterka (2005): an inverted-pendulum
//! body (spec §1), a delayed PID controller with optional passive torque
//! (spec §2), a low-pass filtered noise torque (spec §2), the centre of
//! pressure (spec §3) and the fixed-step simulation that ties them (spec §5).

mod noise;
mod params;
mod simulate;

pub use noise::NoiseSequence;
pub use params::{
    Body, ControlParams, ModelError, PAPER_DURATION_S, ParamName, ParamOverrides, Preset, SimConfig,
};
pub use simulate::{Simulation, simulate, simulate_with_noise};
