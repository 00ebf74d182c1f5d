//! The measurement pipeline (spec §6–7): a protocol's segments of each
//! trial prepared (line or mean removed, low-passed), the time-domain,
//! diffusion and frequency measures of each, and their mean over every
//! segment of every trial.

use super::diffusion::{SdfLines, sdf_fast};
use super::filter::lowpass_first_order;
use super::names::SwayMeasures;
use super::protocol::{
    Detrend, MeasureError, PRIETO_LOWPASS_HZ, PRIETO_SEGMENT_S, Protocol, ProtocolKind,
};
use super::remove_mean;
use super::spectrum::{Band, SpectrumMeasures, one_sided_psd, spectrum_measures};
use super::time_domain::time_domain;
use serde::Serialize;

/// Measures with the pipeline that produced them.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MeasureReport {
    /// The protocol used.
    pub protocol: Protocol,
    /// Segments averaged (prieto1996: the 20-s frequency segments).
    pub segments: usize,
    /// The 15 measures.
    pub measures: SwayMeasures,
}

fn prepare(x: &[f64], rule: SegmentRule, rate_hz: f64) -> Vec<f64> {
    let mut s = x.to_vec();
    rule.detrend.apply(&mut s);
    if let Some(fc) = rule.lowpass_hz {
        lowpass_first_order(&mut s, fc, rate_hz);
        remove_mean(&mut s);
    }
    s
}

fn split(x: &[f64], seg: usize) -> impl Iterator<Item = &[f64]> {
    x.chunks_exact(seg)
}

/// Computes the 15 measures of one record `cop_mm` sampled at `rate_hz`.
pub fn compute_measures(
    cop_mm: &[f64],
    rate_hz: f64,
    protocol: &Protocol,
) -> Result<MeasureReport, MeasureError> {
    compute_measures_trials(&[cop_mm], rate_hz, protocol)
}

/// Computes the measures of several trials of one condition: each trial is
/// cut into the protocol's segments and every segment counts once.
pub fn compute_measures_trials(
    trials: &[&[f64]],
    rate_hz: f64,
    protocol: &Protocol,
) -> Result<MeasureReport, MeasureError> {
    check_inputs(trials, rate_hz, protocol)?;
    let segs = segments(trials, rate_hz, protocol);
    if segs
        .time_domain
        .iter()
        .chain(&segs.frequency)
        .any(|s| no_sway(s))
    {
        return Err(MeasureError::NoSway);
    }
    let mut out = SwayMeasures::zero();
    time_domain_means(&segs.time_domain, rate_hz, &mut out);
    diffusion_measures(&segs.time_domain, rate_hz, protocol, &mut out)?;
    frequency_measures(&segs, rate_hz, &mut out);
    let segments = if protocol.name == ProtocolKind::Prieto1996 {
        segs.frequency.len()
    } else {
        segs.time_domain.len()
    };
    Ok(MeasureReport {
        protocol: *protocol,
        segments,
        measures: out,
    })
}

/// Sub-nanometre RMS: rounding noise, not sway (a simulation without noise).
const NO_SWAY_RMS_MM: f64 = 1e-9;

fn no_sway(s: &[f64]) -> bool {
    (s.iter().map(|v| v * v).sum::<f64>() / s.len().max(1) as f64).sqrt() < NO_SWAY_RMS_MM
}

/// The protocol, the rate and every trial are usable (finite, long enough).
fn check_inputs(trials: &[&[f64]], rate_hz: f64, protocol: &Protocol) -> Result<(), MeasureError> {
    protocol.validate()?;
    if !(rate_hz.is_finite() && rate_hz > 0.0) {
        return Err(MeasureError::InvalidSetting {
            name: "rate_hz",
            value: rate_hz,
            reason: "must be a positive sampling rate".into(),
        });
    }
    let min_s = protocol.min_duration_s();
    if trials.is_empty() {
        return Err(MeasureError::TooShort {
            duration_s: 0.0,
            min_s,
            protocol: protocol.name,
        });
    }
    for t in trials {
        if let Some(index) = t.iter().position(|v| !v.is_finite()) {
            return Err(MeasureError::NonFinite { index });
        }
        let dur = t.len() as f64 / rate_hz;
        if dur + 1e-9 < min_s {
            return Err(MeasureError::TooShort {
                duration_s: dur,
                min_s,
                protocol: protocol.name,
            });
        }
    }
    Ok(())
}

/// A protocol's prepared segments (spec §7).
struct Segments {
    /// For the time-domain and SDF measures.
    time_domain: Vec<Vec<f64>>,
    /// For the frequency measures.
    frequency: Vec<Vec<f64>>,
    band: Band,
    /// prieto1996 averages the segment spectra before the measures.
    average_spectra: bool,
}

