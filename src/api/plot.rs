//! The figures: POST /solve/plot, /sweep/plot and /fleet/plot, and the inputs `wheelopt plot`
//! accepts.
use super::error::{ApiError, WorkErrors};
use super::extract::ApiJson;
use super::fleet::{FleetJob, FleetRequest, validate_fleet};
use super::solve::{InitialGuess, SolveJob, SolveRequest, ValidationError, check_initial_guess};
use super::state::{AppState, on_blocking_pool, record};
use super::sweep::{SweepRequest, SweepResponse, validate_sweep};
use crate::plan::{self, Plan};
use crate::plot::{self, Figure, PlotError, SweepDatum};
use crate::problem::Problem;
use crate::solver::Status;
use crate::sweep::{Continuation, SweepTask};
use axum::body::Body;
use axum::extract::State;
use axum::http::{HeaderValue, header};
use axum::response::Response;
use serde::{Deserialize, Serialize};
use std::time::Duration;
use utoipa::ToSchema;

/// A problem and an existing plan of it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct SolvePlotWithPlan {
    /// The problem.
    #[serde(deserialize_with = "crate::api::object::object")]
    pub request: SolveRequest,
    /// The plan to draw: its `u` and `ts` are re-simulated (a whole SolveResponse may be passed).
    #[serde(deserialize_with = "crate::api::object::object")]
    pub plan: InitialGuess,
}

/// POST /solve/plot: a SolveRequest to solve and draw, or `{request, plan}` to draw a plan.
#[derive(Debug, Clone, PartialEq, Serialize, ToSchema)]
#[serde(untagged)]
pub enum SolvePlotRequest {
    /// A request and an existing plan of it.
    WithPlan(SolvePlotWithPlan),
    /// A request to solve and draw.
    Request(SolveRequest),
}

/// Which shape a JSON document has, by its keys, with serde's field path in errors.
fn by_keys<'de, D, T>(v: serde_json::Value) -> Result<T, D::Error>
where
    D: serde::Deserializer<'de>,
    T: serde::de::DeserializeOwned,
{
    serde_path_to_error::deserialize(v)
        .map(|o: super::object::Obj<T>| o.0)
        .map_err(|e| {
            let path = e.path().to_string();
            let inner = e.into_inner();
            serde::de::Error::custom(if path == "." {
                inner.to_string()
            } else {
                format!("{path}: {inner}")
            })
        })
}

impl<'de> Deserialize<'de> for SolvePlotRequest {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let v = serde_json::Value::deserialize(d)?;
        if v.get("request").is_some() || v.get("plan").is_some() {
            by_keys::<D, _>(v).map(Self::WithPlan)
        } else {
            by_keys::<D, _>(v).map(Self::Request)
        }
    }
}

/// A saved plan or sweep for `wheelopt plot`: a SolveRequest, `{request, plan}`, a SweepRequest,
/// a SweepResponse or a FleetRequest, told apart by their keys.
#[derive(Debug, Clone, PartialEq)]
pub enum PlotInput {
    /// A fleet to plan.
    Fleet(FleetRequest),
    /// A sweep's response (its points carry the weights and results).
    SweepResponse(SweepResponse),
    /// A sweep to run.
    SweepRequest(SweepRequest),
    /// A solve request, with or without a plan.
    Solve(SolvePlotRequest),
}

impl<'de> Deserialize<'de> for PlotInput {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let v = serde_json::Value::deserialize(d)?;
        if v.get("robots").is_some() {
            by_keys::<D, _>(v).map(Self::Fleet)
        } else if v.get("points").is_some() && v.get("summary").is_some() {
            by_keys::<D, _>(v).map(Self::SweepResponse)
        } else if v.get("energy_weights").is_some() || v.get("time_weights").is_some() {
            by_keys::<D, _>(v).map(Self::SweepRequest)
        } else {
            SolvePlotRequest::deserialize(v)
                .map(Self::Solve)
                .map_err(serde::de::Error::custom)
        }
    }
}

