//! API latency with every worker busy, and fit throughput.
//! `cargo bench --bench api_load` (starts the release binary on a loopback port).

use std::process::Stdio;
use std::time::{Duration, Instant};
use tokio::io::{AsyncBufReadExt, BufReader};

fn percentile(sorted: &[f64], q: f64) -> f64 {
    let i = ((sorted.len() as f64 - 1.0) * q).round() as usize;
    sorted[i.min(sorted.len() - 1)]
}

fn report(what: &str, lat: &[f64]) {
    println!(
        "{what} at 200/s, 10 s: p50 {:.2} ms, p99 {:.2} ms, max {:.2} ms ({} requests)",
        percentile(lat, 0.5),
        percentile(lat, 0.99),
        lat[lat.len() - 1],
        lat.len()
    );
}

/// Open-loop load: one request every 1/rate s for `secs`, latencies in ms.
async fn load<F, Fut>(rate: f64, secs: f64, make: F) -> Vec<f64>
where
    F: Fn() -> Fut,
    Fut: std::future::Future<Output = bool> + Send + 'static,
{
    let n = (rate * secs) as usize;
    let period = Duration::from_secs_f64(1.0 / rate);
    let start = Instant::now();
    let mut handles = Vec::with_capacity(n);
    for i in 0..n {
        let due = start + period * i as u32;
        tokio::time::sleep_until(due.into()).await;
        let fut = make();
        handles.push(tokio::spawn(async move {
            let t = Instant::now();
            let ok = fut.await;
            (ok, t.elapsed().as_secs_f64() * 1000.0)
        }));
    }
    let mut lat = Vec::with_capacity(n);
    let mut failed = 0;
    for h in handles {
        if let Ok((ok, ms)) = h.await {
            if ok { lat.push(ms) } else { failed += 1 }
        }
    }
    assert_eq!(failed, 0, "{failed} requests failed");
    lat.sort_by(f64::total_cmp);
    lat
}

fn long_fit() -> serde_json::Value {
    serde_json::json!({
        "target": {"protocol": "full-record", "measures": {"MD": 2.2, "RMS": 2.8, "MV": 5.9, "RMSV": 7.4, "DS": 2.35, "MFREQ": 0.47, "P95": 0.51}},
        "options": {"duration_s": 3600.0, "max_evaluations": 20000, "profile_kn": false, "engine": "simulation"}
    })
}

/// The service on a loopback port with `workers` workers: its process,
/// the folder of its database and its base URL.
async fn start_server(workers: usize) -> (tokio::process::Child, tempfile::TempDir, String) {
    let dir = tempfile::tempdir().expect("temp dir");
    let db = format!("sqlite://{}", dir.path().join("bench.db").display());
    let mut child = tokio::process::Command::new(env!("CARGO_BIN_EXE_swayfit"))
        .args([
            "serve",
            "--addr",
            "127.0.0.1:0",
            "--workers",
            &workers.to_string(),
            "--database-url",
            &db,
        ])
        .env("RUST_LOG", "warn")
        .stdout(Stdio::piped())
        .kill_on_drop(true)
        .spawn()
        .expect("server starts");
    let mut lines = BufReader::new(child.stdout.take().expect("stdout")).lines();
    let line = lines
        .next_line()
        .await
        .expect("read")
        .expect("address line");
    let base = line.trim_start_matches("listening on ").trim().to_string();
    (child, dir, base)
}

