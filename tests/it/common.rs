//! Test helpers: start the real server on an ephemeral port.

use std::net::SocketAddr;
use wheelopt::api::server::{ConnectionLimits, serve};
use wheelopt::api::{AppState, app};
use wheelopt::config::Config;

/// A running server.
pub struct TestApp {
    pub addr: SocketAddr,
    pub state: AppState,
    pub client: reqwest::Client,
}

impl TestApp {
    pub fn url(&self, path: &str) -> String {
        format!("http://{}{}", self.addr, path)
    }

    /// Posts each request of `cases` to `path` and asserts a 422 whose errors name its field.
    pub async fn assert_422_names(&self, path: &str, cases: Vec<(serde_json::Value, &str)>) {
        for (req, field) in cases {
            let resp = self
                .client
                .post(self.url(path))
                .json(&req)
                .send()
                .await
                .unwrap();
            assert_eq!(resp.status(), 422, "{field}");
            let body: serde_json::Value = resp.json().await.unwrap();
            let named = body["errors"]
                .as_array()
                .unwrap()
                .iter()
                .any(|e| e["field"] == field);
            assert!(named, "{field} not named in {body}");
        }
    }

    /// Posts `req` to `path` asking for NDJSON, and parses each line of the answer.
    pub async fn ndjson(&self, path: &str, req: &serde_json::Value) -> Vec<serde_json::Value> {
        let text = self
            .client
            .post(self.url(path))
            .header("accept", "application/x-ndjson")
            .json(req)
            .send()
            .await
            .unwrap()
            .text()
            .await
            .unwrap();
        text.lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect()
    }

    pub async fn metrics(&self) -> String {
        self.client
            .get(self.url("/metrics"))
            .send()
            .await
            .unwrap()
            .text()
            .await
            .unwrap()
    }
}

/// Starts the service with `config` (its address is replaced by 127.0.0.1:0).
pub async fn spawn_app(mut config: Config) -> TestApp {
    config.addr = "127.0.0.1:0".parse().unwrap();
    let listener = tokio::net::TcpListener::bind(config.addr).await.unwrap();
    let addr = listener.local_addr().unwrap();
    let state = AppState::new(config);
    let router = app(state.clone());
    let limits = ConnectionLimits::of(&state.config);
    let metrics = state.metrics.clone();
    tokio::spawn(serve(
        listener,
        router,
        limits,
        metrics,
        std::future::pending(),
    ));
    TestApp {
        addr,
        state,
        client: reqwest::Client::new(),
    }
}

pub fn example(name: &str) -> serde_json::Value {
    let path = format!("{}/examples/{name}", env!("CARGO_MANIFEST_DIR"));
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// A request that keeps a solver busy for several seconds on this class of machine, capped at
/// `ms`: Example 1 with N = 2000 on RK4 with 32 substeps per period, at the tightest tolerance.
/// Its fastest start converges after 115 iterations of the costly RK4 derivatives, 10 s in a
/// release build (on the Taylor model alone one start now reaches even this tolerance in under
/// half a second).
pub fn long_request(ms: u64) -> serde_json::Value {
    let mut req = example("example1-time-energy.json");
    req["steps"] = 2000.into();
    req["discretization"] = serde_json::json!({"method": "rk4", "substeps": 32});
    req["solver"] =
        serde_json::json!({"tolerance": 1e-14, "max_iterations": 100000, "time_limit_ms": ms});
    req
}

/// Reads one sample value from Prometheus text, e.g. `wheelopt_solves_cancelled_total`.
pub fn metric_value(text: &str, name: &str) -> Option<f64> {
    text.lines()
        .find(|l| l.starts_with(name) && !l.starts_with('#'))
        .and_then(|l| l.rsplit(' ').next()?.parse().ok())
}
