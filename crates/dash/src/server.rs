//! The server: axum on a thread of its own, at idle priority, so the hunt loop never waits on it. The
//! loop hands each tick over with a non-blocking `try_send` to the hub (`hub.rs`), which fans it out to
//! the viewers; `access.rs` decides who may see it.

use std::net::{SocketAddr, TcpListener};
use std::path::PathBuf;
use std::sync::{Arc, Condvar, Mutex, PoisonError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use axum::Router;
use axum::extract::ws::{Utf8Bytes, WebSocketUpgrade};
use axum::extract::{Path as UrlPath, State};
use axum::http::{StatusCode, header};
use axum::middleware;
use axum::response::{Html, IntoResponse, Response};
use axum::routing::get;
use axum::serve::ListenerExt;
use bytes::Bytes;
use tokio::sync::{mpsc, oneshot};

use crate::access::{bind, check_token};
use crate::basemap::Basemap;
use crate::frame::{self, EndJson, EventJson, HelloParts, Setup, TickMeta, TickView};
use crate::hub::{Hub, HubMsg, MAX_VIEWER_MESSAGE_BYTES, viewer};

/// The page, compiled in: the field has no internet.
const PAGE: &str = include_str!("../static/index.html");

/// The kernel's send buffer per viewer. Small on purpose: a stale map is worse than a dropped one, and
/// fifty phones must not hold megabytes each.
pub const SEND_BUFFER_BYTES: usize = 256 * 1024;
/// Ticks the loop may hand over before the hub has taken them; beyond that a tick is not shown (and
/// counted), never waited for.
const HUB_QUEUE: usize = 256;

/// Where and how to serve.
#[derive(Debug, Clone, Default)]
pub struct DashConfig {
    /// `HOST:PORT`; port 0 picks a free one.
    pub bind: String,
    /// Required on every request when set; required to bind beyond loopback.
    pub token: Option<String>,
    /// An MBTiles file of raster tiles.
    pub basemap: Option<PathBuf>,
}

#[derive(Debug, thiserror::Error)]
pub enum DashError {
    #[error("{bind:?}: expected HOST:PORT, e.g. 127.0.0.1:8080 ({why})")]
    Address { bind: String, why: String },
    #[error(
        "{bind}: serving the live map beyond this machine (not loopback) needs a token, so that only your team can see it: add --dash-token T"
    )]
    NeedsToken { bind: String },
    #[error(
        "--dash-token: expected at least 8 characters from A-Z a-z 0-9 . _ ~ - (it goes in the page's address)"
    )]
    BadToken,
    #[error("cannot listen on {addr}: {source}")]
    Bind { addr: SocketAddr, source: std::io::Error },
    #[error(transparent)]
    Basemap(#[from] crate::basemap::BasemapError),
    #[error("starting the dashboard's thread: {0}")]
    Thread(std::io::Error),
}

/// What the server has seen; for the operator's closing line and for tests.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Stats {
    /// Viewers connected now.
    pub viewers: usize,
    /// Viewers that ever connected.
    pub joined: u64,
    /// Viewers dropped for falling behind.
    pub dropped_slow: u64,
    /// Messages from viewers that were not a valid request (ignored).
    pub ignored_messages: u64,
    /// Belief frames sent to the hub (live) or recorded (replay).
    pub frames: u64,
    /// Ticks the loop handed over that the hub had no room for (not shown; never waited for).
    pub ticks_not_shown: u64,
    /// The last belief frame's size, bytes.
    pub last_frame_bytes: usize,
}

/// `Stats` behind a lock, with a condition variable so a test can wait for a count without sleeping.
/// The one count the loop's thread keeps is an atomic: the loop never takes a lock the
/// idle-priority server might hold.
#[derive(Default)]
pub(crate) struct StatsCell {
    stats: Mutex<Stats>,
    changed: Condvar,
    ticks_not_shown: std::sync::atomic::AtomicU64,
}

