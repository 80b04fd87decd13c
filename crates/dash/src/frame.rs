//! What goes over the WebSocket (`docs/dashboard.md`): the `hello` a viewer gets on connecting, the
//! `TICK` objects, and the binary belief frame, one byte per cell (credible region in the top two bits,
//! a log-scale heat in the low six).

use bytes::{BufMut, Bytes, BytesMut};
use foxhunt_core::{
    Belief, Command, Grid, LocalFrame, Ne, NoiseEstimate, Observation, Pose, Square, Verdict,
};
use serde::Serialize;

/// The protocol's version, in `hello`.
pub const PROTOCOL: u32 = 1;
/// The binary frame's first four bytes.
pub const MAGIC: &[u8; 4] = b"FXB1";
/// The heat of the most probable cell.
pub const HEAT_MAX: u8 = 63;
/// Heat spans this many decades below the most probable cell; below that a cell is left clear.
pub const HEAT_DECADES: f64 = 4.0;
/// Region bits (the byte's top two): inside the 95% credible region, and inside the 50% one.
pub const REGION_95: u8 = 1 << 6;
pub const REGION_50: u8 = 2 << 6;

/// What stays the same for a whole hunt.
#[derive(Debug, Clone)]
pub struct Setup {
    /// One line saying what hunt this is (preset, sensor, planner).
    pub title: String,
    /// The belief's cells (may extend beyond the area: the "not here" ring).
    pub grid: Grid,
    /// The search area.
    pub area: Grid,
    /// Where the local frame sits on the Earth; `None` for a simulation without one.
    pub frame: Option<LocalFrame>,
    /// Width of the front and rear cones, degrees.
    pub cone_width_deg: f64,
    /// The transmitter's true position, in simulated hunts only.
    pub truth: Option<Ne>,
    /// A second transmitter's, where the simulation has one.
    pub second_truth: Option<Ne>,
}

/// One radio window as measured: strengths, SNR and the offset-corrected difference.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Radio {
    pub front_db: Option<f32>,
    pub rear_db: Option<f32>,
    pub snr_db: Option<f32>,
    pub diff_db: Option<f64>,
}

/// One tick of the hunt, as the loop publishes it. The belief statistics come from the caller, which
/// has them already (the journal's), so the dashboard does no sorting on the loop's thread.
#[derive(Debug, Clone)]
pub struct TickView<'a> {
    pub tick: u64,
    pub t_s: f64,
    pub pose: Pose,
    pub belief: &'a Belief,
    pub radio: Option<Radio>,
    pub observation: Option<Observation>,
    /// Why there was no observation, when the radio said.
    pub no_observation: Option<String>,
    /// The autopilot's flight mode.
    pub mode: Option<String>,
    pub verdict: Option<Verdict>,
    pub command: Command,
    pub max_norm: f64,
    pub entropy_nats: f64,
    /// Centre of the most probable cell.
    pub estimate: Ne,
    /// Radius about the estimate holding 95% of the belief, m.
    pub radius95_m: f64,
    /// Once the hunt has gone on to a second transmitter: the first's estimate and 95% radius (the
    /// belief and `estimate` are then the second's).
    pub first: Option<(Ne, f64)>,
    /// What the filter has learnt of its noise, duty and range, when it weighs hypotheses.
    pub noise: Option<NoiseEstimate>,
}

/// A `TICK` object (`docs/dashboard.md`).
#[derive(Debug, Clone, Serialize)]
pub struct TickMeta {
    #[serde(rename = "type")]
    kind: &'static str,
    pub tick: u64,
    pub t_s: f64,
    pose: PoseJson,
    lat_deg: Option<f64>,
    lon_deg: Option<f64>,
    radio: Option<Radio>,
    observation: Option<String>,
    no_observation: Option<String>,
    mode: Option<String>,
    max_norm: f64,
    entropy_nats: f64,
    estimate: EstimateJson,
    #[serde(skip_serializing_if = "Option::is_none")]
    first: Option<EstimateJson>,
    #[serde(skip_serializing_if = "Option::is_none")]
    noise: Option<NoiseEstimate>,
    verdict: Option<&'static str>,
    command: Option<CommandJson>,
}

#[derive(Debug, Clone, Copy, Serialize)]
struct PoseJson {
    north_m: f64,
    east_m: f64,
    heading_deg: f64,
}

#[derive(Debug, Clone, Copy, Serialize)]
struct EstimateJson {
    north_m: f64,
    east_m: f64,
    lat_deg: Option<f64>,
    lon_deg: Option<f64>,
    radius95_m: Option<f64>,
}

