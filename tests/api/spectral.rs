//! Recordings fitted by their spectrum (spec §11) through the API.

use super::*;

/// POSTs a CSV fit and waits for its result.
async fn fit_csv(app: &TestApp, query: &str, csv: String) -> serde_json::Value {
    let (status, _, v) = post_csv(app, &format!("/v1/fits{query}"), csv).await;
    assert_eq!(status, 202, "{v}");
    let done = app
        .wait_finished(v["id"].as_str().unwrap(), Duration::from_secs(120))
        .await;
    assert_eq!(done["status"], "succeeded", "{done}");
    done
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_recording_is_fitted_by_its_spectrum_with_intervals() {
    let app = TestApp::spawn(2).await;
    // The default: the debiased likelihood on every line from 1/T, K_I free (spec §13).
    let done = fit_csv(&app, "", real_recording("BDS00001.txt")).await;
    assert_eq!(done["request"]["method"], "spectral");
    assert_eq!(done["request"]["likelihood"], "debiased");
    assert_eq!(done["request"]["band_hz"], serde_json::json!([0.0, 5.0]));
    let r = &done["result"];
    assert_eq!(r["likelihood"], "debiased");
    assert_eq!(r["lines"]["count"], 300);
    assert_eq!(r["lines"]["exact"], 30);
    assert_eq!(
        r["free"],
        serde_json::json!(["kp", "kd", "delay", "ki", "kn"])
    );
    for p in ["kp", "kd", "delay", "ki", "kn"] {
        let est = r["params"][p].as_f64().unwrap();
        let i = &r["confidence"][p];
        assert!(
            i["lo"].as_f64().unwrap() < est && est < i["hi"].as_f64().unwrap(),
            "{p}: {i}"
        );
    }
    // Spec §13: K_I 1.8–7.5 on the BDS files, poorly determined; the
    // comparison with K_I held at 0.6 reported.
    let ki = r["params"]["ki"].as_f64().unwrap();
    assert!((1.0..10.0).contains(&ki), "ki {ki}");
    assert_eq!(r["confidence"]["ki"]["poorly_determined"], true);
    assert_eq!(r["ki_comparison"]["fixed_ki"], 0.6);
    assert!(r["ki_comparison"]["p_value"].as_f64().unwrap() < 0.05);
    // The BDS software's ≈ 10-Hz low-pass is found above the band.
    assert_eq!(r["lab_filter"]["source"], "detected");
    let fc = r["lab_filter"]["lowpass_hz"].as_f64().unwrap();
    assert!((8.0..13.0).contains(&fc), "{fc}");
    // The model explains the whole record: its expected RMS is the recording's.
    let rms = r["residuals"]
        .as_array()
        .unwrap()
        .iter()
        .find(|x| x["measure"] == "RMS")
        .unwrap();
    assert!((rms["ratio"].as_f64().unwrap() - 1.0).abs() < 0.1, "{rms}");
    // The repeat spread is the bundled norms table's repeat study (≈ 7 %).
    let study = swayfit::norms::NormsTable::bundled()
        .repeat(swayfit::norms::Quantity::KpOverMgh)
        .unwrap();
    assert_eq!(r["repeat_spread"]["sd_log"]["kp"], study.within_sd);
    assert!(
        (study.within_sd - 0.067).abs() < 0.003,
        "{}",
        study.within_sd
    );

    // The plain Whittle fit stays reachable, unchanged.
    let done = fit_csv(&app, "?likelihood=whittle", real_recording("BDS00001.txt")).await;
    assert_eq!(done["request"]["band_hz"], serde_json::json!([0.05, 5.0]));
    let r = &done["result"];
    assert_eq!(r["method"], "spectral");
    assert_eq!(r["likelihood"], "whittle");
    assert_eq!(r["band_hz"], serde_json::json!([0.05, 5.0]));
    assert_eq!(r["confidence"]["level"], 0.95);
    assert!(r["ki_comparison"].is_null());
    for p in ["kp", "kd", "delay", "kn"] {
        let est = r["params"][p].as_f64().unwrap();
        let i = &r["confidence"][p];
        assert!(
            i["lo"].as_f64().unwrap() < est && est < i["hi"].as_f64().unwrap(),
            "{p}: {i}"
        );
        assert!(i["se_log"].as_f64().unwrap() > 0.0);
    }
    // Spec §11: on the real files K_P 15–21, K_D 5–7.3, τ_d 0.12–0.17 s.
    let kp = r["params"]["kp"].as_f64().unwrap();
    assert!((12.0..25.0).contains(&kp), "kp {kp}");
    assert_eq!(
        r["correlation"]["names"],
        serde_json::json!(["kp", "kd", "delay", "kn"])
    );
    let gof = &r["goodness_of_fit"];
    assert_eq!(gof["lines"], 298);
    assert!(gof["whitened_variance"].as_f64().unwrap() < 2.5, "{gof}");
    let spectra = r["spectra"].as_array().unwrap();
    assert_eq!(spectra.len(), 1);
    assert_eq!(
        spectra[0]["model_mm2_per_hz"].as_array().unwrap().len(),
        298
    );
    assert_eq!(r["residuals"].as_array().unwrap().len(), 15);
    assert!(
        r["notes"]
            .as_array()
            .unwrap()
            .iter()
            .any(|n| n.as_str().unwrap().contains("held fixed"))
    );

    // The measures method on the same file, by query.
    let done = fit_csv(
        &app,
        "?method=measures&free=kp,kn&duration_s=200&measures=RMS,MV,RMSV,DS",
        real_recording("BDS00001.txt"),
    )
    .await;
    assert_eq!(done["result"]["method"], "measures");
    assert!(done["result"]["confidence"].is_null());
    assert_eq!(done["result"]["objective_kind"], "logratio");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn spectral_options_are_validated() {
    let app = TestApp::spawn(1).await;
    let csv = simulated_csv(60.0, 4);
    // K_I is refused by the plain likelihood (it leaves out the lines that carry it)...
    let (status, _, v) = post_csv(
        &app,
        "/v1/fits?free=kp,ki,kn&likelihood=whittle",
        csv.clone(),
    )
    .await;
    assert_eq!(status, 422, "{v}");
    assert_eq!(v["field"], "options.free");
    assert!(
        v["detail"]
            .as_str()
            .unwrap()
            .contains("ki cannot be estimated"),
        "{v}"
    );
    insta::assert_json_snapshot!("spectral-fit-freeing-ki", v);
    let (status, _, _) = post_csv(
        &app,
        "/v1/fits?free=kp,ki,kn&likelihood=whittle&allow_unidentifiable=true",
        csv.clone(),
    )
    .await;
    assert_eq!(status, 202);
    // ...and estimated by the debiased one.
    let (status, _, v) = post_csv(&app, "/v1/fits?free=kp,ki,kn", csv.clone()).await;
    assert_eq!(status, 202, "{v}");
    let (status, _, v) = post_csv(&app, "/v1/fits?likelihood=exact", csv.clone()).await;
    assert_eq!(status, 400, "{v}");
    // A lab filter is checked before it is queued.
    let (status, _, v) = post_csv(&app, "/v1/fits?lab_lowpass_hz=0", csv.clone()).await;
    assert_eq!(status, 422, "{v}");
    assert_eq!(v["field"], "options.lab_lowpass_hz");
    let (status, _, v) = post_csv(
        &app,
        "/v1/fits?lab_lowpass_hz=10&lab_lowpass_order=12",
        csv.clone(),
    )
    .await;
    assert_eq!(status, 422, "{v}");
    let (status, _, v) = post_csv(&app, "/v1/fits?lab_lowpass_order=4", csv.clone()).await;
    assert_eq!(status, 422, "{v}");
    assert_eq!(v["field"], "options.lab_lowpass_order");
    let (status, _, v) = post_csv(&app, "/v1/fits?lab_lowpass_hz=10", csv.clone()).await;
    assert_eq!(status, 202, "{v}");
    assert_eq!(v["request"]["lab_filter"]["lowpass_hz"], 10.0);
    assert_eq!(v["request"]["lab_filter"]["order"], 4);
    assert_eq!(v["request"]["lab_filter"]["form"], "causal");
    let (status, _, v) = post_csv(
        &app,
        "/v1/fits?lab_lowpass_hz=10&lab_lowpass_form=zero-lag",
        csv.clone(),
    )
    .await;
    assert_eq!(status, 202, "{v}");
    assert_eq!(v["request"]["lab_filter"]["form"], "zero-lag");
    let (status, _, v) = post_csv(&app, "/v1/fits?lab_lowpass_form=zero-lag", csv.clone()).await;
    assert_eq!(status, 422, "{v}");
    assert_eq!(v["field"], "options.lab_lowpass_form");
    let (status, _, v) = post_csv(
        &app,
        "/v1/fits?lab_lowpass_hz=10&lab_lowpass_form=filtfilt",
        csv.clone(),
    )
    .await;
    assert_eq!(status, 400, "{v}");
    let (status, _, v) = post_csv(&app, "/v1/fits?band_hz=5,1", csv.clone()).await;
    assert_eq!(status, 422, "{v}");
    assert_eq!(v["field"], "options.band_hz");
    let (status, _, v) = post_csv(&app, "/v1/fits?band_hz=fast", csv.clone()).await;
    assert_eq!(status, 400, "{v}");
    assert_eq!(v["field"], "band_hz");
    let (status, _, v) = post_csv(&app, "/v1/fits?method=bayes", csv).await;
    assert_eq!(status, 400, "{v}");
    // Reported measures have no spectrum.
    let mut body = quick_fit_body(1);
    body["options"]["method"] = "spectral".into();
    let r = app.post_json("/v1/fits", &body).await;
    assert_eq!(r.status(), 422);
    let v: serde_json::Value = r.json().await.unwrap();
    assert_eq!(v["field"], "options.method");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn several_trials_are_fitted_jointly_and_each_on_its_own() {
    let app = TestApp::spawn(2).await;
    let form = reqwest::multipart::Form::new()
        .part(
            "recording",
            reqwest::multipart::Part::text(real_recording("BDS00001.txt"))
                .file_name("BDS00001.txt"),
        )
        .part(
            "recording",
            reqwest::multipart::Part::text(real_recording("BDS00004.txt"))
                .file_name("BDS00004.txt"),
        )
        .text("options", r#"{"band_hz": [0.1, 4.0]}"#);
    let r = app.post_multipart("/v1/fits", form).await;
    assert_eq!(r.status(), 202);
    let v: serde_json::Value = r.json().await.unwrap();
    assert_eq!(
        v["request"]["trials"],
        serde_json::json!(["BDS00001.txt", "BDS00004.txt"])
    );
    let done = app
        .wait_finished(v["id"].as_str().unwrap(), Duration::from_secs(60))
        .await;
    assert_eq!(done["status"], "succeeded", "{done}");
    let r = &done["result"];
    assert_eq!(r["band_hz"], serde_json::json!([0.1, 4.0]));
    assert_eq!(r["spectra"].as_array().unwrap().len(), 2);
    let trials = r["trials"].as_array().unwrap();
    assert_eq!(trials.len(), 2);
    for t in trials {
        assert!(
            t["confidence"]["kd"]["se_log"].as_f64().unwrap() > 0.0,
            "{t}"
        );
    }
    // The joint fit is more precise than either trial's own.
    let joint = r["confidence"]["kd"]["se_log"].as_f64().unwrap();
    assert!(
        trials
            .iter()
            .all(|t| t["confidence"]["kd"]["se_log"].as_f64().unwrap() > joint)
    );
}
