//! The 15 sway measures of spec §6, computed under the protocols of spec §7.
//!
//! Every measure depends on record length, sampling rate and filtering, so a
//! target and the simulations compared with it go through the same
//! [`Protocol`].

mod diffusion;
mod filter;
mod names;
mod planar;
mod protocol;
mod spectrum;
mod time_domain;

pub(crate) use diffusion::LineWeights;
pub use diffusion::{SdfLines, sdf_direct, sdf_fast};
pub use filter::{
    DEFAULT_LAB_FILTER_ORDER, LabFilter, LabFilterSource, MAX_LAB_FILTER_ORDER, MAX_LAB_LOWPASS_HZ,
    lowpass_first_order, lowpass_power_gain,
};
pub use names::{MeasureName, SwayMeasures};
pub use planar::{ELLIPSE_PROBABILITY, PlanarMeasures, planar_measures};
pub(crate) use protocol::SegmentRule;
pub use protocol::{
    MIN_SEGMENT_S, MeasureError, MeasureReport, Protocol, ProtocolInput, ProtocolKind,
    compute_measures, compute_measures_trials,
};
pub use spectrum::{Band, SpectrumMeasures, one_sided_psd, spectrum_measures};
pub use time_domain::{TimeDomain, time_domain};

/// Subtracts the mean in place (every measure uses mean-removed COP, spec §3, §7).
pub fn remove_mean(x: &mut [f64]) {
    if x.is_empty() {
        return;
    }
    let mean = x.iter().sum::<f64>() / x.len() as f64;
    for v in x.iter_mut() {
        *v -= mean;
    }
}
