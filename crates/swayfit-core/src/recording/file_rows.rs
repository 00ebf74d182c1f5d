//! The rows of a text file read into a trial's samples: the time and
//! each axis' values, a board's tare and even clock, the moments' units
//! and the gaps filled where asked.

use super::error::RecordingError;
use super::finish::{AxesRead, axes_reason, from_axes};
use super::plate_columns::{AxisColumns, CopSource};
use super::rate::source_rate;
use super::text::{Axes, Grid, axis_units, axis_values, axis_warnings, other_series, unit_in_row};
use super::types::{ReadOptions, Recording};
use super::units::UnitsSource;
use crate::measures::MIN_SEGMENT_S;

/// A board's tare from its first `board_tare_s` (each sensor's mean there),
/// set on both axes; the options then start the window after it.
pub(super) fn tare_board(
    axes: &mut Axes,
    samples: &super::rows::Samples,
    wanted: &[(usize, bool)],
    opts: &ReadOptions,
) -> Result<Option<ReadOptions>, RecordingError> {
    let (CopSource::Board(b), Some(tare_s)) = (&axes.analysed.source, opts.board.tare_s) else {
        return Ok(None);
    };
    let t0 = samples.time.first().map_or(0.0, |t| t.1);
    let rows = match opts.rate_hz {
        _ if !samples.time.is_empty() => samples.time.partition_point(|t| t.1 - t0 < tare_s),
        Some(rate) => ((tare_s * rate).ceil() as usize).min(samples.values[0].len()),
        None => 0,
    };
    if rows == 0 {
        return Err(RecordingError::InvalidBoard {
            option: "board_tare_s",
            why: format!("{tare_s} s holds no sample"),
        });
    }
    let offsets: [f64; 4] = std::array::from_fn(|k| {
        let i = wanted.iter().position(|w| w.0 == b.corners[k]).unwrap_or(0);
        let v = &samples.values[i][..rows];
        v.iter().sum::<f64>() / v.len() as f64
    });
    for axis in std::iter::once(&mut axes.analysed).chain(axes.other.as_mut()) {
        if let CopSource::Board(b) = &mut axis.source {
            b.offsets = offsets;
        }
    }
    let mut o = opts.clone();
    let start = o.segmenting.start_s.unwrap_or(0.0).max(tare_s);
    o.segmenting.start_s = Some(start);
    Ok(Some(o))
}

/// A text file's rows as parsed, before they are cut into trials.
pub(super) struct FileRows<'a, 'b> {
    pub(super) layout: &'a super::layout::Layout<'b>,
    pub(super) axes: &'a Axes,
    pub(super) samples: &'a super::rows::Samples,
    pub(super) wanted: &'a [(usize, bool)],
}

impl FileRows<'_, '_> {
    /// Each row's time from the first, s, and the sampling step, s.
    pub(super) fn times(&self, opts: &ReadOptions) -> (Vec<f64>, f64) {
        match (self.samples.time.first(), opts.rate_hz) {
            (Some(&(_, t0)), _) if self.samples.time.len() >= 2 => (
                self.samples.time.iter().map(|(_, t)| t - t0).collect(),
                super::rate::median_step(&self.samples.time),
            ),
            (_, Some(rate)) => (
                (0..self.layout.rows.len())
                    .map(|i| i as f64 / rate)
                    .collect(),
                1.0 / rate,
            ),
            _ => (vec![0.0; self.layout.rows.len()], 1.0),
        }
    }

