-- A fit's request (its uploaded trials, often megabytes) lives in its own
-- table: lists, polls and event streams read the fits row without it, and
-- the progress heartbeat, which rewrites that row every second, no longer
-- rewrites the recording with it (SQLite rewrites a whole row on update).
CREATE TABLE fit_requests (
    id TEXT PRIMARY KEY,
    spec TEXT NOT NULL
);
INSERT INTO fit_requests (id, spec) SELECT id, spec FROM fits;
ALTER TABLE fits DROP COLUMN spec;
