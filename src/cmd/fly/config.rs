//! The `[fly]` settings: where the autopilot and the radio are, the hard fence, and what to do at
//! the end. Every field has a default; `foxhunt.toml`'s `[fly]` table and then the flags override it.

use std::path::PathBuf;

use anyhow::bail;
use foxhunt_sdr::sim::World;
use foxhunt_vehicle::{LatLon, ProtocolVersion};
use serde::{Deserialize, Serialize};

/// What the aircraft does once the hunt has its verdict.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum OnDone {
    /// Stream zero velocity (hover) until the pilot changes mode or Ctrl-C.
    Hold,
    /// Ask the autopilot to return to launch.
    Rtl,
    /// Ask the autopilot to land where it is.
    Land,
    /// Zero velocity for 2 s, then exit.
    Exit,
}

/// MAVLink version to speak.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum MavlinkVersion {
    /// The vehicle's own.
    Auto,
    #[value(name = "1")]
    #[serde(rename = "1")]
    V1,
    #[value(name = "2")]
    #[serde(rename = "2")]
    V2,
}

impl From<MavlinkVersion> for ProtocolVersion {
    fn from(v: MavlinkVersion) -> Self {
        match v {
            MavlinkVersion::Auto => ProtocolVersion::Auto,
            MavlinkVersion::V1 => ProtocolVersion::V1,
            MavlinkVersion::V2 => ProtocolVersion::V2,
        }
    }
}

/// Everything `fly` needs beyond the hunt's own settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FlyConfig {
    /// The autopilot's MAVLink address: `udpin:0.0.0.0:14550`, `udpout:HOST:PORT`, `tcp:HOST:PORT`,
    /// `tcpin:HOST:PORT`, `serial:/dev/ttyACM0:921600` [required].
    pub mavlink: Option<String>,
    /// MAVLink version: auto (the vehicle's), 1 or 2 [auto].
    pub mavlink_version: MavlinkVersion,
    /// Our system id; the component is MAV_COMP_ID_ONBOARD_COMPUTER (191) [1].
    pub system_id: u8,
    /// Only follow this autopilot system id [the first one heard].
    pub target_system: Option<u8>,
    /// How long to wait for the vehicle and its first position fix, s [30].
    pub wait_s: f64,
    /// The front antenna's source (`rtlsdr:serial=FRONT`, `rtltcp:HOST:PORT`, `file:...`) [required
    /// unless `radio` is given].
    pub front: Option<String>,
    /// The rear antenna's source.
    pub rear: Option<String>,
    /// The transmitter's frequency, MHz (dongles are tuned `tune_offset_khz` above it).
    pub freq_mhz: Option<f64>,
    /// Tune this far above the transmitter, kHz, to keep its carrier off the RTL-SDR's DC spike [250].
    pub tune_offset_khz: f64,
    /// Look for the carrier only within this bandwidth around `freq_mhz`, kHz [50: the channel ±25 kHz].
    pub band_khz: Option<f64>,
    /// The louder channel must stand this far above its noise floor to count as an observation, dB [6].
    pub snr_margin_db: f32,
    /// A virtual transmitter instead of the dongles, for rehearsal with a real aircraft:
    /// `sim:tx=LAT,LON[&snr_db=30][&pulse_ms=20&period_s=1][&seed=N]` (synthetic antennas following the
    /// antenna model, fed the aircraft's telemetry pose); a known world for checking `analyze`:
    /// `&mistake_rate=M[&cone_width_deg=120]` (the cone model) or `&sd_db=S` (fading), drawn per
    /// measurement window (the hunt's period).
    pub radio: Option<String>,
    /// Centre of the search area [where the aircraft is when the hunt starts].
    pub centre: Option<String>,
    /// The hard fence: the search area plus this margin, m. No setpoint whose 2 s extrapolation
    /// leaves it is ever sent [20].
    pub fence_margin_m: f64,
    /// After the verdict: hold, rtl, land or exit [hold].
    pub on_done: OnDone,
    /// Resume commanding when the pilot selects GUIDED/OFFBOARD again after taking over [true].
    pub resume_on_guided: bool,
    /// Take off to this height first (arms and sets the commanding mode: only when asked), m.
    pub takeoff_m: Option<f64>,
    /// The run's folder, for `estimate.geojson` (and the journal) [a new folder under `runs/`].
    pub journal: Option<PathBuf>,
    /// Seed of the planner's random stream (the random planner only) [0].
    pub seed: u64,
    /// The journal keeps a belief snapshot every this many ticks (and at the end) [5].
    pub snapshot_every: u32,
    /// Begin the hunt (the radio, the filter, its clock) only once the pilot selects GUIDED/OFFBOARD,
    /// waiting for it without limit: the service's way, since a hunt started at boot would count its
    /// time from boot [false: the hunt listens and filters from the start, commanding once handed over].
    pub wait_for_mode: bool,
    /// Serve the live map at `HOST:PORT`, or `off` [127.0.0.1:8080: this machine only]. Any address
    /// beyond loopback needs `dash_token`.
    pub dash: String,
    /// The token every request to the live map must carry (`?token=T`).
    pub dash_token: Option<String>,
    /// An offline basemap under the live map: an MBTiles file of raster tiles.
    pub basemap: Option<PathBuf>,
}

