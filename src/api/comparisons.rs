//! `POST /v1/comparisons`: two visits of one person, each a set of the
//! caller's stored fits, compared per condition and parameter against the
//! minimal detectable change (`request::compare_fits`, docs/compare.md).

use super::auth::Caller;
use super::input;
use super::problem::{Problem, kind};
use super::stored::{StoredFit, load_succeeded};
use super::{AppState, blocking};
use crate::norms::{MAX_VISIT_TRIALS, VisitComparison};
use crate::report::{comparison_csv, render_comparison};
use crate::request::{MAX_LABEL_CHARS, VisitFit, compare_fits};
use axum::body::Bytes;
use axum::extract::State;
use axum::http::{HeaderMap, HeaderValue, header};
use axum::response::{IntoResponse, Response};
use serde::Deserialize;
use utoipa::ToSchema;

/// Two visits as lists of fit ids; each ratio is second / first.
#[derive(Debug, Clone, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({
    "first": ["0191f7a2-6c1e-7d3a-9b1e-2f4c5d6e7f80"],
    "second": ["0191f7a2-6c1e-7d3a-9b1e-2f4c5d6e7f81"],
    "first_label": "2026-03 visit", "second_label": "2026-09 visit"}))]
pub struct ComparisonRequest {
    /// The first visit's fits (1–1000), each one of the caller's that has
    /// succeeded. A fit's condition is the vision and surface it was
    /// given; a joint fit of several trials counts as its trials.
    pub first: Vec<String>,
    /// The second visit's fits (1–1000), none of them in `first`.
    pub second: Vec<String>,
    /// The names the visits go by (default "first" and "second"; at most
    /// 200 characters).
    #[serde(default)]
    pub first_label: Option<String>,
    #[serde(default)]
    pub second_label: Option<String>,
}

/// How the comparison is answered.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Answer {
    Json,
    Csv,
    Html,
}

/// `format` (json, csv, html), else the Accept header, else JSON.
#[derive(Debug, Default, Deserialize, utoipa::IntoParams)]
#[into_params(parameter_in = Query)]
pub struct ComparisonQuery {
    /// json (default), csv (one row per condition and quantity) or html
    /// (the printable page); or ask by `Accept`.
    pub format: Option<String>,
}

fn answer(format: Option<&str>, headers: &HeaderMap) -> Result<Answer, Problem> {
    match format.map(str::to_ascii_lowercase).as_deref() {
        Some("json") => Ok(Answer::Json),
        Some("csv") => Ok(Answer::Csv),
        Some("html") => Ok(Answer::Html),
        Some(f) => Err(Problem::of(
            kind::INVALID_QUERY,
            format!("format '{f}': expected json, csv or html"),
        )
        .with_field("format")),
        None => {
            let accept = headers
                .get(header::ACCEPT)
                .and_then(|v| v.to_str().ok())
                .unwrap_or("");
            Ok(if accept.contains("text/csv") {
                Answer::Csv
            } else if accept.contains("text/html") {
                Answer::Html
            } else {
                Answer::Json
            })
        }
    }
}

/// The request's lists and labels checked before any fit is read.
fn check(req: &ComparisonRequest) -> Result<(), Problem> {
    let invalid =
        |field: &str, detail: String| Problem::of(kind::INVALID_REQUEST, detail).with_field(field);
    for (field, ids) in [("first", &req.first), ("second", &req.second)] {
        if ids.is_empty() || ids.len() > MAX_VISIT_TRIALS {
            return Err(invalid(
                field,
                format!(
                    "{field}: {} fit ids; a visit holds 1–{MAX_VISIT_TRIALS}",
                    ids.len()
                ),
            )
            .with_limit("max_visit_trials"));
        }
        for (i, a) in ids.iter().enumerate() {
            if ids[..i].contains(a) {
                return Err(invalid(
                    &format!("{field}[{i}]"),
                    format!("{field}[{i}]: fit '{a}' is given twice; give each fit once"),
                ));
            }
        }
    }
    if let Some((i, id)) = req
        .second
        .iter()
        .enumerate()
        .find(|(_, id)| req.first.contains(id))
    {
        return Err(invalid(
            &format!("second[{i}]"),
            format!(
                "second[{i}]: fit '{id}' is in both visits; a visit's trial compared with itself says nothing"
            ),
        ));
    }
    for (field, label) in [
        ("first_label", &req.first_label),
        ("second_label", &req.second_label),
    ] {
        if let Some(l) = label
            && l.chars().count() > MAX_LABEL_CHARS
        {
            return Err(invalid(
                field,
                format!(
                    "{field}: {} characters; at most {MAX_LABEL_CHARS}",
                    l.chars().count()
                ),
            ));
        }
    }
    Ok(())
}

