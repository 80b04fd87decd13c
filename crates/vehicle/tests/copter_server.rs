//! The simulated copter on real sockets (127.0.0.1, OS-chosen ports), seen by a minimal ground
//! station written on rust-mavlink's frame reader and writer: udpin, udpout and tcpin; MAVLink 1 and
//! 2 mirrored; garbage skipped; two ground stations; shutdown.

use std::io::{self, Read, Write};
use std::net::{SocketAddr, TcpStream, UdpSocket};
use std::time::{Duration, Instant};

use foxhunt_vehicle::LatLon;
use foxhunt_vehicle::copter::{Endpoint, SimVehicle, SimVehicleConfig};
use foxhunt_vehicle::mode::arducopter;
use mavlink::dialects::ardupilotmega::{
    COMMAND_LONG_DATA, HEARTBEAT_DATA, MavAutopilot, MavCmd, MavMessage, MavModeFlag, MavResult, MavState,
    MavType,
};
use mavlink::{MavHeader, MavlinkReader, MavlinkVersion, Message};

const WAIT: Duration = Duration::from_secs(5);

fn home() -> LatLon {
    LatLon::new("home", 37.4275, -122.1697).unwrap()
}

fn spawn(endpoint: &str, alt_m: f64) -> SimVehicle {
    let mut config = SimVehicleConfig::new(Endpoint::parse(endpoint).unwrap(), home());
    config.start_alt_m = alt_m;
    SimVehicle::spawn(config).unwrap()
}

/// UDP as a byte stream for `MavlinkReader` (one datagram per read).
struct UdpRead(UdpSocket);

impl Read for UdpRead {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        self.0.recv(buf)
    }
}

/// A ground station: writes frames in a chosen version, reads frames and notes their version.
struct Gcs<R: Read, W: Write> {
    reader: MavlinkReader<R>,
    writer: W,
    sequence: u8,
}

fn udp_gcs(socket: UdpSocket) -> Gcs<UdpRead, UdpWriter> {
    socket.set_read_timeout(Some(Duration::from_millis(100))).unwrap();
    let writer = UdpWriter(socket.try_clone().unwrap());
    Gcs { reader: MavlinkReader::new(UdpRead(socket)), writer, sequence: 0 }
}

fn tcp_gcs(stream: TcpStream) -> Gcs<TcpStream, TcpStream> {
    stream.set_read_timeout(Some(Duration::from_millis(100))).unwrap();
    let writer = stream.try_clone().unwrap();
    Gcs { reader: MavlinkReader::new(stream), writer, sequence: 0 }
}

struct UdpWriter(UdpSocket);

impl Write for UdpWriter {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.0.send(buf)
    }
    fn flush(&mut self) -> io::Result<()> {
        Ok(())
    }
}

impl<R: Read, W: Write> Gcs<R, W> {
    fn send(&mut self, version: MavlinkVersion, msg: &MavMessage) {
        let header = MavHeader { system_id: 255, component_id: 190, sequence: self.sequence };
        self.sequence = self.sequence.wrapping_add(1);
        let mut frame = Vec::new();
        mavlink::write_versioned_msg(&mut frame, version, header, msg).unwrap();
        self.writer.write_all(&frame).unwrap();
    }

    fn send_bytes(&mut self, bytes: &[u8]) {
        self.writer.write_all(bytes).unwrap();
    }

    fn heartbeat(&mut self, version: MavlinkVersion) {
        let hb = HEARTBEAT_DATA {
            custom_mode: 0,
            mavtype: MavType::MAV_TYPE_GCS,
            autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
            base_mode: MavModeFlag::empty(),
            system_status: MavState::MAV_STATE_ACTIVE,
            mavlink_version: 3,
        };
        self.send(version, &MavMessage::HEARTBEAT(hb));
    }

