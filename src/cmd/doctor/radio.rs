//! The two radio channels: which dongles they are (two, told apart), their gain (the same, fixed),
//! their tuning (one band, the transmitter inside it), and each one's sample rate sustained for
//! `--radio-s` without a drop, counted against the wall clock.

use std::io::Read as _;
use std::net::{TcpStream, ToSocketAddrs};
use std::time::{Duration, Instant};

use foxhunt_sdr::address::Address;
use foxhunt_sdr::rtltcp::Greeting;
use foxhunt_sdr::{Complex32, IqSource, SdrError};

use super::Check;
use crate::cmd::fly::config::FlyConfig;
use crate::cmd::fly::virtual_radio::VIRTUAL_RATE_HZ;
use crate::cmd::radio::{DEFAULT_CHANNEL_KHZ, open_tuned};

/// The gain a dongle address without `gain_db=` gets (`foxhunt_sdr::rtltcp::TunerSettings`).
const DEFAULT_GAIN_DB: &str = "30";
/// Within 1% of the configured rate is a sustained rate; under 95% is a source that cannot keep up (or
/// runs at another rate); over 105% is a peer streaming at another rate than asked.
const RATE_OK: f64 = 0.99;
const RATE_FAIL: f64 = 0.95;
const RATE_HIGH: f64 = 1.05;
/// A silence this long is a drop even if the count catches up (a dongle's buffers hold well under a
/// second); as long as fly's stall timeout (`CaptureConfig::stall_timeout`, 1 s) at the end is a stall.
const GAP_WARN_S: f64 = 0.5;
const STALL_S: f64 = 1.0;
/// Each read waits at most this long, so a silent source is noticed and the measurement ends on time.
const READ_TIMEOUT: Duration = Duration::from_millis(100);

/// What the radio checks found that the later ones need.
pub struct Outcome {
    /// The channels' sample rate (for the tick budget's radio analysis).
    pub sample_rate_hz: Option<f64>,
}

/// One channel's source, by what it is.
#[derive(Debug, Clone, PartialEq)]
enum Kind {
    /// A local RTL-SDR: `rtlsdr:serial=…` or `rtlsdr:index=…`.
    Usb(Selector),
    /// An rtl_tcp peer, HOST:PORT.
    Tcp(String),
    /// A recording (`file:`) or a simulation (`sim:`).
    NotDongle(String),
}

#[derive(Debug, Clone, PartialEq)]
enum Selector {
    Serial(String),
    Index(usize),
}

/// A local dongle as the USB bus lists it.
#[derive(Debug, Clone, PartialEq)]
struct Listed {
    index: usize,
    serial: String,
    product: String,
}

/// What could be learnt about one channel's dongle before opening it as fly does.
#[derive(Debug, Clone)]
struct Probe {
    channel: &'static str,
    address: String,
    kind: Kind,
    /// rtl_tcp's greeting (tuner type, gain count), or why there was none.
    greeting: Option<Result<Greeting, String>>,
    /// A local dongle's tuner and its gain steps, dB, or why they could not be read.
    tuner: Option<Result<(String, Vec<f64>), String>>,
}

