//! API keys and the data lifecycle: keys separate labs, the open paths stay
//! open, finished fits go after their retention.

use super::*;
use swayfit::api::{AccessControl, ApiKeys};

const KEYS: &str = "# test keys\nlab-a 7f3a9c2e51b8d4f6a0e9\nlab-b 4b8e1d7c3a9f2e6b5d0c\nops 9d2c7b4e1a8f3c6e0b5a\n";
pub(crate) const TOKEN_A: &str = "7f3a9c2e51b8d4f6a0e9";
pub(crate) const TOKEN_B: &str = "4b8e1d7c3a9f2e6b5d0c";
const TOKEN_OPS: &str = "9d2c7b4e1a8f3c6e0b5a";

/// A service with the test keys; `ops` may read `/metrics`.
pub(crate) async fn keyed_app_with(
    public_metrics: bool,
    configure: impl FnOnce(&mut swayfit::api::ServeConfig),
) -> TestApp {
    TestApp::spawn_configured(1, |cfg| {
        cfg.access = AccessControl {
            keys: Some(ApiKeys::parse(KEYS).expect("keys")),
            public_metrics,
            metrics_labs: vec!["ops".into()],
        };
        configure(cfg);
    })
    .await
}

async fn keyed_app(public_metrics: bool) -> TestApp {
    keyed_app_with(public_metrics, |_| {}).await
}

/// (status, JSON body) of a request with an optional bearer token.
async fn call(
    app: &TestApp,
    method: reqwest::Method,
    path: &str,
    token: Option<&str>,
    body: Option<&serde_json::Value>,
) -> (u16, serde_json::Value) {
    let mut req = app.client.request(method, app.url(path));
    if let Some(t) = token {
        req = req.bearer_auth(t);
    }
    if let Some(b) = body {
        req = req.json(b);
    }
    let r = req.send().await.expect("request");
    (
        r.status().as_u16(),
        r.json().await.unwrap_or(serde_json::Value::Null),
    )
}

#[tokio::test]
async fn without_a_known_key_nothing_but_the_open_paths_answers() {
    let app = keyed_app(false).await;
    for (token, needle) in [
        (None, "needs an API key"),
        (Some("not-a-key-at-all-0000"), "not one this service knows"),
    ] {
        let mut req = app.client.get(app.url("/v1/fits"));
        if let Some(t) = token {
            req = req.bearer_auth(t);
        }
        let r = req.send().await.unwrap();
        assert_eq!(r.status(), 401);
        assert_eq!(r.headers()["content-type"], "application/problem+json");
        assert_eq!(r.headers()["www-authenticate"], "Bearer realm=\"swayfit\"");
        let v: serde_json::Value = r.json().await.unwrap();
        assert_eq!(problem_type(&v), "unauthorized");
        assert!(v["detail"].as_str().unwrap().contains(needle), "{v}");
    }
    // A scheme other than Bearer is no key.
    let r = app
        .client
        .get(app.url("/v1/presets"))
        .basic_auth("lab-a", Some(TOKEN_A))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 401);
    for path in ["/v1/measures", "/v1/expected", "/v1/fits"] {
        let (s, _) = call(
            &app,
            reqwest::Method::POST,
            path,
            None,
            Some(&quick_fit_body(1)),
        )
        .await;
        assert_eq!(s, 401, "{path}");
    }
    let (s, _) = call(&app, reqwest::Method::GET, "/metrics", None, None).await;
    assert_eq!(s, 401, "metrics need a key unless --public-metrics");
    // Its counts cover every lab: a lab's key is refused, the operator's is not.
    let r = app
        .client
        .get(app.url("/metrics"))
        .bearer_auth(TOKEN_B)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 403);
    let v: serde_json::Value = r.json().await.unwrap();
    assert!(
        v["detail"].as_str().unwrap().contains("--metrics-lab"),
        "{v}"
    );
    let r = app
        .client
        .get(app.url("/metrics"))
        .bearer_auth(TOKEN_OPS)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200);
    // Liveness, readiness, the upload page and the API's documents are open.
    for path in ["/healthz", "/readyz", "/", "/openapi.json", "/docs/"] {
        let r = app.client.get(app.url(path)).send().await.unwrap();
        assert_eq!(r.status(), 200, "{path}");
    }
    let open = keyed_app(true).await;
    let r = open.client.get(open.url("/metrics")).send().await.unwrap();
    assert_eq!(r.status(), 200, "--public-metrics");
}

