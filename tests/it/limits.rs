//! Resource limits, each at and just past its ceiling, and JSON that cannot be represented.

use crate::common::{example, spawn_app};
use reqwest::StatusCode;
use serde_json::{Value, json};
use wheelopt::config::Config;

async fn post(app: &crate::common::TestApp, path: &str, body: String) -> (StatusCode, Value) {
    let resp = app
        .client
        .post(app.url(path))
        .header("content-type", "application/json")
        .body(body)
        .send()
        .await
        .unwrap();
    let status = resp.status();
    let text = resp.text().await.unwrap();
    (
        status,
        serde_json::from_str(&text).unwrap_or(Value::String(text)),
    )
}

fn fields(body: &Value) -> Vec<String> {
    body["errors"]
        .as_array()
        .map(|a| {
            a.iter()
                .map(|e| e["field"].as_str().unwrap_or_default().to_string())
                .collect()
        })
        .unwrap_or_default()
}

/// A request that validates but stops at once (one iteration), so limits are cheap to probe.
fn quick(mut req: Value) -> Value {
    req["solver"] = json!({ "max_iterations": 1, "starts": 1 });
    req
}

#[tokio::test]
async fn steps_iterations_time_limit_and_starts_at_and_past_their_ceilings() {
    let app = spawn_app(Config::default()).await;
    let base = quick(example("example1-time-energy.json"));
    let cases: [(&str, Value, Value, &str); 4] = [
        ("steps", json!(2000), json!(2001), "steps"),
        (
            "solver.max_iterations",
            json!(100000),
            json!(100001),
            "solver.max_iterations",
        ),
        (
            "solver.time_limit_ms",
            json!(60000),
            json!(60001),
            "solver.time_limit_ms",
        ),
        ("solver.starts", json!(16), json!(17), "solver.starts"),
    ];
    for (path, at, past, field) in cases {
        let set = |v: &Value| {
            let mut r = base.clone();
            let mut target = &mut r;
            let parts: Vec<&str> = path.split('.').collect();
            for p in &parts[..parts.len() - 1] {
                target = &mut target[*p];
            }
            target[parts[parts.len() - 1]] = v.clone();
            r
        };
        let (status, body) = post(&app, "/solve", set(&at).to_string()).await;
        assert_eq!(status, StatusCode::OK, "{path} = {at}: {body}");
        let (status, body) = post(&app, "/solve", set(&past).to_string()).await;
        assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY, "{path} = {past}");
        assert!(fields(&body).contains(&field.to_string()), "{path}: {body}");
    }
}

#[tokio::test]
async fn sweep_points_at_and_past_the_ceiling() {
    let config = Config {
        max_sweep_points: 6,
        ..Config::default()
    };
    let app = spawn_app(config).await;
    let mut req = json!({
        "problem": quick(example("example1-time-energy.json")),
        "energy_weights": [1, 2, 3],
        "time_weights": [1, 2],
    });
    let (status, body) = post(&app, "/sweep", req.to_string()).await;
    assert_eq!(status, StatusCode::OK, "{body}");
    assert_eq!(body["summary"]["points"], 6);
    req["time_weights"] = json!([1, 2, 3]);
    let (status, body) = post(&app, "/sweep", req.to_string()).await;
    assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY);
    assert!(
        body["detail"].as_str().unwrap().contains("at most 6"),
        "{body}"
    );
}

#[tokio::test]
async fn body_size_at_and_past_the_ceiling() {
    let limit = 4096;
    let config = Config {
        max_body_bytes: limit,
        ..Config::default()
    };
    let app = spawn_app(config).await;
    let req = quick(example("example1-time-energy.json")).to_string();
    // Pad with whitespace (valid JSON) to exactly the limit, then one byte more.
    let at = format!("{req}{}", " ".repeat(limit - req.len()));
    assert_eq!(at.len(), limit);
    let (status, body) = post(&app, "/solve", at.clone()).await;
    assert_eq!(status, StatusCode::OK, "{body}");
    let (status, body) = post(&app, "/solve", format!("{at} ")).await;
    assert_eq!(status, StatusCode::PAYLOAD_TOO_LARGE, "{body}");
    assert_eq!(body["status"], 413);
}

