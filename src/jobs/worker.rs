//! The worker pool: claims queued fits and runs each on tokio's blocking
//! pool, never with more fitting threads than `workers` (a fit with
//! replicates takes extra permits for its extra threads). Progress and
//! cancellation are exchanged with the store about once a second; a cancel
//! made through this process reaches the running fit at once.

use super::record::{FitFailure, FitProgress};
use super::spec::JobSpec;
use super::store::{FitRecord, FitStatus, FitStore};
use crate::fit::{CancelToken, Progress, StopReason};
use crate::norms::FitResult;
use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tokio::sync::{Notify, OwnedSemaphorePermit, Semaphore};

/// Pool settings.
#[derive(Debug, Clone, Copy)]
pub struct WorkerSettings {
    /// Most threads busy with fitting at once.
    pub workers: usize,
    /// Lease on a claimed fit, s (renewed by every heartbeat).
    pub lease_s: i64,
    /// Interval of progress writes and cancel checks.
    pub heartbeat: Duration,
    /// How often an idle pool looks for work it was not told about.
    pub poll: Duration,
}

impl Default for WorkerSettings {
    fn default() -> Self {
        WorkerSettings {
            workers: std::thread::available_parallelism().map_or(1, |n| n.get()),
            lease_s: 30,
            heartbeat: Duration::from_secs(1),
            poll: Duration::from_secs(1),
        }
    }
}

/// Longest one try at handing a fit back at shutdown may take.
const HAND_BACK_TRY: Duration = Duration::from_secs(1);
/// Pause between tries.
const HAND_BACK_PAUSE: Duration = Duration::from_millis(100);

/// Runs queued fits in the background.
pub struct WorkerPool {
    store: Arc<dyn FitStore>,
    settings: WorkerSettings,
    owner: String,
    permits: Arc<Semaphore>,
    wake: Notify,
    stop: Notify,
    shutting_down: AtomicBool,
    running: Mutex<HashMap<String, CancelToken>>,
}

fn failure(title: &str, detail: String) -> FitFailure {
    FitFailure {
        title: title.to_string(),
        detail,
    }
}

/// What a fit's blocking task ended with.
type Outcome = Result<Result<FitResult, crate::fit::FitError>, tokio::task::JoinError>;

impl WorkerPool {
    /// A pool of `settings.workers` fitting threads; with none it claims
    /// nothing (an API-only front whose fits other processes run).
    pub fn new(store: Arc<dyn FitStore>, settings: WorkerSettings) -> Arc<Self> {
        let workers = settings.workers;
        Arc::new(WorkerPool {
            store,
            settings,
            owner: format!("swayfit-{}", uuid::Uuid::new_v4()),
            permits: Arc::new(Semaphore::new(workers)),
            wake: Notify::new(),
            stop: Notify::new(),
            shutting_down: AtomicBool::new(false),
            running: Mutex::new(HashMap::new()),
        })
    }

    /// Most fitting threads at once.
    pub fn workers(&self) -> usize {
        self.settings.workers
    }

    /// Threads busy with fitting now.
    pub fn busy_threads(&self) -> usize {
        self.settings.workers - self.permits.available_permits()
    }

    /// Tells the pool a fit was queued.
    pub fn wake(&self) {
        self.wake.notify_one();
    }

    /// Cancels a fit this process is running, at once.
    pub fn cancel_local(&self, id: &str) {
        if let Ok(map) = self.running.lock()
            && let Some(t) = map.get(id)
        {
            t.cancel();
        }
    }

    /// Starts the dispatcher.
    pub fn start(self: &Arc<Self>) -> tokio::task::JoinHandle<()> {
        let pool = Arc::clone(self);
        tokio::spawn(async move { pool.dispatch().await })
    }

    /// Stops claiming, hands running fits back to the queue at once, and
    /// waits until `deadline` for their threads to stop (within one
    /// evaluation, which a long simulation can make longer than a container
    /// runtime waits: the fits are back in the queue either way, and an
    /// outcome a stopped thread reports later is refused by its lost lease).
    /// A store that is slow to answer (a busy SQLite file, a PostgreSQL
    /// failing over) is tried again with short timeouts until the
    /// deadline; a fit it never takes back is queued again by its lease
    /// (another instance, or this store's recovery at the next start).
    pub async fn shutdown(&self, deadline: tokio::time::Instant) {
        self.shutting_down.store(true, Ordering::SeqCst);
        self.stop.notify_waiters();
        let running: Vec<String> = match self.running.lock() {
            Ok(map) => {
                map.values().for_each(CancelToken::cancel);
                map.keys().cloned().collect()
            }
            Err(_) => Vec::new(),
        };
        let hand_backs = running.iter().map(|id| self.hand_back(id, deadline));
        futures_util::future::join_all(hand_backs).await;
        let all = self.permits.acquire_many(self.settings.workers as u32);
        if tokio::time::timeout_at(deadline, all).await.is_err() {
            tracing::warn!(
                fits = running.len(),
                "fitting threads still busy at the deadline; a fit not handed back is queued again by its lease"
            );
        }
    }

