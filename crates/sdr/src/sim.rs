//! Synthetic IQ: a transmitter seen through a front or rear antenna on a moving vehicle.
//!
//! Each sample block is computed from the vehicle pose at that instant (through [`PoseSource`]), the
//! antenna's gain table at the transmitter's relative bearing, free-space path loss, the transmitter's
//! power schedule (continuous, pulsed, bursty), thermal noise, the RTL-SDR DC spike and the dongle's gain
//! offset. Two sources built from the same [`Scenario`] (two addresses with the same options, or
//! [`Scenario::pair`]) see the same transmitter schedule and independent noise, like two dongles.
//!
//! A [`World`] makes the front-minus-rear difference depart from the patterns in a known way, drawn
//! once per measurement window and shared by both channels, so that an analysis of the hunt's
//! observations (`foxhunt analyze`) can be checked against it.

use std::f64::consts::PI;
use std::path::Path;
use std::sync::Arc;
use std::time::Duration;

use num_complex::{Complex32, Complex64};
use rand::{Rng, SeedableRng, rngs::SmallRng};
use rand_distr::StandardNormal;

use foxhunt_core::sensor::ConeRegion;
use foxhunt_core::sensor::fov::ConeEdges;
use foxhunt_core::{Ne, Pose};

use crate::address::{Address, freq_mhz_to_hz, rate_hz, take_in};
use foxhunt_core::antenna::Antenna;
use foxhunt_core::rotation::{Sample, parse_csv};

use crate::source::{IqSource, SdrError};

/// Noise power per sample (full scale = 1): -27 dBFS leaves headroom for strong carriers in u8.
pub const NOISE_POWER: f64 = 2e-3;
/// Bandwidth in which `snr_db` is defined: one bin of a 1024-point FFT at 2.4 MS/s, the observer's
/// default, so a boresight carrier at `snr_db` reads about `snr_db - 1.8 dB` (Hann noise bandwidth).
pub const SNR_REFERENCE_BW_HZ: f64 = 2.4e6 / 1024.0;
/// Distance at which `snr_db` holds; free-space loss (20 dB/decade) applies from there.
pub const REFERENCE_DISTANCE_M: f64 = 100.0;

/// Where the vehicle is at time `t_s` (seconds of sample time since the source started).
pub trait PoseSource: Send + Sync {
    fn pose_at(&self, t_s: f64) -> Pose;
}

impl<F: Fn(f64) -> Pose + Send + Sync> PoseSource for F {
    fn pose_at(&self, t_s: f64) -> Pose {
        self(t_s)
    }
}

/// A vehicle standing at `pose` and turning at `rate_deg_s` (0 for still).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Turning {
    pub pose: Pose,
    pub rate_deg_s: f64,
}

impl PoseSource for Turning {
    fn pose_at(&self, t_s: f64) -> Pose {
        Pose::new(self.pose.pos, self.pose.heading_deg + self.rate_deg_s * t_s)
    }
}

/// Antenna gain in dB against bearing relative to the vehicle's nose (degrees, clockwise), linearly
/// interpolated and wrapped at 360°.
#[derive(Debug, Clone, PartialEq)]
pub struct GainPattern {
    /// Sorted by bearing in [0, 360).
    points: Vec<(f64, f64)>,
}

impl GainPattern {
    pub fn from_points(mut points: Vec<(f64, f64)>) -> Result<Self, SdrError> {
        if points.is_empty() || points.iter().any(|(b, g)| !b.is_finite() || !g.is_finite()) {
            return Err(SdrError::out_of_range(
                "gain pattern",
                "at least one finite (bearing, gain) point",
                points.len(),
            ));
        }
        points.iter_mut().for_each(|(b, _)| *b = b.rem_euclid(360.0));
        points.sort_by(|a, b| a.0.total_cmp(&b.0));
        Ok(Self { points })
    }

    /// A cardioid-like directional antenna pointing at `boresight_deg`: power ((1 + cos θ) / 2)², with a
    /// 25 dB floor standing for the back lobe (front-to-back ratio of a Moxon).
    pub fn cardioid(boresight_deg: f64) -> Self {
        let floor = 10f64.powf(-25.0 / 10.0);
        let points = (0..360)
            .map(|deg| {
                let theta = (deg as f64 - boresight_deg).to_radians();
                let power = ((1.0 + theta.cos()) / 2.0).powi(2) * (1.0 - floor) + floor;
                (deg as f64, 10.0 * power.log10())
            })
            .collect();
        Self { points }
    }

    /// Front and rear tables from a rotation CSV, read by the one reader (`foxhunt_core::rotation`,
    /// the rules `foxhunt calibrate` reads by), each normalised to its own maximum (0 dB): the dongle
    /// offset is modelled separately.
    pub fn from_rotation_csv(path: &Path) -> Result<(Self, Self), SdrError> {
        let file = std::fs::File::open(path)
            .map_err(|source| SdrError::FileIo { path: path.to_path_buf(), source })?;
        let rotation = parse_csv(std::io::BufReader::new(file), &path.display().to_string())?;
        let table = |samples: &[Sample]| {
            let max = samples.iter().map(|s| s.strength_db).fold(f64::NEG_INFINITY, f64::max);
            Self::from_points(samples.iter().map(|s| (s.rel_bearing_deg, s.strength_db - max)).collect())
        };
        Ok((table(rotation.front())?, table(rotation.rear())?))
    }

