//! What a queued fit runs: its target and options, stored as JSON so that a
//! restarted process can run it again.

use crate::fit::{FitOptions, Objective, Target};
use crate::model::{Body, ControlParams, ParamName};
use serde::{Deserialize, Serialize};

/// A fit's complete input.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JobSpec {
    pub target: Target,
    pub free: Vec<ParamName>,
    pub start: ControlParams,
    pub body: Body,
    pub duration_s: f64,
    pub seed: u64,
    pub objective: Objective,
    pub profile_kn: bool,
    pub replicates: usize,
    pub max_evaluations: Option<usize>,
}

impl JobSpec {
    /// The library options for this job, run on `threads` threads.
    pub fn options(&self, threads: usize) -> FitOptions {
        FitOptions {
            free: self.free.clone(),
            start: self.start,
            body: self.body,
            duration_s: self.duration_s,
            seed: self.seed,
            objective: self.objective,
            profile_kn: self.profile_kn,
            replicates: self.replicates,
            threads,
            max_evaluations: self.max_evaluations,
            ..FitOptions::default()
        }
    }
}
