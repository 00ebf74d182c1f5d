//! Reading a recording: the stages in order (layout → columns → rows →
//! source rate → units and plausibility → analysis rate).
//!
//! Auto-detection, in order (documented in docs/recordings.md):
//! - delimiter: from the first data-bearing line — tab, else `;`, else `,`,
//!   else runs of white space; lines starting with `#` are comments;
//! - header: the first line is a header when any of its cells is not a number;
//! - time: a header column named `time`, `t`, `time_s`, `Time[s]`, `sec`…;
//!   without one a `rate` must be given (a headerless file with two or more
//!   columns and no rate takes its first column as time);
//! - AP column: a name with an `ap` token (`cop_ap`, `COP AP`), else a
//!   `COPx`-style name (`COPx[cm]`, `COP_X`, `COPNET_X`: force plates
//!   conventionally put AP on x), else the only non-time column;
//! - units: from the column name (`[cm]`, `(mm)`, `_m`), else as given,
//!   else assumed mm when mm is the only plausible reading (else an error
//!   asking for them); an implausible sway magnitude is an error that names
//!   the units that would fit; a force or moment column is refused;
//! - gaps: samples the time column skips and blank or NaN cells are an
//!   error with their line, or (`fill_gaps`) interpolated up to 0.1 s.

use super::axis::{Axis, PlateAxes};
use super::columns::is_time_name;
use super::error::RecordingError;
use super::layout::decode_text;
use super::plate_columns::{
    AxisColumns, CopSource, Frame, analysed_axis, numbered_plates, other_axis,
};
use super::plausible::{check_plausible, check_plausible_moments};
use super::rate::{source_rate, time_scale};
use super::rows::parse_rows;
use super::units::{
    MomentUnits, TimeUnits, Units, UnitsSource, resolve_units, time_units_from_name,
    units_from_name,
};
use super::{ANALYSIS_RATE_HZ, RecordingLimits, resample::resample};
use crate::measures::{
    MIN_SEGMENT_S, PlanarMeasures, Protocol, ProtocolKind, planar_measures, remove_mean,
};
use serde::Serialize;

/// The largest |z₀| a plate's moment origin lies below its surface, mm
/// (plates are some 5–10 cm thick).
pub const MAX_PLATE_ORIGIN_Z_MM: f64 = 500.0;

/// How to read a recording.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ReadOptions {
    /// AP column: a header name (case-insensitive, units optional) or a
    /// column number counted from 1.
    pub column: Option<String>,
    /// Units of the AP column, when the header does not say.
    pub units: Option<Units>,
    /// Sampling rate, Hz, when there is no time column (overrides it otherwise
    /// only if they agree).
    pub rate_hz: Option<f64>,
    /// Shortest accepted duration, s (default 10 s, the shortest measurable segment).
    pub min_duration_s: Option<f64>,
    /// Units of the time column when its name and the units row do not say
    /// (default: seconds, or inferred from implausible steps with a warning).
    pub time_units: Option<TimeUnits>,
    /// The budget the recording is held to before the work it causes.
    pub limits: RecordingLimits,
    /// The axis to analyse (default AP; `column` then names its column).
    pub axis: Axis,
    /// Which of the plate's axes is AP (default x, said; Bertec: y).
    pub axes: Option<PlateAxes>,
    /// z₀, mm: how far below the plate's top surface the origin its moments
    /// are given about lies (COP = (sign·M − z₀·F) / Fz; default 0, moments
    /// at the surface, as BDS exports give them).
    pub plate_origin_z_mm: f64,
    /// C3D files: the force platform to read, from 1, or 0 for the net
    /// COP of all (default: the one that carries the weight, or the net COP
    /// of those that share it).
    pub plate: Option<usize>,
    /// Interpolate gaps of up to [`super::MAX_FILLED_GAP_S`] (samples the
    /// time column skips, blank or NaN cells), with a warning; without it a
    /// gap is an error that says where it is.
    pub fill_gaps: bool,
    /// Unit of the moment columns when neither their header nor a units
    /// row says (default N·m, assumed and said).
    pub moment_units: Option<MomentUnits>,
    /// A window of the file and the trials it holds (default: all of it, one trial).
    pub segmenting: super::pieces::Segmenting,
    /// A text export of two (or more) plates side by side (`Fz1…`,
    /// `Fz2…`): the distance between their centres along ML, mm (plate 1
    /// at the left); without it only their AP net COP is read.
    pub plate_spacing_mm: Option<f64>,
    /// The names of a headerless file's columns, in order, as the reader's
    /// own (`time, fx, fy, fz, mx, my, mz`, `time, cop_ap, cop_ml`).
    pub column_names: Option<Vec<String>>,
    /// A four-corner board's spacing, tare and calibration.
    pub board: super::board::BoardOptions,
}

/// The widest plate spacing taken, mm.
pub const MAX_PLATE_SPACING_MM: f64 = 2000.0;

/// The most names `columns` may give, and the longest name, characters.
pub const MAX_NAMED_COLUMNS: usize = 64;
const MAX_COLUMN_NAME_CHARS: usize = 64;

