//! The router: every route with its OpenAPI operation, and the middleware around them (request
//! ids, tracing, request metrics, body limit, authentication, panics as 500s).
use super::error::ApiError;
use super::metrics::RequestLabels;
use super::openapi::{ApiDoc, routes};
use super::state::{AppState, panic_message};
use axum::Router;
use axum::extract::{MatchedPath, Request, State};
use axum::http::header;
use axum::middleware::{self, Next};
use axum::response::{IntoResponse, Response};
use tower_http::request_id::{MakeRequestUuid, PropagateRequestIdLayer, SetRequestIdLayer};
use tower_http::trace::TraceLayer;
use utoipa::OpenApi;
use utoipa_swagger_ui::SwaggerUi;

async fn not_found() -> ApiError {
    ApiError::NotFound
}

/// A panic in a handler answers 500 problem+json instead of dropping the connection.
fn handler_panic(cause: Box<dyn std::any::Any + Send + 'static>) -> Response {
    ApiError::Internal(format!(
        "handler panicked: {}",
        panic_message(cause.as_ref())
    ))
    .into_response()
}

async fn count_requests(State(state): State<AppState>, req: Request, next: Next) -> Response {
    let route = req
        .extensions()
        .get::<MatchedPath>()
        .map(|m| m.as_str().to_string())
        .unwrap_or_else(|| "unmatched".into());
    let resp = next.run(req).await;
    state
        .metrics
        .requests
        .get_or_create(&RequestLabels {
            route,
            status: resp.status().as_u16(),
        })
        .inc();
    resp
}

async fn authenticate(State(state): State<AppState>, req: Request, next: Next) -> Response {
    if let Some(token) = state.config.api_token.as_deref() {
        let given = req
            .headers()
            .get(header::AUTHORIZATION)
            .and_then(|v| v.to_str().ok())
            .and_then(bearer_token)
            .unwrap_or("");
        use subtle::ConstantTimeEq;
        if !bool::from(given.as_bytes().ct_eq(token.as_bytes())) {
            state.metrics.reject("unauthorized");
            return ApiError::Unauthorized.into_response();
        }
    }
    next.run(req).await
}

/// The router: every route, with request ids, tracing, metrics, body limit and authentication.
pub fn app(state: AppState) -> Router {
    let (protected, public) = routes();
    let (protected, protected_doc) = protected.split_for_parts();
    let (public, public_doc) = public.split_for_parts();
    let mut doc = ApiDoc::openapi();
    doc.merge(protected_doc);
    doc.merge(public_doc);
    super::openapi::add_examples(&mut doc);
    let protected =
        protected.route_layer(middleware::from_fn_with_state(state.clone(), authenticate));
    Router::new()
        .merge(protected)
        .merge(public)
        .merge(SwaggerUi::new("/docs").url("/openapi.json", doc))
        .fallback(not_found)
        .layer(axum::extract::DefaultBodyLimit::max(state.config.max_body_bytes))
        .layer(tower_http::catch_panic::CatchPanicLayer::custom(handler_panic))
        .layer(middleware::from_fn_with_state(state.clone(), count_requests))
        .layer(PropagateRequestIdLayer::x_request_id())
        // 5xx answers are not logged as failures: an internal error logs its cause where it
        // arises, and overload rejections are counted and logged at a bounded rate.
        .layer(TraceLayer::new_for_http().on_failure(()).make_span_with(|req: &Request| {
            let id = req.headers().get("x-request-id").and_then(|v| v.to_str().ok()).unwrap_or("-");
            tracing::info_span!("request", method = %req.method(), uri = %req.uri(), request_id = %id)
        }))
        .layer(SetRequestIdLayer::x_request_id(MakeRequestUuid))
        .layer(middleware::from_fn(screen_request_id))
        .with_state(state)
}

/// The token of an `Authorization: Bearer TOKEN` value; the scheme is case-insensitive, as
/// HTTP's authentication schemes are.
fn bearer_token(value: &str) -> Option<&str> {
    let (scheme, token) = value.trim().split_once(' ')?;
    scheme
        .eq_ignore_ascii_case("bearer")
        .then_some(token.trim_start())
}

/// The longest `x-request-id` a client may set; longer ones are replaced.
pub const MAX_REQUEST_ID_LEN: usize = 128;

/// Whether a client's `x-request-id` is kept: 1 to [`MAX_REQUEST_ID_LEN`] characters of ASCII
/// letters, digits and `-_.:/`, so that it can be echoed and logged as it is.
pub fn request_id_acceptable(id: &[u8]) -> bool {
    (1..=MAX_REQUEST_ID_LEN).contains(&id.len())
        && id
            .iter()
            .all(|&b| b.is_ascii_alphanumeric() || b"-_.:/".contains(&b))
}

/// Drops an `x-request-id` outside [`request_id_acceptable`], so that a fresh one is generated.
async fn screen_request_id(mut req: Request, next: Next) -> Response {
    let bad = req
        .headers()
        .get_all("x-request-id")
        .iter()
        .any(|v| !request_id_acceptable(v.as_bytes()));
    if bad || req.headers().get_all("x-request-id").iter().count() > 1 {
        req.headers_mut().remove("x-request-id");
    }
    next.run(req).await
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_bearer_scheme_is_case_insensitive_and_the_token_exact() {
        assert_eq!(bearer_token("Bearer abc"), Some("abc"));
        assert_eq!(bearer_token("bearer abc"), Some("abc"));
        assert_eq!(bearer_token("BEARER  abc"), Some("abc"));
        assert_eq!(bearer_token("Basic abc"), None);
        assert_eq!(bearer_token("Bearerabc"), None);
    }

    #[test]
    fn request_ids_outside_the_charset_or_too_long_are_refused() {
        assert!(request_id_acceptable(b"a1-B2_c.3:4/5"));
        assert!(!request_id_acceptable(b""));
        assert!(!request_id_acceptable(b"with space"));
        assert!(!request_id_acceptable(b"tab\there"));
        assert!(!request_id_acceptable("é".as_bytes()));
        assert!(request_id_acceptable(&[b'x'; MAX_REQUEST_ID_LEN]));
        assert!(!request_id_acceptable(&[b'x'; MAX_REQUEST_ID_LEN + 1]));
    }
}
