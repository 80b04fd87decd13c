//! RTL-SDR dongles through the pure-Rust `rtl-sdr-rs` driver (USB via nusb: no libusb, no system
//! library). Fixed manual gain, tuner AGC and RTL AGC off, ppm correction, bias-tee.

use std::sync::mpsc::{Receiver, RecvTimeoutError, sync_channel};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use num_complex::Complex32;
use rtl_sdr_rs::{DeviceId, RtlSdr, TunerGain};

use crate::address::Address;
use crate::format::SampleFormat;
use crate::rtltcp::TunerSettings;
use crate::source::{IqSource, SdrError};

/// Bytes per USB read: 16 KiB of u8 pairs, 3.4 ms at 2.4 MS/s.
const READ_BYTES: usize = 16 * 1024;

/// Which dongle to open.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Selector {
    Serial(String),
    Index(usize),
}

impl std::fmt::Display for Selector {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Serial(s) => write!(f, "serial={s}"),
            Self::Index(i) => write!(f, "index={i}"),
        }
    }
}

pub struct RtlSdrSource {
    selector: Selector,
    device: Arc<Mutex<RtlSdr>>,
    settings: TunerSettings,
    /// Raw u8 blocks from the reader thread (USB reads block without a timeout, so they run apart).
    blocks: Receiver<Result<Vec<u8>, String>>,
    pending: Vec<u8>,
}

impl RtlSdrSource {
    pub(crate) fn open_address(mut address: Address) -> Result<Self, SdrError> {
        let selector = parse_selector(&address)?;
        let settings = TunerSettings::from_address(&mut address)?;
        address.finish()?;
        Self::open(selector, settings)
    }

    pub fn open(selector: Selector, settings: TunerSettings) -> Result<Self, SdrError> {
        let device_error = |reason: String| SdrError::Device { device: selector.to_string(), reason };
        let found = RtlSdr::list_devices().map_err(|e| SdrError::NoDevice {
            wanted: selector.to_string(),
            found: format!("nothing (cannot list USB devices: {e})"),
        })?;
        let matches = found.iter().any(|d| match &selector {
            Selector::Serial(s) => &d.serial == s,
            Selector::Index(i) => d.index == *i,
        });
        if !matches {
            let found = if found.is_empty() {
                "no RTL-SDR on USB".to_string()
            } else {
                found
                    .iter()
                    .map(|d| {
                        format!("index={} serial={} ({} {})", d.index, d.serial, d.manufacturer, d.product)
                    })
                    .collect::<Vec<_>>()
                    .join("; ")
            };
            return Err(SdrError::NoDevice { wanted: selector.to_string(), found });
        }
        let mut sdr = match &selector {
            Selector::Serial(s) => RtlSdr::open(DeviceId::Serial(s)),
            Selector::Index(i) => RtlSdr::open(DeviceId::Index(*i)),
        }
        .map_err(|e| device_error(format!("cannot open: {e}")))?;
        let setting =
            |what: &str, e: rtl_sdr_rs::error::RtlsdrError| device_error(format!("setting {what}: {e}"));
        sdr.set_sample_rate(settings.sample_rate_hz.round() as u32)
            .map_err(|e| setting("the sample rate", e))?;
        sdr.set_center_freq(settings.center_freq_hz.round() as u32)
            .map_err(|e| setting("the frequency", e))?;
        let gain = match settings.gain_db {
            // The driver takes tenths of a dB and picks the nearest step.
            Some(gain_db) => TunerGain::Manual((gain_db * 10.0).round() as i32),
            None => TunerGain::Auto,
        };
        sdr.set_tuner_gain(gain).map_err(|e| setting("the gain", e))?;
        if settings.ppm != 0 {
            sdr.set_freq_correction(settings.ppm).map_err(|e| setting("the ppm correction", e))?;
        }
        sdr.set_bias_tee(settings.bias_tee).map_err(|e| setting("the bias-tee", e))?;
        sdr.reset_buffer().map_err(|e| setting("up streaming", e))?;
        let device = Arc::new(Mutex::new(sdr));
        let (tx, blocks) = sync_channel(64);
        let reader = device.clone();
        std::thread::Builder::new()
            .name(format!("rtlsdr-{selector}"))
            .spawn(move || {
                loop {
                    let mut block = vec![0u8; READ_BYTES];
                    let result = match reader.lock() {
                        Ok(sdr) => sdr.read_sync(&mut block).map(|n| {
                            block.truncate(n);
                            block
                        }),
                        Err(_) => return,
                    };
                    let failed = result.is_err();
                    if tx.send(result.map_err(|e| e.to_string())).is_err() || failed {
                        return;
                    }
                }
            })
            .map_err(|source| SdrError::Io { context: "starting the USB reader".into(), source })?;
        Ok(Self { selector, device, settings, blocks, pending: Vec::new() })
    }
}

