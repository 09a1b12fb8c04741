//! Figures at the edge: from requests and saved responses to the SVG of [`crate::plot`].
use super::dto::{
    PlotInput, SolveJob, SolvePlotRequest, SweepResponse, ValidationError, check_initial_guess,
};
use crate::plan::{self, Plan};
use crate::plot::{self, Figure, PlotError, SweepDatum};
use crate::problem::Problem;
use crate::solver::Status;
use crate::sweep::SweepTask;
use std::time::Duration;

/// What a solve-plot request asks for: a plan to draw as given, or a solve first.
#[derive(Debug, Clone)]
pub enum PlotJob {
    /// Draw this plan (re-simulated from the given controls) of this problem.
    Draw(Box<Problem>, Box<Plan>),
    /// Solve, then draw.
    Solve(Box<SolveJob>),
}

/// Validates a solve-plot request like a solve request; a given plan must have `steps` rows.
pub fn solve_plot_job(
    req: &SolvePlotRequest,
    time_limit_ceiling: Duration,
) -> Result<PlotJob, ValidationError> {
    match req {
        SolvePlotRequest::Request(r) => r
            .to_job(time_limit_ceiling)
            .map(|j| PlotJob::Solve(Box::new(j))),
        SolvePlotRequest::WithPlan(w) => {
            let mut errors = Vec::new();
            let steps = usize::try_from(w.request.steps).unwrap_or(usize::MAX);
            check_initial_guess(&w.plan, steps, "plan", &mut errors);
            let job = w
                .request
                .to_job(time_limit_ceiling)
                .map_err(|e| e.prefixed("request"));
            match job {
                Ok(j) if errors.is_empty() => {
                    let mut p =
                        plan::from_controls(&j.problem, &w.plan.u, &w.plan.ts, Status::Feasible);
                    if p.solver.constraint_violation > j.settings.tolerance.max(1e-6) {
                        p.status = Status::Infeasible;
                    }
                    Ok(PlotJob::Draw(Box::new(j.problem), Box::new(p)))
                }
                Ok(_) => Err(ValidationError(errors)),
                Err(e) => {
                    let mut all = e.0;
                    all.extend(errors);
                    Err(ValidationError(all))
                }
            }
        }
    }
}

/// The figure of a plan.
pub fn plan_svg(problem: &Problem, plan: &Plan) -> Result<Figure, PlotError> {
    plot::plan_figure(problem, plan)
}

/// The trade-off figure of the first scenario of a sweep that has been run.
pub fn sweep_svg(tasks: &[SweepTask], plans: &[Option<Plan>]) -> Result<Figure, PlotError> {
    let scenarios = tasks.iter().map(|t| t.scenario).max().map_or(0, |m| m + 1);
    let data: Vec<SweepDatum> = tasks
        .iter()
        .zip(plans)
        .filter(|(t, _)| t.scenario == 0)
        .filter_map(|(t, p)| {
            p.as_ref().map(|p| SweepDatum {
                energy_weight: t.energy_weight,
                time_weight: t.time_weight,
                t_f: p.t_f,
                e_optimal: p.e_optimal,
            })
        })
        .collect();
    plot::sweep_figure(&data, &title(scenarios))
}

/// The trade-off figure of the first scenario of a saved sweep response.
pub fn sweep_response_svg(resp: &SweepResponse) -> Result<Figure, PlotError> {
    let scenarios = resp
        .points
        .iter()
        .map(|p| p.scenario)
        .max()
        .map_or(0, |m| m + 1);
    let data: Vec<SweepDatum> = resp
        .points
        .iter()
        .filter(|p| p.scenario == 0)
        .map(|p| SweepDatum {
            energy_weight: p.energy_weight,
            time_weight: p.time_weight,
            t_f: p.t_f,
            e_optimal: p.e_optimal,
        })
        .collect();
    plot::sweep_figure(&data, &title(scenarios as usize))
}

fn title(scenarios: usize) -> String {
    if scenarios > 1 {
        format!("Weight sweep, scenario 0 of {scenarios}")
    } else {
        "Weight sweep".into()
    }
}

/// What `wheelopt plot` reads.
pub fn parse_input(text: &str) -> Result<PlotInput, String> {
    let de = &mut serde_json::Deserializer::from_str(text);
    serde_path_to_error::deserialize(de).map_err(|e| {
        let path = e.path().to_string();
        let inner = e.into_inner();
        if path == "." || path.is_empty() {
            inner.to_string()
        } else {
            format!("{path}: {inner}")
        }
    })
}
