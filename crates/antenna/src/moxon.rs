//! Moxon rectangle design from the regression of L. B. Cebik's Moxon generator, and a NEC-2 input deck
//! for the design.
//!
//! Geometry (top view, beam toward +x, which NEC calls φ = 0°): the driven element is a wire of length
//! A across the front at x = +E/2 with tails of length B bent back toward the reflector; the reflector is
//! a wire of length A across the back at x = −E/2 with tails of length D bent forward; the tail ends are
//! separated by the gap C, so the rectangle is E = B + C + D deep.

use std::fmt::Write as _;
use std::str::FromStr;

/// Speed of light, m/s; wavelength in metres is this divided by the frequency in hertz.
const SPEED_OF_LIGHT_M_S: f64 = 299_792_458.0;

/// Wire diameters (in wavelengths) the generator's regression was fitted over: Cebik's generator covers
/// 1E-5 to 1E-2 λ, and outside that the quadratic in log10(d/λ) is an extrapolation.
pub const WIRE_DIAMETER_RANGE_WL: (f64, f64) = (1e-5, 1e-2);

/// AWG gauges the standard formula is defined for: 0000 (written -3 here) through 40.
pub const AWG_RANGE: (i32, i32) = (-3, 40);

/// Why a design request was rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MoxonError {
    #[error("{name} must be a finite number > 0, got {value}")]
    NotPositive { name: &'static str, value: f64 },
    #[error(
        "{name} = {value_mm} mm is {ratio_wl:.3e} wavelengths at {freq_mhz} MHz; the Moxon regression is \
         valid for wire diameters from {min_wl:.0e} to {max_wl:.0e} wavelengths \
         ({min_mm:.4} mm to {max_mm:.1} mm at this frequency)"
    )]
    WireOutOfRange {
        name: &'static str,
        value_mm: f64,
        freq_mhz: f64,
        ratio_wl: f64,
        min_wl: f64,
        max_wl: f64,
        min_mm: f64,
        max_mm: f64,
    },
    #[error(
        "--awg: expected a gauge 0000, 000, 00, 0 (also written 4/0, 3/0, 2/0, 1/0, or -3 to 0) or 1 to 40 \
         without leading zeros, got `{value}`"
    )]
    BadAwg { value: String },
}

/// An American Wire Gauge size. `n` runs from −3 (0000) to 40.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Awg(i32);

impl Awg {
    pub fn new(n: i32) -> Result<Self, MoxonError> {
        if (AWG_RANGE.0..=AWG_RANGE.1).contains(&n) {
            Ok(Self(n))
        } else {
            Err(MoxonError::BadAwg { value: n.to_string() })
        }
    }

    pub fn gauge(self) -> i32 {
        self.0
    }

    /// Diameter by the defining formula d = 0.127 mm × 92^((36 − n) / 39).
    pub fn diameter_mm(self) -> f64 {
        0.127 * 92f64.powf((36 - self.0) as f64 / 39.0)
    }
}

/// The ways the gauges above 0 are written: `00` is `2/0`, and the formula's `n` is −1.
const AUGHT_GAUGES: [(&str, &str, &str, i32); 4] =
    [("0", "1/0", "0", 0), ("00", "2/0", "-1", -1), ("000", "3/0", "-2", -2), ("0000", "4/0", "-3", -3)];

impl FromStr for Awg {
    type Err = MoxonError;

    /// Accepts `1` … `40` written without leading zeros, and each aught gauge in its three spellings:
    /// `0` = `1/0`, `00` = `2/0` = `-1`, `000` = `3/0` = `-2`, `0000` = `4/0` = `-3`. Anything else,
    /// `014`, `00000`, `5/0`, `+14` or `1.5` among them, is an error rather than a guess.
    fn from_str(text: &str) -> Result<Self, MoxonError> {
        let bad = || MoxonError::BadAwg { value: text.to_string() };
        let trimmed = text.trim();
        let aught =
            AUGHT_GAUGES.iter().find(|(zeros, slash, minus, _)| [zeros, slash, minus].contains(&&trimmed));
        let n = match aught {
            Some(&(_, _, _, n)) => n,
            None if trimmed.starts_with(|c: char| ('1'..='9').contains(&c))
                && trimmed.bytes().all(|b| b.is_ascii_digit())
                && trimmed.len() <= 2 =>
            {
                trimmed.parse::<i32>().map_err(|_| bad())?
            }
            None => return Err(bad()),
        };
        Self::new(n).map_err(|_| bad())
    }
}

