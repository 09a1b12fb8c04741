//! Moving obstacles: a robot whose straight path a moving obstacle crosses — head-on along the
//! line, at right angles, overtaking from behind — ends optimal and keeps radius + clearance at
//! every millisecond of its motion, integrated here; the plan's clock, another plan as an
//! obstacle, and what is refused.
use crate::common::spawn_app;
use crate::honesty::Robot;
use serde_json::{Value, json};
use wheelopt::config::Config;

pub(crate) fn preset_robot() -> Value {
    json!({"wheel_radius": 0.15, "half_width": 0.75, "mass_offset": 0.3, "body_mass": 30.0,
           "wheel_mass": 1.0, "body_inertia": 15.625, "wheel_inertia": 0.005,
           "motor_inertia": 0.0025})
}

pub(crate) fn solve(req: &Value) -> Value {
    crate::golden::wheelopt(&["solve", "-"], &req.to_string())
}

/// The robot's 8 m move along the x axis with one obstacle of radius 0.5 m on `path`.
fn crossed(path: Value) -> Value {
    json!({
        "start": {"x": 0.0, "y": 0.0, "heading": 0.0},
        "goal": {"x": 8.0, "y": 0.0, "heading": 0.0},
        "robot": preset_robot(),
        "clearance": 0.3,
        "discretization": {"method": "rk4", "substeps": 4},
        "moving_obstacles": [{"radius": 0.5, "trajectory": path}],
    })
}

/// Where an obstacle on `path` is at `t`: linear between its points, held before and after.
pub(crate) fn obstacle_at(path: &[Value], t: f64) -> (f64, f64) {
    let f = |p: &Value, k: &str| p[k].as_f64().unwrap();
    let first = &path[0];
    if t <= f(first, "t") {
        return (f(first, "x"), f(first, "y"));
    }
    for w in path.windows(2) {
        let (t0, t1) = (f(&w[0], "t"), f(&w[1], "t"));
        if t <= t1 {
            let a = (t - t0) / (t1 - t0);
            let lerp = |k: &str| f(&w[0], k) + a * (f(&w[1], k) - f(&w[0], k));
            return (lerp("x"), lerp("y"));
        }
    }
    let last = path.last().unwrap();
    (f(last, "x"), f(last, "y"))
}

/// The robot's centre every millisecond of the plan of `resp` (and at each sample), on the
/// continuous motion integrated here by RK4, with its time on the request's clock.
pub(crate) fn motion(req: &Value, resp: &Value) -> Vec<(f64, f64, f64)> {
    let robot = Robot::of(req);
    let f = |v: &Value| v.as_f64().unwrap();
    let s = &req["start"];
    let mut z = [f(&s["x"]), f(&s["y"]), f(&s["heading"]), 0.0, 0.0];
    let mut t = s["t"].as_f64().unwrap_or(0.0);
    let mut out = vec![(t, z[0], z[1])];
    let rows = resp["u"].as_array().unwrap();
    for (u, h) in rows.iter().zip(resp["ts"].as_array().unwrap()) {
        let (u, h) = ([f(&u[0]), f(&u[1])], f(h));
        let n = (h / 1e-3).ceil().max(1.0) as usize;
        let start = t;
        for i in 1..=n {
            z = robot.rk4(&z, u, h / n as f64, 4);
            t = start + h * i as f64 / n as f64;
            out.push((t, z[0], z[1]));
        }
    }
    out
}

