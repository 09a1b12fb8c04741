//! POST /sweep: a weight grid over one or more scenarios, answered as one JSON document or as
//! NDJSON lines, and the validation shared with `wheelopt sweep` and /sweep/plot.
mod types;

pub use types::*;

use super::error::FieldProblem;
use super::error::{ApiError, WorkErrors};
use super::extract::ApiJson;
use super::metrics::Metrics;
use super::solve::{SolveResponse, Status, ValidationError};
use super::state::{AppState, CancelOnDrop, record, streamed, take_slot};
use super::status::Reason;
use crate::config::Config;
use crate::plan::Plan;
use crate::solver::Settings;
use crate::sweep::{Continuation, SweepTask};
use axum::extract::State;
use axum::http::{HeaderMap, header};
use axum::response::Response;
use std::collections::BTreeMap;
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
    if req.problem.output.sample_period.is_some() {
        fail(
            "problem.output.sample_period".into(),
            "a sweep answers no references: ask /solve for the points that need one".into(),
        );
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
    check_size(req, points, config, &mut fail);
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

/// The sweep's size against the limits: its points, and its points times N.
fn check_size(
    req: &SweepRequest,
    points: usize,
    config: &Config,
    fail: &mut impl FnMut(String, String),
) {
    if points > config.max_sweep_points {
        fail(
            "energy_weights".into(),
            format!(
                "the sweep has {points} points (scenarios × energy weights × time weights); at most {}",
                config.max_sweep_points
            ),
        );
    }
    let steps = points.saturating_mul(usize::try_from(req.problem.steps).unwrap_or(usize::MAX));
    if steps > config.max_sweep_steps {
        fail(
            "energy_weights".into(),
            format!(
                "the sweep has {points} points of {} steps, {steps} steps in all; at most {} \
                 (fewer weights or scenarios, or a smaller problem.steps)",
                req.problem.steps, config.max_sweep_steps
            ),
        );
    }
}

/// The response point of one task: its plan's figures, or, for a point the sweep's budget did not
/// reach (`None`), `time_limit` without a plan.
pub fn point_of(task: &SweepTask, plan: Option<&Plan>, include_solution: bool) -> SweepPoint {
    let Some(plan) = plan else {
        return unsolved(task, Status::TimeLimit);
    };
    let solution = SolveResponse::from(plan);
    SweepPoint {
        scenario: task.scenario as u64,
        energy_weight: task.energy_weight,
        time_weight: task.time_weight,
        status: solution.status,
        reason: solution.reason,
        t_f: Some(solution.t_f),
        e_optimal: Some(solution.e_optimal),
        objective: Some(solution.objective),
        solve_time_ms: solution.solver.solve_time_ms,
        solution: include_solution.then_some(solution),
    }
}

/// The point of a task without a plan: `time_limit` (the budget did not reach it) or `cancelled`
/// (shutdown came first).
fn unsolved(task: &SweepTask, status: Status) -> SweepPoint {
    SweepPoint {
        scenario: task.scenario as u64,
        energy_weight: task.energy_weight,
        time_weight: task.time_weight,
        status,
        reason: (status == Status::TimeLimit).then_some(Reason::TimeLimit),
        t_f: None,
        e_optimal: None,
        objective: None,
        solve_time_ms: 0.0,
        solution: None,
    }
}

/// How [`answer`] runs a sweep and hands out its points.
#[derive(Debug, Clone, Copy)]
pub struct Answering {
    /// The continuation between grid neighbours.
    pub continuation: Continuation,
    /// Points in (scenario, energy weight, time weight) order.
    pub ordered: bool,
    /// Each point with its full solution.
    pub include_solutions: bool,
}

/// Runs a sweep and hands `emit` every point as its plan is known: in (scenario, energy weight,
/// time weight) order when `ordered` (the points of a forward wave wait for those before them),
/// otherwise in the order [`crate::sweep::run`] gives them. `emit` returns `false` to stop (the
/// client went away). Points shutdown left unsolved are answered `cancelled`, and the summary
/// says the sweep is not complete. Returns the summary.
pub fn answer(
    tasks: &[SweepTask],
    settings: &Settings,
    starts: usize,
    how: Answering,
    metrics: Option<&Metrics>,
    mut emit: impl FnMut(&SweepPoint) -> bool,
) -> Option<SweepSummary> {
    let Answering {
        continuation,
        ordered,
        include_solutions,
    } = how;
    let started = Instant::now();
    let mut statuses = StatusCounts::default();
    let given = std::cell::RefCell::new(vec![false; tasks.len()]);
    let mut pending = BTreeMap::new();
    let mut next = 0;
    let mut give = |i: usize, point: SweepPoint| -> bool {
        statuses.add(point.status);
        given.borrow_mut()[i] = true;
        if !ordered {
            return emit(&point);
        }
        pending.insert(i, point);
        while let Some(p) = pending.remove(&next) {
            if !emit(&p) {
                return false;
            }
            next += 1;
        }
        true
    };
    let mut gone = false;
    crate::sweep::run(tasks, settings, starts, continuation, |i, task, plan| {
        if let (Some(m), Some(p)) = (metrics, &plan) {
            record(m, p);
        }
        gone = !give(i, point_of(task, plan.as_ref(), include_solutions));
        !gone
    });
    if gone {
        return None;
    }
    // Still answering but cancelled: the server is shutting down (a client that went away has
    // nobody to answer). The points not done are `cancelled`.
    let cut = settings.cancelled();
    let left = if cut {
        Status::Cancelled
    } else {
        Status::TimeLimit
    };
    for (i, task) in tasks.iter().enumerate() {
        if given.borrow()[i] {
            continue;
        }
        if !give(i, unsolved(task, left)) {
            return None;
        }
    }
    Some(SweepSummary {
        points: tasks.len() as u64,
        complete: !cut,
        statuses,
        wall_time_ms: started.elapsed().as_secs_f64() * 1e3,
    })
}

/// Whether the client asks for NDJSON (`Accept: application/x-ndjson`).
pub(crate) fn wants_ndjson(headers: &HeaderMap) -> bool {
    headers
        .get(header::ACCEPT)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|v| {
            v.split(',')
                .any(|p| p.trim().starts_with("application/x-ndjson"))
        })
}

