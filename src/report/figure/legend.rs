//! The legend box: one row per labelled series, a swatch of its style and its label.

use super::draw::swatch;
use super::series::Series;
use super::svg::{text_width, Anchor, SvgWriter};

/// Where the legend box sits inside the plot area.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Legend {
    /// The corner that covers the fewest data (the default; ties go to the upper
    /// right, then upper left, lower right, lower left).
    #[default]
    Auto,
    /// Upper right corner.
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
/// skipped) inside the plot area `(left, top, right, bottom)` [px]; `data` are pixel
/// positions along the drawn data, for [`Legend::Auto`].
pub(crate) fn draw_legend(
    w: &mut SvgWriter,
    entries: &[(&Series, &str)],
    at: Legend,
    (left, top, right, bottom): (f64, f64, f64, f64),
    data: &[(f64, f64)],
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
    let place = |at: Legend| {
        let x = match at {
            Legend::TopLeft | Legend::BottomLeft => left + PAD,
            _ => right - PAD - box_w,
        };
        let y = match at {
            Legend::BottomLeft | Legend::BottomRight => bottom - PAD - box_h,
            _ => top + PAD,
        };
        (x, y)
    };
    let at = if at == Legend::Auto {
        let covered = |corner: Legend| {
            let (x, y) = place(corner);
            let inside = |&&(px, py): &&(f64, f64)| {
                px >= x - PAD && px <= x + box_w + PAD && py >= y - PAD && py <= y + box_h + PAD
            };
            data.iter().filter(inside).count()
        };
        let corners = [
            Legend::TopRight,
            Legend::TopLeft,
            Legend::BottomRight,
            Legend::BottomLeft,
        ];
        // min_by_key keeps the first of equal minima: the documented tie order.
        corners
            .into_iter()
            .min_by_key(|&c| covered(c))
            .unwrap_or(Legend::TopRight)
    } else {
        at
    };
    let (x, y) = place(at);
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
