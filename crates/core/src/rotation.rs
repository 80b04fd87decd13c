//! Rotation files: the strength seen by each antenna while the vehicle turns in place near a
//! transmitter. The one reader of them: `foxhunt calibrate` fits the antenna model from a rotation, and
//! the synthetic radio (`sim:…?pattern=FILE`) takes its gain patterns from one.
//!
//! CSV with a header row and the columns `antenna` (`front` or `rear`, any case),
//! `relative_bearing_deg` (transmitter bearing minus heading) and `strength` (dB or any dB-like relative
//! unit, the same for both antennas). Columns may come in any order, each once; other columns are
//! ignored; fields are trimmed. Rows of one antenna are in time order; front and rear rows may be
//! interleaved or in two blocks. Every error names the source, and where it has one the line and column.

use std::io::Read;

use crate::antenna::Antenna;
use crate::geometry::wrap_360;

/// One strength reading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// As written in the file (not wrapped), so that the time order of the turn stays visible.
    pub rel_bearing_deg: f64,
    pub strength_db: f64,
}

/// A checked rotation: each antenna's samples in file (time) order, at least [`MIN_SAMPLES`] of them,
/// finite, and covering the whole turn with no gap over [`MAX_GAP_DEG`].
#[derive(Debug, Clone, PartialEq)]
pub struct Rotation {
    source: String,
    front: Vec<Sample>,
    rear: Vec<Sample>,
}

/// Why a rotation was rejected. `line` is the 1-based line in the file.
#[derive(Debug, thiserror::Error)]
pub enum RotationError {
    #[error("{source_name}: cannot read the rotation CSV")]
    Io { source_name: String, source: std::io::Error },
    #[error("{source_name}: empty file; expected a header row naming {}", COLUMNS.join(", "))]
    Empty { source_name: String },
    #[error("{source_name}:{line}: {message}")]
    Csv { source_name: String, line: u64, message: String },
    #[error("{source_name}:1: missing column `{column}` (the header must name {})", COLUMNS.join(", "))]
    MissingColumn { source_name: String, column: &'static str },
    #[error("{source_name}:1: column `{column}` appears more than once in the header")]
    DuplicateColumn { source_name: String, column: &'static str },
    #[error("{source_name}:{line}: column `{column}`: expected {expected}, got `{value}`")]
    BadField { source_name: String, line: u64, column: &'static str, expected: String, value: String },
    #[error(
        "{source_name}: {antenna} sample {index}: expected a bearing within ±{MAX_ABS_BEARING_DEG}° and a \
         strength within ±{MAX_ABS_STRENGTH}, got {rel_bearing_deg}° and {strength_db}"
    )]
    BadSample { source_name: String, antenna: Antenna, index: usize, rel_bearing_deg: f64, strength_db: f64 },
    #[error("{source_name}: the {antenna} antenna has {count} samples; a rotation needs at least {min}")]
    TooFewSamples { source_name: String, antenna: Antenna, count: usize, min: usize },
    #[error(
        "{source_name}: the {antenna} antenna's bearings leave a {gap_deg:.1}° gap after {from_deg:.1}°; \
         a rotation is a full turn with gaps of at most {max_deg}°"
    )]
    Coverage { source_name: String, antenna: Antenna, gap_deg: f64, from_deg: f64, max_deg: f64 },
}

/// Fewest samples per antenna: a full turn with gaps of at most [`MAX_GAP_DEG`] needs 12, and the
/// Fourier fit needs several points per harmonic.
pub const MIN_SAMPLES: usize = 12;
/// Largest gap between consecutive bearings (wrapped and sorted, around the circle) of one antenna:
/// interpolating a pattern and fitting its harmonics both need the whole turn covered.
pub const MAX_GAP_DEG: f64 = 30.0;
/// Largest |bearing| as written: two turns either way leave the time order visible, larger values are
/// a wrong column or a wrong unit.
pub const MAX_ABS_BEARING_DEG: f64 = 720.0;
/// Largest |strength|: dBm, dBFS and raw RSSI counts all fit; beyond, differences of strengths would
/// leave the range an antenna model can hold ([`crate::antenna::MAX_ABS_DB`]).
pub const MAX_ABS_STRENGTH: f64 = 1000.0;

/// The columns, in the order `parse_csv` looks them up.
const COLUMNS: [&str; 3] = ["antenna", "relative_bearing_deg", "strength"];
/// Most characters of a bad field quoted back in a message.
const QUOTED_CHARS: usize = 40;

