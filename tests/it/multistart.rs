//! The best optimum, not the first one found: multi-start objectives on the paper's cases, warm
//! starts, sweep continuation trends, determinism and scale invariance.
use wheelopt::api::bench::PAPER_CASES;
use wheelopt::api::solve::{DiscretizationMethod, SolveRequest};
use wheelopt::api::sweep::SweepRequest;
use wheelopt::api::sweep::validate_sweep;
use wheelopt::config::Config;
use wheelopt::plan::Plan;
use wheelopt::problem::Problem;
use wheelopt::search::{self, Strategy, warm_from};
use wheelopt::solver::ipm::WARM_MU_INIT;
use wheelopt::solver::{Settings, Status};
use wheelopt::sweep::Continuation;

/// Best objective of the CasADi starts for the paper case `name`, from the reference file beside
/// the bench script that made it.
fn casadi_best(name: &str) -> f64 {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/bench/reference-optima.json");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    v["optima"][name]
        .as_f64()
        .unwrap_or_else(|| panic!("no reference optimum for {name}"))
}

fn job(text: &str) -> (Problem, Settings) {
    let req: SolveRequest = serde_json::from_str(text).unwrap();
    req.to_problem(std::time::Duration::from_secs(60)).unwrap()
}

/// [`job`] on the paper's model, the Taylor step, on which the CasADi references were computed.
fn paper_job(text: &str) -> (Problem, Settings) {
    let mut req: SolveRequest = serde_json::from_str(text).unwrap();
    req.discretization.method = DiscretizationMethod::Taylor2;
    req.to_problem(std::time::Duration::from_secs(60)).unwrap()
}

fn solve(problem: &Problem, settings: &Settings, strategy: &Strategy) -> Plan {
    search::solve(problem, settings, strategy).unwrap()
}

#[test]
fn default_multistart_reaches_the_best_casadi_objective_within_a_tenth_of_a_percent() {
    for (name, text) in PAPER_CASES {
        let (problem, settings) = paper_job(text);
        let plan = solve(&problem, &settings, &Strategy::default());
        let best = casadi_best(name);
        assert_eq!(plan.status, Status::Optimal, "{name}");
        assert!(
            plan.objective <= best * 1.001,
            "{name}: objective {} above CasADi's best {best} by more than 0.1%",
            plan.objective
        );
        let st = &plan.solver.starts;
        assert_eq!(st.ran, search::DEFAULT_STARTS, "{name}");
        assert!(
            st.converged >= 1 && st.converged <= st.ran,
            "{name}: {st:?}"
        );
        assert!(
            st.winner < st.ran && !st.provenance.to_string().is_empty(),
            "{name}: {st:?}"
        );
        assert!(plan.solver.constraint_violation <= 1e-8, "{name}");
    }
}

/// A random pure-time scenario (`bench/casadi_unseen.py`'s generator, seed 101, the 3rd draw,
/// N = 20) whose default solve ended 0.17% above CasADi's best start (225.6929) before pure-time
/// problems were polished. Its shortest period is the 0.01 s that reference was computed with.
const SCENARIO_SEED101: &str = r#"{"start": {"x": -5.417650278960611, "y": -8.463224559343692, "heading": 1.5360441188597544}, "goal": {"x": -1.631288676482649, "y": 7.436574766651599, "heading": -1.7800261223791138}, "robot": {"wheel_radius": 0.08552168659489766, "half_width": 1.1298826844071772, "mass_offset": 0.2508406864391436, "body_mass": 24.69446016068253, "wheel_mass": 0.7190334164515394, "body_inertia": 24.327988288915716, "wheel_inertia": 0.009802656018660571, "motor_inertia": 0.002274428798369923}, "steps": 20, "weights": {"energy": 0, "time": 20}, "sampling_period": {"min": 0.01, "max": 2.0}}"#;

