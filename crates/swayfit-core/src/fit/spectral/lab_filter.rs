//! Detecting the lab's low-pass from a recording (spec §13): above the
//! fitted band the recording's periodogram I is compared with the fitted
//! model's unfiltered S; where the ratio I/S, smoothed over quarter octaves
//! and scaled to its level in the band's top octave, falls through one half,
//! a filter of that cut-off is taken to have been applied, its order and
//! form (one causal pass, or a zero-lag forward–backward run) read from how
//! fast and how sharply the ratio falls.

use super::periodogram::tapered_periodogram;
use crate::measures::{LabFilter, LabFilterForm, LabFilterSource, MAX_LAB_FILTER_ORDER};
use crate::model::{Body, ControlParams, SimConfig};
use crate::spectral::SampledSpectrum;

/// Lines a quarter-octave bin needs before its median counts.
const MIN_LINES_PER_BIN: usize = 8;
/// The ratio the highest bin must fall below for a filter to be claimed
/// (−13 dB: plate noise and model error stay well above it).
const CLEAR_FALL: f64 = 0.05;
/// Quarter-octave bins the fall must span to be read.
const MIN_BINS: usize = 5;
/// A filter must explain the fall this much better than a power law alone.
const FILTER_GAIN_IN_FIT: f64 = 4.0;
/// The median of an Exp(1) variable: I/S is ≈ Exp(1) where the model fits.
const EXP_MEDIAN: f64 = std::f64::consts::LN_2;

/// The low-pass the trials `cop_mm` (at `rate_hz`) show above `band_top_hz`
/// against the model `p`, or None when their power does not clearly fall.
pub fn detect_lab_filter(
    trials: &[&[f64]],
    rate_hz: f64,
    p: &ControlParams,
    body: &Body,
    band_top_hz: f64,
) -> Option<LabFilter> {
    let nyquist = rate_hz / 2.0;
    let reference_lo = band_top_hz / 2.0;
    let mut ratios: Vec<(f64, f64)> = Vec::new();
    for x in trials {
        let pg = tapered_periodogram(x, rate_hz, [reference_lo, nyquist * (1.0 - 1e-9)]);
        let freqs: Vec<f64> = pg
            .freqs_hz
            .iter()
            .copied()
            .filter(|f| *f < nyquist)
            .collect();
        let cfg = SimConfig::default();
        let s = SampledSpectrum::new(&freqs, body, cfg.noise_tau_s, 1.0 / rate_hz, 2)
            .ok()?
            .evaluate(p);
        ratios.extend(
            freqs
                .iter()
                .zip(pg.power_mm2_per_hz.iter().zip(&s))
                .filter(|(_, (_, s))| **s > 0.0)
                .map(|(f, (i, s))| (*f, i / s)),
        );
    }
    let level = |lo: f64, hi: f64| -> Option<f64> {
        let mut r: Vec<f64> = ratios
            .iter()
            .filter(|(f, _)| *f >= lo && *f < hi)
            .map(|(_, r)| *r)
            .collect();
        if r.len() < MIN_LINES_PER_BIN {
            return None;
        }
        r.sort_by(f64::total_cmp);
        Some(r[r.len() / 2] / EXP_MEDIAN)
    };
    let reference = level(reference_lo, band_top_hz)?;
    if !(reference > 0.0 && reference.is_finite()) {
        return None;
    }
    // Quarter-octave bins from the band's top to Nyquist: (centre Hz, gain).
    let step = 2f64.powf(0.25);
    let mut bins = Vec::new();
    let mut lo = band_top_hz;
    while lo * step <= nyquist * 1.0001 {
        if let Some(g) = level(lo, lo * step) {
            bins.push(((lo * lo * step).sqrt(), g / reference));
        }
        lo *= step;
    }
    // The floor (quantisation, plate noise) ends the fall: bins up to the lowest.
    let lowest = bins
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.1.total_cmp(&b.1.1))
        .map(|(i, _)| i)?;
    let used = &bins[..=lowest];
    if used.len() < MIN_BINS || used[lowest].1 >= CLEAR_FALL {
        return None;
    }
    let (cutoff_hz, order, form) = fit_butterworth(used, band_top_hz, nyquist)?;
    Some(LabFilter {
        lowpass_hz: cutoff_hz,
        order,
        form,
        source: LabFilterSource::Detected,
    })
}

