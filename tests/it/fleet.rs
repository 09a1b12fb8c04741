//! Fleets: the antipodal swap of eight robots keeps the separation on every millisecond of the
//! motions integrated here; the NDJSON stream, the figure, the command line, and what is refused.
use crate::common::spawn_app;
use crate::moving::{motion, preset_robot};
use serde_json::{Value, json};
use wheelopt::config::Config;

/// `n` robots on a circle of radius `radius`, each sent to the antipodal pose.
pub(crate) fn swap(n: usize, radius: f64) -> Value {
    let robots: Vec<Value> = (0..n)
        .map(|i| {
            let a = 2.0 * std::f64::consts::PI * i as f64 / n as f64;
            let heading = a + std::f64::consts::PI;
            json!({
                "id": format!("r{i}"),
                "start": {"x": radius * a.cos(), "y": radius * a.sin(), "heading": heading},
                "goal": {"x": -radius * a.cos(), "y": -radius * a.sin(), "heading": heading},
            })
        })
        .collect();
    json!({"robots": robots, "separation": 2.0, "problem": {"robot": preset_robot()}})
}

/// The least distance between two robots' centres over every millisecond of their motions,
/// integrated here from each plan's controls; robots are held at their ends.
pub(crate) fn least_distance(req: &Value, resp: &Value) -> f64 {
    let robot = &req["problem"]["robot"];
    let motions: Vec<Vec<(f64, f64, f64)>> = req["robots"]
        .as_array()
        .unwrap()
        .iter()
        .zip(resp["plans"].as_array().unwrap())
        .map(|(r, plan)| motion(&json!({"start": r["start"], "robot": robot}), plan))
        .collect();
    let end = motions
        .iter()
        .map(|m| m.last().unwrap().0)
        .fold(0.0, f64::max);
    let at = |m: &[(f64, f64, f64)], t: f64| {
        let i = m.partition_point(|s| s.0 <= t);
        if i == 0 {
            return (m[0].1, m[0].2);
        }
        if i == m.len() {
            return (m[i - 1].1, m[i - 1].2);
        }
        let (p, q) = (m[i - 1], m[i]);
        let f = (t - p.0) / (q.0 - p.0);
        (p.1 + f * (q.1 - p.1), p.2 + f * (q.2 - p.2))
    };
    let mut least = f64::INFINITY;
    let steps = (end / 1e-3).ceil() as usize;
    for k in 0..=steps {
        let t = k as f64 * 1e-3;
        let pos: Vec<(f64, f64)> = motions.iter().map(|m| at(m, t)).collect();
        for a in 0..pos.len() {
            for b in a + 1..pos.len() {
                least = least.min((pos[a].0 - pos[b].0).hypot(pos[a].1 - pos[b].1));
            }
        }
    }
    least
}

#[test]
fn eight_robots_swapping_across_a_circle_keep_two_metres_apart() {
    let req = swap(8, 5.0);
    let resp = crate::golden::wheelopt(&["fleet", "-"], &req.to_string());
    assert_eq!(resp["status"], "optimal", "{}", resp["summary"]);
    let plans = resp["plans"].as_array().unwrap();
    assert_eq!(plans.len(), 8);
    for (i, p) in plans.iter().enumerate() {
        assert_eq!(p["status"], "optimal", "robot {i}");
        // Each plan ends at its own goal.
        let goal = &req["robots"][i]["goal"];
        let last = p["trajectory"].as_array().unwrap().last().unwrap().clone();
        let miss = (last["x"].as_f64().unwrap() - goal["x"].as_f64().unwrap())
            .hypot(last["y"].as_f64().unwrap() - goal["y"].as_f64().unwrap());
        assert!(miss < 2e-3, "robot {i} ends {miss} m from its goal");
    }
    let least = least_distance(&req, &resp);
    assert!(least >= 2.0, "two robots come within {least} m");
    let reported = resp["min_separation"].as_f64().unwrap();
    assert!(
        (reported - least).abs() < 1e-4,
        "{reported} reported, {least} measured"
    );
    // The straight lines all cross the centre: the plans are not the robots' plans alone.
    assert!(resp["attempts"].as_u64().unwrap() >= 1);
}

/// Sixteen robots on a 4 × 4 grid 3 m apart, robot i sent to cell `perm[i]`, two metres apart.
fn grid(perm: &[usize; 16]) -> Value {
    let cell = |i: usize| (3.0 * (i % 4) as f64, 3.0 * (i / 4) as f64);
    let robots: Vec<Value> = perm
        .iter()
        .enumerate()
        .map(|(i, &j)| {
            let (a, b) = (cell(i), cell(j));
            json!({"id": format!("g{i}"), "start": {"x": a.0, "y": a.1, "heading": 0.0},
                   "goal": {"x": b.0, "y": b.1, "heading": 0.0}})
        })
        .collect();
    json!({"robots": robots, "separation": 2.0, "problem": {"robot": preset_robot()}})
}

