//! What storage costs as uploads grow: the latency and memory of listing 20
//! fits whose requests hold two 3600-s trials each (~14 MB of stored
//! request per fit), and the bytes the server writes per second while such
//! a fit runs (its progress heartbeat once rewrote the whole request).
//!
//! `cargo bench --bench storage` runs the release binary; `SWAYFIT_BIN=PATH
//! cargo bench --bench storage` measures another build (an earlier release,
//! for the before/after table in docs/performance.md).

use std::process::Stdio;
use std::time::{Duration, Instant};
use tokio::io::{AsyncBufReadExt, BufReader};

/// A `time_s,cop_ap_mm` recording of `secs` s at 100 Hz.
fn recording(secs: usize, seed: u64) -> String {
    let mut s = String::from("time_s,cop_ap_mm\n");
    let mut x = 0.0f64;
    let mut state = seed.wrapping_mul(6364136223846793005).wrapping_add(1);
    for i in 0..secs * 100 {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let u = (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
        x = 0.995 * x + u;
        s.push_str(&format!("{:.2},{:.4}\n", i as f64 / 100.0, x));
    }
    s
}

/// A process's counter from /proc (`wchar` of io, `VmHWM` of status).
fn proc_field(pid: u32, file: &str, key: &str) -> u64 {
    std::fs::read_to_string(format!("/proc/{pid}/{file}"))
        .unwrap_or_default()
        .lines()
        .find_map(|l| {
            let rest = l.strip_prefix(key)?.trim_start_matches(':').trim();
            rest.split_whitespace().next()?.parse().ok()
        })
        .unwrap_or(0)
}

/// Submits a fit of two long trials with `options` (JSON); returns its id.
async fn submit(
    client: &reqwest::Client,
    base: &str,
    trials: &[String],
    options: serde_json::Value,
) -> String {
    let mut form = reqwest::multipart::Form::new().part(
        "options",
        reqwest::multipart::Part::text(options.to_string()),
    );
    for (i, t) in trials.iter().enumerate() {
        form = form.part(
            "recording",
            reqwest::multipart::Part::text(t.clone()).file_name(format!("trial-{i}.csv")),
        );
    }
    let r = client
        .post(format!("{base}/v1/fits"))
        .multipart(form)
        .send()
        .await
        .expect("submit");
    let status = r.status();
    let v: serde_json::Value = r.json().await.expect("json");
    assert!(status.is_success(), "{status}: {v}");
    v["id"].as_str().expect("id").to_string()
}

async fn status(client: &reqwest::Client, base: &str, id: &str) -> String {
    let v: serde_json::Value = client
        .get(format!("{base}/v1/fits/{id}"))
        .send()
        .await
        .expect("get")
        .json()
        .await
        .expect("json");
    v["status"].as_str().unwrap_or("").to_string()
}

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() {
    let bin = std::env::var("SWAYFIT_BIN").unwrap_or_else(|_| env!("CARGO_BIN_EXE_swayfit").into());
    let dir = tempfile::tempdir().expect("temp dir");
    let db = format!("sqlite://{}", dir.path().join("bench.db").display());
    let mut child = tokio::process::Command::new(&bin)
        .args([
            "serve",
            "--addr",
            "127.0.0.1:0",
            "--workers",
            "1",
            "--database-url",
            &db,
        ])
        .env("RUST_LOG", "warn")
        .stdout(Stdio::piped())
        .kill_on_drop(true)
        .spawn()
        .expect("server starts");
    let pid = child.id().expect("pid");
    let mut lines = BufReader::new(child.stdout.take().expect("stdout")).lines();
    let line = lines.next_line().await.expect("line").expect("address");
    let base = line.trim_start_matches("listening on ").trim().to_string();
    let client = reqwest::Client::builder()
        .timeout(Duration::from_secs(600))
        .build()
        .expect("client");
    let trials = [recording(3600, 1), recording(3600, 2)];
    let upload_mb = trials.iter().map(String::len).sum::<usize>() as f64 / 1e6;

    // A long fit of the two trials (the measures method simulates 3600 s per
    // evaluation): the bytes the process writes per second while it runs.
    let long = serde_json::json!({"free": ["kp", "kd", "delay", "kn"], "method": "measures", "engine": "simulation",
        "duration_s": 3600, "max_evaluations": 20000, "profile_kn": false});
    let id = submit(&client, &base, &trials, long).await;
    let t = Instant::now();
    while status(&client, &base, &id).await != "running" {
        assert!(
            t.elapsed() < Duration::from_secs(120),
            "the fit never started"
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    tokio::time::sleep(Duration::from_secs(2)).await;
    let (w0, t0) = (proc_field(pid, "io", "wchar"), Instant::now());
    tokio::time::sleep(Duration::from_secs(10)).await;
    let written = proc_field(pid, "io", "wchar") - w0;
    let per_s = written as f64 / t0.elapsed().as_secs_f64();
    println!(
        "a running fit of a {upload_mb:.1}-MB upload (2 × 3600 s): {:.1} kB written per fit-second",
        per_s / 1e3
    );

    // 19 more such fits wait behind it: list all 20.
    let mut ids = vec![id];
    for i in 0..19 {
        ids.push(
            submit(
                &client,
                &base,
                &trials,
                serde_json::json!({"free": ["kn"], "seed": i, "duration_s": 3600}),
            )
            .await,
        );
    }
    let hwm0 = proc_field(pid, "status", "VmHWM");
    let mut ms = Vec::new();
    for _ in 0..10 {
        let t = Instant::now();
        let r = client
            .get(format!("{base}/v1/fits?page_size=20"))
            .send()
            .await
            .expect("list");
        assert_eq!(r.status(), 200);
        let v: serde_json::Value = r.json().await.expect("json");
        assert_eq!(v["fits"].as_array().map(Vec::len), Some(20));
        ms.push(t.elapsed().as_secs_f64() * 1000.0);
    }
    ms.sort_by(f64::total_cmp);
    let hwm1 = proc_field(pid, "status", "VmHWM");
    println!(
        "GET /v1/fits?page_size=20 over 20 such fits: median {:.1} ms, max {:.1} ms; peak RSS {} → {} MB",
        ms[ms.len() / 2],
        ms[ms.len() - 1],
        hwm0 / 1024,
        hwm1 / 1024
    );
    for id in &ids {
        let _ = client
            .post(format!("{base}/v1/fits/{id}/cancel"))
            .send()
            .await;
    }
    let _ = child.start_kill();
}