pub fn check(fly: Option<&FlyConfig>, radio_s: f64, report: &mut dyn FnMut(Check)) -> Outcome {
    let none = Outcome { sample_rate_hz: None };
    let Some(fly) = fly else {
        report(Check::skip("dongles", "the settings do not read (above)", "fix the settings first"));
        return none;
    };
    let (front, rear) = match (&fly.radio, &fly.front, &fly.rear) {
        (Some(radio), _, _) => {
            report(Check::skip(
                "dongles",
                format!("a virtual transmitter ({radio}): synthetic antennas, no dongles to check"),
                "for the field, --front ADDR --rear ADDR instead of --radio",
            ));
            return Outcome { sample_rate_hz: Some(VIRTUAL_RATE_HZ) };
        }
        (None, Some(front), Some(rear)) => (front.as_str(), rear.as_str()),
        (None, None, None) => {
            report(Check::skip(
                "dongles",
                "no --front/--rear (or [fly] front/rear): the radio is not checked",
                "give both sources: --front rtlsdr:serial=FRONT --rear rtlsdr:serial=REAR (or rtltcp:HOST:PORT)",
            ));
            return none;
        }
        (None, front, _) => {
            let (given, missing) = if front.is_some() { ("front", "rear") } else { ("rear", "front") };
            report(Check::fail(
                "dongles",
                format!("only the {given} source is given: fly needs both"),
                format!("--{missing} ADDR (or [fly] {missing})"),
            ));
            return none;
        }
    };
    let probes = match (probe("front", front), probe("rear", rear)) {
        (Ok(f), Ok(r)) => [f, r],
        (Err(e), _) | (_, Err(e)) => {
            report(Check::fail("dongles", e, "correct the address (docs/radio.md lists every option)"));
            return none;
        }
    };
    let listed = if probes.iter().any(|p| matches!(p.kind, Kind::Usb(_))) { Some(list_usb()) } else { None };
    report(dongles_line(&probes, listed.as_ref()));
    report(gain_line(&probes));

    let freq_hz = fly.freq_mhz.map(|f| f * 1e6);
    let offset_hz = fly.tune_offset_khz * 1e3;
    let mut opened = Vec::new();
    for p in &probes {
        match open_tuned(&p.address, freq_hz, offset_hz) {
            Ok(source) => opened.push((p, source)),
            Err(e) => report(unopened(p, &e)),
        }
    }
    let sample_rate_hz = opened.first().map(|(_, s)| s.sample_rate_hz());
    if let [(_, front), (_, rear)] = opened.as_slice() {
        report(tuning_line(front.as_ref(), rear.as_ref(), fly.freq_mhz, fly.band_khz));
    }
    // Both channels at once, as in flight: one USB bus or one network carries both.
    let duration = Duration::from_secs_f64(radio_s);
    // `None`: not live, nothing measured; `Some(None)`: the measuring thread panicked.
    type Measured<'a> = (&'a Probe, Option<Option<Sustained>>, f64, String);
    let measured: Vec<Measured> = std::thread::scope(|scope| {
        let running: Vec<_> = opened
            .into_iter()
            .map(|(p, mut source)| {
                let (rate, describe, live) = (source.sample_rate_hz(), source.describe(), source.is_live());
                let handle = live.then(|| scope.spawn(move || sustain(source.as_mut(), duration)));
                (p, handle, rate, describe)
            })
            .collect();
        running
            .into_iter()
            .map(|(p, h, rate, describe)| (p, h.map(|h| h.join().ok()), rate, describe))
            .collect()
    });
    for (p, sustained, rate, describe) in measured {
        report(match sustained {
            Some(Some(s)) => judge(p, rate, &s),
            Some(None) => Check::fail(p.channel, "the measurement stopped unexpectedly", "run it again"),
            None => Check::skip(
                p.channel,
                format!(
                    "{describe} is not live (a recording or a simulation): read as fast as asked, nothing to sustain"
                ),
                "to stand in for a dongle, add realtime=1 to the address (or serve it with foxhunt rtltcp-serve)",
            ),
        });
    }
    Outcome { sample_rate_hz }
}

/// Parses a channel's address and learns what it can without taking the source: the USB dongle's tuner
/// (opened and closed again), rtl_tcp's greeting (a connection of its own, closed again: rtl_tcp then
/// serves fly's).
fn probe(channel: &'static str, address: &str) -> Result<Probe, String> {
    let parsed = Address::parse(address).map_err(|e| format!("{channel}: {e}"))?;
    let kind = match parsed.scheme.as_str() {
        "rtlsdr" => Kind::Usb(selector(&parsed.body).ok_or_else(|| {
            format!("{channel}: {address:?}: expected rtlsdr:serial=XXXX or rtlsdr:index=N")
        })?),
        "rtltcp" => Kind::Tcp(parsed.body.clone()),
        other => Kind::NotDongle(other.to_string()),
    };
    let greeting = match &kind {
        Kind::Tcp(peer) => Some(greeting(peer)),
        _ => None,
    };
    let tuner = match &kind {
        Kind::Usb(selector) => Some(usb_tuner(selector)),
        _ => None,
    };
    Ok(Probe { channel, address: address.to_string(), kind, greeting, tuner })
}

fn selector(body: &str) -> Option<Selector> {
    match body.split_once('=')? {
        ("serial", s) if !s.is_empty() => Some(Selector::Serial(s.to_string())),
        ("index", i) => i.parse().ok().map(Selector::Index),
        _ => None,
    }
}

/// The 12-byte greeting an rtl_tcp server sends on connect.
fn greeting(peer: &str) -> Result<Greeting, String> {
    let addr = peer
        .to_socket_addrs()
        .map_err(|e| format!("resolving {peer}: {e}"))?
        .next()
        .ok_or_else(|| format!("{peer}: no address"))?;
    let mut stream = TcpStream::connect_timeout(&addr, Duration::from_secs(5)).map_err(|e| e.to_string())?;
    stream.set_read_timeout(Some(Duration::from_secs(5))).map_err(|e| e.to_string())?;
    let mut bytes = [0u8; 12];
    stream.read_exact(&mut bytes).map_err(|e| format!("no greeting: {e}"))?;
    Greeting::parse(&bytes)
}

