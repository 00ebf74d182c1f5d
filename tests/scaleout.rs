//! Two `swayfit serve` processes on one PostgreSQL database, as behind a
//! load balancer: fits submitted to either are listed by both; SIGKILL one
//! while it fits and the other takes its fits over when their leases
//! expire; every accepted fit succeeds exactly once (the processes' logs
//! name each fit's end once). The same with an API-only `serve --workers 0`
//! and two `swayfit worker`s. Needs `SWAYFIT_TEST_POSTGRES_URL`.

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::{Duration, Instant};
use tokio::process::Child;

/// Lease of the test instances, s: a dead instance's fits move after this.
const LEASE_S: &str = "3";

struct Instance {
    child: Child,
    base: String,
    log: PathBuf,
}

/// The binary with `args`, its stderr appended to `log`: the child and the
/// first line it printed.
async fn spawn_logged(args: &[&str], log: &Path) -> (Child, String) {
    let err = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(log)
        .expect("log file");
    common::spawn_binary(args, "info", Stdio::from(err)).await
}

async fn start_instance(db: &str, log: &Path) -> Instance {
    let args = [
        "serve",
        "--addr",
        "127.0.0.1:0",
        "--workers",
        "1",
        "--lease-seconds",
        LEASE_S,
        "--database-url",
        db,
    ];
    let (child, base) = spawn_logged(&args, log).await;
    Instance {
        child,
        base,
        log: log.to_path_buf(),
    }
}

/// A `swayfit worker` with one thread and its metrics on a loopback port
/// (`base` is that port's URL).
async fn start_worker(db: &str, log: &Path) -> Instance {
    let args = [
        "worker",
        "--workers",
        "1",
        "--lease-seconds",
        LEASE_S,
        "--metrics-addr",
        "127.0.0.1:0",
        "--status-every-s",
        "1",
        "--database-url",
        db,
    ];
    let (child, line) = spawn_logged(&args, log).await;
    let base = line
        .strip_prefix("metrics on ")
        .unwrap_or_else(|| panic!("the worker printed {line:?}"))
        .to_string();
    Instance {
        child,
        base,
        log: log.to_path_buf(),
    }
}

impl Instance {
    /// Ids of the fits this instance's log says it started or finished.
    fn logged(&self, event: &str) -> Vec<(String, String)> {
        let text = std::fs::read_to_string(&self.log).unwrap_or_default();
        text.lines()
            .filter(|l| l.contains(event))
            .filter_map(|l| {
                let id = l.split("fit=").nth(1)?.split_whitespace().next()?;
                Some((id.to_string(), l.to_string()))
            })
            .collect()
    }
}

/// A fit that runs a few seconds (simulations, so that a kill lands mid-fit).
fn fit_body(seed: u64) -> serde_json::Value {
    serde_json::json!({
        "target": {"protocol": "full-record", "measures": {
            "MD": 2.2, "RMS": 2.8, "MV": 5.9, "RMSV": 7.4, "MFREQ": 0.47, "P95": 0.51, "FREQD": 0.91, "DS": 2.35}},
        "options": {"seed": seed, "duration_s": 800.0, "engine": "simulation"}
    })
}

async fn submit(client: &reqwest::Client, base: &str, body: &serde_json::Value) -> String {
    let r = client
        .post(format!("{base}/v1/fits"))
        .json(body)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 202);
    let v: serde_json::Value = r.json().await.unwrap();
    v["id"].as_str().unwrap().to_string()
}

async fn get(client: &reqwest::Client, url: String) -> serde_json::Value {
    client.get(url).send().await.unwrap().json().await.unwrap()
}

async fn listed(client: &reqwest::Client, base: &str) -> Vec<String> {
    let v = get(client, format!("{base}/v1/fits?page_size=100")).await;
    v["fits"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f["id"].as_str().unwrap().to_string())
        .collect()
}