#[derive(Debug, Clone, Copy, Serialize)]
struct CommandJson {
    north_mps: f64,
    east_mps: f64,
    yaw_rate_deg_s: f64,
}

impl TickMeta {
    pub fn of(view: &TickView<'_>, frame: Option<&LocalFrame>) -> Self {
        let lat_lon = |p: Ne| frame.map(|f| f.to_lat_lon(p));
        let at = lat_lon(view.pose.pos);
        let estimate = |at: Ne, radius95_m: f64| {
            let ll = lat_lon(at);
            EstimateJson {
                north_m: at.north_m,
                east_m: at.east_m,
                lat_deg: ll.map(|p| p.lat_deg),
                lon_deg: ll.map(|p| p.lon_deg),
                // JSON has no infinity: a belief with less than 95% inside the grid has no radius.
                radius95_m: radius95_m.is_finite().then_some(radius95_m),
            }
        };
        let command = match view.command {
            Command::Move(a) => Some(CommandJson {
                north_mps: a.velocity_mps.north_m,
                east_mps: a.velocity_mps.east_m,
                yaw_rate_deg_s: a.yaw_rate_deg_s,
            }),
            Command::MeasureAt { .. } | Command::Hold => None,
        };
        Self {
            kind: "tick",
            tick: view.tick,
            t_s: view.t_s,
            pose: PoseJson {
                north_m: view.pose.pos.north_m,
                east_m: view.pose.pos.east_m,
                heading_deg: view.pose.heading_deg,
            },
            lat_deg: at.map(|p| p.lat_deg),
            lon_deg: at.map(|p| p.lon_deg),
            radio: view.radio,
            observation: view.observation.map(|o| observation_text(&o)),
            no_observation: view.no_observation.clone(),
            mode: view.mode.clone(),
            max_norm: view.max_norm,
            entropy_nats: view.entropy_nats,
            estimate: estimate(view.estimate, view.radius95_m),
            first: view.first.map(|(at, r)| estimate(at, r)),
            noise: view.noise,
            verdict: view.verdict.map(|v| v.name()),
            command,
        }
    }
}

/// An observation as the operator reads it: `d=+4.1 dB`, `z=1`, `123°`.
pub fn observation_text(o: &Observation) -> String {
    match o {
        Observation::Soft { diff_db, .. } => format!("d={diff_db:+.1} dB"),
        Observation::Fov { front_louder } => format!("z={}", u8::from(*front_louder)),
        Observation::Bearing { bearing_deg } => format!("{bearing_deg:.0}°"),
        Observation::Silent => "silent".into(),
    }
}

/// An `EVENT` object.
#[derive(Debug, Clone, Serialize)]
pub struct EventJson {
    #[serde(rename = "type")]
    kind_tag: &'static str,
    pub t_s: f64,
    pub kind: String,
    pub text: String,
}

impl EventJson {
    pub fn new(t_s: f64, kind: &str, text: &str) -> Self {
        Self { kind_tag: "event", t_s, kind: kind.into(), text: text.into() }
    }
}

/// The `END` object.
#[derive(Debug, Clone, Serialize)]
pub struct EndJson {
    #[serde(rename = "type")]
    kind_tag: &'static str,
    pub t_s: f64,
    pub end: String,
    /// The square the verdict claimed (`Hunt::claimed_square`), when it claimed one: the page shows
    /// it as the estimate.
    #[serde(skip_serializing_if = "Option::is_none")]
    claim: Option<ClaimJson>,
}

#[derive(Debug, Clone, Copy, Serialize)]
struct ClaimJson {
    north_m: f64,
    east_m: f64,
    lat_deg: Option<f64>,
    lon_deg: Option<f64>,
    side_m: f64,
    mass: f64,
}

impl EndJson {
    pub fn new(t_s: f64, end: &str, claim: Option<&Square>, frame: Option<&LocalFrame>) -> Self {
        let claim = claim.map(|s| {
            let ll = frame.map(|f| f.to_lat_lon(s.centre));
            ClaimJson {
                north_m: s.centre.north_m,
                east_m: s.centre.east_m,
                lat_deg: ll.map(|p| p.lat_deg),
                lon_deg: ll.map(|p| p.lon_deg),
                side_m: s.side_m,
                mass: s.mass,
            }
        });
        Self { kind_tag: "end", t_s, end: end.into(), claim }
    }
}