impl Default for FlyConfig {
    fn default() -> Self {
        Self {
            mavlink: None,
            mavlink_version: MavlinkVersion::Auto,
            system_id: 1,
            target_system: None,
            wait_s: 30.0,
            front: None,
            rear: None,
            freq_mhz: None,
            tune_offset_khz: 250.0,
            band_khz: None,
            snr_margin_db: 6.0,
            radio: None,
            centre: None,
            fence_margin_m: 20.0,
            on_done: OnDone::Hold,
            resume_on_guided: true,
            takeoff_m: None,
            journal: None,
            seed: 0,
            snapshot_every: foxhunt_journal::DEFAULT_SNAPSHOT_EVERY,
            wait_for_mode: false,
            dash: crate::cmd::dash::DEFAULT_BIND.into(),
            dash_token: None,
            basemap: None,
        }
    }
}

/// Where the observations come from.
#[derive(Debug, Clone, PartialEq)]
pub enum RadioSpec {
    /// Two dongles (or recordings, or rtl_tcp peers).
    Dongles { front: String, rear: String },
    /// A virtual transmitter seen through synthetic antennas.
    Virtual(VirtualTx),
}

/// `sim:tx=LAT,LON&...`: a virtual transmitter.
#[derive(Debug, Clone, PartialEq)]
pub struct VirtualTx {
    pub tx: LatLon,
    /// Carrier-to-noise ratio at boresight 100 m away, dB.
    pub snr_db: f64,
    /// Pulses of this length once per `period_s` (a wildlife collar), or continuous.
    pub pulse_ms: Option<f64>,
    pub period_s: f64,
    pub seed: u64,
    /// How the world departs from the antenna model (`mistake_rate=`, `sd_db=`): a known world, so
    /// that `foxhunt analyze` can be checked against it.
    pub world: World,
    /// A second transmitter on the frequency (`tx2=LAT,LON`, `tx2_snr_db=` [the first's],
    /// `tx2_offset_hz=` [50: within one FFT bin, where their powers add]), always on.
    pub second: Option<SecondVirtualTx>,
}

/// The second virtual transmitter of `VirtualTx`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SecondVirtualTx {
    pub tx: LatLon,
    pub snr_db: f64,
    pub offset_hz: f64,
}

/// The options of a `sim:` radio string, for its error messages.
const VIRTUAL_OPTIONS: &str = "tx, snr_db, pulse_ms, period_s, seed, mistake_rate, cone_width_deg, sd_db, tx2, tx2_snr_db, tx2_offset_hz";

