//! Presets, health, readiness and metrics.

use super::AppState;
use super::dto::{Health, Presets};
use super::problem::{Problem, kind};
use crate::jobs::FitStatus;
use crate::model::{Body, ParamName, Preset};
use axum::Json;
use axum::extract::State;
use axum::http::{StatusCode, header};
use axum::response::{IntoResponse, Response};

/// Presets and the default body.
#[utoipa::path(get, path = "/v1/presets", tag = "model",
    responses((status = 200, description = "center-normal and elderly parameters, the default body, and units", body = Presets)))]
pub async fn presets() -> Json<Presets> {
    Json(Presets {
        presets: [Preset::CenterNormal, Preset::Elderly]
            .iter()
            .map(|p| (p.as_str().to_string(), p.params()))
            .collect(),
        body: Body::default(),
        units: ParamName::ALL
            .iter()
            .map(|p| (*p, p.unit().to_string()))
            .collect(),
    })
}

/// Liveness: the process answers.
#[utoipa::path(get, path = "/healthz", tag = "operations",
    responses((status = 200, description = "The process is alive", body = Health)))]
pub async fn healthz() -> Json<Health> {
    Json(Health {
        status: "ok".into(),
    })
}

/// How long readiness waits for the store: a probe that hangs (a
/// PostgreSQL that went away) is an answer too.
const READY_PROBE: std::time::Duration = std::time::Duration::from_secs(2);

/// Readiness: the store answers, and has room if it last said it had none.
#[utoipa::path(get, path = "/readyz", tag = "operations",
    responses(
        (status = 200, description = "Ready: the store answers (and takes a write, if it was full)", body = Health),
        (status = 503, description = "The store does not answer within 2 s, or it said it was full and a probe write still fails", body = Problem, content_type = "application/problem+json"),
    ))]
pub async fn readyz(State(state): State<AppState>) -> Result<Json<Health>, Problem> {
    let unanswered = || {
        Problem::of(
            kind::STORAGE_UNAVAILABLE,
            format!(
                "the fit store did not answer within {} s; retry in a few seconds",
                READY_PROBE.as_secs()
            ),
        )
        .retry(5)
    };
    match tokio::time::timeout(READY_PROBE, state.store.ping()).await {
        Ok(Ok(())) => {}
        Ok(Err(e)) => return Err(state.storage_failed(e)),
        Err(_) => return Err(unanswered()),
    }
    if state.storage.full() {
        let written = tokio::time::timeout(READY_PROBE, state.store.probe_write())
            .await
            .map_err(|_| unanswered())?;
        match written {
            Ok(()) => state.storage.mark_room(),
            Err(e) => {
                let e = state.storage_failed(e);
                // Not ready (503), for the reason a write would give (507).
                return Err(Problem {
                    status: StatusCode::SERVICE_UNAVAILABLE.as_u16(),
                    detail: format!("{} (a probe write failed just now)", e.detail),
                    ..e
                });
            }
        }
    }
    Ok(Json(Health {
        status: "ready".into(),
    }))
}

/// Prometheus metrics.
#[utoipa::path(get, path = "/metrics", tag = "operations",
    responses(
        (status = 200, description = "Prometheus text: swayfit_queue_depth, swayfit_fits_running, swayfit_fits{status}, swayfit_fitting_threads_busy, swayfit_fits_finished_total{outcome}, swayfit_fit_duration_seconds histogram", content_type = "text/plain", body = String),
        (status = 403, description = "With API keys: only the operator's labels (--metrics-lab) read the counts of every lab", body = Problem, content_type = "application/problem+json"),
    ))]
pub async fn metrics(State(state): State<AppState>) -> Response {
    metrics_answer(state.store.as_ref(), &state.pool, &state.metrics).await
}

/// The Prometheus text of `store`'s counts and `pool`'s threads (also a
/// `swayfit worker`'s `/metrics`).
pub(crate) async fn metrics_answer(
    store: &dyn crate::jobs::FitStore,
    pool: &crate::jobs::WorkerPool,
    handle: &metrics_exporter_prometheus::PrometheusHandle,
) -> Response {
    if let Ok(counts) = store.counts().await {
        for s in FitStatus::ALL {
            let n = counts.get(&s).copied().unwrap_or(0) as f64;
            metrics::gauge!("swayfit_fits", "status" => s.as_str()).set(n);
        }
        metrics::gauge!("swayfit_queue_depth")
            .set(counts.get(&FitStatus::Queued).copied().unwrap_or(0) as f64);
        metrics::gauge!("swayfit_fits_running")
            .set(counts.get(&FitStatus::Running).copied().unwrap_or(0) as f64);
    }
    metrics::gauge!("swayfit_fitting_threads_busy").set(pool.busy_threads() as f64);
    metrics::gauge!("swayfit_fitting_threads_max").set(pool.workers() as f64);
    (
        [(
            header::CONTENT_TYPE,
            "text/plain; version=0.0.4; charset=utf-8",
        )],
        handle.render(),
    )
        .into_response()
}