/// The `hello` object: the setup, and everything so far.
#[derive(Debug, Serialize)]
pub struct Hello<'a> {
    #[serde(rename = "type")]
    kind: &'static str,
    protocol: u32,
    mode: &'static str,
    title: &'a str,
    grid: GridJson,
    area: AreaJson,
    origin: Option<OriginJson>,
    cone_width_deg: f64,
    basemap: Option<&'a crate::basemap::Info>,
    truth: Option<NeJson>,
    #[serde(skip_serializing_if = "Option::is_none")]
    second_truth: Option<NeJson>,
    ticks: &'a [TickMeta],
    events: &'a [EventJson],
    end: Option<&'a EndJson>,
}

#[derive(Debug, Clone, Copy, Serialize)]
struct GridJson {
    south_m: f64,
    west_m: f64,
    cell_m: f64,
    n_north: usize,
    n_east: usize,
}

#[derive(Debug, Clone, Copy, Serialize)]
struct AreaJson {
    south_m: f64,
    west_m: f64,
    north_m: f64,
    east_m: f64,
}

#[derive(Debug, Clone, Copy, Serialize)]
struct OriginJson {
    lat_deg: f64,
    lon_deg: f64,
    north_m: f64,
    east_m: f64,
    m_per_deg_lat: f64,
    m_per_deg_lon: f64,
}

#[derive(Debug, Clone, Copy, Serialize)]
struct NeJson {
    north_m: f64,
    east_m: f64,
}

/// Everything a `hello` says, borrowed from the server's state.
pub struct HelloParts<'a> {
    pub setup: &'a Setup,
    pub replay: bool,
    pub basemap: Option<&'a crate::basemap::Info>,
    pub ticks: &'a [TickMeta],
    pub events: &'a [EventJson],
    pub end: Option<&'a EndJson>,
}

impl HelloParts<'_> {
    pub fn to_json(&self) -> String {
        let s = self.setup;
        let (lo, hi) = (s.area.origin(), s.area.far_corner());
        let hello = Hello {
            kind: "hello",
            protocol: PROTOCOL,
            mode: if self.replay { "replay" } else { "live" },
            title: &s.title,
            grid: GridJson {
                south_m: s.grid.origin().north_m,
                west_m: s.grid.origin().east_m,
                cell_m: s.grid.cell_m(),
                n_north: s.grid.n_north(),
                n_east: s.grid.n_east(),
            },
            area: AreaJson { south_m: lo.north_m, west_m: lo.east_m, north_m: hi.north_m, east_m: hi.east_m },
            origin: s.frame.as_ref().map(origin_json),
            cone_width_deg: s.cone_width_deg,
            basemap: self.basemap,
            truth: s.truth.map(|t| NeJson { north_m: t.north_m, east_m: t.east_m }),
            second_truth: s.second_truth.map(|t| NeJson { north_m: t.north_m, east_m: t.east_m }),
            ticks: self.ticks,
            events: self.events,
            end: self.end,
        };
        serde_json::to_string(&hello).expect("the hello object holds only finite numbers and strings")
    }
}

/// The frame's origin and its linearisation there: metres per degree, by central differences of the
/// frame's own WGS84 conversion over ±0.001° (the page draws tiles with it).
fn origin_json(frame: &LocalFrame) -> OriginJson {
    let c = frame.centre();
    let at = frame.to_ne(c);
    let step_deg = 1e-3;
    let moved = |dlat: f64, dlon: f64| {
        frame.to_ne(foxhunt_core::LatLon { lat_deg: c.lat_deg + dlat, lon_deg: c.lon_deg + dlon })
    };
    let m_per_deg_lat = (moved(step_deg, 0.0).north_m - moved(-step_deg, 0.0).north_m) / (2.0 * step_deg);
    let m_per_deg_lon = (moved(0.0, step_deg).east_m - moved(0.0, -step_deg).east_m) / (2.0 * step_deg);
    OriginJson {
        lat_deg: c.lat_deg,
        lon_deg: c.lon_deg,
        north_m: at.north_m,
        east_m: at.east_m,
        m_per_deg_lat,
        m_per_deg_lon,
    }
}

/// The binary belief frame of one tick: magic, the `TICK` JSON, the cell bytes of the belief's masses.
pub fn encode(meta_json: &str, mass: &[f64]) -> Bytes {
    let cells = cell_bytes(mass);
    let mut out = BytesMut::with_capacity(12 + meta_json.len() + cells.len());
    out.put_slice(MAGIC);
    out.put_u32_le(meta_json.len() as u32);
    out.put_slice(meta_json.as_bytes());
    out.put_u32_le(cells.len() as u32);
    out.put_slice(&cells);
    out.freeze()
}