/// A recording read and brought to the analysis rate.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Recording {
    /// Centre of pressure along `axis` (AP unless asked otherwise), mm,
    /// mean removed, at `rate_hz`.
    #[serde(skip)]
    pub cop_ap_mm: Vec<f64>,
    /// Analysis rate of `cop_ap_mm`, Hz.
    pub rate_hz: f64,
    /// Rate of the file, Hz.
    pub source_rate_hz: f64,
    /// Data rows read.
    pub samples: usize,
    /// Duration of the file, s (samples / source rate).
    pub duration_s: f64,
    /// The axis analysed (`cop_ap_mm` holds it).
    pub axis: Axis,
    /// Which of the plate's axes was taken as AP.
    pub axes: PlateAxes,
    /// Why: given, the default, or not needed (the header names the axes).
    pub axes_reason: String,
    /// The column analysed: its header name, or the formula when the COP was
    /// computed from forces and moments (`-My[Nm]/Fz[N]`).
    pub column: String,
    /// Why that column: the header, the option or the convention.
    pub column_reason: String,
    /// The other axis' column, when the file has one (the 2-D panel uses it).
    pub other_column: Option<String>,
    /// Units of that column.
    pub units: Units,
    /// Where the units came from.
    pub units_source: UnitsSource,
    /// The time column used, if any.
    pub time_column: Option<String>,
    /// The clinical 2-D panel, at the file's rate, when both axes were read.
    pub planar: Option<PlanarMeasures>,
    /// Things the caller should know (assumed units, resampling…).
    pub warnings: Vec<String>,
    /// Which part of the file this is, when a window or a split was asked.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub piece: Option<super::pieces::Piece>,
}

/// The protocol recordings are measured with (spec §7): `matched` takes the
/// shortest recording's length as its segment unless one is given.
pub fn recording_protocol(
    kind: ProtocolKind,
    segment_s: Option<f64>,
    lowpass_hz: Option<f64>,
    recordings: &[Recording],
) -> Protocol {
    let shortest = recordings
        .iter()
        .map(|r| r.cop_ap_mm.len() as f64 / r.rate_hz)
        .fold(f64::INFINITY, f64::min);
    let segment_s = match kind {
        ProtocolKind::Matched => segment_s.or(Some(shortest).filter(|s| s.is_finite())),
        _ => segment_s,
    };
    Protocol {
        segment_s,
        lowpass_hz,
        ..Protocol::new(kind)
    }
}

/// Reads a recording from bytes: gzip or not; UTF-8, or Windows-1252 with
/// a warning (a spreadsheet is refused with what to do).
pub fn read_recording_bytes(bytes: &[u8], opts: &ReadOptions) -> Result<Recording, RecordingError> {
    one_trial(read_recordings_bytes(bytes, opts)?)
}

/// Every trial of a file's bytes ([`read_recordings`]; a C3D file is one).
pub fn read_recordings_bytes(
    bytes: &[u8],
    opts: &ReadOptions,
) -> Result<Vec<Recording>, RecordingError> {
    let bytes = super::container::unwrap_container(bytes, opts.limits.max_text_bytes)?;
    if super::c3d::is_c3d(&bytes) {
        return super::c3d::read_c3d(&bytes, opts).map(|r| vec![r]);
    }
    let (text, note) = decode_text(&bytes)?;
    let mut recs = read_recordings(&text, opts)?;
    for rec in &mut recs {
        rec.warnings.extend(note.clone());
    }
    Ok(recs)
}

/// Reads a recording from CSV/TSV text (see the module docs for the rules):
/// one trial — a file split into several is refused with how to read it.
pub fn read_recording(text: &str, opts: &ReadOptions) -> Result<Recording, RecordingError> {
    one_trial(read_recordings(text, opts)?)
}

/// A headerless file's columns named as given (a file with a header
/// keeps its own: names given over it are refused).
fn name_columns<'a>(
    mut layout: super::layout::Layout<'a>,
    given: Option<&[String]>,
) -> Result<super::layout::Layout<'a>, RecordingError> {
    let Some(names) = given else {
        return Ok(layout);
    };
    let found = layout.names.len();
    let bad = |why: String| Err(RecordingError::InvalidColumnNames { why });
    if layout.has_header {
        return bad(format!(
            "this file has a header ({}); columns names a headerless file's columns: leave it out",
            super::columns::list_columns(&layout.names)
        ));
    }
    if names.len() > MAX_NAMED_COLUMNS {
        return bad(format!(
            "{} names, more than {MAX_NAMED_COLUMNS}",
            names.len()
        ));
    }
    if names.len() != found {
        return bad(format!(
            "{} names for {found} columns: name every column, in order",
            names.len()
        ));
    }
    if let Some(n) = names
        .iter()
        .find(|n| n.trim().is_empty() || n.chars().count() > MAX_COLUMN_NAME_CHARS)
    {
        return bad(format!(
            "'{}' is not a name: give 1–{MAX_COLUMN_NAME_CHARS} characters",
            n.chars().take(80).collect::<String>()
        ));
    }
    layout.names = names.iter().map(|n| n.trim().to_string()).collect();
    layout.has_header = true;
    Ok(layout)
}

/// A note on a text export of several plates: their net COP, and the ML
/// axis left out without their spacing.
fn plates_note(names: &[String], axes: &Axes, opts: &ReadOptions) -> Option<String> {
    let plates = numbered_plates(names);
    let CopSource::Moments(m) = &axes.analysed.source else {
        return None;
    };
    if plates.len() < 2 || m.more_plates.is_empty() {
        return None;
    }
    Some(match opts.plate_spacing_mm {
        Some(s) => format!(
            "{} plates: their net COP, weighted by their vertical forces, plate 1 at the left and each next {s} mm to its right",
            plates.len()
        ),
        None => format!(
            "{} plates: AP is their net COP; the ML net needs the distance between the plates' centres: pass plate_spacing_mm",
            plates.len()
        ),
    })
}

/// The only trial of a file, or the refusal that it holds several.
fn one_trial(mut recs: Vec<Recording>) -> Result<Recording, RecordingError> {
    match recs.len() {
        1 => Ok(recs.remove(0)),
        pieces => Err(RecordingError::SeveralPieces { pieces }),
    }
}

