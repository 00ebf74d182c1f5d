//! The store behind the queue. Handlers and workers see only this trait:
//! SQLite for one embedded process, PostgreSQL for several instances that
//! claim with `FOR UPDATE SKIP LOCKED` and leases ([`open`] picks by URL).
//!
//! Every read or change a request makes names the lab it may touch
//! (`lab: Some(label)`, the label of its API key) or `None` (a service
//! without keys, and the workers): a fit of another lab is "not found".

use super::record::{FitFailure, FitProgress};
use futures_util::future::BoxFuture;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Lifecycle of a fit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "openapi", schema(example = json!("running")))]
#[serde(rename_all = "lowercase")]
pub enum FitStatus {
    Queued,
    Running,
    Succeeded,
    Failed,
    Cancelled,
}

impl FitStatus {
    pub const ALL: [FitStatus; 5] = [
        FitStatus::Queued,
        FitStatus::Running,
        FitStatus::Succeeded,
        FitStatus::Failed,
        FitStatus::Cancelled,
    ];

    pub fn as_str(self) -> &'static str {
        match self {
            FitStatus::Queued => "queued",
            FitStatus::Running => "running",
            FitStatus::Succeeded => "succeeded",
            FitStatus::Failed => "failed",
            FitStatus::Cancelled => "cancelled",
        }
    }

    pub fn parse(s: &str) -> Option<Self> {
        FitStatus::ALL.into_iter().find(|x| x.as_str() == s)
    }

    /// Whether the fit will not change any more.
    pub fn is_finished(self) -> bool {
        matches!(
            self,
            FitStatus::Succeeded | FitStatus::Failed | FitStatus::Cancelled
        )
    }
}

/// One stored fit.
#[derive(Debug, Clone, PartialEq)]
pub struct FitRecord {
    pub id: String,
    /// Insertion order (newest first in listings).
    pub seq: i64,
    pub status: FitStatus,
    pub created_at: String,
    pub started_at: Option<String>,
    pub finished_at: Option<String>,
    /// What the client asked for, summarised for display (the request
    /// itself is read apart, [`FitStore::request`]: it can be megabytes).
    pub summary: serde_json::Value,
    pub progress: Option<FitProgress>,
    pub result: Option<serde_json::Value>,
    pub error: Option<FitFailure>,
    pub cancel_requested: bool,
    /// Times a worker claimed it (more than 1 after an instance died or stopped).
    pub attempts: i64,
    /// The label of the API key that created it ('' without keys).
    pub lab: String,
}

/// A fit to insert.
#[derive(Debug, Clone)]
pub struct NewFit {
    pub id: String,
    /// The creating key's label ('' without keys); scopes the idempotency key too.
    pub lab: String,
    pub spec: String,
    pub summary: serde_json::Value,
    pub idempotency_key: Option<String>,
    /// Fingerprint of the request, compared on idempotent replays.
    pub request_hash: String,
}

/// What an insert did.
#[derive(Debug, Clone)]
pub enum InsertOutcome {
    Created(FitRecord),
    /// Same key, same request: the fit made the first time.
    Replayed(FitRecord),
    /// Same key, different request.
    KeyConflict(FitRecord),
    /// The queue holds its maximum, the service's or the lab's.
    QueueFull {
        scope: QueueScope,
    },
}

/// Which bound a full queue reached.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum QueueScope {
    /// The lab's own share (`max_queue_per_lab`).
    Lab,
    /// The whole service's (`max_queue`).
    Service,
}

/// How many fits may wait: in all, and per lab (labs are API keys' labels;
/// the unnamed lab of an open service has only the overall bound).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct QueueBounds {
    pub total: i64,
    pub per_lab: i64,
}

impl QueueBounds {
    /// The bound a new fit of `lab` would pass, from the queued counts.
    pub(crate) fn reached(&self, lab: &str, queued: i64, queued_of_lab: i64) -> Option<QueueScope> {
        if !lab.is_empty() && queued_of_lab >= self.per_lab {
            Some(QueueScope::Lab)
        } else if queued >= self.total {
            Some(QueueScope::Service)
        } else {
            None
        }
    }
}

/// What a delete did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DeleteOutcome {
    Deleted,
    NotFound,
    NotFinished(FitStatus),
}

impl InsertOutcome {
    /// The answer when the lab used the key before: the same request
    /// replays the fit it made, another request is a conflict.
    pub(crate) fn for_used_key(existing: FitRecord, stored_hash: &str, new: &NewFit) -> Self {
        if stored_hash == new.request_hash {
            InsertOutcome::Replayed(existing)
        } else {
            InsertOutcome::KeyConflict(existing)
        }
    }
}

impl DeleteOutcome {
    /// Why a delete removed nothing, from what is left under the id: no such
    /// fit (for this lab), or one still queued or running.
    pub(crate) fn not_deleted(remaining: Option<FitRecord>) -> Self {
        match remaining {
            None => DeleteOutcome::NotFound,
            Some(r) => DeleteOutcome::NotFinished(r.status),
        }
    }
}

