//! The text's layout: delimiter, decimal mark, header or none (the first
//! data-bearing line decides; `#` lines are comments).

use super::error::RecordingError;

/// How cells are separated.
#[derive(Clone, Copy, PartialEq)]
pub(super) enum Delim {
    Char(char),
    Whitespace,
}

/// The cells of one line.
pub(super) fn split_line(line: &str, d: Delim) -> Vec<&str> {
    match d {
        Delim::Char(c) => line.split(c).map(str::trim).collect(),
        Delim::Whitespace => line.split_whitespace().collect(),
    }
}

/// A cell as a number (decimal commas where the delimiter allows them).
pub(super) fn parse_cell(cell: &str, decimal_comma: bool) -> Option<f64> {
    let c = cell.trim().trim_matches('"');
    if decimal_comma && c.contains(',') {
        c.replace(',', ".").parse().ok()
    } else {
        c.parse().ok()
    }
}

/// The layout of a recording's text and its data lines (numbered from 1).
pub(super) struct Layout<'a> {
    pub delim: Delim,
    pub decimal_comma: bool,
    pub has_header: bool,
    /// Column names: the header's, or `column N`.
    pub names: Vec<String>,
    /// Units a row under the header gives per column (`s, cm, cm`).
    pub units_row: Vec<Option<String>>,
    /// The data lines after the header, with their line numbers.
    pub rows: Vec<(usize, &'a str)>,
    /// Lines before the header that were skipped (`Subject: 17`, `Date: …`):
    /// how many, and the first and last line numbers.
    pub preamble: Option<(usize, usize, usize)>,
}

impl<'a> Layout<'a> {
    /// The same layout over some of its rows (one trial of a split file).
    pub(super) fn part(&self, rows: std::ops::Range<usize>) -> Layout<'a> {
        Layout {
            delim: self.delim,
            decimal_comma: self.decimal_comma,
            has_header: self.has_header,
            names: self.names.clone(),
            units_row: self.units_row.clone(),
            rows: self.rows[rows].to_vec(),
            preamble: self.preamble,
        }
    }
}

/// The delimiter a line uses: tab, else `;`, else `,`, else white space.
fn delimiter_of(line: &str) -> Delim {
    if line.contains('\t') {
        Delim::Char('\t')
    } else if line.contains(';') {
        Delim::Char(';')
    } else if line.contains(',') {
        Delim::Char(',')
    } else {
        Delim::Whitespace
    }
}

/// True when every cell of `line` is a number under `delim`.
fn is_numeric_row(line: &str, delim: Delim) -> bool {
    let decimal_comma = delim != Delim::Char(',');
    let cells = split_line(line, delim);
    !cells.is_empty() && cells.iter().all(|c| parse_cell(c, decimal_comma).is_some())
}

/// A cell that names a unit (`s`, `ms`, `cm`, `[N]`, `Nm`, `N.mm`, `N·cm`…),
/// as a units row has.
fn unit_token(cell: &str) -> Option<String> {
    let c = cell
        .trim()
        .trim_matches(|ch| matches!(ch, '"' | '[' | ']' | '(' | ')'))
        .trim();
    const UNITS: [&str; 16] = [
        "s", "ms", "us", "µs", "sec", "mm", "cm", "m", "n", "nm", "n.m", "n*m", "deg", "%", "v",
        "kg",
    ];
    let moment = c.parse::<super::units::MomentUnits>().is_ok();
    (moment || UNITS.contains(&c.to_lowercase().as_str())).then(|| c.to_lowercase())
}

/// Detects delimiter, preamble, header and units row. The data start at the
/// first line whose cells are all numbers; the non-numeric line right above
/// is the header (or, when all its cells are units, the units row under it);
/// lines above the header are a preamble, skipped and reported.
///
/// A file split on a column of text labels has no all-numeric row: its
/// header is then the first line with a cell named `header_cell` (the
/// split column's name), when one is.
pub(super) fn detect_layout_with<'a>(
    text: &'a str,
    header_cell: Option<&str>,
) -> Result<Layout<'a>, RecordingError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let lines: Vec<(usize, &str)> = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim_end_matches('\r')))
        .filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'))
        .collect();
    if lines.is_empty() {
        return Err(RecordingError::Empty);
    }
    let named_header = header_cell.and_then(|name| {
        let name = name.trim().to_lowercase();
        lines.iter().position(|(_, l)| {
            split_line(l, delimiter_of(l))
                .iter()
                .any(|c| c.trim_matches('"').to_lowercase() == name)
        })
    });
    let units_below = |h: usize| {
        lines.get(h + 1).is_some_and(|(_, l)| {
            let cells = split_line(l, delimiter_of(l));
            !cells.is_empty() && cells.iter().all(|c| unit_token(c).is_some())
        })
    };
    let data_start = named_header
        .map(|h| h + 1 + usize::from(units_below(h)))
        .filter(|&d| d < lines.len())
        .or_else(|| {
            lines
                .iter()
                .position(|(_, l)| is_numeric_row(l, delimiter_of(l)))
        })
        // No numeric line at all: the first line is the header of no data,
        // or data with a bad cell; the rows stage says which.
        .unwrap_or(1.min(lines.len()));
    let delim = delimiter_of(lines.get(data_start).map_or(lines[0].1, |(_, l)| *l));
    let decimal_comma = delim != Delim::Char(',');
    let mut header_at = data_start.checked_sub(1);
    let mut units_row = Vec::new();
    if let Some(h) = header_at {
        let cells = split_line(lines[h].1, delim);
        let units: Vec<Option<String>> = cells.iter().map(|c| unit_token(c)).collect();
        if h >= 1 && !units.is_empty() && units.iter().all(Option::is_some) {
            units_row = units;
            header_at = Some(h - 1);
        }
    }
    let names: Vec<String> = match header_at {
        Some(h) => split_line(lines[h].1, delim)
            .iter()
            .map(|c| c.trim_matches('"').to_string())
            .collect(),
        None => (1..=split_line(lines[data_start].1, delim).len())
            .map(|i| format!("column {i}"))
            .collect(),
    };
    Ok(Layout {
        delim,
        decimal_comma,
        has_header: header_at.is_some(),
        names,
        units_row,
        rows: lines[data_start..].to_vec(),
        preamble: header_at
            .filter(|h| *h > 0)
            .map(|h| (h, lines[0].0, lines[h - 1].0)),
    })
}

/// Recording text from bytes: UTF-8, else Windows-1252 (as many lab PCs
/// export), with a warning; bytes with NUL are not text.
pub fn decode_text(
    bytes: &[u8],
) -> Result<(std::borrow::Cow<'_, str>, Option<String>), RecordingError> {
    if let Some(offset) = bytes.iter().position(|b| *b == 0) {
        let line = bytes[..offset].iter().filter(|b| **b == b'\n').count() + 1;
        return Err(RecordingError::NotText { offset, line });
    }
    if let Ok(s) = std::str::from_utf8(bytes) {
        return Ok((std::borrow::Cow::Borrowed(s), None));
    }
    let offset = std::str::from_utf8(bytes)
        .err()
        .map_or(0, |e| e.valid_up_to());
    let line = bytes[..offset].iter().filter(|b| **b == b'\n').count() + 1;
    let (text, _, _) = encoding_rs::WINDOWS_1252.decode(bytes);
    Ok((
        text,
        Some(format!(
            "not UTF-8 (first at line {line}): decoded as Windows-1252"
        )),
    ))
}
