//! The report page, the upload page and the session table.

use super::*;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_finished_fit_has_a_report_and_a_row_in_the_table() {
    let app = TestApp::spawn(1).await;
    let form = reqwest::multipart::Form::new()
        .part(
            "recording",
            reqwest::multipart::Part::text(real_recording("BDS00001.txt"))
                .file_name("BDS00001.txt"),
        )
        .text(
            "options",
            r#"{"label": "session 3, eyes open", "subject": {"height_m": 1.72, "mass_kg": 70},
                "recording": {"age": 33, "sex": "female", "vision": "open", "surface": "firm"}}"#,
        );
    let r = app.post_multipart("/v1/fits", form).await;
    assert_eq!(r.status(), 202);
    let id = r.json::<serde_json::Value>().await.unwrap()["id"]
        .as_str()
        .unwrap()
        .to_string();
    let done = app.wait_finished(&id, Duration::from_secs(60)).await;
    assert_eq!(done["status"], "succeeded", "{done}");

    let html = app
        .get_typed(&format!("/v1/fits/{id}/report"), None, "text/html")
        .await;
    assert!(html.contains("session 3, eyes open") && html.contains("BDS00001.txt"));
    assert!(html.contains("1.72 m, 70.0 kg"), "the subject is shown");
    assert!(
        html.contains("young adults (18–59 y), women, eyes open, firm surface"),
        "the reference group is named"
    );
    assert_eq!(
        html.matches("<tr><td>K_P/mgh</td>").count(),
        1,
        "K_P/mgh placed"
    );
    for id in [
        "figure-cop",
        "figure-spectrum",
        "figure-diffusion",
        "figure-residuals",
        "figure-norms",
    ] {
        assert!(html.contains(&format!("id=\"{id}\"")), "{id} missing");
    }
    assert_eq!(html.matches("<svg").count(), 5);
    assert!(
        !html.contains("http://") || html.contains("http://www.w3.org/2000/svg"),
        "no external assets"
    );
    assert!(html.contains("@page"), "print CSS");

    // The session table: one row per fit, the parameters with their intervals.
    let text = app.get_typed("/v1/fits?format=csv", None, "text/csv").await;
    let mut reader = csv::Reader::from_reader(text.as_bytes());
    let head: Vec<String> = reader.headers().unwrap().iter().map(String::from).collect();
    let rows: Vec<csv::StringRecord> = reader.records().map(|r| r.unwrap()).collect();
    assert_eq!(rows.len(), 1);
    let row = &rows[0];
    let col = |name: &str| head.iter().position(|h| h == name).unwrap();
    assert_eq!(&row[col("label")], "session 3, eyes open");
    assert_eq!(&row[col("file")], "BDS00001.txt");
    assert_eq!(&row[col("status")], "succeeded");
    assert_eq!(&row[col("duration_s")], "60");
    let (kp, lo, hi): (f64, f64, f64) = (
        row[col("kp_nm_per_deg")].parse().unwrap(),
        row[col("kp_lo_nm_per_deg")].parse().unwrap(),
        row[col("kp_hi_nm_per_deg")].parse().unwrap(),
    );
    assert!(lo < kp && kp < hi, "{lo} {kp} {hi}");
    let percentile: f64 = row[col("percentile_kp_over_mgh")].parse().unwrap();
    assert!((0.0..=100.0).contains(&percentile), "{percentile}");
    let z: f64 = row[col("z_mean_velocity_mm_s")].parse().unwrap();
    assert!(z.is_finite() && z.abs() < 5.0, "{z}");
    // The panel against women, the parameters against both sexes pooled
    // (their reference is not split by sex): the label names both.
    assert_eq!(
        &row[col("norms_group")],
        "young adults (18–59 y), women, eyes open, firm surface; young adults (18–59 y), eyes open, firm surface"
    );
    assert_eq!(
        app.get_typed("/v1/fits", Some("text/csv"), "text/csv")
            .await,
        text
    );
    let (s, p) = app.get_json("/v1/fits?format=xml").await;
    assert_eq!((s, p["field"].as_str()), (400, Some("format")));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn no_report_before_the_result_and_the_upload_page_is_served() {
    let app = TestApp::spawn(1).await;
    let r = app.post_json("/v1/fits", &long_fit_body()).await;
    let id = r.json::<serde_json::Value>().await.unwrap()["id"]
        .as_str()
        .unwrap()
        .to_string();
    let (s, p) = app.get_json(&format!("/v1/fits/{id}/report")).await;
    assert_eq!(s, 409, "{p}");
    assert_eq!(problem_type(&p), "no-result");
    let (s, p) = app
        .get_json("/v1/fits/00000000-0000-0000-0000-000000000000/report")
        .await;
    assert_eq!(s, 404, "{p}");
    app.post_empty(&format!("/v1/fits/{id}/cancel")).await;

    let page = app.get_typed("/", None, "text/html").await;
    assert!(page.contains("id=\"file-input\"") && page.contains("/v1/fits"));
    assert!(!page.contains("<script src"), "no external scripts");
}
