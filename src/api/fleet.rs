//! POST /fleet: several robots, each with its own start, goal, robot and priority, planned so
//! that no two come closer than a separation ([`crate::fleet`]); answered as one JSON document
//! or as NDJSON lines, and the validation shared with `wheelopt fleet` and /fleet/plot.
use super::error::{ApiError, FieldProblem, WorkErrors};
use super::extract::ApiJson;
use super::solve::{Goal, Robot, SolveRequest, SolveResponse, Start, ValidationError};
use super::state::{AppState, CancelOnDrop, record, streamed, take_slot};
use crate::config::Config;
use crate::fleet::{FleetPlan, Member, Progress, plan_fleet};
use crate::problem::{MAX_MOVING_OBSTACLES, MAX_OBSTACLE_STEPS};
use crate::search::Strategy;
use crate::solver::Settings;
use axum::extract::State;
use axum::http::HeaderMap;
use axum::response::Response;
use serde::{Deserialize, Serialize};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Instant;
use tokio::sync::mpsc;
use utoipa::ToSchema;

/// Longest robot id accepted (characters).
pub const MAX_ID_LEN: usize = 64;

/// One robot of a fleet.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct FleetRobot {
    /// The robot's name in the answer: 1 to 64 characters, unique in the fleet.
    #[schema(min_length = 1, max_length = 64)]
    pub id: String,
    /// Its start pose (and `t`, the time it starts at; default 0).
    #[serde(deserialize_with = "crate::api::object::object")]
    pub start: Start,
    /// Its goal pose.
    #[serde(deserialize_with = "crate::api::object::object")]
    pub goal: Goal,
    /// Its parameters; default the problem's `robot`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "crate::api::object::object_opt")]
    pub robot: Option<Robot>,
    /// Higher is planned earlier; ties in the request's order. Default 0.
    #[serde(default)]
    pub priority: i64,
}

/// A fleet to plan (POST /fleet).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct FleetRequest {
    /// The robots: 1 to 32 (the server's `--max-fleet-robots`).
    #[schema(min_items = 1, max_items = 32)]
    #[serde(deserialize_with = "crate::api::object::objects")]
    pub robots: Vec<FleetRobot>,
    /// The least distance allowed between two robots' centres (m), more than `problem.clearance`.
    /// No two starts may lie closer, nor two goals closer less 2√2 times the position tolerance
    /// (each robot may stop that far off its goal on each axis): no plans could keep it.
    #[schema(exclusive_minimum = 0, maximum = 1e6)]
    pub separation: f64,
    /// The fields of a SolveRequest that every robot shares — weights, steps, bounds,
    /// tolerances, robot, obstacles, moving obstacles, clearance, discretization, solver — but
    /// `start` and `goal`, which each robot has. Default: the SolveRequest defaults.
    #[serde(default)]
    #[schema(value_type = Object)]
    pub problem: serde_json::Map<String, serde_json::Value>,
}

/// How a fleet's planning ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum FleetStatus {
    /// Every plan optimal, and every pair keeps the separation on the check.
    Optimal,
    /// Every plan meets its constraints and every pair keeps the separation; not every plan is
    /// proven optimal.
    Feasible,
    /// Two robots come closer than the separation, or some robot found no plan among those
    /// planned before it in every order tried: `conflict` names the pair and the time.
    Conflict,
    /// The budget (`--max-sweep-time-ms`) ran out before every robot had a plan.
    TimeLimit,
    /// Some robot has no plan even alone (its plan's status says why).
    Failed,
    /// The server began shutting down before every robot had a plan.
    Cancelled,
}

impl From<crate::fleet::FleetStatus> for FleetStatus {
    fn from(s: crate::fleet::FleetStatus) -> Self {
        use crate::fleet::FleetStatus as S;
        match s {
            S::Optimal => Self::Optimal,
            S::Feasible => Self::Feasible,
            S::Conflict => Self::Conflict,
            S::TimeLimit => Self::TimeLimit,
            S::Failed => Self::Failed,
        }
    }
}

/// What keeps a fleet from its plans: two robots closer than the separation, or a robot that
/// found no plan among the others (`a` or `b`) and the robot its best attempt came closest to.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct FleetConflict {
    /// One robot's id.
    pub a: String,
    /// The other's.
    pub b: String,
    /// When they are closest (s).
    pub t: f64,
    /// Their distance then (m).
    pub distance: f64,
}

/// How the fleet was planned and how its plans keep apart.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct FleetSummary {
    /// How planning ended.
    pub status: FleetStatus,
    /// The least distance between two robots' centres on their accurately integrated motions,
    /// checked every 10 ms (m); null with fewer than two plans.
    pub min_separation: Option<f64>,
    /// With status `conflict`, the pair behind it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub conflict: Option<FleetConflict>,
    /// The order of the attempt answered (the last, or the one that planned the most robots when
    /// every order failed), by id.
    pub order: Vec<String>,
    /// Orders tried.
    pub attempts: u64,
    /// Wall time (ms).
    pub wall_time_ms: f64,
}

