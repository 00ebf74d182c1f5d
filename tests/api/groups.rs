//! `POST /v1/groups`: group effects over stored fits named with their subjects.

use super::{Duration, TestApp, post_csv, problem_type, real_recording, simulated_csv};

async fn fitted(app: &TestApp, body: String, vision: &str) -> String {
    let (status, _, fit) = post_csv(
        app,
        &format!("/v1/fits?vision={vision}&surface=firm&age=30&sex=female"),
        body,
    )
    .await;
    assert_eq!(status, 202, "{fit}");
    let id = fit["id"].as_str().unwrap().to_string();
    let done = app.wait_finished(&id, Duration::from_secs(120)).await;
    assert_eq!(done["status"], "succeeded", "{done}");
    id
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_study_of_stored_fits_gives_its_effects_and_names_what_is_wrong() {
    let app = TestApp::spawn(2).await;
    let mut trials = Vec::new();
    for (subject, open, closed) in [
        (
            "A",
            real_recording("BDS00001.txt"),
            real_recording("BDS00004.txt"),
        ),
        (
            "B",
            real_recording("BDS00037.txt"),
            real_recording("BDS00007.txt"),
        ),
        ("C", simulated_csv(60.0, 1), simulated_csv(60.0, 2)),
    ] {
        for (body, vision) in [(open, "open"), (closed, "closed")] {
            let id = fitted(&app, body, vision).await;
            trials.push(serde_json::json!({"fit": id, "subject": subject}));
        }
    }
    let request = serde_json::json!({"trials": trials, "effects": ["vision"]});
    let r = app.post_json("/v1/groups", &request).await;
    assert_eq!(r.status(), 200);
    let g: serde_json::Value = r.json().await.unwrap();
    let quantities = g["quantities"].as_array().unwrap();
    let kn = quantities
        .iter()
        .find(|q| q["quantity"] == "kn")
        .expect("kn");
    assert_eq!(kn["n_subjects"], 3);
    assert_eq!(kn["n_trials"], 6);
    assert_eq!(kn["effects"][0]["effect"], "vision: closed / open");
    let csv = app
        .post_json("/v1/groups?format=csv", &request)
        .await
        .text()
        .await
        .unwrap();
    assert!(csv.starts_with(&swayfit::report::EFFECT_COLUMNS.join(",")));
    assert_eq!(csv.lines().count(), 1 + quantities.len());

    let first = trials[0]["fit"].as_str().unwrap();
    let unknown = "0191f7a2-6c1e-7d3a-9b1e-2f4c5d6e7f80";
    let cases = [
        (
            serde_json::json!({"trials": [], "effects": ["vision"]}),
            422,
            "trials",
        ),
        (
            serde_json::json!({"trials": [trials[0]], "effects": []}),
            422,
            "effects",
        ),
        (
            serde_json::json!({"trials": [trials[0], trials[0]], "effects": ["vision"]}),
            422,
            "trials[1].fit",
        ),
        (
            serde_json::json!({"trials": [{"fit": unknown, "subject": "A"}], "effects": ["vision"]}),
            404,
            "trials[0].fit",
        ),
        (
            serde_json::json!({"trials": [{"fit": first, "subject": ""}], "effects": ["vision"]}),
            422,
            "trials[0].subject",
        ),
        // Every trial eyes open on firm ground: no surface effect to estimate.
        (
            serde_json::json!({"trials": trials, "effects": ["surface"]}),
            422,
            "trials",
        ),
    ];
    for (body, status, field) in cases {
        let r = app.post_json("/v1/groups", &body).await;
        assert_eq!(r.status().as_u16(), status, "{body}");
        let p: serde_json::Value = r.json().await.unwrap();
        assert_eq!(p["field"], field, "{p}");
    }
    let r = app
        .post_json(
            "/v1/groups",
            &serde_json::json!({"trials": trials, "effects": ["colour"]}),
        )
        .await;
    assert_eq!(r.status().as_u16(), 422);
    let p: serde_json::Value = r.json().await.unwrap();
    assert_eq!(problem_type(&p), "invalid-request", "{p}");
    assert!(
        p["detail"]
            .as_str()
            .unwrap()
            .contains("unknown variant `colour`, expected one of `vision`, `surface`, `sex`"),
        "{p}"
    );
}