/// Waits until `victim` has finished one of `ids` and is running another,
/// then SIGKILLs it; returns the fit it was running.
async fn kill_mid_fit(
    client: &reqwest::Client,
    victim: &mut Instance,
    survivor: &str,
    ids: &[String],
) -> String {
    let t = Instant::now();
    let caught = loop {
        let started: Vec<String> = victim
            .logged("fit started")
            .into_iter()
            .map(|(id, _)| id)
            .collect();
        let finished = victim.logged("fit finished").len();
        let mut running = None;
        for id in started.iter().filter(|id| finished > 0 && ids.contains(id)) {
            let v = get(client, format!("{survivor}/v1/fits/{id}")).await;
            if v["status"] == "running" {
                running = Some(id.clone());
            }
        }
        if let Some(id) = running {
            break id;
        }
        assert!(
            t.elapsed() < Duration::from_secs(60),
            "the instance never ran a fit"
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    };
    victim.child.start_kill().unwrap();
    let _ = victim.child.wait().await;
    caught
}

async fn wait_all_succeeded(client: &reqwest::Client, base: &str, ids: &[String]) {
    let t = Instant::now();
    for id in ids {
        loop {
            let v = get(client, format!("{base}/v1/fits/{id}")).await;
            match v["status"].as_str() {
                Some("succeeded") => break,
                Some("queued" | "running") => {}
                other => panic!("fit {id} ended {other:?}: {v}"),
            }
            assert!(
                t.elapsed() < Duration::from_secs(300),
                "fit {id} did not finish: {v}"
            );
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
    }
}

/// Each fit's end is logged exactly once across all instances.
fn assert_finished_once(instances: &[&Instance], ids: &[String]) {
    let mut ends: BTreeMap<String, usize> = BTreeMap::new();
    for i in instances {
        for (id, _) in i.logged("fit finished") {
            *ends.entry(id).or_default() += 1;
        }
    }
    for id in ids {
        assert_eq!(
            ends.get(id),
            Some(&1),
            "fit {id} finished {:?} times",
            ends.get(id)
        );
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn two_instances_survive_the_loss_of_either() {
    let Some(db) = common::postgres_database().await else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let client = reqwest::Client::new();
    let mut a = start_instance(&db, &dir.path().join("a.log")).await;
    let mut b = start_instance(&db, &dir.path().join("b.log")).await;

    // Round 1: fits submitted to both; A dies mid-fit, B finishes everything.
    let mut ids = Vec::new();
    for seed in 1..=6 {
        let base = if seed % 2 == 0 { &a.base } else { &b.base };
        ids.push(submit(&client, base, &fit_body(seed)).await);
    }
    for base in [&a.base, &b.base] {
        let seen = listed(&client, base).await;
        assert!(
            ids.iter().all(|id| seen.contains(id)),
            "{base} lists {seen:?}"
        );
    }
    let taken = kill_mid_fit(&client, &mut a, &b.base, &ids).await;
    wait_all_succeeded(&client, &b.base, &ids).await;
    let restarted = b
        .logged("fit started")
        .into_iter()
        .any(|(id, line)| id == taken && line.contains("attempt=2"));
    assert!(
        restarted,
        "B did not take over {taken}: {:?}",
        b.logged("fit started")
    );
    assert_finished_once(&[&a, &b], &ids);
    eprintln!(
        "round 1: A killed while fitting {taken}; B ran it again; all {} fits succeeded, each finished once (A {}, B {})",
        ids.len(),
        a.logged("fit finished").len(),
        b.logged("fit finished").len()
    );

    // Round 2: A comes back; B dies mid-fit, A finishes everything.
    let mut a = start_instance(&db, &dir.path().join("a2.log")).await;
    let mut more = Vec::new();
    for seed in 7..=10 {
        let base = if seed % 2 == 0 { &a.base } else { &b.base };
        more.push(submit(&client, base, &fit_body(seed)).await);
    }
    let taken = kill_mid_fit(&client, &mut b, &a.base, &more).await;
    wait_all_succeeded(&client, &a.base, &more).await;
    assert!(
        a.logged("fit started").iter().any(|(id, _)| *id == taken),
        "A did not take over {taken}"
    );
    assert_finished_once(&[&a, &b], &more);
    eprintln!(
        "round 2: B killed while fitting {taken}; A ran it again; all {} fits succeeded, each finished once",
        more.len()
    );
    let all: Vec<String> = ids.iter().chain(&more).cloned().collect();
    let seen = listed(&client, &a.base).await;
    assert_eq!(seen.len(), all.len(), "{seen:?}");
    assert!(all.iter().all(|id| seen.contains(id)));
    a.child.start_kill().unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn keys_replay_and_cancels_cross_instances() {
    let Some(db) = common::postgres_database().await else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let client = reqwest::Client::new();
    let a = start_instance(&db, &dir.path().join("a.log")).await;
    let b = start_instance(&db, &dir.path().join("b.log")).await;
    let long = serde_json::json!({
        "target": {"measures": {"MD": 2.2, "RMS": 2.8, "MV": 5.9, "DS": 2.35, "MFREQ": 0.47}},
        "options": {"duration_s": 3600.0, "max_evaluations": 20000, "profile_kn": false, "engine": "simulation"}
    });
    let mut ids = Vec::new();
    for (base, status) in [(&a.base, 202), (&b.base, 200)] {
        let r = client
            .post(format!("{base}/v1/fits"))
            .header("idempotency-key", "one-key")
            .json(&long)
            .send()
            .await
            .unwrap();
        assert_eq!(r.status(), status, "{base}");
        let v: serde_json::Value = r.json().await.unwrap();
        ids.push(v["id"].as_str().unwrap().to_string());
    }
    assert_eq!(ids[0], ids[1], "the key replays on the other instance");
    let id = &ids[0];
    let t = Instant::now();
    while get(&client, format!("{}/v1/fits/{id}", a.base)).await["status"] != "running" {
        assert!(t.elapsed() < Duration::from_secs(30));
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    // Cancelled through each instance in turn: whichever runs it stops.
    let r = client
        .post(format!("{}/v1/fits/{id}/cancel", b.base))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200);
    let t = Instant::now();
    loop {
        let v = get(&client, format!("{}/v1/fits/{id}", a.base)).await;
        if v["status"] == "cancelled" {
            break;
        }
        assert!(t.elapsed() < Duration::from_secs(10), "not stopped: {v}");
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    let r = client
        .delete(format!("{}/v1/fits/{id}", a.base))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 204);
    let r = client
        .get(format!("{}/v1/fits/{id}", b.base))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 404);
}

/// Control characters that PostgreSQL cannot keep (a NUL once answered
/// "503, retry" here and was accepted by SQLite): a label is refused with
/// 422 as on SQLite, a file name is kept with the character replaced.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_nul_is_an_answer_not_a_storage_failure() {
    let Some(db) = common::postgres_database().await else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let client = reqwest::Client::new();
    let a = start_instance(&db, &dir.path().join("a.log")).await;
    let body = serde_json::json!({
        "target": {"measures": {"RMS": 2.9, "MV": 6.0}},
        "options": {"free": ["kn"], "label": "S01\u{0}EO"}
    });
    let r = client
        .post(format!("{}/v1/fits", a.base))
        .json(&body)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 422);
    let v: serde_json::Value = r.json().await.unwrap();
    assert_eq!(v["field"], "options.label", "{v}");
    let csv = common::simulated_csv(30.0, 5);
    let r = client
        .post(format!("{}/v1/fits?free=kn&label=S01%00", a.base))
        .header("content-type", "text/csv")
        .body(csv.clone())
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 422, "a label in the query");
    let form = reqwest::multipart::Form::new()
        .part(
            "recording",
            reqwest::multipart::Part::text(csv).file_name("S01\t.csv"),
        )
        .part(
            "options",
            reqwest::multipart::Part::text(r#"{"free": ["kn"]}"#),
        );
    let r = client
        .post(format!("{}/v1/fits", a.base))
        .multipart(form)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 202);
    let v: serde_json::Value = r.json().await.unwrap();
    assert_eq!(v["request"]["trials"][0], "S01\u{FFFD}.csv", "{v}");
}

/// An API-only front (`serve --workers 0`) takes the fits and runs none;
/// two workers run them; one is SIGKILLed mid-fit and the other takes its
/// fit over: every accepted fit succeeds exactly once.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_front_without_workers_and_two_workers_run_every_fit_once() {
    let Some(db) = common::postgres_database().await else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let client = reqwest::Client::new();
    let front_log = dir.path().join("front.log");
    let (mut front_child, front) = spawn_logged(
        &[
            "serve",
            "--addr",
            "127.0.0.1:0",
            "--workers",
            "0",
            "--lease-seconds",
            LEASE_S,
            "--database-url",
            &db,
        ],
        &front_log,
    )
    .await;
    let mut w1 = start_worker(&db, &dir.path().join("w1.log")).await;
    let w2 = start_worker(&db, &dir.path().join("w2.log")).await;
    let metrics = client
        .get(format!("{}/metrics", w2.base))
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    assert!(
        metrics.contains("swayfit_fitting_threads_max 1"),
        "{metrics}"
    );
    let mut ids = Vec::new();
    for seed in 21..=26 {
        ids.push(submit(&client, &front, &fit_body(seed)).await);
    }
    let taken = kill_mid_fit(&client, &mut w1, &front, &ids).await;
    wait_all_succeeded(&client, &front, &ids).await;
    assert!(
        w2.logged("fit started")
            .iter()
            .any(|(id, line)| *id == taken && line.contains("attempt=2")),
        "the second worker did not take over {taken}: {:?}",
        w2.logged("fit started")
    );
    assert_finished_once(&[&w1, &w2], &ids);
    let front_text = std::fs::read_to_string(&front_log).unwrap();
    assert!(
        !front_text.contains("fit started"),
        "the API-only front ran a fit: {front_text}"
    );
    assert!(
        std::fs::read_to_string(&w2.log)
            .unwrap()
            .contains("status queued="),
        "the worker logs its status"
    );
    eprintln!(
        "front without workers; worker 1 killed while fitting {taken}; worker 2 ran it again; all {} fits succeeded once (w1 {}, w2 {})",
        ids.len(),
        w1.logged("fit finished").len(),
        w2.logged("fit finished").len()
    );
    front_child.start_kill().unwrap();
}
