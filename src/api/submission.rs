//! Extractors of `POST /v1/fits`: the fit request in any accepted body
//! (JSON measures, a CSV recording with options in the query, or multipart
//! trials with an options part), validated into a job, and the
//! `Idempotency-Key` header. Their rejections are problems.

use super::dto::{FitOptionsInput, FitQuery, FitRequest, RecordingOptions};
use super::input::{self, BodyKind};
use super::problem::Problem;
use super::{AppState, Limits, blocking};
use crate::fit::{Method, Target, Trial, parse_band_hz};
use crate::jobs::JobSpec;
use crate::measures::{ProtocolKind, compute_measures_trials};
use axum::extract::{FromRequest, FromRequestParts, Request};
use axum::http::request::Parts;

/// A validated fit request: its job, the summary the API shows, and the
/// fingerprint that Idempotency-Key compares.
pub struct FitSubmission {
    pub spec: JobSpec,
    pub summary: serde_json::Value,
    pub fingerprint: String,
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
        let bad = |detail: &str| {
            Problem::bad_request("invalid-idempotency-key", "Invalid Idempotency-Key", detail)
        };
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
    let target = r.target;
    target
        .validate()
        .map_err(|e| Problem::from(crate::fit::FitError::Target(e)))?;
    if r.options.measures.is_some() {
        return Err(Problem::unprocessable(
            "invalid-options",
            "Invalid fit options",
            "options.measures selects measures of an uploaded recording; with reported measures, list them in target.measures",
        )
        .with_field("options.measures"));
    }
    // Validation simulates the start point: off the async threads.
    let options = r.options;
    let options_label = options.label.clone();
    let subject = options.subject;
    let limits = state.limits;
    let spec = blocking(move || input::job_spec(target, Vec::new(), &options, &limits)).await?;
    let mut summary = summary(&spec, "measures", options_label.as_deref(), None);
    if let Some(obj) = summary.as_object_mut() {
        obj.insert("subject".into(), serde_json::json!(subject));
    }
    Ok(FitSubmission {
        spec,
        summary,
        fingerprint,
    })
}

impl FitQuery {
    /// The reading options and the fit options a CSV upload's query carries.
    fn split(self) -> Result<(RecordingOptions, FitOptionsInput), Problem> {
        let band_hz = self
            .band_hz
            .as_deref()
            .map(|b| {
                parse_band_hz(b).map_err(|e| {
                    Problem::bad_request("invalid-query", "Invalid query parameters", e)
                        .with_field("band_hz")
                })
            })
            .transpose()?;
        let fit = FitOptionsInput {
            free: self
                .free
                .as_deref()
                .map(|s| input::comma_list(s, "free"))
                .transpose()?,
            measures: self
                .measures
                .as_deref()
                .map(|s| input::comma_list(s, "measures"))
                .transpose()?,
            seed: self.seed,
            duration_s: self.duration_s,
            replicates: self.replicates,
            objective: self.objective,
            profile_kn: self.profile_kn,
            max_evaluations: self.max_evaluations,
            method: self.method,
            engine: self.engine,
            likelihood: self.likelihood,
            band_hz,
            lab_lowpass_hz: self.lab_lowpass_hz,
            lab_lowpass_order: self.lab_lowpass_order,
            allow_unidentifiable: self.allow_unidentifiable,
            label: self.label,
            subject: match (self.height_m, self.mass_kg) {
                (Some(height_m), Some(mass_kg)) => Some(super::dto::Subject { height_m, mass_kg }),
                (None, None) => None,
                _ => {
                    return Err(Problem::bad_request(
                        "invalid-query",
                        "Invalid query parameters",
                        "give both height_m and mass_kg, or neither",
                    )
                    .with_field("height_m"));
                }
            },
            ..FitOptionsInput::default()
        };
        let reading = RecordingOptions {
            column: self.column,
            units: self.units,
            time_units: self.time_units,
            rate: self.rate,
            fill_gaps: self.fill_gaps,
            protocol: self.protocol,
            segment_s: self.segment_s,
            lowpass_hz: self.lowpass_hz,
        };
        Ok((reading, fit))
    }
}

