//! Every bound a request or a fit is held to: the one home of the service's limits.

use crate::jobs::WorkerSettings;

/// Every bound a request or a fit is held to: the one home of the service's limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// Largest accepted request body (uploads included), bytes.
    pub max_body_bytes: usize,
    /// Largest JSON body (`application/json`), bytes: a fit request, a
    /// parameter set or reported measures is a few kB, and JSON costs many
    /// times its size in memory while it is read.
    pub max_json_body_bytes: usize,
    /// Largest `options` part of a multipart upload, bytes.
    pub max_options_part_bytes: usize,
    /// A fit request's budget (the core's): each recording's lines, rate
    /// and duration, trials per request and their total duration, the
    /// simulated duration, replicates and evaluations a fit may ask for.
    pub fit: crate::request::FitLimits,
    /// Most uploads (CSV or multipart bodies) read and parsed at once; the
    /// others wait their turn before a byte of their body is read, so the
    /// memory uploads take is bounded by this many times one upload's.
    pub max_concurrent_uploads: usize,
    /// `GET /v1/fits` page size when none is asked for, and the largest.
    pub default_page_size: i64,
    pub max_page_size: i64,
    /// Most queued fits before new ones are refused with 503.
    pub max_queue: i64,
    /// Most queued fits of one lab (with API keys): one lab filling the
    /// queue does not lock the others out.
    pub max_queue_per_lab: i64,
    /// Most open connections; more are closed at once.
    pub max_connections: usize,
    /// Time a client has to send a request's headers, s; a keep-alive
    /// connection idle this long is closed too.
    pub header_read_timeout_s: f64,
    /// Longest pause while a request's body arrives, s.
    pub body_idle_timeout_s: f64,
    /// Time a body has before the minimum rate applies, s: its deadline is
    /// this plus one second per `min_body_rate_bytes_per_s` received, past
    /// which it is answered 408 and its upload permit released.
    pub body_grace_s: f64,
    /// Slowest a body may arrive after its grace, bytes per second (a
    /// 50-MB upload then takes at most 10 s + 1000 s).
    pub min_body_rate_bytes_per_s: usize,
    /// Longest wait for an upload permit, s, before 503 (every holder lets
    /// go by its body deadline).
    pub upload_wait_s: f64,
    /// Most requests in flight on one HTTP/2 connection.
    pub max_streams_per_connection: u32,
    /// When this share of `max_connections` is open, new connections get
    /// `crowded_timeout_s` instead of `header_read_timeout_s` to send a
    /// request and to stay idle, so a flood of idle or half-open
    /// connections cannot starve `/healthz` (or anyone).
    pub crowded_share: f64,
    pub crowded_timeout_s: f64,
    /// Longest wait for open requests at shutdown, s, after running fits
    /// were handed back (container runtimes kill after 10 s).
    pub shutdown_grace_s: f64,
    /// Lease on a claimed fit, s (renewed by every heartbeat).
    pub lease_s: i64,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            max_body_bytes: 50_000_000,
            max_json_body_bytes: 1_000_000,
            max_options_part_bytes: 64_000,
            fit: crate::request::FitLimits::default(),
            max_concurrent_uploads: 4,
            default_page_size: 20,
            max_page_size: 100,
            max_queue: 1000,
            max_queue_per_lab: 200,
            max_connections: 512,
            header_read_timeout_s: 10.0,
            body_idle_timeout_s: 30.0,
            body_grace_s: 10.0,
            min_body_rate_bytes_per_s: 50_000,
            upload_wait_s: 30.0,
            max_streams_per_connection: 32,
            crowded_share: 0.75,
            crowded_timeout_s: 1.0,
            shutdown_grace_s: 5.0,
            lease_s: WorkerSettings::default().lease_s,
        }
    }
}
