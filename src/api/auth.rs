//! API keys: who may call the service, and which lab's fits a call may see.
//!
//! A key file holds one key per line, `LABEL TOKEN` (`#` starts a comment).
//! Every request but the open ones ([`is_open`]) needs
//! `Authorization: Bearer TOKEN`; a fit belongs to the label of the key that
//! created it, and other labels neither see it nor learn that it exists.
//! Tokens are kept only as SHA-256 digests and compared in constant time;
//! neither they nor a request's body reach the logs.

use super::problem::Problem;
use super::problem::kind;
use axum::extract::{Request, State};
use axum::http::{HeaderValue, header};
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
    #[error(
        "the API key file {path} can be read or written by others (mode {mode:o}); its tokens are secrets: `chmod 600 {path}`"
    )]
    Permissions { path: String, mode: u32 },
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

/// Fewest different characters a token may have: `0000…` or `abab…` is a
/// placeholder, not a secret.
pub const MIN_TOKEN_DISTINCT_CHARS: usize = 8;

/// A line without its comment: `#` starts one at the line's start or after
/// white space; inside a token it is an error, not a cut.
fn without_comment(raw: &str) -> &str {
    let mut prev_space = true;
    for (i, c) in raw.char_indices() {
        if c == '#' && prev_space {
            return &raw[..i];
        }
        prev_space = c.is_whitespace();
    }
    raw
}

/// A label that would pass as a strong token and reads as one: 24 or more
/// characters of hex, of base64 (one run of mixed-case letters and digits),
/// or with a quarter of them digits, as random strings have.
fn looks_like_a_secret(label: &str) -> bool {
    let digits = label.chars().filter(char::is_ascii_digit).count();
    let hex = label.chars().all(|c| c.is_ascii_hexdigit());
    // base64 or base62: one run of mixed-case letters and digits, where a
    // lab's name has words and separators.
    let encoded = label
        .chars()
        .all(|c| c.is_ascii_alphanumeric() || "+/=".contains(c))
        && label.chars().any(|c| c.is_ascii_uppercase())
        && label.chars().any(|c| c.is_ascii_lowercase())
        && digits > 0;
    label.len() >= 24
        && weak_token(label).is_none()
        && (hex || encoded || digits * 4 >= label.len())
}

/// Why a token cannot be a key, in words that never repeat it.
fn weak_token(token: &str) -> Option<String> {
    let n = token.chars().count();
    if n < MIN_TOKEN_CHARS {
        return Some(format!(
            "the token has {n} characters; use at least {MIN_TOKEN_CHARS} random ones (e.g. `openssl rand -hex 32`)"
        ));
    }
    if token.contains('#') {
        return Some(
            "the token contains '#', which the file reads as a comment elsewhere; use letters and digits (e.g. `openssl rand -hex 32`)".into(),
        );
    }
    let mut distinct: Vec<char> = token.chars().collect();
    distinct.sort_unstable();
    distinct.dedup();
    if distinct.len() < MIN_TOKEN_DISTINCT_CHARS {
        return Some(format!(
            "the token uses only {} different characters, a placeholder rather than a secret (the example file's tokens are refused); generate one with `openssl rand -hex 32`",
            distinct.len()
        ));
    }
    None
}