/// rtl_tcp's tuner type numbers.
fn tuner_name(tuner_type: u32) -> String {
    match tuner_type {
        1 => "E4000".into(),
        2 => "FC0012".into(),
        3 => "FC0013".into(),
        4 => "FC2580".into(),
        5 => "R820T".into(),
        6 => "R828D".into(),
        other => format!("tuner type {other}"),
    }
}

/// The dongles on this computer's USB bus, or why they could not be listed.
fn list_usb() -> Result<Vec<Listed>, String> {
    rtl_sdr_rs::RtlSdr::list_devices()
        .map(|found| {
            found
                .into_iter()
                .map(|d| Listed {
                    index: d.index,
                    serial: d.serial,
                    product: format!("{} {}", d.manufacturer, d.product),
                })
                .collect()
        })
        .map_err(|e| e.to_string())
}

/// Opens a local dongle for its tuner and gain steps, then closes it for fly's own opening.
fn usb_tuner(selector: &Selector) -> Result<(String, Vec<f64>), String> {
    let id = match selector {
        Selector::Serial(s) => rtl_sdr_rs::DeviceId::Serial(s),
        Selector::Index(i) => rtl_sdr_rs::DeviceId::Index(*i),
    };
    let sdr = rtl_sdr_rs::RtlSdr::open(id).map_err(|e| e.to_string())?;
    let tuner = sdr.get_tuner_id().map_err(|e| e.to_string())?.to_string();
    // The driver counts gain in tenths of a dB.
    let gains =
        sdr.get_tuner_gains().map_err(|e| e.to_string())?.into_iter().map(|g| f64::from(g) / 10.0).collect();
    Ok((tuner, gains))
}

/// Two dongles, told apart: distinct USB devices with distinct serials, or two distinct rtl_tcp peers
/// (whose serials cannot be seen); recordings and simulations are said to be neither.
fn dongles_line(probes: &[Probe; 2], listed: Option<&Result<Vec<Listed>, String>>) -> Check {
    let [front, rear] = probes;
    match (&front.kind, &rear.kind) {
        (Kind::Usb(f), Kind::Usb(r)) => usb_pair(f, r, listed),
        (Kind::Tcp(f), Kind::Tcp(r)) if f == r => Check::fail(
            "dongles",
            format!("front and rear are the same rtl_tcp peer {f}: one dongle cannot be both antennas"),
            "each antenna's dongle behind its own rtl_tcp: rtl_tcp -d FRONT_SERIAL -p 1234 and rtl_tcp -d REAR_SERIAL \
             -p 1235",
        ),
        (Kind::Tcp(_), Kind::Tcp(_)) => {
            let heard = |p: &Probe| match &p.greeting {
                Some(Ok(g)) => {
                    format!("{} {} ({} gain steps)", p.channel, tuner_name(g.tuner_type), g.gain_count)
                }
                Some(Err(e)) => format!("{} no greeting ({e})", p.channel),
                None => format!("{} -", p.channel),
            };
            let tuners: Vec<u32> = probes
                .iter()
                .filter_map(|p| p.greeting.as_ref()?.as_ref().ok().map(|g| g.tuner_type))
                .collect();
            let message = format!("two rtl_tcp peers: {}; {}", heard(front), heard(rear));
            let figures = serde_json::json!({ "kind": "rtltcp", "tuner_types": tuners });
            if tuners.len() == 2 && tuners[0] != tuners[1] {
                return Check::warn(
                    "dongles",
                    format!("{message}: different tuners, so different gains and filters"),
                    "a matched pair of dongles (the same model), or re-calibrate the pair as it is",
                )
                .with(figures);
            }
            Check::warn(
                "dongles",
                format!("{message}; their serials cannot be seen over rtl_tcp"),
                "make sure each rtl_tcp serves its own antenna's dongle: rtl_tcp -d SERIAL on each (rtl_test lists the \
                 serials)",
            )
            .with(figures)
        }
        (Kind::NotDongle(f), Kind::NotDongle(r)) => Check::skip(
            "dongles",
            format!("front is {f}:, rear is {r}: (recordings or simulations), not dongles"),
            "for the field, rtlsdr:serial=… or rtltcp:HOST:PORT sources",
        ),
        _ => Check::warn(
            "dongles",
            format!("front is {}, rear {}: a mixed pair", kind_name(&front.kind), kind_name(&rear.kind)),
            "two dongles of the same model, reached the same way (both rtlsdr: or both rtltcp:)",
        ),
    }
}

