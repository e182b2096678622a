//! Drawing of one [`Series`] inside the plot area, for each [`Style`].
//!
//! Invalid values (NaN, infinite, non-positive on a log axis) are skipped: a line or a
//! band is broken at them, a point, bar or bin holding one is left out.

use super::axis::Scale;
use super::series::{Series, Style};
use super::svg::{polyline_data, Anchor, SvgWriter};

/// Stroke width of lines [px].
const LINE_WIDTH: f64 = 1.75;
/// Radius of point dots [px].
const DOT_RADIUS: f64 = 2.5;
/// Radius of labelled markers [px].
const MARKER_RADIUS: f64 = 3.5;
/// Half width of error-bar caps [px].
const CAP: f64 = 3.0;
/// Points closer than this to the previous kept one on both axes are dropped [px]:
/// invisible at 1x, and it keeps long recordings from making huge files.
const DECIMATE: f64 = 0.25;

/// Fill opacity of bands [-].
pub(crate) const BAND_OPACITY: f64 = 0.22;
/// Fill opacity of bars [-].
pub(crate) const BAR_OPACITY: f64 = 0.55;

/// Stroke attributes of a line in `color`.
pub(crate) fn stroke_attrs(color: &str, dashed: bool) -> String {
    let mut a = format!(
        "fill=\"none\" stroke=\"{color}\" stroke-width=\"{LINE_WIDTH}\" \
         stroke-linejoin=\"round\" stroke-linecap=\"round\""
    );
    if dashed {
        a.push_str(" stroke-dasharray=\"6 4\"");
    }
    a
}

/// Pixel position of a data point, if both coordinates can be shown.
fn point(xs: &Scale, ys: &Scale, x: f64, y: f64) -> Option<(f64, f64)> {
    Some((xs.map(x)?, ys.map(y)?))
}

/// Draws `s` in `color` on the axes `xs`, `ys`.
pub(crate) fn draw_series(w: &mut SvgWriter, s: &Series, color: &str, xs: &Scale, ys: &Scale) {
    match s.style {
        Style::Line => line(w, s, color, xs, ys),
        Style::Points => dots(w, s, color, xs, ys),
        Style::LinePoints => {
            line(w, s, color, xs, ys);
            dots(w, s, color, xs, ys);
        }
        Style::Steps => steps(w, s, color, xs, ys),
        Style::Bars => bars(w, s, color, xs, ys),
        Style::Band => band(w, s, color, xs, ys),
        Style::ErrorBars => error_bars(w, s, color, xs, ys),
        Style::Markers => markers(w, s, color, xs, ys),
    }
}

/// Splits the points into runs of valid ones, dropping near-duplicates inside a run.
fn runs(s: &Series, xs: &Scale, ys: &Scale) -> Vec<Vec<(f64, f64)>> {
    let mut out = Vec::new();
    let mut run: Vec<(f64, f64)> = Vec::new();
    let mut pending: Option<(f64, f64)> = None;
    for i in 0..s.point_count() {
        match point(xs, ys, s.x[i], s.y[i]) {
            Some(p) => {
                if let Some(&last) = run.last() {
                    let (dx, dy): (f64, f64) = (p.0 - last.0, p.1 - last.1);
                    if dx.abs() < DECIMATE && dy.abs() < DECIMATE {
                        pending = Some(p);
                        continue;
                    }
                }
                run.push(p);
                pending = None;
            }
            None => {
                run.extend(pending.take());
                out.push(std::mem::take(&mut run));
            }
        }
    }
    run.extend(pending);
    out.push(run);
    out.retain(|r| !r.is_empty());
    out
}

/// Most samples taken along one line segment for [`data_pixels`].
const MAX_SEGMENT_SAMPLES: usize = 100;