impl ApiKeys {
    /// Reads `LABEL TOKEN` lines; a label may have several tokens (rotation),
    /// a token belongs to one label. No error repeats a token (a swapped
    /// `TOKEN LABEL` line is named by its line only).
    pub fn parse(text: &str) -> Result<Self, KeyFileError> {
        let mut keys: Vec<ApiKey> = Vec::new();
        for (i, raw) in text.lines().enumerate() {
            let line = i + 1;
            let content = without_comment(raw).trim();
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
                return Err(bad(
                    "the first field is not a label (1–64 letters, digits, '-', '_' or '.'); each line is `LABEL TOKEN`, label first".into(),
                ));
            }
            if let Some(why) = weak_token(token) {
                // A first field that would make a good token is one: say
                // so without repeating it.
                if weak_token(lab).is_none() {
                    return Err(bad(
                        "the second field is not a usable token but the first looks like one: is the line `TOKEN LABEL`? Each line is `LABEL TOKEN`, label first".into(),
                    ));
                }
                return Err(bad(format!("key of '{lab}': {why}")));
            }
            if looks_like_a_secret(lab) {
                // Labels are logged and shown to operators: a token there
                // would be written to the start-up log.
                return Err(bad(
                    "the label looks like a token (a long run of random characters); labels are logged, so name the lab in words (e.g. `balance-lab`) and put the token second".into(),
                ));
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

    /// Reads a key file that only its owner may read (mode 600 or stricter).
    pub fn load(path: &Path) -> Result<Self, KeyFileError> {
        let read_err = |source| KeyFileError::Read {
            path: path.display().to_string(),
            source,
        };
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let mode = std::fs::metadata(path)
                .map_err(read_err)?
                .permissions()
                .mode();
            if mode & 0o077 != 0 {
                return Err(KeyFileError::Permissions {
                    path: path.display().to_string(),
                    mode: mode & 0o777,
                });
            }
        }
        let text = std::fs::read_to_string(path).map_err(read_err)?;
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
    /// Labels whose keys may read `/metrics` (`--metrics-lab`): its counts
    /// cover every lab, so other labs' keys get 403.
    pub metrics_labs: Vec<String>,
}

/// The access rules in force, whose keys a reload (SIGHUP) replaces while
/// requests are served.
#[derive(Debug, Default)]
pub struct LiveAccess {
    rules: std::sync::RwLock<AccessControl>,
}

/// What a reload did.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Reload {
    /// The keys in force now, by label.
    Replaced { labs: Vec<String> },
    /// The service started without keys: a reload cannot close it (restart it with a key file).
    Open,
}

impl LiveAccess {
    pub fn new(rules: AccessControl) -> Self {
        LiveAccess {
            rules: std::sync::RwLock::new(rules),
        }
    }

    /// Whether calls need a key (the service started with a key file; a
    /// reload cannot open or close it).
    pub fn requires_keys(&self) -> bool {
        self.rules.read().is_ok_and(|r| r.keys.is_some())
    }

    /// Puts `keys` in force for every request from now on (tokens added
    /// work, tokens removed are refused).
    pub fn replace_keys(&self, keys: ApiKeys) -> Reload {
        let mut rules = match self.rules.write() {
            Ok(g) => g,
            Err(poisoned) => poisoned.into_inner(),
        };
        if rules.keys.is_none() {
            return Reload::Open;
        }
        let labs = keys.labs().into_iter().map(String::from).collect();
        rules.keys = Some(keys);
        Reload::Replaced { labs }
    }