fn kind_name(kind: &Kind) -> String {
    match kind {
        Kind::Usb(_) => "a USB dongle".into(),
        Kind::Tcp(_) => "an rtl_tcp peer".into(),
        Kind::NotDongle(scheme) => format!("a {scheme}: source"),
    }
}

/// Two local dongles: both present, not the same one, with serials that tell them apart.
fn usb_pair(front: &Selector, rear: &Selector, listed: Option<&Result<Vec<Listed>, String>>) -> Check {
    let listed = match listed {
        Some(Ok(listed)) => listed,
        Some(Err(e)) => {
            return Check::fail(
                "dongles",
                format!("cannot list the USB dongles: {e}"),
                "USB access for this user: the rtl-sdr udev rule (rtl-sdr.rules) or the plugdev group; in a container, \
                 pass the USB bus through",
            );
        }
        None => return Check::fail("dongles", "the USB dongles were not listed", "run it again"),
    };
    let found = listed
        .iter()
        .map(|d| format!("index={} serial={} ({})", d.index, d.serial, d.product.trim()))
        .collect::<Vec<_>>()
        .join("; ");
    let found = if found.is_empty() { "none".to_string() } else { found };
    let resolve = |s: &Selector| -> Vec<&Listed> {
        listed
            .iter()
            .filter(|d| match s {
                Selector::Serial(serial) => &d.serial == serial,
                Selector::Index(i) => d.index == *i,
            })
            .collect()
    };
    let (f, r) = (resolve(front), resolve(rear));
    let figures = serde_json::json!({
        "kind": "rtlsdr",
        "found": listed.iter().map(|d| serde_json::json!({ "index": d.index, "serial": d.serial })).collect::<Vec<_>>(),
    });
    let fail = |message: String, fix: String| Check::fail("dongles", message, fix).with(figures.clone());
    for (channel, selector, matches) in [("front", front, &f), ("rear", rear, &r)] {
        match matches.as_slice() {
            [] => {
                return fail(
                    format!("{channel} rtlsdr:{} is not plugged in; found: {found}", describe(selector)),
                    "plug it in (lsusb lists it as RTL2838), or correct the serial; a USB hub may need its own power"
                        .into(),
                );
            }
            [_, _, ..] => {
                return fail(
                    format!("{channel} serial {} is on {} dongles ({found})", describe(selector), matches.len()),
                    "give each dongle its own serial: rtl_eeprom -d INDEX -s NEWSERIAL (one plugged in at a time), then \
                     rtlsdr:serial=NEWSERIAL"
                        .into(),
                );
            }
            [_] => {}
        }
    }
    if f[0].index == r[0].index {
        return fail(
            format!("front and rear are the same dongle ({})", describe(front)),
            "one dongle per antenna: rtlsdr:serial=FRONT and rtlsdr:serial=REAR".into(),
        );
    }
    if f[0].serial == r[0].serial {
        return fail(
            format!("both dongles have serial {}: nothing tells them apart after a replug ({found})", f[0].serial),
            "give one a new serial: rtl_eeprom -d 1 -s REAR0001 (it alone plugged in), then rtlsdr:serial=… for both"
                .into(),
        );
    }
    let message = format!(
        "front serial={} (index {}), rear serial={} (index {})",
        f[0].serial, f[0].index, r[0].serial, r[0].index
    );
    if matches!(front, Selector::Index(_)) || matches!(rear, Selector::Index(_)) {
        return Check::warn(
            "dongles",
            format!("{message}: chosen by index, which follows the USB plugging order"),
            format!(
                "choose by serial, which follows the dongle: rtlsdr:serial={} and rtlsdr:serial={}",
                f[0].serial, r[0].serial
            ),
        )
        .with(figures);
    }
    Check::ok("dongles", message).with(figures)
}

fn describe(selector: &Selector) -> String {
    match selector {
        Selector::Serial(s) => format!("serial={s}"),
        Selector::Index(i) => format!("index={i}"),
    }
}

/// A channel's gain: `gain_db=` of its address (the default when not given), `None` for a source with
/// no gain (a recording, a simulation); `Some(None)` for the tuner's automatic gain.
fn gain_of(probe: &Probe) -> Option<Option<f64>> {
    if matches!(probe.kind, Kind::NotDongle(_)) {
        return None;
    }
    let parsed = Address::parse(&probe.address).ok()?;
    match parsed.get("gain_db").unwrap_or(DEFAULT_GAIN_DB) {
        "auto" => Some(None),
        raw => Some(raw.parse::<f64>().ok()),
    }
}

