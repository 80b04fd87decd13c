//! The live state and its viewers: one hub task keeps what a late viewer needs and offers every
//! message to each viewer's own short queue with `try_send`; a viewer whose queue is full has fallen
//! behind and is dropped with close code 4008 rather than let it hold anything up. Each viewer's task
//! drains its queue into its socket and reads what the page sends (a replay's seeks).

use std::sync::Arc;
use std::time::Duration;

use axum::extract::ws::{CloseFrame, Message, WebSocket};
use bytes::Bytes;
use futures_util::{SinkExt, StreamExt};
use serde::Deserialize;
use tokio::sync::{mpsc, oneshot};

use crate::frame::{self, EndJson, EventJson, HelloParts, Setup, TickMeta};
use crate::server::{AppState, StatsCell};

/// Messages a viewer may have waiting before it counts as too slow. With the socket's own buffer
/// (`SEND_BUFFER_BYTES`) this is several seconds of ticks at 1 Hz: a phone that briefly loses the
/// hotspot catches up; one that stays away is dropped.
pub const VIEWER_QUEUE: usize = 8;

/// The close code a dropped slow viewer gets.
pub const CLOSE_TOO_SLOW: u16 = 4008;

/// How long a dropped viewer is given to take its close frame.
const CLOSE_GRACE: Duration = Duration::from_secs(20);

/// The biggest message a viewer may send (a seek is a few bytes); a bigger one closes its socket.
pub const MAX_VIEWER_MESSAGE_BYTES: usize = 4096;

/// One viewer: its queue is filled by the hub (live) or by its own seeks (replay) and drained into the
/// socket; what it sends is read, and anything but a seek is ignored.
pub(crate) async fn viewer(socket: WebSocket, app: AppState) {
    let (queue_tx, mut queue) = mpsc::channel::<Message>(VIEWER_QUEUE);
    let (kick_tx, mut kicked) = oneshot::channel::<()>();
    // In replay nobody kicks; the sender lives as long as the viewer so the writer never sees it gone.
    let mut _unused_kick = None;
    match &app.replay {
        Some(replay) => {
            _unused_kick = Some(kick_tx);
            let _ = queue_tx.try_send(Message::Text(replay.hello.clone()));
            app.stats.update(|s| {
                s.viewers += 1;
                s.joined += 1;
            });
        }
        None => {
            if app.hub.send(HubMsg::Join { queue: queue_tx.clone(), kick: kick_tx }).await.is_err() {
                return;
            }
        }
    }
    let leave = queue_tx.clone();
    let (mut sink, mut stream) = socket.split();
    let reader = {
        let (app, queue_tx) = (app.clone(), queue_tx);
        async move {
            while let Some(Ok(msg)) = stream.next().await {
                match msg {
                    Message::Text(text) => {
                        if !answer(&app, &queue_tx, text.as_str()) {
                            app.stats.update(|s| s.ignored_messages += 1);
                        }
                    }
                    Message::Binary(_) => app.stats.update(|s| s.ignored_messages += 1),
                    Message::Close(_) => break,
                    Message::Ping(_) | Message::Pong(_) => {}
                }
            }
        }
    };
    let writer = async {
        loop {
            tokio::select! {
                biased;
                // Err: the hub has gone (the server is stopping), which is no fault of the viewer's.
                kick = &mut kicked => return kick.is_ok(),
                msg = queue.recv() => {
                    let Some(msg) = msg else { return false };
                    tokio::select! {
                        biased;
                        kick = &mut kicked => return kick.is_ok(),
                        sent = sink.send(msg) => if sent.is_err() { return false },
                    }
                }
            }
        }
    };
    let too_slow = tokio::select! {
        too_slow = writer => too_slow,
        () = reader => false,
    };
    if too_slow {
        let close = CloseFrame {
            code: CLOSE_TOO_SLOW,
            reason: "too slow: this viewer fell behind the hunt and was dropped; reconnect to catch up"
                .into(),
        };
        let _ = tokio::time::timeout(CLOSE_GRACE, sink.send(Message::Close(Some(close)))).await;
    }
    if app.replay.is_some() {
        app.stats.update(|s| s.viewers -= 1);
    } else if !too_slow {
        let _ = app.hub.send(HubMsg::Leave { queue: leave }).await;
    }
}

/// A viewer's request: `{"seek": N}` in replay. Whether it was one.
fn answer(app: &AppState, queue: &mpsc::Sender<Message>, text: &str) -> bool {
    #[derive(Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Seek {
        seek: usize,
    }
    let Some(replay) = &app.replay else { return false };
    let Ok(Seek { seek }) = serde_json::from_str::<Seek>(text) else { return false };
    let Some(frame) = replay.frames.get(seek) else { return false };
    // A viewer that seeks faster than it reads misses frames it has already moved past.
    let _ = queue.try_send(Message::Binary(frame.clone()));
    true
}

