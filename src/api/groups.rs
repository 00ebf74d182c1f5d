//! `POST /v1/groups`: group effects over the caller's stored fits, each
//! named with its subject (`norms::group_effects`, docs/group.md).

use super::auth::Caller;
use super::input;
use super::problem::{Problem, kind};
use super::stored::{StoredFit, load_succeeded};
use super::{AppState, blocking};
use crate::norms::{Covariate, Effect, GroupEffects, GroupTrial, MAX_GROUP_TRIALS, group_effects};
use crate::report::effects_csv;
use crate::request::PlanError;
use crate::request::{MAX_LABEL_CHARS, VisitFit};
use axum::body::Bytes;
use axum::extract::State;
use axum::http::{HeaderMap, HeaderValue, header};
use axum::response::{IntoResponse, Response};
use serde::Deserialize;
use utoipa::ToSchema;

/// One trial of the study: a stored fit and whose it is.
#[derive(Debug, Clone, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({"fit": "0191f7a2-6c1e-7d3a-9b1e-2f4c5d6e7f80", "subject": "S01"}))]
pub struct GroupTrialInput {
    /// A fit of the caller's that has succeeded; its condition (vision,
    /// surface) and the person's sex and age are what its request gave.
    pub fit: String,
    /// The subject it is of (1–200 characters): the model's random effect.
    pub subject: String,
}

/// A study over stored fits.
#[derive(Debug, Clone, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({"trials": [{"fit": "0191f7a2-6c1e-7d3a-9b1e-2f4c5d6e7f80", "subject": "S01"}],
    "effects": ["vision", "surface"], "covariates": ["age"]}))]
pub struct GroupRequest {
    /// The study's trials (1–5000), each fit at most once.
    pub trials: Vec<GroupTrialInput>,
    /// vision (closed / open), surface (foam / firm), sex (male / female).
    #[serde(default)]
    pub effects: Vec<Effect>,
    /// age (per 10 years).
    #[serde(default)]
    pub covariates: Vec<Covariate>,
}

/// `format` (json, csv), else the Accept header, else JSON.
#[derive(Debug, Default, Deserialize, utoipa::IntoParams)]
#[into_params(parameter_in = Query)]
pub struct GroupQuery {
    /// json (default) or csv (one row per quantity and effect).
    pub format: Option<String>,
}

fn wants_csv(format: Option<&str>, headers: &HeaderMap) -> Result<bool, Problem> {
    match format.map(str::to_ascii_lowercase).as_deref() {
        Some("json") => Ok(false),
        Some("csv") => Ok(true),
        Some(f) => Err(Problem::of(
            kind::INVALID_QUERY,
            format!("format '{f}': expected json or csv"),
        )
        .with_field("format")),
        None => Ok(headers
            .get(header::ACCEPT)
            .and_then(|v| v.to_str().ok())
            .is_some_and(|a| a.contains("text/csv"))),
    }
}

/// The request checked before any fit is read.
fn check(req: &GroupRequest) -> Result<(), Problem> {
    let invalid = |field: String, detail: String| {
        Problem::of(kind::INVALID_REQUEST, detail).with_field(field)
    };
    if req.trials.is_empty() || req.trials.len() > MAX_GROUP_TRIALS {
        return Err(invalid(
            "trials".into(),
            format!(
                "trials: {}; a study names 1–{MAX_GROUP_TRIALS} fits",
                req.trials.len()
            ),
        )
        .with_limit("max_group_trials"));
    }
    if req.effects.is_empty() && req.covariates.is_empty() {
        return Err(invalid(
            "effects".into(),
            "no effect asked for: give effects (vision, surface, sex) or covariates (age)".into(),
        ));
    }
    let mut seen = std::collections::HashSet::new();
    for (i, t) in req.trials.iter().enumerate() {
        let n = t.subject.chars().count();
        if n == 0 || n > MAX_LABEL_CHARS {
            return Err(invalid(
                format!("trials[{i}].subject"),
                format!("trials[{i}].subject: {n} characters; give 1–{MAX_LABEL_CHARS}"),
            ));
        }
        if !seen.insert(t.fit.as_str()) {
            return Err(invalid(
                format!("trials[{i}].fit"),
                format!(
                    "trials[{i}].fit: fit '{}' is named twice; name each fit once",
                    t.fit
                ),
            ));
        }
    }
    Ok(())
}

/// The stored fits, each the caller's and succeeded.
async fn load(
    state: &AppState,
    caller: &Caller,
    req: &GroupRequest,
) -> Result<Vec<StoredFit>, Problem> {
    let named = req
        .trials
        .iter()
        .enumerate()
        .map(|(i, t)| (format!("trials[{i}].fit"), t.fit.clone()))
        .collect();
    load_succeeded(state, caller, named, "enter a study", false).await
}

fn study(fits: &[StoredFit], ids: &GroupRequest) -> Vec<GroupTrial> {
    fits.iter()
        .zip(&ids.trials)
        .flat_map(|(f, t)| {
            let (person, subject) = (f.summary.person.as_ref(), &t.subject);
            VisitFit {
                name: &t.fit,
                person,
                report: &f.result.report,
                planar: f.summary.recording.as_ref().and_then(|r| r.planar.as_ref()),
            }
            .estimates()
            .into_iter()
            .map(move |trial| GroupTrial {
                subject: subject.clone(),
                sex: person.and_then(|p| p.sex),
                age: person.and_then(|p| p.age),
                trial,
            })
        })
        .collect()
}

/// Group effects over stored fits.
#[utoipa::path(
    post, path = "/v1/groups", tag = "fits",
    params(GroupQuery),
    request_body(content = GroupRequest, content_type = "application/json"),
    responses(
        (status = 200, description = "Per quantity: the effects as ratios with 95 % intervals, the between-subject, condition and repeat SDs and the counts used; with `format=csv` one row per quantity and effect",
            content((GroupEffects = "application/json"), (String = "text/csv"))),
        (status = 400, description = "Malformed JSON or an unknown format", body = Problem, content_type = "application/problem+json"),
        (status = 404, description = "A fit id that is not one of the caller's (`field` names it)", body = Problem, content_type = "application/problem+json"),
        (status = 409, description = "A fit that has not succeeded", body = Problem, content_type = "application/problem+json"),
        (status = 415, description = "Not JSON", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "No trials or more than 5000, a fit named twice, no effect, a subject name too long; or a study whose effects cannot be estimated (one level only, fewer than 3 subjects)", body = Problem, content_type = "application/problem+json"),
    )
)]
pub async fn post_group(
    State(state): State<AppState>,
    caller: Caller,
    headers: HeaderMap,
    input::ProblemQuery(q): input::ProblemQuery<GroupQuery>,
    body: Bytes,
) -> Result<Response, Problem> {
    let csv = wants_csv(q.format.as_deref(), &headers)?;
    input::json_only(&headers, "study")?;
    let req: GroupRequest = input::json(&body, "the request body")?;
    check(&req)?;
    let fits = load(&state, &caller, &req).await?;
    blocking(move || {
        let effects = group_effects(&study(&fits, &req), &req.effects, &req.covariates)
            .map_err(|e| Problem::from(PlanError::from(e)).with_field("trials"))?;
        if !csv {
            return Ok(axum::Json(effects).into_response());
        }
        let text = effects_csv(&effects).map_err(|e| Problem::internal(e.to_string()))?;
        let mut r = text.into_response();
        r.headers_mut().insert(
            header::CONTENT_TYPE,
            HeaderValue::from_static("text/csv; charset=utf-8"),
        );
        Ok(r)
    })
    .await
}
