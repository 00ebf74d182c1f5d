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

/// What the service has seen of its store's space.
#[derive(Debug, Default)]
pub struct StorageHealth {
    /// Unix time (s) of the last "full" answer; 0: never.
    last_full_unix_s: std::sync::atomic::AtomicI64,
}

impl StorageHealth {
    /// How long after a "full" answer readiness stays failed, s.
    pub const FULL_FOR_S: i64 = 30;

    fn mark_full(&self) {
        self.last_full_unix_s.store(
            chrono::Utc::now().timestamp(),
            std::sync::atomic::Ordering::Relaxed,
        );
    }

    /// Whether the store said it was full within [`Self::FULL_FOR_S`].
    pub fn recently_full(&self) -> bool {
        let last = self
            .last_full_unix_s
            .load(std::sync::atomic::Ordering::Relaxed);
        last > 0 && chrono::Utc::now().timestamp() - last < Self::FULL_FOR_S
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
