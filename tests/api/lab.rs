//! What labs send: a subject's body, labels, bounds, and fits that cannot
//! be determined or are cut short.

use super::*;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_subject_s_body_is_used_stored_and_normalised() {
    let app = TestApp::spawn(2).await;
    let (status, _, v) = post_csv(
        &app,
        "/v1/fits?height_m=1.575&mass_kg=54.2&label=S01%20eyes%20open",
        real_recording("BDS00001.txt"),
    )
    .await;
    assert_eq!(status, 202, "{v}");
    // The body the fit uses is in the request summary, computed from the subject.
    let body = &v["request"]["body"];
    assert!(
        (body["mass_kg"].as_f64().unwrap() - 54.2 * 0.971).abs() < 1e-9,
        "{body}"
    );
    assert!((body["com_height_m"].as_f64().unwrap() - 0.511 * 1.575).abs() < 1e-9);
    assert_eq!(v["request"]["label"], "S01 eyes open");
    let done = app
        .wait_finished(v["id"].as_str().unwrap(), Duration::from_secs(60))
        .await;
    let r = &done["result"];
    assert_eq!(r["body"], *body);
    let mgh = 54.2 * 0.971 * 9.81 * 0.511 * 1.575 * std::f64::consts::PI / 180.0;
    let kp = r["params"]["kp"].as_f64().unwrap();
    assert!((r["kp_over_mgh"].as_f64().unwrap() - kp / mgh).abs() < 1e-9);
    assert!(r["kp_over_mgh"].as_f64().unwrap() > 1.0, "it stands");
    assert!(
        ["good", "fair"].contains(&r["quality"].as_str().unwrap()),
        "{r}"
    );
    // The label is listed.
    let (_, list) = app.get_json("/v1/fits").await;
    assert_eq!(list["fits"][0]["request"]["label"], "S01 eyes open");

    // Body and subject together, half a subject, an impossible height.
    let mut b = quick_fit_body(1);
    b["options"]["subject"] = serde_json::json!({"height_m": 1.7, "mass_kg": 70});
    b["options"]["body"] = serde_json::json!({"mass_kg": 70});
    let r = app.post_json("/v1/fits", &b).await;
    assert_eq!(r.status(), 422);
    let v: serde_json::Value = r.json().await.unwrap();
    assert_eq!(v["field"], "options.subject");
    let (status, _, v) = post_csv(
        &app,
        "/v1/fits?height_m=1.7",
        real_recording("BDS00001.txt"),
    )
    .await;
    assert_eq!(status, 400, "{v}");
    let mut b = quick_fit_body(1);
    b["options"]["subject"] = serde_json::json!({"height_m": 17.0, "mass_kg": 70});
    let v: serde_json::Value = app.post_json("/v1/fits", &b).await.json().await.unwrap();
    assert!(v["detail"].as_str().unwrap().contains("1.0–2.5 m"), "{v}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn parameters_outside_their_range_are_refused_and_measures_are_never_null() {
    let app = TestApp::spawn(1).await;
    for (params, field) in [
        (serde_json::json!({"kn": 2.3e33}), "kn"),
        (serde_json::json!({"kpas": 1.7e308}), "kpas"),
    ] {
        let r = app
            .post_json(
                "/v1/simulations",
                &serde_json::json!({"params": params, "duration_s": 20}),
            )
            .await;
        assert_eq!(r.status(), 422, "{params}");
        let v: serde_json::Value = r.json().await.unwrap();
        assert!(
            v["detail"]
                .as_str()
                .unwrap()
                .contains(&format!("{field} = ")),
            "{v}"
        );
        assert!(v["detail"].as_str().unwrap().contains("valid 0–"), "{v}");
    }
    // No noise, no sway: the trace is answered, the measures are absent, never null-filled.
    let r = app
        .post_json(
            "/v1/simulations",
            &serde_json::json!({"params": {"kn": 0.0}, "duration_s": 20}),
        )
        .await;
    assert_eq!(r.status(), 200);
    let v: serde_json::Value = r.json().await.unwrap();
    assert!(v["measures"].is_null(), "{}", v["measures"]);
    assert!(
        v["cop_ap_mm"]
            .as_array()
            .unwrap()
            .iter()
            .all(|x| x.is_number())
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_cancelled_fit_s_spread_counts_only_finished_replicates() {
    let app = TestApp::spawn(2).await;
    let mut body = long_fit_body();
    body["options"]["replicates"] = 6.into();
    body["options"]["duration_s"] = 400.into();
    let r = app.post_json("/v1/fits", &body).await;
    let v: serde_json::Value = r.json().await.unwrap();
    let id = v["id"].as_str().unwrap().to_string();
    app.wait_status(&id, "running", Duration::from_secs(30))
        .await;
    // Both workers' threads fit its replicates (the pool was idle).
    tokio::time::sleep(Duration::from_millis(1500)).await;
    let metrics = app.get_text("/metrics").await;
    let busy: f64 = metrics
        .lines()
        .find(|l| l.starts_with("swayfit_fitting_threads_busy"))
        .and_then(|l| l.split_whitespace().last()?.parse().ok())
        .unwrap_or(0.0);
    assert_eq!(busy, 2.0, "{metrics}");
    app.post_empty(&format!("/v1/fits/{id}/cancel")).await;
    let done = app.wait_finished(&id, Duration::from_secs(20)).await;
    assert_eq!(done["status"], "cancelled");
    let u = &done["result"]["uncertainty"];
    if !u.is_null() {
        assert_eq!(u["requested"], 6);
        let finished = u["replicates"].as_u64().unwrap();
        assert!(finished < 6, "{u}");
        assert_eq!(
            u["params"]["kp"]["estimates"].as_array().unwrap().len() as u64,
            finished
        );
    }
}

/// A 5-s oscillation: its long-term diffusion slope DL comes out negative.
fn negative_dl_csv() -> String {
    let mut s = String::from("time_s,cop_ap_mm\n");
    for i in 0..6000 {
        let t = i as f64 / 100.0;
        let noise = 0.2 * ((i * 7919 % 1000) as f64 / 1000.0 - 0.5);
        s.push_str(&format!(
            "{t:.2},{:.4}\n",
            3.0 * (2.0 * std::f64::consts::PI * t / 5.0).sin() + noise
        ));
    }
    s
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_non_positive_measure_is_left_out_with_a_warning() {
    let app = TestApp::spawn(1).await;
    let (status, _, v) = post_csv(
        &app,
        "/v1/fits?method=measures&duration_s=200&free=kp,kn&measures=RMS,MV,DS,DL,MFREQ",
        negative_dl_csv(),
    )
    .await;
    assert_eq!(status, 202, "{v}");
    let warnings = v["request"]["warnings"].as_array().unwrap();
    assert!(
        warnings
            .iter()
            .any(|w| w.as_str().unwrap().starts_with("DL of the recording is -")),
        "{v}"
    );
    assert!(
        !v["request"]["measures"]
            .as_array()
            .unwrap()
            .iter()
            .any(|m| m == "DL")
    );
    let done = app
        .wait_finished(v["id"].as_str().unwrap(), Duration::from_secs(60))
        .await;
    assert_eq!(done["status"], "succeeded", "{done}");

    // Reading options at the top of a fit's options part: the problem says where they go.
    let form = reqwest::multipart::Form::new()
        .part(
            "recording",
            reqwest::multipart::Part::text(negative_dl_csv()).file_name("a.csv"),
        )
        .text("options", r#"{"units": "mm"}"#);
    let r = app.post_multipart("/v1/fits", form).await;
    let v: serde_json::Value = r.json().await.unwrap();
    assert!(
        v["detail"]
            .as_str()
            .unwrap()
            .contains(r#"go under "recording""#),
        "{v}"
    );
}