#[test]
fn pure_time_winners_are_polished_below_the_best_casadi_start() {
    let name = "ex1 a=0 b=20";
    let ex1_text = PAPER_CASES.iter().find(|c| c.0 == name).unwrap().1;
    let best_ex1 = casadi_best(name);
    for (text, casadi) in [(ex1_text, best_ex1), (SCENARIO_SEED101, 225.6929)] {
        let (problem, settings) = paper_job(text);
        assert!(problem.weighs_time_only());
        let plan = solve(&problem, &settings, &Strategy::default());
        assert_eq!(plan.status, Status::Optimal);
        assert!(
            plan.objective < casadi,
            "{} against CasADi's best start {casadi}",
            plan.objective
        );
        let st = &plan.solver.starts;
        assert!(st.provenance.to_string().contains("+polish-x"), "{st:?}");
        // The polishing legs' iterations are counted with the starts'.
        let starts_only = solve(
            &problem,
            &settings,
            &Strategy {
                polish_rounds: Some(0),
                ..Strategy::default()
            },
        );
        assert!(starts_only.objective > plan.objective);
        assert!(st.total_iterations > starts_only.solver.starts.total_iterations);
    }
}

#[test]
fn multistart_is_never_worse_than_its_first_start() {
    for (name, text) in PAPER_CASES {
        let (problem, settings) = job(text);
        let one = solve(&problem, &settings, &Strategy::starts(1));
        let many = solve(&problem, &settings, &Strategy::default());
        assert_eq!(one.solver.starts.ran, 1);
        assert!(many.objective <= one.objective + 1e-9, "{name}");
    }
}

#[test]
fn warm_start_of_an_unchanged_request_converges_in_a_few_iterations() {
    for (name, text) in PAPER_CASES {
        let (problem, settings) = job(text);
        let first = solve(&problem, &settings, &Strategy::default());
        let again = solve(
            &problem,
            &settings,
            &Strategy {
                starts: 0,
                warm: Some(warm_from(&problem, &first, WARM_MU_INIT)),
                ..Strategy::default()
            },
        );
        assert_eq!(again.status, Status::Optimal, "{name}");
        assert_eq!(again.solver.starts.ran, 1, "{name}");
        assert_eq!(again.solver.starts.provenance.to_string(), "warm", "{name}");
        assert!(
            again.solver.iterations <= 15,
            "{name}: {} iterations",
            again.solver.iterations
        );
        assert!(
            (again.objective - first.objective).abs() <= 1e-5 * first.objective,
            "{name}: {} vs {}",
            again.objective,
            first.objective
        );
    }
}

#[test]
fn same_request_gives_the_same_plan_whatever_the_thread_count() {
    let (problem, settings) = job(PAPER_CASES[0].1);
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| solve(&problem, &settings, &Strategy::default()))
    };
    let a = run(1);
    let b = run(4);
    let c = solve(&problem, &settings, &Strategy::default());
    for other in [&b, &c] {
        assert_eq!(a.u, other.u);
        assert_eq!(a.ts, other.ts);
        assert_eq!(a.objective.to_bits(), other.objective.to_bits());
        assert_eq!(a.solver.starts.winner, other.solver.starts.winner);
    }
}

/// The continuation rounds run as a dependency graph whose order of execution depends on the
/// threads, and a forward wave's points in parallel: the sweep's plans must not.
#[test]
fn same_sweep_gives_the_same_plans_whatever_the_thread_count() {
    for continuation in [Continuation::Rounds, Continuation::Forward] {
        same_plans_whatever_the_thread_count(continuation);
    }
}

fn same_plans_whatever_the_thread_count(continuation: Continuation) {
    let mut req: SweepRequest =
        serde_json::from_str(include_str!("../../examples/example3-sweep.json")).unwrap();
    req.energy_weights = vec![0.0, 10.0, 20.0];
    req.time_weights = vec![0.0, 5.0, 20.0];
    let (tasks, settings, starts) = validate_sweep(&req, &Config::default()).unwrap();
    let run = |threads: usize| -> Vec<Plan> {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| wheelopt::sweep::collect(&tasks, &settings, starts, continuation))
            .into_iter()
            .map(Option::unwrap)
            .collect()
    };
    let one = run(1);
    for other in [run(2), run(4)] {
        assert_eq!(one.len(), other.len());
        for (a, b) in one.iter().zip(&other) {
            assert_eq!(a.status, b.status);
            assert_eq!(a.u, b.u);
            assert_eq!(a.ts, b.ts);
            assert_eq!(a.objective.to_bits(), b.objective.to_bits());
            assert_eq!(
                a.solver.starts.provenance.to_string(),
                b.solver.starts.provenance.to_string()
            );
        }
    }
}