#[tokio::test]
async fn a_fit_belongs_to_its_keys_lab() {
    let app = keyed_app(false).await;
    let (s, v) = call(
        &app,
        reqwest::Method::POST,
        "/v1/fits",
        Some(TOKEN_A),
        Some(&quick_fit_body(3)),
    )
    .await;
    assert_eq!(s, 202, "{v}");
    let id = v["id"].as_str().unwrap().to_string();
    let fit = format!("/v1/fits/{id}");
    // Lab A follows it to the end.
    let t = Instant::now();
    loop {
        let (s, v) = call(&app, reqwest::Method::GET, &fit, Some(TOKEN_A), None).await;
        assert_eq!(s, 200);
        if v["status"] == "succeeded" {
            break;
        }
        assert!(t.elapsed() < Duration::from_secs(60), "{v}");
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    // Lab B gets the answer an unknown id gets, on every route of the fit.
    for (method, path) in [
        (reqwest::Method::GET, fit.clone()),
        (reqwest::Method::GET, format!("{fit}/report")),
        (reqwest::Method::GET, format!("{fit}/events")),
        (reqwest::Method::POST, format!("{fit}/cancel")),
        (reqwest::Method::DELETE, fit.clone()),
    ] {
        let (s, v) = call(&app, method.clone(), &path, Some(TOKEN_B), None).await;
        assert_eq!(s, 404, "{method} {path}: {v}");
        assert_eq!(problem_type(&v), "not-found");
    }
    let (_, list_b) = call(&app, reqwest::Method::GET, "/v1/fits", Some(TOKEN_B), None).await;
    assert_eq!(list_b["fits"].as_array().unwrap().len(), 0, "{list_b}");
    let (_, list_a) = call(&app, reqwest::Method::GET, "/v1/fits", Some(TOKEN_A), None).await;
    assert_eq!(list_a["fits"][0]["id"], id.as_str());
    let table = app
        .client
        .get(app.url("/v1/fits?format=csv"))
        .bearer_auth(TOKEN_B)
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    assert!(!table.contains(&id), "{table}");
    // One Idempotency-Key in two labs makes two fits.
    let mut ids = Vec::new();
    for token in [TOKEN_A, TOKEN_B] {
        let r = app
            .client
            .post(app.url("/v1/fits"))
            .bearer_auth(token)
            .header("idempotency-key", "same-key")
            .json(&quick_fit_body(4))
            .send()
            .await
            .unwrap();
        assert_eq!(r.status(), 202);
        let v: serde_json::Value = r.json().await.unwrap();
        ids.push(v["id"].as_str().unwrap().to_string());
    }
    assert_ne!(ids[0], ids[1]);
    // The owner deletes it.
    let (s, _) = call(&app, reqwest::Method::DELETE, &fit, Some(TOKEN_A), None).await;
    assert_eq!(s, 204);
}

#[tokio::test]
async fn finished_fits_are_deleted_after_their_retention() {
    // 0.00003 days is 2.6 s; the sweep runs every second.
    let app = TestApp::spawn_configured(1, |cfg| {
        cfg.retention =
            Some(swayfit::jobs::RetentionPolicy::from_days(0.00003).expect("retention"));
    })
    .await;
    let r = app.post_json("/v1/fits", &quick_fit_body(5)).await;
    assert_eq!(r.status(), 202);
    let v: serde_json::Value = r.json().await.unwrap();
    let id = v["id"].as_str().unwrap().to_string();
    let done = app.wait_finished(&id, Duration::from_secs(60)).await;
    assert_eq!(done["status"], "succeeded", "{done}");
    let finished = Instant::now();
    loop {
        let (s, _) = app.get_json(&format!("/v1/fits/{id}")).await;
        if s == 404 {
            break;
        }
        assert_eq!(s, 200);
        assert!(
            finished.elapsed() < Duration::from_secs(20),
            "still there after 20 s"
        );
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
    // Not before its time (2.6 s, less the poll's lag).
    assert!(
        finished.elapsed() > Duration::from_secs(2),
        "{:?}",
        finished.elapsed()
    );
}
