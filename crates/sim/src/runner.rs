//! One simulated hunt, and many of them in parallel with per-trial random streams.
//!
//! Conventions (the authors' simulator settles what the paper leaves open): the UAV starts at the
//! centre of the area heading north; the transmitter is uniform over the area; the first observation
//! is taken at the start pose before any move; every observation costs one period (1 / rate), the
//! first included, so a hunt that ends on its k-th observation took k / rate seconds. RFB charges the
//! rotation for every bearing (the first included) plus travel at the cruise speed. The UAV may leave
//! the area (no clamping). A hunt is localized the first time the max-norm reaches the threshold;
//! one not localized by `max_time_s` stops there and counts as capped at that time.

use foxhunt_core::planner::RfbPlanner;
use foxhunt_core::{Approach, Belief, Hunt, Ne, Observation, Pose, SensorModel};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::config::{PolicyKind, Scenario, SensorKind};
use crate::truth::World;

/// What a hunt concluded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Verdict {
    /// One cell inside the search area reached the max-norm threshold.
    Located,
    /// The belief says the transmitter is outside the search area: not found.
    Outside,
    /// Neither before the time cap.
    Capped,
}

/// How one trial ended, with the calibration figures of its final belief.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrialOutcome {
    /// Localization time, or the time at which the trial stopped otherwise.
    pub time_s: f64,
    pub capped: bool,
    pub verdict: Verdict,
    pub observations: u32,
    /// Belief max-norm at termination.
    pub max_norm: f64,
    /// The true transmitter lies in the most probable cell.
    pub hit: bool,
    /// The true transmitter lies in the reported 95% credible region.
    pub in_cred95: bool,
    /// Distance from the most probable cell's centre to the truth, m.
    pub error_m: f64,
}

/// Independent random streams of one trial. Every policy in a study gets the same streams for the
/// same trial, so differences between policies are not noise from different draws.
pub struct TrialStreams {
    pub target: ChaCha8Rng,
    pub observations: ChaCha8Rng,
    pub policy: ChaCha8Rng,
}

/// SplitMix64: spreads (seed, trial, purpose) over the seed space so streams never overlap.
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl TrialStreams {
    pub fn new(seed: u64, trial: u64) -> Self {
        let base = mix(seed ^ mix(trial));
        Self {
            target: ChaCha8Rng::seed_from_u64(mix(base ^ 1)),
            observations: ChaCha8Rng::seed_from_u64(mix(base ^ 2)),
            policy: ChaCha8Rng::seed_from_u64(mix(base ^ 3)),
        }
    }
}

/// The transmitter position of a trial: uniform over the search area, or (robustness study) uniform
/// over the band up to `target_outside_m` beyond its edge.
pub fn draw_target(scenario: &Scenario, rng: &mut impl Rng) -> Ne {
    let (lo, hi) = (scenario.area.origin(), scenario.area.far_corner());
    let inside = Ne::new(rng.random_range(lo.north_m..hi.north_m), rng.random_range(lo.east_m..hi.east_m));
    let Some(band_m) = scenario.config.truth.target_outside_m else {
        return inside;
    };
    // Rejection sampling from the enlarged square; the draw count is random but the stream is the
    // trial's own, so it stays reproducible.
    loop {
        let p = Ne::new(
            rng.random_range(lo.north_m - band_m..hi.north_m + band_m),
            rng.random_range(lo.east_m - band_m..hi.east_m + band_m),
        );
        if !scenario.area.contains(p) {
            return p;
        }
    }
}

/// The pose every hunt starts from: centre of the area, heading north.
pub fn start_pose(scenario: &Scenario) -> Pose {
    Pose::new(scenario.area.centre_of_area(), 0.0)
}

/// Declared outside once this much of the belief is in the outside ring.
const OUTSIDE_DECISION_MASS: f64 = 0.95;

/// Whether the hunt may stop, and with what verdict.
pub fn verdict(scenario: &Scenario, belief: &Belief) -> Option<Verdict> {
    let best = belief.argmax();
    if belief.mass()[best] >= scenario.config.threshold {
        return Some(if scenario.in_area(best) { Verdict::Located } else { Verdict::Outside });
    }
    if scenario.config.outside_margin_m > 0.0 {
        let outside: f64 =
            belief.mass().iter().enumerate().filter(|&(i, _)| !scenario.in_area(i)).map(|(_, m)| m).sum();
        if outside >= OUTSIDE_DECISION_MASS {
            return Some(Verdict::Outside);
        }
    }
    None
}

/// Receives each observation, the pose it was taken at and the belief after it (for traces, the demo
/// and live views).
pub trait Observer {
    fn on_observation(&mut self, time_s: f64, pose: &Pose, obs: &Observation, belief: &Belief);
}

