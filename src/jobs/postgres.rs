//! The PostgreSQL store: one database shared by several instances behind a
//! load balancer. A claim takes the oldest queued fit (or one whose lease
//! expired because its instance died) with `FOR UPDATE SKIP LOCKED`, so two
//! instances never take the same fit; every write of a running fit is fenced
//! by its lease owner, so an instance that lost its lease cannot overwrite
//! the outcome of the one that took over. Leases are read against the
//! database's clock (`now()`), never an instance's.

use super::record::{FitFailure, FitProgress};
use super::store::{
    DeleteOutcome, FitRecord, FitStatus, FitStore, InsertOutcome, NewFit, QueueBounds, StoreError,
    StoreResult, rfc3339, status_counts,
};
use chrono::{DateTime, Utc};
use futures_util::FutureExt;
use futures_util::future::BoxFuture;
use sqlx::postgres::{PgConnectOptions, PgPool, PgPoolOptions, PgRow};
use sqlx::types::Json;
use sqlx::{Connection, Row};
use std::collections::BTreeMap;
use std::str::FromStr;
use std::time::Duration;

/// Schema changes, applied in order at open (`migrations/postgres/*.sql`);
/// sqlx holds an advisory lock while migrating, so instances may start together.
static MIGRATOR: sqlx::migrate::Migrator = sqlx::migrate!("./migrations/postgres");

const COLUMNS: &str = "seq, id, lab, status, created_at, started_at, finished_at, summary, progress, result, error, cancel_requested, attempts";

/// The fits a claim may take: queued, or running on an expired lease.
const CLAIMABLE: &str = "status = 'queued' OR (status = 'running' AND lease_expires_at < now())";

fn json_col<T: serde::de::DeserializeOwned>(row: &PgRow, name: &str) -> StoreResult<Option<T>> {
    let v: Option<Json<T>> = row
        .try_get(name)
        .map_err(|e| StoreError::unavailable(format!("column {name}: {e}")))?;
    Ok(v.map(|Json(t)| t))
}

fn time_col(row: &PgRow, name: &str) -> StoreResult<Option<String>> {
    let t: Option<DateTime<Utc>> = row.try_get(name)?;
    Ok(t.map(rfc3339))
}

fn record(row: &PgRow) -> StoreResult<FitRecord> {
    let status: String = row.try_get("status")?;
    Ok(FitRecord {
        id: row.try_get("id")?,
        seq: row.try_get("seq")?,
        status: FitStatus::parse(&status)
            .ok_or_else(|| StoreError::unavailable(format!("unknown status {status}")))?,
        created_at: time_col(row, "created_at")?.unwrap_or_default(),
        started_at: time_col(row, "started_at")?,
        finished_at: time_col(row, "finished_at")?,
        summary: json_col(row, "summary")?.unwrap_or(serde_json::Value::Null),
        progress: json_col(row, "progress")?,
        result: json_col(row, "result")?,
        error: json_col(row, "error")?,
        cancel_requested: row.try_get("cancel_requested")?,
        attempts: row.try_get("attempts")?,
        lab: row.try_get("lab")?,
    })
}

/// Fits stored in a PostgreSQL database shared by every instance.
#[derive(Debug, Clone)]
pub struct PostgresStore {
    pool: PgPool,
}

impl PostgresStore {
    /// Connects to `postgres://USER[:PASSWORD]@HOST[:PORT]/DATABASE[?…]` and
    /// applies the migrations. Errors name the host and database, never the password.
    pub async fn open(url: &str) -> StoreResult<Self> {
        let opts = PgConnectOptions::from_str(url)
            .map_err(|e| StoreError::unavailable(format!("database URL: {e}")))?;
        let place = format!(
            "{}:{}/{}",
            opts.get_host(),
            opts.get_port(),
            opts.get_database().unwrap_or("")
        );
        // One connection first: a pool that cannot connect only says it
        // timed out, this says why (refused, unknown database, password).
        sqlx::PgConnection::connect_with(&opts)
            .await
            .map_err(|e| StoreError::unavailable(format!("connecting to {place}: {e}")))?
            .close()
            .await?;
        let pool = PgPoolOptions::new()
            .max_connections(8)
            .acquire_timeout(Duration::from_secs(10))
            .connect_with(opts)
            .await
            .map_err(|e| StoreError::unavailable(format!("connecting to {place}: {e}")))?;
        MIGRATOR
            .run(&pool)
            .await
            .map_err(|e| StoreError::unavailable(format!("migrating {place}: {e}")))?;
        Ok(PostgresStore { pool })
    }

