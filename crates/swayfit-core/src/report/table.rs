//! One row per fit, for a session of recordings: the table `swayfit batch`
//! writes and `GET /v1/fits?format=csv` answers (one home for its columns).

use crate::fit::{FitReport, Method};
use crate::measures::MeasureName;
use crate::model::ParamName;
use crate::norms::{FitResult, Quantity, SubjectRow};
use crate::recording::RecordingSummary;

/// One fit (or one file that could not be fitted).
#[derive(Debug, Clone, Copy)]
pub struct ResultRow<'a> {
    /// The recording's file name, or the fit's id over HTTP.
    pub file: &'a str,
    pub label: Option<&'a str>,
    /// `succeeded`, `failed`, `queued`…
    pub status: &'a str,
    /// Length and rate of the (first) recording, when there is one.
    pub duration_s: Option<f64>,
    pub rate_hz: Option<f64>,
    pub report: Option<&'a FitResult>,
    /// What was read: the axis, the column and the 2-D panel.
    pub recording: Option<&'a RecordingSummary>,
    /// Who and which condition, from a session's subjects table.
    pub subject: Option<&'a SubjectRow>,
    /// Why there is no report.
    pub error: Option<&'a str>,
}

/// The subject's columns, after the label.
const SUBJECT_COLUMNS: [&str; 6] = ["subject", "age_years", "sex", "vision", "surface", "trial"];

/// The header: identification (file, label, the subject and condition),
/// every parameter with the 95 % interval to read and which it is
/// (`<name>_interval`: `fisher` or `profile`; units in the names), the fit's
/// quality, measures of the recording, the 2-D panel, the standing against
/// the norms (`percentile_*`, `z_*`), the error last.
pub fn header() -> Vec<String> {
    let mut h: Vec<String> = ["file", "label"].map(String::from).to_vec();
    h.extend(SUBJECT_COLUMNS.map(String::from));
    h.extend(
        [
            "body",
            "status",
            "duration_s",
            "rate_hz",
            "method",
            "engine",
        ]
        .map(String::from),
    );
    for p in ParamName::ALL {
        let (name, unit) = (p.as_str(), p.unit_suffix());
        h.extend([
            format!("{name}_{unit}"),
            format!("{name}_lo_{unit}"),
            format!("{name}_hi_{unit}"),
            format!("{name}_interval"),
        ]);
    }
    h.extend(
        [
            "kp_over_mgh",
            "kd_over_mgh_s",
            "quality",
            "whitened_variance",
            "rms_mm",
            "mv_mm_s",
            "drift_mm_s",
            "lab_lowpass_hz",
            "lab_lowpass_order",
            "lab_lowpass_form",
            "lab_lowpass_source",
        ]
        .map(String::from),
    );
    h.extend(
        [
            "axis",
            "plate_axes",
            "column",
            "ellipse_area_95_mm2",
            "mean_velocity_mm_s",
            "path_length_mm",
            "rms_ap_mm",
            "rms_ml_mm",
            "range_ap_mm",
            "range_ml_mm",
            "mean_frequency_hz",
        ]
        .map(String::from),
    );
    h.push("norms_group".into());
    for q in Quantity::REFERENCED {
        h.extend([format!("percentile_{q}"), format!("z_{q}")]);
    }
    h.push("error".into());
    h
}

/// What a column holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ColumnKind {
    Text,
    Number,
}

/// A column of the table: its name (as in [`header`]), kind and unit
/// (none for text and dimensionless numbers) — what a typed table
/// (Parquet, a spreadsheet) declares.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Column {
    pub name: String,
    pub kind: ColumnKind,
    pub unit: Option<&'static str>,
}

/// The columns of text; every other column is a number.
const TEXT_COLUMNS: [&str; 19] = [
    "file",
    "label",
    "subject",
    "sex",
    "vision",
    "surface",
    "trial",
    "body",
    "status",
    "method",
    "engine",
    "quality",
    "lab_lowpass_form",
    "lab_lowpass_source",
    "axis",
    "plate_axes",
    "column",
    "norms_group",
    "error",
];

