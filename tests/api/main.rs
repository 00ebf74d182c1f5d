//! The HTTP API against a real server on a loopback port: one test binary,
//! a module per resource.

#[path = "../common/mod.rs"]
mod common;
#[path = "../common/lab_day.rs"]
mod day_files;

mod access;
mod bounded;
mod comparisons;
mod expected;
mod fits;
mod groups;
mod honest;
mod lab;
mod lab_day;
mod limits;
mod measures;
mod meta;
mod norms;
mod report;
mod sessions;
mod spectral;

pub(crate) use common::{TestApp, long_fit_body, quick_fit_body, real_recording, simulated_csv};
pub(crate) use std::time::{Duration, Instant};

fn problem_type(v: &serde_json::Value) -> &str {
    v["type"]
        .as_str()
        .unwrap_or("")
        .trim_start_matches("urn:swayfit:problem:")
}

/// POSTs a raw body with an optional Content-Type: (status, content type, JSON body).
async fn post_raw(
    app: &TestApp,
    path: &str,
    content_type: Option<&str>,
    body: impl Into<reqwest::Body>,
) -> (u16, String, serde_json::Value) {
    let mut req = app.client.post(app.url(path)).body(body);
    if let Some(ct) = content_type {
        req = req.header("content-type", ct);
    }
    let r = req.send().await.expect("request");
    let status = r.status().as_u16();
    let ct = r
        .headers()
        .get("content-type")
        .and_then(|v| v.to_str().ok())
        .unwrap_or("")
        .to_string();
    (
        status,
        ct,
        r.json().await.unwrap_or(serde_json::Value::Null),
    )
}

async fn post_csv(
    app: &TestApp,
    path: &str,
    body: impl Into<reqwest::Body>,
) -> (u16, String, serde_json::Value) {
    post_raw(app, path, Some("text/csv"), body).await
}

/// A fit of the shared recording `file` under `query`, waited for: its id.
async fn fitted(app: &TestApp, file: &str, query: &str) -> String {
    let (status, _, fit) = post_csv(app, &format!("/v1/fits?{query}"), real_recording(file)).await;
    assert_eq!(status, 202, "{fit}");
    let id = fit["id"].as_str().unwrap().to_string();
    let done = app.wait_finished(&id, Duration::from_secs(120)).await;
    assert_eq!(done["status"], "succeeded", "{done}");
    id
}
