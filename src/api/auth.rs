//! API keys: who may call the service, and which lab's fits a call may see.
//!
//! A key file holds one key per line, `LABEL TOKEN` (`#` starts a comment).
//! Every request but the open ones ([`is_open`]) needs
//! `Authorization: Bearer TOKEN`; a fit belongs to the label of the key that
//! created it, and other labels neither see it nor learn that it exists.
//! Tokens are kept only as SHA-256 digests and compared in constant time;
//! neither they nor a request's body reach the logs.

use super::problem::Problem;
use axum::extract::{Request, State};
use axum::http::{HeaderValue, StatusCode, header};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use sha2::{Digest, Sha256};
use std::path::Path;
use std::sync::Arc;
use subtle::ConstantTimeEq;

/// Shortest token accepted in a key file (a guessable key protects nothing).
pub const MIN_TOKEN_CHARS: usize = 16;

/// A key file that cannot be used, with the line that is wrong.
#[derive(Debug, thiserror::Error)]
pub enum KeyFileError {
    #[error("cannot read the API key file {path}")]
    Read {
        path: String,
        source: std::io::Error,
    },
    #[error("API key file line {line}: {detail}")]
    Line { line: usize, detail: String },
    #[error("the API key file has no keys: write one `LABEL TOKEN` per line")]
    Empty,
}

#[derive(Debug, Clone)]
struct ApiKey {
    lab: String,
    digest: [u8; 32],
}

/// The keys the service accepts.
#[derive(Debug, Clone)]
pub struct ApiKeys {
    keys: Vec<ApiKey>,
}

fn digest(token: &str) -> [u8; 32] {
    Sha256::digest(token.as_bytes()).into()
}

fn valid_label(l: &str) -> bool {
    !l.is_empty()
        && l.len() <= 64
        && l.chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'))
}

impl ApiKeys {
    /// Reads `LABEL TOKEN` lines; a label may have several tokens (rotation),
    /// a token belongs to one label.
    pub fn parse(text: &str) -> Result<Self, KeyFileError> {
        let mut keys: Vec<ApiKey> = Vec::new();
        for (i, raw) in text.lines().enumerate() {
            let line = i + 1;
            let content = raw.split('#').next().unwrap_or("").trim();
            if content.is_empty() {
                continue;
            }
            let bad = |detail: String| KeyFileError::Line { line, detail };
            let fields: Vec<&str> = content.split_whitespace().collect();
            let [lab, token] = fields[..] else {
                return Err(bad(format!(
                    "expected `LABEL TOKEN` (two fields), found {}",
                    fields.len()
                )));
            };
            if !valid_label(lab) {
                return Err(bad(format!(
                    "label '{lab}': use 1–64 letters, digits, '-', '_' or '.'"
                )));
            }
            if token.chars().count() < MIN_TOKEN_CHARS {
                return Err(bad(format!(
                    "the token of '{lab}' has {} characters; use at least {MIN_TOKEN_CHARS} random ones (e.g. `openssl rand -hex 32`)",
                    token.chars().count()
                )));
            }
            let d = digest(token);
            if let Some(other) = keys.iter().find(|k| k.digest == d) {
                return Err(bad(format!(
                    "this token is already the key of '{}'; every key needs its own token",
                    other.lab
                )));
            }
            keys.push(ApiKey {
                lab: lab.to_string(),
                digest: d,
            });
        }
        if keys.is_empty() {
            return Err(KeyFileError::Empty);
        }
        Ok(ApiKeys { keys })
    }

    pub fn load(path: &Path) -> Result<Self, KeyFileError> {
        let text = std::fs::read_to_string(path).map_err(|source| KeyFileError::Read {
            path: path.display().to_string(),
            source,
        })?;
        Self::parse(&text)
    }

    /// The labels, once each, in file order (for the start-up log).
    pub fn labs(&self) -> Vec<&str> {
        let mut out: Vec<&str> = Vec::new();
        for k in &self.keys {
            if !out.contains(&k.lab.as_str()) {
                out.push(&k.lab);
            }
        }
        out
    }

    /// The lab whose key `token` is. Every key is compared, in constant time
    /// on digests, so neither the time taken nor the token's length tells
    /// how close a guess was.
    pub fn lab_of(&self, token: &str) -> Option<&str> {
        let d = digest(token);
        let mut found = None;
        for k in &self.keys {
            if bool::from(k.digest.ct_eq(&d)) {
                found = Some(k.lab.as_str());
            }
        }
        found
    }
}

/// Who may call and what is open.
#[derive(Debug, Clone, Default)]
pub struct AccessControl {
    /// None: an open service (anyone who reaches the port; said at start).
    pub keys: Option<ApiKeys>,
    /// `/metrics` without a key (`--public-metrics`, for a scraper on a
    /// private network); it holds counts only, no lab's data.
    pub public_metrics: bool,
}

/// Paths anyone may call: liveness and readiness for load balancers, and
/// the pages and documents that hold no data (the upload page asks for a
/// key and sends it with its requests).
pub fn is_open(path: &str, access: &AccessControl) -> bool {
    matches!(path, "/healthz" | "/readyz" | "/" | "/openapi.json")
        || path == "/docs"
        || path.starts_with("/docs/")
        || (path == "/metrics" && access.public_metrics)
}