/// The unit of the number column `name` (none: dimensionless).
fn unit_of(name: &str) -> Option<&'static str> {
    if let Some(p) = ParamName::ALL.iter().find(|p| {
        let (n, u) = (p.as_str(), p.unit_suffix());
        [
            format!("{n}_{u}"),
            format!("{n}_lo_{u}"),
            format!("{n}_hi_{u}"),
        ]
        .iter()
        .any(|c| c == name)
    }) {
        return Some(p.unit());
    }
    if name.starts_with("percentile_") {
        return Some("%");
    }
    match name {
        "age_years" => Some("year"),
        "duration_s" | "kd_over_mgh_s" => Some("s"),
        "rate_hz" | "lab_lowpass_hz" | "mean_frequency_hz" => Some("Hz"),
        "rms_mm" | "path_length_mm" | "rms_ap_mm" | "rms_ml_mm" | "range_ap_mm" | "range_ml_mm" => {
            Some("mm")
        }
        "mv_mm_s" | "drift_mm_s" | "mean_velocity_mm_s" => Some("mm/s"),
        "ellipse_area_95_mm2" => Some("mm²"),
        _ => None,
    }
}

/// Every column of [`header`], typed, with its unit.
pub fn columns() -> Vec<Column> {
    header()
        .into_iter()
        .map(|name| {
            let kind = if TEXT_COLUMNS.contains(&name.as_str()) || name.ends_with("_interval") {
                ColumnKind::Text
            } else {
                ColumnKind::Number
            };
            let unit = (kind == ColumnKind::Number)
                .then(|| unit_of(&name))
                .flatten();
            Column { name, kind, unit }
        })
        .collect()
}

/// The subject's cells (empty without a subjects table).
fn subject_cells(s: Option<&SubjectRow>) -> Vec<Cell> {
    let text = |v: Option<&String>| Cell::text(v.map_or("", |s| s.as_str()));
    vec![
        text(s.and_then(|s| s.subject.as_ref())),
        number(s.and_then(|s| s.age)),
        Cell::Text(
            s.and_then(|s| s.sex)
                .map_or(String::new(), |x| x.to_string()),
        ),
        Cell::Text(
            s.and_then(|s| s.vision)
                .map_or(String::new(), |x| x.to_string()),
        ),
        Cell::Text(
            s.and_then(|s| s.surface)
                .map_or(String::new(), |x| x.to_string()),
        ),
        text(s.and_then(|s| s.trial.as_ref())),
    ]
}

/// Whether the fit scaled to the subject's body (`given`) or used the
/// default body (`default`): a session whose table did not reach a file
/// shows it here, not only in the notes. Empty without a fit.
fn body_cell(r: Option<&FitReport>) -> Cell {
    Cell::Text(r.map_or(String::new(), |r| {
        if r.body == crate::model::Body::default() {
            "default".into()
        } else {
            "given".into()
        }
    }))
}

/// The group and each referenced quantity's percentile and z (empty where
/// the result was not placed).
fn norms_cells(r: Option<&FitResult>) -> Vec<Cell> {
    let standing = r.and_then(|r| r.norms.as_ref());
    let mut c = vec![Cell::text(standing.map_or("", |s| s.group.as_str()))];
    for q in Quantity::REFERENCED {
        let e = standing.and_then(|s| s.get(q));
        c.push(number(e.map(|e| e.percentile)));
        c.push(number(e.map(|e| e.z)));
    }
    c
}

fn number(v: Option<f64>) -> Cell {
    Cell::Number(v.filter(|x| x.is_finite()))
}

/// One cell of the table, typed: text (empty when there is none) or a
/// finite number (none when there is none).
#[derive(Debug, Clone, PartialEq)]
pub enum Cell {
    Text(String),
    Number(Option<f64>),
}

impl Cell {
    fn text(s: &str) -> Cell {
        Cell::Text(s.to_string())
    }

    /// The cell as CSV spells it: a number in Rust's shortest form that
    /// reads back to the same f64, text guarded by [`text_cell`].
    pub fn to_csv(&self) -> String {
        match self {
            Cell::Text(s) => text_cell(s),
            Cell::Number(v) => v.map_or_else(String::new, |x| format!("{x}")),
        }
    }
}

/// A cell of the user's own text (a label, a file name, an error that may
/// quote them), safe to open in a spreadsheet: one that a spreadsheet would
/// read as a formula (`=`, `+`, `-`, `@`, a tab or a carriage return first)
/// gets a leading `'`, as OWASP's CSV-injection advice has it.
pub fn text_cell(s: &str) -> String {
    match s.chars().next() {
        Some('=' | '+' | '-' | '@' | '\t' | '\r') => format!("'{s}"),
        _ => s.to_string(),
    }
}

