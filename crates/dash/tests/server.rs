//! The dashboard server against real clients over loopback: the token on HTTP and on the WebSocket,
//! the bind policy, late viewers, replay seeks, the basemap, malformed frames, and fifty viewers of
//! which ten never read.

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::sync::mpsc;
use std::time::Duration;

use foxhunt_core::{Belief, Command, Grid, Ne, Pose};
use foxhunt_dash::{DashConfig, DashError, Dashboard, Recording, Setup, TickView, frame};
use tungstenite::protocol::frame::coding::CloseCode;
use tungstenite::{Message, WebSocket};

/// Long enough for anything here on a loaded CI machine; the waits end as soon as their event comes.
const WAIT: Duration = Duration::from_secs(60);

fn setup(area_m: f64) -> Setup {
    let grid = Grid::square(area_m, 5.0).unwrap();
    Setup {
        title: "test hunt".into(),
        grid: grid.clone(),
        area: grid,
        frame: Some(foxhunt_core::LocalFrame::new(
            foxhunt_core::LatLon { lat_deg: 37.4275, lon_deg: -122.1697 },
            Ne::new(area_m / 2.0, area_m / 2.0),
        )),
        cone_width_deg: 120.0,
        truth: Some(Ne::new(130.0, 50.0)),
        second_truth: None,
    }
}

fn peaked(grid: &Grid, at: Ne, sd_m: f64) -> Belief {
    let w = (0..grid.len()).map(|i| (-grid.centre(i).distance_m(at).powi(2) / (2.0 * sd_m * sd_m)).exp());
    Belief::from_weights(grid.clone(), w.collect()).unwrap()
}

fn view(tick: u64, belief: &Belief) -> TickView<'_> {
    let estimate = belief.grid().centre(belief.argmax());
    TickView {
        tick,
        t_s: tick as f64,
        pose: Pose::new(Ne::new(100.0, 100.0 + tick as f64), 45.0),
        belief,
        radio: None,
        observation: Some(foxhunt_core::Observation::soft(1.5)),
        no_observation: None,
        mode: Some("GUIDED".into()),
        verdict: None,
        command: Command::Hold,
        max_norm: belief.max_norm(),
        entropy_nats: belief.entropy_nats(),
        estimate,
        radius95_m: belief.radius_containing_m(estimate, 0.95),
        first: None,
        noise: None,
    }
}

fn local(bind: &str) -> DashConfig {
    DashConfig { bind: bind.into(), ..DashConfig::default() }
}

/// A plain HTTP/1.1 GET; the status code and the body.
fn http_get(addr: SocketAddr, path: &str, headers: &str) -> (u16, Vec<u8>) {
    let mut tcp = TcpStream::connect(addr).unwrap();
    write!(tcp, "GET {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n{headers}\r\n").unwrap();
    let mut response = Vec::new();
    tcp.read_to_end(&mut response).unwrap();
    let head_end = response.windows(4).position(|w| w == b"\r\n\r\n").expect("an HTTP response") + 4;
    let head = String::from_utf8_lossy(&response[..head_end]).to_string();
    let status = head.split_whitespace().nth(1).unwrap().parse().unwrap();
    (status, response[head_end..].to_vec())
}

type Ws = WebSocket<TcpStream>;

fn ws_connect(addr: SocketAddr, query: &str) -> Result<Ws, tungstenite::Error> {
    let tcp = TcpStream::connect(addr).unwrap();
    tcp.set_read_timeout(Some(WAIT)).unwrap();
    tungstenite::client(format!("ws://{addr}/ws{query}"), tcp).map(|(ws, _)| ws).map_err(|e| match e {
        tungstenite::HandshakeError::Failure(e) => e,
        tungstenite::HandshakeError::Interrupted(_) => panic!("blocking handshake interrupted"),
    })
}

fn read_hello(ws: &mut Ws) -> serde_json::Value {
    match ws.read().unwrap() {
        Message::Text(t) => {
            let hello: serde_json::Value = serde_json::from_str(&t).unwrap();
            assert_eq!(hello["type"], "hello");
            hello
        }
        other => panic!("expected the hello, got {other:?}"),
    }
}