/// The same fixed gain on both: the channel offset the antenna model removes was calibrated at one
/// gain, and an AGC moves each channel's gain on its own.
fn gain_line(probes: &[Probe; 2]) -> Check {
    let [front, rear] = probes;
    let (f, r) = match (gain_of(front), gain_of(rear)) {
        (None, None) => return Check::skip("gain", "no dongles: no gain to compare", "-"),
        (Some(f), Some(r)) => (f, r),
        _ => {
            return Check::skip(
                "gain",
                "one source has no gain (a recording or a simulation)",
                "two dongles",
            );
        }
    };
    let text = |g: Option<f64>| g.map_or_else(|| "auto (AGC)".to_string(), |g| format!("{g} dB"));
    let figures = serde_json::json!({ "front_gain_db": f, "rear_gain_db": r });
    let check = match (f, r) {
        (None, _) | (_, None) => Check::fail(
            "gain",
            format!(
                "front {}, rear {}: an AGC moves each channel's gain on its own, so front − rear is not the antennas' difference",
                text(f),
                text(r)
            ),
            "a fixed gain on both: gain_db=30 in both addresses (e.g. rtlsdr:serial=FRONT?gain_db=30)",
        ),
        (Some(f), Some(r)) if f != r => Check::fail(
            "gain",
            format!("front {f} dB, rear {r} dB: the model's channel offset holds for one gain"),
            format!(
                "the same gain_db in both addresses (gain_db={f} on the rear too, say), the gain the model was \
                 calibrated at; re-calibrate after changing it"
            ),
        ),
        (Some(g), Some(_)) => {
            Check::ok("gain", format!("both {g} dB, fixed (tuner and RTL AGC off){}", steps(probes, g)))
        }
    };
    check.with(figures)
}

/// For local dongles: the tuner and the gain step the driver picks for `gain_db`.
fn steps(probes: &[Probe; 2], gain_db: f64) -> String {
    let tuners: Vec<&(String, Vec<f64>)> =
        probes.iter().filter_map(|p| p.tuner.as_ref()?.as_ref().ok()).collect();
    match tuners.as_slice() {
        [(tuner, gains), ..] if !gains.is_empty() => {
            let nearest = gains
                .iter()
                .copied()
                .fold(gains[0], |a, g| if (g - gain_db).abs() < (a - gain_db).abs() { g } else { a });
            format!("; {tuner} tuner, whose nearest step is {nearest} dB")
        }
        _ => String::new(),
    }
}

/// A channel that did not open: why, and what to do for its kind.
fn unopened(probe: &Probe, error: &anyhow::Error) -> Check {
    let fix = match &probe.kind {
        Kind::Usb(_) => {
            if error.chain().any(|e| matches!(e.downcast_ref::<SdrError>(), Some(SdrError::NoDevice { .. })))
            {
                "plug it in or correct the serial (the message lists the dongles found)".to_string()
            } else {
                "another program may hold it (rtl_tcp, gqrx, a second foxhunt), or this user lacks USB access (the \
                 rtl-sdr udev rule)"
                    .to_string()
            }
        }
        Kind::Tcp(peer) => format!(
            "start rtl_tcp there (rtl_tcp -a 0.0.0.0 -p {} -d SERIAL on the dongle's computer), or correct --{}",
            peer.rsplit(':').next().unwrap_or("1234"),
            probe.channel
        ),
        Kind::NotDongle(_) => format!("correct --{} (docs/radio.md lists every option)", probe.channel),
    };
    Check::fail(probe.channel, format!("{}: {error:#}", probe.address), fix)
        .with(serde_json::json!({ "address": probe.address, "opened": false }))
}

