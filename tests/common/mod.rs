//! A real server on a loopback port with a fresh database, for HTTP tests.
#![allow(dead_code)]

use std::time::{Duration, Instant};
use swayfit::api::{ServeConfig, serve, start};

pub struct TestApp {
    pub base: String,
    pub client: reqwest::Client,
    _dir: tempfile::TempDir,
    stop: Option<tokio::sync::oneshot::Sender<()>>,
}

impl TestApp {
    pub async fn spawn(workers: usize) -> TestApp {
        Self::spawn_with(workers, 1000).await
    }

    pub async fn spawn_with(workers: usize, max_queue: i64) -> TestApp {
        Self::spawn_cors(workers, max_queue, &[]).await
    }

    /// A server that allows cross-origin requests from `origins`.
    pub async fn spawn_cors(workers: usize, max_queue: i64, origins: &[&str]) -> TestApp {
        Self::spawn_configured(workers, |cfg| {
            cfg.limits.max_queue = max_queue;
            cfg.cors_origins = origins
                .iter()
                .map(|o| axum::http::HeaderValue::from_str(o).expect("origin"))
                .collect();
        })
        .await
    }

    /// A server on a fresh SQLite database with the settings `configure` makes.
    pub async fn spawn_configured(
        workers: usize,
        configure: impl FnOnce(&mut ServeConfig),
    ) -> TestApp {
        let dir = tempfile::tempdir().expect("temp dir");
        let url = format!("sqlite://{}", dir.path().join("test.db").display());
        let mut cfg = ServeConfig::new(url, workers);
        configure(&mut cfg);
        let (state, _dispatcher) = start(&cfg).await.expect("store opens");
        Self::serve_state(state, dir).await
    }

    /// A server on a SQLite database that holds at most `max_pages` pages
    /// (of 4 kB): a store that fills up as a full disk does.
    pub async fn spawn_on_small_disk(max_pages: u32) -> TestApp {
        use std::str::FromStr;
        let dir = tempfile::tempdir().expect("temp dir");
        let url = format!("sqlite://{}", dir.path().join("small.db").display());
        let opts = sqlx::sqlite::SqliteConnectOptions::from_str(&url)
            .expect("url")
            .pragma("max_page_count", max_pages.to_string());
        let store = swayfit::jobs::SqliteStore::open_with(&url, opts)
            .await
            .expect("store opens");
        let cfg = ServeConfig::new(url, 1);
        let (state, _dispatcher) = swayfit::api::start_with_store(&cfg, std::sync::Arc::new(store))
            .await
            .expect("starts");
        Self::serve_state(state, dir).await
    }

    async fn serve_state(state: swayfit::api::AppState, dir: tempfile::TempDir) -> TestApp {
        let listener = tokio::net::TcpListener::bind("127.0.0.1:0")
            .await
            .expect("bind");
        let addr = listener.local_addr().expect("addr");
        let (tx, rx) = tokio::sync::oneshot::channel::<()>();
        tokio::spawn(async move {
            let _ = serve(listener, state, async {
                let _ = rx.await;
            })
            .await;
        });
        TestApp {
            base: format!("http://{addr}"),
            // Idle connections are dropped before the server's 10-s
            // keep-alive timeout closes them under a request.
            client: reqwest::Client::builder()
                .timeout(Duration::from_secs(60))
                .pool_idle_timeout(Duration::from_secs(5))
                .build()
                .expect("client"),
            _dir: dir,
            stop: Some(tx),
        }
    }

    pub fn url(&self, path: &str) -> String {
        format!("{}{path}", self.base)
    }

    pub async fn post_json(&self, path: &str, body: &serde_json::Value) -> reqwest::Response {
        self.client
            .post(self.url(path))
            .json(body)
            .send()
            .await
            .expect("request")
    }

    /// POSTs a multipart form.
    pub async fn post_multipart(
        &self,
        path: &str,
        form: reqwest::multipart::Form,
    ) -> reqwest::Response {
        self.client
            .post(self.url(path))
            .multipart(form)
            .send()
            .await
            .expect("request")
    }

    /// GETs a text body (/metrics).
    pub async fn get_text(&self, path: &str) -> String {
        self.client
            .get(self.url(path))
            .send()
            .await
            .expect("request")
            .text()
            .await
            .expect("text")
    }

    /// GETs `path`, checks it answers 200 with a content type starting with
    /// `content_type`, and returns the body.
    pub async fn get_typed(&self, path: &str, accept: Option<&str>, content_type: &str) -> String {
        let mut req = self.client.get(self.url(path));
        if let Some(a) = accept {
            req = req.header("accept", a);
        }
        let r = req.send().await.expect("request");
        assert_eq!(r.status(), 200, "{path}");
        let ct = r.headers()["content-type"]
            .to_str()
            .unwrap_or("")
            .to_string();
        assert!(ct.starts_with(content_type), "{path}: {ct}");
        r.text().await.expect("text")
    }

    /// POST without a body (cancel).
    pub async fn post_empty(&self, path: &str) -> reqwest::Response {
        self.client
            .post(self.url(path))
            .send()
            .await
            .expect("request")
    }

    pub async fn delete(&self, path: &str) -> reqwest::Response {
        self.client
            .delete(self.url(path))
            .send()
            .await
            .expect("request")
    }

    pub async fn get_json(&self, path: &str) -> (u16, serde_json::Value) {
        let r = self
            .client
            .get(self.url(path))
            .send()
            .await
            .expect("request");
        let status = r.status().as_u16();
        (status, r.json().await.unwrap_or(serde_json::Value::Null))
    }

