//! Where the aircraft was at any recent moment, from timestamped telemetry.
//!
//! A radio measurement window lasts about a second, in which the aircraft moves about 5 m; the filter
//! must see the pose at the window's mid-time, not the latest one. Positions (local north/east from
//! [`LocalFrame`](crate::LocalFrame)) and headings arrive as separate streams (GLOBAL_POSITION_INT and
//! ATTITUDE) and are interpolated separately: positions linearly, headings along the short arc.
//!
//! Past the latest sample the pose is held, not extrapolated, and only for `max_extrapolation_s`: a
//! velocity from two noisy fixes 0.1 s apart would add more error than holding costs at 5 m/s.
//! A fix further from the last accepted one than the aircraft can fly (`max_speed_mps`) is a GPS jump
//! and is rejected with a typed reason; the history keeps the old fix.

use std::collections::VecDeque;

use foxhunt_core::error::positive;
use foxhunt_core::geometry::{wrap_180, wrap_360};
use foxhunt_core::{ConfigError, Ne, Pose};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PoseHistoryConfig {
    /// The fastest the aircraft can fly; a fix implying more is a GPS jump.
    pub max_speed_mps: f64,
    /// Added to `max_speed_mps × dt` before calling a fix a jump: two fixes 0.1 s apart differ by
    /// their noise alone, which no speed explains.
    pub jump_allowance_m: f64,
    /// How long past the latest sample its pose still answers for "now".
    pub max_extrapolation_s: f64,
    /// Samples this much older than the latest are forgotten.
    pub keep_s: f64,
}

impl Default for PoseHistoryConfig {
    fn default() -> Self {
        Self { max_speed_mps: 30.0, jump_allowance_m: 3.0, max_extrapolation_s: 0.3, keep_s: 30.0 }
    }
}

impl PoseHistoryConfig {
    pub fn validate(&self) -> Result<(), ConfigError> {
        positive("max-speed-mps", self.max_speed_mps)?;
        positive("keep-s", self.keep_s)?;
        for (name, v) in
            [("jump-allowance-m", self.jump_allowance_m), ("max-extrapolation-s", self.max_extrapolation_s)]
        {
            if !(v.is_finite() && v >= 0.0) {
                return Err(ConfigError::new(name, "a finite value >= 0", v));
            }
        }
        Ok(())
    }
}

/// Why a sample was not added.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum FixRejected {
    #[error(
        "GPS jump: {distance_m:.1} m in {dt_s:.2} s is {speed_mps:.0} m/s, beyond what the aircraft can fly"
    )]
    Jump { distance_m: f64, dt_s: f64, speed_mps: f64 },
    #[error("sample at {time_s} s is not after the latest one at {latest_s} s")]
    NotAfterLatest { time_s: f64, latest_s: f64 },
    #[error("sample is not finite")]
    NotFinite,
}

/// Why no pose can be given for a time.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum PoseError {
    #[error("no {0} telemetry yet")]
    Empty(&'static str),
    #[error("{time_s:.2} s is before the oldest {what} sample kept ({first_s:.2} s)")]
    BeforeFirst { what: &'static str, time_s: f64, first_s: f64 },
    #[error(
        "{time_s:.2} s is {ahead_s:.2} s past the latest {what} sample, more than the {max_s} s a pose may be held"
    )]
    TooFarAhead { what: &'static str, time_s: f64, ahead_s: f64, max_s: f64 },
}

/// Timestamped positions and headings.
#[derive(Debug, Clone)]
pub struct PoseHistory {
    config: PoseHistoryConfig,
    positions: VecDeque<(f64, Ne)>,
    headings: VecDeque<(f64, f64)>,
}

/// Where `t` falls among the samples' times.
enum Bracket {
    Between { before: usize, fraction: f64 },
    Latest,
}

impl PoseHistory {
    pub fn new(config: PoseHistoryConfig) -> Self {
        Self { config, positions: VecDeque::new(), headings: VecDeque::new() }
    }

    /// Adds a position fix, unless it is a GPS jump from the last accepted one.
    pub fn push_position(&mut self, time_s: f64, pos: Ne) -> Result<(), FixRejected> {
        if !(time_s.is_finite() && pos.north_m.is_finite() && pos.east_m.is_finite()) {
            return Err(FixRejected::NotFinite);
        }
        if let Some(&(latest_s, last)) = self.positions.back() {
            if time_s <= latest_s {
                return Err(FixRejected::NotAfterLatest { time_s, latest_s });
            }
            let dt_s = time_s - latest_s;
            let distance_m = last.distance_m(pos);
            if distance_m > self.config.max_speed_mps * dt_s + self.config.jump_allowance_m {
                return Err(FixRejected::Jump { distance_m, dt_s, speed_mps: distance_m / dt_s });
            }
        }
        self.positions.push_back((time_s, pos));
        prune(&mut self.positions, time_s - self.config.keep_s);
        Ok(())
    }

