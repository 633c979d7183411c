//! The HTTP layer: maps requests to reads of the view and to driver commands, and holds no BO
//! logic. Every route is documented in `assets/openapi.json` (served at `/openapi.json`).
//!
//! Errors are JSON `{"error": "message"}` with a status that says whose fault it is: 400
//! malformed JSON, 401 missing token, 404 unknown episode, 409 no such open query (answered
//! already, or the optimizer is running), 413 body too large, 415 not JSON, 421 foreign Host,
//! 422 feedback that does not fit the query, 503 the loop stopped.

use crate::driver::{Command, Rejection, Shared};
use crate::export;
use crate::spec::SessionSpec;
use crate::store::StoreInfo;
use axum::body::Bytes;
use axum::extract::rejection::BytesRejection;
use axum::extract::{DefaultBodyLimit, Path, Request, State};
use axum::http::{header, HeaderMap, HeaderValue, StatusCode};
use axum::middleware::{self, Next};
use axum::response::sse::{Event as SseEvent, KeepAlive, Sse};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use axum::{Json, Router};
use futures_util::stream::{self, Stream, StreamExt};
use ibo_envs::Task;
use ibo_interactive::Feedback;
use serde::Deserialize;
use serde_json::{json, Value};
use std::convert::Infallible;
use std::sync::mpsc;
use std::sync::Arc;
use std::time::Instant;
use tokio::sync::broadcast::error::RecvError;

const INDEX_HTML: &str = include_str!("../assets/index.html");
const APP_JS: &str = include_str!("../assets/app.js");
const STYLE_CSS: &str = include_str!("../assets/style.css");
const OPENAPI_JSON: &str = include_str!("../assets/openapi.json");

/// Name of the cookie that carries the token after the first visit with `?token=`.
pub const TOKEN_COOKIE: &str = "ibo_token";

/// Everything the handlers need.
pub struct App {
    /// The state the driver publishes.
    pub shared: Arc<Shared>,
    /// Answers to the driver.
    pub commands: mpsc::Sender<Command>,
    /// The session's settings.
    pub spec: SessionSpec,
    /// The session file's metadata.
    pub info: StoreInfo,
    /// The task, for rollouts of recorded episodes.
    pub task: Arc<Task>,
    /// `GET /api/session`, built once.
    pub session_info: Value,
    /// Required on every request when set.
    pub token: Option<String>,
    /// Accepted `Host` header names when no token is set (DNS-rebinding guard).
    pub allowed_hosts: Vec<String>,
    /// The port the server listens on (names the token cookie).
    pub port: u16,
}

/// A JSON error response.
fn error(status: StatusCode, message: impl Into<String>) -> Response {
    (status, Json(json!({ "error": message.into() }))).into_response()
}

/// The router with every route, the token/host guard and the body limit (`body_limit` bytes).
pub fn router(app: Arc<App>, body_limit: usize) -> Router {
    Router::new()
        .route("/", get(|| async { asset("text/html; charset=utf-8", INDEX_HTML) }))
        .route("/app.js", get(|| async { asset("text/javascript; charset=utf-8", APP_JS) }))
        .route("/style.css", get(|| async { asset("text/css; charset=utf-8", STYLE_CSS) }))
        .route("/openapi.json", get(|| async { asset("application/json", OPENAPI_JSON) }))
        .route("/api/session", get(session))
        .route("/api/state", get(state))
        .route("/api/events", get(events))
        .route("/api/episodes", get(episodes))
        .route("/api/episodes/{episode}", get(episode))
        .route("/api/episodes/{episode}/rollout", get(rollout))
        .route("/api/answer", post(answer))
        .route("/api/export", get(export_session))
        .fallback(|| async {
            error(StatusCode::NOT_FOUND, "no such route; GET /openapi.json lists the API")
        })
        .method_not_allowed_fallback(|| async {
            error(
                StatusCode::METHOD_NOT_ALLOWED,
                "this route does not take that method; GET /openapi.json lists the API",
            )
        })
        .layer(middleware::from_fn_with_state(app.clone(), guard))
        .layer(middleware::from_fn(security_headers))
        .layer(DefaultBodyLimit::max(body_limit))
        .with_state(app)
}

/// Whether a request is a browser's navigation (it accepts HTML), which gets a page to read
/// rather than JSON.
fn wants_html(headers: &HeaderMap) -> bool {
    headers
        .get(header::ACCEPT)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|accept| accept.contains("text/html"))
}