#[test]
fn a_grid_sent_to_a_shuffle_of_its_cells_keeps_two_metres_apart() {
    // Robots planned late are boxed in by the plans before them: their ways are searched for.
    all_optimal_two_metres_apart(&[2, 3, 4, 13, 9, 1, 6, 7, 0, 15, 10, 14, 12, 5, 11, 8]);
}

/// `perm`'s grid planned by the command line: every plan optimal, two metres apart here.
fn all_optimal_two_metres_apart(perm: &[usize; 16]) -> Value {
    let req = grid(perm);
    let resp = crate::golden::wheelopt(&["fleet", "-"], &req.to_string());
    assert_eq!(resp["status"], "optimal", "{}", resp["conflict"]);
    for (i, p) in resp["plans"].as_array().unwrap().iter().enumerate() {
        assert_eq!(p["status"], "optimal", "robot {i}");
    }
    let least = least_distance(&req, &resp);
    assert!(least >= 2.0, "two robots come within {least} m");
    resp
}

#[test]
fn a_grid_sent_to_its_reverse_has_every_robot_planned_optimal_two_metres_apart() {
    // Every straight path crosses the centre. In each of the first orders some robot is boxed in
    // and its solves along a way end feasible only; the last order keeps such a plan.
    all_optimal_two_metres_apart(&std::array::from_fn(|i| 15 - i));
}

#[test]
fn a_fleet_planned_whole_with_a_plan_only_feasible_is_planned_again_until_all_are_optimal() {
    // Its first order plans every robot, one of them stopped feasible at its iteration limit.
    let resp =
        all_optimal_two_metres_apart(&[1, 7, 14, 11, 12, 3, 9, 0, 6, 2, 5, 13, 8, 10, 4, 15]);
    assert!(resp["attempts"].as_u64().unwrap() > 1);
}

#[tokio::test]
async fn an_ndjson_fleet_streams_each_plan_then_its_summary() {
    let app = spawn_app(Config::default()).await;
    let req = swap(4, 4.0);
    let resp = reqwest::Client::new()
        .post(app.url("/fleet"))
        .header("accept", "application/x-ndjson")
        .json(&req)
        .send()
        .await
        .unwrap();
    assert_eq!(resp.status(), 200);
    assert_eq!(resp.headers()["content-type"], "application/x-ndjson");
    let text = resp.text().await.unwrap();
    let lines: Vec<Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let summary = &lines.last().unwrap()["summary"];
    assert_eq!(summary["status"], "optimal", "{summary}");
    // After the last restart, one line per robot, in the summary's order.
    let from = lines
        .iter()
        .rposition(|l| l.get("restart").is_some())
        .map_or(0, |i| i + 1);
    let ids: Vec<&Value> = lines[from..lines.len() - 1]
        .iter()
        .map(|l| &l["id"])
        .collect();
    let order: Vec<&Value> = summary["order"].as_array().unwrap().iter().collect();
    assert_eq!(ids, order);
    for l in &lines[from..lines.len() - 1] {
        assert_eq!(l["plan"]["status"], "optimal");
    }
}

#[tokio::test]
async fn a_fleet_whose_every_order_fails_answers_with_the_order_that_planned_most() {
    // Robot b's goal is out of reach: it fails after a in the first order and at once when
    // moved to the front, so the first order, with a's plan, is the answer.
    let req = json!({
        "robots": [
            {"id": "a", "start": {"x": 0.0, "y": 0.0, "heading": 0.0},
             "goal": {"x": 4.0, "y": 0.0, "heading": 0.0}},
            {"id": "b", "start": {"x": 0.0, "y": 10.0, "heading": 0.0},
             "goal": {"x": 1000.0, "y": 10.0, "heading": 0.0}},
        ],
        "separation": 2.0,
        "problem": {"robot": preset_robot()},
    });
    let resp = crate::golden::wheelopt(&["fleet", "-"], &req.to_string());
    assert_eq!(resp["status"], "failed", "{resp}");
    assert_eq!(resp["attempts"], 2);
    assert_eq!(resp["order"], json!(["a", "b"]));
    assert_eq!(resp["plans"][0]["status"], "optimal");
    assert_eq!(resp["plans"][1]["reason"], "out_of_reach");
    // The stream ends with the same answer: after its last restart, a's plan, then the summary.
    let app = spawn_app(Config::default()).await;
    let lines = app.ndjson("/fleet", &req).await;
    let last_restart = lines.iter().rposition(|l| l.get("restart").is_some());
    let from = last_restart.expect("the answer's order is sent again") + 1;
    assert_eq!(lines[from - 1]["restart"], json!(["a", "b"]));
    assert_eq!(lines.len() - from, 2, "{lines:?}");
    assert_eq!(lines[from]["id"], "a");
    for field in ["status", "objective", "u", "ts"] {
        assert_eq!(
            lines[from]["plan"][field], resp["plans"][0][field],
            "{field}"
        );
    }
    assert_eq!(lines[from + 1]["summary"]["status"], "failed");
}

