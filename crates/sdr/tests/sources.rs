//! Files, rtl_tcp client against our server (port 0), and the dual capture's stall detection.

use std::io::Write;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use foxhunt_core::antenna::Antenna;
use foxhunt_sdr::format::{SampleFormat, encode_cu8};
use foxhunt_sdr::rtltcp::{Command, RtlTcpServer, RtlTcpSource, ServeEnd, TunerSettings};
use foxhunt_sdr::{CaptureConfig, CaptureEvent, DualCapture, IqSource, SdrError, open};
use num_complex::Complex32;

fn read_all(source: &mut dyn IqSource) -> Vec<Complex32> {
    let mut out = Vec::new();
    let mut buf = vec![Complex32::default(); 1000];
    loop {
        match source.read(&mut buf, Duration::from_secs(5)) {
            Ok(0) => return out,
            Ok(n) => out.extend_from_slice(&buf[..n]),
            Err(e) => panic!("read failed: {e}"),
        }
    }
}

#[test]
fn raw_files_decode_and_truncated_files_name_the_offset() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("capture.cs16");
    let samples: Vec<i16> = (0..200).map(|i| (i * 100) as i16).collect();
    let bytes: Vec<u8> = samples.iter().flat_map(|s| s.to_le_bytes()).collect();
    std::fs::write(&path, &bytes).unwrap();
    let mut source = open(&format!("file:{}?rate_hz=1e6&freq_mhz=433", path.display())).unwrap();
    assert_eq!((source.sample_rate_hz(), source.center_freq_hz()), (1e6, 433e6));
    let got = read_all(&mut source);
    assert_eq!(got.len(), 100);
    assert_eq!(got[3], Complex32::new(600.0 / 32768.0, 700.0 / 32768.0));

    // Three stray bytes after 100 whole cs16 samples: the error names the file and byte 400.
    let mut file = std::fs::OpenOptions::new().append(true).open(&path).unwrap();
    file.write_all(&[1, 2, 3]).unwrap();
    let err = open(&format!("file:{}", path.display())).err().expect("truncated file opened");
    let message = err.to_string();
    assert!(message.contains("capture.cs16") && message.contains("byte offset 400"), "{message}");
    assert!(matches!(err, SdrError::BadFile { offset: 400, .. }));

    let unknown = dir.path().join("capture.bin");
    std::fs::write(&unknown, [0u8; 8]).unwrap();
    assert!(open(&format!("file:{}", unknown.display())).err().unwrap().to_string().contains("extension"));
    let forced = open(&format!("file:{}?format=cf32", unknown.display())).unwrap();
    assert_eq!(forced.sample_rate_hz(), 2.4e6);
    assert!(open("file:/nonexistent/x.cu8").err().unwrap().to_string().contains("/nonexistent/x.cu8"));
}

