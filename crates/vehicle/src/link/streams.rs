//! Asking the autopilot for the telemetry foxhunt needs at the rate it needs it.
//!
//! First SET_MESSAGE_INTERVAL (MAV_CMD 511) for each message. If that is not acknowledged, or no
//! position arrives within [`CHECK_S`], the older REQUEST_DATA_STREAM (still the only way on some
//! firmware and forwarding setups). If the position stream stops later (an autopilot reboot forgets
//! the rates), it starts over. Pure: time is passed in.

use crate::event::StreamRequest;

/// GLOBAL_POSITION_INT, ATTITUDE, LOCAL_POSITION_NED.
pub(crate) const MESSAGES: [u32; 3] = [33, 30, 32];

/// How long a request gets to show its effect.
pub(crate) const CHECK_S: f64 = 2.0;
/// A position stream silent this long is asked for again.
pub(crate) const RETRY_S: f64 = 3.0;

#[derive(Debug, Clone, Copy, PartialEq)]
enum State {
    Idle,
    AwaitingInterval { since_s: f64 },
    Fallback { since_s: f64 },
    Streaming,
}

#[derive(Debug, Clone)]
pub(crate) struct StreamRequests {
    state: State,
    interval_acked: bool,
    last_position_s: Option<f64>,
}

impl StreamRequests {
    pub(crate) fn new() -> Self {
        Self { state: State::Idle, interval_acked: false, last_position_s: None }
    }

    /// The vehicle was found at `time_s`: the first request.
    pub(crate) fn start(&mut self, time_s: f64) -> StreamRequest {
        self.interval_acked = false;
        self.state = State::AwaitingInterval { since_s: time_s };
        StreamRequest::MessageInterval
    }

    /// A COMMAND_ACK for MAV_CMD_SET_MESSAGE_INTERVAL.
    pub(crate) fn on_interval_ack(&mut self, accepted: bool) {
        self.interval_acked |= accepted;
    }

    pub(crate) fn on_position(&mut self, time_s: f64) {
        self.last_position_s = Some(time_s);
    }

    fn position_since(&self, since_s: f64) -> bool {
        self.last_position_s.is_some_and(|t| t >= since_s)
    }

    /// The request to send now, if any.
    pub(crate) fn poll(&mut self, time_s: f64) -> Option<StreamRequest> {
        match self.state {
            State::Idle => None,
            State::AwaitingInterval { since_s } if time_s - since_s >= CHECK_S => {
                if self.interval_acked && self.position_since(since_s) {
                    self.state = State::Streaming;
                    None
                } else {
                    self.state = State::Fallback { since_s: time_s };
                    Some(StreamRequest::DataStream)
                }
            }
            State::Fallback { since_s } if time_s - since_s >= RETRY_S => {
                if self.position_since(since_s) {
                    self.state = State::Streaming;
                    None
                } else {
                    Some(self.start(time_s))
                }
            }
            State::Streaming if self.last_position_s.is_none_or(|t| time_s - t >= RETRY_S) => {
                Some(self.start(time_s))
            }
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_acknowledged_interval_with_a_stream_needs_nothing_more() {
        let mut s = StreamRequests::new();
        assert_eq!(s.poll(0.0), None, "nothing before the vehicle is found");
        assert_eq!(s.start(1.0), StreamRequest::MessageInterval);
        s.on_interval_ack(true);
        for i in 0..30 {
            let t = 1.05 + f64::from(i) * 0.1;
            s.on_position(t);
            assert_eq!(s.poll(t), None, "{t}");
        }
    }

    #[test]
    fn no_ack_falls_back_to_data_streams() {
        let mut s = StreamRequests::new();
        s.start(0.0);
        // Positions arrive (the autopilot streams by its own settings) but the request went unanswered.
        s.on_position(0.5);
        assert_eq!(s.poll(1.9), None);
        assert_eq!(s.poll(2.0), Some(StreamRequest::DataStream));
        s.on_position(2.5);
        assert_eq!(s.poll(5.0), None);
        assert_eq!(s.state, State::Streaming);
    }

    #[test]
    fn an_ack_without_a_stream_falls_back_and_silence_starts_over() {
        let mut s = StreamRequests::new();
        s.start(0.0);
        s.on_interval_ack(true);
        assert_eq!(s.poll(2.0), Some(StreamRequest::DataStream));
        assert_eq!(s.poll(4.9), None);
        assert_eq!(s.poll(5.0), Some(StreamRequest::MessageInterval), "still nothing: ask again");
        s.on_interval_ack(true);
        s.on_position(5.5);
        assert_eq!(s.poll(7.0), None);
        s.on_position(7.0);
        assert_eq!(s.poll(9.9), None);
        assert_eq!(s.poll(10.0), Some(StreamRequest::MessageInterval), "the stream stopped (a reboot)");
    }
}
