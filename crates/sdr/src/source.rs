//! The `IqSource` trait (seify-style: the caller owns the buffer) and the crate's error type.

use std::path::PathBuf;
use std::time::Duration;

use num_complex::Complex32;

/// A stream of complex baseband samples, scaled so full scale is magnitude 1.
pub trait IqSource: Send {
    /// Fills the front of `buf` and returns how many samples were written. Blocks at most about
    /// `timeout`; returns `Err(SdrError::Timeout)` if no sample came in that time. `Ok(0)` for a
    /// non-empty `buf` means the stream has ended (end of a recording, peer closed) and no more samples
    /// will come.
    fn read(&mut self, buf: &mut [Complex32], timeout: Duration) -> Result<usize, SdrError>;

    fn sample_rate_hz(&self) -> f64;

    fn center_freq_hz(&self) -> f64;

    /// Retunes. Recordings cannot, and say so.
    fn set_center_freq_hz(&mut self, freq_hz: f64) -> Result<(), SdrError> {
        let _ = freq_hz;
        Err(SdrError::Unsupported { source_kind: self.describe(), what: "retuning" })
    }

    /// Changes the sample rate. Recordings cannot, and say so.
    fn set_sample_rate_hz(&mut self, rate_hz: f64) -> Result<(), SdrError> {
        let _ = rate_hz;
        Err(SdrError::Unsupported { source_kind: self.describe(), what: "changing the sample rate" })
    }

    /// True for sources paced by hardware (dongles, network peers); false for recordings and the
    /// simulator, which produce samples as fast as they are read.
    fn is_live(&self) -> bool;

    /// A short human description for messages, e.g. `file:capture.cu8`.
    fn describe(&self) -> String;
}

impl<T: IqSource + ?Sized> IqSource for Box<T> {
    fn read(&mut self, buf: &mut [Complex32], timeout: Duration) -> Result<usize, SdrError> {
        (**self).read(buf, timeout)
    }
    fn sample_rate_hz(&self) -> f64 {
        (**self).sample_rate_hz()
    }
    fn center_freq_hz(&self) -> f64 {
        (**self).center_freq_hz()
    }
    fn set_center_freq_hz(&mut self, freq_hz: f64) -> Result<(), SdrError> {
        (**self).set_center_freq_hz(freq_hz)
    }
    fn set_sample_rate_hz(&mut self, rate_hz: f64) -> Result<(), SdrError> {
        (**self).set_sample_rate_hz(rate_hz)
    }
    fn is_live(&self) -> bool {
        (**self).is_live()
    }
    fn describe(&self) -> String {
        (**self).describe()
    }
}

#[derive(Debug, thiserror::Error)]
pub enum SdrError {
    #[error("bad source address {address:?}: {reason}")]
    BadAddress { address: String, reason: String },
    #[error("{name} out of range: expected {expected}, got {value}")]
    OutOfRange { name: String, expected: String, value: String },
    #[error("{}: {reason} (at byte offset {offset})", path.display())]
    BadFile { path: PathBuf, offset: u64, reason: String },
    // The I/O error is the `source`, not repeated in the message: `{:#}` (anyhow) prints the chain.
    #[error("{}", path.display())]
    FileIo { path: PathBuf, source: std::io::Error },
    #[error("rtl_tcp peer {peer}: {reason}")]
    Protocol { peer: String, reason: String },
    #[error("{context}")]
    Io { context: String, source: std::io::Error },
    #[error("no samples within the timeout")]
    Timeout,
    #[error("{source_kind}: stream ended (peer closed or device gone)")]
    StreamEnded { source_kind: String },
    #[error("{source_kind} does not support {what}")]
    Unsupported { source_kind: String, what: &'static str },
    #[error("no RTL-SDR matches {wanted}; found: {found}")]
    NoDevice { wanted: String, found: String },
    #[error("RTL-SDR {device}: {reason}")]
    Device { device: String, reason: String },
    #[error(transparent)]
    Dsp(#[from] foxhunt_dsp::DspError),
    #[error(transparent)]
    Rotation(#[from] foxhunt_core::rotation::RotationError),
}

impl SdrError {
    /// `value` as Debug prints it: `1e300` rather than 301 digits, and a raw option quoted (`"ten"`).
    pub(crate) fn out_of_range(name: &str, expected: &str, value: impl std::fmt::Debug) -> Self {
        Self::OutOfRange {
            name: name.to_string(),
            expected: expected.to_string(),
            value: format!("{value:?}"),
        }
    }
}
