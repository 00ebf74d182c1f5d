//! The SQLite store (the embedded default): one `fits` table, WAL journal,
//! one process (two processes on one file are not supported: use PostgreSQL).

use super::record::{FitFailure, FitProgress};
use super::store::{
    DeleteOutcome, FitRecord, FitStatus, FitStore, InsertOutcome, NewFit, QueueBounds, StoreError,
    StoreResult, rfc3339, status_counts,
};
use futures_util::FutureExt;
use futures_util::future::BoxFuture;
use sqlx::Row;
use sqlx::sqlite::{
    SqliteConnectOptions, SqliteJournalMode, SqlitePool, SqlitePoolOptions, SqliteRow,
};
use sqlx::types::Json;
use std::collections::BTreeMap;
use std::str::FromStr;
use std::time::Duration;

/// Schema changes, applied in order at open (`migrations/sqlite/*.sql`).
static MIGRATOR: sqlx::migrate::Migrator = sqlx::migrate!("./migrations/sqlite");

const COLUMNS: &str = "seq, id, lab, status, created_at, started_at, finished_at, summary, progress, result, error, cancel_requested, attempts";

fn now_rfc3339() -> String {
    rfc3339(chrono::Utc::now())
}

fn now_unix() -> i64 {
    chrono::Utc::now().timestamp()
}

/// A JSON column as `T` (NULL as None).
fn json_col<T: serde::de::DeserializeOwned>(row: &SqliteRow, name: &str) -> StoreResult<Option<T>> {
    let v: Option<Json<T>> = row
        .try_get(name)
        .map_err(|e| StoreError::unavailable(format!("column {name}: {e}")))?;
    Ok(v.map(|Json(t)| t))
}

fn record(row: &SqliteRow) -> StoreResult<FitRecord> {
    let status: String = row.try_get("status")?;
    Ok(FitRecord {
        id: row.try_get("id")?,
        seq: row.try_get("seq")?,
        status: FitStatus::parse(&status)
            .ok_or_else(|| StoreError::unavailable(format!("unknown status {status}")))?,
        created_at: row.try_get("created_at")?,
        started_at: row.try_get("started_at")?,
        finished_at: row.try_get("finished_at")?,
        summary: json_col(row, "summary")?.unwrap_or(serde_json::Value::Null),
        progress: json_col(row, "progress")?,
        result: json_col(row, "result")?,
        error: json_col(row, "error")?,
        cancel_requested: row.try_get::<i64, _>("cancel_requested")? != 0,
        attempts: row.try_get("attempts")?,
        lab: row.try_get("lab")?,
    })
}

/// Fits stored in one SQLite database file.
#[derive(Debug, Clone)]
pub struct SqliteStore {
    pool: SqlitePool,
    /// The lock that makes this process the file's only user (None in memory).
    _lock: Option<std::sync::Arc<std::fs::File>>,
}

/// The database file a `sqlite:` URL names (None: in memory).
fn database_path(url: &str) -> Option<std::path::PathBuf> {
    let rest = url
        .strip_prefix("sqlite://")
        .or_else(|| url.strip_prefix("sqlite:"))
        .unwrap_or(url);
    let path = rest.split('?').next().unwrap_or(rest);
    (!path.is_empty() && path != ":memory:").then(|| path.into())
}

/// Takes `PATH.lock` for this process: a second process on one file would
/// re-queue (and run again) the first one's running fits at its start.
/// The lock goes with the process, however it ends.
fn lock_database(path: &std::path::Path) -> StoreResult<std::fs::File> {
    let mut lock_path = path.as_os_str().to_owned();
    lock_path.push(".lock");
    let lock_path = std::path::PathBuf::from(lock_path);
    let file = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&lock_path)
        .map_err(|e| {
            StoreError::unavailable(format!(
                "cannot open the lock file {}: {e}",
                lock_path.display()
            ))
        })?;
    match file.try_lock() {
        Ok(()) => Ok(file),
        Err(std::fs::TryLockError::WouldBlock) => Err(StoreError::unavailable(format!(
            "the database {} is in use by another swayfit process (it holds {}); one process per SQLite file — stop the other, or use PostgreSQL for several instances",
            path.display(),
            lock_path.display()
        ))),
        Err(std::fs::TryLockError::Error(e)) => Err(StoreError::unavailable(format!(
            "cannot lock {}: {e}",
            lock_path.display()
        ))),
    }
}

