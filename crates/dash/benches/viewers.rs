//! Does the live map slow the hunt loop? The loop's tick (`Hunt::step` plus handing the tick to the
//! dashboard) timed with no dashboard, with a dashboard nobody watches, and with fifty viewers of which
//! ten never read, interleaved round by round so drift in the machine hits all three alike. The ticks
//! are paced at 10 Hz (ten times the flight's rate), as the loop waits for each radio window. Also
//! prints the bytes of a belief frame at 1600 and 57,600 cells.
//!
//! `cargo bench -p foxhunt-dash --bench viewers` (`-- --quick` for a short run). The viewers are
//! threads of this process that read and discard, at idle priority: on the field they are phones,
//! whose work is not the laptop's. The dashboard's own thread is at idle priority too (that is the
//! product, not the bench).

use std::net::{SocketAddr, TcpStream};
use std::time::{Duration, Instant};

use foxhunt_core::{Command, Hunt, HuntConfig, Ne, Pose, Preset};
use foxhunt_dash::{DashConfig, Dashboard, Setup, TickView};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const READERS: usize = 40;
const IDLE: usize = 10;
const PERIOD: Duration = Duration::from_millis(100);

#[derive(Clone, Copy, PartialEq)]
enum Scenario {
    NoDashboard,
    Unwatched,
    FiftyViewers,
}

impl Scenario {
    fn name(self) -> &'static str {
        match self {
            Scenario::NoDashboard => "no dashboard",
            Scenario::Unwatched => "dashboard, no viewers",
            Scenario::FiftyViewers => "50 viewers, 10 never read",
        }
    }
}

/// A hunt that restarts when it concludes, with the sensor model's own observations.
struct Hunts {
    fresh: Hunt,
    hunt: Hunt,
    pose: Pose,
    target: Ne,
    time_s: f64,
    tick: u64,
    rng: ChaCha8Rng,
}

impl Hunts {
    fn new(config: &HuntConfig, seed: u64) -> Self {
        let fresh = Hunt::new(config).unwrap();
        let mut h = Self {
            hunt: fresh.clone(),
            pose: fresh.start_pose(),
            fresh,
            target: Ne::default(),
            time_s: 0.0,
            tick: 0,
            rng: ChaCha8Rng::seed_from_u64(seed),
        };
        h.restart();
        h
    }

    fn restart(&mut self) {
        self.hunt = self.fresh.clone();
        self.pose = self.hunt.start_pose();
        self.time_s = 0.0;
        let (lo, hi) = (self.hunt.area().origin(), self.hunt.area().far_corner());
        self.target = Ne::new(
            self.rng.random_range(lo.north_m..hi.north_m),
            self.rng.random_range(lo.east_m..hi.east_m),
        );
    }

    /// One loop tick: the step, then the dashboard's share; the time of each.
    fn tick(&mut self, dash: Option<&Dashboard>, dt_s: f64) -> (Duration, Duration) {
        let obs = self.hunt.sensor().sample(&self.pose, self.target, &mut self.rng);
        self.time_s += dt_s;
        let started = Instant::now();
        let step = self.hunt.step(self.time_s, &self.pose, Some(&obs), &mut self.rng);
        let stepped = started.elapsed();
        if let Some(dash) = dash {
            let belief = self.hunt.belief();
            let estimate = belief.grid().centre(belief.argmax());
            dash.publish_tick(&TickView {
                tick: self.tick,
                t_s: self.time_s,
                pose: self.pose,
                belief,
                radio: None,
                observation: Some(obs),
                no_observation: None,
                mode: Some("GUIDED".into()),
                verdict: step.verdict,
                command: step.command,
                max_norm: belief.max_norm(),
                entropy_nats: belief.entropy_nats(),
                estimate,
                // The journal's statistics are computed by the loop either way; not counted here.
                radius95_m: 0.0,
                first: None,
                noise: None,
            });
        }
        let took = (stepped, started.elapsed() - stepped);
        self.tick += 1;
        match step.command {
            Command::Move(a) if step.verdict.is_none() => self.pose = a.apply(&self.pose, dt_s),
            _ => self.restart(),
        }
        took
    }
}

fn setup(hunt: &Hunt, config: &HuntConfig) -> Setup {
    Setup {
        title: "bench".into(),
        grid: hunt.belief().grid().clone(),
        area: hunt.area().clone(),
        frame: None,
        cone_width_deg: config.cone_width_deg,
        truth: None,
        second_truth: None,
    }
}

