//! The OpenAPI document's front matter; its operations and schemas come from the routes
//! ([`super::router::openapi`]).
use super::sweep::SweepSummaryLine;
use utoipa::OpenApi;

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
    super::router::openapi()
        .to_pretty_json()
        .unwrap_or_default()
        + "\n"
}
