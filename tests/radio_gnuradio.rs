//! `rtltcp-serve` against a real rtl_tcp client: GNU Radio's osmosdr `rtl_tcp=` source (Debian
//! `gr-osmosdr`, installed by scripts/test.sh) reads a recording through a short flowgraph, and the
//! samples it gets are the recording's, byte for byte.

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};

const PYTHON: &str = "/usr/bin/python3";

fn gnuradio_available() -> bool {
    Command::new(PYTHON)
        .args(["-c", "import osmosdr; from gnuradio import gr, blocks"])
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

/// A byte sequence without short repeats (an 8-bit LFSR would repeat every 255 bytes).
fn pattern(n: usize) -> Vec<u8> {
    let mut x: u32 = 0x1234_5678;
    (0..n)
        .map(|_| {
            x ^= x << 13;
            x ^= x >> 17;
            x ^= x << 5;
            (x >> 24) as u8
        })
        .collect()
}

#[test]
fn gnuradio_osmosdr_reads_the_recording_we_serve() {
    if !gnuradio_available() {
        let message =
            "GNU Radio with gr-osmosdr not found for /usr/bin/python3 (apt-get install gr-osmosdr gnuradio)";
        if std::env::var("CI").is_ok_and(|v| v == "true") {
            panic!("{message}");
        }
        eprintln!("warning: skipping: {message}");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let recording = dir.path().join("pattern.cu8");
    let bytes = pattern(2 * 250_000);
    std::fs::write(&recording, &bytes).unwrap();
    let mut server = Command::new(env!("CARGO_BIN_EXE_foxhunt"))
        .args(["rtltcp-serve", "--once", "--listen", "127.0.0.1:0", "--source"])
        .arg(format!("file:{}?rate_hz=250e3", recording.display()))
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(server.stdout.as_mut().unwrap()).read_line(&mut line).unwrap();
    let port = line.trim().rsplit(':').next().unwrap().to_string();

    let out = dir.path().join("received.cf32");
    let count = 100_000;
    let client = Command::new(PYTHON)
        .arg(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/radio_gnuradio_client.py"))
        .args([&port, &count.to_string(), out.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(client.status.success(), "flowgraph failed: {}", String::from_utf8_lossy(&client.stderr));
    let _ = server.wait();

    let floats: Vec<f32> = std::fs::read(&out)
        .unwrap()
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect();
    assert_eq!(floats.len(), 2 * count);
    // osmosdr maps a byte b to (b - 127.4) / 128; invert that and find the stream in the recording.
    let received: Vec<u8> =
        floats.iter().map(|x| (x * 128.0 + 127.4).round().clamp(0.0, 255.0) as u8).collect();
    let probe = &received[..64];
    let start =
        bytes.windows(64).position(|w| w == probe).expect("received samples are not from the recording");
    assert_eq!(start % 2, 0, "I and Q swapped or misaligned");
    assert_eq!(&received[..], &bytes[start..start + received.len()], "samples differ from the recording");
}
