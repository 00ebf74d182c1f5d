//! The OpenAPI document (committed as `openapi/openapi.json`, drift-tested):
//! its info and tags here, its paths from the routes themselves.

use utoipa::OpenApi;

#[derive(OpenApi)]
#[openapi(
    info(title = "swayfit", description = "Fits a model of human postural control (Maurer & Peterka 2005) to centre-of-pressure sway: sway measures of recordings, queued parameter fits with per-measure residuals and uncertainty, simulations, and the model's expected measures."),
    components(schemas(crate::recording::TimeUnits)),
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
    with_api_keys(super::routes().split_for_parts().1)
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
