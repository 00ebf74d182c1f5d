//! No silent wrong answer: inputs that used to give a 200 with a wrong
//! number (or a warning a script never sees) are refused with the fix, and
//! what the service answers says what it did.

use super::*;

/// A BDS file's `Time[s]` and AP (`COPx[cm]`) columns, rewritten by `row`.
fn bds_columns(name: &str, header: &str, row: impl Fn(f64, &str) -> String) -> String {
    let text = real_recording(name);
    let mut out = format!("{header}\n");
    for line in text.lines().skip(1).filter(|l| !l.trim().is_empty()) {
        let cells: Vec<&str> = line.split('\t').collect();
        let t: f64 = cells[0].parse().unwrap();
        out.push_str(&row(t, cells[7]));
        out.push('\n');
    }
    out
}

#[tokio::test]
async fn time_and_length_units_that_cannot_be_right_are_refused() {
    let app = TestApp::spawn(1).await;
    // Milliseconds under a `Time[s]` header were read as 0.1 Hz (MV 0.0056 mm/s).
    let ms = bds_columns("BDS00001.txt", "Time[s]\tCOPx[cm]", |t, x| {
        format!("{}\t{x}", (t * 1000.0).round())
    });
    let (s, _, v) = post_csv(&app, "/v1/measures", ms.clone()).await;
    assert_eq!(s, 422, "{v}");
    assert_eq!(problem_type(&v), "rate-out-of-range");
    assert!(
        v["detail"].as_str().unwrap().contains("time_units=ms"),
        "{v}"
    );
    let (s, _, v) = post_csv(&app, "/v1/measures?time_units=ms", ms).await;
    assert_eq!(s, 200, "{v}");
    assert!(
        (v["measures"]["MV"].as_f64().unwrap() - 5.6).abs() < 1.0,
        "{v}"
    );
    // cm without units was read as mm (K_N 10× too small) with a warning only.
    let cm = bds_columns("BDS00007.txt", "time,ap", |t, x| format!("{t},{x}"));
    let (s, _, v) = post_csv(&app, "/v1/measures", cm.clone()).await;
    assert_eq!(s, 422, "{v}");
    assert_eq!(problem_type(&v), "units-unknown");
    assert!(v["detail"].as_str().unwrap().contains("units=cm"), "{v}");
    let (s, _, v) = post_csv(&app, "/v1/measures?units=cm", cm).await;
    assert_eq!(s, 200, "{v}");
    // A moment column is not a COP in mm.
    let (s, _, v) = post_csv(
        &app,
        "/v1/measures?column=My%5BNm%5D",
        real_recording("BDS00001.txt"),
    )
    .await;
    assert_eq!(s, 422, "{v}");
    assert_eq!(problem_type(&v), "not-cop-column");
    assert!(v["detail"].as_str().unwrap().contains("a moment"), "{v}");
}

#[tokio::test]
async fn the_same_trial_twice_is_refused() {
    let app = TestApp::spawn(1).await;
    let csv = simulated_csv(60.0, 3);
    let form = reqwest::multipart::Form::new()
        .part(
            "recording",
            reqwest::multipart::Part::text(csv.clone()).file_name("S01-EO1.csv"),
        )
        .part(
            "recording",
            reqwest::multipart::Part::text(csv).file_name("S01-EO2.csv"),
        );
    let r = app.post_multipart("/v1/fits", form).await;
    assert_eq!(r.status(), 422);
    let v: serde_json::Value = r.json().await.unwrap();
    assert_eq!(problem_type(&v), "duplicate-trials");
    assert!(v["detail"].as_str().unwrap().contains("S01-EO2.csv"), "{v}");
}