/// How one family of measures cuts and filters a record (spec §7).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct SegmentRule {
    /// Segment length, s; None: the whole record (or trial) is one segment.
    pub segment_s: Option<f64>,
    /// First-order low-pass applied to each segment, Hz.
    pub lowpass_hz: Option<f64>,
    /// Removed from each segment before the filter.
    pub detrend: Detrend,
}

impl SegmentRule {
    /// Samples per segment and whole segments in a record of `n` samples.
    pub fn cut(&self, n: usize, rate_hz: f64) -> (usize, usize) {
        match self.segment_s {
            Some(s) => {
                let seg = (s * rate_hz).round() as usize;
                (seg, n.checked_div(seg).unwrap_or(0))
            }
            None => (n, 1),
        }
    }
}

/// The shape of a protocol's pipeline: the one home of which segments,
/// filters and band each family of measures uses, shared by the measures of a
/// record and their expectations (`spectral::expected`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct PipelineShape {
    /// MD … MFREQ and the SDF measures.
    pub time_domain: SegmentRule,
    /// POWER, P50, P95, CFREQ, FREQD.
    pub frequency: SegmentRule,
    pub band: Band,
    /// prieto1996 averages the segment spectra before the measures.
    pub average_spectra: bool,
}

impl Protocol {
    /// This protocol's pipeline shape (spec §7).
    pub(crate) fn shape(&self) -> PipelineShape {
        let detrend = self.removal();
        let whole = |lowpass_hz| SegmentRule {
            segment_s: None,
            lowpass_hz,
            detrend,
        };
        match self.name {
            ProtocolKind::FullRecord => PipelineShape {
                time_domain: whole(None),
                frequency: whole(None),
                band: Band::FULL,
                average_spectra: false,
            },
            ProtocolKind::Prieto1996 => PipelineShape {
                time_domain: whole(None),
                frequency: SegmentRule {
                    segment_s: Some(PRIETO_SEGMENT_S),
                    lowpass_hz: Some(PRIETO_LOWPASS_HZ),
                    detrend,
                },
                band: Band::PRIETO,
                average_spectra: true,
            },
            ProtocolKind::Matched => {
                let rule = SegmentRule {
                    segment_s: self.segment_s,
                    lowpass_hz: self.lowpass_hz,
                    detrend,
                };
                PipelineShape {
                    time_domain: rule,
                    frequency: rule,
                    band: Band::FULL,
                    average_spectra: false,
                }
            }
        }
    }

    /// The SDF's longest lag (samples) and the long region's end (s) for
    /// segments of `shortest` samples: the long region ends at half the
    /// segment when that comes first, and must span at least 1 s.
    pub(crate) fn sdf_span(
        &self,
        shortest: usize,
        rate_hz: f64,
    ) -> Result<(usize, f64), MeasureError> {
        let max_lag = ((self.sdf_long_s[1] * rate_hz).round() as usize).min(shortest / 2);
        let long_end = (max_lag as f64 / rate_hz).min(self.sdf_long_s[1]);
        if long_end < self.sdf_long_s[0] + 1.0 {
            return Err(MeasureError::TooShort {
                duration_s: shortest as f64 / rate_hz,
                min_s: 2.0 * (self.sdf_long_s[0] + 1.0),
                protocol: self.name,
            });
        }
        Ok((max_lag, long_end))
    }
}

fn segments(trials: &[&[f64]], rate_hz: f64, protocol: &Protocol) -> Segments {
    let shape = protocol.shape();
    let prepared = |rule: SegmentRule| -> Vec<Vec<f64>> {
        trials
            .iter()
            .flat_map(|t| match rule.segment_s {
                Some(_) => split(t, rule.cut(t.len(), rate_hz).0).collect::<Vec<_>>(),
                None => vec![*t],
            })
            .map(|s| prepare(s, rule, rate_hz))
            .collect()
    };
    let time_domain = prepared(shape.time_domain);
    let frequency = if shape.frequency == shape.time_domain {
        time_domain.clone()
    } else {
        prepared(shape.frequency)
    };
    Segments {
        time_domain,
        frequency,
        band: shape.band,
        average_spectra: shape.average_spectra,
    }
}

