//! `POST /v1/measures`: a recording in, the 15 measures out.

use super::dto::{MeasuresResponse, RecordingOptions, RecordingUpload, TrialMeasures};
use super::input::{self, BodyKind};
use super::problem::Problem;
use super::problem::kind;
use super::{AppState, blocking};
use crate::request::{MeasuresRequest, TrialUpload};
use axum::Json;
use axum::extract::{Request, State};

/// Compute the measures of a recording.
#[utoipa::path(
    post, path = "/v1/measures", tag = "measures",
    params(RecordingOptions,
        ("filename" = Option<String>, Query, description = "A text/csv upload's file name, shown in the answer (else its Content-Disposition filename, else `recording`; a name over the limit is refused, naming it)."),
        ("Content-Disposition" = Option<String>, Header, description = "A text/csv upload's file name as `attachment; filename=\"S01.txt\"`.")),
    request_body(description = "The recording as text/csv (reading options as query parameters), or multipart/form-data with parts `recording` (repeatable: trials of one condition, averaged) and `options` (RecordingOptions JSON).",
        content((String = "text/csv"), (RecordingUpload = "multipart/form-data"))),
    responses(
        (status = 200, description = "The 15 measures and what was read", body = MeasuresResponse),
        (status = 400, description = "Malformed recording or query: the line and column are given", body = Problem, content_type = "application/problem+json"),
        (status = 413, description = "Over a limit: body (50 MB), lines of a recording, trials, options part", body = Problem, content_type = "application/problem+json"),
        (status = 415, description = "Unsupported or missing Content-Type", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "Well-formed but unusable: too short, implausible units, irregular time…", body = Problem, content_type = "application/problem+json"),
    )
)]
pub async fn post_measures(
    State(state): State<AppState>,
    req: Request,
) -> Result<Json<MeasuresResponse>, Problem> {
    let kind = input::body_kind(req.headers(), "text/csv or multipart/form-data")?;
    let (trials, opts) = match kind {
        BodyKind::Csv => {
            let (opts, filename) = input::reading_query(req.uri().query())?;
            let name = input::raw_upload_name(req.headers(), filename.as_deref())?;
            let body = input::bytes(req, &state).await?;
            (
                vec![TrialUpload {
                    name,
                    bytes: body.to_vec(),
                }],
                opts,
            )
        }
        BodyKind::Multipart => {
            input::no_query_with(
                req.uri().query().unwrap_or(""),
                "a multipart body",
                "its part 'options'",
            )?;
            let up = input::multipart(req, &state).await?;
            let opts = match &up.options {
                Some(b) => input::reading_options(b)?,
                None => RecordingOptions::default(),
            };
            (up.recordings, opts)
        }
        BodyKind::Json => {
            return Err(Problem::of(
                kind::UNSUPPORTED_MEDIA_TYPE,
                "application/json is not accepted here: upload the recording as text/csv or multipart/form-data",
            ));
        }
    };
    let limits = state.limits;
    let out = blocking(move || -> Result<MeasuresResponse, Problem> {
        let request = MeasuresRequest {
            uploads: trials,
            reading: opts,
        };
        let m = request.measure(&limits.fit)?;
        Ok(MeasuresResponse {
            protocol: m.all.protocol.name,
            segments: m.all.segments,
            measures: m.all.measures,
            recording: m.summary,
            trials: m
                .trials
                .into_iter()
                .map(|t| TrialMeasures {
                    trial: t.name,
                    measures: t.report.measures,
                    planar: t.recording.planar,
                })
                .collect(),
            norms: m.standing,
        })
    })
    .await?;
    Ok(Json(out))
}