impl StatsCell {
    pub(crate) fn update(&self, f: impl FnOnce(&mut Stats)) {
        f(&mut self.stats.lock().unwrap_or_else(PoisonError::into_inner));
        self.changed.notify_all();
    }

    fn get(&self) -> Stats {
        let mut stats = *self.stats.lock().unwrap_or_else(PoisonError::into_inner);
        stats.ticks_not_shown = self.ticks_not_shown.load(std::sync::atomic::Ordering::Relaxed);
        stats
    }
}

/// A hunt recorded for replay: every tick's frame, built with the same encoder as a live one.
pub struct Recording {
    /// Where the hunt's frame sits on the Earth (the ticks' lat/lon).
    frame: Option<foxhunt_core::LocalFrame>,
    ticks: Vec<TickMeta>,
    frames: Vec<Bytes>,
    events: Vec<EventJson>,
    end: Option<EndJson>,
}

impl Recording {
    pub fn new(frame: Option<foxhunt_core::LocalFrame>) -> Self {
        Self { frame, ticks: Vec::new(), frames: Vec::new(), events: Vec::new(), end: None }
    }

    pub fn push_tick(&mut self, view: &TickView<'_>) {
        let meta = TickMeta::of(view, self.frame.as_ref());
        let json = serde_json::to_string(&meta).expect("a tick holds only numbers and strings");
        self.frames.push(frame::encode(&json, view.belief.mass()));
        self.ticks.push(meta);
    }

    pub fn push_event(&mut self, t_s: f64, kind: &str, text: &str) {
        self.events.push(EventJson::new(t_s, kind, text));
    }

    /// The hunt's end, with the square its verdict claimed (the journal's `claim`), if any.
    pub fn set_end(&mut self, t_s: f64, end: &str, claim: Option<&foxhunt_core::Square>) {
        self.end = Some(EndJson::new(t_s, end, claim, self.frame.as_ref()));
    }

    pub fn len(&self) -> usize {
        self.frames.len()
    }

    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }
}

/// The running dashboard. Dropping it stops the server.
pub struct Dashboard {
    local_addr: SocketAddr,
    token: Option<String>,
    hub: mpsc::Sender<HubMsg>,
    /// Mass buffers the hub has finished with, reused so that handing a tick over copies into memory
    /// already mapped (a fresh 460 kB buffer a tick costs page faults on the loop's thread).
    spare: Mutex<std::sync::mpsc::Receiver<Vec<f64>>>,
    frame: Option<foxhunt_core::LocalFrame>,
    stats: Arc<StatsCell>,
    shutdown: Option<oneshot::Sender<()>>,
    thread: Option<JoinHandle<()>>,
}

impl Dashboard {
    /// Serves the live map of a hunt that is about to start.
    pub fn start(config: &DashConfig, setup: Setup) -> Result<Self, DashError> {
        Self::serve(config, setup, None)
    }

    /// Serves a recorded hunt, with a time slider.
    pub fn replay(config: &DashConfig, setup: Setup, recording: Recording) -> Result<Self, DashError> {
        Self::serve(config, setup, Some(recording))
    }

