//! Rotation files: the strength seen by each antenna while the vehicle turns in place.
//!
//! CSV with a header row and the columns `antenna` (`front` or `rear`), `relative_bearing_deg`
//! (transmitter bearing minus heading) and `strength` (dB or any dB-like relative unit, the same for
//! both antennas). Columns may come in any order; other columns are ignored. Rows of one antenna are in
//! time order; front and rear rows may be interleaved or in two blocks.

use std::io::Read;

/// Which antenna a sample came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Antenna {
    Front,
    Rear,
}

/// One strength reading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// As written in the file (not wrapped), so that the time order of the turn stays visible.
    pub rel_bearing_deg: f64,
    pub strength_db: f64,
}

/// A parsed rotation: each antenna's samples in file (time) order.
#[derive(Debug, Clone, PartialEq)]
pub struct Rotation {
    /// Where it came from, for messages.
    pub source: String,
    pub front: Vec<Sample>,
    pub rear: Vec<Sample>,
}

/// Why a rotation file was rejected. `line` is the 1-based line in the file.
#[derive(Debug, thiserror::Error)]
pub enum RotationError {
    #[error("{source_name}: {message}")]
    Csv { source_name: String, message: String },
    #[error(
        "{source_name}: missing column `{column}` (header must contain antenna, relative_bearing_deg, strength)"
    )]
    MissingColumn { source_name: String, column: &'static str },
    #[error("{source_name}:{line}: column `{column}`: expected {expected}, got `{value}`")]
    BadField { source_name: String, line: u64, column: &'static str, expected: &'static str, value: String },
    #[error("{source_name}: {antenna:?} antenna has {count} samples; a rotation needs at least {min}")]
    TooFewSamples { source_name: String, antenna: Antenna, count: usize, min: usize },
}

/// Fewest samples per antenna for a fit: the Fourier model needs several points per harmonic.
pub const MIN_SAMPLES: usize = 12;

const COLUMNS: [&str; 3] = ["antenna", "relative_bearing_deg", "strength"];

/// Parses a rotation CSV. `source_name` (usually the file path) prefixes every error message.
pub fn parse_rotation_csv(reader: impl Read, source_name: &str) -> Result<Rotation, RotationError> {
    let csv_error = |err: csv::Error| {
        let message = match err.position() {
            Some(pos) => format!("line {}: {err}", pos.line()),
            None => err.to_string(),
        };
        RotationError::Csv { source_name: source_name.to_string(), message }
    };
    let mut csv_reader = csv::ReaderBuilder::new().trim(csv::Trim::All).from_reader(reader);
    let headers = csv_reader.headers().map_err(csv_error)?.clone();
    let mut index = [0usize; 3];
    for (slot, column) in index.iter_mut().zip(COLUMNS) {
        *slot = headers
            .iter()
            .position(|h| h == column)
            .ok_or(RotationError::MissingColumn { source_name: source_name.to_string(), column })?;
    }
    let mut rotation = Rotation { source: source_name.to_string(), front: Vec::new(), rear: Vec::new() };
    for record in csv_reader.records() {
        let record = record.map_err(csv_error)?;
        let line = record.position().map_or(0, |p| p.line());
        let field = |i: usize| record.get(index[i]).unwrap_or("");
        let bad = |i: usize, expected: &'static str| RotationError::BadField {
            source_name: source_name.to_string(),
            line,
            column: COLUMNS[i],
            expected,
            value: field(i).to_string(),
        };
        let antenna = match field(0).to_ascii_lowercase().as_str() {
            "front" => Antenna::Front,
            "rear" => Antenna::Rear,
            _ => return Err(bad(0, "`front` or `rear`")),
        };
        let finite = |i: usize, expected: &'static str| -> Result<f64, RotationError> {
            field(i).parse::<f64>().ok().filter(|v| v.is_finite()).ok_or_else(|| bad(i, expected))
        };
        let rel_bearing_deg = finite(1, "a finite bearing in degrees")?;
        if rel_bearing_deg.abs() > 720.0 {
            return Err(bad(1, "a bearing within ±720 degrees"));
        }
        let strength_db = finite(2, "a finite strength")?;
        let sample = Sample { rel_bearing_deg, strength_db };
        match antenna {
            Antenna::Front => rotation.front.push(sample),
            Antenna::Rear => rotation.rear.push(sample),
        }
    }
    for (antenna, samples) in [(Antenna::Front, &rotation.front), (Antenna::Rear, &rotation.rear)] {
        if samples.len() < MIN_SAMPLES {
            return Err(RotationError::TooFewSamples {
                source_name: source_name.to_string(),
                antenna,
                count: samples.len(),
                min: MIN_SAMPLES,
            });
        }
    }
    Ok(rotation)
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

    #[test]
    fn parses_blocks_and_any_column_order() {
        let rotation = parse_rotation_csv(good_file(20).as_bytes(), "r.csv").unwrap();
        assert_eq!((rotation.front.len(), rotation.rear.len()), (20, 20));
        assert_eq!(rotation.rear[1], Sample { rel_bearing_deg: 18.0, strength_db: 1.0 });
        let mut text = String::from("strength, extra ,antenna,relative_bearing_deg\n");
        for i in 0..12 {
            text.push_str(&format!("{i}, x, Front, {}\n{i}, y, rear, {}\n", i * 30, i * 30));
        }
        let rotation = parse_rotation_csv(text.as_bytes(), "r.csv").unwrap();
        assert_eq!(rotation.front[2], Sample { rel_bearing_deg: 60.0, strength_db: 2.0 });
    }

    #[test]
    fn errors_name_file_line_and_column() {
        let mut text = good_file(20);
        text = text.replacen("rear,18,1", "rear,18,loud", 1);
        let err = parse_rotation_csv(text.as_bytes(), "r.csv").unwrap_err().to_string();
        assert_eq!(err, "r.csv:23: column `strength`: expected a finite strength, got `loud`");
        let err = parse_rotation_csv(good_file(20).replacen("front", "side", 1).as_bytes(), "r.csv")
            .unwrap_err()
            .to_string();
        assert!(err.starts_with("r.csv:2: column `antenna`"), "{err}");
        let err = parse_rotation_csv(good_file(20).replacen(",18,", ",inf,", 1).as_bytes(), "r.csv")
            .unwrap_err()
            .to_string();
        assert!(err.starts_with("r.csv:3: column `relative_bearing_deg`"), "{err}");
        let err = parse_rotation_csv("antenna,bearing,strength\n".as_bytes(), "r.csv").unwrap_err();
        assert!(err.to_string().contains("missing column `relative_bearing_deg`"), "{err}");
        let err = parse_rotation_csv(good_file(5).as_bytes(), "r.csv").unwrap_err();
        assert!(matches!(err, RotationError::TooFewSamples { count: 5, .. }), "{err}");
        let err = parse_rotation_csv(format!("{}front,1\n", good_file(20)).as_bytes(), "r.csv").unwrap_err();
        assert!(err.to_string().starts_with("r.csv: line 42:"), "{err}");
    }

    proptest! {
        /// Arbitrary bytes never panic: they parse or give an error that names the source.
        #[test]
        fn arbitrary_input_never_panics(bytes in proptest::collection::vec(any::<u8>(), 0..2000)) {
            match parse_rotation_csv(bytes.as_slice(), "fuzz.csv") {
                Ok(rotation) => prop_assert!(rotation.front.len() >= MIN_SAMPLES),
                Err(err) => prop_assert!(err.to_string().starts_with("fuzz.csv")),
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
            let err = parse_rotation_csv(lines.join("\n").as_bytes(), "r.csv").unwrap_err();
            match err {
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
