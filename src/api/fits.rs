//! `/v1/fits`: queue, read, list, cancel, delete and follow fits.

use super::auth::Caller;
use super::dto::{
    FitList, FitRequest, FitResource, ListQuery, RecordingOptions, RecordingUpload, TableFile,
};
use super::input::ProblemQuery;
use super::problem::Problem;
use super::problem::kind;
use super::submission::{FitSubmission, IdempotencyKey};
use super::{AppState, blocking};
use crate::jobs::{
    DeleteOutcome, FitRecord, FitStatus, InsertOutcome, NewFit, QueueBounds, QueueScope,
};
use crate::report::TableFormat;
use crate::request::FitSummary;
use axum::Json;
use axum::extract::{Path, State};
use axum::http::{HeaderValue, StatusCode, header};
use axum::response::sse::{Event, KeepAlive, Sse};
use axum::response::{IntoResponse, Response};
use futures_util::stream::{self, Stream};
use std::convert::Infallible;
use std::time::Duration;

/// The `{id}` of a fit's path; a path that cannot be read is a problem too.
pub struct FitId(pub String);

impl<S: Send + Sync> axum::extract::FromRequestParts<S> for FitId {
    type Rejection = Problem;

    async fn from_request_parts(
        parts: &mut axum::http::request::Parts,
        state: &S,
    ) -> Result<Self, Problem> {
        Path::<String>::from_request_parts(parts, state)
            .await
            .map(|Path(id)| FitId(id))
            .map_err(|e| {
                Problem::of(
                    kind::INVALID_PATH,
                    format!("the fit id in the path cannot be read: {}", e.body_text()),
                )
            })
    }
}

/// A stored fit as the API shows it.
pub fn resource(r: &FitRecord, with_result: bool) -> FitResource {
    FitResource {
        id: r.id.clone(),
        status: r.status,
        created_at: r.created_at.clone(),
        started_at: r.started_at.clone(),
        finished_at: r.finished_at.clone(),
        progress: r.progress,
        request: r.summary.clone(),
        result: if with_result { r.result.clone() } else { None },
        error: r.error.as_ref().map(Problem::fit_failed),
    }
}

fn location(id: &str) -> HeaderValue {
    HeaderValue::from_str(&format!("/v1/fits/{id}"))
        .unwrap_or_else(|_| HeaderValue::from_static("/v1/fits"))
}

