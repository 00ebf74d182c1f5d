//! The expected periodogram of a segment: S against its Fejér kernel.

use super::*;

/// The expected periodogram E[G_k] of lines k of one segment length (spec
/// §12): the Fejér kernel (with the line's share where the segment's line is
/// removed) integrated exactly at anchor lines, the leakage
/// L_k = E[G_k] − g(f_k)S(f_k) interpolated in ln k between them (it varies
/// smoothly, as the slow sway's sidelobes do). The lobe a row leaves out
/// carries ∫K_k less what the row holds.
#[derive(Debug, Clone)]
pub(super) struct ExpectedPeriodogram {
    /// The lines k (consecutive), and the filter gain at each.
    pub(super) lines: std::ops::Range<usize>,
    pub(super) gains: Vec<f64>,
    pub(super) anchors: Vec<Anchor>,
}

#[derive(Debug, Clone)]
pub(super) struct Anchor {
    pub(super) k: usize,
    /// g_j w_j K_k(f_j) over the nodes.
    pub(super) row: Vec<f64>,
    /// Σ_j w_j K_k(f_j): the kernel mass the nodes carry.
    pub(super) mass: f64,
    /// ∫ K_k: 1, or less where the segment's line is removed.
    pub(super) line_mass: f64,
}

/// Anchor lines: every line up to FINE_LINES + 1, then 8 % apart, and the last.
pub(super) fn anchor_lines(lines: std::ops::Range<usize>) -> Vec<usize> {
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
    pub(super) fn new(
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
                Anchor {
                    k,
                    row,
                    mass,
                    line_mass: seg.line_mass(k),
                }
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
    pub(super) fn values(&self, line_s: &[f64], nodes: &[f64]) -> Vec<f64> {
        let own = |k: usize| self.gains[k - self.lines.start] * line_s[k - 1];
        let leak: Vec<(f64, f64)> = self
            .anchors
            .iter()
            .map(|a| {
                let kept = dot(&a.row, nodes) - (a.mass + 1.0 - a.line_mass) * own(a.k);
                ((a.k as f64).ln(), kept)
            })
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
