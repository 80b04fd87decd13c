//! Raw IQ sample formats: interleaved I/Q, converted to `Complex32` with full scale at magnitude 1.

use num_complex::Complex32;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SampleFormat {
    /// Unsigned 8-bit, offset 127.5: what `rtl_sdr` writes and rtl_tcp streams.
    Cu8,
    /// Signed 8-bit (HackRF, SigMF `ci8`).
    Cs8,
    /// Signed 16-bit little-endian (SigMF `ci16_le`).
    Cs16,
    /// 32-bit float little-endian (GNU Radio's `complex`, SigMF `cf32_le`).
    Cf32,
}

impl SampleFormat {
    /// From a file extension or `?format=` value.
    pub fn from_name(name: &str) -> Option<Self> {
        match name.to_ascii_lowercase().as_str() {
            "cu8" | "u8" => Some(Self::Cu8),
            "cs8" | "s8" | "ci8" => Some(Self::Cs8),
            "cs16" | "s16" | "ci16" | "ci16_le" => Some(Self::Cs16),
            "cf32" | "fc32" | "cf32_le" => Some(Self::Cf32),
            _ => None,
        }
    }

    /// The SigMF `core:datatype` for a format, or `None` if SigMF has none (it has all four).
    pub fn from_sigmf(datatype: &str) -> Option<Self> {
        match datatype {
            "cu8" => Some(Self::Cu8),
            "ci8" => Some(Self::Cs8),
            "ci16_le" => Some(Self::Cs16),
            "cf32_le" => Some(Self::Cf32),
            _ => None,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Self::Cu8 => "cu8",
            Self::Cs8 => "cs8",
            Self::Cs16 => "cs16",
            Self::Cf32 => "cf32",
        }
    }

    /// Bytes per complex sample.
    pub fn sample_bytes(self) -> usize {
        match self {
            Self::Cu8 | Self::Cs8 => 2,
            Self::Cs16 => 4,
            Self::Cf32 => 8,
        }
    }

    /// Decodes whole samples from `bytes` into `out`; returns how many. Trailing bytes short of a
    /// sample, and samples beyond `out`, are left alone (the caller keeps them for the next call).
    /// Non-finite cf32 values are decoded as 0 so a corrupt word cannot poison a whole PSD.
    pub fn decode(self, bytes: &[u8], out: &mut [Complex32]) -> usize {
        let n = (bytes.len() / self.sample_bytes()).min(out.len());
        let chunks = bytes.chunks_exact(self.sample_bytes()).take(n);
        match self {
            Self::Cu8 => chunks.zip(out.iter_mut()).for_each(|(b, o)| {
                *o = Complex32::new((b[0] as f32 - 127.5) / 127.5, (b[1] as f32 - 127.5) / 127.5);
            }),
            Self::Cs8 => chunks.zip(out.iter_mut()).for_each(|(b, o)| {
                *o = Complex32::new(b[0] as i8 as f32 / 128.0, b[1] as i8 as f32 / 128.0);
            }),
            Self::Cs16 => chunks.zip(out.iter_mut()).for_each(|(b, o)| {
                let i = i16::from_le_bytes([b[0], b[1]]);
                let q = i16::from_le_bytes([b[2], b[3]]);
                *o = Complex32::new(i as f32 / 32768.0, q as f32 / 32768.0);
            }),
            Self::Cf32 => chunks.zip(out.iter_mut()).for_each(|(b, o)| {
                let finite = |x: f32| if x.is_finite() { x } else { 0.0 };
                let i = f32::from_le_bytes([b[0], b[1], b[2], b[3]]);
                let q = f32::from_le_bytes([b[4], b[5], b[6], b[7]]);
                *o = Complex32::new(finite(i), finite(q));
            }),
        }
        n
    }
}

/// Encodes samples as rtl_tcp / rtl_sdr u8 pairs, clipping at full scale.
pub fn encode_cu8(samples: &[Complex32], out: &mut Vec<u8>) {
    let quantise = |x: f32| (x * 127.5 + 127.5).round().clamp(0.0, 255.0) as u8;
    out.clear();
    out.extend(samples.iter().flat_map(|s| [quantise(s.re), quantise(s.im)]));
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn decodes_each_format() {
        let mut out = [Complex32::default(); 2];
        assert_eq!(SampleFormat::Cu8.decode(&[255, 0, 127, 128, 9], &mut out), 2);
        assert_eq!(out[0], Complex32::new(1.0, -1.0));
        assert!(out[1].re < 0.0 && out[1].im > 0.0 && out[1].norm() < 0.01);
        SampleFormat::Cs8.decode(&[0x80, 0x40], &mut out);
        assert_eq!(out[0], Complex32::new(-1.0, 0.5));
        SampleFormat::Cs16.decode(&[0x00, 0x40, 0x00, 0xc0], &mut out);
        assert_eq!(out[0], Complex32::new(0.5, -0.5));
        let mut bytes = 0.25f32.to_le_bytes().to_vec();
        bytes.extend(f32::NAN.to_le_bytes());
        SampleFormat::Cf32.decode(&bytes, &mut out);
        assert_eq!(out[0], Complex32::new(0.25, 0.0));
    }

    #[test]
    fn names_and_sigmf_types_map() {
        assert_eq!(SampleFormat::from_name("CU8"), Some(SampleFormat::Cu8));
        assert_eq!(SampleFormat::from_sigmf("ci16_le"), Some(SampleFormat::Cs16));
        assert_eq!(SampleFormat::from_sigmf("ci16_be"), None);
        assert_eq!(SampleFormat::from_name("wav"), None);
    }

    proptest! {
        #[test]
        fn cu8_round_trips_within_half_a_step(bytes in proptest::collection::vec(any::<u8>(), 0..256)) {
            let mut samples = vec![Complex32::default(); bytes.len() / 2];
            let n = SampleFormat::Cu8.decode(&bytes, &mut samples);
            prop_assert_eq!(n, bytes.len() / 2);
            let mut back = Vec::new();
            encode_cu8(&samples, &mut back);
            prop_assert_eq!(&back[..], &bytes[..n * 2]);
        }

        #[test]
        fn any_bytes_decode_to_finite_samples(bytes in proptest::collection::vec(any::<u8>(), 0..256)) {
            for format in [SampleFormat::Cu8, SampleFormat::Cs8, SampleFormat::Cs16, SampleFormat::Cf32] {
                let mut out = vec![Complex32::default(); 64];
                let n = format.decode(&bytes, &mut out);
                prop_assert!(n <= bytes.len() / format.sample_bytes());
                prop_assert!(out[..n].iter().all(|s| s.re.is_finite() && s.im.is_finite()));
            }
        }
    }
}