/// Reads every trial of a CSV/TSV text: the window asked for, split on the
/// column asked for ([`super::pieces`]); the whole file otherwise.
pub fn read_recordings(text: &str, opts: &ReadOptions) -> Result<Vec<Recording>, RecordingError> {
    check_options(opts)?;
    opts.limits.check_lines(text)?;
    let seg = &opts.segmenting;
    let layout = super::layout::detect_layout_with(
        text,
        seg.split_on
            .as_deref()
            .filter(|s| s.trim().parse::<usize>().is_err()),
    )?;
    let layout = name_columns(layout, opts.column_names.as_deref())?;
    let mut warnings = layout_warnings(&layout);
    let split_col = seg
        .split_on
        .as_deref()
        .map(|name| super::columns::requested_column(&layout.names, name))
        .transpose()?;
    let mut axes = choose_axes(&layout, opts, split_col)?;
    resolve_moment_units(&mut axes, &layout, opts, &mut warnings);
    warnings.extend(plates_note(&layout.names, &axes, opts));
    let wanted = axes.wanted(opts.fill_gaps);
    let mut samples = parse_rows(&layout, axes.time, &wanted)?;
    let unit_in_row = |col: usize| unit_in_row(&layout, col);
    if let Some(tc) = axes.time {
        let name = &layout.names[tc];
        let stated = opts
            .time_units
            .or_else(|| time_units_from_name(name))
            .or_else(|| unit_in_row(tc).and_then(|u| u.parse().ok()));
        let scale = time_scale(stated, name, &samples.time, &mut warnings)?;
        samples.time.iter_mut().for_each(|(_, t)| *t *= scale);
    }
    let board_opts;
    let opts = match tare_board(&mut axes, &samples, &wanted, opts)? {
        Some(o) => {
            board_opts = o;
            &board_opts
        }
        None => opts,
    };
    let seg = &opts.segmenting;
    let file = FileRows {
        layout: &layout,
        axes: &axes,
        samples: &samples,
        wanted: &wanted,
    };
    if seg.is_whole_file() {
        return Ok(vec![file.read_part(
            0..layout.rows.len(),
            None,
            opts,
            warnings,
        )?]);
    }
    let clock = file.times(opts);
    let parts = file.parts(&clock, split_col, opts)?;
    file.read_parts(&clock, parts, split_col, opts, warnings)
}

