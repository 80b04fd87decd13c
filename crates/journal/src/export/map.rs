//! What a map of a hunt shows, whatever the file format: the track flown, the estimate with its 95%
//! region, the search area and the events where they happened. Built from a journal here, or from a
//! finished flight's parts (what `fly` holds when it writes `estimate.geojson`).
//!
//! The 95% region is the circle of `radius95_m` about the estimate (the radius that holds 95% of the
//! belief), as `fly` reports it: one figure a reader can check against the summary line. The credible
//! cells themselves, in their true shape, are in the MCAP export's belief grid.

use foxhunt_core::{Belief, LatLon, LocalFrame, Ne, Square, Verdict};

use super::{ExportError, Format, frame};
use crate::reader::Journal;
use crate::schema::BeliefStats;

/// Points on the 95% circle's polygon.
const CIRCLE_POINTS: usize = 64;

/// The verdict of a journal that stops before its end record (a flight cut short).
pub const UNFINISHED: &str = "unfinished";

/// A hunt laid out for a map, in the local frame with the frame that places it on the Earth.
#[derive(Debug, Clone, PartialEq)]
pub struct HuntMap {
    /// The document's title.
    pub name: String,
    /// Free text shown with the document (where the observations came from, …).
    pub description: String,
    pub frame: LocalFrame,
    /// South-west and north-east corners of the search area.
    pub area: (Ne, Ne),
    /// The sensor model's name.
    pub sensor: String,
    /// The vehicle's positions, tick by tick.
    pub track_ne: Vec<Ne>,
    pub estimate: Option<MapEstimate>,
    /// Two transmitters on one frequency: where the hunt put the second, when it looked for one
    /// (`estimate` is then the first's).
    pub second: Option<MapEstimate>,
    pub events: Vec<MapEvent>,
}

/// Where the hunt put the transmitter.
#[derive(Debug, Clone, PartialEq)]
pub struct MapEstimate {
    /// Centre of the most probable cell, or of the claimed square (`claim_side_m`).
    pub ne: Ne,
    /// Radius about `ne` holding 95% of the belief, m (not finite: the belief is spread too thin).
    pub radius95_m: f64,
    /// The belief's mass in the claim: the most probable cell's, or the claimed square's.
    pub max_norm: f64,
    /// When the hunt claimed a square at a sub-cell offset (the end's `claim`): its side, m; `ne` is
    /// then its centre.
    pub claim_side_m: Option<f64>,
    /// `located`, `outside`, `capped`, `interrupted`, `radio-failed`, or [`UNFINISHED`].
    pub verdict: String,
    /// Only a located hunt claims a position; otherwise this is the most probable cell.
    pub located: bool,
    pub time_s: f64,
}

/// Something that happened, at the vehicle's position then.
#[derive(Debug, Clone, PartialEq)]
pub struct MapEvent {
    pub ne: Ne,
    pub t_s: f64,
    pub kind: String,
    pub text: String,
}

impl HuntMap {
    /// The map of a read journal; `format` names what needs it in the error for a journal that has no
    /// origin (a simulated Monte Carlo run, which is nowhere on the Earth).
    pub fn of_journal(journal: &Journal, format: Format) -> Result<Self, ExportError> {
        let frame = frame(journal)?.ok_or(ExportError::NoOrigin { format })?;
        let header = &journal.header;
        // `HuntConfig::area`: a square with its south-west corner at the local origin.
        let area = (Ne::default(), Ne::new(header.hunt.area_m, header.hunt.area_m));
        let ticks: Vec<_> = journal.ticks().collect();
        let of = |b: &BeliefStats, verdict: &str, located: bool, time_s: f64| MapEstimate {
            ne: b.estimate,
            radius95_m: b.radius95_m,
            max_norm: b.max_norm,
            claim_side_m: None,
            verdict: verdict.to_string(),
            located,
            time_s,
        };
        // A claimed square (schema 1.3) is the estimate: its centre, its mass for the max-norm, and
        // the 95% radius about its centre (as `fly` reports it), from the final snapshot, which the
        // end record follows with the same belief. Without that snapshot the cell's radius widened
        // by the distance between the two centres holds at least as much.
        let final_belief = journal
            .snapshots()
            .last()
            .filter(|s| journal.end().is_some_and(|end| end.claim.is_some() && s.t_s == end.t_s))
            .and_then(|s| Belief::from_weights(s.grid.clone(), s.masses()).ok());
        let claimed = |e: MapEstimate, claim: Option<&Square>| match claim {
            Some(c) => MapEstimate {
                ne: c.centre,
                radius95_m: final_belief.as_ref().map_or(e.radius95_m + e.ne.distance_m(c.centre), |b| {
                    b.radius_containing_m(c.centre, 0.95)
                }),
                max_norm: c.mass,
                claim_side_m: Some(c.side_m),
                ..e
            },
            None => e,
        };
        let (estimate, second) = match (journal.end(), ticks.last()) {
            (Some(end), _) => (
                Some(claimed(
                    of(&end.belief, &end.end, end.end == Verdict::Located.name(), end.t_s),
                    end.claim.as_ref(),
                )),
                end.second.as_ref().map(|s| of(&s.belief, &end.end, s.located, end.t_s)),
            ),
            // Cut short while looking for a second transmitter: the first was located, the second not.
            (None, Some(last)) => match &last.filter.first {
                Some(first) => (
                    Some(of(first, UNFINISHED, true, last.t_s)),
                    Some(of(&last.belief, UNFINISHED, false, last.t_s)),
                ),
                None => {
                    let verdict = last.verdict.map_or(UNFINISHED, |v| v.name());
                    (Some(of(&last.belief, verdict, last.verdict == Some(Verdict::Located), last.t_s)), None)
                }
            },
            (None, None) => (None, None),
        };
        // An event is drawn where the vehicle was at the last tick before it (the first tick's pose for
        // one before any tick); with no tick there is nowhere to draw it.
        let events = journal
            .events()
            .filter_map(|e| {
                let at = ticks.iter().rev().find(|t| t.t_s <= e.t_s).or(ticks.first())?;
                Some(MapEvent { ne: at.pose.pos, t_s: e.t_s, kind: e.kind.clone(), text: e.text.clone() })
            })
            .collect();
        let source = match header.source {
            crate::Source::Fly => "flight",
            crate::Source::Demo => "demo",
            crate::Source::Sim => "simulated hunt",
        };
        let mut description = format!(
            "foxhunt {} (seed {}), journal {}",
            header.foxhunt_version,
            header.seed,
            journal.path.display()
        );
        if let Some(radio) = &header.radio {
            description.push_str(&format!(", radio {radio}"));
        }
        Ok(Self {
            name: format!("foxhunt {source} {}", header.created_utc),
            description,
            frame,
            area,
            sensor: header.hunt.sensor.name().to_string(),
            track_ne: ticks.iter().map(|t| t.pose.pos).collect(),
            estimate,
            second,
            events,
        })
    }