/// The cells of `row`, in [`header`]'s order, typed as [`columns`] says.
pub fn typed_cells(row: &ResultRow<'_>) -> Vec<Cell> {
    let r = row.report.map(|r| &r.report);
    let mut c = vec![Cell::text(row.file), Cell::text(row.label.unwrap_or(""))];
    c.extend(subject_cells(row.subject));
    c.extend([
        body_cell(r),
        Cell::text(row.status),
        number(row.duration_s),
        number(row.rate_hz),
        Cell::text(r.map_or("", |r| r.method.as_str())),
        Cell::text(r.and_then(|r| r.engine).map_or("", |e| e.as_str())),
    ]);
    for p in ParamName::ALL {
        let interval = r.and_then(|r| r.confidence.as_ref()?.params.get(&p).copied());
        let (lo, hi, source) = interval
            .map(|i| i.to_read())
            .map_or((None, None, ""), |(lo, hi, s)| (lo, hi, s.as_str()));
        c.push(number(r.map(|r| r.params.get(p))));
        c.push(number(lo));
        c.push(number(hi));
        c.push(Cell::text(source));
    }
    // The recording's measure as other tools give it (mean removed only).
    let measure = |m: MeasureName| {
        r.and_then(|r| {
            r.residuals
                .iter()
                .find(|x| x.measure == m)
                .map(|x| x.raw.unwrap_or(x.target))
        })
    };
    let spelled = |v: Option<serde_json::Value>| {
        Cell::Text(
            v.and_then(|v| v.as_str().map(String::from))
                .unwrap_or_default(),
        )
    };
    c.push(number(r.map(|r| r.kp_over_mgh)));
    c.push(number(r.map(|r| r.kd_over_mgh)));
    c.push(spelled(
        r.and_then(|r| serde_json::to_value(r.quality).ok()),
    ));
    c.push(number(r.and_then(|r| {
        (r.method == Method::Spectral).then_some(r.goodness_of_fit.as_ref()?.whitened_variance)
    })));
    c.push(number(measure(MeasureName::RMS)));
    c.push(number(measure(MeasureName::MV)));
    c.push(number(
        r.and_then(|r| r.removed_lines.first())
            .map(|l| l.slope_mm_per_s),
    ));
    let filter = r.and_then(|r| r.lab_filter);
    c.push(number(filter.map(|f| f.lowpass_hz)));
    c.push(number(filter.map(|f| f64::from(f.order))));
    c.push(Cell::text(filter.map_or("", |f| f.form.as_str())));
    c.push(spelled(
        filter.and_then(|f| serde_json::to_value(f.source).ok()),
    ));
    c.extend(recording_cells(row.recording));
    c.extend(norms_cells(row.report));
    c.push(Cell::text(row.error.unwrap_or("")));
    c
}

/// The axis, the column and the 2-D panel's cells (empty without them).
fn recording_cells(recording: Option<&RecordingSummary>) -> Vec<Cell> {
    let panel = recording.and_then(|r| r.planar);
    let p = |f: fn(&crate::measures::PlanarMeasures) -> f64| number(panel.as_ref().map(f));
    vec![
        Cell::text(recording.map_or("", |r| r.axis.as_str())),
        Cell::text(recording.map_or("", |r| r.axes.as_str())),
        Cell::text(recording.map_or("", |r| r.column.as_str())),
        p(|m| m.ellipse_area_95_mm2),
        p(|m| m.mean_velocity_mm_s),
        p(|m| m.path_length_mm),
        p(|m| m.rms_ap_mm),
        p(|m| m.rms_ml_mm),
        p(|m| m.range_ap_mm),
        p(|m| m.range_ml_mm),
        p(|m| m.mean_frequency_hz),
    ]
}

/// The forms the results table is written in: CSV, Parquet or a
/// spreadsheet (`.xlsx`), the last two typed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TableFormat {
    Csv,
    Parquet,
    Xlsx,
}

impl TableFormat {
    /// Every format, by its name.
    pub const ALL: [TableFormat; 3] = [TableFormat::Csv, TableFormat::Parquet, TableFormat::Xlsx];

