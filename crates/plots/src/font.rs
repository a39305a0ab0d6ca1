//! Text without system fonts: the Noto Sans embedded in the binary, under one family name.

use std::sync::OnceLock;

use plotters::style::FontStyle;

use crate::PlotError;

/// The font family every plot names; [`register_font`] gives it the embedded Noto Sans.
pub const FONT: &str = "sans-serif";

/// Gives the font family [`FONT`] the Noto Sans embedded in the binary (plotters' `ab_glyph`
/// text: no system fonts are looked up), once per process. Text cannot be laid out before.
pub fn register_font() -> Result<(), PlotError> {
    static LOADED: OnceLock<bool> = OnceLock::new();
    let loaded = *LOADED.get_or_init(|| {
        plotters::style::register_font(FONT, FontStyle::Normal, ttf_noto_sans::REGULAR).is_ok()
    });
    if loaded {
        Ok(())
    } else {
        Err(PlotError::Font)
    }
}