impl Observer for () {
    fn on_observation(&mut self, _: f64, _: &Pose, _: &Observation, _: &Belief) {}
}

fn outcome(belief: &Belief, target: Ne, time_s: f64, verdict: Verdict, observations: u32) -> TrialOutcome {
    let grid = belief.grid();
    let best = belief.argmax();
    let truth = grid.cell_of(target);
    TrialOutcome {
        time_s,
        capped: verdict == Verdict::Capped,
        verdict,
        observations,
        max_norm: belief.max_norm(),
        hit: truth == Some(best),
        in_cred95: truth.is_some_and(|t| belief.credible_region(0.95).contains(&t)),
        error_m: grid.centre(best).distance_m(target),
    }
}

/// Runs one hunt to localization or the cap.
pub fn run_trial(
    scenario: &Scenario,
    sensor: SensorKind,
    policy: PolicyKind,
    target: Ne,
    streams: &mut TrialStreams,
    observer: &mut impl Observer,
) -> TrialOutcome {
    match sensor {
        SensorKind::Rfb => run_rfb(scenario, target, streams, observer),
        _ => run_ticks(scenario, sensor, policy, target, streams, observer),
    }
}

fn run_ticks(
    scenario: &Scenario,
    sensor: SensorKind,
    policy: PolicyKind,
    target: Ne,
    streams: &mut TrialStreams,
    observer: &mut impl Observer,
) -> TrialOutcome {
    let cfg = &scenario.config;
    let planner = match policy {
        PolicyKind::Greedy => foxhunt_core::Planner::Greedy,
        PolicyKind::TwoStep => foxhunt_core::Planner::TwoStep,
        PolicyKind::Random => foxhunt_core::Planner::Random,
    };
    let model = scenario.sensor_model(sensor);
    let mut hunt = Hunt::with_belief(scenario.prior(), model.clone(), planner, scenario.actions.clone())
        .with_subcells(cfg.subcells)
        .with_offset_prior(cfg.offset_prior_sd_db)
        .with_approach(Approach::new(cfg.approach_nats));
    if let Some(fence) = scenario.geofence() {
        hunt = hunt.with_geofence(fence);
    }
    let mut world = World::new(scenario, sensor);
    let dt_s = scenario.dt_s();
    let mut pose = start_pose(scenario);
    let mut observations = 0u32;
    loop {
        let obs = world.observe(scenario, &model, &pose, target, &mut streams.observations);
        // A refused update (a contradiction under a zero mistake rate) leaves the belief as it was;
        // the observation still cost its period.
        let _ = hunt.observe(&pose, &obs);
        observations += 1;
        let time_s = observations as f64 * dt_s;
        observer.on_observation(time_s, &pose, &obs, hunt.belief());
        if let Some(v) = verdict(scenario, hunt.belief()) {
            return outcome(hunt.belief(), target, time_s, v, observations);
        }
        if time_s >= cfg.max_time_s - 1e-9 {
            return outcome(hunt.belief(), target, time_s, Verdict::Capped, observations);
        }
        pose = hunt.next_action(&pose, dt_s, &mut streams.policy).apply(&pose, dt_s);
    }
}

fn run_rfb(
    scenario: &Scenario,
    target: Ne,
    streams: &mut TrialStreams,
    observer: &mut impl Observer,
) -> TrialOutcome {
    let cfg = &scenario.config;
    let model = SensorModel::Bearing(scenario.bearing.clone());
    let planner = RfbPlanner::new(&scenario.grid, &scenario.bearing);
    let mut hunt = Hunt::with_belief(
        scenario.prior(),
        model.clone(),
        foxhunt_core::Planner::Greedy,
        scenario.actions.clone(),
    )
    .with_subcells(scenario.config.subcells);
    let mut pose = start_pose(scenario);
    let mut time_s = 0.0;
    let mut observations = 0u32;
    loop {
        time_s += cfg.rotation_s;
        let obs = model.sample(&pose, target, &mut streams.observations);
        let _ = hunt.observe(&pose, &obs);
        observations += 1;
        observer.on_observation(time_s, &pose, &obs, hunt.belief());
        if let Some(v) = verdict(scenario, hunt.belief()) {
            return outcome(hunt.belief(), target, time_s, v, observations);
        }
        let next = planner.choose(hunt.belief());
        let travel_s = pose.pos.distance_m(next) / cfg.speed_mps;
        // The next bearing would end after the cap: stop at the cap.
        if time_s + travel_s + cfg.rotation_s > cfg.max_time_s + 1e-9 {
            return outcome(hunt.belief(), target, cfg.max_time_s, Verdict::Capped, observations);
        }
        time_s += travel_s;
        pose = Pose::new(next, pose.heading_deg);
    }
}
