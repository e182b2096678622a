//! [`Rose`]: a polar histogram of directions, the rose diagram granular physicists
//! draw for contact normals and contact-force directions.
//!
//! Angles follow the mathematical convention: 0 points right (+x), angles grow
//! counter-clockwise (towards +y, drawn upwards). Axial data (a contact normal `n` and
//! `-n` are the same direction) are binned over `[0, pi)` and drawn with the mirror
//! image over `[pi, 2 pi)`, so the rose is point-symmetric as the fabric it shows.

use std::f64::consts::PI;

use super::figure::SIZE_LIMITS;
use super::palette;
use super::png::{self, FigureError};
use super::svg::{polyline_data, Anchor, SvgWriter};
use super::ticks;

/// The angular range the bins of a [`Rose`] cover.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum RoseSpan {
    /// Bins cover `[0, pi)`, drawn also mirrored over `[pi, 2 pi)` (axial data such
    /// as contact normals; the default).
    #[default]
    Half,
    /// Bins cover `[0, 2 pi)` (oriented data, e.g. the direction of particle motion).
    Full,
}

impl RoseSpan {
    /// The angle the bins cover [rad].
    pub fn angle(self) -> f64 {
        match self {
            RoseSpan::Half => PI,
            RoseSpan::Full => 2.0 * PI,
        }
    }
}

/// A rose diagram: wedge `i` spans `[i, i + 1] * span / bins.len()` and its radius is
/// proportional to `bins[i]`.
#[derive(Clone, Debug, PartialEq)]
pub struct Rose {
    /// Title above the plot; empty for none.
    pub title: String,
    /// Value per angular bin, e.g. a contact count [-] or a mean normal force [N];
    /// NaN, infinite and negative values draw no wedge.
    pub bins: Vec<f64>,
    /// The range the bins cover (default: [`RoseSpan::Half`]).
    pub span: RoseSpan,
    /// What the radius shows, with its unit, e.g. `"mean normal force [N]"`; written
    /// under the plot.
    pub label: String,
    /// Small text lines under the plot, e.g. the fabric anisotropy.
    pub notes: Vec<String>,
    /// Palette index of the wedges (default: 0).
    pub color: usize,
    /// Image width [px] (default: 480), clamped to [`SIZE_LIMITS`].
    pub width: u32,
    /// Image height [px] (default: 480), clamped to [`SIZE_LIMITS`].
    pub height: u32,
}

/// Spacing of the angle spokes [deg].
const SPOKE_DEG: u32 = 30;
/// Direction along which the ring values are written [deg].
const RING_LABEL_DEG: f64 = 80.0;
/// Largest angular step of the polygon approximating a wedge's arc [rad] (2 deg).
const ARC_STEP: f64 = PI / 90.0;

impl Rose {
    /// A 480 x 480 px rose of `bins` over `span`.
    pub fn new(title: impl Into<String>, bins: Vec<f64>, span: RoseSpan) -> Rose {
        Rose {
            title: title.into(),
            bins,
            span,
            label: String::new(),
            notes: Vec::new(),
            color: 0,
            width: 480,
            height: 480,
        }
    }

    /// Sets the radius label.
    pub fn label(mut self, label: impl Into<String>) -> Rose {
        self.label = label.into();
        self
    }

    /// Width and height as drawn [px].
    pub fn size(&self) -> (u32, u32) {
        let (lo, hi) = SIZE_LIMITS;
        (self.width.clamp(lo, hi), self.height.clamp(lo, hi))
    }

