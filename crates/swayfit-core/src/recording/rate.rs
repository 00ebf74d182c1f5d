//! The file's sampling rate: from a regular time column, as given, or both
//! when they agree; and where the time column skips samples (gaps).

use super::error::RecordingError;
use super::units::TimeUnits;

/// Samples missing from a regular time column: the step before line `line`
/// spans `missing + 1` usual steps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Gap {
    /// Line of the first sample after the gap (from 1).
    pub line: usize,
    /// Index (from 0) of the sample before the gap among the rows read.
    pub after_row: usize,
    /// Time of the samples either side of it, s (file units).
    pub from_s: f64,
    pub to_s: f64,
    /// Samples missing.
    pub missing: usize,
}

/// The time column's grid: its mean step over the whole grid (gaps
/// included) and the gaps.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct TimeGrid {
    pub step_s: f64,
    pub gaps: Vec<Gap>,
}

/// The typical step: the median of the steps (robust to a few gaps).
pub(super) fn median_step(time: &[(usize, f64)]) -> f64 {
    let mut steps: Vec<f64> = time.windows(2).map(|w| w[1].1 - w[0].1).collect();
    let mid = steps.len() / 2;
    steps.select_nth_unstable_by(mid, f64::total_cmp);
    steps[mid]
}

/// The grid the time stamps imply: a step within 25 % of the typical one is
/// regular, one within 10 % of a whole multiple of it is a gap, anything
/// else is an irregular time column (an error).
pub(super) fn time_grid(time: &[(usize, f64)]) -> Result<Option<TimeGrid>, RecordingError> {
    if time.len() < 2 {
        return Ok(None);
    }
    let typical = median_step(time);
    let mut gaps = Vec::new();
    for (i, w) in time.windows(2).enumerate() {
        let s = w[1].1 - w[0].1;
        let r = s / typical;
        if (r - 1.0).abs() <= 0.25 {
            continue;
        }
        let whole = r.round();
        if whole >= 2.0 && (r - whole).abs() <= 0.1 {
            gaps.push(Gap {
                line: w[1].0,
                after_row: i,
                from_s: w[0].1,
                to_s: w[1].1,
                missing: whole as usize - 1,
            });
            continue;
        }
        return Err(RecordingError::IrregularTime {
            line: w[1].0,
            step_s: s,
            expected_s: typical,
        });
    }
    let span = time[time.len() - 1].1 - time[0].1;
    let steps = time.len() - 1 + gaps.iter().map(|g| g.missing).sum::<usize>();
    Ok(Some(TimeGrid {
        step_s: span / steps as f64,
        gaps,
    }))
}

/// Rates a quiet-stance recording is sampled at, Hz: a time column whose
/// steps in seconds give less is in milliseconds (or microseconds).
const PLAUSIBLE_RATE_HZ: (f64, f64) = (5.0, 20_000.0);

/// The time column's units as a factor to seconds: as stated, or inferred
/// from its steps (with a warning): steps of 10 are 0.1 Hz in seconds but
/// 100 Hz in milliseconds.
pub(super) fn time_scale(
    stated: Option<TimeUnits>,
    column: &str,
    time: &[(usize, f64)],
    warnings: &mut Vec<String>,
) -> Result<f64, RecordingError> {
    if let Some(u) = stated {
        return Ok(u.to_s());
    }
    let Some(grid) = time_grid(time)? else {
        return Ok(1.0);
    };
    let rate_s = 1.0 / grid.step_s;
    let (lo, hi) = PLAUSIBLE_RATE_HZ;
    if rate_s >= lo {
        return Ok(1.0);
    }
    for u in [TimeUnits::Ms, TimeUnits::Us] {
        let rate = rate_s / u.to_s();
        if (lo..=hi).contains(&rate) {
            warnings.push(format!(
                "time column '{column}' read as {u}: in seconds its steps would mean {rate_s} Hz; pass time_units if that is wrong"
            ));
            return Ok(u.to_s());
        }
    }
    Ok(1.0)
}

/// The source rate, Hz, and the time column's gaps: a given rate must agree
/// with the time column (1 %).
pub(super) fn source_rate(
    given_hz: Option<f64>,
    time: &[(usize, f64)],
) -> Result<(f64, Vec<Gap>), RecordingError> {
    let grid = time_grid(time)?;
    let from_time = grid.as_ref().map(|g| 1.0 / g.step_s);
    let gaps = grid.map(|g| g.gaps).unwrap_or_default();
    let rate = match (given_hz, from_time) {
        (Some(g), Some(t)) => {
            if (g - t).abs() > 0.01 * t {
                return Err(RecordingError::RateMismatch {
                    given_hz: g,
                    from_time_hz: t,
                });
            }
            g
        }
        (Some(g), None) => g,
        (None, Some(t)) => {
            // Printed times carry rounding: snap to a whole rate when within 0.1%.
            let r = t.round();
            if (t - r).abs() < 1e-3 * t { r } else { t }
        }
        (None, None) => return Err(RecordingError::RateUnknown),
    };
    Ok((rate, gaps))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stamps(times: &[f64]) -> Vec<(usize, f64)> {
        times.iter().enumerate().map(|(i, t)| (i + 2, *t)).collect()
    }

    #[test]
    fn dropped_samples_are_gaps_on_the_grid() {
        // 0.00 … 0.05, then 0.08: two samples missing before line 9.
        let t = stamps(&[0.0, 0.01, 0.02, 0.03, 0.04, 0.05, 0.08, 0.09, 0.10]);
        let g = time_grid(&t).unwrap().unwrap();
        assert!((g.step_s - 0.01).abs() < 1e-12, "{}", g.step_s);
        assert_eq!(g.gaps.len(), 1);
        assert_eq!(
            (g.gaps[0].line, g.gaps[0].missing, g.gaps[0].after_row),
            (8, 2, 5)
        );
        // 1.5 steps is neither a step nor a gap.
        let t = stamps(&[0.0, 0.01, 0.02, 0.035, 0.045, 0.055]);
        assert!(matches!(
            time_grid(&t),
            Err(RecordingError::IrregularTime { line: 5, .. })
        ));
    }
}