/// The least distance of the motion from each moving obstacle's centre less its radius and the
/// clearance (m), over every millisecond.
pub(crate) fn least_margin(req: &Value, resp: &Value) -> f64 {
    let clearance = req["clearance"].as_f64().unwrap_or(0.0);
    let obstacles = req["moving_obstacles"].as_array().unwrap();
    motion(req, resp)
        .iter()
        .flat_map(|&(t, x, y)| {
            obstacles.iter().map(move |o| {
                let (ox, oy) = obstacle_at(o["trajectory"].as_array().unwrap(), t);
                (x - ox).hypot(y - oy) - o["radius"].as_f64().unwrap() - clearance
            })
        })
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn robots_crossed_by_moving_obstacles_keep_clear_at_every_millisecond() {
    let free = {
        let mut r = crossed(json!([{"t": 0.0, "x": 100.0, "y": 100.0}]));
        r.as_object_mut().unwrap().remove("moving_obstacles");
        solve(&r)
    };
    assert_eq!(free["status"], "optimal");
    let cases = [
        (
            "head-on",
            json!([{"t": 0.0, "x": 10.0, "y": 0.0}, {"t": 14.0, "x": -2.0, "y": 0.0}]),
        ),
        (
            "crossing",
            json!([{"t": 2.0, "x": 4.0, "y": -5.0}, {"t": 12.1, "x": 4.0, "y": 5.0}]),
        ),
        (
            "overtaking",
            json!([{"t": 0.0, "x": -3.0, "y": 0.0}, {"t": 14.0, "x": 13.0, "y": 0.0}]),
        ),
    ];
    for (name, path) in cases {
        let req = crossed(path);
        // The plan without the obstacle would run into it: the obstacle matters.
        let blind = least_margin(&req, &free);
        assert!(blind < -0.5, "{name}: the free plan clears it by {blind}");
        let resp = solve(&req);
        assert_eq!(resp["status"], "optimal", "{name}: {}", resp["status"]);
        let margin = least_margin(&req, &resp);
        assert!(
            margin >= -1e-6,
            "{name}: enters the inflated obstacle by {}",
            -margin
        );
        let reported = resp["obstacle_margin"].as_f64().unwrap();
        assert!(
            (reported - margin).abs() < 1e-4,
            "{name}: margin {reported} reported, {margin} measured"
        );
    }
}

#[test]
fn a_plan_starting_later_on_the_clock_is_the_same_plan_shifted() {
    let path = json!([{"t": 2.0, "x": 4.0, "y": -5.0}, {"t": 14.0, "x": 4.0, "y": 5.0}]);
    let at_zero = solve(&crossed(path));
    let shift = 1000.0;
    let later = {
        let path = json!([{"t": 2.0 + shift, "x": 4.0, "y": -5.0},
                          {"t": 14.0 + shift, "x": 4.0, "y": 5.0}]);
        let mut r = crossed(path);
        r["start"]["t"] = json!(shift);
        solve(&r)
    };
    assert_eq!(later["status"], "optimal");
    let z = |r: &Value| r["objective"].as_f64().unwrap();
    assert_eq!(z(&later), z(&at_zero));
    let t = |r: &Value, i: usize| r["trajectory"][i]["t"].as_f64().unwrap();
    assert_eq!(t(&later, 0), shift);
    let n = later["trajectory"].as_array().unwrap().len() - 1;
    let t_f = later["t_f"].as_f64().unwrap();
    assert!((t(&later, n) - shift - t_f).abs() < 1e-9);
}

#[test]
fn another_robots_plan_is_accepted_as_a_moving_obstacle() {
    // Robot A drives up the y axis through the middle of B's move.
    let a_req = json!({
        "start": {"x": 4.0, "y": -5.0, "heading": std::f64::consts::FRAC_PI_2},
        "goal": {"x": 4.0, "y": 5.0, "heading": std::f64::consts::FRAC_PI_2},
        "robot": preset_robot(),
    });
    let a = solve(&a_req);
    assert_eq!(a["status"], "optimal");
    let mut b_req = crossed(a["trajectory"].clone());
    b_req["moving_obstacles"][0]["radius"] = json!(0.3);
    let b = solve(&b_req);
    assert_eq!(b["status"], "optimal", "{}", b["status"]);
    // A's plan, followed between its samples as the service holds it (linear), is kept clear of.
    assert!(least_margin(&b_req, &b) >= -1e-6);
}

#[test]
fn a_goal_an_obstacle_stops_on_before_the_robot_can_arrive_is_answered_blocked() {
    // The obstacle comes down onto the goal, 8 m ahead, and stays there from `parks` on.
    let parked = |parks: f64| {
        crossed(json!([{"t": 0.0, "x": 8.0, "y": 4.0}, {"t": parks, "x": 8.0, "y": 0.2}]))
    };
    let early = solve(&parked(2.0));
    assert_eq!(early["status"], "infeasible", "{early}");
    assert_eq!(early["reason"], "goal_blocked");
    assert_eq!(early["solver"]["iterations"], 0);
    // The claim holds: without the obstacle, the fastest plan takes longer than 2 s.
    let mut fastest = crossed(json!([{"t": 0.0, "x": 100.0, "y": 100.0}]));
    fastest["weights"] = json!({"energy": 0.0, "time": 1.0});
    let alone = solve(&fastest);
    assert_eq!(alone["status"], "optimal");
    assert!(alone["t_f"].as_f64().unwrap() > 2.0, "{}", alone["t_f"]);
    // Stopping there late leaves the robot time to arrive first, clear of it.
    let req = parked(30.0);
    let late = solve(&req);
    assert_eq!(late["status"], "optimal", "{}", late["message"]);
    assert!(late["t_f"].as_f64().unwrap() < 30.0);
    let margin = least_margin(&req, &late);
    assert!(margin >= -1e-6, "comes within {margin} m of the obstacle");
}

#[tokio::test]
async fn bad_moving_obstacles_get_422_naming_the_field() {
    let app = spawn_app(Config::default()).await;
    let base = crossed(json!([{"t": 0.0, "x": 10.0, "y": 0.0}]));
    let with = |f: &dyn Fn(&mut Value)| {
        let mut r = base.clone();
        f(&mut r);
        r
    };
    let cases: Vec<(Value, &str)> = vec![
        (
            with(&|r| {
                r["moving_obstacles"][0]["trajectory"] =
                    json!([{"t": 1.0, "x": 0.0, "y": 0.0}, {"t": 0.5, "x": 1.0, "y": 0.0}])
            }),
            "moving_obstacles[0].trajectory[1].t",
        ),
        (
            with(&|r| r["moving_obstacles"][0]["trajectory"] = json!([])),
            "moving_obstacles[0].trajectory",
        ),
        (
            with(&|r| r["moving_obstacles"][0]["trajectory"][0]["x"] = json!(1e300)),
            "moving_obstacles[0].trajectory[0].x",
        ),
        (
            with(&|r| r["moving_obstacles"][0]["radius"] = json!(0.0)),
            "moving_obstacles[0].radius",
        ),
        (with(&|r| r["start"]["t"] = json!(-1e12)), "start.t"),
        (
            with(&|r| {
                let one = r["moving_obstacles"][0].clone();
                r["moving_obstacles"] = Value::Array(vec![one; 33]);
            }),
            "moving_obstacles",
        ),
        (
            with(&|r| {
                let one = r["moving_obstacles"][0].clone();
                r["moving_obstacles"] = Value::Array(vec![one; 20]);
                r["steps"] = json!(400);
            }),
            "moving_obstacles",
        ),
    ];
    app.assert_422_names("/solve", cases).await;
}

#[test]
fn the_figure_draws_the_moving_obstacles_where_they_are_at_the_footprints() {
    let req = crossed(json!([{"t": 0.0, "x": 10.0, "y": 0.0}, {"t": 14.0, "x": -2.0, "y": 0.0}]));
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_wheelopt"))
        .args(["plot", "-"])
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    use std::io::Write;
    child
        .stdin
        .take()
        .unwrap()
        .write_all(req.to_string().as_bytes())
        .unwrap();
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success());
    let svg = String::from_utf8(out.stdout).unwrap();
    assert!(svg.starts_with("<svg"));
    assert!(svg.contains("moving obstacle at the footprints"));
}
