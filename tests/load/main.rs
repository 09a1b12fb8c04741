//! Load and deadlines against the real binary on 127.0.0.1: 4× more clients than solve slots for
//! a bounded time, health latency, memory, time limits and sweep cancellation. A test binary of
//! its own, so that no other test loads the machine while these measure time; among themselves
//! they run one at a time.
#![allow(dead_code)]
#[path = "../it/common.rs"]
mod common;
mod fleet;

use crate::common::example;
use reqwest::StatusCode;
use serde_json::{Value, json};
use std::process::{Child, Command, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// The server binary on a free port, killed on drop.
struct Server {
    child: Child,
    base: String,
}

impl Server {
    async fn start(args: &[&str]) -> Self {
        let port = std::net::TcpListener::bind("127.0.0.1:0")
            .unwrap()
            .local_addr()
            .unwrap()
            .port();
        let addr = format!("127.0.0.1:{port}");
        let child = Command::new(env!("CARGO_BIN_EXE_wheelopt"))
            .args(["serve", "--addr", &addr])
            .args(args)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let base = format!("http://{addr}");
        let client = reqwest::Client::new();
        for _ in 0..100 {
            if client
                .get(format!("{base}/healthz"))
                .send()
                .await
                .is_ok_and(|r| r.status().is_success())
            {
                break;
            }
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
        Self { child, base }
    }

    /// Resident memory of the server process (KiB).
    fn rss_kib(&self) -> u64 {
        self.status_kib("VmRSS:")
    }

    /// Peak resident memory of the server process so far (KiB).
    fn peak_rss_kib(&self) -> u64 {
        self.status_kib("VmHWM:")
    }

    /// A field of /proc/PID/status in KiB.
    fn status_kib(&self, field: &str) -> u64 {
        let status = std::fs::read_to_string(format!("/proc/{}/status", self.child.id())).unwrap();
        status
            .lines()
            .find_map(|l| l.strip_prefix(field))
            .and_then(|v| v.split_whitespace().next())
            .and_then(|v| v.parse().ok())
            .unwrap()
    }

    /// The /metrics text.
    async fn metrics(&self, client: &reqwest::Client) -> String {
        let url = format!("{}/metrics", self.base);
        client.get(url).send().await.unwrap().text().await.unwrap()
    }

    /// One sample of /metrics.
    async fn metric(&self, client: &reqwest::Client, name: &str) -> Option<f64> {
        crate::common::metric_value(&self.metrics(client).await, name)
    }

    /// CPU time used by the server process so far (clock ticks).
    fn cpu_ticks(&self) -> u64 {
        let stat = std::fs::read_to_string(format!("/proc/{}/stat", self.child.id())).unwrap();
        let after = stat.rsplit_once(')').unwrap().1;
        let f: Vec<&str> = after.split_whitespace().collect();
        // Fields 14 and 15 of /proc/PID/stat (utime, stime); `after` starts at field 3.
        f[11].parse::<u64>().unwrap() + f[12].parse::<u64>().unwrap()
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// The tests here measure time and load the machine: one at a time.
static SERIAL: tokio::sync::Mutex<()> = tokio::sync::Mutex::const_new(());

fn percentile(sorted: &[Duration], p: f64) -> Duration {
    sorted[((sorted.len() as f64 - 1.0) * p).round() as usize]
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn four_times_more_clients_than_slots_get_200_or_503_and_health_stays_fast() {
    let _serial = SERIAL.lock().await;
    let slots = 2;
    let server = Server::start(&["--max-in-flight", &slots.to_string()]).await;
    let client = reqwest::Client::new();
    let url = format!("{}/solve", server.base);
    let body = example("example1-time-energy.json");
    // Warm-up, then the memory baseline.
    for _ in 0..20 {
        client.post(&url).json(&body).send().await.unwrap();
    }
    let rss_before = server.rss_kib();
    let stop = Arc::new(AtomicBool::new(false));
    let mut workers = Vec::new();
    for _ in 0..4 * slots {
        let (client, url, body, stop) = (client.clone(), url.clone(), body.clone(), stop.clone());
        workers.push(tokio::spawn(async move {
            let (mut ok, mut busy, mut other) = (0u64, 0u64, Vec::new());
            while !stop.load(Ordering::Relaxed) {
                let resp = client.post(&url).json(&body).send().await.unwrap();
                match resp.status() {
                    StatusCode::OK => ok += 1,
                    StatusCode::SERVICE_UNAVAILABLE => {
                        assert!(
                            resp.headers().contains_key("retry-after"),
                            "503 without Retry-After"
                        );
                        busy += 1;
                        // A well-behaved client backs off a little.
                        tokio::time::sleep(Duration::from_millis(5)).await;
                    }
                    s => other.push(s),
                }
            }
            (ok, busy, other)
        }));
    }
    let health = {
        let (client, base, stop) = (client.clone(), server.base.clone(), stop.clone());
        tokio::spawn(async move {
            let mut lat = Vec::new();
            while !stop.load(Ordering::Relaxed) {
                let t0 = Instant::now();
                let r = client.get(format!("{base}/healthz")).send().await.unwrap();
                assert_eq!(r.status(), StatusCode::OK);
                lat.push(t0.elapsed());
                tokio::time::sleep(Duration::from_millis(20)).await;
            }
            lat
        })
    };
    tokio::time::sleep(Duration::from_secs(8)).await;
    stop.store(true, Ordering::Relaxed);
    let (mut ok, mut busy) = (0, 0);
    for w in workers {
        let (o, b, other) = w.await.unwrap();
        assert!(other.is_empty(), "unexpected statuses {other:?}");
        ok += o;
        busy += b;
    }
    let mut lat = health.await.unwrap();
    lat.sort();
    let rss_after = server.rss_kib();
    let (p50, p99) = (percentile(&lat, 0.5), percentile(&lat, 0.99));
    println!(
        "load: {} responses, {ok} × 200, {busy} × 503; /healthz p50 {p50:?} p99 {p99:?} over {} probes; RSS {rss_before} KiB → {rss_after} KiB",
        ok + busy,
        lat.len()
    );
    assert!(
        ok > 0 && busy > 0,
        "{ok} ok, {busy} busy: the load did not saturate the slots"
    );
    assert!(p99 < Duration::from_millis(50), "/healthz p99 {p99:?}");
    assert!(
        rss_after <= rss_before + 16 * 1024,
        "memory grew from {rss_before} KiB to {rss_after} KiB"
    );
}

#[tokio::test]
async fn a_20_ms_time_limit_returns_within_40_ms_with_the_best_iterate() {
    let _serial = SERIAL.lock().await;
    let server = Server::start(&[]).await;
    let client = reqwest::Client::new();
    // Example 1 with N = 2000: hundreds of iterations of a few ms each.
    let mut req = example("example1-time-energy.json");
    req["steps"] = json!(2000);
    req["solver"] = json!({ "time_limit_ms": 20 });
    // Connection set up outside the measurement.
    client
        .get(format!("{}/healthz", server.base))
        .send()
        .await
        .unwrap();
    let mut times = Vec::new();
    for _ in 0..5 {
        let t0 = Instant::now();
        let resp = client
            .post(format!("{}/solve", server.base))
            .json(&req)
            .send()
            .await
            .unwrap();
        let bytes = resp.bytes().await.unwrap();
        let took = t0.elapsed();
        let body: Value = serde_json::from_slice(&bytes).unwrap();
        times.push(took);
        assert_eq!(body["status"], "time_limit", "{}", body["status"]);
        assert_eq!(body["u"].as_array().unwrap().len(), 2000);
        assert!(body["objective"].as_f64().unwrap().is_finite());
    }
    let worst = times.iter().copied().max().unwrap_or_default();
    println!("time limit 20 ms: slowest response {worst:?} of {times:?}");
    assert!(worst <= Duration::from_millis(40), "took {worst:?}");
}

#[tokio::test]
async fn a_sweep_whose_client_disconnects_stops_using_cpu_within_200_ms() {
    let _serial = SERIAL.lock().await;
    let server = Server::start(&[]).await;
    let client = reqwest::Client::new();
    let mut req = example("example3-sweep.json");
    req["problem"]["steps"] = json!(400);
    req["energy_weights"] = json!([1, 2, 3, 4, 5, 6, 7, 8, 9, 10]);
    req["time_weights"] = json!([1, 2, 3, 4, 5, 6, 7, 8, 9, 10]);
    let url = format!("{}/sweep", server.base);
    // The answer is streamed: its head comes at once, its points as they are solved. Give up on
    // it after half a second: the connection closes.
    let read = async { client.post(&url).json(&req).send().await?.bytes().await };
    assert!(
        tokio::time::timeout(Duration::from_millis(500), read)
            .await
            .is_err()
    );
    drop(client);
    tokio::time::sleep(Duration::from_millis(200)).await;
    let t0 = server.cpu_ticks();
    tokio::time::sleep(Duration::from_secs(1)).await;
    let used = server.cpu_ticks() - t0;
    // Clock ticks are 10 ms: under 5% of a core is at most 5 ticks in a second.
    println!("after disconnect: {used} ticks of CPU in the second from 200 ms on");
    assert!(used <= 5, "the sweep kept running: {used} ticks in 1 s");
}

/// The slowest model the limits accept at the largest N: RK4 with 32 substeps and as many
/// obstacles as N = 2000 allows, and the same with Taylor steps. Set-up, every derivative pass
/// and the work after the iterations look at the deadline, so a 20 ms limit is held within
/// 15 ms, with a figure as without.
#[tokio::test]
async fn a_20_ms_limit_holds_within_15_ms_on_rk4_with_obstacles_at_the_largest_n() {
    let _serial = SERIAL.lock().await;
    let server = Server::start(&[]).await;
    let client = reqwest::Client::new();
    let mut req = example("beyond-obstacle.json");
    req["steps"] = json!(2000);
    assert_eq!(
        req["obstacles"].as_array().unwrap().len() * 2000,
        wheelopt::problem::MAX_OBSTACLE_STEPS
    );
    req["solver"] = json!({ "time_limit_ms": 20 });
    client
        .get(format!("{}/healthz", server.base))
        .send()
        .await
        .unwrap();
    for discretization in [
        json!({ "method": "rk4", "substeps": 32 }),
        json!({ "method": "taylor2" }),
    ] {
        req["discretization"] = discretization.clone();
        for path in ["/solve", "/solve/plot"] {
            let mut times = Vec::new();
            for _ in 0..5 {
                let t0 = Instant::now();
                let resp = client
                    .post(format!("{}{path}", server.base))
                    .json(&req)
                    .send()
                    .await
                    .unwrap();
                assert_eq!(resp.status(), StatusCode::OK);
                let bytes = resp.bytes().await.unwrap();
                times.push(t0.elapsed());
                if path == "/solve" {
                    let body: Value = serde_json::from_slice(&bytes).unwrap();
                    assert_eq!(body["u"].as_array().unwrap().len(), 2000);
                    assert!(body["obstacle_margin"].as_f64().is_some());
                }
            }
            let worst = times.iter().copied().max().unwrap_or_default();
            println!("{discretization} {path}: 20 ms limit, responses {times:?}");
            assert!(
                worst <= Duration::from_millis(35),
                "{discretization} {path} took {worst:?}"
            );
        }
    }
}

/// Opens a connection that sends `head` and then reads nothing, with a small receive buffer so
/// that the server's writes stall soon.
async fn reader_that_stops(addr: &str, head: String) -> tokio::net::TcpStream {
    use tokio::io::AsyncWriteExt;
    let socket = tokio::net::TcpSocket::new_v4().unwrap();
    socket.set_recv_buffer_size(4096).unwrap();
    let mut s = socket.connect(addr.parse().unwrap()).await.unwrap();
    s.write_all(head.as_bytes()).await.unwrap();
    s
}

/// 3 000 connections that never finish their request head and two NDJSON sweeps whose clients
/// stop reading: health stays fast, and the sweeps' slots come free once their clients have
/// read nothing for the write-stall timeout, so a solve gets through.
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn slow_headers_and_stalled_ndjson_readers_leave_health_fast_and_slots_free() {
    use tokio::io::AsyncWriteExt;
    let _serial = SERIAL.lock().await;
    let files = wheelopt::api::server::raise_open_file_limit().unwrap_or(0);
    assert!(
        files >= 4000,
        "the open-file limit {files} is too low for this test"
    );
    let server = Server::start(&["--max-in-flight", "2", "--write-stall-timeout-ms", "1000"]).await;
    let addr = server.base.trim_start_matches("http://").to_string();
    let mut slow = Vec::with_capacity(3000);
    for _ in 0..3000 {
        let mut s = tokio::net::TcpStream::connect(&addr).await.unwrap();
        s.write_all(b"POST /solve HTTP/1.1\r\nHost: wheelopt\r\n")
            .await
            .unwrap();
        slow.push(s);
    }
    // Sweeps of one point per scenario at N = 2000 with every solution: each line is large, and
    // the lines come as each scenario is solved.
    let mut sweep = example("example3-sweep.json");
    sweep["problem"]["steps"] = json!(2000);
    sweep["problem"]["solver"] = json!({ "time_limit_ms": 20 });
    sweep["energy_weights"] = json!([1]);
    sweep["time_weights"] = json!([1]);
    sweep["include_solutions"] = json!(true);
    sweep["scenarios"] = json!(
        (0..40)
            .map(|i| json!({ "start": { "x": 0, "y": 0, "heading": 0 }, "goal": { "x": 5 + i, "y": 1, "heading": 0 } }))
            .collect::<Vec<_>>()
    );
    let body = sweep.to_string();
    let head = format!(
        "POST /sweep HTTP/1.1\r\nHost: wheelopt\r\nContent-Type: application/json\r\nAccept: application/x-ndjson\r\nContent-Length: {}\r\n\r\n{body}",
        body.len()
    );
    let stalled = [
        reader_that_stops(&addr, head.clone()).await,
        reader_that_stops(&addr, head).await,
    ];
    let client = reqwest::Client::new();
    let in_flight = || async {
        server
            .metric(&client, "wheelopt_solves_in_flight")
            .await
            .unwrap_or(0.0)
    };
    let t0 = Instant::now();
    while in_flight().await < 2.0 {
        assert!(
            t0.elapsed() < Duration::from_secs(5),
            "the sweeps never started"
        );
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    let started = Instant::now();
    let health = {
        let (client, base) = (client.clone(), server.base.clone());
        tokio::spawn(async move {
            let mut lat = Vec::new();
            for _ in 0..200 {
                let t = Instant::now();
                let r = client.get(format!("{base}/healthz")).send().await.unwrap();
                assert_eq!(r.status(), StatusCode::OK);
                lat.push(t.elapsed());
                tokio::time::sleep(Duration::from_millis(10)).await;
            }
            lat
        })
    };
    let solve = example("example1-time-energy.json");
    let solved = loop {
        let resp = client
            .post(format!("{}/solve", server.base))
            .json(&solve)
            .send()
            .await
            .unwrap();
        if resp.status() == StatusCode::OK {
            break started.elapsed();
        }
        assert_eq!(resp.status(), StatusCode::SERVICE_UNAVAILABLE);
        assert!(
            started.elapsed() < Duration::from_secs(5),
            "every /solve answered 503 for 5 s"
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    };
    let mut lat = health.await.unwrap();
    lat.sort();
    let p99 = percentile(&lat, 0.99);
    println!(
        "3000 slow heads, 2 stalled NDJSON readers: /solve answered after {solved:?}; /healthz p50 {:?} p99 {p99:?}",
        percentile(&lat, 0.5)
    );
    assert!(solved <= Duration::from_secs(5), "{solved:?}");
    assert!(p99 <= Duration::from_millis(100), "/healthz p99 {p99:?}");
    // Both stalled readers were dropped by the write-stall timeout (the second may trail the
    // first), and the half-sent heads are still open.
    let key = "wheelopt_connections_timed_out_total{reason=\"write_stall\"}";
    let t1 = Instant::now();
    let text = loop {
        let text = server.metrics(&client).await;
        if crate::common::metric_value(&text, key) == Some(2.0) {
            break text;
        }
        assert!(t1.elapsed() < Duration::from_secs(5), "{text}");
        tokio::time::sleep(Duration::from_millis(50)).await;
    };
    assert!(crate::common::metric_value(&text, "wheelopt_connections_open").unwrap() >= 3000.0);
    drop((slow, stalled));
}

/// The largest sweep the limits accept at N = 2000, each point on RK4 with 32 substeps and two
/// obstacles, on a budget of one second: the answer, every point in it, comes within the budget
/// and 100 ms, as JSON and as NDJSON.
#[tokio::test]
async fn a_sweep_answers_within_its_budget_and_100_ms_whatever_its_points_cost() {
    let _serial = SERIAL.lock().await;
    let server = Server::start(&["--max-sweep-time-ms", "1000"]).await;
    let client = reqwest::Client::new();
    let mut problem = example("beyond-obstacle.json");
    problem["steps"] = json!(2000);
    problem["discretization"] = json!({ "method": "rk4", "substeps": 32 });
    let req = json!({
        "problem": problem,
        "energy_weights": [1, 2, 3, 4, 5],
        "time_weights": [1, 2, 3, 4, 5, 6, 7, 8, 9, 10],
    });
    assert_eq!(
        50 * 2000,
        wheelopt::config::Config::default().max_sweep_steps
    );
    for ndjson in [false, true] {
        let accept = if ndjson {
            "application/x-ndjson"
        } else {
            "application/json"
        };
        let t0 = Instant::now();
        let text = client
            .post(format!("{}/sweep", server.base))
            .header("accept", accept)
            .json(&req)
            .send()
            .await
            .unwrap()
            .text()
            .await
            .unwrap();
        let took = t0.elapsed();
        let points: Vec<Value> = if ndjson {
            let mut lines: Vec<Value> = text
                .lines()
                .map(|l| serde_json::from_str(l).unwrap())
                .collect();
            assert_eq!(lines.pop().unwrap()["summary"]["points"], 50);
            lines
        } else {
            let body: Value = serde_json::from_str(&text).unwrap();
            body["points"].as_array().unwrap().clone()
        };
        assert_eq!(points.len(), 50);
        let unreached = points.iter().filter(|p| p["t_f"].is_null()).count();
        println!(
            "sweep of 50 costly points on a 1 s budget ({accept}): {took:?}, {unreached} not reached"
        );
        assert!(unreached > 0, "the budget was meant to run out");
        assert!(took <= Duration::from_millis(1100), "{accept}: {took:?}");
    }
}

/// The largest sweep the default limits accept at N = 2000, asked for by two clients at once
/// (one with every solution), then by eight clients that never read: the server's peak memory
/// stays within 256 MiB, and afterwards it is back within 50 MiB of where it started.
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn the_largest_sweeps_and_clients_that_never_read_stay_within_256_mib() {
    let _serial = SERIAL.lock().await;
    let server = Server::start(&["--max-in-flight", "2"]).await;
    let addr = server.base.trim_start_matches("http://").to_string();
    let client = reqwest::Client::new();
    let mut req = example("example3-sweep.json");
    req["problem"]["steps"] = json!(2000);
    // Short solves keep the test short; the plans held are as large as with long ones.
    req["problem"]["solver"] = json!({ "time_limit_ms": 30 });
    req["energy_weights"] = json!([0, 5, 10, 15, 20]);
    req["time_weights"] = json!([1, 2, 3, 4, 5, 6, 7, 8, 9, 10]);
    assert_eq!(
        50 * 2000,
        wheelopt::config::Config::default().max_sweep_steps
    );
    let mut with_solutions = req.clone();
    with_solutions["include_solutions"] = json!(true);
    let before = server.rss_kib();
    let t0 = Instant::now();
    let sweeps: Vec<_> = [req, with_solutions.clone()]
        .into_iter()
        .map(|body| {
            let (client, url) = (client.clone(), format!("{}/sweep", server.base));
            tokio::spawn(async move {
                let resp = client.post(url).json(&body).send().await.unwrap();
                assert_eq!(resp.status(), StatusCode::OK);
                resp.bytes().await.unwrap().len()
            })
        })
        .collect();
    let mut sizes = Vec::new();
    for s in sweeps {
        sizes.push(s.await.unwrap());
    }
    let read = t0.elapsed();
    let body = with_solutions.to_string();
    let head = format!(
        "POST /sweep HTTP/1.1\r\nHost: wheelopt\r\nContent-Type: application/json\r\nContent-Length: {}\r\n\r\n{body}",
        body.len()
    );
    let mut silent = Vec::new();
    for _ in 0..8 {
        silent.push(reader_that_stops(&addr, head.clone()).await);
    }
    // Two get a slot; once their answers are written, the write-stall timeout (10 s by default)
    // drops them.
    let t1 = Instant::now();
    let in_flight = || async {
        server
            .metric(&client, "wheelopt_solves_in_flight")
            .await
            .unwrap_or(0.0)
    };
    tokio::time::sleep(Duration::from_secs(1)).await;
    while in_flight().await > 0.0 {
        assert!(
            t1.elapsed() < Duration::from_secs(120),
            "the silent clients' sweeps never ended"
        );
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    let dropped = t1.elapsed();
    drop(silent);
    tokio::time::sleep(Duration::from_millis(500)).await;
    let (peak, after) = (server.peak_rss_kib(), server.rss_kib());
    println!(
        "largest sweeps: {sizes:?} bytes read in {read:?}; 8 silent clients' sweeps ended after {dropped:?}; RSS {before} KiB -> peak {peak} KiB -> {after} KiB"
    );
    assert!(peak <= 256 * 1024, "peak RSS {peak} KiB");
    assert!(
        after <= before + 50 * 1024,
        "RSS {before} KiB -> {after} KiB"
    );
}

/// A streamed sweep of one scenario's 5 × 5 grid at N = 400 delivers its first point early:
/// each wave of the forward continuation is sent as soon as it is solved.
#[tokio::test]
async fn an_ndjson_sweep_delivers_its_first_point_before_30_percent_of_its_time() {
    use futures_util::StreamExt;
    let _serial = SERIAL.lock().await;
    let server = Server::start(&[]).await;
    let client = reqwest::Client::new();
    for weights in [json!([0, 5, 10, 15, 20]), json!([1, 2, 3, 4, 5])] {
        let mut req = example("example3-sweep.json");
        req["problem"]["steps"] = json!(400);
        req["energy_weights"] = weights.clone();
        req["time_weights"] = weights.clone();
        let t0 = Instant::now();
        let resp = client
            .post(format!("{}/sweep", server.base))
            .header("accept", "application/x-ndjson")
            .json(&req)
            .send()
            .await
            .unwrap();
        let mut stream = resp.bytes_stream();
        let (mut first, mut lines) = (None, 0);
        while let Some(chunk) = stream.next().await {
            let chunk = chunk.unwrap();
            lines += chunk.iter().filter(|&&b| b == b'\n').count();
            if lines > 0 && first.is_none() {
                first = Some(t0.elapsed());
            }
        }
        let (first, total) = (first.unwrap(), t0.elapsed());
        println!(
            "NDJSON 5 x 5 at N = 400, weights {weights}: first line after {first:?} of {total:?}"
        );
        assert_eq!(lines, 26);
        assert!(
            first.as_secs_f64() < 0.3 * total.as_secs_f64(),
            "{first:?} of {total:?}"
        );
    }
}

/// SIGTERM with a one-second grace while a JSON sweep, an NDJSON sweep and a long solve run: the
/// solve answers 503 with Retry-After; each sweep ends with the points it did, every other one
/// `cancelled`, and a summary that says it is not complete and counts only what happened; the
/// server then exits cleanly.
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn sigterm_mid_work_answers_503_for_a_solve_and_cancelled_points_for_sweeps() {
    let _serial = SERIAL.lock().await;
    let mut server = Server::start(&["--max-in-flight", "3", "--shutdown-grace-s", "1"]).await;
    let client = reqwest::Client::new();
    let mut sweep = example("example3-sweep.json");
    sweep["problem"]["steps"] = json!(200);
    sweep["energy_weights"] = json!((1..=10).collect::<Vec<_>>());
    sweep["time_weights"] = json!((1..=10).collect::<Vec<_>>());
    sweep["scenarios"] = json!(
        (0..5)
            .map(|i| json!({ "start": { "x": 0, "y": 8, "heading": 0 }, "goal": { "x": i, "y": -8, "heading": 0 } }))
            .collect::<Vec<_>>()
    );
    let url = format!("{}/sweep", server.base);
    let post = |accept: &'static str| {
        let (client, url, body) = (client.clone(), url.clone(), sweep.clone());
        tokio::spawn(async move {
            let resp = client
                .post(url)
                .header("accept", accept)
                .json(&body)
                .send()
                .await
                .unwrap();
            assert_eq!(resp.status(), StatusCode::OK);
            resp.text().await.unwrap()
        })
    };
    // The streamed sweep first, until its first line: some of its points are done before the
    // signal, whatever the other work does to its share of the cores.
    let (first_tx, first_rx) = tokio::sync::oneshot::channel();
    let ndjson_sweep = {
        let (client, url, body) = (client.clone(), url.clone(), sweep.clone());
        tokio::spawn(async move {
            use futures_util::StreamExt;
            let resp = client
                .post(url)
                .header("accept", "application/x-ndjson")
                .json(&body)
                .send()
                .await
                .unwrap();
            assert_eq!(resp.status(), StatusCode::OK);
            let (mut text, mut first) = (Vec::new(), Some(first_tx));
            let mut stream = resp.bytes_stream();
            while let Some(chunk) = stream.next().await {
                text.extend_from_slice(&chunk.unwrap());
                if text.contains(&b'\n')
                    && let Some(tx) = first.take()
                {
                    let _ = tx.send(());
                }
            }
            String::from_utf8(text).unwrap()
        })
    };
    first_rx.await.unwrap();
    let json_sweep = post("application/json");
    let solve = {
        let (client, url) = (client.clone(), format!("{}/solve", server.base));
        tokio::spawn(async move {
            client
                .post(url)
                .json(&crate::common::long_request(60_000))
                .send()
                .await
                .unwrap()
        })
    };
    let t0 = Instant::now();
    loop {
        if server.metric(&client, "wheelopt_solves_in_flight").await == Some(3.0) {
            break;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(10),
            "the work never started"
        );
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    tokio::time::sleep(Duration::from_millis(500)).await;
    // SAFETY: kill only sends a signal to the server child this test started.
    assert_eq!(
        unsafe { libc::kill(server.child.id() as i32, libc::SIGTERM) },
        0
    );

    let resp = solve.await.unwrap();
    assert_eq!(resp.status(), StatusCode::SERVICE_UNAVAILABLE);
    assert!(resp.headers().contains_key("retry-after"));
    let problem: Value = resp.json().await.unwrap();
    assert!(
        problem["type"].as_str().unwrap().ends_with("shutting-down"),
        "{problem}"
    );

    let check = |points: &[Value], summary: &Value| {
        assert_eq!(points.len(), 500);
        assert_eq!(summary["complete"], false, "{summary}");
        let cancelled = points.iter().filter(|p| p["status"] == "cancelled").count();
        assert!(cancelled > 0);
        assert_eq!(summary["statuses"]["cancelled"], json!(cancelled));
        let counted: u64 = summary["statuses"]
            .as_object()
            .unwrap()
            .values()
            .map(|v| v.as_u64().unwrap())
            .sum();
        assert_eq!(counted, 500);
        for p in points.iter().filter(|p| p["status"] == "cancelled") {
            assert!(p["t_f"].is_null() && p.get("reason").is_none(), "{p}");
        }
        500 - cancelled
    };
    let body: Value = serde_json::from_str(&json_sweep.await.unwrap()).unwrap();
    let json_done = check(body["points"].as_array().unwrap(), &body["summary"]);
    let mut lines: Vec<Value> = ndjson_sweep
        .await
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let summary = lines.pop().unwrap()["summary"].clone();
    let ndjson_done = check(&lines, &summary);
    println!("SIGTERM: JSON sweep {json_done} points done, NDJSON sweep {ndjson_done}");
    assert!(ndjson_done > 0, "the streamed sweep had solved some points");
    let t1 = Instant::now();
    let exit = loop {
        if let Some(status) = server.child.try_wait().unwrap() {
            break status;
        }
        assert!(
            t1.elapsed() < Duration::from_secs(10),
            "the server did not exit"
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    };
    assert!(exit.success(), "{exit:?}");
}
