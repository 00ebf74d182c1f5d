//! No request takes the service down: each case that once cost gigabytes,
//! minutes of CPU or a held connection is refused before its work, with a
//! problem that names the limit, and `/healthz` keeps answering.

use super::*;
use std::fmt::Write;
use tokio::io::{AsyncReadExt, AsyncWriteExt};

/// A 60-s, 100-Hz recording as `time_s,cop_ap_mm` with the time column
/// written by `time`.
fn recording_with_time(time: impl Fn(usize) -> String) -> String {
    let mut s = String::from("time_s,cop_ap_mm\n");
    for i in 0..6000 {
        let t = i as f64 / 100.0;
        writeln!(
            s,
            "{},{:.4}",
            time(i),
            3.0 * (1.3 * t).sin() + 0.7 * (5.1 * t).cos()
        )
        .unwrap();
    }
    s
}

async fn healthy(app: &TestApp) {
    let r = app.client.get(app.url("/healthz")).send().await.unwrap();
    assert_eq!(r.status(), 200);
}

#[tokio::test]
async fn rates_that_would_resample_to_gigabytes_are_refused_first() {
    let app = TestApp::spawn(1).await;
    let csv = recording_with_time(|i| format!("{:.2}", i as f64 / 100.0));
    // A given rate of 0.01 Hz once resampled 6,000 samples to 60 M (+5.2 GB).
    for path in [
        "/v1/measures?rate=0.01",
        "/v1/fits?rate=0.01",
        "/v1/measures?rate=1e9",
    ] {
        let t = Instant::now();
        let (s, _, v) = post_csv(&app, path, csv.clone()).await;
        assert_eq!(s, 422, "{path}: {v}");
        assert_eq!(problem_type(&v), "rate-out-of-range", "{v}");
        assert!(v["limit"].as_str().unwrap().ends_with("_rate_hz"), "{v}");
        assert!(v["detail"].as_str().unwrap().contains("5–20000 Hz"), "{v}");
        assert!(
            t.elapsed() < Duration::from_secs(5),
            "{path}: {:?}",
            t.elapsed()
        );
    }
    // Microseconds under a seconds header once asked for 57 GB and aborted.
    let us = recording_with_time(|i| format!("{}", i * 10_000));
    let (s, _, v) = post_csv(&app, "/v1/measures", us).await;
    assert_eq!(s, 422, "{v}");
    assert_eq!(problem_type(&v), "rate-out-of-range");
    assert!(v["detail"].as_str().unwrap().contains("time_units"), "{v}");
    // A long record at a plausible rate is bounded by its duration.
    let (s, _, v) = post_csv(&app, "/v1/measures?rate=5", csv.clone()).await;
    assert_eq!(s, 422, "{v}");
    assert_eq!(problem_type(&v), "rate-mismatch");
    let no_time: String = csv
        .lines()
        .skip(1)
        .map(|l| format!("{}\n", l.split(',').nth(1).unwrap()))
        .collect();
    let (s, _, v) = post_csv(&app, "/v1/measures?rate=1.5", no_time.clone()).await;
    assert_eq!((s, problem_type(&v)), (422, "rate-out-of-range"), "{v}");
    let (s, _, v) = post_csv(&app, "/v1/measures?rate=5", no_time.repeat(4)).await;
    assert_eq!(s, 422, "{v}");
    assert_eq!(problem_type(&v), "recording-too-long");
    assert_eq!(v["limit"], "max_duration_s");
    healthy(&app).await;
}