/// The caller of a request: the lab of its key, or anyone on an open service.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Caller {
    lab: Option<String>,
}

impl Caller {
    /// The lab whose fits this caller may see; None: every fit (open service).
    pub fn scope(&self) -> Option<&str> {
        self.lab.as_deref()
    }

    /// The lab a fit this caller creates belongs to ('' on an open service).
    pub fn owner(&self) -> String {
        self.lab.clone().unwrap_or_default()
    }
}

impl<S: Send + Sync> axum::extract::FromRequestParts<S> for Caller {
    type Rejection = Problem;

    async fn from_request_parts(
        parts: &mut axum::http::request::Parts,
        _state: &S,
    ) -> Result<Self, Problem> {
        // Set by `authenticate` on every route that is not open; missing
        // means a route was registered outside it: refuse, never open up.
        parts
            .extensions
            .get::<Caller>()
            .cloned()
            .ok_or_else(|| Problem::internal("this route has no access check"))
    }
}

fn unauthorized(detail: &str) -> Response {
    let mut res = Problem::new(
        StatusCode::UNAUTHORIZED,
        "unauthorized",
        "API key needed",
        detail,
    )
    .into_response();
    res.headers_mut().insert(
        header::WWW_AUTHENTICATE,
        HeaderValue::from_static("Bearer realm=\"swayfit\""),
    );
    res
}

/// Checks the request's key and records its [`Caller`].
pub async fn authenticate(
    State(access): State<Arc<AccessControl>>,
    mut req: Request,
    next: Next,
) -> Response {
    let Some(keys) = &access.keys else {
        req.extensions_mut().insert(Caller { lab: None });
        return next.run(req).await;
    };
    if is_open(req.uri().path(), &access) {
        return next.run(req).await;
    }
    let token = req
        .headers()
        .get(header::AUTHORIZATION)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| {
            let (scheme, token) = v.trim().split_once(' ')?;
            scheme.eq_ignore_ascii_case("bearer").then(|| token.trim())
        });
    let Some(token) = token else {
        return unauthorized(
            "this service needs an API key: send `Authorization: Bearer TOKEN` with the token your administrator gave your lab",
        );
    };
    match keys.lab_of(token) {
        Some(lab) => {
            let lab = lab.to_string();
            req.extensions_mut().insert(Caller { lab: Some(lab) });
            next.run(req).await
        }
        None => unauthorized(
            "the API key is not one this service knows (it may have been withdrawn); check the token, or ask your administrator for a new one",
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const FILE: &str = "# labs\nlab-a aaaaaaaaaaaaaaaaaaaa\n\nlab-b  bbbbbbbbbbbbbbbbbbbb # rotated 2026-12\nlab-a cccccccccccccccccccc\n";

    #[test]
    fn keys_map_tokens_to_their_labs() {
        let k = ApiKeys::parse(FILE).unwrap();
        assert_eq!(k.lab_of("aaaaaaaaaaaaaaaaaaaa"), Some("lab-a"));
        assert_eq!(k.lab_of("cccccccccccccccccccc"), Some("lab-a"));
        assert_eq!(k.lab_of("bbbbbbbbbbbbbbbbbbbb"), Some("lab-b"));
        assert_eq!(k.lab_of("aaaaaaaaaaaaaaaaaaab"), None);
        assert_eq!(k.lab_of(""), None);
        assert_eq!(k.labs(), vec!["lab-a", "lab-b"]);
    }

    #[test]
    fn bad_lines_are_named() {
        let cases = [
            ("lab-a\n", 1, "two fields"),
            ("# c\nlab a b c\n", 2, "two fields"),
            ("lab/a aaaaaaaaaaaaaaaaaaaa\n", 1, "label 'lab/a'"),
            ("lab-a short\n", 1, "at least 16"),
            (
                "lab-a aaaaaaaaaaaaaaaaaaaa\nlab-b aaaaaaaaaaaaaaaaaaaa\n",
                2,
                "already the key of 'lab-a'",
            ),
        ];
        for (text, line, needle) in cases {
            match ApiKeys::parse(text) {
                Err(KeyFileError::Line { line: l, detail }) => {
                    assert_eq!(l, line, "{text}");
                    assert!(detail.contains(needle), "{detail}");
                }
                other => panic!("{text:?}: {other:?}"),
            }
        }
        assert!(matches!(
            ApiKeys::parse("# none\n\n"),
            Err(KeyFileError::Empty)
        ));
    }

    #[test]
    fn only_health_pages_and_documents_are_open() {
        let closed = AccessControl::default();
        for p in [
            "/healthz",
            "/readyz",
            "/",
            "/openapi.json",
            "/docs",
            "/docs/index.html",
        ] {
            assert!(is_open(p, &closed), "{p}");
        }
        for p in ["/v1/fits", "/v1/measures", "/metrics", "/docsx", "/nope"] {
            assert!(!is_open(p, &closed), "{p}");
        }
        let scraped = AccessControl {
            public_metrics: true,
            ..AccessControl::default()
        };
        assert!(is_open("/metrics", &scraped));
    }
}