pub(crate) enum HubMsg {
    Tick(Box<(TickMeta, Vec<f64>)>),
    Event(EventJson),
    End(EndJson),
    Join {
        queue: mpsc::Sender<Message>,
        kick: oneshot::Sender<()>,
    },
    /// A viewer closed its socket (the one with this queue).
    Leave {
        queue: mpsc::Sender<Message>,
    },
}

struct Viewer {
    queue: mpsc::Sender<Message>,
    kick: oneshot::Sender<()>,
}

/// The live state and the viewers. One task owns it, so a viewer's `hello` and the frames after it
/// arrive in order, with none missed between them.
pub(crate) struct Hub {
    hello_setup: Setup,
    basemap_info: Option<crate::basemap::Info>,
    ticks: Vec<TickMeta>,
    events: Vec<EventJson>,
    end: Option<EndJson>,
    last_frame: Option<Bytes>,
    viewers: Vec<Viewer>,
    stats: Arc<StatsCell>,
    spare: std::sync::mpsc::Sender<Vec<f64>>,
}

impl Hub {
    pub(crate) fn new(
        setup: Setup,
        basemap_info: Option<crate::basemap::Info>,
        stats: Arc<StatsCell>,
        spare: std::sync::mpsc::Sender<Vec<f64>>,
    ) -> Self {
        Self {
            hello_setup: setup,
            basemap_info,
            ticks: Vec::new(),
            events: Vec::new(),
            end: None,
            last_frame: None,
            viewers: Vec::new(),
            stats,
            spare,
        }
    }

    pub(crate) async fn run(mut self, mut rx: mpsc::Receiver<HubMsg>) {
        while let Some(msg) = rx.recv().await {
            match msg {
                HubMsg::Tick(tick) => {
                    let (meta, mass) = *tick;
                    let json = serde_json::to_string(&meta).expect("a tick holds only numbers and strings");
                    let frame = frame::encode(&json, &mass);
                    let _ = self.spare.send(mass);
                    self.stats.update(|s| {
                        s.frames += 1;
                        s.last_frame_bytes = frame.len();
                    });
                    self.ticks.push(meta);
                    self.last_frame = Some(frame.clone());
                    self.broadcast(Message::Binary(frame));
                }
                HubMsg::Event(event) => {
                    let text =
                        serde_json::to_string(&event).expect("an event holds only numbers and strings");
                    self.events.push(event);
                    self.broadcast(Message::Text(text.into()));
                }
                HubMsg::End(end) => {
                    let text = serde_json::to_string(&end).expect("the end holds only numbers and strings");
                    self.end = Some(end);
                    self.broadcast(Message::Text(text.into()));
                }
                HubMsg::Join { queue, kick } => self.join(queue, kick),
                HubMsg::Leave { queue } => {
                    let before = self.viewers.len();
                    self.viewers.retain(|v| !v.queue.same_channel(&queue));
                    let left = before - self.viewers.len();
                    self.stats.update(|s| s.viewers -= left);
                }
            }
        }
    }

    fn join(&mut self, queue: mpsc::Sender<Message>, kick: oneshot::Sender<()>) {
        let hello = HelloParts {
            setup: &self.hello_setup,
            replay: false,
            basemap: self.basemap_info.as_ref(),
            ticks: &self.ticks,
            events: &self.events,
            end: self.end.as_ref(),
        }
        .to_json();
        // A new queue has room for both.
        let _ = queue.try_send(Message::Text(hello.into()));
        if let Some(frame) = &self.last_frame {
            let _ = queue.try_send(Message::Binary(frame.clone()));
        }
        self.viewers.push(Viewer { queue, kick });
        self.stats.update(|s| {
            s.viewers += 1;
            s.joined += 1;
        });
    }

    /// Offers `msg` to every viewer; a viewer with a full queue is dropped and told why, one that has
    /// gone is forgotten.
    fn broadcast(&mut self, msg: Message) {
        let (mut slow, mut gone) = (0, 0);
        let viewers = std::mem::take(&mut self.viewers);
        for viewer in viewers {
            match viewer.queue.try_send(msg.clone()) {
                Ok(()) => self.viewers.push(viewer),
                Err(mpsc::error::TrySendError::Full(_)) => {
                    let _ = viewer.kick.send(());
                    slow += 1;
                }
                Err(mpsc::error::TrySendError::Closed(_)) => gone += 1,
            }
        }
        if slow + gone > 0 {
            self.stats.update(|s| {
                s.viewers -= slow + gone;
                s.dropped_slow += slow as u64;
            });
        }
    }
}
