//! POST /sweep: a weight grid over one or more scenarios, answered as one JSON document or as
//! NDJSON lines, and the validation shared with `wheelopt sweep` and /sweep/plot.
mod types;

pub use types::*;

use super::error::FieldProblem;
use super::error::{ApiError, WorkErrors};
use super::extract::ApiJson;
use super::solve::{SolveResponse, Status, ValidationError};
use super::state::{AppState, CancelOnDrop, join_error, record, take_slot};
use crate::config::Config;
use crate::plan::Plan;
use crate::solver::Settings;
use crate::sweep::SweepTask;
use axum::Json;
use axum::body::Body;
use axum::extract::State;
use axum::http::{HeaderMap, HeaderValue, header};
use axum::response::{IntoResponse, Response};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Instant;
use tokio::sync::mpsc;

/// Checks a sweep request against the limits and builds one task per point, in
/// (scenario, energy weight, time weight) order, with the settings and multi-start count of every
/// point (0 = the default). The settings carry the sweep's deadline, `max_sweep_time_ms` from now.
pub fn validate_sweep(
    req: &SweepRequest,
    config: &Config,
) -> Result<(Vec<SweepTask>, Settings, usize), ValidationError> {
    let mut errors = Vec::new();
    let mut fail = |field: String, message: String| errors.push(FieldProblem { field, message });
    for (name, grid) in [
        ("energy_weights", &req.energy_weights),
        ("time_weights", &req.time_weights),
    ] {
        if grid.is_empty() {
            fail(name.into(), "must hold at least one weight".into());
        }
        for (i, w) in grid.iter().enumerate() {
            if !(w.is_finite() && (0.0..=crate::problem::MAX_MAGNITUDE).contains(w)) {
                fail(
                    format!("{name}[{i}]"),
                    "must be a finite number between 0 and 1e6".into(),
                );
            }
        }
    }
    let scenarios: Vec<_> = match &req.scenarios {
        Some(s) => s.iter().map(|s| (s.start, s.goal)).collect(),
        None => vec![(req.problem.start, req.problem.goal)],
    };
    if scenarios.is_empty() {
        fail(
            "scenarios".into(),
            "must hold at least one scenario (or be left out)".into(),
        );
    }
    if scenarios.len() > config.max_scenarios {
        fail(
            "scenarios".into(),
            format!("at most {} scenarios per sweep", config.max_scenarios),
        );
    }
    let points = scenarios.len() * req.energy_weights.len() * req.time_weights.len();
    if points > config.max_sweep_points {
        fail(
            "energy_weights".into(),
            format!(
                "the sweep has {points} points (scenarios × energy weights × time weights); at most {}",
                config.max_sweep_points
            ),
        );
    }
    if req.problem.solver.initial_guess.is_some() {
        fail(
            "problem.solver.initial_guess".into(),
            "is not supported in sweeps: each point starts from the multi-start family and then \
             from its grid neighbours' plans"
                .into(),
        );
    }
    // The base problem must be valid in itself.
    let base = req
        .problem
        .to_problem(config.time_limit_ceiling())
        .map_err(|e| e.prefixed("problem"));
    let settings = match base {
        Ok((_, s)) => Some(s),
        Err(e) => {
            errors.extend(e.0);
            None
        }
    };
    if !errors.is_empty() {
        return Err(ValidationError(errors));
    }
    let mut tasks = Vec::with_capacity(points);
    let mut errors = Vec::new();
    for (si, (start, goal)) in scenarios.iter().enumerate() {
        for (ai, &a) in req.energy_weights.iter().enumerate() {
            for (bi, &b) in req.time_weights.iter().enumerate() {
                let mut p = req.problem.clone();
                p.start = *start;
                p.goal = *goal;
                p.weights.energy = a;
                p.weights.time = b;
                match p.to_problem(config.time_limit_ceiling()) {
                    Ok((problem, _)) => tasks.push(SweepTask {
                        scenario: si,
                        energy_index: ai,
                        time_index: bi,
                        energy_weight: a,
                        time_weight: b,
                        problem,
                    }),
                    Err(e) => {
                        if errors.is_empty() {
                            let prefix = if req.scenarios.is_some() {
                                format!("scenarios[{si}]")
                            } else {
                                "problem".into()
                            };
                            errors.extend(e.prefixed(&prefix).0);
                        }
                    }
                }
            }
        }
    }
    if !errors.is_empty() {
        return Err(ValidationError(errors));
    }
    let starts = req.problem.solver.starts.map_or(0, |n| n as usize);
    let mut settings = settings.unwrap_or_default();
    settings.deadline = Some(Instant::now() + config.sweep_budget());
    Ok((tasks, settings, starts))
}