    /// The window, then the trials in it.
    pub(super) fn parts(
        &self,
        (times, step_s): &(Vec<f64>, f64),
        split_col: Option<usize>,
        opts: &ReadOptions,
    ) -> Result<Vec<super::pieces::PieceRows>, RecordingError> {
        let (times, step_s) = (times.as_slice(), *step_s);
        let seg = &opts.segmenting;
        let window = super::pieces::window_rows(times, step_s, seg)?;
        let Some(col) = split_col else {
            return Ok(vec![super::pieces::PieceRows {
                rows: window,
                label: None,
                baseline: None,
            }]);
        };
        let layout = self.layout;
        let mut cells = Vec::with_capacity(layout.rows.len());
        for &(line, l) in &layout.rows {
            let row = super::layout::split_line(l, layout.delim);
            match row.get(col) {
                Some(c) => cells.push(*c),
                None => {
                    return Err(RecordingError::ShortRow {
                        line,
                        found: row.len(),
                        needed: col + 1,
                    });
                }
            }
        }
        let column = super::pieces::SplitColumn {
            name: layout.names[col].clone(),
            cells,
            lines: layout.rows.iter().map(|r| r.0).collect(),
            decimal_comma: layout.decimal_comma,
        };
        super::pieces::split_rows(
            &column,
            times,
            step_s,
            window,
            seg,
            opts.limits.max_trials_per_file,
        )
    }

    /// Each part long enough as a recording (those too short left out and said).
    pub(super) fn read_parts(
        &self,
        (times, step_s): &(Vec<f64>, f64),
        parts: Vec<super::pieces::PieceRows>,
        split_col: Option<usize>,
        opts: &ReadOptions,
        warnings: Vec<String>,
    ) -> Result<Vec<Recording>, RecordingError> {
        let step_s = *step_s;
        let span =
            |p: &super::pieces::PieceRows| (times[p.rows.start], times[p.rows.end - 1] + step_s);
        let min_s = opts.min_duration_s.unwrap_or(MIN_SEGMENT_S);
        let found = parts.len();
        let (kept, short): (Vec<_>, Vec<_>) = parts.into_iter().partition(|p| {
            let (a, b) = span(p);
            !p.rows.is_empty() && b - a + 1e-9 >= min_s
        });
        let mut warnings = warnings;
        if let Some(col) = split_col {
            let name = &self.layout.names[col];
            if kept.is_empty() {
                return Err(RecordingError::PiecesTooShort {
                    column: name.clone(),
                    pieces: found,
                    longest_s: short
                        .iter()
                        .filter(|p| !p.rows.is_empty())
                        .map(|p| span(p).1 - span(p).0)
                        .fold(0.0, f64::max),
                    min_s,
                });
            }
            for p in &short {
                let (a, b) = if p.rows.is_empty() {
                    (0.0, 0.0)
                } else {
                    span(p)
                };
                warnings.push(format!(
                    "split on '{name}': the part at {a:.1}–{b:.1} s{} is shorter than {min_s} s and left out",
                    p.label
                        .as_ref()
                        .map_or(String::new(), |l| format!(" (label {l})"))
                ));
            }
        }
        let of = kept.len();
        kept.into_iter()
            .enumerate()
            .map(|(i, p)| {
                let (start_s, end_s) = span(&p);
                let piece = super::pieces::Piece {
                    index: i + 1,
                    of,
                    label: p.label.clone(),
                    start_s,
                    end_s,
                };
                let mut rec =
                    self.read_part(p.rows.clone(), p.baseline.clone(), opts, warnings.clone())?;
                rec.piece = Some(piece);
                Ok(rec)
            })
            .collect()
    }

    /// One trial's rows through the common stages: source rate, gaps,
    /// values (less a baseline), units, plausibility, analysis rate.
    pub(super) fn read_part(
        &self,
        rows: std::ops::Range<usize>,
        baseline: Option<std::ops::Range<usize>>,
        opts: &ReadOptions,
        mut warnings: Vec<String>,
    ) -> Result<Recording, RecordingError> {
        let whole = rows.start == 0 && rows.end == self.layout.rows.len();
        let part_layout;
        let part_samples;
        let (layout, samples) = if whole {
            (self.layout, self.samples)
        } else {
            part_layout = self.layout.part(rows.clone());
            part_samples = super::rows::Samples {
                values: self
                    .samples
                    .values
                    .iter()
                    .map(|v| v[rows.clone()].to_vec())
                    .collect(),
                time: self
                    .samples
                    .time
                    .get(rows.clone())
                    .map_or_else(Vec::new, <[_]>::to_vec),
            };
            (&part_layout, &part_samples)
        };
        let evened = match &self.axes.analysed.source {
            CopSource::Board(_) => even_out(samples)?,
            _ => None,
        };
        let samples = match &evened {
            Some((even, note)) => {
                warnings.push(note.clone());
                even
            }
            None => samples,
        };
        let mut samples_owned;
        let samples = match &baseline {
            Some(b) => {
                samples_owned = samples.clone();
                self.remove_baseline(&mut samples_owned, b.clone())?;
                &samples_owned
            }
            None => samples,
        };
        read_rows(layout, self.axes, samples, self.wanted, opts, &mut warnings)
            .map(|axes_read| (axes_read, warnings))
            .and_then(|(a, w)| from_axes(a, opts, w))
    }

