//! POST /solve: one problem, solved by the multi-start, answered with its plan.
mod convert;
mod request;
mod response;

pub use super::error::ValidationError;
pub use super::status::Status;
pub use convert::{SolveJob, check_initial_guess};
pub use request::*;
pub use response::*;

use super::error::{ApiError, ProblemDetails};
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
        (status = 400, description = "Malformed JSON", body = ProblemDetails, content_type = "application/problem+json"),
        (status = 401, description = "Missing or wrong bearer token (when WHEELOPT_API_TOKEN is set)", body = ProblemDetails, content_type = "application/problem+json"),
        (status = 413, description = "Body too large", body = ProblemDetails, content_type = "application/problem+json"),
        (status = 415, description = "Content-Type is not application/json", body = ProblemDetails, content_type = "application/problem+json"),
        (status = 422, description = "Invalid values, naming the field", body = ProblemDetails, content_type = "application/problem+json"),
        (status = 500, description = "Unexpected failure", body = ProblemDetails, content_type = "application/problem+json"),
        (status = 503, description = "All solve slots busy; see Retry-After", body = ProblemDetails, content_type = "application/problem+json",
            headers(("Retry-After" = u32, description = "Seconds to wait"))),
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
