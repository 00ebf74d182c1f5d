//! The process as an operator meets it: an accepted fit survives a crash
//! (SIGKILL, restart on the same database), SIGTERM hands fits back and
//! exits in bounded time with clients connected, SIGHUP reloads keys, one
//! process per SQLite file, bad settings stop the start.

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
        "target": {"measures": {"MD": 2.2, "RMS": 2.8, "MV": 5.9, "DS": 2.35, "MFREQ": 0.47}},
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

async fn wait_running(client: &reqwest::Client, base: &str, id: &str) {
    let t = Instant::now();
    loop {
        let v = get(client, format!("{base}/v1/fits/{id}")).await;
        if v["status"] == "running" {
            return;
        }
        assert!(t.elapsed() < Duration::from_secs(30), "never started: {v}");
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

fn signal(child: &Child, name: &str) {
    let pid = child.id().expect("pid").to_string();
    assert!(
        std::process::Command::new("kill")
            .args([&format!("-{name}"), &pid])
            .status()
            .unwrap()
            .success()
    );
}

fn long_fit() -> serde_json::Value {
    serde_json::json!({
        "target": {"measures": {"MD": 2.2, "RMS": 2.8, "MV": 5.9, "DS": 2.35, "MFREQ": 0.47}},
        "options": {"duration_s": 3600.0, "max_evaluations": 20000, "profile_kn": false, "engine": "simulation"}
    })
}

/// A client following the fit and a client that never finishes its request
/// once kept the process alive until the fit ended (or for ever): now the
/// fit goes back first, the stream gets a last event, and exit is bounded.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sigterm_keeps_its_promise_with_clients_connected() {
    use tokio::io::AsyncWriteExt;
    let dir = tempfile::tempdir().unwrap();
    let db = format!("sqlite://{}", dir.path().join("grace.db").display());
    let client = reqwest::Client::new();
    let args = [
        "serve",
        "--addr",
        "127.0.0.1:0",
        "--workers",
        "1",
        "--database-url",
        &db,
        "--shutdown-grace",
        "3",
    ];
    let (mut child, base) = common::spawn_binary(&args, "warn", Stdio::inherit()).await;
    let v = post(&client, format!("{base}/v1/fits"), &long_fit()).await;
    let id = v["id"].as_str().unwrap().to_string();
    wait_running(&client, &base, &id).await;
    // An event stream, read in the background.
    let mut events = client
        .get(format!("{base}/v1/fits/{id}/events"))
        .send()
        .await
        .unwrap();
    let watcher = tokio::spawn(async move {
        let mut text = String::new();
        while let Ok(Some(chunk)) = events.chunk().await {
            text.push_str(&String::from_utf8_lossy(&chunk));
        }
        text
    });
    // A request whose body never comes.
    let addr = base.trim_start_matches("http://").to_string();
    let mut half = tokio::net::TcpStream::connect(&addr).await.unwrap();
    half.write_all(b"POST /v1/measures HTTP/1.1\r\nHost: x\r\nContent-Type: text/csv\r\nContent-Length: 1000\r\n\r\nti")
        .await
        .unwrap();
    tokio::time::sleep(Duration::from_millis(700)).await;
    let t = Instant::now();
    signal(&child, "TERM");
    let status = tokio::time::timeout(Duration::from_secs(20), child.wait())
        .await
        .expect("exits after SIGTERM")
        .unwrap();
    assert!(status.success(), "{status:?}");
    eprintln!("exited {:?} after SIGTERM (grace 3 s)", t.elapsed());
    assert!(
        t.elapsed() < Duration::from_secs(6),
        "shutdown took {:?}",
        t.elapsed()
    );
    let text = tokio::time::timeout(Duration::from_secs(5), watcher)
        .await
        .expect("the stream ended")
        .unwrap();
    assert!(text.contains("event: shutdown"), "{text}");
    // The fit was handed back, not finished or lost.
    let (_child2, base2) = start_server(&db).await;
    let v = get(&client, format!("{base2}/v1/fits/{id}")).await;
    assert!(v["status"] == "queued" || v["status"] == "running", "{v}");
    client
        .post(format!("{base2}/v1/fits/{id}/cancel"))
        .send()
        .await
        .unwrap();
}

/// SIGHUP re-reads the key file: a token added works, a token removed is
/// refused, a broken file keeps the keys in force; the process lives on.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sighup_reloads_the_key_file() {
    use std::os::unix::fs::PermissionsExt;
    let dir = tempfile::tempdir().unwrap();
    let db = format!("sqlite://{}", dir.path().join("keys.db").display());
    let keys = dir.path().join("keys.txt");
    let write_keys = |text: &str| {
        std::fs::write(&keys, text).unwrap();
        std::fs::set_permissions(&keys, std::fs::Permissions::from_mode(0o600)).unwrap();
    };
    const OLD: &str = "5e1f9a3c7b2d8e4f6a0c";
    const NEW: &str = "8c4a2f6e0b9d3c7a1e5f";
    write_keys(&format!("lab-a {OLD}\n"));
    let args = [
        "serve",
        "--addr",
        "127.0.0.1:0",
        "--database-url",
        &db,
        "--api-key-file",
        keys.to_str().unwrap(),
    ];
    let (mut child, base) = common::spawn_binary(&args, "warn", Stdio::inherit()).await;
    let client = reqwest::Client::new();
    let status = |token: &'static str| {
        let req = client.get(format!("{base}/v1/fits")).bearer_auth(token);
        async move { req.send().await.unwrap().status().as_u16() }
    };
    assert_eq!((status(OLD).await, status(NEW).await), (200, 401));
    write_keys(&format!("lab-a {NEW}\n"));
    signal(&child, "HUP");
    let t = Instant::now();
    while status(NEW).await != 200 {
        assert!(
            t.elapsed() < Duration::from_secs(10),
            "the new key never took effect"
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    assert_eq!(status(OLD).await, 401, "the withdrawn key still works");
    // A file that does not read keeps the keys in force.
    write_keys("lab-a short\n");
    signal(&child, "HUP");
    tokio::time::sleep(Duration::from_millis(500)).await;
    assert_eq!(status(NEW).await, 200);
    assert!(
        child.try_wait().unwrap().is_none(),
        "SIGHUP ended the process"
    );
}

/// A second `serve` on the same SQLite file once re-queued and stole the
/// first one's running fits, even when it could not bind its port.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_second_process_on_one_sqlite_file_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let db = format!("sqlite://{}", dir.path().join("one.db").display());
    let client = reqwest::Client::new();
    let (_child, base) = start_server(&db).await;
    let v = post(&client, format!("{base}/v1/fits"), &long_fit()).await;
    let id = v["id"].as_str().unwrap().to_string();
    wait_running(&client, &base, &id).await;
    let out = tokio::process::Command::new(env!("CARGO_BIN_EXE_swayfit"))
        .args(["serve", "--addr", "127.0.0.1:0", "--database-url", &db])
        .output()
        .await
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("in use by another swayfit process"), "{err}");
    assert!(!String::from_utf8_lossy(&out.stdout).contains("listening"));
    let v = get(&client, format!("{base}/v1/fits/{id}")).await;
    assert_eq!(v["status"], "running", "{v}");
    client
        .post(format!("{base}/v1/fits/{id}/cancel"))
        .send()
        .await
        .unwrap();
}