/// The next belief frame's tick number and cells.
fn read_frame(ws: &mut Ws) -> (u64, Vec<u8>) {
    loop {
        match ws.read().unwrap() {
            Message::Binary(b) => {
                let (meta, cells) = frame::decode(&b).unwrap();
                return (meta["tick"].as_u64().unwrap(), cells.to_vec());
            }
            Message::Text(_) | Message::Ping(_) | Message::Pong(_) => {}
            other => panic!("expected a frame, got {other:?}"),
        }
    }
}

#[test]
fn a_wrong_or_missing_token_is_refused_on_http_and_on_the_websocket() {
    let config = DashConfig { token: Some("field-day-7".into()), ..local("127.0.0.1:0") };
    let dash = Dashboard::start(&config, setup(200.0)).unwrap();
    let addr = dash.local_addr();
    assert_eq!(dash.url(), format!("http://{addr}/?token=field-day-7"));
    for (path, headers) in [
        ("/", ""),
        ("/?token=field-day-8", ""),
        ("/?token=", ""),
        ("/?token=field-day-7x", ""),
        ("/", "Authorization: Bearer field-day-8\r\n"),
        ("/tiles/1/0/0", ""),
    ] {
        let (status, _) = http_get(addr, path, headers);
        assert_eq!(status, 401, "{path} {headers}");
    }
    let (status, body) = http_get(addr, "/?token=field-day-7", "");
    assert_eq!(status, 200);
    assert!(String::from_utf8_lossy(&body).contains("<html"), "the page");
    let (status, _) = http_get(addr, "/", "Authorization: Bearer field-day-7\r\n");
    assert_eq!(status, 200);
    for query in ["", "?token=nope-nope-nope"] {
        match ws_connect(addr, query) {
            Err(tungstenite::Error::Http(response)) => assert_eq!(response.status(), 401, "{query}"),
            other => panic!("{query}: the upgrade should be refused with 401, got {:?}", other.map(|_| ())),
        }
    }
    let mut ws = ws_connect(addr, "?token=field-day-7").unwrap();
    assert_eq!(read_hello(&mut ws)["mode"], "live");
}

#[test]
fn binding_beyond_loopback_needs_a_token_and_a_token_must_be_sound() {
    for bind in ["0.0.0.0:0", "[::]:0"] {
        match Dashboard::start(&local(bind), setup(200.0)) {
            Err(e @ DashError::NeedsToken { .. }) => assert!(e.to_string().contains("--dash-token"), "{e}"),
            other => panic!("{bind}: expected NeedsToken, got {:?}", other.map(|_| ())),
        }
    }
    let with_token = DashConfig { token: Some("abcdefgh".into()), ..local("0.0.0.0:0") };
    assert!(Dashboard::start(&with_token, setup(200.0)).is_ok());
    for token in ["short", "has space in it", "amp&ersand1", "ünïcödé-token", ""] {
        let config = DashConfig { token: Some(token.into()), ..local("127.0.0.1:0") };
        assert!(matches!(Dashboard::start(&config, setup(200.0)), Err(DashError::BadToken)), "{token:?}");
    }
    for bind in ["nonsense", "127.0.0.1", "127.0.0.1:99999", ""] {
        let e = Dashboard::start(&local(bind), setup(200.0)).err().expect(bind);
        assert!(matches!(e, DashError::Address { .. }), "{bind}: {e}");
    }
    // A port in use is a clear error, not a panic.
    let first = Dashboard::start(&local("127.0.0.1:0"), setup(200.0)).unwrap();
    let taken = first.local_addr().to_string();
    let e = Dashboard::start(&local(&taken), setup(200.0)).err().expect("the port is taken");
    assert!(matches!(e, DashError::Bind { .. }) && e.to_string().contains(&taken), "{e}");
}

