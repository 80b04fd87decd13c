//! The virtual transmitter of `--radio sim:tx=LAT,LON`: two synthetic channels whose antennas follow
//! the antenna model, fed the aircraft's telemetry pose, released in real time. It stands in for the
//! dongles in the demo and in rehearsals with a real aircraft. Its world may depart from the model in
//! a known way (`mistake_rate=`: the paper's cone world; `sd_db=`: fading of the difference), drawn
//! per measurement window, so that `foxhunt analyze` can be checked on its journals. A second
//! transmitter on the frequency (`tx2=`) rehearses a hunt for two.

use std::sync::{Arc, Mutex};

use foxhunt_core::antenna::AntennaModel;
use foxhunt_core::{LocalFrame, Pose};
use foxhunt_sdr::sim::{Emission, GainPattern, Scenario, SecondTx};
use foxhunt_sdr::{IqSource, Paced};
use foxhunt_vehicle::Poses;

use super::config::VirtualTx;

/// The virtual radio's sample rate: enough for a carrier and a 20 ms pulse, light on the CPU.
pub const VIRTUAL_RATE_HZ: f64 = 240e3;
/// The virtual transmitter's frequency (a UV-5R in the 70 cm band, as in the paper).
pub const VIRTUAL_TX_HZ: f64 = 432.7e6;

/// The two synthetic channels of a virtual transmitter: antennas whose front-minus-rear difference is
/// the antenna model's m(b), a rear dongle carrying the model's channel offset (which the observer
/// removes), each sample block computed from the aircraft's telemetry pose at that instant, released
/// in real time.
pub fn open(
    tx: &VirtualTx,
    frame: &LocalFrame,
    model: &AntennaModel,
    poses: Poses,
    t0_s: f64,
    window_s: f64,
) -> anyhow::Result<(Box<dyn IqSource>, Box<dyn IqSource>)> {
    let half = |sign: f64| {
        GainPattern::from_points((0..360).map(|b| (b as f64, sign * 0.5 * model.mean_db(b as f64))).collect())
    };
    let emission = match tx.pulse_ms {
        Some(ms) => Emission::Pulsed { pulse_s: ms / 1e3, period_s: tx.period_s, phase_s: 0.25 },
        None => Emission::Continuous,
    };
    let scenario = Arc::new(Scenario {
        tx_pos: frame.to_ne(tx.tx),
        tx_freq_hz: VIRTUAL_TX_HZ,
        snr_db: tx.snr_db,
        emission,
        front_pattern: half(1.0)?,
        rear_pattern: half(-1.0)?,
        dc_spike_db: 10.0,
        seed: tx.seed,
        second: tx.second.map(|s| SecondTx {
            pos: frame.to_ne(s.tx),
            snr_db: s.snr_db,
            offset_hz: s.offset_hz,
        }),
    });
    // Between fixes the pose is interpolated; while telemetry is stale the last one stands.
    let last = Mutex::new(Pose::default());
    let pose_at = move |t_s: f64| -> Pose {
        let mut last = last.lock().unwrap_or_else(|e| e.into_inner());
        if let Ok(p) = poses.pose_at(t0_s + t_s) {
            *last = p;
        }
        *last
    };
    let (front, rear) =
        scenario.pair(Arc::new(pose_at), VIRTUAL_RATE_HZ, VIRTUAL_TX_HZ + 50e3, -model.offset_db);
    // Both channels draw the same world per window (the capture's windows, from the first sample).
    let front = front.with_world(tx.world, window_s)?;
    let rear = rear.with_world(tx.world, window_s)?;
    Ok((Box::new(Paced::new(front)), Box::new(Paced::new(rear))))
}
