use wheelopt::problem::*;
use wheelopt::solver::Settings;
fn main() {
    let a: Vec<f64> = std::env::args().skip(1).map(|s| s.parse().unwrap()).collect();
    let spec = ProblemSpec {
        start: Pose { x: a[0], y: a[1], heading: a[2] },
        goal: Pose { x: a[3], y: a[4], heading: a[5] },
        energy_weight: a[6],
        time_weight: a[7],
        ..Default::default()
    };
    let p = Problem::new(spec).unwrap();
    let plan = wheelopt::plan::solve(&p, Settings::default(), None).unwrap();
    println!("{:?} tf={:.4} E={:.4} z={:.4} it={} t={:?} viol={:e} kkt={:e}", plan.status, plan.t_f, plan.e_optimal, plan.objective, plan.solver.iterations, plan.solver.solve_time, plan.solver.constraint_violation, plan.solver.kkt_residual);
}
