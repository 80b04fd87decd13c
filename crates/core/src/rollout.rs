//! Closed-loop two-step lookahead with the approach bonus at both steps: the first action whose
//! greedy value plus the expected greedy value of the best second action, after the first
//! observation has updated the belief, is largest,
//!
//!   value(a1) = g(a1; b, pose) + Σ_z P(z | b, pose1) · max_{a2} g(a2; b_z, pose1),
//!
//! with g the greedy value (the next observation's information plus the approach bonus) and b_z the
//! posterior after outcome z. `two_step` is the same sum with information alone at the second step;
//! here the second step also values closing on the transmitter, so the lookahead sees that a first
//! step which resolves the side the transmitter is on lets the second fly at it.
//!
//! Cost, kept to a few greedy decisions: only the `first` best first actions by greedy value are
//! looked ahead from, and the soft difference's planning bins are merged into groups of `group_db`
//! (the observation the second step conditions on is the group, an exact coarsening: each group's
//! likelihood is the sum of its bins'). Each looked-ahead outcome costs one greedy decision.

use crate::belief::Belief;
use crate::planner::{Decision, argmax, greedy, greedy_values};
use crate::sensor::SensorModel;

/// Outcomes, merged, whose predictive probability is below this are left out of the expectation
/// (each term is at most P(z) · (ln |Z| + the approach weight)).
const NEGLECTED_OUTCOME_MASS: f64 = 1e-4;

/// The lookahead planner and its scratch buffers.
#[derive(Debug, Clone)]
pub struct Rollout {
    /// First actions looked ahead from (the best by greedy value; the rest keep their greedy value
    /// and so are never chosen over a looked-ahead one that is better).
    first: usize,
    /// Width of a merged outcome group of the soft difference, dB.
    group_db: f64,
    /// Weight of the second step's value.
    discount: f64,
    grouped: Vec<f64>,
}

impl Default for Rollout {
    fn default() -> Self {
        let env = |k: &str, d: f64| std::env::var(k).ok().and_then(|v| v.parse().ok()).unwrap_or(d);
        Self {
            first: env("FOXHUNT_ROLLOUT_FIRST", 8.0) as usize,
            group_db: env("FOXHUNT_ROLLOUT_GROUP_DB", 6.0),
            discount: env("FOXHUNT_ROLLOUT_DISCOUNT", 1.0),
            grouped: Vec::new(),
        }
    }
}

impl Rollout {
    /// Index into `d.actions` of the action to take.
    pub fn choose(&mut self, d: &Decision) -> usize {
        let Some(mut values) = greedy_values(d) else {
            return greedy(d);
        };
        let Decision { belief, pose, sensor, actions, dt_s, approach, .. } = *d;
        let mut order: Vec<usize> = (0..values.len()).collect();
        order.sort_unstable_by(|&a, &b| values[b].total_cmp(&values[a]).then(a.cmp(&b)));
        let grid = belief.grid();
        let n = grid.len();
        let outcomes = sensor.outcomes();
        let mut ahead = vec![f64::NEG_INFINITY; values.len()];
        for &i in order.iter().take(self.first) {
            let pose1 = actions.actions()[i].apply(pose, dt_s);
            let groups = match sensor {
                SensorModel::Soft(s) => {
                    let bin_db = s.outcome_db(1) - s.outcome_db(0);
                    let per_group = ((self.group_db / bin_db).round() as usize).max(1);
                    s.grouped_outcome_likelihoods(&pose1, grid, per_group, &mut self.grouped)
                }
                _ => {
                    self.grouped.clear();
                    self.grouped.resize(outcomes.len() * n, 0.0);
                    for (k, obs) in outcomes.iter().enumerate() {
                        sensor.outcome_likelihood(
                            &pose1,
                            k,
                            obs,
                            grid,
                            &mut self.grouped[k * n..(k + 1) * n],
                        );
                    }
                    outcomes.len()
                }
            };
            let mut expected = 0.0;
            for g in 0..groups {
                let likelihood = &self.grouped[g * n..(g + 1) * n];
                let p: f64 = likelihood.iter().zip(belief.mass()).map(|(l, b)| l * b).sum();
                if p < NEGLECTED_OUTCOME_MASS {
                    continue;
                }
                let weights = likelihood.iter().zip(belief.mass()).map(|(l, b)| l * b).collect();
                let Ok(posterior) = Belief::from_weights(grid.clone(), weights) else {
                    continue;
                };
                let d2 = Decision::new(&posterior, &pose1, sensor, actions, dt_s).with_approach(approach);
                let best =
                    greedy_values(&d2).map_or(0.0, |v| v.into_iter().fold(f64::NEG_INFINITY, f64::max));
                expected += p * best;
            }
            ahead[i] = values[i] + self.discount * expected;
        }
        // Actions not looked ahead from cannot win: the lookahead only adds to a value.
        values.iter_mut().zip(&ahead).for_each(|(v, a)| *v = *a);
        argmax(values.iter().copied())
    }
}