/// The page a browser shows when it opens the server without its token.
fn token_page() -> Response {
    const PAGE: &str = "<!doctype html><html lang=\"en\"><head><meta charset=\"utf-8\">\
        <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\
        <title>ibo · access token needed</title><link rel=\"icon\" href=\"data:,\"></head>\
        <body style=\"font-family: system-ui, sans-serif; max-width: 40em; margin: 3em auto; \
        padding: 0 1em; line-height: 1.5\"><h1>This ibo server needs its access token</h1>\
        <p>Open the URL that <code>ibo serve</code> printed when it started: it ends in \
        <code>?token=...</code>. Scripts send the header \
        <code>Authorization: Bearer TOKEN</code> instead.</p></body></html>";
    let headers =
        [(header::CONTENT_TYPE, "text/html; charset=utf-8"), (header::CACHE_CONTROL, "no-cache")];
    (StatusCode::UNAUTHORIZED, headers, PAGE).into_response()
}

fn asset(content_type: &'static str, body: &'static str) -> Response {
    let headers = [
        (header::CONTENT_TYPE, content_type),
        (header::CACHE_CONTROL, "no-cache"),
        (header::X_CONTENT_TYPE_OPTIONS, "nosniff"),
    ];
    (headers, body).into_response()
}

/// Headers on every response: the page may not be framed by another site (clickjacking), and
/// no response is sniffed as another type.
async fn security_headers(request: Request, next: Next) -> Response {
    let mut response = next.run(request).await;
    let headers = response.headers_mut();
    headers.insert(
        header::CONTENT_SECURITY_POLICY,
        HeaderValue::from_static("frame-ancestors 'none'"),
    );
    headers.insert(header::X_FRAME_OPTIONS, HeaderValue::from_static("DENY"));
    headers.insert(header::X_CONTENT_TYPE_OPTIONS, HeaderValue::from_static("nosniff"));
    response
}

/// Token check (header, `?token=` or cookie) when a token is set; otherwise a `Host` check so
/// that a web page elsewhere cannot reach the loopback server through DNS rebinding.
async fn guard(State(app): State<Arc<App>>, request: Request, next: Next) -> Response {
    let Some(token) = &app.token else {
        let host = request.headers().get(header::HOST).and_then(|h| h.to_str().ok());
        let name = host.map(host_name).unwrap_or_default();
        if !app.allowed_hosts.iter().any(|h| h.eq_ignore_ascii_case(&name)) {
            return error(
                StatusCode::MISDIRECTED_REQUEST,
                format!(
                    "this server answers only requests for {}; open the URL that `ibo serve` \
                     printed",
                    app.allowed_hosts.join(" or ")
                ),
            );
        }
        return next.run(request).await;
    };
    let headers = request.headers();
    // The scheme is case-insensitive (RFC 9110, 11.1).
    let from_header = headers
        .get(header::AUTHORIZATION)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.trim().split_once(' '))
        .filter(|(scheme, _)| scheme.eq_ignore_ascii_case("bearer"))
        .map(|(_, token)| token.trim().to_string());
    // Cookies are shared by every port of a host (RFC 6265, 8.5): the name carries the port,
    // so that another server on this host never receives this one's token.
    let cookie_name = format!("{TOKEN_COOKIE}_{}", app.port);
    let from_query = request.uri().query().and_then(|q| query_value(q, "token"));
    let from_cookie = headers
        .get_all(header::COOKIE)
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(';'))
        .find_map(|c| c.trim().strip_prefix(&format!("{cookie_name}=")).map(str::to_string));
    let supplied = [&from_header, &from_query, &from_cookie];
    if !supplied.iter().any(|s| s.as_deref().is_some_and(|s| same_secret(s, token))) {
        if wants_html(headers) {
            return token_page();
        }
        return error(
            StatusCode::UNAUTHORIZED,
            "this server needs its access token: open the URL that `ibo serve` printed (it \
             ends in ?token=...), or send the header `Authorization: Bearer TOKEN`",
        );
    }
    let set_cookie = from_query.is_some();
    let mut response = next.run(request).await;
    if set_cookie {
        let cookie = format!("{cookie_name}={token}; Path=/; HttpOnly; SameSite=Strict");
        if let Ok(value) = HeaderValue::from_str(&cookie) {
            response.headers_mut().insert(header::SET_COOKIE, value);
        }
    }
    response
}

/// `host[:port]` or `[v6]:port` to the host name.
fn host_name(host: &str) -> String {
    if let Some(rest) = host.strip_prefix('[') {
        return format!("[{}]", rest.split(']').next().unwrap_or(""));
    }
    host.rsplit_once(':').map_or(host, |(name, _)| name).to_string()
}

/// The (undecoded) value of `key` in a query string; tokens are plain ASCII.
fn query_value(query: &str, key: &str) -> Option<String> {
    query.split('&').find_map(|pair| {
        let (k, v) = pair.split_once('=')?;
        (k == key).then(|| v.to_string())
    })
}

