//! Window functions for spectral estimation.

use std::f32::consts::PI;

/// A tapering window applied to each FFT segment before the transform.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Window {
    /// No taper: best resolution, worst leakage (a strong emitter raises every bin).
    Rectangular,
    /// The usual compromise; the default because leakage from a strong carrier stays near its bin.
    #[default]
    Hann,
    Hamming,
    /// 4-term Blackman-Harris: -92 dB sidelobes, for surveys with strong and weak emitters side by side.
    BlackmanHarris,
}

impl Window {
    /// Parses the names used in configuration and on the command line.
    pub fn from_name(name: &str) -> Option<Self> {
        match name.to_ascii_lowercase().as_str() {
            "rect" | "rectangular" | "none" => Some(Self::Rectangular),
            "hann" | "hanning" => Some(Self::Hann),
            "hamming" => Some(Self::Hamming),
            "blackman-harris" | "blackmanharris" | "bh" => Some(Self::BlackmanHarris),
            _ => None,
        }
    }

    /// The `n` window coefficients. Periodic (DFT-even) form, which is what spectral analysis wants:
    /// the segment repeats with period `n` in the DFT's view.
    pub fn coefficients(self, n: usize) -> Vec<f32> {
        let phase = |i: usize| 2.0 * PI * i as f32 / n as f32;
        (0..n)
            .map(|i| match self {
                Self::Rectangular => 1.0,
                Self::Hann => 0.5 - 0.5 * phase(i).cos(),
                Self::Hamming => 0.54 - 0.46 * phase(i).cos(),
                Self::BlackmanHarris => {
                    let x = phase(i);
                    0.35875 - 0.48829 * x.cos() + 0.14128 * (2.0 * x).cos() - 0.01168 * (3.0 * x).cos()
                }
            })
            .collect()
    }
}

/// Equivalent noise bandwidth of a window in bins: how much wider than one bin the window's noise
/// bandwidth is (1.0 rectangular, 1.5 Hann).
pub fn enbw_bins(coefficients: &[f32]) -> f32 {
    let sum: f32 = coefficients.iter().sum();
    let sum_sq: f32 = coefficients.iter().map(|w| w * w).sum();
    coefficients.len() as f32 * sum_sq / (sum * sum)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hann_has_the_textbook_noise_bandwidth() {
        assert!((enbw_bins(&Window::Hann.coefficients(1024)) - 1.5).abs() < 1e-3);
        assert!((enbw_bins(&Window::Rectangular.coefficients(64)) - 1.0).abs() < 1e-6);
        assert!((enbw_bins(&Window::BlackmanHarris.coefficients(1024)) - 2.004).abs() < 1e-2);
    }

    #[test]
    fn names_parse_and_unknown_names_do_not() {
        assert_eq!(Window::from_name("Hann"), Some(Window::Hann));
        assert_eq!(Window::from_name("bh"), Some(Window::BlackmanHarris));
        assert_eq!(Window::from_name("kaiser"), None);
    }
}
