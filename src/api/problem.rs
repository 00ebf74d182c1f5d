//! RFC 9457 problem details: every error the API answers, with a stable
//! `type`, a `detail` that says what was wrong and what to do, and the
//! location (line, column, field) where there is one.

use crate::fit::FitError;
use crate::measures::MeasureError;
use crate::model::ModelError;
use crate::recording::RecordingError;
use crate::request::PlanError;
use crate::request::error::{Refusal, refusal};
use crate::spectral::ExpectedError;
use axum::http::{HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use serde::{Deserialize, Serialize};

/// A problem details object (`application/problem+json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[schema(example = json!({"type": "urn:swayfit:problem:not-a-number", "title": "A cell is not a number",
    "status": 400, "detail": "line 3, column 2 ('cop_ap_mm'): 'abc' is not a number; every cell of the time and AP columns must be numeric",
    "line": 3, "column": 2}))]
pub struct Problem {
    /// Stable identifier of the kind of problem (`urn:swayfit:problem:…`).
    #[serde(rename = "type")]
    pub kind: String,
    /// Short summary of the kind.
    pub title: String,
    /// HTTP status.
    pub status: u16,
    /// What exactly was wrong, and what to do.
    pub detail: String,
    /// Line of the upload the problem is on (from 1).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub line: Option<usize>,
    /// Column of the upload the problem is in (from 1).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub column: Option<usize>,
    /// Request field the problem is about.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub field: Option<String>,
    /// Seconds to wait before retrying (503).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub retry_after_s: Option<u64>,
    /// The service limit the request broke (a field of the limits table in docs/service.md).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub limit: Option<String>,
}

/// One kind of problem: the code of its `type` URN, its title and its status.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ProblemKind {
    pub status: u16,
    pub code: &'static str,
    pub title: &'static str,
}

impl ProblemKind {
    pub const fn new(status: StatusCode, code: &'static str, title: &'static str) -> Self {
        ProblemKind {
            status: status.as_u16(),
            code,
            title,
        }
    }

    /// A refusal of the core's, as its table names it.
    pub const fn core(r: Refusal) -> Self {
        ProblemKind {
            status: r.status,
            code: r.code,
            title: r.title,
        }
    }
}

/// The catalogue of the service's own problems (a recording's, a
/// measure's and a model's carry their codes from the core's errors).
/// Each code has one title and one status.
#[rustfmt::skip]
pub mod kind {
    use super::{ProblemKind, StatusCode};