    /// The name (`csv`, `parquet`, `xlsx`): a `format=` value and the
    /// file's extension.
    pub fn as_str(self) -> &'static str {
        match self {
            TableFormat::Csv => "csv",
            TableFormat::Parquet => "parquet",
            TableFormat::Xlsx => "xlsx",
        }
    }

    /// The format named `name` (case-insensitive).
    pub fn parse(name: &str) -> Option<TableFormat> {
        Self::ALL
            .into_iter()
            .find(|f| f.as_str().eq_ignore_ascii_case(name))
    }

    /// The format a file's name asks for by its extension: `.parquet`,
    /// `.xlsx`, and CSV for any other.
    pub fn of_file(name: &std::path::Path) -> TableFormat {
        name.extension()
            .and_then(|e| e.to_str())
            .and_then(TableFormat::parse)
            .unwrap_or(TableFormat::Csv)
    }

    /// The media type an answer in this format carries.
    pub fn media_type(self) -> &'static str {
        match self {
            TableFormat::Csv => "text/csv; charset=utf-8",
            TableFormat::Parquet => "application/vnd.apache.parquet",
            TableFormat::Xlsx => {
                "application/vnd.openxmlformats-officedocument.spreadsheetml.sheet"
            }
        }
    }
}

/// How the table is spelled: `,` and decimal points, or the `;` and
/// decimal commas of spreadsheets set to most European locales.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum CsvStyle {
    #[default]
    Comma,
    SemicolonDecimalComma,
}