    /// Adds a heading, degrees east of north.
    pub fn push_heading(&mut self, time_s: f64, heading_deg: f64) -> Result<(), FixRejected> {
        if !(time_s.is_finite() && heading_deg.is_finite()) {
            return Err(FixRejected::NotFinite);
        }
        if let Some(&(latest_s, _)) = self.headings.back()
            && time_s <= latest_s
        {
            return Err(FixRejected::NotAfterLatest { time_s, latest_s });
        }
        self.headings.push_back((time_s, wrap_360(heading_deg)));
        prune(&mut self.headings, time_s - self.config.keep_s);
        Ok(())
    }

    /// The latest accepted position and its time.
    pub fn latest_position(&self) -> Option<(f64, Ne)> {
        self.positions.back().copied()
    }

    /// The time of the latest heading sample.
    pub fn latest_heading_s(&self) -> Option<f64> {
        self.headings.back().map(|&(t, _)| t)
    }

    /// The pose at `time_s`: interpolated between samples, held for at most `max_extrapolation_s`
    /// past the latest ones, an error before the oldest or further ahead.
    pub fn pose_at(&self, time_s: f64) -> Result<Pose, PoseError> {
        let max = self.config.max_extrapolation_s;
        let pos = match bracket(&self.positions, time_s, max, "position")? {
            Bracket::Between { before, fraction } => {
                let (a, b) = (self.positions[before].1, self.positions[before + 1].1);
                a + (b - a) * fraction
            }
            Bracket::Latest => self.positions[self.positions.len() - 1].1,
        };
        let heading_deg = match bracket(&self.headings, time_s, max, "heading")? {
            Bracket::Between { before, fraction } => {
                let (a, b) = (self.headings[before].1, self.headings[before + 1].1);
                a + wrap_180(b - a) * fraction
            }
            Bracket::Latest => self.headings[self.headings.len() - 1].1,
        };
        Ok(Pose::new(pos, heading_deg))
    }
}

/// Drops samples older than `oldest_s`, always keeping the latest two so that a long silence still
/// leaves something to report against.
fn prune<T>(samples: &mut VecDeque<(f64, T)>, oldest_s: f64) {
    while samples.len() > 2 && samples[1].0 <= oldest_s {
        samples.pop_front();
    }
}

