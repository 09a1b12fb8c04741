//! The exact step, the default discretization: plans that arrive on the continuous motion.
//! Every example and random plans of random robots end within a nanometre of where the
//! continuous dynamics take them, and obstacle margins hold on that motion.
use super::golden::wheelopt;
use serde_json::Value;
use wheelopt::model::{Discretization, RobotParams};
use wheelopt::problem::{Interval, Pose, Problem, ProblemSpec};

const POSITION: f64 = 1e-9;
const HEADING: f64 = 1e-12;

fn assert_arrives(resp: &Value, what: &str) {
    let f = &resp["fidelity"];
    let (p, h) = (
        f["position_error"].as_f64().expect("position_error"),
        f["heading_error"].as_f64().expect("heading_error"),
    );
    assert!(p <= POSITION && h <= HEADING, "{what}: {f}");
}

#[test]
fn every_example_with_the_default_ends_within_a_nanometre_of_the_continuous_motion() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/examples");
    let mut seen = 0;
    for entry in std::fs::read_dir(dir).expect("examples/") {
        let path = entry.expect("entry").path();
        let name = path.display().to_string();
        let mut req: Value =
            serde_json::from_str(&std::fs::read_to_string(&path).expect("example")).unwrap();
        assert!(
            req.get("discretization").is_none(),
            "{name} should use the default"
        );
        if req.get("energy_weights").is_some() {
            req["include_solutions"] = true.into();
            let resp = wheelopt(&["sweep", "-"], &req.to_string());
            for p in resp["points"].as_array().expect("points") {
                assert_arrives(&p["solution"], &name);
                seen += 1;
            }
        } else if req.get("robots").is_some() {
            let resp = wheelopt(&["fleet", "-"], &req.to_string());
            assert_eq!(resp["status"], "optimal", "{name}");
            for p in resp["plans"].as_array().expect("plans") {
                assert_arrives(p, &name);
                seen += 1;
            }
        } else {
            let resp = wheelopt(&["solve", "-"], &req.to_string());
            assert_eq!(resp["status"], "optimal", "{name}");
            assert_arrives(&resp, &name);
            if let Some(margin) = resp.get("obstacle_margin").and_then(Value::as_f64) {
                assert!(margin >= -1e-6, "{name}: obstacle margin {margin}");
            }
            seen += 1;
        }
    }
    assert!(seen >= 10, "{seen} plans");
}

fn lcg(seed: &mut u64) -> f64 {
    *seed = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    ((*seed >> 11) as f64) / ((1u64 << 53) as f64)
}

/// A random scenario: the preset robot scaled 0.1× to 10× in size and separately in mass (the
/// inertias as mass × size²), N from 5 to 2 000 (log-uniform), periods up to 10 s, start and goal
/// within 20 m.
fn random_problem(seed: &mut u64) -> Problem {
    let size = 10f64.powf(2.0 * lcg(seed) - 1.0);
    let mass = 10f64.powf(2.0 * lcg(seed) - 1.0);
    let p = RobotParams::default();
    let robot = RobotParams {
        wheel_radius: p.wheel_radius * size,
        half_width: p.half_width * size,
        mass_offset: p.mass_offset * size,
        body_mass: p.body_mass * mass,
        wheel_mass: p.wheel_mass * mass,
        body_inertia: p.body_inertia * mass * size * size,
        wheel_inertia: p.wheel_inertia * mass * size * size,
        motor_inertia: p.motor_inertia * mass * size * size,
    };
    let steps = 5.0 * 400f64.powf(lcg(seed));
    let mut pose = || Pose {
        x: 40.0 * lcg(seed) - 20.0,
        y: 40.0 * lcg(seed) - 20.0,
        heading: 8.0 * lcg(seed) - 4.0,
    };
    let (start, goal) = (pose(), pose());
    let max = 0.05 + 9.95 * lcg(seed);
    let spec = ProblemSpec {
        robot,
        steps: steps as usize,
        start,
        goal,
        sampling_period: Interval {
            min: 0.01_f64.min(max / 2.0),
            max,
        },
        ..Default::default()
    };
    assert_eq!(spec.discretization, Discretization::Exact);
    Problem::new(spec).expect("a valid random problem")
}

#[test]
fn random_plans_of_random_robots_arrive_within_a_nanometre() {
    let mut seed = 2026;
    for i in 0..200 {
        let problem = random_problem(&mut seed);
        let spec = problem.spec();
        // The default guess's controls, perturbed: a plan of the right size that turns.
        let guess = wheelopt::guess::default_guess(&problem);
        let (lo, hi) = (spec.sampling_period.min, spec.sampling_period.max);
        let mut u = Vec::with_capacity(guess.u.len());
        let mut ts = Vec::with_capacity(guess.u.len());
        for c in &guess.u {
            u.push([c[0] + lcg(&mut seed) - 0.5, c[1] + lcg(&mut seed) - 0.5]);
            ts.push((c[2] * (0.5 + lcg(&mut seed))).clamp(lo, hi));
        }
        let plan =
            wheelopt::plan::from_controls(&problem, &u, &ts, wheelopt::solver::Status::Feasible);
        let f = plan.fidelity;
        assert!(
            f.position_error <= POSITION && f.heading_error <= HEADING,
            "scenario {i} (N = {}, T ≤ {} s, r = {} m, b = {} m): {f:?}",
            spec.steps,
            spec.sampling_period.max,
            spec.robot.wheel_radius,
            spec.robot.half_width
        );
    }
}

#[test]
fn the_taylor_model_stays_the_papers_and_is_centimetres_off() {
    let mut req: Value =
        serde_json::from_str(include_str!("../../examples/example1-time-energy.json")).unwrap();
    req["discretization"] = serde_json::json!({"method": "taylor2"});
    let resp = wheelopt(&["solve", "-"], &req.to_string());
    let off = resp["fidelity"]["position_error"].as_f64().unwrap();
    assert!(off > 1e-3, "the Taylor model's plan is {off} m off");
}
