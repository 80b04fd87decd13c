//! Recordings: raw interleaved IQ (`cu8`, `cs8`, `cs16`, `cf32`) and SigMF (`.sigmf-meta` + `.sigmf-data`).

use std::fs::File;
use std::io::{BufReader, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};
use std::time::Duration;

use num_complex::Complex32;

use crate::address::{Address, check_rate_hz, freq_mhz_to_hz, rate_hz};
use crate::format::SampleFormat;
use crate::source::{IqSource, SdrError};

/// What a recording holds, from its name, its options or its SigMF meta file.
#[derive(Debug, Clone, PartialEq)]
pub struct Recording {
    pub data_path: PathBuf,
    pub format: SampleFormat,
    pub sample_rate_hz: f64,
    pub center_freq_hz: f64,
    /// Byte offset of the first sample in the data file.
    pub start_byte: u64,
    /// Whole samples from `start_byte` on.
    pub samples: u64,
}

/// Reads a recording sample by sample; ends (`Ok(0)`) at the end of the file.
#[derive(Debug)]
pub struct FileSource {
    recording: Recording,
    reader: BufReader<File>,
    bytes: Vec<u8>,
    samples_read: u64,
}

impl FileSource {
    pub(crate) fn open_address(mut address: Address) -> Result<Self, SdrError> {
        let path = PathBuf::from(&address.body);
        let recording = if is_sigmf(&path) {
            for key in ["format", "rate_hz", "freq_mhz"] {
                if address.take(key).is_some() {
                    return Err(SdrError::BadAddress {
                        address: address.original.clone(),
                        reason: format!("{key} comes from the SigMF meta file and cannot be overridden"),
                    });
                }
            }
            address.finish()?;
            sigmf_recording(&path)?
        } else {
            let format = match address.take("format") {
                Some(name) => SampleFormat::from_name(&name).ok_or_else(|| {
                    SdrError::out_of_range("file option format", "cu8, cs8, cs16 or cf32", name)
                })?,
                None => format_from_extension(&path)?,
            };
            let sample_rate_hz = rate_hz(&mut address, 2.4e6)?;
            let center_freq_hz = freq_mhz_to_hz(&mut address, "freq_mhz")?.unwrap_or(0.0);
            address.finish()?;
            raw_recording(&path, format, sample_rate_hz, center_freq_hz)?
        };
        Self::open(recording)
    }

    pub fn open(recording: Recording) -> Result<Self, SdrError> {
        let io = |source| SdrError::FileIo { path: recording.data_path.clone(), source };
        let mut file = File::open(&recording.data_path).map_err(io)?;
        file.seek(SeekFrom::Start(recording.start_byte)).map_err(io)?;
        Ok(Self {
            recording,
            reader: BufReader::with_capacity(1 << 16, file),
            bytes: Vec::new(),
            samples_read: 0,
        })
    }

    pub fn recording(&self) -> &Recording {
        &self.recording
    }
}

impl IqSource for FileSource {
    fn read(&mut self, buf: &mut [Complex32], _timeout: Duration) -> Result<usize, SdrError> {
        let sample_bytes = self.recording.format.sample_bytes();
        let remaining = self.recording.samples - self.samples_read;
        let wanted = (buf.len() as u64).min(remaining) as usize;
        if wanted == 0 {
            return Ok(0);
        }
        self.bytes.resize(wanted * sample_bytes, 0);
        let path = &self.recording.data_path;
        self.reader
            .read_exact(&mut self.bytes)
            .map_err(|source| SdrError::FileIo { path: path.clone(), source })?;
        let n = self.recording.format.decode(&self.bytes, buf);
        self.samples_read += n as u64;
        Ok(n)
    }
    fn sample_rate_hz(&self) -> f64 {
        self.recording.sample_rate_hz
    }
    fn center_freq_hz(&self) -> f64 {
        self.recording.center_freq_hz
    }
    fn is_live(&self) -> bool {
        false
    }
    fn describe(&self) -> String {
        format!("file:{}", self.recording.data_path.display())
    }
}

fn is_sigmf(path: &Path) -> bool {
    path.extension().is_some_and(|e| e == "sigmf-meta" || e == "sigmf-data" || e == "sigmf")
}

fn format_from_extension(path: &Path) -> Result<SampleFormat, SdrError> {
    path.extension().and_then(|e| e.to_str()).and_then(SampleFormat::from_name).ok_or_else(|| {
        SdrError::BadAddress {
            address: format!("file:{}", path.display()),
            reason: "cannot tell the sample format from the extension; name it .cu8/.cs8/.cs16/.cf32, \
                     add ?format=..., or use SigMF"
                .to_string(),
        }
    })
}