/// The cut-off, order and form that best explain
/// ln g = a + b ln f − P ln(1 + (f/f_c)^{2N}) over the bins (P = 1 causal,
/// 2 zero-lag; a, b absorb the model's slow misfit above the band), or None
/// when a filter explains them no better than the power law alone.
fn fit_butterworth(
    bins: &[(f64, f64)],
    lo_hz: f64,
    nyquist: f64,
) -> Option<(f64, u32, LabFilterForm)> {
    let xs: Vec<f64> = bins.iter().map(|(f, _)| f.ln()).collect();
    let ys: Vec<f64> = bins.iter().map(|(_, g)| g.ln()).collect();
    // Residual sum of squares of y − offset on [1, x].
    let line_rss = |offset: &dyn Fn(usize) -> f64| -> f64 {
        let n = xs.len() as f64;
        let r: Vec<f64> = (0..xs.len()).map(|i| ys[i] - offset(i)).collect();
        let (mx, my) = (xs.iter().sum::<f64>() / n, r.iter().sum::<f64>() / n);
        let sxx: f64 = xs.iter().map(|x| (x - mx).powi(2)).sum();
        let sxy: f64 = xs.iter().zip(&r).map(|(x, y)| (x - mx) * (y - my)).sum();
        let b = if sxx > 0.0 { sxy / sxx } else { 0.0 };
        xs.iter()
            .zip(&r)
            .map(|(x, y)| (y - my - b * (x - mx)).powi(2))
            .sum()
    };
    let plain = line_rss(&|_| 0.0);
    let mut best: Option<(f64, f64, u32, LabFilterForm)> = None;
    let mut fc = lo_hz;
    while fc < nyquist {
        for (form, order) in LabFilterForm::ALL
            .into_iter()
            .flat_map(|form| (1..=MAX_LAB_FILTER_ORDER).map(move |o| (form, o)))
        {
            let (n2, passes) = (2.0 * order as f64, f64::from(form.passes()));
            let rss = line_rss(&|i| -passes * (1.0 + (n2 * (xs[i] - fc.ln())).exp()).ln());
            if best.is_none_or(|(r, ..)| rss < r) {
                best = Some((rss, fc, order, form));
            }
        }
        fc *= 2f64.powf(1.0 / 32.0);
    }
    let (rss, fc, order, form) = best?;
    (rss * FILTER_GAIN_IN_FIT < plain).then_some((fc, order, form))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::simulate;

    fn simulated(seconds: f64) -> Vec<f64> {
        let cfg = SimConfig {
            duration_s: seconds,
            seed: 3,
            ..SimConfig::default()
        };
        simulate(&ControlParams::center_normal(), &Body::default(), &cfg)
            .unwrap()
            .cop_ap_mm
    }

    /// A 4th-order Butterworth of `form` at `fc` run over `x` in the
    /// frequency domain.
    fn filtered(x: &[f64], fc: f64, form: LabFilterForm) -> Vec<f64> {
        let n = x.len();
        let mut planner = realfft::RealFftPlanner::<f64>::new();
        let (fwd, inv) = (planner.plan_fft_forward(n), planner.plan_fft_inverse(n));
        let mut input = x.to_vec();
        let mut spec = fwd.make_output_vec();
        let _ = fwd.process(&mut input, &mut spec);
        let filter = LabFilter::declared(fc, 4, form).unwrap();
        for (k, c) in spec.iter_mut().enumerate() {
            *c *= filter.power_gain(k as f64 * 100.0 / n as f64).sqrt() / n as f64;
        }
        let mut out = inv.make_output_vec();
        let _ = inv.process(&mut spec, &mut out);
        out
    }

    #[test]
    fn a_ten_hz_filter_is_found_and_an_unfiltered_record_is_left_alone() {
        let x = simulated(120.0);
        let p = ControlParams::center_normal();
        let none = detect_lab_filter(&[&x], 100.0, &p, &Body::default(), 5.0);
        assert!(none.is_none(), "{none:?}");
        for form in LabFilterForm::ALL {
            let y = filtered(&x, 10.0, form);
            let found = detect_lab_filter(&[&y], 100.0, &p, &Body::default(), 5.0).unwrap();
            assert!(
                (found.lowpass_hz / 10.0 - 1.0).abs() < 0.15,
                "{form:?}: {}",
                found.lowpass_hz
            );
            assert!(
                (3..=5).contains(&found.order),
                "{form:?}: order {}",
                found.order
            );
            assert_eq!(found.form, form);
            assert_eq!(found.source, LabFilterSource::Detected);
        }
    }
}
