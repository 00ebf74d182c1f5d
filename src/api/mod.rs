//! The HTTP layer: axum router, thin handlers, DTOs, problem+json errors and
//! the OpenAPI document. Handlers parse, call the core or the queue, and map
//! errors; simulations and parsing run on the blocking pool.

// A Problem is the error response itself, built once per failed request:
// boxing it would only add an allocation on the error path.
#![allow(clippy::result_large_err)]

mod auth;
mod dto;
mod expected;
mod fits;
mod input;
mod measures;
mod meta;
mod openapi;
mod problem;
mod simulations;
mod submission;

pub use auth::{AccessControl, ApiKeys, Caller, KeyFileError};
pub use dto::*;
pub use openapi::{ApiDoc, openapi, openapi_json};
pub use problem::Problem;

use crate::jobs::{FitStore, RetentionPolicy, WorkerPool, WorkerSettings};
use axum::Router;
use axum::extract::DefaultBodyLimit;
use axum::http::StatusCode;
use axum::response::IntoResponse;
use axum::routing::get;
use metrics_exporter_prometheus::{Matcher, PrometheusBuilder, PrometheusHandle};
use std::sync::{Arc, OnceLock};
use utoipa::OpenApi;
use utoipa_axum::{router::OpenApiRouter, routes};
use utoipa_swagger_ui::SwaggerUi;

/// Every bound a request or a fit is held to: the one home of the service's limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// Largest accepted request body (uploads included), bytes.
    pub max_body_bytes: usize,
    /// Longest simulated duration a request may ask for, s.
    pub max_duration_s: f64,
    /// Most replicates per fit.
    pub max_replicates: usize,
    /// Largest evaluation budget per fit.
    pub max_evaluations: usize,
    /// `GET /v1/fits` page size when none is asked for, and the largest.
    pub default_page_size: i64,
    pub max_page_size: i64,
    /// Most queued fits before new ones are refused with 503.
    pub max_queue: i64,
    /// Lease on a claimed fit, s (renewed by every heartbeat).
    pub lease_s: i64,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            max_body_bytes: 50_000_000,
            max_duration_s: 3600.0,
            max_replicates: 64,
            max_evaluations: 20_000,
            default_page_size: 20,
            max_page_size: 100,
            max_queue: 1000,
            lease_s: WorkerSettings::default().lease_s,
        }
    }
}

/// Shared state of the handlers.
#[derive(Clone)]
pub struct AppState {
    pub store: Arc<dyn FitStore>,
    pub pool: Arc<WorkerPool>,
    pub metrics: PrometheusHandle,
    pub limits: Limits,
    /// Origins allowed cross-origin requests (`--cors-origin`; none by default).
    pub cors_origins: Vec<axum::http::HeaderValue>,
    /// API keys and the open paths.
    pub access: Arc<AccessControl>,
}

/// The process-wide Prometheus recorder (installed once).
pub fn prometheus() -> PrometheusHandle {
    static HANDLE: OnceLock<PrometheusHandle> = OnceLock::new();
    HANDLE
        .get_or_init(|| {
            let builder = PrometheusBuilder::new();
            let builder = builder
                .set_buckets_for_metric(
                    Matcher::Full("swayfit_fit_duration_seconds".into()),
                    &[
                        0.5, 1.0, 2.0, 5.0, 10.0, 30.0, 60.0, 120.0, 300.0, 600.0, 1800.0,
                    ],
                )
                .unwrap_or_else(|_| PrometheusBuilder::new());
            let recorder = builder.build_recorder();
            let handle = recorder.handle();
            let _ = metrics::set_global_recorder(recorder);
            describe_metrics();
            handle
        })
        .clone()
}

