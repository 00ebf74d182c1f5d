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
    /// The share of the files this run fits (all of them without one).
    pub shard: Option<Shard>,
}

/// Most shards a session is split into.
pub const MAX_SHARDS: usize = 100_000;

/// One of `count` runs that fit a session between them (an array job's
/// task): the files whose place k = 0, 1, … in the session's order (the
/// inputs in the order given, each folder's files sorted by their relative
/// path) has k mod `count` = `index` − 1. Every file is in exactly one
/// shard and the shards' sizes differ by at most one; a shard's table rows
/// keep the session's order, so the shards' tables, concatenated and
/// sorted by `file`, are the one-run table.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// Which shard, from 1.
    index: usize,
    /// How many shards, 1–[`MAX_SHARDS`].
    count: usize,
}

/// Why a shard is not one.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ShardError {
    #[error(
        "shard {0:?}: give I/N, the I-th of N shards (1 <= I <= N <= {MAX_SHARDS}), e.g. 2/4; with a SLURM array --array=1-N, $SLURM_ARRAY_TASK_ID/N"
    )]
    Spelling(String),
    #[error(
        "shard {index}/{count}: shards count from 1 to {count} (with a 0-based array task id, give $((ID + 1))/{count})"
    )]
    OutOfRange { index: usize, count: usize },
    #[error("shard {index}/{count}: at most {MAX_SHARDS} shards")]
    TooMany { index: usize, count: usize },
}

impl Shard {
    /// The `index`-th (from 1) of `count` shards.
    pub fn new(index: usize, count: usize) -> Result<Self, ShardError> {
        if count > MAX_SHARDS {
            return Err(ShardError::TooMany { index, count });
        }
        if index == 0 || count == 0 || index > count {
            return Err(ShardError::OutOfRange { index, count });
        }
        Ok(Shard { index, count })
    }

    /// Which shard, from 1.
    pub fn index(&self) -> usize {
        self.index
    }

    /// How many shards.
    pub fn count(&self) -> usize {
        self.count
    }

    /// Whether the file at place `k` (from 0) of the session is this shard's.
    pub fn holds(&self, k: usize) -> bool {
        k % self.count == self.index - 1
    }
}

impl std::str::FromStr for Shard {
    type Err = ShardError;

    /// `I/N`, spaces around either number allowed.
    fn from_str(s: &str) -> Result<Self, ShardError> {
        let spelling = || ShardError::Spelling(s.to_string());
        let (i, n) = s.split_once('/').ok_or_else(spelling)?;
        let number = |t: &str| t.trim().parse::<usize>().map_err(|_| spelling());
        Shard::new(number(i)?, number(n)?)
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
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
        if let Some(shard) = request.shard {
            warn(&format!(
                "batch: shard {shard}: that filter is this shard's files' (another shard's may differ): declare lab_lowpass_hz so that every shard fits its files alike"
            ));
        }
    }
    Ok(outcomes)
}

impl BatchRequest {
    /// The session's files in the order they are fitted, the subjects
    /// table itself left out; with a shard, only its share (which may be
    /// none, when there are more shards than files).
    pub fn files(&self) -> Result<Vec<SessionFile>, BatchError> {
        Ok(session_files(&self.inputs)?
            .into_iter()
            .filter(|f| {
                self.subjects
                    .as_deref()
                    .is_none_or(|s| !same_file(&f.path, s))
            })
            .enumerate()
            .filter(|(k, _)| self.shard.is_none_or(|s| s.holds(*k)))
            .map(|(_, f)| f)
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
            planned.summary.person,
            result,
        ))
    };
    match fitted() {
        Ok((trial, recording, person, result)) => FileOutcome {
            file: file.name.clone(),
            subject,
            trial,
            recording,
            person,
            report: Some(result),
            error: None,
        },
        Err(e) => FileOutcome {
            file: file.name.clone(),
            subject,
            trial: None,
            recording: None,
            person: None,
            report: None,
            error: Some(e),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// N shards take every place exactly once, in sizes within one of each other.
    #[test]
    fn shards_cover_the_files_exactly_once() {
        for count in 1..=7 {
            let shards: Vec<Shard> = (1..=count).map(|i| Shard::new(i, count).unwrap()).collect();
            let mut sizes = vec![0usize; count];
            for k in 0..23 {
                let holders: Vec<usize> = shards
                    .iter()
                    .filter(|s| s.holds(k))
                    .map(|s| s.index())
                    .collect();
                assert_eq!(holders.len(), 1, "place {k} of {count} shards: {holders:?}");
                sizes[holders[0] - 1] += 1;
            }
            let (lo, hi) = (sizes.iter().min().unwrap(), sizes.iter().max().unwrap());
            assert!(hi - lo <= 1, "{sizes:?}");
        }
    }

    #[test]
    fn a_shard_is_spelled_i_of_n_from_one() {
        assert_eq!("2/4".parse::<Shard>(), Shard::new(2, 4));
        assert_eq!(" 4 / 4 ".parse::<Shard>().unwrap().to_string(), "4/4");
        assert!(matches!(
            "0/4".parse::<Shard>(),
            Err(ShardError::OutOfRange { index: 0, count: 4 })
        ));
        assert!(matches!(
            "5/4".parse::<Shard>(),
            Err(ShardError::OutOfRange { .. })
        ));
        assert!(matches!(
            "1/0".parse::<Shard>(),
            Err(ShardError::OutOfRange { .. })
        ));
        assert!(matches!(
            "1/100001".parse::<Shard>(),
            Err(ShardError::TooMany { .. })
        ));
        for bad in ["2", "2-4", "a/4", "-1/4", "1/4/5", ""] {
            let e = bad.parse::<Shard>().unwrap_err();
            assert!(matches!(e, ShardError::Spelling(_)), "{bad}: {e:?}");
            assert!(e.to_string().contains("SLURM_ARRAY_TASK_ID"), "{e}");
        }
        let e = "0/4".parse::<Shard>().unwrap_err().to_string();
        assert!(e.contains("$((ID + 1))/4"), "{e}");
    }
}
