//! Expected sway measures of the linearised model, without simulation (spec §12).
//!
//! Every measure of a protocol (spec §6–7) is a functional of the COP
//! spectrum S(f) (spec §10). The [`ExpectedEngine`] prepares, once per
//! protocol, record length and body, the frequencies at which S is needed and
//! the weights of every functional; one parameter set then costs S at those
//! frequencies and a handful of dot products, with no seed and no noise:
//!
//! - the mean-removed variance of a segment of n samples (T s),
//!   E[V] = ∫ S(f)·(1 − F_n(f)) df with F_n(f) = sin²(πfT)/(n² sin²(πf/f_s))
//!   the variance of the segment mean;
//! - the expected periodogram of a segment, E[G_k] = ∫ S(f)·K_k(f) df with
//!   the Fejér kernel K_k(f) = sin²(πfT)[csc²(π(f_k−f)/f_s) + csc²(π(f_k+f)/f_s)]/(n f_s):
//!   on a 20-s or 60-s segment the slow sway's leakage into the measured
//!   lines is 5–15 % of their power, so S(f_k) alone is not enough
//!   (exact lines below [`EXACT_LINES`], the integral of S above);
//! - the increment variance σ_Δ² = ∫ S(f)·4 sin²(πf/f_s) df and the SDF
//!   E[D(m)] = ∫ S(f)·2(1 − cos 2πfm/f_s) df, by composite Gauss–Legendre
//!   quadrature on (0, f_s/2) (exact for a stationary record);
//! - the in-band lines of the segment spectra, times the low-pass's power gain
//!   where the protocol filters;
//! - where the protocol removes each segment's least-squares line
//!   (`detrend = line`, the record as the spectral fit sees it), the line's
//!   share in every kernel, exactly: with Q(θ) = Σ s sin θs the ramp's
//!   transform (s the centred sample index), the variance loses
//!   Q²/(nΣs²), each line's amplitude gains ∓c_k Q and the SDF the removed
//!   slope's increments (`Segment` in `quadrature.rs`).
//!
//! Linear measures (POWER, DS, DL) are then exact expectations; MD, MV are
//! exact for a Gaussian process (E|x| = √(2/π)σ); RMS, RMSV, MFREQ, CFREQ and
//! FREQD are smooth functions of spectral sums, whose bias is taken to second
//! order with the periodogram lines treated as independent exponentials;
//! P50, P95 (the mean line where noisy cumulative power crosses its share,
//! with Gaussian sums of exponential lines), TC, XC (the intersection
//! of the expected lines) and MAXD (Rice's formula for the extreme of a
//! Gaussian process) are approximations. The agreement table in docs/methods.md says
//! how close each is to the mean of long simulations.

mod periodogram;
mod plans;
mod quadrature;
mod statistics;

use super::spectrum::{SampledSpectrum, SpectrumError};
use super::stability::stability;
use super::transfer::{Complex, LinearLoop};
use crate::measures::{
    Detrend, LineWeights, MeasureError, MeasureName, MeasureReport, Protocol, SdfLines,
    SegmentRule, SwayMeasures, lowpass_power_gain,
};
use crate::model::{Body, ControlParams, ModelError, SimConfig};
use periodogram::*;
use plans::*;
use quadrature::*;
use statistics::*;
use std::f64::consts::PI;

/// Fourier lines of a segment summed one by one before the integral takes
/// over (the 800-s record's first 0.5 Hz; a 60-s segment's first 6.7 Hz).
pub const EXACT_LINES: usize = 400;

/// Lines of a segment whose expected periodogram takes the whole Fejér
/// kernel; above them the main lobe is S(f_k) (S is smooth on the scale 1/T
/// there) and only the leakage from the fine region below is added.
const FINE_LINES: usize = 20;
/// The fine region, where the kernels' sin²(πfT) is resolved by panels of
/// 1/(2T), ends this many lines above [`FINE_LINES`].
const FINE_MARGIN: usize = 10;

/// Highest frequency of the spectrum that Rice's crossing rate for MAXD
/// counts, Hz. Above it the COP holds the torque noise's direct, nearly white
/// part (spec §10), whose many small crossings cluster around the body's slow
/// ones and do not raise the maximum; calibrated against simulations (see the
/// the agreement table in docs/methods.md).
pub const MAXD_CROSSING_BAND_HZ: f64 = 1.0;

