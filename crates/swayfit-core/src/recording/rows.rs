//! Reading the time and value cells of every data row, with the line and
//! column of the first bad cell.

use super::error::RecordingError;
use super::layout::{Layout, parse_cell, split_line};

/// The values of the columns read, as written, and the time stamps with
/// their line numbers.
#[derive(Clone)]
pub(super) struct Samples {
    /// One vector per column asked for, in the order asked.
    pub values: Vec<Vec<f64>>,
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

/// Every row's values of `columns` (and time, strictly increasing). A
/// column asked for with `true` keeps a blank or non-finite cell as NaN,
/// for [`super::gaps`] to interpolate or refuse.
pub(super) fn parse_rows(
    layout: &Layout<'_>,
    time_column: Option<usize>,
    columns: &[(usize, bool)],
) -> Result<Samples, RecordingError> {
    let needed = columns
        .iter()
        .map(|c| c.0)
        .chain(time_column)
        .max()
        .map_or(1, |m| m + 1);
    let mut values: Vec<Vec<f64>> = columns
        .iter()
        .map(|_| Vec::with_capacity(layout.rows.len()))
        .collect();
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
        for (&(col, missing_allowed), column) in columns.iter().zip(values.iter_mut()) {
            match cell(layout, &cells, line, col) {
                Ok(v) => column.push(v),
                Err(RecordingError::BlankCell { .. } | RecordingError::NotFinite { .. })
                    if missing_allowed =>
                {
                    column.push(f64::NAN)
                }
                Err(e) => return Err(e),
            }
        }
        if let Some(tc) = time_column {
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
    if layout.rows.is_empty() {
        return Err(RecordingError::Empty);
    }
    Ok(Samples { values, time })
}