fn bracket<T>(
    samples: &VecDeque<(f64, T)>,
    time_s: f64,
    max_extrapolation_s: f64,
    what: &'static str,
) -> Result<Bracket, PoseError> {
    let (Some(&(first_s, _)), Some(&(latest_s, _))) = (samples.front(), samples.back()) else {
        return Err(PoseError::Empty(what));
    };
    // NaN compares false everywhere; refuse it here rather than let it through as a pose.
    if time_s.is_nan() || time_s < first_s {
        return Err(PoseError::BeforeFirst { what, time_s, first_s });
    }
    if time_s >= latest_s {
        let ahead_s = time_s - latest_s;
        return if ahead_s <= max_extrapolation_s {
            Ok(Bracket::Latest)
        } else {
            Err(PoseError::TooFarAhead { what, time_s, ahead_s, max_s: max_extrapolation_s })
        };
    }
    // The first sample after `time_s`; there is one, and one at or before it.
    let after = samples.partition_point(|&(t, _)| t <= time_s);
    let before = after - 1;
    let (t0, t1) = (samples[before].0, samples[after].0);
    Ok(Bracket::Between { before, fraction: (time_s - t0) / (t1 - t0) })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn history() -> PoseHistory {
        PoseHistory::new(PoseHistoryConfig::default())
    }

    /// The aircraft flies east at 5 m/s and turns at 20°/s through north, sampled at 10 Hz: a
    /// window from 3.0 s to 4.0 s is tagged with the pose at 3.5 s, not the latest.
    #[test]
    fn a_window_is_tagged_with_the_pose_at_its_mid_time() {
        let mut h = history();
        let truth = |t: f64| Pose::new(Ne::new(10.0, 5.0 * t), 300.0 + 20.0 * t);
        for i in 0..=40 {
            let t = f64::from(i) * 0.1;
            h.push_position(t, truth(t).pos).unwrap();
            h.push_heading(t + 0.03, truth(t + 0.03).heading_deg).unwrap();
        }
        let (start_s, end_s) = (3.0, 4.0);
        let tagged = h.pose_at(0.5 * (start_s + end_s)).unwrap();
        let want = truth(3.5);
        assert!(tagged.pos.distance_m(want.pos) < 1e-9, "{tagged:?} vs {want:?}");
        // 300 + 70 = 370 → 10°: the short arc across north, not the long way round through 180°.
        assert!((tagged.heading_deg - 10.0).abs() < 1e-9, "{tagged:?}");
        // The latest pose is 2.5 m further east: using it would mis-tag the window.
        assert!(h.pose_at(4.0).unwrap().pos.distance_m(tagged.pos) > 2.4);
    }

    #[test]
    fn holds_briefly_past_the_latest_sample_and_refuses_beyond() {
        let mut h = history();
        assert_eq!(h.pose_at(0.0), Err(PoseError::Empty("position")));
        h.push_position(1.0, Ne::new(1.0, 2.0)).unwrap();
        assert_eq!(h.pose_at(1.0), Err(PoseError::Empty("heading")));
        h.push_heading(1.0, 90.0).unwrap();
        assert_eq!(h.pose_at(1.2).unwrap(), Pose::new(Ne::new(1.0, 2.0), 90.0));
        assert!(matches!(h.pose_at(1.5), Err(PoseError::TooFarAhead { what: "position", .. })));
        assert!(matches!(h.pose_at(0.9), Err(PoseError::BeforeFirst { .. })));
        assert!(matches!(h.pose_at(f64::NAN), Err(PoseError::BeforeFirst { .. })));
    }

    #[test]
    fn a_jump_beyond_flying_speed_is_rejected_and_the_old_fix_kept() {
        let mut h = history();
        h.push_position(0.0, Ne::new(0.0, 0.0)).unwrap();
        // 0.1 s later, 50 m away: 500 m/s.
        let e = h.push_position(0.1, Ne::new(50.0, 0.0)).unwrap_err();
        assert!(matches!(e, FixRejected::Jump { distance_m, .. } if (distance_m - 50.0).abs() < 1e-9), "{e}");
        assert_eq!(h.latest_position(), Some((0.0, Ne::new(0.0, 0.0))));
        // 2 m of noise in 0.1 s is within the allowance; 30 m after 2 s is 15 m/s.
        h.push_position(0.1, Ne::new(2.0, 0.0)).unwrap();
        h.push_position(2.1, Ne::new(32.0, 0.0)).unwrap();
        assert!(matches!(h.push_position(2.1, Ne::new(32.0, 0.0)), Err(FixRejected::NotAfterLatest { .. })));
        assert_eq!(h.push_position(3.0, Ne::new(f64::NAN, 0.0)), Err(FixRejected::NotFinite));
    }

    #[test]
    fn old_samples_are_forgotten() {
        let mut h = PoseHistory::new(PoseHistoryConfig { keep_s: 1.0, ..Default::default() });
        for i in 0..50 {
            let t = f64::from(i) * 0.1;
            h.push_position(t, Ne::new(t, 0.0)).unwrap();
            h.push_heading(t, 0.0).unwrap();
        }
        assert!(h.positions.len() <= 12, "{}", h.positions.len());
        assert!(matches!(h.pose_at(1.0), Err(PoseError::BeforeFirst { .. })));
        assert!(h.pose_at(4.5).is_ok());
    }

    proptest! {
        /// Between two samples the position lies on the segment joining them, and the heading on the
        /// short arc: never further from either end than they are from each other.
        #[test]
        fn interpolation_stays_between_its_samples(
            n0 in -500.0..500.0f64, e0 in -500.0..500.0f64, dn in -3.0..3.0f64, de in -3.0..3.0f64,
            h0 in 0.0..360.0f64, h1 in 0.0..360.0f64, f in 0.0..1.0f64,
        ) {
            let mut h = history();
            let (a, b) = (Ne::new(n0, e0), Ne::new(n0 + dn, e0 + de));
            h.push_position(10.0, a).unwrap();
            h.push_position(10.1, b).unwrap();
            h.push_heading(10.0, h0).unwrap();
            h.push_heading(10.1, h1).unwrap();
            let p = h.pose_at(10.0 + 0.1 * f).unwrap();
            let span = a.distance_m(b);
            prop_assert!(p.pos.distance_m(a) <= span + 1e-9 && p.pos.distance_m(b) <= span + 1e-9);
            let arc = wrap_180(h1 - h0).abs();
            prop_assert!(wrap_180(p.heading_deg - h0).abs() <= arc + 1e-9);
            prop_assert!(wrap_180(p.heading_deg - h1).abs() <= arc + 1e-9);
            prop_assert!((0.0..360.0).contains(&p.heading_deg));
        }

        /// Whatever arrives, a sample is either accepted or rejected with a reason, and every
        /// accepted position is within flying reach of the one before.
        #[test]
        fn accepted_fixes_never_jump(steps in proptest::collection::vec((0.0..0.5f64, -60.0..60.0f64, -60.0..60.0f64), 1..60)) {
            let mut h = history();
            let (mut t, mut last): (f64, Option<(f64, Ne)>) = (0.0, None);
            for (dt, dn, de) in steps {
                t += dt;
                let base = last.map_or(Ne::default(), |(_, p)| p);
                let p = base + Ne::new(dn, de);
                match h.push_position(t, p) {
                    Ok(()) => {
                        if let Some((t0, p0)) = last {
                            prop_assert!(p0.distance_m(p) <= 30.0 * (t - t0) + 3.0 + 1e-9);
                        }
                        last = Some((t, p));
                    }
                    Err(_) => prop_assert_eq!(h.latest_position(), last),
                }
            }
        }
    }
}