/// Why expected measures cannot be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ExpectedError {
    #[error(transparent)]
    Measure(#[from] MeasureError),
    #[error(transparent)]
    Spectrum(#[from] SpectrumError),
    #[error(transparent)]
    Model(#[from] ModelError),
    /// The loop has roots in the right half-plane: the body falls, and a
    /// falling body has no stationary sway to measure (spec §10).
    #[error(
        "this parameter set is unstable ({roots} right-half-plane roots): the body falls, so it has no expected sway; raise kp or kd, or shorten delay"
    )]
    Unstable { roots: i64 },
    /// K_N = 0: no disturbance, no sway, and ratios of zero.
    #[error("kn = 0: without the noise torque the model does not sway; give kn > 0")]
    NoSway,
    /// A measure came out NaN or infinite (a parameter set at the edge of
    /// what the formulas cover); never reported as a number.
    #[error("the expected {measure} is not a finite number for these parameters")]
    NotFinite { measure: MeasureName },
}

impl FrequencyPlan {
    /// The plan of a segment's in-band lines: E[G_k] exactly on `exact`,
    /// the quadrature's nodes (with the gain) over `integral_hz` above them.
    fn new(
        quadrature: &Quadrature,
        segment: Segment,
        exact: std::ops::Range<usize>,
        integral_hz: [f64; 2],
        gain: impl Fn(f64) -> f64 + Copy,
    ) -> Self {
        FrequencyPlan {
            line_set: 0,
            df_hz: segment.df_hz(),
            periodogram: ExpectedPeriodogram::new(quadrature, segment, exact, gain),
            nodes: quadrature
                .weights_for(integral_hz[0], integral_hz[1], gain)
                .into_iter()
                .zip(&quadrature.freqs_hz)
                .enumerate()
                .filter(|(_, (w, _))| *w != 0.0)
                .map(|(j, (w, f))| (j, *f, w))
                .collect(),
            averaged: 1,
        }
    }
}

/// The protocol, body and configuration checked, and the configuration's
/// output rate, which must be the noise's hold rate (spec §10), Hz.
fn checked_rate_hz(
    protocol: &Protocol,
    body: &Body,
    cfg: &SimConfig,
) -> Result<f64, ExpectedError> {
    protocol.validate()?;
    body.validate()?;
    cfg.validate()?;
    let rate_hz = cfg.output_rate_hz;
    if (1.0 / rate_hz - cfg.noise_hold_s).abs() > 1e-12 {
        return Err(SpectrumError::Sampling {
            rate_hz,
            hold_s: cfg.noise_hold_s,
        }
        .into());
    }
    Ok(rate_hz)
}

/// One set of exact lines per segment length (full-record and matched
/// share theirs): the sets, and which one the frequency and the time
/// domain read. Each side is (segment, lines wanted).
fn line_sets(
    frequency: (Segment, usize),
    time_domain: (Segment, usize),
    spectrum: impl Fn(&[f64]) -> Result<SampledSpectrum, SpectrumError>,
) -> Result<(Vec<LineSet>, usize, usize), SpectrumError> {
    let (fseg, f_lines) = frequency;
    let (td, td_lines) = time_domain;
    let mut wanted = vec![(fseg.df_hz(), f_lines)];
    let (f_set, td_set) = if td.samples == fseg.samples {
        wanted[0].1 = f_lines.max(td_lines);
        (0, 0)
    } else {
        wanted.push((td.df_hz(), td_lines));
        (0, 1)
    };
    let sets = wanted
        .into_iter()
        .map(|(df_hz, count)| {
            let freqs: Vec<f64> = (1..=count).map(|k| k as f64 * df_hz).collect();
            Ok(LineSet {
                count,
                spectrum: spectrum(&freqs)?,
            })
        })
        .collect::<Result<Vec<_>, SpectrumError>>()?;
    Ok((sets, f_set, td_set))
}

