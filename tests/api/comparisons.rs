//! `POST /v1/comparisons`: two visits of stored fits compared.

use super::{TestApp, fitted, problem_type};

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn two_visits_of_stored_fits_compare_per_condition_against_the_mdc() {
    let app = TestApp::spawn(2).await;
    let body = "height_m=1.575&mass_kg=54.2&surface=firm";
    let a = fitted(&app, "BDS00001.txt", &format!("{body}&vision=open")).await;
    // The same trial again: every ratio is exactly 1, inside every MDC.
    let b = fitted(&app, "BDS00001.txt", &format!("{body}&vision=open")).await;
    let closed = fitted(&app, "BDS00004.txt", &format!("{body}&vision=closed")).await;
    let request = serde_json::json!({
        "first": [a], "second": [b, closed], "first_label": "March", "second_label": "September"
    });
    let r = app.post_json("/v1/comparisons", &request).await;
    assert_eq!(r.status(), 200);
    let c: serde_json::Value = r.json().await.unwrap();
    let changes = c["changes"].as_array().unwrap();
    assert!(!changes.is_empty(), "{c}");
    let table = swayfit::norms::NormsTable::bundled();
    for ch in changes {
        assert_eq!(ch["vision"], "open");
        assert_eq!(ch["surface"], "firm");
        assert!((ch["ratio"].as_f64().unwrap() - 1.0).abs() < 1e-12, "{ch}");
        assert_eq!(ch["exceeds_mdc"], false, "{ch}");
        let q: swayfit::norms::Quantity = serde_json::from_value(ch["quantity"].clone()).unwrap();
        // One trial against one: the MDC is the repeat study's single-trial
        // MDC95, 1.96·√2·s_w (the table stores it rounded to 5 digits).
        let mdc95 = table.repeat(q).unwrap().mdc95;
        assert!(
            (ch["mdc_ratio"].as_f64().unwrap().ln() - mdc95).abs() < 1e-4,
            "{ch}"
        );
    }
    for q in [
        "kp_over_mgh",
        "kd_over_mgh_s",
        "delay_s",
        "kn",
        "ellipse_area_95_mm2",
    ] {
        assert!(changes.iter().any(|ch| ch["quantity"] == q), "{q}: {c}");
    }
    assert_eq!(c["first"]["label"], "March");
    let notes = c["notes"].to_string();
    assert!(
        notes.contains("eyes closed, firm: only in September"),
        "{notes}"
    );

    let csv = app
        .client
        .post(app.url("/v1/comparisons"))
        .header("accept", "text/csv")
        .json(&request)
        .send()
        .await
        .unwrap();
    assert!(
        csv.headers()["content-type"]
            .to_str()
            .unwrap()
            .starts_with("text/csv")
    );
    let text = csv.text().await.unwrap();
    assert_eq!(text.lines().count(), changes.len() + 1);
    assert!(text.starts_with(&swayfit::report::CHANGE_COLUMNS.join(",")));

    let page = app
        .post_json("/v1/comparisons?format=html", &request)
        .await
        .text()
        .await
        .unwrap();
    assert!(page.contains("Two visits compared") && page.contains("<svg"));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_comparison_names_what_is_wrong_with_its_visits() {
    let app = TestApp::spawn(1).await;
    let a = fitted(&app, "BDS00001.txt", "vision=open&surface=firm").await;
    let unknown = "0191f7a2-6c1e-7d3a-9b1e-2f4c5d6e7f80";
    let cases = [
        (
            serde_json::json!({"first": [], "second": [a]}),
            422,
            "first",
        ),
        (
            serde_json::json!({"first": [a], "second": [a]}),
            422,
            "second[0]",
        ),
        (
            serde_json::json!({"first": [a, a], "second": [unknown]}),
            422,
            "first[1]",
        ),
        (
            serde_json::json!({"first": [a], "second": [unknown]}),
            404,
            "second[0]",
        ),
        (
            serde_json::json!({"first": [a], "second": [unknown], "first_label": "x".repeat(201)}),
            422,
            "first_label",
        ),
    ];
    for (body, status, field) in cases {
        let r = app.post_json("/v1/comparisons", &body).await;
        assert_eq!(r.status().as_u16(), status, "{body}");
        let p: serde_json::Value = r.json().await.unwrap();
        assert_eq!(p["field"], field, "{p}");
    }
    let many: Vec<String> = (0..=swayfit::norms::MAX_VISIT_TRIALS)
        .map(|i| format!("{i}"))
        .collect();
    let r = app
        .post_json(
            "/v1/comparisons",
            &serde_json::json!({"first": many, "second": [a]}),
        )
        .await;
    assert_eq!(r.status().as_u16(), 422);
    let r = app
        .post_json(
            "/v1/comparisons?format=xml",
            &serde_json::json!({"first": [a], "second": [unknown]}),
        )
        .await;
    assert_eq!(r.status().as_u16(), 400);
    let p: serde_json::Value = r.json().await.unwrap();
    assert_eq!(problem_type(&p), "invalid-query");
}