    /// Polls a fit until it has finished (or the timeout passes).
    pub async fn wait_finished(&self, id: &str, timeout: Duration) -> serde_json::Value {
        let start = Instant::now();
        loop {
            let (_, v) = self.get_json(&format!("/v1/fits/{id}")).await;
            let s = v["status"].as_str().unwrap_or("");
            if matches!(s, "succeeded" | "failed" | "cancelled") || start.elapsed() > timeout {
                return v;
            }
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
    }

    pub async fn wait_status(
        &self,
        id: &str,
        status: &str,
        timeout: Duration,
    ) -> serde_json::Value {
        let start = Instant::now();
        loop {
            let (_, v) = self.get_json(&format!("/v1/fits/{id}")).await;
            if v["status"] == status || start.elapsed() > timeout {
                return v;
            }
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    }
}

impl Drop for TestApp {
    fn drop(&mut self) {
        if let Some(tx) = self.stop.take() {
            let _ = tx.send(());
        }
    }
}

pub fn real_recording(name: &str) -> String {
    let path = format!("{}/tests/data/real/{name}", env!("CARGO_MANIFEST_DIR"));
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"))
}

/// A CSV recording simulated at centre-normal (what `swayfit simulate` writes).
pub fn simulated_csv(duration_s: f64, seed: u64) -> String {
    use swayfit::model::{Body, ControlParams, SimConfig, simulate};
    let s = simulate(
        &ControlParams::center_normal(),
        &Body::default(),
        &SimConfig {
            duration_s,
            seed,
            ..SimConfig::default()
        },
    )
    .expect("stable");
    let mut out = Vec::new();
    s.write_csv(&mut out).expect("in memory");
    String::from_utf8(out).expect("ASCII")
}

/// A quick fit request from reported measures.
pub fn quick_fit_body(seed: u64) -> serde_json::Value {
    serde_json::json!({
        "target": {"protocol": "full-record", "measures": {"RMS": 2.9, "MV": 6.0, "DS": 2.4, "MFREQ": 0.47}},
        "options": {"free": ["kp", "kn"], "duration_s": 100.0, "seed": seed}
    })
}

/// A fit that runs for many seconds (for cancel and responsiveness tests).
pub fn long_fit_body() -> serde_json::Value {
    serde_json::json!({
        "target": {"protocol": "full-record", "measures": {
            "MD": 2.2, "RMS": 2.8, "MV": 5.9, "RMSV": 7.4, "MFREQ": 0.47, "P95": 0.51, "CFREQ": 0.26,
            "FREQD": 0.91, "DS": 2.35, "TC": 1.1, "XC": 5.0}},
        "options": {"duration_s": 3600.0, "replicates": 1, "max_evaluations": 20000, "profile_kn": false, "engine": "simulation"}
    })
}

/// A fresh, empty PostgreSQL database on the test cluster
/// (`SWAYFIT_TEST_POSTGRES_URL`, a superuser URL; `.ci/run` starts one with
/// `scripts/pg-throwaway.sh`). None, with a note, when no cluster is given,
/// unless `SWAYFIT_REQUIRE_POSTGRES` is set: then a missing cluster fails.
pub async fn postgres_database() -> Option<String> {
    use sqlx::Connection;
    let Ok(admin) = std::env::var("SWAYFIT_TEST_POSTGRES_URL") else {
        assert!(
            std::env::var_os("SWAYFIT_REQUIRE_POSTGRES").is_none(),
            "SWAYFIT_REQUIRE_POSTGRES is set but SWAYFIT_TEST_POSTGRES_URL is not"
        );
        eprintln!(
            "PostgreSQL part skipped: set SWAYFIT_TEST_POSTGRES_URL (scripts/pg-throwaway.sh start prints one)"
        );
        return None;
    };
    let name = format!("swayfit_test_{}", uuid::Uuid::new_v4().simple());
    let mut conn = sqlx::PgConnection::connect(&admin)
        .await
        .expect("the test PostgreSQL cluster answers");
    sqlx::query(sqlx::AssertSqlSafe(format!("CREATE DATABASE {name}")))
        .execute(&mut conn)
        .await
        .expect("create a test database");
    let _ = conn.close().await;
    let (base, _db) = admin.rsplit_once('/').expect("URL has a database");
    let base = base.to_string();
    Some(format!("{base}/{name}"))
}

/// Starts the `swayfit` binary with `args` (logging at `log_level` to
/// `stderr`) and waits for the address it prints: (the process, its base URL).
/// The process is killed when the handle is dropped.
#[cfg(feature = "openapi")]
pub async fn spawn_binary(
    args: &[&str],
    log_level: &str,
    stderr: std::process::Stdio,
) -> (tokio::process::Child, String) {
    use tokio::io::AsyncBufReadExt;
    let mut child = tokio::process::Command::new(env!("CARGO_BIN_EXE_swayfit"))
        .args(args)
        .env("RUST_LOG", log_level)
        .stdout(std::process::Stdio::piped())
        .stderr(stderr)
        .kill_on_drop(true)
        .spawn()
        .expect("server starts");
    let stdout = child.stdout.take().expect("stdout");
    let mut lines = tokio::io::BufReader::new(stdout).lines();
    let line = tokio::time::timeout(Duration::from_secs(30), lines.next_line())
        .await
        .expect("server prints its address")
        .expect("readable")
        .expect("a line");
    let base = line.trim_start_matches("listening on ").trim().to_string();
    (child, base)
}
