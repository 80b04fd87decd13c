//! The simulated copter's dynamics: limits, the GUIDED setpoint timeout, wind, GPS noise, determinism.

use foxhunt_core::{Ne, Pose};
use foxhunt_vehicle::copter::{CopterModel, GpsNoise, ModelConfig, VelocityCommand, Wind, YawCommand};
use proptest::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

const DT_S: f64 = 0.02;

fn airborne(config: ModelConfig, seed: u64) -> (CopterModel, ChaCha8Rng) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let model = CopterModel::new(config, Pose::new(Ne::default(), 0.0), 10.0, &mut rng).unwrap();
    (model, rng)
}

fn windy(speed_mps: f64, from_deg: f64) -> ModelConfig {
    ModelConfig { wind: Wind::new(speed_mps, from_deg), ..ModelConfig::default() }
}

/// Flies `command` for `seconds`, re-sent at 5 Hz as the link does, returning the true velocity after
/// each 20 ms step.
fn fly(model: &mut CopterModel, rng: &mut ChaCha8Rng, command: VelocityCommand, seconds: f64) -> Vec<Ne> {
    (0..(seconds / DT_S).round() as usize)
        .map(|i| {
            if i % 10 == 0 {
                model.set_velocity_command(command).unwrap();
            }
            model.step(DT_S, rng);
            model.true_state().vel_ne_mps
        })
        .collect()
}

#[test]
fn reaches_the_commanded_velocity_at_the_acceleration_limit() {
    let (mut m, mut rng) = airborne(ModelConfig::default(), 1);
    let v = fly(&mut m, &mut rng, VelocityCommand::level(Ne::new(4.0, -3.0), 0.0), 2.5);
    // 5 m/s at 3 m/s² takes 1.67 s: not there at 1.5 s, there (exactly, in calm air) at 1.7 s.
    assert!(v[74].norm_m() < 4.6, "{:?}", v[74]);
    let at_1_7 = v[84];
    assert!((at_1_7.north_m - 4.0).abs() < 1e-6 && (at_1_7.east_m + 3.0).abs() < 1e-6, "{at_1_7:?}");
    // Distance flown: v·t less the ramp's lag v²/(2a).
    let s = m.true_state();
    let expected = 5.0 * 2.5 - 25.0 / 6.0;
    assert!((s.pos_ne.norm_m() - expected).abs() < 0.05, "{:?} vs {expected}", s.pos_ne);
    assert!((s.alt_m - 10.0).abs() < 1e-9 && !s.landed);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]
    /// In calm air no sequence of commands makes the copter accelerate faster than 3 m/s², exceed
    /// its speed limit or yaw faster than 90°/s.
    #[test]
    fn limits_hold_for_any_command_sequence(
        commands in prop::collection::vec(
            (-15.0f64..15.0, -15.0f64..15.0, -300.0f64..300.0, 0.1f64..2.0), 1..12)
    ) {
        let (mut m, mut rng) = airborne(ModelConfig::default(), 2);
        let mut prev = m.true_state();
        let mut steps = 0;
        for (north, east, yaw_rate, seconds) in commands {
            m.set_velocity_command(VelocityCommand::level(Ne::new(north, east), yaw_rate)).unwrap();
            for _ in 0..(seconds / DT_S) as usize {
                m.step(DT_S, &mut rng);
                let s = m.true_state();
                let accel = (s.vel_ne_mps - prev.vel_ne_mps).norm_m() / DT_S;
                prop_assert!(accel <= 3.0 + 1e-6, "accel {accel}");
                prop_assert!(s.vel_ne_mps.norm_m() <= 10.0 + 1e-6);
                prop_assert!(s.yaw_rate_deg_s.abs() <= 90.0 + 1e-9, "yaw rate {}", s.yaw_rate_deg_s);
                prev = s;
                steps += 1;
            }
        }
        prop_assert!(steps > 0);
    }
}

