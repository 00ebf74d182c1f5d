//! What a queued fit runs: the core's checked [`FitPlan`] (target, trials,
//! options), stored as JSON so that a restarted process can run it again.
//! The plan reads the flat shape earlier releases stored, too.

pub use crate::request::FitPlan as JobSpec;