/// MD, RMS, MAXD, MV, RMSV, MFREQ: means over segments.
fn time_domain_means(segs: &[Vec<f64>], rate_hz: f64, out: &mut SwayMeasures) {
    let k = segs.len() as f64;
    for s in segs {
        let t = time_domain(s, rate_hz);
        out.md += t.md / k;
        out.rms += t.rms / k;
        out.maxd += t.maxd / k;
        out.mv += t.mv / k;
        out.rmsv += t.rmsv / k;
        out.mfreq += t.mfreq / k;
    }
}

/// DS, DL, TC, XC from the SDF averaged over segments (spec §6).
fn diffusion_measures(
    segs: &[Vec<f64>],
    rate_hz: f64,
    protocol: &Protocol,
    out: &mut SwayMeasures,
) -> Result<(), MeasureError> {
    let shortest = segs.iter().map(Vec::len).min().unwrap_or(0);
    let (max_lag, long_end) = protocol.sdf_span(shortest, rate_hz)?;
    let k = segs.len() as f64;
    let mut sdf = vec![0.0; max_lag + 1];
    for s in segs {
        for (acc, v) in sdf.iter_mut().zip(sdf_fast(s, max_lag)) {
            *acc += v / k;
        }
    }
    let lines = SdfLines::fit(
        &sdf,
        rate_hz,
        (protocol.sdf_short_s[0], protocol.sdf_short_s[1]),
        (protocol.sdf_long_s[0], long_end),
    );
    out.ds = lines.ds;
    out.dl = lines.dl;
    out.tc = lines.tc;
    out.xc = lines.xc;
    Ok(())
}