/// A board's tare from its first `board_tare_s` (each sensor's mean there),
/// set on both axes; the options then start the window after it.
fn tare_board(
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
struct FileRows<'a, 'b> {
    layout: &'a super::layout::Layout<'b>,
    axes: &'a Axes,
    samples: &'a super::rows::Samples,
    wanted: &'a [(usize, bool)],
}

impl FileRows<'_, '_> {
    /// Each row's time from the first, s, and the sampling step, s.
    fn times(&self, opts: &ReadOptions) -> (Vec<f64>, f64) {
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
    fn parts(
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
    fn read_parts(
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
    fn read_part(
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
    fn remove_baseline(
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
fn even_out(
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
fn read_rows(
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
fn resolve_moment_units(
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

/// A recording's axes as read, before the common last stages.
pub(super) struct AxesRead {
    /// The analysed axis in `units`, on the file's sample grid.
    pub analysed: Vec<f64>,
    /// The other axis in mm, when there is one.
    pub other: Option<Vec<f64>>,
    pub rate_hz: f64,
    pub samples: usize,
    pub duration_s: f64,
    pub axis: Axis,
    pub axes_reason: String,
    pub column: String,
    pub column_reason: String,
    pub other_column: String,
    pub units: Units,
    pub units_source: UnitsSource,
    /// The units are the file format's own (a C3D's): an implausible sway
    /// is warned about, not taken for a wrong unit.
    pub units_certain: bool,
    pub time_column: Option<String>,
    /// A text file's COP from its moments: their unit and its source (the
    /// plausibility check then names moment units, not length units).
    pub moment_units: Option<(MomentUnits, UnitsSource)>,
}

/// The stages every reader ends with: long enough, in mm with the mean
/// removed, plausible, the other axis kept when it moves, the 2-D panel at
/// the file's rate, the analysis rate.
pub(super) fn from_axes(
    a: AxesRead,
    opts: &ReadOptions,
    mut warnings: Vec<String>,
) -> Result<Recording, RecordingError> {
    let min_s = opts.min_duration_s.unwrap_or(MIN_SEGMENT_S);
    if a.duration_s + 1e-9 < min_s {
        return Err(RecordingError::TooShort {
            samples: a.samples,
            duration_s: a.duration_s,
            min_s,
        });
    }
    let mut cop: Vec<f64> = a.analysed.iter().map(|v| v * a.units.to_mm()).collect();
    remove_mean(&mut cop);
    let stated = if a.units_certain {
        UnitsSource::Given
    } else {
        a.units_source
    };
    match a.moment_units {
        Some((units, source)) if !a.units_certain => {
            check_plausible_moments(&cop, units, source, &a.column, &mut warnings)?
        }
        _ => check_plausible(&cop, a.units, stated, &a.column, &mut warnings)?,
    }
    let other = a.other.and_then(|mut mm| {
        remove_mean(&mut mm);
        if mm.iter().all(|v| *v == 0.0) {
            warnings.push(format!(
                "the {} column '{}' is constant (a vertical axis?): no 2-D measures",
                a.axis.other().words(),
                a.other_column
            ));
            return None;
        }
        Some(mm)
    });
    if let Some(o) = &other {
        warnings.extend(swapped_axes_warning(
            a.axis,
            &cop,
            o,
            &a.column,
            &a.other_column,
        ));
    }
    let planar = other
        .as_ref()
        .and_then(|o| planar_panel(a.axis, &cop, o, a.rate_hz, &mut warnings));
    let cop = to_analysis_rate(cop, a.rate_hz, &mut warnings)?;
    Ok(Recording {
        cop_ap_mm: cop,
        rate_hz: ANALYSIS_RATE_HZ,
        source_rate_hz: a.rate_hz,
        samples: a.samples,
        duration_s: a.duration_s,
        axis: a.axis,
        axes: opts.axes.unwrap_or_default(),
        axes_reason: a.axes_reason,
        column: a.column,
        column_reason: a.column_reason,
        other_column: other.is_some().then_some(a.other_column),
        units: a.units,
        units_source: a.units_source,
        time_column: a.time_column,
        planar,
        warnings,
        piece: None,
    })
}

/// The ML/AP RMS ratio above which the axes look swapped: quiet standing
/// sways more front to back; of 161 BDS trials (feet apart) the largest
/// ratio is 1.72 and one exceeds 1.5, while swapping their axes puts half
/// of them above it.
pub const SWAPPED_AXES_RATIO: f64 = 1.5;

/// A warning when the column read as ML sways clearly more than the AP one
/// (the plate's axes are likely the other way round).
fn swapped_axes_warning(
    axis: Axis,
    analysed_mm: &[f64],
    other_mm: &[f64],
    analysed_name: &str,
    other_name: &str,
) -> Option<String> {
    let rms = |v: &[f64]| (v.iter().map(|x| x * x).sum::<f64>() / v.len().max(1) as f64).sqrt();
    let ((ap, ap_name), (ml, ml_name)) = match axis {
        Axis::Ap => (
            (rms(analysed_mm), analysed_name),
            (rms(other_mm), other_name),
        ),
        Axis::Ml => (
            (rms(other_mm), other_name),
            (rms(analysed_mm), analysed_name),
        ),
    };
    let ratio = ml / ap;
    (ap > 0.0 && ratio > SWAPPED_AXES_RATIO).then(|| {
        format!(
            "the column read as ML ('{ml_name}', RMS {ml:.2} mm) sways {ratio:.1}× more than the AP one ('{ap_name}', RMS {ap:.2} mm); quiet standing sways more front to back: if the plate puts AP on its y (Bertec), pass axes=y-ap, or name the columns"
        )
    })
}

/// Why the plate's axes were taken as they were.
fn axes_reason(given: Option<PlateAxes>, analysed: &AxisColumns) -> String {
    if analysed.reason.starts_with("its name says")
        || analysed.reason.starts_with("the column option")
    {
        return match given {
            Some(a) => format!("axes={a} given, not needed: the column is named"),
            None => "not needed: the column is named".into(),
        };
    }
    plate_axes_reason(given)
}

/// Given, or the default and how to change it.
pub(super) fn plate_axes_reason(given: Option<PlateAxes>) -> String {
    match given {
        Some(a) => format!("given: axes={a}, {}", a.words()),
        None => "the default; Bertec plates: axes=y-ap".into(),
    }
}

/// The unit a row under the header gives column `col`, if any.
fn unit_in_row<'a>(layout: &'a super::layout::Layout<'_>, col: usize) -> Option<&'a str> {
    layout.units_row.get(col).and_then(|u| u.as_deref())
}

/// A rate given must be a positive number within the limits.
fn check_options(opts: &ReadOptions) -> Result<(), RecordingError> {
    if let Some(r) = opts.rate_hz {
        if !(r.is_finite() && r > 0.0) {
            return Err(RecordingError::InvalidRate(r));
        }
        opts.limits.check_rate(r, false)?;
    }
    opts.segmenting.check()?;
    opts.board.check()?;
    if let Some(s) = opts.plate_spacing_mm
        && !(s.is_finite() && s > 0.0 && s <= MAX_PLATE_SPACING_MM)
    {
        return Err(RecordingError::InvalidPlateSpacing {
            value: s,
            max_mm: MAX_PLATE_SPACING_MM,
        });
    }
    let z = opts.plate_origin_z_mm;
    if !(z.is_finite() && z.abs() <= MAX_PLATE_ORIGIN_Z_MM) {
        return Err(RecordingError::InvalidOriginZ {
            value: z,
            max_mm: MAX_PLATE_ORIGIN_Z_MM,
        });
    }
    Ok(())
}

/// What the layout stage skipped or assumed.
fn layout_warnings(layout: &super::layout::Layout<'_>) -> Vec<String> {
    let mut warnings = Vec::new();
    if let Some((n, first, last)) = layout.preamble {
        warnings.push(format!(
            "skipped {n} line(s) before the header (lines {first}–{last})"
        ));
    }
    if !layout.units_row.is_empty() {
        warnings.push("read the row under the header as the columns' units".into());
    }
    warnings
}

/// The time column and the two axes' sources.
struct Axes {
    time: Option<usize>,
    analysed: AxisColumns,
    other: Option<AxisColumns>,
}

impl Axes {
    /// The value columns to read: the analysed axis' (NaN kept only when
    /// gaps are filled) and the other's (NaN always kept: a gap there drops
    /// the 2-D panel, not the recording).
    fn wanted(&self, fill: bool) -> Vec<(usize, bool)> {
        let mut wanted: Vec<(usize, bool)> = Vec::new();
        let analysed = self.analysed.columns();
        for c in &analysed {
            wanted.push((*c, fill));
        }
        for c in self.other.iter().flat_map(AxisColumns::columns) {
            if !analysed.contains(&c) && !wanted.iter().any(|w| w.0 == c) {
                wanted.push((c, true));
            }
        }
        wanted
    }
}

/// A named time column (or the first column of a headerless file without a
/// rate), the analysed axis as asked and the other axis when named.
fn choose_axes(
    layout: &super::layout::Layout<'_>,
    opts: &ReadOptions,
    split_col: Option<usize>,
) -> Result<Axes, RecordingError> {
    let names = &layout.names;
    let mut time = if layout.has_header {
        names.iter().position(|n| is_time_name(n))
    } else if opts.rate_hz.is_none() && names.len() >= 2 {
        Some(0)
    } else {
        None
    };
    let plate_axes = opts.axes.unwrap_or_default();
    let skip: Vec<usize> = time.into_iter().chain(split_col).collect();
    let frame = Frame {
        axes: plate_axes,
        plate_spacing_mm: opts.plate_spacing_mm,
    };
    if opts.column.is_none()
        && let Some((analysed, other)) =
            super::plate_columns::board_axes(names, &layout.units_row, opts.axis, &opts.board)
    {
        if time.is_none() && opts.rate_hz.is_none() {
            return Err(RecordingError::RateUnknown);
        }
        return Ok(Axes {
            time,
            analysed,
            other: Some(other),
        });
    }
    let analysed = analysed_axis(names, &skip, opts.column.as_deref(), opts.axis, &frame)?;
    if time.is_some_and(|t| analysed.columns().contains(&t)) {
        time = None;
    }
    let skip: Vec<usize> = time.into_iter().chain(split_col).collect();
    if time.is_none() && opts.rate_hz.is_none() {
        return Err(RecordingError::RateUnknown);
    }
    let other = other_axis(names, &skip, &analysed, &frame);
    Ok(Axes {
        time,
        analysed,
        other,
    })
}

/// One axis' values: the column as written, or the COP from the moments in
/// mm, (sign·M − z₀·F) / Fz, refused where Fz falls below 10 % of its median.
fn axis_values(
    axis: &AxisColumns,
    samples: &super::rows::Samples,
    wanted: &[(usize, bool)],
    layout: &super::layout::Layout<'_>,
    origin_z_mm: f64,
) -> Result<Vec<f64>, RecordingError> {
    let column = |c: usize| -> &[f64] {
        wanted
            .iter()
            .position(|w| w.0 == c)
            .map_or(&[][..], |i| samples.values[i].as_slice())
    };
    let m = match &axis.source {
        CopSource::Column(c) => return Ok(column(*c).to_vec()),
        CopSource::Board(b) => {
            let loads: [&[f64]; 4] = std::array::from_fn(|k| column(b.corners[k]));
            return b.cop_mm(axis.axis, loads).map_err(|(i, total_kg)| {
                RecordingError::BoardUnloaded {
                    line: layout.rows.get(i).map_or(0, |r| r.0),
                    total_kg,
                    min_kg: super::board::MIN_BOARD_LOAD_KG,
                }
            });
        }
        CopSource::Moments(m) => m,
    };
    let (fz, moment) = (column(m.fz), column(m.moment));
    let shear = m.shear.map(column);
    if m.more_plates.is_empty() {
        check_on_plate(fz, &layout.names[m.fz], layout)?;
        return Ok((0..fz.len())
            .map(|i| {
                let lever = shear.map_or(0.0, |f| origin_z_mm * f[i]);
                (m.sign * moment[i] * m.moment_to_nmm() - lever) / fz[i]
            })
            .collect());
    }
    // Several plates: Σ(sign·M − z₀·F + Fz·offset) / ΣFz.
    type PlateChannels<'a> = (&'a [f64], &'a [f64], Option<&'a [f64]>, f64);
    let plates: Vec<PlateChannels<'_>> = std::iter::once((fz, moment, shear, 0.0))
        .chain(m.more_plates.iter().map(|p| {
            (
                column(p.fz),
                column(p.moment),
                p.shear.map(column),
                p.offset_mm,
            )
        }))
        .collect();
    let total: Vec<f64> = (0..fz.len())
        .map(|i| plates.iter().map(|p| p.0[i]).sum())
        .collect();
    check_on_plate(&total, "the plates' total Fz", layout)?;
    Ok((0..fz.len())
        .map(|i| {
            plates
                .iter()
                .map(|(fz, moment, shear, offset_mm)| {
                    let lever = shear.map_or(0.0, |f| origin_z_mm * f[i]);
                    m.sign * moment[i] * m.moment_to_nmm() - lever + fz[i] * offset_mm
                })
                .sum::<f64>()
                / total[i]
        })
        .collect())
}

/// Fz at or above 10 % of its median magnitude on every row.
fn check_on_plate(
    fz: &[f64],
    name: &str,
    layout: &super::layout::Layout<'_>,
) -> Result<(), RecordingError> {
    let low = super::standing::first_off_plate(fz);
    match low {
        Some((i, median)) => Err(RecordingError::OffPlate {
            column: name.to_string(),
            line: layout.rows.get(i).map_or(0, |r| r.0),
            fz_n: fz[i],
            median_n: median,
        }),
        None => Ok(()),
    }
}

/// Warnings about the analysed axis: a guess, or a name of the other axis.
fn axis_warnings(axis: &AxisColumns, plate_axes: PlateAxes, warnings: &mut Vec<String>) {
    let name = &axis.name;
    if axis.ambiguous {
        warnings.push(format!(
            "the header does not say which axis '{name}' is; it is analysed as {} ({}): pass column and axis if not",
            axis.axis.as_str().to_uppercase(),
            axis.axis.words()
        ));
    }
    if matches!(axis.source, CopSource::Column(_))
        && looks_like(name, axis.axis.other(), plate_axes)
    {
        warnings.push(format!(
            "column '{name}' looks {}; it is analysed as {}: pass axis={} if that is what it holds",
            axis.axis.other().words(),
            axis.axis.words(),
            axis.axis.other()
        ));
    }
}

/// True when a column's name says `axis` (`ML`, `COPy`, `y` for medio-lateral).
fn looks_like(name: &str, axis: Axis, plate_axes: PlateAxes) -> bool {
    let n = super::columns::normalise(name);
    let letter = axis.plate_letter(plate_axes);
    super::units::tokens(name)
        .iter()
        .any(|t| t == axis.as_str())
        || n == letter.to_string()
        || (n.starts_with("cop") && n.ends_with(letter))
}

/// The analysed axis' units: a column's as resolved (header, given,
/// assumed); the moments' COP is in mm, assumed N·m when the header does not say.
fn axis_units(
    axis: &AxisColumns,
    given: Option<Units>,
    layout: &super::layout::Layout<'_>,
    warnings: &mut Vec<String>,
) -> (Units, UnitsSource) {
    match &axis.source {
        CopSource::Column(c) => resolve_units(given, &axis.name, unit_in_row(layout, *c), warnings),
        CopSource::Board(b) => {
            if !b.unit_stated {
                warnings.push(
                    "the board's loads state no unit: read as kg (the unit cancels in the COP; only the 10-kg check that someone stands on it uses it)".into(),
                );
            }
            (Units::Mm, UnitsSource::Header)
        }
        CopSource::Moments(m) => {
            if m.units_source == UnitsSource::Assumed {
                warnings.push(format!(
                    "no units for the moment in '{}' (header or units row) and no moment_units given; assumed N·m (forces in N)",
                    axis.name
                ));
            }
            (Units::Mm, m.units_source)
        }
    }
}

/// The other axis in mm on the grid; `None` (with a warning)
/// when it cannot be read whole.
fn other_series(
    other: &AxisColumns,
    analysed_units: Units,
    samples: &super::rows::Samples,
    wanted: &[(usize, bool)],
    grid: &Grid<'_>,
    opts: &ReadOptions,
    warnings: &mut Vec<String>,
) -> Option<Vec<f64>> {
    let layout = grid.layout;
    let read = axis_values(other, samples, wanted, layout, opts.plate_origin_z_mm)
        .map_err(|e| e.to_string())
        .and_then(|raw| {
            if !grid.fill && raw.iter().any(|v| !v.is_finite()) {
                return Err("it has blank or non-finite cells (pass fill_gaps)".to_string());
            }
            grid.fill(raw, &mut Vec::new()).map_err(|e| e.to_string())
        });
    let raw = match read {
        Ok(raw) => raw,
        Err(why) => {
            warnings.push(format!(
                "the {} column '{}' is not used (no 2-D measures): {why}",
                other.axis.words(),
                other.name
            ));
            return None;
        }
    };
    let scale = match &other.source {
        CopSource::Moments(_) | CopSource::Board(_) => 1.0,
        CopSource::Column(c) => units_from_name(&other.name)
            .or_else(|| unit_in_row(layout, *c).and_then(|u| u.parse().ok()))
            .unwrap_or(analysed_units)
            .to_mm(),
    };
    Some(raw.iter().map(|v| v * scale).collect())
}

/// The 2-D panel from the analysed axis and the other, at the file's rate.
fn planar_panel(
    axis: Axis,
    analysed_mm: &[f64],
    other_mm: &[f64],
    rate_hz: f64,
    warnings: &mut Vec<String>,
) -> Option<PlanarMeasures> {
    let (ap, ml) = match axis {
        Axis::Ap => (analysed_mm, other_mm),
        Axis::Ml => (other_mm, analysed_mm),
    };
    match planar_measures(ap, ml, rate_hz) {
        Ok(p) => Some(p),
        Err(e) => {
            warnings.push(format!("no 2-D measures: {e}"));
            None
        }
    }
}

/// The sample grid of the file: its gaps, its rate, and whether to fill them.
struct Grid<'a> {
    layout: &'a super::layout::Layout<'a>,
    gaps: &'a [super::rate::Gap],
    rate_hz: f64,
    fill: bool,
}

impl Grid<'_> {
    fn fill(
        &self,
        values: Vec<f64>,
        warnings: &mut Vec<String>,
    ) -> Result<Vec<f64>, RecordingError> {
        fill_gaps(
            values,
            self.gaps,
            self.layout,
            self.rate_hz,
            self.fill,
            warnings,
        )
    }
}

/// The AP column on the full sample grid with its short gaps interpolated
/// (when asked), or the error that says where the first gap is.
fn fill_gaps(
    ap: Vec<f64>,
    gaps: &[super::rate::Gap],
    layout: &super::layout::Layout<'_>,
    rate_hz: f64,
    fill: bool,
    warnings: &mut Vec<String>,
) -> Result<Vec<f64>, RecordingError> {
    let step_s = 1.0 / rate_hz;
    let mut grid = super::gaps::on_grid(ap, gaps, step_s, fill)?;
    if !fill {
        return Ok(grid);
    }
    // The file line of each grid sample: inserted ones take the line after the gap.
    let mut lines = Vec::with_capacity(grid.len());
    let mut next_gap = gaps.iter().peekable();
    for (i, (line, _)) in layout.rows.iter().enumerate() {
        lines.push(*line);
        if let Some(g) = next_gap.next_if(|g| g.after_row == i) {
            lines.extend(std::iter::repeat_n(g.line, g.missing));
        }
    }
    let (runs, filled, longest_s) =
        super::gaps::interpolate(&mut grid, step_s, |i| lines.get(i).copied().unwrap_or(0))?;
    if runs > 0 {
        warnings.push(format!(
            "filled {runs} gap(s), {filled} sample(s) in all (the longest {longest_s:.3} s), by linear interpolation"
        ));
    }
    Ok(grid)
}

/// Brings a mean-removed record to the analysis rate (band-limited, spec §7).
fn to_analysis_rate(
    cop: Vec<f64>,
    source_rate_hz: f64,
    warnings: &mut Vec<String>,
) -> Result<Vec<f64>, RecordingError> {
    if (source_rate_hz - ANALYSIS_RATE_HZ).abs() <= 1e-9 * ANALYSIS_RATE_HZ {
        return Ok(cop);
    }
    warnings.push(format!(
        "resampled from {source_rate_hz} Hz to {ANALYSIS_RATE_HZ} Hz (band-limited)"
    ));
    let mut y =
        resample(&cop, source_rate_hz, ANALYSIS_RATE_HZ).map_err(RecordingError::Resampling)?;
    remove_mean(&mut y);
    Ok(y)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn csv(n: usize, rate: f64, delim: &str, header: &str) -> String {
        let mut s = String::from(header);
        s.push('\n');
        for i in 0..n {
            let t = i as f64 / rate;
            let x = 3.0 * (t * 1.3).sin() + 0.5 * (t * 7.0).cos();
            s.push_str(&format!("{t:.4}{delim}{x:.5}{delim}{:.3}\n", x * 0.5));
        }
        s
    }

    #[test]
    fn reads_comma_csv_with_units_in_name() {
        let r = read_recording(
            &csv(3000, 100.0, ",", "time_s,cop_ap_mm,com_ap_mm"),
            &ReadOptions::default(),
        )
        .unwrap();
        assert_eq!(r.column, "cop_ap_mm");
        assert_eq!(r.units, Units::Mm);
        assert_eq!(r.units_source, UnitsSource::Header);
        assert_eq!(r.source_rate_hz, 100.0);
        assert_eq!(r.cop_ap_mm.len(), 3000);
        assert!(r.warnings.is_empty());
    }

    #[test]
    fn delimiters_and_decimal_comma() {
        for d in ["\t", ";", " ", "   "] {
            let r = read_recording(
                &csv(2000, 100.0, d, &format!("t{d}COP_AP{d}other")),
                &ReadOptions {
                    units: Some(Units::Mm),
                    ..Default::default()
                },
            )
            .unwrap();
            assert_eq!(r.column, "COP_AP");
            assert_eq!(r.cop_ap_mm.len(), 2000);
        }
        let text = "time;ap [cm]\n".to_string()
            + &(0..1500)
                .map(|i| {
                    format!(
                        "{},{:02};{}\n",
                        i / 100,
                        i % 100,
                        format!("{:.4}", (i as f64 * 0.01).sin() * 0.3).replace('.', ",")
                    )
                })
                .collect::<String>();
        let r = read_recording(&text, &ReadOptions::default()).unwrap();
        assert_eq!(r.units, Units::Cm);
        assert_eq!(r.source_rate_hz, 100.0);
    }

    #[test]
    fn column_by_number_and_name() {
        let text = csv(2000, 100.0, ",", "time,a,b");
        let o = ReadOptions {
            column: Some("3".into()),
            units: Some(Units::Mm),
            ..Default::default()
        };
        assert_eq!(read_recording(&text, &o).unwrap().column, "b");
        let o = ReadOptions {
            column: Some("A".into()),
            units: Some(Units::Mm),
            ..Default::default()
        };
        assert_eq!(read_recording(&text, &o).unwrap().column, "a");
        let e = read_recording(&text, &ReadOptions::default()).unwrap_err();
        assert!(matches!(e, RecordingError::AmbiguousColumn { .. }), "{e}");
        let o = ReadOptions {
            column: Some("zz".into()),
            ..Default::default()
        };
        assert!(matches!(
            read_recording(&text, &o),
            Err(RecordingError::ColumnNotFound { .. })
        ));
    }

    #[test]
    fn precise_errors() {
        let good = csv(2000, 100.0, ",", "time_s,cop_ap_mm,com_ap_mm");
        let mut rows: Vec<String> = good.lines().map(String::from).collect();
        let with = |line: usize, new: &str| {
            let mut r = rows.clone();
            r[line - 1] = new.to_string();
            read_recording(&r.join("\n"), &ReadOptions::default()).unwrap_err()
        };
        assert_eq!(
            with(5, "0.03,abc,1"),
            RecordingError::NotANumber {
                line: 5,
                column: 2,
                name: "cop_ap_mm".into(),
                value: "abc".into()
            }
        );
        assert_eq!(
            with(6, "0.04,,1"),
            RecordingError::BlankCell {
                line: 6,
                column: 2,
                name: "cop_ap_mm".into()
            }
        );
        assert!(matches!(
            with(7, "0.05,NaN,1"),
            RecordingError::NotFinite {
                line: 7,
                column: 2,
                ..
            }
        ));
        assert!(matches!(
            with(8, "0.01,1.0,1"),
            RecordingError::TimeNotIncreasing { line: 8, .. }
        ));
        assert!(matches!(
            with(9, "0.078,1.0,1"),
            RecordingError::IrregularTime { line: 9, .. }
        ));
        assert!(matches!(
            with(10, "0.08"),
            RecordingError::ShortRow { line: 10, .. }
        ));
        rows.truncate(500);
        let e = read_recording(&rows.join("\n"), &ReadOptions::default()).unwrap_err();
        assert!(
            matches!(e, RecordingError::TooShort { samples: 499, .. }),
            "{e}"
        );
        assert_eq!(
            read_recording("", &ReadOptions::default()),
            Err(RecordingError::Empty)
        );
        assert_eq!(
            read_recording("time_s,cop_ap_mm\n", &ReadOptions::default()),
            Err(RecordingError::Empty)
        );
        assert_eq!(
            read_recording("1.0\n2.0\n", &ReadOptions::default()),
            Err(RecordingError::RateUnknown)
        );
    }

    #[test]
    fn implausible_units_suggest_the_right_ones() {
        // Metres read as mm: RMS ~ 0.002 mm.
        let mut s = String::from("time,cop_ap\n");
        for i in 0..2000 {
            s.push_str(&format!(
                "{},{}\n",
                i as f64 / 100.0,
                0.2 + 0.003 * (i as f64 * 0.05).sin()
            ));
        }
        let e = read_recording(&s, &ReadOptions::default()).unwrap_err();
        match e {
            RecordingError::ImplausibleSway { hint, .. } => {
                assert!(hint.contains("units=m"), "{hint}")
            }
            other => panic!("{other}"),
        }
        let r = read_recording(
            &s,
            &ReadOptions {
                units: Some(Units::M),
                ..Default::default()
            },
        )
        .unwrap();
        assert_eq!(r.units, Units::M);
    }

    /// 60 s at 100 Hz of a 2-cm-RMS sway written with `fmt(t_s, x)`.
    fn lines(fmt: impl Fn(f64, f64) -> String) -> String {
        (0..6000)
            .map(|i| {
                let t = i as f64 / 100.0;
                fmt(t, 0.3 * (t * 1.3).sin() + 0.1 * (t * 7.0).cos())
            })
            .collect::<Vec<_>>()
            .join("\n")
    }

    #[test]
    fn millisecond_time_from_the_header_or_the_steps() {
        let body = lines(|t, x| format!("{:.0},{x:.5}", t * 1000.0));
        for header in ["time_ms,cop_ap_cm", "Time[ms],cop_ap_cm"] {
            let r = read_recording(&format!("{header}\n{body}"), &ReadOptions::default()).unwrap();
            assert_eq!(r.source_rate_hz, 100.0, "{header}");
            assert_eq!(r.duration_s, 60.0);
            assert!(r.warnings.is_empty(), "{:?}", r.warnings);
        }
        // `time` in steps of 10: 0.1 Hz in seconds, 100 Hz in ms (warned).
        let r =
            read_recording(&format!("time,cop_ap_cm\n{body}"), &ReadOptions::default()).unwrap();
        assert_eq!(r.source_rate_hz, 100.0);
        assert!(
            r.warnings.iter().any(|w| w.contains("read as ms")),
            "{:?}",
            r.warnings
        );
        // An explicit choice wins.
        let o = ReadOptions {
            time_units: Some(TimeUnits::Ms),
            ..Default::default()
        };
        assert!(
            read_recording(&format!("time,cop_ap_cm\n{body}"), &o)
                .unwrap()
                .warnings
                .is_empty()
        );
    }

    #[test]
    fn a_cm_file_without_units_is_refused_and_names_cm() {
        let body = lines(|t, x| format!("{t:.2} {:.5} {x:.5}", x * 0.5));
        let e =
            read_recording(&format!("time ML AP\n{body}"), &ReadOptions::default()).unwrap_err();
        match e {
            RecordingError::ImplausibleSway { hint, .. } => {
                assert_eq!(hint, "if the column is in cm, pass units=cm")
            }
            other => panic!("{other}"),
        }
        let o = ReadOptions {
            units: Some(Units::Cm),
            ..Default::default()
        };
        let r = read_recording(&format!("time ML AP\n{body}"), &o).unwrap();
        assert_eq!(r.column, "AP");
        // An explicit mm is taken as said, with a warning.
        let o = ReadOptions {
            units: Some(Units::Mm),
            ..Default::default()
        };
        let r = read_recording(&format!("time ML AP\n{body}"), &o).unwrap();
        assert!(
            r.warnings
                .iter()
                .any(|w| w.contains("outside the 0.5–50 mm")),
            "{:?}",
            r.warnings
        );
    }

    #[test]
    fn preamble_units_row_zeit_and_txy() {
        let body = lines(|t, x| format!("{t:.2};{x:.5};{:.5}", x * 0.5).replace('.', ","));
        let text =
            format!("Subject: 17\nDate: 2024-03-01 10:00\nZeit [s];COPx;COPy\ns;cm;cm\n{body}");
        let r = read_recording(&text, &ReadOptions::default()).unwrap();
        assert_eq!(r.time_column.as_deref(), Some("Zeit [s]"));
        assert_eq!(r.column, "COPx");
        assert_eq!(r.units, Units::Cm);
        assert_eq!(r.units_source, UnitsSource::Header);
        assert_eq!(r.samples, 6000);
        assert!(
            r.warnings
                .iter()
                .any(|w| w == "skipped 2 line(s) before the header (lines 1–2)"),
            "{:?}",
            r.warnings
        );
        let txy = format!(
            "t,x,y\n{}",
            lines(|t, x| format!("{t:.2},{x:.5},{:.5}", x * 0.5))
        );
        let r = read_recording(
            &txy,
            &ReadOptions {
                units: Some(Units::Cm),
                ..Default::default()
            },
        )
        .unwrap();
        assert_eq!(r.column, "x");
        let r = read_recording(
            &txy,
            &ReadOptions {
                units: Some(Units::Cm),
                column: Some("y".into()),
                ..Default::default()
            },
        )
        .unwrap();
        assert!(
            r.warnings.iter().any(|w| w.contains("looks medio-lateral")),
            "{:?}",
            r.warnings
        );
    }

    #[test]
    fn a_windows_1252_byte_in_an_unused_column_is_decoded_and_reported() {
        let mut bytes = b"time_s,cop_ap_cm,note\n".to_vec();
        for (i, l) in lines(|t, x| format!("{t:.2},{x:.5},ok"))
            .lines()
            .enumerate()
        {
            bytes.extend_from_slice(l.as_bytes());
            if i == 3 {
                bytes.extend_from_slice(b" \xe9"); // 'é' in Windows-1252
            }
            bytes.push(b'\n');
        }
        let r = read_recording_bytes(&bytes, &ReadOptions::default()).unwrap();
        assert_eq!(r.samples, 6000);
        assert!(
            r.warnings
                .iter()
                .any(|w| w == "not UTF-8 (first at line 5): decoded as Windows-1252"),
            "{:?}",
            r.warnings
        );
        assert!(matches!(
            read_recording_bytes(b"time\x00,1", &ReadOptions::default()),
            Err(RecordingError::NotText { offset: 4, line: 1 })
        ));
    }

    #[test]
    fn resamples_other_rates() {
        let r = read_recording(
            &csv(20_000, 1000.0, ",", "time_s,cop_ap_mm,x"),
            &ReadOptions::default(),
        )
        .unwrap();
        assert_eq!(r.source_rate_hz, 1000.0);
        assert_eq!(r.cop_ap_mm.len(), 2000);
        assert!(r.warnings.iter().any(|w| w.contains("resampled")));
        let e = read_recording(
            &csv(2000, 100.0, ",", "time_s,cop_ap_mm,x"),
            &ReadOptions {
                rate_hz: Some(50.0),
                ..Default::default()
            },
        )
        .unwrap_err();
        assert!(matches!(e, RecordingError::RateMismatch { .. }));
    }
}
