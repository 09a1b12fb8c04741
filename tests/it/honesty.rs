//! Every status is a checked claim: over thousands of random requests (robots from 0.1× to 10×
//! the preset, random bounds, tolerances, horizons, weights, obstacles, discretizations and
//! iteration limits that end many solves early), each answer is checked against a simulation
//! written here, apart from the crate's: `optimal` and `feasible` plans meet every constraint,
//! `infeasible` ones carry evidence that holds, and every answer but `optimal` says why.
use serde_json::{Value, json};
use std::collections::BTreeMap;
use std::time::Duration;
use wheelopt::api::solve::{SolveRequest, SolveResponse};
use wheelopt::search;

const REQUESTS: usize = 2000;

/// SplitMix64: the test's own reproducible randomness.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }
    /// Log-uniform on [lo, hi].
    fn log(&mut self, lo: f64, hi: f64) -> f64 {
        (lo.ln() + (hi.ln() - lo.ln()) * self.unit()).exp()
    }
    fn int(&mut self, lo: u64, hi: u64) -> u64 {
        lo + self.next() % (hi - lo + 1)
    }
    fn chance(&mut self, p: f64) -> bool {
        self.unit() < p
    }
}

/// A random valid request: a robot of lengths ×l and masses ×m the preset's, and the rest.
fn random_request(rng: &mut Rng) -> Value {
    let (l, m) = (rng.log(0.1, 10.0), rng.log(0.1, 10.0));
    let robot = json!({
        "wheel_radius": 0.15 * l, "half_width": 0.75 * l, "mass_offset": rng.range(0.0, 0.6) * l,
        "body_mass": 30.0 * m, "wheel_mass": 1.0 * m, "body_inertia": 15.625 * m * l * l,
        "wheel_inertia": 0.005 * m * l * l, "motor_inertia": 0.0025 * m * l * l,
    });
    let tau = rng.log(0.05, 5.0) * m * l;
    let t_min = rng.log(0.005, 0.2);
    let t_max = if rng.chance(0.15) {
        t_min
    } else {
        t_min + rng.log(0.01, 3.0)
    };
    let reach = 3.0 * l;
    let pose = |rng: &mut Rng| {
        json!({"x": rng.range(-reach, reach), "y": rng.range(-reach, reach),
               "heading": rng.range(-4.0, 4.0)})
    };
    let (start, goal) = (pose(rng), pose(rng));
    let mut obstacles = Vec::new();
    for _ in 0..rng.int(0, 3) * u64::from(rng.chance(0.4)) {
        obstacles.push(
            json!({"x": rng.range(-reach, reach), "y": rng.range(-reach, reach),
                              "radius": rng.range(0.05, 0.3) * reach}),
        );
    }
    let discretization = match rng.int(0, 3) {
        0 => json!({"method": "taylor2"}),
        1 => json!({"method": "rk4", "substeps": rng.int(1, 4)}),
        _ => json!({"method": "exact"}),
    };
    let weight = |rng: &mut Rng| {
        if rng.chance(0.2) {
            0.0
        } else {
            rng.range(0.0, 50.0)
        }
    };
    let max_iterations = if rng.chance(0.8) { rng.int(1, 50) } else { 300 };
    json!({
        "start": start, "goal": goal,
        "weights": {"energy": weight(rng), "time": weight(rng)},
        "steps": rng.int(5, 100),
        "sampling_period": {"min": t_min, "max": t_max},
        "torque": {"min": -tau * rng.range(0.5, 1.5), "max": tau},
        "tolerances": {"position": rng.log(1e-4, 0.1) * l, "heading": rng.log(1e-8, 1e-2),
                       "velocity": rng.log(1e-10, 1e-3)},
        "robot": robot,
        "obstacles": obstacles,
        "clearance": rng.range(0.0, 0.1) * reach,
        "discretization": discretization,
        "solver": {"max_iterations": max_iterations, "starts": rng.int(1, 4),
                   "tolerance": rng.log(1e-9, 1e-5), "time_limit_ms": 3000},
    })
}

