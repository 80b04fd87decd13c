//! Sensor models: how an observation depends on where the transmitter is, for the filter
//! (likelihood over cells), for simulation (sampling), and for the planner (information of the next
//! observation at a candidate pose).

pub mod bearing;
pub mod fov;
pub mod pattern;

use rand::Rng;

use crate::belief::{Belief, entropy_nats};
use crate::error::UpdateError;
use crate::geometry::{Ne, Pose};
use crate::grid::Grid;

pub use bearing::{BearingLikelihood, BearingSensor};
pub use fov::{ConeRegion, FovSensor};
pub use pattern::{CalibratedFov, Pattern, SoftSensor};

/// One observation as the filter receives it.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Observation {
    /// Field-of-view bit: the front antenna was louder.
    Fov { front_louder: bool },
    /// An absolute bearing reading, degrees east of north.
    Bearing { bearing_deg: f64 },
    /// Front-minus-rear strength difference, channel offset already removed, dB, and the deviation
    /// its receivers' thermal noise gives it (`snr::difference_sd_db`), which adds to the sensor's
    /// own σ (0: none known, a strong signal).
    Soft {
        diff_db: f64,
        #[serde(default, skip_serializing_if = "is_zero")]
        noise_sd_db: f64,
    },
    /// Neither channel stood above the radio's SNR margin: the transmitter was off the air or too
    /// weak to hear. It tells the filter something only through a link model
    /// (`HuntConfig::assumed_range_m`); without one it is no observation.
    Silent,
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

impl Observation {
    /// A soft reading without a known thermal deviation.
    pub fn soft(diff_db: f64) -> Self {
        Observation::Soft { diff_db, noise_sd_db: 0.0 }
    }
}

impl std::fmt::Display for Observation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Observation::Fov { front_louder } => write!(f, "fov z={}", u8::from(*front_louder)),
            Observation::Bearing { bearing_deg } => write!(f, "bearing {bearing_deg:.1} deg"),
            Observation::Soft { diff_db, .. } => write!(f, "difference {diff_db:.1} dB"),
            Observation::Silent => write!(f, "silent"),
        }
    }
}

/// The sensor the filter and planner reason with. An enum rather than a trait object so every method
/// can take a generic `&mut impl Rng` and the dispatch stays outside the per-cell loops.
#[derive(Debug, Clone, PartialEq)]
pub enum SensorModel {
    Fov(FovSensor),
    /// A bearing every tick (the paper's "instantaneous bearing", e.g. beam steering).
    Bearing(BearingSensor),
    /// The FOV bit with the likelihood a calibrated antenna model gives it.
    FovCalibrated(CalibratedFov),
    /// The front-minus-rear difference in dB.
    Soft(SoftSensor),
}