/// Queue a fit.
#[utoipa::path(
    post, path = "/v1/fits", tag = "fits",
    params(RecordingOptions,
        ("filename" = Option<String>, Query, description = "A text/csv upload's file name, shown in the report and the table (else its Content-Disposition filename, else `recording`; a name over the limit is refused, naming it)."),
        ("Content-Disposition" = Option<String>, Header, description = "A text/csv upload's file name as `attachment; filename=\"S01.txt\"` (or `filename*=UTF-8''…`)."),
        ("Idempotency-Key" = Option<String>, Header, description = "Same key and same body give the same fit; same key and another body is 422.")),
    request_body(description = "Reported measures as JSON, or a recording as text/csv (fit options as query parameters) or multipart/form-data (parts `recording`, repeatable, and `options` JSON with a `recording` object of reading options and the fit options).",
        content((FitRequest = "application/json"), (String = "text/csv"), (RecordingUpload = "multipart/form-data"))),
    responses(
        (status = 202, description = "Accepted and queued; poll the Location", body = FitResource,
            headers(("Location" = String, description = "The fit's URL"), ("Retry-After" = u64, description = "Seconds until a first poll is useful"))),
        (status = 200, description = "Idempotent replay: the fit this key created", body = FitResource),
        (status = 400, description = "Malformed body or query", body = Problem, content_type = "application/problem+json"),
        (status = 413, description = "Over a limit: body (50 MB upload, 1 MB JSON), lines of a recording, trials, options part", body = Problem, content_type = "application/problem+json"),
        (status = 415, description = "Unsupported or missing Content-Type", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "Well-formed but unusable: unknown measure, too short, wrong units, unstable start, key reused…", body = Problem, content_type = "application/problem+json"),
        (status = 503, description = "Queue full (the service's, or the lab's share); retry after the Retry-After seconds", body = Problem, content_type = "application/problem+json"),
        (status = 507, description = "The store is out of space; the operator must free some", body = Problem, content_type = "application/problem+json"),
    )
)]
pub async fn create_fit(
    State(state): State<AppState>,
    caller: Caller,
    IdempotencyKey(key): IdempotencyKey,
    submission: FitSubmission,
) -> Result<Response, Problem> {
    let acc = submission;
    let new = NewFit {
        id: uuid::Uuid::new_v4().to_string(),
        lab: caller.owner(),
        spec: serde_json::to_string(&acc.spec).map_err(|e| Problem::internal(e.to_string()))?,
        summary: serde_json::to_value(&acc.summary)
            .map_err(|e| Problem::internal(e.to_string()))?,
        idempotency_key: key,
        request_hash: acc.fingerprint,
    };
    let outcome = state
        .store
        .insert(
            new,
            QueueBounds {
                total: state.limits.max_queue,
                per_lab: state.limits.max_queue_per_lab,
            },
        )
        .await
        .map_err(|e| state.storage_failed(e))?;
    let (status, rec) = match outcome {
        InsertOutcome::Created(r) => {
            state.pool.wake();
            (StatusCode::ACCEPTED, r)
        }
        InsertOutcome::Replayed(r) => (StatusCode::OK, r),
        InsertOutcome::KeyConflict(r) => {
            return Err(Problem::of(
                kind::IDEMPOTENCY_KEY_REUSED,
                format!(
                    "this Idempotency-Key was used for fit {} with a different request; use a new key for a new request",
                    r.id
                ),
            ));
        }
        // Neither answer counts anything but the caller's own fits.
        InsertOutcome::QueueFull {
            scope: QueueScope::Lab,
        } => {
            return Err(Problem::of(kind::QUEUE_FULL, format!(
                    "your lab has {} fits waiting, the most one lab may queue; retry when some have run",
                    state.limits.max_queue_per_lab
                ),
            )
            .with_limit("max_queue_per_lab")
            .retry(30));
        }
        InsertOutcome::QueueFull {
            scope: QueueScope::Service,
        } => {
            return Err(
                Problem::of(kind::QUEUE_FULL, "the service's queue is full; retry later")
                    .with_limit("max_queue")
                    .retry(30),
            );
        }
    };
    let mut res = (status, Json(resource(&rec, true))).into_response();
    res.headers_mut()
        .insert(header::LOCATION, location(&rec.id));
    res.headers_mut()
        .insert(header::RETRY_AFTER, HeaderValue::from_static("2"));
    Ok(res)
}

/// Read a fit.
#[utoipa::path(
    get, path = "/v1/fits/{id}", tag = "fits",
    params(("id" = String, Path, description = "Fit id")),
    responses(
        (status = 200, description = "The fit; `result` once it has finished", body = FitResource),
        (status = 404, description = "No such fit", body = Problem, content_type = "application/problem+json"),
    )
)]
pub async fn get_fit(
    State(state): State<AppState>,
    caller: Caller,
    FitId(id): FitId,
) -> Result<Json<FitResource>, Problem> {
    match state
        .store
        .get(&id, caller.scope())
        .await
        .map_err(|e| state.storage_failed(e))?
    {
        Some(r) => Ok(Json(resource(&r, true))),
        None => Err(Problem::not_found("fit", &id)),
    }
}

/// A page token names the last fit of the page, one of the caller's own:
/// it says nothing of how many fits other labs have.
fn encode_token(id: &str) -> String {
    format!("f{id}")
}

fn decode_token(t: &str) -> Option<&str> {
    let id = t.strip_prefix('f')?;
    uuid::Uuid::parse_str(id).ok().map(|_| id)
}

