//! The JSON body extractor: axum's, with its rejections answered as problem+json, bodies that
//! are not objects refused, and the whole body due within the body-read timeout.
use super::error::ApiError;
use super::state::AppState;
use axum::Json;
use axum::extract::{FromRequest, Request};
use std::time::Duration;

/// JSON body extractor whose rejections come out as problem+json.
pub struct ApiJson<T>(pub T);

impl<T, S> FromRequest<S> for ApiJson<T>
where
    T: serde::de::DeserializeOwned,
    S: Send + Sync,
    AppState: axum::extract::FromRef<S>,
{
    type Rejection = ApiError;

    async fn from_request(req: Request, state: &S) -> Result<Self, Self::Rejection> {
        let config = <AppState as axum::extract::FromRef<S>>::from_ref(state).config;
        let (limit, timeout) = (config.max_body_bytes, config.body_read_timeout_ms);
        // The whole body within the timeout, however slowly it trickles in.
        let read = Json::<super::object::Obj<T>>::from_request(req, state);
        match tokio::time::timeout(Duration::from_millis(timeout.max(1)), read).await {
            Ok(Ok(Json(v))) => Ok(ApiJson(v.0)),
            Ok(Err(r)) => Err(ApiError::from_json_rejection(r, limit)),
            Err(_) => Err(ApiError::BodyTimeout(timeout)),
        }
    }
}