impl SqliteStore {
    /// Opens (creating if missing) `url`: `sqlite://PATH`, `sqlite:PATH`,
    /// `sqlite::memory:` or a plain path.
    pub async fn open(url: &str) -> StoreResult<Self> {
        let url = if url.starts_with("sqlite:") {
            url.to_string()
        } else {
            format!("sqlite://{url}")
        };
        let opts = SqliteConnectOptions::from_str(&url)
            .map_err(|e| StoreError::unavailable(format!("database URL '{url}': {e}")))?;
        Self::open_with(&url, opts).await
    }

    /// Opens with connection options the caller set (pragmas, e.g. a page
    /// limit that makes a small store "full").
    pub async fn open_with(url: &str, opts: SqliteConnectOptions) -> StoreResult<Self> {
        let lock = database_path(url).map(|p| lock_database(&p)).transpose()?;
        let opts = opts
            .create_if_missing(true)
            .journal_mode(SqliteJournalMode::Wal)
            .busy_timeout(Duration::from_secs(10));
        let pool = SqlitePoolOptions::new()
            .max_connections(4)
            .connect_with(opts)
            .await?;
        MIGRATOR
            .run(&pool)
            .await
            .map_err(|e| StoreError::unavailable(format!("migrating {url}: {e}")))?;
        Ok(SqliteStore {
            pool,
            _lock: lock.map(std::sync::Arc::new),
        })
    }

    async fn get_inner(&self, id: &str, lab: Option<&str>) -> StoreResult<Option<FitRecord>> {
        let row = sqlx::query(sqlx::AssertSqlSafe(format!(
            "SELECT {COLUMNS} FROM fits WHERE id = ?1 AND (?2 IS NULL OR lab = ?2)"
        )))
        .bind(id)
        .bind(lab)
        .fetch_optional(&self.pool)
        .await?;
        row.as_ref().map(record).transpose()
    }

    async fn insert_inner(&self, new: NewFit, bounds: QueueBounds) -> StoreResult<InsertOutcome> {
        if let Some(key) = &new.idempotency_key {
            let existing = sqlx::query(sqlx::AssertSqlSafe(format!(
                "SELECT {COLUMNS}, request_hash FROM fits WHERE lab = ? AND idempotency_key = ?"
            )))
            .bind(&new.lab)
            .bind(key)
            .fetch_optional(&self.pool)
            .await?;
            if let Some(row) = existing {
                let hash: String = row.try_get("request_hash")?;
                return Ok(InsertOutcome::for_used_key(record(&row)?, &hash, &new));
            }
        }
        let counts = sqlx::query(
            "SELECT COUNT(*) AS queued, COALESCE(SUM(CASE WHEN lab = ? THEN 1 ELSE 0 END), 0) AS of_lab
             FROM fits WHERE status = 'queued'",
        )
        .bind(&new.lab)
        .fetch_one(&self.pool)
        .await?;
        if let Some(scope) = bounds.reached(
            &new.lab,
            counts.try_get("queued")?,
            counts.try_get("of_lab")?,
        ) {
            return Ok(InsertOutcome::QueueFull { scope });
        }
        let mut tx = self.pool.begin().await?;
        let res = sqlx::query(
            "INSERT INTO fits (id, lab, status, created_at, summary, idempotency_key, request_hash)
             VALUES (?, ?, 'queued', ?, ?, ?, ?)",
        )
        .bind(&new.id)
        .bind(&new.lab)
        .bind(now_rfc3339())
        .bind(Json(&new.summary))
        .bind(&new.idempotency_key)
        .bind(&new.request_hash)
        .execute(&mut *tx)
        .await;
        match res {
            Ok(_) => {}
            // Two requests with one key raced: the loser replays the winner.
            Err(sqlx::Error::Database(e))
                if e.is_unique_violation() && new.idempotency_key.is_some() =>
            {
                drop(tx);
                return Box::pin(self.insert_inner(new, bounds)).await;
            }
            Err(e) => return Err(e.into()),
        }
        sqlx::query("INSERT INTO fit_requests (id, spec) VALUES (?, ?)")
            .bind(&new.id)
            .bind(&new.spec)
            .execute(&mut *tx)
            .await?;
        tx.commit().await?;
        let rec = self
            .get_inner(&new.id, None)
            .await?
            .ok_or_else(|| StoreError::unavailable("inserted fit not found"))?;
        Ok(InsertOutcome::Created(rec))
    }
}

