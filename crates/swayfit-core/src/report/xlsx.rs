//! The results table as a spreadsheet (`.xlsx`): the CSV's columns and
//! values in typed cells (numbers as numbers, text as text — never a
//! formula, so a label cannot become one), one sheet per table: `trials`
//! (one row per fit, the header frozen and filtered), `subjects` (one row
//! per person of a subjects table, when the session had one) and `columns`
//! (each column's kind and unit; the header names carry the unit too); a
//! study's adds `effects` (`swayfit group --out effects.xlsx`).

use super::effects::{EFFECT_COLUMNS, effect_cells};
use super::table::{Cell, Column, ColumnKind, ResultRow, columns, typed_cells};
use crate::norms::{GroupEffects, SubjectRow};
use rust_xlsxwriter::{ColNum, Format, RowNum, Workbook, Worksheet, XlsxError};

/// The most rows a sheet holds (the format's own limit, header included).
pub const MAX_SHEET_ROWS: usize = 1_048_576;

/// The table of `rows` as the bytes of an `.xlsx` workbook.
pub fn to_xlsx(rows: &[ResultRow<'_>]) -> Result<Vec<u8>, XlsxError> {
    study_xlsx(rows, None)
}

/// A study's workbook: the trials and subjects sheets of `rows` and, with
/// `effects`, an `effects` sheet (one row per quantity and effect, as the
/// effects CSV) after them.
pub fn study_xlsx(
    rows: &[ResultRow<'_>],
    effects: Option<&GroupEffects>,
) -> Result<Vec<u8>, XlsxError> {
    if rows.len() >= MAX_SHEET_ROWS {
        return Err(XlsxError::RowColumnLimitError);
    }
    let cols = columns();
    let header = Format::new().set_bold();
    let mut book = Workbook::new();
    trials_sheet(book.add_worksheet(), &cols, rows, &header)?;
    let people = subjects(rows);
    if !people.is_empty() {
        subjects_sheet(book.add_worksheet(), &people, &header)?;
    }
    if let Some(g) = effects {
        effects_sheet(book.add_worksheet(), g, &header)?;
    }
    columns_sheet(book.add_worksheet(), &cols, &header)?;
    book.save_to_buffer()
}

/// One row per fit, the header frozen above an autofilter.
fn trials_sheet(
    sheet: &mut Worksheet,
    cols: &[Column],
    rows: &[ResultRow<'_>],
    header: &Format,
) -> Result<(), XlsxError> {
    sheet.set_name("trials")?;
    let names: Vec<&str> = cols.iter().map(|c| c.name.as_str()).collect();
    header_row(sheet, &names, header)?;
    for (i, row) in rows.iter().enumerate() {
        write_cells(sheet, sheet_row(i + 1)?, &typed_cells(row))?;
    }
    finish(sheet, rows.len(), names.len())
}

/// A person of the session's subjects table: who, and how many of their
/// trials the table holds and how many were fitted.
#[derive(Debug, Clone, PartialEq)]
struct Person<'a> {
    /// The subject's id, or the file's name where the table gave none.
    id: &'a str,
    row: &'a SubjectRow,
    trials: usize,
    succeeded: usize,
}

/// The people of `rows` in the order they first appear (the first row of
/// each says who they are).
fn subjects<'a>(rows: &'a [ResultRow<'a>]) -> Vec<Person<'a>> {
    let mut people: Vec<Person<'a>> = Vec::new();
    for row in rows {
        let Some(s) = row.subject else { continue };
        let id = s.subject.as_deref().unwrap_or(row.file);
        let succeeded = usize::from(row.report.is_some());
        match people.iter_mut().find(|p| p.id == id) {
            Some(p) => {
                p.trials += 1;
                p.succeeded += succeeded;
            }
            None => people.push(Person {
                id,
                row: s,
                trials: 1,
                succeeded,
            }),
        }
    }
    people
}

fn subjects_sheet(
    sheet: &mut Worksheet,
    people: &[Person<'_>],
    header: &Format,
) -> Result<(), XlsxError> {
    sheet.set_name("subjects")?;
    const NAMES: [&str; 7] = [
        "subject",
        "age_years",
        "sex",
        "height_m",
        "mass_kg",
        "trials",
        "fitted",
    ];
    header_row(sheet, &NAMES, header)?;
    for (i, p) in people.iter().enumerate() {
        let r = sheet_row(i + 1)?;
        sheet.write_string(r, 0, p.id)?;
        let numbers = [
            (1, p.row.age),
            (3, p.row.height_m),
            (4, p.row.mass_kg),
            (5, Some(p.trials as f64)),
            (6, Some(p.succeeded as f64)),
        ];
        for (c, v) in numbers {
            if let Some(v) = v.filter(|v| v.is_finite()) {
                sheet.write_number(r, c, v)?;
            }
        }
        if let Some(sex) = p.row.sex {
            sheet.write_string(r, 2, sex.to_string())?;
        }
    }
    finish(sheet, people.len(), NAMES.len())
}

/// The group effects, one row per quantity and effect.
fn effects_sheet(
    sheet: &mut Worksheet,
    g: &GroupEffects,
    header: &Format,
) -> Result<(), XlsxError> {
    sheet.set_name("effects")?;
    header_row(sheet, &EFFECT_COLUMNS, header)?;
    let rows = effect_cells(g);
    for (i, row) in rows.iter().enumerate() {
        write_cells(sheet, sheet_row(i + 1)?, row)?;
    }
    finish(sheet, rows.len(), EFFECT_COLUMNS.len())
}

/// A row of typed cells: numbers as numbers, text as text (never a formula).
fn write_cells(sheet: &mut Worksheet, r: RowNum, cells: &[Cell]) -> Result<(), XlsxError> {
    for (j, cell) in cells.iter().enumerate() {
        let c = sheet_col(j)?;
        match cell {
            Cell::Text(s) if !s.is_empty() => {
                sheet.write_string(r, c, s)?;
            }
            Cell::Number(Some(v)) => {
                sheet.write_number(r, c, *v)?;
            }
            _ => {}
        }
    }
    Ok(())
}

/// What each column of `trials` holds.
fn columns_sheet(sheet: &mut Worksheet, cols: &[Column], header: &Format) -> Result<(), XlsxError> {
    sheet.set_name("columns")?;
    header_row(sheet, &["column", "kind", "unit"], header)?;
    for (i, c) in cols.iter().enumerate() {
        let r = sheet_row(i + 1)?;
        sheet.write_string(r, 0, &c.name)?;
        let kind = match c.kind {
            ColumnKind::Text => "text",
            ColumnKind::Number => "number",
        };
        sheet.write_string(r, 1, kind)?;
        if let Some(u) = c.unit {
            sheet.write_string(r, 2, u)?;
        }
    }
    finish(sheet, cols.len(), 3)
}

fn header_row(sheet: &mut Worksheet, names: &[&str], bold: &Format) -> Result<(), XlsxError> {
    for (j, name) in names.iter().enumerate() {
        sheet.write_string_with_format(0, sheet_col(j)?, *name, bold)?;
    }
    Ok(())
}

/// The header frozen, an autofilter over the rows, the columns fitted to
/// their contents.
fn finish(sheet: &mut Worksheet, rows: usize, cols: usize) -> Result<(), XlsxError> {
    sheet.set_freeze_panes(1, 0)?;
    if cols > 0 {
        sheet.autofilter(0, 0, sheet_row(rows)?, sheet_col(cols - 1)?)?;
    }
    sheet.autofit();
    Ok(())
}

fn sheet_row(i: usize) -> Result<RowNum, XlsxError> {
    RowNum::try_from(i).map_err(|_| XlsxError::RowColumnLimitError)
}

fn sheet_col(j: usize) -> Result<ColNum, XlsxError> {
    ColNum::try_from(j).map_err(|_| XlsxError::RowColumnLimitError)
}

#[cfg(test)]
mod tests {
    use super::super::table::row_without_a_fit;
    use super::*;
    use crate::norms::Sex;

    fn person(id: Option<&str>, age: f64) -> SubjectRow {
        SubjectRow {
            file: "*".into(),
            subject: id.map(String::from),
            age: Some(age),
            sex: Some(Sex::Female),
            height_m: Some(1.7),
            mass_kg: Some(60.0),
            vision: None,
            surface: None,
            trial: None,
        }
    }

    /// A person's trials are counted under their id; a row of the table
    /// without an id is its file's own person; rows without a subject are
    /// nobody's.
    #[test]
    fn the_subjects_sheet_counts_each_persons_trials() {
        let (a, b) = (person(Some("S01"), 24.0), person(None, 30.0));
        let mut rows = vec![
            row_without_a_fit("S01/EO1.txt", None, "failed", Some("x")),
            row_without_a_fit("S01/EO2.txt", None, "failed", Some("x")),
            row_without_a_fit("S02/EO1.txt", None, "failed", Some("x")),
            row_without_a_fit("S03/EO1.txt", None, "failed", Some("x")),
        ];
        rows[0].subject = Some(&a);
        rows[1].subject = Some(&a);
        rows[2].subject = Some(&b);
        let people = subjects(&rows);
        assert_eq!(people.len(), 2);
        assert_eq!(
            (people[0].id, people[0].trials, people[0].succeeded),
            ("S01", 2, 0)
        );
        assert_eq!((people[1].id, people[1].trials), ("S02/EO1.txt", 1));
        assert_eq!(people[1].row.age, Some(30.0));
    }

    /// A workbook is written for a table with and without subjects, and
    /// starts as every `.xlsx` does (a zip archive).
    #[test]
    fn a_workbook_is_written() {
        let a = person(Some("S01"), 24.0);
        let mut row = row_without_a_fit("=S01.txt", Some("@x"), "failed", Some("-1"));
        let plain = to_xlsx(&[row]).unwrap();
        row.subject = Some(&a);
        let with_people = to_xlsx(&[row]).unwrap();
        for bytes in [plain, with_people] {
            assert_eq!(&bytes[..4], b"PK\x03\x04");
        }
    }
}