impl Rotation {
    /// Checks the samples of a turn: finite, within range, enough of them, and covering the turn.
    /// `source` names the rotation in messages and in the calibration report.
    pub fn new(source: &str, front: Vec<Sample>, rear: Vec<Sample>) -> Result<Self, RotationError> {
        for (antenna, samples) in [(Antenna::Front, &front), (Antenna::Rear, &rear)] {
            if samples.len() < MIN_SAMPLES {
                return Err(RotationError::TooFewSamples {
                    source_name: source.to_string(),
                    antenna,
                    count: samples.len(),
                    min: MIN_SAMPLES,
                });
            }
            let out_of_range = |s: &Sample| {
                !(s.rel_bearing_deg.abs() <= MAX_ABS_BEARING_DEG && s.strength_db.abs() <= MAX_ABS_STRENGTH)
            };
            // A file's samples were checked field by field, with lines; this catches samples made in code.
            if let Some((index, sample)) = samples.iter().enumerate().find(|(_, s)| out_of_range(s)) {
                return Err(RotationError::BadSample {
                    source_name: source.to_string(),
                    antenna,
                    index,
                    rel_bearing_deg: sample.rel_bearing_deg,
                    strength_db: sample.strength_db,
                });
            }
            check_coverage(source, antenna, samples)?;
        }
        Ok(Self { source: source.to_string(), front, rear })
    }

    /// Where it came from (usually the file path).
    pub fn source(&self) -> &str {
        &self.source
    }

    pub fn front(&self) -> &[Sample] {
        &self.front
    }

    pub fn rear(&self) -> &[Sample] {
        &self.rear
    }

    pub fn samples(&self, antenna: Antenna) -> &[Sample] {
        match antenna {
            Antenna::Front => &self.front,
            Antenna::Rear => &self.rear,
        }
    }
}

/// The largest gap between consecutive wrapped bearings, around the circle, must be at most
/// [`MAX_GAP_DEG`]; all readings at one bearing leave a 360° gap.
fn check_coverage(source: &str, antenna: Antenna, samples: &[Sample]) -> Result<(), RotationError> {
    let mut bearings: Vec<f64> = samples.iter().map(|s| wrap_360(s.rel_bearing_deg)).collect();
    bearings.sort_by(f64::total_cmp);
    let Some(&first) = bearings.first() else { return Ok(()) };
    let nexts = bearings.iter().skip(1).copied().chain(std::iter::once(first + 360.0));
    for (&bearing, next) in bearings.iter().zip(nexts) {
        if next - bearing > MAX_GAP_DEG {
            return Err(RotationError::Coverage {
                source_name: source.to_string(),
                antenna,
                gap_deg: next - bearing,
                from_deg: bearing,
                max_deg: MAX_GAP_DEG,
            });
        }
    }
    Ok(())
}

/// A field as quoted in a message: control characters escaped, at most [`QUOTED_CHARS`] characters.
fn quoted(value: &str) -> String {
    let mut text: String = value.chars().take(QUOTED_CHARS).flat_map(char::escape_debug).collect();
    if value.chars().nth(QUOTED_CHARS).is_some() {
        text.push('…');
    }
    text
}

/// The csv crate's error as a located message.
fn csv_error(source_name: &str, err: csv::Error) -> RotationError {
    let line = err.position().map_or(0, csv::Position::line);
    let message = match err.kind() {
        csv::ErrorKind::UnequalLengths { expected_len, len, .. } => {
            format!("expected {expected_len} fields as in the header, found {len}")
        }
        csv::ErrorKind::Utf8 { err, .. } => format!("field {} is not valid UTF-8", err.field() + 1),
        _ => err.to_string(),
    };
    match err.into_kind() {
        csv::ErrorKind::Io(source) => RotationError::Io { source_name: source_name.to_string(), source },
        _ => RotationError::Csv { source_name: source_name.to_string(), line, message },
    }
}