/// `--cors-origin '*'` once panicked after "listening"; now every bad
/// origin stops the start with a message.
#[test]
fn bad_cors_origins_are_refused_before_listening() {
    let dir = tempfile::tempdir().unwrap();
    let db = format!("sqlite://{}", dir.path().join("cors.db").display());
    for origin in ["*", "null", "https://lab.example/"] {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_swayfit"))
            .args([
                "serve",
                "--addr",
                "127.0.0.1:0",
                "--database-url",
                &db,
                "--cors-origin",
                origin,
            ])
            .output()
            .unwrap();
        assert!(!out.status.success(), "{origin}");
        assert!(
            !String::from_utf8_lossy(&out.stdout).contains("listening"),
            "{origin}"
        );
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            err.contains("--cors-origin") && !err.contains("panicked"),
            "{origin}: {err}"
        );
    }
}

/// SIGTERM while the store is locked by another process's writer (as a
/// slow or busy disk makes it): the fit cannot be handed back within the
/// grace, yet the process exits within grace + 1 s, and the fit is queued
/// again when the service starts next (never left `running`).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sigterm_exits_within_its_grace_when_the_store_is_slow() {
    use sqlx::Connection;
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("slow.db");
    let db = format!("sqlite://{}", path.display());
    let client = reqwest::Client::new();
    let grace_s = 2.0;
    let args = [
        "serve",
        "--addr",
        "127.0.0.1:0",
        "--workers",
        "1",
        "--database-url",
        &db,
        "--shutdown-grace",
        "2",
    ];
    let (mut child, base) = common::spawn_binary(&args, "warn", Stdio::inherit()).await;
    let long = serde_json::json!({
        "target": {"measures": {"MD": 2.2, "RMS": 2.8, "MV": 5.9, "DS": 2.35, "MFREQ": 0.47}},
        "options": {"duration_s": 3600.0, "max_evaluations": 20000, "profile_kn": false, "engine": "simulation"}
    });
    let v = post(&client, format!("{base}/v1/fits"), &long).await;
    let id = v["id"].as_str().unwrap().to_string();
    wait_running(&client, &base, &id).await;
    // Another writer holds the database: every write of the service waits
    // for SQLite's busy timeout (10 s), longer than the grace.
    let mut lock = sqlx::SqliteConnection::connect(&db).await.unwrap();
    sqlx::query("BEGIN EXCLUSIVE")
        .execute(&mut lock)
        .await
        .unwrap();
    let t = Instant::now();
    signal(&child, "TERM");
    let status = tokio::time::timeout(Duration::from_secs(20), child.wait())
        .await
        .expect("exits after SIGTERM")
        .unwrap();
    let took = t.elapsed();
    assert!(status.success(), "{status:?}");
    assert!(
        took < Duration::from_secs_f64(grace_s + 1.0),
        "shutdown took {took:?} with a {grace_s}-s grace"
    );
    sqlx::query("ROLLBACK").execute(&mut lock).await.unwrap();
    drop(lock);
    // Started again, the fit runs again: it was queued, not lost.
    let (_child2, base2) = common::spawn_binary(&args, "warn", Stdio::inherit()).await;
    wait_running(&client, &base2, &id).await;
    client
        .post(format!("{base2}/v1/fits/{id}/cancel"))
        .send()
        .await
        .unwrap();
}
