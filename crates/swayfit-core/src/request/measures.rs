//! The measures door: a recording's trials read and measured, each on its
//! own and all together, and placed against the norms when the request
//! says who stood. `POST /v1/measures`, `swayfit measures` and the Python
//! package's `measures` go through [`MeasuresRequest::measure`]; they only
//! shape its answer.

use super::error::PlanError;
use super::limits::FitLimits;
use super::options::{DEFAULT_MEASURES_PROTOCOL, RecordingOptions};
use super::trials::{TrialUpload, TrialsRead, read_trials};
use crate::measures::{MeasureReport, compute_measures_trials};
use crate::norms::{NormsTable, Placeable, Standing};
use crate::recording::{Recording, RecordingError, RecordingSummary};

/// Measures as asked for: the uploads (trials of one condition) and how to
/// read them. The protocol is `full-record` unless the options name one.
#[derive(Debug, Clone, PartialEq)]
pub struct MeasuresRequest {
    pub uploads: Vec<TrialUpload>,
    pub reading: RecordingOptions,
}

/// One trial measured on its own.
#[derive(Debug, Clone, PartialEq)]
pub struct MeasuredTrial {
    /// Its name: the upload's, `file#2` for a split file's second trial.
    pub name: String,
    pub recording: Recording,
    pub report: MeasureReport,
    /// The trial placed against the norms (none when nothing was said).
    pub standing: Option<Standing>,
}

/// The measures of a request: of all its trials together (every segment of
/// every trial counts once), of each on its own, and what was read.
#[derive(Debug, Clone, PartialEq)]
pub struct MeasuresAnswer {
    pub all: MeasureReport,
    pub trials: Vec<MeasuredTrial>,
    pub summary: RecordingSummary,
    /// The trials' mean 2-D panel placed against the norms.
    pub standing: Option<Standing>,
}

impl MeasuresRequest {
    /// Reads every upload within `limits`, measures each trial and all of
    /// them under one protocol, and places them against the bundled norms.
    pub fn measure(self, limits: &FitLimits) -> Result<MeasuresAnswer, PlanError> {
        let TrialsRead {
            names,
            recordings,
            summary,
        } = read_trials(&self.uploads, &self.reading, limits)?;
        let protocol = self
            .reading
            .protocol(DEFAULT_MEASURES_PROTOCOL, &recordings)?;
        let slices: Vec<&[f64]> = recordings.iter().map(|r| r.cop_mm.as_slice()).collect();
        let rate_hz = recordings[0].rate_hz;
        let all = compute_measures_trials(&slices, rate_hz, &protocol)?;
        let single = recordings.len() == 1;
        let table = NormsTable::bundled();
        let query = self.reading.reference();
        let standing = table.standing(
            &query,
            &Placeable {
                planar: summary.planar.as_ref(),
                fit: None,
                trials: recordings.len(),
                duration_s: Some(summary.duration_s / recordings.len() as f64),
            },
        );
        let trials = names
            .into_iter()
            .zip(recordings)
            .map(|(name, recording)| {
                // One trial's measures are the request's; several each have their own.
                let report = if single {
                    all.clone()
                } else {
                    compute_measures_trials(&[&recording.cop_mm], rate_hz, &protocol)?
                };
                let standing = table.standing(
                    &query,
                    &Placeable {
                        planar: recording.planar.as_ref(),
                        fit: None,
                        trials: 1,
                        duration_s: Some(recording.duration_s),
                    },
                );
                Ok(MeasuredTrial {
                    name,
                    recording,
                    report,
                    standing,
                })
            })
            .collect::<Result<Vec<_>, PlanError>>()?;
        Ok(MeasuresAnswer {
            all,
            trials,
            summary,
            standing,
        })
    }
}

impl MeasuresAnswer {
    /// The one trial of a one-trial file: a file split into several is
    /// refused with how to read it (as the reader refuses it).
    pub fn single(mut self) -> Result<MeasuredTrial, PlanError> {
        match self.trials.len() {
            1 => Ok(self.trials.remove(0)),
            pieces => Err(PlanError::Reading {
                trial: None,
                error: RecordingError::SeveralPieces { pieces },
            }),
        }
    }
}
