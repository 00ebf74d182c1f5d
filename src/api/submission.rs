//! Extractors of `POST /v1/fits`: the fit request in any accepted body
//! (JSON measures, a CSV recording with options in the query, or multipart
//! trials with an options part) as the core's `FitRequest`, checked by the
//! core's front door into a plan, and the `Idempotency-Key` header. Their
//! rejections are problems.

use super::dto::{FitOverrides, FitQuery, FitRequest, RecordingOptions};
use super::input::{self, BodyKind};
use super::problem::Problem;
use super::problem::kind;
use super::{AppState, blocking};
use crate::fit::{FitSource, FitSummary, PlannedFit, TrialUpload, parse_band_hz};
use crate::jobs::JobSpec;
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
        request: crate::fit::FitRequest,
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
    let request = crate::fit::FitRequest {
        source: FitSource::Measures(r.target),
        reading: RecordingOptions::default(),
        overrides: r.options,
    };
    FitSubmission::planned(request, state, fingerprint).await
}

impl FitQuery {
    /// The reading options and the fit options a CSV upload's query carries.
    fn split(self) -> Result<(RecordingOptions, FitOverrides), Problem> {
        let band_hz = self
            .band_hz
            .as_deref()
            .map(|b| {
                parse_band_hz(b)
                    .map_err(|e| Problem::of(kind::INVALID_QUERY, e).with_field("band_hz"))
            })
            .transpose()?;
        let fit = FitOverrides {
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
                (Some(height_m), Some(mass_kg)) => Some(crate::fit::Subject { height_m, mass_kg }),
                (None, None) => None,
                _ => {
                    return Err(Problem::of(
                        kind::INVALID_QUERY,
                        "give both height_m and mass_kg, or neither",
                    )
                    .with_field("height_m"));
                }
            },
            ..FitOverrides::default()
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
    let (reading, overrides) = q.split()?;
    let request = crate::fit::FitRequest {
        source: FitSource::Recordings(vec![TrialUpload {
            name: "recording".to_string(),
            bytes: body.to_vec(),
        }]),
        reading,
        overrides,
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
    let request = crate::fit::FitRequest {
        source: FitSource::Recordings(up.recordings),
        reading: o.recording,
        overrides: o.fit,
    };
    FitSubmission::planned(request, state, fingerprint).await
}

#[cfg(test)]
mod tests {
    use super::*;
    use utoipa::IntoParams;

    fn keys<T: serde::Serialize + Default>() -> Vec<String> {
        match serde_json::to_value(T::default()) {
            Ok(serde_json::Value::Object(m)) => m.keys().cloned().collect(),
            other => panic!("not an object: {other:?}"),
        }
    }

    /// The query string is the one body whose spelling is its own (flat,
    /// comma-separated lists): every fit option that fits in a query has a
    /// query parameter, and every query parameter is a fit or reading option.
    #[test]
    fn the_query_spells_every_scalar_fit_option() {
        let query: Vec<String> = FitQuery::into_params(|| None)
            .into_iter()
            .map(|p| p.name)
            .collect();
        let objects = ["fixed", "start", "body", "subject"];
        for k in keys::<FitOverrides>() {
            if !objects.contains(&k.as_str()) {
                assert!(query.contains(&k), "fit option {k} has no query parameter");
            }
        }
        let fit = keys::<FitOverrides>();
        let reading = keys::<RecordingOptions>();
        for q in &query {
            let known = fit.contains(q)
                || reading.contains(q)
                || ["height_m", "mass_kg"].contains(&q.as_str());
            assert!(
                known,
                "query parameter {q} is neither a fit nor a reading option"
            );
        }
    }

    /// Every query parameter reaches the options it names.
    #[test]
    fn a_query_with_every_parameter_sets_every_option() {
        let raw = "column=COPx&units=cm&time_units=ms&rate=100&fill_gaps=true&protocol=matched&segment_s=20\
            &lowpass_hz=5&free=kp,kn&measures=RMS,MV&seed=3&duration_s=100&replicates=2&objective=relative\
            &profile_kn=false&max_evaluations=50&method=measures&engine=simulation&likelihood=whittle\
            &band_hz=0.1,4&lab_lowpass_hz=10&lab_lowpass_order=2&allow_unidentifiable=true&label=x\
            &height_m=1.7&mass_kg=70";
        let q: FitQuery = input::query(Some(raw)).unwrap();
        let (reading, fit) = q.split().unwrap();
        let unset = |v: serde_json::Value| -> Vec<String> {
            v.as_object()
                .unwrap()
                .iter()
                .filter(|(_, v)| v.is_null())
                .map(|(k, _)| k.clone())
                .collect()
        };
        assert_eq!(
            unset(serde_json::to_value(&reading).unwrap()),
            Vec::<String>::new()
        );
        assert_eq!(
            unset(serde_json::to_value(&fit).unwrap()),
            ["fixed", "start", "body"].map(String::from).to_vec()
        );
    }
}
