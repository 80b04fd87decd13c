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

/// A sample rate from an option; positive and at most 100 MS/s.
pub(crate) fn rate_hz(address: &mut Address, default_hz: f64) -> Result<f64, SdrError> {
    match address.take_f64("rate_hz")? {
        None => Ok(default_hz),
        Some(rate) if rate > 0.0 && rate <= 100e6 => Ok(rate),
        Some(rate) => Err(SdrError::out_of_range(
            &format!("{} option rate_hz", address.scheme),
            "a sample rate in (0, 100e6] samples/s",
            rate,
        )),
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

    proptest! {
        #[test]
        fn any_string_parses_or_errors_without_panicking(s in ".{0,60}") {
            if let Ok(mut a) = Address::parse(&s) {
                let _ = a.take_f64("x");
                let _ = a.finish();
            }
        }
    }
}
