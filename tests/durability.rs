//! An accepted fit survives a crash: SIGKILL the server while a fit runs,
//! restart it on the same database, and every fit still succeeds.

mod common;

use std::process::Stdio;
use std::time::{Duration, Instant};
use tokio::process::Child;

async fn start_server(db: &str) -> (Child, String) {
    let args = [
        "serve",
        "--addr",
        "127.0.0.1:0",
        "--workers",
        "1",
        "--database-url",
        db,
    ];
    common::spawn_binary(&args, "warn", Stdio::inherit()).await
}

async fn get(client: &reqwest::Client, url: String) -> serde_json::Value {
    client.get(url).send().await.unwrap().json().await.unwrap()
}

async fn post(
    client: &reqwest::Client,
    url: String,
    body: &serde_json::Value,
) -> serde_json::Value {
    client
        .post(url)
        .json(body)
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap()
}

fn fit_body(seed: u64) -> serde_json::Value {
    serde_json::json!({
        "target": {"protocol": "full-record", "measures": {
            "MD": 2.2, "RMS": 2.8, "MV": 5.9, "RMSV": 7.4, "MFREQ": 0.47, "P95": 0.51, "FREQD": 0.91, "DS": 2.35}},
        "options": {"seed": seed, "duration_s": 800.0, "engine": "simulation"}
    })
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn accepted_fits_survive_sigkill() {
    let dir = tempfile::tempdir().unwrap();
    let db = format!("sqlite://{}", dir.path().join("durable.db").display());
    let client = reqwest::Client::new();
    let (mut child, base) = start_server(&db).await;

    let mut ids = Vec::new();
    for seed in 1..=3 {
        let r = client
            .post(format!("{base}/v1/fits"))
            .json(&fit_body(seed))
            .send()
            .await
            .unwrap();
        assert_eq!(r.status(), 202);
        let v: serde_json::Value = r.json().await.unwrap();
        ids.push(v["id"].as_str().unwrap().to_string());
    }
    // Wait until one is running, then kill the process outright.
    let t = Instant::now();
    loop {
        let v = get(&client, format!("{base}/v1/fits/{}", ids[0])).await;
        if v["status"] == "running" {
            break;
        }
        assert!(t.elapsed() < Duration::from_secs(30), "never started: {v}");
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    child.start_kill().unwrap();
    let _ = child.wait().await;

    let (_child2, base2) = start_server(&db).await;
    let t = Instant::now();
    for id in &ids {
        loop {
            let v = get(&client, format!("{base2}/v1/fits/{id}")).await;
            match v["status"].as_str() {
                Some("succeeded") => {
                    assert!(v["result"]["params"]["kp"].as_f64().unwrap() > 0.0);
                    break;
                }
                Some("queued" | "running") => {}
                other => panic!("fit {id} ended {other:?}: {v}"),
            }
            assert!(
                t.elapsed() < Duration::from_secs(240),
                "fit {id} did not finish: {v}"
            );
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
    }
    // The first fit was interrupted and run again.
    let v = get(&client, format!("{base2}/v1/fits?page_size=10")).await;
    assert_eq!(v["fits"].as_array().unwrap().len(), 3);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sigterm_hands_a_running_fit_back_to_the_queue() {
    let dir = tempfile::tempdir().unwrap();
    let db = format!("sqlite://{}", dir.path().join("term.db").display());
    let client = reqwest::Client::new();
    let (mut child, base) = start_server(&db).await;
    let long = serde_json::json!({
        "target": {"measures": {"MD": 2.2, "RMS": 2.8, "MV": 5.9, "DS": 2.35}},
        "options": {"duration_s": 3600.0, "max_evaluations": 20000, "profile_kn": false, "engine": "simulation"}
    });
    let v = post(&client, format!("{base}/v1/fits"), &long).await;
    let id = v["id"].as_str().unwrap().to_string();
    let t = Instant::now();
    loop {
        let v = get(&client, format!("{base}/v1/fits/{id}")).await;
        if v["status"] == "running" {
            break;
        }
        assert!(t.elapsed() < Duration::from_secs(30));
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    let pid = child.id().expect("pid").to_string();
    let t = Instant::now();
    assert!(
        std::process::Command::new("kill")
            .args(["-TERM", &pid])
            .status()
            .unwrap()
            .success()
    );
    let status = tokio::time::timeout(Duration::from_secs(20), child.wait())
        .await
        .expect("exits after SIGTERM")
        .unwrap();
    assert!(status.success(), "{status:?}");
    assert!(
        t.elapsed() < Duration::from_secs(10),
        "shutdown took {:?}",
        t.elapsed()
    );

    // Restarted, the fit is still there and running again, not cancelled.
    let (_child2, base2) = start_server(&db).await;
    let t = Instant::now();
    loop {
        let v = get(&client, format!("{base2}/v1/fits/{id}")).await;
        assert!(v["status"] == "queued" || v["status"] == "running", "{v}");
        if v["status"] == "running" {
            break;
        }
        assert!(t.elapsed() < Duration::from_secs(30));
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    client
        .post(format!("{base2}/v1/fits/{id}/cancel"))
        .send()
        .await
        .unwrap();
}
