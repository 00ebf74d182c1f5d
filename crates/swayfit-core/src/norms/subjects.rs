//! A session's subjects and conditions table: which subject and condition
//! each file of a folder is. Two spellings are read: swayfit's CSV
//! (`file,subject,age,sex,height_m,mass_kg,vision,surface,trial`, `file`
//! a path relative to the session's folder or a pattern, every other
//! column optional and any cell empty) and the Human Balance Evaluation
//! Database's info table (tab-separated, `Trial, Subject, Vision, Surface,
//! Age, …, Gender, Height` in cm, `Weight` in kg), whose trial `BDS00001`
//! is the file `BDS00001.txt` in any sub-folder.

use super::{Sex, Surface, Vision};
use thiserror::Error;

/// One row: a file (or pattern) and what is known of it.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SubjectRow {
    /// A path relative to the folder, `/`-separated, or a pattern: `*` any
    /// run of characters within a folder name, `?` one, `**/` any folders.
    pub file: String,
    pub subject: Option<String>,
    /// Years.
    pub age: Option<f64>,
    pub sex: Option<Sex>,
    pub height_m: Option<f64>,
    pub mass_kg: Option<f64>,
    pub vision: Option<Vision>,
    pub surface: Option<Surface>,
    /// The trial's name or number within its condition.
    pub trial: Option<String>,
}

/// Why a subjects table cannot be used: where, and what to do.
#[derive(Debug, Error, PartialEq)]
pub enum SubjectsError {
    #[error("the subjects table has no header line")]
    Empty,
    #[error(
        "the subjects table's header has no 'file' column (swayfit's: file,subject,age,sex,height_m,mass_kg,vision,surface,trial; or the BDS info table's Trial, Subject, Vision, Surface…)"
    )]
    NoFileColumn,
    #[error(
        "the subjects table's header names '{0}', which is not one of file, subject, age, sex, height_m, mass_kg, vision, surface, trial"
    )]
    UnknownColumn(String),
    #[error("line {line}, column {column} ('{name}'): '{value}' {reason}")]
    Cell {
        line: usize,
        column: usize,
        name: String,
        value: String,
        reason: String,
    },
    #[error("line {line}: {reason}")]
    Line { line: usize, reason: String },
    #[error("the subjects table is over {max} lines")]
    TooLong { max: usize },
    /// Not one file of the session has a row: a table for another folder,
    /// or paths spelled otherwise — fitting on would give every file the
    /// default body and no age, silently.
    #[error(
        "the subjects table names none of the {files} files: the first, '{first_file}', matches no row (its first row's file is '{first_row}'); write `file` relative to the folder given, e.g. 'S01/EO1.txt', or as a pattern such as '**/EO1.txt'"
    )]
    MatchesNoFile {
        files: usize,
        first_file: String,
        first_row: String,
    },
}

/// Each file's row of a session's subjects table, and the files it leaves
/// out (each to be named in a warning).
#[derive(Debug, Clone, PartialEq)]
pub struct SubjectMatch<'a> {
    /// In the order of the files given.
    pub rows: Vec<Option<&'a SubjectRow>>,
    /// Files without a row, in that order.
    pub left_out: Vec<String>,
}

/// The rows of `files` (paths relative to the session's folder): refused
/// when a non-empty table names none of them, which is never what was meant.
pub fn match_subjects<'a>(
    rows: &'a [SubjectRow],
    files: &[&str],
) -> Result<SubjectMatch<'a>, SubjectsError> {
    let matched: Vec<Option<&SubjectRow>> = files.iter().map(|f| row_for(rows, f)).collect();
    if let (Some(first_row), Some(first_file)) = (rows.first(), files.first())
        && matched.iter().all(Option::is_none)
    {
        return Err(SubjectsError::MatchesNoFile {
            files: files.len(),
            first_file: first_file.to_string(),
            first_row: first_row.file.clone(),
        });
    }
    let left_out = files
        .iter()
        .zip(&matched)
        .filter(|(_, r)| r.is_none())
        .map(|(f, _)| f.to_string())
        .collect();
    Ok(SubjectMatch {
        rows: matched,
        left_out,
    })
}

impl SubjectMatch<'_> {
    /// The warning for a file the table leaves out.
    pub fn left_out_warning(file: &str) -> String {
        format!("{file}: not in the subjects table: fitted with the default body and no age")
    }
}