/// A fleet's plans, in the request's order, and the summary's fields.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct FleetResponse {
    /// How planning ended.
    pub status: FleetStatus,
    /// One plan per robot, in the request's order; null for a robot not planned.
    pub plans: Vec<Option<SolveResponse>>,
    /// The least distance between two robots' centres on their accurately integrated motions,
    /// checked every 10 ms (m); null with fewer than two plans.
    pub min_separation: Option<f64>,
    /// With status `conflict`, the pair behind it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub conflict: Option<FleetConflict>,
    /// The order of the attempt answered (the last, or the one that planned the most robots when
    /// every order failed), by id.
    pub order: Vec<String>,
    /// Orders tried.
    pub attempts: u64,
    /// Wall time (ms).
    pub wall_time_ms: f64,
}

impl FleetResponse {
    /// The answer of `plans` with `summary`.
    fn of(plans: Vec<Option<SolveResponse>>, summary: FleetSummary) -> Self {
        let FleetSummary {
            status,
            min_separation,
            conflict,
            order,
            attempts,
            wall_time_ms,
        } = summary;
        Self {
            status,
            plans,
            min_separation,
            conflict,
            order,
            attempts,
            wall_time_ms,
        }
    }

    /// The summary's fields.
    pub fn summary(&self) -> FleetSummary {
        FleetSummary {
            status: self.status,
            min_separation: self.min_separation,
            conflict: self.conflict.clone(),
            order: self.order.clone(),
            attempts: self.attempts,
            wall_time_ms: self.wall_time_ms,
        }
    }
}

/// An NDJSON line: robot `id`'s plan in the current order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct FleetPlanLine {
    /// The robot's id.
    pub id: String,
    /// Its index in the request.
    pub index: u64,
    /// Its plan.
    pub plan: SolveResponse,
}

/// An NDJSON line: the plans sent so far are dropped, and the fleet planned again in `restart`'s
/// order (by id), or, when every order failed, the plans of the order that planned the most
/// robots sent again as the answer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct FleetRestartLine {
    /// The new order.
    pub restart: Vec<String>,
}

/// The last NDJSON line.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct FleetSummaryLine {
    /// The summary.
    pub summary: FleetSummary,
}

/// A validated fleet: its robots' problems, the separation, and the settings every solve shares
/// (with the fleet's deadline).
#[derive(Debug, Clone)]
pub struct FleetJob {
    /// The robots' ids, in the request's order.
    pub ids: Vec<String>,
    /// The robots, in the request's order.
    pub members: Vec<Member>,
    /// The separation (m).
    pub separation: f64,
    /// Settings of every solve.
    pub settings: Settings,
    /// The multi-start of every solve.
    pub strategy: Strategy,
}

/// Where a field error of robot `i`'s SolveRequest belongs in the fleet request.
fn fleet_path(i: usize, own_robot: bool, field: &str) -> String {
    let own = field.starts_with("start") || field.starts_with("goal");
    if own || (own_robot && field.starts_with("robot")) {
        format!("robots[{i}].{field}")
    } else {
        format!("problem.{field}")
    }
}

/// The fields every robot shares, against the limits: the separation, no references or warm
/// starts, and the moving obstacles each robot's problem gets.
fn check_shared(req: &FleetRequest, b: &SolveRequest, fail: &mut impl FnMut(String, String)) {
    let k = req.robots.len();
    let s = req.separation;
    if !(s.is_finite() && s > 0.0 && s <= crate::problem::MAX_MAGNITUDE) {
        fail(
            "separation".into(),
            "must be a finite number in (0, 1e6]".into(),
        );
    } else if s <= b.clearance {
        fail(
            "separation".into(),
            format!(
                "must exceed problem.clearance ({}), each robot's own radius",
                b.clearance
            ),
        );
    }
    if b.output.sample_period.is_some() {
        fail(
            "problem.output.sample_period".into(),
            "a fleet answers no references: ask /solve for them, with the other robots' plans \
             as moving_obstacles"
                .into(),
        );
    }
    if b.solver.initial_guess.is_some() {
        fail(
            "problem.solver.initial_guess".into(),
            "is not supported in fleets".into(),
        );
    }
    let others = k.saturating_sub(1) + b.moving_obstacles.len();
    let rows = (others + b.obstacles.len()).saturating_mul(b.steps as usize);
    if others > MAX_MOVING_OBSTACLES || rows > MAX_OBSTACLE_STEPS {
        fail(
            "robots".into(),
            format!(
                "each robot keeps clear of the others as moving obstacles: robots − 1 + \
                 moving_obstacles must be at most {MAX_MOVING_OBSTACLES} (got {others}), and \
                 with the obstacles, times steps, at most {MAX_OBSTACLE_STEPS} (got {rows})"
            ),
        );
    }
}