/// The response point of one task.
pub fn point_of(task: &SweepTask, plan: &Plan, include_solution: bool) -> SweepPoint {
    let solution = SolveResponse::from(plan);
    SweepPoint {
        scenario: task.scenario as u64,
        energy_weight: task.energy_weight,
        time_weight: task.time_weight,
        status: solution.status,
        reason: solution.reason,
        t_f: solution.t_f,
        e_optimal: solution.e_optimal,
        objective: solution.objective,
        solve_time_ms: solution.solver.solve_time_ms,
        solution: include_solution.then_some(solution),
    }
}

/// Counts by status and wall time; skipped points (after a stop) count as time_limit.
pub fn summarize(tasks: &[SweepTask], plans: &[Option<Plan>], started: Instant) -> SweepSummary {
    let mut statuses = StatusCounts::default();
    for p in plans {
        statuses.add(p.as_ref().map_or(Status::TimeLimit, |p| p.status.into()));
    }
    SweepSummary {
        points: tasks.len() as u64,
        statuses,
        wall_time_ms: started.elapsed().as_secs_f64() * 1e3,
    }
}

fn wants_ndjson(headers: &HeaderMap) -> bool {
    headers
        .get(header::ACCEPT)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|v| {
            v.split(',')
                .any(|p| p.trim().starts_with("application/x-ndjson"))
        })
}

/// Solve a grid of weights over one or more scenarios.
#[utoipa::path(
    post, path = "/sweep", tag = "planning",
    request_body(content = SweepRequest, content_type = "application/json"),
    responses(
        (status = 200, description = "All points in (scenario, energy weight, time weight) order and a summary; with `Accept: application/x-ndjson`, one SweepPoint per line as they finish, then a SweepSummaryLine",
            content((SweepResponse = "application/json"), (SweepPoint = "application/x-ndjson"))),
        WorkErrors,
    )
)]
pub async fn sweep(
    State(state): State<AppState>,
    headers: HeaderMap,
    ApiJson(req): ApiJson<SweepRequest>,
) -> Result<Response, ApiError> {
    let (tasks, mut settings, starts) = validate_sweep(&req, &state.config)?;
    let slot = take_slot(&state)?;
    let flag = Arc::new(AtomicBool::new(false));
    settings.cancel = vec![flag.clone(), state.abort.clone()];
    let include = req.include_solutions;
    let metrics = state.metrics.clone();
    let started = Instant::now();

    if wants_ndjson(&headers) {
        let (tx, rx) = mpsc::channel::<String>(64);
        let guard = CancelOnDrop {
            flag: flag.clone(),
            metrics: metrics.clone(),
            armed: true,
        };
        tokio::task::spawn_blocking(move || {
            let _slot = slot;
            let plans = crate::sweep::run(&tasks, &settings, starts, |_, task, plan| {
                record(&metrics, plan);
                let line =
                    serde_json::to_string(&point_of(task, plan, include)).unwrap_or_default();
                tx.blocking_send(line + "\n").is_ok()
            });
            let summary = summarize(&tasks, &plans, started);
            let _ = tx.blocking_send(
                serde_json::to_string(&SweepSummaryLine { summary }).unwrap_or_default() + "\n",
            );
        });
        // The guard travels with the body: dropping the stream (client gone) cancels the sweep.
        let stream = futures_util::stream::unfold(
            (rx, guard),
            |(mut rx, mut guard): (mpsc::Receiver<String>, CancelOnDrop)| async move {
                match rx.recv().await {
                    Some(line) => Some((Ok::<_, std::convert::Infallible>(line), (rx, guard))),
                    None => {
                        guard.disarm();
                        None
                    }
                }
            },
        );
        let mut resp = Response::new(Body::from_stream(stream));
        resp.headers_mut().insert(
            header::CONTENT_TYPE,
            HeaderValue::from_static("application/x-ndjson"),
        );
        resp.headers_mut()
            .insert(header::CACHE_CONTROL, HeaderValue::from_static("no-cache"));
        resp.headers_mut()
            .insert("x-accel-buffering", HeaderValue::from_static("no"));
        return Ok(resp);
    }

    let mut guard = CancelOnDrop {
        flag,
        metrics: metrics.clone(),
        armed: true,
    };
    let result = tokio::task::spawn_blocking(move || {
        let _slot = slot;
        let plans = crate::sweep::run(&tasks, &settings, starts, |_, _, plan| {
            record(&metrics, plan);
            true
        });
        let points: Vec<SweepPoint> = tasks
            .iter()
            .zip(&plans)
            .filter_map(|(t, p)| p.as_ref().map(|p| point_of(t, p, include)))
            .collect();
        let summary: SweepSummary = summarize(&tasks, &plans, started);
        SweepResponse { points, summary }
    })
    .await;
    guard.armed = false;
    let body = result.map_err(join_error)?;
    Ok(Json(body).into_response())
}