    /// The first frame from system 1 that `want` accepts, with its version, within `WAIT`.
    fn wait_for<T>(&mut self, mut want: impl FnMut(&MavMessage) -> Option<T>) -> (MavlinkVersion, T) {
        let deadline = Instant::now() + WAIT;
        while Instant::now() < deadline {
            let raw = match self.reader.read_any_raw_message::<MavMessage>() {
                Ok(raw) => raw,
                Err(mavlink::error::MessageReadError::Io(e))
                    if matches!(e.kind(), io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut) =>
                {
                    continue;
                }
                Err(e) => panic!("reading: {e}"),
            };
            assert_eq!(raw.system_id(), 1, "only the copter talks here");
            let msg = MavMessage::parse(raw.version(), raw.message_id(), raw.payload()).unwrap();
            if let Some(t) = want(&msg) {
                return (raw.version(), t);
            }
        }
        panic!("nothing wanted arrived within {WAIT:?}");
    }

    fn heartbeat_mode(&mut self) -> (MavlinkVersion, u32) {
        self.wait_for(|m| match m {
            MavMessage::HEARTBEAT(h) => Some(h.custom_mode),
            _ => None,
        })
    }

    fn ack(&mut self, command: MavCmd) -> MavResult {
        self.wait_for(|m| match m {
            MavMessage::COMMAND_ACK(a) if a.command == command => Some(a.result),
            _ => None,
        })
        .1
    }
}

fn do_set_mode(mode: u32) -> MavMessage {
    MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        param1: f32::from(MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED.bits()),
        param2: mode as f32,
        command: MavCmd::MAV_CMD_DO_SET_MODE,
        target_system: 1,
        target_component: 1,
        ..Default::default()
    })
}

fn udp_client(copter: SocketAddr) -> Gcs<UdpRead, UdpWriter> {
    let socket = UdpSocket::bind("127.0.0.1:0").unwrap();
    socket.connect(copter).unwrap();
    udp_gcs(socket)
}

#[test]
fn udpin_answers_the_ground_station_in_the_version_it_speaks() {
    let copter = spawn("udpin:127.0.0.1:0", 10.0);
    let addr = copter.local_addr();
    assert_ne!(addr.port(), 0);
    assert_eq!(copter.peer_address(), format!("udpout:{addr}"));
    let mut gcs = udp_client(addr);

    gcs.heartbeat(MavlinkVersion::V2);
    let (version, mode) = gcs.heartbeat_mode();
    assert_eq!((version, mode), (MavlinkVersion::V2, arducopter::GUIDED));
    let (_, pos) = gcs.wait_for(|m| match m {
        MavMessage::GLOBAL_POSITION_INT(p) => Some(p.clone()),
        _ => None,
    });
    assert_eq!((pos.lat, pos.lon, pos.relative_alt), (374_275_000, -1_221_697_000, 10_000));

    // Switch to MAVLink 1: the copter follows.
    gcs.send(MavlinkVersion::V1, &do_set_mode(arducopter::LOITER));
    let (version, result) = gcs.wait_for(|m| match m {
        MavMessage::COMMAND_ACK(a) => Some(a.result),
        _ => None,
    });
    assert_eq!((version, result), (MavlinkVersion::V1, MavResult::MAV_RESULT_ACCEPTED));
    let (version, mode) = gcs.heartbeat_mode();
    assert_eq!((version, mode), (MavlinkVersion::V1, arducopter::LOITER));
    let snap = copter.status();
    assert_eq!(snap.mode.custom_mode, arducopter::LOITER);
    assert!(snap.armed && !snap.state.landed);
    copter.shutdown().unwrap();
}