/// POWER, P50, P95, CFREQ, FREQD: per segment and averaged, or (prieto1996)
/// from the averaged segment spectra (spec §7).
fn frequency_measures(segs: &Segments, rate_hz: f64, out: &mut SwayMeasures) {
    let kf = segs.frequency.len() as f64;
    // Adds one spectrum's measures divided by `d` (the number averaged).
    let mut add = |m: SpectrumMeasures, d: f64| {
        out.power += m.power / d;
        out.p50 += m.p50 / d;
        out.p95 += m.p95 / d;
        out.cfreq += m.cfreq / d;
        out.freqd += m.freqd / d;
    };
    if segs.average_spectra {
        let n = segs.frequency[0].len();
        let mut g = vec![0.0; n / 2 + 1];
        for s in &segs.frequency {
            for (acc, v) in g.iter_mut().zip(one_sided_psd(s, rate_hz)) {
                *acc += v / kf;
            }
        }
        add(spectrum_measures(&g, rate_hz / n as f64, segs.band), 1.0);
    } else {
        for s in &segs.frequency {
            let g = one_sided_psd(s, rate_hz);
            add(
                spectrum_measures(&g, rate_hz / s.len() as f64, segs.band),
                kf,
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn sine(a: f64, f: f64, fs: f64, secs: f64) -> Vec<f64> {
        (0..(secs * fs) as usize)
            .map(|i| 5.0 + a * (2.0 * PI * f * i as f64 / fs).sin())
            .collect()
    }

    #[test]
    fn sinusoid_fixture() {
        let (a, f, fs) = (4.0, 0.5, 100.0);
        let x = sine(a, f, fs, 60.0);
        let r = compute_measures(&x, fs, &Protocol::full_record()).unwrap();
        let m = r.measures;
        assert_eq!(r.segments, 1);
        assert!((m.md - 2.0 * a / PI).abs() / m.md < 1e-4, "MD {}", m.md);
        assert!((m.rms - a / 2f64.sqrt()).abs() < 1e-9);
        assert!((m.maxd - a).abs() < 1e-3);
        assert!((m.mv - 4.0 * a * f).abs() / m.mv < 1e-3, "MV {}", m.mv);
        assert!((m.p50 - f).abs() < 1e-12);
        assert!((m.cfreq - f).abs() < 1e-9);
        assert!(m.freqd < 1e-4);
        assert!((m.power - a * a / 2.0).abs() < 1e-9);
        // MFREQ = MV/(4√2 MD) = 4Af / (4√2 · 2A/π) = πf/(2√2).
        assert!((m.mfreq - PI * f / (2.0 * 2f64.sqrt())).abs() < 1e-3);
        // RMSV of a sampled sine: differences have amplitude 2A sin(πf/f_s).
        let rmsv = fs * 2.0 * a * (PI * f / fs).sin() / 2f64.sqrt();
        assert!(
            (m.rmsv - rmsv).abs() / rmsv < 1e-3,
            "RMSV {} vs {rmsv}",
            m.rmsv
        );
    }

    #[test]
    fn random_walk_sdf_slope_is_2d() {
        // Steps ±s every sample: D(m) = m s² exactly in expectation, so the SDF
        // slope is s² f_s per second = 2D with D = s² f_s / 2; DS ≈ DL ≈ D.
        let fs = 100.0;
        let s = 0.3;
        let mut state = 12345u64;
        let mut x = Vec::with_capacity(400_000);
        let mut pos = 0.0;
        for _ in 0..400_000 {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            pos += if state >> 63 == 1 { s } else { -s };
            x.push(pos);
        }
        let d_true = s * s * fs / 2.0;
        // Matched 40-s segments: 100 realisations averaged.
        let r = compute_measures(&x, fs, &Protocol::matched(40.0, None)).unwrap();
        assert_eq!(r.segments, 100);
        let ds = r.measures.ds;
        assert!((ds - d_true).abs() / d_true < 0.05, "DS {ds} vs {d_true}");
        let dl = r.measures.dl;
        assert!((dl - d_true).abs() / d_true < 0.15, "DL {dl} vs {d_true}");
    }

    #[test]
    fn white_noise_fixture() {
        // Uniform white noise on [-1, 1]: RMS = 1/√3, MD = 1/2, FREQD of a flat
        // band (0, B] is sqrt(1 − (B/2)²/(B²/3)) = 1/2, CFREQ = B/√3, P50 = B/2,
        // and the SDF is flat at 2σ² beyond lag 0.
        let fs = 100.0;
        let mut state = 99u64;
        let x: Vec<f64> = (0..200_000)
            .map(|_| {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                ((state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
            })
            .collect();
        let m = compute_measures(&x, fs, &Protocol::full_record())
            .unwrap()
            .measures;
        assert!((m.rms - 1.0 / 3f64.sqrt()).abs() < 0.005);
        assert!((m.md - 0.5).abs() < 0.005);
        assert!((m.freqd - 0.5).abs() < 0.01, "FREQD {}", m.freqd);
        assert!((m.cfreq - 10.0 / 3f64.sqrt()).abs() < 0.05);
        assert!((m.p50 - 5.0).abs() < 0.1);
        assert!((m.p95 - 9.5).abs() < 0.1);
        // POWER over (0, 10] Hz of a flat PSD with variance 1/3 up to 50 Hz.
        assert!((m.power - (1.0 / 3.0) * 10.0 / 50.0).abs() < 0.003);
        assert!(m.dl.abs() < 0.01);
        // MV: E|u1 − u2| for independent U(−1,1) is 2/3, per sample.
        assert!((m.mv - 2.0 / 3.0 * fs).abs() / m.mv < 0.01);
    }

    #[test]
    fn prieto_uses_segments_and_band() {
        let x = sine(2.0, 1.0, 100.0, 60.0);
        let r = compute_measures(&x, 100.0, &Protocol::prieto1996()).unwrap();
        assert_eq!(r.segments, 3);
        assert!((r.measures.p50 - 1.0).abs() < 1e-12);
        // The 5-Hz first-order low-pass attenuates 1 Hz by 1/(1+(1/5)²) in power
        // (bilinear: tan-warped, within 1%).
        let expected = 2.0 * (1.0 / (1.0 + 0.04));
        assert!(
            (r.measures.power - expected).abs() / expected < 0.01,
            "{}",
            r.measures.power
        );
    }

    #[test]
    fn short_and_bad_inputs() {
        let x = sine(2.0, 1.0, 100.0, 8.0);
        assert!(matches!(
            compute_measures(&x, 100.0, &Protocol::full_record()),
            Err(MeasureError::TooShort { .. })
        ));
        let x = sine(2.0, 1.0, 100.0, 15.0);
        assert!(matches!(
            compute_measures(&x, 100.0, &Protocol::prieto1996()),
            Err(MeasureError::TooShort { .. })
        ));
        // 15 s full-record works: SDF long region ends at 7.5 s.
        assert!(compute_measures(&x, 100.0, &Protocol::full_record()).is_ok());
        let mut y = sine(2.0, 1.0, 100.0, 30.0);
        y[100] = f64::NAN;
        assert_eq!(
            compute_measures(&y, 100.0, &Protocol::full_record()),
            Err(MeasureError::NonFinite { index: 100 })
        );
        let flat = vec![1.0; 3000];
        assert_eq!(
            compute_measures(&flat, 100.0, &Protocol::full_record()),
            Err(MeasureError::NoSway)
        );
        let bad = Protocol {
            segment_s: Some(5.0),
            ..Protocol::matched(60.0, None)
        };
        assert!(matches!(
            bad.validate(),
            Err(MeasureError::InvalidSetting {
                name: "segment_s",
                ..
            })
        ));
    }
}
