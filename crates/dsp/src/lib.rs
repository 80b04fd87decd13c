//! Pure DSP for foxhunt: slices in, values out. No I/O, no clock.
//!
//! - [`window`]: tapers and their noise bandwidth.
//! - [`welch`]: Welch PSD on rustfft, centred bin order (DC at `fft_size / 2`).
//! - [`strength`]: strength = largest bin in a band, median noise floor, dB.
//! - [`pulse`]: pulse detection over a robust (median/MAD) floor.
//! - [`pair`]: front/rear strength on the same frames, gated on pulses.
//! - [`survey`]: a spectrum survey's DC patch and strongest emitters.
//! - [`waterfall`]: PSD to display rows.

pub mod pair;
pub mod pulse;
pub mod strength;
pub mod survey;
pub mod waterfall;
pub mod welch;
pub mod window;

pub use pair::{ChannelStrength, OutsidePeak, PairAnalyzer, PairConfig, PairStrength, PulseGating};
pub use pulse::{PulseConfig, PulseDetection, detect_pulses};
pub use strength::{BandBins, BandSpec, DC_GUARD_BINS, Peak, largest_bin, median_in_place, power_db};
pub use survey::{Emitter, patch_dc, strongest};
pub use waterfall::waterfall_row;
pub use welch::{Welch, WelchConfig, bin_offset_hz};
pub use window::Window;

/// Errors from the DSP kernels: a bad setting or input that does not fit it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DspError {
    #[error("{name} out of range: expected {expected}, got {value}")]
    OutOfRange { name: &'static str, expected: &'static str, value: String },
    #[error("{name} has length {got}, expected {expected}")]
    LengthMismatch { name: &'static str, expected: usize, got: usize },
    #[error("too few samples: need at least {needed}, got {got}")]
    TooFewSamples { needed: usize, got: usize },
    #[error("the band selects no bins (fft_size {fft_size}, DC guard {dc_guard_bins} bins each side)")]
    EmptyBand { fft_size: usize, dc_guard_bins: usize },
}
