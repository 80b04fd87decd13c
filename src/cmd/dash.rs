//! The live map's flags, and its wiring into `fly`, `demo` and `replay` (the server itself is
//! `foxhunt_dash`).

use std::io::Write;
use std::net::{IpAddr, SocketAddr};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use anyhow::Context;
use foxhunt_core::{Belief, Command, Verdict};
use foxhunt_dash::{DashConfig, Dashboard, Radio, Setup, TickView};
use foxhunt_journal::{BeliefStats, FilterState, Tick};

/// Where `fly` and `demo` serve the live map unless told otherwise: this machine only.
pub const DEFAULT_BIND: &str = "127.0.0.1:8080";

#[derive(Debug, Clone, Default, clap::Args)]
pub struct DashFlags {
    /// Serve the live map at HOST:PORT, or `off` [fly and demo: 127.0.0.1:8080; replay: off, and
    /// `--dash` alone is 127.0.0.1:8080]. Any address beyond loopback needs --dash-token.
    #[arg(long, value_name = "HOST:PORT|off", num_args = 0..=1, default_missing_value = DEFAULT_BIND)]
    pub dash: Option<String>,
    /// A token every request to the live map must carry (the page's address ends `?token=T`); required
    /// to serve it beyond this machine, e.g. to a phone on the laptop's hotspot.
    #[arg(long, value_name = "TOKEN")]
    pub dash_token: Option<String>,
    /// An offline basemap under the live map: an MBTiles file of raster tiles (png, jpg or webp).
    #[arg(long, value_name = "FILE.mbtiles")]
    pub basemap: Option<PathBuf>,
}

impl DashFlags {
    /// The dashboard these flags ask for, with `default` the address when `--dash` is not given
    /// (`off` for none).
    pub fn config(&self, default: &str) -> anyhow::Result<Option<DashConfig>> {
        config(self.dash.as_deref().unwrap_or(default), self.dash_token.as_deref(), self.basemap.as_deref())
    }
}

/// `off`, or the dashboard at `bind`, checked (address, token, basemap) before anything starts.
pub fn config(bind: &str, token: Option<&str>, basemap: Option<&Path>) -> anyhow::Result<Option<DashConfig>> {
    if bind == "off" {
        return Ok(None);
    }
    let config = DashConfig {
        bind: bind.to_string(),
        token: token.map(str::to_string),
        basemap: basemap.map(Path::to_path_buf),
    };
    config.check().with_context(|| format!("--dash {bind}"))?;
    if let Some(path) = basemap {
        foxhunt_dash::Basemap::open(path)?;
    }
    Ok(Some(config))
}

/// Starts the dashboard and prints where to open it.
pub fn start(config: &DashConfig, setup: Setup, out: &mut impl Write) -> anyhow::Result<Dashboard> {
    let dash = Dashboard::start(config, setup).with_context(|| {
        format!("--dash {} (give another HOST:PORT, or --dash off to run without the live map)", config.bind)
    })?;
    announce(&dash, out)?;
    Ok(dash)
}

/// Starts the replay dashboard and prints where to open it.
pub fn start_replay(
    config: &DashConfig,
    setup: Setup,
    recording: foxhunt_dash::Recording,
    out: &mut impl Write,
) -> anyhow::Result<Dashboard> {
    let dash = Dashboard::replay(config, setup, recording)
        .with_context(|| format!("--dash {} (give another HOST:PORT)", config.bind))?;
    announce(&dash, out)?;
    Ok(dash)
}

/// The page's address; bound to every interface, the addresses a phone on the same network would use,
/// the first as a QR code to scan.
fn announce(dash: &Dashboard, out: &mut impl Write) -> anyhow::Result<()> {
    writeln!(out, "live map: {}", dash.url())?;
    let interfaces: Vec<IpAddr> =
        if_addrs::get_if_addrs().unwrap_or_default().iter().map(|i| i.ip()).collect();
    let others = addresses_for_others(&dash.url(), dash.local_addr(), &interfaces);
    for url in &others {
        writeln!(out, "  from another device on this network: {url}")?;
    }
    if let Some(url) = others.first()
        && let Ok(code) = qrcode::QrCode::new(url.as_bytes())
    {
        // Light modules on the terminal's dark background, as the scanner expects them.
        let picture = code
            .render::<qrcode::render::unicode::Dense1x2>()
            .dark_color(qrcode::render::unicode::Dense1x2::Light)
            .light_color(qrcode::render::unicode::Dense1x2::Dark)
            .build();
        writeln!(out, "{picture}")?;
    }
    Ok(())
}