/// Compares without an early exit, so the time does not reveal a matching prefix.
fn same_secret(a: &str, b: &str) -> bool {
    let (a, b) = (a.as_bytes(), b.as_bytes());
    let mut difference = a.len() ^ b.len();
    for i in 0..a.len().max(b.len()) {
        difference |= usize::from(a.get(i).copied().unwrap_or(0) ^ b.get(i).copied().unwrap_or(0));
    }
    difference == 0
}

async fn session(State(app): State<Arc<App>>) -> Response {
    Json(app.session_info.clone()).into_response()
}

fn full_state(app: &App) -> Value {
    let view = app.shared.view.read().expect("view lock");
    json!({ "status": view.status, "history": view.history })
}

async fn state(State(app): State<Arc<App>>) -> Response {
    Json(full_state(&app)).into_response()
}

/// Server-sent events: `state` (the whole state) first, then `status` and `episode` updates;
/// `resync` asks the client to fetch `/api/state` again after it fell behind.
async fn events(
    State(app): State<Arc<App>>,
) -> Sse<impl Stream<Item = Result<SseEvent, Infallible>>> {
    let receiver = app.shared.updates.subscribe();
    let first = SseEvent::default().event("state").data(full_state(&app).to_string());
    let updates = stream::unfold(receiver, |mut receiver| async move {
        let event = match receiver.recv().await {
            Ok(update) => SseEvent::default().event(update.event).data(&*update.data),
            Err(RecvError::Lagged(_)) => SseEvent::default().event("resync").data("{}"),
            Err(RecvError::Closed) => return None,
        };
        Some((Ok(event), receiver))
    });
    Sse::new(stream::once(async { Ok(first) }).chain(updates)).keep_alive(KeepAlive::default())
}

async fn episodes(State(app): State<Arc<App>>) -> Response {
    let view = app.shared.view.read().expect("view lock");
    Json(json!(view.history)).into_response()
}

fn find_row(app: &App, text: &str) -> Result<crate::view::EpisodeRow, Response> {
    let digits = !text.is_empty() && text.bytes().all(|b| b.is_ascii_digit());
    let Ok(index) = text.parse::<usize>() else {
        if digits {
            // A whole number too large for this machine: no such episode has run.
            return Err(error(
                StatusCode::NOT_FOUND,
                format!("episode {text} has not run yet; GET /api/episodes lists them"),
            ));
        }
        return Err(error(
            StatusCode::BAD_REQUEST,
            format!("'{text}' is not an episode number; episodes are 0, 1, 2, ..."),
        ));
    };
    let view = app.shared.view.read().expect("view lock");
    view.history.get(index).cloned().ok_or_else(|| {
        error(
            StatusCode::NOT_FOUND,
            format!(
                "episode {index} has not run yet ({} completed); GET /api/episodes lists them",
                view.history.len()
            ),
        )
    })
}

async fn episode(State(app): State<Arc<App>>, Path(text): Path<String>) -> Response {
    match find_row(&app, &text) {
        Ok(row) => Json(json!(row)).into_response(),
        Err(response) => response,
    }
}

/// Re-runs the episode's rollout (deterministic from its parameters and seed) with its trace.
async fn rollout(State(app): State<Arc<App>>, Path(text): Path<String>) -> Response {
    let row = match find_row(&app, &text) {
        Ok(row) => row,
        Err(response) => return response,
    };
    let task = app.task.clone();
    let (x, seed) = (row.x.clone(), row.seed);
    match tokio::task::spawn_blocking(move || task.evaluate(&x, seed)).await {
        Ok(Ok(rollout)) => Json(json!({
            "episode": row.episode,
            "source": row.source,
            "x": row.x,
            "return": rollout.episode_return,
            "logged_return": row.y,
            "trace": rollout.trace,
        }))
        .into_response(),
        Ok(Err(e)) => error(StatusCode::INTERNAL_SERVER_ERROR, e.to_string()),
        Err(e) => error(StatusCode::INTERNAL_SERVER_ERROR, e.to_string()),
    }
}

/// `POST /api/answer` body.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct AnswerRequest {
    /// The open query's episode (from `status.query.episode`).
    episode: usize,
    feedback: Feedback,
}

const ANSWER_EXAMPLE: &str = r#"{"episode": 25, "feedback": {"kind": "mixture", "x_user": [..one number per parameter..], "preferred": [..one true/false per parameter..]}} or {"episode": 25, "feedback": {"kind": "skip"}}"#;

