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
    let plan = on_blocking_pool(&state, move |cancel| {
        let mut settings = job.settings;
        settings.cancel = cancel;
        let plan = crate::search::solve(&job.problem, &settings, &job.strategy);
        if let Ok(p) = &plan {
            record(&metrics, p);
        }
        plan
    })
    .await?
    .map_err(|e| ApiError::Internal(e.to_string()))?;
    Ok(Json(SolveResponse::from(&plan)))
}
