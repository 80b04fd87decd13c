//! Address strings: `scheme:body?key=value&key=value`, opened into boxed sources.

use crate::paced::Paced;
use crate::source::{IqSource, SdrError};

/// A parsed address. Every option must be consumed by the source that opens it; leftovers are
/// reported as errors so a typo (`snr=10` for `snr_db=10`) is not silently ignored.
#[derive(Debug, Clone, PartialEq)]
pub struct Address {
    pub original: String,
    pub scheme: String,
    pub body: String,
    params: Vec<(String, String)>,
}

impl Address {
    pub fn parse(address: &str) -> Result<Self, SdrError> {
        let bad =
            |reason: &str| SdrError::BadAddress { address: address.to_string(), reason: reason.to_string() };
        let (scheme, rest) = address
            .split_once(':')
            .ok_or_else(|| bad("expected SCHEME:..., one of file:, rtltcp:, rtlsdr:, sim:"))?;
        let (body, query) = match rest.split_once('?') {
            Some((body, query)) => (body, Some(query)),
            None => (rest, None),
        };
        let mut params = Vec::new();
        for pair in query.into_iter().flat_map(|q| q.split('&')).filter(|p| !p.is_empty()) {
            let (key, value) =
                pair.split_once('=').ok_or_else(|| bad(&format!("option {pair:?} is not key=value")))?;
            if params.iter().any(|(k, _)| k == key) {
                return Err(bad(&format!("option {key:?} given twice")));
            }
            params.push((key.to_string(), value.to_string()));
        }
        Ok(Self {
            original: address.to_string(),
            scheme: scheme.to_ascii_lowercase(),
            body: body.to_string(),
            params,
        })
    }

    /// The options' names, in the order given.
    pub fn keys(&self) -> impl Iterator<Item = &str> {
        self.params.iter().map(|(k, _)| k.as_str())
    }

    /// An option's raw value, left in place.
    pub fn get(&self, key: &str) -> Option<&str> {
        self.params.iter().find(|(k, _)| k == key).map(|(_, v)| v.as_str())
    }

    /// Removes and returns an option's raw value.
    pub fn take(&mut self, key: &str) -> Option<String> {
        let index = self.params.iter().position(|(k, _)| k == key)?;
        Some(self.params.remove(index).1)
    }

    /// Removes an option and parses it as a finite number.
    pub fn take_f64(&mut self, key: &str) -> Result<Option<f64>, SdrError> {
        self.take(key)
            .map(|raw| match raw.parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(v),
                _ => Err(SdrError::out_of_range(
                    &format!("{} option {key}", self.scheme),
                    "a finite number",
                    raw,
                )),
            })
            .transpose()
    }

    /// Removes an option and parses it as `0|1|true|false`.
    pub fn take_bool(&mut self, key: &str) -> Result<Option<bool>, SdrError> {
        self.take(key)
            .map(|raw| match raw.as_str() {
                "1" | "true" | "on" => Ok(true),
                "0" | "false" | "off" => Ok(false),
                _ => Err(SdrError::out_of_range(&format!("{} option {key}", self.scheme), "0 or 1", raw)),
            })
            .transpose()
    }

    /// Errors if any option was not consumed.
    pub fn finish(&self) -> Result<(), SdrError> {
        match self.params.first() {
            None => Ok(()),
            Some((key, _)) => Err(SdrError::BadAddress {
                address: self.original.clone(),
                reason: format!("unknown option {key:?} for {}: (see docs/radio.md)", self.scheme),
            }),
        }
    }
}

/// Opens any source from its address string. `file:` and `sim:` take `realtime=1`, which wraps them
/// in [`Paced`] so they stand in for a dongle.
pub fn open(address: &str) -> Result<Box<dyn IqSource>, SdrError> {
    let mut parsed = Address::parse(address)?;
    let paced = |source: Box<dyn IqSource>, realtime: Option<bool>| -> Box<dyn IqSource> {
        if realtime == Some(true) { Box::new(Paced::new(source)) } else { source }
    };
    match parsed.scheme.as_str() {
        "file" => {
            let realtime = parsed.take_bool("realtime")?;
            Ok(paced(Box::new(crate::file::FileSource::open_address(parsed)?), realtime))
        }
        "rtltcp" => Ok(Box::new(crate::rtltcp::RtlTcpSource::open_address(parsed)?)),
        "rtlsdr" => Ok(Box::new(crate::rtlsdr::RtlSdrSource::open_address(parsed)?)),
        "sim" => {
            let realtime = parsed.take_bool("realtime")?;
            Ok(paced(Box::new(crate::sim::SimSource::open_address(parsed)?), realtime))
        }
        other => Err(SdrError::BadAddress {
            address: address.to_string(),
            reason: format!("unknown scheme {other:?}; expected file:, rtltcp:, rtlsdr: or sim:"),
        }),
    }
}

/// A tuning frequency in MHz from an option, checked against what the RTL-SDR tuners cover.
pub(crate) fn freq_mhz_to_hz(address: &mut Address, key: &str) -> Result<Option<f64>, SdrError> {
    match address.take_f64(key)? {
        Some(mhz) if !(0.0..=6000.0).contains(&mhz) || mhz == 0.0 => Err(SdrError::out_of_range(
            &format!("{} option {key}", address.scheme),
            "a frequency in (0, 6000] MHz",
            mhz,
        )),
        other => Ok(other.map(|mhz| mhz * 1e6)),
    }
}