/// Pixel positions along what `s` draws (points, ends of bars and bands, samples every
/// ~8 px along lines), for keeping the legend off the data.
pub(crate) fn data_pixels(s: &Series, xs: &Scale, ys: &Scale) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    let along = |run: &[(f64, f64)], out: &mut Vec<(f64, f64)>| {
        out.extend_from_slice(run);
        for pair in run.windows(2) {
            let ((x0, y0), (x1, y1)) = (pair[0], pair[1]);
            let len = (x1 - x0).hypot(y1 - y0);
            let n = ((len / 8.0) as usize).min(MAX_SEGMENT_SAMPLES);
            for k in 1..n {
                let t = k as f64 / n as f64;
                out.push((x0 + t * (x1 - x0), y0 + t * (y1 - y0)));
            }
        }
    };
    match s.style {
        Style::Line | Style::LinePoints | Style::Points | Style::Markers => {
            for run in runs(s, xs, ys) {
                if s.style == Style::Points || s.style == Style::Markers {
                    out.extend(run);
                } else {
                    along(&run, &mut out);
                }
            }
        }
        Style::ErrorBars => {
            for i in 0..s.point_count() {
                for y in [
                    Some(s.y[i]),
                    s.y_low.get(i).copied(),
                    s.y_high.get(i).copied(),
                ] {
                    out.extend(y.and_then(|y| point(xs, ys, s.x[i], y)));
                }
            }
        }
        Style::Band => {
            for i in 0..s.point_count() {
                for y in [s.y_low[i], s.y_high[i]] {
                    out.extend(point(xs, ys, s.x[i], y));
                }
            }
        }
        Style::Steps | Style::Bars => {
            let base = ys.map_clamped(0.0);
            for i in 0..s.bin_count() {
                if let Some((a, b, h)) = bin(s, i, xs, ys) {
                    along(&[(a, base), (a, h), (b, h), (b, base)], &mut out);
                    if s.style == Style::Bars {
                        along(&[(0.5 * (a + b), base), (0.5 * (a + b), h)], &mut out);
                    }
                }
            }
        }
    }
    out
}

fn line(w: &mut SvgWriter, s: &Series, color: &str, xs: &Scale, ys: &Scale) {
    w.path(
        &polyline_data(&runs(s, xs, ys), false),
        &stroke_attrs(color, s.dashed),
    );
}

fn dots(w: &mut SvgWriter, s: &Series, color: &str, xs: &Scale, ys: &Scale) {
    let attrs = format!("fill=\"{color}\"");
    for i in 0..s.point_count() {
        if let Some((px, py)) = point(xs, ys, s.x[i], s.y[i]) {
            w.circle(px, py, DOT_RADIUS, &attrs);
        }
    }
}

/// One histogram bin in pixels: left edge, right edge, height.
fn bin(s: &Series, i: usize, xs: &Scale, ys: &Scale) -> Option<(f64, f64, f64)> {
    Some((xs.map(s.x[i])?, xs.map(s.x[i + 1])?, ys.map(s.y[i])?))
}

fn steps(w: &mut SvgWriter, s: &Series, color: &str, xs: &Scale, ys: &Scale) {
    let base = ys.map_clamped(0.0);
    let mut runs = Vec::new();
    let mut run: Vec<(f64, f64)> = Vec::new();
    for i in 0..s.bin_count() {
        match bin(s, i, xs, ys) {
            Some((a, b, h)) => {
                if run.is_empty() {
                    run.push((a, base));
                }
                run.push((a, h));
                run.push((b, h));
            }
            None => {
                if let Some(&(x, _)) = run.last() {
                    run.push((x, base));
                }
                runs.push(std::mem::take(&mut run));
            }
        }
    }
    if let Some(&(x, _)) = run.last() {
        run.push((x, base));
    }
    runs.push(run);
    w.path(&polyline_data(&runs, false), &stroke_attrs(color, s.dashed));
}

fn bars(w: &mut SvgWriter, s: &Series, color: &str, xs: &Scale, ys: &Scale) {
    let base = ys.map_clamped(0.0);
    let attrs = format!(
        "fill=\"{color}\" fill-opacity=\"{BAR_OPACITY}\" stroke=\"{color}\" stroke-width=\"1\""
    );
    for i in 0..s.bin_count() {
        if let Some((a, b, h)) = bin(s, i, xs, ys) {
            w.rect(a, base, b, h, &attrs);
        }
    }
}

