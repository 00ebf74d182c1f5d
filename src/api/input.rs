//! Turning request bodies into core inputs: content types, CSV uploads
//! (plain or multipart), JSON and query strings. What the inputs mean is
//! the core's front door (`fit::FitRequest`).

use super::dto::RecordingOptions;
use super::problem::{Problem, ProblemKind, kind, too_large};
use super::{AppState, Limits};
use crate::request::TrialUpload;
use crate::request::error::refusal;
use axum::body::Bytes;
use axum::extract::{FromRequest, Multipart, Request};
use axum::http::{HeaderMap, StatusCode, header};
use sha2::{Digest, Sha256};

/// What kind of body a request carries.
pub enum BodyKind {
    Json,
    Csv,
    Multipart,
}

/// Classifies the request's Content-Type; anything else is 415.
pub fn body_kind(headers: &HeaderMap, accepted: &str) -> Result<BodyKind, Problem> {
    let body = content_kind(headers, accepted)?;
    match (gzip_encoded(headers)?, body) {
        (true, BodyKind::Json | BodyKind::Multipart) => Err(Problem::of(
            kind::UNSUPPORTED_MEDIA_TYPE,
            "only a text/csv body may be sent with Content-Encoding: gzip; send JSON and multipart bodies uncompressed (a gzip file in a multipart part is read as it is)",
        )),
        (_, body) => Ok(body),
    }
}

/// True for `Content-Encoding: gzip`; no encoding is `identity`; any other is refused.
fn gzip_encoded(headers: &HeaderMap) -> Result<bool, Problem> {
    let Some(v) = headers.get(header::CONTENT_ENCODING) else {
        return Ok(false);
    };
    let encoding = v.to_str().unwrap_or("").trim().to_ascii_lowercase();
    match encoding.as_str() {
        "" | "identity" => Ok(false),
        "gzip" | "x-gzip" => Ok(true),
        other => Err(Problem::of(
            kind::UNSUPPORTED_MEDIA_TYPE,
            format!("Content-Encoding '{other}' is not accepted: send gzip or no encoding"),
        )),
    }
}

fn content_kind(headers: &HeaderMap, accepted: &str) -> Result<BodyKind, Problem> {
    let ct = headers
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .map(|s| {
            s.split(';')
                .next()
                .unwrap_or("")
                .trim()
                .to_ascii_lowercase()
        });
    match ct.as_deref() {
        Some("application/json") => Ok(BodyKind::Json),
        // A .gz or .c3d recording sent as it is: the reader opens it.
        Some(
            "text/csv"
            | "text/plain"
            | "text/tab-separated-values"
            | "application/gzip"
            | "application/x-gzip"
            | "application/octet-stream",
        ) => Ok(BodyKind::Csv),
        Some("multipart/form-data") => Ok(BodyKind::Multipart),
        Some(other) => Err(Problem::of(
            kind::UNSUPPORTED_MEDIA_TYPE,
            format!("Content-Type '{other}' is not accepted here; send {accepted}"),
        )),
        None => Err(Problem::of(
            kind::MISSING_CONTENT_TYPE,
            format!("the request has no Content-Type header; send {accepted}"),
        )),
    }
}

/// Maps a body-reading failure (axum's length limit included) to a problem.
pub fn body_error(status: StatusCode, text: String, limits: &Limits) -> Problem {
    if status == StatusCode::PAYLOAD_TOO_LARGE {
        Problem::of(
            kind::PAYLOAD_TOO_LARGE,
            format!(
                "the body exceeds the limit of its content type ({} for JSON, {} for uploads): {text}",
                super::budget::human_bytes(limits.max_json_body_bytes),
                super::budget::human_bytes(limits.max_body_bytes)
            ),
        )
    } else {
        Problem::of(
            ProblemKind {
                status: status.as_u16(),
                ..kind::UNREADABLE_BODY
            },
            text,
        )
    }
}

/// Parses a query string into `T`.
pub fn query<T: serde::de::DeserializeOwned + Default>(raw: Option<&str>) -> Result<T, Problem> {
    match raw {
        None | Some("") => Ok(T::default()),
        Some(q) => serde_urlencoded::from_str(q).map_err(|e| {
            Problem::of(
                kind::INVALID_QUERY,
                format!("{e}; see /docs for the parameters"),
            )
        }),
    }
}