/// The `# HELP` lines of `/metrics`.
fn describe_metrics() {
    use metrics::{Unit, describe_counter, describe_gauge, describe_histogram};
    describe_gauge!("swayfit_queue_depth", "Fits waiting in the queue.");
    describe_gauge!(
        "swayfit_fits_running",
        "Fits being fitted now, by any instance."
    );
    describe_gauge!("swayfit_fits", "Stored fits by status.");
    describe_gauge!(
        "swayfit_fitting_threads_busy",
        "Threads of this process busy fitting (replicates included)."
    );
    describe_gauge!(
        "swayfit_fitting_threads_max",
        "Most threads this process fits with (--workers)."
    );
    describe_counter!(
        "swayfit_fits_finished_total",
        "Fits this process finished, by outcome."
    );
    describe_histogram!(
        "swayfit_fit_duration_seconds",
        Unit::Seconds,
        "Wall time of finished fits."
    );
}

async fn not_found() -> Problem {
    Problem::new(
        StatusCode::NOT_FOUND,
        "not-found",
        "Not found",
        "no such endpoint; the API is described at /openapi.json and /docs",
    )
}

async fn method_not_allowed() -> Problem {
    Problem::new(
        StatusCode::METHOD_NOT_ALLOWED,
        "method-not-allowed",
        "Method not allowed",
        "this endpoint does not take that method; see /openapi.json",
    )
}

/// Refuses a declared Content-Length over the limit before reading a byte
/// (the body limit alone would wait for the body to arrive).
async fn refuse_oversized(
    axum::extract::State(limits): axum::extract::State<Limits>,
    req: axum::extract::Request,
    next: axum::middleware::Next,
) -> axum::response::Response {
    let declared = req
        .headers()
        .get(axum::http::header::CONTENT_LENGTH)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.parse::<u64>().ok());
    if let Some(n) = declared
        && n > limits.max_body_bytes as u64
    {
        return Problem::new(
            StatusCode::PAYLOAD_TOO_LARGE,
            "payload-too-large",
            "Payload too large",
            format!("Content-Length {n} exceeds the {} MB limit; split the upload or send a shorter recording", limits.max_body_bytes / 1_000_000),
        )
        .into_response();
    }
    next.run(req).await
}

/// Runs a computation off the async threads (simulations, measures, parsing).
pub(crate) async fn blocking<T: Send + 'static>(
    f: impl FnOnce() -> Result<T, Problem> + Send + 'static,
) -> Result<T, Problem> {
    tokio::task::spawn_blocking(f)
        .await
        .map_err(|e| Problem::internal(format!("the computation stopped unexpectedly: {e}")))?
}

/// Every API route, registered once with its OpenAPI operation.
pub(crate) fn routes() -> OpenApiRouter<AppState> {
    OpenApiRouter::with_openapi(ApiDoc::openapi())
        .routes(routes!(measures::post_measures))
        .routes(routes!(fits::create_fit, fits::list_fits))
        .routes(routes!(fits::get_fit, fits::delete_fit))
        .routes(routes!(fits::cancel_fit))
        .routes(routes!(fits::fit_report))
        .routes(routes!(fits::fit_events))
        .routes(routes!(simulations::post_simulation))
        .routes(routes!(expected::post_expected))
        .routes(routes!(expected::post_sensitivity))
        .routes(routes!(meta::presets))
        .routes(routes!(meta::healthz))
        .routes(routes!(meta::readyz))
        .routes(routes!(meta::metrics))
}

/// The application router.
pub fn router(state: AppState) -> Router {
    let limits = state.limits;
    let cors = cors_layer(&state.cors_origins);
    let access = Arc::clone(&state.access);
    let (api, doc) = routes().split_for_parts();
    let doc = Arc::new(openapi::with_api_keys(doc));
    let api = api
        .route(
            "/openapi.json",
            get(move || {
                let doc = Arc::clone(&doc);
                async move { axum::Json(doc.as_ref().clone()) }
            }),
        )
        .layer(DefaultBodyLimit::max(limits.max_body_bytes))
        .method_not_allowed_fallback(method_not_allowed)
        .with_state(state);
    let app = Router::new()
        .route("/", get(upload_page))
        .merge(SwaggerUi::new("/docs"))
        .merge(api)
        .fallback(not_found)
        .layer(axum::middleware::from_fn_with_state(
            limits,
            refuse_oversized,
        ))
        // Outside the size check: a caller without a key learns nothing else.
        .layer(axum::middleware::from_fn_with_state(
            access,
            auth::authenticate,
        ));
    let app = match cors {
        Some(layer) => app.layer(layer),
        None => app,
    };
    app.layer(tower_http::trace::TraceLayer::new_for_http())
}