/// Both channels in one band, as fly's `open_pair` requires, and the transmitter inside it.
fn tuning_line(
    front: &dyn IqSource,
    rear: &dyn IqSource,
    freq_mhz: Option<f64>,
    band_khz: Option<f64>,
) -> Check {
    let (rate, centre) = (front.sample_rate_hz(), front.center_freq_hz());
    if (rear.sample_rate_hz() - rate).abs() > 1e-6 * rate {
        return Check::fail(
            "tuning",
            format!("front at {rate} samples/s, rear at {} samples/s", rear.sample_rate_hz()),
            "the same rate_hz= in both addresses",
        );
    }
    if (rear.center_freq_hz() - centre).abs() > 1.0 {
        return Check::fail(
            "tuning",
            format!("front tuned to {:.6} MHz, rear to {:.6} MHz", centre / 1e6, rear.center_freq_hz() / 1e6),
            "sources that can be tuned (a recording keeps its own centre): the same freq_mhz for both",
        );
    }
    let figures =
        serde_json::json!({ "sample_rate_hz": rate, "center_mhz": centre / 1e6, "freq_mhz": freq_mhz });
    let Some(mhz) = freq_mhz else {
        return Check::warn(
            "tuning",
            format!("both at {rate} samples/s around {:.6} MHz; no --freq-mhz: the whole band is searched", centre / 1e6),
            "--freq-mhz F, the transmitter's frequency ([fly] freq_mhz): fly then tunes beside it and looks in its channel",
        )
        .with(figures);
    };
    let offset_hz = mhz * 1e6 - centre;
    let half_channel_hz = band_khz.unwrap_or(DEFAULT_CHANNEL_KHZ) * 1e3 / 2.0;
    let half_rate_hz = rate / 2.0;
    // The most the tuning may be off the transmitter with its whole channel inside the band.
    let max_offset_khz = (half_rate_hz - half_channel_hz) / 1e3;
    let where_ = format!(
        "{mhz} MHz is {:+.0} kHz off the centre {:.6} MHz of a ±{:.0} kHz band; its channel is ±{:.0} kHz",
        offset_hz / 1e3,
        centre / 1e6,
        half_rate_hz / 1e3,
        half_channel_hz / 1e3
    );
    let retune = if max_offset_khz > 0.0 {
        format!(
            "--tune-offset-khz between {:.0} and {max_offset_khz:.0} (the channel clear of DC and inside the band), a \
             narrower --band-khz, or a higher rate_hz",
            half_channel_hz / 1e3
        )
    } else {
        "a higher rate_hz (the band is narrower than the channel) or a narrower --band-khz".to_string()
    };
    let check = if offset_hz.abs() >= half_rate_hz {
        Check::fail("tuning", format!("{where_}: outside the band, fly refuses it"), retune)
    } else if offset_hz.abs() + half_channel_hz > half_rate_hz {
        Check::warn("tuning", format!("{where_}: the channel runs past the band's edge"), retune)
    } else if offset_hz.abs() < half_channel_hz {
        Check::warn("tuning", format!("{where_}: the channel covers the dongles' DC spike"), retune)
    } else {
        Check::ok("tuning", format!("both at {rate} samples/s; {where_}, inside"))
    };
    check.with(figures)
}

/// What a channel delivered over the measurement.
#[derive(Debug, Clone, Default, PartialEq)]
struct Sustained {
    duration_s: f64,
    /// Samples after the first read (which only starts the clock).
    samples: u64,
    /// Seconds from the start of the measurement to the first and the last read that gave samples.
    first_s: Option<f64>,
    last_s: f64,
    /// The longest time between two reads that gave samples, s.
    max_gap_s: f64,
    /// When the stream ended or failed, and why.
    ended: Option<(f64, String)>,
}

/// Reads `source` for `duration`, counting samples against the wall clock. Reads are small (about
/// 10 ms of samples) so the count is fine-grained; a timeout is a read with no samples.
fn sustain(source: &mut dyn IqSource, duration: Duration) -> Sustained {
    let chunk = ((source.sample_rate_hz() / 100.0) as usize).clamp(256, 1 << 16);
    let mut buf = vec![Complex32::default(); chunk];
    let start = Instant::now();
    let mut s = Sustained { duration_s: duration.as_secs_f64(), ..Sustained::default() };
    while start.elapsed() < duration {
        match source.read(&mut buf, READ_TIMEOUT) {
            Ok(0) => {
                s.ended = Some((
                    start.elapsed().as_secs_f64(),
                    "the stream ended (peer closed or recording over)".into(),
                ));
                break;
            }
            Ok(n) => {
                let t = start.elapsed().as_secs_f64();
                match s.first_s {
                    None => s.first_s = Some(t),
                    Some(_) => {
                        s.samples += n as u64;
                        s.max_gap_s = s.max_gap_s.max(t - s.last_s);
                    }
                }
                s.last_s = t;
            }
            Err(SdrError::Timeout) => {}
            Err(e) => {
                s.ended = Some((start.elapsed().as_secs_f64(), e.to_string()));
                break;
            }
        }
    }
    s
}