fn parse_selector(address: &Address) -> Result<Selector, SdrError> {
    let bad = || SdrError::BadAddress {
        address: address.original.clone(),
        reason: "expected rtlsdr:serial=XXXX or rtlsdr:index=N".into(),
    };
    match address.body.split_once('=') {
        Some(("serial", s)) if !s.is_empty() => Ok(Selector::Serial(s.to_string())),
        Some(("index", i)) => i.parse().map(Selector::Index).map_err(|_| bad()),
        _ => Err(bad()),
    }
}

impl IqSource for RtlSdrSource {
    fn read(&mut self, buf: &mut [Complex32], timeout: Duration) -> Result<usize, SdrError> {
        if self.pending.len() < 2 {
            match self.blocks.recv_timeout(timeout) {
                Ok(Ok(block)) => self.pending.extend_from_slice(&block),
                Ok(Err(reason)) => {
                    return Err(SdrError::Device { device: self.selector.to_string(), reason });
                }
                Err(RecvTimeoutError::Timeout) => return Err(SdrError::Timeout),
                Err(RecvTimeoutError::Disconnected) => {
                    return Err(SdrError::Device {
                        device: self.selector.to_string(),
                        reason: "reader stopped".into(),
                    });
                }
            }
        }
        let n = SampleFormat::Cu8.decode(&self.pending, buf);
        self.pending.drain(..n * 2);
        Ok(n)
    }
    fn sample_rate_hz(&self) -> f64 {
        self.settings.sample_rate_hz
    }
    fn center_freq_hz(&self) -> f64 {
        self.settings.center_freq_hz
    }
    fn set_center_freq_hz(&mut self, freq_hz: f64) -> Result<(), SdrError> {
        if !(24e6..=1766e6).contains(&freq_hz) {
            return Err(SdrError::out_of_range("frequency", "24 ..= 1766 MHz (R820T)", freq_hz));
        }
        let mut sdr = self.device.lock().map_err(|_| SdrError::Device {
            device: self.selector.to_string(),
            reason: "reader panicked".into(),
        })?;
        sdr.set_center_freq(freq_hz.round() as u32).map_err(|e| SdrError::Device {
            device: self.selector.to_string(),
            reason: format!("retuning: {e}"),
        })?;
        self.settings.center_freq_hz = freq_hz;
        self.pending.clear();
        Ok(())
    }
    fn is_live(&self) -> bool {
        true
    }
    fn describe(&self) -> String {
        format!("rtlsdr:{}", self.selector)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn selectors_parse() {
        let sel = |a: &str| parse_selector(&Address::parse(a).unwrap());
        assert_eq!(sel("rtlsdr:serial=FRONT").unwrap(), Selector::Serial("FRONT".into()));
        assert_eq!(sel("rtlsdr:index=1").unwrap(), Selector::Index(1));
        assert!(sel("rtlsdr:index=x").is_err());
        assert!(sel("rtlsdr:FRONT").is_err());
    }

    #[test]
    fn opening_a_missing_dongle_says_what_was_found() {
        // This machine (and CI) has no dongle with this serial; the error must list what is there.
        match crate::open("rtlsdr:serial=NO-SUCH-DONGLE-7f3a") {
            Err(SdrError::NoDevice { wanted, found }) => {
                assert_eq!(wanted, "serial=NO-SUCH-DONGLE-7f3a");
                assert!(!found.is_empty());
            }
            Err(other) => panic!("unexpected error {other}"),
            Ok(_) => panic!("opened a dongle that does not exist"),
        }
    }
}