/// The upload page: choose recordings, fit them, read the report (embedded
/// in the binary; plain HTML and a little script, no external assets).
async fn upload_page() -> axum::response::Html<&'static str> {
    axum::response::Html(include_str!("static/upload.html"))
}

/// Cross-origin access for the listed origins only (none by default: a
/// browser page elsewhere cannot read patient data through this service).
fn cors_layer(origins: &[axum::http::HeaderValue]) -> Option<tower_http::cors::CorsLayer> {
    use axum::http::{Method, header};
    (!origins.is_empty()).then(|| {
        tower_http::cors::CorsLayer::new()
            .allow_origin(origins.to_vec())
            .allow_methods([Method::GET, Method::POST, Method::DELETE])
            .allow_headers([
                header::CONTENT_TYPE,
                header::AUTHORIZATION,
                header::HeaderName::from_static("idempotency-key"),
            ])
            .expose_headers([header::LOCATION, header::RETRY_AFTER])
    })
}

/// Server settings.
#[derive(Debug, Clone)]
pub struct ServeConfig {
    /// `sqlite://PATH` (embedded, one process) or `postgres://…` (shared by instances).
    pub database_url: String,
    pub workers: usize,
    pub limits: Limits,
    /// Origins allowed cross-origin requests (none by default).
    pub cors_origins: Vec<axum::http::HeaderValue>,
    /// API keys (none: open) and whether `/metrics` is open.
    pub access: AccessControl,
    /// Delete finished fits this long after they finished (none: keep them).
    pub retention: Option<RetentionPolicy>,
}

impl ServeConfig {
    /// Settings with the defaults: no keys, no CORS, no retention.
    pub fn new(database_url: impl Into<String>, workers: usize) -> Self {
        ServeConfig {
            database_url: database_url.into(),
            workers,
            limits: Limits::default(),
            cors_origins: Vec::new(),
            access: AccessControl::default(),
            retention: None,
        }
    }
}

/// Opens the store, re-queues what a crash left running, starts the workers
/// (and the retention sweep, if any).
pub async fn start(
    cfg: &ServeConfig,
) -> Result<(AppState, tokio::task::JoinHandle<()>), crate::jobs::StoreError> {
    let store = crate::jobs::open(&cfg.database_url).await?;
    let requeued = store.recover_at_start().await?;
    if requeued > 0 {
        tracing::warn!(
            requeued,
            "fits left running by an instance that stopped were queued again"
        );
    }
    if let Some(policy) = cfg.retention {
        tokio::spawn(crate::jobs::keep_deleting_expired(
            Arc::clone(&store),
            policy,
        ));
    }
    let pool = WorkerPool::new(
        store.clone(),
        WorkerSettings {
            workers: cfg.workers,
            lease_s: cfg.limits.lease_s,
            ..WorkerSettings::default()
        },
    );
    let dispatcher = pool.start();
    let state = AppState {
        store,
        pool,
        metrics: prometheus(),
        limits: cfg.limits,
        cors_origins: cfg.cors_origins.clone(),
        access: Arc::new(cfg.access.clone()),
    };
    Ok((state, dispatcher))
}

/// Serves until `shutdown` resolves, then hands running fits back to the queue.
pub async fn serve(
    listener: tokio::net::TcpListener,
    state: AppState,
    shutdown: impl std::future::Future<Output = ()> + Send + 'static,
) -> std::io::Result<()> {
    let pool = state.pool.clone();
    let app = router(state);
    axum::serve(listener, app)
        .with_graceful_shutdown(shutdown)
        .await?;
    pool.shutdown().await;
    Ok(())
}