/// The sample rates every source accepts, samples/s: from 1 (below that a window or a pacing clock
/// would need centuries of samples) to 100 MS/s (ten times the fastest RTL-SDR, so that a window of
/// samples stays a buffer, not an allocation of the whole machine).
pub const SAMPLE_RATE_HZ: std::ops::RangeInclusive<f64> = 1.0..=100e6;

/// Checks a sample rate from wherever it came (`name` says where: an option, a SigMF field).
pub(crate) fn check_rate_hz(name: &str, rate_hz: f64) -> Result<f64, SdrError> {
    if SAMPLE_RATE_HZ.contains(&rate_hz) {
        Ok(rate_hz)
    } else {
        Err(SdrError::out_of_range(name, "a sample rate in [1, 100e6] samples/s", rate_hz))
    }
}

/// A sample rate from the `rate_hz` option.
pub(crate) fn rate_hz(address: &mut Address, default_hz: f64) -> Result<f64, SdrError> {
    match address.take_f64("rate_hz")? {
        None => Ok(default_hz),
        Some(rate) => check_rate_hz(&format!("{} option rate_hz", address.scheme), rate),
    }
}

/// Removes an option and parses it as a number within `range` (`expected` says so in the error).
pub(crate) fn take_in(
    address: &mut Address,
    key: &str,
    range: std::ops::RangeInclusive<f64>,
    expected: &str,
) -> Result<Option<f64>, SdrError> {
    match address.take_f64(key)? {
        Some(v) if !range.contains(&v) => {
            Err(SdrError::out_of_range(&format!("{} option {key}", address.scheme), expected, v))
        }
        other => Ok(other),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn splits_scheme_body_and_options() {
        let mut a = Address::parse("sim:front?bearing_deg=30&snr_db=10").unwrap();
        assert_eq!((a.scheme.as_str(), a.body.as_str()), ("sim", "front"));
        assert_eq!(a.take_f64("snr_db").unwrap(), Some(10.0));
        assert!(a.finish().is_err(), "bearing_deg not consumed yet");
        assert_eq!(a.take_f64("bearing_deg").unwrap(), Some(30.0));
        a.finish().unwrap();
        let tcp = Address::parse("rtltcp:127.0.0.1:1234").unwrap();
        assert_eq!(tcp.body, "127.0.0.1:1234");
    }

    #[test]
    fn rejects_bad_addresses_with_the_reason() {
        let msg = |a: &str| match open(a) {
            Err(e) => e.to_string(),
            Ok(_) => panic!("{a} opened"),
        };
        assert!(msg("capture.cu8").contains("SCHEME"));
        assert!(msg("usb:0").contains("unknown scheme"));
        assert!(msg("sim:front?snr=10").contains("unknown option \"snr\""));
        assert!(msg("sim:front?snr_db=ten").contains("finite number"));
        assert!(msg("sim:front?snr_db=1&snr_db=2").contains("twice"));
        assert!(msg("sim:front?freq_mhz=-5").contains("MHz"));
    }

    /// An option value as a user might type it, or mistype it.
    fn value() -> impl Strategy<Value = String> {
        prop_oneof![
            (-1000.0f64..1000.0).prop_map(|v| v.to_string()),
            any::<f64>().prop_map(|v| format!("{v:e}")),
            any::<i64>().prop_map(|v| v.to_string()),
            prop::sample::select(vec!["nan", "inf", "-inf", "1e309", "0", "-0", "1", "true", "", "x"])
                .prop_map(str::to_string),
        ]
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 512, ..ProptestConfig::default() })]

        #[test]
        fn any_string_parses_or_errors_without_panicking(s in ".{0,60}") {
            if let Ok(mut a) = Address::parse(&s) {
                let _ = a.take_f64("x");
                let _ = a.finish();
            }
        }

        /// Any `sim:` options with any values: an error, or a source whose samples are finite (and
        /// `check_pair` never panics on them either).
        #[test]
        fn any_sim_options_open_to_finite_samples_or_an_error(
            channel in prop::sample::select(vec!["front", "rear"]),
            options in proptest::collection::vec((prop::sample::select(vec![
                "rate_hz", "tx_mhz", "freq_mhz", "heading_deg", "north_m", "east_m", "rotate_dps",
                "bearing_deg", "distance_m", "tx_north_m", "tx_east_m", "snr_db", "pulse_ms", "burst_ms",
                "period_s", "phase_s", "burst_depth_db", "tx", "gain_db", "dc_db", "seed", "duration_s",
                "realtime",
            ]), value()), 0..6),
        ) {
            let query: Vec<String> = options.iter().map(|(k, v)| format!("{k}={v}")).collect();
            let address = format!("sim:{channel}?{}", query.join("&"));
            let _ = crate::sim::check_pair(&address, &address.replacen(channel, "rear", 1));
            if let Ok(mut source) = open(&address) {
                if source.is_live() {
                    return Ok(()); // paced: reading would wait for the clock
                }
                let mut buf = vec![num_complex::Complex32::default(); 2048];
                let n = source.read(&mut buf, std::time::Duration::ZERO).unwrap();
                prop_assert!(buf[..n].iter().all(|s| s.re.is_finite() && s.im.is_finite()), "{}", address);
            }
        }
    }
}
