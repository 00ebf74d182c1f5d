//! A window of the record and the trials one file holds: labs drop the
//! first seconds (settling), keep a window, or record several trials in
//! one file with a column of trial labels or a trigger channel. Both are
//! found on the file's rows before any other stage (docs/recordings.md).
//!
//! - window: `start_s ≤ t − t₀ < end_s`, t₀ the first sample;
//! - labels (`split_on`): each run of one label is a trial; rows with a
//!   blank label lie between trials;
//! - trigger (`split_on` with `split_threshold`): each rising crossing
//!   starts a trial; it ends where the channel falls again if it stayed up
//!   at least [`MIN_SEGMENT_S`] (a gate), else at the next rising crossing
//!   (a start pulse) or the window's end;
//! - baseline (`split_baseline_s`): a forces-and-moments file's channels
//!   less their mean over that many seconds before each trial (the plate
//!   unloaded between trials, its offsets drifting).

use super::error::RecordingError;
use crate::measures::MIN_SEGMENT_S;
use serde::{Deserialize, Serialize};
use std::ops::Range;

/// Longest baseline before a trial, s.
pub const MAX_BASELINE_S: f64 = 60.0;

/// How to cut one file: a window, and the trials in it.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Segmenting {
    /// Start of the window kept, s from the first sample.
    pub start_s: Option<f64>,
    /// End of the window kept, s from the first sample.
    pub end_s: Option<f64>,
    /// The column that splits the file into trials: labels, or a trigger
    /// with `split_threshold`.
    pub split_on: Option<String>,
    /// A trigger channel's level: each rising crossing starts a trial.
    pub split_threshold: Option<f64>,
    /// Seconds before each trial whose mean is taken off a
    /// forces-and-moments file's channels.
    pub baseline_s: Option<f64>,
}

impl Segmenting {
    /// Nothing asked: the whole file is one trial.
    pub fn is_whole_file(&self) -> bool {
        *self == Segmenting::default()
    }

    /// Values a caller can get wrong, refused before any row is read.
    pub(super) fn check(&self) -> Result<(), RecordingError> {
        let bad = |option: &'static str, value: f64, valid: String| {
            Err(RecordingError::InvalidSegmenting {
                option,
                value: value.to_string(),
                valid,
            })
        };
        if let Some(s) = self.start_s
            && !(s.is_finite() && s >= 0.0)
        {
            return bad("start_s", s, "a number of seconds ≥ 0".into());
        }
        if let Some(e) = self.end_s {
            let start = self.start_s.unwrap_or(0.0);
            if !(e.is_finite() && e > start) {
                return bad(
                    "end_s",
                    e,
                    format!("a number of seconds > start_s ({start})"),
                );
            }
        }
        if let Some(t) = self.split_threshold {
            if !t.is_finite() {
                return bad("split_threshold", t, "a finite level".into());
            }
            if self.split_on.is_none() {
                return Err(RecordingError::InvalidSegmenting {
                    option: "split_threshold",
                    value: t.to_string(),
                    valid: "given with split_on, the trigger column".into(),
                });
            }
        }
        if let Some(b) = self.baseline_s {
            if !(b.is_finite() && b > 0.0 && b <= MAX_BASELINE_S) {
                return bad(
                    "split_baseline_s",
                    b,
                    format!("0 < seconds ≤ {MAX_BASELINE_S}"),
                );
            }
            if self.split_on.is_none() {
                return Err(RecordingError::InvalidSegmenting {
                    option: "split_baseline_s",
                    value: b.to_string(),
                    valid: "given with split_on: the baseline lies before each trial".into(),
                });
            }
        }
        Ok(())
    }
}

/// Which part of the file a recording is, as answers say it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(example = json!({"index": 2, "of": 3, "label": "EC", "start_s": 65.0, "end_s": 125.0})))]
pub struct Piece {
    /// Its number among the file's trials, from 1 (its name is `file#index`).
    pub index: usize,
    /// How many trials the file gave.
    pub of: usize,
    /// The label that marked it (a label column's value), if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub label: Option<String>,
    /// Where it lies in the file, s from the first sample.
    pub start_s: f64,
    pub end_s: f64,
}