    pub const FIT_NOT_FINISHED: ProblemKind = ProblemKind::new(StatusCode::CONFLICT, "fit-not-finished", "Fit not finished");
    pub const FORBIDDEN: ProblemKind = ProblemKind::new(StatusCode::FORBIDDEN, "forbidden", "Operators only");
    pub const IDEMPOTENCY_KEY_REUSED: ProblemKind = ProblemKind::new(StatusCode::UNPROCESSABLE_ENTITY, "idempotency-key-reused", "Idempotency-Key reused");
    pub const INVALID_IDEMPOTENCY_KEY: ProblemKind = ProblemKind::new(StatusCode::BAD_REQUEST, "invalid-idempotency-key", "Invalid Idempotency-Key");
    pub const INVALID_PAGE_TOKEN: ProblemKind = ProblemKind::new(StatusCode::BAD_REQUEST, "invalid-page-token", "Invalid page token");
    pub const INVALID_PATH: ProblemKind = ProblemKind::new(StatusCode::BAD_REQUEST, "invalid-path", "Invalid path");
    pub const INVALID_QUERY: ProblemKind = ProblemKind::new(StatusCode::BAD_REQUEST, "invalid-query", "Invalid query parameters");
    pub const INVALID_REQUEST: ProblemKind = ProblemKind::new(StatusCode::UNPROCESSABLE_ENTITY, "invalid-request", "Invalid request");
    pub const MALFORMED_JSON: ProblemKind = ProblemKind::new(StatusCode::BAD_REQUEST, "malformed-json", "Malformed JSON");
    pub const METHOD_NOT_ALLOWED: ProblemKind = ProblemKind::new(StatusCode::METHOD_NOT_ALLOWED, "method-not-allowed", "Method not allowed");
    pub const MISSING_CONTENT_TYPE: ProblemKind = ProblemKind::new(StatusCode::UNSUPPORTED_MEDIA_TYPE, "missing-content-type", "Missing Content-Type");
    pub const NO_RESULT: ProblemKind = ProblemKind::new(StatusCode::CONFLICT, "no-result", "The fit has no result");
    pub const NOT_FOUND: ProblemKind = ProblemKind::new(StatusCode::NOT_FOUND, "not-found", "Not found");
    pub const QUERY_WITH_BODY_OPTIONS: ProblemKind = ProblemKind::new(StatusCode::BAD_REQUEST, "query-with-body-options", "Query parameters with a body that has options");
    pub const QUEUE_FULL: ProblemKind = ProblemKind::new(StatusCode::SERVICE_UNAVAILABLE, "queue-full", "Queue full");
    pub const STORAGE_FULL: ProblemKind = ProblemKind::new(StatusCode::INSUFFICIENT_STORAGE, "storage-full", "Storage full");
    pub const STORAGE_UNAVAILABLE: ProblemKind = ProblemKind::new(StatusCode::SERVICE_UNAVAILABLE, "storage-unavailable", "Storage unavailable");
    pub const UNAUTHORIZED: ProblemKind = ProblemKind::new(StatusCode::UNAUTHORIZED, "unauthorized", "API key needed");
    pub const UNKNOWN_PART: ProblemKind = ProblemKind::new(StatusCode::BAD_REQUEST, "unknown-part", "Unknown multipart part");
    pub const BODY_TOO_SLOW: ProblemKind = ProblemKind::new(StatusCode::REQUEST_TIMEOUT, "body-too-slow", "Body too slow");
    pub const UPLOADS_BUSY: ProblemKind = ProblemKind::new(StatusCode::SERVICE_UNAVAILABLE, "uploads-busy", "Uploads busy");
    pub const UNSUPPORTED_MEDIA_TYPE: ProblemKind = ProblemKind::new(StatusCode::UNSUPPORTED_MEDIA_TYPE, "unsupported-media-type", "Unsupported media type");
    pub const PAYLOAD_TOO_LARGE: ProblemKind = ProblemKind::new(StatusCode::PAYLOAD_TOO_LARGE, "payload-too-large", "Payload too large");
    pub const OPTIONS_TOO_LARGE: ProblemKind = ProblemKind::new(StatusCode::PAYLOAD_TOO_LARGE, "options-too-large", "Too large");
    /// A body that could not be read (its status is the reader's).
    pub const UNREADABLE_BODY: ProblemKind = ProblemKind::new(StatusCode::BAD_REQUEST, "unreadable-body", "Unreadable body");
}

impl Problem {
    /// A problem of a catalogued kind.
    pub fn of(kind: impl Into<ProblemKind>, detail: impl Into<String>) -> Self {
        let kind = kind.into();
        Self::new(kind.status, kind.code, kind.title, detail)
    }

    /// A problem of a kind outside the catalogue: the core errors' own
    /// codes and a failed fit's stored title.
    fn new(status: u16, code: &str, title: &str, detail: impl Into<String>) -> Self {
        Problem {
            kind: format!("urn:swayfit:problem:{code}"),
            title: title.to_string(),
            status,
            detail: detail.into(),
            line: None,
            column: None,
            field: None,
            retry_after_s: None,
            limit: None,
        }
    }

    /// How a fit that failed after it was accepted shows its failure.
    pub fn fit_failed(f: &crate::jobs::FitFailure) -> Self {
        Self::new(
            StatusCode::INTERNAL_SERVER_ERROR.as_u16(),
            "fit-failed",
            &f.title,
            f.detail.clone(),
        )
    }

    pub fn not_found(what: &str, id: &str) -> Self {
        Self::of(
            kind::NOT_FOUND,
            format!("no {what} with id '{id}'; list them with GET /v1/fits"),
        )
    }

    pub fn internal(detail: impl Into<String>) -> Self {
        Self::of(refusal::INTERNAL, detail)
    }

    /// Names the limit the request broke.
    pub fn with_limit(mut self, limit: &str) -> Self {
        self.limit = Some(limit.to_string());
        self
    }

    pub fn with_field(mut self, field: impl Into<String>) -> Self {
        self.field = Some(field.into());
        self
    }

    /// A JSON body that does not parse: 400 for syntax, 422 for a valid
    /// document of the wrong shape; serde's line and column are kept.
    pub fn from_json(e: &serde_json::Error, what: &str) -> Self {
        let syntax = matches!(
            e.classify(),
            serde_json::error::Category::Syntax | serde_json::error::Category::Eof
        );
        let mut p = if syntax {
            Problem::of(
                kind::MALFORMED_JSON,
                format!("{what} is not valid JSON: {e}"),
            )
        } else {
            Problem::of(kind::INVALID_REQUEST, format!("{what}: {e}"))
        };
        if e.line() > 0 {
            p.line = Some(e.line());
            p.column = Some(e.column());
        }
        p
    }