/// The robot as this test derives it from the request: r, b, M and the Coriolis gain c.
pub(crate) struct Robot {
    r: f64,
    b: f64,
    m: [[f64; 2]; 2],
    c: f64,
}

impl Robot {
    pub(crate) fn of(req: &Value) -> Self {
        let p = |k: &str| req["robot"][k].as_f64().unwrap();
        let (r, b, d) = (p("wheel_radius"), p("half_width"), p("mass_offset"));
        let (mc, mw) = (p("body_mass"), p("wheel_mass"));
        let mass = mc + 2.0 * mw;
        let inertia = mc * d * d + 2.0 * mw * b * b + p("body_inertia") + 2.0 * p("motor_inertia");
        let k = r * r / (4.0 * b * b);
        let diag = k * (mass * b * b + inertia) + p("wheel_inertia");
        let off = k * (mass * b * b - inertia);
        Self {
            r,
            b,
            m: [[diag, off], [off, diag]],
            c: r * r * mc * d / (2.0 * b),
        }
    }

    /// τ = M u + V(ν) ν.
    pub(crate) fn torque(&self, vr: f64, vl: f64, u: [f64; 2]) -> [f64; 2] {
        let turn = self.r * (vr - vl) / (2.0 * self.b);
        [
            self.m[0][0] * u[0] + self.m[0][1] * u[1] + self.c * turn * vl,
            self.m[1][0] * u[0] + self.m[1][1] * u[1] - self.c * turn * vr,
        ]
    }

    /// ẋ of the reduced state (x, y, φ, v_R, v_L) under u.
    fn flow(&self, z: &[f64; 5], u: [f64; 2]) -> [f64; 5] {
        let v = self.r * (z[3] + z[4]) / 2.0;
        let w = self.r * (z[3] - z[4]) / (2.0 * self.b);
        [v * z[2].cos(), v * z[2].sin(), w, u[0], u[1]]
    }

    pub(crate) fn rk4(&self, z: &[f64; 5], u: [f64; 2], h: f64, n: usize) -> [f64; 5] {
        let mut z = *z;
        let h = h / n as f64;
        let at = |z: &[f64; 5], k: &[f64; 5], a: f64| -> [f64; 5] {
            std::array::from_fn(|i| z[i] + a * k[i])
        };
        for _ in 0..n {
            let k1 = self.flow(&z, u);
            let k2 = self.flow(&at(&z, &k1, h / 2.0), u);
            let k3 = self.flow(&at(&z, &k2, h / 2.0), u);
            let k4 = self.flow(&at(&z, &k3, h), u);
            z = std::array::from_fn(|i| z[i] + h / 6.0 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]));
        }
        z
    }

    /// One period of the request's discretization.
    fn step(&self, disc: &Value, z: &[f64; 5], u: [f64; 2], h: f64) -> [f64; 5] {
        match disc["method"].as_str().unwrap() {
            "taylor2" => {
                let (r, b) = (self.r, self.b);
                let (s, c) = z[2].sin_cos();
                let (vr, vl) = (z[3], z[4]);
                let along = r / 2.0 * h * (vr + vl) + r / 4.0 * h * h * (u[0] + u[1]);
                let lateral = r * r / (8.0 * b) * h * h * (vr + vl) * (vr - vl);
                [
                    z[0] + along * c - lateral * s,
                    z[1] + along * s + lateral * c,
                    z[2] + r / (2.0 * b) * h * (vr - vl) + r / (4.0 * b) * h * h * (u[0] - u[1]),
                    vr + h * u[0],
                    vl + h * u[1],
                ]
            }
            "rk4" => self.rk4(z, u, h, disc["substeps"].as_u64().unwrap() as usize),
            // The continuous motion, finely integrated.
            _ => self.rk4(z, u, h, 256),
        }
    }
}