#[tokio::test]
async fn row_counts_trials_and_option_parts_have_limits() {
    let app = TestApp::spawn(1).await;
    // 2.2 M one-character rows: 4.4 MB of text, over max_lines before a line is split.
    let rows = "1\n".repeat(2_200_000);
    let (s, _, v) = post_csv(&app, "/v1/measures?rate=100", rows).await;
    assert_eq!(s, 413, "{v}");
    assert_eq!(problem_type(&v), "too-many-lines");
    assert_eq!(v["limit"], "max_lines");
    // 33 trials are one too many.
    let csv = simulated_csv(20.0, 3);
    let mut form = reqwest::multipart::Form::new();
    for i in 0..33 {
        form = form.part(
            "recording",
            reqwest::multipart::Part::text(csv.clone()).file_name(format!("t{i}.csv")),
        );
    }
    let r = app.post_multipart("/v1/measures", form).await;
    assert_eq!(r.status(), 413);
    let v: serde_json::Value = r.json().await.unwrap();
    assert_eq!(problem_type(&v), "too-many-trials");
    assert_eq!(v["limit"], "max_trials");
    // An options part is a small object, not 100 kB.
    let form = reqwest::multipart::Form::new()
        .part("recording", reqwest::multipart::Part::text(csv.clone()))
        .part(
            "options",
            reqwest::multipart::Part::text(format!("{{\"label\": \"{}\"}}", "x".repeat(100_000))),
        );
    let r = app.post_multipart("/v1/fits", form).await;
    assert_eq!(r.status(), 413);
    let v: serde_json::Value = r.json().await.unwrap();
    assert_eq!(problem_type(&v), "options-too-large");
    // Trials that last more than two hours together.
    let mut form = reqwest::multipart::Form::new();
    for i in 0..8 {
        form = form.part(
            "recording",
            reqwest::multipart::Part::text(simulated_csv(1000.0, 40 + i))
                .file_name(format!("l{i}.csv")),
        );
    }
    let r = app.post_multipart("/v1/measures", form).await;
    assert_eq!(r.status(), 422);
    let v: serde_json::Value = r.json().await.unwrap();
    assert_eq!(problem_type(&v), "recordings-too-long");
    assert_eq!(v["limit"], "max_total_duration_s");
    healthy(&app).await;
}

#[tokio::test]
async fn json_bodies_are_small_and_read_once() {
    let app = TestApp::spawn(1).await;
    // A 48-MB array as a measure value once cost +2.4 GB; JSON bodies are
    // held to 1 MB, declared or streamed.
    let addr = app.base.trim_start_matches("http://").to_string();
    for path in ["/v1/fits", "/v1/expected", "/v1/simulations"] {
        let (s, v) = declared_over(&addr, path, "application/json", 48_000_000).await;
        assert_eq!(s, 413, "{path}: {v}");
        assert_eq!(v["limit"], "max_json_body_bytes", "{v}");
    }
    let (s, v) = streamed_over(&addr, "/v1/fits", "application/json", 1_000_001).await;
    assert_eq!(s, 413, "a streamed body is cut at the limit: {v}");
    // Within the limit, a measure that is not a number or an object is
    // refused where it starts, naming the measure.
    let arr = format!(
        "{{\"target\": {{\"measures\": {{\"MV\": [{}1]}}}}}}",
        "1,".repeat(100_000)
    );
    let (s, _, v) = post_raw(&app, "/v1/fits", Some("application/json"), arr).await;
    assert_eq!(s, 422, "{v}");
    assert!(
        v["detail"].as_str().unwrap().contains("measure 'MV'"),
        "{v}"
    );
    // Query options beside a JSON body were silently ignored.
    let (s, _, v) = post_raw(
        &app,
        "/v1/fits?seed=77&replicates=-1",
        Some("application/json"),
        quick_fit_body(1).to_string(),
    )
    .await;
    assert_eq!(s, 400, "{v}");
    assert_eq!(problem_type(&v), "query-with-body-options");
    assert!(
        v["detail"].as_str().unwrap().contains("seed, replicates"),
        "{v}"
    );
    // The same for a multipart upload, whose options are its part 'options'.
    for path in ["/v1/fits?free=kn", "/v1/measures?units=cm"] {
        let form = reqwest::multipart::Form::new().part(
            "recording",
            reqwest::multipart::Part::text(simulated_csv(20.0, 1)),
        );
        let r = app.post_multipart(path, form).await;
        assert_eq!(r.status(), 400, "{path}");
        let v: serde_json::Value = r.json().await.unwrap();
        assert_eq!(problem_type(&v), "query-with-body-options", "{v}");
    }
    healthy(&app).await;
}

#[tokio::test]
async fn a_label_with_a_control_character_is_refused_on_any_store() {
    let app = TestApp::spawn(1).await;
    let mut body = quick_fit_body(1);
    body["options"]["label"] = serde_json::json!("S01\u{0}EO");
    let r = app.post_json("/v1/fits", &body).await;
    assert_eq!(r.status(), 422);
    let v: serde_json::Value = r.json().await.unwrap();
    assert_eq!(v["field"], "options.label");
    assert!(v["detail"].as_str().unwrap().contains("U+0000"), "{v}");
}

