//! Queued fits: create, read, list, cancel, delete, follow, idempotency, a full queue.

use super::*;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn fits_from_reported_measures_and_from_a_csv_upload_succeed() {
    let app = TestApp::spawn(2).await;
    let r = app.post_json("/v1/fits", &quick_fit_body(1)).await;
    assert_eq!(r.status(), 202);
    let loc = r.headers()["location"].to_str().unwrap().to_string();
    assert!(r.headers().contains_key("retry-after"));
    let v: serde_json::Value = r.json().await.unwrap();
    assert_eq!(loc, format!("/v1/fits/{}", v["id"].as_str().unwrap()));

    let csv = simulated_csv(60.0, 9);
    let r = app
        .client
        .post(app.url("/v1/fits?free=kp,kn&duration_s=240&measures=RMS,MV,RMSV,DS,MFREQ"))
        .header("content-type", "text/csv")
        .body(csv)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 202);
    let csv_fit: serde_json::Value = r.json().await.unwrap();
    assert_eq!(csv_fit["request"]["source"], "recording");
    assert_eq!(csv_fit["request"]["protocol"], "matched");

    for id in [v["id"].as_str().unwrap(), csv_fit["id"].as_str().unwrap()] {
        let done = app.wait_finished(id, Duration::from_secs(120)).await;
        assert_eq!(done["status"], "succeeded", "{done}");
        let result = &done["result"];
        assert!(result["params"]["kp"].as_f64().unwrap() > 11.0);
        for res in result["residuals"].as_array().unwrap() {
            if res["left_out"] == true {
                continue; // ≤ 0 in the recording: shown, not compared.
            }
            let ratio = res["ratio"].as_f64().unwrap();
            assert!((0.7..1.4).contains(&ratio), "{res}");
        }
        assert!(done["progress"]["evaluations"].as_u64().unwrap() > 0);
        assert!(done["finished_at"].is_string());
    }
    // The CSV was simulated at centre-normal: K_P comes back near 16.7.
    let (_, done) = app
        .get_json(&format!("/v1/fits/{}", csv_fit["id"].as_str().unwrap()))
        .await;
    let kp = done["result"]["params"]["kp"].as_f64().unwrap();
    assert!((kp / 16.7 - 1.0).abs() < 0.25, "kp {kp}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn cancel_a_running_fit_and_stay_responsive() {
    let app = TestApp::spawn(1).await;
    let r = app.post_json("/v1/fits", &long_fit_body()).await;
    assert_eq!(r.status(), 202);
    let v: serde_json::Value = r.json().await.unwrap();
    let id = v["id"].as_str().unwrap().to_string();
    let running = app
        .wait_status(&id, "running", Duration::from_secs(30))
        .await;
    assert_eq!(running["status"], "running");

    // The only worker is busy: the API still answers promptly.
    for path in [
        "/healthz".to_string(),
        format!("/v1/fits/{id}"),
        "/v1/fits".to_string(),
    ] {
        let t = Instant::now();
        let (s, _) = app.get_json(&path).await;
        assert_eq!(s, 200);
        assert!(
            t.elapsed() < Duration::from_secs(1),
            "{path} took {:?}",
            t.elapsed()
        );
    }
    // A queued fit behind it cannot be deleted, but can be cancelled at once.
    let r = app.post_json("/v1/fits", &quick_fit_body(3)).await;
    let queued: serde_json::Value = r.json().await.unwrap();
    let qid = queued["id"].as_str().unwrap().to_string();
    let r = app.delete(&format!("/v1/fits/{qid}")).await;
    assert_eq!(r.status(), 409);

    let t = Instant::now();
    let r = app.post_empty(&format!("/v1/fits/{id}/cancel")).await;
    assert_eq!(r.status(), 200);
    let done = app.wait_finished(&id, Duration::from_secs(10)).await;
    assert_eq!(done["status"], "cancelled", "{done}");
    assert!(
        t.elapsed() < Duration::from_secs(3),
        "cancel took {:?}",
        t.elapsed()
    );
    // Cancelled before its first evaluation finished: no estimate, so no
    // result (the start point is not one) and no report. A quick machine
    // may have finished some evaluations first: then the best point so far
    // is the result, said to be stopped early, and it has a report.
    let (s, v) = app.get_json(&format!("/v1/fits/{id}/report")).await;
    if done["result"].is_null() {
        assert_eq!(
            done["error"]["title"], "cancelled before a first evaluation",
            "{done}"
        );
        assert_eq!(s, 409, "no report without a result: {v}");
    } else {
        assert_eq!(done["result"]["stop_reason"], "cancelled", "{done}");
        assert!(
            done["result"]["notes"]
                .to_string()
                .contains("stopped early"),
            "{done}"
        );
        assert_eq!(s, 200, "a best point has a report");
    }
    // Idempotent.
    let r = app.post_empty(&format!("/v1/fits/{id}/cancel")).await;
    assert_eq!(r.status(), 200);
    let again: serde_json::Value = r.json().await.unwrap();
    assert_eq!(again["status"], "cancelled");

    let r = app.post_empty(&format!("/v1/fits/{qid}/cancel")).await;
    let v: serde_json::Value = r.json().await.unwrap();
    assert!(
        v["status"] == "cancelled" || v["status"] == "running" || v["status"] == "succeeded",
        "{v}"
    );
    let done = app.wait_finished(&qid, Duration::from_secs(30)).await;
    // Deleting a finished fit removes it.
    let r = app.delete(&format!("/v1/fits/{qid}")).await;
    assert_eq!(r.status(), 204, "{done}");
    let (s, _) = app.get_json(&format!("/v1/fits/{qid}")).await;
    assert_eq!(s, 404);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_multipart_fit_of_two_trials() {
    let app = TestApp::spawn(2).await;
    let form = reqwest::multipart::Form::new()
        .part("recording", reqwest::multipart::Part::text(simulated_csv(30.0, 21)).file_name("t1.csv"))
        .part("recording", reqwest::multipart::Part::text(simulated_csv(30.0, 22)).file_name("t2.csv"))
        .text("options", r#"{"free": ["kp", "kn"], "duration_s": 300, "measures": ["RMS", "MV", "DS"], "recording": {"protocol": "matched"}}"#);
    let r = app.post_multipart("/v1/fits", form).await;
    assert_eq!(r.status(), 202);
    let v: serde_json::Value = r.json().await.unwrap();
    assert_eq!(v["request"]["recording"]["trials"], 2);
    assert_eq!(
        v["request"]["measures"],
        serde_json::json!(["RMS", "MV", "DS"])
    );
    let done = app
        .wait_finished(v["id"].as_str().unwrap(), Duration::from_secs(60))
        .await;
    assert_eq!(done["status"], "succeeded", "{done}");
    assert_eq!(done["result"]["protocol"]["segment_s"], 30.0);
    // The report shows every trial: the joint estimate beside each trial's
    // own fit, and the second trial's trace and spectrum.
    let html = app
        .get_typed(
            &format!("/v1/fits/{}/report", v["id"].as_str().unwrap()),
            None,
            "text/html",
        )
        .await;
    assert!(html.contains("<h2>Each trial</h2>") && html.contains("joint (2 trials)"));
    assert!(
        html.contains("<td>t1.csv") && html.contains("<td>t2.csv"),
        "a row per trial"
    );
    for id in ["figure-cop-2", "figure-spectrum-2"] {
        assert!(html.contains(&format!("id=\"{id}\"")), "{id} missing");
    }
    // A bad trial is named in the problem.
    let form = reqwest::multipart::Form::new()
        .part(
            "recording",
            reqwest::multipart::Part::text(simulated_csv(30.0, 21)).file_name("good.csv"),
        )
        .part(
            "recording",
            reqwest::multipart::Part::text("time_s,cop_ap_mm\n0,1\n0.01,x\n").file_name("bad.csv"),
        );
    let r = app.post_multipart("/v1/fits", form).await;
    assert_eq!(r.status(), 400);
    let v: serde_json::Value = r.json().await.unwrap();
    assert!(
        v["detail"].as_str().unwrap().starts_with("bad.csv: line 3"),
        "{v}"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn idempotency_and_pagination() {
    let app = TestApp::spawn(2).await;
    let send = |key: &'static str, body: serde_json::Value| {
        app.client
            .post(app.url("/v1/fits"))
            .header("idempotency-key", key)
            .json(&body)
            .send()
    };
    let r1 = send("k-1", quick_fit_body(1)).await.unwrap();
    assert_eq!(r1.status(), 202);
    let a: serde_json::Value = r1.json().await.unwrap();
    let r2 = send("k-1", quick_fit_body(1)).await.unwrap();
    assert_eq!(r2.status(), 200);
    let b: serde_json::Value = r2.json().await.unwrap();
    assert_eq!(a["id"], b["id"]);
    let r3 = send("k-1", quick_fit_body(2)).await.unwrap();
    assert_eq!(r3.status(), 422);
    let v: serde_json::Value = r3.json().await.unwrap();
    assert_eq!(problem_type(&v), "idempotency-key-reused");

    let mut ids = vec![a["id"].as_str().unwrap().to_string()];
    for seed in 10..14 {
        let r = app.post_json("/v1/fits", &quick_fit_body(seed)).await;
        let v: serde_json::Value = r.json().await.unwrap();
        ids.push(v["id"].as_str().unwrap().to_string());
    }
    // Newest first, pages of 2, no repeats.
    let mut seen = Vec::new();
    let mut token: Option<String> = None;
    loop {
        let path = match &token {
            Some(t) => format!("/v1/fits?page_size=2&page_token={t}"),
            None => "/v1/fits?page_size=2".to_string(),
        };
        let (s, v) = app.get_json(&path).await;
        assert_eq!(s, 200, "{v}");
        for f in v["fits"].as_array().unwrap() {
            assert!(f["result"].is_null());
            seen.push(f["id"].as_str().unwrap().to_string());
        }
        match v["next_page_token"].as_str() {
            Some(t) => token = Some(t.to_string()),
            None => break,
        }
    }
    let mut expected = ids.clone();
    expected.reverse();
    assert_eq!(seen, expected);
    let (s, v) = app.get_json("/v1/fits?page_token=garbage").await;
    assert_eq!(s, 400);
    assert_eq!(problem_type(&v), "invalid-page-token");
    let (s, _) = app.get_json("/v1/fits?status=bogus").await;
    assert_eq!(s, 400);

    for id in &ids {
        app.wait_finished(id, Duration::from_secs(120)).await;
    }
    let (_, v) = app
        .get_json("/v1/fits?status=succeeded&page_size=100")
        .await;
    assert_eq!(v["fits"].as_array().unwrap().len(), ids.len());
    let (_, v) = app.get_json("/v1/fits?status=queued").await;
    assert_eq!(v["fits"].as_array().unwrap().len(), 0);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn events_stream_ends_with_the_final_state() {
    let app = TestApp::spawn(1).await;
    let r = app.post_json("/v1/fits", &quick_fit_body(4)).await;
    let v: serde_json::Value = r.json().await.unwrap();
    let id = v["id"].as_str().unwrap();
    let r = app
        .client
        .get(app.url(&format!("/v1/fits/{id}/events")))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200);
    assert!(
        r.headers()["content-type"]
            .to_str()
            .unwrap()
            .starts_with("text/event-stream")
    );
    let text = tokio::time::timeout(Duration::from_secs(60), r.text())
        .await
        .unwrap()
        .unwrap();
    assert!(text.contains("event: status"), "{text}");
    assert!(text.contains("\"succeeded\""), "{text}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_full_queue_answers_503_and_keeps_what_it_accepted() {
    let app = TestApp::spawn_with(1, 1).await;
    let r = app.post_json("/v1/fits", &long_fit_body()).await;
    let running: serde_json::Value = r.json().await.unwrap();
    let rid = running["id"].as_str().unwrap().to_string();
    app.wait_status(&rid, "running", Duration::from_secs(30))
        .await;
    let r = app.post_json("/v1/fits", &quick_fit_body(1)).await;
    assert_eq!(r.status(), 202);
    let queued: serde_json::Value = r.json().await.unwrap();
    let r = app.post_json("/v1/fits", &quick_fit_body(2)).await;
    assert_eq!(r.status(), 503);
    assert!(r.headers().contains_key("retry-after"));
    let v: serde_json::Value = r.json().await.unwrap();
    assert_eq!(problem_type(&v), "queue-full");
    app.post_empty(&format!("/v1/fits/{rid}/cancel")).await;
    let done = app
        .wait_finished(queued["id"].as_str().unwrap(), Duration::from_secs(60))
        .await;
    assert_eq!(done["status"], "succeeded", "{done}");
}
