//! Parsing of COP text files.
//!
//! Auto-detection, in order (documented in the README):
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
//!   else assumed mm with a warning; an implausible sway magnitude is an
//!   error that names the units that would fit.

use super::{ANALYSIS_RATE_HZ, resample::resample};
use crate::measures::{MIN_SEGMENT_S, Protocol, ProtocolKind, remove_mean};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// Length unit of a COP column.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, utoipa::ToSchema)]
#[schema(example = json!("cm"))]
#[serde(rename_all = "lowercase")]
pub enum Units {
    Mm,
    Cm,
    M,
}

impl Units {
    /// Multiplier to millimetres.
    pub fn to_mm(self) -> f64 {
        match self {
            Units::Mm => 1.0,
            Units::Cm => 10.0,
            Units::M => 1000.0,
        }
    }

    /// Wire name.
    pub fn as_str(self) -> &'static str {
        match self {
            Units::Mm => "mm",
            Units::Cm => "cm",
            Units::M => "m",
        }
    }
}

impl fmt::Display for Units {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for Units {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim().to_ascii_lowercase().as_str() {
            "mm" => Ok(Units::Mm),
            "cm" => Ok(Units::Cm),
            "m" => Ok(Units::M),
            _ => Err(format!("unknown units '{s}': expected mm, cm or m")),
        }
    }
}

/// Where the units came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, utoipa::ToSchema)]
#[schema(example = json!("header"))]
#[serde(rename_all = "lowercase")]
pub enum UnitsSource {
    /// The column's header named them.
    Header,
    /// The caller gave them.
    Given,
    /// Nothing said; millimetres were assumed.
    Assumed,
}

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
}

/// A recording read and brought to the analysis rate.
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct Recording {
    /// AP centre of pressure, mm, mean removed, at `rate_hz`.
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
    /// The AP column used.
    pub column: String,
    /// Units of that column.
    pub units: Units,
    /// Where the units came from.
    pub units_source: UnitsSource,
    /// The time column used, if any.
    pub time_column: Option<String>,
    /// Things the caller should know (assumed units, resampling…).
    pub warnings: Vec<String>,
}

/// Why a recording cannot be read. Lines and columns count from 1.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RecordingError {
    #[error("the recording is empty: send a CSV/TSV text with one sample per line")]
    Empty,
    #[error(
        "line {line}, column {column} ('{name}'): '{value}' is not a number; every cell of the time and AP columns must be numeric"
    )]
    NotANumber {
        line: usize,
        column: usize,
        name: String,
        value: String,
    },
    #[error("line {line}, column {column} ('{name}') is blank; remove the row or fill the gap")]
    BlankCell {
        line: usize,
        column: usize,
        name: String,
    },
    #[error(
        "line {line}, column {column} ('{name}') is '{value}', not a finite number; gaps in the recording must be removed or filled before upload"
    )]
    NotFinite {
        line: usize,
        column: usize,
        name: String,
        value: String,
    },
    #[error("line {line} has {found} cells but column {needed} is needed")]
    ShortRow {
        line: usize,
        found: usize,
        needed: usize,
    },
    #[error(
        "line {line}: time {value} s does not increase (previous {previous} s); the time column must be strictly increasing"
    )]
    TimeNotIncreasing {
        line: usize,
        previous: f64,
        value: f64,
    },
    #[error(
        "line {line}: time step {step_s} s differs from the usual {expected_s} s; the recording must be sampled at a constant rate without gaps"
    )]
    IrregularTime {
        line: usize,
        step_s: f64,
        expected_s: f64,
    },
    #[error(
        "no time column found and no rate given: add a time column (e.g. 'time_s') or pass rate (Hz)"
    )]
    RateUnknown,
    #[error("rate {given_hz} Hz was given but the time column says {from_time_hz} Hz")]
    RateMismatch { given_hz: f64, from_time_hz: f64 },
    #[error("rate {0} Hz is invalid: it must be a positive number of samples per second")]
    InvalidRate(f64),
    #[error("column '{requested}' not found; the columns are: {available}")]
    ColumnNotFound {
        requested: String,
        available: String,
    },
    #[error(
        "cannot tell which column is anterior-posterior COP among: {available}; pass column (a name or a number from 1)"
    )]
    AmbiguousColumn { available: String },
    #[error(
        "only {samples} samples ({duration_s:.2} s); at least {min_s} s of recording is needed"
    )]
    TooShort {
        samples: usize,
        duration_s: f64,
        min_s: f64,
    },
    #[error(
        "the AP sway has an RMS of {rms_mm:.4} mm taking the column as {units}, implausible for quiet standing (0.05–100 mm); {hint}"
    )]
    ImplausibleSway {
        rms_mm: f64,
        units: Units,
        hint: String,
    },
    #[error("{0}")]
    Resampling(String),
}