/// Starts and goals far enough apart for any plans to keep the separation: every motion is held
/// at its start before it and at its end after it, and an end may lie the position tolerance
/// off its goal on each axis. Each robot too close to an earlier one is named once.
fn check_spacing(req: &FleetRequest, b: &SolveRequest, fail: &mut impl FnMut(String, String)) {
    let s = req.separation;
    if !(s.is_finite() && s > 0.0) {
        return;
    }
    let slack = 2.0 * std::f64::consts::SQRT_2 * b.tolerances.position;
    let robots = &req.robots;
    for (j, r) in robots.iter().enumerate() {
        let near = |at: &dyn Fn(&FleetRobot) -> (f64, f64), least: f64| {
            let (x, y) = at(r);
            robots[..j].iter().enumerate().find_map(|(i, o)| {
                let (ox, oy) = at(o);
                let d = (x - ox).hypot(y - oy);
                (d < least).then_some((i, d))
            })
        };
        if let Some((i, d)) = near(&|o| (o.start.x, o.start.y), s) {
            fail(
                format!("robots[{j}].start"),
                format!(
                    "is {d:.6} m from robots[{i}].start ({:?}): robots that start closer than \
                     the separation ({s} m) cannot keep it",
                    robots[i].id
                ),
            );
        }
        if let Some((i, d)) = near(&|o| (o.goal.x, o.goal.y), s - slack) {
            fail(
                format!("robots[{j}].goal"),
                format!(
                    "is {d:.6} m from robots[{i}].goal ({:?}): robots that stop closer than the \
                     separation ({s} m), less the {slack:.3e} m the position tolerance allows, \
                     cannot keep it",
                    robots[i].id
                ),
            );
        }
    }
}

/// Checks a fleet request against the limits and builds its job.
pub fn validate_fleet(req: &FleetRequest, config: &Config) -> Result<FleetJob, ValidationError> {
    let mut errors = Vec::new();
    let mut fail = |field: String, message: String| errors.push(FieldProblem { field, message });
    let k = req.robots.len();
    if k == 0 || k > config.max_fleet_robots {
        fail(
            "robots".into(),
            format!("must hold 1 to {} robots, got {k}", config.max_fleet_robots),
        );
    }
    for key in ["start", "goal"] {
        if req.problem.contains_key(key) {
            fail(
                format!("problem.{key}"),
                "is set per robot, in robots[]".into(),
            );
        }
    }
    for (i, r) in req.robots.iter().enumerate() {
        let len = r.id.chars().count();
        if len == 0 || len > MAX_ID_LEN {
            fail(
                format!("robots[{i}].id"),
                format!("must be 1 to {MAX_ID_LEN} characters"),
            );
        } else if req.robots[..i].iter().any(|o| o.id == r.id) {
            fail(format!("robots[{i}].id"), format!("{:?} is taken", r.id));
        }
    }
    let mut shared = req.problem.clone();
    shared.insert(
        "start".into(),
        serde_json::json!({"x": 0.0, "y": 0.0, "heading": 0.0}),
    );
    shared.insert(
        "goal".into(),
        serde_json::json!({"x": 0.0, "y": 0.0, "heading": 0.0}),
    );
    let base = match serde_json::from_value::<SolveRequest>(shared.into()) {
        Ok(b) => Some(b),
        Err(e) => {
            fail("problem".into(), e.to_string());
            None
        }
    };
    if let Some(b) = &base {
        check_shared(req, b, &mut fail);
        check_spacing(req, b, &mut fail);
    }
    let Some(base) = base.filter(|_| errors.is_empty()) else {
        return Err(ValidationError(errors));
    };
    let mut members = Vec::with_capacity(k);
    let mut job = None;
    for (i, r) in req.robots.iter().enumerate() {
        let mut one = base.clone();
        one.start = r.start;
        one.goal = r.goal;
        if let Some(robot) = r.robot {
            one.robot = robot;
        }
        match one.to_job(config.time_limit_ceiling()) {
            Ok(j) => {
                members.push(Member {
                    spec: j.problem.spec().clone(),
                    priority: r.priority,
                });
                job.get_or_insert(j);
            }
            Err(e) => errors.extend(e.0.into_iter().map(|p| FieldProblem {
                field: fleet_path(i, r.robot.is_some(), &p.field),
                ..p
            })),
        }
    }
    errors.dedup();
    match job {
        Some(job) if errors.is_empty() => {
            let mut settings = job.settings;
            settings.deadline = Some(Instant::now() + config.sweep_budget());
            Ok(FleetJob {
                ids: req.robots.iter().map(|r| r.id.clone()).collect(),
                members,
                separation: req.separation,
                settings,
                strategy: job.strategy,
            })
        }
        _ => Err(ValidationError(errors)),
    }
}

