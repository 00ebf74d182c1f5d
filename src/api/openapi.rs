//! The OpenAPI document (committed as `openapi/openapi.json`, drift-tested).

use utoipa::OpenApi;

#[derive(OpenApi)]
#[openapi(
    info(title = "swayfit", description = "Fits a model of human postural control (Maurer & Peterka 2005) to centre-of-pressure sway: sway measures of recordings, queued parameter fits with per-measure residuals and uncertainty, simulations."),
    paths(
        super::measures::post_measures,
        super::fits::create_fit,
        super::fits::list_fits,
        super::fits::get_fit,
        super::fits::cancel_fit,
        super::fits::delete_fit,
        super::fits::fit_events,
        super::simulations::post_simulation,
        super::meta::presets,
        super::meta::healthz,
        super::meta::readyz,
        super::meta::metrics,
    ),
    tags(
        (name = "measures", description = "Sway measures of recordings"),
        (name = "fits", description = "Queued parameter fits"),
        (name = "simulations", description = "Model simulations"),
        (name = "model", description = "Presets"),
        (name = "operations", description = "Health and metrics"),
    )
)]
pub struct ApiDoc;

/// The document as pretty JSON (what `swayfit openapi` prints).
pub fn openapi_json() -> String {
    ApiDoc::openapi().to_pretty_json().unwrap_or_default()
}
