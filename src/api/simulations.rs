//! `POST /v1/simulations`: simulate given parameters.

use super::AppState;
use super::blocking;
use super::dto::{SimulationRequest, SimulationResponse};
use super::input;
use super::problem::Problem;
use super::problem::kind;
use crate::measures::{MIN_SEGMENT_S, Protocol, compute_measures};
use crate::model::{SimConfig, simulate};
use crate::request::error::refusal;
use axum::Json;
use axum::body::Bytes;
use axum::extract::State;
use axum::http::{HeaderMap, header};
use axum::response::{IntoResponse, Response};

/// Simulate the model.
#[utoipa::path(
    post, path = "/v1/simulations", tag = "simulations",
    request_body(content = SimulationRequest, content_type = "application/json"),
    responses(
        (status = 200, description = "The trace: `Accept: text/csv` gives `time_s,cop_ap_mm,com_ap_mm`; otherwise JSON with the trace and its full-record measures",
            content((SimulationResponse = "application/json"), (String = "text/csv"))),
        (status = 400, description = "Malformed JSON", body = Problem, content_type = "application/problem+json"),
        (status = 413, description = "JSON body over 1 MB (max_json_body_bytes)", body = Problem, content_type = "application/problem+json"),
        (status = 415, description = "Not JSON", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "Invalid parameters or duration", body = Problem, content_type = "application/problem+json"),
    )
)]
pub async fn post_simulation(
    State(state): State<AppState>,
    headers: HeaderMap,
    body: Bytes,
) -> Result<Response, Problem> {
    let max_duration_s = state.limits.fit.max_duration_s;
    match input::body_kind(&headers, "application/json")? {
        input::BodyKind::Json => {}
        _ => {
            return Err(Problem::of(
                kind::UNSUPPORTED_MEDIA_TYPE,
                "send the simulation request as application/json",
            ));
        }
    }
    let req: SimulationRequest = input::json(&body, "the request body")?;
    let duration_s = req.duration_s.unwrap_or(60.0);
    if !(duration_s.is_finite() && duration_s <= max_duration_s) {
        return Err(Problem::of(
            refusal::INVALID_PARAMETERS,
            format!("duration_s {duration_s} s is over the {max_duration_s} s limit"),
        )
        .with_field("duration_s"));
    }
    let params = req.params.resolve();
    let body_params = req.body.unwrap_or_default();
    let seed = req.seed.unwrap_or(1);
    if seed > crate::model::MAX_SEED {
        return Err(Problem::of(
            refusal::INVALID_PARAMETERS,
            format!(
                "seed {seed} is outside 0–{} (the integers every JSON client carries exactly)",
                crate::model::MAX_SEED
            ),
        )
        .with_field("seed"));
    }
    let csv = headers
        .get(header::ACCEPT)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|a| a.contains("text/csv"));
    blocking(move || -> Result<Response, Problem> {
        let cfg = SimConfig {
            duration_s,
            seed,
            ..SimConfig::default()
        };
        let sim = simulate(&params, &body_params, &cfg)?;
        if csv {
            let mut out = Vec::with_capacity(sim.cop_ap_mm.len() * 32);
            sim.write_csv(&mut out)
                .map_err(|e| Problem::internal(e.to_string()))?;
            return Ok(([(header::CONTENT_TYPE, "text/csv; charset=utf-8")], out).into_response());
        }
        let measures = if !sim.fell() && sim.duration_s() >= MIN_SEGMENT_S {
            compute_measures(&sim.cop_ap_mm, sim.rate_hz, &Protocol::full_record())
                .ok()
                .map(|r| r.measures)
                .filter(|m| m.all_finite())
        } else {
            None
        };
        Ok(Json(SimulationResponse {
            rate_hz: sim.rate_hz,
            seed,
            fell_at_s: sim.fell_at_s,
            params,
            cop_ap_mm: sim.cop_ap_mm,
            com_ap_mm: sim.com_ap_mm,
            measures,
        })
        .into_response())
    })
    .await
}
