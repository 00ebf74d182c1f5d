//! The OpenAPI document (committed as `openapi/openapi.json`, drift-tested):
//! its info and tags here, its paths from the routes themselves.

use utoipa::OpenApi;

#[derive(OpenApi)]
#[openapi(
    info(title = "swayfit", description = "Fits a model of human postural control (Maurer & Peterka 2005) to centre-of-pressure sway: sway measures of recordings, queued parameter fits with per-measure residuals and uncertainty, simulations, and the model's expected measures."),
    components(schemas(
        crate::recording::TimeUnits,
        crate::recording::MomentUnits,
        crate::recording::PlateAxes,
        crate::recording::Piece,
        crate::recording::TrialPiece,
        crate::measures::Detrend,
        crate::norms::Sex,
        crate::norms::Vision,
        crate::norms::Surface
    )),
    tags(
        (name = "measures", description = "Sway measures of recordings"),
        (name = "fits", description = "Queued parameter fits"),
        (name = "simulations", description = "Model simulations"),
        (name = "model", description = "Presets, expected measures and their sensitivity, without simulation"),
        (name = "operations", description = "Health and metrics"),
    )
)]
pub struct ApiDoc;

/// The whole document: the info and tags above, and the paths of the routes
/// as [`super::routes`] registers them.
pub fn openapi() -> utoipa::openapi::OpenApi {
    with_flat_fit_options(with_code_bounds(with_api_keys(
        super::routes().split_for_parts().1,
    )))
}

/// The fit options a CSV upload takes in its query, one parameter per name
/// of the core's flat spelling ([`crate::request::FlatOptions::names`]), each
/// with its JSON property's schema and description (`FitOptionsInput`, and
/// `Subject` for `height_m`/`mass_kg`); lists comma-separated. The reading
/// options come from `RecordingOptions` in the route's own `params`.
fn with_flat_fit_options(mut doc: utoipa::openapi::OpenApi) -> utoipa::openapi::OpenApi {
    use utoipa::openapi::path::{Parameter, ParameterIn, ParameterStyle};
    use utoipa::openapi::{RefOr, Required, Schema};
    let property = |component: &str, name: &str| -> Option<serde_json::Value> {
        let schemas = &doc.components.as_ref()?.schemas;
        let Some(RefOr::T(Schema::Object(o))) = schemas.get(component) else {
            return None;
        };
        serde_json::to_value(o.properties.get(name)?).ok()
    };
    let mut parameters = Vec::new();
    for name in crate::request::FlatOptions::names() {
        let Some(mut schema) = property("FitOptionsInput", name).or(property("Subject", name))
        else {
            continue;
        };
        let description = take_description(&mut schema);
        let schema = without_null(schema);
        let is_list = schema["type"] == "array";
        let Ok(schema) = serde_json::from_value::<RefOr<Schema>>(schema) else {
            continue;
        };
        let mut p = Parameter::new(name);
        p.parameter_in = ParameterIn::Query;
        p.required = Required::False;
        p.description = description;
        p.schema = Some(schema);
        if is_list {
            p.style = Some(ParameterStyle::Form);
            p.explode = Some(false);
        }
        parameters.push(RefOr::T(p));
    }
    let operation = doc
        .paths
        .paths
        .get_mut("/v1/fits")
        .and_then(|item| item.post.as_mut());
    if let Some(op) = operation {
        let existing = op.parameters.get_or_insert_with(Vec::new);
        let at = existing
            .iter()
            .position(|p| matches!(p, RefOr::T(p) if p.parameter_in == ParameterIn::Header))
            .unwrap_or(existing.len());
        existing.splice(at..at, parameters);
    }
    doc
}

/// A property schema without its `null` (an absent parameter is the unset option).
fn without_null(mut schema: serde_json::Value) -> serde_json::Value {
    if let Some(types) = schema["type"].as_array() {
        let kept: Vec<serde_json::Value> = types.iter().filter(|t| *t != "null").cloned().collect();
        schema["type"] = match kept.as_slice() {
            [one] => one.clone(),
            _ => serde_json::Value::Array(kept),
        };
    }
    let one_of = schema["oneOf"].as_array().map(|alternatives| {
        alternatives
            .iter()
            .filter(|a| a["type"] != "null")
            .cloned()
            .collect::<Vec<_>>()
    });
    match one_of {
        Some(mut kept) if kept.len() == 1 => kept.remove(0),
        _ => schema,
    }
}