/// Queues a long fit per worker and waits until every worker is busy; their ids.
async fn busy_every_worker(client: &reqwest::Client, base: &str, workers: usize) -> Vec<String> {
    // Busy every worker with a long fit.
    let mut busy = Vec::new();
    for _ in 0..workers {
        let v: serde_json::Value = client
            .post(format!("{base}/v1/fits"))
            .json(&long_fit())
            .send()
            .await
            .unwrap()
            .json()
            .await
            .unwrap();
        busy.push(v["id"].as_str().unwrap().to_string());
    }
    loop {
        let v: serde_json::Value = client
            .get(format!("{base}/metrics"))
            .send()
            .await
            .unwrap()
            .text()
            .await
            .map(|t| {
                serde_json::json!(
                    t.lines()
                        .find(|l| l.starts_with("swayfit_fitting_threads_busy"))
                        .unwrap_or("")
                        .to_string()
                )
            })
            .unwrap();
        if v.as_str().unwrap_or("").ends_with(&format!(" {workers}")) {
            break;
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    println!("all {workers} workers busy with long fits");
    busy
}

/// GET and POST latency at 200 requests/s while every worker is busy.
async fn latency_while_busy(client: &reqwest::Client, base: &str, busy: &[String], csv: &str) {
    let id = busy[0].clone();
    let get = load(200.0, 10.0, || {
        let c = client.clone();
        let url = format!("{base}/v1/fits/{id}");
        async move {
            c.get(url)
                .send()
                .await
                .map(|r| r.status().is_success())
                .unwrap_or(false)
        }
    })
    .await;
    report("GET /v1/fits/{id}", &get);
    let post = load(200.0, 10.0, || {
        let c = client.clone();
        let url = format!("{base}/v1/measures");
        let body = csv.to_string();
        async move {
            c.post(url)
                .header("content-type", "text/csv")
                .body(body)
                .send()
                .await
                .map(|r| r.status().is_success())
                .unwrap_or(false)
        }
    })
    .await;
    report("POST /v1/measures (60-s recording)", &post);
    for id in busy {
        client
            .post(format!("{base}/v1/fits/{id}/cancel"))
            .send()
            .await
            .unwrap();
    }
}

/// Fits per minute of standard measures fits, `workers` at a time.
async fn measures_throughput(client: &reqwest::Client, base: &str, workers: usize) {
    // Throughput: standard 4-parameter fits of an 800-s target, `workers` at a time.
    let target = serde_json::json!({"protocol": "full-record", "measures": {
        "MD": 2.1, "RMS": 2.6, "MAXD": 9.0, "MV": 6.3, "RMSV": 7.9, "MFREQ": 0.52, "POWER": 7.0,
        "P95": 0.6, "CFREQ": 0.28, "FREQD": 0.9, "DS": 2.7, "TC": 1.0, "XC": 4.6}});
    tokio::time::sleep(Duration::from_secs(1)).await;
    let n = 6;
    let start = Instant::now();
    let mut ids = Vec::new();
    for seed in 1..=n {
        let body = serde_json::json!({"target": target, "options": {"seed": seed, "engine": "simulation"}});
        ids.push(submit(client.post(format!("{base}/v1/fits")).json(&body)).await);
    }
    let evals = wait_all(client, base, &ids).await;
    let secs = start.elapsed().as_secs_f64();
    println!(
        "throughput: {n} standard fits in {secs:.1} s with {workers} workers = {:.1} fits/minute ({:.0} evaluations per fit)",
        n as f64 * 60.0 / secs,
        evals as f64 / n as f64
    );
}

/// Fits per minute of spectral fits of 60-s recordings uploaded as CSV.
async fn spectral_throughput(client: &reqwest::Client, base: &str, workers: usize) {
    // Throughput of spectral fits: 60-s recordings uploaded as CSV (spec §11).
    let csv = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/examples/data/center-normal-60s.csv"
    ))
    .unwrap();
    let n = 200;
    let start = Instant::now();
    let mut ids = Vec::new();
    for _ in 0..n {
        let req = client
            .post(format!("{base}/v1/fits"))
            .header("content-type", "text/csv")
            .body(csv.clone());
        ids.push(submit(req).await);
    }
    let evals = wait_all(client, base, &ids).await;
    let secs = start.elapsed().as_secs_f64();
    println!(
        "throughput: {n} spectral fits of a 60-s recording in {secs:.1} s with {workers} workers = {:.0} fits/minute ({:.0} likelihood evaluations per fit)",
        n as f64 * 60.0 / secs,
        evals as f64 / n as f64
    );
}

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() {
    let workers = 2;
    let (mut child, _dir, base) = start_server(workers).await;
    let client = reqwest::Client::builder()
        .pool_max_idle_per_host(256)
        .build()
        .expect("client");
    let csv = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/examples/data/center-normal-60s.csv"
    ))
    .expect("example");
    let busy = busy_every_worker(&client, &base, workers).await;
    latency_while_busy(&client, &base, &busy, &csv).await;
    measures_throughput(&client, &base, workers).await;
    spectral_throughput(&client, &base, workers).await;
    let _ = child.kill().await;
}

/// Queues one fit; its id.
async fn submit(req: reqwest::RequestBuilder) -> String {
    let v: serde_json::Value = req.send().await.unwrap().json().await.unwrap();
    v["id"].as_str().unwrap().to_string()
}

/// Waits until every fit in `ids` has succeeded; the evaluations they took.
async fn wait_all(client: &reqwest::Client, base: &str, ids: &[String]) -> u64 {
    let mut evals = 0;
    for id in ids {
        loop {
            let v: serde_json::Value = client
                .get(format!("{base}/v1/fits/{id}"))
                .send()
                .await
                .unwrap()
                .json()
                .await
                .unwrap();
            if v["status"] == "succeeded" {
                evals += v["result"]["evaluations"].as_u64().unwrap_or(0);
                break;
            }
            assert!(v["status"] == "queued" || v["status"] == "running", "{v}");
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    }
    evals
}
