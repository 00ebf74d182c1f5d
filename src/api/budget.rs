//! Every request's budget before its work: the body's size by content type
//! (declared length refused before a byte is read, streamed bodies cut at
//! the limit), a deadline on the body (a minimum rate after a grace), and a
//! bound on uploads parsed at once, so one request's memory is a small
//! multiple of its accepted size, the service's a small multiple of that,
//! and no upload holds its permit longer than its deadline. HTTP/1.1 and
//! HTTP/2 are held alike: a body counts by what it carries, not by its
//! headers (an HTTP/2 stream needs no Content-Length).

use super::Limits;
use super::problem::kind;
use super::problem::too_large;
use axum::body::Body;
use axum::extract::{Request, State};
use axum::http::{Method, header};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use hyper::body::{Body as HttpBody, Frame, SizeHint};
use std::pin::Pin;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::task::{Context, Poll};
use std::time::Duration;
use tokio::sync::Semaphore;
use tokio::time::{Instant, Sleep};

/// What the budget layer holds: the limits and the upload permits.
#[derive(Clone)]
pub struct Budget {
    pub limits: Limits,
    uploads: Arc<Semaphore>,
}

impl Budget {
    pub fn new(limits: Limits) -> Self {
        Budget {
            limits,
            uploads: Arc::new(Semaphore::new(limits.max_concurrent_uploads.max(1))),
        }
    }
}

/// The kind of body a Content-Type announces, for its size limit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum BodyClass {
    /// `application/json`: small documents (fit requests, parameter sets).
    Json,
    /// Recordings (`text/csv`, multipart) and anything else.
    Upload,
}

fn body_class(req: &Request) -> BodyClass {
    let json = req
        .headers()
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|ct| {
            ct.split(';')
                .next()
                .is_some_and(|m| m.trim().eq_ignore_ascii_case("application/json"))
        });
    if json {
        BodyClass::Json
    } else {
        BodyClass::Upload
    }
}

impl Limits {
    /// The largest body of a class, bytes, with the limit's name.
    fn body_limit(&self, class: BodyClass) -> (usize, &'static str) {
        match class {
            BodyClass::Json => (self.max_json_body_bytes, "max_json_body_bytes"),
            BodyClass::Upload => (self.max_body_bytes, "max_body_bytes"),
        }
    }
}

/// A size in the units a person reads (kB below 1 MB).
pub(crate) fn human_bytes(n: usize) -> String {
    if n >= 1_000_000 {
        format!("{} MB", n as f64 / 1e6)
    } else {
        format!("{} kB", n as f64 / 1e3)
    }
}

/// Refuses a declared Content-Length over the body's limit before reading
/// a byte, cuts a streamed body at it (the extractors then answer 413), and
/// lets only `max_concurrent_uploads` uploads be read and parsed at once.
pub async fn enforce(State(budget): State<Budget>, req: Request, next: Next) -> Response {
    let class = body_class(&req);
    let (limit, name) = budget.limits.body_limit(class);
    let declared = req
        .headers()
        .get(header::CONTENT_LENGTH)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.parse::<u64>().ok());
    if let Some(n) = declared
        && n > limit as u64
    {
        let what = match class {
            BodyClass::Json => "a JSON body",
            BodyClass::Upload => "an upload",
        };
        return closing(
            too_large(
                kind::PAYLOAD_TOO_LARGE,
                format!(
                    "Content-Length {n} exceeds the {} limit of {what}; split the upload or send a shorter recording",
                    human_bytes(limit)
                ),
                name,
            )
            .into_response(),
        );
    }
    let (parts, body) = req.into_parts();
    // What the body carries decides, not its headers: an HTTP/2 stream
    // without a Content-Length has a body all the same.
    let has_body = !body.is_end_stream() && body.size_hint().exact() != Some(0);
    let expired = Arc::new(AtomicBool::new(false));
    let body = DeadlineBody::new(
        http_body_util::Limited::new(body, limit),
        &budget.limits,
        Arc::clone(&expired),
    );
    let req = Request::from_parts(parts, Body::new(body));
    let res = if class == BodyClass::Upload && has_body && req.method() == Method::POST {
        // Waits (the client's body stays unread in the socket) rather than
        // refusing at once: an upload is worth its turn, and every holder
        // lets go by its body deadline, so the wait is bounded too.
        let wait = Duration::from_secs_f64(budget.limits.upload_wait_s);
        let permit = tokio::time::timeout(wait, budget.uploads.clone().acquire_owned()).await;
        let _permit = match permit {
            Ok(Ok(p)) => p,
            Ok(Err(_)) => {
                return super::Problem::internal("the upload limiter is closed").into_response();
            }
            Err(_) => {
                return closing(
                    super::Problem::of(
                        kind::UPLOADS_BUSY,
                        format!(
                            "{} uploads are being read and none finished within {} s; retry shortly",
                            budget.limits.max_concurrent_uploads, budget.limits.upload_wait_s
                        ),
                    )
                    .retry(5)
                    .with_limit("max_concurrent_uploads")
                    .into_response(),
                );
            }
        };
        next.run(req).await
    } else {
        next.run(req).await
    };
    if expired.load(Ordering::SeqCst) {
        return closing(body_too_slow(&budget.limits).into_response());
    }
    after_body(res, has_body)
}