/// One trial's rows, its label and its baseline rows.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct PieceRows {
    pub rows: Range<usize>,
    pub label: Option<String>,
    pub baseline: Option<Range<usize>>,
}

/// The rows inside the window, checked against the record's length
/// (`times_s` from the first sample, `step_s` the sampling step).
pub(super) fn window_rows(
    times_s: &[f64],
    step_s: f64,
    seg: &Segmenting,
) -> Result<Range<usize>, RecordingError> {
    let duration_s = times_s.last().map_or(0.0, |t| t + step_s);
    let start = seg.start_s.unwrap_or(0.0);
    let end = seg.end_s.unwrap_or(duration_s);
    // Half a step of slack: `end_s = 60` of a 60-s record is the whole record.
    if start >= duration_s || end > duration_s + 0.5 * step_s {
        return Err(RecordingError::WindowOutsideRecord {
            start_s: start,
            end_s: end,
            duration_s,
        });
    }
    let first = times_s.partition_point(|&t| t < start - 1e-9);
    let last = times_s.partition_point(|&t| t < end - 1e-9);
    Ok(first..last)
}

/// The column a file is split on: its cells row by row and their lines.
pub(super) struct SplitColumn<'a> {
    pub name: String,
    pub cells: Vec<&'a str>,
    pub lines: Vec<usize>,
    pub decimal_comma: bool,
}

/// The trials of `window` by the split column, at most `max` of them
/// (counted before one is built).
pub(super) fn split_rows(
    col: &SplitColumn<'_>,
    times_s: &[f64],
    step_s: f64,
    window: Range<usize>,
    seg: &Segmenting,
    max: usize,
) -> Result<Vec<PieceRows>, RecordingError> {
    let column = col.name.as_str();
    let mut pieces = match seg.split_threshold {
        None => label_runs(&col.cells, window.clone(), max, column)?,
        Some(level) => {
            let values: Vec<f64> = window
                .clone()
                .map(|i| {
                    let c = col.cells[i];
                    super::layout::parse_cell(c, col.decimal_comma)
                        .filter(|v| v.is_finite())
                        .ok_or_else(|| RecordingError::TriggerNotANumber {
                            line: col.lines[i],
                            column: column.to_string(),
                            value: c.chars().take(40).collect(),
                        })
                })
                .collect::<Result<_, _>>()?;
            trigger_runs(&values, level, step_s, max, column)?
                .into_iter()
                .map(|r| PieceRows {
                    rows: r.start + window.start..r.end + window.start,
                    label: None,
                    baseline: None,
                })
                .collect()
        }
    };
    if let Some(b) = seg.baseline_s {
        for p in &mut pieces {
            let start_t = times_s[p.rows.start] - b;
            let first = times_s.partition_point(|&t| t < start_t - 1e-9);
            if times_s[p.rows.start] - times_s[0] + 1e-9 < b || first == p.rows.start {
                return Err(RecordingError::BaselineOutsideRecord {
                    trial_start_s: times_s[p.rows.start] - times_s[0],
                    baseline_s: b,
                });
            }
            p.baseline = Some(first..p.rows.start);
        }
    }
    if pieces.is_empty() {
        return Err(RecordingError::NoPieces {
            column: column.to_string(),
            how: match seg.split_threshold {
                None => "no non-blank label".into(),
                Some(level) => format!("no rising crossing of {level}"),
            },
        });
    }
    Ok(pieces)
}

/// Each run of one non-blank label.
fn label_runs(
    cells: &[&str],
    window: Range<usize>,
    max: usize,
    column: &str,
) -> Result<Vec<PieceRows>, RecordingError> {
    let label = |i: usize| cells[i].trim().trim_matches('"');
    let starts = window
        .clone()
        .filter(|&i| !label(i).is_empty() && (i == window.start || label(i) != label(i - 1)))
        .count();
    if starts > max {
        return Err(RecordingError::TooManyPieces {
            found: starts,
            max,
            column: column.to_string(),
        });
    }
    let mut runs: Vec<PieceRows> = Vec::with_capacity(starts);
    for i in window.clone() {
        let l = label(i);
        if l.is_empty() {
            continue;
        }
        match runs.last_mut() {
            Some(r) if r.rows.end == i && r.label.as_deref() == Some(l) => r.rows.end = i + 1,
            _ => runs.push(PieceRows {
                rows: i..i + 1,
                label: Some(l.to_string()),
                baseline: None,
            }),
        }
    }
    Ok(runs)
}