/// The reading and fit options of a CSV upload's query string, by the
/// core's flat spelling (every option by its JSON name; a refusal names it).
pub fn flat_query(raw_query: &str) -> Result<crate::request::FlatOptions, Problem> {
    let pairs: Vec<(String, String)> = serde_urlencoded::from_str(raw_query).map_err(|e| {
        Problem::of(
            kind::INVALID_QUERY,
            format!("{e}; see /docs for the parameters"),
        )
    })?;
    crate::request::FlatOptions::parse(pairs.iter().map(|(n, v)| (n.as_str(), v.as_str()))).map_err(
        |e| {
            Problem::of(
                kind::INVALID_QUERY,
                format!("{e}; see /docs for the parameters"),
            )
            .with_field(&e.name)
        },
    )
}

/// Only the reading options of a query string: a fit option there has no
/// meaning (`/v1/measures`) and is refused by name.
pub fn reading_query(raw_query: Option<&str>) -> Result<crate::request::RecordingOptions, Problem> {
    let flat = flat_query(raw_query.unwrap_or(""))?;
    if flat.fit != crate::request::FitOverrides::default() {
        let name = serde_json::to_value(&flat.fit)
            .ok()
            .and_then(|v| {
                v.as_object()
                    .and_then(|o| o.iter().find(|(_, v)| !v.is_null()).map(|(k, _)| k.clone()))
            })
            .unwrap_or_default();
        return Err(Problem::of(
            kind::INVALID_QUERY,
            format!("{name} is a fit option: measures take only reading options; see /docs for the parameters"),
        )
        .with_field(&name));
    }
    Ok(flat.reading)
}

/// Query parameters as `T`, rejected as a problem (400 naming the parameter).
pub struct ProblemQuery<T>(pub T);

impl<S: Send + Sync, T: serde::de::DeserializeOwned + Default> axum::extract::FromRequestParts<S>
    for ProblemQuery<T>
{
    type Rejection = Problem;

    async fn from_request_parts(
        parts: &mut axum::http::request::Parts,
        _: &S,
    ) -> Result<Self, Problem> {
        query(parts.uri.query()).map(ProblemQuery)
    }
}

/// Refuses query parameters beside a body that carries its own options:
/// ignoring them would run with other options than the caller asked for.
pub fn no_query_with(raw_query: &str, body: &str, home: &str) -> Result<(), Problem> {
    if raw_query.is_empty() {
        return Ok(());
    }
    let names: Vec<&str> = raw_query
        .split('&')
        .filter_map(|p| p.split('=').next())
        .filter(|n| !n.is_empty())
        .collect();
    Err(Problem::of(kind::QUERY_WITH_BODY_OPTIONS, format!(
            "query parameters ({}) are read only with a text/csv upload; with {body} put the options in {home}",
            names.join(", ")
        ),
    )
    .with_field("query"))
}

/// Parses a JSON document into `T`.
pub fn json<T: serde::de::DeserializeOwned>(bytes: &[u8], what: &str) -> Result<T, Problem> {
    serde_json::from_slice(bytes).map_err(|e| Problem::from_json(&e, what))
}

/// The reading options of a multipart `options` part: `{"recording": {...}}`,
/// the shape `/v1/fits` takes too, or (as earlier releases took) the flat object.
pub fn reading_options(bytes: &[u8]) -> Result<RecordingOptions, Problem> {
    #[derive(serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Nested {
        recording: RecordingOptions,
    }
    match json::<Nested>(bytes, "part 'options'") {
        Ok(n) => Ok(n.recording),
        Err(nested) => json::<RecordingOptions>(bytes, "part 'options'").map_err(|_| nested),
    }
}

/// The parts of a multipart upload: recordings and the options JSON.
pub struct Upload {
    /// Each part's file name (or `recording N`) and bytes.
    pub recordings: Vec<TrialUpload>,
    pub options: Option<Bytes>,
}

