//! IQ sources for foxhunt, opened from address strings, and the front/rear `Observer`.
//!
//! | address | source |
//! |---|---|
//! | `file:PATH[?format=cu8\|cs8\|cs16\|cf32&rate_hz=..&freq_mhz=..]` | raw IQ or SigMF recording |
//! | `rtltcp:HOST:PORT[?freq_mhz=..&rate_hz=..&gain_db=..&ppm=..&bias_tee=1]` | rtl_tcp client |
//! | `rtlsdr:serial=XXXX` / `rtlsdr:index=N` (same options) | RTL-SDR dongle (pure-Rust driver) |
//! | `sim:front\|rear[?bearing_deg=..&snr_db=..&pulse_ms=..]` | synthetic antenna + transmitter |
//!
//! `file:` and `sim:` take `realtime=1`: [`Paced`] then releases their samples at the sample rate.
//!
//! See `docs/radio.md` for every option.

pub mod address;
pub mod capture;
pub mod file;
pub mod format;
pub mod observer;
pub mod paced;
pub mod rtlsdr;
pub mod rtltcp;
pub mod sim;
pub mod source;

pub use address::open;
pub use capture::{CaptureConfig, CaptureEvent, DualCapture};
/// The sample type of every source, re-exported so users need not depend on num-complex themselves.
pub use num_complex::Complex32;
pub use observer::{NoObservation, Observer, ObserverConfig, OutOfBand, RadioRecord};
pub use paced::Paced;
pub use source::{IqSource, SdrError};
