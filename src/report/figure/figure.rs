//! [`Figure`]: an x-y plot with title, axes, grid, series, legend and notes, written
//! as SVG and rendered to PNG from that same SVG.

use super::axis::{Axis, Scale};
use super::draw::{data_pixels, draw_series};
use super::legend::{draw_legend, Legend};
use super::palette;
use super::png::{self, FigureError};
use super::series::Series;
use super::svg::{num, text_width, Anchor, SvgWriter};

/// Smallest and largest width or height a figure is drawn at [px].
pub const SIZE_LIMITS: (u32, u32) = (64, 8192);

/// Colour of grid lines.
const GRID: &str = "#e6e6e6";
/// Colour of the frame, ticks and labels.
const INK: &str = "#333333";
/// Font sizes [px]: title, axis labels, tick labels, notes.
const TITLE_FONT: f64 = 15.0;
const LABEL_FONT: f64 = 13.0;
const TICK_FONT: f64 = 11.0;
const NOTE_FONT: f64 = 11.0;
/// Height of one line of notes [px].
const NOTE_ROW: f64 = 15.0;
/// Tick length [px].
const TICK: f64 = 5.0;

/// The plot area and axes of a figure as drawn.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Layout {
    /// Image size [px].
    pub width: u32,
    /// Image size [px].
    pub height: u32,
    /// Plot area edges [px].
    pub left: f64,
    pub top: f64,
    pub right: f64,
    pub bottom: f64,
    /// The x axis, mapped onto `[left, right]`.
    pub xs: Scale,
    /// The y axis, mapped onto `[bottom, top]`.
    pub ys: Scale,
}

/// An x-y plot.
///
/// ```
/// use granlab::report::figure::{Axis, Figure, Series};
///
/// let mut fig = Figure::new("Triaxial test", Axis::new("strain [-]"), Axis::new("stress [Pa]"));
/// fig.push(Series::line("trial 1", vec![0.0, 0.01, 0.02], vec![0.0, 4.0e4, 5.0e4]));
/// fig.notes.push("peak 5.0e4 Pa at 2 % strain".to_string());
/// let svg = fig.to_svg();
/// assert!(svg.starts_with("<svg"));
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct Figure {
    /// Title above the plot; empty for none.
    pub title: String,
    /// Horizontal axis.
    pub x: Axis,
    /// Vertical axis.
    pub y: Axis,
    /// Data, drawn in order (later ones on top).
    pub series: Vec<Series>,
    /// Small text lines under the plot, e.g. fit results.
    pub notes: Vec<String>,
    /// Where the legend goes (default: [`Legend::Auto`]).
    pub legend: Legend,
    /// Image width [px] (default: 720), clamped to [`SIZE_LIMITS`].
    pub width: u32,
    /// Image height [px] (default: 480), clamped to [`SIZE_LIMITS`].
    pub height: u32,
}

impl Figure {
    /// An empty 720 x 480 px figure.
    pub fn new(title: impl Into<String>, x: Axis, y: Axis) -> Figure {
        Figure {
            title: title.into(),
            x,
            y,
            series: Vec::new(),
            notes: Vec::new(),
            legend: Legend::default(),
            width: 720,
            height: 480,
        }
    }

    /// Adds a series.
    pub fn push(&mut self, s: Series) -> &mut Self {
        self.series.push(s);
        self
    }

    /// Adds a line of notes under the plot.
    pub fn note(&mut self, line: impl Into<String>) -> &mut Self {
        self.notes.push(line.into());
        self
    }

    /// Width and height as drawn [px].
    pub fn size(&self) -> (u32, u32) {
        let (lo, hi) = SIZE_LIMITS;
        (self.width.clamp(lo, hi), self.height.clamp(lo, hi))
    }

    /// Where everything goes: margins and the two resolved axes.
    pub(crate) fn layout(&self) -> Layout {
        let (width, height) = self.size();
        let (w, h) = (f64::from(width), f64::from(height));

        let top = if self.title.is_empty() { 14.0 } else { 36.0 };
        let bottom_margin = 44.0 + 6.0 + NOTE_ROW * self.notes.len() as f64;
        let bottom = (h - bottom_margin).max(top + 10.0);

        // The y ticks' labels set the left margin, and ticks do not depend on pixels.
        let ys = Scale::resolve(
            &self.y,
            self.series.iter().flat_map(|s| s.y_extent()),
            bottom,
            top,
        );
        let label_w = ys
            .ticks()
            .iter()
            .map(|&v| text_width(&ys.tick_label(v), TICK_FONT))
            .fold(0.0, f64::max);
        let y_title = if self.y.label.is_empty() { 0.0 } else { 22.0 };
        let left = (8.0 + y_title + label_w + TICK + 4.0).min(w / 2.0);
        let right = (w - 20.0).max(left + 10.0);

        let xs = Scale::resolve(
            &self.x,
            self.series.iter().flat_map(|s| s.x_extent()),
            left,
            right,
        );
        Layout {
            width,
            height,
            left,
            top,
            right,
            bottom,
            xs,
            ys,
        }
    }