/// The whole table as CSV text.
pub fn to_csv(rows: &[ResultRow<'_>]) -> Result<String, csv::Error> {
    to_csv_styled(rows, CsvStyle::Comma)
}

/// The whole table as CSV text in `style`.
pub fn to_csv_styled(rows: &[ResultRow<'_>], style: CsvStyle) -> Result<String, csv::Error> {
    let delimiter = match style {
        CsvStyle::Comma => b',',
        CsvStyle::SemicolonDecimalComma => b';',
    };
    let mut w = csv::WriterBuilder::new()
        .delimiter(delimiter)
        .from_writer(Vec::new());
    w.write_record(header())?;
    for row in rows {
        let typed = typed_cells(row);
        let record = typed.iter().map(|cell| match (cell, style) {
            // Decimal commas for numbers only: a file `1.5.txt` keeps its dots.
            (Cell::Number(_), CsvStyle::SemicolonDecimalComma) => cell.to_csv().replace('.', ","),
            _ => cell.to_csv(),
        });
        w.write_record(record.collect::<Vec<_>>())?;
    }
    let bytes = w.into_inner().map_err(|e| e.into_error())?;
    Ok(String::from_utf8_lossy(&bytes).into_owned())
}

/// A row without a fit, 60 s at 100 Hz (the tests' fixture).
#[cfg(test)]
pub(crate) fn row_without_a_fit<'a>(
    file: &'a str,
    label: Option<&'a str>,
    status: &'a str,
    error: Option<&'a str>,
) -> ResultRow<'a> {
    ResultRow {
        file,
        label,
        status,
        duration_s: Some(60.0),
        rate_hz: Some(100.0),
        report: None,
        recording: None,
        subject: None,
        error,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each cell is of its column's kind, and every number column whose
    /// name ends in a unit declares that unit.
    #[test]
    fn every_column_is_typed_and_carries_its_unit() {
        let cols = columns();
        assert_eq!(cols.len(), header().len());
        let row = row_without_a_fit("a.txt", Some("x"), "failed", Some("why"));
        let cells = typed_cells(&row);
        assert_eq!(cells.len(), cols.len());
        for (c, cell) in cols.iter().zip(&cells) {
            let kind = match cell {
                Cell::Text(_) => ColumnKind::Text,
                Cell::Number(_) => ColumnKind::Number,
            };
            assert_eq!(kind, c.kind, "{}", c.name);
        }
        for c in cols.iter().filter(|c| c.kind == ColumnKind::Number) {
            let n = c.name.as_str();
            if n.starts_with("percentile_") {
                assert_eq!(c.unit, Some("%"), "{n}");
                continue;
            }
            if n.starts_with("z_") {
                assert_eq!(c.unit, None, "{n}");
                continue;
            }
            let by_suffix = [
                ("_mm_s", "mm/s"),
                ("_mm2", "mm²"),
                ("_mm", "mm"),
                ("_hz", "Hz"),
            ]
            .iter()
            .find(|(s, _)| n.ends_with(s))
            .map(|(_, u)| *u)
            .or((n.ends_with("_s") && !n.ends_with("per_deg_s")).then_some("s"));
            if let Some(u) = by_suffix {
                assert_eq!(c.unit, Some(u), "{n}");
            }
        }
        let unit = |n: &str| cols.iter().find(|c| c.name == n).unwrap().unit;
        assert_eq!(unit("kp_nm_per_deg"), Some("Nm/deg"));
        assert_eq!(unit("delay_lo_s"), Some("s"));
        assert_eq!(unit("kp_over_mgh"), None);
        assert_eq!(unit("file"), None);
    }

    #[test]
    fn a_table_format_is_named_by_its_extension() {
        use std::path::Path;
        assert_eq!(TableFormat::of_file(Path::new("r.XLSX")), TableFormat::Xlsx);
        assert_eq!(
            TableFormat::of_file(Path::new("r.parquet")),
            TableFormat::Parquet
        );
        for csv in ["r.csv", "r.txt", "r", "xlsx"] {
            assert_eq!(
                TableFormat::of_file(Path::new(csv)),
                TableFormat::Csv,
                "{csv}"
            );
        }
        for f in TableFormat::ALL {
            assert_eq!(TableFormat::parse(f.as_str()), Some(f));
        }
        assert_eq!(TableFormat::parse("json"), None);
    }

    #[test]
    fn user_text_cannot_become_a_formula() {
        let text = to_csv(&[row_without_a_fit(
            "@SUM(A1).csv",
            Some("=HYPERLINK(\"http://x.example\",\"S01\")"),
            "failed",
            Some("-1+1"),
        )])
        .unwrap();
        let row: Vec<String> = csv::Reader::from_reader(text.as_bytes())
            .records()
            .next()
            .unwrap()
            .unwrap()
            .iter()
            .map(String::from)
            .collect();
        assert_eq!(row[0], "'@SUM(A1).csv");
        assert_eq!(row[1], "'=HYPERLINK(\"http://x.example\",\"S01\")");
        assert_eq!(row.last().unwrap(), "'-1+1");
        for safe in ["S01 EO", "", "trial-1.csv"] {
            assert_eq!(text_cell(safe), safe);
        }
        for unsafe_start in ["+1", "\tx", "\rx"] {
            assert!(text_cell(unsafe_start).starts_with('\''));
        }
    }

    #[test]
    fn european_spreadsheets_get_semicolons_and_decimal_commas() {
        let row = ResultRow {
            file: "S01/EO1.txt",
            label: Some("v2.1; b"),
            status: "failed",
            duration_s: Some(60.5),
            rate_hz: Some(100.0),
            report: None,
            recording: None,
            subject: None,
            error: Some("3.5 is out of range"),
        };
        let text = to_csv_styled(&[row], CsvStyle::SemicolonDecimalComma).unwrap();
        let line = text.lines().nth(1).unwrap();
        assert!(
            line.starts_with("S01/EO1.txt;\"v2.1; b\";;;;;;;;failed;60,5;100;"),
            "{line}"
        );
        assert!(line.ends_with(";3.5 is out of range"), "{line}");
        assert!(
            text.lines()
                .next()
                .unwrap()
                .starts_with("file;label;subject;")
        );
    }

    #[test]
    fn a_failed_file_has_its_error_and_empty_numbers() {
        let text = to_csv(&[ResultRow {
            file: "a, b.csv",
            label: None,
            status: "failed",
            duration_s: None,
            rate_hz: None,
            report: None,
            recording: None,
            subject: None,
            error: Some("line 3, column 2: 'x' is not a number"),
        }])
        .unwrap();
        let mut lines = text.lines();
        let head = lines.next().unwrap();
        assert!(
            head.starts_with("file,label,subject,age_years,sex,vision,surface,trial,body,status,duration_s,rate_hz,method,engine,kp_nm_per_deg,kp_lo_nm_per_deg,kp_hi_nm_per_deg")
        );
        let row = lines.next().unwrap();
        assert!(row.starts_with("\"a, b.csv\",,,,,,,,,failed,"), "{row}");
        assert!(
            row.ends_with("\"line 3, column 2: 'x' is not a number\""),
            "{row}"
        );
        assert_eq!(
            header().len(),
            typed_cells(&ResultRow {
                file: "",
                label: None,
                status: "",
                duration_s: None,
                rate_hz: None,
                report: None,
                recording: None,
                subject: None,
                error: None
            })
            .len()
        );
    }
}
