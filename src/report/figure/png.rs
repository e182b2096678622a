//! PNG rendering of a figure's SVG with resvg, using an embedded DejaVu Sans.
//!
//! The font comes from the `dejavu` crate (its TTF bytes are compiled in) and is the
//! only font in the database handed to usvg; system fonts are never looked up, so the
//! pixels depend on nothing installed on the machine.

use std::sync::{Arc, OnceLock};

use resvg::tiny_skia::{Color, Pixmap, Transform};
use resvg::usvg::{self, fontdb};

use super::svg::FONT_FAMILY;

/// Why a figure could not be rendered to PNG.
#[derive(Debug, thiserror::Error)]
pub enum FigureError {
    /// The SVG did not parse (a bug in the figure code, reported rather than hidden).
    #[error("figure SVG did not parse: {0}")]
    Svg(#[from] usvg::Error),
    /// The scale factor is not a finite number > 0.
    #[error("PNG scale must be finite and > 0, got {scale}")]
    Scale {
        /// The requested scale factor [-].
        scale: f32,
    },
    /// No pixel buffer of that size could be made (zero or too large).
    #[error("cannot make a {width} x {height} px image")]
    Size {
        /// Requested width [px].
        width: u32,
        /// Requested height [px].
        height: u32,
    },
    /// PNG encoding failed.
    #[error("PNG encoding failed: {0}")]
    Encode(String),
}

/// The font database: DejaVu Sans only, built once.
fn font_db() -> Arc<fontdb::Database> {
    static DB: OnceLock<Arc<fontdb::Database>> = OnceLock::new();
    DB.get_or_init(|| {
        let mut db = fontdb::Database::new();
        db.load_font_data(dejavu::sans::regular().to_vec());
        db.set_sans_serif_family(FONT_FAMILY);
        Arc::new(db)
    })
    .clone()
}

/// Parse options: the embedded font database, DejaVu Sans as the default family.
pub(crate) fn options() -> usvg::Options<'static> {
    usvg::Options {
        font_family: FONT_FAMILY.to_string(),
        fontdb: font_db(),
        ..usvg::Options::default()
    }
}

/// Renders `svg` at `scale` [-] (1 = one pixel per SVG unit) on white.
pub(crate) fn render(svg: &str, scale: f32) -> Result<Pixmap, FigureError> {
    if !(scale.is_finite() && scale > 0.0) {
        return Err(FigureError::Scale { scale });
    }
    let tree = usvg::Tree::from_str(svg, &options())?;
    let size = tree.size();
    let width = (size.width() * scale).ceil() as u32;
    let height = (size.height() * scale).ceil() as u32;
    // 2^14 px a side keeps one buffer under 1 GiB.
    let too_big = width > 16384 || height > 16384;
    let mut pixmap = (!too_big)
        .then(|| Pixmap::new(width, height))
        .flatten()
        .ok_or(FigureError::Size { width, height })?;
    pixmap.fill(Color::WHITE);
    resvg::render(
        &tree,
        Transform::from_scale(scale, scale),
        &mut pixmap.as_mut(),
    );
    Ok(pixmap)
}

/// Renders `svg` at `scale` and encodes it as PNG.
pub(crate) fn to_png(svg: &str, scale: f32) -> Result<Vec<u8>, FigureError> {
    render(svg, scale)?
        .encode_png()
        .map_err(|e| FigureError::Encode(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_embedded_font_is_the_only_one() {
        let db = font_db();
        assert_eq!(db.len(), 1);
        assert!(db
            .faces()
            .any(|f| f.families.iter().any(|(name, _)| name == FONT_FAMILY)));
    }

    #[test]
    fn bad_scale_and_bad_svg_are_errors() {
        let svg = "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"4\" height=\"4\"/>";
        assert!(matches!(render(svg, 0.0), Err(FigureError::Scale { .. })));
        assert!(matches!(render("<svg", 1.0), Err(FigureError::Svg(_))));
        assert!(render(svg, 2.0).is_ok());
    }
}
