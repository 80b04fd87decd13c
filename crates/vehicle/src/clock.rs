//! The one monotonic time base of a flight: seconds since the link opened. The pure logic
//! (`PoseHistory`, `Supervisor`) never reads a clock; the I/O edge stamps everything with this one,
//! and the fly loop stamps its radio windows with it too, so a window's mid-time and the telemetry
//! it is matched against share an origin.

use std::time::Instant;

/// Seconds on a monotonic clock since `epoch`. Copy it freely: every copy reads the same time.
#[derive(Debug, Clone, Copy)]
pub struct Clock {
    epoch: Instant,
}

impl Clock {
    /// A clock whose zero is now.
    pub fn start() -> Self {
        Self { epoch: Instant::now() }
    }

    pub fn now_s(&self) -> f64 {
        self.seconds_at(Instant::now())
    }

    /// The clock reading at `at` (negative before the epoch), for timestamps taken as `Instant`s.
    pub fn seconds_at(&self, at: Instant) -> f64 {
        match at.checked_duration_since(self.epoch) {
            Some(after) => after.as_secs_f64(),
            None => -self.epoch.duration_since(at).as_secs_f64(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn instants_map_onto_seconds_either_side_of_the_epoch() {
        let clock = Clock::start();
        let later = clock.epoch + Duration::from_millis(1500);
        assert!((clock.seconds_at(later) - 1.5).abs() < 1e-9);
        if let Some(earlier) = clock.epoch.checked_sub(Duration::from_millis(250)) {
            assert!((clock.seconds_at(earlier) + 0.25).abs() < 1e-9);
        }
        assert!(clock.now_s() >= 0.0);
    }
}
