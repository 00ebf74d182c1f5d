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
//!   where the protocol filters.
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

use super::spectrum::{SampledSpectrum, SpectrumError};
use super::stability::stability;
use super::transfer::{Complex, LinearLoop};
use crate::measures::{
    LineWeights, MeasureError, MeasureName, MeasureReport, Protocol, SdfLines, SegmentRule,
    SwayMeasures, lowpass_power_gain,
};
use crate::model::{Body, ControlParams, ModelError, SimConfig};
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

/// 4-point Gauss–Legendre abscissae and weights on [−1, 1].
const GAUSS_4: [(f64, f64); 4] = [
    (-0.861_136_311_594_052_6, 0.347_854_845_137_453_9),
    (-0.339_981_043_584_856_3, 0.652_145_154_862_546_1),
    (0.339_981_043_584_856_3, 0.652_145_154_862_546_1),
    (0.861_136_311_594_052_6, 0.347_854_845_137_453_9),
];

/// Panel edges on (0, nyquist): geometric below 0.05 Hz, where S changes on
/// the scale of f itself; 0.05 Hz to 1 Hz (with 4 nodes a panel this
/// resolves the SDF's lag kernels, period f_s/m ≥ 0.1 Hz for lags up to
/// 10 s); coarser above, where S is smooth and small. `breaks` become edges too, so a functional over
/// [a, b] with a, b among them is a whole number of panels.
fn panel_edges(nyquist_hz: f64, breaks: &[f64], res: Resolution) -> Vec<f64> {
    let refine = res.refine as f64;
    let mut edges = vec![0.0, 1e-4];
    let ratio = 1.5f64.powf(1.0 / refine);
    let mut f = 1e-4;
    while f * ratio < 0.05 {
        f *= ratio;
        edges.push(f);
    }
    for (from, to, step) in [(0.05, 1.0, 0.05), (1.0, 5.0, 0.2), (5.0, f64::MAX, 1.0)] {
        let step = step / refine;
        let mut k = 0.0;
        loop {
            let e = from + k * step;
            if e >= to.min(nyquist_hz) {
                break;
            }
            edges.push(e);
            k += 1.0;
        }
    }
    edges.push(nyquist_hz);
    edges.extend(breaks.iter().filter(|b| **b > 0.0 && **b < nyquist_hz));
    edges.sort_by(f64::total_cmp);
    edges.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
    edges
}

/// How finely the quadrature resolves S: the default, or finer for the
/// tests that check the default against it.
#[derive(Debug, Clone, Copy)]
struct Resolution {
    /// Panels per default panel.
    refine: usize,
    /// Alias terms a side in S (beyond the exact tail, spec §10).
    alias_terms: usize,
}

impl Default for Resolution {
    /// Within 1e-3 of a 4× finer rule with 6 alias terms (tested below).
    fn default() -> Self {
        Resolution {
            refine: 1,
            alias_terms: 0,
        }
    }
}

/// Edges every 1/(2T) up to the fine region's end (FINE_LINES + FINE_MARGIN)/T.
fn fine_edges(duration_s: f64, nyquist_hz: f64, res: Resolution) -> Vec<f64> {
    let per_line = 2 * res.refine;
    (1..=per_line * (FINE_LINES + FINE_MARGIN))
        .map(|k| k as f64 / (per_line as f64 * duration_s))
        .filter(|f| *f < nyquist_hz)
        .collect()
}

/// End of a segment's fine region, Hz.
fn fine_end_hz(duration_s: f64, nyquist_hz: f64) -> f64 {
    ((FINE_LINES + FINE_MARGIN) as f64 / duration_s).min(nyquist_hz)
}

/// A composite Gauss–Legendre rule: nodes, weights and each node's panel.
#[derive(Debug, Clone)]
struct Quadrature {
    freqs_hz: Vec<f64>,
    weights: Vec<f64>,
    panels: Vec<(f64, f64)>,
}

