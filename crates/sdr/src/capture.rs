//! Dual-channel capture: each source read on its own thread, windows cut at the same sample counts,
//! a channel that delivers nothing for `stall_timeout` reported as stalled.

use std::sync::mpsc::{Receiver, RecvTimeoutError, SyncSender, sync_channel};
use std::time::{Duration, Instant};

use num_complex::Complex32;

use crate::source::{Channel, IqSource, SdrError};

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CaptureConfig {
    pub window_s: f64,
    /// A channel silent this long is reported stalled (the default, 1 s, reports within 2 s of the
    /// last sample even at the 1 s window).
    pub stall_timeout: Duration,
    /// Samples per read call.
    pub chunk: usize,
}

impl Default for CaptureConfig {
    fn default() -> Self {
        Self { window_s: 1.0, stall_timeout: Duration::from_secs(1), chunk: 16_384 }
    }
}

/// What the capture produces, in order.
#[derive(Debug)]
pub enum CaptureEvent {
    /// A time-aligned window: `front[i]` and `rear[i]` are sample `start + i` of each stream.
    Window { t_s: f64, front: Vec<Complex32>, rear: Vec<Complex32> },
    /// A channel has been silent for `silent_s`; repeated every `window_s` while it stays silent.
    /// When it resumes, buffered samples of both channels are dropped to realign.
    Stalled { t_s: f64, channel: Channel, silent_s: f64 },
    /// A channel ended (`Ok(0)`) or failed; the capture is over.
    Ended { t_s: f64, channel: Channel, error: Option<SdrError> },
}

enum Message {
    Samples(Channel, Vec<Complex32>),
    End(Channel, Option<SdrError>),
}

/// Reads two sources concurrently and yields aligned windows (an iterator of [`CaptureEvent`]).
pub struct DualCapture {
    config: CaptureConfig,
    window_len: usize,
    sample_rate_hz: f64,
    rx: Receiver<Message>,
    buffers: [Vec<Complex32>; 2],
    last_seen: [Instant; 2],
    stalled: [bool; 2],
    last_stall_report: [Option<Instant>; 2],
    samples_taken: u64,
    finished: bool,
}

impl DualCapture {
    /// Starts both reader threads. The sources must share a sample rate.
    pub fn start(
        front: Box<dyn IqSource>,
        rear: Box<dyn IqSource>,
        config: CaptureConfig,
    ) -> Result<Self, SdrError> {
        let rate = front.sample_rate_hz();
        if (rear.sample_rate_hz() - rate).abs() > 1e-6 * rate {
            return Err(SdrError::out_of_range(
                "rear sample rate",
                &format!("the front's rate, {rate} samples/s"),
                rear.sample_rate_hz(),
            ));
        }
        if !(config.window_s.is_finite() && config.window_s > 0.0) {
            return Err(SdrError::out_of_range("window_s", "a positive duration", config.window_s));
        }
        let window_len = (config.window_s * rate).round() as usize;
        // Bounded: a healthy channel cannot run more than a few windows ahead of a stalled one.
        let depth = (4 * window_len / config.chunk.max(1)).max(8);
        let (tx, rx) = sync_channel(depth);
        let poll = config.stall_timeout.min(Duration::from_millis(250));
        // Readers are detached: each stops at its next send once the capture is dropped, and a reader
        // stuck in a dead device's read must not block the caller.
        for (channel, source) in [(Channel::Front, front), (Channel::Rear, rear)] {
            let tx = tx.clone();
            std::thread::Builder::new()
                .name(format!("capture-{channel}"))
                .spawn(move || read_loop(channel, source, tx, config.chunk, poll))
                .map_err(|source| SdrError::Io { context: "starting a capture thread".into(), source })?;
        }
        let now = Instant::now();
        Ok(Self {
            config,
            window_len,
            sample_rate_hz: rate,
            rx,
            buffers: [Vec::new(), Vec::new()],
            last_seen: [now; 2],
            stalled: [false; 2],
            last_stall_report: [None; 2],
            samples_taken: 0,
            finished: false,
        })
    }

    pub fn sample_rate_hz(&self) -> f64 {
        self.sample_rate_hz
    }

    fn t_s(&self) -> f64 {
        self.samples_taken as f64 / self.sample_rate_hz
    }
}

fn read_loop(
    channel: Channel,
    mut source: Box<dyn IqSource>,
    tx: SyncSender<Message>,
    chunk: usize,
    poll: Duration,
) {
    loop {
        let mut buf = vec![Complex32::default(); chunk];
        match source.read(&mut buf, poll) {
            Ok(0) => {
                let _ = tx.send(Message::End(channel, None));
                return;
            }
            Ok(n) => {
                buf.truncate(n);
                if tx.send(Message::Samples(channel, buf)).is_err() {
                    return; // capture dropped
                }
            }
            Err(SdrError::Timeout) => continue,
            Err(e) => {
                let _ = tx.send(Message::End(channel, Some(e)));
                return;
            }
        }
    }
}

fn index(channel: Channel) -> usize {
    match channel {
        Channel::Front => 0,
        Channel::Rear => 1,
    }
}

impl Iterator for DualCapture {
    type Item = CaptureEvent;

    fn next(&mut self) -> Option<CaptureEvent> {
        if self.finished {
            return None;
        }
        loop {
            if self.buffers.iter().all(|b| b.len() >= self.window_len) {
                let t_s = self.t_s();
                let [front, rear] = [0, 1].map(|c| {
                    let rest = self.buffers[c].split_off(self.window_len);
                    std::mem::replace(&mut self.buffers[c], rest)
                });
                self.samples_taken += self.window_len as u64;
                return Some(CaptureEvent::Window { t_s, front, rear });
            }
            let now = Instant::now();
            for channel in [Channel::Front, Channel::Rear] {
                let c = index(channel);
                let silent = now.duration_since(self.last_seen[c]);
                let due = self.last_stall_report[c]
                    .is_none_or(|last| now.duration_since(last).as_secs_f64() >= self.config.window_s);
                if silent >= self.config.stall_timeout && due {
                    self.stalled[c] = true;
                    self.last_stall_report[c] = Some(now);
                    return Some(CaptureEvent::Stalled {
                        t_s: self.t_s(),
                        channel,
                        silent_s: silent.as_secs_f64(),
                    });
                }
            }
            match self.rx.recv_timeout(Duration::from_millis(50)) {
                Ok(Message::Samples(channel, samples)) => {
                    let c = index(channel);
                    self.last_seen[c] = Instant::now();
                    if self.stalled[c] {
                        // The streams lost their common sample clock: start both afresh.
                        self.stalled[c] = false;
                        self.last_stall_report[c] = None;
                        self.samples_taken += self.buffers[1 - c].len().max(self.buffers[c].len()) as u64;
                        self.buffers.iter_mut().for_each(Vec::clear);
                        continue;
                    }
                    self.buffers[c].extend_from_slice(&samples);
                    if self.buffers[c].len() > 8 * self.window_len {
                        // The other channel is far behind without having stalled (a dongle dropping
                        // samples): alignment is lost, so realign as after a stall.
                        self.samples_taken += self.buffers[c].len() as u64;
                        self.buffers.iter_mut().for_each(Vec::clear);
                    }
                }
                Ok(Message::End(channel, error)) => {
                    self.finished = true;
                    return Some(CaptureEvent::Ended { t_s: self.t_s(), channel, error });
                }
                Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => {
                    self.finished = true;
                    return None;
                }
            }
        }
    }
}