/// List fits, newest first.
#[utoipa::path(
    get, path = "/v1/fits", tag = "fits",
    params(ListQuery),
    responses(
        (status = 200, description = "A page of fits (without results); with `format=csv`, `xlsx` or `parquet` (or that media type in `Accept`) the same page as the results table, one row per fit",
            content((FitList = "application/json"), (String = "text/csv"),
                (TableFile = "application/vnd.openxmlformats-officedocument.spreadsheetml.sheet"),
                (TableFile = "application/vnd.apache.parquet"))),
        (status = 400, description = "Invalid status, page_size or page_token", body = Problem, content_type = "application/problem+json"),
    )
)]
pub async fn list_fits(
    State(state): State<AppState>,
    caller: Caller,
    headers: axum::http::HeaderMap,
    ProblemQuery(q): ProblemQuery<ListQuery>,
) -> Result<Response, Problem> {
    let table = answer_table(q.format.as_deref(), &headers)?;
    let status = match q.status.as_deref() {
        None => None,
        Some(s) => Some(FitStatus::parse(s).ok_or_else(|| {
            Problem::of(
                kind::INVALID_QUERY,
                format!("status '{s}': expected queued, running, succeeded, failed or cancelled"),
            )
            .with_field("status")
        })?),
    };
    let size = q.page_size.unwrap_or(state.limits.default_page_size);
    if !(1..=state.limits.max_page_size).contains(&size) {
        return Err(Problem::of(
            kind::INVALID_QUERY,
            format!("page_size {size}: must be 1–{}", state.limits.max_page_size),
        )
        .with_field("page_size"));
    }
    let invalid_token =
        |detail: &str| Problem::of(kind::INVALID_PAGE_TOKEN, detail).with_field("page_token");
    let after = match q.page_token.as_deref() {
        None => None,
        Some(t) => Some(decode_token(t).ok_or_else(|| {
            invalid_token(
                "page_token is not one this service gave out; pass next_page_token unchanged",
            )
        })?),
    };
    if let Some(id) = after
        && state
            .store
            .get(id, caller.scope())
            .await
            .map_err(|e| state.storage_failed(e))?
            .is_none()
    {
        return Err(invalid_token(
            "the fit this page_token continues after was deleted; list again from the first page",
        ));
    }
    let mut rows = state
        .store
        .list(caller.scope(), status, after, size + 1)
        .await
        .map_err(|e| state.storage_failed(e))?;
    let next = if rows.len() as i64 > size {
        rows.truncate(size as usize);
        rows.last().map(|r| encode_token(&r.id))
    } else {
        None
    };
    if let Some(format) = table {
        let bytes = blocking(move || results_table(&rows, format)).await?;
        let mut res = ([(header::CONTENT_TYPE, format.media_type())], bytes).into_response();
        if format != TableFormat::Csv
            && let Ok(v) = HeaderValue::from_str(&format!(
                "attachment; filename=\"fits.{}\"",
                format.as_str()
            ))
        {
            res.headers_mut().insert(header::CONTENT_DISPOSITION, v);
        }
        if let Some(n) = next.and_then(|t| HeaderValue::from_str(&t).ok()) {
            res.headers_mut().insert("x-next-page-token", n);
        }
        return Ok(res);
    }
    Ok(Json(FitList {
        fits: rows.iter().map(|r| resource(r, false)).collect(),
        next_page_token: next,
    })
    .into_response())
}

/// The table a list is answered as (none: JSON), by `format` or else by
/// the `Accept` header.
fn answer_table(
    format: Option<&str>,
    headers: &axum::http::HeaderMap,
) -> Result<Option<TableFormat>, Problem> {
    match format {
        Some(f) if f.eq_ignore_ascii_case("json") => Ok(None),
        Some(f) => TableFormat::parse(f).map(Some).ok_or_else(|| {
            Problem::of(
                kind::INVALID_QUERY,
                format!("format '{f}': expected json, csv, xlsx or parquet"),
            )
            .with_field("format")
        }),
        None => {
            let accept = headers
                .get(header::ACCEPT)
                .and_then(|v| v.to_str().ok())
                .unwrap_or("");
            Ok(TableFormat::ALL.into_iter().find(|f| {
                let media = f.media_type().split(';').next().unwrap_or("");
                accept.contains(media)
            }))
        }
    }
}