    /// Hands fit `id` back to the queue, each try bounded by
    /// [`HAND_BACK_TRY`], until `deadline`; false when the store never took it.
    async fn hand_back(&self, id: &str, deadline: tokio::time::Instant) -> bool {
        loop {
            let try_until = (tokio::time::Instant::now() + HAND_BACK_TRY).min(deadline);
            match tokio::time::timeout_at(try_until, self.store.release(id, &self.owner)).await {
                Ok(Ok(())) => return true,
                Ok(Err(e)) => {
                    tracing::warn!(fit = %id, error = %e, "handing a fit back failed; trying again")
                }
                Err(_) => {
                    tracing::warn!(fit = %id, "the store is slow to take a fit back; trying again")
                }
            }
            if tokio::time::Instant::now() + HAND_BACK_PAUSE >= deadline {
                tracing::error!(
                    fit = %id,
                    lease_s = self.settings.lease_s,
                    "could not hand a running fit back within the grace; its lease will expire and it is queued again"
                );
                return false;
            }
            tokio::time::sleep(HAND_BACK_PAUSE).await;
        }
    }

    async fn dispatch(self: Arc<Self>) {
        if self.settings.workers == 0 {
            tracing::info!(
                "no fitting threads (--workers 0): queued fits wait for a `swayfit worker`"
            );
            return;
        }
        loop {
            if self.shutting_down.load(Ordering::SeqCst) {
                return;
            }
            let permit = tokio::select! {
                p = Arc::clone(&self.permits).acquire_owned() => match p { Ok(p) => p, Err(_) => return },
                _ = self.stop.notified() => return,
            };
            if self.shutting_down.load(Ordering::SeqCst) {
                return;
            }
            match self.store.claim(&self.owner, self.settings.lease_s).await {
                Ok(Some(rec)) => {
                    // Threads for replicates are reserved here, before this
                    // loop takes the next permit to look for more work.
                    let spec = match self.store.request(&rec.id, None).await {
                        Ok(Some(text)) => {
                            serde_json::from_str::<JobSpec>(&text).map_err(|e| e.to_string())
                        }
                        Ok(None) => Err("the fit's request is missing from the store".to_string()),
                        Err(e) => {
                            // Not the fit's fault: hand it back for a later try.
                            tracing::error!(error = %e, id = %rec.id, "reading a claimed fit's request failed");
                            let _ = self.store.release(&rec.id, &self.owner).await;
                            drop(permit);
                            tokio::time::sleep(self.settings.poll).await;
                            continue;
                        }
                    };
                    let replicates = spec.as_ref().map_or(1, |s| s.options().replicates);
                    let permits = self.reserve_threads(permit, replicates);
                    let pool = Arc::clone(&self);
                    tokio::spawn(async move { pool.run(rec, spec, permits).await });
                }
                Ok(None) => {
                    drop(permit);
                    tokio::select! {
                        _ = self.wake.notified() => {}
                        _ = tokio::time::sleep(self.settings.poll) => {}
                        _ = self.stop.notified() => return,
                    }
                }
                Err(e) => {
                    drop(permit);
                    tracing::error!(error = %e, "claiming a fit failed");
                    tokio::time::sleep(self.settings.poll).await;
                }
            }
        }
    }

    async fn run(
        self: Arc<Self>,
        rec: FitRecord,
        spec: Result<JobSpec, String>,
        permits: Vec<OwnedSemaphorePermit>,
    ) {
        let id = rec.id.clone();
        let spec: JobSpec = match spec {
            Ok(s) => s,
            Err(e) => {
                let err = failure("stored fit is unreadable", e);
                let _ = self
                    .store
                    .finish(&id, &self.owner, FitStatus::Failed, None, Some(err))
                    .await;
                return;
            }
        };
        let threads = permits.iter().map(|p| p.num_permits()).sum::<usize>();
        let token = CancelToken::new();
        if rec.cancel_requested {
            token.cancel();
        }
        if let Ok(mut map) = self.running.lock() {
            map.insert(id.clone(), token.clone());
        }
        tracing::info!(fit = %id, threads, attempt = rec.attempts, "fit started");
        let started = Instant::now();
        let outcome = self.supervise(&id, spec, threads, &token).await;
        if let Ok(mut map) = self.running.lock() {
            map.remove(&id);
        }
        self.record(&id, outcome, started.elapsed().as_secs_f64())
            .await;
        drop(permits);
    }

