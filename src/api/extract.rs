//! The JSON body extractor: axum's, with its rejections answered as problem+json and bodies
//! that are not objects refused.
use super::error::ApiError;
use super::state::AppState;
use axum::Json;
use axum::extract::{FromRequest, Request};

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
        let limit = <AppState as axum::extract::FromRef<S>>::from_ref(state)
            .config
            .max_body_bytes;
        match Json::<super::object::Obj<T>>::from_request(req, state).await {
            Ok(Json(v)) => Ok(ApiJson(v.0)),
            Err(r) => Err(ApiError::from_json_rejection(r, limit)),
        }
    }
}
