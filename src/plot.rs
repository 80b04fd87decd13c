//! Shared plotting setup. plotters draws text with ab_glyph from a font we embed, so figures render the
//! same on a bare machine with no fontconfig or system fonts.

use std::sync::Once;

use plotters::style::RGBColor;

static FONT_BYTES: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

/// Registers the embedded font as `sans-serif`; call before drawing any text. Idempotent.
pub fn init_fonts() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The font is compiled in and known to parse, so a failure here is a build defect.
        if plotters::style::register_font("sans-serif", plotters::style::FontStyle::Normal, FONT_BYTES)
            .is_err()
        {
            tracing::error!("embedded font failed to load; figures will have no text");
        }
    });
}

/// The series colours of every figure (matplotlib's first five, which readers know).
pub const COLOURS: [RGBColor; 5] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
];

/// A plotters error as this program reports it.
pub fn err(e: impl std::fmt::Display) -> anyhow::Error {
    anyhow::anyhow!("drawing: {e}")
}
