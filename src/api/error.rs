//! One error type for the HTTP layer and the one place that maps errors to statuses and
//! `application/problem+json` bodies (RFC 9457).
use axum::extract::rejection::JsonRejection;
use axum::http::{HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// An invalid request: every offending field, each with its path in the request JSON.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{}", .0.iter().map(|e| format!("{}: {}", e.field, e.message)).collect::<Vec<_>>().join("; "))]
pub struct ValidationError(pub Vec<FieldProblem>);

impl ValidationError {
    /// The same errors with `prefix.` in front of every field.
    pub fn prefixed(self, prefix: &str) -> Self {
        Self(
            self.0
                .into_iter()
                .map(|e| FieldProblem {
                    field: format!("{prefix}.{}", e.field),
                    ..e
                })
                .collect(),
        )
    }
}

/// One invalid field: the one field-error type of the API.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
pub struct FieldProblem {
    /// Dotted path of the field in the request (e.g. `sampling_period.min`).
    pub field: String,
    /// What is wrong.
    pub message: String,
}

/// RFC 9457 problem details.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct ProblemDetails {
    /// A URI reference naming the problem type.
    #[serde(rename = "type")]
    pub kind: String,
    /// Short summary.
    pub title: String,
    /// HTTP status code.
    pub status: u16,
    /// Explanation of this occurrence.
    pub detail: String,
    /// Offending fields, when the request was invalid.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub errors: Vec<FieldProblem>,
}

/// The problem+json answers every work route (/solve, /sweep and their plots) may give, as the
/// OpenAPI document lists them.
#[derive(utoipa::IntoResponses)]
pub enum WorkErrors {
    /// The body is not JSON.
    #[response(
        status = 400,
        description = "Malformed JSON",
        content_type = "application/problem+json"
    )]
    MalformedJson(ProblemDetails),
    /// No or a wrong token.
    #[response(
        status = 401,
        description = "Missing or wrong bearer token (when WHEELOPT_API_TOKEN is set)",
        content_type = "application/problem+json"
    )]
    Unauthorized(ProblemDetails),
    /// Too large a body.
    #[response(
        status = 413,
        description = "Body too large",
        content_type = "application/problem+json"
    )]
    TooLarge(ProblemDetails),
    /// Not JSON by its content type.
    #[response(
        status = 415,
        description = "Content-Type is not application/json",
        content_type = "application/problem+json"
    )]
    UnsupportedMediaType(ProblemDetails),
    /// Invalid values.
    #[response(
        status = 422,
        description = "Invalid values, naming the field (for a sweep, also too many points)",
        content_type = "application/problem+json"
    )]
    Unprocessable(ProblemDetails),
    /// A failure of ours.
    #[response(
        status = 500,
        description = "Unexpected failure",
        content_type = "application/problem+json"
    )]
    Internal(ProblemDetails),
    /// Every solve slot busy.
    #[response(status = 503, description = "All solve slots busy, or a solve cut short by shutdown (type `shutting-down`); see Retry-After", content_type = "application/problem+json",
        headers(("Retry-After" = u32, description = "Seconds to wait")))]
    Overloaded(ProblemDetails),
}

/// Everything a handler can fail with.
#[derive(Debug, thiserror::Error)]
pub enum ApiError {
    /// The body is not JSON.
    #[error("malformed JSON: {0}")]
    MalformedJson(String),
    /// Content-Type is not application/json.
    #[error("expected Content-Type: application/json")]
    UnsupportedMediaType,
    /// Body over the configured limit.
    #[error("request body exceeds the limit of {0} bytes")]
    PayloadTooLarge(usize),
    /// JSON of the wrong shape (unknown field, wrong type, missing field).
    #[error("{message}")]
    Unprocessable {
        /// What serde said.
        message: String,
        /// The field, where known.
        field: Option<String>,
    },
    /// Values out of range.
    #[error(transparent)]
    Invalid(#[from] ValidationError),
    /// The body did not arrive within the body-read timeout.
    #[error("the request body did not arrive within {0} ms")]
    BodyTimeout(u64),
    /// All solve slots busy.
    #[error("all solver slots are busy; retry shortly")]
    Overloaded,
    /// The server is shutting down and cancelled the work; another replica can take it.
    #[error(
        "the server is shutting down and cancelled this solve; retry (another replica will answer)"
    )]
    ShuttingDown,
    /// No such route.
    #[error("no such route")]
    NotFound,
    /// Missing or wrong bearer token.
    #[error("missing or invalid bearer token")]
    Unauthorized,
    /// Something broke inside the service (logged, not sent).
    #[error("internal error")]
    Internal(String),
}

impl ApiError {
    /// Status code of this error.
    pub fn status(&self) -> StatusCode {
        match self {
            ApiError::MalformedJson(_) => StatusCode::BAD_REQUEST,
            ApiError::UnsupportedMediaType => StatusCode::UNSUPPORTED_MEDIA_TYPE,
            ApiError::PayloadTooLarge(_) => StatusCode::PAYLOAD_TOO_LARGE,
            ApiError::Unprocessable { .. } | ApiError::Invalid(_) => {
                StatusCode::UNPROCESSABLE_ENTITY
            }
            ApiError::BodyTimeout(_) => StatusCode::REQUEST_TIMEOUT,
            ApiError::Overloaded | ApiError::ShuttingDown => StatusCode::SERVICE_UNAVAILABLE,
            ApiError::Unauthorized => StatusCode::UNAUTHORIZED,
            ApiError::NotFound => StatusCode::NOT_FOUND,
            ApiError::Internal(_) => StatusCode::INTERNAL_SERVER_ERROR,
        }
    }

