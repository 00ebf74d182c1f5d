//! The trials of a request as read: each upload read within the budget
//! (a split file gives several), duplicates and over-long sets refused,
//! and the summary of what was read that every answer shows.

use super::error::{PlanError, invalid_option};
use super::limits::FitLimits;
use super::options::RecordingOptions;
use crate::recording::{Recording, RecordingSummary, read_recordings_bytes};

/// One uploaded trial: its name (file or part) and its bytes.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialUpload {
    pub name: String,
    pub bytes: Vec<u8>,
}

/// The most characters an upload's name may have: it is shown and stored.
pub const MAX_UPLOAD_NAME_CHARS: usize = 255;

impl TrialUpload {
    /// An upload's name as a client gave it (a file name, a `filename`
    /// parameter), fit to show and store: control characters (a NUL
    /// PostgreSQL refuses) become U+FFFD, surrounding blanks go; a name over
    /// [`MAX_UPLOAD_NAME_CHARS`] is refused (`Err` says its length).
    pub fn shown_name(raw: &str) -> Result<String, usize> {
        let name: String = raw
            .trim()
            .chars()
            .map(|c| if c.is_control() { '\u{FFFD}' } else { c })
            .collect();
        match name.chars().count() {
            n if n > MAX_UPLOAD_NAME_CHARS => Err(n),
            _ => Ok(name),
        }
    }
}

/// The trials of a request as read: a file split into several gives
/// each its own name (`file#2`).
#[derive(Debug, Clone, PartialEq)]
pub struct TrialsRead {
    pub names: Vec<String>,
    pub recordings: Vec<Recording>,
    pub summary: RecordingSummary,
}

/// Reads every trial within the budget: errors name the trial when there
/// are several; a trial given twice and trials too long together are
/// refused, and a split file's trials count against `max_trials` one by one.
pub fn read_trials(
    uploads: &[TrialUpload],
    opts: &RecordingOptions,
    limits: &FitLimits,
) -> Result<TrialsRead, PlanError> {
    if uploads.is_empty() {
        return Err(PlanError::NoTrials);
    }
    opts.reference()
        .check()
        .map_err(|detail| invalid_option("age", detail))?;
    if uploads.len() > limits.max_trials {
        return Err(PlanError::TooManyTrials {
            max: limits.max_trials,
        });
    }
    let ro = opts.read_options(limits.recording);
    let several = uploads.len() > 1;
    let split = opts.split_on.is_some();
    let mut recs: Vec<Recording> = Vec::with_capacity(uploads.len());
    let mut names: Vec<String> = Vec::with_capacity(uploads.len());
    let mut total_s = 0.0;
    for upload in uploads {
        let pieces =
            read_recordings_bytes(&upload.bytes, &ro).map_err(|error| PlanError::Reading {
                trial: several.then(|| upload.name.clone()),
                error,
            })?;
        for rec in pieces {
            let name = match &rec.piece {
                Some(p) if split => format!("{}#{}", upload.name, p.index),
                _ => upload.name.clone(),
            };
            if recs.len() == limits.max_trials {
                return Err(PlanError::TooManyTrials {
                    max: limits.max_trials,
                });
            }
            total_s += rec.duration_s;
            if let Some(i) = recs.iter().position(|r| r.cop_mm == rec.cop_mm) {
                return Err(PlanError::DuplicateTrials {
                    first: names[i].clone(),
                    second: name,
                });
            }
            if total_s > limits.max_total_duration_s {
                return Err(PlanError::TooLong {
                    max_s: limits.max_total_duration_s,
                    reached_at: name,
                });
            }
            recs.push(rec);
            names.push(name);
        }
    }
    let summary = RecordingSummary::of(&recs, &names);
    Ok(TrialsRead {
        names,
        recordings: recs,
        summary,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_uploads_name_is_shown_without_control_characters_and_within_its_limit() {
        assert_eq!(
            TrialUpload::shown_name(" S01\0EO.txt\n").unwrap(),
            "S01\u{FFFD}EO.txt"
        );
        let long = "é".repeat(MAX_UPLOAD_NAME_CHARS);
        assert_eq!(TrialUpload::shown_name(&long).unwrap(), long);
        assert_eq!(
            TrialUpload::shown_name(&format!("{long}x")),
            Err(MAX_UPLOAD_NAME_CHARS + 1)
        );
    }
}
