//! Extractors of `POST /v1/fits`: the fit request in any accepted body
//! (JSON measures, a CSV recording with options in the query, or multipart
//! trials with an options part) as the core's `FitRequest`, checked by the
//! core's front door into a plan, and the `Idempotency-Key` header. Their
//! rejections are problems.

use super::dto::{FitOverrides, FitRequest, RecordingOptions};
use super::input::{self, BodyKind};
use super::problem::Problem;
use super::problem::kind;
use super::{AppState, blocking};
use crate::jobs::JobSpec;
use crate::request::{FitSource, FitSummary, FlatOptions, PlannedFit, TrialUpload};
use axum::extract::{FromRequest, FromRequestParts, Request};
use axum::http::request::Parts;

/// A validated fit request: its job, the summary the API shows, and the
/// fingerprint that Idempotency-Key compares.
pub struct FitSubmission {
    pub spec: JobSpec,
    pub summary: FitSummary,
    pub fingerprint: String,
}

impl FitSubmission {
    /// Checks `request` on the blocking pool (validation simulates the start
    /// point) against the service's limits.
    async fn planned(
        request: crate::request::FitRequest,
        state: &AppState,
        fingerprint: String,
    ) -> Result<FitSubmission, Problem> {
        let limits = state.limits.fit;
        let PlannedFit { plan, summary } =
            blocking(move || request.plan(&limits).map_err(Problem::from)).await?;
        Ok(FitSubmission {
            spec: plan,
            summary,
            fingerprint,
        })
    }
}

impl FromRequest<AppState> for FitSubmission {
    type Rejection = Problem;

    async fn from_request(req: Request, state: &AppState) -> Result<Self, Problem> {
        let kind = input::body_kind(
            req.headers(),
            "application/json (reported measures), text/csv or multipart/form-data (recordings)",
        )?;
        let raw_query = req.uri().query().unwrap_or("").to_string();
        match kind {
            BodyKind::Json => measures_submission(req, state, &raw_query).await,
            BodyKind::Csv => csv_submission(req, state, &raw_query).await,
            BodyKind::Multipart => multipart_submission(req, state, &raw_query).await,
        }
    }
}

/// The `Idempotency-Key` header, if any: 1–200 visible ASCII characters.
pub struct IdempotencyKey(pub Option<String>);

impl<S: Send + Sync> FromRequestParts<S> for IdempotencyKey {
    type Rejection = Problem;

    async fn from_request_parts(parts: &mut Parts, _: &S) -> Result<Self, Problem> {
        let Some(v) = parts.headers.get("idempotency-key") else {
            return Ok(IdempotencyKey(None));
        };
        let bad = |detail: &str| Problem::of(kind::INVALID_IDEMPOTENCY_KEY, detail);
        let k = v
            .to_str()
            .map_err(|_| bad("the Idempotency-Key header must be visible ASCII"))?;
        if k.is_empty() || k.len() > 200 {
            return Err(bad("the Idempotency-Key header must be 1–200 characters"));
        }
        Ok(IdempotencyKey(Some(k.to_string())))
    }
}

/// Reported measures as JSON: the measures method.
async fn measures_submission(
    req: Request,
    state: &AppState,
    raw_query: &str,
) -> Result<FitSubmission, Problem> {
    input::no_query_with(raw_query, "a JSON body", "its \"options\" object")?;
    let body = input::bytes(req, state).await?;
    let fingerprint = input::fingerprint("json", raw_query, &body);
    let r: FitRequest = input::json(&body, "the request body")?;
    let request = crate::request::FitRequest {
        source: FitSource::Measures(r.target),
        reading: RecordingOptions::default(),
        overrides: r.options,
    };
    FitSubmission::planned(request, state, fingerprint).await
}

/// One recording as `text/csv`, options in the query.
async fn csv_submission(
    req: Request,
    state: &AppState,
    raw_query: &str,
) -> Result<FitSubmission, Problem> {
    let (FlatOptions { reading, fit }, filename) = input::flat_query(raw_query)?;
    let name = input::raw_upload_name(req.headers(), filename.as_deref())?;
    let body = input::bytes(req, state).await?;
    // The upload's name is part of what was asked (a request without one
    // keeps the fingerprint earlier releases gave it).
    let asked = match name == input::DEFAULT_UPLOAD_NAME {
        true => raw_query.to_string(),
        false => format!("{raw_query}#{name}"),
    };
    let fingerprint = input::fingerprint("csv", &asked, &body);
    let request = crate::request::FitRequest {
        source: FitSource::Recordings(vec![TrialUpload {
            name,
            bytes: body.to_vec(),
        }]),
        reading,
        overrides: fit,
    };
    FitSubmission::planned(request, state, fingerprint).await
}