/// Most rows a subjects table may have (the whole BDS table is 1930).
pub const MAX_SUBJECT_ROWS: usize = 100_000;

/// The columns of swayfit's table, in order.
pub const COLUMNS: [&str; 9] = [
    "file", "subject", "age", "sex", "height_m", "mass_kg", "vision", "surface", "trial",
];

/// Reads either spelling (told apart by the header).
pub fn read_subjects(text: &str) -> Result<Vec<SubjectRow>, SubjectsError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let header = text.lines().next().ok_or(SubjectsError::Empty)?;
    if text.lines().count() > MAX_SUBJECT_ROWS + 1 {
        return Err(SubjectsError::TooLong {
            max: MAX_SUBJECT_ROWS,
        });
    }
    let cells: Vec<&str> = header.split('\t').map(str::trim).collect();
    if cells.contains(&"Trial") && cells.contains(&"Subject") {
        read_bds_info(text)
    } else {
        read_swayfit(text)
    }
}

/// A cell's value parsed, or the error naming where it is.
fn cell<T>(
    line: usize,
    column: usize,
    name: &str,
    value: &str,
    parse: impl FnOnce(&str) -> Result<T, String>,
) -> Result<Option<T>, SubjectsError> {
    let v = value.trim();
    if v.is_empty() {
        return Ok(None);
    }
    parse(v).map(Some).map_err(|reason| SubjectsError::Cell {
        line,
        column,
        name: name.to_string(),
        value: v.to_string(),
        reason,
    })
}

fn number_in(lo: f64, hi: f64, unit: &'static str) -> impl Fn(&str) -> Result<f64, String> {
    move |s: &str| match s.replace(',', ".").parse::<f64>() {
        Ok(v) if v.is_finite() && (lo..=hi).contains(&v) => Ok(v),
        Ok(_) => Err(format!("is outside {lo}–{hi} {unit}")),
        Err(_) => Err(format!("is not a number ({unit})")),
    }
}

fn read_swayfit(text: &str) -> Result<Vec<SubjectRow>, SubjectsError> {
    let header = text.lines().next().unwrap_or_default();
    let delimiter = if header.contains(';') && !header.contains(',') {
        b';'
    } else {
        b','
    };
    let mut reader = csv::ReaderBuilder::new()
        .delimiter(delimiter)
        .flexible(true)
        .from_reader(text.as_bytes());
    let names: Vec<String> = reader
        .headers()
        .map_err(|e| SubjectsError::Line {
            line: 1,
            reason: e.to_string(),
        })?
        .iter()
        .map(|h| h.trim().to_ascii_lowercase())
        .collect();
    if let Some(unknown) = names.iter().find(|n| !COLUMNS.contains(&n.as_str())) {
        return Err(SubjectsError::UnknownColumn(unknown.clone()));
    }
    if !names.iter().any(|n| n == "file") {
        return Err(SubjectsError::NoFileColumn);
    }
    let mut rows = Vec::new();
    for (i, record) in reader.records().enumerate() {
        let line = i + 2;
        let record = record.map_err(|e| SubjectsError::Line {
            line,
            reason: e.to_string(),
        })?;
        let mut row = SubjectRow::default();
        for (c, (name, value)) in names.iter().zip(record.iter()).enumerate() {
            let col = c + 1;
            match name.as_str() {
                "file" => row.file = value.trim().to_string(),
                "subject" => row.subject = cell(line, col, name, value, |s| Ok(s.to_string()))?,
                "age" => row.age = cell(line, col, name, value, number_in(0.0, 120.0, "years"))?,
                "sex" => row.sex = cell(line, col, name, value, str::parse)?,
                "height_m" => {
                    row.height_m = cell(line, col, name, value, number_in(1.0, 2.5, "m"))?
                }
                "mass_kg" => {
                    row.mass_kg = cell(line, col, name, value, number_in(20.0, 250.0, "kg"))?
                }
                "vision" => row.vision = cell(line, col, name, value, str::parse)?,
                "surface" => row.surface = cell(line, col, name, value, str::parse)?,
                _ => row.trial = cell(line, col, name, value, |s| Ok(s.to_string()))?,
            }
        }
        if row.file.is_empty() {
            if record.iter().all(|v| v.trim().is_empty()) {
                continue;
            }
            return Err(SubjectsError::Line {
                line,
                reason: "its 'file' is empty: name the file (relative to the folder) or a pattern"
                    .into(),
            });
        }
        rows.push(row);
    }
    Ok(rows)
}

