//! Simulations, presets, health, metrics, the docs and the OpenAPI document.

use super::*;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn simulations_presets_health_metrics_docs() {
    let app = TestApp::spawn(1).await;
    let r = app
        .post_json(
            "/v1/simulations",
            &serde_json::json!({"duration_s": 30.0, "seed": 2}),
        )
        .await;
    assert_eq!(r.status(), 200);
    let v: serde_json::Value = r.json().await.unwrap();
    assert_eq!(v["cop_ap_mm"].as_array().unwrap().len(), 3000);
    assert!(v["measures"]["MV"].as_f64().unwrap() > 0.0);
    let r = app
        .client
        .post(app.url("/v1/simulations"))
        .header("accept", "text/csv")
        .json(&serde_json::json!({"duration_s": 10.0}))
        .send()
        .await
        .unwrap();
    let text = r.text().await.unwrap();
    assert!(text.starts_with("time_s,cop_ap_mm,com_ap_mm\n"));
    assert_eq!(text.lines().count(), 1001);
    let r = app
        .post_json("/v1/simulations", &serde_json::json!({"duration_s": 1e6}))
        .await;
    assert_eq!(r.status(), 422);

    let (s, v) = app.get_json("/v1/presets").await;
    assert_eq!(s, 200);
    assert_eq!(v["presets"]["center-normal"]["kp"], 16.7);
    assert_eq!(v["presets"]["elderly"]["kn"], 693.0);
    assert_eq!(app.get_json("/healthz").await.0, 200);
    assert_eq!(app.get_json("/readyz").await.0, 200);
    let m = app.get_text("/metrics").await;
    assert!(m.contains("swayfit_queue_depth"), "{m}");
    assert!(m.contains("swayfit_fits_running"));
    let (s, v) = app.get_json("/openapi.json").await;
    assert_eq!(s, 200);
    assert!(v["paths"]["/v1/fits"].is_object());
    let r = app.client.get(app.url("/docs/")).send().await.unwrap();
    assert_eq!(r.status(), 200);
    assert!(r.text().await.unwrap().contains("swagger"));
}

#[test]
fn committed_openapi_matches_the_code() {
    let generated = swayfit::api::openapi_json();
    let path = format!("{}/openapi/openapi.json", env!("CARGO_MANIFEST_DIR"));
    let committed = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(
        committed.trim_end() == generated.trim_end(),
        "openapi/openapi.json is stale: run `cargo run -- openapi > openapi/openapi.json`"
    );
    let doc: serde_json::Value = serde_json::from_str(&generated).unwrap();
    for (path, ops) in doc["paths"].as_object().unwrap() {
        for (method, op) in ops.as_object().unwrap() {
            for (code, resp) in op["responses"].as_object().unwrap() {
                assert!(
                    resp["description"].as_str().is_some_and(|d| !d.is_empty()),
                    "{method} {path} {code} has no description"
                );
            }
        }
    }
    // Every reference resolves (a query parameter's enum is not registered
    // by its route: a generated client drops the whole operation otherwise).
    let schemas = doc["components"]["schemas"].as_object().unwrap();
    for r in generated.split("\"$ref\":").skip(1) {
        let target = r.trim_start().trim_start_matches('"');
        let target = &target[..target.find('"').unwrap()];
        let name = target.trim_start_matches("#/components/schemas/");
        assert!(schemas.contains_key(name), "{target} does not resolve");
    }
    for (name, schema) in doc["components"]["schemas"].as_object().unwrap() {
        assert!(
            schema.get("example").is_some() || schema.get("examples").is_some(),
            "schema {name} has no example"
        );
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn metrics_are_described_and_cors_is_off_unless_configured() {
    let app = TestApp::spawn(1).await;
    let text = app.get_text("/metrics").await;
    for name in [
        "swayfit_queue_depth",
        "swayfit_fits_running",
        "swayfit_fitting_threads_busy",
    ] {
        assert!(text.contains(&format!("# HELP {name} ")), "{name}: {text}");
    }
    let origin = "https://lab.example.org";
    let r = app
        .client
        .get(app.url("/healthz"))
        .header("origin", origin)
        .send()
        .await
        .unwrap();
    assert!(r.headers().get("access-control-allow-origin").is_none());

    let app = TestApp::spawn_cors(1, 10, &[origin]).await;
    let r = app
        .client
        .get(app.url("/healthz"))
        .header("origin", origin)
        .send()
        .await
        .unwrap();
    assert_eq!(r.headers()["access-control-allow-origin"], origin);
    let r = app
        .client
        .get(app.url("/healthz"))
        .header("origin", "https://elsewhere.example")
        .send()
        .await
        .unwrap();
    assert!(r.headers().get("access-control-allow-origin").is_none());
}

/// The pages and the API answers carry the browser's security headers; an
/// open service's document declares no API-key scheme.
#[tokio::test]
async fn answers_carry_security_headers_and_an_open_document_asks_no_key() {
    let app = TestApp::spawn(1).await;
    for path in ["/", "/healthz", "/v1/presets", "/docs/"] {
        let r = app.client.get(app.url(path)).send().await.unwrap();
        let h = r.headers();
        assert_eq!(h["x-content-type-options"], "nosniff", "{path}");
        assert_eq!(h["x-frame-options"], "SAMEORIGIN", "{path}");
        assert_eq!(h["referrer-policy"], "no-referrer", "{path}");
        let csp = h["content-security-policy"].to_str().unwrap();
        assert!(csp.contains("frame-ancestors 'self'"), "{path}: {csp}");
    }
    let (_, doc) = app.get_json("/openapi.json").await;
    assert!(
        doc["components"]["securitySchemes"].is_null(),
        "{}",
        doc["components"]["securitySchemes"]
    );
    let text = doc.to_string();
    assert!(
        !text.contains("\"security\""),
        "an open service's document asks for a key"
    );
}

/// A seed beyond 2⁵³ − 1 (what a JSON client cannot carry exactly) is
/// refused where the schema says so.
#[tokio::test]
async fn seeds_beyond_json_integers_are_refused() {
    let app = TestApp::spawn(1).await;
    let r = app
        .post_json(
            "/v1/simulations",
            &serde_json::json!({"duration_s": 10.0, "seed": 9_223_372_036_854_775_808u64}),
        )
        .await;
    assert_eq!(r.status(), 422);
    let v: serde_json::Value = r.json().await.unwrap();
    assert_eq!(v["field"], "seed", "{v}");
    let r = app
        .post_json(
            "/v1/fits",
            &serde_json::json!({"target": {"measures": {"RMS": 2.8}}, "options": {"seed": 9_007_199_254_740_992u64}}),
        )
        .await;
    assert_eq!(r.status(), 422);
    let v: serde_json::Value = r.json().await.unwrap();
    assert_eq!(v["field"], "options.seed", "{v}");
}