/// The page of fits as the session table (`crate::report::to_csv`) in `format`.
fn results_table(rows: &[FitRecord], format: TableFormat) -> Result<Vec<u8>, Problem> {
    struct Parsed {
        file: String,
        label: Option<String>,
        trial: Option<(f64, f64)>,
        report: Option<crate::norms::FitResult>,
        recording: Option<crate::recording::RecordingSummary>,
        subject: Option<crate::norms::SubjectRow>,
        error: Option<String>,
    }
    // From the summary only: a list never reads the stored recordings.
    let parsed: Vec<Parsed> = rows
        .iter()
        .map(|r| {
            let summary = FitSummary::from_stored(&r.summary);
            let trial = summary
                .recording
                .as_ref()
                .filter(|rec| rec.trials >= 1)
                .map(|rec| (rec.duration_s / rec.trials as f64, rec.rate_hz));
            Parsed {
                file: if summary.trials.is_empty() {
                    r.id.clone()
                } else {
                    summary.trials.join(" + ")
                },
                subject: summary.subject_row(),
                label: summary.label,
                trial,
                recording: summary.recording,
                report: r
                    .result
                    .clone()
                    .and_then(|v| serde_json::from_value(v).ok()),
                error: r.error.as_ref().map(|e| e.detail.clone()),
            }
        })
        .collect();
    let table: Vec<crate::report::ResultRow<'_>> = parsed
        .iter()
        .zip(rows)
        .map(|(p, r)| crate::report::ResultRow {
            file: &p.file,
            label: p.label.as_deref(),
            status: r.status.as_str(),
            duration_s: p.trial.map(|t| t.0),
            rate_hz: p.trial.map(|t| t.1),
            report: p.report.as_ref(),
            recording: p.recording.as_ref(),
            subject: p.subject.as_ref(),
            error: p.error.as_deref(),
        })
        .collect();
    let internal = |e: &dyn std::fmt::Display| Problem::internal(e.to_string());
    match format {
        TableFormat::Csv => crate::report::to_csv(&table)
            .map(String::into_bytes)
            .map_err(|e| internal(&e)),
        TableFormat::Parquet => crate::report::to_parquet(&table).map_err(|e| internal(&e)),
        TableFormat::Xlsx => crate::report::to_xlsx(&table).map_err(|e| internal(&e)),
    }
}

/// Cancel a fit (idempotent).
#[utoipa::path(
    post, path = "/v1/fits/{id}/cancel", tag = "fits",
    params(("id" = String, Path, description = "Fit id")),
    responses(
        (status = 200, description = "The fit after the request: a queued fit is cancelled at once, a running one stops within one evaluation, a finished one is unchanged", body = FitResource),
        (status = 404, description = "No such fit", body = Problem, content_type = "application/problem+json"),
    )
)]
pub async fn cancel_fit(
    State(state): State<AppState>,
    caller: Caller,
    FitId(id): FitId,
) -> Result<Json<FitResource>, Problem> {
    let rec = state
        .store
        .request_cancel(&id, caller.scope())
        .await
        .map_err(|e| state.storage_failed(e))?;
    match rec {
        Some(r) => {
            state.pool.cancel_local(&id);
            Ok(Json(resource(&r, true)))
        }
        None => Err(Problem::not_found("fit", &id)),
    }
}

/// Delete a finished fit and its data.
#[utoipa::path(
    delete, path = "/v1/fits/{id}", tag = "fits",
    params(("id" = String, Path, description = "Fit id")),
    responses(
        (status = 204, description = "Deleted"),
        (status = 404, description = "No such fit", body = Problem, content_type = "application/problem+json"),
        (status = 409, description = "Still queued or running: cancel it first", body = Problem, content_type = "application/problem+json"),
    )
)]
pub async fn delete_fit(
    State(state): State<AppState>,
    caller: Caller,
    FitId(id): FitId,
) -> Result<StatusCode, Problem> {
    match state
        .store
        .delete(&id, caller.scope())
        .await
        .map_err(|e| state.storage_failed(e))?
    {
        DeleteOutcome::Deleted => Ok(StatusCode::NO_CONTENT),
        DeleteOutcome::NotFound => Err(Problem::not_found("fit", &id)),
        DeleteOutcome::NotFinished(s) => Err(Problem::of(
            kind::FIT_NOT_FINISHED,
            format!(
                "fit {id} is {}; cancel it (POST /v1/fits/{id}/cancel) before deleting",
                s.as_str()
            ),
        )),
    }
}

