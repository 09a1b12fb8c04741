//! The routes and the OpenAPI document built from them: each route is listed once, with the
//! handler whose `utoipa::path` describes it; [`super::router`] serves the same lists.
use super::fleet::{FleetRestartLine, FleetSummaryLine};
use super::state::AppState;
use super::sweep::SweepSummaryLine;
use super::{examples, fleet, health, plot, solve, sweep};
use utoipa::OpenApi;
use utoipa::openapi::RefOr;
use utoipa::openapi::example::ExampleBuilder;
use utoipa_axum::router::OpenApiRouter;
use utoipa_axum::routes;

/// wheelopt's API: title, description and tags.
#[derive(OpenApi)]
#[openapi(
    info(
        title = "wheelopt",
        description = "Time-energy optimal motions of a differential-drive robot: the direct method, with the wheel accelerations u(k) and the sampling periods T_s(k) of N steps as the decision variables of one nonlinear program minimising α · energy + β · t_f under torque bounds and terminal constraints.

Conventions: SI units, angles in radians. Poses are in one fixed world frame, y 90° counter-clockwise from x; a heading of 0 faces +x and grows counter-clockwise. Wheel speeds and accelerations are positive driving forward; the right wheel is on the robot's right (−y in its own frame). The robot starts at rest unless `start.v_r` / `start.v_l` say otherwise and must end at rest at the goal within the tolerances. Each operation's request examples are the files of the project's `examples/` folder and answer as shipped.",
        license(name = "MIT")
    ),
    // The NDJSON lines that no operation's body names.
    components(schemas(SweepSummaryLine, FleetRestartLine, FleetSummaryLine)),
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
        .routes(routes!(fleet::fleet))
        .routes(routes!(plot::solve_plot))
        .routes(routes!(plot::sweep_plot))
        .routes(routes!(plot::fleet_plot))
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
    let mut doc = OpenApiRouter::with_openapi(ApiDoc::openapi())
        .merge(protected)
        .merge(public)
        .into_openapi();
    add_examples(&mut doc);
    doc
}

/// Gives each operation's request body the example files of its kind.
pub(super) fn add_examples(doc: &mut utoipa::openapi::OpenApi) {
    for (path, files) in [
        ("/solve", examples::SOLVE),
        ("/solve/plot", examples::SOLVE),
        ("/sweep", examples::SWEEP),
        ("/sweep/plot", examples::SWEEP),
        ("/fleet", examples::FLEET),
        ("/fleet/plot", examples::FLEET),
    ] {
        let content = doc
            .paths
            .paths
            .get_mut(path)
            .and_then(|item| item.post.as_mut())
            .and_then(|op| op.request_body.as_mut())
            .and_then(|body| body.content.get_mut("application/json"));
        let Some(content) = content else { continue };
        // Keyed in the files' order (the first is what "Try it out" shows).
        for (i, e) in files.iter().enumerate() {
            let Ok(value) = serde_json::from_str::<serde_json::Value>(e.json) else {
                continue;
            };
            let example = ExampleBuilder::new()
                .summary(e.summary)
                .description(format!("examples/{}", e.file))
                .value(Some(value))
                .build();
            content
                .examples
                .insert(format!("{:02}-{}", i + 1, e.name()), RefOr::T(example));
        }
    }
}
