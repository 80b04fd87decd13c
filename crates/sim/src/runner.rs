//! One simulated hunt, and many of them in parallel with per-trial random streams.
//!
//! Conventions (the authors' simulator settles what the paper leaves open): the UAV starts at the
//! centre of the area heading north; the transmitter is uniform over the area; the first observation
//! is taken at the start pose before any move; every observation costs one period (1 / rate), the
//! first included, so a hunt that ends on its k-th observation took k / rate seconds. RFB charges the
//! rotation for every bearing (the first included) plus travel at the cruise speed. The UAV may leave
//! the area (no clamping). A hunt is localized the first time the max-norm reaches the threshold;
//! one whose next observation would end after `max_time_s` stops and counts as capped at the time it
//! stopped, which is never after the cap.
//!
//! The loop is `Hunt::step`, the same as the demo's, flight's and replay's; this adapter only draws
//! the observations from the simulated world, moves a kinematic vehicle and counts time.

use foxhunt_core::{Belief, Command, Hunt, Ne, Observation, Pose, Square, Step, Verdict};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::config::Scenario;
use crate::truth::{Transmitter, Walker, World, segments_per_window, with_thermal_noise};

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
    /// The transmitter this trial hunted (the same for every case of a study on the same trial,
    /// unless a case moves it outside the area); where it started, if it walks.
    pub target: Ne,
    /// The hunt claimed a cell within the success radius of where the transmitter is at the end
    /// (`TruthConfig::success_radius_m`): a location, or a cell of the outside ring that reached the
    /// threshold.
    #[serde(default)]
    pub success: bool,
    /// The transmitter is within the success radius of the most probable cell at the end, whatever
    /// the verdict, and the belief's mass within that radius: the event and the probability the hunt
    /// gave it, for calibration.
    #[serde(default)]
    pub within_radius: bool,
    #[serde(default)]
    pub radius_mass: f64,
    /// With two transmitters (`TruthConfig::targets`): where the second is. With two, `success` is
    /// both found: each within the success radius of its own located estimate.
    #[serde(default)]
    pub second_target: Option<Ne>,
    /// How many transmitters the hunt located (0, 1 or 2).
    #[serde(default)]
    pub located: u32,
    /// The second-source check found a second transmitter (`Hunt::second_check`).
    #[serde(default)]
    pub second_suspected: bool,
}

/// Independent random streams of one trial. Every policy in a study gets the same streams for the
/// same trial, so differences between policies are not noise from different draws.
pub struct TrialStreams {
    pub target: ChaCha8Rng,
    pub observations: ChaCha8Rng,
    pub policy: ChaCha8Rng,
    /// Gusts and GPS error (`TruthConfig::wind_mps`, `pose_sd_m`), apart from the observations so
    /// that a world with them keeps the same observation noise.
    pub world: ChaCha8Rng,
    /// The transmitter's walk (`TruthConfig::target_speed_mps`).
    pub motion: ChaCha8Rng,
    /// Whether each tick is heard (`TruthConfig::duty`, `ref_snr_db`).
    pub link: ChaCha8Rng,
    /// Where a second transmitter is (`TruthConfig::targets`).
    pub second: ChaCha8Rng,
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
            world: ChaCha8Rng::seed_from_u64(mix(base ^ 4)),
            motion: ChaCha8Rng::seed_from_u64(mix(base ^ 5)),
            link: ChaCha8Rng::seed_from_u64(mix(base ^ 6)),
            second: ChaCha8Rng::seed_from_u64(mix(base ^ 7)),
        }
    }
}

/// The transmitter position of a trial: uniform over the search area, or (robustness study) uniform
/// over the band up to `target_outside_m` beyond its edge.
pub fn draw_target(scenario: &Scenario, rng: &mut impl Rng) -> Ne {
    let area = scenario.area();
    let (lo, hi) = (area.origin(), area.far_corner());
    let inside = Ne::new(rng.random_range(lo.north_m..hi.north_m), rng.random_range(lo.east_m..hi.east_m));
    let Some(band_m) = scenario.config.truth.target_outside_m else {
        return inside;
    };
    let min_m = scenario.config.truth.target_outside_min_m;
    // Outside the area by at least `min_m` on the nearer axis: beyond the area grown by it.
    let beyond_min = |p: Ne| {
        p.north_m < lo.north_m - min_m
            || p.north_m > hi.north_m + min_m
            || p.east_m < lo.east_m - min_m
            || p.east_m > hi.east_m + min_m
    };
    // Rejection sampling from the enlarged square; the draw count is random but the stream is the
    // trial's own, so it stays reproducible.
    loop {
        let p = Ne::new(
            rng.random_range(lo.north_m - band_m..hi.north_m + band_m),
            rng.random_range(lo.east_m - band_m..hi.east_m + band_m),
        );
        if !area.contains(p) && (min_m == 0.0 || beyond_min(p)) {
            return p;
        }
    }
}