    /// Answer for an error the server cannot trace to the request: a full
    /// store is 507 (retrying soon will not help; readiness fails too), any
    /// other failure 503 with a retry.
    pub fn storage(e: crate::jobs::StoreError) -> Self {
        tracing::error!(error = %e, "storage failure");
        match e.kind {
            crate::jobs::StoreErrorKind::Full => Problem::of(
                kind::STORAGE_FULL,
                "the fit store is out of space, so nothing new can be kept; the operator must free disk space (or delete finished fits) before fits are accepted again",
            ),
            crate::jobs::StoreErrorKind::Unavailable => Problem::of(
                kind::STORAGE_UNAVAILABLE,
                "the fit store did not answer; retry in a few seconds",
            )
            .retry(5),
        }
    }

    pub fn retry(mut self, secs: u64) -> Self {
        self.retry_after_s = Some(secs);
        self
    }
}

/// A 413 that names the limit.
pub fn too_large(kind: ProblemKind, detail: String, limit: &str) -> Problem {
    Problem::of(kind, detail).with_limit(limit)
}

impl From<Refusal> for ProblemKind {
    fn from(r: Refusal) -> Self {
        ProblemKind::core(r)
    }
}

impl IntoResponse for Problem {
    fn into_response(self) -> Response {
        let status = StatusCode::from_u16(self.status).unwrap_or(StatusCode::INTERNAL_SERVER_ERROR);
        let body = serde_json::to_vec(&self).unwrap_or_default();
        let mut res = (status, body).into_response();
        res.headers_mut().insert(
            header::CONTENT_TYPE,
            HeaderValue::from_static("application/problem+json"),
        );
        if let Some(s) = self.retry_after_s
            && let Ok(v) = HeaderValue::from_str(&s.to_string())
        {
            res.headers_mut().insert(header::RETRY_AFTER, v);
        }
        res
    }
}

/// Every refusal of the core's, as its one table says it: code, title,
/// status, field, line and column, limit.
impl From<PlanError> for Problem {
    fn from(e: PlanError) -> Self {
        let r = e.refusal();
        let (line, column) = e.location();
        let detail = match &e {
            PlanError::NoTrials => "the request has no recording; add one per trial".to_string(),
            other => other.to_string(),
        };
        Problem {
            line,
            column,
            field: e.field(),
            limit: e.limit().map(str::to_string),
            ..Problem::of(ProblemKind::core(r), detail)
        }
    }
}

/// The core's errors reach the service through the request's table.
macro_rules! through_the_table {
    ($($t:ty),*) => {$(
        impl From<$t> for Problem {
            fn from(e: $t) -> Self {
                Problem::from(PlanError::from(e))
            }
        }
    )*};
}
through_the_table!(
    RecordingError,
    MeasureError,
    FitError,
    ModelError,
    ExpectedError
);

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fit::FitError;

    /// The core names each refusal's code and field (the Python package's
    /// exception carries them); the service's problem says the same.
    #[test]
    fn the_cores_codes_and_fields_are_the_services() {
        let cases = [
            PlanError::NoTrials,
            PlanError::TooManyTrials { max: 2 },
            PlanError::DuplicateTrials {
                first: "a".into(),
                second: "b".into(),
            },
            PlanError::TooLong {
                max_s: 1.0,
                reached_at: "a".into(),
            },
            PlanError::Option {
                field: "age".into(),
                detail: "x".into(),
            },
            PlanError::Measures(MeasureError::NoSway),
            PlanError::Fit(FitError::Options {
                field: "free",
                reason: "x".into(),
            }),
            PlanError::Fit(FitError::UnstableStart {
                fell_at_s: 1.0,
                min_kp: 9.0,
            }),
            PlanError::Fit(FitError::Trial {
                trial: "a".into(),
                reason: "x".into(),
            }),
        ];
        for e in cases {
            let (code, field) = (e.code(), e.field());
            let p = Problem::from(e);
            assert_eq!(p.kind, format!("urn:swayfit:problem:{code}"));
            if field.is_some() {
                assert_eq!(p.field, field);
            }
        }
    }
}