    /// The estimates to draw, each with its name: the one transmitter's, or with a second the first's
    /// and the second's. Only a located one is called an estimate.
    pub fn estimates(&self) -> Vec<(&'static str, &MapEstimate)> {
        fn named<'a>(
            e: &'a MapEstimate,
            yes: &'static str,
            no: &'static str,
        ) -> (&'static str, &'a MapEstimate) {
            (if e.located { yes } else { no }, e)
        }
        match (&self.estimate, &self.second) {
            (Some(first), Some(second)) => vec![
                named(
                    first,
                    "first transmitter estimate",
                    "first transmitter: most probable cell (not a claim)",
                ),
                named(
                    second,
                    "second transmitter estimate",
                    "second transmitter: most probable cell (not a claim)",
                ),
            ],
            (Some(e), None) => vec![named(e, "transmitter estimate", "most probable cell (not a claim)")],
            (None, _) => Vec::new(),
        }
    }

    pub fn place(&self, p: Ne) -> LatLon {
        self.frame.to_lat_lon(p)
    }

    pub fn track(&self) -> Vec<LatLon> {
        self.track_ne.iter().map(|&p| self.place(p)).collect()
    }

    /// The search area's outline, closed (the first corner again at the end), anticlockwise from the
    /// south-west corner as GeoJSON wants an outer ring.
    pub fn area_ring(&self) -> Vec<LatLon> {
        let (lo, hi) = self.area;
        [lo, Ne::new(lo.north_m, hi.east_m), hi, Ne::new(hi.north_m, lo.east_m), lo]
            .iter()
            .map(|&p| self.place(p))
            .collect()
    }

    /// The 95% circle's radius: `radius95_m`, or the area's side when the belief is too spread out
    /// to have one.
    pub fn region95_radius_m(&self, e: &MapEstimate) -> f64 {
        let (lo, hi) = self.area;
        let side_m = (hi.north_m - lo.north_m).max(hi.east_m - lo.east_m);
        if e.radius95_m.is_finite() { e.radius95_m } else { side_m }
    }

    /// The claimed square's outline, closed, anticlockwise, when the hunt claimed one.
    pub fn claim_ring(&self, e: &MapEstimate) -> Option<Vec<LatLon>> {
        let h = e.claim_side_m? / 2.0;
        let corner = |north_m: f64, east_m: f64| self.place(e.ne + Ne::new(north_m, east_m));
        Some(vec![corner(-h, -h), corner(-h, h), corner(h, h), corner(h, -h), corner(-h, -h)])
    }

    /// The 95% circle about the estimate, closed, anticlockwise (headings run clockwise, so the ring
    /// walks them backwards).
    pub fn region95_ring(&self, e: &MapEstimate) -> Vec<LatLon> {
        let radius_m = self.region95_radius_m(e);
        (0..=CIRCLE_POINTS)
            .map(|k| {
                let heading_deg = 360.0 - 360.0 * k as f64 / CIRCLE_POINTS as f64;
                self.place(e.ne + Ne::unit(heading_deg) * radius_m)
            })
            .collect()
    }
}