fn read_bds_info(text: &str) -> Result<Vec<SubjectRow>, SubjectsError> {
    let mut lines = text.lines();
    let header: Vec<&str> = lines
        .next()
        .unwrap_or_default()
        .split('\t')
        .map(str::trim)
        .collect();
    let col = |name: &str| header.iter().position(|h| *h == name);
    let trial = col("Trial").ok_or(SubjectsError::NoFileColumn)?;
    let columns = [
        col("Subject"),
        col("Age"),
        col("Gender"),
        col("Height"),
        col("Weight"),
        col("Vision"),
        col("Surface"),
    ];
    let mut rows = Vec::new();
    for (i, l) in lines.enumerate() {
        let line = i + 2;
        if l.trim().is_empty() {
            continue;
        }
        let c: Vec<&str> = l.split('\t').collect();
        let get = |k: Option<usize>| k.and_then(|k| c.get(k)).copied().unwrap_or("");
        let at = |k: Option<usize>| k.map_or(0, |k| k + 1);
        let [subject, age, sex, height, weight, vision, surface] = columns;
        let name = get(Some(trial)).trim().to_string();
        if name.is_empty() {
            return Err(SubjectsError::Line {
                line,
                reason: "its Trial is empty".into(),
            });
        }
        rows.push(SubjectRow {
            file: format!("**/{name}.*"),
            subject: cell(line, at(subject), "Subject", get(subject), |s| {
                Ok(s.to_string())
            })?,
            age: cell(
                line,
                at(age),
                "Age",
                get(age),
                number_in(0.0, 120.0, "years"),
            )?,
            sex: cell(line, at(sex), "Gender", get(sex), str::parse)?,
            height_m: cell(
                line,
                at(height),
                "Height",
                get(height),
                number_in(100.0, 250.0, "cm"),
            )?
            .map(|cm| cm / 100.0),
            mass_kg: cell(
                line,
                at(weight),
                "Weight",
                get(weight),
                number_in(20.0, 250.0, "kg"),
            )?,
            vision: cell(line, at(vision), "Vision", get(vision), str::parse)?,
            surface: cell(line, at(surface), "Surface", get(surface), str::parse)?,
            trial: Some(name),
        });
    }
    Ok(rows)
}

/// The authors' 2-D panel of each trial of a BDS info table (`COParea`
/// cm², `COPvelo` cm/s, `COPmfreq` Hz) in swayfit's units: (trial, area
/// mm², velocity mm/s, mean frequency Hz). Rows without the three are left out.
pub fn read_bds_panel(text: &str) -> Result<Vec<(String, [f64; 3])>, SubjectsError> {
    let mut lines = text.strip_prefix('\u{feff}').unwrap_or(text).lines();
    let header: Vec<&str> = lines
        .next()
        .ok_or(SubjectsError::Empty)?
        .split('\t')
        .map(str::trim)
        .collect();
    let col = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .ok_or_else(|| SubjectsError::Line {
                line: 1,
                reason: format!("the BDS info table has no column {name}"),
            })
    };
    let (trial, area, velo, mfreq) = (
        col("Trial")?,
        col("COParea")?,
        col("COPvelo")?,
        col("COPmfreq")?,
    );
    Ok(lines
        .filter_map(|l| {
            let c: Vec<&str> = l.split('\t').collect();
            let v = |i: usize| {
                c.get(i)?
                    .trim()
                    .parse::<f64>()
                    .ok()
                    .filter(|x| x.is_finite())
            };
            Some((
                c.get(trial)?.trim().to_string(),
                [v(area)? * 100.0, v(velo)? * 10.0, v(mfreq)?],
            ))
        })
        .collect())
}

impl SubjectRow {
    /// Whether this row is about the file at `relative` (`/`-separated).
    pub fn matches(&self, relative: &str) -> bool {
        self.file == relative || glob(self.file.as_bytes(), relative.as_bytes())
    }
}

/// `*` (not across `/`), `?`, and `**/` (zero or more folders).
fn glob(p: &[u8], s: &[u8]) -> bool {
    if p.starts_with(b"**/") {
        let rest = &p[3..];
        if glob(rest, s) {
            return true;
        }
        return s
            .iter()
            .enumerate()
            .any(|(i, c)| *c == b'/' && glob(rest, &s[i + 1..]));
    }
    match (p.first(), s.first()) {
        (None, None) => true,
        (Some(b'*'), _) => {
            glob(&p[1..], s) || (s.first().is_some_and(|c| *c != b'/') && glob(p, &s[1..]))
        }
        (Some(b'?'), Some(c)) if *c != b'/' => glob(&p[1..], &s[1..]),
        (Some(a), Some(b)) if a == b => glob(&p[1..], &s[1..]),
        _ => false,
    }
}

