//! The fence as a property of whole hunts, in process: 1000 simulated hunts in wind and GPS noise,
//! and not one velocity command that would leave the fence.
//!
//! Each hunt is the paper's (its planner knows no geofence, so it flies out after a transmitter
//! beyond the area: the [`FenceGuard`] alone has to hold it) against a transmitter drawn inside the
//! area or, half the time, up to 150 m outside it, handed over anywhere in the area. Its threshold
//! is 1 so that every hunt flies its whole 120 s: at the paper's 0.5 nearly all end within a minute,
//! circling the transmitter, and almost none meets the fence. The aircraft is the simulated copter's
//! dynamics in 0–5 m/s of gusting wind from a random direction, with 1.5 m of time-correlated GPS
//! error. The loop is the fly loop without sockets: fixes at 10 Hz and heartbeats (GUIDED) at 1 Hz
//! into a [`Supervisor`] with `fly`'s default fence (the area plus 20 m), the hunt planning once a
//! second from the reported fix, and the supervisor's output applied to the copter every 0.1 s, as
//! the streamer sends it.

use foxhunt_core::{Command, Geofence, Hunt, HuntConfig, Ne, Pose, Preset, Verdict};
use foxhunt_vehicle::copter::{CopterModel, GpsNoise, ModelConfig, Wind};
use foxhunt_vehicle::mode::arducopter;
use foxhunt_vehicle::{
    Autopilot, FenceConfig, FenceGuard, FlightMode, HoldReason, Output, Plan, Supervisor, SupervisorConfig,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const HUNTS: u64 = 1000;
const MAX_TIME_S: f64 = 120.0;
const TICK_S: f64 = 0.1;
/// Ticks per planning period (1 s) and per heartbeat.
const TICKS_PER_S: u64 = 10;
const GUIDED: FlightMode = FlightMode { autopilot: Autopilot::ArduPilot, custom_mode: arducopter::GUIDED };

/// What one hunt did to the fence.
#[derive(Debug, Default)]
struct Tally {
    /// Velocity commands that went out, each checked against the fix it was based on.
    commands: u64,
    /// Of those, sent with the reported position outside the fence (back-in commands).
    from_outside: u64,
    /// Of those from inside, cut by the guard (the planner wanted more, outwards).
    clipped: u64,
    /// The farthest the aircraft really was beyond the fence, m.
    worst_excursion_m: f64,
}

/// How far `p` is outside `fence` (0 inside), and the nearest point of the fence.
fn outside(fence: &Geofence, p: Ne) -> (f64, Ne) {
    let (sw, ne) = (fence.south_west, fence.north_east);
    let nearest = Ne::new(p.north_m.clamp(sw.north_m, ne.north_m), p.east_m.clamp(sw.east_m, ne.east_m));
    (p.distance_m(nearest), nearest)
}

fn hunt(seed: u64) -> Tally {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let config = HuntConfig { max_time_s: MAX_TIME_S, threshold: 1.0, ..HuntConfig::preset(Preset::Paper) };
    assert_eq!(config.geofence(), None, "the planner must not help: the guard has to do the work");
    let mut hunt = Hunt::new(&config).expect("paper preset");
    let area_m = config.area_m;
    let target = if rng.random_bool(0.5) {
        // Outside the area by up to 150 m, on a random side.
        let along = rng.random_range(0.0..area_m);
        let beyond = rng.random_range(1.0..150.0);
        match rng.random_range(0..4) {
            0 => Ne::new(area_m + beyond, along),
            1 => Ne::new(-beyond, along),
            2 => Ne::new(along, area_m + beyond),
            _ => Ne::new(along, -beyond),
        }
    } else {
        Ne::new(rng.random_range(0.0..area_m), rng.random_range(0.0..area_m))
    };
    let wind = Wind::new(rng.random_range(0.0..5.0), rng.random_range(0.0..360.0));
    let model = ModelConfig { wind, gps: GpsNoise::new(1.5), ..ModelConfig::default() };
    // Handed over anywhere in the area, facing anywhere.
    let start = Pose::new(
        Ne::new(rng.random_range(0.0..area_m), rng.random_range(0.0..area_m)),
        rng.random_range(0.0..360.0),
    );
    let mut copter = CopterModel::new(model, start, 10.0, &mut rng).expect("copter");
    let area = Geofence::new(Ne::new(0.0, 0.0), Ne::new(area_m, area_m));
    let guard = FenceGuard::new(area, &FenceConfig::default()).expect("fence");
    let fence = guard.fence();
    let mut supervisor = Supervisor::new(SupervisorConfig::default(), guard).expect("supervisor");

    let mut tally = Tally::default();
    let mut planned = None;
    let mut verdict_at_s = None;
    for tick in 0..=(MAX_TIME_S as u64 + 2) * TICKS_PER_S {
        let t = tick as f64 * TICK_S;
        if tick > 0 {
            copter.step(TICK_S, &mut rng);
        }
        let truth = copter.true_state();
        tally.worst_excursion_m = tally.worst_excursion_m.max(outside(&fence, truth.pos_ne).0);
        let fix = copter.reported_fix(&mut rng);
        supervisor.on_fix(t, fix.pos_ne);
        if tick % TICKS_PER_S == 0 {
            supervisor.on_heartbeat(t, GUIDED);
            if verdict_at_s.is_none() {
                let obs = hunt.sensor().sample(&truth.pose(), target, &mut rng);
                let step = hunt.step(t, &fix.pose(), Some(&obs), &mut rng);
                let plan = match (step.verdict, step.command) {
                    (None, Command::Move(action)) => Plan::Command(action),
                    (Some(v), Command::Hold) => {
                        verdict_at_s = Some(t);
                        Plan::Hold(match v {
                            Verdict::Located => HoldReason::Located,
                            Verdict::Outside => HoldReason::Outside,
                            Verdict::Capped => HoldReason::Capped,
                        })
                    }
                    other => panic!("the paper's FOV hunt moves or holds, got {other:?}"),
                };
                planned = match plan {
                    Plan::Command(a) => Some(a.velocity_mps),
                    Plan::Hold(_) => Some(Ne::default()),
                };
                supervisor.on_plan(t, plan);
            }
        }
        // Two seconds of holding after the verdict, then the hunt is over.
        if verdict_at_s.is_some_and(|v| t > v + 2.0) {
            break;
        }
        let (output, _) = supervisor.output(t);
        let Output::Velocity(action) = output else {
            panic!("GUIDED with fresh fixes and a plan, yet {output:?} at {t:.1} s (seed {seed})")
        };
        let (fix_t, pos) = supervisor.last_fix().expect("a fix");
        assert_eq!((fix_t, pos), (t, fix.pos_ne), "judged against this tick's fix");
        let v = action.velocity_mps;
        let (distance_m, nearest) = outside(&fence, pos);
        tally.commands += 1;
        if distance_m == 0.0 {
            let ahead = pos + v * 2.0;
            assert!(fence.contains(ahead), "seed {seed}, {t:.1} s: {pos:?} + 2 s × {v:?} = {ahead:?} leaves");
            if planned.is_some_and(|p: Ne| p.distance_m(v) > 1e-9) {
                tally.clipped += 1;
            }
        } else {
            tally.from_outside += 1;
            assert!(v.dot(nearest - pos) > 0.0, "seed {seed}, {t:.1} s: outside at {pos:?}, sent {v:?}");
        }
        copter.set_velocity_command(action.into()).expect("a finite command");
    }
    tally
}

#[test]
fn no_command_in_1000_windy_noisy_hunts_would_leave_the_fence() {
    // Two halves on the machine's two cores.
    let tallies: Vec<(u64, Tally)> = std::thread::scope(|scope| {
        let halves: Vec<_> = [0..HUNTS / 2, HUNTS / 2..HUNTS]
            .into_iter()
            .map(|seeds| scope.spawn(move || seeds.map(|seed| (seed, hunt(seed))).collect::<Vec<_>>()))
            .collect();
        halves.into_iter().flat_map(|h| h.join().expect("a hunt failed")).collect()
    });
    let commands: u64 = tallies.iter().map(|(_, t)| t.commands).sum();
    let from_outside: u64 = tallies.iter().map(|(_, t)| t.from_outside).sum();
    let clipped: u64 = tallies.iter().map(|(_, t)| t.clipped).sum();
    let reached = tallies.iter().filter(|(_, t)| t.clipped > 0 || t.from_outside > 0).count();
    let (worst_seed, worst) = tallies
        .iter()
        .map(|(seed, t)| (*seed, t.worst_excursion_m))
        .fold((0, 0.0), |a, b| if b.1 > a.1 { b } else { a });
    let crossed = tallies.iter().filter(|(_, t)| t.worst_excursion_m > 0.0).count();
    println!(
        "{} hunts, {commands} commands checked: {clipped} clipped at the fence and {from_outside} sent \
         from outside it, in {reached} hunts",
        tallies.len()
    );
    println!(
        "the aircraft really crossed the fence in {crossed} hunts, by at most {worst:.2} m (seed {worst_seed})"
    );
    assert_eq!(tallies.len() as u64, HUNTS);
    // Each hunt commands for its whole 120 s (and 2 s of hold), at 10 Hz.
    let per_hunt = (MAX_TIME_S as u64 + 2) * TICKS_PER_S + 1;
    assert!(commands > HUNTS * (per_hunt - 20) && commands <= HUNTS * per_hunt, "{commands}");
    // The fence was really tested: dozens of hunts ran into it, some were blown or misreported out.
    assert!(
        reached >= 50 && clipped >= 5_000 && from_outside >= 500,
        "{reached} hunts, {clipped}, {from_outside}"
    );
    // Wind and GPS error make some excursion unavoidable; the guard keeps it to the GPS error's size.
    assert!(worst < 5.0, "the aircraft went {worst:.2} m beyond the fence (seed {worst_seed})");
}