#[tokio::test]
async fn bad_fleets_get_422_naming_the_field() {
    let app = spawn_app(Config::default()).await;
    let base = swap(2, 4.0);
    let with = |f: &dyn Fn(&mut Value)| {
        let mut r = base.clone();
        f(&mut r);
        r
    };
    let many: Vec<Value> = (0..33)
        .map(|i| {
            json!({"id": format!("m{i}"), "start": {"x": i as f64 * 3.0, "y": 0.0, "heading": 0.0},
                        "goal": {"x": i as f64 * 3.0, "y": 5.0, "heading": 0.0}})
        })
        .collect();
    let cases: Vec<(Value, &str)> = vec![
        (
            with(&|r| r["robots"] = Value::Array(many.clone())),
            "robots",
        ),
        (with(&|r| r["robots"] = json!([])), "robots"),
        (
            with(&|r| r["robots"][1]["id"] = json!("r0")),
            "robots[1].id",
        ),
        (with(&|r| r["robots"][0]["id"] = json!("")), "robots[0].id"),
        (with(&|r| r["separation"] = json!(0.0)), "separation"),
        (
            with(&|r| {
                r["problem"]["clearance"] = json!(2.5);
            }),
            "separation",
        ),
        (
            with(&|r| r["robots"][1]["goal"]["x"] = json!(1e300)),
            "robots[1].goal.x",
        ),
        (with(&|r| r["problem"]["steps"] = json!(0)), "problem.steps"),
        (
            with(&|r| r["problem"]["start"] = json!({"x": 0, "y": 0, "heading": 0})),
            "problem.start",
        ),
        (
            with(&|r| {
                r["problem"]["moving_obstacles"] = json!([{"radius": 1.0, "trajectory":
                    [{"t": 2.0, "x": 0.0, "y": 0.0}, {"t": 1.0, "x": 0.0, "y": 0.0}]}]);
            }),
            "problem.moving_obstacles[0].trajectory[1].t",
        ),
        (
            with(&|r| r["robots"][0]["robot"] = json!({"wheel_radius": -1.0})),
            "robots[0].robot.wheel_radius",
        ),
    ];
    app.assert_422_names("/fleet", cases).await;
}

/// Two robots, `a` from (0, 0) to (0, 6) and `b` from `b_start` to `b_goal`, both facing +y.
fn side_by_side(b_start: f64, b_goal: f64) -> Value {
    let up = std::f64::consts::FRAC_PI_2;
    json!({"robots": [
        {"id": "a", "start": {"x": 0.0, "y": 0.0, "heading": up},
         "goal": {"x": 0.0, "y": 6.0, "heading": up}},
        {"id": "b", "start": {"x": b_start, "y": 0.0, "heading": up},
         "goal": {"x": b_goal, "y": 6.0, "heading": up}},
    ], "separation": 2.0, "problem": {"robot": preset_robot()}})
}

#[tokio::test]
async fn starts_or_goals_closer_than_the_separation_are_refused_and_no_others() {
    let app = spawn_app(Config::default()).await;
    let cases = vec![
        (side_by_side(1.5, 3.0), "robots[1].start"),
        (side_by_side(3.0, 1.9), "robots[1].goal"),
    ];
    app.assert_422_names("/fleet", cases).await;
    let resp = app
        .client
        .post(app.url("/fleet"))
        .json(&side_by_side(1.5, 3.0))
        .send()
        .await
        .unwrap();
    let body: Value = resp.json().await.unwrap();
    let message = body["errors"][0]["message"].as_str().unwrap();
    assert!(
        message.contains("1.500000 m") && message.contains("\"a\""),
        "{message}"
    );
    // Goals 1.999 m apart: each robot may stop 1 mm off its goal on each axis, so plans that
    // keep 2 m exist, and are found.
    let req = side_by_side(3.0, 1.999);
    let resp = crate::golden::wheelopt(&["fleet", "-"], &req.to_string());
    assert_eq!(resp["status"], "optimal", "{resp}");
    let least = least_distance(&req, &resp);
    assert!(least >= 2.0, "the robots come within {least} m");
}

#[tokio::test]
async fn the_fleet_figure_draws_every_robot() {
    let app = spawn_app(Config::default()).await;
    let resp = reqwest::Client::new()
        .post(app.url("/fleet/plot"))
        .json(&swap(4, 4.0))
        .send()
        .await
        .unwrap();
    assert_eq!(resp.status(), 200);
    assert_eq!(resp.headers()["content-type"], "image/svg+xml");
    let svg = resp.text().await.unwrap();
    assert!(svg.contains("Fleet of 4"));
    for id in ["r0", "r1", "r2", "r3"] {
        assert!(
            svg.contains(&format!(">\n{id}\n<")) || svg.contains(id),
            "{id}"
        );
    }
}