impl RecordingError {
    /// Stable short code of the error kind (used as the problem type on the API).
    pub fn code(&self) -> &'static str {
        match self {
            RecordingError::Empty => "empty-recording",
            RecordingError::NotANumber { .. } => "not-a-number",
            RecordingError::BlankCell { .. } => "blank-cell",
            RecordingError::NotFinite { .. } => "not-finite",
            RecordingError::ShortRow { .. } => "short-row",
            RecordingError::TimeNotIncreasing { .. } => "time-not-increasing",
            RecordingError::IrregularTime { .. } => "irregular-time",
            RecordingError::RateUnknown => "rate-unknown",
            RecordingError::RateMismatch { .. } => "rate-mismatch",
            RecordingError::InvalidRate(_) => "invalid-rate",
            RecordingError::ColumnNotFound { .. } => "column-not-found",
            RecordingError::AmbiguousColumn { .. } => "ambiguous-column",
            RecordingError::TooShort { .. } => "recording-too-short",
            RecordingError::ImplausibleSway { .. } => "implausible-units",
            RecordingError::Resampling(_) => "resampling-failed",
        }
    }

    /// True for syntax errors (malformed text), false for well-formed but unusable data.
    pub fn is_malformed(&self) -> bool {
        matches!(
            self,
            RecordingError::Empty
                | RecordingError::NotANumber { .. }
                | RecordingError::BlankCell { .. }
                | RecordingError::ShortRow { .. }
        )
    }

    /// (line, column) the error points at, both from 1.
    pub fn location(&self) -> (Option<usize>, Option<usize>) {
        match self {
            RecordingError::NotANumber { line, column, .. }
            | RecordingError::BlankCell { line, column, .. }
            | RecordingError::NotFinite { line, column, .. } => (Some(*line), Some(*column)),
            RecordingError::ShortRow { line, .. }
            | RecordingError::TimeNotIncreasing { line, .. }
            | RecordingError::IrregularTime { line, .. } => (Some(*line), None),
            _ => (None, None),
        }
    }
}

fn normalise(name: &str) -> String {
    // Drop a bracketed or parenthesised unit and any non-alphanumerics.
    let base = match name.find(['[', '(']) {
        Some(i) => &name[..i],
        None => name,
    };
    base.chars()
        .filter(|c| c.is_ascii_alphanumeric())
        .collect::<String>()
        .to_ascii_lowercase()
}

fn tokens(name: &str) -> Vec<String> {
    name.split(|c: char| !c.is_ascii_alphanumeric())
        .filter(|t| !t.is_empty())
        .map(|t| t.to_ascii_lowercase())
        .collect()
}

fn is_time_name(name: &str) -> bool {
    let n = normalise(name);
    matches!(
        n.as_str(),
        "time" | "t" | "times" | "timesec" | "sec" | "seconds" | "s" | "tsec" | "timestamp"
    ) || tokens(name).first().is_some_and(|t| t == "time")
}

fn units_from_name(name: &str) -> Option<Units> {
    if let (Some(a), Some(b)) = (name.find(['[', '(']), name.rfind([']', ')']))
        && b > a
        && let Ok(u) = name[a + 1..b].parse()
    {
        return Some(u);
    }
    let t = tokens(name);
    if t.len() >= 2
        && let Some(u) = t.last().and_then(|s| s.parse().ok())
    {
        return Some(u);
    }
    None
}

