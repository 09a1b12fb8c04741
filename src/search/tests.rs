//! The multi-start's own tests: prewarmed pools and the pace rules of its deadline.
use super::*;
use crate::problem::ProblemSpec;
use budget::time_for_an_iteration;
use std::sync::atomic::Ordering as AtomicOrdering;

#[test]
fn prewarming_leaves_a_workspace_of_that_horizon_in_every_thread_of_the_pool() {
    use crate::solver::ipm::pooled_bytes;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let kept = || pool.broadcast(|_| pooled_bytes());
    assert_eq!(kept(), [0, 0]);
    pool.install(|| prewarm(0));
    assert_eq!(kept(), [0, 0]);
    // Past the largest horizon: that of the largest, with its two obstacles, about 22 MB.
    pool.install(|| prewarm(usize::MAX));
    for bytes in kept() {
        assert!((16 << 20..24 << 20).contains(&bytes), "{bytes}");
    }
    // A smaller solve on such a thread takes the kept workspace and gives it back, its
    // buffers still that large, the stages past its horizon kept for a longer solve.
    let problem = Problem::new(ProblemSpec::default()).unwrap();
    let p = pool.install(|| crate::search::solve_one(&problem, Settings::default(), None).unwrap());
    assert_eq!(p.status, Status::Optimal);
    for bytes in kept() {
        assert!((16 << 20..24 << 20).contains(&bytes), "{bytes}");
    }
}

#[test]
fn a_second_leg_needs_time_for_an_iteration_at_the_first_legs_pace() {
    let problem = Problem::new(ProblemSpec::default()).unwrap();
    let mut first = plan::of_default_guess(&problem, Status::TimeLimit);
    first.solver.iterations = 9;
    let t0 = Instant::now();
    std::thread::sleep(Duration::from_millis(20));
    // At least 2 ms per iteration so far.
    let within = |limit: Duration| Settings {
        time_limit: limit,
        ..Settings::default()
    };
    assert!(!time_for_an_iteration(
        &within(Duration::from_millis(1)),
        t0,
        &first
    ));
    assert!(time_for_an_iteration(
        &within(Duration::from_secs(3600)),
        t0,
        &first
    ));
    // A deadline already passed leaves no time, whatever the limit.
    let passed = Settings {
        deadline: Some(Instant::now()),
        ..within(Duration::from_secs(3600))
    };
    assert!(!time_for_an_iteration(&passed, t0, &first));
}

#[test]
fn no_solve_begins_with_less_time_left_than_an_iteration_at_the_pace_so_far() {
    let within = |limit: Duration| Settings {
        time_limit: limit,
        ..Settings::default()
    };
    let pace = Pace::new();
    let started = Instant::now();
    assert!(
        pace.remaining(&within(Duration::from_millis(1)), started)
            .is_some(),
        "with nothing measured, any time left will do"
    );
    // A plan of 9 iterations that took at least 20 ms: at least 2 ms per iteration.
    let problem = Problem::new(ProblemSpec::default()).unwrap();
    let mut p = plan::of_default_guess(&problem, Status::TimeLimit);
    p.solver.iterations = 9;
    let t0 = Instant::now();
    std::thread::sleep(Duration::from_millis(20));
    pace.record(t0, &p);
    assert!(pace.0.load(AtomicOrdering::Relaxed) >= 2_000_000);
    let started = Instant::now();
    assert!(
        pace.remaining(&within(Duration::from_millis(1)), started)
            .is_none()
    );
    let s = pace.remaining(&within(Duration::from_secs(3600)), started);
    assert!(s.is_some_and(|s| s.time_limit > Duration::from_secs(3599)));
    // A faster solve lowers the pace; a slower one leaves it.
    let before = pace.0.load(AtomicOrdering::Relaxed);
    pace.record(Instant::now(), &p);
    let fast = pace.0.load(AtomicOrdering::Relaxed);
    assert!(fast < before);
    let t0 = Instant::now();
    std::thread::sleep(Duration::from_millis(5));
    pace.record(t0, &p);
    assert_eq!(pace.0.load(AtomicOrdering::Relaxed), fast);
}

#[test]
fn a_quick_failure_is_answered_as_it_is_without_the_closest_approach() {
    // 1 km in 40 steps: every start fails, and the closest approach shows the goal out of reach.
    let spec = ProblemSpec {
        goal: crate::problem::Pose {
            x: 1000.0,
            y: 0.0,
            heading: 0.0,
        },
        start: crate::problem::Pose {
            x: 0.0,
            y: 0.0,
            heading: 0.0,
        },
        ..ProblemSpec::default()
    };
    let problem = Problem::new(spec).unwrap();
    let settings = Settings::default();
    let diagnosed = solve(&problem, &settings, &Strategy::default()).unwrap();
    assert_eq!(diagnosed.status, Status::Infeasible);
    assert_eq!(diagnosed.reason, Some(Reason::OutOfReach));
    let quick = Strategy {
        quick_failure: true,
        ..Strategy::default()
    };
    let answered = solve(&problem, &settings, &quick).unwrap();
    assert_eq!(answered.status, Status::NumericalError);
    assert!(answered.reach.is_some());
    // The same starts, without the approach's solves.
    assert_eq!(answered.solver.starts.ran, diagnosed.solver.starts.ran);
    assert!(
        answered.solver.starts.total_iterations < diagnosed.solver.starts.total_iterations,
        "{} against {}",
        answered.solver.starts.total_iterations,
        diagnosed.solver.starts.total_iterations
    );
}
