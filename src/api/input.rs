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

/// An upload's name as the core shows it, or the problem of one too long.
fn shown_name(raw: &str, whence: &str) -> Result<String, Problem> {
    TrialUpload::shown_name(raw).map_err(|chars| {
        Problem::of(
            kind::INVALID_REQUEST,
            format!(
                "{whence} has {chars} characters, over the {} a name may have; send a shorter name",
                crate::request::MAX_UPLOAD_NAME_CHARS
            ),
        )
        .with_field("filename")
    })
}

/// The query parameter that names a raw upload (not an option of the fit).
const FILENAME_PARAMETER: &str = "filename";

/// The name of a raw upload that was given none.
pub const DEFAULT_UPLOAD_NAME: &str = "recording";

/// The name a raw (`text/csv`, gzip, C3D) upload is shown and stored under:
/// the `filename` query parameter, else the `filename` of a
/// `Content-Disposition` header, else `recording`.
pub fn raw_upload_name(headers: &HeaderMap, query_name: Option<&str>) -> Result<String, Problem> {
    if let Some(name) = query_name {
        return shown_name(name, "the filename parameter");
    }
    let disposition = headers
        .get(header::CONTENT_DISPOSITION)
        .and_then(|v| v.to_str().ok())
        .and_then(disposition_filename);
    match disposition {
        Some(name) => shown_name(&name, "the Content-Disposition filename"),
        None => Ok(DEFAULT_UPLOAD_NAME.to_string()),
    }
}

/// The file name of a `Content-Disposition` value (RFC 6266): `filename*`
/// (RFC 8187, UTF-8 percent-encoded) before `filename` (quoted or a token).
fn disposition_filename(value: &str) -> Option<String> {
    let params: Vec<(String, &str)> = value
        .split(';')
        .skip(1)
        .filter_map(|p| {
            let (k, v) = p.split_once('=')?;
            Some((k.trim().to_ascii_lowercase(), v.trim()))
        })
        .collect();
    let extended = params
        .iter()
        .find(|(k, _)| k == "filename*")
        .and_then(|(_, v)| {
            let (charset, rest) = v.split_once('\'')?;
            let (_, encoded) = rest.split_once('\'')?;
            charset
                .eq_ignore_ascii_case("utf-8")
                .then(|| percent_decoded(encoded))
                .flatten()
        });
    extended.or_else(|| {
        let (_, v) = params.iter().find(|(k, _)| k == "filename")?;
        let unquoted = v
            .strip_prefix('"')
            .and_then(|v| v.strip_suffix('"'))
            .map(|v| v.replace("\\\"", "\"").replace("\\\\", "\\"));
        Some(unquoted.unwrap_or_else(|| v.to_string())).filter(|n| !n.is_empty())
    })
}

/// `%XX`-decoded UTF-8, none when it is not.
fn percent_decoded(s: &str) -> Option<String> {
    let mut bytes = Vec::with_capacity(s.len());
    let mut it = s.bytes();
    while let Some(b) = it.next() {
        if b == b'%' {
            let hex = [it.next()?, it.next()?];
            bytes.push(u8::from_str_radix(std::str::from_utf8(&hex).ok()?, 16).ok()?);
        } else {
            bytes.push(b);
        }
    }
    String::from_utf8(bytes).ok().filter(|n| !n.is_empty())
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
/// The `filename` parameter names the upload (see [`raw_upload_name`]).
pub fn flat_query(
    raw_query: &str,
) -> Result<(crate::request::FlatOptions, Option<String>), Problem> {
    let mut pairs: Vec<(String, String)> = serde_urlencoded::from_str(raw_query).map_err(|e| {
        Problem::of(
            kind::INVALID_QUERY,
            format!("{e}; see /docs for the parameters"),
        )
    })?;
    let mut names = pairs.iter().filter(|(n, _)| n == FILENAME_PARAMETER);
    let name = names.next().map(|(_, v)| v.clone());
    if names.next().is_some() {
        return Err(Problem::of(
            kind::INVALID_QUERY,
            "filename is given twice; name the upload once",
        )
        .with_field(FILENAME_PARAMETER));
    }
    pairs.retain(|(n, _)| n != FILENAME_PARAMETER);
    let options = flat_options(&pairs)?;
    Ok((options, name))
}

fn flat_options(pairs: &[(String, String)]) -> Result<crate::request::FlatOptions, Problem> {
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
pub fn reading_query(
    raw_query: Option<&str>,
) -> Result<(crate::request::RecordingOptions, Option<String>), Problem> {
    let (flat, name) = flat_query(raw_query.unwrap_or(""))?;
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
    Ok((flat.reading, name))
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
                let label = match file {
                    Some(f) => shown_name(&f, "the part's filename")?,
                    None => format!("recording {}", up.recordings.len() + 1),
                };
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

/// Refuses a body that is not JSON, naming the request (`what`) and its type.
pub fn json_only(headers: &axum::http::HeaderMap, what: &str) -> Result<(), Problem> {
    match body_kind(headers, "application/json")? {
        BodyKind::Json => Ok(()),
        _ => Err(Problem::of(
            kind::UNSUPPORTED_MEDIA_TYPE,
            format!("send the {what} request as application/json"),
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_content_disposition_names_the_upload() {
        let cases = [
            ("attachment; filename=\"S01 EO.txt\"", Some("S01 EO.txt")),
            ("attachment; filename=S01.txt", Some("S01.txt")),
            ("inline; FILENAME=\"a\\\"b.csv\"", Some("a\"b.csv")),
            (
                "attachment; filename=\"x.txt\"; filename*=UTF-8''Pr%C3%BCfung%201.txt",
                Some("Prüfung 1.txt"),
            ),
            (
                "attachment; filename*=UTF-8''%ZZ; filename=b.txt",
                Some("b.txt"),
            ),
            ("attachment", None),
            ("attachment; filename=\"\"", None),
        ];
        for (value, name) in cases {
            assert_eq!(disposition_filename(value).as_deref(), name, "{value}");
        }
    }

    #[test]
    fn a_raw_upload_is_named_by_its_query_then_its_header() {
        let mut headers = HeaderMap::new();
        assert_eq!(
            raw_upload_name(&headers, None).unwrap(),
            DEFAULT_UPLOAD_NAME
        );
        headers.insert(
            header::CONTENT_DISPOSITION,
            "attachment; filename=\"h.txt\"".parse().unwrap(),
        );
        assert_eq!(raw_upload_name(&headers, None).unwrap(), "h.txt");
        assert_eq!(raw_upload_name(&headers, Some("q.txt")).unwrap(), "q.txt");
        let long = "x".repeat(crate::request::MAX_UPLOAD_NAME_CHARS + 1);
        let p = raw_upload_name(&headers, Some(&long)).unwrap_err();
        assert_eq!(p.status, 422);
        let (_, name) = flat_query("seed=2&filename=S01%2FEO1.txt").unwrap();
        assert_eq!(name.as_deref(), Some("S01/EO1.txt"));
        assert!(flat_query("filename=a&filename=b").is_err());
    }
}
