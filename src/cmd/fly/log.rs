//! A flight's story, told three times: printed for the operator, written to the journal
//! (`foxhunt_journal`) record by record as it happens, so a crash loses at most the record being
//! written, and published to the live map (`foxhunt_dash`), which never holds the loop up: what the map
//! shows is what the journal holds.

use std::io::Write;

use anyhow::Context;
use foxhunt_core::{Belief, HuntConfig, LocalFrame, Square};
use foxhunt_journal::{BeliefStats, Event, Header, JournalWriter, Radio, Record, Snapshot, Source, Tick};
use foxhunt_sdr::RadioRecord;

/// A journal header for a hunt this build runs now: the schema, this build's version and commit, the
/// time, the configuration with its antenna model resolved, the seed; no origin, truth or radio yet
/// (the caller sets what it knows).
pub fn new_header(source: Source, hunt: &HuntConfig, seed: u64) -> anyhow::Result<Header> {
    Ok(Header {
        schema: foxhunt_journal::SCHEMA,
        source,
        foxhunt_version: env!("CARGO_PKG_VERSION").into(),
        git_commit: option_env!("FOXHUNT_GIT_COMMIT").map(str::to_string),
        created_utc: time::OffsetDateTime::now_utc()
            .format(&time::format_description::well_known::Rfc3339)
            .context("formatting the time")?,
        hunt: hunt.clone(),
        antenna_model: hunt.antenna_model(),
        seed,
        origin: None,
        truth: None,
        radio: None,
        snapshot_every: foxhunt_journal::DEFAULT_SNAPSHOT_EVERY,
    })
}

pub struct FlightLog<'a, W: Write> {
    pub out: &'a mut W,
    journal: JournalWriter,
    frame: LocalFrame,
    /// Link-clock time of the hunt's t = 0: events are stamped on the link's clock.
    t0_s: f64,
    ticks: u64,
    /// A belief snapshot every this many ticks (and at the end).
    snapshot_every: u32,
    dash: Option<foxhunt_dash::Dashboard>,
}

impl<'a, W: Write> FlightLog<'a, W> {
    pub fn new(
        out: &'a mut W,
        journal: JournalWriter,
        frame: LocalFrame,
        t0_s: f64,
        snapshot_every: u32,
        dash: Option<foxhunt_dash::Dashboard>,
    ) -> Self {
        Self { out, journal, frame, t0_s, ticks: 0, snapshot_every: snapshot_every.max(1), dash }
    }

    /// The live map, to keep serving after the flight.
    pub fn take_dash(&mut self) -> Option<foxhunt_dash::Dashboard> {
        self.dash.take()
    }

    /// The vehicle's events: printed, and journalled with their own fields.
    pub fn vehicle_events(&mut self, events: Vec<foxhunt_vehicle::Event>) -> anyhow::Result<()> {
        for event in events {
            writeln!(self.out, "{event}")?;
            let details = serde_json::to_value(&event)?;
            let kind = details.get("event").and_then(|k| k.as_str()).unwrap_or("event").to_string();
            let t_s = (event.time_s - self.t0_s).max(0.0);
            let text = event.to_string();
            if let Some(dash) = &self.dash {
                dash.publish_event(t_s, &kind, &text);
            }
            self.journal.write(Record::Event(Event { t_s, kind, text, details }))?;
        }
        Ok(())
    }

    /// One of the loop's own events (a skipped window, a refused observation, the radio failing).
    pub fn event(&mut self, t_s: f64, kind: &str, text: String) -> anyhow::Result<()> {
        writeln!(self.out, "{text}")?;
        if let Some(dash) = &self.dash {
            dash.publish_event(t_s, kind, text.trim());
        }
        let record = Event { t_s, kind: kind.into(), text, details: serde_json::Value::Null };
        self.journal.write(Record::Event(record))?;
        Ok(())
    }

    /// Journals one step; returns its number. A belief snapshot follows every `snapshot_every`.
    pub fn tick(&mut self, mut tick: Tick, radio: &RadioRecord, belief: &Belief) -> anyhow::Result<u64> {
        let n = self.ticks;
        let ll = self.frame.to_lat_lon(tick.pose.pos);
        tick.tick = n;
        (tick.lat_deg, tick.lon_deg) = (Some(ll.lat_deg), Some(ll.lon_deg));
        tick.radio = Some(Radio {
            front_db: radio.front_db,
            rear_db: radio.rear_db,
            diff_db: radio.diff_db,
            snr_db: radio.snr_db,
            pulse_frames: radio.strength.as_ref().and_then(|s| s.pulse_frames).map(|f| f as u32),
            reason: radio.reason.as_ref().map(|r| r.to_string()),
            out_of_band: radio.out_of_band.as_ref().map(|o| foxhunt_journal::OutOfBand {
                antenna: o.channel.to_string(),
                above_channel_db: o.above_channel_db,
                offset_hz: o.offset_hz,
            }),
        });
        let t_s = tick.t_s;
        if let Some(dash) = &self.dash {
            let stats = tick.belief;
            dash.publish_tick(&crate::cmd::dash::tick_view(
                &tick,
                belief,
                &stats,
                &tick.filter,
                tick.verdict,
                tick.command,
            ));
        }
        self.journal.write(Record::Tick(Box::new(tick)))?;
        self.ticks += 1;
        if self.ticks.is_multiple_of(u64::from(self.snapshot_every)) {
            self.journal.write(Record::Snapshot(Snapshot::of(n, t_s, belief)))?;
        }
        Ok(n)
    }

    /// The end: the final snapshot and the end record; `belief` is the first transmitter's, with the
    /// square the verdict claims (`Hunt::claimed_square`), and `second` the second's belief when the
    /// hunt looked for one, with whether it located it.
    pub fn end(
        &mut self,
        t_s: f64,
        end: &str,
        (belief, claim): (&Belief, Option<Square>),
        second: Option<(&Belief, bool)>,
    ) -> anyhow::Result<()> {
        let stats = BeliefStats::of(belief);
        let ll = self.frame.to_lat_lon(claim.map_or(stats.estimate, |c| c.centre));
        let second = second.map(|(b, located)| {
            let stats = BeliefStats::of(b);
            let ll = self.frame.to_lat_lon(stats.estimate);
            foxhunt_journal::SecondEnd {
                located,
                belief: stats,
                lat_deg: Some(ll.lat_deg),
                lon_deg: Some(ll.lon_deg),
            }
        });
        let last = self.ticks.saturating_sub(1);
        self.journal.write(Record::Snapshot(Snapshot::of(last, t_s, belief)))?;
        if let Some(dash) = &self.dash {
            dash.publish_end(t_s, end, claim.as_ref());
        }
        self.journal.write(Record::End(foxhunt_journal::End {
            t_s,
            end: end.into(),
            belief: stats,
            lat_deg: Some(ll.lat_deg),
            lon_deg: Some(ll.lon_deg),
            claim,
            second,
        }))?;
        Ok(())
    }
}
