//! The routes and the OpenAPI document built from them: each route is listed once, with the
//! handler whose `utoipa::path` describes it; [`super::router`] serves the same lists.
use super::state::AppState;
use super::sweep::SweepSummaryLine;
use super::{health, plot, solve, sweep};
use utoipa::OpenApi;
use utoipa_axum::router::OpenApiRouter;
use utoipa_axum::routes;

/// wheelopt's API: title, description and tags.
#[derive(OpenApi)]
#[openapi(
    info(
        title = "wheelopt",
        description = "Time-energy optimal motions of a differential-drive robot (direct method: wheel accelerations and sampling periods as decision variables).",
        license(name = "MIT")
    ),
    // The last line of an NDJSON sweep, which no operation's body names.
    components(schemas(SweepSummaryLine)),
    tags((name = "planning", description = "Motion planning"), (name = "operations", description = "Health and metrics"))
)]
pub struct ApiDoc;

/// The document as pretty JSON (what `wheelopt openapi` prints and `openapi/openapi.json` holds).
pub fn document() -> String {
    openapi().to_pretty_json().unwrap_or_default() + "\n"
}

/// The routes behind the bearer token, with their OpenAPI operations.
pub(super) fn protected_routes() -> OpenApiRouter<AppState> {
    OpenApiRouter::new()
        .routes(routes!(solve::solve))
        .routes(routes!(sweep::sweep))
        .routes(routes!(plot::solve_plot))
        .routes(routes!(plot::sweep_plot))
        .routes(routes!(health::metrics))
}

/// The routes open to everyone (probes), with their OpenAPI operations.
pub(super) fn public_routes() -> OpenApiRouter<AppState> {
    OpenApiRouter::new()
        .routes(routes!(health::healthz))
        .routes(routes!(health::readyz))
}

/// Every route with its OpenAPI operation: the protected ones and the public ones.
pub(super) fn routes() -> (OpenApiRouter<AppState>, OpenApiRouter<AppState>) {
    (protected_routes(), public_routes())
}

/// The OpenAPI document of every route (what /openapi.json serves).
pub fn openapi() -> utoipa::openapi::OpenApi {
    let (protected, public) = routes();
    OpenApiRouter::with_openapi(ApiDoc::openapi())
        .merge(protected)
        .merge(public)
        .into_openapi()
}
