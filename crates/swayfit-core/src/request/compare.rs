//! The comparison door: two visits of one person, each a set of files
//! fitted as a batch (`swayfit compare`, `swayfit.compare`) or a set of
//! stored fits (`POST /v1/comparisons`), compared by
//! [`compare_visits`](crate::norms::compare_visits).

use super::batch::{BatchRequest, run_batch};
use super::error::CompareError;
use super::options::{FitOverrides, RecordingOptions};
use crate::fit::FitReport;
use crate::measures::PlanarMeasures;
use crate::norms::{
    MAX_VISIT_TRIALS, NormsTable, ReferenceQuery, TrialEstimates, VisitComparison, compare_visits,
};
use crate::report::FileOutcome;
use std::path::PathBuf;

/// Two visits' files, fitted alike and compared.
#[derive(Debug, Clone, Default)]
pub struct CompareRequest {
    /// The first visit's folders and files, and the name it goes by (its
    /// first input's name when none is given).
    pub first: Vec<PathBuf>,
    pub first_label: Option<String>,
    pub second: Vec<PathBuf>,
    pub second_label: Option<String>,
    /// One subjects table for both visits' files (its `file` column relative
    /// to each visit's folder): the condition of each trial, and its person.
    pub subjects: Option<PathBuf>,
    pub reading: RecordingOptions,
    pub overrides: FitOverrides,
    pub jobs: usize,
}

/// A fitted trial as a comparison takes it (a file's outcome, or a stored fit).
#[derive(Debug, Clone, Copy)]
pub struct VisitFit<'a> {
    pub name: &'a str,
    /// Who stood and how (vision and surface are the condition).
    pub person: Option<&'a ReferenceQuery>,
    pub report: &'a FitReport,
    pub planar: Option<&'a PlanarMeasures>,
}

impl VisitFit<'_> {
    /// The fit's trials as a comparison or a study reads them.
    pub fn estimates(&self) -> Vec<TrialEstimates> {
        let condition = self.person.map_or((None, None), |p| (p.vision, p.surface));
        TrialEstimates::of_fit(self.name, condition, self.report, self.planar)
    }
}

/// Two visits' fits compared against the bundled repeat study.
pub fn compare_fits(
    (first_label, first): (&str, &[VisitFit<'_>]),
    (second_label, second): (&str, &[VisitFit<'_>]),
) -> VisitComparison {
    let trials = |fits: &[VisitFit<'_>]| -> Vec<TrialEstimates> {
        fits.iter().flat_map(VisitFit::estimates).collect()
    };
    compare_visits(
        (first_label, &trials(first)),
        (second_label, &trials(second)),
        NormsTable::bundled(),
    )
}

/// The fitted outcomes as a comparison takes them.
fn visit_fits(outcomes: &[FileOutcome]) -> Vec<VisitFit<'_>> {
    outcomes
        .iter()
        .filter_map(|o| {
            Some(VisitFit {
                name: &o.file,
                person: o.person.as_ref(),
                report: &o.report.as_ref()?.report,
                planar: o.recording.as_ref().and_then(|r| r.planar.as_ref()),
            })
        })
        .collect()
}

/// A visit's label: as given, else its first input's name.
fn label_of(given: &Option<String>, inputs: &[PathBuf], fallback: &str) -> String {
    given.clone().unwrap_or_else(|| {
        inputs
            .first()
            .map(|p| crate::report::file_name(p))
            .filter(|n| !n.is_empty())
            .unwrap_or_else(|| fallback.to_string())
    })
}

/// The one person the subjects table names among the outcomes (an error
/// when it names several).
fn one_person(visits: [&[FileOutcome]; 2]) -> Result<(), CompareError> {
    let mut names: Vec<&str> = visits
        .iter()
        .flat_map(|v| v.iter())
        .filter_map(|o| o.subject.as_ref()?.subject.as_deref())
        .collect();
    names.sort_unstable();
    names.dedup();
    if names.len() > 1 {
        return Err(CompareError::NotOnePerson {
            names: names.join(", "),
        });
    }
    Ok(())
}

/// Two visits' files, each fitted as a batch under the same options, and
/// compared. `warn` gets the batches' warnings and each file that failed.
pub fn run_compare(
    request: &CompareRequest,
    warn: &(dyn Fn(&str) + Sync),
    done: &(dyn Fn(&FileOutcome) + Sync),
) -> Result<VisitComparison, CompareError> {
    let fit_visit = |visit: &'static str, inputs: &[PathBuf]| {
        let batch = BatchRequest {
            inputs: inputs.to_vec(),
            subjects: request.subjects.clone(),
            reading: request.reading.clone(),
            overrides: request.overrides.clone(),
            jobs: request.jobs,
            shard: None,
        };
        let files = batch.files().map_err(|error| CompareError::Batch {
            visit,
            error: Box::new(error),
        })?;
        if files.len() > MAX_VISIT_TRIALS {
            return Err(CompareError::TooManyTrials {
                visit,
                count: files.len(),
                max: MAX_VISIT_TRIALS,
            });
        }
        let outcomes =
            run_batch(&batch, &files, warn, done).map_err(|error| CompareError::Batch {
                visit,
                error: Box::new(error),
            })?;
        for o in &outcomes {
            if let Some(e) = &o.error {
                warn(&format!("{visit} visit: {}: not compared: {e}", o.file));
            }
        }
        if outcomes.iter().all(|o| o.report.is_none()) {
            let reason = outcomes
                .first()
                .and_then(|o| o.error.clone())
                .unwrap_or_else(|| "no files".to_string());
            return Err(CompareError::NothingFitted { visit, reason });
        }
        Ok(outcomes)
    };
    let first = fit_visit("first", &request.first)?;
    let second = fit_visit("second", &request.second)?;
    one_person([&first, &second])?;
    let labels = (
        label_of(&request.first_label, &request.first, "first"),
        label_of(&request.second_label, &request.second, "second"),
    );
    Ok(compare_fits(
        (&labels.0, &visit_fits(&first)),
        (&labels.1, &visit_fits(&second)),
    ))
}