#[test]
fn garbage_truncated_and_corrupt_frames_are_skipped() {
    let copter = spawn("udpin:127.0.0.1:0", 10.0);
    let mut gcs = udp_client(copter.local_addr());
    gcs.heartbeat(MavlinkVersion::V2);
    gcs.heartbeat_mode();

    let mut frame = Vec::new();
    let header = MavHeader { system_id: 255, component_id: 190, sequence: 0 };
    mavlink::write_versioned_msg(&mut frame, MavlinkVersion::V2, header, &do_set_mode(arducopter::LAND))
        .unwrap();
    let mut corrupt = frame.clone();
    corrupt[12] ^= 0xff;
    // A COMMAND_LONG whose command number is not in the dialect (CRC-valid, does not decode).
    let mut unknown_cmd = Vec::new();
    let mut bad = do_set_mode(arducopter::LAND);
    if let MavMessage::COMMAND_LONG(c) = &mut bad {
        c.command = MavCmd::MAV_CMD_NAV_WAYPOINT;
    }
    mavlink::write_versioned_msg(&mut unknown_cmd, MavlinkVersion::V2, header, &bad).unwrap();
    // MAV_CMD is the 29th and 30th payload bytes; 0xfffe is no command.
    unknown_cmd[10 + 28] = 0xfe;
    unknown_cmd[10 + 29] = 0xff;
    let len = unknown_cmd.len();
    let crc = mavlink::calculate_crc(&unknown_cmd[1..len - 2], MavMessage::extra_crc(76));
    unknown_cmd[len - 2..].copy_from_slice(&crc.to_le_bytes());
    // An empty datagram (write_all would send nothing at all).
    gcs.writer.0.send(&[]).unwrap();
    for junk in [&[0xfd][..], &[0xfe, 3, 0, 0], &frame[..frame.len() / 2], &corrupt, &unknown_cmd, b"hello"] {
        gcs.send_bytes(junk);
    }
    for _ in 0..200 {
        let noise: Vec<u8> = (0..64).map(|i: u32| (i.wrapping_mul(2_654_435_761) >> 13) as u8).collect();
        gcs.send_bytes(&noise);
    }
    // Still alive, still in GUIDED (nothing above was a valid LAND), still answering.
    gcs.send(MavlinkVersion::V2, &do_set_mode(arducopter::BRAKE));
    assert_eq!(gcs.ack(MavCmd::MAV_CMD_DO_SET_MODE), MavResult::MAV_RESULT_ACCEPTED);
    assert_eq!(copter.status().mode.custom_mode, arducopter::BRAKE);
    copter.shutdown().unwrap();
}

#[test]
fn udpin_replies_to_whichever_ground_station_spoke_last() {
    let copter = spawn("udpin:127.0.0.1:0", 10.0);
    let mut a = udp_client(copter.local_addr());
    let mut b = udp_client(copter.local_addr());
    a.send(MavlinkVersion::V2, &do_set_mode(arducopter::LOITER));
    assert_eq!(a.ack(MavCmd::MAV_CMD_DO_SET_MODE), MavResult::MAV_RESULT_ACCEPTED);
    b.send(MavlinkVersion::V1, &do_set_mode(arducopter::GUIDED));
    let (version, result) = b.wait_for(|m| match m {
        MavMessage::COMMAND_ACK(a) => Some(a.result),
        _ => None,
    });
    assert_eq!((version, result), (MavlinkVersion::V1, MavResult::MAV_RESULT_ACCEPTED));
    assert_eq!(b.heartbeat_mode().1, arducopter::GUIDED);
    copter.shutdown().unwrap();
}

#[test]
fn udpout_sends_to_a_listening_ground_station_unasked() {
    // The ground station binds first, so its port is known and free.
    let listener = UdpSocket::bind("127.0.0.1:0").unwrap();
    let gcs_addr = listener.local_addr().unwrap();
    let copter = spawn(&format!("udpout:{gcs_addr}"), 0.0);
    assert_eq!(copter.peer_address(), format!("udpin:{gcs_addr}"));
    listener.set_read_timeout(Some(Duration::from_millis(100))).unwrap();
    let mut buf = [0u8; 300];
    let deadline = Instant::now() + WAIT;
    let (n, from) = loop {
        assert!(Instant::now() < deadline, "no heartbeat");
        if let Ok(got) = listener.recv_from(&mut buf) {
            break got;
        }
    };
    assert_eq!(from, copter.local_addr());
    let raw = MavlinkReader::new(&buf[..n]).read_any_raw_message::<MavMessage>().unwrap();
    let msg = MavMessage::parse(raw.version(), raw.message_id(), raw.payload()).unwrap();
    // Landed, it boots disarmed in STABILIZE, and speaks MAVLink 2 until told otherwise.
    assert_eq!(raw.version(), MavlinkVersion::V2);
    let MavMessage::HEARTBEAT(h) = msg else { panic!("first message {msg:?}") };
    assert_eq!(h.custom_mode, arducopter::STABILIZE);
    assert!(!h.base_mode.contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED));
    copter.shutdown().unwrap();
}

