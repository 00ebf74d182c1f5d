//! Reading the time and AP cells of every data row, with the line and
//! column of the first bad cell.

use super::columns::Columns;
use super::error::RecordingError;
use super::layout::{Layout, parse_cell, split_line};

/// The AP values as written and the time stamps with their line numbers.
pub(super) struct Samples {
    pub ap: Vec<f64>,
    pub time: Vec<(usize, f64)>,
}

/// One cell as a finite number, or the error that says where and what.
fn cell(
    layout: &Layout<'_>,
    cells: &[&str],
    line: usize,
    col: usize,
) -> Result<f64, RecordingError> {
    let raw = cells[col];
    let name = layout.names[col].clone();
    if raw.trim().is_empty() {
        return Err(RecordingError::BlankCell {
            line,
            column: col + 1,
            name,
        });
    }
    match parse_cell(raw, layout.decimal_comma) {
        Some(v) if v.is_finite() => Ok(v),
        Some(_) => Err(RecordingError::NotFinite {
            line,
            column: col + 1,
            name,
            value: raw.to_string(),
        }),
        None => {
            let lower = raw.trim().to_ascii_lowercase();
            if matches!(
                lower.as_str(),
                "nan" | "na" | "n/a" | "inf" | "-inf" | "null"
            ) {
                Err(RecordingError::NotFinite {
                    line,
                    column: col + 1,
                    name,
                    value: raw.to_string(),
                })
            } else {
                Err(RecordingError::NotANumber {
                    line,
                    column: col + 1,
                    name,
                    value: raw.chars().take(40).collect(),
                })
            }
        }
    }
}

/// Every row's AP value (and time, strictly increasing). With
/// `missing_ap_allowed` a blank or non-finite AP cell is kept as NaN, for
/// [`super::gaps`] to interpolate or refuse.
pub(super) fn parse_rows(
    layout: &Layout<'_>,
    cols: &Columns,
    missing_ap_allowed: bool,
) -> Result<Samples, RecordingError> {
    let needed = cols.ap.max(cols.time.unwrap_or(0)) + 1;
    let mut ap = Vec::with_capacity(layout.rows.len());
    let mut time: Vec<(usize, f64)> = Vec::new();
    for &(line, l) in &layout.rows {
        let cells = split_line(l, layout.delim);
        if cells.len() < needed {
            return Err(RecordingError::ShortRow {
                line,
                found: cells.len(),
                needed,
            });
        }
        match cell(layout, &cells, line, cols.ap) {
            Ok(v) => ap.push(v),
            Err(RecordingError::BlankCell { .. } | RecordingError::NotFinite { .. })
                if missing_ap_allowed =>
            {
                ap.push(f64::NAN)
            }
            Err(e) => return Err(e),
        }
        if let Some(tc) = cols.time {
            let t = cell(layout, &cells, line, tc)?;
            if let Some(&(_, prev)) = time.last()
                && t <= prev
            {
                return Err(RecordingError::TimeNotIncreasing {
                    line,
                    previous: prev,
                    value: t,
                });
            }
            time.push((line, t));
        }
    }
    if ap.is_empty() {
        return Err(RecordingError::Empty);
    }
    Ok(Samples { ap, time })
}