    fn decide(&self, path: &str, authorization: Option<&str>) -> Decision {
        let rules = match self.rules.read() {
            Ok(g) => g,
            Err(poisoned) => poisoned.into_inner(),
        };
        decide(&rules, path, authorization)
    }
}

/// What the access check makes of a request.
enum Decision {
    Pass(Option<Caller>),
    Refuse(Response),
}

fn decide(access: &AccessControl, path: &str, authorization: Option<&str>) -> Decision {
    let Some(keys) = &access.keys else {
        return Decision::Pass(Some(Caller { lab: None }));
    };
    if is_open(path, access) {
        return Decision::Pass(None);
    }
    let token = authorization.and_then(|v| {
        let (scheme, token) = v.trim().split_once(' ')?;
        scheme.eq_ignore_ascii_case("bearer").then(|| token.trim())
    });
    let Some(token) = token else {
        return Decision::Refuse(unauthorized(
            "this service needs an API key: send `Authorization: Bearer TOKEN` with the token your administrator gave your lab",
        ));
    };
    let Some(lab) = keys.lab_of(token) else {
        return Decision::Refuse(unauthorized(
            "the API key is not one this service knows (it may have been withdrawn); check the token, or ask your administrator for a new one",
        ));
    };
    if path == "/metrics" && !access.metrics_labs.iter().any(|l| l == lab) {
        return Decision::Refuse(
            Problem::of(kind::FORBIDDEN, "/metrics counts every lab's fits, so only the operator's labels (--metrics-lab) may read it",
            )
            .into_response(),
        );
    }
    Decision::Pass(Some(Caller {
        lab: Some(lab.to_string()),
    }))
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
    let mut res = Problem::of(kind::UNAUTHORIZED, detail).into_response();
    res.headers_mut().insert(
        header::WWW_AUTHENTICATE,
        HeaderValue::from_static("Bearer realm=\"swayfit\""),
    );
    res
}

/// Checks the request's key and records its [`Caller`].
pub async fn authenticate(
    State(access): State<Arc<LiveAccess>>,
    mut req: Request,
    next: Next,
) -> Response {
    let authorization = req
        .headers()
        .get(header::AUTHORIZATION)
        .and_then(|v| v.to_str().ok());
    match access.decide(req.uri().path(), authorization) {
        Decision::Pass(caller) => {
            if let Some(c) = caller {
                req.extensions_mut().insert(c);
            }
            next.run(req).await
        }
        Decision::Refuse(res) => res,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const A: &str = "a1b2c3d4e5f6a7b8c9d0";
    const B: &str = "b1c2d3e4f5a6b7c8d9e0";
    const C: &str = "c1d2e3f4a5b6c7d8e9f0";

    fn file() -> String {
        format!("# labs\nlab-a {A}\n\nlab-b  {B} # rotated 2026-12\nlab-a {C}\n")
    }

    #[test]
    fn keys_map_tokens_to_their_labs() {
        let k = ApiKeys::parse(&file()).unwrap();
        assert_eq!(k.lab_of(A), Some("lab-a"));
        assert_eq!(k.lab_of(C), Some("lab-a"));
        assert_eq!(k.lab_of(B), Some("lab-b"));
        assert_eq!(k.lab_of("a1b2c3d4e5f6a7b8c9d1"), None);
        assert_eq!(k.lab_of(""), None);
        assert_eq!(k.labs(), vec!["lab-a", "lab-b"]);
    }

    #[test]
    fn a_token_in_the_label_field_is_refused_without_repeating_it() {
        let token = "9f86d081884c7d659a2feaa0c55ad015a3bf4f1b2b0b822cd15d6c15b0f00a08";
        let other = "0a1b2c3d4e5f60718293a4b5c6d7e8f9";
        for label in [token, "Zm9vYmFyMTIzNDU2Nzg5MGFiY2RlZmdoaWprbG1u"] {
            let e = ApiKeys::parse(&format!("{label} {other}\n"))
                .unwrap_err()
                .to_string();
            assert!(e.contains("looks like a token"), "{e}");
            assert!(!e.contains(label) && !e.contains(other), "{e}");
        }
        for label in [
            "university-hospital-balance-lab",
            "lab2024balance01",
            "posturography.unit.b",
        ] {
            assert!(
                ApiKeys::parse(&format!("{label} {other}\n")).is_ok(),
                "{label}"
            );
        }
    }

    #[test]
    fn bad_lines_are_named() {
        let example = include_str!("../../docker/api-keys.example.txt");
        let cases = [
            ("lab-a\n".to_string(), 1, "two fields"),
            ("# c\nlab a b c\n".into(), 2, "two fields"),
            (format!("lab/a {A}\n"), 1, "not a label"),
            // A swapped line: named by its line, the token never repeated.
            (format!("{A} lab-a\n"), 1, "label first"),
            ("lab-a short\n".into(), 1, "at least 16"),
            (
                "lab-a 0000000000000000000000000000\n".into(),
                1,
                "placeholder",
            ),
            (example.to_string(), 6, "placeholder"),
            // '#' inside a token is refused, not a silent cut.
            (format!("lab-a {A}#x\n"), 1, "contains '#'"),
            (
                format!("lab-a {A}\nlab-b {A}\n"),
                2,
                "already the key of 'lab-a'",
            ),
        ];
        for (text, line, needle) in cases {
            match ApiKeys::parse(&text) {
                Err(e @ KeyFileError::Line { .. }) => {
                    let KeyFileError::Line { line: l, detail } = &e else {
                        unreachable!()
                    };
                    assert_eq!(*l, line, "{text}");
                    assert!(detail.contains(needle), "{detail}");
                    assert!(!e.to_string().contains(A), "{e}");
                }
                other => panic!("{text:?}: {other:?}"),
            }
        }
        assert!(matches!(
            ApiKeys::parse("# none\n\n"),
            Err(KeyFileError::Empty)
        ));
    }

    #[cfg(unix)]
    #[test]
    fn a_key_file_others_can_read_is_refused() {
        use std::os::unix::fs::PermissionsExt;
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("keys.txt");
        std::fs::write(&path, file()).unwrap();
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o644)).unwrap();
        let e = ApiKeys::load(&path).unwrap_err();
        assert!(e.to_string().contains("chmod 600"), "{e}");
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o600)).unwrap();
        assert_eq!(ApiKeys::load(&path).unwrap().labs(), vec!["lab-a", "lab-b"]);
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