/// The largest violation of each constraint group by the plan of `resp`, re-simulated here:
/// (path constraints: periods, torques, obstacles at the samples; terminal constraints).
pub(crate) fn violations(req: &Value, resp: &Value) -> (f64, f64) {
    let robot = Robot::of(req);
    let f = |v: &Value| v.as_f64().unwrap();
    let (start, goal) = (&req["start"], &req["goal"]);
    let mut z = [
        f(&start["x"]),
        f(&start["y"]),
        f(&start["heading"]),
        0.0,
        0.0,
    ];
    let (tmin, tmax) = (
        f(&req["sampling_period"]["min"]),
        f(&req["sampling_period"]["max"]),
    );
    let (lo, hi) = (f(&req["torque"]["min"]), f(&req["torque"]["max"]));
    let clearance = f(&req["clearance"]);
    let obstacles: Vec<(f64, f64, f64)> = req["obstacles"]
        .as_array()
        .unwrap()
        .iter()
        .map(|o| (f(&o["x"]), f(&o["y"]), f(&o["radius"]) + clearance))
        .collect();
    let inside = |z: &[f64; 5]| {
        obstacles
            .iter()
            .map(|&(x, y, r)| 1.0 - ((z[0] - x).powi(2) + (z[1] - y).powi(2)) / (r * r))
            .fold(0.0, f64::max)
    };
    let mut path: f64 = 0.0;
    let us = resp["u"].as_array().unwrap();
    let ts = resp["ts"].as_array().unwrap();
    for (u, h) in us.iter().zip(ts) {
        let u = [f(&u[0]), f(&u[1])];
        let h = f(h);
        path = path.max(tmin - h).max(h - tmax);
        let tau = robot.torque(z[3], z[4], u);
        for t in tau {
            path = path.max(lo - t).max(t - hi);
        }
        z = robot.step(&req["discretization"], &z, u, h);
        path = path.max(inside(&z));
    }
    let tol = &req["tolerances"];
    let v = robot.r * (z[3] + z[4]) / 2.0;
    let w = robot.r * (z[3] - z[4]) / (2.0 * robot.b);
    let terminal = [
        (z[0] - f(&goal["x"])).abs() - f(&tol["position"]),
        (z[1] - f(&goal["y"])).abs() - f(&tol["position"]),
        (z[2] - f(&goal["heading"])).abs() - f(&tol["heading"]),
        v.abs() - f(&tol["velocity"]),
        w.abs() - f(&tol["velocity"]),
    ]
    .into_iter()
    .fold(f64::NEG_INFINITY, f64::max);
    (path, terminal)
}

/// The reach bound, in closed form for a robot at rest with its centre of mass ahead of the
/// axle and no wheel bounds: the sum of the wheel speeds falls at most at D = −2 τ_min / m_s.
fn closed_form_reach(req: &Value) -> Option<f64> {
    let f = |v: &Value| v.as_f64().unwrap();
    let robot = Robot::of(req);
    let width = match req["discretization"]["method"].as_str().unwrap() {
        "taylor2" => return None,
        "rk4" => f(&req["sampling_period"]["max"]) / f(&req["discretization"]["substeps"]),
        _ => f(&req["sampling_period"]["max"]),
    };
    let fall = -2.0 * f(&req["torque"]["min"]) / (robot.m[0][0] + robot.m[0][1]);
    let horizon = f(&req["steps"]) * f(&req["sampling_period"]["max"]);
    let s_end = 2.0 * f(&req["tolerances"]["velocity"]) / robot.r;
    // ∫₀ᵀ max(s_end + D (T − t), D t) dt, plus the rule's sampling within periods.
    let cross = (s_end + fall * horizon) / (2.0 * fall);
    let integral = (s_end + fall * horizon) * cross - fall * cross * cross / 2.0
        + fall * (horizon * horizon - cross * cross) / 2.0
        + fall * width * horizon / 2.0;
    Some(robot.r / 2.0 * integral)
}