#[tokio::test]
async fn deep_nesting_and_unrepresentable_numbers_are_rejected_cleanly() {
    let app = spawn_app(Config::default()).await;
    let deep = format!("{}{}", "[".repeat(100_000), "]".repeat(100_000));
    let (status, body) = post(&app, "/solve", deep).await;
    assert!(
        status == StatusCode::BAD_REQUEST || status == StatusCode::UNPROCESSABLE_ENTITY,
        "{status} {body}"
    );
    assert_eq!(body["status"], status.as_u16());
    // Nesting past serde_json's recursion limit inside an object is a parse error.
    let deep_value = format!(
        r#"{{"start": {{"x": 0, "y": 0, "heading": 0}}, "goal": {{"x": 1, "y": 0, "heading": 0}}, "solver": {}{}}}"#,
        "[".repeat(10_000),
        "]".repeat(10_000)
    );
    let (status, body) = post(&app, "/solve", deep_value).await;
    assert!(
        status == StatusCode::BAD_REQUEST || status == StatusCode::UNPROCESSABLE_ENTITY,
        "{status} {body}"
    );
    assert!(body["detail"].is_string());
    let nested_field = r#"{"start": {"x": [[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]}}"#;
    let (status, _) = post(&app, "/solve", nested_field.into()).await;
    assert!(status == StatusCode::BAD_REQUEST || status == StatusCode::UNPROCESSABLE_ENTITY);
    // (An underflow such as 1e-400 is a representable 0 and is accepted as such.)
    for number in ["1e400", "-1e400", "123456789012345678901234567890e300"] {
        let text = example("example1-time-energy.json").to_string().replacen(
            "\"x\":7",
            &format!("\"x\":{number}"),
            1,
        );
        assert!(text.contains(number));
        let (status, body) = post(&app, "/solve", text).await;
        assert!(
            status == StatusCode::BAD_REQUEST || status == StatusCode::UNPROCESSABLE_ENTITY,
            "{number}: {status} {body}"
        );
        assert!(body["detail"].is_string(), "{number}: {body}");
    }
    for literal in ["NaN", "Infinity", "-Infinity"] {
        let text = example("example1-time-energy.json").to_string().replacen(
            "\"x\":7",
            &format!("\"x\":{literal}"),
            1,
        );
        let (status, _) = post(&app, "/solve", text).await;
        assert_eq!(status, StatusCode::BAD_REQUEST, "{literal}");
    }
}

#[tokio::test]
async fn a_sweep_past_its_budget_answers_every_point() {
    // A budget far below what the grid needs: the points reached are solved, the rest answer
    // `time_limit` without a plan, and none is lost, as JSON and as NDJSON.
    let app = spawn_app(Config {
        max_sweep_time_ms: 30,
        ..Config::default()
    })
    .await;
    let mut req = example("example3-sweep.json");
    req["problem"]["steps"] = json!(400);
    let (status, body) = post(&app, "/sweep", req.to_string()).await;
    assert_eq!(status, StatusCode::OK, "{body}");
    let points = body["points"].as_array().unwrap();
    assert_eq!(points.len(), 25);
    let timed_out = points
        .iter()
        .filter(|p| p["status"] == "time_limit")
        .count();
    assert!(timed_out > 0, "{body}");
    assert_eq!(body["summary"]["statuses"]["time_limit"], json!(timed_out));
    let mut unreached = 0;
    for (i, p) in points.iter().enumerate() {
        if p["t_f"].is_null() {
            // Not reached: no plan, and said so.
            unreached += 1;
            assert_eq!(p["status"], "time_limit", "point {i}: {p}");
            assert_eq!(p["reason"], "time_limit", "point {i}: {p}");
            assert!(p["e_optimal"].is_null() && p["objective"].is_null(), "{p}");
        } else {
            assert!(
                p["t_f"].as_f64().is_some_and(f64::is_finite),
                "point {i}: {p}"
            );
        }
    }
    assert!(unreached > 0, "{body}");

    let lines = app.ndjson("/sweep", &req).await;
    assert_eq!(lines.len(), 26, "25 points and the summary");
    assert!(lines[..25].iter().any(|p| p["status"] == "time_limit"));
}
