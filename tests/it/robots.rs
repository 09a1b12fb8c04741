//! Robots of every size: random robots from 1 kg to 500 kg (`bench/robot_classes.py`, two seeds
//! with CasADi's best start stored beside each scenario). Every default plan must be `optimal`
//! and meet every constraint on an independent re-simulation, in a median number of iterations
//! within 1.5 times the paper cases'.
use crate::honesty::violations;
use serde_json::{Value, json};
use wheelopt::api::bench::PAPER_CASES;
use wheelopt::api::solve::{SolveJob, SolveRequest};

const FILES: [&str; 2] = ["robot-classes-seed2.json", "robot-classes-seed3.json"];

fn cases() -> Vec<Value> {
    FILES
        .iter()
        .flat_map(|f| {
            let path = format!("{}/tests/it/data/{f}", env!("CARGO_MANIFEST_DIR"));
            let v: Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
            v["cases"].as_array().unwrap().clone()
        })
        .collect()
}

fn job(req: &Value) -> SolveJob {
    let req: SolveRequest = serde_json::from_value(req.clone()).unwrap();
    req.to_job(std::time::Duration::from_secs(60)).unwrap()
}

fn answer(req: &Value) -> Value {
    crate::honesty::answer(&job(req))
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    (v[(n - 1) / 2] + v[n / 2]) / 2.0
}

#[test]
fn default_plans_of_robots_of_every_size_are_optimal_feasible_and_take_paper_like_iterations() {
    let cases = cases();
    assert_eq!(cases.len(), 300);
    let (mut iterations, mut within, mut worst) = (Vec::new(), 0, 0.0f64);
    for (i, case) in cases.iter().enumerate() {
        let req = &case["request"];
        let posed = job(req);
        let resp = crate::honesty::answer(&posed);
        assert_eq!(resp["status"], "optimal", "case {i}: {}", resp["message"]);
        // The default shortest period, as the bench script computed it for CasADi.
        let least = case["least_period"].as_f64().unwrap();
        let min = posed.problem.spec().sampling_period.min;
        assert!(
            (min - least).abs() <= 1e-12 * least,
            "case {i}: {min} against {least}"
        );
        // The request with every default written out, as the re-simulation reads it.
        let mut full = req.clone();
        full["sampling_period"] = json!({"min": least, "max": 2.0});
        full["tolerances"] = json!({"position": 1e-3, "heading": 1e-7, "velocity": 1e-9});
        full["clearance"] = json!(0.0);
        full["obstacles"] = json!([]);
        full["discretization"] = json!({"method": "exact"});
        let (path, terminal) = violations(&full, &resp);
        assert!(
            path <= 1e-8 && terminal <= 1e-8,
            "case {i}: {path:e}, {terminal:e}"
        );
        iterations.push(resp["solver"]["iterations"].as_f64().unwrap());
        let ratio = resp["objective"].as_f64().unwrap() / case["casadi_best"].as_f64().unwrap();
        within += usize::from(ratio <= 1.001);
        worst = worst.max(ratio);
    }
    let paper = median(
        PAPER_CASES
            .iter()
            .map(|(_, text)| {
                answer(&serde_json::from_str(text).unwrap())["solver"]["iterations"]
                    .as_f64()
                    .unwrap()
            })
            .collect(),
    );
    let ours = median(iterations);
    println!(
        "{within} of 300 within 0.1% of CasADi's best, worst ratio {worst:.5}; median iterations \
         {ours} against {paper} on the paper's cases"
    );
    assert!(ours <= 1.5 * paper, "{ours} against {paper}");
}

#[test]
fn robots_far_beyond_real_ones_still_get_optimal_plans() {
    // A 10 g robot with 100 N m wheels, and the preset with torques of a million N m: units
    // this far from the preset's are held at the scaling's bounds.
    let tiny = json!({"body_mass": 0.01, "wheel_radius": 0.02, "half_width": 0.05,
        "mass_offset": 0.001, "wheel_mass": 0.0005, "body_inertia": 8.3e-6,
        "wheel_inertia": 1e-7, "motor_inertia": 5e-8});
    for (robot, torque) in [(tiny, 100.0), (json!({}), 1e6)] {
        let mut req: Value = serde_json::from_str(PAPER_CASES[0].1).expect("the first paper case");
        req["robot"] = robot;
        req["torque"] = json!({"min": -torque, "max": torque});
        let resp = answer(&req);
        assert_eq!(
            resp["status"], "optimal",
            "torque {torque}: {}",
            resp["message"]
        );
    }
}

#[test]
fn a_small_robots_default_shortest_period_is_in_its_own_time_unit() {
    // A 1 kg robot's pure-time move of 1.05 s: at 200 steps, 0.01 s periods would hold it to 2 s.
    let case = &cases()[262]["request"];
    assert_eq!(case["robot"]["body_mass"], 1.0);
    let mut req = case.clone();
    req["steps"] = 200.into();
    let posed = job(&req);
    let unit = posed.problem.scaling().expect("scaled").u[2];
    assert!(unit < 0.5, "{unit}");
    assert_eq!(
        posed.problem.spec().sampling_period.min,
        0.01 * unit.min(1.0)
    );
    let resp = crate::honesty::answer(&posed);
    assert_eq!(resp["status"], "optimal");
    let t_f = resp["t_f"].as_f64().unwrap();
    assert!(t_f < 1.1, "{t_f}");
}