impl FleetJob {
    /// Plans the fleet, handing `line` each NDJSON line's value as planning goes (plans and
    /// restarts); returns the plans and the summary.
    pub fn run(
        &self,
        metrics: Option<&super::metrics::Metrics>,
        mut line: impl FnMut(serde_json::Value),
    ) -> (FleetPlan, FleetResponse) {
        let started = Instant::now();
        let ids = &self.ids;
        let by_id = |order: &[usize]| order.iter().map(|&i| ids[i].clone()).collect();
        let progress = |p: Progress<'_>| match p {
            Progress::Planned(i, plan) => {
                if let Some(m) = metrics {
                    record(m, plan);
                }
                let l = FleetPlanLine {
                    id: ids[i].clone(),
                    index: i as u64,
                    plan: SolveResponse::from(plan),
                };
                line(serde_json::to_value(l).unwrap_or_default());
            }
            Progress::Restart(order) => {
                let l = FleetRestartLine {
                    restart: by_id(order),
                };
                line(serde_json::to_value(l).unwrap_or_default());
            }
        };
        let fleet = plan_fleet(
            &self.members,
            self.separation,
            &self.settings,
            &self.strategy,
            progress,
        );
        let fleet = fleet.unwrap_or_else(|_| FleetPlan {
            status: crate::fleet::FleetStatus::Failed,
            plans: vec![None; self.members.len()],
            order: (0..self.members.len()).collect(),
            attempts: 0,
            min_separation: None,
            conflict: None,
        });
        let mut status = FleetStatus::from(fleet.status);
        if status == FleetStatus::TimeLimit && self.settings.cancelled() {
            status = FleetStatus::Cancelled;
        }
        let summary = FleetSummary {
            status,
            min_separation: fleet.min_separation.filter(|d| d.is_finite()),
            conflict: fleet.conflict.map(|c| FleetConflict {
                a: ids[c.a].clone(),
                b: ids[c.b].clone(),
                t: c.t,
                distance: c.distance,
            }),
            order: by_id(&fleet.order),
            attempts: fleet.attempts as u64,
            wall_time_ms: started.elapsed().as_secs_f64() * 1e3,
        };
        let plans = fleet
            .plans
            .iter()
            .map(|p| p.as_ref().map(SolveResponse::from))
            .collect();
        (fleet, FleetResponse::of(plans, summary))
    }
}

/// Lines queued between a fleet and its connection (each a robot's plan).
const QUEUED_LINES: usize = 2;

/// Plan a fleet of robots that keep a separation.
#[utoipa::path(
    post, path = "/fleet", tag = "planning",
    request_body(content = FleetRequest, content_type = "application/json"),
    responses(
        (status = 200, description = "The fleet's plans in the request's order and its summary; with `Accept: application/x-ndjson`, a FleetPlanLine per plan as soon as it is made (a FleetRestartLine drops the lines before it: the fleet is planned again in another order, or an earlier order's plans are sent again as the answer), then a FleetSummaryLine",
            content((FleetResponse = "application/json"), (FleetPlanLine = "application/x-ndjson"))),
        WorkErrors,
    )
)]
pub async fn fleet(
    State(state): State<AppState>,
    headers: HeaderMap,
    ApiJson(req): ApiJson<FleetRequest>,
) -> Result<Response, ApiError> {
    let mut job = validate_fleet(&req, &state.config)?;
    let slot = take_slot(&state)?;
    let flag = Arc::new(AtomicBool::new(false));
    job.settings.cancel = vec![flag.clone(), state.abort.clone()];
    let metrics = state.metrics.clone();
    let ndjson = super::sweep::wants_ndjson(&headers);
    let (tx, rx) = mpsc::channel::<Vec<u8>>(QUEUED_LINES);
    let guard = CancelOnDrop {
        flag,
        metrics: metrics.clone(),
        armed: true,
    };
    tokio::task::spawn_blocking(move || {
        let _slot = slot;
        let send = |bytes: serde_json::Result<Vec<u8>>| {
            let mut bytes = bytes.unwrap_or_default();
            if ndjson {
                bytes.push(b'\n');
            }
            tx.blocking_send(bytes).is_ok()
        };
        let mut open = true;
        let (_, resp) = job.run(Some(&metrics), |l| {
            if ndjson && open {
                open = send(serde_json::to_vec(&l));
            }
        });
        if !open {
            return;
        }
        if ndjson {
            send(serde_json::to_vec(&FleetSummaryLine {
                summary: resp.summary(),
            }));
        } else {
            send(serde_json::to_vec(&resp));
        }
    });
    Ok(streamed(rx, guard, ndjson))
}
