//! The batch door: a session's files, each fitted on its own, and the
//! subjects table that says who and which condition each is. `swayfit
//! batch` and the Python package's `batch` both go through [`run_batch`];
//! they only spell its inputs and write its table.

use super::error::{BatchError, PlanError};
use super::fit::{FitRequest, FitSource};
use super::limits::FitLimits;
use super::options::{FitOverrides, RecordingOptions, Subject};
use super::trials::TrialUpload;
use crate::fit::CancelToken;
use crate::measures::LabFilter;
use crate::norms::{SubjectMatch, SubjectRow, match_subjects, read_subjects};
use crate::report::{
    FileOutcome, SessionFile, SessionLabFilter, in_parallel, same_file, session_files,
};
use std::path::PathBuf;

/// A session to fit: its folders and files, the subjects table, and the
/// options every file is fitted under (a table's row over them).
#[derive(Debug, Clone, Default)]
pub struct BatchRequest {
    /// Folders (walked with their sub-folders) and files.
    pub inputs: Vec<PathBuf>,
    /// The subjects table's file (left out of the files to fit).
    pub subjects: Option<PathBuf>,
    pub reading: RecordingOptions,
    pub overrides: FitOverrides,
    /// Files fitted at once (at least one).
    pub jobs: usize,
}

impl SubjectRow {
    /// What this row says of its file, over the options given for every
    /// file: age, sex, vision and surface where it has them, and the body
    /// when it has both height and mass.
    pub fn apply(&self, reading: &mut RecordingOptions, overrides: &mut FitOverrides) {
        reading.age = self.age.or(reading.age);
        reading.sex = self.sex.or(reading.sex);
        reading.vision = self.vision.or(reading.vision);
        reading.surface = self.surface.or(reading.surface);
        if let (Some(height_m), Some(mass_kg)) = (self.height_m, self.mass_kg) {
            overrides.subject = Some(Subject { height_m, mass_kg });
        }
    }
}

/// Every file of the session (`files`, from [`BatchRequest::files`],
/// listed once by the caller) fitted on its own on `jobs` threads, in the
/// files' order. `warn` gets each file's reading warnings (named by the
/// file), the files the table leaves out and the session's lab filter;
/// `done` sees each outcome as it is finished (a progress bar's step).
/// One lab, one filter: a low-pass detected on most files is applied to
/// the files where it was not found, which are fitted again.
pub fn run_batch(
    request: &BatchRequest,
    files: &[SessionFile],
    warn: &(dyn Fn(&str) + Sync),
    done: &(dyn Fn(&FileOutcome) + Sync),
) -> Result<Vec<FileOutcome>, BatchError> {
    let rows = subjects_table(request)?;
    let names: Vec<&str> = files.iter().map(|f| f.name.as_str()).collect();
    let matched = match_subjects(&rows, &names).map_err(|error| BatchError::Subjects {
        path: table_name(request),
        error,
    })?;
    if request.subjects.is_some() {
        for file in &matched.left_out {
            warn(&SubjectMatch::left_out_warning(file));
        }
    }
    let work: Vec<(&SessionFile, Option<&SubjectRow>)> =
        files.iter().zip(matched.rows.iter().copied()).collect();
    let fit_one = |f: &SessionFile, row: Option<&SubjectRow>, session: Option<LabFilter>| {
        let (mut reading, mut overrides) = (request.reading.clone(), request.overrides.clone());
        if let Some(r) = row {
            r.apply(&mut reading, &mut overrides);
        }
        fit_session_file(f, row.cloned(), (reading, overrides), session, warn)
    };
    let jobs = request.jobs.max(1);
    let mut outcomes = in_parallel(&work, jobs, |&(f, row)| {
        let o = fit_one(f, row, None);
        done(&o);
        o
    });
    if let Some(shared) = SessionLabFilter::of(&outcomes) {
        let again: Vec<usize> = (0..outcomes.len())
            .filter(|i| shared.wants(&outcomes[*i]))
            .collect();
        let refitted = in_parallel(&again, jobs, |&i| {
            fit_one(work[i].0, work[i].1, Some(shared.filter))
        });
        for (i, o) in again.iter().zip(refitted) {
            outcomes[*i] = o;
        }
        warn(&format!("batch: {}", shared.summary(again.len())));
    }
    Ok(outcomes)
}

impl BatchRequest {
    /// The session's files in the order they are fitted, the subjects
    /// table itself left out.
    pub fn files(&self) -> Result<Vec<SessionFile>, BatchError> {
        Ok(session_files(&self.inputs)?
            .into_iter()
            .filter(|f| {
                self.subjects
                    .as_deref()
                    .is_none_or(|s| !same_file(&f.path, s))
            })
            .collect())
    }
}

fn table_name(request: &BatchRequest) -> String {
    request
        .subjects
        .as_deref()
        .map(|p| p.display().to_string())
        .unwrap_or_default()
}

/// The subjects table's rows (none without a table).
fn subjects_table(request: &BatchRequest) -> Result<Vec<SubjectRow>, BatchError> {
    let Some(path) = &request.subjects else {
        return Ok(Vec::new());
    };
    let text = std::fs::read_to_string(path).map_err(|source| BatchError::SubjectsUnreadable {
        path: path.display().to_string(),
        source,
    })?;
    read_subjects(&text).map_err(|error| BatchError::Subjects {
        path: path.display().to_string(),
        error,
    })
}

/// One file fitted on its own under `reading` and `overrides` (and the
/// session's lab low-pass where it has none of its own); its warnings,
/// named by the file, go to `warn`, and why it has no fit to its row.
pub fn fit_session_file(
    file: &SessionFile,
    subject: Option<SubjectRow>,
    (reading, overrides): (RecordingOptions, FitOverrides),
    session_filter: Option<LabFilter>,
    warn: &(dyn Fn(&str) + Sync),
) -> FileOutcome {
    let fitted = || -> Result<_, String> {
        let bytes = std::fs::read(&file.path)
            .map_err(|e| format!("cannot read {}: {e}", file.path.display()))?;
        let request = FitRequest {
            source: FitSource::Recordings(vec![TrialUpload {
                name: file.name.clone(),
                bytes,
            }]),
            reading,
            overrides,
        };
        let planned = request.plan(&FitLimits::unbounded()).map_err(|e| match e {
            PlanError::Reading { error, .. } => format!("{}: {error}", file.name),
            other => other.to_string(),
        })?;
        for w in planned.summary.reading_warnings() {
            warn(&format!("{}: warning: {w}", file.name));
        }
        let plan = planned
            .plan
            .with_session_lab_filter(session_filter)
            .map_err(|e| e.to_string())?;
        let result = plan
            .run(1, &|_| {}, &CancelToken::new())
            .map_err(|e| e.to_string())?;
        Ok((
            plan.trials().first().cloned(),
            planned.summary.recording,
            result,
        ))
    };
    match fitted() {
        Ok((trial, recording, result)) => FileOutcome {
            file: file.name.clone(),
            subject,
            trial,
            recording,
            report: Some(result),
            error: None,
        },
        Err(e) => FileOutcome {
            file: file.name.clone(),
            subject,
            trial: None,
            recording: None,
            report: None,
            error: Some(e),
        },
    }
}
