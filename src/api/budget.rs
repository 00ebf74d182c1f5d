//! Every request's budget before its work: the body's size by content type
//! (declared length refused before a byte is read, streamed bodies cut at
//! the limit), and a bound on uploads parsed at once, so one request's
//! memory is a small multiple of its accepted size and the service's is a
//! small multiple of that.

use super::Limits;
use super::input::too_large;
use super::problem::kind;
use axum::body::Body;
use axum::extract::{Request, State};
use axum::http::{Method, header};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use std::sync::Arc;
use tokio::sync::Semaphore;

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
    let has_body =
        declared.is_some_and(|n| n > 0) || req.headers().contains_key(header::TRANSFER_ENCODING);
    let (parts, body) = req.into_parts();
    let req = Request::from_parts(parts, Body::new(http_body_util::Limited::new(body, limit)));
    if class == BodyClass::Upload && has_body && req.method() == Method::POST {
        // Waits (the client's body stays unread in the socket) rather than
        // refusing: an upload is worth its turn; timeouts bound the wait.
        let Ok(_permit) = budget.uploads.clone().acquire_owned().await else {
            return super::Problem::internal("the upload limiter is closed").into_response();
        };
        return after_body(next.run(req).await, has_body);
    }
    after_body(next.run(req).await, has_body)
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