/// One byte per cell of a belief's masses: the credible region (exactly, ranked as the belief ranks
/// them) in the top two bits, the heat in the low six.
pub fn cell_bytes(mass: &[f64]) -> Vec<u8> {
    let max = mass.iter().copied().fold(0.0, f64::max);
    let mut bytes: Vec<u8> = mass.iter().map(|&m| heat(m, max)).collect();
    // The 50% region is a prefix of the 95% one (both most probable first): one ranking serves both.
    let region95 = foxhunt_core::belief::credible_region_of(mass, 0.95);
    let mut held = 0.0;
    for &cell in &region95 {
        bytes[cell] |= if held < 0.5 { REGION_50 } else { REGION_95 };
        held += mass[cell];
    }
    bytes
}

/// A cell's heat: 0 below `HEAT_DECADES` decades under the most probable cell, else 1..=63 on a log
/// scale (63 at the most probable).
pub fn heat(mass: f64, max: f64) -> u8 {
    if !(mass > 0.0 && max > 0.0) {
        return 0;
    }
    let decades = (mass / max).log10();
    if decades < -HEAT_DECADES {
        return 0;
    }
    let scaled = (f64::from(HEAT_MAX) - 1.0) * (HEAT_DECADES + decades.min(0.0)) / HEAT_DECADES;
    1 + scaled.round() as u8
}