    fn serve(config: &DashConfig, setup: Setup, recording: Option<Recording>) -> Result<Self, DashError> {
        let listener = bind(config)?;
        let local_addr = listener.local_addr().map_err(DashError::Thread)?;
        let basemap = config.basemap.as_deref().map(Basemap::open).transpose()?.map(Arc::new);
        let stats = Arc::new(StatsCell::default());
        let (hub_tx, hub_rx) = mpsc::channel(HUB_QUEUE);
        let (spare_tx, spare_rx) = std::sync::mpsc::channel();
        let (shutdown_tx, shutdown_rx) = oneshot::channel();
        let frame = setup.frame;
        let replay = recording.map(|r| {
            stats.update(|s| {
                s.frames = r.frames.len() as u64;
                s.last_frame_bytes = r.frames.last().map_or(0, Bytes::len);
            });
            let hello = HelloParts {
                setup: &setup,
                replay: true,
                basemap: basemap.as_deref().map(Basemap::info),
                ticks: &r.ticks,
                events: &r.events,
                end: r.end.as_ref(),
            }
            .to_json();
            Arc::new(Replay { hello: hello.into(), frames: r.frames })
        });
        let hub = Hub::new(setup, basemap.as_deref().map(|b| b.info().clone()), stats.clone(), spare_tx);
        let app = AppState {
            hub: hub_tx.clone(),
            replay,
            basemap,
            token: config.token.clone().map(Arc::from),
            stats: stats.clone(),
        };
        let thread = std::thread::Builder::new()
            .name("dashboard".into())
            .spawn(move || run(listener, app, hub, hub_rx, shutdown_rx))
            .map_err(DashError::Thread)?;
        Ok(Self {
            local_addr,
            token: config.token.clone(),
            hub: hub_tx,
            spare: Mutex::new(spare_rx),
            frame,
            stats,
            shutdown: Some(shutdown_tx),
            thread: Some(thread),
        })
    }

    pub fn local_addr(&self) -> SocketAddr {
        self.local_addr
    }

    /// The page's address, with the token when there is one.
    pub fn url(&self) -> String {
        let token = self.token.as_ref().map_or(String::new(), |t| format!("?token={t}"));
        format!("http://{}/{token}", self.local_addr)
    }

    /// Hands one tick to the dashboard. Never blocks: when the hub is behind, the tick is not shown
    /// (and counted).
    pub fn publish_tick(&self, view: &TickView<'_>) {
        let meta = TickMeta::of(view, self.frame.as_ref());
        let mut mass = self.spare.try_lock().ok().and_then(|spare| spare.try_recv().ok()).unwrap_or_default();
        mass.clear();
        mass.extend_from_slice(view.belief.mass());
        self.offer(HubMsg::Tick(Box::new((meta, mass))));
    }

    /// An event (failsafe, mode change, a refused observation), as printed.
    pub fn publish_event(&self, t_s: f64, kind: &str, text: &str) {
        self.offer(HubMsg::Event(EventJson::new(t_s, kind, text)));
    }

    /// The hunt's end, with the square its verdict claimed (`Hunt::claimed_square`), if any: the
    /// page shows the final state as final, and the claim as the estimate.
    pub fn publish_end(&self, t_s: f64, end: &str, claim: Option<&foxhunt_core::Square>) {
        self.offer(HubMsg::End(EndJson::new(t_s, end, claim, self.frame.as_ref())));
    }

    fn offer(&self, msg: HubMsg) {
        if self.hub.try_send(msg).is_err() {
            self.stats.ticks_not_shown.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        }
    }

    pub fn stats(&self) -> Stats {
        self.stats.get()
    }

    /// Waits until `done` holds for the stats, or `timeout` passes; returns the last stats seen.
    pub fn wait_for(&self, done: impl Fn(&Stats) -> bool, timeout: Duration) -> Result<Stats, Stats> {
        let deadline = Instant::now() + timeout;
        let mut stats = self.stats.stats.lock().unwrap_or_else(PoisonError::into_inner);
        while !done(&stats) {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                drop(stats);
                return Err(self.stats.get());
            }
            stats = self.stats.changed.wait_timeout(stats, left).unwrap_or_else(PoisonError::into_inner).0;
        }
        drop(stats);
        Ok(self.stats.get())
    }
}