/// What is wrong with `resp` as an answer to `req`, if anything.
fn falsehood(req: &Value, resp: &Value) -> Option<String> {
    let status = resp["status"].as_str().unwrap();
    let tol = req["solver"]["tolerance"].as_f64().unwrap().max(1e-8);
    let slack = |v: f64| v <= tol * (1.0 + 1e-6) + 1e-12;
    let (path, terminal) = violations(req, resp);
    if status != "optimal" {
        let message = resp["message"].as_str().unwrap_or("");
        if !resp["reason"].is_string() || message.is_empty() || message.contains("NaN") {
            return Some(format!("{status} without a reason or message"));
        }
    }
    if let Some(wrong) = torque_excess_falsehood(req, resp) {
        return Some(wrong);
    }
    let starts = &resp["solver"]["starts"];
    if starts["converged"] == 0 && starts.get("winner_name").is_some() {
        return Some("a winner named though no start converged".into());
    }
    match status {
        "optimal" | "feasible" if !(slack(path) && slack(terminal)) => Some(format!(
            "{status}, but re-simulated it violates the path by {path:e}, the goal by {terminal:e}"
        )),
        "infeasible" => infeasible_falsehood(req, resp, path, terminal, tol),
        _ => None,
    }
}

/// Samples per period of the torque check below.
const TORQUE_SAMPLES: usize = 400;

/// What is wrong with `fidelity.torque_excess`, if anything: it must be the most the torques of
/// this test's robot leave their bounds in a dense sampling of every period, to the sampling's
/// error (a parabola a s² + … sampled h/n apart misses its peak by at most |a| (h/2n)²).
fn torque_excess_falsehood(req: &Value, resp: &Value) -> Option<String> {
    let reported = resp["fidelity"]["torque_excess"].as_f64()?;
    if reported >= f64::MAX {
        return None;
    }
    let robot = Robot::of(req);
    let f = |v: &Value| v.as_f64().unwrap();
    let (lo, hi) = (f(&req["torque"]["min"]), f(&req["torque"]["max"]));
    let over = |t: f64| (lo - t).max(t - hi).max(0.0);
    let (mut vr, mut vl) = (
        req["start"]["v_r"].as_f64().unwrap_or(0.0),
        req["start"]["v_l"].as_f64().unwrap_or(0.0),
    );
    let (mut found, mut error) = (0.0_f64, 1e-9 * (hi - lo).abs().max(1.0));
    let us = resp["u"].as_array().unwrap();
    for (u, h) in us.iter().zip(resp["ts"].as_array().unwrap()) {
        let (u, h) = ([f(&u[0]), f(&u[1])], f(h));
        let at = |s: f64| robot.torque(vr + u[0] * s, vl + u[1] * s, u);
        let (a, m, b) = (at(0.0), at(h / 2.0), at(h));
        for i in 0..2 {
            let square = 2.0 * (a[i] - 2.0 * m[i] + b[i]) / (h * h);
            let gap = h / (2 * TORQUE_SAMPLES) as f64;
            error = error.max(square.abs() * gap * gap);
        }
        for j in 0..=TORQUE_SAMPLES {
            let tau = at(h * j as f64 / TORQUE_SAMPLES as f64);
            found = found.max(over(tau[0])).max(over(tau[1]));
        }
        (vr, vl) = (vr + u[0] * h, vl + u[1] * h);
    }
    (!(reported >= found - error && reported <= found + error)).then(|| {
        format!(
            "fidelity.torque_excess {reported:e}, but the torques exceed their bounds by {found:e}"
        )
    })
}

