//! The service over HTTP, started on an ephemeral port.

use crate::common::{example, long_request, metric_value, spawn_app};
use reqwest::StatusCode;
use serde_json::{Value, json};
use std::time::{Duration, Instant};
use wheelopt::config::Config;

#[tokio::test]
async fn solve_example1_gives_the_cli_plan() {
    let app = spawn_app(Config::default()).await;
    let resp = app
        .client
        .post(app.url("/solve"))
        .json(&example("example1-time-energy.json"))
        .send()
        .await
        .unwrap();
    assert_eq!(resp.status(), StatusCode::OK);
    assert!(resp.headers().contains_key("x-request-id"));
    let body: Value = resp.json().await.unwrap();
    assert_eq!(body["status"], "optimal");
    assert_eq!(body["u"].as_array().unwrap().len(), 40);
    assert_eq!(body["trajectory"].as_array().unwrap().len(), 41);

    let out = std::process::Command::new(env!("CARGO_BIN_EXE_wheelopt"))
        .args([
            "solve",
            concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/examples/example1-time-energy.json"
            ),
        ])
        .output()
        .unwrap();
    assert!(out.status.success());
    let cli: Value = serde_json::from_slice(&out.stdout).unwrap();
    for key in [
        "status",
        "u",
        "ts",
        "torque",
        "t_f",
        "e_optimal",
        "objective",
        "trajectory",
        "terminal_error",
    ] {
        assert_eq!(body[key], cli[key], "{key} differs between HTTP and CLI");
    }
}

#[tokio::test]
async fn sweep_5x5_as_json_and_ndjson() {
    let app = spawn_app(Config::default()).await;
    let req = example("example3-sweep.json");
    let body: Value = app
        .client
        .post(app.url("/sweep"))
        .json(&req)
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    let points = body["points"].as_array().unwrap();
    assert_eq!(points.len(), 25);
    let grid = [0.0, 5.0, 10.0, 15.0, 20.0];
    for (i, p) in points.iter().enumerate() {
        assert_eq!(p["energy_weight"].as_f64().unwrap(), grid[i / 5]);
        assert_eq!(p["time_weight"].as_f64().unwrap(), grid[i % 5]);
        assert!(p.get("solution").is_none());
    }
    assert_eq!(body["summary"]["points"], 25);
    assert_eq!(body["summary"]["statuses"]["optimal"], 24);
    assert_eq!(body["summary"]["statuses"]["feasible"], 1);

    let ndjson = |req: Value| {
        let app = &app;
        async move {
            let resp = app
                .client
                .post(app.url("/sweep"))
                .header("accept", "application/x-ndjson")
                .json(&req)
                .send()
                .await
                .unwrap();
            assert_eq!(resp.status(), StatusCode::OK);
            assert_eq!(resp.headers()["content-type"], "application/x-ndjson");
            let text = resp.text().await.unwrap();
            let lines: Vec<Value> = text
                .lines()
                .map(|l| serde_json::from_str(l).unwrap())
                .collect();
            assert_eq!(lines.len(), 26);
            assert_eq!(lines[25]["summary"]["points"], 25);
            lines
        }
    };
    let index = |p: &Value, key: &str| {
        grid.iter()
            .position(|&g| g == p[key].as_f64().unwrap())
            .unwrap()
    };
    // With the continuation of the JSON answer, the same points, in the same order.
    let mut rounds = req.clone();
    rounds["continuation"] = json!("rounds");
    for (p, q) in ndjson(rounds).await[..25].iter().zip(points) {
        assert_eq!(p["objective"], q["objective"]);
    }
    // By default each wave of equal α index + β index as soon as it is solved: the lines come in
    // that order, every point once, each within 1% of the rounds' plan.
    let lines = ndjson(req.clone()).await;
    let waves: Vec<usize> = lines[..25]
        .iter()
        .map(|p| index(p, "energy_weight") + index(p, "time_weight"))
        .collect();
    assert!(waves.windows(2).all(|w| w[0] <= w[1]), "{waves:?}");
    let mut seen = [false; 25];
    for p in &lines[..25] {
        let i = index(p, "energy_weight") * 5 + index(p, "time_weight");
        assert!(!std::mem::replace(&mut seen[i], true), "point {i} twice");
        let (got, best) = (
            p["objective"].as_f64().unwrap(),
            points[i]["objective"].as_f64().unwrap(),
        );
        assert!(
            got <= best * (1.0 + 1e-2) + 1e-9,
            "point {i}: {got} against {best}"
        );
    }
}