/// Reads the whole body (within the body limit).
/// The body, decompressed when it is `Content-Encoding: gzip` (within the
/// recording's decompressed-size limit, checked while decompressing).
pub async fn bytes(req: Request, state: &AppState) -> Result<Bytes, Problem> {
    let gzip = gzip_encoded(req.headers())?;
    let body = Bytes::from_request(req, state)
        .await
        .map_err(|e| body_error(e.status(), e.body_text(), &state.limits))?;
    if !gzip {
        return Ok(body);
    }
    let max = state.limits.fit.recording.max_text_bytes;
    super::blocking(move || crate::recording::gunzip(&body, max).map_err(Problem::from))
        .await
        .map(Bytes::from)
}

/// Collects a multipart upload (parts `recording`, repeatable, and `options`).
pub async fn multipart(req: Request, state: &AppState) -> Result<Upload, Problem> {
    let mut mp = Multipart::from_request(req, state)
        .await
        .map_err(|e| body_error(e.status(), e.body_text(), &state.limits))?;
    let mut up = Upload {
        recordings: Vec::new(),
        options: None,
    };
    loop {
        let field = match mp.next_field().await {
            Ok(Some(f)) => f,
            Ok(None) => break,
            Err(e) => return Err(body_error(e.status(), e.body_text(), &state.limits)),
        };
        let name = field.name().unwrap_or("").to_string();
        let file = field.file_name().map(str::to_string);
        let limits = &state.limits;
        match name.as_str() {
            "recording" => {
                if up.recordings.len() >= limits.fit.max_trials {
                    return Err(too_large(
                        refusal::TOO_MANY_TRIALS.into(),
                        format!(
                            "more than {} parts 'recording': one request fits at most that many trials; send the others in another request",
                            limits.fit.max_trials
                        ),
                        "max_trials",
                    ));
                }
                let data = part_bytes(field, limits.max_body_bytes, limits).await?;
                // A file name is shown and stored: control characters
                // (a NUL PostgreSQL refuses) become U+FFFD.
                let label = file
                    .map(|f| {
                        f.chars()
                            .map(|c| if c.is_control() { '\u{FFFD}' } else { c })
                            .collect()
                    })
                    .unwrap_or_else(|| format!("recording {}", up.recordings.len() + 1));
                up.recordings.push(TrialUpload {
                    name: label,
                    bytes: data,
                });
            }
            "options" => {
                let data = part_bytes(field, limits.max_options_part_bytes, limits).await?;
                if data.len() > limits.max_options_part_bytes {
                    return Err(too_large(
                        kind::OPTIONS_TOO_LARGE,
                        format!(
                            "part 'options' is over {} bytes; it holds a small JSON object of options",
                            limits.max_options_part_bytes
                        ),
                        "max_options_part_bytes",
                    ));
                }
                up.options = Some(Bytes::from(data));
            }
            other => {
                return Err(Problem::of(
                    kind::UNKNOWN_PART,
                    format!(
                        "part '{other}' is not expected; send parts 'recording' (one per trial) and optionally 'options' (JSON)"
                    ),
                ));
            }
        }
    }
    if up.recordings.is_empty() {
        return Err(Problem::of(
            refusal::MISSING_RECORDING,
            "the multipart body has no part named 'recording'; add one per trial",
        ));
    }
    Ok(up)
}

/// A multipart part's bytes, read chunk by chunk and stopped one byte past
/// `max` (the caller refuses it then) instead of buffering the whole part.
async fn part_bytes(
    mut field: axum::extract::multipart::Field<'_>,
    max: usize,
    limits: &Limits,
) -> Result<Vec<u8>, Problem> {
    let mut data = Vec::new();
    while let Some(chunk) = field
        .chunk()
        .await
        .map_err(|e| body_error(e.status(), e.body_text(), limits))?
    {
        let room = (max + 1).saturating_sub(data.len());
        data.extend_from_slice(&chunk[..chunk.len().min(room)]);
        if data.len() > max {
            break;
        }
    }
    Ok(data)
}

/// Fingerprint of a request for Idempotency-Key comparisons.
pub fn fingerprint(content_type: &str, query: &str, body: &[u8]) -> String {
    let mut h = Sha256::new();
    h.update(content_type.as_bytes());
    h.update([0]);
    h.update(query.as_bytes());
    h.update([0]);
    h.update(body);
    h.finalize().iter().map(|b| format!("{b:02x}")).collect()
}