#[tokio::test]
async fn one_lab_filling_its_share_does_not_lock_the_others_out() {
    use super::access::{TOKEN_A, TOKEN_B, keyed_app_with};
    let app = keyed_app_with(false, |cfg| {
        cfg.limits.max_queue_per_lab = 2;
        cfg.limits.max_queue = 10;
        cfg.workers = 1;
    })
    .await;
    let submit = |token: &'static str| {
        let req = app
            .client
            .post(app.url("/v1/fits"))
            .bearer_auth(token)
            .json(&long_fit_body());
        async move { req.send().await.unwrap() }
    };
    // One runs, two wait: lab A's share is full.
    let mut ids = Vec::new();
    for _ in 0..3 {
        let r = submit(TOKEN_A).await;
        assert_eq!(r.status(), 202);
        ids.push(
            r.json::<serde_json::Value>().await.unwrap()["id"]
                .as_str()
                .unwrap()
                .to_string(),
        );
        tokio::time::sleep(Duration::from_millis(500)).await;
    }
    let r = submit(TOKEN_A).await;
    assert_eq!(r.status(), 503);
    let v: serde_json::Value = r.json().await.unwrap();
    assert_eq!(v["limit"], "max_queue_per_lab");
    assert!(v["detail"].as_str().unwrap().contains("your lab"), "{v}");
    let r = submit(TOKEN_B).await;
    assert_eq!(r.status(), 202, "another lab still gets in");
    let b = r.json::<serde_json::Value>().await.unwrap()["id"]
        .as_str()
        .unwrap()
        .to_string();
    // Page tokens name the caller's own fit, nothing of others' volume.
    let r = app
        .client
        .get(app.url("/v1/fits?page_size=1"))
        .bearer_auth(TOKEN_B)
        .send()
        .await
        .unwrap();
    let v: serde_json::Value = r.json().await.unwrap();
    assert!(v["next_page_token"].is_null(), "{v}");
    let r = app
        .client
        .get(app.url("/v1/fits?page_size=1"))
        .bearer_auth(TOKEN_A)
        .send()
        .await
        .unwrap();
    let v: serde_json::Value = r.json().await.unwrap();
    assert_eq!(v["next_page_token"], format!("f{}", ids[2]));
    for (id, token) in ids.iter().map(|i| (i, TOKEN_A)).chain([(&b, TOKEN_B)]) {
        app.client
            .post(app.url(&format!("/v1/fits/{id}/cancel")))
            .bearer_auth(token)
            .send()
            .await
            .unwrap();
    }
}

/// The answer to a POST that declares a `len`-byte body and sends none of
/// it: a limit is enforced on the header alone (a client library that
/// goes on writing would meet a reset).
async fn declared_over(
    addr: &str,
    path: &str,
    content_type: &str,
    len: usize,
) -> (u16, serde_json::Value) {
    let head = format!(
        "POST {path} HTTP/1.1\r\nHost: x\r\nContent-Type: {content_type}\r\nContent-Length: {len}\r\n\r\n"
    );
    send_raw(addr, &head, &[]).await
}

/// The answer to a chunked POST of one `len`-byte chunk, left unterminated.
async fn streamed_over(
    addr: &str,
    path: &str,
    content_type: &str,
    len: usize,
) -> (u16, serde_json::Value) {
    let head = format!(
        "POST {path} HTTP/1.1\r\nHost: x\r\nContent-Type: {content_type}\r\nTransfer-Encoding: chunked\r\n\r\n{len:x}\r\n"
    );
    send_raw(addr, &head, &vec![b' '; len]).await
}

/// Writes `head` and `body` on a new connection and reads the answer.
async fn send_raw(addr: &str, head: &str, body: &[u8]) -> (u16, serde_json::Value) {
    let mut s = tokio::net::TcpStream::connect(addr).await.unwrap();
    s.write_all(head.as_bytes()).await.unwrap();
    s.write_all(body).await.unwrap();
    read_response(&mut s).await
}

/// Status and JSON body of an HTTP/1.1 response, read to its end.
async fn read_response(s: &mut tokio::net::TcpStream) -> (u16, serde_json::Value) {
    let mut buf = Vec::new();
    let mut chunk = [0u8; 4096];
    loop {
        let n = tokio::time::timeout(Duration::from_secs(10), s.read(&mut chunk))
            .await
            .expect("an answer")
            .expect("readable");
        buf.extend_from_slice(&chunk[..n]);
        let text = String::from_utf8_lossy(&buf).to_string();
        if let Some((head, body)) = text.split_once("\r\n\r\n") {
            let len = head.lines().find_map(|l| {
                let l = l.to_ascii_lowercase();
                l.strip_prefix("content-length:")?
                    .trim()
                    .parse::<usize>()
                    .ok()
            });
            if n == 0 || len.is_some_and(|l| body.len() >= l) {
                let status = head.split_whitespace().nth(1).unwrap().parse().unwrap();
                let json = serde_json::from_str(body).unwrap_or(serde_json::Value::Null);
                return (status, json);
            }
        }
        assert!(n > 0, "closed before an answer: {text}");
    }
}

