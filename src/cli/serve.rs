//! `swayfit serve`: the service, its limits and keys.

use super::*;

#[derive(Debug, Args)]
pub struct ServeArgs {
    /// Address to listen on.
    #[arg(long, default_value = "127.0.0.1:8080")]
    pub addr: String,
    /// Database: `sqlite://PATH` (embedded, created if missing; one
    /// process) or `postgres://USER:PASSWORD@HOST:PORT/DB` (shared by several
    /// instances behind a load balancer).
    #[arg(
        long,
        env = "SWAYFIT_DATABASE_URL",
        default_value = "sqlite://swayfit.db"
    )]
    pub database_url: String,
    /// Most threads fitting at once (replicates included); default the
    /// number of cores. 0 on PostgreSQL: an API-only front whose fits
    /// `swayfit worker` processes run.
    #[arg(long)]
    pub workers: Option<usize>,
    /// An origin (scheme://host[:port]) allowed cross-origin requests;
    /// repeatable. None by default.
    #[arg(long, env = "SWAYFIT_CORS_ORIGIN", value_delimiter = ',')]
    pub cors_origin: Vec<String>,
    /// Most queued fits before new ones get 503.
    #[arg(long, default_value_t = swayfit::api::Limits::default().max_queue)]
    pub max_queue: i64,
    /// API keys, one `LABEL TOKEN` per line: requests then need
    /// `Authorization: Bearer TOKEN` and see only their label's fits.
    /// Without it the service is open to anyone who reaches the port.
    #[arg(long, env = "SWAYFIT_API_KEY_FILE")]
    pub api_key_file: Option<std::path::PathBuf>,
    /// Serve `/metrics` without a key (counts only; for a scraper on a private network).
    #[arg(long, env = "SWAYFIT_PUBLIC_METRICS")]
    pub public_metrics: bool,
    /// Delete finished fits (their recordings, results and reports) this many
    /// days after they finished; fractions allowed. Default: keep them.
    #[arg(long, env = "SWAYFIT_RETENTION_DAYS")]
    pub retention_days: Option<f64>,
    /// Most queued fits of one lab (with API keys), so that one lab cannot
    /// fill the queue for the others.
    #[arg(long, env = "SWAYFIT_MAX_QUEUE_PER_LAB", default_value_t = swayfit::api::Limits::default().max_queue_per_lab)]
    pub max_queue_per_lab: i64,
    /// A label whose keys may read `/metrics` (which counts every lab's
    /// fits); repeatable. Other labs' keys get 403.
    #[arg(long, env = "SWAYFIT_METRICS_LAB", value_delimiter = ',')]
    pub metrics_lab: Vec<String>,
    /// Most open connections; more are closed at once (keep it under the
    /// process's descriptor limit, `ulimit -n`).
    #[arg(long, default_value_t = swayfit::api::Limits::default().max_connections as u32,
          value_parser = clap::value_parser!(u32).range(1..=1_000_000))]
    pub max_connections: u32,
    /// Seconds a client has to send a request's headers; a keep-alive
    /// connection idle this long is closed.
    #[arg(long, default_value_t = swayfit::api::Limits::default().header_read_timeout_s)]
    pub header_read_timeout: f64,
    /// Seconds to wait for open requests at shutdown, after running fits
    /// went back to the queue.
    #[arg(long, default_value_t = swayfit::api::Limits::default().shutdown_grace_s)]
    pub shutdown_grace: f64,
    /// Lease on a running fit, s: an instance that dies loses its fits to
    /// the others this long after its last heartbeat (one a second).
    #[arg(long, env = "SWAYFIT_LEASE_SECONDS", default_value_t = swayfit::api::Limits::default().lease_s,
          value_parser = clap::value_parser!(i64).range(3..=3600))]
    pub lease_seconds: i64,
}

/// Logs to stderr at `RUST_LOG` (default info), coloured only at a terminal.
pub(super) fn init_logging() {
    use std::io::IsTerminal;
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        // Colour codes only for a person at a terminal, not in log files.
        .with_ansi(std::io::stderr().is_terminal())
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info")),
        )
        .init();
}

