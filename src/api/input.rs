//! Turning request bodies into core inputs: content types, CSV uploads
//! (plain or multipart), JSON, and fit options.

use super::dto::{FitOptionsInput, RecordingOptions, RecordingSummary};
use super::problem::Problem;
use super::{AppState, Limits};
use crate::fit::{FitOptions, Method, Target, Trial, validate_fit};
use crate::jobs::JobSpec;
use crate::measures::{DEFAULT_LAB_FILTER_ORDER, LabFilter, Protocol, ProtocolKind};
use crate::model::{Body, ParamOverrides};
use crate::recording::{ReadOptions, Recording, read_recording_bytes};
use axum::body::Bytes;
use axum::extract::{FromRequest, Multipart, Request};
use axum::http::{HeaderMap, StatusCode, header};
use sha2::{Digest, Sha256};

/// What kind of body a request carries.
pub enum BodyKind {
    Json,
    Csv,
    Multipart,
}

/// Classifies the request's Content-Type; anything else is 415.
pub fn body_kind(headers: &HeaderMap, accepted: &str) -> Result<BodyKind, Problem> {
    let ct = headers
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .map(|s| {
            s.split(';')
                .next()
                .unwrap_or("")
                .trim()
                .to_ascii_lowercase()
        });
    match ct.as_deref() {
        Some("application/json") => Ok(BodyKind::Json),
        Some("text/csv") | Some("text/plain") | Some("text/tab-separated-values") => {
            Ok(BodyKind::Csv)
        }
        Some("multipart/form-data") => Ok(BodyKind::Multipart),
        Some(other) => Err(Problem::new(
            StatusCode::UNSUPPORTED_MEDIA_TYPE,
            "unsupported-media-type",
            "Unsupported media type",
            format!("Content-Type '{other}' is not accepted here; send {accepted}"),
        )),
        None => Err(Problem::new(
            StatusCode::UNSUPPORTED_MEDIA_TYPE,
            "missing-content-type",
            "Missing Content-Type",
            format!("the request has no Content-Type header; send {accepted}"),
        )),
    }
}

/// Maps a body-reading failure (axum's length limit included) to a problem.
pub fn body_error(status: StatusCode, text: String, limits: &Limits) -> Problem {
    if status == StatusCode::PAYLOAD_TOO_LARGE {
        Problem::new(
            status,
            "payload-too-large",
            "Payload too large",
            format!(
                "the body exceeds the limit of its content type ({} for JSON, {} for uploads): {text}",
                super::budget::human_bytes(limits.max_json_body_bytes),
                super::budget::human_bytes(limits.max_body_bytes)
            ),
        )
    } else {
        Problem::new(status, "unreadable-body", "Unreadable body", text)
    }
}

/// Parses a query string into `T`.
pub fn query<T: serde::de::DeserializeOwned + Default>(raw: Option<&str>) -> Result<T, Problem> {
    match raw {
        None | Some("") => Ok(T::default()),
        Some(q) => serde_urlencoded::from_str(q).map_err(|e| {
            Problem::bad_request(
                "invalid-query",
                "Invalid query parameters",
                format!("{e}; see /docs for the parameters"),
            )
        }),
    }
}

/// Query parameters as `T`, rejected as a problem (400 naming the parameter).
pub struct ProblemQuery<T>(pub T);

impl<S: Send + Sync, T: serde::de::DeserializeOwned + Default> axum::extract::FromRequestParts<S>
    for ProblemQuery<T>
{
    type Rejection = Problem;

    async fn from_request_parts(
        parts: &mut axum::http::request::Parts,
        _: &S,
    ) -> Result<Self, Problem> {
        query(parts.uri.query()).map(ProblemQuery)
    }
}

/// Refuses query parameters beside a body that carries its own options:
/// ignoring them would run with other options than the caller asked for.
pub fn no_query_with(raw_query: &str, body: &str, home: &str) -> Result<(), Problem> {
    if raw_query.is_empty() {
        return Ok(());
    }
    let names: Vec<&str> = raw_query
        .split('&')
        .filter_map(|p| p.split('=').next())
        .filter(|n| !n.is_empty())
        .collect();
    Err(Problem::bad_request(
        "query-with-body-options",
        "Query parameters with a body that has options",
        format!(
            "query parameters ({}) are read only with a text/csv upload; with {body} put the options in {home}",
            names.join(", ")
        ),
    )
    .with_field("query"))
}

/// Parses a JSON document into `T`.
pub fn json<T: serde::de::DeserializeOwned>(bytes: &[u8], what: &str) -> Result<T, Problem> {
    serde_json::from_slice(bytes).map_err(|e| Problem::from_json(&e, what))
}