/// Follow a fit as Server-Sent Events.
#[utoipa::path(
    get, path = "/v1/fits/{id}/events", tag = "fits",
    params(("id" = String, Path, description = "Fit id")),
    responses(
        (status = 200, description = "`progress` events (FitProgress JSON) while it runs, then one `status` event (FitResource JSON) when it has finished, or one `shutdown` event when the instance stops (reconnect); polling GET /v1/fits/{id} is the primary path", content_type = "text/event-stream", body = String),
        (status = 404, description = "No such fit", body = Problem, content_type = "application/problem+json"),
    )
)]
pub async fn fit_events(
    State(state): State<AppState>,
    caller: Caller,
    FitId(id): FitId,
) -> Result<Sse<impl Stream<Item = Result<Event, Infallible>>>, Problem> {
    if state
        .store
        .get(&id, caller.scope())
        .await
        .map_err(|e| state.storage_failed(e))?
        .is_none()
    {
        return Err(Problem::not_found("fit", &id));
    }
    struct S {
        state: AppState,
        stopping: tokio::sync::watch::Receiver<bool>,
        id: String,
        last: Option<String>,
        done: bool,
        first: bool,
    }
    let init = S {
        stopping: state.stopping.subscribe(),
        state,
        id,
        last: None,
        done: false,
        first: true,
    };
    let s = stream::unfold(init, |mut s| async move {
        loop {
            if s.done {
                return None;
            }
            if !s.first {
                tokio::select! {
                    _ = tokio::time::sleep(Duration::from_millis(500)) => {}
                    _ = s.stopping.wait_for(|stop| *stop) => {}
                }
            }
            s.first = false;
            if *s.stopping.borrow() {
                // The instance is stopping: the fit goes on elsewhere or
                // after a restart; say so, so the client reconnects.
                s.done = true;
                let data = serde_json::json!({
                    "id": s.id,
                    "detail": "the service is restarting; the fit is kept — follow it again (or poll GET /v1/fits/{id}) in a few seconds",
                });
                return Some((
                    Ok(Event::default()
                        .event("shutdown")
                        .retry(Duration::from_secs(3))
                        .data(data.to_string())),
                    s,
                ));
            }
            // The fit was checked to be the caller's; ids are never reused.
            let rec = match s.state.store.get(&s.id, None).await {
                Ok(Some(r)) => r,
                Ok(None) => {
                    s.done = true;
                    return Some((Ok(Event::default().event("gone").data(s.id.clone())), s));
                }
                Err(_) => continue,
            };
            if rec.status.is_finished() {
                s.done = true;
                let data = serde_json::to_string(&resource(&rec, true)).unwrap_or_default();
                return Some((Ok(Event::default().event("status").data(data)), s));
            }
            let p = rec
                .progress
                .as_ref()
                .and_then(|p| serde_json::to_string(p).ok());
            if p.is_some() && p != s.last {
                s.last = p.clone();
                let data = p.unwrap_or_default();
                return Some((Ok(Event::default().event("progress").data(data)), s));
            }
        }
    });
    Ok(Sse::new(s).keep_alive(KeepAlive::default()))
}

/// A finished fit's report: a self-contained HTML page with its figures.
#[utoipa::path(
    get, path = "/v1/fits/{id}/report", tag = "fits",
    params(("id" = String, Path, description = "Fit id")),
    responses(
        (status = 200, description = "The report as one HTML page (inline SVG figures, no external assets, prints on A4)", body = String, content_type = "text/html"),
        (status = 404, description = "No such fit", body = Problem, content_type = "application/problem+json"),
        (status = 409, description = "The fit has no result yet (queued or running), or failed", body = Problem, content_type = "application/problem+json"),
    )
)]
pub async fn fit_report(
    State(state): State<AppState>,
    caller: Caller,
    FitId(id): FitId,
) -> Result<Response, Problem> {
    let rec = state
        .store
        .get(&id, caller.scope())
        .await
        .map_err(|e| state.storage_failed(e))?
        .ok_or_else(|| Problem::not_found("fit", &id))?;
    let Some(result) = rec.result.clone() else {
        return Err(Problem::of(
            kind::NO_RESULT,
            format!(
                "fit {id} is {}: a report exists once it has succeeded (or was cancelled with a best point); poll /v1/fits/{id}",
                rec.status.as_str()
            ),
        ));
    };
    let request = state
        .store
        .request(&id, caller.scope())
        .await
        .map_err(|e| state.storage_failed(e))?
        .ok_or_else(|| Problem::not_found("fit", &id))?;
    let summary = FitSummary::from_stored(&rec.summary);
    let html = blocking(move || {
        let report: crate::norms::FitResult = serde_json::from_value(result)
            .map_err(|e| Problem::internal(format!("stored result unreadable: {e}")))?;
        let trials = crate::request::stored_trials(&request)
            .map_err(|e| Problem::internal(format!("stored request unreadable: {e}")))?;
        crate::report::render(crate::report::ReportInput {
            report: &report,
            trials: &trials,
            label: summary.label.as_deref(),
            created_at: Some(&rec.created_at),
            subject: summary.subject.map(|s| (s.height_m, s.mass_kg)),
            recording: summary.recording.as_ref(),
            person: summary.person.as_ref(),
        })
        .map_err(|e| Problem::internal(e.to_string()))
    })
    .await?;
    Ok(axum::response::Html(html).into_response())
}
