//! The group door: a study's folders fitted as a batch with its subjects
//! table, and the effects asked for estimated on every quantity (`swayfit
//! group`, `swayfit.group`; docs/group.md).

use super::batch::{BatchRequest, run_batch};
use super::compare::VisitFit;
use super::error::PlanError;
use super::options::{FitOverrides, RecordingOptions};
use crate::norms::{Covariate, Effect, GroupEffects, GroupTrial, group_effects};
use crate::report::FileOutcome;
use std::path::PathBuf;

/// A study: its files, the subjects table that says who and which
/// condition each is, and the effects to estimate.
#[derive(Debug, Clone, Default)]
pub struct GroupRequest {
    pub inputs: Vec<PathBuf>,
    /// Required: a trial's subject (the random effect) comes from it.
    pub subjects: Option<PathBuf>,
    pub effects: Vec<Effect>,
    pub covariates: Vec<Covariate>,
    pub reading: RecordingOptions,
    pub overrides: FitOverrides,
    pub jobs: usize,
}

/// The study's fitted files as the model takes them (those with a subject).
pub fn group_trials(outcomes: &[FileOutcome]) -> Vec<GroupTrial> {
    outcomes
        .iter()
        .filter_map(|o| {
            let row = o.subject.as_ref()?;
            let fit = VisitFit {
                name: &o.file,
                person: o.person.as_ref(),
                report: &o.report.as_ref()?.report,
                planar: o.recording.as_ref().and_then(|r| r.planar.as_ref()),
            };
            let subject = row.subject.clone()?;
            Some(fit.estimates().into_iter().map(move |trial| GroupTrial {
                subject: subject.clone(),
                sex: row.sex,
                age: row.age,
                trial,
            }))
        })
        .flatten()
        .collect()
}

/// The study fitted and its effects estimated; `warn` gets the batch's
/// warnings and each file that failed.
pub fn run_group(
    request: &GroupRequest,
    warn: &(dyn Fn(&str) + Sync),
    done: &(dyn Fn(&FileOutcome) + Sync),
) -> Result<GroupEffects, PlanError> {
    run_group_study(request, warn, done).map(|(effects, _)| effects)
}

/// [`run_group`] with each file's outcome (the study's trials table).
pub fn run_group_study(
    request: &GroupRequest,
    warn: &(dyn Fn(&str) + Sync),
    done: &(dyn Fn(&FileOutcome) + Sync),
) -> Result<(GroupEffects, Vec<FileOutcome>), PlanError> {
    if request.subjects.is_none() {
        return Err(PlanError::Option {
            field: "subjects".into(),
            detail: "group effects need a subjects table (each trial's subject, and the effects' fields): give one".into(),
        });
    }
    if request.effects.is_empty() && request.covariates.is_empty() {
        return Err(PlanError::Option {
            field: "effect".into(),
            detail: "no effect asked for: give at least one effect (vision, surface, sex) or covariate (age)".into(),
        });
    }
    let batch = BatchRequest {
        inputs: request.inputs.clone(),
        subjects: request.subjects.clone(),
        reading: request.reading.clone(),
        overrides: request.overrides.clone(),
        jobs: request.jobs,
        shard: None,
    };
    let files = batch.files()?;
    let outcomes = run_batch(&batch, &files, warn, done)?;
    let failed = outcomes.iter().filter(|o| o.error.is_some()).count();
    let mut effects = group_effects(
        &group_trials(&outcomes),
        &request.effects,
        &request.covariates,
    )?;
    if failed > 0 {
        effects.notes.insert(
            0,
            format!("{failed} file(s) could not be fitted and are not in the study"),
        );
    }
    Ok((effects, outcomes))
}