/// Writes a request's first bytes and never the rest.
async fn half_open(addr: &str) -> tokio::net::TcpStream {
    let mut s = tokio::net::TcpStream::connect(addr).await.unwrap();
    s.write_all(b"POST /v1/measures HTTP/1.1\r\nHost: x\r\n")
        .await
        .unwrap();
    s
}

/// Whether the server closed the connection (read gives EOF or a reset) within `within`.
async fn closed_within(s: &mut tokio::net::TcpStream, within: Duration) -> bool {
    let mut buf = [0u8; 1024];
    let deadline = Instant::now() + within;
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        match tokio::time::timeout(left, s.read(&mut buf)).await {
            Err(_) => return false,
            Ok(Ok(0)) | Ok(Err(_)) => return true,
            Ok(Ok(_)) => continue,
        }
    }
}

#[tokio::test]
async fn slow_and_silent_clients_cannot_hold_the_service() {
    let app = TestApp::spawn_configured(1, |cfg| {
        cfg.limits.header_read_timeout_s = 1.0;
        cfg.limits.body_idle_timeout_s = 1.0;
        cfg.limits.max_connections = 40;
    })
    .await;
    let addr = app.base.trim_start_matches("http://").to_string();
    // More half-sent requests than the cap: the extra ones are closed at
    // once, the others when their headers are late.
    let mut held = Vec::new();
    for _ in 0..60 {
        held.push(half_open(&addr).await);
    }
    let t = Instant::now();
    for s in held.iter_mut() {
        assert!(
            closed_within(s, Duration::from_secs(5)).await,
            "a half-sent request was held"
        );
    }
    assert!(t.elapsed() < Duration::from_secs(5), "{:?}", t.elapsed());
    healthy(&app).await;
    // A body that stops arriving.
    let mut s = tokio::net::TcpStream::connect(&addr).await.unwrap();
    s.write_all(b"POST /v1/measures HTTP/1.1\r\nHost: x\r\nContent-Type: text/csv\r\nContent-Length: 100000\r\n\r\ntime_s,cop_ap_mm\n")
        .await
        .unwrap();
    assert!(
        closed_within(&mut s, Duration::from_secs(5)).await,
        "a stalled body was held"
    );
    // A keep-alive connection left idle after its request.
    let mut s = tokio::net::TcpStream::connect(&addr).await.unwrap();
    s.write_all(b"GET /healthz HTTP/1.1\r\nHost: x\r\n\r\n")
        .await
        .unwrap();
    assert!(
        closed_within(&mut s, Duration::from_secs(5)).await,
        "an idle connection was held"
    );
    healthy(&app).await;
}

#[tokio::test]
async fn a_full_store_is_507_and_not_ready() {
    let app = TestApp::spawn_on_small_disk(60).await;
    let csv = simulated_csv(600.0, 9);
    let mut last = None;
    for _ in 0..20 {
        let (s, _, v) = post_csv(&app, "/v1/fits?free=kn", csv.clone()).await;
        if s != 202 {
            last = Some((s, v));
            break;
        }
    }
    let (s, v) = last.expect("the small store fills up");
    assert_eq!(s, 507, "{v}");
    assert_eq!(problem_type(&v), "storage-full");
    assert!(
        v["retry_after_s"].is_null(),
        "retrying soon does not help: {v}"
    );
    // Not ready while a probe write still fails, however long ago the
    // store first said so (asked twice: the second answer is the probe's).
    for _ in 0..2 {
        let (s, v) = app.get_json("/readyz").await;
        assert_eq!(s, 503, "{v}");
        assert_eq!(problem_type(&v), "storage-full");
        assert!(v["detail"].as_str().unwrap().contains("probe write"), "{v}");
    }
    healthy(&app).await;
}