fn band(w: &mut SvgWriter, s: &Series, color: &str, xs: &Scale, ys: &Scale) {
    let mut polys = Vec::new();
    let mut upper: Vec<(f64, f64)> = Vec::new();
    let mut lower: Vec<(f64, f64)> = Vec::new();
    let mut close = |upper: &mut Vec<(f64, f64)>, lower: &mut Vec<(f64, f64)>| {
        if upper.len() >= 2 {
            let mut poly = std::mem::take(upper);
            poly.extend(lower.drain(..).rev());
            polys.push(poly);
        }
        upper.clear();
        lower.clear();
    };
    for i in 0..s.point_count() {
        let p = (|| Some((xs.map(s.x[i])?, ys.map(s.y_low[i])?, ys.map(s.y_high[i])?)))();
        match p {
            Some((x, lo, hi)) => {
                upper.push((x, hi));
                lower.push((x, lo));
            }
            None => close(&mut upper, &mut lower),
        }
    }
    close(&mut upper, &mut lower);
    w.path(
        &polyline_data(&polys, true),
        &format!("fill=\"{color}\" fill-opacity=\"{BAND_OPACITY}\" stroke=\"none\""),
    );
}

fn error_bars(w: &mut SvgWriter, s: &Series, color: &str, xs: &Scale, ys: &Scale) {
    let n = s.point_count();
    let bar = format!("stroke=\"{color}\" stroke-width=\"1.25\"");
    for i in 0..n {
        let Some(px) = xs.map(s.x[i]) else { continue };
        let lo = s.y_low.get(i).and_then(|&v| ys.map(v));
        let hi = s.y_high.get(i).and_then(|&v| ys.map(v));
        if let (Some(lo), Some(hi)) = (lo, hi) {
            w.line(px, lo, px, hi, &bar);
            w.line(px - CAP, lo, px + CAP, lo, &bar);
            w.line(px - CAP, hi, px + CAP, hi, &bar);
        }
    }
    dots(w, s, color, xs, ys);
}

fn markers(w: &mut SvgWriter, s: &Series, color: &str, xs: &Scale, ys: &Scale) {
    let attrs = format!("fill=\"{color}\" stroke=\"#ffffff\" stroke-width=\"1\"");
    for i in 0..s.point_count() {
        if let Some((px, py)) = point(xs, ys, s.x[i], s.y[i]) {
            w.circle(px, py, MARKER_RADIUS, &attrs);
            if let Some(label) = s.labels.get(i) {
                w.text(
                    px + 6.0,
                    py - 6.0,
                    11.0,
                    Anchor::Start,
                    label,
                    "fill=\"#222222\"",
                );
            }
        }
    }
}

/// A swatch of `s`'s style for the legend, in the box `[x, x + 24] x [y - 5, y + 5]`.
pub(crate) fn swatch(w: &mut SvgWriter, style: Style, color: &str, dashed: bool, x: f64, y: f64) {
    let stroke = stroke_attrs(color, dashed);
    let dot = format!("fill=\"{color}\"");
    match style {
        Style::Line | Style::Steps => w.line(x, y, x + 24.0, y, &stroke),
        Style::Points => w.circle(x + 12.0, y, DOT_RADIUS + 0.5, &dot),
        Style::LinePoints => {
            w.line(x, y, x + 24.0, y, &stroke);
            w.circle(x + 12.0, y, DOT_RADIUS + 0.5, &dot);
        }
        Style::Bars => w.rect(
            x + 2.0,
            y - 5.0,
            x + 22.0,
            y + 5.0,
            &format!("fill=\"{color}\" fill-opacity=\"{BAR_OPACITY}\" stroke=\"{color}\""),
        ),
        Style::Band => w.rect(
            x,
            y - 5.0,
            x + 24.0,
            y + 5.0,
            &format!("fill=\"{color}\" fill-opacity=\"{BAND_OPACITY}\""),
        ),
        Style::ErrorBars => {
            let bar = format!("stroke=\"{color}\" stroke-width=\"1.25\"");
            w.line(x + 12.0, y - 5.0, x + 12.0, y + 5.0, &bar);
            w.circle(x + 12.0, y, DOT_RADIUS, &dot);
        }
        Style::Markers => w.circle(
            x + 12.0,
            y,
            MARKER_RADIUS,
            &format!("{dot} stroke=\"#ffffff\" stroke-width=\"1\""),
        ),
    }
}
