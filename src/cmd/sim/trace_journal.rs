//! `sim trace --journal DIR`: each hunt of the trace written as a journal (`DIR/ib`, `DIR/fov`,
//! `DIR/rfb`), its ticks as the Monte Carlo runner stepped them, the true transmitter and the world in
//! the header (no geodetic origin: the simulation has none), so `analyze` and `replay` read it as they
//! read a flight's.

use std::path::{Path, PathBuf};

use anyhow::Context;
use foxhunt_core::{Hunt, Observation, Pose, SensorKind, Step};
use foxhunt_journal::{
    BeliefStats, End, FilterState, Header, JOURNAL_FILE, JournalWriter, Record, SecondEnd, Snapshot, Source,
    Tick, Truth, WriteError,
};
use foxhunt_sim::runner::Observer;
use foxhunt_sim::studies::TraceRun;

use crate::cmd::fly::log::new_header;

/// A journal written step by step. The runner's observer cannot fail, so the first write error is
/// kept and reported by `finish`.
pub struct TraceJournal {
    writer: JournalWriter,
    ticks: u64,
    error: Option<WriteError>,
}

impl TraceJournal {
    /// Creates `dir/<sensor>/journal.jsonl` for one hunt of the trace (replacing the last trace's)
    /// and writes its header.
    pub fn create(dir: &Path, run: &TraceRun<'_>, seed: u64) -> anyhow::Result<Self> {
        let hunt = &run.scenario.config.hunt;
        let folder = dir.join(hunt.sensor.name());
        let old = folder.join(JOURNAL_FILE);
        if old.exists() {
            std::fs::remove_file(&old).with_context(|| format!("removing {}", old.display()))?;
        }
        let world = &run.scenario.config.truth;
        // Only what drew this hunt's observations: the cone model's rate for the FOV bit, the
        // difference's σ when the bit comes from the antenna model; bearings use neither.
        let fov = hunt.sensor == SensorKind::Fov;
        let header = Header {
            truth: Some(Truth {
                tx_ne: run.target,
                mistake_rate: world.mistake_rate.filter(|_| fov && !world.antenna_world),
                soft_sd_db: world.soft_sd_db.filter(|_| fov && world.antenna_world),
                second_tx_ne: None,
            }),
            ..new_header(Source::Sim, hunt, seed)?
        };
        let writer = JournalWriter::create(&folder, &header)?;
        Ok(Self { writer, ticks: 0, error: None })
    }

    fn write(
        &mut self,
        time_s: f64,
        pose: &Pose,
        obs: &Observation,
        step: &Step,
        hunt: &Hunt,
    ) -> Result<(), WriteError> {
        let tick = self.ticks;
        let filter = FilterState::of(hunt);
        // Once the hunt has gone on to a second transmitter, its belief is the second's and the
        // verdict the first's: the end record holds the first's belief and the second's beside it.
        let belief = hunt.belief();
        self.writer.write(Record::Tick(Box::new(Tick {
            tick,
            t_s: time_s,
            pose: *pose,
            lat_deg: None,
            lon_deg: None,
            radio: None,
            observation: Some(*obs),
            refused: step.refused.as_ref().map(|e| e.to_string()),
            verdict: step.verdict,
            command: step.command,
            belief: BeliefStats::of(belief),
            mode: None,
            filter,
        })))?;
        self.ticks += 1;
        let end = step.verdict;
        if self.ticks.is_multiple_of(u64::from(foxhunt_journal::DEFAULT_SNAPSHOT_EVERY)) || end.is_some() {
            self.writer.write(Record::Snapshot(Snapshot::of(tick, time_s, belief)))?;
        }
        if let Some(verdict) = end {
            let second = filter.first.map(|_| SecondEnd {
                located: hunt.located().len() > 1,
                belief: BeliefStats::of(belief),
                lat_deg: None,
                lon_deg: None,
            });
            self.writer.write(Record::End(End {
                t_s: time_s,
                end: verdict.name().into(),
                belief: filter.first.unwrap_or_else(|| BeliefStats::of(belief)),
                lat_deg: None,
                lon_deg: None,
                claim: hunt.claimed_square(),
                second,
            }))?;
        }
        Ok(())
    }

    /// The journal's path, or the first error met writing it.
    pub fn finish(self) -> anyhow::Result<PathBuf> {
        match self.error {
            Some(e) => Err(e.into()),
            None => Ok(self.writer.path().to_path_buf()),
        }
    }
}

impl Observer for TraceJournal {
    fn on_step(&mut self, time_s: f64, pose: &Pose, obs: &Observation, step: &Step, hunt: &Hunt) {
        if self.error.is_none()
            && let Err(e) = self.write(time_s, pose, obs, step, hunt)
        {
            self.error = Some(e);
        }
    }
}