/// A second transmitter: uniform over the search area, at least `TruthConfig::target_separation_m`
/// from `first` (which the validated separation, at most half the area, always leaves room for).
pub fn draw_second(scenario: &Scenario, first: Ne, rng: &mut impl Rng) -> Ne {
    let area = scenario.area();
    let (lo, hi) = (area.origin(), area.far_corner());
    loop {
        let p = Ne::new(rng.random_range(lo.north_m..hi.north_m), rng.random_range(lo.east_m..hi.east_m));
        if p.distance_m(first) >= scenario.config.truth.target_separation_m {
            return p;
        }
    }
}

/// Sees every step of a hunt: the observation, the pose it was taken at, what the step decided and
/// the hunt after it (its belief, for traces, journals and live views). It only looks: the hunt is
/// the same with or without one.
pub trait Observer {
    fn on_step(&mut self, time_s: f64, pose: &Pose, obs: &Observation, step: &Step, hunt: &Hunt);
}

impl Observer for () {
    fn on_step(&mut self, _: f64, _: &Pose, _: &Observation, _: &Step, _: &Hunt) {}
}

impl<O: Observer> Observer for &mut O {
    fn on_step(&mut self, time_s: f64, pose: &Pose, obs: &Observation, step: &Step, hunt: &Hunt) {
        (**self).on_step(time_s, pose, obs, step, hunt);
    }
}

/// Two observers, each told of every step in turn.
impl<A: Observer, B: Observer> Observer for (A, B) {
    fn on_step(&mut self, time_s: f64, pose: &Pose, obs: &Observation, step: &Step, hunt: &Hunt) {
        self.0.on_step(time_s, pose, obs, step, hunt);
        self.1.on_step(time_s, pose, obs, step, hunt);
    }
}

/// How a hunt that ended at `time_s` with `belief` did, the transmitter having started at `start` and
/// being at `now`.
struct End<'a> {
    belief: &'a Belief,
    start: Ne,
    now: Ne,
    time_s: f64,
    verdict: Verdict,
    observations: u32,
    /// The verdict claimed a cell (`Hunt::claimed_cell`).
    claimed_cell: bool,
    /// A second transmitter, where the hunt located transmitters, and whether it suspected a second.
    second: Option<Ne>,
    located: Vec<Ne>,
    second_suspected: bool,
    /// When the hunt claims squares (`Hunt::claims_squares`): the square it claimed, or without a
    /// claim the one it would (`Hunt::estimate`). The estimate and max-norm are then that square's.
    square: Option<Square>,
}

/// `radius_m`: the success radius.
fn outcome(end: End, radius_m: f64) -> TrialOutcome {
    let End {
        belief,
        start,
        now,
        time_s,
        verdict,
        observations,
        claimed_cell,
        second,
        located,
        second_suspected,
        square,
    } = end;
    let grid = belief.grid();
    let best = belief.argmax();
    let estimate = square.map_or(grid.centre(best), |s| s.centre);
    // With two transmitters, the final belief is scored against the nearer of them.
    let now = match second {
        Some(b) if b.distance_m(estimate) < now.distance_m(estimate) => b,
        _ => now,
    };
    let truth = grid.cell_of(now);
    let error_m = estimate.distance_m(now);
    let within_radius = error_m <= radius_m;
    TrialOutcome {
        time_s,
        capped: verdict == Verdict::Capped,
        verdict,
        observations,
        max_norm: square.map_or(belief.max_norm(), |s| s.mass),
        hit: square.map_or(truth == Some(best), |s| s.contains(now)),
        in_cred95: truth.is_some_and(|t| belief.in_credible_region(t, 0.95)),
        error_m,
        target: start,
        success: match second {
            None => claimed_cell && located.first().is_some_and(|x| x.distance_m(now) <= radius_m),
            Some(b) => both_found(&located, [start, b], radius_m),
        },
        within_radius,
        radius_mass: belief.mass_within_m(estimate, radius_m),
        second_target: second,
        located: located.len() as u32,
        second_suspected,
    }
}