/// Expected measures of one protocol, record length and body: prepared once,
/// evaluated per parameter set (as inside a fit).
#[derive(Debug, Clone)]
pub struct ExpectedEngine {
    protocol: Protocol,
    duration_s: f64,
    step_s: f64,
    rate_hz: f64,
    body: Body,
    noise_tau_s: f64,
    segments: usize,
    quad: SampledSpectrum,
    line_sets: Vec<LineSet>,
    time_domain: TimeDomainPlan,
    frequency: FrequencyPlan,
}

/// A segment family's length in samples and count, checked against the protocol.
fn segment_of(
    rule: SegmentRule,
    record: usize,
    rate_hz: f64,
    protocol: &Protocol,
) -> Result<(usize, usize), MeasureError> {
    let (len, count) = rule.cut(record, rate_hz);
    if count == 0 || (len as f64) / rate_hz + 1e-9 < protocol.min_duration_s() {
        return Err(MeasureError::TooShort {
            duration_s: record as f64 / rate_hz,
            min_s: protocol.min_duration_s(),
            protocol: protocol.name,
        });
    }
    Ok((len, count))
}

/// A rule's power gain g(f): the low-pass's where the rule filters, else 1.
fn gain_of(rule: SegmentRule, rate_hz: f64) -> impl Fn(f64) -> f64 + Copy {
    move |f: f64| {
        rule.lowpass_hz
            .map_or(1.0, |fc| lowpass_power_gain(f, fc, rate_hz))
    }
}

impl ExpectedEngine {
    /// Prepares the expectations of `protocol` on a record of `cfg.duration_s`
    /// sampled as `cfg` simulates it, for `body`.
    pub fn new(protocol: &Protocol, body: &Body, cfg: &SimConfig) -> Result<Self, ExpectedError> {
        Self::with_resolution(protocol, body, cfg, Resolution::default())
    }

    /// As [`ExpectedEngine::new`], from this thread's last prepared engines
    /// when one was prepared for the same protocol, body and configuration:
    /// the engine depends on nothing else, and a batch fits trial after trial
    /// of one length and protocol, each of which would otherwise pay the
    /// preparation (its weights and kernels) again. The same engine, so the
    /// same numbers to the bit.
    pub fn prepared(
        protocol: &Protocol,
        body: &Body,
        cfg: &SimConfig,
    ) -> Result<Self, ExpectedError> {
        thread_local! {
            static PREPARED: crate::spectral::Kept<ExpectedEngine> =
                const { std::cell::RefCell::new(Vec::new()) };
        }
        let key = format!("{protocol:?}|{body:?}|{cfg:?}");
        crate::spectral::kept_or_made(&PREPARED, key, || Self::new(protocol, body, cfg))
    }

