//! `POST /v1/sessions`: a person's page over the caller's stored fits of
//! that person (`report::render_person`, docs/norms.md "A person's page").
//! A stored fit carries the person's age, sex, body and the trial's
//! condition but no subject id, so the request names the subject and
//! which fits are theirs, as a study names them for `POST /v1/groups`.

use super::auth::Caller;
use super::input;
use super::problem::{Problem, kind};
use super::stored::{StoredFit, load_succeeded};
use super::{AppState, blocking};
use crate::norms::{MAX_SESSION_FITS, NormsTable, PersonSession, SubjectRow};
use crate::report::{PersonPage, PersonTrial, person_session_of, render_person};
use crate::request::MAX_LABEL_CHARS;
use axum::body::Bytes;
use axum::extract::State;
use axum::http::{HeaderMap, HeaderValue, header};
use axum::response::{IntoResponse, Response};
use serde::Deserialize;
use utoipa::ToSchema;

/// One person's fits.
#[derive(Debug, Clone, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({
    "subject": "S01",
    "fits": ["0191f7a2-6c1e-7d3a-9b1e-2f4c5d6e7f80", "0191f7a2-6c1e-7d3a-9b1e-2f4c5d6e7f81"],
    "label": "2026-03 visit"}))]
pub struct SessionRequest {
    /// Who the fits are of (1–200 characters): the page's title.
    pub subject: String,
    /// The person's fits (1–100), each one of the caller's that has
    /// succeeded, each given once. A fit's condition is the vision and
    /// surface it was given; age and sex place the person among others.
    pub fits: Vec<String>,
    /// A line under the title (at most 200 characters).
    #[serde(default)]
    pub label: Option<String>,
}

/// `format` (html, json), else the Accept header, else the page.
#[derive(Debug, Default, Deserialize, utoipa::IntoParams)]
#[into_params(parameter_in = Query)]
pub struct SessionQuery {
    /// html (default: the printable page) or json (what the page says);
    /// or ask by `Accept`.
    pub format: Option<String>,
}

fn wants_json(format: Option<&str>, headers: &HeaderMap) -> Result<bool, Problem> {
    match format.map(str::to_ascii_lowercase).as_deref() {
        Some("json") => Ok(true),
        Some("html") => Ok(false),
        Some(f) => Err(Problem::of(
            kind::INVALID_QUERY,
            format!("format '{f}': expected html or json"),
        )
        .with_field("format")),
        None => Ok(headers
            .get(header::ACCEPT)
            .and_then(|v| v.to_str().ok())
            .is_some_and(|a| a.contains("application/json") && !a.contains("text/html"))),
    }
}

/// The request's subject, fits and label checked before any fit is read.
fn check(req: &SessionRequest) -> Result<(), Problem> {
    let invalid =
        |field: &str, detail: String| Problem::of(kind::INVALID_REQUEST, detail).with_field(field);
    let subject = req.subject.trim().chars().count();
    if subject == 0 || subject > MAX_LABEL_CHARS {
        return Err(invalid(
            "subject",
            format!("subject: {subject} characters; name the person in 1–{MAX_LABEL_CHARS}"),
        ));
    }
    if req.fits.is_empty() || req.fits.len() > MAX_SESSION_FITS {
        return Err(invalid(
            "fits",
            format!(
                "fits: {} fit ids; a person's page holds 1–{MAX_SESSION_FITS}",
                req.fits.len()
            ),
        )
        .with_limit("max_session_fits"));
    }
    for (i, a) in req.fits.iter().enumerate() {
        if req.fits[..i].contains(a) {
            return Err(invalid(
                &format!("fits[{i}]"),
                format!("fits[{i}]: fit '{a}' is given twice; give each fit once"),
            ));
        }
    }
    if let Some(l) = &req.label
        && l.chars().count() > MAX_LABEL_CHARS
    {
        return Err(invalid(
            "label",
            format!(
                "label: {} characters; at most {MAX_LABEL_CHARS}",
                l.chars().count()
            ),
        ));
    }
    Ok(())
}

/// A stored fit as a row of a subjects table: the person's fields and the
/// trial's condition as the fit was given them.
fn row_of(subject: &str, f: &StoredFit) -> SubjectRow {
    let person = f.summary.person.unwrap_or_default();
    SubjectRow {
        file: f.id.clone(),
        subject: Some(subject.to_string()),
        age: person.age,
        sex: person.sex,
        height_m: f.summary.subject.map(|s| s.height_m),
        mass_kg: f.summary.subject.map(|s| s.mass_kg),
        vision: person.vision,
        surface: person.surface,
        trial: None,
    }
}

/// A person's page over stored fits.
#[utoipa::path(
    post, path = "/v1/sessions", tag = "fits",
    params(SessionQuery),
    request_body(content = SessionRequest, content_type = "application/json"),
    responses(
        (status = 200, description = "The person's printable page (the conditions side by side with percentiles, the Romberg and foam / firm quotients against the repeat spread and the reference's quotients, a section per condition with its trials linked to their reports and its figures); with `format=json` what the page says",
            content((String = "text/html"), (PersonSession = "application/json"))),
        (status = 400, description = "Malformed JSON or an unknown format", body = Problem, content_type = "application/problem+json"),
        (status = 404, description = "A fit id that is not one of the caller's (`field` names it)", body = Problem, content_type = "application/problem+json"),
        (status = 409, description = "A fit that has not succeeded", body = Problem, content_type = "application/problem+json"),
        (status = 415, description = "Not JSON", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "No subject or one too long, no fits or more than 100, a fit given twice, a label too long", body = Problem, content_type = "application/problem+json"),
    )
)]
pub async fn post_session(
    State(state): State<AppState>,
    caller: Caller,
    headers: HeaderMap,
    input::ProblemQuery(q): input::ProblemQuery<SessionQuery>,
    body: Bytes,
) -> Result<Response, Problem> {
    let json = wants_json(q.format.as_deref(), &headers)?;
    input::json_only(&headers, "session")?;
    let req: SessionRequest = input::json(&body, "the request body")?;
    check(&req)?;
    let named = req
        .fits
        .iter()
        .enumerate()
        .map(|(i, id)| (format!("fits[{i}]"), id.clone()))
        .collect();
    let fits = load_succeeded(&state, &caller, named, "are on a page", !json).await?;
    blocking(move || {
        let subject = req.subject.trim();
        let rows: Vec<SubjectRow> = fits.iter().map(|f| row_of(subject, f)).collect();
        let hrefs: Vec<String> = fits
            .iter()
            .map(|f| format!("/v1/fits/{}/report", f.id))
            .collect();
        let trials: Vec<PersonTrial<'_>> = fits
            .iter()
            .zip(&rows)
            .zip(&hrefs)
            .map(|((f, row), href)| PersonTrial {
                name: &f.id,
                report_href: Some(href),
                row,
                result: &f.result,
                recorded: &f.trials,
                planar: f.summary.recording.as_ref().and_then(|r| r.planar.as_ref()),
            })
            .collect();
        let page = PersonPage {
            subject,
            label: req.label.as_deref(),
            trials: &trials,
        };
        let table = NormsTable::bundled();
        if json {
            return Ok(axum::Json(person_session_of(&page, table)).into_response());
        }
        let html = render_person(&page, table).map_err(|e| Problem::internal(e.to_string()))?;
        let mut r = html.into_response();
        r.headers_mut().insert(
            header::CONTENT_TYPE,
            HeaderValue::from_static("text/html; charset=utf-8"),
        );
        Ok(r)
    })
    .await
}
