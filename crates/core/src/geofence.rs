//! The box the vehicle may fly in. Planners only choose actions that end inside it: a hunt that chases
//! a transmitter beyond the filter's grid leaves the hypotheses the filter can weigh, and a real
//! flight has a permitted area anyway.

use crate::action::{Action, ActionSet};
use crate::geometry::{Ne, Pose};

/// An axis-aligned box in the local frame, metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Geofence {
    pub south_west: Ne,
    pub north_east: Ne,
}

impl Geofence {
    pub fn new(south_west: Ne, north_east: Ne) -> Self {
        Self { south_west, north_east }
    }

    pub fn contains(&self, p: Ne) -> bool {
        (self.south_west.north_m..=self.north_east.north_m).contains(&p.north_m)
            && (self.south_west.east_m..=self.north_east.east_m).contains(&p.east_m)
    }

    fn centre(&self) -> Ne {
        (self.south_west + self.north_east) * 0.5
    }

    /// The actions of `actions` that end inside the fence from `pose`. When none does (the vehicle is
    /// already outside), the ones that get closest to the fence's centre, so that it flies back; when
    /// not even that can be said (a pose that is not finite), all of them.
    pub fn allowed(&self, actions: &ActionSet, pose: &Pose, dt_s: f64) -> ActionSet {
        let ends = |a: &Action| a.apply(pose, dt_s).pos;
        let keep = |f: &dyn Fn(&Action) -> bool| {
            ActionSet::from_actions(actions.actions().iter().copied().filter(|a| f(a)).collect())
        };
        keep(&|a| self.contains(ends(a)))
            .or_else(|| {
                let centre = self.centre();
                let best = actions
                    .actions()
                    .iter()
                    .map(|a| ends(a).distance_m(centre))
                    .fold(f64::INFINITY, f64::min);
                keep(&|a| ends(a).distance_m(centre) <= best + 1e-9)
            })
            .unwrap_or_else(|| actions.clone())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_actions_ending_inside_are_allowed() {
        let fence = Geofence::new(Ne::new(0.0, 0.0), Ne::new(100.0, 100.0));
        let actions = ActionSet::paper();
        // 2 m from the north edge: every action with a northward component leaves.
        let pose = Pose::new(Ne::new(98.0, 50.0), 0.0);
        let subset = fence.allowed(&actions, &pose, 1.0);
        assert!(subset.count() < actions.count());
        for a in subset.actions() {
            assert!(actions.actions().contains(a));
            assert!(a.velocity_mps.north_m < 2.0 + 1e-9);
        }
        // Outside: only the moves towards the centre remain.
        let pose = Pose::new(Ne::new(150.0, 50.0), 0.0);
        let subset = fence.allowed(&actions, &pose, 1.0);
        assert!(subset.actions().iter().all(|a| a.velocity_mps.north_m < -4.9));
        // A pose that is not finite leaves the whole set to choose from, never an empty one.
        let lost = Pose::new(Ne::new(f64::NAN, 50.0), 0.0);
        assert_eq!(fence.allowed(&actions, &lost, 1.0), actions);
    }
}