/// Checks a raw data file holds whole samples from `start_byte` on.
fn whole_samples(path: &Path, format: SampleFormat, start_byte: u64) -> Result<u64, SdrError> {
    let len = std::fs::metadata(path)
        .map_err(|source| SdrError::FileIo { path: path.to_path_buf(), source })?
        .len();
    if start_byte > len {
        return Err(SdrError::BadFile {
            path: path.to_path_buf(),
            offset: len,
            reason: format!(
                "file ends before the first sample, which the meta data puts at byte {start_byte}"
            ),
        });
    }
    let sample_bytes = format.sample_bytes() as u64;
    let samples = (len - start_byte) / sample_bytes;
    let tail = (len - start_byte) % sample_bytes;
    if tail != 0 {
        return Err(SdrError::BadFile {
            path: path.to_path_buf(),
            offset: start_byte + samples * sample_bytes,
            reason: format!(
                "truncated: the last {tail} bytes are not a whole {} sample ({sample_bytes} bytes each)",
                format.name()
            ),
        });
    }
    Ok(samples)
}

pub fn raw_recording(
    path: &Path,
    format: SampleFormat,
    sample_rate_hz: f64,
    center_freq_hz: f64,
) -> Result<Recording, SdrError> {
    let samples = whole_samples(path, format, 0)?;
    Ok(Recording {
        data_path: path.to_path_buf(),
        format,
        sample_rate_hz,
        center_freq_hz,
        start_byte: 0,
        samples,
    })
}

/// Reads a SigMF pair given either file (or the base name with `.sigmf`).
pub fn sigmf_recording(path: &Path) -> Result<Recording, SdrError> {
    let meta_path = path.with_extension("sigmf-meta");
    let data_path = path.with_extension("sigmf-data");
    let text = std::fs::read_to_string(&meta_path)
        .map_err(|source| SdrError::FileIo { path: meta_path.clone(), source })?;
    let meta = parse_sigmf_meta(&text).map_err(|(offset, reason)| SdrError::BadFile {
        path: meta_path.clone(),
        offset,
        reason,
    })?;
    let start_byte = meta
        .sample_start
        .checked_mul(meta.format.sample_bytes() as u64)
        .and_then(|b| b.checked_add(meta.data_offset_bytes))
        .ok_or_else(|| SdrError::BadFile {
            path: meta_path.clone(),
            offset: 0,
            reason: format!(
                "core:offset {} + core:sample_start {} samples lies beyond any file",
                meta.data_offset_bytes, meta.sample_start
            ),
        })?;
    let samples = whole_samples(&data_path, meta.format, start_byte)?;
    Ok(Recording {
        data_path,
        format: meta.format,
        sample_rate_hz: meta.sample_rate_hz,
        center_freq_hz: meta.center_freq_hz,
        start_byte,
        samples,
    })
}

/// The fields of a SigMF meta file this crate uses.
#[derive(Debug, Clone, PartialEq)]
pub struct SigmfMeta {
    pub format: SampleFormat,
    pub sample_rate_hz: f64,
    pub center_freq_hz: f64,
    /// `core:sample_start` of the first capture.
    pub sample_start: u64,
    /// `core:offset`: header bytes before the samples in the data file.
    pub data_offset_bytes: u64,
}

/// Parses SigMF meta JSON. Errors carry a byte offset into the text and a reason naming the field.
pub fn parse_sigmf_meta(text: &str) -> Result<SigmfMeta, (u64, String)> {
    let value: serde_json::Value = serde_json::from_str(text).map_err(|e| {
        let offset = byte_offset(text, e.line(), e.column());
        (offset, format!("not valid JSON: {e}"))
    })?;
    let at_field = |field: &str| text.find(&format!("\"{field}\"")).unwrap_or(0) as u64;
    let global =
        value.get("global").and_then(|g| g.as_object()).ok_or((0, "missing the \"global\" object".into()))?;
    let datatype = global.get("core:datatype").and_then(|d| d.as_str()).ok_or((
        at_field("global"),
        "global is missing \"core:datatype\" (a string such as \"cu8\")".into(),
    ))?;
    let format = SampleFormat::from_sigmf(datatype).ok_or_else(|| {
        (
            at_field("core:datatype"),
            format!("core:datatype {datatype:?} unsupported; expected cu8, ci8, ci16_le or cf32_le"),
        )
    })?;
    let sample_rate_hz = global
        .get("core:sample_rate")
        .and_then(|r| r.as_f64())
        .ok_or((at_field("global"), "global needs \"core:sample_rate\", a positive number".into()))?;
    // The same rates as a raw file's `rate_hz` option: a rate of 1e300 would size a window past memory.
    let sample_rate_hz = check_rate_hz("core:sample_rate", sample_rate_hz)
        .map_err(|e| (at_field("core:sample_rate"), e.to_string()))?;
    if let Some(channels) = global.get("core:num_channels")
        && channels.as_u64() != Some(1)
    {
        return Err((
            at_field("core:num_channels"),
            format!("core:num_channels is {channels}; only 1 is supported"),
        ));
    }
    let data_offset_bytes = match global.get("core:offset") {
        None => 0,
        Some(v) => v
            .as_u64()
            .ok_or((at_field("core:offset"), "core:offset must be a non-negative integer".into()))?,
    };
    let capture = value.get("captures").and_then(|c| c.as_array()).and_then(|c| c.first());
    let center_freq_hz = match capture.and_then(|c| c.get("core:frequency")) {
        None => 0.0,
        // 0 is "not known", as for a raw file without `freq_mhz`; otherwise what a tuner can be on.
        Some(f) => f.as_f64().filter(|f| (0.0..=6e9).contains(f)).ok_or((
            at_field("core:frequency"),
            format!("core:frequency must be a frequency in [0, 6e9] Hz, got {f}"),
        ))?,
    };
    let sample_start = match capture.and_then(|c| c.get("core:sample_start")) {
        None => 0,
        Some(s) => s.as_u64().ok_or((
            at_field("core:sample_start"),
            "core:sample_start must be a non-negative integer".into(),
        ))?,
    };
    Ok(SigmfMeta { format, sample_rate_hz, center_freq_hz, sample_start, data_offset_bytes })
}