    async fn get_inner(&self, id: &str, lab: Option<&str>) -> StoreResult<Option<FitRecord>> {
        let row = sqlx::query(sqlx::AssertSqlSafe(format!(
            "SELECT {COLUMNS} FROM fits WHERE id = $1 AND ($2::text IS NULL OR lab = $2)"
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
                "SELECT {COLUMNS}, request_hash FROM fits WHERE lab = $1 AND idempotency_key = $2"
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
        // Instances count and insert separately: the bound may be passed by
        // the few requests that arrive at the same instant, never by more.
        let counts = sqlx::query(
            "SELECT COUNT(*) AS queued, COUNT(*) FILTER (WHERE lab = $1) AS of_lab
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
        let res = sqlx::query(sqlx::AssertSqlSafe(format!(
            "INSERT INTO fits (id, lab, status, created_at, summary, idempotency_key, request_hash)
             VALUES ($1, $2, 'queued', now(), $3, $4, $5)
             RETURNING {COLUMNS}"
        )))
        .bind(&new.id)
        .bind(&new.lab)
        .bind(Json(&new.summary))
        .bind(&new.idempotency_key)
        .bind(&new.request_hash)
        .fetch_one(&mut *tx)
        .await;
        match res {
            Ok(row) => {
                sqlx::query("INSERT INTO fit_requests (id, spec) VALUES ($1, $2)")
                    .bind(&new.id)
                    .bind(&new.spec)
                    .execute(&mut *tx)
                    .await?;
                tx.commit().await?;
                Ok(InsertOutcome::Created(record(&row)?))
            }
            // Two requests with one key raced (on any instance): the loser
            // replays the winner.
            Err(sqlx::Error::Database(e))
                if e.is_unique_violation() && new.idempotency_key.is_some() =>
            {
                drop(tx);
                Box::pin(self.insert_inner(new, bounds)).await
            }
            Err(e) => Err(e.into()),
        }
    }
}

impl FitStore for PostgresStore {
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
                 WHERE r.id = $1 AND ($2::text IS NULL OR f.lab = $2)",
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
                "SELECT {COLUMNS} FROM fits WHERE ($1::text IS NULL OR lab = $1)
                 AND ($2::text IS NULL OR status = $2)
                 AND ($3::text IS NULL OR seq < (SELECT seq FROM fits WHERE id = $3))
                 ORDER BY seq DESC LIMIT $4"
            )))
            .bind(lab)
            .bind(status.map(|s| s.as_str()))
            .bind(after)
            .bind(limit)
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
                "UPDATE fits SET status = 'running', started_at = COALESCE(started_at, now()),
                        lease_owner = $1, lease_expires_at = now() + make_interval(secs => $2),
                        attempts = attempts + 1
                 WHERE seq = (SELECT seq FROM fits WHERE {CLAIMABLE}
                              ORDER BY seq LIMIT 1 FOR UPDATE SKIP LOCKED)
                 RETURNING {COLUMNS}"
            )))
            .bind(owner)
            .bind(lease_s as f64)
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
                "UPDATE fits SET progress = $1, lease_expires_at = now() + make_interval(secs => $2)
                 WHERE id = $3 AND lease_owner = $4 AND status = 'running'
                 RETURNING cancel_requested",
            )
            .bind(progress.map(Json))
            .bind(lease_s as f64)
            .bind(id)
            .bind(owner)
            .fetch_optional(&self.pool)
            .await?;
            Ok(match row {
                Some(r) => r.try_get::<bool, _>(0)?,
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
                "UPDATE fits SET status = $1, finished_at = now(), result = $2, error = $3,
                        lease_owner = NULL, lease_expires_at = NULL
                 WHERE id = $4 AND lease_owner = $5 AND status = 'running'",
            )
            .bind(status.as_str())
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
                 WHERE id = $1 AND lease_owner = $2 AND status = 'running'",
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
            // The instance running the fit sees the flag at its next heartbeat.
            sqlx::query(
                "UPDATE fits SET status = CASE WHEN status = 'queued' THEN 'cancelled' ELSE status END,
                        finished_at = CASE WHEN status = 'queued' THEN now() ELSE finished_at END,
                        cancel_requested = cancel_requested OR status IN ('queued', 'running')
                 WHERE id = $1 AND ($2::text IS NULL OR lab = $2)",
            )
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
            let res = sqlx::query(
                "DELETE FROM fits WHERE id = $1 AND ($2::text IS NULL OR lab = $2)
                 AND status IN ('succeeded', 'failed', 'cancelled')",
            )
            .bind(id)
            .bind(lab)
            .execute(&self.pool)
            .await?;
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
                 WHERE status = 'running' AND ($1 OR lease_expires_at < now())",
            )
            .bind(all)
            .execute(&self.pool)
            .await?;
            Ok(res.rows_affected())
        }
        .boxed()
    }

    fn recover_at_start(&self) -> BoxFuture<'_, StoreResult<u64>> {
        self.requeue_abandoned(false)
    }

    fn delete_finished_before(&self, cutoff: DateTime<Utc>) -> BoxFuture<'_, StoreResult<u64>> {
        async move {
            let res = sqlx::query(
                "DELETE FROM fits WHERE status IN ('succeeded', 'failed', 'cancelled') AND finished_at < $1",
            )
            .bind(cutoff)
            .execute(&self.pool)
            .await?;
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
            sqlx::query("CREATE TABLE swayfit_readiness_probe (room BYTEA)")
                .execute(&mut *tx)
                .await?;
            // Random digests, not zeros: TOAST would compress zeros to nothing.
            sqlx::query(
                "INSERT INTO swayfit_readiness_probe \
                 SELECT decode(string_agg(md5(random()::text), ''), 'hex') FROM generate_series(1, $1)",
            )
            .bind((super::store::READINESS_PROBE_BYTES / 16) as i32)
            .execute(&mut *tx)
                .await?;
            tx.rollback().await?;
            Ok(())
        }
        .boxed()
    }
}
