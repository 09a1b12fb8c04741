//! Careless and hostile clients: an empty token refuses to serve, the bearer scheme is matched
//! as HTTP says, request ids are screened before they are echoed or logged, and a burst of
//! overload rejections writes a bounded number of log lines.
use crate::common::{example, long_request, metric_value, spawn_app};
use reqwest::StatusCode;
use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
use wheelopt::config::Config;

#[test]
fn an_empty_token_makes_serve_exit_with_a_one_line_reason() {
    for token in ["", "  "] {
        let out = Command::new(env!("CARGO_BIN_EXE_wheelopt"))
            .arg("serve")
            .env("WHEELOPT_API_TOKEN", token)
            .env("WHEELOPT_ADDR", "127.0.0.1:0")
            .env("WHEELOPT_PREWARM_STEPS", "0")
            .stdin(Stdio::null())
            .output()
            .expect("wheelopt runs");
        assert!(!out.status.success(), "served with token {token:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(err.trim().lines().count(), 1, "{err}");
        assert!(err.contains("WHEELOPT_API_TOKEN"), "{err}");
    }
}

#[tokio::test]
async fn the_bearer_scheme_is_matched_case_insensitively() {
    let app = spawn_app(Config {
        api_token: Some("s3cret".into()),
        ..Config::default()
    })
    .await;
    for (value, expected) in [
        ("Bearer s3cret", StatusCode::OK),
        ("bearer s3cret", StatusCode::OK),
        ("BEARER s3cret", StatusCode::OK),
        ("bearer wrong", StatusCode::UNAUTHORIZED),
        ("Basic s3cret", StatusCode::UNAUTHORIZED),
    ] {
        let resp = app
            .client
            .get(app.url("/metrics"))
            .header("authorization", value)
            .send()
            .await
            .unwrap();
        assert_eq!(resp.status(), expected, "{value}");
    }
}

#[tokio::test]
async fn request_ids_outside_the_charset_or_over_128_characters_are_replaced() {
    let app = spawn_app(Config::default()).await;
    let echoed = |id: String| {
        let app = &app;
        async move {
            let resp = app
                .client
                .get(app.url("/healthz"))
                .header("x-request-id", id)
                .send()
                .await
                .unwrap();
            resp.headers()["x-request-id"].to_str().unwrap().to_string()
        }
    };
    let fine = "trace-42_a.b:c/d".to_string();
    assert_eq!(echoed(fine.clone()).await, fine);
    let longest = "x".repeat(128);
    assert_eq!(echoed(longest.clone()).await, longest);
    // A head past the connection's 64 KiB read buffer is refused before any route sees it.
    let resp = app
        .client
        .get(app.url("/healthz"))
        .header("x-request-id", "x".repeat(500_000))
        .send()
        .await
        .unwrap();
    assert_eq!(resp.status(), StatusCode::REQUEST_HEADER_FIELDS_TOO_LARGE);
    assert!(resp.headers().get("x-request-id").is_none());
    for bad in [
        "x".repeat(129),
        "x".repeat(60_000),
        "a\tb".into(),
        "a b".into(),
    ] {
        let got = echoed(bad.clone()).await;
        assert_ne!(got, bad);
        assert!(got.len() <= 128 && !got.is_empty(), "{got}");
    }
}

/// The real binary with one solve slot, its log as JSON lines on stderr.
struct Server {
    child: std::process::Child,
    addr: String,
    log: std::sync::mpsc::Receiver<String>,
}

impl Server {
    fn start() -> Self {
        let mut child = Command::new(env!("CARGO_BIN_EXE_wheelopt"))
            .args(["serve", "--max-in-flight", "1", "--log-format", "json"])
            .env("WHEELOPT_ADDR", "127.0.0.1:0")
            .env("WHEELOPT_PREWARM_STEPS", "0")
            .env_remove("WHEELOPT_API_TOKEN")
            .env_remove("RUST_LOG")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("wheelopt serve starts");
        let (tx, log) = std::sync::mpsc::channel();
        let stderr = child.stderr.take().expect("stderr");
        std::thread::spawn(move || {
            for line in BufReader::new(stderr).lines().map_while(Result::ok) {
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        let deadline = Instant::now() + Duration::from_secs(30);
        let addr = loop {
            let left = deadline.saturating_duration_since(Instant::now());
            let line = log.recv_timeout(left).expect("the server logs its address");
            let v: serde_json::Value = serde_json::from_str(&line).unwrap_or_default();
            if let Some(a) = v["fields"]["addr"].as_str() {
                break a.to_string();
            }
        };
        Self { child, addr, log }
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_burst_of_ten_thousand_rejections_writes_at_most_a_hundred_log_lines() {
    let server = Server::start();
    let base = format!("http://{}", server.addr);
    let client = reqwest::Client::new();
    // One long solve holds the only slot.
    let long = tokio::spawn({
        let (client, url) = (client.clone(), format!("{base}/solve"));
        async move { client.post(url).json(&long_request(30_000)).send().await }
    });
    let metrics = || async {
        let text = client
            .get(format!("{base}/metrics"))
            .send()
            .await
            .unwrap()
            .text()
            .await
            .unwrap();
        metric_value(&text, "wheelopt_solves_in_flight").unwrap_or(0.0)
    };
    let t0 = Instant::now();
    while metrics().await < 1.0 {
        assert!(
            t0.elapsed() < Duration::from_secs(10),
            "the long solve never started"
        );
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    while server.log.try_recv().is_ok() {}
    let body = example("example1-time-energy.json").to_string();
    let tasks: Vec<_> = (0..8)
        .map(|_| {
            let (client, url, body) = (client.clone(), format!("{base}/solve"), body.clone());
            tokio::spawn(async move {
                let mut rejected = 0;
                for _ in 0..1250 {
                    let resp = client
                        .post(&url)
                        .header("content-type", "application/json")
                        .body(body.clone())
                        .send()
                        .await
                        .unwrap();
                    rejected += usize::from(resp.status() == StatusCode::SERVICE_UNAVAILABLE);
                }
                rejected
            })
        })
        .collect();
    let mut rejected = 0;
    for t in tasks {
        rejected += t.await.unwrap();
    }
    assert_eq!(rejected, 10_000);
    let text = client
        .get(format!("{base}/metrics"))
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    let counted = text
        .lines()
        .find(|l| l.starts_with("wheelopt_rejected_requests_total{reason=\"overload\"}"))
        .and_then(|l| l.rsplit(' ').next()?.parse::<f64>().ok());
    assert_eq!(counted, Some(10_000.0), "{text}");
    // Lines written during the burst (and a moment after, for any still buffered).
    std::thread::sleep(Duration::from_millis(200));
    let lines: Vec<String> = server.log.try_iter().collect();
    assert!(
        lines.len() <= 100,
        "{} lines:\n{}",
        lines.len(),
        lines.join("\n")
    );
    assert!(
        lines.iter().all(|l| !l.contains("\"ERROR\"")),
        "{}",
        lines.join("\n")
    );
    long.abort();
}

/// A request head that never ends, a kept-alive connection left idle, and a body that trickles
/// in: the first two are closed after the header-read timeout, the third is answered 408 after
/// the body-read timeout.
#[tokio::test]
async fn half_sent_heads_idle_connections_and_slow_bodies_are_timed_out() {
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    let app = spawn_app(Config {
        header_read_timeout_ms: 300,
        body_read_timeout_ms: 300,
        ..Config::default()
    })
    .await;
    let connect = || tokio::net::TcpStream::connect(app.addr);
    let read_all = |mut s: tokio::net::TcpStream| async move {
        let mut out = Vec::new();
        let t0 = Instant::now();
        let r = tokio::time::timeout(Duration::from_secs(5), s.read_to_end(&mut out)).await;
        assert!(r.is_ok(), "the connection stayed open");
        (t0.elapsed(), String::from_utf8_lossy(&out).into_owned())
    };
    let mut half = connect().await.unwrap();
    half.write_all(b"GET /healthz HTTP/1.1\r\nHost: x\r\n")
        .await
        .unwrap();
    let (after, _) = read_all(half).await;
    assert!(after >= Duration::from_millis(250), "{after:?}");

    let mut idle = connect().await.unwrap();
    idle.write_all(b"GET /healthz HTTP/1.1\r\nHost: x\r\n\r\n")
        .await
        .unwrap();
    let (after, text) = read_all(idle).await;
    assert!(text.starts_with("HTTP/1.1 200"), "{text}");
    assert!(after >= Duration::from_millis(250), "{after:?}");

    let mut slow = connect().await.unwrap();
    slow.write_all(
        b"POST /solve HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\nContent-Length: 100\r\n\r\n{",
    )
    .await
    .unwrap();
    let (_, text) = read_all(slow).await;
    assert!(text.starts_with("HTTP/1.1 408"), "{text}");
    assert!(text.contains("body-timeout"), "{text}");
    // /metrics counts the two connections the header-read timeout closed (their tasks end just
    // after the sockets close).
    let key = "wheelopt_connections_timed_out_total{reason=\"header_timeout\"}";
    let t0 = Instant::now();
    while metric_value(&app.metrics().await, key) != Some(2.0) {
        assert!(
            t0.elapsed() < Duration::from_secs(2),
            "{}",
            app.metrics().await
        );
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}