impl std::fmt::Display for Awg {
    /// The usual spelling: `14`, `0`, `2/0` … `4/0`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.0 {
            n if n >= 0 => write!(f, "{n}"),
            n => write!(f, "{}/0", 1 - n),
        }
    }
}

/// A Moxon rectangle for one frequency and wire. Dimensions are wire-centre to wire-centre, in cm.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct MoxonDesign {
    pub freq_mhz: f64,
    pub wire_diameter_mm: f64,
    pub wavelength_cm: f64,
    /// Width: the driven element and the reflector across the front and back.
    pub a_cm: f64,
    /// Driven-element tail.
    pub b_cm: f64,
    /// Gap between the tail ends.
    pub c_cm: f64,
    /// Reflector tail.
    pub d_cm: f64,
    /// Depth, B + C + D.
    pub e_cm: f64,
}

impl MoxonDesign {
    /// Designs the rectangle. `wire_name` names the input in errors (`--wire-mm`, `--awg 14`).
    pub fn new(freq_mhz: f64, wire_diameter_mm: f64, wire_name: &'static str) -> Result<Self, MoxonError> {
        if !(freq_mhz.is_finite() && freq_mhz > 0.0) {
            return Err(MoxonError::NotPositive { name: "--freq-mhz", value: freq_mhz });
        }
        if !(wire_diameter_mm.is_finite() && wire_diameter_mm > 0.0) {
            return Err(MoxonError::NotPositive { name: wire_name, value: wire_diameter_mm });
        }
        let wavelength_mm = SPEED_OF_LIGHT_M_S / (freq_mhz * 1e6) * 1e3;
        let ratio_wl = wire_diameter_mm / wavelength_mm;
        let (min_wl, max_wl) = WIRE_DIAMETER_RANGE_WL;
        if !(min_wl..=max_wl).contains(&ratio_wl) {
            return Err(MoxonError::WireOutOfRange {
                name: wire_name,
                value_mm: wire_diameter_mm,
                freq_mhz,
                ratio_wl,
                min_wl,
                max_wl,
                min_mm: min_wl * wavelength_mm,
                max_mm: max_wl * wavelength_mm,
            });
        }
        let d1 = ratio_wl.log10();
        let a_wl = -0.0008571428571 * d1 * d1 - 0.009571428571 * d1 + 0.3398571429;
        let b_wl = -0.002142857143 * d1 * d1 - 0.02035714286 * d1 + 0.008285714286;
        let c_wl = 0.001809523381 * d1 * d1 + 0.01780952402 * d1 + 0.05164285513;
        let d_wl = 0.001 * d1 + 0.07178571429;
        let wavelength_cm = wavelength_mm / 10.0;
        Ok(Self {
            freq_mhz,
            wire_diameter_mm,
            wavelength_cm,
            a_cm: a_wl * wavelength_cm,
            b_cm: b_wl * wavelength_cm,
            c_cm: c_wl * wavelength_cm,
            d_cm: d_wl * wavelength_cm,
            e_cm: (b_wl + c_wl + d_wl) * wavelength_cm,
        })
    }

