-- A fit's request (its uploaded trials, often megabytes) lives in its own
-- table: lists, polls and event streams read the fits row without it, and
-- heartbeats update a small row. Deleting a fit deletes its request.
CREATE TABLE fit_requests (
    id TEXT PRIMARY KEY REFERENCES fits (id) ON DELETE CASCADE,
    spec TEXT NOT NULL
);
INSERT INTO fit_requests (id, spec) SELECT id, spec FROM fits;
ALTER TABLE fits DROP COLUMN spec;