    fn with_resolution(
        protocol: &Protocol,
        body: &Body,
        cfg: &SimConfig,
        res: Resolution,
    ) -> Result<Self, ExpectedError> {
        let rate_hz = checked_rate_hz(protocol, body, cfg)?;
        let step_s = 1.0 / rate_hz;
        let nyquist_hz = rate_hz / 2.0;
        let record = (cfg.duration_s * rate_hz).round() as usize;
        let shape = protocol.shape();
        let (td_len, td_count) = segment_of(shape.time_domain, record, rate_hz, protocol)?;
        let (f_len, f_count) = segment_of(shape.frequency, record, rate_hz, protocol)?;
        let (max_lag, long_end) = protocol.sdf_span(td_len, rate_hz)?;
        let td = Segment {
            samples: td_len,
            rate_hz,
            detrend: shape.time_domain.detrend,
        };
        let fseg = Segment {
            samples: f_len,
            rate_hz,
            detrend: shape.frequency.detrend,
        };

        // Exact lines per segment length, and where the integral takes over.
        let td_lines = EXACT_LINES.min((td_len - 1) / 2);
        let td_split = (td_lines as f64 + 0.5) * td.df_hz();
        let band = shape.band.lines(fseg.df_hz(), f_len / 2 + 1);
        let f_exact_end = band.end.min(band.start + EXACT_LINES);
        let f_split = (f_exact_end as f64 - 0.5) * fseg.df_hz();
        let f_top = ((band.end as f64 - 0.5) * fseg.df_hz()).min(nyquist_hz);
        let mut breaks = vec![td_split, f_split, f_top, MAXD_CROSSING_BAND_HZ];
        breaks.extend(fine_edges(td.duration_s(), nyquist_hz, res));
        breaks.extend(fine_edges(fseg.duration_s(), nyquist_hz, res));
        let quadrature = Quadrature::new(&panel_edges(nyquist_hz, &breaks, res));
        let spectrum = |freqs: &[f64]| {
            SampledSpectrum::new(freqs, body, cfg.noise_tau_s, step_s, res.alias_terms)
        };
        let quad = spectrum(&quadrature.freqs_hz)?;

        let (line_sets, f_set, td_set) = line_sets(
            (fseg, f_exact_end.saturating_sub(1)),
            (td, td_lines),
            spectrum,
        )?;

        let time_domain = TimeDomainPlan::new(
            &quadrature,
            TimeDomainLayout {
                line_set: td_set,
                lines: td_lines,
                split_hz: td_split,
                segment: td,
                max_lag,
                short_s: (protocol.sdf_short_s[0], protocol.sdf_short_s[1]),
                long_s: (protocol.sdf_long_s[0], long_end),
            },
            gain_of(shape.time_domain, rate_hz),
        );
        let frequency = FrequencyPlan {
            line_set: f_set,
            averaged: if shape.average_spectra { f_count } else { 1 },
            ..FrequencyPlan::new(
                &quadrature,
                fseg,
                band.start..f_exact_end,
                [f_split, f_top],
                gain_of(shape.frequency, rate_hz),
            )
        };
        Ok(ExpectedEngine {
            protocol: *protocol,
            duration_s: cfg.duration_s,
            step_s: cfg.step_s,
            rate_hz,
            body: *body,
            noise_tau_s: cfg.noise_tau_s,
            segments: if shape.average_spectra {
                f_count
            } else {
                td_count
            },
            quad,
            line_sets,
            time_domain,
            frequency,
        })
    }

    /// The same expectations for a recording that a lab low-pass filtered
    /// before export (power gain `gain(f)`, spec §13): every spectrum the
    /// engine reads is the filtered one.
    pub fn with_output_filter(mut self, gain: impl Fn(f64) -> f64 + Copy) -> Self {
        self.quad = self.quad.filtered(gain);
        for set in &mut self.line_sets {
            set.spectrum = set.spectrum.clone().filtered(gain);
        }
        self
    }

    /// The protocol prepared.
    pub fn protocol(&self) -> &Protocol {
        &self.protocol
    }

    /// The record length prepared, s.
    pub fn duration_s(&self) -> f64 {
        self.duration_s
    }

    /// The body prepared.
    pub fn body(&self) -> &Body {
        &self.body
    }

    /// Frequencies at which one evaluation computes S (its cost).
    pub fn frequencies(&self) -> usize {
        self.quad.len() + self.line_sets.iter().map(|l| l.count).sum::<usize>()
    }

    /// The expected measures of `p`, or why there are none.
    pub fn measures(&self, p: &ControlParams) -> Result<SwayMeasures, ExpectedError> {
        p.validate(self.step_s)?;
        if p.kn <= 0.0 {
            return Err(ExpectedError::NoSway);
        }
        let lp = LinearLoop::new(p, &self.body, self.noise_tau_s);
        let st = stability(&lp);
        if !st.is_stable() {
            return Err(ExpectedError::Unstable {
                roots: st.unstable_roots,
            });
        }
        let nodes = self.quad.evaluate(p);
        let lines: Vec<Vec<f64>> = self
            .line_sets
            .iter()
            .map(|l| l.spectrum.evaluate(p))
            .collect();
        let mut m = SwayMeasures::zero();
        self.time_domain.measures(
            &lines[self.time_domain.line_set],
            &nodes,
            self.rate_hz,
            &mut m,
        );
        self.frequency
            .measures(&lines[self.frequency.line_set], &nodes, &mut m);
        match MeasureName::ALL
            .into_iter()
            .find(|n| !m.get(*n).is_finite())
        {
            Some(measure) => Err(ExpectedError::NotFinite { measure }),
            None => Ok(m),
        }
    }