fn list_columns(names: &[String]) -> String {
    let shown: Vec<String> = names
        .iter()
        .take(20)
        .enumerate()
        .map(|(i, n)| format!("{} '{}'", i + 1, n))
        .collect();
    let mut s = shown.join(", ");
    if names.len() > 20 {
        s.push_str(&format!(", … ({} columns in all)", names.len()));
    }
    s
}

#[derive(Clone, Copy, PartialEq)]
enum Delim {
    Char(char),
    Whitespace,
}

fn split_line(line: &str, d: Delim) -> Vec<&str> {
    match d {
        Delim::Char(c) => line.split(c).map(str::trim).collect(),
        Delim::Whitespace => line.split_whitespace().collect(),
    }
}

fn parse_cell(cell: &str, decimal_comma: bool) -> Option<f64> {
    let c = cell.trim().trim_matches('"');
    if decimal_comma && c.contains(',') {
        c.replace(',', ".").parse().ok()
    } else {
        c.parse().ok()
    }
}

fn choose_ap_column(names: &[String], time_col: Option<usize>) -> Result<usize, RecordingError> {
    let candidates: Vec<usize> = (0..names.len()).filter(|&i| Some(i) != time_col).collect();
    if let Some(&i) = candidates
        .iter()
        .find(|&&i| tokens(&names[i]).iter().any(|t| t == "ap"))
    {
        return Ok(i);
    }
    if let Some(&i) = candidates.iter().find(|&&i| {
        let n = normalise(&names[i]);
        n.starts_with("cop") && n.ends_with('x')
    }) {
        return Ok(i);
    }
    if candidates.len() == 1 {
        return Ok(candidates[0]);
    }
    Err(RecordingError::AmbiguousColumn {
        available: list_columns(names),
    })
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

/// Reads a recording from CSV/TSV text (see the module docs for the rules).
pub fn read_recording(text: &str, opts: &ReadOptions) -> Result<Recording, RecordingError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim_end_matches('\r')))
        .filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'))
        .peekable();
    let &(_, first) = lines.peek().ok_or(RecordingError::Empty)?;
    let delim = if first.contains('\t') {
        Delim::Char('\t')
    } else if first.contains(';') {
        Delim::Char(';')
    } else if first.contains(',') {
        Delim::Char(',')
    } else {
        Delim::Whitespace
    };
    let decimal_comma = delim != Delim::Char(',');
    let first_cells = split_line(first, delim);
    let has_header = first_cells
        .iter()
        .any(|c| parse_cell(c, decimal_comma).is_none());
    let names: Vec<String> = if has_header {
        lines.next();
        first_cells
            .iter()
            .map(|c| c.trim_matches('"').to_string())
            .collect()
    } else {
        (1..=first_cells.len())
            .map(|i| format!("column {i}"))
            .collect()
    };

    if let Some(r) = opts.rate_hz
        && !(r.is_finite() && r > 0.0)
    {
        return Err(RecordingError::InvalidRate(r));
    }
    let mut time_col = if has_header {
        names.iter().position(|n| is_time_name(n))
    } else if opts.rate_hz.is_none() && names.len() >= 2 {
        Some(0)
    } else {
        None
    };

    let ap_col = match &opts.column {
        Some(req) => {
            let req_t = req.trim();
            if let Ok(k) = req_t.parse::<usize>() {
                if k == 0 || k > names.len() {
                    return Err(RecordingError::ColumnNotFound {
                        requested: req.clone(),
                        available: list_columns(&names),
                    });
                }
                k - 1
            } else {
                names
                    .iter()
                    .position(|n| n.eq_ignore_ascii_case(req_t))
                    .or_else(|| {
                        let want = normalise(req_t);
                        names.iter().position(|n| normalise(n) == want)
                    })
                    .ok_or_else(|| RecordingError::ColumnNotFound {
                        requested: req.clone(),
                        available: list_columns(&names),
                    })?
            }
        }
        None => choose_ap_column(&names, time_col)?,
    };
    if time_col == Some(ap_col) {
        time_col = None;
    }
    if time_col.is_none() && opts.rate_hz.is_none() {
        return Err(RecordingError::RateUnknown);
    }

    let mut ap = Vec::new();
    let mut time: Vec<(usize, f64)> = Vec::new();
    let needed = ap_col.max(time_col.unwrap_or(0)) + 1;
    let cell = |cells: &[&str], line: usize, col: usize| -> Result<f64, RecordingError> {
        let raw = cells[col];
        let name = names[col].clone();
        if raw.trim().is_empty() {
            return Err(RecordingError::BlankCell {
                line,
                column: col + 1,
                name,
            });
        }
        match parse_cell(raw, decimal_comma) {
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
    };
    for (line, l) in lines {
        let cells = split_line(l, delim);
        if cells.len() < needed {
            return Err(RecordingError::ShortRow {
                line,
                found: cells.len(),
                needed,
            });
        }
        ap.push(cell(&cells, line, ap_col)?);
        if let Some(tc) = time_col {
            let t = cell(&cells, line, tc)?;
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

    let mut warnings = Vec::new();
    let rate_from_time = if time.len() >= 2 {
        let steps: Vec<f64> = time.windows(2).map(|w| w[1].1 - w[0].1).collect();
        let span = time[time.len() - 1].1 - time[0].1;
        let mean_step = span / (time.len() - 1) as f64;
        for (i, &s) in steps.iter().enumerate() {
            if (s - mean_step).abs() > 0.25 * mean_step {
                return Err(RecordingError::IrregularTime {
                    line: time[i + 1].0,
                    step_s: s,
                    expected_s: mean_step,
                });
            }
        }
        Some(1.0 / mean_step)
    } else {
        None
    };
    let source_rate = match (opts.rate_hz, rate_from_time) {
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

    let duration_s = ap.len() as f64 / source_rate;
    let min_s = opts.min_duration_s.unwrap_or(MIN_SEGMENT_S);
    if duration_s + 1e-9 < min_s {
        return Err(RecordingError::TooShort {
            samples: ap.len(),
            duration_s,
            min_s,
        });
    }

    let column = names[ap_col].clone();
    let header_units = units_from_name(&column);
    let (units, units_source) = match (opts.units, header_units) {
        (Some(g), Some(h)) => {
            if g != h {
                warnings.push(format!(
                    "the header says {h} for '{column}' but units={g} was given; using {g}"
                ));
            }
            (g, UnitsSource::Given)
        }
        (Some(g), None) => (g, UnitsSource::Given),
        (None, Some(h)) => (h, UnitsSource::Header),
        (None, None) => {
            warnings.push(format!(
                "no units in the header of '{column}' and none given; assumed mm"
            ));
            (Units::Mm, UnitsSource::Assumed)
        }
    };
    let scale = units.to_mm();
    let mut cop: Vec<f64> = ap.iter().map(|v| v * scale).collect();
    remove_mean(&mut cop);
    let rms = (cop.iter().map(|v| v * v).sum::<f64>() / cop.len() as f64).sqrt();
    if !(0.05..=100.0).contains(&rms) {
        let fits: Vec<Units> = [Units::Mm, Units::Cm, Units::M]
            .into_iter()
            .filter(|u| (0.3..=30.0).contains(&(rms / scale * u.to_mm())))
            .collect();
        let hint = match fits.first() {
            Some(u) if *u != units => format!("if the column is in {u}, pass units={u}"),
            _ => "check that the column is the COP in mm, cm or m and pass units".into(),
        };
        return Err(RecordingError::ImplausibleSway {
            rms_mm: rms,
            units,
            hint,
        });
    }

    let cop = if (source_rate - ANALYSIS_RATE_HZ).abs() > 1e-9 * ANALYSIS_RATE_HZ {
        warnings.push(format!(
            "resampled from {source_rate} Hz to {ANALYSIS_RATE_HZ} Hz (band-limited)"
        ));
        let mut y =
            resample(&cop, source_rate, ANALYSIS_RATE_HZ).map_err(RecordingError::Resampling)?;
        remove_mean(&mut y);
        y
    } else {
        cop
    };

    Ok(Recording {
        cop_ap_mm: cop,
        rate_hz: ANALYSIS_RATE_HZ,
        source_rate_hz: source_rate,
        samples: ap.len(),
        duration_s,
        column,
        units,
        units_source,
        time_column: time_col.map(|i| names[i].clone()),
        warnings,
    })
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