/// Fits per status from `(status, count)` rows, every status present (0 if none).
pub(crate) fn status_counts(
    rows: impl IntoIterator<Item = (String, i64)>,
) -> BTreeMap<FitStatus, i64> {
    let mut out: BTreeMap<FitStatus, i64> = FitStatus::ALL.iter().map(|s| (*s, 0)).collect();
    for (status, n) in rows {
        if let Some(st) = FitStatus::parse(&status) {
            out.insert(st, n);
        }
    }
    out
}

/// A storage failure (not the client's fault).
#[derive(Debug, thiserror::Error)]
#[error("storage: {message}")]
pub struct StoreError {
    pub message: String,
    pub kind: StoreErrorKind,
}

/// What a storage failure means for the caller.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StoreErrorKind {
    /// The database did not answer or failed; retrying may work.
    Unavailable,
    /// The disk or database is full: nothing can be stored until an
    /// operator makes room (retrying in a few seconds will not help).
    Full,
}

impl StoreError {
    /// A failure that retrying may cure.
    pub fn unavailable(message: impl Into<String>) -> Self {
        StoreError {
            message: message.into(),
            kind: StoreErrorKind::Unavailable,
        }
    }

    /// The store is out of space.
    pub fn full(message: impl Into<String>) -> Self {
        StoreError {
            message: message.into(),
            kind: StoreErrorKind::Full,
        }
    }
}

/// SQLite's SQLITE_FULL (13) and PostgreSQL's disk_full (53100) and
/// out_of_memory class (53xxx: insufficient resources).
fn is_full(e: &sqlx::Error) -> bool {
    match e {
        sqlx::Error::Database(db) => {
            let code = db.code();
            let code = code.as_deref().unwrap_or("");
            code == "13" || code.starts_with("53")
        }
        _ => false,
    }
}

impl From<sqlx::Error> for StoreError {
    fn from(e: sqlx::Error) -> Self {
        if is_full(&e) {
            StoreError::full(e.to_string())
        } else {
            StoreError::unavailable(e.to_string())
        }
    }
}

pub type StoreResult<T> = Result<T, StoreError>;

/// A timestamp as the API shows it (RFC 3339, UTC, milliseconds).
pub(crate) fn rfc3339(t: chrono::DateTime<chrono::Utc>) -> String {
    t.to_rfc3339_opts(chrono::SecondsFormat::Millis, true)
}

/// Opens the store a database URL names: `postgres://…` (or `postgresql://…`)
/// for PostgreSQL, anything else as SQLite (`sqlite://PATH`, a plain path).
/// Whether several processes can share the database of `url` (PostgreSQL;
/// the embedded SQLite file is one process's).
pub fn is_shared_database(url: &str) -> bool {
    url.starts_with("postgres://") || url.starts_with("postgresql://")
}

pub async fn open(url: &str) -> StoreResult<std::sync::Arc<dyn FitStore>> {
    if is_shared_database(url) {
        Ok(std::sync::Arc::new(super::PostgresStore::open(url).await?))
    } else {
        Ok(std::sync::Arc::new(super::SqliteStore::open(url).await?))
    }
}

/// The database URL with its password replaced (in the user part or a
/// `password=` parameter), for logs and messages.
pub fn redact_database_url(url: &str) -> String {
    let (scheme, rest) = match url.split_once("://") {
        Some(parts) => parts,
        None => return url.to_string(),
    };
    let (before_query, query) = match rest.split_once('?') {
        Some((b, q)) => (b, Some(q)),
        None => (rest, None),
    };
    let mut out = format!("{scheme}://");
    match before_query.rsplit_once('@') {
        Some((userinfo, host)) => match userinfo.split_once(':') {
            Some((user, _password)) => out.push_str(&format!("{user}:***@{host}")),
            None => out.push_str(before_query),
        },
        None => out.push_str(before_query),
    }
    if let Some(q) = query {
        let params: Vec<String> = q
            .split('&')
            .map(|p| match p.split_once('=') {
                Some((k, _)) if k.eq_ignore_ascii_case("password") => format!("{k}=***"),
                _ => p.to_string(),
            })
            .collect();
        out.push('?');
        out.push_str(&params.join("&"));
    }
    out
}