impl Drop for Dashboard {
    fn drop(&mut self) {
        if let Some(tx) = self.shutdown.take() {
            let _ = tx.send(());
        }
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

pub(crate) struct Replay {
    pub(crate) hello: Utf8Bytes,
    pub(crate) frames: Vec<Bytes>,
}

#[derive(Clone)]
pub(crate) struct AppState {
    pub(crate) hub: mpsc::Sender<HubMsg>,
    pub(crate) replay: Option<Arc<Replay>>,
    basemap: Option<Arc<Basemap>>,
    token: Option<Arc<str>>,
    pub(crate) stats: Arc<StatsCell>,
}

fn run(
    listener: TcpListener,
    app: AppState,
    hub: Hub,
    hub_rx: mpsc::Receiver<HubMsg>,
    shutdown: oneshot::Receiver<()>,
) {
    idle_priority();
    let runtime = match tokio::runtime::Builder::new_current_thread().enable_all().build() {
        Ok(rt) => rt,
        Err(e) => {
            tracing::error!("the dashboard could not start its runtime: {e}");
            return;
        }
    };
    runtime.block_on(async move {
        let listener = match tokio::net::TcpListener::from_std(listener) {
            Ok(l) => l,
            Err(e) => {
                tracing::error!("the dashboard could not listen: {e}");
                return;
            }
        };
        let listener = listener.tap_io(|tcp| {
            let _ = tcp.set_nodelay(true);
            let _ = socket2::SockRef::from(&*tcp).set_send_buffer_size(SEND_BUFFER_BYTES);
        });
        tokio::spawn(hub.run(hub_rx));
        let token = app.token.clone();
        let router = Router::new()
            .route("/", get(page))
            .route("/ws", get(websocket))
            .route("/tiles/{z}/{x}/{y}", get(tile))
            .layer(middleware::from_fn_with_state(token, check_token))
            .with_state(app);
        tokio::select! {
            result = axum::serve(listener, router) => {
                if let Err(e) = result {
                    tracing::error!("the dashboard stopped: {e}");
                }
            }
            _ = shutdown => {}
        }
    });
    // Open WebSockets are cut rather than waited for: the process is ending.
    runtime.shutdown_timeout(Duration::from_millis(200));
}

/// The dashboard's thread runs only when nothing else wants the CPU (Linux `SCHED_IDLE`): on a one- or
/// two-core companion computer, encoding a frame must never delay the hunt loop or the radio. A map
/// that lags under full load is the right trade; a hunt that lags is not.
fn idle_priority() {
    #[cfg(target_os = "linux")]
    {
        use thread_priority::{
            NormalThreadSchedulePolicy, ThreadPriority, ThreadSchedulePolicy, set_thread_priority_and_policy,
            thread_native_id,
        };
        let idle = ThreadSchedulePolicy::Normal(NormalThreadSchedulePolicy::Idle);
        if let Err(e) = set_thread_priority_and_policy(thread_native_id(), ThreadPriority::Min, idle) {
            tracing::warn!("the dashboard runs at normal priority ({e:?})");
        }
    }
}

async fn page() -> Html<&'static str> {
    Html(PAGE)
}

async fn tile(State(app): State<AppState>, UrlPath((z, x, y)): UrlPath<(u8, u32, String)>) -> Response {
    // Web maps ask for `{y}.png`; accept the row with or without an extension.
    let y = y.split('.').next().and_then(|y| y.parse::<u32>().ok());
    let (Some(basemap), Some(y)) = (app.basemap, y) else {
        return StatusCode::NOT_FOUND.into_response();
    };
    match basemap.tile(z, x, y) {
        Ok(Some(bytes)) => ([(header::CONTENT_TYPE, basemap.content_type())], bytes).into_response(),
        Ok(None) => StatusCode::NOT_FOUND.into_response(),
        Err(e) => {
            tracing::warn!("basemap tile {z}/{x}/{y}: {e}");
            StatusCode::INTERNAL_SERVER_ERROR.into_response()
        }
    }
}

async fn websocket(State(app): State<AppState>, upgrade: WebSocketUpgrade) -> Response {
    upgrade
        .max_message_size(MAX_VIEWER_MESSAGE_BYTES)
        .max_frame_size(MAX_VIEWER_MESSAGE_BYTES)
        .on_upgrade(move |socket| viewer(socket, app))
}