    /// The figure as an SVG document (deterministic: the same figure gives the same bytes).
    pub fn to_svg(&self) -> String {
        let Layout {
            width,
            height,
            left,
            top,
            right,
            bottom,
            xs,
            ys,
        } = self.layout();
        let w = f64::from(width);
        let y_ticks = ys.ticks();
        let y_labels: Vec<String> = y_ticks.iter().map(|&v| ys.tick_label(v)).collect();

        let mut out = SvgWriter::new(width, height);
        out.raw(&format!(
            "<defs><clipPath id=\"plot-area\"><rect x=\"{}\" y=\"{}\" width=\"{}\" \
             height=\"{}\"/></clipPath></defs>\n",
            num(left),
            num(top),
            num(right - left),
            num(bottom - top)
        ));

        // Grid.
        let grid = format!("stroke=\"{GRID}\" stroke-width=\"1\"");
        let x_ticks = xs.ticks();
        for &t in &x_ticks {
            if let Some(px) = xs.map(t) {
                out.line(px, top, px, bottom, &grid);
            }
        }
        for &t in &y_ticks {
            if let Some(py) = ys.map(t) {
                out.line(left, py, right, py, &grid);
            }
        }

        // Data, clipped to the plot area.
        let colors = palette::assign(&self.series.iter().map(|s| s.color).collect::<Vec<_>>());
        out.raw("<g clip-path=\"url(#plot-area)\">\n");
        for (s, &c) in self.series.iter().zip(&colors) {
            draw_series(&mut out, s, palette::color(c), &xs, &ys);
        }
        out.raw("</g>\n");

        // Frame, ticks, tick labels.
        out.rect(
            left,
            top,
            right,
            bottom,
            &format!("fill=\"none\" stroke=\"{INK}\" stroke-width=\"1\""),
        );
        let ink = format!("stroke=\"{INK}\" stroke-width=\"1\"");
        let text = format!("fill=\"{INK}\"");
        for &t in &x_ticks {
            if let Some(px) = xs.map(t) {
                out.line(px, bottom, px, bottom + TICK, &ink);
                let label = xs.tick_label(t);
                out.text(
                    px,
                    bottom + TICK + 13.0,
                    TICK_FONT,
                    Anchor::Middle,
                    &label,
                    &text,
                );
            }
        }
        for (&t, label) in y_ticks.iter().zip(&y_labels) {
            if let Some(py) = ys.map(t) {
                out.line(left - TICK, py, left, py, &ink);
                let x = left - TICK - 3.0;
                out.text(
                    x,
                    py + TICK_FONT * 0.35,
                    TICK_FONT,
                    Anchor::End,
                    label,
                    &text,
                );
            }
        }

        // Axis labels and title.
        let mid_x = 0.5 * (left + right);
        let mid_y = 0.5 * (top + bottom);
        out.text(
            mid_x,
            bottom + 38.0,
            LABEL_FONT,
            Anchor::Middle,
            &self.x.label,
            &text,
        );
        let (lx, ly) = (8.0 + LABEL_FONT, mid_y);
        let rotate = format!("{text} transform=\"rotate(-90 {} {})\"", num(lx), num(ly));
        out.text(lx, ly, LABEL_FONT, Anchor::Middle, &self.y.label, &rotate);
        out.text(
            w / 2.0,
            23.0,
            TITLE_FONT,
            Anchor::Middle,
            &self.title,
            "fill=\"#111111\"",
        );

        // Legend and notes.
        let entries: Vec<(&Series, &str)> = self
            .series
            .iter()
            .zip(&colors)
            .map(|(s, &c)| (s, palette::color(c)))
            .collect();
        let data: Vec<(f64, f64)> = if self.legend == Legend::Auto {
            self.series
                .iter()
                .flat_map(|s| data_pixels(s, &xs, &ys))
                .collect()
        } else {
            Vec::new()
        };
        let area = (left, top, right, bottom);
        draw_legend(&mut out, &entries, self.legend, area, &data);
        for (i, note) in self.notes.iter().enumerate() {
            let y = bottom + 44.0 + NOTE_ROW * (i as f64 + 1.0);
            out.text(left, y, NOTE_FONT, Anchor::Start, note, &text);
        }
        out.finish()
    }

    /// The figure as a PNG at 1 px per SVG unit (`width` x `height` pixels).
    pub fn to_png(&self) -> Result<Vec<u8>, FigureError> {
        self.to_png_scaled(1.0)
    }

    /// The figure as a PNG at `scale` [-] pixels per SVG unit (2 for high-DPI screens).
    pub fn to_png_scaled(&self, scale: f32) -> Result<Vec<u8>, FigureError> {
        png::to_png(&self.to_svg(), scale)
    }
}