    /// E[D(m)], the expected stabilogram diffusion function (mm²) of the
    /// protocol's time-domain segments at lags m = 0..=max_lag samples.
    pub fn sdf(&self, p: &ControlParams, max_lag: usize) -> Result<Vec<f64>, ExpectedError> {
        p.validate(self.step_s)?;
        let s = self.quad.evaluate(p);
        let weighted: Vec<(f64, f64)> = self
            .quad
            .freqs_hz()
            .zip(s.iter().zip(&self.time_domain.spectral_mass))
            .map(|(f, (s, w))| (2.0 * PI * f / self.rate_hz, s * w))
            .collect();
        // 2(1 − cos mω) = 4 sin²(mω/2), with sin(mω/2) carried from lag to
        // lag by a rotation: no cosine per lag and node (a 10-s SDF is 1001
        // lags × ~900 nodes), and no cancellation at small mω; a removed
        // line's share from the same half angle.
        let seg = self.time_domain.segment;
        let mut sdf = vec![0.0; max_lag + 1];
        for (ws, ramp) in weighted.into_iter().zip(&self.time_domain.ramps) {
            let omega = ws.0;
            let (sin_half, cos_half) = (0.5 * omega).sin_cos();
            let (mut s, mut c) = (0.0f64, 1.0f64);
            for (m, d) in sdf.iter_mut().enumerate() {
                *d += ws.1 * seg.sdf_kernel(m, (s, c), *ramp);
                (s, c) = (s * cos_half + c * sin_half, c * cos_half - s * sin_half);
            }
        }
        Ok(sdf)
    }

    /// The expected measures of `p` in the shape of a measured record's.
    pub fn report(&self, p: &ControlParams) -> Result<MeasureReport, ExpectedError> {
        Ok(MeasureReport {
            protocol: self.protocol,
            segments: self.segments,
            measures: self.measures(p)?,
        })
    }
}