/// What a solve-plot request asks for: a plan to draw as given, or a solve first.
#[derive(Debug, Clone)]
pub enum PlotJob {
    /// Draw this plan (re-simulated from the given controls) of this problem, with its
    /// reference at this period when the request asks for one.
    Draw(Box<Problem>, Box<Plan>, Option<f64>),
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
                    Ok(PlotJob::Draw(
                        Box::new(j.problem),
                        Box::new(p),
                        j.reference_period,
                    ))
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

/// The figure of a plan, with its reference at `reference_period` marked when given.
pub fn plan_svg(
    problem: &Problem,
    plan: &Plan,
    reference_period: Option<f64>,
) -> Result<Figure, PlotError> {
    let reference = reference_period
        .map(|p| crate::reference::reference(problem, plan, p))
        .unwrap_or_default();
    plot::plan_figure(problem, plan, &reference)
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
        .filter_map(|p| {
            // A point the sweep did not reach has no figures to draw.
            Some(SweepDatum {
                energy_weight: p.energy_weight,
                time_weight: p.time_weight,
                t_f: p.t_f?,
                e_optimal: p.e_optimal?,
            })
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

fn svg_response(svg: String) -> Response {
    let mut resp = Response::new(Body::from(svg));
    resp.headers_mut().insert(
        header::CONTENT_TYPE,
        HeaderValue::from_static("image/svg+xml"),
    );
    resp
}

/// Draw a plan as SVG: the top view with heading and footprint, the torques and the sampling
/// periods. The body is a SolveRequest (solved first, exactly as by /solve) or
/// `{"request", "plan"}` with an existing plan of that request (a SolveResponse will do).
#[utoipa::path(
    post, path = "/solve/plot", tag = "planning",
    request_body(content = SolvePlotRequest, content_type = "application/json"),
    responses(
        (status = 200, description = "The figure, 800 px wide", body = String, content_type = "image/svg+xml"),
        WorkErrors,
    )
)]
pub async fn solve_plot(
    State(state): State<AppState>,
    ApiJson(req): ApiJson<SolvePlotRequest>,
) -> Result<Response, ApiError> {
    let job = solve_plot_job(&req, state.config.time_limit_ceiling())?;
    let metrics = state.metrics.clone();
    let shutdown = state.clone();
    let figure = on_blocking_pool(&state, move |cancel| match job {
        PlotJob::Draw(problem, plan, period) => {
            plan_svg(&problem, &plan, period).map_err(|e| ApiError::Internal(e.to_string()))
        }
        PlotJob::Solve(job) => {
            let mut settings = job.settings;
            settings.cancel = cancel;
            // The figure is drawn within the same time limit: its share is kept from the solve.
            let steps = u32::try_from(job.problem.spec().steps).unwrap_or(u32::MAX);
            let figure = crate::plot::FIGURE_TIME_PER_STEP.saturating_mul(steps);
            settings.time_limit = settings
                .time_limit
                .saturating_sub(figure)
                .max(std::time::Duration::from_micros(1));
            let plan = crate::search::solve(&job.problem, &settings, &job.strategy)
                .map_err(|e| ApiError::Internal(e.to_string()))?;
            record(&metrics, &plan);
            super::solve::cut_by_shutdown(&shutdown, &plan)?;
            plan_svg(&job.problem, &plan, job.reference_period)
                .map_err(|e| ApiError::Internal(e.to_string()))
        }
    })
    .await??;
    Ok(svg_response(figure.svg))
}

/// Run a sweep and draw its trade-off figures as SVG (Figs. 8-10 of the paper: t_f against β per
/// α, E_optimal against α per β, normalised time and energy over the grid) for its first
/// scenario. Same body, validation and limits as /sweep.
#[utoipa::path(
    post, path = "/sweep/plot", tag = "planning",
    request_body(content = SweepRequest, content_type = "application/json"),
    responses(
        (status = 200, description = "The figure, 800 px wide", body = String, content_type = "image/svg+xml"),
        WorkErrors,
    )
)]
pub async fn sweep_plot(
    State(state): State<AppState>,
    ApiJson(req): ApiJson<SweepRequest>,
) -> Result<Response, ApiError> {
    let (tasks, mut settings, starts) = validate_sweep(&req, &state.config)?;
    let metrics = state.metrics.clone();
    let figure = on_blocking_pool(&state, move |cancel| {
        settings.cancel = cancel;
        let mut plans = vec![None; tasks.len()];
        let continuation = req
            .continuation
            .map_or(Continuation::Rounds, Continuation::from);
        crate::sweep::run(&tasks, &settings, starts, continuation, |i, _, plan| {
            if let Some(p) = &plan {
                record(&metrics, p);
            }
            plans[i] = plan;
            true
        });
        sweep_svg(&tasks, &plans).map_err(|e| ApiError::Internal(e.to_string()))
    })
    .await??;
    Ok(svg_response(figure.svg))
}

/// The figure of a planned fleet.
pub fn fleet_svg(job: &FleetJob, fleet: &crate::fleet::FleetPlan) -> Result<Figure, ApiError> {
    let problems = job
        .members
        .iter()
        .map(|m| Problem::new(m.spec.clone()))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| ApiError::Internal(e.to_string()))?;
    plot::fleet_figure(&problems, &fleet.plans, &job.ids, job.separation)
        .map_err(|e| ApiError::Internal(e.to_string()))
}

/// Plan a fleet and draw it as SVG: every robot's path in one top view, with its start, its goal
/// and its position at common time marks. Same body, validation and limits as /fleet.
#[utoipa::path(
    post, path = "/fleet/plot", tag = "planning",
    request_body(content = FleetRequest, content_type = "application/json"),
    responses(
        (status = 200, description = "The figure, 800 px wide", body = String, content_type = "image/svg+xml"),
        WorkErrors,
    )
)]
pub async fn fleet_plot(
    State(state): State<AppState>,
    ApiJson(req): ApiJson<FleetRequest>,
) -> Result<Response, ApiError> {
    let mut job = validate_fleet(&req, &state.config)?;
    let metrics = state.metrics.clone();
    let figure = on_blocking_pool(&state, move |cancel| {
        job.settings.cancel = cancel;
        let (fleet, _) = job.run(Some(&metrics), |_| {});
        fleet_svg(&job, &fleet)
    })
    .await??;
    Ok(svg_response(figure.svg))
}