async fn problem(resp: reqwest::Response, status: StatusCode) -> Value {
    assert_eq!(resp.status(), status);
    assert_eq!(resp.headers()["content-type"], "application/problem+json");
    let body: Value = resp.json().await.unwrap();
    assert_eq!(body["status"], status.as_u16());
    assert!(body["title"].is_string() && body["detail"].is_string() && body["type"].is_string());
    body
}

fn fields(body: &Value) -> Vec<String> {
    body["errors"]
        .as_array()
        .map(|a| {
            a.iter()
                .map(|e| e["field"].as_str().unwrap().to_string())
                .collect()
        })
        .unwrap_or_default()
}

#[tokio::test]
async fn every_error_class_is_problem_json() {
    let app = spawn_app(Config {
        max_body_bytes: 4096,
        ..Config::default()
    })
    .await;
    let url = app.url("/solve");
    let c = &app.client;

    let r = c
        .post(&url)
        .header("content-type", "application/json")
        .body("{\"start\": ")
        .send()
        .await
        .unwrap();
    problem(r, StatusCode::BAD_REQUEST).await;

    let r = c
        .post(&url)
        .header("content-type", "text/plain")
        .body("{}")
        .send()
        .await
        .unwrap();
    problem(r, StatusCode::UNSUPPORTED_MEDIA_TYPE).await;

    let big = format!("{{\"pad\": \"{}\"}}", "x".repeat(10_000));
    let r = c
        .post(&url)
        .header("content-type", "application/json")
        .body(big)
        .send()
        .await
        .unwrap();
    problem(r, StatusCode::PAYLOAD_TOO_LARGE).await;

    let mut req = example("example1-time.json");
    req["steps"] = 0.into();
    req["sampling_period"] = json!({"min": 3.0, "max": 2.0});
    let body = problem(
        c.post(&url).json(&req).send().await.unwrap(),
        StatusCode::UNPROCESSABLE_ENTITY,
    )
    .await;
    let f = fields(&body);
    assert!(
        f.contains(&"steps".to_string()) && f.contains(&"sampling_period.min".to_string()),
        "{f:?}"
    );

    let mut req = example("example1-time.json");
    req["robot"] = json!({"wheel_radius": 0.15, "wheel_radus": 1.0});
    let body = problem(
        c.post(&url).json(&req).send().await.unwrap(),
        StatusCode::UNPROCESSABLE_ENTITY,
    )
    .await;
    assert_eq!(fields(&body), vec!["robot.wheel_radus".to_string()]);

    // A row of three numbers is well-formed JSON of the wrong shape.
    let mut req = example("example1-time.json");
    let mut rows = vec![json!([0.0, 0.0]); 40];
    rows[3] = json!([0.0, 0.0, 1.0]);
    req["solver"] = json!({"initial_guess": {"u": rows, "ts": vec![0.5; 40]}});
    let body = problem(
        c.post(&url).json(&req).send().await.unwrap(),
        StatusCode::UNPROCESSABLE_ENTITY,
    )
    .await;
    assert_eq!(
        fields(&body),
        vec!["solver.initial_guess.u[3]".to_string()],
        "{body}"
    );

    let mut req = example("example1-time.json");
    req["goal"]["heading"] = json!("north");
    let body = problem(
        c.post(&url).json(&req).send().await.unwrap(),
        StatusCode::UNPROCESSABLE_ENTITY,
    )
    .await;
    assert_eq!(fields(&body), vec!["goal.heading".to_string()]);

    let r = c.get(app.url("/nowhere")).send().await.unwrap();
    problem(r, StatusCode::NOT_FOUND).await;
}

