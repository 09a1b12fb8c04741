//! The OpenAPI document, generated from the handlers and DTOs.
use super::dto::*;
use super::error::{FieldProblem, ProblemDetails};
use utoipa::OpenApi;

/// wheelopt's API.
#[derive(OpenApi)]
#[openapi(
    info(
        title = "wheelopt",
        description = "Time-energy optimal motions of a differential-drive robot (direct method: wheel accelerations and sampling periods as decision variables).",
        license(name = "MIT")
    ),
    paths(super::http::solve, super::http::sweep, super::http::solve_plot, super::http::sweep_plot, super::http::healthz, super::http::readyz, super::http::metrics),
    components(schemas(
        SolveRequest, SolveResponse, SweepRequest, SweepResponse, SweepPoint, SweepSummary, SweepSummaryLine,
        StatusCounts, ScenarioDto, StartDto, PoseDto, WeightsDto, SamplingPeriodDto, TorqueDto, BoundsDto,
        TolerancesDto, KineticEnergyDto, EnergyGainsDto, RobotDto, SolverDto, StatusDto, TrajectorySample,
        TerminalErrorDto, SolverReportDto, ProblemDetails, FieldProblem, InitialGuessDto, StartsDto,
        SolvePlotRequest, SolvePlotWithPlan, FidelityDto
    )),
    tags((name = "planning", description = "Motion planning"), (name = "operations", description = "Health and metrics"))
)]
pub struct ApiDoc;

/// The document as pretty JSON (what `wheelopt openapi` prints and `openapi/openapi.json` holds).
pub fn document() -> String {
    ApiDoc::openapi().to_pretty_json().unwrap_or_default() + "\n"
}
