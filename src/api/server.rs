//! The accept loop: a cap on open connections, hyper's header-read timeout,
//! an idle timeout on every connection (HTTP/1 keep-alive and HTTP/2
//! alike) that shortens when the service is crowded, a cap on HTTP/2
//! streams, and a shutdown that keeps its promise: running fits go back to
//! the queue first, event streams end with a last event, and connections
//! get what is left of the grace.

use super::{AppState, Limits, router};
use hyper_util::rt::{TokioExecutor, TokioIo, TokioTimer};
use hyper_util::server::conn::auto::Builder;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};
use tokio::sync::{Semaphore, watch};

/// Serves until `shutdown` resolves; then hands running fits back to the
/// queue, ends event streams, and waits for open requests until
/// `shutdown_grace_s` after the signal before returning.
pub async fn serve(
    listener: tokio::net::TcpListener,
    state: AppState,
    shutdown: impl std::future::Future<Output = ()> + Send + 'static,
) -> std::io::Result<()> {
    let limits = state.limits;
    let pool = state.pool.clone();
    let stopping = state.stopping.clone();
    let app = router(state);
    let relaxed = connection_builder(&limits, limits.header_read_timeout_s);
    let crowded = connection_builder(&limits, limits.crowded_timeout_s);
    let (stop_connections, connections_stop) = watch::channel(false);
    let slots = Arc::new(Semaphore::new(limits.max_connections));
    let open_connections = Arc::new(OpenConnections::default());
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
        let slot = match Arc::clone(&slots).try_acquire_owned() {
            Ok(slot) => slot,
            // Full: an idle connection (half-open, or kept alive with
            // nothing in flight) makes room, so a flood of them cannot keep
            // a real request, /healthz among them, out.
            Err(_) => match make_room(&open_connections, &slots).await {
                Some(slot) => slot,
                None => {
                    // Closing at once keeps descriptors for the connections that
                    // are served.
                    refused.hit();
                    drop(stream);
                    continue;
                }
            },
        };
        let open = limits.max_connections - slots.available_permits();
        let is_crowded = open as f64 >= limits.crowded_share * limits.max_connections as f64;
        let (builder, idle_s) = if is_crowded {
            (&crowded, limits.crowded_timeout_s)
        } else {
            (&relaxed, limits.header_read_timeout_s)
        };
        let _ = stream.set_nodelay(true);
        let activity = Arc::new(Activity::default());
        let service = hyper::service::service_fn({
            let app = app.clone();
            let activity = Arc::clone(&activity);
            move |req| {
                let guard = activity.begin();
                let call = tower::ServiceExt::oneshot(app.clone(), req);
                async move {
                    let res = call.await;
                    drop(guard);
                    res
                }
            }
        });
        let conn = builder
            .serve_connection(TokioIo::new(stream), service)
            .into_owned();
        let stop = connections_stop.clone();
        let idle = Duration::from_secs_f64(idle_s);
        let registered = open_connections.register(Arc::clone(&activity), slot);
        let task = tokio::spawn(async move {
            let _registered = registered;
            drive(conn, activity, idle, stop).await;
        });
        open_connections.set_abort(task.abort_handle());
    }
    drop(listener);
    let deadline = tokio::time::Instant::now() + Duration::from_secs_f64(limits.shutdown_grace_s);
    tracing::info!("shutting down: running fits go back to the queue");
    let _ = stopping.send(true);
    pool.shutdown(deadline).await;
    let _ = stop_connections.send(true);
    let every_slot = slots.acquire_many(limits.max_connections as u32);
    if tokio::time::timeout_at(deadline, every_slot).await.is_err() {
        tracing::warn!(
            grace_s = limits.shutdown_grace_s,
            "requests still open after the grace period are cut"
        );
    }
    Ok(())
}

/// hyper's settings for a connection that must send its request within
/// `request_timeout_s`.
fn connection_builder(limits: &Limits, request_timeout_s: f64) -> Builder<TokioExecutor> {
    let mut builder = Builder::new(TokioExecutor::new());
    builder
        .http1()
        .timer(TokioTimer::new())
        .header_read_timeout(Duration::from_secs_f64(request_timeout_s));
    builder
        .http2()
        .timer(TokioTimer::new())
        .max_concurrent_streams(limits.max_streams_per_connection)
        .keep_alive_interval(Duration::from_secs_f64(limits.header_read_timeout_s))
        .keep_alive_timeout(Duration::from_secs_f64(limits.header_read_timeout_s));
    builder
}

/// The open connections, so that a full server can close an idle one.
#[derive(Default)]
struct OpenConnections {
    next_id: AtomicUsize,
    open: std::sync::Mutex<std::collections::BTreeMap<usize, OpenConnection>>,
}

struct OpenConnection {
    activity: Arc<Activity>,
    abort: Option<tokio::task::AbortHandle>,
}

/// A connection's place among the open ones and its slot, both given back
/// when its task ends or is aborted.
struct Registered {
    id: usize,
    connections: std::sync::Weak<OpenConnections>,
    _slot: tokio::sync::OwnedSemaphorePermit,
}

impl Drop for Registered {
    fn drop(&mut self) {
        if let Some(c) = self.connections.upgrade()
            && let Ok(mut open) = c.open.lock()
        {
            open.remove(&self.id);
        }
    }
}

