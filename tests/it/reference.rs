//! Fixed-rate references: samples of the continuous motion under a plan's constant wheel
//! accelerations at every multiple of the period and at t_f, checked against an integration
//! written here.
use crate::common::{example, spawn_app};
use crate::honesty::Robot;
use serde_json::{Value, json};
use wheelopt::config::Config;

fn preset_robot() -> Value {
    json!({"wheel_radius": 0.15, "half_width": 0.75, "mass_offset": 0.3, "body_mass": 30.0,
           "wheel_mass": 1.0, "body_inertia": 15.625, "wheel_inertia": 0.005,
           "motor_inertia": 0.0025})
}

fn solve(req: &Value) -> Value {
    crate::golden::wheelopt(&["solve", "-"], &req.to_string())
}

/// The reduced state (x, y, φ, v_R, v_L) at every multiple of `period` and at t_f, by RK4 with
/// 2000 substeps a period from the plan's start, interpolated by one RK4 step of its own.
fn independent(req: &Value, resp: &Value, period: f64) -> Vec<(f64, [f64; 5])> {
    let robot = Robot::of(req);
    let f = |v: &Value| v.as_f64().unwrap();
    let s = &req["start"];
    let mut z = [f(&s["x"]), f(&s["y"]), f(&s["heading"]), 0.0, 0.0];
    let mut out = Vec::new();
    let (mut t0, mut i) = (0.0, 0usize);
    let rows = resp["u"].as_array().unwrap();
    for (u, h) in rows.iter().zip(resp["ts"].as_array().unwrap()) {
        let (u, h) = ([f(&u[0]), f(&u[1])], f(h));
        loop {
            let t = i as f64 * period;
            if t >= t0 + h {
                break;
            }
            let n = (((t - t0) / h) * 2000.0).ceil() as usize;
            out.push((t, robot.rk4(&z, u, t - t0, n.max(1))));
            i += 1;
        }
        z = robot.rk4(&z, u, h, 2000);
        t0 += h;
    }
    out.push((t0, z));
    out
}

#[test]
fn reference_samples_agree_with_an_independent_integration() {
    let cases = [
        (
            "example1-time-energy.json",
            json!({"method": "exact"}),
            0.25,
        ),
        ("example1-time.json", json!({"method": "taylor2"}), 0.1),
        (
            "example2-case3.json",
            json!({"method": "rk4", "substeps": 4}),
            0.02,
        ),
    ];
    for (file, discretization, period) in cases {
        let mut req = example(file);
        req["robot"] = preset_robot();
        req["discretization"] = discretization;
        req["output"] = json!({"sample_period": period});
        let resp = solve(&req);
        assert_eq!(resp["status"], "optimal", "{file}");
        let reference = resp["reference"].as_array().unwrap();
        let expected = independent(&req, &resp, period);
        assert_eq!(reference.len(), expected.len(), "{file}");
        let robot = Robot::of(&req);
        let (mut worst_p, mut worst_h) = (0.0f64, 0.0f64);
        for (s, (t, z)) in reference.iter().zip(&expected) {
            let g = |k: &str| s[k].as_f64().unwrap();
            assert!(
                (g("t") - t).abs() <= 1e-12 * t.max(1.0),
                "{file}: t {} vs {t}",
                g("t")
            );
            worst_p = worst_p.max((g("x") - z[0]).hypot(g("y") - z[1]));
            worst_h = worst_h.max((g("heading") - z[2]).abs());
            assert!((g("v_r") - z[3]).abs() <= 1e-9 && (g("v_l") - z[4]).abs() <= 1e-9);
            // The torques are those of the accelerations in force at the sample's speeds.
            let tau = robot.torque(g("v_r"), g("v_l"), [g("u_r"), g("u_l")]);
            assert!((tau[0] - g("tau_r")).abs() <= 1e-9 && (tau[1] - g("tau_l")).abs() <= 1e-9);
        }
        println!(
            "{file}: {} samples, worst {worst_p:.1e} m, {worst_h:.1e} rad",
            reference.len()
        );
        assert!(
            worst_p <= 1e-6 && worst_h <= 1e-8,
            "{file}: {worst_p} m, {worst_h} rad"
        );
        // Every multiple of the period below t_f, then t_f.
        let t_f = resp["t_f"].as_f64().unwrap();
        let last = reference.last().unwrap();
        assert!((last["t"].as_f64().unwrap() - t_f).abs() <= 1e-9);
        assert_eq!(
            reference.len(),
            (t_f / period).ceil() as usize + 1,
            "{file}"
        );
    }
}

#[test]
fn with_rk4_the_last_sample_is_at_the_goal_within_the_tolerances() {
    let mut req = example("example2-case1.json");
    req["discretization"] = json!({"method": "rk4", "substeps": 8});
    req["output"] = json!({"sample_period": 0.05});
    let resp = solve(&req);
    assert_eq!(resp["status"], "optimal");
    let last = resp["reference"]
        .as_array()
        .unwrap()
        .last()
        .unwrap()
        .clone();
    let goal = &req["goal"];
    for k in ["x", "y"] {
        let miss = (last[k].as_f64().unwrap() - goal[k].as_f64().unwrap()).abs();
        assert!(miss <= 1e-3, "{k} misses by {miss}");
    }
    let miss = (last["heading"].as_f64().unwrap() - goal["heading"].as_f64().unwrap()).abs();
    assert!(miss <= 1e-7, "heading misses by {miss}");
}

#[tokio::test]
async fn too_many_samples_are_refused_naming_the_fields_and_figures_mark_the_samples() {
    let app = spawn_app(Config::default()).await;
    let post = |path: &'static str, body: Value| {
        let (client, url) = (app.client.clone(), app.url(path));
        async move { client.post(url).json(&body).send().await.unwrap() }
    };
    // 40 × 2 s at 1 ms: 80 002 samples, past the 50 000 a reference may have.
    let mut req = example("example1-time-energy.json");
    req["output"] = json!({"sample_period": 0.001});
    let resp = post("/solve", req.clone()).await;
    assert_eq!(resp.status(), 422);
    let body: Value = resp.json().await.unwrap();
    let error = &body["errors"][0];
    assert_eq!(error["field"], "output.sample_period");
    let message = error["message"].as_str().unwrap();
    assert!(
        message.contains("80002") && message.contains("sampling_period.max"),
        "{message}"
    );
    for bad in [json!(0), json!(-1), json!("fast")] {
        req["output"] = json!({"sample_period": bad});
        let status = post("/solve", req.clone()).await.status();
        assert!(status == 422 || status == 400, "{bad}: {status}");
    }
    // A sweep answers no references.
    let mut sweep = example("example3-sweep.json");
    sweep["problem"]["output"] = json!({"sample_period": 0.1});
    let body: Value = post("/sweep", sweep).await.json().await.unwrap();
    assert_eq!(body["errors"][0]["field"], "problem.output.sample_period");
    // The figure marks the samples and names their period.
    req["output"] = json!({"sample_period": 0.5});
    let svg = post("/solve/plot", req).await.text().await.unwrap();
    assert!(svg.contains("reference every 0.5 s"));
}