/// The visit's fits, each the caller's and succeeded.
async fn load(
    state: &AppState,
    caller: &Caller,
    field: &str,
    ids: &[String],
) -> Result<Vec<StoredFit>, Problem> {
    let named = ids
        .iter()
        .enumerate()
        .map(|(i, id)| (format!("{field}[{i}]"), id.clone()))
        .collect();
    load_succeeded(state, caller, named, "are compared", false).await
}

fn visit_fits(fits: &[StoredFit]) -> Vec<VisitFit<'_>> {
    fits.iter()
        .map(|f| VisitFit {
            name: &f.id,
            person: f.summary.person.as_ref(),
            report: &f.result.report,
            planar: f.summary.recording.as_ref().and_then(|r| r.planar.as_ref()),
        })
        .collect()
}

/// Compare two visits of one person.
#[utoipa::path(
    post, path = "/v1/comparisons", tag = "fits",
    params(ComparisonQuery),
    request_body(content = ComparisonRequest, content_type = "application/json"),
    responses(
        (status = 200, description = "Per condition in both visits and per quantity: the change (second / first) with its 95 % interval and whether it exceeds the minimal detectable change; with `format=csv` one row per change, with `format=html` the printable page",
            content((VisitComparison = "application/json"), (String = "text/csv"), (String = "text/html"))),
        (status = 400, description = "Malformed JSON or an unknown format", body = Problem, content_type = "application/problem+json"),
        (status = 404, description = "A fit id that is not one of the caller's (`field` names it)", body = Problem, content_type = "application/problem+json"),
        (status = 409, description = "A fit that has not succeeded", body = Problem, content_type = "application/problem+json"),
        (status = 415, description = "Not JSON", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "An empty visit, more than 1000 fits in one, a fit given twice or in both visits, a label too long", body = Problem, content_type = "application/problem+json"),
    )
)]
pub async fn post_comparison(
    State(state): State<AppState>,
    caller: Caller,
    headers: HeaderMap,
    input::ProblemQuery(q): input::ProblemQuery<ComparisonQuery>,
    body: Bytes,
) -> Result<Response, Problem> {
    let answer = answer(q.format.as_deref(), &headers)?;
    input::json_only(&headers, "comparison")?;
    let req: ComparisonRequest = input::json(&body, "the request body")?;
    check(&req)?;
    let first = load(&state, &caller, "first", &req.first).await?;
    let second = load(&state, &caller, "second", &req.second).await?;
    blocking(move || {
        let labels = (
            req.first_label.as_deref().unwrap_or("first"),
            req.second_label.as_deref().unwrap_or("second"),
        );
        let c = compare_fits(
            (labels.0, &visit_fits(&first)),
            (labels.1, &visit_fits(&second)),
        );
        respond(&c, answer)
    })
    .await
}

fn respond(c: &VisitComparison, answer: Answer) -> Result<Response, Problem> {
    let typed = |media: &'static str, body: String| {
        let mut r = body.into_response();
        r.headers_mut()
            .insert(header::CONTENT_TYPE, HeaderValue::from_static(media));
        r
    };
    Ok(match answer {
        Answer::Json => axum::Json(c).into_response(),
        Answer::Csv => typed(
            "text/csv; charset=utf-8",
            comparison_csv(c).map_err(|e| Problem::internal(e.to_string()))?,
        ),
        Answer::Html => typed(
            "text/html; charset=utf-8",
            render_comparison(c, None).map_err(|e| Problem::internal(e.to_string()))?,
        ),
    })
}
