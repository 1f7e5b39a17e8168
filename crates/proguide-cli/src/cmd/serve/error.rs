//! The workbench's error type and JSON request bodies: below every part of
//! the server (the API, the WebSocket, sessions, jobs), which all return it.

use axum::body::Bytes;
use axum::extract::{FromRequest, Request};
use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde::de::DeserializeOwned;
use serde_json::{json, Value};

/// Largest accepted request body (HTTP) and WebSocket message.
pub const MAX_BODY: usize = 1 << 20;

/// An API error: a status and one line of text.
#[derive(Debug)]
pub struct ApiError {
    /// HTTP status (4xx for the caller's mistakes).
    pub status: StatusCode,
    /// One line.
    pub message: String,
}

impl ApiError {
    /// 400 Bad Request.
    pub fn bad(message: impl Into<String>) -> ApiError {
        ApiError {
            status: StatusCode::BAD_REQUEST,
            message: message.into(),
        }
    }
    /// 404 Not Found.
    pub fn not_found(message: impl Into<String>) -> ApiError {
        ApiError {
            status: StatusCode::NOT_FOUND,
            message: message.into(),
        }
    }
    /// 409 Conflict.
    pub fn conflict(message: impl Into<String>) -> ApiError {
        ApiError {
            status: StatusCode::CONFLICT,
            message: message.into(),
        }
    }
    /// 500 (a failure of the server, not of the request).
    pub fn internal(message: impl Into<String>) -> ApiError {
        ApiError {
            status: StatusCode::INTERNAL_SERVER_ERROR,
            message: message.into(),
        }
    }
    /// The JSON body `{"error": ...}`.
    pub fn body(&self) -> Value {
        json!({ "error": self.message.replace('\n', " ") })
    }
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        (self.status, Json(self.body())).into_response()
    }
}

/// A JSON request body of type `T`, parsed with our error messages: 413 over
/// 1 MiB, 400 for invalid JSON, unknown fields or wrong types.
pub struct Body<T>(pub T);

impl<S: Send + Sync, T: DeserializeOwned> FromRequest<S> for Body<T> {
    type Rejection = ApiError;

    async fn from_request(req: Request, state: &S) -> Result<Self, Self::Rejection> {
        let bytes = Bytes::from_request(req, state).await.map_err(|r| {
            if r.status() == StatusCode::PAYLOAD_TOO_LARGE {
                ApiError {
                    status: StatusCode::PAYLOAD_TOO_LARGE,
                    message: format!("request body over {} bytes (1 MiB)", MAX_BODY),
                }
            } else {
                ApiError::bad(format!("reading the request body: {}", r.body_text()))
            }
        })?;
        parse(&bytes).map(Body)
    }
}

/// Parse a JSON request (also used for WebSocket messages).
pub fn parse<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, ApiError> {
    if bytes.len() > MAX_BODY {
        return Err(ApiError {
            status: StatusCode::PAYLOAD_TOO_LARGE,
            message: format!("request body over {} bytes (1 MiB)", MAX_BODY),
        });
    }
    serde_json::from_slice(bytes).map_err(|e| ApiError::bad(format!("invalid request: {e}")))
}