#[test]
fn a_late_viewer_gets_the_whole_story_then_the_latest_frame_then_each_new_one() {
    let s = setup(200.0);
    let grid = s.grid.clone();
    let dash = Dashboard::start(&local("127.0.0.1:0"), s).unwrap();
    let beliefs: Vec<Belief> =
        (0..4).map(|k| peaked(&grid, Ne::new(130.0, 50.0), 40.0 / (k + 1) as f64)).collect();
    for (k, b) in beliefs.iter().take(3).enumerate() {
        dash.publish_tick(&view(k as u64, b));
    }
    dash.publish_event(2.5, "pilot_took_over", "2.5 s: pilot took over (LOITER)");
    dash.wait_for(|s| s.frames == 3, WAIT).unwrap();
    let mut ws = ws_connect(dash.local_addr(), "").unwrap();
    let hello = read_hello(&mut ws);
    assert_eq!(hello["ticks"].as_array().unwrap().len(), 3);
    assert_eq!(hello["ticks"][2]["pose"]["east_m"], 102.0);
    assert_eq!(hello["events"][0]["kind"], "pilot_took_over");
    assert_eq!(hello["grid"]["n_north"], 40);
    assert_eq!(hello["truth"]["north_m"], 130.0);
    assert!(hello["end"].is_null());
    let (tick, cells) = read_frame(&mut ws);
    assert_eq!((tick, cells), (2, frame::cell_bytes(beliefs[2].mass())));
    dash.publish_tick(&view(3, &beliefs[3]));
    assert_eq!(read_frame(&mut ws).0, 3);
    dash.publish_end(3.0, "located", None);
    let end = loop {
        if let Message::Text(t) = ws.read().unwrap() {
            break serde_json::from_str::<serde_json::Value>(&t).unwrap();
        }
    };
    assert_eq!((end["type"].as_str(), end["end"].as_str()), (Some("end"), Some("located")));
    // The tick's own fields: the estimate in lat/lon beside the local metres.
    let meta = &hello["ticks"][0];
    assert_eq!(meta["observation"], "d=+1.5 dB");
    assert!(meta["estimate"]["lat_deg"].as_f64().unwrap() > 37.42);
    assert_eq!(dash.stats().ticks_not_shown, 0);
}

