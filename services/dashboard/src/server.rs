//! `dom serve dashboard`: the Zenoh side (typed subscribers and a liveliness subscriber, no
//! publisher) and the HTTP side (axum: the page, its script and style, `/state` and the
//! Server-Sent Events stream `/events`).
//!
//! The dashboard is read-only: it declares no publisher, no queryable and sends no query; the
//! only thing it puts on Zenoh is its own liveliness token. Its HTTP routes are GET only.

use crate::state::{Cursor, DashState};
use axum::http::{header, StatusCode};
use axum::response::sse::{Event, KeepAlive, Sse};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use axum::Router;
use dom_proto::msg::{
    EePathPlan, Observation, PerceptionState, RegulationStatus, SceneSpec, TaskPlan,
    VelocityCommand,
};
use dom_runtime::{Node, RuntimeError, ServeError, Shutdown};
use futures_util::stream::Stream;
use std::convert::Infallible;
use std::net::SocketAddr;
use std::sync::{Arc, Mutex};
use std::time::Duration;
use zenoh::sample::SampleKind;

/// How often a client is sent what changed, at most.
pub const PUSH_PERIOD: Duration = Duration::from_millis(100);

const INDEX_HTML: &str = include_str!("../assets/index.html");
const APP_JS: &str = include_str!("../assets/app.js");
const STYLE_CSS: &str = include_str!("../assets/style.css");

/// What the dashboard shows before any message arrives.
#[derive(Clone, Debug, Default)]
pub struct DashboardOptions {
    /// A scene to draw until one arrives on `plant/scene` (e.g. from `--scenario`).
    pub scene: Option<SceneSpec>,
}

type Shared = Arc<Mutex<DashState>>;

fn lock(s: &Shared) -> std::sync::MutexGuard<'_, DashState> {
    s.lock().unwrap_or_else(|p| p.into_inner())
}

#[derive(Clone)]
struct App {
    state: Shared,
    shutdown: Shutdown,
}

/// The HTTP routes of the dashboard over `state` (GET only).
fn router(app: App) -> Router {
    Router::new()
        .route(
            "/",
            get(|| async { page(INDEX_HTML, "text/html; charset=utf-8") }),
        )
        .route(
            "/app.js",
            get(|| async { page(APP_JS, "text/javascript; charset=utf-8") }),
        )
        .route(
            "/style.css",
            get(|| async { page(STYLE_CSS, "text/css; charset=utf-8") }),
        )
        .route("/state", get(state_json))
        .route("/events", get(events))
        .with_state(app)
}

fn page(body: &'static str, mime: &'static str) -> Response {
    ([(header::CONTENT_TYPE, mime)], body).into_response()
}

async fn state_json(axum::extract::State(app): axum::extract::State<App>) -> Response {
    let v = lock(&app.state).delta(&mut Cursor::default());
    match v {
        Some(v) => ([(header::CONTENT_TYPE, "application/json")], v.to_string()).into_response(),
        None => StatusCode::NO_CONTENT.into_response(),
    }
}

async fn events(
    axum::extract::State(app): axum::extract::State<App>,
) -> Sse<impl Stream<Item = Result<Event, Infallible>>> {
    let stream = futures_util::stream::unfold(
        (app, Cursor::default(), true),
        |(app, mut cursor, first)| async move {
            if !first {
                tokio::select! {
                    _ = tokio::time::sleep(PUSH_PERIOD) => {}
                    _ = app.shutdown.wait() => return None,
                }
            }
            loop {
                if app.shutdown.is_triggered() {
                    return None;
                }
                let delta = lock(&app.state).delta(&mut cursor);
                if let Some(d) = delta {
                    let ev = Event::default().event("update").data(d.to_string());
                    return Some((Ok::<Event, Infallible>(ev), (app, cursor, false)));
                }
                tokio::select! {
                    _ = tokio::time::sleep(PUSH_PERIOD) => {}
                    _ = app.shutdown.wait() => return None,
                }
            }
        },
    );
    Sse::new(stream).keep_alive(KeepAlive::default())
}

fn zenoh_err(e: zenoh::Error) -> ServeError {
    ServeError::Runtime(RuntimeError::Zenoh(e))
}