#[test]
fn yaw_rate_saturates_at_the_limit_and_heading_commands_take_the_short_way() {
    let (mut m, mut rng) = airborne(ModelConfig::default(), 3);
    fly(&mut m, &mut rng, VelocityCommand::level(Ne::default(), 200.0), 2.0);
    let s = m.true_state();
    assert!((s.yaw_rate_deg_s - 90.0).abs() < 1e-9, "{}", s.yaw_rate_deg_s);
    // 0.5 s at 180°/s² to reach 90°/s (22.5°), then 1.5 s at 90°/s (135°).
    assert!((s.heading_deg - 157.5).abs() < 1.0, "{}", s.heading_deg);

    let (mut m, mut rng) = airborne(ModelConfig::default(), 3);
    let to_west = VelocityCommand {
        velocity_ne_mps: Ne::default(),
        climb_mps: 0.0,
        yaw: YawCommand::Heading { heading_deg: 300.0 },
    };
    fly(&mut m, &mut rng, to_west, 0.5);
    assert!(m.true_state().yaw_rate_deg_s < 0.0, "turns left, the short way to 300° from 0°");
    fly(&mut m, &mut rng, to_west, 3.0);
    let s = m.true_state();
    assert!((s.heading_deg - 300.0).abs() < 0.5 && s.yaw_rate_deg_s.abs() < 1.0, "{s:?}");
}

#[test]
fn a_setpoint_older_than_3_s_brakes_to_a_stop() {
    let (mut m, mut rng) = airborne(ModelConfig::default(), 4);
    m.set_velocity_command(VelocityCommand::level(Ne::new(0.0, 4.0), 20.0)).unwrap();
    let v: Vec<Ne> = (0..300)
        .map(|_| {
            m.step(DT_S, &mut rng);
            m.true_state().vel_ne_mps
        })
        .collect();
    let speed = |i: usize| v[i].norm_m();
    // Still flying at 2.9 s; braking at 3 m/s² from 4 m/s takes 1.33 s after 3 s.
    assert!((speed(144) - 4.0).abs() < 1e-6, "{}", speed(144));
    assert!(speed(160) < 3.5, "braking by 3.2 s: {}", speed(160));
    assert!(speed(299) < 1e-6, "stopped: {}", speed(299));
    assert_eq!(m.true_state().yaw_rate_deg_s, 0.0, "and stopped turning");
    let stopped_at = m.true_state().pos_ne;
    fly_without_commands(&mut m, &mut rng, 2.0);
    assert!(m.true_state().pos_ne.distance_m(stopped_at) < 1e-6);

    // Re-sent, the same setpoint never times out.
    let (mut m, mut rng) = airborne(ModelConfig::default(), 4);
    fly(&mut m, &mut rng, VelocityCommand::level(Ne::new(0.0, 4.0), 0.0), 10.0);
    assert!((m.true_state().vel_ne_mps.east_m - 4.0).abs() < 1e-6);
}

fn fly_without_commands(m: &mut CopterModel, rng: &mut ChaCha8Rng, seconds: f64) {
    for _ in 0..(seconds / DT_S).round() as usize {
        m.step(DT_S, rng);
    }
}

#[test]
fn wind_pushes_the_copter_off_its_course_for_a_while_and_the_loop_takes_it_back() {
    // A square course flown by velocity in 5 m/s wind from the west, against the same course in calm
    // air (which follows the shaped reference exactly).
    let course = [Ne::new(5.0, 0.0), Ne::new(0.0, 5.0), Ne::new(-5.0, 0.0), Ne::new(0.0, -5.0)];
    let run = |config: ModelConfig| {
        let (mut m, mut rng) = airborne(config, 5);
        let mut states = Vec::new();
        for v in course.iter().cycle().take(8) {
            for i in 0..250 {
                if i % 10 == 0 {
                    m.set_velocity_command(VelocityCommand::level(*v, 0.0)).unwrap();
                }
                m.step(DT_S, &mut rng);
                states.push(m.true_state());
            }
        }
        states
    };
    let calm = run(ModelConfig::default());
    let deviation = |config: ModelConfig| {
        let flown = run(config);
        assert_eq!(flown.len(), 8 * 250);
        let drift: Vec<f64> = calm.iter().zip(&flown).map(|(a, b)| a.pos_ne.distance_m(b.pos_ne)).collect();
        let vel_error: Vec<f64> =
            calm.iter().zip(&flown).map(|(a, b)| (a.vel_ne_mps - b.vel_ne_mps).norm_m()).collect();
        (drift, vel_error)
    };

    // Steady wind: each turn changes the drag the loop must lean against. The error is largest while
    // turning and has mostly died out by the leg's last second.
    let (drift, vel_error) = deviation(ModelConfig {
        wind: Wind { gust_sd_mps: 0.0, ..Wind::new(5.0, 270.0) },
        ..ModelConfig::default()
    });
    let (mut after_turn, mut leg_end) = (0.0, 0.0);
    for leg in vel_error.chunks(250).skip(1) {
        after_turn += leg[..125].iter().sum::<f64>() / 125.0 / 7.0;
        leg_end += leg[200..].iter().sum::<f64>() / 50.0 / 7.0;
    }
    assert!(
        after_turn > 0.05 && leg_end < 0.4 * after_turn,
        "{after_turn} after turns, {leg_end} at leg ends"
    );
    let max_drift = drift.iter().cloned().fold(0.0, f64::max);
    assert!(max_drift > 0.3 && max_drift < 5.0, "{max_drift}");

    // Gusty: drift of metres, not tens, and the velocity stays close.
    let (drift, vel_error) = deviation(windy(5.0, 270.0));
    let max_drift = drift.iter().cloned().fold(0.0, f64::max);
    assert!(max_drift > 0.3 && max_drift < 5.0, "{max_drift}");
    let mean_error = vel_error.iter().sum::<f64>() / vel_error.len() as f64;
    assert!(mean_error < 0.5, "{mean_error}");
}