/// Fifty viewers: forty that read and discard, ten that connect with a small window and never read.
fn viewers(addr: SocketAddr) -> Vec<std::thread::JoinHandle<()>> {
    let mut threads = Vec::new();
    for k in 0..READERS + IDLE {
        threads.push(std::thread::spawn(move || {
            // On the field the viewers are phones, whose work is not the laptop's: here they only take
            // the CPU the loop leaves (SCHED_IDLE, as the dashboard's own thread).
            #[cfg(target_os = "linux")]
            {
                use thread_priority::*;
                let idle = ThreadSchedulePolicy::Normal(NormalThreadSchedulePolicy::Idle);
                set_thread_priority_and_policy(thread_native_id(), ThreadPriority::Min, idle).unwrap();
            }
            let socket = socket2::Socket::new(socket2::Domain::IPV4, socket2::Type::STREAM, None).unwrap();
            if k >= READERS {
                socket.set_recv_buffer_size(16 * 1024).unwrap();
            }
            socket.connect(&addr.into()).unwrap();
            let tcp: TcpStream = socket.into();
            let Ok((mut ws, _)) = tungstenite::client(format!("ws://{addr}/ws"), tcp) else { return };
            if k >= READERS {
                // Never reads: holds the socket until the process ends.
                loop {
                    std::thread::park();
                }
            }
            while ws.read().is_ok() {}
        }));
    }
    threads
}

fn quantile(sorted: &[Duration], q: f64) -> Duration {
    sorted[((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len()) - 1]
}

fn run(label: &str, config: &HuntConfig, rounds: usize, ticks_per_round: usize) {
    let dt_s = config.dt_s();
    // The same seed in each scenario: the same hunts, tick for tick, so the times pair up.
    let mut hunts: Vec<Hunts> = (0..3).map(|_| Hunts::new(config, 7)).collect();
    let fresh = hunts[0].fresh.clone();
    let local = DashConfig { bind: "127.0.0.1:0".into(), ..DashConfig::default() };
    let unwatched = Dashboard::start(&local, setup(&fresh, config)).unwrap();
    let watched = Dashboard::start(&local, setup(&fresh, config)).unwrap();
    let _viewers = viewers(watched.local_addr());
    watched.wait_for(|s| s.viewers == READERS + IDLE, Duration::from_secs(60)).expect("fifty viewers");
    let scenarios = [Scenario::NoDashboard, Scenario::Unwatched, Scenario::FiftyViewers];
    let (mut ticks, mut publishes): (Vec<Vec<Duration>>, Vec<Vec<Duration>>) =
        (vec![Vec::new(); 3], vec![Vec::new(); 3]);
    for _ in 0..rounds {
        for (k, scenario) in scenarios.iter().enumerate() {
            let dash = match scenario {
                Scenario::NoDashboard => None,
                Scenario::Unwatched => Some(&unwatched),
                Scenario::FiftyViewers => Some(&watched),
            };
            let mut next = Instant::now();
            for _ in 0..ticks_per_round {
                let (step, publish) = hunts[k].tick(dash, dt_s);
                ticks[k].push(step + publish);
                publishes[k].push(publish);
                next += PERIOD;
                std::thread::sleep(next.saturating_duration_since(Instant::now()));
            }
        }
    }
    let cells = fresh.belief().grid().len();
    println!("{label}: {cells} cells, {} ticks per scenario at 10 Hz, interleaved", rounds * ticks_per_round);
    println!(
        "  {:<28} {:>10} {:>10} {:>10} {:>14} {:>12}",
        "scenario", "median", "p90", "p99", "publish med", "publish p99"
    );
    let ms = |d: Duration| format!("{:.3} ms", d.as_secs_f64() * 1e3);
    for ((scenario, t), p) in scenarios.iter().zip(&mut ticks).zip(&mut publishes) {
        t.sort_unstable();
        p.sort_unstable();
        println!(
            "  {:<28} {:>10} {:>10} {:>10} {:>14} {:>12}",
            scenario.name(),
            ms(quantile(t, 0.5)),
            ms(quantile(t, 0.9)),
            ms(quantile(t, 0.99)),
            ms(quantile(p, 0.5)),
            ms(quantile(p, 0.99))
        );
    }
    let s = watched.stats();
    println!(
        "  with viewers: {} dropped as too slow, {} ticks not shown, frame {} bytes",
        s.dropped_slow, s.ticks_not_shown, s.last_frame_bytes
    );
}

fn main() {
    let quick = std::env::args().any(|a| a == "--quick");
    let (rounds, per_round) = if quick { (2, 20) } else { (6, 50) };
    // Cargo passes --bench; anything else but --quick is a filter we do not have.
    let paper = HuntConfig { area_m: 200.0, ..HuntConfig::preset(Preset::Paper) };
    let product = HuntConfig::preset(Preset::Product);
    let product_large = HuntConfig { area_m: 1100.0, ..HuntConfig::preset(Preset::Product) };
    run("paper preset, 200 m", &paper, rounds, per_round);
    run("product preset, 200 m", &product, rounds, per_round);
    run("product preset, 1.1 km (+ 50 m ring)", &product_large, rounds.div_ceil(2), per_round);
}