pub(super) fn run_serve(a: ServeArgs) -> Result<()> {
    init_logging();
    let workers = a
        .workers
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    if workers == 0 && !swayfit::jobs::is_shared_database(&a.database_url) {
        bail!(
            "--workers 0 on {}: an API-only front needs a database that `swayfit worker`s share (postgres://…); the embedded SQLite file is this process's, which would then run no fit",
            swayfit::jobs::redact_database_url(&a.database_url)
        );
    }
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .context("cannot start the runtime")?;
    let keys = a
        .api_key_file
        .as_deref()
        .map(swayfit::api::ApiKeys::load)
        .transpose()?;
    let retention = a
        .retention_days
        .map(swayfit::jobs::RetentionPolicy::from_days)
        .transpose()
        .context("--retention-days")?;
    let database = swayfit::jobs::redact_database_url(&a.database_url);
    // Checked before anything starts: a bad origin is a start-up error, not a panic later.
    let cors_origins = a
        .cors_origin
        .iter()
        .map(|o| {
            swayfit::api::parse_cors_origin(o).map_err(|e| anyhow::anyhow!("--cors-origin: {e}"))
        })
        .collect::<Result<Vec<_>>>()?;
    for (flag, v) in [
        ("--header-read-timeout", a.header_read_timeout),
        ("--shutdown-grace", a.shutdown_grace),
    ] {
        if !(v.is_finite() && v > 0.0 && v <= 3600.0) {
            bail!("{flag} {v}: give seconds in (0, 3600]");
        }
    }
    rt.block_on(async move {
        match &keys {
            Some(k) => tracing::info!(labs = ?k.labs(), "API keys required"),
            None => tracing::warn!(
                "no --api-key-file: the service is open, anyone who reaches the port reads every fit"
            ),
        }
        if let Some(r) = &retention {
            tracing::info!(days = r.keep().as_secs_f64() / 86_400.0, "finished fits are deleted after their retention");
        }
        let cfg = swayfit::api::ServeConfig {
            database_url: a.database_url.clone(),
            workers,
            limits: swayfit::api::Limits {
                max_queue: a.max_queue,
                max_queue_per_lab: a.max_queue_per_lab,
                max_connections: a.max_connections as usize,
                header_read_timeout_s: a.header_read_timeout,
                shutdown_grace_s: a.shutdown_grace,
                lease_s: a.lease_seconds,
                ..swayfit::api::Limits::default()
            },
            access: swayfit::api::AccessControl {
                keys,
                public_metrics: a.public_metrics,
                metrics_labs: a.metrics_lab.clone(),
            },
            retention,
            cors_origins,
        };
        let (state, _dispatcher) = swayfit::api::start(&cfg)
            .await
            .with_context(|| format!("cannot open the database {database}"))?;
        reload_keys_on_hangup(Arc::clone(&state.access), a.api_key_file.clone())?;
        let listener = tokio::net::TcpListener::bind(&a.addr)
            .await
            .with_context(|| format!("cannot listen on {}", a.addr))?;
        let local = listener.local_addr()?;
        tracing::info!(addr = %local, workers, database = %database, "swayfit listening");
        // Scripts (and tests) read the bound address from stdout.
        println!("listening on http://{local}");
        swayfit::api::serve(listener, state, shutdown_signal()).await?;
        tracing::info!("stopped");
        Ok::<(), anyhow::Error>(())
    })?;
    // The grace is spent: blocking tasks still parsing or fitting (each
    // told to stop) are not waited for beyond a second, so the process
    // exits within grace + 1 s.
    rt.shutdown_timeout(RUNTIME_EXIT);
    Ok(())
}

/// How long the runtime waits for its blocking tasks after the grace.
pub(super) const RUNTIME_EXIT: std::time::Duration = std::time::Duration::from_millis(500);

/// Re-reads the key file on SIGHUP (tokens added work at once, tokens
/// removed are refused); a file that does not read keeps the keys in force.
/// The handler is in place before the service listens, so a SIGHUP never
/// ends the process.
fn reload_keys_on_hangup(
    access: Arc<swayfit::api::LiveAccess>,
    key_file: Option<std::path::PathBuf>,
) -> Result<()> {
    #[cfg(unix)]
    {
        use tokio::signal::unix::{SignalKind, signal};
        let mut hangups = signal(SignalKind::hangup()).context("cannot handle SIGHUP")?;
        tokio::spawn(async move {
            while hangups.recv().await.is_some() {
                let Some(path) = &key_file else {
                    tracing::info!(
                        "SIGHUP: the service runs without --api-key-file; nothing to reload"
                    );
                    continue;
                };
                match swayfit::api::ApiKeys::load(path).map(|k| access.replace_keys(k)) {
                    Ok(swayfit::api::Reload::Replaced { labs }) => {
                        tracing::info!(?labs, "SIGHUP: API keys reloaded")
                    }
                    Ok(swayfit::api::Reload::Open) => {
                        tracing::warn!(
                            "SIGHUP: the service started open; restart it to require keys"
                        )
                    }
                    Err(e) => {
                        tracing::error!(error = %e, "SIGHUP: API keys not reloaded; the previous keys stay in force")
                    }
                }
            }
        });
    }
    #[cfg(not(unix))]
    let _ = (access, key_file);
    Ok(())
}

pub(super) async fn shutdown_signal() {
    let ctrl_c = async {
        let _ = tokio::signal::ctrl_c().await;
    };
    #[cfg(unix)]
    let term = async {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut s) => {
                s.recv().await;
            }
            Err(_) => std::future::pending::<()>().await,
        }
    };
    #[cfg(not(unix))]
    let term = std::future::pending::<()>();
    tokio::select! {
        _ = ctrl_c => {}
        _ = term => {}
    }
}