/// A property schema's description (its own, or its `oneOf` reference's),
/// taken out of it to become the parameter's.
fn take_description(schema: &mut serde_json::Value) -> Option<String> {
    let own = schema.as_object_mut().and_then(|m| m.remove("description"));
    let inner = schema["oneOf"]
        .as_array_mut()
        .into_iter()
        .flatten()
        .find_map(|s| s.as_object_mut().and_then(|m| m.remove("description")));
    own.or(inner).and_then(|d| d.as_str().map(str::to_string))
}

/// A bound of the document: a schema's property (or an operation's query
/// parameter), its inclusive range and whether it is an integer.
pub(crate) struct Bound {
    pub schema: &'static str,
    pub property: String,
    pub range: [f64; 2],
    pub integer: bool,
}

/// Every bound the document states, from the code that enforces it: the
/// parameters' ranges, the body's, the subject's, the lab filter's and the
/// service's limits. Nothing in the schema derives states a bound of its own.
pub(crate) fn code_bounds() -> Vec<Bound> {
    use crate::measures::{MAX_LAB_FILTER_ORDER, MAX_LAB_LOWPASS_HZ};
    use crate::model::{
        Body, MIN_DURATION_S, ParamName, SUBJECT_HEIGHT_RANGE_M, SUBJECT_MASS_RANGE_KG,
    };
    let bound = |schema, property: &str, range: [f64; 2], integer| Bound {
        schema,
        property: property.to_string(),
        range,
        integer,
    };
    let mut out = Vec::new();
    for schema in ["ParamsInput", "ControlParams"] {
        for p in ParamName::ALL {
            out.push(bound(schema, p.as_str(), p.range(), false));
        }
    }
    for (field, lo, hi) in Body::RANGES {
        let property = field.trim_start_matches("body.");
        out.push(bound("Body", property, [lo, hi], false));
    }
    out.push(bound("Subject", "height_m", SUBJECT_HEIGHT_RANGE_M, false));
    out.push(bound("Subject", "mass_kg", SUBJECT_MASS_RANGE_KG, false));
    let fit = super::Limits::default().fit;
    let options = "FitOptionsInput";
    out.push(bound(
        options,
        "duration_s",
        [MIN_DURATION_S, fit.max_duration_s],
        false,
    ));
    out.push(bound(
        options,
        "replicates",
        [1.0, fit.max_replicates as f64],
        true,
    ));
    out.push(bound(
        options,
        "max_evaluations",
        [1.0, fit.max_evaluations as f64],
        true,
    ));
    out.push(bound(
        options,
        "lab_lowpass_hz",
        [0.0, MAX_LAB_LOWPASS_HZ],
        false,
    ));
    out.push(bound(
        options,
        "lab_lowpass_order",
        [1.0, f64::from(MAX_LAB_FILTER_ORDER)],
        true,
    ));
    // A seed a JSON client can say exactly (an f64 holds integers to 2^53).
    let seed = [0.0, crate::model::MAX_SEED as f64];
    out.push(bound(options, "seed", seed, true));
    out.push(bound("SimulationRequest", "seed", seed, true));
    let limits = super::Limits::default();
    out.push(bound(
        "GET /v1/fits",
        "page_size",
        [1.0, limits.max_page_size as f64],
        true,
    ));
    out
}

/// The document with [`code_bounds`] set on its schemas and parameters.
fn with_code_bounds(mut doc: utoipa::openapi::OpenApi) -> utoipa::openapi::OpenApi {
    use utoipa::Number;
    use utoipa::openapi::{RefOr, Schema};
    let number = |v: f64, integer: bool| {
        if integer {
            Number::UInt(v as usize)
        } else {
            Number::Float(v)
        }
    };
    let set = |schema: &mut RefOr<Schema>, b: &Bound| {
        if let RefOr::T(Schema::Object(o)) = schema {
            o.minimum = Some(number(b.range[0], b.integer));
            o.maximum = Some(number(b.range[1], b.integer));
        }
    };
    let bounds = code_bounds();
    if let Some(components) = doc.components.as_mut() {
        for b in &bounds {
            if let Some(RefOr::T(Schema::Object(o))) = components.schemas.get_mut(b.schema)
                && let Some(property) = o.properties.get_mut(&b.property)
            {
                set(property, b);
            }
        }
    }
    for b in &bounds {
        let Some(path) = b.schema.strip_prefix("GET ") else {
            continue;
        };
        let parameters = doc
            .paths
            .paths
            .get_mut(path)
            .and_then(|item| item.get.as_mut())
            .and_then(|op| op.parameters.as_mut());
        for p in parameters.into_iter().flatten() {
            let RefOr::T(p) = p else { continue };
            if p.name == b.property
                && let Some(schema) = p.schema.as_mut()
            {
                set(schema, b);
            }
        }
    }
    doc
}

