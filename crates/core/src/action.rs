//! The vehicle's action set and its dynamics: a single integrator in the plane, heading integrated
//! from the commanded yaw rate.

use crate::error::{ConfigError, positive};
use crate::geometry::{Ne, Pose};

/// One command held for one tick: a horizontal velocity and a yaw rate.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Action {
    pub velocity_mps: Ne,
    /// Positive turns clockwise seen from above (heading increases).
    pub yaw_rate_deg_s: f64,
}

impl Action {
    /// The pose after holding this action for `dt_s` seconds (forward Euler).
    pub fn apply(&self, pose: &Pose, dt_s: f64) -> Pose {
        Pose::new(pose.pos + self.velocity_mps * dt_s, pose.heading_deg + self.yaw_rate_deg_s * dt_s)
    }
}

/// The discrete action set: `directions` compass directions evenly spaced from north at `speed_mps`,
/// crossed with the yaw rates, plus optionally hovering with each yaw rate. Never empty: every
/// constructor refuses to make an empty one, so a planner always has an action to index.
#[derive(Debug, Clone, PartialEq)]
pub struct ActionSet {
    actions: Vec<Action>,
}

impl ActionSet {
    /// `yaw_rates_deg_s` lists the magnitudes; each non-zero one is used in both directions, so
    /// `[0, 10]` gives the paper's {−10, 0, +10}°/s.
    pub fn new(
        speed_mps: f64,
        directions: usize,
        yaw_rates_deg_s: &[f64],
        hover: bool,
    ) -> Result<Self, ConfigError> {
        let speed_mps = positive("speed-mps", speed_mps)?;
        if directions == 0 {
            return Err(ConfigError::new("directions", "at least one direction", directions));
        }
        let mut rates: Vec<f64> = Vec::new();
        for &r in yaw_rates_deg_s {
            if !(0.0..=360.0).contains(&r) {
                return Err(ConfigError::new("yaw-rates-deg-s", "magnitudes in [0, 360] deg/s", r));
            }
            for signed in if r == 0.0 { vec![0.0] } else { vec![-r, r] } {
                if !rates.contains(&signed) {
                    rates.push(signed);
                }
            }
        }
        if rates.is_empty() {
            return Err(ConfigError::new("yaw-rates-deg-s", "at least one yaw rate", "an empty list"));
        }
        rates.sort_by(f64::total_cmp);
        let mut actions = Vec::new();
        for d in 0..directions {
            let v = Ne::unit(d as f64 * 360.0 / directions as f64) * speed_mps;
            for &yaw_rate_deg_s in &rates {
                actions.push(Action { velocity_mps: v, yaw_rate_deg_s });
            }
        }
        if hover {
            for &yaw_rate_deg_s in &rates {
                actions.push(Action { velocity_mps: Ne::default(), yaw_rate_deg_s });
            }
        }
        Ok(Self { actions })
    }

    /// A set of given actions (a planner's allowed subset, say); `None` for no actions, which is no
    /// set a planner can choose from.
    pub fn from_actions(actions: Vec<Action>) -> Option<Self> {
        (!actions.is_empty()).then_some(Self { actions })
    }

    /// The paper's 24 actions: 8 directions at 5 m/s × {−10, 0, +10}°/s.
    pub fn paper() -> Self {
        Self::new(5.0, 8, &[0.0, 10.0], false).expect("the paper's action set is valid")
    }

    pub fn actions(&self) -> &[Action] {
        &self.actions
    }

    /// How many actions there are: at least one.
    pub fn count(&self) -> usize {
        self.actions.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_set_has_24_actions_and_integrates() {
        let set = ActionSet::paper();
        assert_eq!(set.count(), 24);
        let east_turning =
            set.actions().iter().find(|a| a.velocity_mps.east_m > 4.99 && a.yaw_rate_deg_s > 0.0).unwrap();
        let next = east_turning.apply(&Pose::new(Ne::new(100.0, 100.0), 355.0), 1.0);
        assert!((next.pos.east_m - 105.0).abs() < 1e-12 && (next.pos.north_m - 100.0).abs() < 1e-12);
        assert!((next.heading_deg - 5.0).abs() < 1e-12);
        assert_eq!(ActionSet::new(5.0, 8, &[0.0, 10.0], true).unwrap().count(), 27);
        assert_eq!(ActionSet::new(5.0, 8, &[0.0, 10.0, 30.0], false).unwrap().count(), 40);
    }

    #[test]
    fn rejects_bad_options() {
        assert_eq!(ActionSet::new(-1.0, 8, &[0.0], false).unwrap_err().name, "speed-mps");
        assert_eq!(ActionSet::new(5.0, 8, &[-5.0], false).unwrap_err().name, "yaw-rates-deg-s");
        assert_eq!(ActionSet::new(5.0, 8, &[], false).unwrap_err().name, "yaw-rates-deg-s");
        assert_eq!(ActionSet::new(5.0, 0, &[0.0], false).unwrap_err().name, "directions");
        assert_eq!(ActionSet::from_actions(Vec::new()), None);
        let one = ActionSet::from_actions(ActionSet::paper().actions()[..1].to_vec()).unwrap();
        assert_eq!(one.count(), 1);
    }
}