impl VirtualTx {
    pub fn parse(text: &str) -> anyhow::Result<Self> {
        let Some(options) = text.strip_prefix("sim:") else {
            bail!(
                "--radio {text:?}: expected sim:tx=LAT,LON[&snr_db=..][&pulse_ms=..&period_s=..][&seed=..]\
                 [&mistake_rate=..[&cone_width_deg=..] | &sd_db=..]"
            );
        };
        let (mut tx, mut snr_db, mut pulse_ms, mut period_s, mut seed) = (None, 30.0, None, 1.0, 1);
        let (mut mistake_rate, mut cone_width_deg, mut sd_db) = (None, None, None);
        let (mut tx2, mut tx2_snr_db, mut tx2_offset_hz) = (None, None, None);
        for item in options.split('&').filter(|s| !s.is_empty()) {
            let (key, value) = item
                .split_once('=')
                .ok_or_else(|| anyhow::anyhow!("--radio: expected KEY=VALUE, got {item:?}"))?;
            let number = || -> anyhow::Result<f64> {
                value
                    .parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| anyhow::anyhow!("--radio {key}: expected a number, got {value:?}"))
            };
            match key {
                "tx" => tx = Some(LatLon::parse("--radio tx", value)?),
                "snr_db" => snr_db = number()?,
                "pulse_ms" => pulse_ms = Some(number()?).filter(|&ms| ms > 0.0),
                "period_s" => period_s = number()?,
                "seed" => seed = number()? as u64,
                "mistake_rate" => mistake_rate = Some(number()?),
                "cone_width_deg" => cone_width_deg = Some(number()?),
                "sd_db" => sd_db = Some(number()?),
                "tx2" => tx2 = Some(LatLon::parse("--radio tx2", value)?),
                "tx2_snr_db" => tx2_snr_db = Some(number()?),
                "tx2_offset_hz" => tx2_offset_hz = Some(number()?),
                other => bail!("--radio: unknown option {other:?} (expected {VIRTUAL_OPTIONS})"),
            }
        }
        let tx = tx.ok_or_else(|| anyhow::anyhow!("--radio {text:?}: tx=LAT,LON is required"))?;
        // Every number here is finite (`number`).
        if period_s <= 0.0 || pulse_ms.is_some_and(|ms| ms / 1e3 >= period_s) {
            bail!("--radio: expected 0 < pulse_ms / 1000 < period_s, got {pulse_ms:?} ms every {period_s} s");
        }
        let world = match (mistake_rate, sd_db) {
            (None, None) if cone_width_deg.is_none() => World::Patterns,
            (Some(mistake_rate), None) => {
                World::Cones { cone_width_deg: cone_width_deg.unwrap_or(120.0), mistake_rate }
            }
            (None, Some(sd_db)) if cone_width_deg.is_none() => World::Fading { sd_db },
            (Some(_), Some(_)) => {
                bail!("--radio: mistake_rate (the cone world) and sd_db (fading) exclude each other")
            }
            _ => bail!("--radio: cone_width_deg is the cone world's, and needs mistake_rate"),
        };
        world.validate().map_err(|e| anyhow::anyhow!("--radio: {e}"))?;
        let second = match tx2 {
            Some(tx) => {
                let offset_hz = tx2_offset_hz.unwrap_or(50.0);
                // Beyond ±100 kHz it is out of the virtual radio's band (240 kHz wide, tuned 50 kHz off).
                if offset_hz.abs() > 100e3 {
                    bail!("--radio tx2_offset_hz: expected an offset within ±100 kHz, got {offset_hz} Hz");
                }
                Some(SecondVirtualTx { tx, snr_db: tx2_snr_db.unwrap_or(snr_db), offset_hz })
            }
            None if tx2_snr_db.is_some() || tx2_offset_hz.is_some() => {
                bail!(
                    "--radio: tx2_snr_db and tx2_offset_hz are the second transmitter's, and need tx2=LAT,LON"
                )
            }
            None => None,
        };
        Ok(Self { tx, snr_db, pulse_ms, period_s, seed, world, second })
    }

    /// The world's mistake rate, in the cone world (for the journal's truth).
    pub fn mistake_rate(&self) -> Option<f64> {
        match self.world {
            World::Cones { mistake_rate, .. } => Some(mistake_rate),
            World::Patterns | World::Fading { .. } => None,
        }
    }

    /// The world's σ of the difference, with fading (for the journal's truth).
    pub fn soft_sd_db(&self) -> Option<f64> {
        match self.world {
            World::Fading { sd_db } => Some(sd_db),
            World::Patterns | World::Cones { .. } => None,
        }
    }
}

impl FlyConfig {
    /// Checks the fields and says where the observations come from.
    pub fn radio_spec(&self) -> anyhow::Result<RadioSpec> {
        match (&self.radio, &self.front, &self.rear) {
            (Some(radio), None, None) => Ok(RadioSpec::Virtual(VirtualTx::parse(radio)?)),
            (None, Some(front), Some(rear)) => {
                Ok(RadioSpec::Dongles { front: front.clone(), rear: rear.clone() })
            }
            (Some(_), _, _) => bail!("--radio replaces --front and --rear: give one or the other"),
            _ => bail!("fly needs a radio: --front ADDR --rear ADDR --freq-mhz F, or --radio sim:tx=LAT,LON"),
        }
    }

    /// How to talk to the autopilot.
    pub fn link_options(&self) -> foxhunt_vehicle::LinkOptions {
        foxhunt_vehicle::LinkOptions {
            system_id: self.system_id,
            target_system: self.target_system,
            version: self.mavlink_version.into(),
            connect_timeout: std::time::Duration::from_secs_f64(self.wait_s),
            ..foxhunt_vehicle::LinkOptions::default()
        }
    }