/// Serves the dashboard of `node`'s rig on `listener` until `shutdown` fires.
///
/// Fails when the subscribers cannot be declared or the HTTP server fails; bad messages are
/// refused by the typed subscribers, counted and shown on the page.
pub async fn serve(
    node: &Node,
    listener: tokio::net::TcpListener,
    opts: DashboardOptions,
    shutdown: Shutdown,
) -> Result<(), ServeError> {
    let keys = node.keys().clone();
    let state: Shared = Arc::new(Mutex::new(DashState::new(keys.rig())));
    if let Some(s) = opts.scene {
        lock(&state).on_scene(s);
    }
    let mut scene = node.subscriber::<SceneSpec>(keys.scene()).await?;
    let mut plan = node.subscriber::<TaskPlan>(keys.regulation_plan()).await?;
    let mut status = node
        .subscriber::<RegulationStatus>(keys.regulation_status())
        .await?;
    let mut perception = node
        .subscriber::<PerceptionState>(keys.perception_state())
        .await?;
    let mut observation = node.subscriber::<Observation>(keys.observation()).await?;
    let mut ee_path = node
        .subscriber::<EePathPlan>(keys.regulation_ee_path())
        .await?;
    let mut command = node
        .subscriber::<VelocityCommand>(keys.velocity_command())
        .await?;
    let alive_state = state.clone();
    let alive_keys = keys.clone();
    let alive = node
        .session()
        .liveliness()
        .declare_subscriber(keys.alive_all())
        .history(true)
        .callback(move |s| {
            if let Some(service) = alive_keys.service_of_alive(s.key_expr().as_str()) {
                lock(&alive_state).on_liveliness(service.as_str(), s.kind() == SampleKind::Put);
            }
        })
        .await
        .map_err(zenoh_err)?;
    let addr = listener
        .local_addr()
        .map_err(|e| ServeError::setup(dom_proto::keys::Service::Dashboard, e))?;
    let app = App {
        state: state.clone(),
        shutdown: shutdown.clone(),
    };
    let stop = shutdown.clone();
    let http = tokio::spawn(async move {
        axum::serve(listener, router(app))
            .with_graceful_shutdown(async move { stop.wait().await })
            .await
    });
    node.announce().await?;
    tracing::info!(rig = keys.rig(), "dashboard at http://{addr}/");
    let stats = node.stats().clone();
    loop {
        tokio::select! {
            _ = shutdown.wait() => break,
            r = scene.recv() => match r { Some(r) => lock(&state).on_scene(r.msg.body), None => break },
            r = plan.recv() => match r { Some(r) => lock(&state).on_plan(r.msg.body), None => break },
            r = ee_path.recv() => match r { Some(r) => lock(&state).on_ee_path(r.msg.body), None => break },
            r = status.recv() => match r {
                Some(r) => lock(&state).on_status(r.msg.body, r.msg.stamp_ns),
                None => break,
            },
            r = perception.recv() => match r { Some(r) => lock(&state).on_perception(r.msg.body), None => break },
            r = observation.recv() => match r { Some(r) => lock(&state).on_observation(r.msg.body), None => break },
            r = command.recv() => match r { Some(r) => lock(&state).on_command(&r.msg.body), None => break },
            _ = tokio::time::sleep(Duration::from_millis(250)) => {}
        }
        let n = stats.rejected_total();
        lock(&state).set_rejected(n);
    }
    shutdown.trigger();
    let _ = alive.undeclare().await;
    match tokio::time::timeout(Duration::from_secs(5), http).await {
        Ok(Ok(Ok(()))) => Ok(()),
        Ok(Ok(Err(e))) => Err(ServeError::failed(dom_proto::keys::Service::Dashboard, e)),
        Ok(Err(e)) => Err(ServeError::failed(dom_proto::keys::Service::Dashboard, e)),
        Err(_) => {
            tracing::warn!("the dashboard's HTTP server did not stop within 5 s");
            Ok(())
        }
    }
}

/// Binds the dashboard's address (e.g. `127.0.0.1:8090`; port 0 picks a free one).
pub async fn bind(addr: SocketAddr) -> Result<tokio::net::TcpListener, ServeError> {
    tokio::net::TcpListener::bind(addr)
        .await
        .map_err(|e| ServeError::setup(dom_proto::keys::Service::Dashboard, e))
}
