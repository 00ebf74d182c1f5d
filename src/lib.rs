//! swayfit: fits a model of human postural control (Maurer & Peterka 2005)
//! to centre-of-pressure sway.
//!
//! The scientific core — [`model`], [`spectral`], [`measures`],
//! [`recording`], [`fit`], [`report`] — is the `swayfit-core` crate
//! (`crates/swayfit-core`), re-exported here under the same paths; it
//! depends on no HTTP, async, database or CLI crate. This crate adds the
//! service: the durable job queue ([`jobs`]) and the HTTP API (`api`).

#[cfg(feature = "openapi")]
pub mod api;
pub mod jobs;

pub use swayfit_core::{fit, measures, model, norms, recording, report, request, spectral};