#[test]
fn steady_wind_is_rejected_completely_and_a_level_copter_drifts_downwind() {
    let steady = Wind { gust_sd_mps: 0.0, ..Wind::new(5.0, 90.0) };
    let (mut m, mut rng) = airborne(ModelConfig { wind: steady, ..ModelConfig::default() }, 6);
    let (mut calm, mut calm_rng) = airborne(ModelConfig::default(), 6);
    // Trimmed for the wind at the start: hovering, it stays put.
    fly_without_commands(&mut m, &mut rng, 5.0);
    assert!(m.true_state().pos_ne.norm_m() < 1e-6, "{:?}", m.true_state().pos_ne);
    // Flying into the wind changes the drag the loop must lean against: a transient, then none.
    let command = VelocityCommand::level(Ne::new(0.0, 5.0), 0.0);
    let v = fly(&mut m, &mut rng, command, 15.0);
    let v_calm = fly(&mut calm, &mut calm_rng, command, 15.0);
    let peak = v.iter().zip(&v_calm).map(|(a, b)| (*a - *b).norm_m()).fold(0.0, f64::max);
    assert!(peak > 0.2 && peak < 2.0, "peak velocity error {peak}");
    assert!((*v.last().unwrap() - Ne::new(0.0, 5.0)).norm_m() < 0.01, "{:?}", v.last());

    // Level attitude, no position control: the air takes it west (the wind is from the east).
    m.level();
    fly_without_commands(&mut m, &mut rng, 30.0);
    let s = m.true_state();
    assert!(s.vel_ne_mps.east_m < -4.0 && s.vel_ne_mps.north_m.abs() < 0.1, "{:?}", s.vel_ne_mps);
}

#[test]
fn holding_a_position_in_gusty_wind_stays_within_a_couple_of_metres() {
    let (mut m, mut rng) = airborne(windy(5.0, 45.0), 7);
    m.hold_position();
    let mut worst: f64 = 0.0;
    for _ in 0..3000 {
        m.step(DT_S, &mut rng);
        worst = worst.max(m.true_state().pos_ne.norm_m());
    }
    assert!(worst > 0.05 && worst < 2.5, "{worst}");
}

