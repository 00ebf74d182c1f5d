//! The 15 sway measures of spec §6, computed under the protocols of spec §7.
//!
//! Every measure depends on record length, sampling rate and filtering, so a
//! target and the simulations compared with it go through the same
//! [`Protocol`].

mod diffusion;
mod filter;
mod names;
mod pipeline;
mod planar;
mod plate_body;
mod protocol;
mod spectrum;
mod time_domain;

pub(crate) use diffusion::LineWeights;
pub use diffusion::{SdfLines, sdf_direct, sdf_fast};
pub use filter::{
    DEFAULT_LAB_FILTER_ORDER, LabFilter, LabFilterForm, LabFilterSource, MAX_LAB_FILTER_ORDER,
    MAX_LAB_LOWPASS_HZ, lowpass_first_order, lowpass_power_gain,
};
pub use names::{MeasureName, SwayMeasures};
pub(crate) use pipeline::SegmentRule;
pub use pipeline::{MeasureReport, compute_measures, compute_measures_trials};
pub use planar::{ELLIPSE_PROBABILITY, PlanarMeasures, planar_measures};
pub use plate_body::{
    PLATE_BODY_BAND_HZ, PLATE_BODY_SEGMENT_S, PlateBody, PlateBodyError, plate_body,
};
pub use protocol::{Detrend, MIN_SEGMENT_S, MeasureError, Protocol, ProtocolInput, ProtocolKind};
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

/// The least-squares line of `x` against the sample index: its slope per
/// sample and its value at the record's centre (the mean).
pub fn least_squares_line(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    if x.is_empty() {
        return (0.0, 0.0);
    }
    let t_mean = (n - 1.0) / 2.0;
    let x_mean = x.iter().sum::<f64>() / n;
    let (mut sxy, mut sxx) = (0.0, 0.0);
    for (t, v) in x.iter().enumerate() {
        let dt = t as f64 - t_mean;
        sxy += dt * (v - x_mean);
        sxx += dt * dt;
    }
    (if sxx > 0.0 { sxy / sxx } else { 0.0 }, x_mean)
}

/// Subtracts the least-squares line in place: what the spectral fit's
/// record is before its taper (spec §11 step 1), and the comparison
/// measures of a recording's fit are taken on (spec §7).
pub fn remove_line(x: &mut [f64]) {
    let (slope, mean) = least_squares_line(x);
    let t_mean = (x.len() as f64 - 1.0) / 2.0;
    for (t, v) in x.iter_mut().enumerate() {
        *v -= mean + slope * (t as f64 - t_mean);
    }
}

#[cfg(test)]
mod line_tests {
    use super::*;

    #[test]
    fn a_line_is_removed_whole_and_a_constant_like_the_mean() {
        let mut x: Vec<f64> = (0..101).map(|t| 3.0 - 0.25 * t as f64).collect();
        assert_eq!(least_squares_line(&x), (-0.25, 3.0 - 0.25 * 50.0));
        remove_line(&mut x);
        assert!(x.iter().all(|v| v.abs() < 1e-12), "{x:?}");
        let mut c = vec![2.5; 10];
        remove_line(&mut c);
        assert!(c.iter().all(|v| v.abs() < 1e-15));
    }
}