    /// The live map this flight serves (`None`: `dash = "off"`), checked.
    pub fn dash_config(&self) -> anyhow::Result<Option<foxhunt_dash::DashConfig>> {
        crate::cmd::dash::config(&self.dash, self.dash_token.as_deref(), self.basemap.as_deref())
    }

    pub fn validate(&self) -> anyhow::Result<()> {
        let Some(address) = &self.mavlink else {
            bail!(
                "--mavlink: expected the autopilot's address, e.g. udpin:0.0.0.0:14550 or serial:/dev/ttyACM0:921600"
            );
        };
        foxhunt_vehicle::LinkAddress::parse(address)?;
        if !(self.fence_margin_m.is_finite() && self.fence_margin_m >= 0.0) {
            bail!("--fence-margin-m: expected a distance >= 0 m, got {}", self.fence_margin_m);
        }
        if !(self.wait_s.is_finite() && self.wait_s > 0.0) {
            bail!("--wait-s: expected a time > 0 s, got {}", self.wait_s);
        }
        if !(self.snr_margin_db.is_finite() && self.snr_margin_db >= 0.0) {
            bail!("--snr-margin-db: expected a margin >= 0 dB, got {}", self.snr_margin_db);
        }
        if let Some(h) = self.takeoff_m
            && !(h.is_finite() && h > 0.0 && h <= 120.0)
        {
            bail!("--takeoff-m: expected a height in (0, 120] m, got {h}");
        }
        self.dash_config()?;
        if self.snapshot_every == 0 {
            bail!("--snapshot-every: expected at least 1 tick");
        }
        if let Some(centre) = &self.centre {
            LatLon::parse("--centre", centre)?;
        }
        self.radio_spec()?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use proptest::prelude::Strategy;

    use super::*;

    #[test]
    fn the_example_file_lists_every_fly_field() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/foxhunt.toml");
        let text = std::fs::read_to_string(&path).unwrap();
        let doc: toml::Table = toml::from_str(&text).unwrap();
        let fly: FlyConfig = doc["fly"].clone().try_into().unwrap();
        assert_eq!(fly, FlyConfig::default(), "the listed values are the defaults");
        // Every field appears, set or commented out (those without a default).
        let section = &text[text.find("[fly]").unwrap()..];
        let all = FlyConfig {
            mavlink: Some(String::new()),
            target_system: Some(1),
            front: Some(String::new()),
            rear: Some(String::new()),
            freq_mhz: Some(1.0),
            band_khz: Some(1.0),
            radio: Some(String::new()),
            centre: Some(String::new()),
            takeoff_m: Some(1.0),
            journal: Some(PathBuf::new()),
            dash_token: Some(String::new()),
            basemap: Some(PathBuf::new()),
            ..FlyConfig::default()
        };
        for key in toml::Table::try_from(&all).unwrap().keys() {
            let listed = section.lines().any(|l| {
                let l = l.trim_start_matches(['#', ' ']);
                l.starts_with(&format!("{key} ")) || l.starts_with(&format!("{key}="))
            });
            assert!(listed, "examples/foxhunt.toml [fly] does not list {key}");
        }
    }