/// Parses and checks a rotation CSV. `source_name` (usually the file path) begins every error message.
pub fn parse_csv(reader: impl Read, source_name: &str) -> Result<Rotation, RotationError> {
    let mut csv_reader = csv::ReaderBuilder::new().trim(csv::Trim::All).from_reader(reader);
    let headers = csv_reader.headers().map_err(|e| csv_error(source_name, e))?.clone();
    if headers.iter().all(str::is_empty) {
        return Err(RotationError::Empty { source_name: source_name.to_string() });
    }
    let mut index = [0usize; 3];
    for (slot, column) in index.iter_mut().zip(COLUMNS) {
        let mut found = headers.iter().enumerate().filter(|(_, h)| *h == column).map(|(i, _)| i);
        *slot = found
            .next()
            .ok_or(RotationError::MissingColumn { source_name: source_name.to_string(), column })?;
        if found.next().is_some() {
            return Err(RotationError::DuplicateColumn { source_name: source_name.to_string(), column });
        }
    }
    let (mut front, mut rear) = (Vec::new(), Vec::new());
    for record in csv_reader.records() {
        let record = record.map_err(|e| csv_error(source_name, e))?;
        let line = record.position().map_or(0, csv::Position::line);
        // Every record has the header's length (the reader is not flexible), so the index exists.
        let field = |i: usize| record.get(index[i]).unwrap_or("");
        let bad = |i: usize, expected: String| RotationError::BadField {
            source_name: source_name.to_string(),
            line,
            column: COLUMNS[i],
            expected,
            value: quoted(field(i)),
        };
        let antenna = match field(0).to_ascii_lowercase().as_str() {
            "front" => Antenna::Front,
            "rear" => Antenna::Rear,
            _ => return Err(bad(0, "`front` or `rear`".into())),
        };
        let number = |i: usize, max: f64, what: &str| -> Result<f64, RotationError> {
            field(i)
                .parse::<f64>()
                .ok()
                .filter(|v| v.abs() <= max)
                .ok_or_else(|| bad(i, format!("a {what} within ±{max}")))
        };
        let sample = Sample {
            rel_bearing_deg: number(1, MAX_ABS_BEARING_DEG, "bearing in degrees")?,
            strength_db: number(2, MAX_ABS_STRENGTH, "strength")?,
        };
        match antenna {
            Antenna::Front => front.push(sample),
            Antenna::Rear => rear.push(sample),
        }
    }
    Rotation::new(source_name, front, rear)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn good_file(n: usize) -> String {
        let mut text = String::from("antenna,relative_bearing_deg,strength\n");
        for antenna in ["front", "rear"] {
            for i in 0..n {
                text.push_str(&format!("{antenna},{},{}\n", i as f64 * 360.0 / n as f64, i % 7));
            }
        }
        text
    }

    fn parse(text: &str) -> Result<Rotation, RotationError> {
        parse_csv(text.as_bytes(), "r.csv")
    }

    fn message(text: &str) -> String {
        parse(text).unwrap_err().to_string()
    }

    #[test]
    fn parses_blocks_and_any_column_order() {
        let rotation = parse(&good_file(20)).unwrap();
        assert_eq!((rotation.front().len(), rotation.rear().len(), rotation.source()), (20, 20, "r.csv"));
        assert_eq!(rotation.rear()[1], Sample { rel_bearing_deg: 18.0, strength_db: 1.0 });
        let mut text = String::from("strength, extra ,antenna,relative_bearing_deg\n");
        for i in 0..12 {
            text.push_str(&format!("{i}, x, Front, {}\n{i}, y, REAR, {}\n", i * 30, i * 30));
        }
        let rotation = parse(&text).unwrap();
        assert_eq!(rotation.samples(Antenna::Front)[2], Sample { rel_bearing_deg: 60.0, strength_db: 2.0 });
        // A byte-order mark (spreadsheet export) does not hide the first column.
        assert!(parse(&format!("\u{feff}{}", good_file(12))).is_ok());
    }

    /// Each rule, with the message it gives: source, line, column and what was expected.
    #[test]
    fn errors_name_file_line_and_column() {
        let file = good_file(20);
        for (text, want) in [
            (
                file.replacen("rear,18,1", "rear,18,loud", 1),
                "r.csv:23: column `strength`: expected a strength within ±1000, got `loud`",
            ),
            (
                file.replacen("front", "side", 1),
                "r.csv:2: column `antenna`: expected `front` or `rear`, got `side`",
            ),
            (
                file.replacen(",18,", ",inf,", 1),
                "r.csv:3: column `relative_bearing_deg`: expected a bearing in degrees within ±720, got `inf`",
            ),
            (
                file.replacen(",18,", ",721,", 1),
                "r.csv:3: column `relative_bearing_deg`: expected a bearing in degrees within ±720, got `721`",
            ),
            (
                file.replacen(",18,1", ",18,1e308", 1),
                "r.csv:3: column `strength`: expected a strength within ±1000, got `1e308`",
            ),
            (file.replacen(",18,1", ",18,NaN", 1), "got `NaN`"),
            (
                file.replacen(",18,1", ",18,", 1),
                "r.csv:3: column `strength`: expected a strength within ±1000, got ``",
            ),
            (
                "antenna,bearing,strength\n".into(),
                "r.csv:1: missing column `relative_bearing_deg` (the header must name antenna, relative_bearing_deg, strength)",
            ),
            (
                file.replacen("strength", "strength,strength", 1),
                "r.csv:1: column `strength` appears more than once",
            ),
            (
                String::new(),
                "r.csv: empty file; expected a header row naming antenna, relative_bearing_deg, strength",
            ),
            ("\n\n".into(), "r.csv: empty file"),
            (good_file(5), "r.csv: the front antenna has 5 samples; a rotation needs at least 12"),
            (format!("{file}front,1\n"), "r.csv:42: expected 3 fields as in the header, found 2"),
        ] {
            let got = message(&text);
            assert!(got.contains(want), "{got:?} does not contain {want:?}");
        }
        let mut bytes = good_file(20).into_bytes();
        bytes.extend_from_slice(b"front,1,\xff\n");
        let got = parse_csv(bytes.as_slice(), "r.csv").unwrap_err().to_string();
        assert_eq!(got, "r.csv:42: field 3 is not valid UTF-8");
        let long = format!("{}{}", "x".repeat(100), "\u{7}");
        let got = message(&file.replacen("rear,18,1", &format!("rear,18,{long}"), 1));
        assert!(got.ends_with(&format!("got `{}…`", "x".repeat(40))), "{got}");
    }

    #[test]
    fn a_rotation_covers_the_turn() {
        // Front every 10° but for 300°–360°: a 70° gap.
        let mut text = String::from("antenna,relative_bearing_deg,strength\n");
        for i in 0..30 {
            text.push_str(&format!("front,{},0\nrear,{},0\n", i * 10, i * 12));
        }
        assert!(
            message(&text).contains("the front antenna's bearings leave a 70.0° gap after 290.0°"),
            "{}",
            message(&text)
        );
        // Every reading at one bearing: no spread at all.
        let mut text = String::from("antenna,relative_bearing_deg,strength\n");
        for i in 0..20 {
            text.push_str(&format!("front,{},0\nrear,45,{i}\n", i * 18));
        }
        assert!(
            message(&text).contains("the rear antenna's bearings leave a 360.0° gap after 45.0°"),
            "{}",
            message(&text)
        );
        let samples = |n: usize| {
            (0..n).map(|i| Sample { rel_bearing_deg: i as f64 * 20.0, strength_db: 0.0 }).collect()
        };
        assert!(Rotation::new("code", samples(18), samples(18)).is_ok());
        let mut bad: Vec<Sample> = samples(18);
        bad[3].strength_db = f64::NAN;
        let err = Rotation::new("code", samples(18), bad).unwrap_err().to_string();
        assert_eq!(
            err,
            "code: rear sample 3: expected a bearing within ±720° and a strength within ±1000, got 60° and NaN"
        );
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 512, ..ProptestConfig::default() })]

        /// Arbitrary bytes never panic: they parse into a checked rotation, or give an error that begins
        /// with the source and, when it is about a line, names a line of the input.
        #[test]
        fn arbitrary_input_never_panics(bytes in proptest::collection::vec(any::<u8>(), 0..2000)) {
            match parse_csv(bytes.as_slice(), "fuzz.csv") {
                Ok(rotation) => prop_assert!(rotation.front().len() >= MIN_SAMPLES),
                Err(err) => {
                    let text = err.to_string();
                    prop_assert!(text.starts_with("fuzz.csv"), "{text}");
                    let lines = bytes.iter().filter(|&&b| b == b'\n').count() as u64 + 1;
                    if let RotationError::Csv { line, .. } | RotationError::BadField { line, .. } = err {
                        prop_assert!((1..=lines).contains(&line), "{text}: line {line} of {lines}");
                    }
                }
            }
        }

        /// Rotation-shaped text with arbitrary fields: never a panic, and a rejected row is named by
        /// its line.
        #[test]
        fn rotation_shaped_text_never_panics(
            rows in proptest::collection::vec(("(front|rear|FRONT|side|)", "[-+0-9.eEinfa]{0,8}", "[-+0-9.eEinfa]{0,8}"), 0..40)
        ) {
            let mut text = String::from("antenna,relative_bearing_deg,strength\n");
            for (antenna, bearing, strength) in &rows {
                text.push_str(&format!("{antenna},{bearing},{strength}\n"));
            }
            if let Err(RotationError::BadField { line, .. }) = parse(&text) {
                prop_assert!((2..=rows.len() as u64 + 1).contains(&line));
            }
        }

        /// A valid file with one field corrupted is rejected at exactly that line and column.
        #[test]
        fn corrupted_field_is_located(row in 0usize..40, column in 0usize..3, junk in "[a-z#]{1,6}") {
            prop_assume!(!matches!(junk.as_str(), "front" | "rear" | "inf" | "nan"));
            let text = good_file(20);
            let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
            let mut fields: Vec<String> = lines[row + 1].split(',').map(str::to_string).collect();
            fields[column] = junk.clone();
            lines[row + 1] = fields.join(",");
            match parse(&lines.join("\n")).unwrap_err() {
                RotationError::BadField { line, column: name, value, .. } => {
                    prop_assert_eq!(line, row as u64 + 2);
                    prop_assert_eq!(name, COLUMNS[column]);
                    prop_assert_eq!(value, junk);
                }
                other => prop_assert!(false, "unexpected error {other}"),
            }
        }
    }
}
