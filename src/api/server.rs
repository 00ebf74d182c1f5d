//! The accept loop: a cap on open connections, hyper's header-read timeout
//! (which also closes a keep-alive connection left idle), and a shutdown
//! that keeps its promise: running fits go back to the queue first, event
//! streams end with a last event, and connections get a bounded grace.

use super::{AppState, router};
use hyper_util::rt::{TokioExecutor, TokioIo, TokioTimer};
use hyper_util::server::conn::auto::Builder;
use hyper_util::server::graceful::GracefulShutdown;
use hyper_util::service::TowerToHyperService;
use std::sync::Arc;
use std::time::{Duration, Instant};
use tokio::sync::Semaphore;

/// Serves until `shutdown` resolves; then hands running fits back to the
/// queue, ends event streams, and waits at most `shutdown_grace_s` for
/// open requests before returning.
pub async fn serve(
    listener: tokio::net::TcpListener,
    state: AppState,
    shutdown: impl std::future::Future<Output = ()> + Send + 'static,
) -> std::io::Result<()> {
    let limits = state.limits;
    let pool = state.pool.clone();
    let stopping = state.stopping.clone();
    let app = router(state);
    let mut builder = Builder::new(TokioExecutor::new());
    builder
        .http1()
        .timer(TokioTimer::new())
        .header_read_timeout(Duration::from_secs_f64(limits.header_read_timeout_s));
    builder
        .http2()
        .timer(TokioTimer::new())
        .keep_alive_interval(Duration::from_secs_f64(limits.header_read_timeout_s));
    let graceful = GracefulShutdown::new();
    let slots = Arc::new(Semaphore::new(limits.max_connections));
    let mut refused = RateLimitedWarning::new("connection refused: --max-connections reached");
    tokio::pin!(shutdown);
    loop {
        let accepted = tokio::select! {
            a = listener.accept() => a,
            _ = &mut shutdown => break,
        };
        let stream = match accepted {
            Ok((stream, _peer)) => stream,
            Err(e) => {
                // Out of descriptors or a reset before accept: keep serving.
                tracing::warn!(error = %e, "accept failed");
                tokio::time::sleep(Duration::from_millis(50)).await;
                continue;
            }
        };
        let Ok(slot) = Arc::clone(&slots).try_acquire_owned() else {
            // Closing at once keeps descriptors for the connections that
            // are served (and for /healthz).
            refused.hit();
            drop(stream);
            continue;
        };
        let _ = stream.set_nodelay(true);
        let service = TowerToHyperService::new(app.clone());
        let conn = builder
            .serve_connection(TokioIo::new(stream), service)
            .into_owned();
        let conn = graceful.watch(conn);
        tokio::spawn(async move {
            let _ = conn.await;
            drop(slot);
        });
    }
    drop(listener);
    tracing::info!("shutting down: running fits go back to the queue");
    let _ = stopping.send(true);
    let deadline = tokio::time::Instant::now() + Duration::from_secs_f64(limits.shutdown_grace_s);
    pool.shutdown(deadline).await;
    tokio::select! {
        _ = graceful.shutdown() => {}
        _ = tokio::time::sleep_until(deadline) => {
            tracing::warn!(grace_s = limits.shutdown_grace_s, "requests still open after the grace period are cut");
        }
    }
    Ok(())
}

/// A warning logged at most once a minute, with how often it happened.
struct RateLimitedWarning {
    what: &'static str,
    last: Option<Instant>,
    since: u64,
}

impl RateLimitedWarning {
    fn new(what: &'static str) -> Self {
        RateLimitedWarning {
            what,
            last: None,
            since: 0,
        }
    }

    fn hit(&mut self) {
        self.since += 1;
        if self
            .last
            .is_none_or(|t| t.elapsed() >= Duration::from_secs(60))
        {
            tracing::warn!(times = self.since, "{}", self.what);
            self.last = Some(Instant::now());
            self.since = 0;
        }
    }
}