/// A belief frame read back: the `TICK` JSON and the cell bytes. For tests and tools; the page has its
/// own reader.
pub fn decode(frame: &[u8]) -> Result<(serde_json::Value, &[u8]), String> {
    let take_u32 = |at: usize| -> Result<usize, String> {
        let b = frame.get(at..at + 4).ok_or_else(|| format!("frame too short for a length at byte {at}"))?;
        Ok(u32::from_le_bytes(b.try_into().expect("four bytes")) as usize)
    };
    if frame.get(..4) != Some(MAGIC.as_slice()) {
        return Err("not a belief frame (no FXB1 magic)".into());
    }
    let json_len = take_u32(4)?;
    let json = frame.get(8..8 + json_len).ok_or("frame too short for its JSON")?;
    let meta = serde_json::from_slice(json).map_err(|e| format!("the frame's JSON: {e}"))?;
    let n = take_u32(8 + json_len)?;
    let cells = frame.get(12 + json_len..12 + json_len + n).ok_or("frame too short for its cells")?;
    Ok((meta, cells))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A belief peaked about `at`, Gaussian with `sd_m`.
    fn peaked(grid: &Grid, at: Ne, sd_m: f64) -> Belief {
        let w = (0..grid.len()).map(|i| (-grid.centre(i).distance_m(at).powi(2) / (2.0 * sd_m * sd_m)).exp());
        Belief::from_weights(grid.clone(), w.collect()).unwrap()
    }

    #[test]
    fn heat_is_63_at_the_peak_and_clear_four_decades_below() {
        assert_eq!(heat(0.2, 0.2), HEAT_MAX);
        assert_eq!(heat(0.2 * 1.0001e-4, 0.2), 1);
        assert_eq!(heat(0.2 * 0.99e-4, 0.2), 0);
        assert_eq!(heat(0.0, 0.2), 0);
        assert_eq!(heat(f64::NAN, 0.2), 0);
        assert_eq!(heat(0.1, 0.0), 0);
        // Two decades down is half way.
        assert_eq!(heat(0.002, 0.2), 32);
        // Monotone.
        let levels: Vec<u8> = (0..=400).map(|k| heat(10f64.powf(-k as f64 / 100.0), 1.0)).collect();
        assert!(levels.windows(2).all(|w| w[0] >= w[1]), "{levels:?}");
    }

    #[test]
    fn the_region_bits_are_the_beliefs_own_credible_regions() {
        let grid = Grid::square(200.0, 5.0).unwrap();
        let belief = peaked(&grid, Ne::new(120.0, 60.0), 18.0);
        let bytes = cell_bytes(belief.mass());
        let in50: Vec<usize> = (0..grid.len()).filter(|&i| bytes[i] & 0xC0 == REGION_50).collect();
        let in95: Vec<usize> = (0..grid.len()).filter(|&i| bytes[i] & 0xC0 != 0).collect();
        let mut want50 = belief.credible_region(0.5);
        let mut want95 = belief.credible_region(0.95);
        want50.sort_unstable();
        want95.sort_unstable();
        assert_eq!(in50, want50);
        assert_eq!(in95, want95);
        assert!(in50.len() > 10 && in95.len() > in50.len());
        // No cell is marked with the unused value 3.
        assert!(bytes.iter().all(|b| b >> 6 != 3));
        let peak = grid.cell_of(Ne::new(120.0, 60.0)).unwrap();
        assert_eq!(bytes[peak] & 0x3F, HEAT_MAX);
    }

    #[test]
    fn a_tick_carries_the_first_transmitter_and_the_noise_estimate_only_when_the_hunt_has_them() {
        let grid = Grid::square(200.0, 5.0).unwrap();
        let belief = peaked(&grid, Ne::new(50.0, 150.0), 10.0);
        let frame = LocalFrame::new(
            foxhunt_core::LatLon { lat_deg: 37.4275, lon_deg: -122.1697 },
            Ne::new(100.0, 100.0),
        );
        let mut view = TickView {
            tick: 3,
            t_s: 3.0,
            pose: Pose::new(Ne::new(100.0, 100.0), 0.0),
            belief: &belief,
            radio: None,
            observation: None,
            no_observation: None,
            mode: None,
            verdict: None,
            command: Command::Hold,
            max_norm: belief.max_norm(),
            entropy_nats: belief.entropy_nats(),
            estimate: Ne::new(52.5, 152.5),
            radius95_m: 12.0,
            first: None,
            noise: None,
        };
        let plain = serde_json::to_value(TickMeta::of(&view, Some(&frame))).unwrap();
        assert!(plain.get("first").is_none() && plain.get("noise").is_none(), "{plain}");
        view.first = Some((Ne::new(20.0, 30.0), f64::INFINITY));
        view.noise = Some(NoiseEstimate {
            offset_db: 0.0,
            offset_sd_db: 0.0,
            sd_db: 5.0,
            rho: 0.0,
            mistake_rate: 0.1,
            range_m: Some(40.0),
            duty: Some(0.31),
            hypotheses: 24,
        });
        let both = serde_json::to_value(TickMeta::of(&view, Some(&frame))).unwrap();
        let first = &both["first"];
        assert_eq!((first["north_m"].as_f64(), first["east_m"].as_f64()), (Some(20.0), Some(30.0)));
        let at = frame.to_lat_lon(Ne::new(20.0, 30.0));
        assert_eq!(first["lat_deg"].as_f64(), Some(at.lat_deg));
        // No finite 95% radius: null, as the estimate's.
        assert!(first["radius95_m"].is_null(), "{first}");
        assert_eq!(both["noise"]["duty"].as_f64(), Some(0.31));
        assert_eq!(both["noise"]["range_m"].as_f64(), Some(40.0));
        // The estimate stays the belief's (the second's, once there is a first).
        assert_eq!(both["estimate"]["north_m"].as_f64(), Some(52.5));
    }

    #[test]
    fn a_frame_reads_back() {
        let grid = Grid::square(200.0, 5.0).unwrap();
        let belief = peaked(&grid, Ne::new(50.0, 150.0), 10.0);
        let frame = encode(r#"{"type":"tick","tick":7}"#, belief.mass());
        let (meta, cells) = decode(&frame).unwrap();
        assert_eq!(meta["tick"], 7);
        assert_eq!(cells, cell_bytes(belief.mass()).as_slice());
        assert_eq!(frame.len(), 12 + r#"{"type":"tick","tick":7}"#.len() + 1600);
        // Every truncation is an error, not a panic.
        for n in 0..frame.len() {
            assert!(decode(&frame[..n]).is_err(), "{n} bytes");
        }
    }

    #[test]
    fn the_origins_linearisation_matches_the_frame() {
        let frame = LocalFrame::new(
            foxhunt_core::LatLon { lat_deg: 37.4275, lon_deg: -122.1697 },
            Ne::new(100.0, 100.0),
        );
        let o = origin_json(&frame);
        // 500 m away the linear map is within 5 cm of the WGS84 one.
        let p = frame.to_lat_lon(Ne::new(600.0, -400.0));
        let north = o.north_m + (p.lat_deg - o.lat_deg) * o.m_per_deg_lat;
        let east = o.east_m + (p.lon_deg - o.lon_deg) * o.m_per_deg_lon;
        assert!((north - 600.0).abs() < 0.05 && (east + 400.0).abs() < 0.05, "{north} {east}");
    }
}