/// Options of a multipart upload: the fit options with a `recording` object.
#[derive(serde::Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct MultipartOptions {
    #[serde(default)]
    recording: RecordingOptions,
    #[serde(flatten)]
    fit: FitOverrides,
}

/// A problem with the options part that came from putting reading options
/// (`units`, `column`…) at the top level, as `/v1/measures` once took them,
/// says where they go.
fn reading_options_hint(mut p: Problem, bytes: &[u8]) -> Problem {
    const READING: [&str; 7] = [
        "column",
        "units",
        "time_units",
        "rate",
        "protocol",
        "segment_s",
        "lowpass_hz",
    ];
    let flat = serde_json::from_slice::<serde_json::Map<String, serde_json::Value>>(bytes)
        .ok()
        .and_then(|m| m.keys().find(|k| READING.contains(&k.as_str())).cloned());
    if let Some(k) = flat {
        p.detail = format!(
            "{}; reading options go under \"recording\": {{\"recording\": {{\"{k}\": …}}, …fit options}}",
            p.detail
        );
    }
    p
}

/// Several trials as multipart parts `recording`, options in the part `options`.
async fn multipart_submission(
    req: Request,
    state: &AppState,
    raw_query: &str,
) -> Result<FitSubmission, Problem> {
    input::no_query_with(raw_query, "a multipart body", "its part 'options'")?;
    let up = input::multipart(req, state).await?;
    let mut canonical: Vec<u8> = Vec::new();
    for t in &up.recordings {
        canonical.extend_from_slice(&t.bytes);
        canonical.push(0);
    }
    if let Some(o) = &up.options {
        canonical.extend_from_slice(o);
    }
    let fingerprint = input::fingerprint("multipart", raw_query, &canonical);
    let o: MultipartOptions = match &up.options {
        Some(b) => input::json(b, "part 'options'").map_err(|p| reading_options_hint(p, b))?,
        None => MultipartOptions::default(),
    };
    let request = crate::request::FitRequest {
        source: FitSource::Recordings(up.recordings),
        reading: o.recording,
        overrides: o.fit,
    };
    FitSubmission::planned(request, state, fingerprint).await
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The document's query parameters of `POST /v1/fits` are the core's
    /// flat names, in order, before the Idempotency-Key header, and the
    /// upload's `filename`.
    #[test]
    fn the_document_lists_every_flat_option() {
        let doc: serde_json::Value =
            serde_json::from_str(&crate::api::openapi::openapi_json()).unwrap();
        let names: Vec<&str> = doc["paths"]["/v1/fits"]["post"]["parameters"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|p| p["in"] == "query")
            .map(|p| p["name"].as_str().unwrap())
            .collect();
        // Beside them, the upload's name (not an option of the fit).
        assert_eq!(names.iter().filter(|n| **n == "filename").count(), 1);
        let options: Vec<&str> = names.into_iter().filter(|n| *n != "filename").collect();
        assert_eq!(options, FlatOptions::names());
        let band = doc["paths"]["/v1/fits"]["post"]["parameters"]
            .as_array()
            .unwrap()
            .iter()
            .find(|p| p["name"] == "band_hz")
            .unwrap();
        assert_eq!(band["explode"], false, "{band}");
        assert!(band["description"].as_str().unwrap().contains("Band"));
    }

    #[test]
    fn a_bad_query_names_its_parameter() {
        let p = input::flat_query("seed=3&rate=fast").err().unwrap();
        assert_eq!(p.status, 400);
        assert!(p.detail.contains("rate: expected a number"), "{}", p.detail);
        let (o, _) = input::flat_query("free=kp,kn&height_m=1.7&mass_kg=70&column=COPx").unwrap();
        assert_eq!(o.reading.column.as_deref(), Some("COPx"));
        assert!(o.fit.subject.is_some());
        assert!(input::flat_query("").unwrap() == (FlatOptions::default(), None));
    }
}
