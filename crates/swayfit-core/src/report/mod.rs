//! A fit's report as one self-contained HTML page: the parameters with
//! their intervals, where the subject stands against the norms, and the figures as
//! inline SVG (no external assets: it works on a closed hospital network and
//! prints on A4). Plain synchronous code over a [`FitReport`]; the API and
//! the CLI both call [`render`]. [`to_csv`] is the one-row-per-fit table of
//! a session (`swayfit batch`, `GET /v1/fits?format=csv`); [`render_person`]
//! one person's page: the conditions side by side, the quotients, a section each.

mod batch;
mod change;
mod document;
mod effects;
mod figures;
mod page;
#[cfg(feature = "parquet")]
mod parquet;
mod person;
mod table;
mod words;
#[cfg(feature = "xlsx")]
mod xlsx;

pub use batch::{
    FileOutcome, SessionFile, SessionFilesError, SessionLabFilter, file_name, in_parallel,
    same_file, session_files,
};
pub use change::{CHANGE_COLUMNS, comparison_csv, render_comparison};
pub use document::measures_document;
pub use effects::{EFFECT_COLUMNS, effect_cells, effects_csv};
pub use figures::FigureError;
pub use page::{ReportInput, render};
#[cfg(feature = "parquet")]
pub use parquet::{UNITS_KEY, to_parquet};
pub use person::{PersonPage, PersonTrial, person_session_of, render_person};
pub use table::{
    Cell, Column, ColumnKind, CsvStyle, ResultRow, TableFormat, columns, to_csv, to_csv_styled,
    typed_cells,
};
pub use words::{condition_caveats, parameter_meaning};
#[cfg(feature = "xlsx")]
pub use xlsx::{MAX_SHEET_ROWS, study_xlsx, to_xlsx};
