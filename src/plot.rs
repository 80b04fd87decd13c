//! Shared plotting setup. plotters draws text with ab_glyph from a font we embed, so figures render the
//! same on a bare machine with no fontconfig or system fonts.

use std::sync::Once;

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