#[tokio::test]
async fn twin_measures_count_once() {
    let app = TestApp::spawn(1).await;
    // The README's old 4-measure target: MD and RMS carry one piece of
    // information, so four free parameters are not determined.
    let body =
        serde_json::json!({"target": {"measures": {"MD": 2.2, "RMS": 2.8, "MV": 5.9, "DS": 2.35}}});
    let r = app.post_json("/v1/fits", &body).await;
    assert_eq!(r.status(), 422);
    let v: serde_json::Value = r.json().await.unwrap();
    assert_eq!(v["field"], "options.free");
    assert!(
        v["detail"].as_str().unwrap().contains("count as one"),
        "{v}"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn gaps_are_refused_where_they_are_or_filled_on_request() {
    let app = TestApp::spawn(1).await;
    let full = simulated_csv(60.0, 8);
    let lines: Vec<&str> = full.lines().collect();
    // Rows 1001–1005 dropped: 5 samples, 0.05 s, before file line 1002.
    let dropped: String = lines
        .iter()
        .enumerate()
        .filter(|(i, _)| !(1001..=1005).contains(i))
        .map(|(_, l)| format!("{l}\n"))
        .collect();
    let (s, _, v) = post_csv(&app, "/v1/measures", dropped.clone()).await;
    assert_eq!(s, 422, "{v}");
    assert_eq!(problem_type(&v), "gap");
    assert_eq!(v["line"], 1002);
    let detail = v["detail"].as_str().unwrap();
    assert!(
        detail.contains("5 sample(s) missing") && detail.contains("fill_gaps"),
        "{v}"
    );
    let (s, _, v) = post_csv(&app, "/v1/measures?fill_gaps=true", dropped).await;
    assert_eq!(s, 200, "{v}");
    let warnings = v["recording"]["warnings"].as_array().unwrap();
    assert!(
        warnings
            .iter()
            .any(|w| w.as_str().unwrap().contains("filled 1 gap(s), 5 sample(s)")),
        "{v}"
    );
    // A NaN cell, filled on request.
    let mut nan: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
    let t = nan[300].split(',').next().unwrap().to_string();
    nan[300] = format!("{t},NaN,0");
    let (s, _, v) = post_csv(&app, "/v1/measures?fill_gaps=true", nan.join("\n")).await;
    assert_eq!(s, 200, "{v}");
    // 0.3 s is too long to draw a line across.
    let long: String = lines
        .iter()
        .enumerate()
        .filter(|(i, _)| !(2001..=2030).contains(i))
        .map(|(_, l)| format!("{l}\n"))
        .collect();
    let (s, _, v) = post_csv(&app, "/v1/measures?fill_gaps=true", long).await;
    assert_eq!(s, 422, "{v}");
    assert_eq!(problem_type(&v), "gap-too-long");
}

/// Queues `body`, waits for the fit's end and returns its notes.
async fn notes_of(app: &TestApp, body: &serde_json::Value) -> Vec<String> {
    let r = app.post_json("/v1/fits", body).await;
    assert_eq!(r.status(), 202);
    let v: serde_json::Value = r.json().await.unwrap();
    let done = app
        .wait_finished(v["id"].as_str().unwrap(), Duration::from_secs(60))
        .await;
    done["result"]["notes"]
        .as_array()
        .unwrap_or_else(|| panic!("{done}"))
        .iter()
        .filter_map(|n| n.as_str().map(String::from))
        .collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn answers_say_the_body_they_used_and_tables_are_spreadsheet_safe() {
    let app = TestApp::spawn(1).await;
    let mut body = quick_fit_body(2);
    body["options"]["label"] = serde_json::json!("=HYPERLINK(\"http://x.example\",\"S01\")");
    let notes = notes_of(&app, &body).await;
    assert!(
        notes.iter().any(|n| n.contains("default body")),
        "{notes:?}"
    );
    let text = app.get_typed("/v1/fits?format=csv", None, "text/csv").await;
    let mut rows = csv::Reader::from_reader(text.as_bytes());
    let label_col = rows
        .headers()
        .unwrap()
        .iter()
        .position(|h| h == "label")
        .unwrap();
    let row = rows.records().next().unwrap().unwrap();
    assert!(
        row[label_col].starts_with("'=HYPERLINK"),
        "{}",
        &row[label_col]
    );
    // With the subject's height and mass, no such note.
    let mut body = quick_fit_body(3);
    body["options"]["subject"] = serde_json::json!({"height_m": 1.575, "mass_kg": 54.25});
    let notes = notes_of(&app, &body).await;
    assert!(
        !notes.iter().any(|n| n.contains("default body")),
        "{notes:?}"
    );
}

#[tokio::test]
async fn swagger_ui_is_pointed_at_the_document() {
    let app = TestApp::spawn(1).await;
    let js = app
        .get_typed("/docs/swagger-initializer.js", None, "")
        .await;
    assert!(js.contains("\"url\": \"/openapi.json\""), "{js}");
}

/// A drifting recording over HTTP: the answer compares the line-removed
/// record on both sides, reports the removed line and says it drifts;
/// every residual has its raw value and a z on the sampling spread.
/// `protocol.detrend = "mean"` asks for the classic comparison instead.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_drifting_recording_is_compared_as_fitted_and_said() {
    let app = TestApp::spawn(1).await;
    // 4 cm (40 mm) of ramp over the trial, in the file's own cm.
    let ramped = bds_columns("BDS00004.txt", "Time[s]\tCOPx[cm]", |t, x| {
        format!("{t}\t{}", x.parse::<f64>().unwrap() + 4.0 * t / 60.0)
    });
    let result = |(s, _, v): (u16, String, serde_json::Value)| {
        assert_eq!(s, 202, "{v}");
        let id = v["id"].as_str().unwrap().to_string();
        let app = &app;
        async move { app.wait_finished(&id, Duration::from_secs(60)).await["result"].clone() }
    };
    let r = result(post_csv(&app, "/v1/fits", ramped.clone()).await).await;
    assert_eq!(r["protocol"]["detrend"], "line", "{}", r["protocol"]);
    let line = &r["removed_lines"][0];
    assert!(
        line["slope_mm_per_s"].as_f64().unwrap() > 0.5 && line["beyond_model"] == true,
        "{line}"
    );
    let notes = r["notes"].to_string();
    assert!(notes.contains("drifts"), "{notes}");
    for x in r["residuals"].as_array().unwrap() {
        assert!(x["raw"].is_number(), "{x}");
        assert!(x["z"].is_number() || x["left_out"] == true, "{x}");
        assert!(x["sampling_sd"].as_f64().unwrap() > 0.0, "{x}");
    }
    let rms = |r: &serde_json::Value, key: &str| {
        r["residuals"]
            .as_array()
            .unwrap()
            .iter()
            .find(|x| x["measure"] == "RMS")
            .unwrap()[key]
            .as_f64()
            .unwrap()
    };
    assert!(rms(&r, "raw") > 1.5 * rms(&r, "target"));
    // The classic comparison, asked for: the raw record on the recording's side.
    let m = result(post_csv(&app, "/v1/fits?detrend=mean", ramped).await).await;
    assert_eq!(m["protocol"]["detrend"], "mean", "{}", m["protocol"]);
    assert!(m["residuals"][0]["raw"].is_null());
    assert!((rms(&m, "target") / rms(&r, "raw") - 1.0).abs() < 1e-9);
}

/// Moments in N·mm without a unit (a BDS trial's, ×1000): refused with
/// the unit they look like; `moment_units=Nmm` reads the trial's own
/// measures. The command line says the same in its own words.
#[tokio::test]
async fn moments_without_units_name_the_unit_they_look_like() {
    let app = TestApp::spawn(1).await;
    let text = real_recording("BDS00001.txt");
    let mut out = String::from("Time\tFx\tFy\tFz\tMx\tMy\tMz\n");
    for line in text.lines().skip(1).filter(|l| !l.trim().is_empty()) {
        let c: Vec<f64> = line
            .split('\t')
            .take(7)
            .map(|x| x.trim().parse().unwrap())
            .collect();
        out.push_str(&format!(
            "{}\t{}\t{}\t{}\t{}\t{}\t{}\n",
            c[0],
            c[1],
            c[2],
            c[3],
            c[4] * 1000.0,
            c[5] * 1000.0,
            c[6] * 1000.0
        ));
    }
    let (s, _, v) = post_csv(&app, "/v1/measures", out.clone()).await;
    assert_eq!(s, 422, "{v}");
    assert_eq!(problem_type(&v), "implausible-units");
    assert!(
        v["detail"]
            .as_str()
            .unwrap()
            .contains("look like N·mm: pass moment_units=Nmm"),
        "{v}"
    );
    let (s, _, fixed) = post_csv(&app, "/v1/measures?moment_units=Nmm", out.clone()).await;
    assert_eq!(s, 200, "{fixed}");
    let (_, _, own) = post_csv(&app, "/v1/measures", real_recording("BDS00001.txt")).await;
    let mv = |v: &serde_json::Value| v["measures"]["MV"].as_f64().unwrap();
    assert!(
        (mv(&fixed) / mv(&own) - 1.0).abs() < 1e-5,
        "{fixed} vs {own}"
    );
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("nmm.txt");
    std::fs::write(&path, &out).unwrap();
    let cli = std::process::Command::new(env!("CARGO_BIN_EXE_swayfit"))
        .arg("measures")
        .arg(&path)
        .output()
        .unwrap();
    assert!(!cli.status.success());
    let stderr = String::from_utf8_lossy(&cli.stderr);
    assert!(stderr.contains("pass --moment-units Nmm"), "{stderr}");
    let cli = std::process::Command::new(env!("CARGO_BIN_EXE_swayfit"))
        .args(["measures", "--moment-units", "Nmm"])
        .arg(&path)
        .output()
        .unwrap();
    assert!(
        cli.status.success(),
        "{}",
        String::from_utf8_lossy(&cli.stderr)
    );
}
