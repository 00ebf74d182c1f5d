//! `POST /v1/measures`, and the problems bad uploads and requests get.

use super::*;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn measures_of_a_real_recording() {
    let app = TestApp::spawn(1).await;
    let (status, _, v) = post_csv(&app, "/v1/measures", real_recording("BDS00001.txt")).await;
    assert_eq!(status, 200, "{v}");
    assert_eq!(v["protocol"], "full-record");
    assert_eq!(v["measures"].as_object().unwrap().len(), 15);
    assert!((v["measures"]["MV"].as_f64().unwrap() - 5.566134).abs() < 1e-5);
    assert_eq!(v["recording"]["column"], "COPx[cm]");
    assert_eq!(v["recording"]["units"], "cm");
    assert_eq!(v["recording"]["samples"], 6000);

    // Multipart: two trials of one condition, options as JSON.
    let form = reqwest::multipart::Form::new()
        .part(
            "recording",
            reqwest::multipart::Part::text(real_recording("BDS00001.txt")).file_name("a.txt"),
        )
        .part(
            "recording",
            reqwest::multipart::Part::text(real_recording("BDS00004.txt")).file_name("b.txt"),
        )
        .text("options", r#"{"protocol": "matched"}"#);
    let r = app.post_multipart("/v1/measures", form).await;
    assert_eq!(r.status(), 200);
    let v: serde_json::Value = r.json().await.unwrap();
    assert_eq!(v["segments"], 2);
    assert_eq!(v["recording"]["trials"], 2);
    // Each trial's own measures beside the pooled ones: BDS00001's MV by hand.
    let trials = v["trials"].as_array().unwrap();
    assert_eq!(trials.len(), 2);
    assert_eq!(trials[0]["trial"], "a.txt");
    assert!((trials[0]["measures"]["MV"].as_f64().unwrap() - 5.566134).abs() < 1e-5);
    assert_ne!(trials[1]["measures"]["MV"], trials[0]["measures"]["MV"]);

    // Query parameters: the PDS file needs units=m.
    let (status, _, v) = post_csv(
        &app,
        "/v1/measures?units=m&protocol=matched",
        real_recording("PDS13OR1grf.txt"),
    )
    .await;
    assert_eq!(status, 200, "{v}");
    assert_eq!(v["recording"]["column"], "COPNET_X");
}

/// The protocol object form reads as it does elsewhere (its settings used),
/// and a setting given both in the object and beside it is refused.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_protocol_object_form_is_read_in_options() {
    let app = TestApp::spawn(1).await;
    let measures = |options: &'static str| {
        let form = reqwest::multipart::Form::new()
            .part(
                "recording",
                reqwest::multipart::Part::text(real_recording("BDS00001.txt")).file_name("a.txt"),
            )
            .text("options", options);
        let app = &app;
        async move {
            let r = app.post_multipart("/v1/measures", form).await;
            let status = r.status().as_u16();
            (status, r.json::<serde_json::Value>().await.unwrap())
        }
    };
    let (status, object) =
        measures(r#"{"protocol": {"name": "matched", "segment_s": 20, "sdf_long_s": [2, 8]}}"#)
            .await;
    assert_eq!(status, 200, "{object}");
    assert_eq!(object["segments"], 3, "60 s in 20-s segments: {object}");
    let (_, beside) = measures(r#"{"protocol": "matched", "segment_s": 20}"#).await;
    assert_eq!(beside["segments"], 3);
    assert_eq!(object["measures"]["MV"], beside["measures"]["MV"]);
    assert_ne!(
        object["measures"]["DL"], beside["measures"]["DL"],
        "the object's long-term SDF region is used"
    );
    let (status, twice) =
        measures(r#"{"protocol": {"name": "matched", "segment_s": 20}, "segment_s": 30}"#).await;
    assert_eq!(status, 422, "{twice}");
    assert_eq!(problem_type(&twice), "invalid-protocol");
    assert!(
        twice["detail"]
            .as_str()
            .unwrap()
            .contains("segment_s is given twice"),
        "{twice}"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_inputs_get_their_status_and_problem_type() {
    let app = TestApp::spawn(1).await;
    bad_uploads(&app).await;
    a_nan_and_a_million_columns(&app).await;
    bad_content_types_and_fit_bodies(&app).await;
    oversized_bodies(&app).await;
    bad_paths_and_routes(&app).await;
}

/// Empty, binary, header-only, non-numeric and too-short uploads.
async fn bad_uploads(app: &TestApp) {
    let cases: Vec<(&str, Vec<u8>, u16, &str)> = vec![
        ("empty body", Vec::new(), 400, "empty-recording"),
        (
            "binary garbage",
            vec![0xff, 0xfe, 0x00, 0x81, 0x92, 0x10],
            400,
            "not-text",
        ),
        (
            "header only",
            b"time_s,cop_ap_mm\n".to_vec(),
            400,
            "empty-recording",
        ),
        (
            "a non-number",
            b"time_s,cop_ap_mm\n0,1\n0.01,abc\n".to_vec(),
            400,
            "not-a-number",
        ),
        (
            "too short",
            simulated_csv(5.0, 1).into_bytes(),
            422,
            "recording-too-short",
        ),
    ];
    for (what, body, status, kind) in cases {
        let (s, ct, v) = post_csv(app, "/v1/measures", body).await;
        assert_eq!(s, status, "{what}: {v}");
        assert_eq!(ct, "application/problem+json", "{what}");
        assert_eq!(problem_type(&v), kind, "{what}: {v}");
        assert!(!v["detail"].as_str().unwrap_or("").is_empty());
        insta::assert_json_snapshot!(format!("upload-{}", what.replace(' ', "-")), v);
    }
}

/// NaN names its line and column; a million columns is ambiguous.
async fn a_nan_and_a_million_columns(app: &TestApp) {
    // NaN: line and column are named.
    let mut csv = simulated_csv(30.0, 1);
    csv = csv.replacen("\n0.05,", "\n0.05,NaN,", 1);
    let lines: Vec<&str> = csv.lines().collect();
    let fixed: String = lines
        .iter()
        .map(|l| {
            if l.starts_with("0.05,NaN,") {
                "0.05,NaN,0.0".to_string()
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n");
    let (s, _, v) = post_csv(app, "/v1/measures", fixed).await;
    assert_eq!(s, 422, "{v}");
    assert_eq!(problem_type(&v), "not-finite");
    assert_eq!(v["line"], 7);
    assert_eq!(v["column"], 2);
    insta::assert_json_snapshot!("upload-with-nan", v);

    // A million columns.
    let mut wide = (0..1_000_000)
        .map(|i| format!("c{i}"))
        .collect::<Vec<_>>()
        .join(",");
    wide.push('\n');
    wide.push_str(&vec!["1"; 1_000_000].join(","));
    let (s, _, v) = post_csv(app, "/v1/measures", wide).await;
    assert_eq!(s, 422, "{v}");
    assert_eq!(problem_type(&v), "ambiguous-column");
}

/// Wrong and missing content types, malformed JSON, and fit bodies the core refuses.
async fn bad_content_types_and_fit_bodies(app: &TestApp) {
    // Wrong and missing content types.
    let (s, _, _) = post_raw(app, "/v1/measures", Some("image/png"), "x").await;
    assert_eq!(s, 415);
    let (s, _, v) = post_raw(app, "/v1/fits", None, "{}").await;
    assert_eq!(s, 415);
    assert_eq!(problem_type(&v), "missing-content-type");

    // Malformed JSON: 400 with the position.
    let (s, _, v) = post_raw(app, "/v1/fits", Some("application/json"), "{\"target\": [").await;
    assert_eq!(s, 400);
    assert_eq!(problem_type(&v), "malformed-json");
    assert_eq!(v["line"], 1);
    insta::assert_json_snapshot!("fit-malformed-json", v);

    // Unknown measure, zscore without SDs, an unstable start, a fixed-and-free parameter.
    let bad_bodies = [
        (
            serde_json::json!({"target": {"measures": {"SPEED": 1.0}}}),
            "invalid-request",
        ),
        (
            serde_json::json!({"target": {"measures": {"MV": 6.0}}, "options": {"objective": "zscore"}}),
            "invalid-target",
        ),
        (
            serde_json::json!({"target": {"measures": {"MV": 6.0, "RMS": 2.8, "DS": 2.3, "MD": 2.2, "MFREQ": 0.47}}, "options": {"start": {"kp": 9.0}, "duration_s": 100.0}}),
            "unstable-start",
        ),
        (
            serde_json::json!({"target": {"measures": {"MV": 6.0}}, "options": {"free": ["kp"], "fixed": {"kp": 3.0}}}),
            "invalid-options",
        ),
        (
            serde_json::json!({"target": {"measures": {"MV": -6.0}}}),
            "invalid-target",
        ),
        // Two measures cannot determine four free parameters.
        (
            serde_json::json!({"target": {"measures": {"MV": 6.0, "RMS": 2.8}}}),
            "invalid-options",
        ),
    ];
    for (i, (body, kind)) in bad_bodies.into_iter().enumerate() {
        let r = app.post_json("/v1/fits", &body).await;
        assert_eq!(r.status(), 422, "{body}");
        let v: serde_json::Value = r.json().await.unwrap();
        assert_eq!(problem_type(&v), kind, "{body}: {v}");
        insta::assert_json_snapshot!(format!("fit-body-{i}-{kind}"), v);
        if kind == "invalid-request" {
            assert!(v["detail"].as_str().unwrap().contains("SPEED"), "{v}");
        }
    }
}

/// A 10-GB Content-Length claim and a chunked body over the limit.
async fn oversized_bodies(app: &TestApp) {
    // A 10-GB Content-Length claim is refused before anything is read.
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    let addr = app.base.trim_start_matches("http://").to_string();
    let mut s = tokio::net::TcpStream::connect(&addr).await.unwrap();
    s.write_all(b"POST /v1/measures HTTP/1.1\r\nHost: x\r\nContent-Type: text/csv\r\nContent-Length: 10000000000\r\n\r\ntime,ap\n")
        .await
        .unwrap();
    let mut buf = vec![0u8; 4096];
    let n = tokio::time::timeout(Duration::from_secs(10), s.read(&mut buf))
        .await
        .unwrap()
        .unwrap();
    let head = String::from_utf8_lossy(&buf[..n]);
    assert!(head.starts_with("HTTP/1.1 413"), "{head}");
    assert!(head.contains("application/problem+json"), "{head}");

    // Over 50 MB without a Content-Length (chunked): the body limit stops it.
    // Raw TCP, because the server answers and closes while the client is still
    // writing, which an HTTP client reports as a broken pipe.
    let mut s = tokio::net::TcpStream::connect(&addr).await.unwrap();
    s.write_all(b"POST /v1/measures HTTP/1.1\r\nHost: x\r\nContent-Type: text/csv\r\nTransfer-Encoding: chunked\r\n\r\n")
        .await
        .unwrap();
    let chunk = format!("{:x}\r\n{}\r\n", 1 << 20, "1".repeat(1 << 20));
    for _ in 0..52 {
        if s.write_all(chunk.as_bytes()).await.is_err() {
            break;
        }
    }
    let n = tokio::time::timeout(Duration::from_secs(10), s.read(&mut buf))
        .await
        .unwrap()
        .unwrap_or(0);
    let head = String::from_utf8_lossy(&buf[..n]);
    assert!(head.starts_with("HTTP/1.1 413"), "{head}");
    assert!(head.contains("payload-too-large"), "{head}");
}

/// A path that is not UTF-8, an unknown fit, unknown routes and methods.
async fn bad_paths_and_routes(app: &TestApp) {
    // A path that is not UTF-8, an unknown fit.
    let (s, v) = app.get_json("/v1/fits/%FF").await;
    assert_eq!(s, 400, "{v}");
    assert_eq!(problem_type(&v), "invalid-path");
    let (s, v) = app.get_json("/v1/fits/no-such-fit").await;
    assert_eq!(s, 404);
    assert_eq!(problem_type(&v), "not-found");

    // Unknown routes and methods are problems too.
    let (s, v) = app.get_json("/v1/nothing").await;
    assert_eq!(s, 404);
    assert_eq!(problem_type(&v), "not-found");
    let r = app.client.put(app.url("/v1/fits")).send().await.unwrap();
    assert_eq!(r.status(), 405);
}

/// The first seven columns of a BDS file: time, forces and moments.
fn forces_only(text: &str) -> String {
    text.lines()
        .map(|l| l.split('\t').take(7).collect::<Vec<_>>().join("\t"))
        .collect::<Vec<_>>()
        .join("\n")
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn forces_axes_and_the_2d_panel_over_http() {
    let app = TestApp::spawn(1).await;
    let bds = real_recording("BDS00001.txt");
    let (status, _, cop) = post_csv(&app, "/v1/measures", bds.clone()).await;
    assert_eq!(status, 200, "{cop}");
    let panel = &cop["recording"]["planar"];
    // The authors' COParea 0.9446915 cm² and COPvelo 0.6201899 cm/s.
    assert!((panel["ellipse_area_95_mm2"].as_f64().unwrap() - 94.46915).abs() < 1e-4);
    assert!((panel["mean_velocity_mm_s"].as_f64().unwrap() - 6.201899).abs() < 1e-5);
    assert_eq!(cop["recording"]["other_column"], "COPy[cm]");
    assert_eq!(cop["trials"][0]["planar"], *panel);

    // Forces and moments only: the same AP measures.
    let (status, _, forces) = post_csv(&app, "/v1/measures", forces_only(&bds)).await;
    assert_eq!(status, 200, "{forces}");
    assert_eq!(forces["recording"]["column"], "-My[Nm]/Fz[N]");
    let mv = |v: &serde_json::Value| v["measures"]["MV"].as_f64().unwrap();
    assert!((mv(&forces) / mv(&cop) - 1.0).abs() < 1e-5);

    // The medio-lateral axis by the query; its measures are COPy's.
    let (status, _, ml) = post_csv(&app, "/v1/measures?axis=ml", bds.clone()).await;
    assert_eq!(status, 200, "{ml}");
    assert_eq!(ml["recording"]["axis"], "ml");
    assert_eq!(ml["recording"]["column"], "COPy[cm]");
    assert!((ml["measures"]["RMS"].as_f64().unwrap() - 1.69).abs() < 0.005);

    // A moment as the COP column is refused, with the way out.
    let (status, _, v) = post_csv(&app, "/v1/measures?column=My%5BNm%5D", forces_only(&bds)).await;
    assert_eq!(status, 422, "{v}");
    assert_eq!(problem_type(&v), "not-cop-column");
    assert!(
        v["detail"]
            .as_str()
            .unwrap()
            .contains("computed from the moments"),
        "{v}"
    );

    // A fit of the ML axis says so in its summary and its result.
    let (status, _, fit) = post_csv(&app, "/v1/fits?axis=ml&method=spectral", bds).await;
    assert_eq!(status, 202, "{fit}");
    assert_eq!(fit["request"]["recording"]["axis"], "ml");
    let done = app
        .wait_finished(fit["id"].as_str().unwrap(), Duration::from_secs(60))
        .await;
    assert_eq!(done["status"], "succeeded", "{done}");
    assert_eq!(done["result"]["axis"], "ml");
    let html = app
        .get_text(&format!("/v1/fits/{}/report", fit["id"].as_str().unwrap()))
        .await;
    assert!(
        html.contains("medio-lateral — column COPy[cm]"),
        "axis line missing"
    );
    assert!(html.contains("Clinical 2-D measures"));
    assert!(html.contains("frontal plane"));
}

fn gzip(data: &[u8]) -> Vec<u8> {
    use std::io::Write;
    let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
    e.write_all(data).unwrap();
    e.finish().unwrap()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn gzip_bodies_and_files_are_opened_spreadsheets_refused() {
    let app = TestApp::spawn_configured(1, |cfg| {
        cfg.limits.fit.recording.max_text_bytes = 2_000_000;
    })
    .await;
    let bds = real_recording("BDS00001.txt");
    let (_, _, plain) = post_csv(&app, "/v1/measures", bds.clone()).await;
    let send = |body: Vec<u8>, content_type: &str, encoding: Option<&str>| {
        let mut req = app
            .client
            .post(app.url("/v1/measures"))
            .header("content-type", content_type)
            .body(body);
        if let Some(e) = encoding {
            req = req.header("content-encoding", e);
        }
        async move {
            let r = req.send().await.unwrap();
            let status = r.status().as_u16();
            (
                status,
                r.json::<serde_json::Value>().await.unwrap_or_default(),
            )
        }
    };
    // Content-Encoding: gzip, and a .gz file sent as it is.
    let (s, v) = send(gzip(bds.as_bytes()), "text/csv", Some("gzip")).await;
    assert_eq!(s, 200, "{v}");
    assert_eq!(v["measures"], plain["measures"]);
    let (s, v) = send(gzip(bds.as_bytes()), "application/gzip", None).await;
    assert_eq!(s, 200, "{v}");
    assert_eq!(v["measures"], plain["measures"]);
    // A bomb stops at the decompressed-size limit.
    let (s, v) = send(gzip(&vec![b'0'; 5_000_000]), "text/csv", Some("gzip")).await;
    assert_eq!(s, 413, "{v}");
    assert_eq!(problem_type(&v), "decompressed-too-large");
    let (s, v) = send(gzip(&vec![b'0'; 5_000_000]), "text/csv", None).await;
    assert_eq!(s, 413, "{v}");
    // Other encodings, and a workbook.
    let (s, _) = send(bds.clone().into_bytes(), "text/csv", Some("br")).await;
    assert_eq!(s, 415);
    let (s, v) = send(b"PK\x03\x04\x14\x00\x06\x00rest".to_vec(), "text/csv", None).await;
    assert_eq!(s, 422, "{v}");
    assert!(
        v["detail"]
            .as_str()
            .unwrap()
            .contains("export the sheet as CSV"),
        "{v}"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn c3d_force_platforms_over_http() {
    let app = TestApp::spawn(1).await;
    let c3d = std::fs::read(format!(
        "{}/tests/data/c3d/type2.c3d",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap();
    let form = reqwest::multipart::Form::new().part(
        "recording",
        reqwest::multipart::Part::bytes(c3d.clone()).file_name("trial.c3d"),
    );
    let r = app.post_multipart("/v1/measures", form).await;
    assert_eq!(r.status(), 200);
    let v: serde_json::Value = r.json().await.unwrap();
    assert_eq!(v["recording"]["column"], "platform 1 x");
    assert_eq!(v["recording"]["source_rate_hz"], 200.0);
    assert!(v["recording"]["planar"].is_object(), "{v}");
    // The raw file as the body, and a fit of it.
    let r = app
        .client
        .post(app.url("/v1/fits"))
        .header("content-type", "application/octet-stream")
        .body(c3d)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 202);
    let fit: serde_json::Value = r.json().await.unwrap();
    let done = app
        .wait_finished(fit["id"].as_str().unwrap(), Duration::from_secs(60))
        .await;
    assert_eq!(done["status"], "succeeded", "{done}");
    // A damaged one is a problem that says what is wrong.
    let (status, _, v) = post_csv(&app, "/v1/measures", {
        let mut b = std::fs::read(format!(
            "{}/tests/data/c3d/type2.c3d",
            env!("CARGO_MANIFEST_DIR")
        ))
        .unwrap();
        b.truncate(3000);
        b
    })
    .await;
    assert_eq!(status, 422, "{v}");
    assert_eq!(problem_type(&v), "bad-c3d");
}