/// The durable queue and resource store.
pub trait FitStore: Send + Sync + 'static {
    /// Inserts a queued fit unless its lab used the key already or the queue is full.
    fn insert(&self, new: NewFit, bounds: QueueBounds)
    -> BoxFuture<'_, StoreResult<InsertOutcome>>;
    /// The request a fit runs ([`super::JobSpec`] as JSON), if the fit
    /// exists and `lab` may see it; read only to run or report it.
    fn request<'a>(
        &'a self,
        id: &'a str,
        lab: Option<&'a str>,
    ) -> BoxFuture<'a, StoreResult<Option<String>>>;
    /// The fit, if it exists and `lab` may see it.
    fn get<'a>(
        &'a self,
        id: &'a str,
        lab: Option<&'a str>,
    ) -> BoxFuture<'a, StoreResult<Option<FitRecord>>>;
    /// `lab`'s fits newest first, after the fit `after` (a page cursor:
    /// the last id of the previous page), at most `limit`.
    fn list<'a>(
        &'a self,
        lab: Option<&'a str>,
        status: Option<FitStatus>,
        after: Option<&'a str>,
        limit: i64,
    ) -> BoxFuture<'a, StoreResult<Vec<FitRecord>>>;
    /// Takes the oldest fit that is queued, or running on a lease that has
    /// expired (its instance died), for `owner` with a lease of `lease_s` s.
    fn claim<'a>(
        &'a self,
        owner: &'a str,
        lease_s: i64,
    ) -> BoxFuture<'a, StoreResult<Option<FitRecord>>>;
    /// Records progress, extends the lease; returns whether a cancel was requested.
    fn heartbeat<'a>(
        &'a self,
        id: &'a str,
        owner: &'a str,
        progress: Option<&'a FitProgress>,
        lease_s: i64,
    ) -> BoxFuture<'a, StoreResult<bool>>;
    /// Ends a fit with its status, result or error, if `owner` still holds
    /// its lease; false when it does not (another instance took the fit over,
    /// and only that one's outcome counts).
    fn finish<'a>(
        &'a self,
        id: &'a str,
        owner: &'a str,
        status: FitStatus,
        result: Option<serde_json::Value>,
        error: Option<FitFailure>,
    ) -> BoxFuture<'a, StoreResult<bool>>;
    /// Puts a running fit of `owner` back in the queue (shutdown).
    fn release<'a>(&'a self, id: &'a str, owner: &'a str) -> BoxFuture<'a, StoreResult<()>>;
    /// Cancels a queued fit at once, flags a running one; finished fits are unchanged.
    fn request_cancel<'a>(
        &'a self,
        id: &'a str,
        lab: Option<&'a str>,
    ) -> BoxFuture<'a, StoreResult<Option<FitRecord>>>;
    /// Deletes a finished fit with its request (the uploaded recordings).
    fn delete<'a>(
        &'a self,
        id: &'a str,
        lab: Option<&'a str>,
    ) -> BoxFuture<'a, StoreResult<DeleteOutcome>>;
    /// Re-queues running fits whose lease has expired, or all of them when
    /// `all` (a single-process store at start-up: nobody else can be running them).
    fn requeue_abandoned(&self, all: bool) -> BoxFuture<'_, StoreResult<u64>>;
    /// What a starting instance hands back to the queue: the embedded store
    /// is one process, so every fit left running is abandoned; a shared
    /// store re-queues only expired leases (other instances are alive).
    fn recover_at_start(&self) -> BoxFuture<'_, StoreResult<u64>>;
    /// Deletes fits that finished before `cutoff`, with their requests
    /// (the data lifecycle: `--retention-days`); returns how many.
    fn delete_finished_before(
        &self,
        cutoff: chrono::DateTime<chrono::Utc>,
    ) -> BoxFuture<'_, StoreResult<u64>>;
    /// Number of fits per status.
    fn counts(&self) -> BoxFuture<'_, StoreResult<BTreeMap<FitStatus, i64>>>;
    /// Checks the store answers.
    fn ping(&self) -> BoxFuture<'_, StoreResult<()>>;

    /// Writes [`READINESS_PROBE_BYTES`] and rolls them back: whether the
    /// store has room for another fit (readiness after a "full" answer).
    fn probe_write(&self) -> BoxFuture<'_, StoreResult<()>>;
}

/// What readiness writes (and rolls back) after the store said it was full,
/// bytes: room for one more typical fit — a 60-s two-axis recording at
/// 100 Hz as text with its result — not merely for a row.
pub const READINESS_PROBE_BYTES: usize = 256 * 1024;

#[cfg(test)]
mod tests {
    use super::redact_database_url as redact;

    #[test]
    fn passwords_never_reach_a_log_line() {
        assert_eq!(
            redact("postgres://swayfit:s3cr3t@db:5432/swayfit"),
            "postgres://swayfit:***@db:5432/swayfit"
        );
        assert_eq!(
            redact("postgres://swayfit@db/swayfit?sslmode=require&password=s3cr3t"),
            "postgres://swayfit@db/swayfit?sslmode=require&password=***"
        );
        assert_eq!(redact("postgres://a:b:c@h/d"), "postgres://a:***@h/d");
        assert_eq!(redact("sqlite://swayfit.db"), "sqlite://swayfit.db");
        assert_eq!(redact("swayfit.db"), "swayfit.db");
    }
}
