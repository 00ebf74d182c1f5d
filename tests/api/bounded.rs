//! Nothing a request holds escapes its budget: crafted C3D files are
//! refused cheaply over HTTP/1.1 and HTTP/2, stalled bodies give their
//! upload permit back by their deadline on either protocol, and a flood of
//! idle or half-open connections does not keep `/healthz` out.

#[path = "../common/crafted_c3d.rs"]
mod crafted_c3d;

use super::*;
use tokio::io::{AsyncReadExt, AsyncWriteExt};

/// A server whose bodies must start arriving at once (1-s grace) and whose
/// uploads are read one at a time.
async fn strict_app() -> TestApp {
    TestApp::spawn_configured(1, |cfg| {
        cfg.limits.body_grace_s = 1.0;
        cfg.limits.max_concurrent_uploads = 1;
        cfg.limits.upload_wait_s = 0.5;
    })
    .await
}

fn h2_client() -> reqwest::Client {
    reqwest::Client::builder()
        .http2_prior_knowledge()
        .timeout(Duration::from_secs(30))
        .build()
        .expect("client")
}

/// A body that sends one chunk and then nothing, never ending.
fn stalled_body() -> reqwest::Body {
    let first = futures_util::stream::once(async {
        Ok::<_, std::io::Error>(axum::body::Bytes::from_static(b"time_s,cop_ap_mm\n0,1\n"))
    });
    reqwest::Body::wrap_stream(futures_util::StreamExt::chain(
        first,
        futures_util::stream::pending(),
    ))
}

#[tokio::test]
async fn crafted_c3d_files_get_a_4xx_over_both_protocols() {
    let app = TestApp::spawn(1).await;
    let files = [
        crafted_c3d::overlapping_records(),
        crafted_c3d::float_used(),
        crafted_c3d::many_plates(),
        crafted_c3d::large_data(),
    ];
    for client in [app.client.clone(), h2_client()] {
        for bytes in &files {
            let gz = crafted_c3d::gzip(bytes);
            let r = client
                .post(app.url("/v1/measures"))
                .header("content-type", "application/octet-stream")
                .body(gz)
                .send()
                .await
                .expect("request");
            let version = r.version();
            let status = r.status().as_u16();
            let body: serde_json::Value = r.json().await.unwrap_or_default();
            assert_eq!(status, 422, "{version:?}: {body}");
            assert_eq!(super::problem_type(&body), "bad-c3d", "{body}");
        }
    }
    let r = h2_client().get(app.url("/healthz")).send().await.unwrap();
    assert_eq!(r.version(), reqwest::Version::HTTP_2);
    assert_eq!(r.status(), 200);
}

/// HTTP/1.1: a body that trickles (a byte a second) is cut at its deadline
/// with 408, and the one upload permit is free again for the next upload.
#[tokio::test]
async fn a_stalled_http1_upload_gives_its_permit_back() {
    let app = strict_app().await;
    let addr = app.base.trim_start_matches("http://").to_string();
    let mut slow = tokio::net::TcpStream::connect(&addr).await.unwrap();
    slow.write_all(
        b"POST /v1/measures HTTP/1.1\r\nHost: x\r\nContent-Type: text/csv\r\nContent-Length: 100000\r\n\r\ntime_s,cop",
    )
    .await
    .unwrap();
    let trickle = tokio::spawn(async move {
        let mut answer = Vec::new();
        for _ in 0..20 {
            if slow.write_all(b"0").await.is_err() {
                break;
            }
            let mut buf = [0u8; 4096];
            match tokio::time::timeout(Duration::from_secs(1), slow.read(&mut buf)).await {
                Ok(Ok(0)) | Ok(Err(_)) => break,
                Ok(Ok(n)) => answer.extend_from_slice(&buf[..n]),
                Err(_) => {}
            }
        }
        String::from_utf8_lossy(&answer).to_string()
    });
    let answer = trickle.await.unwrap();
    assert!(answer.starts_with("HTTP/1.1 408"), "{answer}");
    assert!(answer.contains("body-too-slow"), "{answer}");
    let (status, _, body) = super::post_csv(&app, "/v1/measures", simulated_csv(30.0, 7)).await;
    assert_eq!(status, 200, "{body}");
}