#[test]
fn gps_noise_has_the_configured_sd_and_wanders() {
    let config = ModelConfig { gps: GpsNoise::new(2.0), ..ModelConfig::default() };
    let (mut m, mut rng) = airborne(config, 8);
    m.set_velocity_command(VelocityCommand::level(Ne::new(1.0, 0.0), 0.0)).unwrap();
    let mut errors = Vec::new();
    for i in 0..200_000 {
        m.step(DT_S, &mut rng);
        if i % 5 == 0 {
            m.set_velocity_command(VelocityCommand::level(Ne::new(1.0, 0.0), 0.0)).unwrap();
            let fix = m.reported_fix(&mut rng);
            errors.push(fix.pos_ne - m.true_state().pos_ne);
        }
    }
    let n = errors.len() as f64;
    let sd_north = (errors.iter().map(|e| e.north_m * e.north_m).sum::<f64>() / n).sqrt();
    let sd_east = (errors.iter().map(|e| e.east_m * e.east_m).sum::<f64>() / n).sqrt();
    assert!((sd_north - 2.0).abs() < 0.2 && (sd_east - 2.0).abs() < 0.2, "{sd_north} {sd_east}");
    // Consecutive fixes 0.1 s apart share most of their error (80% of the variance wanders).
    let lag1 =
        errors.windows(2).map(|w| w[0].north_m * w[1].north_m).sum::<f64>() / (n * sd_north * sd_north);
    assert!(lag1 > 0.7 && lag1 < 0.85, "{lag1}");
    // Only the report is noisy: the copter flew its 1 m/s straight north.
    let s = m.true_state();
    assert!(s.pos_ne.east_m.abs() < 1e-6, "{:?}", s.pos_ne);

    let (m, mut rng) = airborne(ModelConfig::default(), 8);
    assert_eq!(m.reported_fix(&mut rng).pos_ne, m.true_state().pos_ne);
}

#[test]
fn same_seed_same_flight_different_seed_different_flight() {
    let config = ModelConfig { gps: GpsNoise::new(1.5), ..windy(6.0, 200.0) };
    let run = |seed| {
        let (mut m, mut rng) = airborne(config, seed);
        let mut out = Vec::new();
        for k in 0..30 {
            m.set_velocity_command(VelocityCommand::level(Ne::unit(k as f64 * 40.0) * 3.0, 10.0)).unwrap();
            m.step(1.0, &mut rng);
            out.push((m.true_state(), m.reported_fix(&mut rng)));
        }
        out
    };
    assert_eq!(run(11), run(11));
    assert_ne!(run(11), run(12));
}

#[test]
fn on_the_ground_it_moves_only_to_take_off_and_land_comes_back_down() {
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let mut m = CopterModel::new(windy(5.0, 0.0), Pose::new(Ne::new(3.0, 4.0), 90.0), 0.0, &mut rng).unwrap();
    assert!(m.true_state().landed);
    fly(&mut m, &mut rng, VelocityCommand::level(Ne::new(5.0, 0.0), 30.0), 3.0);
    let s = m.true_state();
    assert!(s.landed && s.pos_ne == Ne::new(3.0, 4.0) && s.heading_deg == 90.0, "{s:?}");

    m.fly_to(Ne::new(3.0, 4.0), 10.0).unwrap();
    fly_without_commands(&mut m, &mut rng, 12.0);
    let s = m.true_state();
    assert!(!s.landed && (s.alt_m - 10.0).abs() < 0.1, "{s:?}");
    assert!(s.climb_mps.abs() < 0.1);

    m.land();
    fly_without_commands(&mut m, &mut rng, 10.0);
    let s = m.true_state();
    assert!(!s.landed && s.alt_m > 4.0, "0.5 m/s below 10 m: {s:?}");
    fly_without_commands(&mut m, &mut rng, 20.0);
    let s = m.true_state();
    assert!(s.landed && s.alt_m == 0.0, "{s:?}");
    assert!(s.pos_ne.distance_m(Ne::new(3.0, 4.0)) < 1.5, "landed near where LAND began: {s:?}");
}

#[test]
fn bad_input_is_refused_not_flown() {
    let (mut m, mut rng) = airborne(ModelConfig::default(), 10);
    assert!(m.set_velocity_command(VelocityCommand::level(Ne::new(f64::NAN, 0.0), 0.0)).is_err());
    assert!(m.fly_to(Ne::default(), -1.0).is_err());
    m.step(f64::INFINITY, &mut rng);
    m.step(-1.0, &mut rng);
    fly_without_commands(&mut m, &mut rng, 1.0);
    let s = m.true_state();
    assert!(s.pos_ne.norm_m() < 1e-9 && s.alt_m == 10.0, "{s:?}");
    let bad = CopterModel::new(ModelConfig::default(), Pose::new(Ne::default(), 0.0), -2.0, &mut rng);
    assert_eq!(bad.unwrap_err().name, "alt-m");
}