#[test]
fn tcpin_serves_one_ground_station_after_another() {
    let copter = spawn("tcpin:127.0.0.1:0", 10.0);
    let addr = copter.local_addr();
    assert_eq!(copter.peer_address(), format!("tcp:{addr}"));
    for mode in [arducopter::LOITER, arducopter::GUIDED] {
        let mut gcs = tcp_gcs(TcpStream::connect(addr).unwrap());
        let (version, _) = gcs.heartbeat_mode();
        assert_eq!(version, MavlinkVersion::V2);
        gcs.send(MavlinkVersion::V2, &do_set_mode(mode));
        assert_eq!(gcs.ack(MavCmd::MAV_CMD_DO_SET_MODE), MavResult::MAV_RESULT_ACCEPTED);
        assert_eq!(gcs.heartbeat_mode().1, mode);
        // Dropping the stream closes it; the copter goes back to listening.
    }
    copter.shutdown().unwrap();
}

#[test]
fn time_scale_runs_the_copter_faster_than_the_wall_clock() {
    let mut config = SimVehicleConfig::new(Endpoint::parse("udpin:127.0.0.1:0").unwrap(), home());
    config.start_alt_m = 10.0;
    config.time_scale = 10.0;
    let copter = SimVehicle::spawn(config).unwrap();
    let mut gcs = udp_client(copter.local_addr());
    gcs.heartbeat(MavlinkVersion::V2);
    let boot_ms = |gcs: &mut Gcs<UdpRead, UdpWriter>| {
        gcs.wait_for(|m| match m {
            MavMessage::ATTITUDE(a) => Some((Instant::now(), a.time_boot_ms)),
            _ => None,
        })
        .1
    };
    let (wall_0, sim_0) = boot_ms(&mut gcs);
    let mut last = (wall_0, sim_0);
    while last.0 - wall_0 < Duration::from_millis(500) {
        last = boot_ms(&mut gcs);
    }
    let wall_s = (last.0 - wall_0).as_secs_f64();
    let sim_s = f64::from(last.1 - sim_0) / 1e3;
    // Generous bounds: a loaded machine delays the reader, not the copter's clock.
    assert!(sim_s / wall_s > 7.0 && sim_s / wall_s < 13.0, "{sim_s} s simulated in {wall_s} s");
    copter.shutdown().unwrap();
}

#[test]
fn shutdown_is_prompt_and_bad_settings_are_errors() {
    let copter = spawn("udpin:127.0.0.1:0", 0.0);
    let t = Instant::now();
    copter.shutdown().unwrap();
    assert!(t.elapsed() < Duration::from_millis(500), "{:?}", t.elapsed());

    let mut config = SimVehicleConfig::new(Endpoint::parse("udpin:127.0.0.1:0").unwrap(), home());
    config.start_alt_m = -3.0;
    let e = SimVehicle::spawn(config).unwrap_err();
    assert!(e.to_string().contains("alt-m"), "{e}");
    // Nothing listens at a port just released: tcp: fails to connect, naming the address.
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let config = SimVehicleConfig::new(Endpoint::parse(&format!("tcp:127.0.0.1:{port}")).unwrap(), home());
    let e = SimVehicle::spawn(config).unwrap_err();
    assert!(e.to_string().contains(&format!("127.0.0.1:{port}")), "{e}");
}