#[tokio::test]
async fn overload_gives_503_while_health_answers() {
    let app = spawn_app(Config {
        max_in_flight: Some(1),
        ..Config::default()
    })
    .await;
    let c = app.client.clone();
    let url = app.url("/solve");
    let busy = tokio::spawn(async move {
        c.post(url)
            .json(&long_request(1500))
            .send()
            .await
            .unwrap()
            .status()
    });
    // Wait until the long solve holds the only slot.
    let t0 = Instant::now();
    while metric_value(&app.metrics().await, "wheelopt_solves_in_flight") != Some(1.0) {
        assert!(
            t0.elapsed() < Duration::from_secs(5),
            "the long solve never started"
        );
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    let r = app
        .client
        .post(app.url("/solve"))
        .json(&example("example1-time.json"))
        .send()
        .await
        .unwrap();
    assert!(r.headers().contains_key("retry-after"));
    problem(r, StatusCode::SERVICE_UNAVAILABLE).await;
    let t = Instant::now();
    let h = app.client.get(app.url("/healthz")).send().await.unwrap();
    assert_eq!(h.status(), StatusCode::OK);
    assert!(t.elapsed() < Duration::from_secs(1));
    assert_eq!(busy.await.unwrap(), StatusCode::OK);
    let m = app.metrics().await;
    assert!(
        m.contains("wheelopt_rejected_requests_total{reason=\"overload\"} 1"),
        "{m}"
    );
}

#[tokio::test]
async fn client_disconnect_stops_the_solve() {
    let app = spawn_app(Config::default()).await;
    let client = reqwest::Client::builder()
        .timeout(Duration::from_millis(300))
        .build()
        .unwrap();
    let err = client
        .post(app.url("/solve"))
        .json(&long_request(20_000))
        .send()
        .await;
    assert!(
        err.is_err(),
        "the request should time out on the client side"
    );
    let t0 = Instant::now();
    loop {
        let m = app.metrics().await;
        if metric_value(&m, "wheelopt_solves_cancelled_total") == Some(1.0)
            && metric_value(&m, "wheelopt_solves_in_flight") == Some(0.0)
        {
            // Left alone this solve converges (status optimal); stopped early, it is not.
            assert!(
                !m.contains("wheelopt_solves_total{reason=\"optimal\"}"),
                "{m}"
            );
            assert_eq!(metric_value(&m, "wheelopt_solves_total"), Some(1.0), "{m}");
            break;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(5),
            "solve still running after disconnect:\n{m}"
        );
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

#[tokio::test]
async fn concurrent_solves_agree() {
    let app = spawn_app(Config {
        max_in_flight: Some(8),
        ..Config::default()
    })
    .await;
    let req = example("example2-case2.json");
    let mut handles = Vec::new();
    for _ in 0..6 {
        let (c, url, req) = (app.client.clone(), app.url("/solve"), req.clone());
        handles.push(tokio::spawn(async move {
            c.post(url)
                .json(&req)
                .send()
                .await
                .unwrap()
                .json::<Value>()
                .await
                .unwrap()
        }));
    }
    let mut bodies = Vec::new();
    for h in handles {
        bodies.push(h.await.unwrap());
    }
    for b in &bodies {
        assert_eq!(b["status"], "optimal");
        assert_eq!(b["u"], bodies[0]["u"]);
        assert_eq!(b["ts"], bodies[0]["ts"]);
    }
}

#[tokio::test]
async fn openapi_document_matches_the_committed_file() {
    let app = spawn_app(Config::default()).await;
    let served: Value = app
        .client
        .get(app.url("/openapi.json"))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    let committed_text =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/openapi/openapi.json"))
            .unwrap();
    let committed: Value = serde_json::from_str(&committed_text).unwrap();
    assert_eq!(
        served, committed,
        "openapi/openapi.json is stale: run `wheelopt openapi > openapi/openapi.json`"
    );
    assert_eq!(wheelopt::api::openapi::document(), committed_text);
    for path in ["/solve", "/sweep"] {
        let responses = served["paths"][path]["post"]["responses"]
            .as_object()
            .unwrap();
        for code in ["200", "400", "413", "415", "422", "500", "503"] {
            assert!(
                responses.contains_key(code),
                "{path} does not declare {code}"
            );
        }
    }
    let docs = app.client.get(app.url("/docs/")).send().await.unwrap();
    assert_eq!(docs.status(), StatusCode::OK);
    assert!(docs.text().await.unwrap().contains("swagger"));
}

#[tokio::test]
async fn metrics_and_health_endpoints() {
    let app = spawn_app(Config::default()).await;
    app.client
        .post(app.url("/solve"))
        .json(&example("example1-energy.json"))
        .send()
        .await
        .unwrap();
    assert_eq!(
        app.client
            .get(app.url("/healthz"))
            .send()
            .await
            .unwrap()
            .status(),
        StatusCode::OK
    );
    assert_eq!(
        app.client
            .get(app.url("/readyz"))
            .send()
            .await
            .unwrap()
            .status(),
        StatusCode::OK
    );
    let m = app.metrics().await;
    assert!(
        m.contains("wheelopt_http_requests_total{route=\"/solve\",status=\"200\"} 1"),
        "{m}"
    );
    assert!(m.contains("wheelopt_solve_duration_seconds_count 1"), "{m}");
    assert!(
        m.contains("wheelopt_solves_total{reason=\"optimal\"} 1"),
        "{m}"
    );
    assert!(m.contains("wheelopt_solves_in_flight 0"), "{m}");
    app.state
        .shutting_down
        .store(true, std::sync::atomic::Ordering::Relaxed);
    assert_eq!(
        app.client
            .get(app.url("/readyz"))
            .send()
            .await
            .unwrap()
            .status(),
        StatusCode::SERVICE_UNAVAILABLE
    );
}

#[tokio::test]
async fn bearer_token_protects_work_but_not_health() {
    let app = spawn_app(Config {
        api_token: Some("s3cret".into()),
        ..Config::default()
    })
    .await;
    let r = app
        .client
        .post(app.url("/solve"))
        .json(&example("example1-energy.json"))
        .send()
        .await
        .unwrap();
    problem(r, StatusCode::UNAUTHORIZED).await;
    let r = app
        .client
        .get(app.url("/metrics"))
        .bearer_auth("wrong")
        .send()
        .await
        .unwrap();
    problem(r, StatusCode::UNAUTHORIZED).await;
    let r = app
        .client
        .post(app.url("/solve"))
        .bearer_auth("s3cret")
        .json(&example("example1-energy.json"))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), StatusCode::OK);
    assert_eq!(
        app.client
            .get(app.url("/healthz"))
            .send()
            .await
            .unwrap()
            .status(),
        StatusCode::OK
    );
}

#[tokio::test]
async fn replan_from_a_previous_response_and_multistart_report() {
    let app = spawn_app(Config::default()).await;
    let req = example("example1-time-energy.json");
    let first: Value = app
        .client
        .post(app.url("/solve"))
        .json(&req)
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    let starts = &first["solver"]["starts"];
    assert_eq!(starts["ran"], 4);
    assert!(starts["converged"].as_u64().unwrap() >= 1);
    assert!(starts["winner"].as_u64().unwrap() < 4);
    assert!(!starts["winner_name"].as_str().unwrap().is_empty());

    // The whole previous response is accepted as the warm start.
    let mut again = req.clone();
    again["solver"] = json!({ "initial_guess": first.clone() });
    let second: Value = app
        .client
        .post(app.url("/solve"))
        .json(&again)
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    assert_eq!(second["status"], "optimal");
    assert_eq!(second["solver"]["starts"]["winner_name"], "warm");
    assert_eq!(second["solver"]["starts"]["ran"], 1);
    assert!(second["solver"]["iterations"].as_u64().unwrap() <= 15);
    let (a, b) = (
        first["objective"].as_f64().unwrap(),
        second["objective"].as_f64().unwrap(),
    );
    assert!((a - b).abs() <= 1e-5 * a, "{a} vs {b}");

    // Bad warm starts and start counts name their fields.
    let mut bad = req.clone();
    bad["solver"] = json!({
        "starts": 17,
        "initial_guess": { "u": [[0.0, 0.0]], "ts": [1.0, 1.0, 1.0] }
    });
    let resp = app
        .client
        .post(app.url("/solve"))
        .json(&bad)
        .send()
        .await
        .unwrap();
    assert_eq!(resp.status(), StatusCode::UNPROCESSABLE_ENTITY);
    let text = resp.text().await.unwrap();
    for field in [
        "solver.starts",
        "solver.initial_guess.u",
        "solver.initial_guess.ts",
    ] {
        assert!(text.contains(field), "{field} not named in {text}");
    }
}

#[tokio::test]
async fn obstacles_and_rk4_over_http() {
    let app = spawn_app(Config::default()).await;
    let req = example("beyond-obstacle.json");
    let resp = app
        .client
        .post(app.url("/solve"))
        .json(&req)
        .send()
        .await
        .unwrap();
    assert_eq!(resp.status(), StatusCode::OK);
    let body: Value = resp.json().await.unwrap();
    assert_eq!(body["status"], "optimal");
    let margin = body["obstacle_margin"].as_f64().unwrap();
    assert!(margin >= -1e-6, "margin {margin}");
    assert!(body["fidelity"]["position_error"].as_f64().unwrap() < 1e-4);
    // Without obstacles the field is left out.
    let plain = app
        .client
        .post(app.url("/solve"))
        .json(&example("example1-energy.json"))
        .send()
        .await
        .unwrap()
        .json::<Value>()
        .await
        .unwrap();
    assert!(plain.get("obstacle_margin").is_none());
    // Too many obstacle constraints: 3 obstacles × 2000 steps.
    let mut big = req.clone();
    big["steps"] = json!(2000);
    big["obstacles"] = json!([
        {"x": 5, "y": 0, "radius": 1},
        {"x": 6, "y": 3, "radius": 1},
        {"x": 7, "y": -3, "radius": 1}
    ]);
    let resp = app
        .client
        .post(app.url("/solve"))
        .json(&big)
        .send()
        .await
        .unwrap();
    assert_eq!(resp.status(), StatusCode::UNPROCESSABLE_ENTITY);
    let body: Value = resp.json().await.unwrap();
    assert_eq!(body["errors"][0]["field"], "obstacles");
    // The figure shows the obstacles.
    let svg = app
        .client
        .post(app.url("/solve/plot"))
        .json(&req)
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    assert!(svg.contains("obstacle + clearance 0.3 m"), "legend missing");
}