/// Two estimates, each within `radius_m` of its own transmitter (either pairing).
fn both_found(located: &[Ne], [a, b]: [Ne; 2], radius_m: f64) -> bool {
    let near = |x: Ne, t: Ne| x.distance_m(t) <= radius_m;
    match located {
        &[x, y] => (near(x, a) && near(y, b)) || (near(x, b) && near(y, a)),
        _ => false,
    }
}

/// Runs one hunt to its verdict.
pub fn run_trial(
    scenario: &Scenario,
    target: Ne,
    streams: &mut TrialStreams,
    observer: &mut impl Observer,
) -> TrialOutcome {
    let mut hunt = scenario.hunt.clone();
    let cfg = &scenario.config.hunt;
    let rotate_for_bearing = cfg.sensor == foxhunt_core::SensorKind::Rfb;
    let dt_s = cfg.dt_s();
    let mut world = World::new(scenario);
    let mut pose = hunt.start_pose();
    let mut time_s = 0.0;
    let mut observations = 0u32;
    let radius_m = scenario.config.truth.success_radius_m;
    // The transmitter is at `target` when the first observation is taken, and walks from there.
    let mut walker = Walker::new(target, scenario.config.truth.target_speed_mps, &mut streams.motion);
    let mut walked_to_s = None;
    let mut transmitter = Transmitter::new(scenario);
    let segments = segments_per_window(cfg.rate_hz);
    let second =
        (scenario.config.truth.targets == 2).then(|| draw_second(scenario, target, &mut streams.second));
    loop {
        // Each observation costs its period; a bearing costs the rotation it is taken in.
        time_s = if rotate_for_bearing { time_s + cfg.rotation_s } else { (observations + 1) as f64 * dt_s };
        if let Some(from_s) = walked_to_s.replace(time_s) {
            walker.advance(time_s - from_s, &mut streams.motion);
        }
        let now = walker.position();
        // Scored on the belief the first location rests on (the second's, once the hunt looks for
        // one, is scored by `success` alone).
        fn ended(hunt: &foxhunt_core::Hunt) -> (&foxhunt_core::Belief, Vec<Ne>, bool, Option<Square>) {
            // A claimed square, or the current belief's best (the first's is the claimed one).
            let square =
                hunt.claims_squares().then(|| hunt.claimed_square().unwrap_or_else(|| hunt.estimate()));
            (hunt.first_belief().unwrap_or(hunt.belief()), hunt.located(), hunt.peeled_at().is_some(), square)
        }
        let end = |(belief, located, second_suspected, square), verdict, observations, claimed_cell| End {
            belief,
            start: target,
            now,
            time_s,
            verdict,
            observations,
            claimed_cell,
            second,
            located,
            second_suspected,
            square,
        };
        // The reading is drawn whether or not it is heard, so that worlds that differ only in what is
        // heard share every reading's noise.
        let reading = world.observe(scenario, hunt.sensor(), &pose, now, second, &mut streams.observations);
        let obs = match transmitter.heard(pose.pos, now, &mut streams.link) {
            Some(louder_db) => with_thermal_noise(reading, louder_db, segments, &mut streams.link),
            None => Observation::Silent,
        };
        observations += 1;
        // The filter is told where the vehicle is by its GPS, with its error.
        let told = world.reported_pose(&pose, &mut streams.world);
        // A refused update (a contradiction under a zero mistake rate) leaves the belief as it was;
        // the observation still cost its time.
        let step = hunt.step(time_s, &told, Some(&obs), &mut streams.policy);
        observer.on_step(time_s, &told, &obs, &step, &hunt);
        if let Some(v) = step.verdict {
            return outcome(end(ended(&hunt), v, observations, hunt.claimed_cell().is_some()), radius_m);
        }
        match step.command {
            Command::Move(action) => {
                pose = action.apply(&pose, dt_s);
                pose.pos = world.gust(pose.pos, dt_s, &mut streams.world);
            }
            Command::MeasureAt { at } => {
                time_s += pose.pos.distance_m(at) / cfg.speed_mps;
                pose = Pose::new(at, pose.heading_deg);
            }
            // `step` holds only with a verdict, handled above.
            Command::Hold => {
                return outcome(end(ended(&hunt), Verdict::Capped, observations, false), radius_m);
            }
        }
    }
}