    pub fn gain_db(&self, relative_bearing_deg: f64) -> f64 {
        let b = relative_bearing_deg.rem_euclid(360.0);
        let n = self.points.len();
        let upper = self.points.partition_point(|p| p.0 <= b);
        // Neighbours around b, wrapping past 360° at either end.
        let (lo, hi) = match upper {
            0 => (self.points[n - 1], (self.points[0].0, self.points[0].1)),
            u if u == n => (self.points[n - 1], (self.points[0].0 + 360.0, self.points[0].1)),
            u => (self.points[u - 1], self.points[u]),
        };
        let lo_b = if lo.0 > b { lo.0 - 360.0 } else { lo.0 };
        let span = hi.0 - lo_b;
        if span <= 0.0 {
            return lo.1;
        }
        lo.1 + (hi.1 - lo.1) * (b - lo_b) / span
    }
}

/// When the transmitter is on and how loud.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Emission {
    /// No transmitter (noise only).
    Off,
    Continuous,
    /// `pulse_s` on every `period_s`, the first pulse starting at `phase_s`.
    Pulsed {
        pulse_s: f64,
        period_s: f64,
        phase_s: f64,
    },
    /// A new level every `block_s`, uniform in [-depth_db, 0] dB (a phone on a call).
    Bursty {
        block_s: f64,
        depth_db: f64,
    },
}

/// One transmitter and the radio environment, shared by the front and rear channels.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// Transmitter position in the local frame.
    pub tx_pos: Ne,
    pub tx_freq_hz: f64,
    /// Carrier-to-noise ratio at 0 dB antenna gain, [`REFERENCE_DISTANCE_M`] away, in
    /// [`SNR_REFERENCE_BW_HZ`].
    pub snr_db: f64,
    pub emission: Emission,
    pub front_pattern: GainPattern,
    pub rear_pattern: GainPattern,
    /// DC spike power over the noise in [`SNR_REFERENCE_BW_HZ`].
    pub dc_spike_db: f64,
    /// Shared by both channels (emission schedule); each channel's noise is seeded from it too.
    pub seed: u64,
    /// A second transmitter on the frequency, if any.
    pub second: Option<SecondTx>,
}

/// A second transmitter on the first's frequency (two handhelds on one channel): always on, its
/// carrier `offset_hz` from the first's. Within one FFT bin of it their powers add (the carriers'
/// phases drift apart from segment to segment); further apart each is its own peak. Its gains are the
/// patterns' in every world: the world's per-window draws are the first's.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SecondTx {
    pub pos: Ne,
    /// As the first's `snr_db`.
    pub snr_db: f64,
    pub offset_hz: f64,
}

impl Scenario {
    /// A front and a rear source on the same pose, sample rate and tuning.
    pub fn pair(
        self: &Arc<Self>,
        pose: Arc<dyn PoseSource>,
        sample_rate_hz: f64,
        center_freq_hz: f64,
        rear_gain_offset_db: f64,
    ) -> (SimSource, SimSource) {
        let make = |channel, gain_db| {
            SimSource::new(self.clone(), pose.clone(), channel, gain_db, sample_rate_hz, center_freq_hz)
        };
        (make(Antenna::Front, 0.0), make(Antenna::Rear, rear_gain_offset_db))
    }

    /// The transmitter's power factor (linear, 1 = full) at time `t_s`.
    pub fn emission_factor(&self, t_s: f64) -> f64 {
        match self.emission {
            Emission::Off => 0.0,
            Emission::Continuous => 1.0,
            Emission::Pulsed { pulse_s, period_s, phase_s } => {
                if (t_s - phase_s).rem_euclid(period_s) < pulse_s { 1.0 } else { 0.0 }
            }
            Emission::Bursty { block_s, depth_db } => {
                let block = (t_s / block_s).floor() as i64 as u64;
                let uniform = (splitmix64(self.seed ^ block.wrapping_mul(0x9e37_79b9)) >> 11) as f64
                    / (1u64 << 53) as f64;
                10f64.powf(-depth_db * uniform / 10.0)
            }
        }
    }

    fn pattern(&self, channel: Antenna) -> &GainPattern {
        match channel {
            Antenna::Front => &self.front_pattern,
            Antenna::Rear => &self.rear_pattern,
        }
    }
}

/// How the world departs from the antenna patterns, drawn afresh for every measurement window. Both
/// channels of a [`Scenario`] draw the same values for a window (from the scenario's seed and the
/// window's number), as one propagation path seen through two antennas.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum World {
    /// The patterns as they are: the difference follows them, plus thermal noise.
    Patterns,
    /// The paper's cone model. With the transmitter's relative bearing in the front or rear cone of
    /// width `cone_width_deg`, the louder antenna is the wrong one with probability `mistake_rate`;
    /// between the cones it is either one with probability 0.5. The difference keeps the patterns'
    /// magnitude, at least [`CONE_CLEAR_DB`] so that thermal noise cannot flip it, and takes its sign
    /// from that draw.
    Cones { cone_width_deg: f64, mistake_rate: f64 },
    /// The antenna model's world with fading: a Gaussian of sd `sd_db` added to the front-minus-rear
    /// difference, half to each channel with opposite signs.
    Fading { sd_db: f64 },
}

/// The least front-minus-rear difference of the cone world, dB: the patterns' difference passes
/// through 0 near the cone edges, where a little thermal noise would decide the bit instead of the
/// world's draw.
pub const CONE_CLEAR_DB: f64 = 3.0;