    /// The forces' and moments' mean over the baseline rows taken off a
    /// trial's; a COP column has no baseline to take.
    pub(super) fn remove_baseline(
        &self,
        part: &mut super::rows::Samples,
        baseline: std::ops::Range<usize>,
    ) -> Result<(), RecordingError> {
        let analysed = &self.axes.analysed;
        if let CopSource::Column(_) = analysed.source {
            return Err(RecordingError::BaselineNeedsForces {
                column: analysed.name.clone(),
            });
        }
        let channels: Vec<usize> = std::iter::once(analysed)
            .chain(self.axes.other.as_ref())
            .flat_map(AxisColumns::columns)
            .collect();
        for (k, (col, _)) in self.wanted.iter().enumerate() {
            if !channels.contains(col) {
                continue;
            }
            let base = &self.samples.values[k][baseline.clone()];
            let mean = base.iter().sum::<f64>() / base.len() as f64;
            if mean.is_finite() {
                part.values[k].iter_mut().for_each(|v| *v -= mean);
            }
        }
        Ok(())
    }
}

/// A board's uneven time stamps (Bluetooth boards deliver 30–100 Hz with
/// jitter) interpolated linearly onto an even grid of as many samples over
/// the same span; a step longer than [`super::MAX_FILLED_GAP_S`] is a gap,
/// refused with its line. `None` when the stamps are even already.
pub(super) fn even_out(
    samples: &super::rows::Samples,
) -> Result<Option<(super::rows::Samples, String)>, RecordingError> {
    let time = &samples.time;
    if time.len() < 3 || super::rate::time_grid(time).is_ok() {
        return Ok(None);
    }
    let n = time.len();
    let (t0, tn) = (time[0].1, time[n - 1].1);
    let dt = (tn - t0) / (n - 1) as f64;
    let steps = time.windows(2).map(|w| w[1].1 - w[0].1);
    let (shortest, longest) = steps.fold((f64::INFINITY, 0.0f64), |(a, b), s| (a.min(s), b.max(s)));
    if let Some(w) = time
        .windows(2)
        .find(|w| w[1].1 - w[0].1 > super::MAX_FILLED_GAP_S)
    {
        return Err(RecordingError::IrregularTime {
            line: w[1].0,
            step_s: w[1].1 - w[0].1,
            expected_s: dt,
        });
    }
    let grid: Vec<f64> = (0..n).map(|k| t0 + k as f64 * dt).collect();
    let values = samples
        .values
        .iter()
        .map(|v| {
            let mut j = 0;
            grid.iter()
                .map(|&t| {
                    while j + 2 < n && time[j + 1].1 <= t {
                        j += 1;
                    }
                    let (ta, tb) = (time[j].1, time[j + 1].1);
                    let u = ((t - ta) / (tb - ta)).clamp(0.0, 1.0);
                    v[j] + u * (v[j + 1] - v[j])
                })
                .collect()
        })
        .collect();
    let note = format!(
        "the board's time stamps are uneven (steps {:.1}–{:.1} ms): interpolated onto an even {:.2} Hz grid, then resampled as usual",
        shortest * 1e3,
        longest * 1e3,
        1.0 / dt
    );
    Ok(Some((
        super::rows::Samples {
            values,
            time: time
                .iter()
                .zip(&grid)
                .map(|(&(line, _), &t)| (line, t))
                .collect(),
        },
        note,
    )))
}

