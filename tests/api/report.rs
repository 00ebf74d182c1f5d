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
    // Like with like: the repeat spread as a 95 % band beside the 95 %
    // interval; residuals a true model's 60-s trial biases said so; the
    // spectrum drawn to the Nyquist frequency.
    assert!(html.contains("repeat band (95 %)") && html.contains("×/÷ "));
    assert!(
        html.contains("Stiffness: the corrective ankle torque")
            && html.contains("Time delay of the feedback loop"),
        "each estimated parameter in plain words"
    );
    assert!(
        !html.contains("Eyes closed: vision"),
        "eyes open, firm: no caveat"
    );
    assert!(
        html.contains("P50, DL: not interpretable at this length"),
        "the length-biased residuals are named"
    );
    assert!(
        html.contains("periodogram beyond the band") && html.contains("Nyquist frequency (50 Hz)")
    );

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
    // The person as the upload's options said it.
    let person = ["age_years", "sex", "vision", "surface"].map(|c| &row[col(c)]);
    assert_eq!(person, ["33", "female", "open", "firm"]);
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

/// A raw upload is named by its `filename` parameter or its
/// `Content-Disposition`, and the table comes as a spreadsheet too.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn raw_uploads_keep_their_names_and_the_table_is_a_spreadsheet() {
    use calamine::{Data, Reader, Xlsx};
    let app = TestApp::spawn(2).await;
    let post = |query: &'static str, disposition: Option<&'static str>, seed: u64| {
        let mut req = app
            .client
            .post(app.url(&format!("/v1/fits?free=kp,kn&age=70&sex=male{query}")))
            .header("content-type", "text/csv")
            .body(simulated_csv(30.0, seed));
        if let Some(d) = disposition {
            req = req.header("content-disposition", d);
        }
        req.send()
    };
    let mut ids = Vec::new();
    for (query, disposition, seed) in [
        ("&filename=S07%2FEO1.txt", None, 31),
        (
            "",
            Some("attachment; filename*=UTF-8''Pr%C3%BCfung%202.csv"),
            32,
        ),
        ("", None, 33),
    ] {
        let r = post(query, disposition, seed).await.unwrap();
        assert_eq!(r.status(), 202);
        let v: serde_json::Value = r.json().await.unwrap();
        ids.push(v["id"].as_str().unwrap().to_string());
    }
    for id in &ids {
        let done = app.wait_finished(id, Duration::from_secs(120)).await;
        assert_eq!(done["status"], "succeeded", "{done}");
    }
    let r = app
        .client
        .get(app.url("/v1/fits?format=xlsx"))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200);
    assert_eq!(
        r.headers()["content-type"],
        "application/vnd.openxmlformats-officedocument.spreadsheetml.sheet"
    );
    assert!(
        r.headers()["content-disposition"]
            .to_str()
            .unwrap()
            .contains("fits.xlsx")
    );
    let bytes = r.bytes().await.unwrap();
    let mut book: Xlsx<_> = Xlsx::new(std::io::Cursor::new(bytes.to_vec())).unwrap();
    let trials = book.worksheet_range("trials").unwrap();
    let mut rows = trials.rows();
    let head: Vec<String> = rows.next().unwrap().iter().map(|d| d.to_string()).collect();
    let col = |name: &str| head.iter().position(|h| h == name).unwrap();
    let mut files: Vec<String> = Vec::new();
    for row in rows {
        files.push(row[col("file")].to_string());
        assert_eq!(row[col("age_years")], Data::Float(70.0));
        assert_eq!(row[col("sex")], Data::String("male".into()));
        assert!(matches!(row[col("kp_nm_per_deg")], Data::Float(kp) if kp > 5.0));
    }
    files.sort();
    assert_eq!(files, ["Prüfung 2.csv", "S07/EO1.txt", "recording"]);
    // The same page by its media type in Accept, and a name too long refused.
    let r = app
        .client
        .get(app.url("/v1/fits"))
        .header(
            "accept",
            "application/vnd.openxmlformats-officedocument.spreadsheetml.sheet",
        )
        .send()
        .await
        .unwrap();
    let again = r.bytes().await.unwrap().to_vec();
    let mut again: Xlsx<_> = Xlsx::new(std::io::Cursor::new(again)).unwrap();
    assert_eq!(again.worksheet_range("trials").unwrap(), trials);
    let long = "x".repeat(300);
    let r = app
        .client
        .post(app.url(&format!("/v1/fits?filename={long}")))
        .header("content-type", "text/csv")
        .body(simulated_csv(30.0, 34))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 422);
    let p: serde_json::Value = r.json().await.unwrap();
    assert_eq!(p["field"], "filename", "{p}");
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