/// One recording as `text/csv`, options in the query.
async fn csv_submission(
    req: Request,
    state: &AppState,
    raw_query: &str,
) -> Result<FitSubmission, Problem> {
    let q: FitQuery = input::query(Some(raw_query))?;
    let body = input::bytes(req, state).await?;
    let fingerprint = input::fingerprint("csv", raw_query, &body);
    let (reading, fit) = q.split()?;
    let limits = state.limits;
    let uploads = vec![("recording".to_string(), body.to_vec())];
    let (spec, summary) = blocking(move || recording_job(uploads, reading, fit, limits)).await?;
    Ok(FitSubmission {
        spec,
        summary,
        fingerprint,
    })
}

/// Options of a multipart upload: the fit options with a `recording` object.
#[derive(serde::Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct MultipartOptions {
    #[serde(default)]
    recording: RecordingOptions,
    #[serde(flatten)]
    fit: FitOptionsInput,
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
    for (_, t) in &up.recordings {
        canonical.extend_from_slice(t);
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
    let limits = state.limits;
    let (spec, summary) =
        blocking(move || recording_job(up.recordings, o.recording, o.fit, limits)).await?;
    Ok(FitSubmission {
        spec,
        summary,
        fingerprint,
    })
}

/// Reads the trials, takes their measures under the protocol (the measures
/// method's target and the spectral report's comparison) and builds the job.
fn recording_job(
    uploads: Vec<(String, Vec<u8>)>,
    ro: RecordingOptions,
    opts: FitOptionsInput,
    limits: Limits,
) -> Result<(JobSpec, serde_json::Value), Problem> {
    let (recs, rsum) = input::read_trials(&uploads, &ro, &limits)?;
    let protocol = input::recording_protocol(&ro, ProtocolKind::Matched, &recs);
    let slices: Vec<&[f64]> = recs.iter().map(|r| r.cop_ap_mm.as_slice()).collect();
    let m = compute_measures_trials(&slices, recs[0].rate_hz, &protocol)?;
    let (target, left_out) = Target::for_recording(
        protocol,
        &m.measures,
        opts.measures.as_deref(),
        opts.method.unwrap_or(Method::Spectral),
    );
    let trials = uploads
        .iter()
        .zip(recs)
        .map(|((name, _), r)| Trial {
            name: name.clone(),
            rate_hz: r.rate_hz,
            cop_ap_mm: r.cop_ap_mm,
        })
        .collect();
    let spec = input::job_spec(target, trials, &opts, &limits)?;
    let mut sum = summary(
        &spec,
        "recording",
        opts.label.as_deref(),
        serde_json::to_value(rsum).ok(),
    );
    if let Some(obj) = sum.as_object_mut() {
        obj.insert("warnings".into(), serde_json::json!(left_out));
        obj.insert("subject".into(), serde_json::json!(opts.subject));
    }
    Ok((spec, sum))
}

/// What the API shows of a request: source, method, protocol, measures,
/// free parameters, seed, duration, replicates, objective, engine, band, trials.
fn summary(
    spec: &JobSpec,
    source: &str,
    label: Option<&str>,
    recording: Option<serde_json::Value>,
) -> serde_json::Value {
    let o = &spec.options;
    let method = spec.input().method(o);
    let mut s = serde_json::json!({
        "source": source,
        "method": method,
        "protocol": spec.target.protocol.name,
        "measures": spec.target.measures.keys().collect::<Vec<_>>(),
        "free": o.free,
        "seed": o.seed,
        "duration_s": o.duration_s,
        "replicates": o.replicates,
        "objective": o.objective,
        "engine": (method == Method::Measures).then(|| o.resolved_engine()),
        "band_hz": (method == Method::Spectral).then_some(o.band_hz),
        "likelihood": (method == Method::Spectral).then_some(o.likelihood),
        "lab_filter": o.lab_filter,
        "trials": spec.trials.iter().map(|t| t.name.as_str()).collect::<Vec<_>>(),
        "body": o.body,
        "label": label,
    });
    if let (Some(r), Some(obj)) = (recording, s.as_object_mut()) {
        obj.insert("recording".into(), r);
    }
    s
}