/// A channel's sustained rate against its configured one.
fn judge(probe: &Probe, configured_hz: f64, s: &Sustained) -> Check {
    let name = probe.channel;
    let address = &probe.address;
    let restart = match &probe.kind {
        Kind::Usb(_) => {
            "reseat the dongle (a powered hub; a USB 2 port each), and check nothing else reads it"
        }
        Kind::Tcp(_) => "restart rtl_tcp on the dongle's computer; a recording served without looping ends",
        Kind::NotDongle(_) => "a recording ends: a longer one, or a live source",
    };
    let rate_hz = match s.first_s {
        Some(first_s) if s.last_s > first_s => s.samples as f64 / (s.last_s - first_s),
        _ => 0.0,
    };
    let ratio = rate_hz / configured_hz;
    let figures = serde_json::json!({
        "address": address,
        "configured_hz": configured_hz,
        "measured_hz": rate_hz,
        "ratio": ratio,
        "samples": s.samples,
        "measured_s": s.first_s.map(|f| s.last_s - f),
        "max_gap_s": s.max_gap_s,
        "ended_s": s.ended.as_ref().map(|e| e.0),
    });
    let summary =
        format!("{address}: {rate_hz:.0} samples/s, {:.1}% of the configured {configured_hz}", 100.0 * ratio);
    let check = if let Some((at_s, why)) = &s.ended {
        Check::fail(name, format!("{address}: {why}, {at_s:.1} s into the {} s check", s.duration_s), restart)
    } else if s.first_s.is_none() {
        Check::fail(name, format!("{address}: no samples in {} s (stalled)", s.duration_s), restart)
    } else if s.duration_s - s.last_s >= STALL_S {
        Check::fail(
            name,
            format!(
                "{address}: stalled: nothing for the last {:.1} s of {} s",
                s.duration_s - s.last_s,
                s.duration_s
            ),
            restart,
        )
    } else if ratio < RATE_FAIL {
        Check::fail(
            name,
            format!("{summary}: it cannot keep up, or runs at another rate"),
            format!(
                "a rate it sustains (rate_hz=1.2e6 in both addresses, say); check the source really runs at rate_hz (a \
                 recording plays at its own); {restart}"
            ),
        )
    } else if ratio < RATE_OK {
        Check::warn(
            name,
            format!("{summary}: samples lost"),
            format!("{restart}; or a lower rate_hz in both addresses"),
        )
    } else if ratio > RATE_HIGH {
        Check::warn(
            name,
            format!("{summary}: faster than asked, so the peer runs at another rate"),
            "make the server run at rate_hz (rtl_tcp -s RATE), or give its rate in the address",
        )
    } else if s.max_gap_s >= GAP_WARN_S {
        Check::warn(name, format!("{summary}, but a {:.0} ms silence", s.max_gap_s * 1e3), restart)
    } else {
        Check::ok(
            name,
            format!(
                "{summary}, sustained for {:.1} s, longest gap {:.0} ms",
                s.last_s - s.first_s.unwrap_or(0.0),
                s.max_gap_s * 1e3
            ),
        )
    };
    check.with(figures)
}

#[cfg(test)]
mod tests {
    use super::super::Status;
    use super::*;

    fn usb(address: &str) -> Probe {
        let parsed = Address::parse(address).unwrap();
        Probe {
            channel: "front",
            address: address.into(),
            kind: Kind::Usb(selector(&parsed.body).unwrap()),
            greeting: None,
            tuner: None,
        }
    }

    fn tcp(channel: &'static str, address: &str, tuner_type: u32) -> Probe {
        let peer = address.trim_start_matches("rtltcp:").split('?').next().unwrap().to_string();
        Probe {
            channel,
            address: address.into(),
            kind: Kind::Tcp(peer),
            greeting: Some(Ok(Greeting { tuner_type, gain_count: 29 })),
            tuner: None,
        }
    }

    fn listed(serials: &[&str]) -> Result<Vec<Listed>, String> {
        Ok(serials
            .iter()
            .enumerate()
            .map(|(index, s)| Listed {
                index,
                serial: s.to_string(),
                product: "Realtek RTL2838UHIDIR".into(),
            })
            .collect())
    }

    #[test]
    fn usb_dongles_must_be_two_with_their_own_serials() {
        let pair = |f: &str, r: &str, found: &[&str]| {
            let mut rear = usb(r);
            rear.channel = "rear";
            dongles_line(&[usb(f), rear], Some(&listed(found)))
        };
        let ok = pair("rtlsdr:serial=FRONT", "rtlsdr:serial=REAR", &["FRONT", "REAR"]);
        assert_eq!(ok.status, Status::Ok, "{}", ok.message);
        let missing = pair("rtlsdr:serial=FRONT", "rtlsdr:serial=REAR", &["FRONT"]);
        assert_eq!(missing.status, Status::Fail);
        assert!(missing.message.contains("rear rtlsdr:serial=REAR is not plugged in"), "{}", missing.message);
        let same_serial = pair("rtlsdr:index=0", "rtlsdr:index=1", &["00000001", "00000001"]);
        assert_eq!(same_serial.status, Status::Fail);
        assert!(same_serial.fix.unwrap().contains("rtl_eeprom"));
        let ambiguous = pair("rtlsdr:serial=00000001", "rtlsdr:index=1", &["00000001", "00000001"]);
        assert!(ambiguous.message.contains("on 2 dongles"), "{}", ambiguous.message);
        assert_eq!(pair("rtlsdr:index=0", "rtlsdr:index=0", &["A", "B"]).status, Status::Fail);
        let by_index = pair("rtlsdr:index=0", "rtlsdr:index=1", &["A", "B"]);
        assert_eq!(by_index.status, Status::Warn);
        assert!(by_index.fix.unwrap().contains("rtlsdr:serial=A and rtlsdr:serial=B"));
    }