    /// A NEC-2 input deck (free-format cards, as nec2c and 4nec2 read them): the six wires in free space,
    /// a 1 V source on the centre segment of the driven element, the design frequency, and a horizontal
    /// (θ = 90°) pattern every degree of φ, where φ = 0° is the beam direction.
    pub fn nec_deck(&self) -> String {
        let m_per_cm = 0.01;
        let half_a = self.a_cm / 2.0 * m_per_cm;
        let half_e = self.e_cm / 2.0 * m_per_cm;
        let b = self.b_cm * m_per_cm;
        let d = self.d_cm * m_per_cm;
        let radius_m = self.wire_diameter_mm / 2.0 * 1e-3;
        // About 60 segments per wavelength keeps every segment well under NEC's λ/10 limit while the
        // shortest wires (the tails) still get a segment of similar length to their neighbours.
        let segment_m = self.wavelength_cm * m_per_cm / 60.0;
        let segments = |length_m: f64| ((length_m / segment_m).round() as i64).max(1);
        // The source goes on the centre segment, so the driven element needs an odd count.
        let driven_segments = {
            let n = segments(2.0 * half_a).max(3);
            if n % 2 == 0 { n + 1 } else { n }
        };
        let wires: [(i64, [f64; 3], [f64; 3]); 6] = [
            (driven_segments, [half_e, -half_a, 0.0], [half_e, half_a, 0.0]),
            (segments(b), [half_e, half_a, 0.0], [half_e - b, half_a, 0.0]),
            (segments(b), [half_e, -half_a, 0.0], [half_e - b, -half_a, 0.0]),
            (segments(2.0 * half_a), [-half_e, -half_a, 0.0], [-half_e, half_a, 0.0]),
            (segments(d), [-half_e, half_a, 0.0], [-half_e + d, half_a, 0.0]),
            (segments(d), [-half_e, -half_a, 0.0], [-half_e + d, -half_a, 0.0]),
        ];
        let mut deck = String::new();
        // Writing to a String cannot fail.
        let _ = writeln!(
            deck,
            "CM Moxon rectangle for {:.4} MHz, wire diameter {:.4} mm (foxhunt moxon)",
            self.freq_mhz, self.wire_diameter_mm
        );
        let _ = writeln!(
            deck,
            "CM A={:.2} cm B={:.2} cm C={:.2} cm D={:.2} cm E={:.2} cm; beam toward +x (phi=0)",
            self.a_cm, self.b_cm, self.c_cm, self.d_cm, self.e_cm
        );
        let _ = writeln!(deck, "CM wire 1: driven element (fed at its centre), 2-3: its tails");
        let _ = writeln!(deck, "CM wire 4: reflector, 5-6: its tails; free space, lossless wire");
        let _ = writeln!(deck, "CE");
        for (index, (n, p1, p2)) in wires.iter().enumerate() {
            let _ = writeln!(
                deck,
                "GW {} {} {:.6} {:.6} {:.6} {:.6} {:.6} {:.6} {:.6e}",
                index + 1,
                n,
                p1[0],
                p1[1],
                p1[2],
                p2[0],
                p2[1],
                p2[2],
                radius_m
            );
        }
        let _ = writeln!(deck, "GE 0");
        let _ = writeln!(deck, "EX 0 1 {} 0 1.0 0.0", driven_segments / 2 + 1);
        let _ = writeln!(deck, "FR 0 1 0 0 {:.6} 0.0", self.freq_mhz);
        let _ = writeln!(deck, "RP 0 1 361 1000 90.0 0.0 0.0 1.0");
        let _ = writeln!(deck, "EN");
        deck
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The paper's table ("Antenna sizes produced by Moxon generator"), 14 AWG copper: f, A, B, C, D.
    const PAPER_TABLE: [(f64, f64, f64, f64, f64); 3] = [
        (217.335, 49.81, 6.84, 2.07, 9.51),
        (432.7, 24.88, 3.26, 1.20, 4.79),
        (782.0, 13.71, 1.71, 0.75, 2.66),
    ];

    #[test]
    fn reproduces_paper_table_within_a_millimetre() {
        let wire_mm = Awg::new(14).unwrap().diameter_mm();
        for (freq_mhz, a, b, c, d) in PAPER_TABLE {
            let design = MoxonDesign::new(freq_mhz, wire_mm, "--awg").unwrap();
            for (name, got, want) in
                [("A", design.a_cm, a), ("B", design.b_cm, b), ("C", design.c_cm, c), ("D", design.d_cm, d)]
            {
                assert!((got - want).abs() < 0.1, "{freq_mhz} MHz {name}: got {got:.3} cm, paper {want} cm");
            }
            assert!((design.e_cm - (design.b_cm + design.c_cm + design.d_cm)).abs() < 1e-12);
        }
    }

    #[test]
    fn awg_formula_matches_standard_table() {
        // Published AWG diameters, mm.
        for (gauge, mm) in [("14", 1.628), ("10", 2.588), ("0", 8.251), ("0000", 11.684), ("36", 0.127)] {
            let got = gauge.parse::<Awg>().unwrap().diameter_mm();
            assert!((got - mm).abs() < 0.001, "AWG {gauge}: {got}");
        }
    }

    /// Every spelling of every gauge, and the spellings that are not gauges.
    #[test]
    fn awg_spellings() {
        for (spellings, n, shown) in [
            (&["0000", "4/0", "-3"][..], -3, "4/0"),
            (&["000", "3/0", "-2"][..], -2, "3/0"),
            (&["00", "2/0", "-1"][..], -1, "2/0"),
            (&["0", "1/0"][..], 0, "0"),
            (&["1"][..], 1, "1"),
            (&["14", " 14 "][..], 14, "14"),
            (&["40"][..], 40, "40"),
        ] {
            for spelling in spellings {
                let awg: Awg = spelling.parse().unwrap_or_else(|e| panic!("{spelling:?}: {e}"));
                assert_eq!((awg.gauge(), awg.to_string().as_str()), (n, shown), "{spelling:?}");
            }
        }
        for n in 1..=40 {
            assert_eq!(n.to_string().parse::<Awg>().unwrap().gauge(), n);
        }
        for bad in [
            "41", "-4", "-0", "00000", "014", "0014", "01", "5/0", "0/0", "1/1", "+14", "fourteen", "",
            "1.5", "1e1", "١٤",
        ] {
            let err = bad.parse::<Awg>().unwrap_err().to_string();
            assert!(err.contains(&format!("got `{bad}`")) && err.contains("1/0"), "{bad:?}: {err}");
        }
    }

    #[test]
    fn rejects_bad_inputs_naming_the_option() {
        let err = MoxonDesign::new(0.0, 1.6, "--wire-mm").unwrap_err();
        assert!(err.to_string().contains("--freq-mhz"), "{err}");
        let err = MoxonDesign::new(f64::NAN, 1.6, "--wire-mm").unwrap_err();
        assert!(err.to_string().contains("--freq-mhz"), "{err}");
        let err = MoxonDesign::new(432.7, -1.0, "--wire-mm").unwrap_err();
        assert!(err.to_string().contains("--wire-mm"), "{err}");
        // 10 cm wire at 432.7 MHz is 0.14 λ: far outside the regression.
        let err = MoxonDesign::new(432.7, 100.0, "--wire-mm").unwrap_err();
        assert!(matches!(err, MoxonError::WireOutOfRange { .. }) && err.to_string().contains("--wire-mm"));
    }

    #[test]
    fn nec_deck_has_the_cards_in_order_and_a_centred_source() {
        let design = MoxonDesign::new(432.7, 1.628, "--wire-mm").unwrap();
        let deck = design.nec_deck();
        let cards: Vec<&str> = deck.lines().map(|l| &l[..2]).collect();
        let first_gw = cards.iter().position(|c| *c == "GW").unwrap();
        assert!(cards[..first_gw].iter().all(|c| *c == "CM" || *c == "CE"));
        assert_eq!(cards[first_gw - 1], "CE");
        assert_eq!(&cards[first_gw..], ["GW", "GW", "GW", "GW", "GW", "GW", "GE", "EX", "FR", "RP", "EN"]);
        let driven: Vec<&str> = deck.lines().find(|l| l.starts_with("GW 1 ")).unwrap().split(' ').collect();
        let n: i64 = driven[2].parse().unwrap();
        assert_eq!(n % 2, 1);
        let ex = deck.lines().find(|l| l.starts_with("EX")).unwrap();
        assert_eq!(ex, format!("EX 0 1 {} 0 1.0 0.0", n / 2 + 1));
        // Tail ends are the gap C apart along x.
        let x_end = |tag: &str| -> f64 {
            let f: Vec<f64> = deck
                .lines()
                .find(|l| l.starts_with(&format!("GW {tag} ")))
                .unwrap()
                .split(' ')
                .skip(3)
                .map(|v| v.parse().unwrap())
                .collect();
            f[3]
        };
        assert!(((x_end("2") - x_end("5")) * 100.0 - design.c_cm).abs() < 1e-3);
    }
}