fn byte_offset(text: &str, line: usize, column: usize) -> u64 {
    let before: usize = text.split_inclusive('\n').take(line.saturating_sub(1)).map(str::len).sum();
    (before + column.saturating_sub(1)) as u64
}

/// Writes a SigMF pair (used by tests and to export captures).
pub fn write_sigmf(
    base: &Path,
    format: SampleFormat,
    sample_rate_hz: f64,
    center_freq_hz: f64,
    data: &[u8],
) -> std::io::Result<()> {
    let datatype = match format {
        SampleFormat::Cu8 => "cu8",
        SampleFormat::Cs8 => "ci8",
        SampleFormat::Cs16 => "ci16_le",
        SampleFormat::Cf32 => "cf32_le",
    };
    let meta = serde_json::json!({
        "global": {"core:datatype": datatype, "core:sample_rate": sample_rate_hz, "core:version": "1.0.0"},
        "captures": [{"core:sample_start": 0, "core:frequency": center_freq_hz}],
        "annotations": []
    });
    std::fs::write(base.with_extension("sigmf-meta"), serde_json::to_string_pretty(&meta)?)?;
    std::fs::write(base.with_extension("sigmf-data"), data)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn meta_errors_name_the_field() {
        let err = |t: &str| parse_sigmf_meta(t).unwrap_err().1;
        assert!(err("{").contains("not valid JSON"));
        assert!(err(r#"{"global":{}}"#).contains("core:datatype"));
        assert!(
            err(r#"{"global":{"core:datatype":"ru8","core:sample_rate":1}}"#).contains("\"ru8\" unsupported")
        );
        assert!(err(r#"{"global":{"core:datatype":"cu8"}}"#).contains("core:sample_rate"));
        assert!(
            err(r#"{"global":{"core:datatype":"cu8","core:sample_rate":1,"core:num_channels":2}}"#)
                .contains("num_channels")
        );
        let (offset, _) = parse_sigmf_meta("{\n  \"global\": [1,\n  }").unwrap_err();
        assert!(offset > 10, "offset {offset}");
    }

    #[test]
    fn meta_numbers_pass_the_raw_files_validation() {
        let meta = |rate: &str, freq: &str| {
            format!(
                r#"{{"global":{{"core:datatype":"cu8","core:sample_rate":{rate}}},"captures":[{{"core:frequency":{freq}}}]}}"#
            )
        };
        for rate in ["1e300", "0", "-2.4e6", "0.5", "1e9"] {
            let (offset, reason) = parse_sigmf_meta(&meta(rate, "1e8")).unwrap_err();
            assert!(reason.contains("core:sample_rate") && reason.contains("[1, 100e6]"), "{rate}: {reason}");
            assert!(offset > 0, "{rate}: points at the field");
        }
        for freq in ["1e300", "-1", "7e9"] {
            let (_, reason) = parse_sigmf_meta(&meta("2.4e6", freq)).unwrap_err();
            assert!(reason.contains("core:frequency"), "{freq}: {reason}");
        }
        assert_eq!(parse_sigmf_meta(&meta("100e6", "0")).unwrap().sample_rate_hz, 100e6);
    }

    #[test]
    fn a_meta_offset_past_any_file_is_an_error_not_an_overflow() {
        let dir = tempfile::tempdir().unwrap();
        let base = dir.path().join("far");
        write_sigmf(&base, SampleFormat::Cs16, 1e6, 1e8, &[0; 16]).unwrap();
        std::fs::write(
            base.with_extension("sigmf-meta"),
            r#"{"global":{"core:datatype":"ci16_le","core:sample_rate":1e6,"core:offset":18446744073709551615},
                "captures":[{"core:sample_start":4611686018427387904}]}"#,
        )
        .unwrap();
        let err = sigmf_recording(&base.with_extension("sigmf-meta")).unwrap_err().to_string();
        assert!(err.contains("core:offset") && err.contains("beyond any file"), "{err}");
    }

    #[test]
    fn meta_fields_are_read() {
        let meta = parse_sigmf_meta(
            r#"{"global":{"core:datatype":"cf32_le","core:sample_rate":2.4e6},
                "captures":[{"core:sample_start":10,"core:frequency":432.7e6}]}"#,
        )
        .unwrap();
        assert_eq!(meta.format, SampleFormat::Cf32);
        assert_eq!((meta.sample_rate_hz, meta.center_freq_hz, meta.sample_start), (2.4e6, 432.7e6, 10));
    }

    /// A JSON value for a numeric field: most often one drawn from `plausible`, else anything a file
    /// might hold instead (huge, negative, fractional, beyond f64, a string, null).
    fn json_number(plausible: impl Strategy<Value = u64> + 'static) -> impl Strategy<Value = String> {
        prop_oneof![
            20 => plausible.prop_map(|v| v.to_string()),
            1 => any::<f64>().prop_map(|v| if v.is_finite() { format!("{v:e}") } else { "1e400".into() }),
            1 => any::<u64>().prop_map(|v| v.to_string()),
            1 => any::<i64>().prop_map(|v| v.to_string()),
            1 => Just("\"2.4e6\"".to_string()),
            1 => Just("null".to_string()),
        ]
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 512, ..ProptestConfig::default() })]

        #[test]
        fn arbitrary_meta_text_never_panics(text in ".{0,200}") {
            let _ = parse_sigmf_meta(&text);
        }

        /// Every number of a meta file drawn at random: it parses only within the raw files' ranges,
        /// and opening the recording never panics, whatever the offsets.
        #[test]
        fn any_meta_numbers_are_validated_and_never_panic(
            datatype in prop::sample::select(vec!["cu8", "ci8", "ci16_le", "cf32_le", "ci16_be", "rf32"]),
            rate in json_number(1u64..=100_000_000),
            freq in json_number(0u64..=6_000_000_000),
            offset in json_number(0u64..8),
            start in json_number(0u64..8),
            channels in json_number(1u64..=1),
            data_len in 0usize..64,
        ) {
            let text = format!(
                r#"{{"global":{{"core:datatype":"{datatype}","core:sample_rate":{rate},"core:offset":{offset},"core:num_channels":{channels}}},"captures":[{{"core:frequency":{freq},"core:sample_start":{start}}}]}}"#
            );
            if let Ok(meta) = parse_sigmf_meta(&text) {
                prop_assert!(crate::address::SAMPLE_RATE_HZ.contains(&meta.sample_rate_hz), "{}", text);
                prop_assert!((0.0..=6e9).contains(&meta.center_freq_hz), "{}", text);
            }
            let dir = tempfile::tempdir().unwrap();
            let base = dir.path().join("x");
            std::fs::write(base.with_extension("sigmf-meta"), &text).unwrap();
            std::fs::write(base.with_extension("sigmf-data"), vec![7u8; data_len]).unwrap();
            if let Ok(recording) = sigmf_recording(&base.with_extension("sigmf-meta")) {
                let end = recording.start_byte + recording.samples * recording.format.sample_bytes() as u64;
                prop_assert_eq!(end, data_len as u64);
                let samples = recording.samples;
                let mut source = FileSource::open(recording).unwrap();
                let mut buf = vec![Complex32::default(); 64];
                let mut read = 0;
                while let n @ 1.. = source.read(&mut buf, Duration::ZERO).unwrap() {
                    read += n as u64;
                }
                prop_assert_eq!(read, samples);
            }
        }

        #[test]
        fn mangled_valid_meta_never_panics(cut in 0usize..150, byte in any::<u8>()) {
            let good = r#"{"global":{"core:datatype":"cu8","core:sample_rate":2400000},"captures":[{"core:frequency":1e8}]}"#;
            let mut bytes = good.as_bytes().to_vec();
            let at = cut.min(bytes.len() - 1);
            bytes[at] = byte;
            if let Ok(text) = std::str::from_utf8(&bytes) {
                let _ = parse_sigmf_meta(text);
            }
        }
    }
}