/// The 408 of a body slower than the minimum rate.
fn body_too_slow(limits: &Limits) -> super::Problem {
    super::Problem::of(
        kind::BODY_TOO_SLOW,
        format!(
            "the body did not arrive in time: after {} s it must keep at least {} per second; send it again on a faster link, or compressed",
            limits.body_grace_s,
            human_bytes(limits.min_body_rate_bytes_per_s)
        ),
    )
    .with_limit("min_body_rate_bytes_per_s")
}

/// A request body that must arrive by its deadline: `body_grace_s` from the
/// start plus one second per `min_body_rate_bytes_per_s` bytes received.
/// Past it the body ends with an error (the handler stops reading, its
/// upload permit is released) and `expired` tells the budget layer to
/// answer 408.
struct DeadlineBody<B> {
    inner: B,
    started: Instant,
    grace: Duration,
    min_rate_bytes_per_s: f64,
    received: u64,
    sleep: Pin<Box<Sleep>>,
    expired: Arc<AtomicBool>,
}

impl<B> DeadlineBody<B> {
    fn new(inner: B, limits: &Limits, expired: Arc<AtomicBool>) -> Self {
        let started = Instant::now();
        let grace = Duration::from_secs_f64(limits.body_grace_s);
        DeadlineBody {
            inner,
            started,
            grace,
            min_rate_bytes_per_s: limits.min_body_rate_bytes_per_s.max(1) as f64,
            received: 0,
            sleep: Box::pin(tokio::time::sleep_until(started + grace)),
            expired,
        }
    }

    fn deadline(&self) -> Instant {
        self.started
            + self.grace
            + Duration::from_secs_f64(self.received as f64 / self.min_rate_bytes_per_s)
    }
}

/// The error a body past its deadline ends with.
#[derive(Debug, thiserror::Error)]
#[error("the request body arrived slower than the minimum rate")]
struct BodyTooSlow;

impl<B> HttpBody for DeadlineBody<B>
where
    B: HttpBody<Data = axum::body::Bytes> + Unpin,
    B::Error: Into<axum::BoxError>,
{
    type Data = axum::body::Bytes;
    type Error = axum::BoxError;

    fn poll_frame(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
    ) -> Poll<Option<Result<Frame<Self::Data>, Self::Error>>> {
        let this = self.get_mut();
        match Pin::new(&mut this.inner).poll_frame(cx) {
            Poll::Ready(Some(Ok(frame))) => {
                if let Some(data) = frame.data_ref() {
                    this.received += data.len() as u64;
                }
                Poll::Ready(Some(Ok(frame)))
            }
            Poll::Ready(Some(Err(e))) => Poll::Ready(Some(Err(e.into()))),
            Poll::Ready(None) => Poll::Ready(None),
            Poll::Pending => {
                let deadline = this.deadline();
                if this.sleep.deadline() != deadline {
                    this.sleep.as_mut().reset(deadline);
                }
                match this.sleep.as_mut().poll(cx) {
                    Poll::Ready(()) => {
                        this.expired.store(true, Ordering::SeqCst);
                        Poll::Ready(Some(Err(BodyTooSlow.into())))
                    }
                    Poll::Pending => Poll::Pending,
                }
            }
        }
    }

    fn is_end_stream(&self) -> bool {
        self.inner.is_end_stream()
    }

    fn size_hint(&self) -> SizeHint {
        self.inner.size_hint()
    }
}

/// An error answered to a request with a body may leave some of it unread
/// (a bad query is refused before the upload is read): the connection is
/// then closed after the answer, and saying so keeps a client from sending
/// its next request on it.
fn after_body(res: Response, has_body: bool) -> Response {
    let status = res.status();
    if has_body && (status.is_client_error() || status.is_server_error()) {
        closing(res)
    } else {
        res
    }
}

fn closing(mut res: Response) -> Response {
    res.headers_mut().insert(
        header::CONNECTION,
        axum::http::HeaderValue::from_static("close"),
    );
    res
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_read_as_people_write_them() {
        assert_eq!(human_bytes(50_000_000), "50 MB");
        assert_eq!(human_bytes(1_000_000), "1 MB");
        assert_eq!(human_bytes(64_000), "64 kB");
    }
}
