//! Fleet deadlines: the antipodal swap of eight robots within 1 s, and sixteen robots on a 4 × 4
//! grid sent to the grid turned a quarter turn within 3 s, each with every plan optimal and the
//! separation kept.
use super::{SERIAL, Server};
use serde_json::{Value, json};
use std::time::{Duration, Instant};

fn preset_robot() -> Value {
    json!({"wheel_radius": 0.15, "half_width": 0.75, "mass_offset": 0.3, "body_mass": 30.0,
           "wheel_mass": 1.0, "body_inertia": 15.625, "wheel_inertia": 0.005,
           "motor_inertia": 0.0025})
}

fn fleet(robots: Vec<Value>) -> Value {
    json!({"robots": robots, "separation": 2.0, "problem": {"robot": preset_robot()}})
}

/// Eight robots on a circle of radius 5 m, each sent to the antipodal pose.
fn swap() -> Value {
    let robots = (0..8)
        .map(|i| {
            let a = std::f64::consts::TAU * i as f64 / 8.0;
            let (x, y, h) = (5.0 * a.cos(), 5.0 * a.sin(), a + std::f64::consts::PI);
            json!({"id": format!("r{i}"), "start": {"x": x, "y": y, "heading": h},
                   "goal": {"x": -x, "y": -y, "heading": h}})
        })
        .collect();
    fleet(robots)
}

/// Sixteen robots on a 4 × 4 grid 3 m apart, each sent to the cell the grid turned a quarter
/// turn about its centre puts it on.
fn grid() -> Value {
    let robots = (0..16)
        .map(|i| {
            let (c, r) = ((i % 4) as f64, (i / 4) as f64);
            // (c, r) → (3 − r, c) turns the grid a quarter turn counter-clockwise.
            let (gc, gr) = (3.0 - r, c);
            json!({"id": format!("g{i}"), "start": {"x": 3.0 * c, "y": 3.0 * r, "heading": 0.0},
                   "goal": {"x": 3.0 * gc, "y": 3.0 * gr, "heading": 0.0}})
        })
        .collect();
    fleet(robots)
}

async fn within(req: &Value, limit: Duration) {
    let _serial = SERIAL.lock().await;
    let server = Server::start(&[]).await;
    let client = reqwest::Client::new();
    let url = format!("{}/fleet", server.base);
    let started = Instant::now();
    let resp: Value = client
        .post(&url)
        .json(req)
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    let took = started.elapsed();
    assert_eq!(resp["status"], "optimal", "{}", resp["conflict"]);
    let plans = resp["plans"].as_array().unwrap();
    assert!(plans.iter().all(|p| p["status"] == "optimal"));
    assert!(resp["min_separation"].as_f64().unwrap() >= 2.0);
    assert!(took <= limit, "{} robots took {took:?}", plans.len());
}

#[tokio::test]
async fn eight_robots_swap_across_a_circle_within_one_second() {
    within(&swap(), Duration::from_secs(1)).await;
}

#[tokio::test]
async fn sixteen_robots_turn_a_grid_a_quarter_turn_within_three_seconds() {
    within(&grid(), Duration::from_secs(3)).await;
}