    #[test]
    fn virtual_transmitter_strings() {
        let v = VirtualTx::parse("sim:tx=37.4280,-122.1690&snr_db=25&pulse_ms=20").unwrap();
        assert_eq!(v.tx, LatLon { lat_deg: 37.428, lon_deg: -122.169 });
        assert_eq!((v.snr_db, v.pulse_ms, v.period_s), (25.0, Some(20.0), 1.0));
        assert_eq!(v.second, None);
        let two = VirtualTx::parse("sim:tx=1,2&snr_db=25&tx2=1.0005,2.0005").unwrap();
        let second = two.second.unwrap();
        assert_eq!(
            (second.tx, second.snr_db, second.offset_hz),
            (LatLon { lat_deg: 1.0005, lon_deg: 2.0005 }, 25.0, 50.0)
        );
        let two = VirtualTx::parse("sim:tx=1,2&tx2=1.0005,2&tx2_snr_db=19&tx2_offset_hz=-3000").unwrap();
        assert_eq!(two.second.map(|s| (s.snr_db, s.offset_hz)), Some((19.0, -3000.0)));
        for bad in [
            "sim:",
            "sim:snr_db=3",
            "sim:tx=91,0",
            "sim:tx=1,2&snr=3",
            "sim:tx=1,2&snr_db=x",
            "sim:tx=1,2&pulse_ms=2000",
            "rtlsdr:tx=1,2",
            "sim:tx=1,2&mistake_rate=1.5",
            "sim:tx=1,2&mistake_rate=0.1&sd_db=3",
            "sim:tx=1,2&cone_width_deg=100",
            "sim:tx=1,2&mistake_rate=0.1&cone_width_deg=0",
            "sim:tx=1,2&sd_db=-1",
            "sim:tx=1,2&sd_db=2&window_s=1",
            "sim:tx=1,2&tx2_snr_db=20",
            "sim:tx=1,2&tx2_offset_hz=100",
            "sim:tx=1,2&tx2=1,2.001&tx2_offset_hz=200000",
            "sim:tx=1,2&tx2=95,2",
        ] {
            assert!(VirtualTx::parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn virtual_transmitter_worlds() {
        let v = VirtualTx::parse("sim:tx=1,2").unwrap();
        assert_eq!((v.world, v.mistake_rate(), v.soft_sd_db()), (World::Patterns, None, None));
        let v = VirtualTx::parse("sim:tx=1,2&mistake_rate=0.073").unwrap();
        assert_eq!(v.world, World::Cones { cone_width_deg: 120.0, mistake_rate: 0.073 });
        assert_eq!((v.mistake_rate(), v.soft_sd_db()), (Some(0.073), None));
        let v = VirtualTx::parse("sim:tx=1,2&mistake_rate=0.2&cone_width_deg=90").unwrap();
        assert_eq!(v.world, World::Cones { cone_width_deg: 90.0, mistake_rate: 0.2 });
        let v = VirtualTx::parse("sim:tx=1,2&sd_db=5").unwrap();
        assert_eq!(
            (v.world, v.mistake_rate(), v.soft_sd_db()),
            (World::Fading { sd_db: 5.0 }, None, Some(5.0))
        );
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig { cases: 500, ..Default::default() })]

        /// Any `--radio` string parses or is an error naming `--radio`; never a panic.
        #[test]
        fn any_radio_string_parses_or_errors(text in "sim:[a-z_=0-9.,&-]{0,60}|[ -~]{0,40}") {
            if let Err(e) = VirtualTx::parse(&text) {
                proptest::prop_assert!(e.to_string().contains("--radio"), "{e}");
            }
        }

        /// Any `[fly]` table of known keys with values of any kind reads or is an error naming a key;
        /// one that reads either validates or says which flag is wrong.
        #[test]
        fn any_fly_table_reads_or_errors(
            key in proptest::sample::select(vec![
                "mavlink", "mavlink_version", "system_id", "wait_s", "front", "rear", "freq_mhz",
                "snr_margin_db", "radio", "centre", "fence_margin_m", "on_done", "takeoff_m", "seed",
                "snapshot_every",
            ]),
            value in proptest::prop_oneof![
                proptest::prelude::any::<f64>().prop_map(|v| format!("{v:?}").replace("inf", "1e999")),
                proptest::prelude::any::<i64>().prop_map(|v| v.to_string()),
                "[ -~]{0,12}".prop_map(|s| format!("{s:?}")),
                proptest::prelude::Just("true".to_string()),
            ],
        ) {
            let text = format!("mavlink = \"udpin:0.0.0.0:14550\"\nradio = \"sim:tx=1,2\"\n{key} = {value}\n");
            if let Ok(table) = toml::from_str::<toml::Table>(&text) {
                match table.try_into::<FlyConfig>() {
                    Ok(config) => {
                        if let Err(e) = config.validate() {
                            proptest::prop_assert!(e.to_string().contains("--") || e.to_string().contains(':'), "{e}");
                        }
                    }
                    Err(e) => proptest::prop_assert!(!e.to_string().is_empty()),
                }
            }
        }
    }

    #[test]
    fn a_radio_and_an_autopilot_are_required() {
        let mut c = FlyConfig::default();
        assert!(c.validate().unwrap_err().to_string().contains("--mavlink"));
        c.mavlink = Some("udpin:0.0.0.0:14550".into());
        assert!(c.validate().unwrap_err().to_string().contains("radio"));
        c.front = Some("rtlsdr:index=0".into());
        c.rear = Some("rtlsdr:index=1".into());
        c.validate().unwrap();
        c.radio = Some("sim:tx=1,2".into());
        assert!(c.validate().unwrap_err().to_string().contains("one or the other"));
    }
}
