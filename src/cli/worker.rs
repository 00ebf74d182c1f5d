//! `swayfit worker`: the queue's consumer without the API, for compute
//! nodes beside `swayfit serve` instances on one PostgreSQL database (the
//! same claims, leases, fencing and retention as `serve`'s own workers).

use super::serve::{init_logging, shutdown_signal};
use anyhow::{Context, Result, bail};
use clap::Args;
use std::sync::Arc;
use std::time::Duration;
use swayfit::jobs::{FitStatus, FitStore, WorkerPool, WorkerSettings};

#[derive(Debug, Args)]
pub struct WorkerArgs {
    /// The queue's database, shared with the API instances:
    /// `postgres://USER:PASSWORD@HOST:PORT/DB` (the embedded SQLite file is
    /// one process's: there `swayfit serve` runs its own fits).
    #[arg(long, env = "SWAYFIT_DATABASE_URL")]
    pub database_url: String,
    /// Most threads fitting at once (replicates included); default the number of cores.
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=4096))]
    pub workers: Option<u32>,
    /// Lease on a running fit, s: a worker that dies loses its fits to the
    /// others this long after its last heartbeat (one a second). Give every
    /// process of one database the same.
    #[arg(long, env = "SWAYFIT_LEASE_SECONDS", default_value_t = swayfit::api::Limits::default().lease_s,
          value_parser = clap::value_parser!(i64).range(3..=3600))]
    pub lease_seconds: i64,
    /// Delete finished fits this many days after they finished (as `serve
    /// --retention-days`); default: keep them.
    #[arg(long, env = "SWAYFIT_RETENTION_DAYS")]
    pub retention_days: Option<f64>,
    /// Serve `/metrics` (Prometheus text, counts only, no key) and
    /// `/healthz` on this address, e.g. `0.0.0.0:9184`; the address is
    /// printed as `metrics on http://…`.
    #[arg(long, value_name = "ADDR")]
    pub metrics_addr: Option<String>,
    /// Seconds between the status lines in the log (queue depth, fits
    /// running, this worker's busy threads).
    #[arg(long, default_value_t = 60.0)]
    pub status_every_s: f64,
    /// Seconds to wait at SIGTERM for running fits to go back to the queue.
    #[arg(long, default_value_t = swayfit::api::Limits::default().shutdown_grace_s)]
    pub shutdown_grace: f64,
}

pub(super) fn run_worker(a: WorkerArgs) -> Result<()> {
    init_logging();
    let database = swayfit::jobs::redact_database_url(&a.database_url);
    if !swayfit::jobs::is_shared_database(&a.database_url) {
        bail!(
            "--database-url {database}: a worker needs the database the API instances share (postgres://…); with the embedded SQLite file, `swayfit serve` runs the fits itself"
        );
    }
    for (flag, v) in [
        ("--status-every-s", a.status_every_s),
        ("--shutdown-grace", a.shutdown_grace),
    ] {
        if !(v.is_finite() && v > 0.0 && v <= 3600.0) {
            bail!("{flag} {v}: give seconds in (0, 3600]");
        }
    }
    let retention = a
        .retention_days
        .map(swayfit::jobs::RetentionPolicy::from_days)
        .transpose()
        .context("--retention-days")?;
    let workers = a.workers.map_or_else(
        || std::thread::available_parallelism().map_or(1, |n| n.get()),
        |n| n as usize,
    );
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .context("cannot start the runtime")?;
    rt.block_on(async move {
        let store = swayfit::jobs::open(&a.database_url)
            .await
            .with_context(|| format!("cannot open the database {database}"))?;
        let settings = WorkerSettings {
            workers,
            lease_s: a.lease_seconds,
            ..WorkerSettings::default()
        };
        let (pool, _dispatcher) =
            swayfit::jobs::join_queue(Arc::clone(&store), settings, retention).await?;
        if let Some(addr) = &a.metrics_addr {
            let listener = tokio::net::TcpListener::bind(addr)
                .await
                .with_context(|| format!("--metrics-addr: cannot listen on {addr}"))?;
            let local = listener.local_addr()?;
            println!("metrics on http://{local}");
            let app = swayfit::api::worker_router(Arc::clone(&store), Arc::clone(&pool));
            tokio::spawn(async move {
                if let Err(e) = axum::serve(listener, app).await {
                    tracing::error!(error = %e, "the metrics listener stopped");
                }
            });
        } else {
            println!("worker on {database}");
        }
        tracing::info!(workers, database = %database, lease_s = a.lease_seconds, "swayfit worker started");
        tokio::spawn(log_status(
            Arc::clone(&store),
            Arc::clone(&pool),
            Duration::from_secs_f64(a.status_every_s),
        ));
        shutdown_signal().await;
        tracing::info!("stopping: running fits go back to the queue");
        let deadline = tokio::time::Instant::now() + Duration::from_secs_f64(a.shutdown_grace);
        pool.shutdown(deadline).await;
        tracing::info!("stopped");
        Ok::<(), anyhow::Error>(())
    })?;
    rt.shutdown_timeout(super::serve::RUNTIME_EXIT);
    Ok(())
}

/// A status line every `every`: the queue as the store counts it and this
/// worker's threads (the log is a compute node's metrics).
async fn log_status(store: Arc<dyn FitStore>, pool: Arc<WorkerPool>, every: Duration) {
    let mut tick = tokio::time::interval(every);
    tick.tick().await;
    loop {
        tick.tick().await;
        match store.counts().await {
            Ok(counts) => {
                let n = |s: FitStatus| counts.get(&s).copied().unwrap_or(0);
                tracing::info!(
                    queued = n(FitStatus::Queued),
                    running = n(FitStatus::Running),
                    succeeded = n(FitStatus::Succeeded),
                    failed = n(FitStatus::Failed),
                    busy_threads = pool.busy_threads(),
                    workers = pool.workers(),
                    "status"
                );
            }
            Err(e) => tracing::warn!(error = %e, "status: the store does not answer"),
        }
    }
}
