//! Background fits: the job specification, the durable store (a `fits` table
//! that is both the API resource and the queue, claimed with a lease), the
//! bounded worker pool that runs fits on blocking threads, the retention
//! sweep that deletes finished fits after a set time, and the start that
//! `serve` and `worker` share.

mod node;
mod postgres;
mod record;
mod retention;
mod spec;
mod sqlite;
mod store;
mod worker;

pub use node::join_queue;
pub use postgres::PostgresStore;
pub use record::{FitFailure, FitProgress};
pub use retention::{RetentionError, RetentionPolicy, keep_deleting_expired};
pub use spec::JobSpec;
pub use sqlite::SqliteStore;
pub use store::{
    DeleteOutcome, FitRecord, FitStatus, FitStore, InsertOutcome, NewFit, QueueBounds, QueueScope,
    StoreError, StoreErrorKind, is_shared_database, open, redact_database_url,
};
pub use worker::{WorkerPool, WorkerSettings};