#[test]
fn replay_answers_seeks_with_that_ticks_frame_and_ignores_bad_ones() {
    let s = setup(200.0);
    let beliefs: Vec<Belief> =
        (0..5).map(|k| peaked(&s.grid, Ne::new(20.0 * k as f64 + 10.0, 60.0), 15.0)).collect();
    let mut recording = Recording::new(s.frame);
    for (k, b) in beliefs.iter().enumerate() {
        recording.push_tick(&view(k as u64, b));
    }
    recording.push_event(1.0, "fence", "1.0 s: setpoint clipped to the fence");
    recording.set_end(4.0, "located", None);
    let dash = Dashboard::replay(&local("127.0.0.1:0"), s, recording).unwrap();
    let mut ws = ws_connect(dash.local_addr(), "").unwrap();
    let hello = read_hello(&mut ws);
    assert_eq!(hello["mode"], "replay");
    assert_eq!(hello["ticks"].as_array().unwrap().len(), 5);
    assert_eq!(hello["end"]["end"], "located");
    for bad in [r#"{"seek": 5}"#, r#"{"seek": -1}"#, r#"{"seek": 1e99}"#, "seek 2", r#"{"seek": 2, "x": 1}"#]
    {
        ws.send(Message::text(bad)).unwrap();
    }
    ws.send(Message::text(r#"{"seek": 3}"#)).unwrap();
    // The first frame back is the good seek's: the bad ones got no answer.
    assert_eq!(read_frame(&mut ws), (3, frame::cell_bytes(beliefs[3].mass())));
    ws.send(Message::text(r#"{"seek": 0}"#)).unwrap();
    assert_eq!(read_frame(&mut ws).0, 0);
    assert!(dash.wait_for(|s| s.ignored_messages == 5, WAIT).is_ok(), "{:?}", dash.stats());
}

#[test]
fn malformed_websocket_frames_harm_no_one() {
    let s = setup(200.0);
    let grid = s.grid.clone();
    let dash = Dashboard::start(&local("127.0.0.1:0"), s).unwrap();
    let addr = dash.local_addr();
    let mut watcher = ws_connect(addr, "").unwrap();
    read_hello(&mut watcher);
    // Well-formed frames with nonsense in them: ignored, the socket stays.
    let mut chatty = ws_connect(addr, "").unwrap();
    read_hello(&mut chatty);
    for junk in [
        Message::text("hello?"),
        Message::text(r#"{"seek": 0}"#),
        Message::text("{\"seek\": \u{0}}"),
        Message::binary(vec![0xFFu8; 300]),
        Message::text("[".repeat(2000)),
    ] {
        chatty.send(junk).unwrap();
    }
    // Broken frames, written raw after a good handshake: each closes only its own socket.
    let raw_frames: [&[u8]; 6] = [
        // A text frame with invalid UTF-8 (masked with a zero key).
        &[0x81, 0x82, 0, 0, 0, 0, 0xC3, 0x28],
        // Unmasked (a client must mask).
        &[0x81, 0x02, b'h', b'i'],
        // A reserved opcode.
        &[0x83, 0x80, 0, 0, 0, 0],
        // A length of 2^63 - 1.
        &[0x82, 0xFF, 0x7F, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0, 0, 0, 0],
        // Over the 4 KiB limit (16 KiB announced).
        &[0x82, 0xFE, 0x40, 0x00, 0, 0, 0, 0],
        // A continuation with nothing to continue.
        &[0x80, 0x80, 0, 0, 0, 0],
    ];
    for bytes in raw_frames {
        let mut ws = ws_connect(addr, "").unwrap();
        read_hello(&mut ws);
        ws.get_mut().write_all(bytes).unwrap();
        // The server closes it (a close frame or a reset); either way, reading ends.
        loop {
            match ws.read() {
                Ok(Message::Close(_)) | Err(_) => break,
                Ok(_) => {}
            }
        }
    }
    // Half a handshake, then gone.
    let mut half = TcpStream::connect(addr).unwrap();
    half.write_all(b"GET /ws HTTP/1.1\r\nUpgrade: websocket\r\n").unwrap();
    drop(half);
    let belief = peaked(&grid, Ne::new(70.0, 70.0), 20.0);
    dash.publish_tick(&view(0, &belief));
    assert_eq!(read_frame(&mut watcher).0, 0, "the well-behaved viewer is still served");
    assert_eq!(read_frame(&mut chatty).0, 0, "ignored nonsense does not cost the sender its socket");
    let mut fresh = ws_connect(addr, "").unwrap();
    assert_eq!(read_hello(&mut fresh)["ticks"].as_array().unwrap().len(), 1);
    assert!(dash.wait_for(|s| s.ignored_messages >= 4, WAIT).is_ok(), "{:?}", dash.stats());
}

#[test]
fn the_basemap_serves_its_tiles_by_xyz_rows_and_bad_files_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("field.mbtiles");
    let db = rusqlite::Connection::open(&path).unwrap();
    db.execute_batch(
        "CREATE TABLE metadata (name TEXT, value TEXT);
         CREATE TABLE tiles (zoom_level INTEGER, tile_column INTEGER, tile_row INTEGER, tile_data BLOB);
         INSERT INTO metadata VALUES ('format', 'png'), ('name', 'test');",
    )
    .unwrap();
    // Zoom 17, column 21000, XYZ row 50000: TMS row 2^17 - 1 - 50000.
    let tile = b"\x89PNG fake tile".to_vec();
    db.execute(
        "INSERT INTO tiles VALUES (17, 21000, ?1, ?2)",
        rusqlite::params![(1 << 17) - 1 - 50000, tile],
    )
    .unwrap();
    db.execute("INSERT INTO tiles VALUES (15, 5250, 0, x'00')", []).unwrap();
    drop(db);
    let config = DashConfig { basemap: Some(path.clone()), ..local("127.0.0.1:0") };
    let dash = Dashboard::start(&config, setup(200.0)).unwrap();
    let addr = dash.local_addr();
    assert_eq!(http_get(addr, "/tiles/17/21000/50000.png", ""), (200, tile));
    assert_eq!(http_get(addr, "/tiles/17/21000/50000", "").0, 200);
    for missing in ["/tiles/17/21000/50001", "/tiles/16/0/0", "/tiles/99/0/0", "/tiles/1/5/0", "/tiles/a/b/c"]
    {
        let status = http_get(addr, missing, "").0;
        assert!(status == 404 || status == 400, "{missing}: {status}");
    }
    let mut ws = ws_connect(addr, "").unwrap();
    let hello = read_hello(&mut ws);
    assert_eq!(hello["basemap"], serde_json::json!({ "min_zoom": 15, "max_zoom": 17, "format": "png" }));

    // Without a basemap the page gets null and tiles are 404.
    let plain = Dashboard::start(&local("127.0.0.1:0"), setup(200.0)).unwrap();
    assert_eq!(http_get(plain.local_addr(), "/tiles/17/21000/50000", "").0, 404);

    let text = dir.path().join("notes.mbtiles");
    std::fs::write(&text, "not a database").unwrap();
    let vector = dir.path().join("vector.mbtiles");
    let db = rusqlite::Connection::open(&vector).unwrap();
    db.execute_batch(
        "CREATE TABLE metadata (name TEXT, value TEXT);
         CREATE TABLE tiles (zoom_level INTEGER, tile_column INTEGER, tile_row INTEGER, tile_data BLOB);
         INSERT INTO metadata VALUES ('format', 'pbf');",
    )
    .unwrap();
    drop(db);
    let empty = dir.path().join("empty.mbtiles");
    let db = rusqlite::Connection::open(&empty).unwrap();
    db.execute_batch(
        "CREATE TABLE metadata (name TEXT, value TEXT);
         CREATE TABLE tiles (zoom_level INTEGER, tile_column INTEGER, tile_row INTEGER, tile_data BLOB);",
    )
    .unwrap();
    drop(db);
    for (file, says) in [
        (text, "not an MBTiles"),
        (vector, "vector tiles"),
        (empty, "has no tiles"),
        (dir.path().join("absent.mbtiles"), "no such file"),
    ] {
        let config = DashConfig { basemap: Some(file.clone()), ..local("127.0.0.1:0") };
        let e = Dashboard::start(&config, setup(200.0)).err().expect("refused").to_string();
        assert!(e.contains(says) && e.contains(&file.display().to_string()), "{e}");
    }
}

/// What one viewer thread saw.
enum Seen {
    Frame { viewer: usize, tick: u64 },
    Closed { viewer: usize, ticks: Vec<u64>, code: Option<CloseCode>, reason: String },
}

/// Fifty viewers on the 1.2 km grid (57,600 cells, 58 kB a frame), ten of which do not read until all
/// ten have been dropped. Each tick is published only when the forty readers have the last one, so
/// the readers are never behind; the ten fall behind by the size of their socket buffers plus their
/// queues, are dropped with 4008, and find the close frame when they read. Publishing never waits: it
/// is a `try_send`, and no tick is lost to the hub. (The ten read as soon as they are dropped, not
/// after the last tick: the server gives a dropped viewer `CLOSE_GRACE`, 20 s, to take its close
/// frame, and on a loaded CI machine the sixty ticks took longer than that.)
#[test]
fn fifty_viewers_ten_never_reading_the_ten_are_dropped_and_the_rest_get_every_frame() {
    const READERS: usize = 40;
    const IDLE: usize = 10;
    const TICKS: u64 = 60;
    let s = setup(1200.0);
    assert_eq!(s.grid.len(), 57_600);
    let grid = s.grid.clone();
    let dash = Dashboard::start(&local("127.0.0.1:0"), s).unwrap();
    let addr = dash.local_addr();
    let (seen_tx, seen) = mpsc::channel();
    let mut go_read = Vec::new();
    let mut threads = Vec::new();
    // The readers stay connected until the counts are checked.
    let checked = std::sync::Arc::new(std::sync::Barrier::new(READERS + 1));
    for viewer in 0..READERS {
        let (seen_tx, checked) = (seen_tx.clone(), checked.clone());
        threads.push(std::thread::spawn(move || {
            let mut ws = ws_connect(addr, "").unwrap();
            read_hello(&mut ws);
            loop {
                let (tick, _) = read_frame(&mut ws);
                seen_tx.send(Seen::Frame { viewer, tick }).unwrap();
                if tick == TICKS - 1 {
                    checked.wait();
                    return;
                }
            }
        }));
    }
    for viewer in READERS..READERS + IDLE {
        let seen_tx = seen_tx.clone();
        let (go_tx, go) = mpsc::channel::<()>();
        go_read.push(go_tx);
        threads.push(std::thread::spawn(move || {
            // A phone on a poor link: a small receive window.
            let socket = socket2::Socket::new(socket2::Domain::IPV4, socket2::Type::STREAM, None).unwrap();
            socket.set_recv_buffer_size(16 * 1024).unwrap();
            socket.connect(&addr.into()).unwrap();
            let tcp: TcpStream = socket.into();
            tcp.set_read_timeout(Some(WAIT)).unwrap();
            let (mut ws, _) = tungstenite::client(format!("ws://{addr}/ws"), tcp).unwrap();
            go.recv().unwrap();
            let mut ticks = Vec::new();
            loop {
                match ws.read() {
                    Ok(Message::Binary(b)) => {
                        ticks.push(frame::decode(&b).unwrap().0["tick"].as_u64().unwrap())
                    }
                    Ok(Message::Close(close)) => {
                        let (code, reason) =
                            close.map_or((None, String::new()), |c| (Some(c.code), c.reason.to_string()));
                        seen_tx.send(Seen::Closed { viewer, ticks, code, reason }).unwrap();
                        return;
                    }
                    Ok(_) => {}
                    Err(e) => {
                        seen_tx
                            .send(Seen::Closed { viewer, ticks, code: None, reason: e.to_string() })
                            .unwrap();
                        return;
                    }
                }
            }
        }));
    }
    drop(seen_tx);
    dash.wait_for(|s| s.viewers == READERS + IDLE, WAIT).expect("all fifty connect");
    let beliefs: Vec<Belief> =
        (0..4).map(|k| peaked(&grid, Ne::new(300.0 + 100.0 * k as f64, 800.0), 60.0)).collect();
    let mut next_tick = vec![0u64; READERS];
    let mut closed = Vec::new();
    std::thread::scope(|scope| {
        // Lets the ten read once all ten are dropped, while the ticks go on.
        let release = scope.spawn(|| {
            let dropped = dash.wait_for(|s| s.dropped_slow == IDLE as u64, WAIT);
            for go in go_read {
                go.send(()).unwrap();
            }
            dropped
        });
        for tick in 0..TICKS {
            dash.publish_tick(&view(tick, &beliefs[tick as usize % beliefs.len()]));
            let mut frames = 0;
            while frames < READERS {
                match seen.recv_timeout(WAIT).expect("every reader gets every frame") {
                    Seen::Frame { viewer, tick: got } => {
                        assert_eq!(got, next_tick[viewer], "viewer {viewer}: frames in order, none missed");
                        next_tick[viewer] += 1;
                        frames += 1;
                    }
                    idle @ Seen::Closed { .. } => closed.push(idle),
                }
            }
        }
        release.join().unwrap().expect("the ten idle viewers are dropped");
    });
    let stats = dash.wait_for(|s| s.dropped_slow == IDLE as u64, WAIT).unwrap();
    assert_eq!(stats.viewers, READERS);
    assert_eq!(stats.ticks_not_shown, 0);
    assert!(stats.last_frame_bytes > 57_600 && stats.last_frame_bytes < 59_000, "{stats:?}");
    checked.wait();
    while closed.len() < IDLE {
        closed.push(seen.recv_timeout(WAIT).expect("each idle viewer hears it was dropped"));
    }
    for idle in closed {
        match idle {
            Seen::Closed { viewer, ticks, code, reason } => {
                assert_eq!(
                    code,
                    Some(CloseCode::from(foxhunt_dash::CLOSE_TOO_SLOW)),
                    "viewer {viewer}: {reason}"
                );
                assert!(reason.starts_with("too slow"), "{reason}");
                assert!(!ticks.is_empty() && (ticks.len() as u64) < TICKS, "viewer {viewer} got {ticks:?}");
                assert!(ticks.iter().copied().eq(0..ticks.len() as u64), "in order: {ticks:?}");
            }
            Seen::Frame { .. } => panic!("a reader saw a frame after the last tick"),
        }
    }
    for t in threads {
        t.join().unwrap();
    }
}