/// The stages after the rows are parsed: the source rate and the limits
/// it meets, the gaps, the analysed axis' values, their units and the other axis.
pub(super) fn read_rows(
    layout: &super::layout::Layout<'_>,
    axes: &Axes,
    samples: &super::rows::Samples,
    wanted: &[(usize, bool)],
    opts: &ReadOptions,
    warnings: &mut Vec<String>,
) -> Result<AxesRead, RecordingError> {
    let (rate, gaps) = source_rate(opts.rate_hz, &samples.time)?;
    opts.limits.check_rate(rate, opts.rate_hz.is_none())?;
    let rows = layout.rows.len();
    let duration_s = (rows + gaps.iter().map(|g| g.missing).sum::<usize>()) as f64 / rate;
    opts.limits.check_duration(duration_s)?;
    let grid = Grid {
        layout,
        gaps: &gaps,
        rate_hz: rate,
        fill: opts.fill_gaps,
    };
    let raw = axis_values(
        &axes.analysed,
        samples,
        wanted,
        layout,
        opts.plate_origin_z_mm,
    )?;
    let analysed = grid.fill(raw, warnings)?;
    axis_warnings(&axes.analysed, opts.axes.unwrap_or_default(), warnings);
    let (units, units_source) = axis_units(&axes.analysed, opts.units, layout, warnings);
    let other = axes
        .other
        .as_ref()
        .and_then(|o| other_series(o, units, samples, wanted, &grid, opts, warnings));
    Ok(AxesRead {
        analysed,
        other,
        rate_hz: rate,
        samples: rows,
        duration_s,
        axis: axes.analysed.axis,
        axes_reason: axes_reason(opts.axes, &axes.analysed),
        column: axes.analysed.name.clone(),
        column_reason: axes.analysed.reason.clone(),
        other_column: axes
            .other
            .as_ref()
            .map(|o| o.name.clone())
            .unwrap_or_default(),
        units,
        units_source,
        units_certain: false,
        time_column: axes.time.map(|i| layout.names[i].clone()),
        moment_units: match &axes.analysed.source {
            CopSource::Moments(m) => Some((m.units, m.units_source)),
            CopSource::Column(_) | CopSource::Board(_) => None,
        },
    })
}

/// Each moment-derived axis' unit: its header's (already read), else the
/// units row's, else the `moment_units` option's, else N·m assumed (said).
/// The option given over a stated unit wins, with a warning; `units`
/// (a COP column's) does not apply to moments, and is said not to.
pub(super) fn resolve_moment_units(
    axes: &mut Axes,
    layout: &super::layout::Layout<'_>,
    opts: &ReadOptions,
    warnings: &mut Vec<String>,
) {
    let mut moments = false;
    for axis in std::iter::once(&mut axes.analysed).chain(axes.other.as_mut()) {
        let CopSource::Moments(m) = &mut axis.source else {
            continue;
        };
        moments = true;
        if m.units_source == UnitsSource::Assumed
            && let Some(u) = unit_in_row(layout, m.moment).and_then(|u| u.parse().ok())
        {
            (m.units, m.units_source) = (u, UnitsSource::Header);
        }
        match (opts.moment_units, m.units_source) {
            (Some(given), UnitsSource::Header) if given != m.units => {
                warnings.push(format!(
                    "the header says {} for '{}' but moment_units={given} was given; using {}",
                    m.units.words(),
                    layout.names[m.moment],
                    given.words()
                ));
                (m.units, m.units_source) = (given, UnitsSource::Given);
            }
            (Some(given), _) => (m.units, m.units_source) = (given, UnitsSource::Given),
            (None, _) => {}
        }
    }
    if moments
        && matches!(axes.analysed.source, CopSource::Moments(_))
        && let Some(u) = opts.units
    {
        warnings.push(format!(
            "units={u} applies to a COP column; this file's COP is computed from its moments, whose unit moment_units sets (Nm, Ncm or Nmm)"
        ));
    }
}