/// The reading options of a multipart `options` part: `{"recording": {...}}`,
/// the shape `/v1/fits` takes too, or (as earlier releases took) the flat object.
pub fn reading_options(bytes: &[u8]) -> Result<RecordingOptions, Problem> {
    #[derive(serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Nested {
        recording: RecordingOptions,
    }
    match json::<Nested>(bytes, "part 'options'") {
        Ok(n) => Ok(n.recording),
        Err(nested) => json::<RecordingOptions>(bytes, "part 'options'").map_err(|_| nested),
    }
}

/// The parts of a multipart upload: recordings and the options JSON.
pub struct Upload {
    /// (part's file name or `recording N`, its bytes).
    pub recordings: Vec<(String, Vec<u8>)>,
    pub options: Option<Bytes>,
}

/// Reads the whole body (within the body limit).
pub async fn bytes(req: Request, state: &AppState) -> Result<Bytes, Problem> {
    Bytes::from_request(req, state)
        .await
        .map_err(|e| body_error(e.status(), e.body_text(), &state.limits))
}

/// Collects a multipart upload (parts `recording`, repeatable, and `options`).
pub async fn multipart(req: Request, state: &AppState) -> Result<Upload, Problem> {
    let mut mp = Multipart::from_request(req, state)
        .await
        .map_err(|e| body_error(e.status(), e.body_text(), &state.limits))?;
    let mut up = Upload {
        recordings: Vec::new(),
        options: None,
    };
    loop {
        let field = match mp.next_field().await {
            Ok(Some(f)) => f,
            Ok(None) => break,
            Err(e) => return Err(body_error(e.status(), e.body_text(), &state.limits)),
        };
        let name = field.name().unwrap_or("").to_string();
        let file = field.file_name().map(str::to_string);
        let limits = &state.limits;
        match name.as_str() {
            "recording" => {
                if up.recordings.len() >= limits.max_trials {
                    return Err(too_large(
                        "too-many-trials",
                        format!(
                            "more than {} parts 'recording': one request fits at most that many trials; send the others in another request",
                            limits.max_trials
                        ),
                        "max_trials",
                    ));
                }
                let data = part_bytes(field, limits.max_body_bytes, limits).await?;
                // A file name is shown and stored: control characters
                // (a NUL PostgreSQL refuses) become U+FFFD.
                let label = file
                    .map(|f| {
                        f.chars()
                            .map(|c| if c.is_control() { '\u{FFFD}' } else { c })
                            .collect()
                    })
                    .unwrap_or_else(|| format!("recording {}", up.recordings.len() + 1));
                up.recordings.push((label, data));
            }
            "options" => {
                let data = part_bytes(field, limits.max_options_part_bytes, limits).await?;
                if data.len() > limits.max_options_part_bytes {
                    return Err(too_large(
                        "options-too-large",
                        format!(
                            "part 'options' is over {} bytes; it holds a small JSON object of options",
                            limits.max_options_part_bytes
                        ),
                        "max_options_part_bytes",
                    ));
                }
                up.options = Some(Bytes::from(data));
            }
            other => {
                return Err(Problem::bad_request(
                    "unknown-part",
                    "Unknown multipart part",
                    format!(
                        "part '{other}' is not expected; send parts 'recording' (one per trial) and optionally 'options' (JSON)"
                    ),
                ));
            }
        }
    }
    if up.recordings.is_empty() {
        return Err(Problem::bad_request(
            "missing-recording",
            "No recording",
            "the multipart body has no part named 'recording'; add one per trial",
        ));
    }
    Ok(up)
}

/// Two uploads that are one recording.
fn duplicate_trials(first: &str, second: &str) -> Problem {
    Problem::unprocessable(
        "duplicate-trials",
        "The same recording twice",
        format!(
            "'{second}' holds the same samples as '{first}': a trial sent twice would count its information twice and narrow every interval by √2; send each trial once"
        ),
    )
}

/// A 413 that names the limit.
pub fn too_large(code: &str, detail: String, limit: &str) -> Problem {
    Problem::new(StatusCode::PAYLOAD_TOO_LARGE, code, "Too large", detail).with_limit(limit)
}

/// A multipart part's bytes, read chunk by chunk and stopped one byte past
/// `max` (the caller refuses it then) instead of buffering the whole part.
async fn part_bytes(
    mut field: axum::extract::multipart::Field<'_>,
    max: usize,
    limits: &Limits,
) -> Result<Vec<u8>, Problem> {
    let mut data = Vec::new();
    while let Some(chunk) = field
        .chunk()
        .await
        .map_err(|e| body_error(e.status(), e.body_text(), limits))?
    {
        let room = (max + 1).saturating_sub(data.len());
        data.extend_from_slice(&chunk[..chunk.len().min(room)]);
        if data.len() > max {
            break;
        }
    }
    Ok(data)
}