/// When the map is bound to every interface (`0.0.0.0` or `::`), its address on each of `interfaces`
/// of the same family other than loopback, with `url`'s query (the token); else none.
fn addresses_for_others(url: &str, bound: SocketAddr, interfaces: &[IpAddr]) -> Vec<String> {
    if !bound.ip().is_unspecified() {
        return Vec::new();
    }
    let query = url.split_once('?').map_or(String::new(), |(_, q)| format!("?{q}"));
    interfaces
        .iter()
        .filter(|ip| !ip.is_loopback() && ip.is_ipv4() == bound.is_ipv4())
        .map(|ip| format!("http://{}/{query}", SocketAddr::new(*ip, bound.port())))
        .collect()
}

/// A journalled tick as the live map shows it, over `belief`; `stats`, `filter`, `verdict` and
/// `command` are the hunt's (the recorded ones live, the replayed ones in a replay).
pub fn tick_view<'a>(
    tick: &Tick,
    belief: &'a Belief,
    stats: &BeliefStats,
    filter: &FilterState,
    verdict: Option<Verdict>,
    command: Command,
) -> TickView<'a> {
    TickView {
        tick: tick.tick,
        t_s: tick.t_s,
        pose: tick.pose,
        belief,
        radio: tick.radio.as_ref().map(|r| Radio {
            front_db: r.front_db,
            rear_db: r.rear_db,
            snr_db: r.snr_db,
            diff_db: r.diff_db,
        }),
        observation: tick.observation,
        no_observation: tick.radio.as_ref().and_then(|r| r.reason.clone()),
        mode: tick.mode.clone(),
        verdict,
        command,
        max_norm: stats.max_norm,
        entropy_nats: stats.entropy_nats,
        estimate: stats.estimate,
        radius95_m: stats.radius95_m,
        first: filter.first.map(|f| (f.estimate, f.radius95_m)),
        noise: filter.noise,
    }
}

/// After the hunt: the live map goes on serving the final state until Ctrl-C, so it can be opened late.
pub fn linger(dash: &Dashboard, stop: &AtomicBool, out: &mut impl Write) -> anyhow::Result<()> {
    writeln!(out, "the live map goes on showing the final state at {}; Ctrl-C to exit", dash.url())?;
    out.flush()?;
    // The signal handler only sets the flag; a tenth of a second is prompt enough for a person.
    while !stop.load(Ordering::SeqCst) {
        std::thread::sleep(Duration::from_millis(100));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_phone_is_told_the_laptops_own_addresses_with_the_token() {
        let ips: Vec<IpAddr> = ["127.0.0.1", "10.42.0.1", "192.168.1.20", "::1", "fe80::1"]
            .iter()
            .map(|s| s.parse().unwrap())
            .collect();
        let any4: SocketAddr = "0.0.0.0:8080".parse().unwrap();
        assert_eq!(
            addresses_for_others("http://0.0.0.0:8080/?token=field-day-7", any4, &ips),
            ["http://10.42.0.1:8080/?token=field-day-7", "http://192.168.1.20:8080/?token=field-day-7"]
        );
        let any6: SocketAddr = "[::]:9000".parse().unwrap();
        assert_eq!(
            addresses_for_others("http://[::]:9000/?token=t", any6, &ips),
            ["http://[fe80::1]:9000/?token=t"]
        );
        // Bound to one address (loopback or not), that address is the one printed already.
        for bound in ["127.0.0.1:8080", "10.42.0.1:8080"] {
            assert!(addresses_for_others("http://x/", bound.parse().unwrap(), &ips).is_empty(), "{bound}");
        }
    }
}
