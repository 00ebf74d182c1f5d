//! Short gaps filled, long ones refused (with where they are): samples the
//! time column skips and cells that are blank or NaN, on request only
//! (`fill_gaps`), by linear interpolation of at most [`MAX_FILLED_GAP_S`].

use super::error::RecordingError;
use super::rate::Gap;

/// Longest gap interpolated, s: a tenth of a second is shorter than the
/// sway's own time scales (its power lies below 1–2 Hz), so a straight line
/// across it changes no measure; a longer one is refused.
pub const MAX_FILLED_GAP_S: f64 = 0.1;

/// The AP samples on the full grid: NaN where the time column skips
/// samples. Without `fill`, the first gap is an error that says where.
pub(super) fn on_grid(
    ap: Vec<f64>,
    gaps: &[Gap],
    step_s: f64,
    fill: bool,
) -> Result<Vec<f64>, RecordingError> {
    if gaps.is_empty() {
        return Ok(ap);
    }
    if !fill {
        let g = gaps[0];
        return Err(RecordingError::Gap {
            line: g.line,
            missing: g.missing,
            from_s: g.from_s,
            to_s: g.to_s,
            gap_s: g.missing as f64 * step_s,
            max_s: MAX_FILLED_GAP_S,
        });
    }
    let extra: usize = gaps.iter().map(|g| g.missing).sum();
    let mut out = Vec::with_capacity(ap.len() + extra);
    let mut next_gap = gaps.iter().peekable();
    for (i, v) in ap.into_iter().enumerate() {
        out.push(v);
        if let Some(g) = next_gap.next_if(|g| g.after_row == i) {
            out.extend(std::iter::repeat_n(f64::NAN, g.missing));
        }
    }
    Ok(out)
}

/// Interpolates every run of NaN of at most [`MAX_FILLED_GAP_S`]; `line_of`
/// gives the file line of a grid index (for the errors). Returns how many
/// runs and samples were filled, and the longest run, s.
pub(super) fn interpolate(
    x: &mut [f64],
    step_s: f64,
    line_of: impl Fn(usize) -> usize,
) -> Result<(usize, usize, f64), RecordingError> {
    let max_run = (MAX_FILLED_GAP_S / step_s + 1e-9).floor() as usize;
    let (mut runs, mut filled, mut longest) = (0, 0, 0usize);
    let mut i = 0;
    while i < x.len() {
        if !x[i].is_nan() {
            i += 1;
            continue;
        }
        let start = i;
        while i < x.len() && x[i].is_nan() {
            i += 1;
        }
        let len = i - start;
        if start == 0 || i == x.len() {
            return Err(RecordingError::GapAtEdge {
                line: line_of(start),
                edge: if start == 0 { "starts" } else { "ends" },
            });
        }
        if len > max_run {
            return Err(RecordingError::GapTooLong {
                line: line_of(start),
                missing: len,
                gap_s: len as f64 * step_s,
                max_s: MAX_FILLED_GAP_S,
            });
        }
        let (a, b) = (x[start - 1], x[i]);
        for (k, v) in x[start..i].iter_mut().enumerate() {
            *v = a + (b - a) * (k + 1) as f64 / (len + 1) as f64;
        }
        runs += 1;
        filled += len;
        longest = longest.max(len);
    }
    Ok((runs, filled, longest as f64 * step_s))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn short_runs_become_straight_lines_and_long_ones_are_refused() {
        let mut x = vec![0.0, 1.0, f64::NAN, f64::NAN, 4.0, 5.0];
        assert_eq!(interpolate(&mut x, 0.01, |i| i + 2).unwrap(), (1, 2, 0.02));
        assert_eq!(x, vec![0.0, 1.0, 2.0, 3.0, 4.0, 5.0]);
        let mut long = vec![1.0; 30];
        long[5..20].iter_mut().for_each(|v| *v = f64::NAN);
        assert!(matches!(
            interpolate(&mut long, 0.01, |i| i + 2),
            Err(RecordingError::GapTooLong {
                line: 7,
                missing: 15,
                ..
            })
        ));
        let mut edge = vec![f64::NAN, 1.0, 2.0];
        assert!(matches!(
            interpolate(&mut edge, 0.01, |i| i + 2),
            Err(RecordingError::GapAtEdge { edge: "starts", .. })
        ));
    }
}