async fn answer(
    State(app): State<Arc<App>>,
    headers: HeaderMap,
    body: Result<Bytes, BytesRejection>,
) -> Response {
    let received = Instant::now();
    let is_json = headers
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.split(';').next())
        .is_some_and(|media_type| media_type.trim().eq_ignore_ascii_case("application/json"));
    if !is_json {
        return error(
            StatusCode::UNSUPPORTED_MEDIA_TYPE,
            "send the answer as JSON with the header `Content-Type: application/json`",
        );
    }
    let body = match body {
        Ok(body) => body,
        Err(rejection) => {
            let status = rejection.status();
            let message = if status == StatusCode::PAYLOAD_TOO_LARGE {
                "the request body is larger than the server accepts; an answer is a few \
                 hundred bytes"
                    .to_string()
            } else {
                format!("could not read the request body: {rejection}")
            };
            return error(status, message);
        }
    };
    let request: AnswerRequest = match serde_json::from_slice(&body) {
        Ok(request) => request,
        Err(e) => {
            return error(
                StatusCode::BAD_REQUEST,
                format!("the body is not a valid answer ({e}); send e.g. {ANSWER_EXAMPLE}"),
            )
        }
    };
    if let Err(response) = check_open(&app, request.episode) {
        return response;
    }
    let (reply, receive) = tokio::sync::oneshot::channel();
    let command =
        Command::Answer { episode: request.episode, feedback: request.feedback, received, reply };
    if app.commands.send(command).is_err() {
        return error(StatusCode::SERVICE_UNAVAILABLE, "the session has stopped");
    }
    match receive.await {
        Ok(Ok(outcome)) => Json(json!(outcome)).into_response(),
        Ok(Err(Rejection::Conflict(message))) => error(StatusCode::CONFLICT, message),
        Ok(Err(Rejection::Invalid(message))) => error(StatusCode::UNPROCESSABLE_ENTITY, message),
        Ok(Err(Rejection::Unavailable(message))) => error(StatusCode::SERVICE_UNAVAILABLE, message),
        Err(_) => error(StatusCode::SERVICE_UNAVAILABLE, "the session stopped before answering"),
    }
}

/// 409 at once when the view shows no open query for `episode` (the driver checks again).
fn check_open(app: &App, episode: usize) -> Result<(), Response> {
    use crate::view::Phase;
    let status = app.shared.status();
    match &status.phase {
        Phase::Waiting { query } if query.episode == episode => Ok(()),
        Phase::Waiting { query } => Err(error(
            StatusCode::CONFLICT,
            format!(
                "the query of episode {episode} is not open (answered already, or not asked yet); \
                 the open query is episode {}",
                query.episode
            ),
        )),
        Phase::Failed { message } => Err(error(StatusCode::SERVICE_UNAVAILABLE, message.clone())),
        Phase::Finished => Err(error(StatusCode::CONFLICT, "the session is finished")),
        Phase::Starting | Phase::Running { .. } => Err(error(
            StatusCode::CONFLICT,
            format!(
                "no query is open for episode {episode} (it was answered already, or is not \
                 asked yet): the optimizer is running ({} of {} episodes done); wait for the \
                 next query",
                status.completed, status.budget
            ),
        )),
    }
}

async fn export_session(
    State(app): State<Arc<App>>,
    axum::extract::RawQuery(query): axum::extract::RawQuery,
) -> Response {
    let formats: Vec<String> = query
        .as_deref()
        .unwrap_or("")
        .split('&')
        .filter_map(|pair| pair.split_once('=').or(Some((pair, ""))))
        .filter(|(key, _)| *key == "format")
        .map(|(_, value)| value.to_string())
        .collect();
    if formats.len() > 1 {
        return error(StatusCode::BAD_REQUEST, "give format once: ?format=json or ?format=csv");
    }
    let format = formats.into_iter().next().unwrap_or_else(|| "json".into());
    let view = app.shared.view.read().expect("view lock");
    match format.as_str() {
        "json" => Json(export::json(&app.spec, &app.info, &view.events)).into_response(),
        "csv" => (
            [(header::CONTENT_TYPE, "text/csv; charset=utf-8")],
            export::csv(&app.spec, &view.events),
        )
            .into_response(),
        other => error(
            StatusCode::BAD_REQUEST,
            format!("unknown export format '{other}'; use ?format=json or ?format=csv"),
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn host_names_and_secrets() {
        assert_eq!(host_name("127.0.0.1:8080"), "127.0.0.1");
        assert_eq!(host_name("localhost"), "localhost");
        assert_eq!(host_name("[::1]:80"), "[::1]");
        assert!(same_secret("abc", "abc"));
        assert!(!same_secret("abc", "abd") && !same_secret("abc", "abcd") && !same_secret("", "a"));
        assert_eq!(query_value("a=1&token=xyz", "token").as_deref(), Some("xyz"));
    }
}