    /// The claimed permit plus, for replicates, as many more as are free now.
    fn reserve_threads(
        &self,
        first: OwnedSemaphorePermit,
        replicates: usize,
    ) -> Vec<OwnedSemaphorePermit> {
        let mut permits = vec![first];
        let want = replicates.min(self.settings.workers).saturating_sub(1);
        for n in (1..=want).rev() {
            if let Ok(p) = Arc::clone(&self.permits).try_acquire_many_owned(n as u32) {
                permits.push(p);
                break;
            }
        }
        permits
    }

    /// Runs the fit on the blocking pool; every heartbeat records progress,
    /// renews the lease and picks up a cancel from another process.
    async fn supervise(
        &self,
        id: &str,
        spec: JobSpec,
        threads: usize,
        token: &CancelToken,
    ) -> Outcome {
        let latest: Arc<Mutex<Option<Progress>>> = Arc::new(Mutex::new(None));
        let mut handle = {
            let latest = Arc::clone(&latest);
            let token = token.clone();
            tokio::task::spawn_blocking(move || {
                let on_progress = |p: Progress| {
                    if let Ok(mut l) = latest.lock() {
                        *l = Some(p);
                    }
                };
                spec.run(threads, &on_progress, &token)
            })
        };
        let snapshot = || {
            latest
                .lock()
                .ok()
                .and_then(|l| *l)
                .as_ref()
                .map(FitProgress::from)
        };
        let mut tick = tokio::time::interval(self.settings.heartbeat);
        // A store that keeps failing (a full disk) is logged when it starts
        // and once a minute after, not every second.
        let mut failing_since: u32 = 0;
        let outcome = loop {
            tokio::select! {
                r = &mut handle => break r,
                _ = tick.tick() => {
                    let progress = snapshot();
                    match self.store.heartbeat(id, &self.owner, progress.as_ref(), self.settings.lease_s).await {
                        Ok(cancel) => {
                            if failing_since > 0 {
                                tracing::info!(fit = %id, failed = failing_since, "heartbeats recorded again");
                            }
                            failing_since = 0;
                            if cancel {
                                token.cancel();
                            }
                        }
                        Err(e) => {
                            if failing_since.is_multiple_of(60) {
                                tracing::warn!(fit = %id, error = %e, failed = failing_since + 1, "heartbeat failed");
                            }
                            failing_since += 1;
                        }
                    }
                }
            }
        };
        // The last progress, so a finished fit shows its final iteration count.
        if let Some(p) = snapshot() {
            let _ = self
                .store
                .heartbeat(id, &self.owner, Some(&p), self.settings.lease_s)
                .await;
        }
        outcome
    }

    /// Stores the outcome; a fit stopped by this process's shutdown (not by
    /// its client) goes back to the queue instead.
    async fn record(&self, id: &str, outcome: Outcome, secs: f64) {
        let shutdown = self.shutting_down.load(Ordering::SeqCst);
        let result = |r: &FitResult| serde_json::to_value(r).ok();
        let (status, result, error) = match &outcome {
            Ok(Ok(result_of)) if result_of.report.stop_reason == StopReason::Cancelled => {
                if shutdown && !self.cancel_was_requested(id).await {
                    if let Err(e) = self.store.release(id, &self.owner).await {
                        tracing::error!(fit = %id, error = %e, "re-queueing a fit failed");
                    }
                    tracing::info!(fit = %id, "fit handed back to the queue");
                    return;
                }
                if result_of.report.has_estimate() {
                    (FitStatus::Cancelled, result(result_of), None)
                } else {
                    (
                        FitStatus::Cancelled,
                        None,
                        Some(failure(
                            "cancelled before a first evaluation",
                            "the fit was cancelled before its first evaluation completed: there is no estimate (the start point is not a result)".into(),
                        )),
                    )
                }
            }
            Ok(Ok(report)) => (FitStatus::Succeeded, result(report), None),
            Ok(Err(e)) => (
                FitStatus::Failed,
                None,
                Some(failure("the fit could not run", e.to_string())),
            ),
            Err(e) => (
                FitStatus::Failed,
                None,
                Some(failure("the fit stopped unexpectedly", e.to_string())),
            ),
        };
        match self
            .store
            .finish(id, &self.owner, status, result, error)
            .await
        {
            Ok(true) => {}
            Ok(false) => {
                // Another instance took the fit over (this one's lease expired):
                // only its outcome counts, so this one is dropped.
                tracing::warn!(fit = %id, "fit outcome dropped: its lease had passed to another instance");
                return;
            }
            Err(e) => {
                tracing::error!(fit = %id, error = %e, "recording a finished fit failed");
                return;
            }
        }
        metrics::counter!("swayfit_fits_finished_total", "outcome" => status.as_str()).increment(1);
        metrics::histogram!("swayfit_fit_duration_seconds").record(secs);
        tracing::info!(fit = %id, status = status.as_str(), seconds = secs, "fit finished");
    }

    async fn cancel_was_requested(&self, id: &str) -> bool {
        matches!(self.store.get(id, None).await, Ok(Some(r)) if r.cancel_requested)
    }
}