#[test]
fn pure_time_and_pure_energy_plans_do_not_depend_on_the_weight_size() {
    for (energy, time) in [((0.0, 0.0), (5.0, 20.0)), ((5.0, 20.0), (0.0, 0.0))] {
        let plans: Vec<Plan> = [0, 1]
            .iter()
            .map(|&i| {
                let mut req: SolveRequest = serde_json::from_str(PAPER_CASES[0].1).unwrap();
                req.weights.energy = [energy.0, energy.1][i];
                req.weights.time = [time.0, time.1][i];
                let (p, s) = req.to_problem(std::time::Duration::from_secs(60)).unwrap();
                solve(&p, &s, &Strategy::default())
            })
            .collect();
        assert_eq!(plans[0].u, plans[1].u);
        assert_eq!(plans[0].ts, plans[1].ts);
        assert_eq!(plans[0].t_f.to_bits(), plans[1].t_f.to_bits());
        let ratio = plans[1].objective / plans[0].objective;
        assert!((ratio - 4.0).abs() < 1e-12, "objective ratio {ratio}");
    }
}

#[test]
fn example3_sweep_trends_hold_and_continuation_beats_each_neighbour() {
    let req: SweepRequest =
        serde_json::from_str(include_str!("../../examples/example3-sweep.json")).unwrap();
    let (tasks, settings, starts) = validate_sweep(&req, &Config::default()).unwrap();
    let plans: Vec<Plan> =
        wheelopt::sweep::collect(&tasks, &settings, starts, Continuation::Rounds)
            .into_iter()
            .map(Option::unwrap)
            .collect();
    let (na, nb) = (req.energy_weights.len(), req.time_weights.len());
    let at = |a: usize, b: usize| &plans[a * nb + b];
    for a in 0..na {
        for b in 1..nb {
            assert!(
                at(a, b).t_f <= at(a, b - 1).t_f + 1e-6,
                "t_f rises with β at α = {}: {} → {}",
                req.energy_weights[a],
                at(a, b - 1).t_f,
                at(a, b).t_f
            );
        }
    }
    for b in 0..nb {
        for a in 1..na {
            assert!(
                at(a, b).e_optimal <= at(a - 1, b).e_optimal + 1e-6,
                "E rises with α at β = {}: {} → {}",
                req.time_weights[b],
                at(a - 1, b).e_optimal,
                at(a, b).e_optimal
            );
        }
    }
    // Every point is at least as good as a neighbour's plan re-optimised at that point.
    for (i, task) in tasks.iter().enumerate() {
        if task.energy_weight == 0.0 && task.time_weight == 0.0 {
            continue;
        }
        for (j, other) in tasks.iter().enumerate() {
            let d = task.energy_index.abs_diff(other.energy_index)
                + task.time_index.abs_diff(other.time_index);
            if d != 1 {
                continue;
            }
            let again = wheelopt::search::solve_one(
                &task.problem,
                settings.clone(),
                Some(&warm_from(
                    &task.problem,
                    &plans[j],
                    wheelopt::solver::ipm::NEIGHBOUR_MU_INIT,
                )),
            )
            .unwrap();
            if again.status == Status::Optimal {
                assert!(
                    plans[i].objective <= again.objective * (1.0 + 1e-3),
                    "point ({}, {}) at {} but its neighbour ({}, {}) re-optimised gives {}",
                    task.energy_weight,
                    task.time_weight,
                    plans[i].objective,
                    other.energy_weight,
                    other.time_weight,
                    again.objective
                );
            }
        }
    }
}