/// Reads every trial; errors name the trial when there are several.
pub fn read_trials(
    trials: &[(String, Vec<u8>)],
    opts: &RecordingOptions,
    limits: &Limits,
) -> Result<(Vec<Recording>, RecordingSummary), Problem> {
    let ro = ReadOptions {
        column: opts.column.clone(),
        units: opts.units,
        rate_hz: opts.rate,
        min_duration_s: None,
        time_units: opts.time_units,
        limits: limits.recording,
        fill_gaps: opts.fill_gaps.unwrap_or(false),
    };
    let mut recs = Vec::with_capacity(trials.len());
    let mut total_s = 0.0;
    for (label, text) in trials {
        let rec = read_recording_bytes(text, &ro).map_err(|e| {
            let mut p = Problem::from(e);
            if trials.len() > 1 {
                p.detail = format!("{label}: {}", p.detail);
            }
            p
        })?;
        total_s += rec.duration_s;
        let earlier = recs
            .iter()
            .position(|r: &Recording| r.cop_ap_mm == rec.cop_ap_mm);
        if let Some(i) = earlier {
            return Err(duplicate_trials(&trials[i].0, label));
        }
        if total_s > limits.max_total_duration_s {
            return Err(Problem::unprocessable(
                "recordings-too-long",
                "Recordings too long",
                format!(
                    "the trials last more than {} s together (reached at {label}); fit fewer or shorter trials per request",
                    limits.max_total_duration_s
                ),
            )
            .with_limit("max_total_duration_s"));
        }
        recs.push(rec);
    }
    let first = &recs[0];
    let summary = RecordingSummary {
        trials: recs.len(),
        samples: recs.iter().map(|r| r.samples).sum(),
        source_rate_hz: first.source_rate_hz,
        rate_hz: first.rate_hz,
        duration_s: recs.iter().map(|r| r.duration_s).sum(),
        column: first.column.clone(),
        units: first.units,
        units_source: first.units_source,
        time_column: first.time_column.clone(),
        warnings: recs
            .iter()
            .zip(trials)
            .flat_map(|(r, (label, _))| {
                r.warnings.iter().map(move |w| {
                    if trials.len() > 1 {
                        format!("{label}: {w}")
                    } else {
                        w.clone()
                    }
                })
            })
            .collect(),
    };
    Ok((recs, summary))
}

/// The protocol recordings are measured with (`default` when none is asked).
pub fn recording_protocol(
    opts: &RecordingOptions,
    default: ProtocolKind,
    recs: &[Recording],
) -> Protocol {
    crate::recording::recording_protocol(
        opts.protocol.unwrap_or(default),
        opts.segment_s,
        opts.lowpass_hz,
        recs,
    )
}

/// Parses a comma-separated list with `FromStr`.
pub fn comma_list<T: std::str::FromStr<Err = String>>(
    s: &str,
    field: &str,
) -> Result<Vec<T>, Problem> {
    s.split(',')
        .map(str::trim)
        .filter(|x| !x.is_empty())
        .map(|x| {
            x.parse().map_err(|e: String| {
                Problem::bad_request(
                    "invalid-query",
                    "Invalid query parameters",
                    format!("{field}: {e}"),
                )
                .with_field(field)
            })
        })
        .collect()
}

fn invalid_option(field: &str, detail: String) -> Problem {
    Problem::unprocessable("invalid-options", "Invalid fit options", detail)
        .with_field(format!("options.{field}"))
}

