//! Dual-channel capture: each source read on its own thread, windows cut at the same sample counts,
//! a channel that delivers nothing for `stall_timeout` reported as stalled.

use std::sync::mpsc::{Receiver, RecvTimeoutError, SyncSender, sync_channel};
use std::time::{Duration, Instant};

use num_complex::Complex32;

use foxhunt_core::antenna::Antenna;

use crate::source::{IqSource, SdrError};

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

/// The most samples in one window (per channel): 2²⁶ complex samples are 512 MiB, 28 s at 2.4 MS/s.
/// Beyond that a window is an allocation of the whole machine, not a measurement.
pub const MAX_WINDOW_SAMPLES: usize = 1 << 26;

/// What the capture produces, in order.
#[derive(Debug)]
pub enum CaptureEvent {
    /// A time-aligned window: `front[i]` and `rear[i]` are sample `start + i` of each stream.
    Window { t_s: f64, front: Vec<Complex32>, rear: Vec<Complex32> },
    /// A live channel (dongle, rtl_tcp) has been silent for `silent_s`; repeated every `window_s` while
    /// it stays silent.
    /// When it resumes, buffered samples of both channels are dropped to realign.
    Stalled { t_s: f64, channel: Antenna, silent_s: f64 },
    /// A channel ended or failed; the capture is over. `error` is `None` only for a recording or
    /// simulation reaching its end; a live stream that ends reports `SdrError::StreamEnded`.
    Ended { t_s: f64, channel: Antenna, error: Option<SdrError> },
}

enum Message {
    Samples(Vec<Complex32>),
    End(Option<SdrError>),
}

/// Reads two sources concurrently and yields aligned windows (an iterator of [`CaptureEvent`]).
///
/// Each channel has its own bounded queue and the capture only pulls from the channel that is behind,
/// so a recording or simulation that reads faster than the other channel is held back rather than
/// buffered without bound.
pub struct DualCapture {
    config: CaptureConfig,
    window_len: usize,
    sample_rate_hz: f64,
    queues: [Receiver<Message>; 2],
    buffers: [Vec<Complex32>; 2],
    /// When the channel being waited for last delivered (or when waiting began).
    waiting_since: Instant,
    stalled: [bool; 2],
    /// Only hardware-paced channels can stall; a recording or simulation that is slow to produce a
    /// window is not a dead dongle.
    live: [bool; 2],
    describe: [String; 2],
    last_stall_report: Option<Instant>,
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
        let mismatch = (rear.sample_rate_hz() - rate).abs();
        if mismatch.is_nan() || mismatch > 1e-6 * rate {
            return Err(SdrError::out_of_range(
                "rear sample rate",
                &format!("the front's rate, {rate} samples/s"),
                rear.sample_rate_hz(),
            ));
        }
        if !(config.window_s.is_finite() && config.window_s > 0.0) {
            return Err(SdrError::out_of_range("window_s", "a positive duration", config.window_s));
        }
        let window_samples = (config.window_s * rate).round();
        if !(1.0..=MAX_WINDOW_SAMPLES as f64).contains(&window_samples) {
            return Err(SdrError::out_of_range(
                "window_s",
                &format!(
                    "a window of 1 ..= {MAX_WINDOW_SAMPLES} samples at {rate} samples/s ({:.3} s at most)",
                    MAX_WINDOW_SAMPLES as f64 / rate
                ),
                config.window_s,
            ));
        }
        let window_len = window_samples as usize;
        let live = [front.is_live(), rear.is_live()];
        let describe = [front.describe(), rear.describe()];
        let depth = (2 * window_len / config.chunk.max(1)).max(4);
        let poll = config.stall_timeout.min(Duration::from_millis(250));
        let mut queues = Vec::new();
        // Readers are detached: each stops at its next send once the capture is dropped, and a reader
        // stuck in a dead device's read must not block the caller.
        for (channel, source) in [(Antenna::Front, front), (Antenna::Rear, rear)] {
            let (tx, rx) = sync_channel(depth);
            queues.push(rx);
            std::thread::Builder::new()
                .name(format!("capture-{channel}"))
                .spawn(move || read_loop(source, tx, config.chunk, poll))
                .map_err(|source| SdrError::Io { context: "starting a capture thread".into(), source })?;
        }
        let [front_queue, rear_queue]: [Receiver<Message>; 2] =
            queues.try_into().map_err(|_| SdrError::Io {
                context: "starting the capture".into(),
                source: std::io::Error::other("reader queues"),
            })?;
        Ok(Self {
            config,
            window_len,
            sample_rate_hz: rate,
            queues: [front_queue, rear_queue],
            buffers: [Vec::new(), Vec::new()],
            waiting_since: Instant::now(),
            stalled: [false; 2],
            live,
            describe,
            last_stall_report: None,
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

fn read_loop(mut source: Box<dyn IqSource>, tx: SyncSender<Message>, chunk: usize, poll: Duration) {
    loop {
        let mut buf = vec![Complex32::default(); chunk];
        match source.read(&mut buf, poll) {
            Ok(0) => {
                let _ = tx.send(Message::End(None));
                return;
            }
            Ok(n) => {
                buf.truncate(n);
                if tx.send(Message::Samples(buf)).is_err() {
                    return; // capture dropped
                }
            }
            Err(SdrError::Timeout) => continue,
            Err(e) => {
                let _ = tx.send(Message::End(Some(e)));
                return;
            }
        }
    }
}

const CHANNELS: [Antenna; 2] = [Antenna::Front, Antenna::Rear];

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
            // Wait on the channel that is behind.
            let c = if self.buffers[0].len() <= self.buffers[1].len() { 0 } else { 1 };
            let now = Instant::now();
            let silent = now.duration_since(self.waiting_since);
            let due = self
                .last_stall_report
                .is_none_or(|last| now.duration_since(last).as_secs_f64() >= self.config.window_s);
            if self.live[c] && silent >= self.config.stall_timeout && due {
                self.stalled[c] = true;
                self.last_stall_report = Some(now);
                return Some(CaptureEvent::Stalled {
                    t_s: self.t_s(),
                    channel: CHANNELS[c],
                    silent_s: silent.as_secs_f64(),
                });
            }
            match self.queues[c].recv_timeout(Duration::from_millis(50)) {
                Ok(Message::Samples(samples)) => {
                    self.waiting_since = Instant::now();
                    if self.stalled[c] {
                        // The streams lost their common sample clock: drop what the other channel
                        // buffered meanwhile and start both afresh.
                        self.stalled[c] = false;
                        self.last_stall_report = None;
                        let other = &self.queues[1 - c];
                        let mut dropped = self.buffers[1 - c].len();
                        while let Ok(Message::Samples(old)) = other.try_recv() {
                            dropped += old.len();
                        }
                        self.samples_taken += dropped as u64;
                        self.buffers.iter_mut().for_each(Vec::clear);
                    }
                    self.buffers[c].extend_from_slice(&samples);
                }
                Ok(Message::End(error)) => {
                    self.finished = true;
                    // A recording simply ends; a live stream that ends has lost its dongle or peer.
                    let error = error.or_else(|| {
                        self.live[c].then(|| SdrError::StreamEnded { source_kind: self.describe[c].clone() })
                    });
                    return Some(CaptureEvent::Ended { t_s: self.t_s(), channel: CHANNELS[c], error });
                }
                Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => {
                    self.finished = true;
                    return Some(CaptureEvent::Ended { t_s: self.t_s(), channel: CHANNELS[c], error: None });
                }
            }
        }
    }
}
