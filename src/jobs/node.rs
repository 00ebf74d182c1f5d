//! What every process that takes part in the queue does when it starts
//! (`serve` and `worker` alike): re-queue what a crash left running, start
//! the retention sweep if asked, and start the pool that claims fits (none
//! with `workers = 0`, an API-only front).

use super::retention::{RetentionPolicy, keep_deleting_expired};
use super::store::{FitStore, StoreError};
use super::worker::{WorkerPool, WorkerSettings};
use std::sync::Arc;

/// Joins the queue of `store`: the pool (started) and its dispatcher.
pub async fn join_queue(
    store: Arc<dyn FitStore>,
    settings: WorkerSettings,
    retention: Option<RetentionPolicy>,
) -> Result<(Arc<WorkerPool>, tokio::task::JoinHandle<()>), StoreError> {
    let requeued = store.recover_at_start().await?;
    if requeued > 0 {
        tracing::warn!(
            requeued,
            "fits left running by an instance that stopped were queued again"
        );
    }
    if let Some(policy) = retention {
        tokio::spawn(keep_deleting_expired(Arc::clone(&store), policy));
    }
    let pool = WorkerPool::new(store, settings);
    let dispatcher = pool.start();
    Ok((pool, dispatcher))
}
