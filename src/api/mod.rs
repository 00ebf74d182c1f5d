//! The HTTP layer: axum router, thin handlers, DTOs, problem+json errors and
//! the OpenAPI document. Handlers parse, call the core or the queue, and map
//! errors; simulations and parsing run on the blocking pool.

// A Problem is the error response itself, built once per failed request:
// boxing it would only add an allocation on the error path.
#![allow(clippy::result_large_err)]

mod auth;
mod budget;
mod comparisons;
mod dto;
mod expected;
mod fits;
mod groups;
mod input;
mod limits;
mod measures;
mod meta;
mod metrics;
mod openapi;
mod problem;
mod server;
mod sessions;
mod simulations;
mod state;
mod stored;
mod submission;

pub use auth::{AccessControl, ApiKeys, Caller, KeyFileError, LiveAccess, Reload};
pub use dto::*;
pub use limits::Limits;
pub use metrics::prometheus;
pub use openapi::{ApiDoc, openapi, openapi_json};
pub use problem::Problem;
pub use server::serve;
pub use state::{AppState, StorageHealth};

use crate::jobs::{FitStore, RetentionPolicy, WorkerPool, WorkerSettings};
use axum::Router;
use axum::extract::DefaultBodyLimit;
use axum::routing::get;
use problem::kind;
use std::sync::Arc;
use utoipa::OpenApi;
use utoipa_axum::{router::OpenApiRouter, routes};
use utoipa_swagger_ui::SwaggerUi;

async fn not_found() -> Problem {
    Problem::of(
        kind::NOT_FOUND,
        "no such endpoint; the API is described at /openapi.json and /docs",
    )
}