/// The hostile requests at once, while `/healthz` is polled: every one is
/// refused with a problem, and the service never stops answering.
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn healthz_answers_throughout_a_hostile_burst() {
    let app = std::sync::Arc::new(TestApp::spawn(1).await);
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let poller = {
        let (app, stop) = (app.clone(), stop.clone());
        tokio::spawn(async move {
            // Its own client, a new connection each time: what a load
            // balancer's probe sees.
            let probe = reqwest::Client::builder()
                .pool_max_idle_per_host(0)
                .build()
                .unwrap();
            let (mut ok, mut failed) = (0, 0);
            while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                let r = probe
                    .get(app.url("/healthz"))
                    .timeout(Duration::from_secs(5))
                    .send()
                    .await;
                match r {
                    Ok(r) if r.status() == 200 => ok += 1,
                    _ => failed += 1,
                }
                tokio::time::sleep(Duration::from_millis(20)).await;
            }
            (ok, failed)
        })
    };
    let csv = recording_with_time(|i| format!("{:.2}", i as f64 / 100.0));
    let us = recording_with_time(|i| format!("{}", i * 10_000));
    // Under the JSON limit: read in full, refused by the parser.
    let big_json = format!(
        "{{\"target\": {{\"measures\": {{\"MV\": [{}1]}}}}}}",
        "1,".repeat(450_000)
    );
    let bodies: Vec<(&str, &str, String)> = vec![
        ("/v1/measures?rate=0.01", "text/csv", csv.clone()),
        ("/v1/fits?rate=0.0001", "text/csv", csv.clone()),
        ("/v1/measures", "text/csv", us.clone()),
        ("/v1/fits", "text/csv", us),
        ("/v1/measures?rate=100", "text/csv", "1\n".repeat(2_100_000)),
        ("/v1/fits", "application/json", big_json.clone()),
        ("/v1/expected", "application/json", big_json),
    ];
    let mut sent = Vec::new();
    for round in 0..3 {
        for (path, ct, body) in &bodies {
            let (app, path, ct, body) =
                (app.clone(), path.to_string(), ct.to_string(), body.clone());
            sent.push(tokio::spawn(async move {
                let (s, _, v) = post_raw(&app, &path, Some(&ct), body).await;
                (round, path, s, v)
            }));
        }
        let addr = app.base.trim_start_matches("http://").to_string();
        sent.push(tokio::spawn(async move {
            let (s, v) = declared_over(&addr, "/v1/fits", "application/json", 48_000_000).await;
            (round, "a declared 48-MB JSON body".to_string(), s, v)
        }));
    }
    for h in sent {
        let (round, path, s, v) = h.await.unwrap();
        assert!((400..500).contains(&s), "round {round} {path}: {s} {v}");
        assert!(!problem_type(&v).is_empty(), "{path}: {v}");
    }
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    let (ok, failed) = poller.await.unwrap();
    assert_eq!(failed, 0, "/healthz failed {failed} times ({ok} answered)");
    assert!(ok > 0);
}

/// Uploads are parsed a few at a time: with one permit, an upload whose
/// body is still arriving holds the next one back (its body unread) until
/// it is done; JSON and GETs are not held.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn uploads_take_turns() {
    let app = TestApp::spawn_configured(1, |cfg| cfg.limits.max_concurrent_uploads = 1).await;
    let addr = app.base.trim_start_matches("http://").to_string();
    let csv = simulated_csv(20.0, 6);
    let mut slow = tokio::net::TcpStream::connect(&addr).await.unwrap();
    let head = format!(
        "POST /v1/measures HTTP/1.1\r\nHost: x\r\nContent-Type: text/csv\r\nContent-Length: {}\r\n\r\n",
        csv.len()
    );
    slow.write_all(head.as_bytes()).await.unwrap();
    slow.write_all(&csv.as_bytes()[..1000]).await.unwrap();
    tokio::time::sleep(Duration::from_millis(300)).await;
    let waiting = {
        let (client, url, csv) = (app.client.clone(), app.url("/v1/measures"), csv.clone());
        tokio::spawn(async move {
            let r = client
                .post(url)
                .header("content-type", "text/csv")
                .body(csv)
                .send()
                .await
                .unwrap();
            (Instant::now(), r.status().as_u16())
        })
    };
    tokio::time::sleep(Duration::from_millis(500)).await;
    assert!(
        !waiting.is_finished(),
        "the second upload did not wait its turn"
    );
    let r = app.post_json("/v1/expected", &serde_json::json!({"params": swayfit::model::ControlParams::center_normal(), "duration_s": 60})).await;
    assert_eq!(r.status(), 200, "JSON is not held behind uploads");
    healthy(&app).await;
    let released = Instant::now();
    slow.write_all(&csv.as_bytes()[1000..]).await.unwrap();
    let (s, _) = read_response(&mut slow).await;
    assert_eq!(s, 200);
    let (done_at, status) = waiting.await.unwrap();
    assert_eq!(status, 200);
    assert!(
        done_at >= released,
        "the second upload ran before the first finished"
    );
}
