//! POST /solve: one problem, solved by the multi-start, answered with its plan.
mod convert;
mod request;
mod response;

pub use super::error::ValidationError;
pub use super::status::Status;
pub use convert::{SolveJob, check_initial_guess};
pub use request::*;
pub use response::*;

use super::error::{ApiError, WorkErrors};
use super::extract::ApiJson;
use super::state::{AppState, on_blocking_pool, record};
use axum::Json;
use axum::extract::State;

/// Solve one problem.
#[utoipa::path(
    post, path = "/solve", tag = "planning",
    request_body(content = SolveRequest, content_type = "application/json"),
    responses(
        (status = 200, description = "A solver outcome (see `status`)", body = SolveResponse),
        WorkErrors,
    )
)]
pub async fn solve(
    State(state): State<AppState>,
    ApiJson(req): ApiJson<SolveRequest>,
) -> Result<Json<SolveResponse>, ApiError> {
    let job = req.to_job(state.config.time_limit_ceiling())?;
    let metrics = state.metrics.clone();
    let (plan, resp) = on_blocking_pool(&state, move |cancel| {
        let mut settings = job.settings.clone();
        settings.cancel = cancel;
        let plan = crate::search::solve(&job.problem, &settings, &job.strategy)?;
        record(&metrics, &plan);
        let resp = SolveResponse::of_job(&job, &plan);
        Ok::<_, crate::solver::ipm::SettingsError>((plan, resp))
    })
    .await?
    .map_err(|e| ApiError::Internal(e.to_string()))?;
    cut_by_shutdown(&state, &plan)?;
    Ok(Json(resp))
}

/// 503 for a solve that shutdown cut short (its reason `time_limit`, whether its plan is
/// unfinished or already feasible): that reason would be untrue, and another replica can answer
/// it in full. A solve that ended before the cut keeps its plan.
pub(crate) fn cut_by_shutdown(state: &AppState, plan: &crate::plan::Plan) -> Result<(), ApiError> {
    let cut = state.abort.load(std::sync::atomic::Ordering::Relaxed)
        && plan.reason == Some(crate::plan::Reason::TimeLimit);
    if cut {
        Err(ApiError::ShuttingDown)
    } else {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plan::{self, Reason};
    use crate::problem::{Problem, example1};
    use crate::solver::Status;
    use std::sync::atomic::Ordering;

    #[test]
    fn a_plan_that_shutdown_cut_short_is_a_503_even_when_it_is_feasible() {
        let state = AppState::new(crate::config::Config::default());
        let problem = Problem::new(example1()).unwrap();
        let plan_with = |status, reason| {
            let mut p = plan::of_default_guess(&problem, status);
            p.reason = reason;
            p
        };
        let cut_feasible = plan_with(Status::Feasible, Some(Reason::TimeLimit));
        let unfinished = plan_with(Status::TimeLimit, Some(Reason::TimeLimit));
        let at_its_limit = plan_with(Status::Feasible, Some(Reason::IterationLimit));
        let optimal = plan_with(Status::Optimal, None);
        let all = [&cut_feasible, &unfinished, &at_its_limit, &optimal];
        // Before the cut every plan is answered.
        assert!(all.iter().all(|p| cut_by_shutdown(&state, p).is_ok()));
        state.abort.store(true, Ordering::Relaxed);
        for p in [&cut_feasible, &unfinished] {
            assert!(matches!(
                cut_by_shutdown(&state, p),
                Err(ApiError::ShuttingDown)
            ));
        }
        assert!(cut_by_shutdown(&state, &at_its_limit).is_ok());
        assert!(cut_by_shutdown(&state, &optimal).is_ok());
    }
}
