//! Real-time pacing: a recording or simulation that releases its samples no faster than its sample
//! rate, so it can stand in for a live dongle (in `demo`, or behind an rtl_tcp server).

use std::time::{Duration, Instant};

use num_complex::Complex32;

use crate::source::{IqSource, SdrError};

/// The pacing clock: how many samples a stream may have released by now. Starts at the first request,
/// so a source opened long before it is read does not begin with a burst.
#[derive(Debug, Clone, Default)]
pub(crate) struct Pacer {
    start: Option<Instant>,
    released: u64,
}

impl Pacer {
    /// Waits until `want` more samples are due or `timeout` has passed, whichever comes first, and
    /// returns how many may be released now (at most `want`; 0 if none became due in time). Waiting for
    /// the whole request, as a dongle fills a USB transfer, keeps reads large.
    pub(crate) fn allowance(&mut self, want: usize, rate_hz: f64, timeout: Duration) -> usize {
        let start = *self.start.get_or_insert_with(Instant::now);
        let due_at = |count: u64| start + Duration::from_secs_f64(count as f64 / rate_hz);
        let now = Instant::now();
        let full_at = due_at(self.released + want as u64);
        if full_at > now {
            std::thread::sleep((full_at - now).min(timeout));
        }
        let due = (start.elapsed().as_secs_f64() * rate_hz) as u64;
        due.saturating_sub(self.released).min(want as u64) as usize
    }

    /// Records `count` samples as released.
    pub(crate) fn released(&mut self, count: usize) {
        self.released += count as u64;
    }

    /// Starts the clock afresh at the next request (a new client, a new sample rate).
    pub(crate) fn restart(&mut self) {
        *self = Self::default();
    }
}

/// Wraps a source so that, counted from its first read, it never releases samples faster than its
/// sample rate, and reports itself live (so [`crate::DualCapture`] watches it for stalls like a
/// dongle). A reader that falls behind catches up at full speed, as from a dongle's buffer. Opened
/// from an address with `realtime=1` (`file:` and `sim:`).
pub struct Paced<S> {
    inner: S,
    pacer: Pacer,
}

impl<S: IqSource> Paced<S> {
    pub fn new(inner: S) -> Self {
        Self { inner, pacer: Pacer::default() }
    }

    pub fn inner(&self) -> &S {
        &self.inner
    }

    pub fn into_inner(self) -> S {
        self.inner
    }
}

impl<S: IqSource> IqSource for Paced<S> {
    fn read(&mut self, buf: &mut [Complex32], timeout: Duration) -> Result<usize, SdrError> {
        if buf.is_empty() {
            return Ok(0);
        }
        let allowed = self.pacer.allowance(buf.len(), self.inner.sample_rate_hz(), timeout);
        if allowed == 0 {
            return Err(SdrError::Timeout);
        }
        let n = self.inner.read(&mut buf[..allowed], timeout)?;
        self.pacer.released(n);
        Ok(n)
    }
    fn sample_rate_hz(&self) -> f64 {
        self.inner.sample_rate_hz()
    }
    fn center_freq_hz(&self) -> f64 {
        self.inner.center_freq_hz()
    }
    fn set_center_freq_hz(&mut self, freq_hz: f64) -> Result<(), SdrError> {
        self.inner.set_center_freq_hz(freq_hz)
    }
    fn set_sample_rate_hz(&mut self, rate_hz: f64) -> Result<(), SdrError> {
        self.inner.set_sample_rate_hz(rate_hz)?;
        self.pacer.restart();
        Ok(())
    }
    fn is_live(&self) -> bool {
        true
    }
    fn describe(&self) -> String {
        format!("{} (paced to real time)", self.inner.describe())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::address::Address;
    use crate::sim::SimSource;

    const RATE_HZ: f64 = 100e3;

    fn sim(duration_s: f64) -> SimSource {
        let address = format!("sim:front?rate_hz={RATE_HZ}&duration_s={duration_s}");
        SimSource::open_address(Address::parse(&address).unwrap()).unwrap()
    }

    #[test]
    fn never_releases_samples_ahead_of_the_clock() {
        // 0.3 s of samples: reading them all takes at least 0.3 s of wall time, and after every read
        // no more samples have come out than the sample rate allows since the first read began.
        let mut source = Paced::new(sim(0.3));
        assert!(!source.inner().is_live() && source.is_live());
        let mut buf = vec![Complex32::default(); 4096];
        let (mut total, mut reads, mut timeouts) = (0usize, 0usize, 0usize);
        let began = Instant::now();
        loop {
            match source.read(&mut buf, Duration::from_millis(20)) {
                Ok(0) => break,
                Ok(n) => {
                    total += n;
                    reads += 1;
                }
                Err(SdrError::Timeout) => timeouts += 1,
                Err(e) => panic!("{e}"),
            }
            let allowed = began.elapsed().as_secs_f64() * RATE_HZ;
            assert!(total as f64 <= allowed + 1.0, "{total} samples out after {allowed} were due");
        }
        let wall_s = began.elapsed().as_secs_f64();
        assert_eq!(total, 30_000, "the whole stream comes through");
        assert!(reads >= 30_000 / 4096, "{reads} reads");
        assert!(wall_s >= 0.3 * 0.99, "0.3 s of samples in {wall_s:.3} s of wall time");
        eprintln!("paced 0.3 s of samples: {wall_s:.3} s wall, {reads} reads, {timeouts} timeouts");
    }

    #[test]
    fn a_short_timeout_returns_what_is_due_or_times_out() {
        // A buffer of 10 s of samples and a 10 ms timeout: the read returns after about 10 ms with
        // about 10 ms of samples, not the whole buffer.
        let mut source = Paced::new(sim(20.0));
        let mut buf = vec![Complex32::default(); (10.0 * RATE_HZ) as usize];
        let began = Instant::now();
        let n = match source.read(&mut buf, Duration::from_millis(10)) {
            Ok(n) => n,
            Err(SdrError::Timeout) => 0,
            Err(e) => panic!("{e}"),
        };
        let allowed = began.elapsed().as_secs_f64() * RATE_HZ;
        assert!(n as f64 <= allowed + 1.0 && n < buf.len() / 10, "{n} samples after {allowed} were due");
    }

    #[test]
    fn realtime_addresses_are_paced_and_live() {
        for address in ["sim:rear?realtime=1", "sim:rear?realtime=0", "sim:rear"] {
            let source = crate::open(address).unwrap();
            assert_eq!(source.is_live(), address.ends_with("=1"), "{address}");
        }
        assert!(crate::open("sim:rear?realtime=maybe").is_err());
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("x.cu8");
        std::fs::write(&path, [127u8; 64]).unwrap();
        let file = crate::open(&format!("file:{}?realtime=1", path.display())).unwrap();
        assert!(file.is_live(), "{}", file.describe());
    }
}
