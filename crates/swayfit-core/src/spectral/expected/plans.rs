//! What the engine prepares per protocol: the time-domain plan (variance,
//! increments, SDF) and the frequency plan (the in-band lines).

use super::*;

/// The time-domain and SDF measures of one segment length (spec §12).
#[derive(Debug, Clone)]
pub(super) struct TimeDomainPlan {
    pub(super) line_set: usize,
    pub(super) samples: usize,
    /// Mean-removed variance E[V].
    pub(super) variance: Vec<f64>,
    /// Σ (g S Δf)² over the lines: the variance of V (as squares).
    pub(super) variance_sq: SpectralSum,
    /// σ_Δ² of the increments.
    pub(super) increments: Vec<f64>,
    /// λ2 = ∫ f² S df below [`MAXD_CROSSING_BAND_HZ`], for Rice's rate.
    pub(super) crossing: Vec<f64>,
    /// Intercept and slope of the short and long SDF lines.
    pub(super) sdf: [Vec<f64>; 4],
    /// g·w over the nodes: E[D(m)] for any lag (the report's SDF curve).
    pub(super) spectral_mass: Vec<f64>,
    /// The segment and, per node, the removed line's share (zero where only
    /// the mean is removed), for the SDF at any lag.
    pub(super) segment: Segment,
    pub(super) ramps: Vec<RampAt>,
}

/// The frequency measures of one segment length and band (spec §12).
#[derive(Debug, Clone)]
pub(super) struct FrequencyPlan {
    pub(super) line_set: usize,
    pub(super) df_hz: f64,
    /// E[G_k] of the exact in-band lines.
    pub(super) periodogram: ExpectedPeriodogram,
    /// (node index, frequency Hz, spectral mass g·w) of the quadrature nodes
    /// above the exact lines, in frequency order.
    pub(super) nodes: Vec<(usize, f64, f64)>,
    /// Segment spectra averaged before the measures (prieto1996).
    pub(super) averaged: usize,
}

/// Where the time-domain plan's pieces lie.
pub(super) struct TimeDomainLayout {
    pub(super) line_set: usize,
    pub(super) lines: usize,
    pub(super) split_hz: f64,
    pub(super) segment: Segment,
    pub(super) max_lag: usize,
    pub(super) short_s: (f64, f64),
    pub(super) long_s: (f64, f64),
}

impl TimeDomainPlan {
    pub(super) fn new(
        q: &Quadrature,
        at: TimeDomainLayout,
        gain: impl Fn(f64) -> f64 + Copy,
    ) -> Self {
        let seg = at.segment;
        let (df, nyquist) = (seg.df_hz(), seg.nyquist_hz());
        let line_f = |k: usize| (k + 1) as f64 * df;
        let fine_end = fine_end_hz(seg.duration_s(), nyquist);
        let variance = q
            .freqs_hz
            .iter()
            .zip(&q.weights)
            .zip(&q.panels)
            .map(|((&f, &w), &(_, hi))| w * gain(f) * seg.removal_kernel(f, hi <= fine_end + 1e-9))
            .collect();
        // A removed line takes its share of the lowest lines' power
        // (Segment::line_mass), and so of V's scatter.
        let variance_sq = SpectralSum {
            lines: (0..at.lines)
                .map(|k| (gain(line_f(k)) * df * seg.line_mass(k + 1)).powi(2))
                .collect(),
            nodes: q.weights_for(at.split_hz, nyquist, |f| gain(f).powi(2) * df),
        };
        let band = MAXD_CROSSING_BAND_HZ.min(nyquist);
        let crossing = q.weights_for(0.0, band, |f| {
            gain(f) * f * f * seg.removal_kernel(f, false).max(0.0)
        });
        let ramps: Vec<RampAt> = q
            .freqs_hz
            .iter()
            .zip(&q.panels)
            .map(|(&f, &(_, hi))| seg.ramp_at(f, hi <= fine_end + 1e-9))
            .collect();
        // The increments' variance is the SDF at one lag (the removed line's
        // slope included).
        let increments = q
            .freqs_hz
            .iter()
            .zip(q.weights_for(0.0, nyquist, gain))
            .zip(&ramps)
            .map(|((&f, w), ramp)| {
                let half = (PI * f / seg.rate_hz).sin_cos();
                w * seg.sdf_kernel(1, half, *ramp)
            })
            .collect();
        TimeDomainPlan {
            line_set: at.line_set,
            samples: seg.samples,
            variance,
            variance_sq,
            increments,
            crossing,
            sdf: sdf_kernels(q, &at, &ramps, gain),
            spectral_mass: q.weights_for(0.0, nyquist, gain),
            segment: seg,
            ramps,
        }
    }

    pub(super) fn measures(
        &self,
        lines: &[f64],
        nodes: &[f64],
        rate_hz: f64,
        m: &mut SwayMeasures,
    ) {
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
/// E[D(m)] = ∫ S(f)·k_m(f) df with k_m the lag's kernel
/// ([`Segment::sdf_kernel`]), and each line is linear in D.
pub(super) fn sdf_kernels(
    q: &Quadrature,
    at: &TimeDomainLayout,
    ramps: &[RampAt],
    gain: impl Fn(f64) -> f64 + Copy,
) -> [Vec<f64>; 4] {
    let seg = at.segment;
    let rate_hz = seg.rate_hz;
    let short = LineWeights::new(at.max_lag + 1, rate_hz, at.short_s.0, at.short_s.1);
    let long = LineWeights::new(at.max_lag + 1, rate_hz, at.long_s.0, at.long_s.1);
    // Σ_m c_m·k_m(f) for each weight vector, e^{imθ/2} carried by rotation.
    let kernel = |w: &LineWeights, f: f64, ramp: RampAt| -> (f64, f64) {
        let half_theta = PI * f / rate_hz;
        let step = Complex::from_polar(1.0, half_theta);
        let mut z = Complex::from_polar(1.0, half_theta * w.first_lag as f64);
        let (mut ki, mut ks) = (0.0, 0.0);
        for (m, (ci, cs)) in (w.first_lag..).zip(w.intercept.iter().zip(&w.slope)) {
            let d = seg.sdf_kernel(m, (z.im, z.re), ramp);
            ki += ci * d;
            ks += cs * d;
            z *= step;
        }
        (ki, ks)
    };
    let mut out: [Vec<f64>; 4] = Default::default();
    let all = q.weights_for(0.0, seg.nyquist_hz(), gain);
    for ((f, w), ramp) in q.freqs_hz.iter().zip(all).zip(ramps) {
        let (a1, b1) = kernel(&short, *f, *ramp);
        let (a2, b2) = kernel(&long, *f, *ramp);
        for (o, k) in out.iter_mut().zip([a1, b1, a2, b2]) {
            o.push(w * k);
        }
    }
    out
}

impl FrequencyPlan {
    pub(super) fn measures(&self, lines: &[f64], nodes: &[f64], m: &mut SwayMeasures) {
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
    pub(super) fn quantile(&self, masses: &[(f64, f64, f64)], q: f64) -> f64 {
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
