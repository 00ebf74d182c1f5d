-- The fits table: both the API resource and the queue. Instances claim a
-- queued fit (or one whose lease expired: its instance died) with
-- FOR UPDATE SKIP LOCKED and renew the lease while they fit; leases are
-- read against the database's clock, so instances' clocks need not agree.
CREATE TABLE fits (
    seq BIGSERIAL PRIMARY KEY,
    id TEXT NOT NULL UNIQUE,
    -- The label of the API key that created the fit ('' without keys).
    lab TEXT NOT NULL DEFAULT '',
    status TEXT NOT NULL CHECK (status IN ('queued', 'running', 'succeeded', 'failed', 'cancelled')),
    created_at TIMESTAMPTZ NOT NULL,
    started_at TIMESTAMPTZ,
    finished_at TIMESTAMPTZ,
    spec TEXT NOT NULL,
    summary JSONB NOT NULL,
    progress JSONB,
    result JSONB,
    error JSONB,
    cancel_requested BOOLEAN NOT NULL DEFAULT FALSE,
    -- Unique within a lab: one lab's key never replays another lab's fit.
    idempotency_key TEXT,
    request_hash TEXT NOT NULL,
    lease_owner TEXT,
    lease_expires_at TIMESTAMPTZ,
    attempts BIGINT NOT NULL DEFAULT 0,
    UNIQUE (lab, idempotency_key)
);
CREATE INDEX fits_status_seq ON fits (status, seq);
CREATE INDEX fits_lab_seq ON fits (lab, seq);
CREATE INDEX fits_finished_at ON fits (finished_at);