impl World {
    /// Checks the world's parameters (a probability, a cone width, a deviation).
    pub fn validate(&self) -> Result<(), SdrError> {
        match *self {
            World::Patterns => Ok(()),
            World::Cones { cone_width_deg, mistake_rate } => {
                if !(cone_width_deg > 0.0 && cone_width_deg <= 180.0) {
                    return Err(SdrError::out_of_range("cone_width_deg", "(0, 180] degrees", cone_width_deg));
                }
                if !(0.0..=1.0).contains(&mistake_rate) {
                    return Err(SdrError::out_of_range(
                        "mistake_rate",
                        "a probability in [0, 1]",
                        mistake_rate,
                    ));
                }
                Ok(())
            }
            World::Fading { sd_db } if sd_db.is_finite() && sd_db >= 0.0 => Ok(()),
            World::Fading { sd_db } => Err(SdrError::out_of_range("sd_db", "a deviation >= 0 dB", sd_db)),
        }
    }
}

/// One window's draws: two uniforms in [0, 1) (the cone world's mistake and its coin between the
/// cones) and a standard normal (the fading), all from `seed` and the window's number alone.
fn window_draws(seed: u64, window: u64) -> (f64, f64, f64) {
    let base = splitmix64(seed ^ splitmix64(window ^ 0x5eed_0f3a));
    let unit = |salt: u64| (splitmix64(base ^ salt) >> 11) as f64 / (1u64 << 53) as f64;
    let (mistake, coin) = (unit(1), unit(2));
    // Box–Muller; 1 − u lies in (0, 1], so the logarithm is finite.
    let normal = (-2.0 * (1.0 - unit(3)).ln()).sqrt() * (2.0 * PI * unit(4)).cos();
    (mistake, coin, normal)
}