impl FitStore for SqliteStore {
    fn insert(
        &self,
        new: NewFit,
        bounds: QueueBounds,
    ) -> BoxFuture<'_, StoreResult<InsertOutcome>> {
        self.insert_inner(new, bounds).boxed()
    }

    fn request<'a>(
        &'a self,
        id: &'a str,
        lab: Option<&'a str>,
    ) -> BoxFuture<'a, StoreResult<Option<String>>> {
        async move {
            let row = sqlx::query(
                "SELECT r.spec FROM fit_requests r JOIN fits f ON f.id = r.id
                 WHERE r.id = ?1 AND (?2 IS NULL OR f.lab = ?2)",
            )
            .bind(id)
            .bind(lab)
            .fetch_optional(&self.pool)
            .await?;
            row.map(|r| r.try_get("spec").map_err(StoreError::from))
                .transpose()
        }
        .boxed()
    }

    fn get<'a>(
        &'a self,
        id: &'a str,
        lab: Option<&'a str>,
    ) -> BoxFuture<'a, StoreResult<Option<FitRecord>>> {
        self.get_inner(id, lab).boxed()
    }

    fn list<'a>(
        &'a self,
        lab: Option<&'a str>,
        status: Option<FitStatus>,
        after: Option<&'a str>,
        limit: i64,
    ) -> BoxFuture<'a, StoreResult<Vec<FitRecord>>> {
        async move {
            let rows = sqlx::query(sqlx::AssertSqlSafe(format!(
                "SELECT {COLUMNS} FROM fits WHERE (?4 IS NULL OR lab = ?4) AND (?1 IS NULL OR status = ?1)
                 AND (?2 IS NULL OR seq < (SELECT seq FROM fits WHERE id = ?2)) ORDER BY seq DESC LIMIT ?3"
            )))
            .bind(status.map(|s| s.as_str()))
            .bind(after)
            .bind(limit)
            .bind(lab)
            .fetch_all(&self.pool)
            .await?;
            rows.iter().map(record).collect()
        }
        .boxed()
    }

    fn claim<'a>(
        &'a self,
        owner: &'a str,
        lease_s: i64,
    ) -> BoxFuture<'a, StoreResult<Option<FitRecord>>> {
        async move {
            let row = sqlx::query(sqlx::AssertSqlSafe(format!(
                "UPDATE fits SET status = 'running', started_at = COALESCE(started_at, ?1), lease_owner = ?2,
                        lease_expires_at = ?3, attempts = attempts + 1
                 WHERE seq = (SELECT seq FROM fits
                              WHERE status = 'queued' OR (status = 'running' AND lease_expires_at < ?4)
                              ORDER BY seq LIMIT 1)
                 RETURNING {COLUMNS}"
            )))
            .bind(now_rfc3339())
            .bind(owner)
            .bind(now_unix() + lease_s)
            .bind(now_unix())
            .fetch_optional(&self.pool)
            .await?;
            row.as_ref().map(record).transpose()
        }
        .boxed()
    }

    fn heartbeat<'a>(
        &'a self,
        id: &'a str,
        owner: &'a str,
        progress: Option<&'a FitProgress>,
        lease_s: i64,
    ) -> BoxFuture<'a, StoreResult<bool>> {
        async move {
            let row = sqlx::query(
                "UPDATE fits SET progress = ?1, lease_expires_at = ?2
                 WHERE id = ?3 AND lease_owner = ?4 AND status = 'running'
                 RETURNING cancel_requested",
            )
            .bind(progress.map(Json))
            .bind(now_unix() + lease_s)
            .bind(id)
            .bind(owner)
            .fetch_optional(&self.pool)
            .await?;
            Ok(match row {
                Some(r) => r.try_get::<i64, _>(0)? != 0,
                // Lost the lease: treat as cancelled so the work stops.
                None => true,
            })
        }
        .boxed()
    }

    fn finish<'a>(
        &'a self,
        id: &'a str,
        owner: &'a str,
        status: FitStatus,
        result: Option<serde_json::Value>,
        error: Option<FitFailure>,
    ) -> BoxFuture<'a, StoreResult<bool>> {
        async move {
            let res = sqlx::query(
                "UPDATE fits SET status = ?1, finished_at = ?2, result = ?3, error = ?4,
                        lease_owner = NULL, lease_expires_at = NULL
                 WHERE id = ?5 AND lease_owner = ?6 AND status = 'running'",
            )
            .bind(status.as_str())
            .bind(now_rfc3339())
            .bind(result.map(Json))
            .bind(error.map(Json))
            .bind(id)
            .bind(owner)
            .execute(&self.pool)
            .await?;
            Ok(res.rows_affected() == 1)
        }
        .boxed()
    }

    fn release<'a>(&'a self, id: &'a str, owner: &'a str) -> BoxFuture<'a, StoreResult<()>> {
        async move {
            sqlx::query(
                "UPDATE fits SET status = 'queued', lease_owner = NULL, lease_expires_at = NULL
                 WHERE id = ?1 AND lease_owner = ?2 AND status = 'running'",
            )
            .bind(id)
            .bind(owner)
            .execute(&self.pool)
            .await?;
            Ok(())
        }
        .boxed()
    }

    fn request_cancel<'a>(
        &'a self,
        id: &'a str,
        lab: Option<&'a str>,
    ) -> BoxFuture<'a, StoreResult<Option<FitRecord>>> {
        async move {
            sqlx::query(
                "UPDATE fits SET status = CASE WHEN status = 'queued' THEN 'cancelled' ELSE status END,
                        finished_at = CASE WHEN status = 'queued' THEN ?1 ELSE finished_at END,
                        cancel_requested = CASE WHEN status IN ('queued', 'running') THEN 1 ELSE cancel_requested END
                 WHERE id = ?2 AND (?3 IS NULL OR lab = ?3)",
            )
            .bind(now_rfc3339())
            .bind(id)
            .bind(lab)
            .execute(&self.pool)
            .await?;
            self.get_inner(id, lab).await
        }
        .boxed()
    }

    fn delete<'a>(
        &'a self,
        id: &'a str,
        lab: Option<&'a str>,
    ) -> BoxFuture<'a, StoreResult<DeleteOutcome>> {
        async move {
            let mut tx = self.pool.begin().await?;
            let res = sqlx::query(
                "DELETE FROM fits WHERE id = ?1 AND (?2 IS NULL OR lab = ?2)
                 AND status IN ('succeeded', 'failed', 'cancelled')",
            )
            .bind(id)
            .bind(lab)
            .execute(&mut *tx)
            .await?;
            sqlx::query("DELETE FROM fit_requests WHERE id = ?1 AND NOT EXISTS (SELECT 1 FROM fits WHERE id = ?1)")
                .bind(id)
                .execute(&mut *tx)
                .await?;
            tx.commit().await?;
            if res.rows_affected() > 0 {
                return Ok(DeleteOutcome::Deleted);
            }
            Ok(DeleteOutcome::not_deleted(self.get_inner(id, lab).await?))
        }
        .boxed()
    }

    fn requeue_abandoned(&self, all: bool) -> BoxFuture<'_, StoreResult<u64>> {
        async move {
            let res = sqlx::query(
                "UPDATE fits SET status = 'queued', lease_owner = NULL, lease_expires_at = NULL
                 WHERE status = 'running' AND (?1 OR lease_expires_at < ?2)",
            )
            .bind(all)
            .bind(now_unix())
            .execute(&self.pool)
            .await?;
            Ok(res.rows_affected())
        }
        .boxed()
    }

    fn recover_at_start(&self) -> BoxFuture<'_, StoreResult<u64>> {
        self.requeue_abandoned(true)
    }

    fn delete_finished_before(
        &self,
        cutoff: chrono::DateTime<chrono::Utc>,
    ) -> BoxFuture<'_, StoreResult<u64>> {
        async move {
            // finished_at is RFC 3339 in UTC with milliseconds: it sorts as text.
            let mut tx = self.pool.begin().await?;
            let res = sqlx::query(
                "DELETE FROM fits WHERE status IN ('succeeded', 'failed', 'cancelled') AND finished_at < ?1",
            )
            .bind(rfc3339(cutoff))
            .execute(&mut *tx)
            .await?;
            sqlx::query("DELETE FROM fit_requests WHERE id NOT IN (SELECT id FROM fits)")
                .execute(&mut *tx)
                .await?;
            tx.commit().await?;
            Ok(res.rows_affected())
        }
        .boxed()
    }

    fn counts(&self) -> BoxFuture<'_, StoreResult<BTreeMap<FitStatus, i64>>> {
        async move {
            let rows = sqlx::query("SELECT status, COUNT(*) AS n FROM fits GROUP BY status")
                .fetch_all(&self.pool)
                .await?;
            let rows = rows
                .iter()
                .map(|r| Ok((r.try_get("status")?, r.try_get("n")?)))
                .collect::<StoreResult<Vec<(String, i64)>>>()?;
            Ok(status_counts(rows))
        }
        .boxed()
    }

    fn ping(&self) -> BoxFuture<'_, StoreResult<()>> {
        async move {
            sqlx::query("SELECT 1").execute(&self.pool).await?;
            Ok(())
        }
        .boxed()
    }

    fn probe_write(&self) -> BoxFuture<'_, StoreResult<()>> {
        async move {
            let mut tx = self.pool.begin().await?;
            sqlx::query("CREATE TABLE swayfit_readiness_probe (room BLOB)")
                .execute(&mut *tx)
                .await?;
            sqlx::query("INSERT INTO swayfit_readiness_probe VALUES (zeroblob(?))")
                .bind(super::store::READINESS_PROBE_BYTES as i64)
                .execute(&mut *tx)
                .await?;
            tx.rollback().await?;
            Ok(())
        }
        .boxed()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The schema as releases before `migrations/` created it, with one fit.
    const OLD_SCHEMA: &str = "CREATE TABLE fits (seq INTEGER PRIMARY KEY AUTOINCREMENT, id TEXT NOT NULL UNIQUE,
        status TEXT NOT NULL, created_at TEXT NOT NULL, started_at TEXT, finished_at TEXT, spec TEXT NOT NULL,
        summary TEXT NOT NULL, progress TEXT, result TEXT, error TEXT, cancel_requested INTEGER NOT NULL DEFAULT 0,
        idempotency_key TEXT UNIQUE, request_hash TEXT NOT NULL, lease_owner TEXT, lease_expires_at INTEGER,
        attempts INTEGER NOT NULL DEFAULT 0)";

    /// A full database (SQLITE_FULL, here from a page limit) is told apart
    /// from one that does not answer.
    #[tokio::test]
    async fn a_full_database_says_so() {
        use super::super::store::{QueueBounds, StoreErrorKind};
        let dir = tempfile::tempdir().unwrap();
        let url = format!("sqlite://{}", dir.path().join("full.db").display());
        let opts = SqliteConnectOptions::from_str(&url)
            .unwrap()
            .pragma("max_page_count", "40");
        let store = SqliteStore::open_with(&url, opts).await.unwrap();
        let bounds = QueueBounds {
            total: 1_000_000,
            per_lab: 1_000_000,
        };
        let mut err = None;
        for i in 0..200 {
            let new = NewFit {
                id: format!("fit-{i}"),
                lab: String::new(),
                spec: "x".repeat(20_000),
                summary: serde_json::json!({}),
                idempotency_key: None,
                request_hash: String::new(),
            };
            if let Err(e) = store.insert(new, bounds).await {
                err = Some(e);
                break;
            }
        }
        let e = err.expect("the page limit is reached");
        assert_eq!(e.kind, StoreErrorKind::Full, "{e}");
    }

    #[tokio::test]
    async fn a_database_from_before_migrations_is_adopted_and_reads() {
        let dir = tempfile::tempdir().unwrap();
        let url = format!("sqlite://{}", dir.path().join("old.db").display());
        {
            let opts = SqliteConnectOptions::from_str(&url)
                .unwrap()
                .create_if_missing(true);
            let pool = SqlitePoolOptions::new().connect_with(opts).await.unwrap();
            sqlx::query(OLD_SCHEMA).execute(&pool).await.unwrap();
            sqlx::query(
                "INSERT INTO fits (id, status, created_at, spec, summary, progress, error, request_hash)
                 VALUES ('old-1', 'failed', '2026-01-01T00:00:00.000Z', '{}', '{\"source\":\"measures\"}',
                 '{\"replicate\":0,\"iteration\":7,\"evaluations\":12,\"best_objective\":null}',
                 '{\"title\":\"the fit could not run\",\"detail\":\"x\"}', 'h')",
            )
            .execute(&pool)
            .await
            .unwrap();
            pool.close().await;
        }
        let store = SqliteStore::open(&url).await.unwrap();
        let rec = store.get("old-1", None).await.unwrap().unwrap();
        assert_eq!(rec.lab, "");
        assert_eq!(rec.status, FitStatus::Failed);
        assert_eq!(rec.progress.unwrap().iteration, 7);
        assert_eq!(rec.error.unwrap().title, "the fit could not run");
        assert_eq!(rec.summary["source"], "measures");
        // A second store on the file is refused while the first is open.
        let e = SqliteStore::open(&url).await.unwrap_err();
        assert!(
            e.to_string().contains("in use by another swayfit process"),
            "{e}"
        );
        store.pool.close().await;
        drop(store);
        // Opening again applies nothing new and keeps the row.
        let again = SqliteStore::open(&url).await.unwrap();
        assert!(again.get("old-1", None).await.unwrap().is_some());
        let applied: i64 = sqlx::query("SELECT COUNT(*) FROM _sqlx_migrations")
            .fetch_one(&again.pool)
            .await
            .unwrap()
            .try_get(0)
            .unwrap();
        assert_eq!(applied, MIGRATOR.iter().count() as i64);
    }
}