async fn method_not_allowed() -> Problem {
    Problem::of(
        kind::METHOD_NOT_ALLOWED,
        "this endpoint does not take that method; see /openapi.json",
    )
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
        .routes(routes!(comparisons::post_comparison))
        .routes(routes!(groups::post_group))
        .routes(routes!(sessions::post_session))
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
    // The document states the scheme only where keys are asked for: a
    // client generated from an open service's document sends no token.
    let doc = Arc::new(if state.access.requires_keys() {
        openapi::with_api_keys(doc)
    } else {
        doc
    });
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
        // The UI reads the served document (with the API-key scheme).
        .merge(SwaggerUi::new("/docs").config(utoipa_swagger_ui::Config::from("/openapi.json")))
        .merge(api)
        .fallback(not_found)
        .layer(axum::middleware::from_fn_with_state(
            budget::Budget::new(limits),
            budget::enforce,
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
    let app = app.layer(tower_http::timeout::RequestBodyTimeoutLayer::new(
        std::time::Duration::from_secs_f64(limits.body_idle_timeout_s),
    ));
    with_security_headers(app).layer(request_trace())
}

/// Every answer tells the browser to sniff nothing, be framed only by this
/// service's own pages (the upload page shows the report in a frame: its own
/// URL, or with an API key a blob: of the report fetched with the key) and load
/// only this service's own scripts, styles and images (the pages embed
/// theirs; the report draws with inline SVG), and to send no referrer.
fn with_security_headers(app: Router) -> Router {
    use axum::http::{HeaderValue, header};
    use tower_http::set_header::SetResponseHeaderLayer;
    const CSP: &str = "default-src 'self'; script-src 'self' 'unsafe-inline'; style-src 'self' 'unsafe-inline'; img-src 'self' data: blob:; connect-src 'self'; frame-src 'self' blob:; object-src 'none'; base-uri 'none'; form-action 'self'; frame-ancestors 'self'";
    app.layer(SetResponseHeaderLayer::if_not_present(
        header::CONTENT_SECURITY_POLICY,
        HeaderValue::from_static(CSP),
    ))
    .layer(SetResponseHeaderLayer::overriding(
        header::X_CONTENT_TYPE_OPTIONS,
        HeaderValue::from_static("nosniff"),
    ))
    .layer(SetResponseHeaderLayer::overriding(
        header::X_FRAME_OPTIONS,
        HeaderValue::from_static("SAMEORIGIN"),
    ))
    .layer(SetResponseHeaderLayer::overriding(
        header::REFERRER_POLICY,
        HeaderValue::from_static("no-referrer"),
    ))
}

/// Request spans with the method and path only: query strings carry a
/// subject's age, sex and body, which do not belong in logs at any level.
/// Answers of 5xx are logged where they are made (a storage failure, an
/// internal error), not again per request: a full queue's 503s are the
/// service working as designed.
fn request_trace() -> tower_http::trace::TraceLayer<
    tower_http::classify::SharedClassifier<tower_http::classify::ServerErrorsAsFailures>,
    impl Fn(&axum::http::Request<axum::body::Body>) -> tracing::Span + Clone,
> {
    use tower_http::trace::{DefaultOnFailure, TraceLayer};
    TraceLayer::new_for_http()
        .make_span_with(|req: &axum::http::Request<axum::body::Body>| {
            tracing::debug_span!("request", method = %req.method(), path = %req.uri().path())
        })
        .on_failure(DefaultOnFailure::new().level(tracing::Level::DEBUG))
}

#[cfg(test)]
mod tests {
    use super::parse_cors_origin;

    #[test]
    fn origins_are_checked_at_start() {
        for ok in [
            "https://lab.example",
            "http://127.0.0.1:5173",
            "https://a.b.example:8443",
        ] {
            assert_eq!(parse_cors_origin(ok).unwrap().to_str().unwrap(), ok);
        }
        for bad in [
            "*",
            "null",
            "lab.example",
            "https://lab.example/",
            "https://lab.example/app",
            "ftp://x.example",
            "https://",
            "https://u@x.example",
        ] {
            assert!(parse_cors_origin(bad).is_err(), "{bad}");
        }
    }
}

/// The upload page: choose recordings, fit them, read the report (embedded
/// in the binary; plain HTML and a little script, no external assets).
async fn upload_page() -> axum::response::Html<&'static str> {
    axum::response::Html(include_str!("static/upload.html"))
}

/// An allowed origin as a browser sends it: `http` or `https`, a host and
/// an optional port, nothing else. `*` and `null` are refused (every site,
/// and sandboxed pages, could then read patient data), as is a path.
pub fn parse_cors_origin(s: &str) -> Result<axum::http::HeaderValue, String> {
    let s = s.trim();
    if s == "*" || s.eq_ignore_ascii_case("null") {
        return Err(format!(
            "'{s}' would let any page read the service; name each origin, e.g. https://lab.example"
        ));
    }
    let uri: axum::http::Uri = s
        .parse()
        .map_err(|e| format!("'{s}' is not an origin ({e}); write scheme://host[:port]"))?;
    let scheme_ok = matches!(uri.scheme_str(), Some("http") | Some("https"));
    let after_scheme = s.split_once("://").map_or("", |(_, rest)| rest);
    let bare = !after_scheme.is_empty() && !after_scheme.contains(['/', '?', '#', '@']);
    if !scheme_ok || uri.authority().is_none() || !bare {
        return Err(format!(
            "'{s}' is not an origin: write scheme://host[:port] with http or https and no path or trailing '/', e.g. https://lab.example"
        ));
    }
    axum::http::HeaderValue::from_str(s).map_err(|e| format!("'{s}': {e}"))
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

/// The only routes of a `swayfit worker` with `--metrics-addr`: `/metrics`
/// (counts only, no key: for a scraper on the cluster's network) and
/// `/healthz`. It serves no fit: the fits are the API instances'.
pub fn worker_router(store: Arc<dyn FitStore>, pool: Arc<WorkerPool>) -> Router {
    let handle = prometheus();
    Router::new()
        .route(
            "/metrics",
            get(move || {
                let (store, pool, handle) = (Arc::clone(&store), Arc::clone(&pool), handle.clone());
                async move { meta::metrics_answer(store.as_ref(), &pool, &handle).await }
            }),
        )
        .route("/healthz", get(|| async { "ok" }))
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
/// (none with `workers = 0`: an API-only front) and the retention sweep, if any.
pub async fn start(
    cfg: &ServeConfig,
) -> Result<(AppState, tokio::task::JoinHandle<()>), crate::jobs::StoreError> {
    let store = crate::jobs::open(&cfg.database_url).await?;
    start_with_store(cfg, store).await
}

/// As [`start`], on a store the caller opened (another backend, or one
/// wrapped to observe or inject failures); `cfg.database_url` is not read.
pub async fn start_with_store(
    cfg: &ServeConfig,
    store: Arc<dyn FitStore>,
) -> Result<(AppState, tokio::task::JoinHandle<()>), crate::jobs::StoreError> {
    let (pool, dispatcher) = crate::jobs::join_queue(
        Arc::clone(&store),
        WorkerSettings {
            workers: cfg.workers,
            lease_s: cfg.limits.lease_s,
            ..WorkerSettings::default()
        },
        cfg.retention,
    )
    .await?;
    let state = AppState {
        store,
        pool,
        metrics: prometheus(),
        limits: cfg.limits,
        cors_origins: cfg.cors_origins.clone(),
        access: Arc::new(LiveAccess::new(cfg.access.clone())),
        stopping: Arc::new(tokio::sync::watch::Sender::new(false)),
        storage: Arc::new(StorageHealth::default()),
    };
    Ok((state, dispatcher))
}
