//! The text stages of reading a recording: the columns named, the axes
//! chosen, the rows read (an even clock for boards), the units and the
//! gaps, for one trial of a CSV/TSV file.

use super::axis::{Axis, PlateAxes};
use super::columns::is_time_name;
use super::error::RecordingError;
use super::plate_columns::{
    AxisColumns, CopSource, Frame, analysed_axis, numbered_plates, other_axis,
};
use super::types::{MAX_COLUMN_NAME_CHARS, MAX_NAMED_COLUMNS, ReadOptions};
use super::units::{Units, UnitsSource, resolve_units, units_from_name};

/// A headerless file's columns named as given (a file with a header
/// keeps its own: names given over it are refused).
pub(super) fn name_columns<'a>(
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
pub(super) fn plates_note(names: &[String], axes: &Axes, opts: &ReadOptions) -> Option<String> {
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

/// The unit a row under the header gives column `col`, if any.
pub(super) fn unit_in_row<'a>(
    layout: &'a super::layout::Layout<'_>,
    col: usize,
) -> Option<&'a str> {
    layout.units_row.get(col).and_then(|u| u.as_deref())
}

/// What the layout stage skipped or assumed.
pub(super) fn layout_warnings(layout: &super::layout::Layout<'_>) -> Vec<String> {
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
pub(super) struct Axes {
    pub(super) time: Option<usize>,
    pub(super) analysed: AxisColumns,
    pub(super) other: Option<AxisColumns>,
}

impl Axes {
    /// The value columns to read: the analysed axis' (NaN kept only when
    /// gaps are filled) and the other's (NaN always kept: a gap there drops
    /// the 2-D panel, not the recording).
    pub(super) fn wanted(&self, fill: bool) -> Vec<(usize, bool)> {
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
pub(super) fn choose_axes(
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
pub(super) fn axis_values(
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
pub(super) fn check_on_plate(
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
pub(super) fn axis_warnings(axis: &AxisColumns, plate_axes: PlateAxes, warnings: &mut Vec<String>) {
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
pub(super) fn looks_like(name: &str, axis: Axis, plate_axes: PlateAxes) -> bool {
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
pub(super) fn axis_units(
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
pub(super) fn other_series(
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

/// The sample grid of the file: its gaps, its rate, and whether to fill them.
pub(super) struct Grid<'a> {
    pub(super) layout: &'a super::layout::Layout<'a>,
    pub(super) gaps: &'a [super::rate::Gap],
    pub(super) rate_hz: f64,
    pub(super) fill: bool,
}

impl Grid<'_> {
    pub(super) fn fill(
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
pub(super) fn fill_gaps(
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