    /// Maps axum's JSON rejection; `limit` is the configured body limit.
    pub fn from_json_rejection(r: JsonRejection, limit: usize) -> Self {
        match r {
            JsonRejection::JsonSyntaxError(e) => ApiError::MalformedJson(source_text(&e)),
            JsonRejection::MissingJsonContentType(_) => ApiError::UnsupportedMediaType,
            JsonRejection::JsonDataError(e) => {
                let text = e.body_text();
                let message = text
                    .strip_prefix("Failed to deserialize the JSON body into the target type: ")
                    .unwrap_or(&text)
                    .to_string();
                ApiError::Unprocessable {
                    field: field_of(&message),
                    message,
                }
            }
            JsonRejection::BytesRejection(e) => {
                if e.status() == StatusCode::PAYLOAD_TOO_LARGE {
                    ApiError::PayloadTooLarge(limit)
                } else {
                    ApiError::MalformedJson(e.body_text())
                }
            }
            other => {
                if other.status() == StatusCode::PAYLOAD_TOO_LARGE {
                    ApiError::PayloadTooLarge(limit)
                } else {
                    ApiError::MalformedJson(other.body_text())
                }
            }
        }
    }

    /// The problem-details body.
    pub fn details(&self) -> ProblemDetails {
        let status = self.status();
        let (kind, title) = match self {
            ApiError::MalformedJson(_) => ("malformed-json", "Malformed JSON"),
            ApiError::UnsupportedMediaType => ("unsupported-media-type", "Unsupported media type"),
            ApiError::PayloadTooLarge(_) => ("payload-too-large", "Payload too large"),
            ApiError::Unprocessable { .. } => ("invalid-request", "Invalid request"),
            ApiError::Invalid(_) => ("invalid-request", "Invalid request"),
            ApiError::BodyTimeout(_) => ("body-timeout", "Request body timed out"),
            ApiError::Overloaded => ("overloaded", "Service overloaded"),
            ApiError::ShuttingDown => ("shutting-down", "Service shutting down"),
            ApiError::Unauthorized => ("unauthorized", "Unauthorized"),
            ApiError::NotFound => ("not-found", "Not found"),
            ApiError::Internal(_) => ("internal", "Internal server error"),
        };
        let errors = match self {
            ApiError::Invalid(v) => {
                v.0.iter()
                    .map(|e| FieldProblem {
                        field: e.field.clone(),
                        message: e.message.clone(),
                    })
                    .collect()
            }
            ApiError::Unprocessable {
                message,
                field: Some(f),
            } => {
                vec![FieldProblem {
                    field: f.clone(),
                    message: message.clone(),
                }]
            }
            _ => Vec::new(),
        };
        let detail = match self {
            ApiError::Internal(_) => {
                "the server failed to handle the request; it has been logged".to_string()
            }
            other => other.to_string(),
        };
        ProblemDetails {
            kind: format!("https://wheelopt.dev/problems/{kind}"),
            title: title.into(),
            status: status.as_u16(),
            detail,
            errors,
        }
    }
}

/// serde's message without axum's prefix.
fn source_text(e: &dyn std::error::Error) -> String {
    let mut msg = e.to_string();
    let mut src = e.source();
    while let Some(s) = src {
        msg = s.to_string();
        src = s.source();
    }
    msg
}

/// The field named by a serde message (`unknown field `x``, `missing field `x``) or by the path
/// prefix axum puts in front (`start.x: invalid type …`).
fn field_of(message: &str) -> Option<String> {
    let path = message
        .split_once(": ")
        .map(|(p, _)| p)
        .filter(|p| !p.contains(' ') && *p != ".");
    for marker in ["unknown field `", "missing field `"] {
        if let Some(i) = message.find(marker) {
            let rest = &message[i + marker.len()..];
            let name = rest.find('`').map(|j| rest[..j].to_string())?;
            return Some(match path {
                // serde_path_to_error's path already ends at an unknown field…
                Some(p) if marker.starts_with("unknown") => p.to_string(),
                // …but stops at the parent of a missing one.
                Some(p) => format!("{p}.{name}"),
                None => name,
            });
        }
    }
    path.map(str::to_string)
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        if let ApiError::Internal(cause) = &self {
            tracing::error!(%cause, "internal error");
        }
        let body = self.details();
        let mut resp = (
            self.status(),
            serde_json::to_string(&body).unwrap_or_default(),
        )
            .into_response();
        resp.headers_mut().insert(
            header::CONTENT_TYPE,
            HeaderValue::from_static("application/problem+json"),
        );
        if matches!(self, ApiError::Overloaded | ApiError::ShuttingDown) {
            resp.headers_mut()
                .insert(header::RETRY_AFTER, HeaderValue::from_static("1"));
        }
        if matches!(self, ApiError::Unauthorized) {
            resp.headers_mut()
                .insert(header::WWW_AUTHENTICATE, HeaderValue::from_static("Bearer"));
        }
        resp
    }
}