/// Forward continuation: every point is at least as good as the plan of each neighbour one
/// index lower re-optimised at that point.
#[test]
fn example3_forward_sweep_beats_its_lower_neighbours() {
    let req: SweepRequest =
        serde_json::from_str(include_str!("../../examples/example3-sweep.json")).unwrap();
    let (tasks, settings, starts) = validate_sweep(&req, &Config::default()).unwrap();
    let plans: Vec<Plan> =
        wheelopt::sweep::collect(&tasks, &settings, starts, Continuation::Forward)
            .into_iter()
            .map(Option::unwrap)
            .collect();
    for (i, task) in tasks.iter().enumerate() {
        if task.energy_weight == 0.0 && task.time_weight == 0.0 {
            continue;
        }
        for (j, other) in tasks.iter().enumerate() {
            let lower = (other.energy_index + 1 == task.energy_index
                && other.time_index == task.time_index)
                || (other.energy_index == task.energy_index
                    && other.time_index + 1 == task.time_index);
            // A neighbour without an objective is offered as a cold start, not a warm one.
            if !lower || (other.energy_weight == 0.0 && other.time_weight == 0.0) {
                continue;
            }
            let again = wheelopt::search::solve_one(
                &task.problem,
                settings.clone(),
                Some(&warm_from(
                    &task.problem,
                    &plans[j],
                    wheelopt::sweep::CONTINUATION_MU_INIT,
                )),
            )
            .unwrap();
            if again.status == Status::Optimal {
                assert!(
                    plans[i].objective <= again.objective * (1.0 + 1e-9),
                    "point {i} at {} but its lower neighbour {j} re-optimised gives {}",
                    plans[i].objective,
                    again.objective
                );
            }
        }
    }
}

/// A random scenario (`bench/casadi_unseen.py`'s generator, seed 13, the 7th draw, N = 40) where
/// 2 starts per point left the sweep's pure-time row 5.7% above a standalone solve.
const SCENARIO_SEED13: &str = r#"{"start": {"x": 8.012358430856079, "y": -6.653433878847372, "heading": -0.44519412304921246}, "goal": {"x": 1.90224581303492, "y": 6.140177628892005, "heading": 1.226211007479355}, "robot": {"wheel_radius": 0.2882210756705808, "half_width": 1.177457859878576, "mass_offset": 0.36683884578327763, "body_mass": 31.126294805854858, "wheel_mass": 0.5958284767438706, "body_inertia": 12.016606197132814, "wheel_inertia": 0.004401564255232296, "motor_inertia": 0.004393590782686117}, "steps": 40}"#;

#[test]
fn sweep_pure_time_and_pure_energy_points_are_no_worse_than_a_standalone_solve() {
    let problem: serde_json::Value = serde_json::from_str(SCENARIO_SEED13).unwrap();
    let weights = [0.0, 5.0, 10.0, 15.0, 20.0];
    let req: SweepRequest = serde_json::from_value(serde_json::json!({
        "problem": problem,
        "energy_weights": weights,
        "time_weights": weights,
    }))
    .unwrap();
    let (tasks, settings, starts) = validate_sweep(&req, &Config::default()).unwrap();
    let plans = wheelopt::sweep::collect(&tasks, &settings, starts, Continuation::Rounds);
    let mut checked = 0;
    for (task, plan) in tasks.iter().zip(&plans) {
        // Pure-time and pure-energy points only.
        if !task.problem.has_objective() || task.problem.weighs_time_and_energy() {
            continue;
        }
        let plan = plan.as_ref().unwrap();
        let alone = solve(&task.problem, &Settings::default(), &Strategy::default());
        assert_eq!(plan.status, Status::Optimal);
        assert!(
            plan.objective <= alone.objective * (1.0 + 1e-9),
            "sweep point ({}, {}): {} against {} solved alone",
            task.energy_weight,
            task.time_weight,
            plan.objective,
            alone.objective
        );
        checked += 1;
    }
    assert_eq!(checked, 8);
}

#[test]
fn without_an_objective_the_first_converged_start_ends_the_multistart() {
    let (mut problem, settings) = job(PAPER_CASES[0].1);
    let mut spec = problem.spec().clone();
    spec.energy_weight = 0.0;
    spec.time_weight = 0.0;
    problem = Problem::new(spec).unwrap();
    let one = solve(&problem, &settings, &Strategy::starts(1));
    let many = solve(&problem, &settings, &Strategy::default());
    assert_eq!(many.status, Status::Feasible);
    assert_eq!(many.solver.starts.ran, 1);
    assert_eq!(many.solver.starts.converged, 1);
    assert_eq!(many.u, one.u);
    assert_eq!(many.ts, one.ts);
}
