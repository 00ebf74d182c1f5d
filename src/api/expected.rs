//! `POST /v1/expected` and `POST /v1/sensitivity`: the model's expected
//! measures and their elasticities, from the spectrum without simulation
//! (spec §12).

use super::dto::{ExpectedRequest, ExpectedResponse, SensitivityRequest};
use super::input;
use super::problem::Problem;
use super::{AppState, Limits, blocking};
use crate::measures::{MeasureName, Protocol};
use crate::model::{Body, ControlParams, PAPER_DURATION_S};
use crate::request::error::refusal;
use crate::spectral::{Sensitivity, expected_measures, sensitivity_at};
use axum::Json;
use axum::body::Bytes;
use axum::extract::State;
use axum::http::HeaderMap;

/// The point of an expected-measures request, with its record length checked.
struct Point {
    params: ControlParams,
    body: Body,
    protocol: Protocol,
    duration_s: f64,
}

fn point(
    params: ControlParams,
    body: Option<Body>,
    protocol: Option<&super::dto::ProtocolInput>,
    duration_s: Option<f64>,
    limits: &Limits,
) -> Result<Point, Problem> {
    let duration_s = duration_s.unwrap_or(PAPER_DURATION_S);
    if !(duration_s.is_finite() && duration_s > 0.0 && duration_s <= limits.fit.max_duration_s) {
        return Err(Problem::of(
            refusal::INVALID_PARAMETERS,
            format!(
                "duration_s {duration_s} s must be positive and at most {} s",
                limits.fit.max_duration_s
            ),
        )
        .with_field("duration_s"));
    }
    Ok(Point {
        params,
        body: body.unwrap_or_default(),
        protocol: protocol.map_or_else(Protocol::full_record, |p| p.resolve()),
        duration_s,
    })
}

/// A request naming a point: parameters, body, protocol, record length.
trait PointRequest: serde::de::DeserializeOwned {
    fn point(self, limits: &Limits) -> Result<Point, Problem>;
}

impl PointRequest for ExpectedRequest {
    fn point(self, limits: &Limits) -> Result<Point, Problem> {
        point(
            self.params.resolve(),
            self.body,
            self.protocol.as_ref(),
            self.duration_s,
            limits,
        )
    }
}

impl PointRequest for SensitivityRequest {
    fn point(self, limits: &Limits) -> Result<Point, Problem> {
        point(
            self.params.resolve(),
            self.body,
            self.protocol.as_ref(),
            self.duration_s,
            limits,
        )
    }
}

/// The JSON body as `R`, and the point it names (checked).
fn read_point<R: PointRequest + Clone>(
    headers: &HeaderMap,
    body: &[u8],
    what: &str,
    limits: &Limits,
) -> Result<(R, Point), Problem> {
    input::json_only(headers, what)?;
    let req: R = input::json(body, "the request body")?;
    let pt = req.clone().point(limits)?;
    Ok((req, pt))
}

/// Expected measures of a parameter set.
#[utoipa::path(
    post, path = "/v1/expected", tag = "model",
    request_body(content = ExpectedRequest, content_type = "application/json"),
    responses(
        (status = 200, description = "The 15 expected measures for this record length and protocol", body = ExpectedResponse),
        (status = 400, description = "Malformed JSON", body = Problem, content_type = "application/problem+json"),
        (status = 413, description = "JSON body over 1 MB (max_json_body_bytes)", body = Problem, content_type = "application/problem+json"),
        (status = 415, description = "Not JSON", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "Invalid or unstable parameters, record too short for the protocol", body = Problem, content_type = "application/problem+json"),
    )
)]
pub async fn post_expected(
    State(state): State<AppState>,
    headers: HeaderMap,
    body: Bytes,
) -> Result<Json<ExpectedResponse>, Problem> {
    let (_, pt): (ExpectedRequest, _) =
        read_point(&headers, &body, "expected-measures", &state.limits)?;
    blocking(move || {
        let r = expected_measures(&pt.params, &pt.body, &pt.protocol, pt.duration_s)?;
        Ok(Json(ExpectedResponse {
            protocol: r.protocol.name,
            segments: r.segments,
            duration_s: pt.duration_s,
            params: pt.params,
            measures: r.measures,
            approximate: MeasureName::ALL
                .into_iter()
                .filter(|m| !m.expectation_is_exact())
                .collect(),
        }))
    })
    .await
}

/// Elasticities of the expected measures at a parameter set.
#[utoipa::path(
    post, path = "/v1/sensitivity", tag = "model",
    request_body(content = SensitivityRequest, content_type = "application/json"),
    responses(
        (status = 200, description = "d ln(measure)/d ln(parameter) for every measure and parameter", body = Sensitivity),
        (status = 400, description = "Malformed JSON", body = Problem, content_type = "application/problem+json"),
        (status = 413, description = "JSON body over 1 MB (max_json_body_bytes)", body = Problem, content_type = "application/problem+json"),
        (status = 415, description = "Not JSON", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "Invalid or unstable parameters, record too short for the protocol", body = Problem, content_type = "application/problem+json"),
    )
)]
pub async fn post_sensitivity(
    State(state): State<AppState>,
    headers: HeaderMap,
    body: Bytes,
) -> Result<Json<Sensitivity>, Problem> {
    let (req, pt): (SensitivityRequest, _) =
        read_point(&headers, &body, "sensitivity", &state.limits)?;
    let parameters = req.parameters;
    blocking(move || {
        Ok(Json(sensitivity_at(
            &pt.params,
            &pt.body,
            &pt.protocol,
            pt.duration_s,
            parameters.as_deref(),
        )?))
    })
    .await
}