impl OpenConnections {
    fn register(
        self: &Arc<Self>,
        activity: Arc<Activity>,
        slot: tokio::sync::OwnedSemaphorePermit,
    ) -> Registered {
        let id = self.next_id.fetch_add(1, Ordering::SeqCst);
        if let Ok(mut open) = self.open.lock() {
            open.insert(
                id,
                OpenConnection {
                    activity,
                    abort: None,
                },
            );
        }
        Registered {
            id,
            connections: Arc::downgrade(self),
            _slot: slot,
        }
    }

    /// The abort handle of the connection registered last.
    fn set_abort(&self, abort: tokio::task::AbortHandle) {
        if let Ok(mut open) = self.open.lock()
            && let Some((_, c)) = open.iter_mut().next_back()
            && c.abort.is_none()
        {
            c.abort = Some(abort);
        }
    }

    /// Closes the oldest connection that has nothing in flight, preferring
    /// one that never sent a request; false when every one is busy.
    fn close_an_idle_one(&self) -> bool {
        let Ok(open) = self.open.lock() else {
            return false;
        };
        let idle = |c: &&OpenConnection| c.activity.in_flight.load(Ordering::SeqCst) == 0;
        let never_asked = open
            .values()
            .filter(idle)
            .find(|c| c.activity.requests.load(Ordering::SeqCst) == 0);
        let victim = never_asked.or_else(|| open.values().find(idle));
        match victim.and_then(|c| c.abort.as_ref()) {
            Some(abort) => {
                abort.abort();
                true
            }
            None => false,
        }
    }
}

/// Longest wait for the slot of a connection closed to make room.
const ROOM_WAIT: Duration = Duration::from_millis(200);

/// A slot freed by closing an idle connection, if one can be.
async fn make_room(
    open: &OpenConnections,
    slots: &Arc<Semaphore>,
) -> Option<tokio::sync::OwnedSemaphorePermit> {
    if !open.close_an_idle_one() {
        return None;
    }
    tokio::time::timeout(ROOM_WAIT, Arc::clone(slots).acquire_owned())
        .await
        .ok()?
        .ok()
}

/// What one connection is doing: requests in flight, how many it has
/// sent, and when the last one began or ended.
struct Activity {
    in_flight: AtomicUsize,
    requests: AtomicUsize,
    last: std::sync::Mutex<Instant>,
}

impl Default for Activity {
    fn default() -> Self {
        Activity {
            in_flight: AtomicUsize::new(0),
            requests: AtomicUsize::new(0),
            last: std::sync::Mutex::new(Instant::now()),
        }
    }
}

/// A request in flight; its end is activity too.
struct InFlight(Arc<Activity>);

impl Activity {
    fn begin(self: &Arc<Self>) -> InFlight {
        self.in_flight.fetch_add(1, Ordering::SeqCst);
        self.requests.fetch_add(1, Ordering::SeqCst);
        self.touch();
        InFlight(Arc::clone(self))
    }

    fn touch(&self) {
        if let Ok(mut last) = self.last.lock() {
            *last = Instant::now();
        }
    }

    /// How long the connection has had no request in flight.
    fn idle_for(&self) -> Duration {
        if self.in_flight.load(Ordering::SeqCst) > 0 {
            return Duration::ZERO;
        }
        self.last.lock().map_or(Duration::ZERO, |t| t.elapsed())
    }
}

impl Drop for InFlight {
    fn drop(&mut self) {
        self.0.in_flight.fetch_sub(1, Ordering::SeqCst);
        self.0.touch();
    }
}

/// Runs a connection until it ends; closes it gracefully (requests in
/// flight finish, nothing new is read) when it has been idle for `idle` or
/// the server stops.
async fn drive<C>(conn: C, activity: Arc<Activity>, idle: Duration, mut stop: watch::Receiver<bool>)
where
    C: GracefulConnection,
{
    tokio::pin!(conn);
    let mut ticks = tokio::time::interval(idle.min(Duration::from_secs(1)) / 2);
    loop {
        tokio::select! {
            _ = conn.as_mut() => return,
            _ = stop.changed() => break,
            _ = ticks.tick() => if activity.idle_for() >= idle { break },
        }
    }
    conn.as_mut().graceful_shutdown();
    let _ = conn.await;
}

/// A hyper connection that can be told to finish gracefully.
trait GracefulConnection: std::future::Future + Send {
    fn graceful_shutdown(self: std::pin::Pin<&mut Self>);
}

impl<I, S, E> GracefulConnection for hyper_util::server::conn::auto::Connection<'static, I, S, E>
where
    Self: std::future::Future + Send,
    S: hyper::service::HttpService<hyper::body::Incoming>,
    S::Error: Into<Box<dyn std::error::Error + Send + Sync>>,
    S::ResBody: hyper::body::Body + Send + 'static,
    <S::ResBody as hyper::body::Body>::Error: Into<Box<dyn std::error::Error + Send + Sync>>,
    I: hyper::rt::Read + hyper::rt::Write + Unpin + Send + 'static,
    E: hyper::rt::bounds::Http2ServerConnExec<S::Future, S::ResBody>,
{
    fn graceful_shutdown(self: std::pin::Pin<&mut Self>) {
        hyper_util::server::conn::auto::Connection::graceful_shutdown(self)
    }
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