/// Builds and checks the job of a fit request.
/// The job of a validated request: options start from [`FitOptions::default`]
/// (their one home) and take what the request sets. The whole fit, start
/// point included, is validated by the core before it is queued.
pub fn job_spec(
    target: Target,
    trials: Vec<Trial>,
    o: &FitOptionsInput,
    limits: &Limits,
) -> Result<JobSpec, Problem> {
    let defaults = FitOptions::default();
    let likelihood = o.likelihood.unwrap_or(defaults.likelihood);
    let method = o.method.unwrap_or(if trials.is_empty() {
        Method::Measures
    } else {
        Method::Spectral
    });
    let free = o
        .free
        .clone()
        .unwrap_or_else(|| FitOptions::default_free(method, likelihood));
    let lab_filter = match (o.lab_lowpass_hz, o.lab_lowpass_order) {
        (Some(hz), order) => Some(
            LabFilter::declared(hz, order.unwrap_or(DEFAULT_LAB_FILTER_ORDER))
                .map_err(|e| invalid_option("lab_lowpass_hz", format!("options.{e}")))?,
        ),
        (None, Some(_)) => {
            return Err(invalid_option(
                "lab_lowpass_order",
                "options.lab_lowpass_order: give lab_lowpass_hz too (the order alone is no filter)"
                    .into(),
            ));
        }
        (None, None) => None,
    };
    let body = resolve_body(o)?;
    // Without an explicit start, the preset's gains are scaled to the body.
    let mut start = match &o.start {
        Some(s) => s.resolve(),
        None => ParamOverrides::default().resolve().scaled_to(&body),
    };
    if let Some(fixed) = &o.fixed {
        for (k, v) in fixed {
            if free.contains(k) {
                return Err(invalid_option(
                    &format!("fixed.{k}"),
                    format!(
                        "options.fixed.{k}: {k} is also listed in options.free; a parameter is either free or fixed"
                    ),
                ));
            }
            start.set(*k, *v);
        }
    }
    let duration_s = o.duration_s.unwrap_or(defaults.duration_s);
    if !(duration_s.is_finite() && duration_s <= limits.max_duration_s) {
        return Err(invalid_option(
            "duration_s",
            format!(
                "options.duration_s: {duration_s} s is over the {} s a fit may simulate per evaluation",
                limits.max_duration_s
            ),
        ));
    }
    let replicates = o.replicates.unwrap_or(defaults.replicates);
    if replicates == 0 || replicates > limits.max_replicates {
        return Err(invalid_option(
            "replicates",
            format!(
                "options.replicates: {replicates} is outside 1–{}",
                limits.max_replicates
            ),
        ));
    }
    if let Some(m) = o.max_evaluations
        && (m == 0 || m > limits.max_evaluations)
    {
        return Err(invalid_option(
            "max_evaluations",
            format!(
                "options.max_evaluations: {m} is outside 1–{}",
                limits.max_evaluations
            ),
        ));
    }
    let body = match (o.body, o.subject) {
        (Some(_), Some(_)) => {
            return Err(invalid_option(
                "subject",
                "options.subject and options.body both give the body; give one".into(),
            ));
        }
        (Some(b), None) => b,
        (None, Some(s)) => Body::from_height_mass(s.height_m, s.mass_kg)
            .map_err(|e| invalid_option("subject", format!("options.{e}")))?,
        (None, None) => defaults.body,
    };
    if let Some(l) = &o.label {
        if l.chars().count() > 200 {
            return Err(invalid_option(
                "label",
                "options.label: at most 200 characters".into(),
            ));
        }
        // Both stores must keep what one keeps: PostgreSQL refuses NUL.
        if let Some((i, c)) = l.chars().enumerate().find(|(_, c)| c.is_control()) {
            return Err(invalid_option(
                "label",
                format!(
                    "options.label: character {} is a control character (U+{:04X}); use printable text",
                    i + 1,
                    c as u32
                ),
            ));
        }
    }
    let options = FitOptions {
        free,
        start,
        body,
        duration_s,
        seed: o.seed.unwrap_or(defaults.seed),
        objective: o.objective.unwrap_or(defaults.objective),
        profile_kn: o.profile_kn.unwrap_or(defaults.profile_kn),
        replicates,
        max_evaluations: o.max_evaluations,
        method: o.method,
        engine: o.engine,
        band_hz: o.band_hz.unwrap_or_else(|| likelihood.default_band_hz()),
        likelihood,
        lab_filter,
        allow_unidentifiable: o
            .allow_unidentifiable
            .unwrap_or(defaults.allow_unidentifiable),
        ..defaults
    };
    let spec = JobSpec {
        target,
        trials,
        options,
    };
    validate_fit(spec.input(), &spec.options).map_err(Problem::from)?;
    Ok(spec)
}

/// The body of `options.body` or `options.subject` (not both), else the default.
fn resolve_body(o: &FitOptionsInput) -> Result<Body, Problem> {
    match (o.body, o.subject) {
        (Some(_), Some(_)) => Err(invalid_option(
            "subject",
            "options.subject and options.body both give the body; give one".into(),
        )),
        (Some(b), None) => Ok(b),
        (None, Some(s)) => Body::from_height_mass(s.height_m, s.mass_kg)
            .map_err(|e| invalid_option("subject", format!("options.{e}"))),
        (None, None) => Ok(Body::default()),
    }
}

/// Fingerprint of a request for Idempotency-Key comparisons.
pub fn fingerprint(content_type: &str, query: &str, body: &[u8]) -> String {
    let mut h = Sha256::new();
    h.update(content_type.as_bytes());
    h.update([0]);
    h.update(query.as_bytes());
    h.update([0]);
    h.update(body);
    h.finalize().iter().map(|b| format!("{b:02x}")).collect()
}