    /// The rose as an SVG document (deterministic).
    pub fn to_svg(&self) -> String {
        let (width, height) = self.size();
        let (w, h) = (f64::from(width), f64::from(height));
        let top = if self.title.is_empty() { 10.0 } else { 34.0 };
        let text_lines = self.notes.len() + usize::from(!self.label.is_empty());
        let bottom = 8.0 + 15.0 * text_lines as f64;
        let space = 22.0; // for the angle labels around the circle
        let radius = ((w - 2.0 * space - 16.0) / 2.0)
            .min((h - top - bottom - 2.0 * space) / 2.0)
            .max(5.0);
        let (cx, cy) = (w / 2.0, top + space + radius);

        let vmax = self
            .bins
            .iter()
            .copied()
            .filter(|v| v.is_finite() && *v > 0.0)
            .fold(0.0, f64::max);
        let step = if vmax > 0.0 {
            ticks::linear_step(0.0, vmax)
        } else {
            0.2
        };
        let rings = if vmax > 0.0 {
            (vmax / step).ceil().clamp(1.0, 20.0)
        } else {
            5.0
        };
        let rmax = rings * step;
        let at = |theta: f64, r: f64| (cx + r * theta.cos(), cy - r * theta.sin());

        let mut out = SvgWriter::new(width, height);
        let grid = "fill=\"none\" stroke=\"#dddddd\" stroke-width=\"1\"";
        let ink = "fill=\"#333333\"";

        // Wedges first, grid over them stays readable since wedges are translucent.
        let color = palette::color(self.color);
        let n = self.bins.len();
        let copies = if self.span == RoseSpan::Half { 2 } else { 1 };
        let dtheta = self.span.angle() / n.max(1) as f64;
        let mut polys = Vec::new();
        for (i, &v) in self.bins.iter().enumerate() {
            if !(v.is_finite() && v > 0.0) {
                continue;
            }
            let r = radius * v / rmax;
            let steps = (dtheta / ARC_STEP).ceil().max(1.0) as usize;
            for k in 0..copies {
                let start = i as f64 * dtheta + k as f64 * PI;
                let mut poly = vec![(cx, cy)];
                poly.extend((0..=steps).map(|j| at(start + dtheta * j as f64 / steps as f64, r)));
                polys.push(poly);
            }
        }
        out.path(
            &polyline_data(&polys, true),
            &format!(
                "fill=\"{color}\" fill-opacity=\"0.55\" stroke=\"{color}\" \
                 stroke-width=\"1\" stroke-linejoin=\"round\""
            ),
        );

        // Rings with their values, spokes with their angles.
        for k in 1..=(rings as usize) {
            let r = radius * k as f64 / rings;
            out.circle(cx, cy, r, grid);
            // Along 80 deg: between spokes, clear of the "90°" label.
            let (lx, ly) = at(RING_LABEL_DEG.to_radians(), r);
            let label = ticks::format_tick(k as f64 * step, step);
            out.text(
                lx + 2.0,
                ly - 2.0,
                10.0,
                Anchor::Start,
                &label,
                "fill=\"#666666\"",
            );
        }
        for deg in (0..360).step_by(SPOKE_DEG as usize) {
            let theta = f64::from(deg).to_radians();
            let (x, y) = at(theta, radius);
            out.line(cx, cy, x, y, grid);
            let (lx, ly) = at(theta, radius + 12.0);
            let anchor = match deg {
                90 | 270 => Anchor::Middle,
                d if !(90..=270).contains(&d) => Anchor::Start,
                _ => Anchor::End,
            };
            out.text(lx, ly + 4.0, 11.0, anchor, &format!("{deg}°"), ink);
        }
        out.circle(
            cx,
            cy,
            radius,
            "fill=\"none\" stroke=\"#333333\" stroke-width=\"1\"",
        );

        out.text(
            w / 2.0,
            22.0,
            15.0,
            Anchor::Middle,
            &self.title,
            "fill=\"#111111\"",
        );
        let mut y = h - bottom + 4.0;
        if !self.label.is_empty() {
            y += 15.0;
            out.text(
                8.0,
                y,
                11.0,
                Anchor::Start,
                &format!("radius: {}", self.label),
                ink,
            );
        }
        for note in &self.notes {
            y += 15.0;
            out.text(8.0, y, 11.0, Anchor::Start, note, ink);
        }
        out.finish()
    }

    /// The rose as a PNG at 1 px per SVG unit.
    pub fn to_png(&self) -> Result<Vec<u8>, FigureError> {
        self.to_png_scaled(1.0)
    }

    /// The rose as a PNG at `scale` [-] pixels per SVG unit.
    pub fn to_png_scaled(&self, scale: f32) -> Result<Vec<u8>, FigureError> {
        png::to_png(&self.to_svg(), scale)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parses(svg: &str) {
        resvg::usvg::Tree::from_str(svg, &png::options()).expect("rose SVG parses");
    }

    #[test]
    fn half_rose_is_point_symmetric() {
        // One bin over [0, pi/2) only: the wedge and its mirror over [pi, 3 pi/2).
        let rose = Rose::new("normals", vec![1.0, 0.0], RoseSpan::Half);
        let pix = png::render(&rose.to_svg(), 1.0).unwrap();
        let (w, h) = rose.size();
        let (cx, cy) = (w / 2, 34 + 22 + (h - 34 - 8 - 44) / 2);
        let filled = |x: u32, y: u32| pix.pixel(x, y).map(|p| p.red() < 200).unwrap_or(false);
        // Up-right quadrant (0..90 deg) and down-left (180..270 deg) are filled,
        // the other two are not.
        assert!(filled(cx + 60, cy - 60), "first quadrant");
        assert!(filled(cx - 60, cy + 60), "third quadrant");
        assert!(!filled(cx - 60, cy - 60), "second quadrant");
        assert!(!filled(cx + 60, cy + 60), "fourth quadrant");
    }

    #[test]
    fn awkward_bins_do_not_break_it() {
        for bins in [
            vec![],
            vec![0.0; 4],
            vec![f64::NAN, -1.0, f64::INFINITY, 2.0],
            vec![1.0],
            vec![1.0; 720],
        ] {
            for span in [RoseSpan::Half, RoseSpan::Full] {
                let svg = Rose::new("<&>", bins.clone(), span).label("f [N]").to_svg();
                assert!(!svg.contains("NaN") && !svg.contains("inf"));
                parses(&svg);
            }
        }
    }

    #[test]
    fn png_has_requested_size() {
        let mut rose = Rose::new("", vec![1.0, 2.0, 3.0], RoseSpan::Full);
        rose.width = 300;
        rose.height = 200;
        let png = rose.to_png().unwrap();
        assert_eq!(&png[16..24], &[0, 0, 1, 44, 0, 0, 0, 200]);
    }
}
