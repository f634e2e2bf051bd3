//! The label font of every picture (plots and renders).

use plotters::style::FontStyle;
use std::sync::OnceLock;

/// DejaVu Sans, shipped in `assets/fonts/` (its licence is beside it), so that labels never
/// depend on what fonts a machine has. `DEXMAP_FONT` may name another TTF file.
const FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

/// Registers the label font once; an error names the file when `DEXMAP_FONT` is unusable (the
/// built-in font cannot fail, so an error is always that setting's: the CLI's exit 2).
pub fn ensure_font() -> Result<(), String> {
    static DONE: OnceLock<Result<(), String>> = OnceLock::new();
    DONE.get_or_init(|| {
        let bytes: &'static [u8] = match std::env::var("DEXMAP_FONT") {
            Ok(path) => {
                let data = std::fs::read(&path)
                    .map_err(|e| format!("DEXMAP_FONT={path}: cannot read the font: {e}"))?;
                Box::leak(data.into_boxed_slice())
            }
            Err(_) => FONT,
        };
        plotters::style::register_font("sans-serif", FontStyle::Normal, bytes)
            .map_err(|_| "the label font is not a valid TrueType font (DEXMAP_FONT)".to_string())
    })
    .clone()
}