impl SensorModel {
    pub fn name(&self) -> &'static str {
        match self {
            SensorModel::Fov(_) => "fov",
            SensorModel::Bearing(_) => "bearing",
            SensorModel::FovCalibrated(_) => "fov-calibrated",
            SensorModel::Soft(_) => "soft",
        }
    }

    /// What this sensor observes in a front-minus-rear difference (dB, channel offset removed): the
    /// bit d > 0 for the FOV sensors, d itself for the soft sensor; `None` for a bearing sensor, which
    /// two antennas cannot feed. The one conversion from the radio to the filter (the radio's
    /// records, and replays under another sensor, both go through it).
    pub fn observation_from_difference(&self, diff_db: f64) -> Option<Observation> {
        if !diff_db.is_finite() {
            return None;
        }
        match self {
            SensorModel::Fov(_) | SensorModel::FovCalibrated(_) => {
                Some(Observation::Fov { front_louder: diff_db > 0.0 })
            }
            SensorModel::Soft(_) => Some(Observation::soft(diff_db)),
            SensorModel::Bearing(_) => None,
        }
    }

    /// Whether the observation depends on the heading (antenna pattern) or only on the position.
    pub fn heading_matters(&self) -> bool {
        match self {
            SensorModel::Fov(_) | SensorModel::FovCalibrated(_) | SensorModel::Soft(_) => true,
            SensorModel::Bearing(_) => false,
        }
    }

    /// Draws an observation for a transmitter at `target` seen from `pose`.
    pub fn sample(&self, pose: &Pose, target: Ne, rng: &mut impl Rng) -> Observation {
        match self {
            SensorModel::Fov(s) => Observation::Fov { front_louder: s.sample(pose, target, rng) },
            SensorModel::Bearing(s) => Observation::Bearing { bearing_deg: s.sample(pose.pos, target, rng) },
            SensorModel::FovCalibrated(s) => {
                let d = pattern::difference_db(
                    s.pattern(),
                    pose,
                    target,
                    pattern::white_noise_db(s.pattern(), rng),
                );
                Observation::Fov { front_louder: d > 0.0 }
            }
            SensorModel::Soft(s) => Observation::soft(pattern::difference_db(
                s.pattern(),
                pose,
                target,
                pattern::white_noise_db(s.pattern(), rng),
            )),
        }
    }

    /// Writes the likelihood of `obs` for every cell of `grid` into `out`.
    pub fn likelihood(
        &self,
        pose: &Pose,
        obs: &Observation,
        grid: &Grid,
        out: &mut [f64],
    ) -> Result<(), UpdateError> {
        match (self, obs) {
            (SensorModel::Fov(s), Observation::Fov { front_louder }) => {
                s.likelihood(pose, *front_louder, grid, out);
                Ok(())
            }
            (SensorModel::Bearing(s), Observation::Bearing { bearing_deg }) => {
                if !bearing_deg.is_finite() {
                    return Err(UpdateError::NotFinite(*bearing_deg));
                }
                s.likelihood(pose.pos, *bearing_deg, grid, out);
                Ok(())
            }
            (SensorModel::FovCalibrated(s), Observation::Fov { front_louder }) => {
                s.likelihood(pose, *front_louder, grid, out);
                Ok(())
            }
            (SensorModel::Soft(s), Observation::Soft { diff_db, noise_sd_db }) => {
                if !diff_db.is_finite() {
                    return Err(UpdateError::NotFinite(*diff_db));
                }
                if !(noise_sd_db.is_finite() && *noise_sd_db >= 0.0) {
                    return Err(UpdateError::NotFinite(*noise_sd_db));
                }
                s.likelihood(pose, *diff_db, *noise_sd_db, grid, out);
                Ok(())
            }
            _ => Err(UpdateError::WrongObservation { sensor: self.name(), observation: obs.to_string() }),
        }
    }

    /// Mutual information I(z; θ) = H(z) − H(z | θ) of the next observation taken at `pose`, in nats.
    pub fn information_nats(&self, pose: &Pose, belief: &Belief) -> f64 {
        match self {
            SensorModel::Fov(s) => s.information_nats(pose, belief.grid(), belief.mass()),
            SensorModel::Bearing(s) => s.information_nats(pose.pos, belief.grid(), belief.mass()),
            SensorModel::FovCalibrated(s) => s.information_nats(pose, belief.grid(), belief.mass()),
            SensorModel::Soft(s) => s.information_nats(pose, belief.grid(), belief.mass()),
        }
    }

    /// `information_nats` at each of `poses` on one belief (a greedy decision's candidates), sharing
    /// the work they have in common: the FOV sensor reads every cone from per-row running sums of the
    /// belief built once (`fov::RowSums`; 2.5× faster than a pass over the cells even on the paper's
    /// rows of 40), and the other sensors compute the bearings from each
    /// distinct position once for all the headings tried there (the bearing sensor, whose reading
    /// does not depend on the heading, evaluates each position once); the pattern sensors sum over
    /// the cells of `pattern::Support`. The same values as `information_nats`, up to rounding in the
    /// FOV sums and the < 1e-7 nats of the cells the support leaves out.
    pub fn information_at_poses(&self, poses: &[Pose], belief: &Belief) -> Vec<f64> {
        let (grid, mass) = (belief.grid(), belief.mass());
        if let SensorModel::Fov(s) = self {
            let sums = fov::RowSums::new(grid, mass);
            // The candidates share a few headings (one per yaw rate): their edge directions, two
            // sin/cos each, are computed once per heading.
            let mut by_heading: Vec<(f64, fov::ConeEdges)> = Vec::new();
            return poses
                .iter()
                .map(|p| {
                    let edges = match by_heading.iter().find(|(h, _)| *h == p.heading_deg) {
                        Some(&(_, e)) => e.moved_to(p.pos),
                        None => {
                            let e = s.edges(p);
                            by_heading.push((p.heading_deg, e));
                            e
                        }
                    };
                    s.information_from_sums(&edges, grid, &sums)
                })
                .collect();
        }
        let mut out = vec![f64::NAN; poses.len()];
        let (mut bearings, mut scratch) = (Vec::new(), Vec::new());
        let support = match self {
            SensorModel::FovCalibrated(_) | SensorModel::Soft(_) => pattern::Support::new(grid, mass),
            _ => pattern::Support::default(),
        };
        for i in 0..poses.len() {
            if !out[i].is_nan() {
                continue;
            }
            let pos = poses[i].pos;
            let same_place = || (i..poses.len()).filter(move |&j| poses[j].pos == pos);
            match self {
                SensorModel::Bearing(s) => {
                    let g = s.information_nats(pos, grid, mass);
                    same_place().for_each(|j| out[j] = g);
                }
                SensorModel::FovCalibrated(s) => {
                    support.bearings_deg(pos, &mut bearings);
                    for j in same_place() {
                        out[j] = s.information_from_bearings(poses[j].heading_deg, &bearings, support.mass());
                    }
                }
                SensorModel::Soft(s) => {
                    support.bearings_deg(pos, &mut bearings);
                    for j in same_place() {
                        out[j] = s.information_from_bearings(
                            poses[j].heading_deg,
                            &bearings,
                            support.mass(),
                            &mut scratch,
                        );
                    }
                }
                SensorModel::Fov(_) => unreachable!("handled above"),
            }
        }
        out
    }

    /// One representative observation per planning outcome (for the FOV bit, both values; for
    /// bearings, the centre of each bin). Brute-force and multi-step planning enumerate these.
    pub fn outcomes(&self) -> Vec<Observation> {
        match self {
            SensorModel::Fov(_) | SensorModel::FovCalibrated(_) => {
                vec![Observation::Fov { front_louder: false }, Observation::Fov { front_louder: true }]
            }
            SensorModel::Soft(s) => {
                (0..s.outcome_count()).map(|k| Observation::soft(s.outcome_db(k))).collect()
            }
            SensorModel::Bearing(_) => (0..bearing::BINS)
                .map(|k| Observation::Bearing { bearing_deg: bearing::bin_centre_deg(k) })
                .collect(),
        }
    }

    /// P(outcome k | θ) for every cell: the filter's likelihood for the bit and the bearing bins (their
    /// outcomes are the filter's observations), the bin mass for the soft difference.
    pub fn outcome_likelihood(&self, pose: &Pose, k: usize, obs: &Observation, grid: &Grid, out: &mut [f64]) {
        match self {
            SensorModel::Soft(s) => s.outcome_likelihood(pose, k, grid, out),
            _ => {
                // An outcome always belongs to its own sensor, so this cannot fail.
                let _ = self.likelihood(pose, obs, grid, out);
            }
        }
    }

    /// The expected entropy reduction H(b) − E_z H(b | z) computed the slow, obvious way: a posterior
    /// per outcome. The fast `information_nats` must agree with it; tests hold them together.
    pub fn information_brute_force(&self, pose: &Pose, belief: &Belief) -> f64 {
        let grid = belief.grid();
        let mut like = vec![0.0; grid.len()];
        let mut expected_posterior_entropy = 0.0;
        for (k, obs) in self.outcomes().into_iter().enumerate() {
            self.outcome_likelihood(pose, k, &obs, grid, &mut like);
            let joint: Vec<f64> = belief.mass().iter().zip(&like).map(|(b, l)| b * l).collect();
            let p_z: f64 = joint.iter().sum();
            if p_z > 0.0 {
                let posterior: Vec<f64> = joint.iter().map(|j| j / p_z).collect();
                expected_posterior_entropy += p_z * entropy_nats(&posterior);
            }
        }
        belief.entropy_nats() - expected_posterior_entropy
    }
}