/// Expected measures of `p` on `body` for a record of `duration_s` under
/// `protocol`, sampled as the simulator samples (spec §12).
pub fn expected_measures(
    p: &ControlParams,
    body: &Body,
    protocol: &Protocol,
    duration_s: f64,
) -> Result<MeasureReport, ExpectedError> {
    let cfg = SimConfig {
        duration_s,
        ..SimConfig::default()
    };
    ExpectedEngine::new(protocol, body, &cfg)?.report(p)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A kept engine is the engine: the same measures to the bit, and one
    /// of another length, body or protocol is not taken for it.
    #[test]
    fn a_prepared_engine_is_the_new_one() {
        let p = ControlParams::center_normal();
        let at = |duration_s: f64, body: Body, protocol: Protocol| {
            let cfg = SimConfig {
                duration_s,
                ..SimConfig::default()
            };
            let kept = ExpectedEngine::prepared(&protocol, &body, &cfg).unwrap();
            let again = ExpectedEngine::prepared(&protocol, &body, &cfg).unwrap();
            let fresh = ExpectedEngine::new(&protocol, &body, &cfg).unwrap();
            let m = fresh.measures(&p).unwrap();
            assert_eq!(kept.measures(&p).unwrap(), m);
            assert_eq!(again.measures(&p).unwrap(), m);
            m
        };
        let tall = Body {
            inertia_kg_m2: 1.2 * Body::default().inertia_kg_m2,
            ..Body::default()
        };
        let runs = [
            at(60.0, Body::default(), Protocol::full_record()),
            at(30.0, Body::default(), Protocol::full_record()),
            at(60.0, tall, Protocol::full_record()),
            at(60.0, Body::default(), Protocol::prieto1996()),
            at(60.0, Body::default(), Protocol::full_record()),
        ];
        assert_eq!(runs[0], runs[4]);
        for other in &runs[1..4] {
            assert_ne!(*other, runs[0]);
        }
    }

    #[test]
    fn a_lab_low_pass_lowers_the_velocity_measures_not_the_slow_sway() {
        let cfg = SimConfig {
            duration_s: 60.0,
            ..SimConfig::default()
        };
        let engine = ExpectedEngine::new(&Protocol::full_record(), &Body::default(), &cfg).unwrap();
        let p = ControlParams::center_normal();
        let plain = engine.measures(&p).unwrap();
        // A 4th-order 2-Hz Butterworth: most of the velocity's power is above it.
        let gain = |f: f64| 1.0 / (1.0 + (f / 2.0).powi(8));
        let filtered = engine
            .clone()
            .with_output_filter(gain)
            .measures(&p)
            .unwrap();
        let rel = |m: MeasureName| filtered.get(m) / plain.get(m);
        assert!(
            rel(MeasureName::RMSV) < 0.9,
            "RMSV ×{}",
            rel(MeasureName::RMSV)
        );
        assert!(
            (rel(MeasureName::RMS) - 1.0).abs() < 0.01,
            "RMS ×{}",
            rel(MeasureName::RMS)
        );
        // No filter (gain 1) changes nothing.
        let same = engine
            .clone()
            .with_output_filter(|_| 1.0)
            .measures(&p)
            .unwrap();
        assert_eq!(same, plain);
    }

    #[test]
    fn no_noise_is_no_sway_not_nan() {
        let e = ExpectedEngine::new(
            &Protocol::full_record(),
            &Body::default(),
            &SimConfig::default(),
        )
        .unwrap();
        let p = ControlParams {
            kn: 0.0,
            ..ControlParams::center_normal()
        };
        assert_eq!(e.measures(&p), Err(ExpectedError::NoSway));
        assert!(matches!(e.sdf(&ControlParams::center_normal(), 10), Ok(d) if d.len() == 11));
    }

    /// The rotation that carries sin(mω/2) from lag to lag gives the
    /// cosine sum E[D(m)] = Σ w S 2(1 − cos mω) over 10 s of lags.
    #[test]
    fn the_sdf_by_rotation_is_the_cosine_sum() {
        let cfg = SimConfig {
            duration_s: 60.0,
            ..SimConfig::default()
        };
        let e = ExpectedEngine::new(&Protocol::full_record(), &Body::default(), &cfg).unwrap();
        let p = ControlParams::center_normal();
        let fast = e.sdf(&p, 1000).unwrap();
        let s = e.quad.evaluate(&p);
        for m in [0usize, 1, 7, 50, 200, 999, 1000] {
            let direct: f64 = e
                .quad
                .freqs_hz()
                .zip(s.iter().zip(&e.time_domain.spectral_mass))
                .map(|(f, (s, w))| {
                    let omega = 2.0 * PI * f / e.rate_hz;
                    s * w * 2.0 * (1.0 - (omega * m as f64).cos())
                })
                .sum();
            let tolerance = 1e-9 * direct.abs().max(1e-12);
            assert!(
                (fast[m] - direct).abs() <= tolerance,
                "lag {m}: {} vs {direct}",
                fast[m]
            );
        }
    }

    #[test]
    fn the_default_rule_matches_a_four_times_finer_one() {
        let fine = Resolution {
            refine: 4,
            alias_terms: 6,
        };
        let (cfg, body) = (SimConfig::default(), Body::default());
        let line = |p: Protocol| Protocol {
            detrend: Some(Detrend::Line),
            ..p
        };
        for protocol in [
            Protocol::full_record(),
            Protocol::prieto1996(),
            Protocol::matched(60.0, None),
            Protocol::matched(30.0, Some(5.0)),
            line(Protocol::full_record()),
            line(Protocol::matched(20.0, Some(5.0))),
        ] {
            let a = ExpectedEngine::new(&protocol, &body, &cfg).unwrap();
            let b = ExpectedEngine::with_resolution(&protocol, &body, &cfg, fine).unwrap();
            for p in [ControlParams::center_normal(), ControlParams::elderly()] {
                let (ma, mb) = (a.measures(&p).unwrap(), b.measures(&p).unwrap());
                for n in MeasureName::ALL {
                    // P50/P95 step from node to node above the exact lines.
                    let tolerance = if matches!(n, MeasureName::P50 | MeasureName::P95) {
                        1e-2
                    } else {
                        1e-3
                    };
                    let d = (ma.get(n) / mb.get(n) - 1.0).abs();
                    assert!(
                        d < tolerance,
                        "{} {n}: {} vs {}",
                        protocol.name,
                        ma.get(n),
                        mb.get(n)
                    );
                }
            }
        }
    }
}
