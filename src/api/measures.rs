//! `POST /v1/measures`: a recording in, the 15 measures out.

use super::dto::{MeasuresResponse, RecordingOptions, RecordingUpload, TrialMeasures};
use super::input::{self, BodyKind};
use super::problem::Problem;
use super::problem::kind;
use super::{AppState, blocking};
use crate::fit::{TrialUpload, read_trials};
use crate::measures::{ProtocolKind, compute_measures_trials};
use crate::norms::{NormsTable, Placeable};
use axum::Json;
use axum::extract::{Request, State};

/// Compute the measures of a recording.
#[utoipa::path(
    post, path = "/v1/measures", tag = "measures",
    params(RecordingOptions),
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
            let opts: RecordingOptions = input::reading_query(req.uri().query())?;
            let body = input::bytes(req, &state).await?;
            (
                vec![TrialUpload {
                    name: "recording".to_string(),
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
        let crate::fit::TrialsRead {
            names,
            recordings: recs,
            summary,
        } = read_trials(&trials, &opts, &limits.fit)?;
        let protocol = opts.protocol(ProtocolKind::FullRecord, &recs)?;
        let slices: Vec<&[f64]> = recs.iter().map(|r| r.cop_ap_mm.as_slice()).collect();
        let m = compute_measures_trials(&slices, recs[0].rate_hz, &protocol)?;
        let per_trial = names
            .iter()
            .zip(&slices)
            .zip(&recs)
            .map(|((name, x), rec)| {
                compute_measures_trials(&[x], recs[0].rate_hz, &protocol).map(|t| TrialMeasures {
                    trial: name.clone(),
                    measures: t.measures,
                    planar: rec.planar,
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        let norms = NormsTable::bundled().standing(
            &opts.reference(),
            &Placeable {
                planar: summary.planar.as_ref(),
                fit: None,
                trials: recs.len(),
                duration_s: Some(summary.duration_s / recs.len() as f64),
            },
        );
        Ok(MeasuresResponse {
            protocol: m.protocol.name,
            segments: m.segments,
            measures: m.measures,
            recording: summary,
            trials: per_trial,
            norms,
        })
    })
    .await?;
    Ok(Json(out))
}