    #[test]
    fn rtl_tcp_serials_cannot_be_seen_and_one_peer_is_not_two() {
        let (f, r) = (tcp("front", "rtltcp:10.0.0.2:1234", 5), tcp("rear", "rtltcp:10.0.0.2:1235", 5));
        let two = dongles_line(&[f.clone(), r.clone()], None);
        assert_eq!(two.status, Status::Warn);
        assert!(
            two.message.contains("front R820T (29 gain steps)") && two.message.contains("cannot be seen")
        );
        let same = dongles_line(&[f.clone(), tcp("rear", "rtltcp:10.0.0.2:1234", 5)], None);
        assert_eq!(same.status, Status::Fail);
        let mixed = dongles_line(&[f, tcp("rear", "rtltcp:10.0.0.2:1235", 1)], None);
        assert!(mixed.message.contains("different tuners"), "{}", mixed.message);
    }

    #[test]
    fn gains_must_be_fixed_and_equal() {
        let pair = |f: &str, r: &str| gain_line(&[tcp("front", f, 5), tcp("rear", r, 5)]);
        assert_eq!(pair("rtltcp:a:1", "rtltcp:a:2?gain_db=30").status, Status::Ok, "the default is 30 dB");
        let differ = pair("rtltcp:a:1?gain_db=30", "rtltcp:a:2?gain_db=20");
        assert_eq!(differ.status, Status::Fail);
        assert!(differ.message.contains("front 30 dB, rear 20 dB"));
        let agc = pair("rtltcp:a:1?gain_db=auto", "rtltcp:a:2");
        assert_eq!(agc.status, Status::Fail);
        assert!(agc.message.contains("auto (AGC)"));
    }

    #[test]
    fn a_sustained_rate_is_judged_on_count_gaps_and_the_end() {
        let probe = tcp("front", "rtltcp:a:1", 5);
        let run = |samples, first_s, last_s, max_gap_s, ended| Sustained {
            duration_s: 10.0,
            samples,
            first_s,
            last_s,
            max_gap_s,
            ended,
        };
        let status = |s: &Sustained| judge(&probe, 240e3, s).status;
        assert_eq!(status(&run(2_376_000, Some(0.05), 9.95, 0.02, None)), Status::Ok);
        assert_eq!(status(&run(2_328_000, Some(0.05), 9.95, 0.02, None)), Status::Warn, "3% lost");
        let half = judge(&probe, 240e3, &run(1_188_000, Some(0.05), 9.95, 0.02, None));
        assert_eq!(half.status, Status::Fail);
        assert!(half.message.contains("50.0% of the configured 240000"), "{}", half.message);
        assert_eq!(status(&run(2_376_000, Some(0.05), 9.95, 0.7, None)), Status::Warn, "a long silence");
        assert_eq!(status(&run(1_000_000, Some(0.05), 4.2, 0.02, None)), Status::Fail, "stalled at 4.2 s");
        assert_eq!(status(&run(0, None, 0.0, 0.0, None)), Status::Fail);
        let ended = judge(&probe, 240e3, &run(100_000, Some(0.05), 0.5, 0.01, Some((0.52, "over".into()))));
        assert_eq!(ended.status, Status::Fail);
        assert!(ended.message.contains("0.5 s into the 10 s check"), "{}", ended.message);
    }

    #[test]
    fn a_source_that_ends_is_caught_where_it_ends() {
        let mut source = foxhunt_sdr::open("sim:front?rate_hz=48000&duration_s=0.5").unwrap();
        let s = sustain(source.as_mut(), Duration::from_secs(30));
        assert_eq!(s.samples + 480, 24_000, "every sample but the first read's is counted ({s:?})");
        assert!(s.ended.as_ref().is_some_and(|(_, why)| why.contains("ended")), "{s:?}");
    }
}
