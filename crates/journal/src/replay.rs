//! Replay: the recorded poses and observations fed through `Hunt::step` again, the loop every other
//! adapter runs. With the recorded configuration and seed it reproduces every recorded decision
//! exactly; with another configuration it says what that hunt would have concluded on the same
//! flight (the poses stay as flown: a different plan cannot be re-flown).

use foxhunt_core::{Command, ConfigError, Hunt, HuntConfig, Observation, Verdict};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::reader::Journal;
use crate::schema::{BeliefStats, FilterState, Tick};

/// One replayed step.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayedTick {
    pub tick: u64,
    pub t_s: f64,
    pub verdict: Option<Verdict>,
    pub command: Command,
    pub belief: BeliefStats,
    pub filter: FilterState,
}

/// A replayed hunt: its steps up to its verdict (or to the journal's last tick), and the hunt itself
/// (its final belief).
pub struct Replay {
    pub ticks: Vec<ReplayedTick>,
    pub hunt: Hunt,
}

impl Replay {
    /// The replayed hunt's verdict, if it reached one within the recorded flight.
    pub fn verdict(&self) -> Option<Verdict> {
        self.ticks.last().and_then(|t| t.verdict)
    }
}

/// Replays `journal` under `config` (its own `header.hunt` to reproduce it), with the recorded seed.
/// Under the recorded sensor each tick's recorded observation goes in; under another, the one that
/// sensor takes from the recorded front-minus-rear difference (`SensorModel::observation_from_difference`):
/// the bit from a soft flight, say.
pub fn replay(journal: &Journal, config: &HuntConfig) -> Result<Replay, ConfigError> {
    replay_each(journal, config, |_, _, _| {})
}

/// As [`replay`], calling `each` after every step with the recorded tick, the replayed one, and the
/// hunt as it then is (its belief): what the live map's replay shows.
pub fn replay_each(
    journal: &Journal,
    config: &HuntConfig,
    mut each: impl FnMut(&Tick, &ReplayedTick, &Hunt),
) -> Result<Replay, ConfigError> {
    let mut hunt = Hunt::new(config)?;
    let same_sensor = config.sensor == journal.header.hunt.sensor;
    let mut rng = ChaCha8Rng::seed_from_u64(journal.header.seed);
    let mut ticks = Vec::new();
    for t in journal.ticks() {
        let observation = if same_sensor {
            t.observation
        } else {
            difference(t).and_then(|d| hunt.sensor().observation_from_difference(d))
        };
        let step = hunt.step(t.t_s, &t.pose, observation.as_ref(), &mut rng);
        let replayed = ReplayedTick {
            tick: t.tick,
            t_s: t.t_s,
            verdict: step.verdict,
            command: step.command,
            belief: BeliefStats::of(hunt.belief()),
            filter: FilterState::of(&hunt),
        };
        each(t, &replayed, &hunt);
        ticks.push(replayed);
        if step.verdict.is_some() {
            break;
        }
    }
    Ok(Replay { ticks, hunt })
}

/// The tick's usable front-minus-rear difference: the radio's when it gave an observation, or a soft
/// observation's own (a simulated journal has no radio).
fn difference(t: &Tick) -> Option<f64> {
    match (&t.radio, &t.observation) {
        (Some(r), _) if r.reason.is_none() => r.diff_db,
        (None, Some(Observation::Soft { diff_db, .. })) => Some(*diff_db),
        _ => None,
    }
}

/// The first tick where a replay differs from the journal, described; `None` if every recorded tick
/// was reproduced exactly (max-norm, estimate, 95% area, command and verdict).
pub fn first_difference(journal: &Journal, replayed: &Replay) -> Option<String> {
    let recorded: Vec<_> = journal.ticks().collect();
    if recorded.len() != replayed.ticks.len() {
        return Some(format!(
            "the journal has {} ticks, the replay {} (it concluded {})",
            recorded.len(),
            replayed.ticks.len(),
            replayed.verdict().map_or("later", |v| v.name())
        ));
    }
    recorded.iter().zip(&replayed.ticks).find_map(|(a, b)| {
        let same = a.belief == b.belief && a.command == b.command && a.verdict == b.verdict;
        (!same).then(|| {
            format!(
                "tick {}: recorded {:?} / {:?} / max-norm {}, replayed {:?} / {:?} / max-norm {}",
                a.tick, a.command, a.verdict, a.belief.max_norm, b.command, b.verdict, b.belief.max_norm
            )
        })
    })
}
