//! `POST /v1/sessions`: a person's page over their stored fits.

use super::{TestApp, fitted};

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_persons_page_of_stored_fits_has_their_conditions_quotients_and_links() {
    let app = TestApp::spawn(2).await;
    let who = "height_m=1.575&mass_kg=54.2&age=33&sex=female";
    let open = fitted(
        &app,
        "BDS00001.txt",
        &format!("{who}&vision=open&surface=firm"),
    )
    .await;
    let closed = fitted(
        &app,
        "BDS00004.txt",
        &format!("{who}&vision=closed&surface=firm"),
    )
    .await;
    let foam = fitted(
        &app,
        "BDS00007.txt",
        &format!("{who}&vision=open&surface=foam"),
    )
    .await;
    let request =
        serde_json::json!({"subject": "S01", "fits": [open, closed, foam], "label": "first visit"});

    let r = app.post_json("/v1/sessions", &request).await;
    assert_eq!(r.status(), 200);
    assert!(
        r.headers()["content-type"]
            .to_str()
            .unwrap()
            .starts_with("text/html")
    );
    let page = r.text().await.unwrap();
    assert!(page.contains("Session of subject S01"));
    assert!(page.contains("first visit"));
    assert_eq!(page.matches("<section class=\"condition\"").count(), 3);
    for id in [&open, &closed, &foam] {
        let href = format!("/v1/fits/{id}/report");
        assert!(
            page.contains(&format!("href=\"{href}\"")),
            "no link to {href}"
        );
        assert_eq!(
            app.client
                .get(app.url(&href))
                .send()
                .await
                .unwrap()
                .status(),
            200
        );
    }
    // Each condition's COP traces (the stored trials), spectra and norm band.
    assert_eq!(page.matches("<svg").count(), 9);

    let r = app.post_json("/v1/sessions?format=json", &request).await;
    assert_eq!(r.status(), 200);
    let s: serde_json::Value = r.json().await.unwrap();
    let conditions = s["conditions"].as_array().unwrap();
    assert_eq!(conditions.len(), 3, "{s}");
    assert_eq!(
        (&conditions[1]["vision"], &conditions[1]["surface"]),
        (&"closed".into(), &"firm".into())
    );
    // Placed among young women, and the foam / firm quotient of the area
    // among the reference's own quotients.
    let standing = &conditions[0]["standing"];
    assert!(
        standing["group"].as_str().unwrap().contains("women"),
        "{standing}"
    );
    let area = s["quotients"]
        .as_array()
        .unwrap()
        .iter()
        .find(|q| q["quotient"] == "foam_firm_open" && q["quantity"] == "ellipse_area_95_mm2")
        .unwrap();
    assert_eq!(area["numerator_trials"], 1);
    assert!(area["ratio"].as_f64().unwrap() > 1.0, "{area}");
    let reference = &area["reference"];
    assert!(
        (0.0..=100.0).contains(&reference["percentile"].as_f64().unwrap()),
        "{area}"
    );
    assert_eq!(reference["group"], "young adults (18–59 y)");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_session_request_names_what_is_wrong() {
    let app = TestApp::spawn(1).await;
    let a = fitted(&app, "BDS00001.txt", "vision=open&surface=firm").await;
    let unknown = "0191f7a2-6c1e-7d3a-9b1e-2f4c5d6e7f80";
    let cases = [
        (
            serde_json::json!({"subject": "", "fits": [a]}),
            422,
            "subject",
        ),
        (
            serde_json::json!({"subject": "x".repeat(201), "fits": [a]}),
            422,
            "subject",
        ),
        (
            serde_json::json!({"subject": "S01", "fits": []}),
            422,
            "fits",
        ),
        (
            serde_json::json!({"subject": "S01", "fits": [a, a]}),
            422,
            "fits[1]",
        ),
        (
            serde_json::json!({"subject": "S01", "fits": [a, unknown]}),
            404,
            "fits[1]",
        ),
        (
            serde_json::json!({"subject": "S01", "fits": [a], "label": "x".repeat(201)}),
            422,
            "label",
        ),
    ];
    for (body, status, field) in cases {
        let r = app.post_json("/v1/sessions", &body).await;
        assert_eq!(r.status().as_u16(), status, "{body}");
        let p: serde_json::Value = r.json().await.unwrap();
        assert_eq!(p["field"], field, "{p}");
    }
    let many: Vec<String> = (0..=swayfit::norms::MAX_SESSION_FITS)
        .map(|i| format!("{i}"))
        .collect();
    let r = app
        .post_json(
            "/v1/sessions",
            &serde_json::json!({"subject": "S01", "fits": many}),
        )
        .await;
    assert_eq!(r.status().as_u16(), 422);
    let r = app
        .post_json(
            "/v1/sessions?format=pdf",
            &serde_json::json!({"subject": "S01", "fits": [a]}),
        )
        .await;
    assert_eq!(r.status().as_u16(), 400);
}
