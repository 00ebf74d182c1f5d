-- Fits belong to a lab (the label of the API key that created them; '' on a
-- service without keys), and an Idempotency-Key is unique within its lab
-- only: one lab's key must never replay another lab's fit. SQLite cannot
-- change a UNIQUE constraint in place, so the table is rebuilt.
CREATE TABLE fits_new (
    seq INTEGER PRIMARY KEY AUTOINCREMENT,
    id TEXT NOT NULL UNIQUE,
    lab TEXT NOT NULL DEFAULT '',
    status TEXT NOT NULL,
    created_at TEXT NOT NULL,
    started_at TEXT,
    finished_at TEXT,
    spec TEXT NOT NULL,
    summary TEXT NOT NULL,
    progress TEXT,
    result TEXT,
    error TEXT,
    cancel_requested INTEGER NOT NULL DEFAULT 0,
    idempotency_key TEXT,
    request_hash TEXT NOT NULL,
    lease_owner TEXT,
    lease_expires_at INTEGER,
    attempts INTEGER NOT NULL DEFAULT 0,
    UNIQUE (lab, idempotency_key)
);
INSERT INTO fits_new (seq, id, status, created_at, started_at, finished_at, spec, summary, progress,
                      result, error, cancel_requested, idempotency_key, request_hash, lease_owner,
                      lease_expires_at, attempts)
    SELECT seq, id, status, created_at, started_at, finished_at, spec, summary, progress,
           result, error, cancel_requested, idempotency_key, request_hash, lease_owner,
           lease_expires_at, attempts
    FROM fits;
DROP TABLE fits;
ALTER TABLE fits_new RENAME TO fits;
CREATE INDEX fits_status_seq ON fits (status, seq);
CREATE INDEX fits_lab_seq ON fits (lab, seq);
CREATE INDEX fits_finished_at ON fits (finished_at);