/// The row of `relative`: an exact path first, else the first pattern that matches.
pub fn row_for<'a>(rows: &'a [SubjectRow], relative: &str) -> Option<&'a SubjectRow> {
    rows.iter()
        .find(|r| r.file == relative)
        .or_else(|| rows.iter().find(|r| r.matches(relative)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_table_that_names_no_file_is_refused_and_files_left_out_are_named() {
        let rows =
            read_subjects("file,subject,age\nS01/EO1.txt,S01,33\nS02/*.txt,S02,40\n").unwrap();
        let m = match_subjects(&rows, &["S01/EO1.txt", "S03/EO1.txt", "S02/EC1.txt"]).unwrap();
        assert_eq!(m.rows[0].unwrap().subject.as_deref(), Some("S01"));
        assert!(m.rows[1].is_none());
        assert_eq!(m.rows[2].unwrap().subject.as_deref(), Some("S02"));
        assert_eq!(m.left_out, vec!["S03/EO1.txt".to_string()]);
        let err = match_subjects(&rows, &["EO1.txt", "EC1.txt"]).unwrap_err();
        assert_eq!(
            err,
            SubjectsError::MatchesNoFile {
                files: 2,
                first_file: "EO1.txt".into(),
                first_row: "S01/EO1.txt".into()
            }
        );
        assert!(
            err.to_string().contains("'EO1.txt', matches no row"),
            "{err}"
        );
        // No table, or no files: nothing to refuse.
        assert!(match_subjects(&[], &["EO1.txt"]).unwrap().left_out.len() == 1);
        assert!(match_subjects(&rows, &[]).unwrap().rows.is_empty());
    }

    #[test]
    fn swayfit_table_reads_with_empty_cells() {
        let t = "file,subject,age,sex,height_m,mass_kg,vision,surface,trial\nS01/EO1.txt,S01,33,f,1.575,54.2,open,firm,1\nS02/*.txt,S02,,,,,closed,,\n";
        let rows = read_subjects(t).unwrap();
        assert_eq!(rows.len(), 2);
        assert_eq!(rows[0].sex, Some(Sex::Female));
        assert_eq!(rows[0].height_m, Some(1.575));
        assert_eq!(rows[1].age, None);
        assert_eq!(rows[1].vision, Some(Vision::Closed));
        assert!(rows[1].matches("S02/EC2.txt"));
        assert!(!rows[1].matches("S02/x/EC2.txt"));
        assert_eq!(
            row_for(&rows, "S01/EO1.txt").unwrap().subject.as_deref(),
            Some("S01")
        );
    }

    #[test]
    fn a_bad_cell_names_its_line_column_and_range() {
        let t = "file,age,height_m\na.txt,33,1.7\nb.txt,40,175\n";
        let e = read_subjects(t).unwrap_err();
        assert_eq!(
            e.to_string(),
            "line 3, column 3 ('height_m'): '175' is outside 1–2.5 m"
        );
        let e = read_subjects("file,vision\na.txt,blurred\n").unwrap_err();
        assert!(
            e.to_string()
                .contains("'blurred' is not one of open, closed"),
            "{e}"
        );
        assert_eq!(
            read_subjects("file,weight\n").unwrap_err(),
            SubjectsError::UnknownColumn("weight".into())
        );
    }

    #[test]
    fn the_bds_info_layout_names_its_files_in_any_folder() {
        let t = "Trial\tSubject\tVision\tSurface\tAge\tAgeGroup\tGender\tHeight\tWeight\nBDS00001\t1\tOpen\tFirm\t33.0\tYoung\tF\t157.5\t54.2\n";
        let rows = read_subjects(t).unwrap();
        assert_eq!(rows[0].height_m, Some(1.575));
        assert_eq!(rows[0].surface, Some(Surface::Firm));
        assert!(rows[0].matches("BDS00001.txt"));
        assert!(rows[0].matches("a/b/BDS00001.txt"));
        assert!(!rows[0].matches("BDS000011.txt"));
    }
}