/// The trials a trigger channel marks (indices into `values`).
fn trigger_runs(
    values: &[f64],
    level: f64,
    step_s: f64,
    max: usize,
    column: &str,
) -> Result<Vec<Range<usize>>, RecordingError> {
    let rising: Vec<usize> = {
        let count = (1..values.len())
            .filter(|&i| values[i - 1] < level && values[i] >= level)
            .count();
        if count > max {
            return Err(RecordingError::TooManyPieces {
                found: count,
                max,
                column: column.to_string(),
            });
        }
        (1..values.len())
            .filter(|&i| values[i - 1] < level && values[i] >= level)
            .collect()
    };
    let gate_rows = (MIN_SEGMENT_S / step_s).ceil() as usize;
    Ok(rising
        .iter()
        .enumerate()
        .map(|(k, &start)| {
            let next = rising.get(k + 1).copied().unwrap_or(values.len());
            let fall = (start..next).find(|&i| values[i] < level).unwrap_or(next);
            let end = if fall - start >= gate_rows {
                fall
            } else {
                next
            };
            start..end
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn times(n: usize, step: f64) -> Vec<f64> {
        (0..n).map(|i| i as f64 * step).collect()
    }

    #[test]
    fn a_window_is_checked_against_the_record() {
        let t = times(6000, 0.01);
        let seg = |s: Option<f64>, e: Option<f64>| Segmenting {
            start_s: s,
            end_s: e,
            ..Default::default()
        };
        assert_eq!(window_rows(&t, 0.01, &seg(None, None)), Ok(0..6000));
        assert_eq!(
            window_rows(&t, 0.01, &seg(Some(5.0), Some(60.0))),
            Ok(500..6000)
        );
        assert_eq!(
            window_rows(&t, 0.01, &seg(Some(5.0), Some(25.0))),
            Ok(500..2500)
        );
        let e = window_rows(&t, 0.01, &seg(Some(5.0), Some(61.0))).unwrap_err();
        assert!(e.to_string().contains("60 s"), "{e}");
        assert!(window_rows(&t, 0.01, &seg(Some(60.0), None)).is_err());
        assert!(seg(Some(-1.0), None).check().is_err());
        assert!(seg(Some(10.0), Some(10.0)).check().is_err());
        assert!(seg(None, Some(f64::NAN)).check().is_err());
    }

    #[test]
    fn labels_and_triggers_cut_trials() {
        let cells = ["", "a", "a", "b", "b", "", "a", "a"];
        let runs = label_runs(&cells, 0..8, 10, "trial").unwrap();
        let rows: Vec<_> = runs
            .iter()
            .map(|r| (r.rows.clone(), r.label.clone()))
            .collect();
        assert_eq!(
            rows,
            [
                (1..3, Some("a".into())),
                (3..5, Some("b".into())),
                (6..8, Some("a".into()))
            ]
        );
        assert!(matches!(
            label_runs(&cells, 0..8, 2, "trial"),
            Err(RecordingError::TooManyPieces {
                found: 3,
                max: 2,
                ..
            })
        ));
        // A gate (up ≥ 10 s) ends where it falls; start pulses run to the next.
        let step = 1.0;
        let mut gate = vec![0.0; 40];
        gate[5..20].fill(5.0);
        gate[25..37].fill(5.0);
        assert_eq!(
            trigger_runs(&gate, 2.5, step, 10, "trig").unwrap(),
            [5..20, 25..37]
        );
        let mut pulses = vec![0.0; 40];
        for i in [3, 15, 30] {
            pulses[i] = 5.0;
        }
        assert_eq!(
            trigger_runs(&pulses, 2.5, step, 10, "trig").unwrap(),
            [3..15, 15..30, 30..40]
        );
        // A million crossings are counted, not built.
        let noisy: Vec<f64> = (0..2_000_000).map(|i| (i % 2) as f64).collect();
        assert!(matches!(
            trigger_runs(&noisy, 0.5, 0.001, 64, "trig"),
            Err(RecordingError::TooManyPieces {
                found: 1_000_000,
                ..
            })
        ));
    }
}
