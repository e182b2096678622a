//! The legend box: one row per labelled series, a swatch of its style and its label.

use super::draw::swatch;
use super::series::Series;
use super::svg::{text_width, Anchor, SvgWriter};

/// Where the legend box sits inside the plot area.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Legend {
    /// Upper right corner (the default).
    #[default]
    TopRight,
    /// Upper left corner.
    TopLeft,
    /// Lower right corner.
    BottomRight,
    /// Lower left corner.
    BottomLeft,
    /// No legend.
    Hidden,
}

/// Font size of legend text [px].
const FONT: f64 = 11.0;
/// Height of one legend row [px].
const ROW: f64 = 16.0;
/// Inner padding of the box and its distance from the plot frame [px].
const PAD: f64 = 6.0;

/// Draws the legend for `entries` (series and their colours; unlabelled ones are
/// skipped) inside the plot area `(left, top, right, bottom)` [px].
pub(crate) fn draw_legend(
    w: &mut SvgWriter,
    entries: &[(&Series, &str)],
    at: Legend,
    (left, top, right, bottom): (f64, f64, f64, f64),
) {
    let rows: Vec<&(&Series, &str)> = entries
        .iter()
        .filter(|(s, _)| !s.label.is_empty())
        .collect();
    if rows.is_empty() || at == Legend::Hidden {
        return;
    }
    let text_w = rows
        .iter()
        .map(|(s, _)| text_width(&s.label, FONT))
        .fold(0.0, f64::max);
    let box_w = PAD + 24.0 + PAD + text_w + PAD;
    let box_h = rows.len() as f64 * ROW + PAD;
    let x = match at {
        Legend::TopLeft | Legend::BottomLeft => left + PAD,
        _ => right - PAD - box_w,
    };
    let y = match at {
        Legend::BottomLeft | Legend::BottomRight => bottom - PAD - box_h,
        _ => top + PAD,
    };
    w.rect(
        x,
        y,
        x + box_w,
        y + box_h,
        "fill=\"#ffffff\" fill-opacity=\"0.85\" stroke=\"#bbbbbb\" stroke-width=\"1\"",
    );
    for (i, (s, color)) in rows.iter().enumerate() {
        let cy = y + PAD / 2.0 + ROW * (i as f64 + 0.5);
        swatch(w, s.style, color, s.dashed, x + PAD, cy);
        w.text(
            x + PAD + 24.0 + PAD,
            cy + FONT * 0.35,
            FONT,
            Anchor::Start,
            &s.label,
            "fill=\"#222222\"",
        );
    }
}