/// What is wrong with the evidence of an `infeasible` answer, if anything.
fn infeasible_falsehood(
    req: &Value,
    resp: &Value,
    path: f64,
    terminal: f64,
    tol: f64,
) -> Option<String> {
    let f = |v: &Value| v.as_f64().unwrap();
    let clearance = f(&req["clearance"]);
    let eps = f(&req["tolerances"]["position"]);
    let inflated = |p: &Value, o: &Value| {
        (f(&p["x"]) - f(&o["x"])).hypot(f(&p["y"]) - f(&o["y"])) - f(&o["radius"]) - clearance
    };
    let obstacles = req["obstacles"].as_array().unwrap();
    let holds = match resp["reason"].as_str().unwrap() {
        "start_blocked" => obstacles.iter().any(|o| inflated(&req["start"], o) < 0.0),
        "goal_blocked" => obstacles
            .iter()
            .any(|o| inflated(&req["goal"], o) + eps * 2f64.sqrt() < 0.0),
        "unreachable" => {
            let (s, g) = (&req["start"], &req["goal"]);
            let distance = (f(&g["x"]) - f(&s["x"])).hypot(f(&g["y"]) - f(&s["y"]));
            closed_form_reach(req).is_some_and(|b| b < distance - eps * 2f64.sqrt())
        }
        // A motion that meets every path constraint and misses the goal.
        "out_of_reach" => path <= tol * (1.0 + 1e-6) + 1e-12 && terminal > 0.0,
        other => return Some(format!("infeasible with reason {other}")),
    };
    (!holds).then(|| format!("infeasible ({}), but its evidence fails", resp["reason"]))
}

pub(crate) fn answer(job: &wheelopt::api::solve::SolveJob) -> Value {
    let plan = search::solve(&job.problem, &job.settings, &job.strategy).unwrap();
    serde_json::to_value(SolveResponse::from(&plan)).unwrap()
}

/// For a goal answered out of reach near the plans found: a plan found by a wider search, if
/// one is (eight starts, 500 iterations each).
fn counter_example(req: &Value, resp: &Value) -> Option<String> {
    if resp["reason"] != "out_of_reach" {
        return None;
    }
    let mut wider = req.clone();
    wider["solver"]["starts"] = 8.into();
    wider["solver"]["max_iterations"] = 500.into();
    let parsed: SolveRequest = serde_json::from_value(wider).unwrap();
    let again = answer(&parsed.to_job(Duration::from_secs(60)).unwrap());
    let status = again["status"].as_str().unwrap();
    matches!(status, "optimal" | "feasible")
        .then(|| format!("out of reach, but a wider search found an {status} plan"))
}

#[test]
fn every_status_of_thousands_of_random_answers_is_true() {
    let mut rng = Rng(0x005E_ED0F_7E57);
    let mut histogram: BTreeMap<String, usize> = BTreeMap::new();
    let mut falsehoods = Vec::new();
    let mut exceeding = 0;
    let started = std::time::Instant::now();
    for i in 0..REQUESTS {
        let req = random_request(&mut rng);
        let parsed: SolveRequest = serde_json::from_value(req.clone()).unwrap();
        let job = match parsed.to_job(Duration::from_secs(60)) {
            Ok(job) => job,
            Err(e) => panic!("request {i} rejected: {e}\n{req}"),
        };
        let resp = answer(&job);
        let key = format!(
            "{} / {}",
            resp["status"].as_str().unwrap(),
            resp["reason"].as_str().unwrap_or("-")
        );
        *histogram.entry(key).or_default() += 1;
        exceeding += usize::from(resp["fidelity"]["torque_excess"].as_f64() > Some(0.0));
        if let Some(wrong) = falsehood(&req, &resp).or_else(|| counter_example(&req, &resp)) {
            falsehoods.push(format!("request {i}: {wrong}\n{req}"));
        }
    }
    println!(
        "{REQUESTS} requests in {:?}; {exceeding} plans whose torques leave their bounds between steps",
        started.elapsed()
    );
    for (k, n) in &histogram {
        println!("{n:6}  {k}");
    }
    assert!(
        falsehoods.is_empty(),
        "{} false answers:\n{}",
        falsehoods.len(),
        falsehoods.join("\n")
    );
    // The torque check between the step starts meets plans it has something to report on.
    assert!(
        exceeding > 0,
        "no plan's torques leave their bounds between steps"
    );
    // The generator reaches every kind of answer it is meant to.
    for kind in ["optimal / -", "iteration_limit / iteration_limit"] {
        assert!(
            histogram.contains_key(kind),
            "no {kind} among {histogram:?}"
        );
    }
}