/// Name of the bearer scheme in the document.
const API_KEY_SCHEME: &str = "api_key";

/// Declares the bearer key and, on every operation that is not open
/// ([`super::auth::is_open`]), its requirement and the 401 answer.
pub(crate) fn with_api_keys(mut doc: utoipa::openapi::OpenApi) -> utoipa::openapi::OpenApi {
    use utoipa::openapi::security::{
        HttpAuthScheme, HttpBuilder, SecurityRequirement, SecurityScheme,
    };
    use utoipa::openapi::{ContentBuilder, Ref, ResponseBuilder};
    doc.components
        .get_or_insert_with(Default::default)
        .add_security_scheme(
            API_KEY_SCHEME,
            SecurityScheme::Http(
                HttpBuilder::new()
                    .scheme(HttpAuthScheme::Bearer)
                    .description(Some(
                        "A lab's API key (`Authorization: Bearer TOKEN`), needed when the service runs with --api-key-file; a fit is seen only with a key of the lab that created it.",
                    ))
                    .build(),
            ),
        );
    let unauthorized = ResponseBuilder::new()
        .description("No API key, or one this service does not know (with a WWW-Authenticate: Bearer header)")
        .content(
            "application/problem+json",
            ContentBuilder::new()
                .schema(Some(Ref::from_schema_name("Problem")))
                .build(),
        )
        .build();
    let open = super::auth::AccessControl::default();
    for (path, item) in doc.paths.paths.iter_mut() {
        if super::auth::is_open(path, &open) {
            continue;
        }
        let ops = [
            &mut item.get,
            &mut item.post,
            &mut item.put,
            &mut item.delete,
            &mut item.patch,
        ];
        for op in ops.into_iter().flatten() {
            op.security = Some(vec![SecurityRequirement::new(
                API_KEY_SCHEME,
                Vec::<String>::new(),
            )]);
            op.responses
                .responses
                .insert("401".into(), unauthorized.clone().into());
        }
    }
    doc
}

/// The document as pretty JSON (what `swayfit openapi` prints).
pub fn openapi_json() -> String {
    openapi().to_pretty_json().unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each bound the document states is the code's, and the code's are all
    /// there: a range changed in the code changes the document.
    #[test]
    fn the_documents_bounds_are_the_codes() {
        let doc: serde_json::Value = serde_json::from_str(&openapi_json()).unwrap();
        let mut stated = Vec::new();
        collect_bounds(&doc, "", &mut stated);
        let mut expected: Vec<(String, f64, f64)> = code_bounds()
            .into_iter()
            .map(|b| (b.property, b.range[0], b.range[1]))
            .collect();
        for e in &expected {
            assert!(stated.contains(e), "{e:?} is not in the document");
        }
        for s in &stated {
            assert!(
                expected.contains(s),
                "{s:?} in the document has no home in the code"
            );
        }
        // A fit option's bound is stated twice: on its JSON property and on
        // its query parameter.
        stated.sort_by(|a, b| a.partial_cmp(b).unwrap());
        stated.dedup();
        expected.sort_by(|a, b| a.partial_cmp(b).unwrap());
        expected.dedup();
        assert_eq!(stated.len(), expected.len(), "{stated:?}");
    }

    /// (property or parameter name, minimum, maximum) of every bounded
    /// schema under `v`, which sits under the name `key`.
    fn collect_bounds(v: &serde_json::Value, key: &str, out: &mut Vec<(String, f64, f64)>) {
        match v {
            serde_json::Value::Object(m) => {
                if let (Some(lo), Some(hi)) = (m.get("minimum"), m.get("maximum")) {
                    out.push((key.to_string(), lo.as_f64().unwrap(), hi.as_f64().unwrap()));
                }
                // A parameter: its schema is bounded under its name.
                let parameter = m.get("name").and_then(|n| n.as_str());
                for (k, child) in m {
                    let under = match (parameter, k.as_str()) {
                        (Some(name), "schema") => name,
                        _ => k.as_str(),
                    };
                    collect_bounds(child, under, out);
                }
            }
            serde_json::Value::Array(a) => {
                for child in a {
                    collect_bounds(child, key, out);
                }
            }
            _ => {}
        }
    }
}
