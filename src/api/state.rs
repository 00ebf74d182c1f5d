//! The handlers' shared state and what the service has seen of its store.

use super::{Limits, LiveAccess, Problem};
use crate::jobs::{FitStore, WorkerPool};
use metrics_exporter_prometheus::PrometheusHandle;
use std::sync::Arc;

/// Shared state of the handlers.
#[derive(Clone)]
pub struct AppState {
    pub store: Arc<dyn FitStore>,
    pub pool: Arc<WorkerPool>,
    pub metrics: PrometheusHandle,
    pub limits: Limits,
    /// Origins allowed cross-origin requests (`--cors-origin`; none by default).
    pub cors_origins: Vec<axum::http::HeaderValue>,
    /// API keys and the open paths (keys replaced on SIGHUP).
    pub access: Arc<LiveAccess>,
    /// Set at shutdown: event streams end with a last event.
    pub stopping: Arc<tokio::sync::watch::Sender<bool>>,
    /// When the store last said it was full (readiness fails for a while).
    pub storage: Arc<StorageHealth>,
}

/// What the service has seen of its store's space: once the store says it
/// is full, readiness fails until a write goes through again (readiness
/// then tries one), not after a fixed time while the disk is still full.
#[derive(Debug, Default)]
pub struct StorageHealth {
    full: std::sync::atomic::AtomicBool,
}

impl StorageHealth {
    fn mark_full(&self) {
        self.full.store(true, std::sync::atomic::Ordering::SeqCst);
    }

    /// A write went through: the store has room again.
    pub(crate) fn mark_room(&self) {
        self.full.store(false, std::sync::atomic::Ordering::SeqCst);
    }

    /// Whether the store's last word on its space was "full".
    pub fn full(&self) -> bool {
        self.full.load(std::sync::atomic::Ordering::SeqCst)
    }
}

impl AppState {
    /// The answer to a storage failure, noting a full store for readiness.
    pub(crate) fn storage_failed(&self, e: crate::jobs::StoreError) -> Problem {
        if e.kind == crate::jobs::StoreErrorKind::Full {
            self.storage.mark_full();
        }
        Problem::storage(e)
    }
}