/// JSON gathered before it is handed to the connection.
const CHUNK_BYTES: usize = 64 << 10;

/// Chunks queued between a sweep and its connection: with the chunk being written, what a
/// client that stops reading can hold (about three points' JSON, or 192 KiB of small ones).
const QUEUED_CHUNKS: usize = 2;

/// Writes a sweep's answer as it goes: as one JSON document (points in chunks of
/// [`CHUNK_BYTES`]) or as NDJSON (a line per point, sent at once), never built whole.
struct SweepWriter {
    tx: mpsc::Sender<Vec<u8>>,
    ndjson: bool,
    buf: Vec<u8>,
    points: usize,
}

impl SweepWriter {
    fn point(&mut self, p: &SweepPoint) -> bool {
        if !self.ndjson {
            self.buf.extend_from_slice(if self.points == 0 {
                b"{\"points\":["
            } else {
                b","
            });
        }
        self.points += 1;
        if serde_json::to_writer(&mut self.buf, p).is_err() {
            return false;
        }
        if self.ndjson {
            self.buf.push(b'\n');
            return self.flush();
        }
        self.buf.len() < CHUNK_BYTES || self.flush()
    }

    fn finish(mut self, summary: SweepSummary) {
        let tail = if self.ndjson {
            serde_json::to_vec(&SweepSummaryLine { summary }).map(|mut l| {
                l.push(b'\n');
                l
            })
        } else {
            if self.points == 0 {
                self.buf.extend_from_slice(b"{\"points\":[");
            }
            self.buf.extend_from_slice(b"],\"summary\":");
            serde_json::to_vec(&summary).map(|mut l| {
                l.push(b'}');
                l
            })
        };
        if let Ok(tail) = tail {
            self.buf.extend_from_slice(&tail);
            self.flush();
        }
    }

    /// Hands the buffer to the connection, waiting while the queue is full; `false` once the
    /// connection is gone (a client that stops reading is dropped by the write-stall timeout).
    fn flush(&mut self) -> bool {
        let chunk = std::mem::take(&mut self.buf);
        self.tx.blocking_send(chunk).is_ok()
    }
}

/// Solve a grid of weights over one or more scenarios.
#[utoipa::path(
    post, path = "/sweep", tag = "planning",
    request_body(content = SweepRequest, content_type = "application/json"),
    responses(
        (status = 200, description = "All points in (scenario, energy weight, time weight) order, then a summary, written as the points are known; with `Accept: application/x-ndjson`, one SweepPoint per line, each sent as soon as it is known, then a SweepSummaryLine. Lines come scenario by scenario: with `continuation: forward` (the NDJSON default) in waves of equal energy-weight index + time-weight index, each wave in grid order; with `rounds`, in grid order once the scenario is solved",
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
    let ndjson = wants_ndjson(&headers);
    let continuation = req.continuation.map_or(
        if ndjson {
            Continuation::Forward
        } else {
            Continuation::Rounds
        },
        Continuation::from,
    );
    let (tx, rx) = mpsc::channel::<Vec<u8>>(QUEUED_CHUNKS);
    let guard = CancelOnDrop {
        flag,
        metrics: metrics.clone(),
        armed: true,
    };
    tokio::task::spawn_blocking(move || {
        let _slot = slot;
        let mut out = SweepWriter {
            tx,
            ndjson,
            buf: Vec::new(),
            points: 0,
        };
        let how = Answering {
            continuation,
            ordered: !ndjson,
            include_solutions: include,
        };
        let summary = answer(&tasks, &settings, starts, how, Some(&metrics), |p| {
            out.point(p)
        });
        if let Some(summary) = summary {
            out.finish(summary);
        }
    });
    Ok(streamed(rx, guard, ndjson))
}