fn splitmix64(mut x: u64) -> u64 {
    x = x.wrapping_add(0x9e37_79b9_7f4a_7c15);
    x = (x ^ (x >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    x ^ (x >> 31)
}

/// The options of a `sim:` address that belong to one dongle, not to the scenario both antennas share.
pub const PER_CHANNEL_OPTIONS: [&str; 2] = ["gain_db", "dc_db"];

/// Checks that two addresses meant as the front and rear antennas of one scenario are that: when both
/// are `sim:`, `sim:front` and `sim:rear` with the same options (the transmitter, seed, rate, tuning
/// and the rest), except [`PER_CHANNEL_OPTIONS`]. Numbers compare by value (`1e3` is `1000`). Any other
/// pair of addresses passes.
pub fn check_pair(front: &str, rear: &str) -> Result<(), SdrError> {
    let (front, rear) = (Address::parse(front)?, Address::parse(rear)?);
    if front.scheme != "sim" || rear.scheme != "sim" {
        return Ok(());
    }
    let mismatch = |reason: String| SdrError::BadAddress { address: rear.original.clone(), reason };
    let antennas = ["front", "rear"];
    if !(antennas.contains(&front.body.as_str()) && antennas.contains(&rear.body.as_str())) {
        return Ok(()); // opening it names the antennas there are
    }
    if (front.body.as_str(), rear.body.as_str()) != ("front", "rear") {
        return Err(mismatch(format!(
            "the front antenna must be sim:front and the rear sim:rear (got sim:{} and sim:{})",
            front.body, rear.body
        )));
    }
    let same = |a: &str, b: &str| match (a.parse::<f64>(), b.parse::<f64>()) {
        (Ok(a), Ok(b)) => a == b,
        _ => a == b,
    };
    let keys = front.keys().chain(rear.keys()).filter(|k| !PER_CHANNEL_OPTIONS.contains(k));
    for key in keys {
        match (front.get(key), rear.get(key)) {
            (Some(a), Some(b)) if same(a, b) => {}
            (a, b) => {
                return Err(mismatch(format!(
                    "sim:front and sim:rear differ in {key} ({} vs {}): the two antennas share one \
                     scenario, so give both the same options (all but {})",
                    a.unwrap_or("not given"),
                    b.unwrap_or("not given"),
                    PER_CHANNEL_OPTIONS.join(" and ")
                )));
            }
        }
    }
    Ok(())
}

/// Samples per block sharing one pose and one emission level (0.1 ms at 2.4 MS/s).
const BLOCK: usize = 256;

/// One synthetic channel.
pub struct SimSource {
    scenario: Arc<Scenario>,
    pose: Arc<dyn PoseSource>,
    channel: Antenna,
    gain_db: f64,
    sample_rate_hz: f64,
    center_freq_hz: f64,
    rng: SmallRng,
    samples_done: u64,
    carrier: Complex64,
    /// The second transmitter's carrier (`Scenario::second`).
    carrier2: Complex64,
    /// End of the stream, if finite.
    total_samples: Option<u64>,
    world: World,
    /// The measurement window the world is drawn per, s (with a world other than the patterns).
    window_s: f64,
}

impl SimSource {
    pub fn new(
        scenario: Arc<Scenario>,
        pose: Arc<dyn PoseSource>,
        channel: Antenna,
        gain_db: f64,
        sample_rate_hz: f64,
        center_freq_hz: f64,
    ) -> Self {
        let channel_salt = match channel {
            Antenna::Front => 0x0f0f,
            Antenna::Rear => 0xf0f0,
        };
        let rng = SmallRng::seed_from_u64(splitmix64(scenario.seed ^ channel_salt));
        Self {
            scenario,
            pose,
            channel,
            gain_db,
            sample_rate_hz,
            center_freq_hz,
            rng,
            samples_done: 0,
            carrier: Complex64::new(1.0, 0.0),
            // A quarter turn from the first: their sum at the start is the powers' sum, not a peak.
            carrier2: Complex64::new(0.0, 1.0),
            total_samples: None,
            world: World::Patterns,
            window_s: 1.0,
        }
    }

    /// Departs from the patterns as `world` says, drawn once per window of `window_s` counted from
    /// the stream's first sample (where the dual capture cuts its windows). Give both channels the
    /// same world and window.
    pub fn with_world(mut self, world: World, window_s: f64) -> Result<Self, SdrError> {
        world.validate()?;
        if !(window_s.is_finite() && window_s > 0.0) {
            return Err(SdrError::out_of_range("window_s", "a positive duration", window_s));
        }
        self.world = world;
        self.window_s = window_s;
        Ok(self)
    }

    /// Samples per world window (at least one).
    fn window_len(&self) -> u64 {
        ((self.window_s * self.sample_rate_hz).round() as u64).max(1)
    }

    /// Ends the stream after `duration_s`.
    pub fn with_duration(mut self, duration_s: f64) -> Self {
        self.total_samples = Some((duration_s * self.sample_rate_hz).round() as u64);
        self
    }

    pub(crate) fn open_address(mut address: Address) -> Result<Self, SdrError> {
        let channel = match address.body.as_str() {
            "front" => Antenna::Front,
            "rear" => Antenna::Rear,
            other => {
                return Err(SdrError::BadAddress {
                    address: address.original.clone(),
                    reason: format!("sim: needs the antenna, sim:front or sim:rear (got {other:?})"),
                });
            }
        };
        let sample_rate_hz = rate_hz(&mut address, 2.4e6)?;
        let tx_freq_hz = freq_mhz_to_hz(&mut address, "tx_mhz")?.unwrap_or(432.7e6);
        // By default tuned 250 kHz above the transmitter (a quarter of the rate for slow rates), like
        // `observe --freq-mhz`, so the carrier sits clear of the DC spike.
        let center_freq_hz = freq_mhz_to_hz(&mut address, "freq_mhz")?
            .unwrap_or(tx_freq_hz + (sample_rate_hz / 4.0).min(250e3));
        let heading_deg = address.take_f64("heading_deg")?.unwrap_or(0.0);
        let pos =
            Ne::new(address.take_f64("north_m")?.unwrap_or(0.0), address.take_f64("east_m")?.unwrap_or(0.0));
        let pose = Pose::new(pos, heading_deg);
        // 100 turns a second is no vehicle, and a larger rate would overflow the heading in seconds.
        let rate_deg_s = take_in(&mut address, "rotate_dps", -36_000.0..=36_000.0, "-36000 ..= 36000 deg/s")?
            .unwrap_or(0.0);
        let bearing_deg = address.take_f64("bearing_deg")?;
        let distance_m = address.take_f64("distance_m")?;
        let tx_north = address.take_f64("tx_north_m")?;
        let tx_east = address.take_f64("tx_east_m")?;
        let tx_pos = match (tx_north, tx_east) {
            (Some(n), Some(e)) if bearing_deg.is_none() && distance_m.is_none() => Ne::new(n, e),
            (None, None) => {
                let d = distance_m.unwrap_or(REFERENCE_DISTANCE_M);
                if d <= 0.0 {
                    return Err(SdrError::out_of_range("sim option distance_m", "a positive distance", d));
                }
                pos + Ne::unit(bearing_deg.unwrap_or(0.0)) * d
            }
            _ => {
                return Err(SdrError::BadAddress {
                    address: address.original.clone(),
                    reason: "give the transmitter as bearing_deg[/distance_m] or as tx_north_m and tx_east_m, not both"
                        .into(),
                });
            }
        };
        // A carrier beyond ±100 dB of the noise is below any receiver's noise or far past full scale.
        let snr_db = take_in(&mut address, "snr_db", -100.0..=100.0, "-100 ..= 100 dB")?.unwrap_or(20.0);
        let pulse_ms = address.take_f64("pulse_ms")?;
        let burst_ms = address.take_f64("burst_ms")?;
        let period_s = take_in(&mut address, "period_s", 1e-3..=3600.0, "1 ms ..= 1 h")?.unwrap_or(1.0);
        let phase_s = address.take_f64("phase_s")?.unwrap_or(0.25);
        let depth_db =
            take_in(&mut address, "burst_depth_db", 0.0..=100.0, "a depth in 0 ..= 100 dB")?.unwrap_or(20.0);
        let emission = match (address.take_bool("tx")?.unwrap_or(true), pulse_ms, burst_ms) {
            (false, _, _) => Emission::Off,
            (true, None, None) => Emission::Continuous,
            (true, Some(ms), None) if ms > 0.0 && ms / 1e3 < period_s => {
                Emission::Pulsed { pulse_s: ms / 1e3, period_s, phase_s }
            }
            (true, None, Some(ms)) if ms > 0.0 => Emission::Bursty { block_s: ms / 1e3, depth_db },
            _ => {
                return Err(SdrError::BadAddress {
                    address: address.original.clone(),
                    reason: "pulse_ms (0 < pulse_ms < period_s * 1000) and burst_ms (> 0) exclude each other"
                        .into(),
                });
            }
        };
        let (front_pattern, rear_pattern) = match address.take("pattern") {
            None => (GainPattern::cardioid(0.0), GainPattern::cardioid(180.0)),
            Some(name) if name == "cardioid" => (GainPattern::cardioid(0.0), GainPattern::cardioid(180.0)),
            Some(path) => GainPattern::from_rotation_csv(Path::new(&path))?,
        };
        let gain_db = take_in(&mut address, "gain_db", -100.0..=100.0, "-100 ..= 100 dB")?.unwrap_or(0.0);
        let dc_spike_db = take_in(&mut address, "dc_db", -200.0..=100.0, "-200 ..= 100 dB")?.unwrap_or(10.0);
        let seed = match address.take("seed") {
            None => 1,
            Some(raw) => raw.parse::<u64>().map_err(|_| {
                SdrError::out_of_range("sim option seed", "a whole number in 0 ..= 18446744073709551615", raw)
            })?,
        };
        let duration_s = address.take_f64("duration_s")?;
        address.finish()?;
        let scenario = Arc::new(Scenario {
            tx_pos,
            tx_freq_hz,
            snr_db,
            emission,
            front_pattern,
            rear_pattern,
            dc_spike_db,
            seed,
            second: None,
        });
        let pose: Arc<dyn PoseSource> = Arc::new(Turning { pose, rate_deg_s });
        let mut source = Self::new(scenario, pose, channel, gain_db, sample_rate_hz, center_freq_hz);
        if let Some(d) = duration_s {
            if d <= 0.0 {
                return Err(SdrError::out_of_range("sim option duration_s", "a positive duration", d));
            }
            source = source.with_duration(d);
        }
        Ok(source)
    }

    /// This channel's antenna gain towards the transmitter seen from `pose`, in the world's window
    /// number `window`, dB.
    fn gain_db(&self, pose: &Pose, window: u64) -> f64 {
        let tx = self.scenario.tx_pos;
        let b = pose.relative_bearing_deg(tx);
        let sign = match self.channel {
            Antenna::Front => 1.0,
            Antenna::Rear => -1.0,
        };
        match self.world {
            World::Patterns => self.scenario.pattern(self.channel).gain_db(b),
            World::Cones { cone_width_deg, mistake_rate } => {
                let (front, rear) =
                    (self.scenario.front_pattern.gain_db(b), self.scenario.rear_pattern.gain_db(b));
                let (mistake, coin, _) = window_draws(self.scenario.seed, window);
                let front_louder = match ConeEdges::new(pose, cone_width_deg).region(tx) {
                    ConeRegion::Front => mistake >= mistake_rate,
                    ConeRegion::Rear => mistake < mistake_rate,
                    ConeRegion::Between => coin < 0.5,
                };
                let magnitude = (front - rear).abs().max(CONE_CLEAR_DB);
                let diff = if front_louder { magnitude } else { -magnitude };
                0.5 * (front + rear) + sign * 0.5 * diff
            }
            World::Fading { sd_db } => {
                let (_, _, normal) = window_draws(self.scenario.seed, window);
                self.scenario.pattern(self.channel).gain_db(b) + sign * 0.5 * sd_db * normal
            }
        }
    }

    /// Carrier amplitude (before the dongle gain) for the block starting at `t_s`, in world window
    /// `window`.
    fn carrier_amplitude(&self, t_s: f64, window: u64) -> f64 {
        let factor = self.scenario.emission_factor(t_s);
        if factor == 0.0 {
            return 0.0;
        }
        let pose = self.pose.pose_at(t_s);
        let gain_db = self.gain_db(&pose, window);
        self.amplitude_at(&pose, self.scenario.tx_pos, self.scenario.snr_db + gain_db) * factor.sqrt()
    }

    /// The second transmitter's carrier amplitude for the block starting at `t_s` (0 without one).
    fn second_amplitude(&self, t_s: f64) -> f64 {
        let Some(second) = self.scenario.second else {
            return 0.0;
        };
        let pose = self.pose.pose_at(t_s);
        let gain_db = self.scenario.pattern(self.channel).gain_db(pose.relative_bearing_deg(second.pos));
        self.amplitude_at(&pose, second.pos, second.snr_db + gain_db)
    }

    /// The amplitude of a carrier from `tx` seen at `pose`, `snr_db` above the noise (the antenna
    /// gain in it) at the reference distance, falling as free space does.
    fn amplitude_at(&self, pose: &Pose, tx: Ne, snr_db: f64) -> f64 {
        let distance_m = pose.pos.distance_m(tx).max(1.0);
        let path_db = -20.0 * (distance_m / REFERENCE_DISTANCE_M).log10();
        let noise_in_ref = NOISE_POWER * SNR_REFERENCE_BW_HZ / self.sample_rate_hz;
        (noise_in_ref * 10f64.powf((snr_db + path_db) / 10.0)).sqrt()
    }
}

impl IqSource for SimSource {
    fn read(&mut self, buf: &mut [Complex32], _timeout: Duration) -> Result<usize, SdrError> {
        let mut n = buf.len();
        if let Some(total) = self.total_samples {
            n = n.min((total - self.samples_done.min(total)) as usize);
        }
        let offset_hz = self.scenario.tx_freq_hz - self.center_freq_hz;
        // Out of the sampled band the tuner's filter removes the carrier.
        let visible = offset_hz.abs() < 0.45 * self.sample_rate_hz;
        let step = Complex64::from_polar(1.0, 2.0 * PI * offset_hz / self.sample_rate_hz);
        let second_hz = offset_hz + self.scenario.second.map_or(0.0, |s| s.offset_hz);
        let visible2 = self.scenario.second.is_some() && second_hz.abs() < 0.45 * self.sample_rate_hz;
        let step2 = Complex64::from_polar(1.0, 2.0 * PI * second_hz / self.sample_rate_hz);
        let sigma = (NOISE_POWER / 2.0).sqrt() as f32;
        let gain = 10f32.powf(self.gain_db as f32 / 20.0);
        let noise_in_ref = NOISE_POWER * SNR_REFERENCE_BW_HZ / self.sample_rate_hz;
        let dc =
            Complex32::new((noise_in_ref * 10f64.powf(self.scenario.dc_spike_db / 10.0)).sqrt() as f32, 0.0);
        let window_len = self.window_len();
        let mut done = 0;
        while done < n {
            // A world's block never straddles two windows: each window gets exactly its own draw.
            let len = match self.world {
                World::Patterns => BLOCK,
                _ => BLOCK.min((window_len - self.samples_done % window_len) as usize),
            }
            .min(n - done);
            let block = &mut buf[done..done + len];
            done += len;
            let t_s = self.samples_done as f64 / self.sample_rate_hz;
            let window = self.samples_done / window_len;
            let amplitude = if visible { self.carrier_amplitude(t_s, window) } else { 0.0 };
            let amplitude2 = if visible2 { self.second_amplitude(t_s) } else { 0.0 };
            for sample in block.iter_mut() {
                let noise = Complex32::new(
                    self.rng.sample::<f32, _>(StandardNormal),
                    self.rng.sample::<f32, _>(StandardNormal),
                );
                let carrier = self.carrier * amplitude + self.carrier2 * amplitude2;
                *sample = (noise * sigma + dc + Complex32::new(carrier.re as f32, carrier.im as f32)) * gain;
                self.carrier *= step;
                self.carrier2 *= step2;
            }
            // Keep the rotators on the unit circle against rounding drift.
            self.carrier /= self.carrier.norm();
            self.carrier2 /= self.carrier2.norm();
            self.samples_done += block.len() as u64;
        }
        Ok(n)
    }
    fn sample_rate_hz(&self) -> f64 {
        self.sample_rate_hz
    }
    fn center_freq_hz(&self) -> f64 {
        self.center_freq_hz
    }
    fn set_center_freq_hz(&mut self, freq_hz: f64) -> Result<(), SdrError> {
        if !(freq_hz > 0.0 && freq_hz <= 6e9) {
            return Err(SdrError::out_of_range("frequency", "(0, 6000] MHz", freq_hz));
        }
        self.center_freq_hz = freq_hz;
        Ok(())
    }
    fn set_sample_rate_hz(&mut self, rate_hz: f64) -> Result<(), SdrError> {
        if !(rate_hz > 0.0 && rate_hz <= 100e6) {
            return Err(SdrError::out_of_range("sample rate", "(0, 100e6] samples/s", rate_hz));
        }
        // Keep the stream's clock continuous across the change.
        let t_s = self.samples_done as f64 / self.sample_rate_hz;
        self.sample_rate_hz = rate_hz;
        self.samples_done = (t_s * rate_hz) as u64;
        Ok(())
    }
    /// As fast as it is read; wrap it in [`crate::Paced`] to stand in for a dongle.
    fn is_live(&self) -> bool {
        false
    }
    fn describe(&self) -> String {
        format!("sim:{}", self.channel)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cardioid_points_forward_and_rear_back() {
        let front = GainPattern::cardioid(0.0);
        let rear = GainPattern::cardioid(180.0);
        assert!(front.gain_db(0.0).abs() < 1e-9);
        assert!((front.gain_db(180.0) + 25.0).abs() < 0.1);
        assert!((rear.gain_db(180.0)).abs() < 1e-9);
        // Inside the ±60° cones the facing antenna wins clearly; at 90° they tie.
        for b in [-60.0, -30.0, 0.0, 30.0, 60.0] {
            assert!(front.gain_db(b) > rear.gain_db(b) + 9.0, "bearing {b}");
            assert!(rear.gain_db(b + 180.0) > front.gain_db(b + 180.0) + 9.0, "bearing {b}+180");
        }
        assert!((front.gain_db(90.0) - rear.gain_db(90.0)).abs() < 1e-9);
    }

    #[test]
    fn interpolation_wraps_past_360() {
        let p = GainPattern::from_points(vec![(10.0, 0.0), (350.0, -10.0)]).unwrap();
        assert!((p.gain_db(0.0) + 5.0).abs() < 1e-9);
        assert!((p.gain_db(180.0) + 5.0).abs() < 1e-9);
        assert!((p.gain_db(10.0)).abs() < 1e-9);
    }

    #[test]
    fn pulses_follow_the_schedule_on_both_channels() {
        let scenario = Scenario {
            tx_pos: Ne::new(100.0, 0.0),
            tx_freq_hz: 1e8,
            snr_db: 10.0,
            emission: Emission::Pulsed { pulse_s: 0.02, period_s: 1.0, phase_s: 0.25 },
            front_pattern: GainPattern::cardioid(0.0),
            rear_pattern: GainPattern::cardioid(180.0),
            dc_spike_db: 0.0,
            seed: 7,
            second: None,
        };
        assert_eq!(scenario.emission_factor(0.26), 1.0);
        assert_eq!(scenario.emission_factor(1.26), 1.0);
        assert_eq!(scenario.emission_factor(0.28), 0.0);
        let bursty = Scenario { emission: Emission::Bursty { block_s: 0.01, depth_db: 20.0 }, ..scenario };
        let levels: Vec<f64> = (0..50).map(|k| bursty.emission_factor(k as f64 * 0.01 + 0.005)).collect();
        assert!(levels.iter().all(|l| (0.01..=1.0).contains(l)));
        assert!(levels.windows(2).any(|w| (w[0] / w[1]).log10().abs() > 0.5), "levels change fast");
    }

    #[test]
    fn a_carrier_at_snr_reads_that_snr_in_the_reference_bandwidth() {
        // Boresight at the reference distance, +250 kHz off centre, DC spike off.
        let address = Address::parse("sim:front?snr_db=20&dc_db=-100&duration_s=0.5").unwrap();
        let mut source = SimSource::open_address(address).unwrap();
        let mut buf = vec![Complex32::default(); 1_200_000];
        assert_eq!(source.read(&mut buf, Duration::from_secs(1)).unwrap(), 1_200_000);
        assert_eq!(source.read(&mut buf, Duration::from_secs(1)).unwrap(), 0, "ends after duration_s");
        let mut welch = foxhunt_dsp::Welch::new(foxhunt_dsp::WelchConfig::default()).unwrap();
        let mut psd = vec![0.0; 1024];
        welch.psd(&buf, &mut psd).unwrap();
        let band = foxhunt_dsp::BandBins::new(foxhunt_dsp::BandSpec::default(), 1024, 2.4e6).unwrap();
        let peak = band.peak(&psd);
        let floor = band.median(&psd, &mut Vec::new());
        let snr_db = 10.0 * (peak.power / floor).log10();
        // 20 dB - 1.76 dB (Hann ENBW) - scalloping (-250 kHz is bin -106.67, 1/3 bin off: about 0.6 dB).
        assert!((snr_db - 17.6).abs() < 0.7, "snr {snr_db}");
        assert!((foxhunt_dsp::bin_offset_hz(peak.bin, 1024, 2.4e6) + 250e3).abs() < 2400.0);
    }

    /// `windows` windows of `window_s` from a pair in `world`, each observed; with the pose at each
    /// window's start and end.
    fn observe_world(
        world: World,
        pose: Arc<dyn PoseSource>,
        tx_pos: Ne,
        window_s: f64,
        windows: usize,
    ) -> Vec<(crate::RadioRecord, Pose, Pose)> {
        const RATE: f64 = 240e3;
        let scenario = Arc::new(Scenario {
            tx_pos,
            tx_freq_hz: 432.7e6,
            snr_db: 50.0,
            emission: Emission::Continuous,
            front_pattern: GainPattern::cardioid(0.0),
            rear_pattern: GainPattern::cardioid(180.0),
            dc_spike_db: 10.0,
            seed: 11,
            second: None,
        });
        let (front, rear) = scenario.pair(pose.clone(), RATE, 432.7e6 + 50e3, 0.0);
        let (mut front, mut rear) =
            (front.with_world(world, window_s).unwrap(), rear.with_world(world, window_s).unwrap());
        let welch = foxhunt_dsp::WelchConfig { fft_size: 128, ..foxhunt_dsp::WelchConfig::default() };
        let config = crate::ObserverConfig {
            pair: foxhunt_dsp::PairConfig { welch, ..foxhunt_dsp::PairConfig::default() },
            ..crate::ObserverConfig::default()
        };
        let mut observer = crate::Observer::new(config, RATE).unwrap();
        // An odd read size, so reads straddle the windows as a capture's do.
        let n = (window_s * RATE).round() as usize;
        let mut f = vec![Complex32::default(); n];
        let mut r = vec![Complex32::default(); n];
        (0..windows)
            .map(|k| {
                for (source, buf) in [(&mut front, &mut f), (&mut rear, &mut r)] {
                    let mut filled = 0;
                    while filled < n {
                        let end = (filled + 7_777).min(n);
                        filled += source.read(&mut buf[filled..end], Duration::from_secs(1)).unwrap();
                    }
                }
                let t0 = k as f64 * window_s;
                let record = observer.observe(t0, &f, &r).unwrap();
                (record, pose.pose_at(t0), pose.pose_at(t0 + window_s))
            })
            .collect()
    }

    #[test]
    fn the_cone_world_sets_every_windows_bit_by_its_draw() {
        let (alpha, mu) = (120.0, 0.3);
        let world = World::Cones { cone_width_deg: alpha, mistake_rate: mu };
        // Turning at 36 deg/s, 0.1 s windows: every relative bearing, each window nearly still.
        let turning = Turning { pose: Pose::new(Ne::new(0.0, 0.0), 0.0), rate_deg_s: 36.0 };
        let tx = Ne::new(80.0, 30.0);
        let (mut checked, mut wrong, mut in_cones, mut between_front, mut between) = (0, 0, 0, 0, 0);
        for (k, (record, start, end)) in
            observe_world(world, Arc::new(turning), tx, 0.1, 300).into_iter().enumerate()
        {
            let region = ConeEdges::new(&start, alpha).region(tx);
            if region != ConeEdges::new(&end, alpha).region(tx) {
                continue; // crosses a cone edge within the window
            }
            let (mistake, coin, _) = window_draws(11, k as u64);
            let expected = match region {
                ConeRegion::Front => mistake >= mu,
                ConeRegion::Rear => mistake < mu,
                ConeRegion::Between => coin < 0.5,
            };
            assert_eq!(record.z, Some(expected), "window {k}, {region:?}, {record:?}");
            checked += 1;
            match region {
                ConeRegion::Between => {
                    between += 1;
                    between_front += u32::from(expected);
                }
                _ => {
                    in_cones += 1;
                    wrong += u32::from(mistake < mu);
                }
            }
            // The difference is never closer to 0 than the clear margin (less a little noise).
            assert!(record.diff_db.unwrap().abs() > CONE_CLEAR_DB - 0.5, "{record:?}");
        }
        assert!(checked > 280, "{checked}");
        // The draws themselves are the world's rates (binomial sd about 0.04 here).
        let rate = wrong as f64 / in_cones as f64;
        assert!(in_cones > 150 && (rate - mu).abs() < 0.12, "{wrong}/{in_cones}");
        let half = between_front as f64 / between as f64;
        assert!(between > 60 && (half - 0.5).abs() < 0.2, "{between_front}/{between}");
    }

    #[test]
    fn the_fading_world_adds_its_draw_to_every_windows_difference() {
        let sd = 5.0;
        let still: Arc<dyn PoseSource> = Arc::new(|_t: f64| Pose::default());
        let tx = Ne::unit(30.0) * 100.0;
        let pattern_db =
            GainPattern::cardioid(0.0).gain_db(30.0) - GainPattern::cardioid(180.0).gain_db(30.0);
        let records = observe_world(World::Fading { sd_db: sd }, still, tx, 0.1, 100);
        let mut sum_sq = 0.0;
        for (k, (record, _, _)) in records.iter().enumerate() {
            let (_, _, normal) = window_draws(11, k as u64);
            let fading = record.diff_db.unwrap() - pattern_db;
            assert!((fading - sd * normal).abs() < 0.15, "window {k}: {fading} dB, drawn {}", sd * normal);
            sum_sq += fading * fading;
        }
        let measured_sd = (sum_sq / records.len() as f64).sqrt();
        assert!((measured_sd - sd).abs() < 1.0, "{measured_sd}");
    }

    #[test]
    fn worlds_are_validated() {
        let source = || SimSource::open_address(Address::parse("sim:front").unwrap()).unwrap();
        assert!(source().with_world(World::Fading { sd_db: -1.0 }, 1.0).is_err());
        assert!(source().with_world(World::Fading { sd_db: 1.0 }, 0.0).is_err());
        assert!(source().with_world(World::Cones { cone_width_deg: 0.0, mistake_rate: 0.1 }, 1.0).is_err());
        assert!(source().with_world(World::Cones { cone_width_deg: 120.0, mistake_rate: 1.5 }, 1.0).is_err());
        assert!(source().with_world(World::Cones { cone_width_deg: 120.0, mistake_rate: 0.1 }, 1.0).is_ok());
    }

    #[test]
    fn bad_sim_addresses_are_rejected() {
        for bad in [
            "sim:left",
            "sim:front?pulse_ms=20&burst_ms=10",
            "sim:front?pulse_ms=2000",
            "sim:front?bearing_deg=10&tx_north_m=5&tx_east_m=1",
            "sim:front?distance_m=-3",
            "sim:front?pattern=/nonexistent.csv",
        ] {
            assert!(SimSource::open_address(Address::parse(bad).unwrap()).is_err(), "{bad}");
        }
    }

    #[test]
    fn a_rotation_pattern_is_read_by_the_one_rotation_reader() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("turn.csv");
        let mut text = String::from("antenna,relative_bearing_deg,strength\n");
        for antenna in ["front", "rear"] {
            for k in 0..24 {
                let b = k as f64 * 15.0;
                let peak = if antenna == "front" { 0.0 } else { 180.0 };
                text.push_str(&format!("{antenna},{b},{}\n", -40.0 + 10.0 * (b - peak).to_radians().cos()));
            }
        }
        std::fs::write(&path, &text).unwrap();
        let (front, rear) = GainPattern::from_rotation_csv(&path).unwrap();
        assert!(front.gain_db(0.0).abs() < 1e-9 && (front.gain_db(180.0) + 20.0).abs() < 1e-9);
        assert!(rear.gain_db(180.0).abs() < 1e-9);
        // calibrate's rules: a bad field names the file and line.
        std::fs::write(&path, text.replacen("front,15,", "front,fifteen,", 1)).unwrap();
        let address = format!("sim:front?pattern={}", path.display());
        let err = SimSource::open_address(Address::parse(&address).unwrap()).err().unwrap().to_string();
        assert!(err.contains("turn.csv:3:") && err.contains("relative_bearing_deg"), "{err}");
    }

    #[test]
    fn out_of_range_sim_options_are_named() {
        for (bad, option) in [
            ("sim:front?burst_ms=10&burst_depth_db=-5", "burst_depth_db"),
            ("sim:front?seed=1.5", "seed"),
            ("sim:front?seed=-1", "seed"),
            ("sim:front?snr_db=1e6", "snr_db"),
            ("sim:front?gain_db=400", "gain_db"),
            ("sim:front?dc_db=1e9", "dc_db"),
            ("sim:front?period_s=0", "period_s"),
            ("sim:front?rate_hz=0.001", "rate_hz"),
        ] {
            let err = SimSource::open_address(Address::parse(bad).unwrap()).err().unwrap().to_string();
            assert!(err.contains(&format!("sim option {option}")), "{bad}: {err}");
        }
        let seeded = SimSource::open_address(Address::parse("sim:front?seed=18446744073709551615").unwrap());
        assert_eq!(seeded.unwrap().scenario.seed, u64::MAX, "every u64 is a seed");
        let mut source = SimSource::open_address(Address::parse("sim:front").unwrap()).unwrap();
        assert!(source.set_center_freq_hz(f64::NAN).is_err());
    }

    #[test]
    fn a_front_and_rear_pair_must_share_its_scenario() {
        check_pair("sim:front?snr_db=10&seed=3", "sim:rear?seed=3.0&snr_db=1e1&gain_db=-3&dc_db=0").unwrap();
        check_pair("file:a.cu8", "sim:rear?seed=5").unwrap();
        for (front, rear, named) in [
            ("sim:front?seed=3", "sim:rear?seed=4", "seed (3 vs 4)"),
            ("sim:front?snr_db=10", "sim:rear", "snr_db (10 vs not given)"),
            ("sim:front", "sim:rear?rate_hz=1e6", "rate_hz (not given vs 1e6)"),
            ("sim:front?realtime=1", "sim:rear", "realtime"),
            ("sim:rear", "sim:front", "must be sim:front"),
            ("sim:front", "sim:front", "must be sim:front"),
        ] {
            let err = check_pair(front, rear).unwrap_err().to_string();
            assert!(err.contains(named), "{front} {rear}: {err}");
        }
    }
}
