//! The WebSocket at `/ws`: live queries and guide evaluations for the page,
//! and the training jobs' progress and model changes pushed to every client.
//!
//! Client messages are JSON text: `{"type": "query", "id": n, ...}` with the
//! fields of `POST /api/query`, or `{"type": "guide", "id": n, ...}` with
//! those of `POST /api/guide` (the connection is the guide session: it
//! follows the mode its device is in, [`super::session`]). Answers carry the same `type` and `id`; a
//! request the API would reject gets `{"type": "error", "id": n, "error":
//! ...}` and the connection stays open. A frame that is not JSON text, not
//! an object with a known `type`, over [`MAX_MESSAGE`] bytes, or beyond the
//! rate limit closes that connection (only).

use super::app::AppState;
use super::error::ApiError;
use super::guide::{do_guide, GuideReq};
use super::query::{do_query, QueryReq};
use super::session::GuideSession;
use axum::extract::ws::{CloseFrame, Message, WebSocket, WebSocketUpgrade};
use axum::extract::State;
use axum::response::Response;
use serde_json::{json, Value};
use std::sync::Arc;
use std::time::Instant;

/// Largest WebSocket message (and frame) accepted from a client.
pub const MAX_MESSAGE: usize = 64 * 1024;
/// Sustained messages per second a client may send.
pub const RATE: f64 = 200.0;
/// Burst of messages above the sustained rate.
pub const BURST: f64 = 400.0;

/// `GET /ws`
pub async fn upgrade(ws: WebSocketUpgrade, State(st): State<Arc<AppState>>) -> Response {
    ws.max_message_size(MAX_MESSAGE)
        .max_frame_size(MAX_MESSAGE)
        .on_upgrade(move |socket| session(socket, st))
}

/// A token bucket.
struct Bucket {
    tokens: f64,
    last: Instant,
}

impl Bucket {
    fn take(&mut self) -> bool {
        let now = Instant::now();
        self.tokens = (self.tokens + now.duration_since(self.last).as_secs_f64() * RATE).min(BURST);
        self.last = now;
        if self.tokens >= 1.0 {
            self.tokens -= 1.0;
            true
        } else {
            false
        }
    }
}

async fn close(mut socket: WebSocket, code: u16, reason: &str) {
    let _ = socket
        .send(Message::Text(
            json!({"type": "error", "error": reason}).to_string().into(),
        ))
        .await;
    let _ = socket
        .send(Message::Close(Some(CloseFrame {
            code,
            reason: reason.to_string().into(),
        })))
        .await;
}

/// Answer one client message; `Err` closes the connection.
fn answer(st: &AppState, guide: &mut GuideSession, text: &str) -> Result<Value, String> {
    let mut v: Value = serde_json::from_str(text).map_err(|e| format!("not JSON: {e}"))?;
    let obj = v
        .as_object_mut()
        .ok_or_else(|| "a message must be a JSON object".to_string())?;
    let kind = match obj.remove("type") {
        Some(Value::String(s)) => s,
        _ => return Err("a message needs \"type\": \"query\" or \"guide\"".into()),
    };
    let id = obj.remove("id").unwrap_or(Value::Null);
    if !(id.is_null() || id.is_u64() || id.is_string()) {
        return Err("\"id\" must be a number or a string".into());
    }
    let reply = |r: Result<Value, ApiError>| match r {
        Ok(mut body) => {
            body["type"] = json!(kind);
            body["id"] = id.clone();
            body
        }
        Err(e) => json!({"type": "error", "id": id, "error": e.message}),
    };
    let body = Value::Object(std::mem::take(obj));
    match kind.as_str() {
        "query" => Ok(reply(
            serde_json::from_value::<QueryReq>(body)
                .map_err(|e| ApiError::bad(format!("invalid request: {e}")))
                .and_then(|q| do_query(st, &q))
                .map(|r| serde_json::to_value(r).expect("serializable")),
        )),
        "guide" => Ok(reply(
            serde_json::from_value::<GuideReq>(body)
                .map_err(|e| ApiError::bad(format!("invalid request: {e}")))
                .and_then(|g| do_guide(st, &g, Some(&mut *guide)))
                .map(|r| serde_json::to_value(r).expect("serializable")),
        )),
        other => Err(format!(
            "unknown message type {other:?}; use \"query\" or \"guide\""
        )),
    }
}

async fn session(mut socket: WebSocket, st: Arc<AppState>) {
    let mut events = st.jobs.events.subscribe();
    // The connection's guide session: the mode its device is in.
    let mut guide = GuideSession::new();
    let mut bucket = Bucket {
        tokens: BURST,
        last: Instant::now(),
    };
    loop {
        tokio::select! {
            msg = socket.recv() => {
                let msg = match msg {
                    Some(Ok(m)) => m,
                    // A protocol error (e.g. an oversized frame) or the end.
                    Some(Err(_)) | None => return,
                };
                let text = match msg {
                    Message::Text(t) => t,
                    Message::Ping(_) | Message::Pong(_) => continue,
                    Message::Close(_) => return,
                    Message::Binary(_) => {
                        return close(socket, 1003, "binary messages are not accepted; send JSON text").await;
                    }
                };
                if !bucket.take() {
                    return close(socket, 1008, &format!("more than {RATE} messages per second")).await;
                }
                match answer(&st, &mut guide, text.as_str()) {
                    Ok(v) => {
                        if socket.send(Message::Text(v.to_string().into())).await.is_err() {
                            return;
                        }
                    }
                    Err(reason) => return close(socket, 1007, &reason).await,
                }
            }
            ev = events.recv() => {
                match ev {
                    Ok(text) => {
                        if socket.send(Message::Text(text.into())).await.is_err() {
                            return;
                        }
                    }
                    Err(tokio::sync::broadcast::error::RecvError::Lagged(_)) => continue,
                    Err(_) => {}
                }
            }
        }
    }
}