#[test]
fn sigmf_takes_rate_frequency_and_type_from_the_meta_file() {
    let dir = tempfile::tempdir().unwrap();
    let base = dir.path().join("hunt");
    let data: Vec<u8> = [0.5f32, -0.25, 0.125, 1.0].iter().flat_map(|v| v.to_le_bytes()).collect();
    foxhunt_sdr::file::write_sigmf(&base, SampleFormat::Cf32, 1.2e6, 217.335e6, &data).unwrap();
    let mut source = open(&format!("file:{}", base.with_extension("sigmf-meta").display())).unwrap();
    assert_eq!((source.sample_rate_hz(), source.center_freq_hz()), (1.2e6, 217.335e6));
    assert_eq!(read_all(&mut source), vec![Complex32::new(0.5, -0.25), Complex32::new(0.125, 1.0)]);
    assert!(source.set_center_freq_hz(1e8).is_err(), "a recording cannot retune");

    // Meta data that does not fit the data file.
    std::fs::write(base.with_extension("sigmf-data"), &data[..12]).unwrap();
    let message =
        open(&format!("file:{}", base.with_extension("sigmf-data").display())).err().unwrap().to_string();
    assert!(message.contains("hunt.sigmf-data") && message.contains("byte offset 8"), "{message}");
    std::fs::write(base.with_extension("sigmf-meta"), r#"{"global":{"core:datatype":"cf32_le"}}"#).unwrap();
    let message =
        open(&format!("file:{}", base.with_extension("sigmf-meta").display())).err().unwrap().to_string();
    assert!(message.contains("hunt.sigmf-meta") && message.contains("core:sample_rate"), "{message}");
    let overridden = format!("file:{}?rate_hz=1", base.with_extension("sigmf-meta").display());
    assert!(open(&overridden).err().unwrap().to_string().contains("SigMF meta"));
}

/// A source that records the retuning it is asked for, for checking the server applies commands.
struct Recorder {
    inner: Box<dyn IqSource>,
    tuned: Arc<Mutex<Vec<f64>>>,
}

impl IqSource for Recorder {
    fn read(&mut self, buf: &mut [Complex32], timeout: Duration) -> Result<usize, SdrError> {
        self.inner.read(buf, timeout)
    }
    fn sample_rate_hz(&self) -> f64 {
        self.inner.sample_rate_hz()
    }
    fn center_freq_hz(&self) -> f64 {
        self.inner.center_freq_hz()
    }
    fn set_center_freq_hz(&mut self, freq_hz: f64) -> Result<(), SdrError> {
        self.tuned.lock().unwrap().push(freq_hz);
        self.inner.set_center_freq_hz(freq_hz)
    }
    fn is_live(&self) -> bool {
        false
    }
    fn describe(&self) -> String {
        "recorder".into()
    }
}

#[test]
fn rtltcp_client_reads_exactly_what_the_server_serves() {
    let address = "sim:front?rate_hz=250e3&snr_db=30&duration_s=0.2&seed=9";
    let expected = read_all(&mut open(address).unwrap());
    let tuned = Arc::new(Mutex::new(Vec::new()));
    let recorder = Recorder { inner: open(address).unwrap(), tuned: tuned.clone() };
    let mut server = RtlTcpServer::bind("127.0.0.1:0", Box::new(recorder)).unwrap().without_throttle();
    let port = server.local_addr().unwrap().port();
    let serving = std::thread::spawn(move || server.serve_one());

    let settings = TunerSettings {
        center_freq_hz: 432.7625e6,
        sample_rate_hz: 250e3,
        gain_db: Some(20.0),
        ppm: 0,
        bias_tee: false,
    };
    let mut client = RtlTcpSource::connect(&format!("127.0.0.1:{port}"), settings).unwrap();
    assert_eq!(client.greeting().tuner_type, foxhunt_sdr::rtltcp::TUNER_R820T);
    let got = read_all(&mut client);
    drop(client);
    assert_eq!(serving.join().unwrap().unwrap(), ServeEnd::SourceEnded);

    // The stream is the sim's samples quantised to u8, byte for byte.
    let (mut want_bytes, mut got_bytes) = (Vec::new(), Vec::new());
    encode_cu8(&expected, &mut want_bytes);
    encode_cu8(&got, &mut got_bytes);
    assert_eq!(got.len(), expected.len());
    assert!(want_bytes == got_bytes, "rtl_tcp stream differs from the source");
    assert!(tuned.lock().unwrap().contains(&432.7625e6), "server applied the client's SetFrequency");
}

#[test]
fn rtltcp_client_rejects_a_peer_that_is_not_rtl_tcp() {
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = listener.local_addr().unwrap().port();
    let peer = std::thread::spawn(move || {
        let (mut stream, _) = listener.accept().unwrap();
        stream.write_all(b"SSH-2.0-OpenSSH\r\n").unwrap();
    });
    let err = open(&format!("rtltcp:127.0.0.1:{port}")).err().expect("connected to a non-rtl_tcp peer");
    assert!(err.to_string().contains("RTL0"), "{err}");
    peer.join().unwrap();
    // A peer that is gone.
    let closed = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    assert!(open(&format!("rtltcp:127.0.0.1:{closed}")).is_err());
    assert!(Command::SetFrequency(1).encode()[0] == 1);
}

/// Delivers `good` samples, then nothing (reads time out), like an unplugged dongle.
struct Stalls {
    inner: Box<dyn IqSource>,
    left: usize,
}

impl IqSource for Stalls {
    fn read(&mut self, buf: &mut [Complex32], timeout: Duration) -> Result<usize, SdrError> {
        if self.left == 0 {
            // Blocking for the timeout is what a silent device does; the capture must not depend on it.
            std::thread::sleep(timeout);
            return Err(SdrError::Timeout);
        }
        let n = buf.len().min(self.left);
        let got = self.inner.read(&mut buf[..n], timeout)?;
        self.left -= got;
        Ok(got)
    }
    fn sample_rate_hz(&self) -> f64 {
        self.inner.sample_rate_hz()
    }
    fn center_freq_hz(&self) -> f64 {
        self.inner.center_freq_hz()
    }
    fn is_live(&self) -> bool {
        true
    }
    fn describe(&self) -> String {
        "stalls".into()
    }
}

#[test]
fn dual_capture_aligns_windows_and_reports_a_stalled_channel() {
    let front = open("sim:front?rate_hz=100e3").unwrap();
    let rear = Box::new(Stalls { inner: open("sim:rear?rate_hz=100e3").unwrap(), left: 250_000 });
    let config = CaptureConfig { window_s: 1.0, stall_timeout: Duration::from_millis(300), chunk: 4096 };
    let mut capture = DualCapture::start(front, rear, config).unwrap();
    for k in 0..2 {
        match capture.next() {
            Some(CaptureEvent::Window { t_s, front, rear }) => {
                assert_eq!(t_s, k as f64);
                assert_eq!((front.len(), rear.len()), (100_000, 100_000));
            }
            other => panic!("window {k}: {other:?}"),
        }
    }
    match capture.next() {
        Some(CaptureEvent::Stalled { channel, silent_s, t_s }) => {
            assert_eq!(channel, Antenna::Rear);
            assert!(silent_s >= 0.3, "{silent_s}");
            assert_eq!(t_s, 2.0);
        }
        other => panic!("expected a stall, got {other:?}"),
    }
}

#[test]
fn dual_capture_ends_with_the_channel_that_ended() {
    let front = open("sim:front?rate_hz=50e3&duration_s=10").unwrap();
    let rear = open("sim:rear?rate_hz=50e3&duration_s=1.5").unwrap();
    let config = CaptureConfig { window_s: 0.5, ..CaptureConfig::default() };
    let events: Vec<CaptureEvent> = DualCapture::start(front, rear, config).unwrap().collect();
    let windows = events.iter().filter(|e| matches!(e, CaptureEvent::Window { .. })).count();
    assert_eq!(windows, 3);
    assert!(matches!(events.last(), Some(CaptureEvent::Ended { channel: Antenna::Rear, error: None, .. })));
    let mismatched =
        DualCapture::start(open("sim:front").unwrap(), open("sim:rear?rate_hz=1e6").unwrap(), config);
    assert!(mismatched.is_err());
}

mod fuzz {
    use super::*;
    use proptest::prelude::*;

    /// Samples as a file of `format` holds them (the inverse of `SampleFormat::decode`, clipped).
    fn encode(format: SampleFormat, samples: &[Complex32]) -> Vec<u8> {
        let parts = samples.iter().flat_map(|s| [s.re, s.im]);
        match format {
            SampleFormat::Cu8 => {
                let mut out = Vec::new();
                encode_cu8(samples, &mut out);
                out
            }
            SampleFormat::Cs8 => parts.map(|x| (x * 128.0).clamp(-128.0, 127.0) as i8 as u8).collect(),
            SampleFormat::Cs16 => {
                parts.flat_map(|x| ((x * 32768.0).clamp(-32768.0, 32767.0) as i16).to_le_bytes()).collect()
            }
            SampleFormat::Cf32 => parts.flat_map(f32::to_le_bytes).collect(),
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

        /// A peer sending a valid greeting, then arbitrary bytes in arbitrary pieces: the client decodes
        /// exactly the whole u8 pairs, whatever the split, and never panics.
        #[test]
        fn rtltcp_stream_decodes_the_same_however_it_is_split(
            bytes in proptest::collection::vec(any::<u8>(), 0..3000),
            cuts in proptest::collection::vec(1usize..700, 1..12),
        ) {
            let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
            let port = listener.local_addr().unwrap().port();
            let payload = bytes.clone();
            let peer = std::thread::spawn(move || {
                let (mut stream, _) = listener.accept().unwrap();
                stream.set_nodelay(true).unwrap();
                stream.write_all(b"RTL0\0\0\0\x05\0\0\0\x1d").unwrap();
                let mut rest = &payload[..];
                for cut in cuts.iter().cycle() {
                    if rest.is_empty() {
                        break;
                    }
                    let (piece, tail) = rest.split_at((*cut).min(rest.len()));
                    stream.write_all(piece).unwrap();
                    rest = tail;
                }
                // Half-close and drain the client's commands until it hangs up: closing with unread
                // commands would reset the connection (as a real rtl_tcp never does mid-stream).
                stream.shutdown(std::net::Shutdown::Write).unwrap();
                let _ = std::io::copy(&mut stream, &mut std::io::sink());
            });
            let mut client = open(&format!("rtltcp:127.0.0.1:{port}")).unwrap();
            let got = read_all(&mut client);
            drop(client);
            peer.join().unwrap();
            let mut want = vec![Complex32::default(); bytes.len() / 2];
            SampleFormat::Cu8.decode(&bytes, &mut want);
            prop_assert_eq!(got, want);
        }

        /// A peer sending anything at all (half the time after a valid greeting), in one piece, then
        /// hanging up: the client either refuses it naming the greeting, or reads exactly the whole u8
        /// pairs after the 12 greeting bytes; never a panic.
        #[test]
        fn any_peer_bytes_are_refused_or_read_as_samples(
            bytes in proptest::collection::vec(any::<u8>(), 0..600),
            greet in any::<bool>(),
        ) {
            let mut sent = if greet { b"RTL0\0\0\0\x05\0\0\0\x1d".to_vec() } else { Vec::new() };
            sent.extend_from_slice(&bytes);
            let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
            let port = listener.local_addr().unwrap().port();
            let payload = sent.clone();
            let peer = std::thread::spawn(move || {
                let (mut stream, _) = listener.accept().unwrap();
                let _ = stream.write_all(&payload);
                let _ = stream.shutdown(std::net::Shutdown::Write);
                let _ = std::io::copy(&mut stream, &mut std::io::sink());
            });
            match open(&format!("rtltcp:127.0.0.1:{port}")) {
                Ok(mut client) => {
                    prop_assert!(sent.len() >= 12 && sent[..4] == *b"RTL0");
                    let got = read_all(&mut client);
                    drop(client);
                    prop_assert_eq!(got.len(), (sent.len() - 12) / 2);
                }
                Err(e) => {
                    prop_assert!(sent.len() < 12 || sent[..4] != *b"RTL0", "{}", e);
                    prop_assert!(e.to_string().contains("RTL0"), "{}", e);
                }
            }
            peer.join().unwrap();
        }

        /// Any bytes under any raw format's name: either an error naming the byte offset where the last
        /// partial sample starts, or exactly the whole samples.
        #[test]
        fn raw_files_of_any_length_open_or_name_the_offset(
            bytes in proptest::collection::vec(any::<u8>(), 0..200),
            ext in prop::sample::select(vec!["cu8", "cs8", "cs16", "cf32"]),
        ) {
            let dir = tempfile::tempdir().unwrap();
            let path = dir.path().join(format!("x.{ext}"));
            std::fs::write(&path, &bytes).unwrap();
            let size = SampleFormat::from_name(ext).unwrap().sample_bytes();
            match open(&format!("file:{}", path.display())) {
                Ok(mut source) => {
                    prop_assert_eq!(bytes.len() % size, 0);
                    prop_assert_eq!(read_all(&mut source).len(), bytes.len() / size);
                }
                Err(SdrError::BadFile { offset, .. }) => {
                    prop_assert_eq!(offset as usize, bytes.len() / size * size);
                }
                Err(other) => prop_assert!(false, "unexpected error {other}"),
            }
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

        /// Any bytes in any raw format, observed as a front/rear pair: never a panic or an error, and
        /// every record either has a reason (and no z) or finite strengths, difference and SNR. Half the
        /// cases are random bytes; half are plausible samples (within full scale) in that format.
        #[test]
        fn any_bytes_in_any_format_give_finite_strengths_or_a_reason(
            format in prop::sample::select(vec![
                SampleFormat::Cu8, SampleFormat::Cs8, SampleFormat::Cs16, SampleFormat::Cf32,
            ]),
            random in proptest::collection::vec(any::<u8>(), 1024..4096),
            plausible in any::<bool>(),
            seed in any::<u64>(),
        ) {
            use rand::{Rng, SeedableRng, rngs::SmallRng};
            let bytes: Vec<u8> = if plausible {
                // Noise plus a tone, encoded in the format (cf32 as little-endian floats).
                let mut rng = SmallRng::seed_from_u64(seed);
                let samples: Vec<Complex32> = (0..random.len() / format.sample_bytes())
                    .map(|i| {
                        let tone = Complex32::from_polar(0.3, 0.7 * i as f32);
                        tone + Complex32::new(rng.random::<f32>() - 0.5, rng.random::<f32>() - 0.5) * 0.1
                    })
                    .collect();
                encode(format, &samples)
            } else {
                random
            };
            let dir = tempfile::tempdir().unwrap();
            let path = dir.path().join(format!("x.{}", format.name()));
            std::fs::write(&path, &bytes[..bytes.len() / format.sample_bytes() * format.sample_bytes()]).unwrap();
            let samples = read_all(&mut open(&format!("file:{}?rate_hz=48e3", path.display())).unwrap());
            let half = samples.len() / 2;
            let welch = foxhunt_dsp::WelchConfig { fft_size: 64, ..foxhunt_dsp::WelchConfig::default() };
            let config = foxhunt_sdr::ObserverConfig {
                pair: foxhunt_dsp::PairConfig { welch, frame_s: 1e-3, ..foxhunt_dsp::PairConfig::default() },
                ..foxhunt_sdr::ObserverConfig::default()
            };
            let mut observer = foxhunt_sdr::Observer::new(config, 48e3).unwrap();
            let record = observer.observe(0.0, &samples[..half], &samples[half..2 * half]).unwrap();
            let finite = [record.front_db, record.rear_db, record.snr_db].iter().flatten().all(|v| v.is_finite())
                && record.diff_db.is_none_or(f64::is_finite);
            prop_assert!(finite, "{:?}", record);
            match &record.reason {
                Some(_) => prop_assert_eq!(record.z, None),
                None => prop_assert!(record.z.is_some() && record.diff_db.is_some() && record.snr_db.is_some()),
            }
            if plausible {
                prop_assert!(record.reason.is_none(), "a tone within full scale is observed: {:?}", record);
            }
        }
    }
}