impl Quadrature {
    fn new(edges: &[f64]) -> Self {
        let mut q = Quadrature {
            freqs_hz: Vec::new(),
            weights: Vec::new(),
            panels: Vec::new(),
        };
        for w in edges.windows(2) {
            let (lo, hi) = (w[0], w[1]);
            let (mid, half) = ((lo + hi) / 2.0, (hi - lo) / 2.0);
            for (x, wt) in GAUSS_4 {
                q.freqs_hz.push(mid + half * x);
                q.weights.push(wt * half);
                q.panels.push((lo, hi));
            }
        }
        q
    }

    /// Weights of ∫_a^b kernel(f)·S(f) df over the nodes (zero outside [a, b]).
    fn weights_for(&self, a: f64, b: f64, kernel: impl Fn(f64) -> f64) -> Vec<f64> {
        let eps = 1e-9;
        self.freqs_hz
            .iter()
            .zip(&self.weights)
            .zip(&self.panels)
            .map(|((&f, &w), &(lo, hi))| {
                if lo >= a - eps && hi <= b + eps {
                    w * kernel(f)
                } else {
                    0.0
                }
            })
            .collect()
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn dot_squares(w: &[f64], s: &[f64]) -> f64 {
    w.iter().zip(s).map(|(w, s)| w * s * s).sum()
}

/// A spectral sum over the lines and the nodes (here of squares: Σ w S²).
#[derive(Debug, Clone, Default)]
struct SpectralSum {
    lines: Vec<f64>,
    nodes: Vec<f64>,
}

impl SpectralSum {
    fn value_of_squares(&self, lines: &[f64], nodes: &[f64]) -> f64 {
        dot_squares(&self.lines, lines) + dot_squares(&self.nodes, nodes)
    }
}

/// The Fourier lines k·Δf, k = 1..=count, of one segment length.
#[derive(Debug, Clone)]
struct LineSet {
    count: usize,
    spectrum: SampledSpectrum,
}

/// One segment length: n samples at f_s.
#[derive(Debug, Clone, Copy)]
struct Segment {
    samples: usize,
    rate_hz: f64,
}

impl Segment {
    fn duration_s(self) -> f64 {
        self.samples as f64 / self.rate_hz
    }
    fn df_hz(self) -> f64 {
        self.rate_hz / self.samples as f64
    }
    fn nyquist_hz(self) -> f64 {
        self.rate_hz / 2.0
    }
    fn csc2(self, f: f64) -> f64 {
        1.0 / (PI * f / self.rate_hz).sin().powi(2)
    }
    /// sin²(πfT), or its mean ½ where the panels do not resolve it.
    fn oscillation(self, f: f64, resolved: bool) -> f64 {
        if resolved {
            (PI * f * self.duration_s()).sin().powi(2)
        } else {
            0.5
        }
    }
    /// 1 − F_n(f): what the segment's mean removal leaves of the power at f.
    fn mean_removal_kernel(self, f: f64, resolved: bool) -> f64 {
        let n = self.samples as f64;
        1.0 - self.oscillation(f, resolved) * self.csc2(f) / (n * n)
    }
    /// K_k(f), the Fejér kernel of line k (∫₀^{f_s/2} K_k = 1).
    fn line_kernel(self, k: usize, f: f64, resolved: bool) -> f64 {
        let fk = k as f64 * self.df_hz();
        self.oscillation(f, resolved) * (self.csc2(fk - f) + self.csc2(fk + f))
            / (self.samples as f64 * self.rate_hz)
    }
}

/// The expected periodogram E[G_k] of lines k of one segment length (spec
/// §12): the Fejér kernel integrated exactly at anchor lines, the leakage
/// L_k = E[G_k] − g(f_k)S(f_k) interpolated in ln k between them (it varies
/// smoothly, as the slow sway's sidelobes do).
#[derive(Debug, Clone)]
struct ExpectedPeriodogram {
    /// The lines k (consecutive), and the filter gain at each.
    lines: std::ops::Range<usize>,
    gains: Vec<f64>,
    anchors: Vec<Anchor>,
}

#[derive(Debug, Clone)]
struct Anchor {
    k: usize,
    /// g_j w_j K_k(f_j) over the nodes.
    row: Vec<f64>,
    /// Σ_j w_j K_k(f_j): the kernel mass the nodes carry.
    mass: f64,
}

/// Anchor lines: every line up to FINE_LINES + 1, then 8 % apart, and the last.
fn anchor_lines(lines: std::ops::Range<usize>) -> Vec<usize> {
    let mut out = Vec::new();
    let mut k = lines.start;
    while k < lines.end {
        out.push(k);
        k = if k <= FINE_LINES {
            k + 1
        } else {
            (k + 1).max((k as f64 * 1.08).round() as usize)
        };
    }
    if let Some(last) = lines.end.checked_sub(1)
        && out.last() != Some(&last)
        && last >= lines.start
    {
        out.push(last);
    }
    out
}

impl ExpectedPeriodogram {
    fn new(
        q: &Quadrature,
        seg: Segment,
        lines: std::ops::Range<usize>,
        gain: impl Fn(f64) -> f64,
    ) -> Self {
        let fine_end = fine_end_hz(seg.duration_s(), seg.nyquist_hz());
        // The main lobe of a line above the fine region is S(f_k)'s own.
        let lobe_hz = 5.0 / seg.duration_s();
        // Leakage from far above a line (where S is orders of magnitude
        // smaller and the kernel falls as 1/Δf²) is left out: a row ends at
        // 3 f_k + 1 Hz.
        let reach = |fk: f64| q.freqs_hz.partition_point(|f| *f <= 3.0 * fk + 1.0);
        let anchors = anchor_lines(lines.clone())
            .into_iter()
            .map(|k| {
                let fk = k as f64 * seg.df_hz();
                let mut mass = 0.0;
                let row = q.freqs_hz[..reach(fk)]
                    .iter()
                    .zip(&q.weights)
                    .zip(&q.panels)
                    .map(|((&f, &w), &(_, hi))| {
                        let resolved = hi <= fine_end + 1e-9;
                        if !resolved && (f - fk).abs() < lobe_hz {
                            return 0.0;
                        }
                        let kw = w * seg.line_kernel(k, f, resolved);
                        mass += kw;
                        kw * gain(f)
                    })
                    .collect();
                Anchor { k, row, mass }
            })
            .collect();
        ExpectedPeriodogram {
            gains: lines
                .clone()
                .map(|k| gain(k as f64 * seg.df_hz()))
                .collect(),
            lines,
            anchors,
        }
    }

    /// E[G_k] for the plan's lines, from S at the line set (index k − 1) and at the nodes.
    fn values(&self, line_s: &[f64], nodes: &[f64]) -> Vec<f64> {
        let own = |k: usize| self.gains[k - self.lines.start] * line_s[k - 1];
        let leak: Vec<(f64, f64)> = self
            .anchors
            .iter()
            .map(|a| ((a.k as f64).ln(), dot(&a.row, nodes) - a.mass * own(a.k)))
            .collect();
        let mut out = Vec::with_capacity(self.lines.len());
        let mut seg = 0;
        for k in self.lines.clone() {
            let x = (k as f64).ln();
            while seg + 2 < leak.len() && leak[seg + 1].0 < x {
                seg += 1;
            }
            let l = match (leak.get(seg), leak.get(seg + 1)) {
                (Some(a), Some(b)) if b.0 > a.0 => a.1 + (b.1 - a.1) * ((x - a.0) / (b.0 - a.0)),
                (Some(a), _) => a.1,
                _ => 0.0,
            };
            // A leakage estimate can undershoot on a steep flank; power is never negative.
            out.push((own(k) + l).max(0.0));
        }
        out
    }
}

/// The time-domain and SDF measures of one segment length (spec §12).
#[derive(Debug, Clone)]
struct TimeDomainPlan {
    line_set: usize,
    samples: usize,
    /// Mean-removed variance E[V].
    variance: Vec<f64>,
    /// Σ (g S Δf)² over the lines: the variance of V (as squares).
    variance_sq: SpectralSum,
    /// σ_Δ² of the increments.
    increments: Vec<f64>,
    /// λ2 = ∫ f² S df below [`MAXD_CROSSING_BAND_HZ`], for Rice's rate.
    crossing: Vec<f64>,
    /// Intercept and slope of the short and long SDF lines.
    sdf: [Vec<f64>; 4],
    /// g·w over the nodes: E[D(m)] for any lag (the report's SDF curve).
    spectral_mass: Vec<f64>,
}

/// The frequency measures of one segment length and band (spec §12).
#[derive(Debug, Clone)]
struct FrequencyPlan {
    line_set: usize,
    df_hz: f64,
    /// E[G_k] of the exact in-band lines.
    periodogram: ExpectedPeriodogram,
    /// (node index, frequency Hz, spectral mass g·w) of the quadrature nodes
    /// above the exact lines, in frequency order.
    nodes: Vec<(usize, f64, f64)>,
    /// Segment spectra averaged before the measures (prieto1996).
    averaged: usize,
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
        };
        let fseg = Segment {
            samples: f_len,
            rate_hz,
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
        Ok((0..=max_lag)
            .map(|m| {
                weighted
                    .iter()
                    .map(|(omega, ws)| ws * 2.0 * (1.0 - (omega * m as f64).cos()))
                    .sum()
            })
            .collect())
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

/// Where the time-domain plan's pieces lie.
struct TimeDomainLayout {
    line_set: usize,
    lines: usize,
    split_hz: f64,
    segment: Segment,
    max_lag: usize,
    short_s: (f64, f64),
    long_s: (f64, f64),
}

impl TimeDomainPlan {
    fn new(q: &Quadrature, at: TimeDomainLayout, gain: impl Fn(f64) -> f64 + Copy) -> Self {
        let seg = at.segment;
        let (df, nyquist) = (seg.df_hz(), seg.nyquist_hz());
        let line_f = |k: usize| (k + 1) as f64 * df;
        let fine_end = fine_end_hz(seg.duration_s(), nyquist);
        let variance = q
            .freqs_hz
            .iter()
            .zip(&q.weights)
            .zip(&q.panels)
            .map(|((&f, &w), &(_, hi))| {
                w * gain(f) * seg.mean_removal_kernel(f, hi <= fine_end + 1e-9)
            })
            .collect();
        let variance_sq = SpectralSum {
            lines: (0..at.lines)
                .map(|k| (gain(line_f(k)) * df).powi(2))
                .collect(),
            nodes: q.weights_for(at.split_hz, nyquist, |f| gain(f).powi(2) * df),
        };
        let band = MAXD_CROSSING_BAND_HZ.min(nyquist);
        let crossing = q.weights_for(0.0, band, |f| {
            gain(f) * f * f * seg.mean_removal_kernel(f, false).max(0.0)
        });
        let increment_kernel = |f: f64| 4.0 * (PI * f / seg.rate_hz).sin().powi(2);
        let increments = q.weights_for(0.0, nyquist, |f| gain(f) * increment_kernel(f));
        TimeDomainPlan {
            line_set: at.line_set,
            samples: seg.samples,
            variance,
            variance_sq,
            increments,
            crossing,
            sdf: sdf_kernels(q, &at, gain),
            spectral_mass: q.weights_for(0.0, nyquist, gain),
        }
    }

    fn measures(&self, lines: &[f64], nodes: &[f64], rate_hz: f64, m: &mut SwayMeasures) {
        let n = self.samples as f64;
        let v = dot(&self.variance, nodes);
        let var_v = self.variance_sq.value_of_squares(lines, nodes);
        let sigma_inc = dot(&self.increments, nodes).max(0.0).sqrt();
        let gaussian_abs = (2.0 / PI).sqrt();
        m.md = gaussian_abs * v.sqrt();
        m.rms = second_order_mean(|[x]| x.max(0.0).sqrt(), [v], [[var_v]]);
        m.mv = (n - 1.0) / n * rate_hz * gaussian_abs * sigma_inc;
        m.rmsv = rate_hz * sigma_inc;
        // MFREQ = MV / (4√2 MD) per segment: MD ∝ √V carries the noise.
        let inv_sqrt_v = second_order_mean(|[x]| 1.0 / x.sqrt(), [v], [[var_v]]);
        m.mfreq = m.mv / (4.0 * std::f64::consts::SQRT_2 * gaussian_abs) * inv_sqrt_v;
        let lambda2 = dot(&self.crossing, nodes);
        m.maxd = expected_abs_maximum(v.sqrt(), (lambda2 / v).sqrt(), n / rate_hz);
        let [a1, b1, a2, b2] = self.sdf.each_ref().map(|w| dot(w, nodes));
        let l = SdfLines::from_lines((a1, b1), (a2, b2));
        m.ds = l.ds;
        m.dl = l.dl;
        m.tc = l.tc;
        m.xc = l.xc;
    }
}

/// Weights over the nodes of the SDF lines' intercepts and slopes:
/// E[D(m)] = ∫ S(f)·2(1 − cos 2πfm/f_s) df and each line is linear in D.
fn sdf_kernels(
    q: &Quadrature,
    at: &TimeDomainLayout,
    gain: impl Fn(f64) -> f64 + Copy,
) -> [Vec<f64>; 4] {
    let rate_hz = at.segment.rate_hz;
    let short = LineWeights::new(at.max_lag + 1, rate_hz, at.short_s.0, at.short_s.1);
    let long = LineWeights::new(at.max_lag + 1, rate_hz, at.long_s.0, at.long_s.1);
    // Σ_m c_m·2(1 − cos mω) for each weight vector, by rotating e^{imω}.
    let kernel = |w: &LineWeights, f: f64| -> (f64, f64) {
        let omega = 2.0 * PI * f / rate_hz;
        let step = Complex::from_polar(1.0, omega);
        let mut z = Complex::from_polar(1.0, omega * w.first_lag as f64);
        let (mut ki, mut ks) = (0.0, 0.0);
        for (ci, cs) in w.intercept.iter().zip(&w.slope) {
            let d = 2.0 * (1.0 - z.re);
            ki += ci * d;
            ks += cs * d;
            z *= step;
        }
        (ki, ks)
    };
    let mut out: [Vec<f64>; 4] = Default::default();
    let all = q.weights_for(0.0, at.segment.nyquist_hz(), gain);
    for (f, w) in q.freqs_hz.iter().zip(all) {
        let (a1, b1) = kernel(&short, *f);
        let (a2, b2) = kernel(&long, *f);
        for (o, k) in out.iter_mut().zip([a1, b1, a2, b2]) {
            o.push(w * k);
        }
    }
    out
}

impl FrequencyPlan {
    fn measures(&self, lines: &[f64], nodes: &[f64], m: &mut SwayMeasures) {
        // In-band spectral masses in frequency order: exact lines, then nodes,
        // with their squares (the lines' variance: independent exponentials).
        let expected = self.periodogram.values(lines, nodes);
        let masses: Vec<(f64, f64, f64)> = self
            .periodogram
            .lines
            .clone()
            .zip(&expected)
            .map(|(k, g)| {
                let mass = g * self.df_hz;
                (k as f64 * self.df_hz, mass, mass * mass)
            })
            .chain(self.nodes.iter().map(|&(j, f, w)| {
                // Lines spaced Δf in a node's share w: Σ (S Δf)² ≈ w S² Δf.
                (f, w * nodes[j], w * nodes[j] * nodes[j] * self.df_hz)
            }))
            .collect();
        let mut mu = [0.0; 3];
        let mut cov = [[0.0; 3]; 3];
        for &(f, mass, mass_sq) in &masses {
            let pow = [1.0, f, f * f];
            for i in 0..3 {
                mu[i] += pow[i] * mass;
                for j in 0..3 {
                    cov[i][j] += pow[i] * pow[j] * mass_sq / self.averaged as f64;
                }
            }
        }
        m.power = mu[0];
        m.cfreq = second_order_mean(|[m0, _, m2]| (m2 / m0).sqrt(), mu, cov);
        m.freqd = second_order_mean(
            |[m0, m1, m2]| (1.0 - m1 * m1 / (m0 * m2)).max(0.0).sqrt(),
            mu,
            cov,
        );
        m.p50 = self.quantile(&masses, 0.50);
        m.p95 = self.quantile(&masses, 0.95);
    }

    /// E[P_q], the q-power frequency of noisy segment spectra. The measure
    /// takes the first line where the cumulative power C reaches q of the
    /// total C + R, so P(P_q ≤ f_i) = P((1 − q)·C_i ≥ q·R_i), the lines being
    /// independent exponentials (Gamma where spectra are averaged; checked
    /// on simulated 60-s segments: correlations ≤ 0.1, CV 1). For a crossing
    /// among the first lines this is a saddlepoint approximation over those
    /// lines; further up C_i and R_i are each one Gamma with their mean and
    /// variance, and the ratio of two Gammas makes the probability a
    /// regularised incomplete beta. The quantile of the expected spectrum would miss how far a short
    /// segment's few noisy low lines push the measure up (−30 % on 60 s).
    fn quantile(&self, masses: &[(f64, f64, f64)], q: f64) -> f64 {
        let averaged = self.averaged as f64;
        let total: f64 = masses.iter().map(|m| m.1).sum();
        let total_var: f64 = masses.iter().map(|m| m.2).sum::<f64>() / averaged;
        let below = |cum: f64, cum_var: f64| -> f64 {
            let (rest, rest_var) = (total - cum, total_var - cum_var);
            if rest <= 0.0 || rest_var <= 0.0 {
                return 1.0;
            }
            if cum <= 0.0 || cum_var <= 0.0 {
                return 0.0;
            }
            // Far in either tail (over 8 SD of (1 − q)C − qR) the answer is
            // 0 or 1 to double precision: skip the incomplete beta.
            let sd = ((1.0 - q).powi(2) * cum_var + q * q * rest_var).sqrt();
            let z = ((1.0 - q) * cum - q * rest) / sd;
            if z < -8.0 {
                return 0.0;
            }
            if z > 8.0 {
                return 1.0;
            }
            let (shape_c, scale_c) = (cum * cum / cum_var, cum_var / cum);
            let (shape_r, scale_r) = (rest * rest / rest_var, rest_var / rest);
            let t = q / (1.0 - q) * scale_r / scale_c;
            let x = t / (1.0 + t);
            statrs::function::beta::checked_beta_reg(shape_c, shape_r, x)
                .map_or(if cum >= q * total { 1.0 } else { 0.0 }, |i| 1.0 - i)
        };
        let exact = masses.len().min(SADDLEPOINT_LINES);
        let tail = (
            masses[exact..].iter().map(|m| m.1).sum::<f64>(),
            masses[exact..].iter().map(|m| m.2).sum::<f64>() / averaged,
        );
        // P(P_q ≤ f) at anchor entries (all low ones, then 4 % apart in
        // frequency), shared evenly by the entries in between; it only grows.
        let (mut cum, mut cum_var) = (0.0, 0.0);
        let (mut expected, mut prev_index, mut prev_p) = (0.0, 0usize, 0.0f64);
        let mut last_f = 0.0;
        for (i, &(f, mass, mass_sq)) in masses.iter().enumerate() {
            cum += mass;
            cum_var += mass_sq / averaged;
            let last = i + 1 == masses.len();
            if !(i < 30 || f >= 1.04 * last_f || last) {
                continue;
            }
            let p = if last {
                1.0
            } else {
                let gamma = below(cum, cum_var);
                // The saddlepoint refines it where a short segment's first
                // lines decide and the probability is not ~0 or ~1.
                let refine = i < SADDLEPOINT_LINES && gamma > 1e-6 && gamma < 1.0 - 1e-6;
                if refine {
                    saddlepoint_below(&masses[..exact], tail, averaged, i, q)
                } else {
                    gamma
                }
                .max(prev_p)
            };
            let first = if expected == 0.0 && prev_p == 0.0 && prev_index == 0 {
                0
            } else {
                prev_index + 1
            };
            let span = (i + 1 - first) as f64;
            let share = (p - prev_p) / span;
            expected += masses[first..=i].iter().map(|m| m.0).sum::<f64>() * share;
            (prev_index, prev_p, last_f) = (i, p, f);
            if p > 1.0 - 1e-9 {
                break;
            }
        }
        expected
    }
}

/// Entries (lines) whose own distribution enters P(P_q ≤ f_i) for a crossing
/// at one of them: the first lines of a short segment carry most of its
/// power, and a Gamma with their mean and variance has too little mass near
/// zero (it put E[P50] of a 60-s segment 12–23 % high).
const SADDLEPOINT_LINES: usize = 16;

/// P((1 − q)·C_i ≥ q·R_i) with the first [`SADDLEPOINT_LINES`] lines each
/// Gamma(ν, mean/ν) (ν spectra averaged) and the rest one moment-matched
/// Gamma, by the Lugannani–Rice saddlepoint formula on Y = (1 − q)C − qR.
fn saddlepoint_below(
    first: &[(f64, f64, f64)],
    (rest, rest_var): (f64, f64),
    averaged: f64,
    i: usize,
    q: f64,
) -> f64 {
    // Terms (shape k, scale b) of Y's cumulant generating function
    // K(s) = −Σ k ln(1 − b s).
    let mut terms: Vec<(f64, f64)> = first
        .iter()
        .enumerate()
        .filter(|(_, m)| m.1 > 0.0)
        .map(|(j, m)| {
            let c = if j <= i { 1.0 - q } else { -q };
            (averaged, c * m.1 / averaged)
        })
        .collect();
    if rest > 0.0 && rest_var > 0.0 {
        terms.push((rest * rest / rest_var, -q * rest_var / rest));
    }
    let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
    for &(_, b) in &terms {
        if b > 0.0 {
            hi = hi.min(1.0 / b);
        } else if b < 0.0 {
            lo = lo.max(1.0 / b);
        }
    }
    if hi.is_infinite() {
        return 0.0; // no line on the cumulative side
    }
    if lo.is_infinite() {
        return 1.0;
    }
    let derivatives = |s: f64| {
        terms.iter().fold((0.0, 0.0), |(d1, d2), (k, b)| {
            let r = 1.0 / (1.0 - b * s);
            (d1 + k * b * r, d2 + k * b * b * r * r)
        })
    };
    // K' rises on (lo, hi) from −∞ to +∞: Newton for K'(ŝ) = 0, kept
    // inside a bracket that bisection narrows when a step leaves it.
    let (mut a, mut z) = (lo, hi);
    let mut sh = 0.0;
    for _ in 0..100 {
        let (d1, d2) = derivatives(sh);
        if d1 > 0.0 {
            z = sh;
        } else {
            a = sh;
        }
        let newton = sh - d1 / d2;
        let next = if newton > a && newton < z {
            newton
        } else {
            0.5 * (a + z)
        };
        if (next - sh).abs() <= 1e-12 * (1.0 + sh.abs()) {
            sh = next;
            break;
        }
        sh = next;
    }
    let k0: f64 = terms.iter().map(|(k, b)| -k * (1.0 - b * sh).ln()).sum();
    let k2: f64 = terms
        .iter()
        .map(|(k, b)| k * b * b / (1.0 - b * sh).powi(2))
        .sum();
    let normal_cdf = |x: f64| 0.5 * statrs::function::erf::erfc(-x / std::f64::consts::SQRT_2);
    let w = sh.signum() * (-2.0 * k0).max(0.0).sqrt();
    let u = sh * k2.sqrt();
    if w.abs() < 1e-6 || u.abs() < 1e-12 {
        // At the mean: ½ less the skewness term.
        let (c2, c3) = terms.iter().fold((0.0, 0.0), |(c2, c3), (k, b)| {
            (c2 + k * b * b, c3 + 2.0 * k * b * b * b)
        });
        return (0.5 - c3 / (6.0 * (2.0 * PI).sqrt() * f64::powf(c2, 1.5))).clamp(0.0, 1.0);
    }
    let density = (-0.5 * w * w).exp() / (2.0 * PI).sqrt();
    (1.0 - normal_cdf(w) + density * (1.0 / u - 1.0 / w)).clamp(0.0, 1.0)
}

/// E[g(X)] ≈ g(µ) + ½ Σ ∂²g/∂x_i∂x_j C_ij for a random vector with mean µ and
/// covariance C: the second-order bias a nonlinear measure of a noisy
/// segment has (the Hessian by central differences).
fn second_order_mean<const N: usize>(
    g: impl Fn([f64; N]) -> f64,
    mean: [f64; N],
    cov: [[f64; N]; N],
) -> f64 {
    let g0 = g(mean);
    let h: [f64; N] = mean.map(|m| 1e-3 * m.abs().max(1e-300));
    let at = |di: usize, si: f64, dj: usize, sj: f64| {
        let mut x = mean;
        x[di] += si * h[di];
        x[dj] += sj * h[dj];
        g(x)
    };
    let mut correction = 0.0;
    for i in 0..N {
        for j in 0..N {
            let d2 = if i == j {
                (at(i, 1.0, i, 0.0) - 2.0 * g0 + at(i, -1.0, i, 0.0)) / (h[i] * h[i])
            } else {
                (at(i, 1.0, j, 1.0) - at(i, 1.0, j, -1.0) - at(i, -1.0, j, 1.0)
                    + at(i, -1.0, j, -1.0))
                    / (4.0 * h[i] * h[j])
            };
            correction += 0.5 * d2 * cov[i][j];
        }
    }
    g0 + correction
}

/// E[max |x|] over `duration_s` of a zero-mean Gaussian process with SD
/// `sigma` and zero up-crossing rate `rate_hz`: P(max < u) ≈
/// P(|x₀| < u)·exp(−2 ν T e^{−u²/2σ²}) (Rice's formula with Poisson
/// crossings of ±u), integrated over u.
fn expected_abs_maximum(sigma: f64, rate_hz: f64, duration_s: f64) -> f64 {
    if sigma.is_nan() || sigma <= 0.0 {
        return 0.0;
    }
    let crossings = 2.0 * rate_hz * duration_s;
    // Midpoint rule on [0, 9σ]: the integrand is smooth and ~0 beyond.
    let steps = 180;
    let du = 9.0 / steps as f64;
    let sum: f64 = (0..steps)
        .map(|i| {
            let u = (i as f64 + 0.5) * du;
            let inside = statrs::function::erf::erf(u / std::f64::consts::SQRT_2);
            1.0 - inside * (-crossings * (-u * u / 2.0).exp()).exp()
        })
        .sum();
    sigma * sum * du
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

    #[test]
    fn the_default_rule_matches_a_four_times_finer_one() {
        let fine = Resolution {
            refine: 4,
            alias_terms: 6,
        };
        let (cfg, body) = (SimConfig::default(), Body::default());
        for protocol in [
            Protocol::full_record(),
            Protocol::prieto1996(),
            Protocol::matched(60.0, None),
            Protocol::matched(30.0, Some(5.0)),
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