/// HTTP/2: a stream without a Content-Length holds an upload permit like
/// any upload (a second one waits, then gets 503 uploads-busy) until its
/// deadline cuts it with 408.
#[tokio::test]
async fn a_stalled_http2_stream_holds_a_permit_only_until_its_deadline() {
    let app = strict_app().await;
    let client = h2_client();
    let stalled = tokio::spawn({
        let client = client.clone();
        let url = app.url("/v1/measures");
        async move {
            client
                .post(url)
                .header("content-type", "text/csv")
                .body(stalled_body())
                .send()
                .await
        }
    });
    tokio::time::sleep(Duration::from_millis(300)).await;
    let busy = client
        .post(app.url("/v1/measures"))
        .header("content-type", "text/csv")
        .body(simulated_csv(30.0, 7))
        .send()
        .await
        .unwrap();
    assert_eq!(busy.version(), reqwest::Version::HTTP_2);
    assert_eq!(busy.status(), 503);
    let body: serde_json::Value = busy.json().await.unwrap();
    assert_eq!(super::problem_type(&body), "uploads-busy", "{body}");
    // The stalled stream is answered 408 by its deadline (or its stream is
    // reset after the answer; either way it ends).
    let outcome = tokio::time::timeout(Duration::from_secs(10), stalled)
        .await
        .expect("the stalled stream ends by its deadline")
        .unwrap();
    if let Ok(r) = outcome {
        assert_eq!(r.status(), 408);
    }
    let ok = h2_client()
        .post(app.url("/v1/measures"))
        .header("content-type", "text/csv")
        .body(simulated_csv(30.0, 7))
        .send()
        .await
        .unwrap();
    assert_eq!(ok.status(), 200);
}

/// Every connection slot taken by idle HTTP/2 connections and half-open
/// HTTP/1 ones (re-opened as fast as they close): `/healthz` still answers.
#[tokio::test]
async fn healthz_answers_under_a_flood_of_idle_connections() {
    let app = TestApp::spawn_configured(1, |cfg| cfg.limits.max_connections = 24).await;
    let addr = app.base.trim_start_matches("http://").to_string();
    // 12 HTTP/2 connections, each idle after one request.
    let mut idle_h2 = Vec::new();
    for _ in 0..12 {
        let c = h2_client();
        assert_eq!(
            c.get(app.url("/healthz")).send().await.unwrap().status(),
            200
        );
        idle_h2.push(c);
    }
    // Half-open HTTP/1 connections, re-opened for 4 s as fast as they go.
    let flood = tokio::spawn({
        let addr = addr.clone();
        async move {
            let mut held = Vec::new();
            let until = Instant::now() + Duration::from_secs(4);
            while Instant::now() < until {
                if let Ok(s) = tokio::net::TcpStream::connect(&addr).await {
                    held.push(s);
                }
                tokio::time::sleep(Duration::from_millis(10)).await;
            }
            held.len()
        }
    });
    tokio::time::sleep(Duration::from_millis(500)).await;
    let checker = reqwest::Client::builder()
        .timeout(Duration::from_secs(3))
        .pool_max_idle_per_host(0)
        .build()
        .unwrap();
    let mut answered = 0;
    for _ in 0..10 {
        if let Ok(r) = checker.get(app.url("/healthz")).send().await
            && r.status() == 200
        {
            answered += 1;
        }
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
    let opened = flood.await.unwrap();
    assert!(opened > 100, "the flood opened {opened} connections");
    assert_eq!(answered, 10, "/healthz answered {answered} of 10 checks");
    drop(idle_h2);
}
