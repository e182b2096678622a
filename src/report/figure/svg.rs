//! The SVG text layer: escaping, compact numbers and a small element writer.
//!
//! Everything the figures emit passes through here, so the output is well-formed XML on
//! any input (text is escaped, control characters dropped, numbers always finite) and
//! byte-for-byte deterministic (numbers are written with a fixed precision).

use std::fmt::Write as _;

/// The font family named in every `<text>`; the PNG renderer provides it (embedded).
pub(crate) const FONT_FAMILY: &str = "DejaVu Sans";

/// Escapes text for an XML text node or a quoted attribute value.
///
/// `&`, `<`, `>`, `"` and `'` become entities; characters XML 1.0 forbids (the C0
/// controls other than tab, newline and carriage return) become spaces.
pub fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            '\t' | '\n' | '\r' => out.push(c),
            c if (c as u32) < 0x20 || c == '\u{FFFE}' || c == '\u{FFFF}' => out.push(' '),
            c => out.push(c),
        }
    }
    out
}

/// Writes a pixel coordinate with at most two decimals, trailing zeros trimmed.
///
/// Non-finite values become `0` and magnitudes are clamped to 1e6 px, so the output is
/// always a valid SVG number; callers skip invalid data before it gets here.
pub fn num(v: f64) -> String {
    let v = if v.is_finite() {
        v.clamp(-1.0e6, 1.0e6)
    } else {
        0.0
    };
    super::ticks::trim_zeros(format!("{v:.2}"))
}

/// Horizontal anchoring of a text element.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Anchor {
    /// Text starts at the point.
    Start,
    /// Text is centred on the point.
    Middle,
    /// Text ends at the point.
    End,
}

impl Anchor {
    fn as_str(self) -> &'static str {
        match self {
            Anchor::Start => "start",
            Anchor::Middle => "middle",
            Anchor::End => "end",
        }
    }
}

/// Appends SVG elements to a string; the document head and tail are written by
/// [`SvgWriter::new`] and [`SvgWriter::finish`].
#[derive(Debug)]
pub(crate) struct SvgWriter {
    out: String,
}

impl SvgWriter {
    /// Starts a document of `width` x `height` [px] on a white background.
    pub fn new(width: u32, height: u32) -> SvgWriter {
        let mut out = String::with_capacity(16 * 1024);
        let _ = write!(
            out,
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{width}\" height=\"{height}\" \
             viewBox=\"0 0 {width} {height}\" font-family=\"{FONT_FAMILY}, sans-serif\">\n\
             <rect x=\"0\" y=\"0\" width=\"{width}\" height=\"{height}\" fill=\"#ffffff\"/>\n"
        );
        SvgWriter { out }
    }

    /// Appends raw markup; the caller is responsible for it being well-formed.
    pub fn raw(&mut self, markup: &str) {
        self.out.push_str(markup);
    }

    /// A straight line from `(x1, y1)` to `(x2, y2)` [px]; `attrs` are extra attributes.
    pub fn line(&mut self, x1: f64, y1: f64, x2: f64, y2: f64, attrs: &str) {
        let _ = writeln!(
            self.out,
            "<line x1=\"{}\" y1=\"{}\" x2=\"{}\" y2=\"{}\" {attrs}/>",
            num(x1),
            num(y1),
            num(x2),
            num(y2)
        );
    }

    /// A rectangle spanning the two corners (in any order) [px].
    pub fn rect(&mut self, x1: f64, y1: f64, x2: f64, y2: f64, attrs: &str) {
        let (x, w) = (x1.min(x2), (x2 - x1).abs());
        let (y, h) = (y1.min(y2), (y2 - y1).abs());
        let _ = writeln!(
            self.out,
            "<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" {attrs}/>",
            num(x),
            num(y),
            num(w),
            num(h)
        );
    }

    /// A circle of radius `r` centred on `(cx, cy)` [px].
    pub fn circle(&mut self, cx: f64, cy: f64, r: f64, attrs: &str) {
        let _ = writeln!(
            self.out,
            "<circle cx=\"{}\" cy=\"{}\" r=\"{}\" {attrs}/>",
            num(cx),
            num(cy),
            num(r)
        );
    }

    /// A path with the given `d` data (already built from [`num`] values).
    pub fn path(&mut self, d: &str, attrs: &str) {
        if !d.is_empty() {
            let _ = writeln!(self.out, "<path d=\"{d}\" {attrs}/>");
        }
    }

    /// Text at `(x, y)` [px] (baseline), `size` [px], escaped here.
    pub fn text(&mut self, x: f64, y: f64, size: f64, anchor: Anchor, content: &str, attrs: &str) {
        if content.is_empty() {
            return;
        }
        let _ = writeln!(
            self.out,
            "<text x=\"{}\" y=\"{}\" font-size=\"{}\" text-anchor=\"{}\" {attrs}>{}</text>",
            num(x),
            num(y),
            num(size),
            anchor.as_str(),
            escape(content)
        );
    }

    /// Closes the document and returns it.
    pub fn finish(mut self) -> String {
        self.out.push_str("</svg>\n");
        self.out
    }
}

/// Builds path data `M x y L x y ...` from runs of points; each run is one sub-path,
/// runs with fewer than two points are dropped (a lone point draws no line).
pub(crate) fn polyline_data(runs: &[Vec<(f64, f64)>], closed: bool) -> String {
    let mut d = String::new();
    for run in runs.iter().filter(|r| r.len() >= 2) {
        for (i, &(x, y)) in run.iter().enumerate() {
            if !d.is_empty() {
                d.push(' ');
            }
            d.push(if i == 0 { 'M' } else { 'L' });
            d.push_str(&num(x));
            d.push(' ');
            d.push_str(&num(y));
        }
        if closed {
            d.push_str(" Z");
        }
    }
    d
}

/// Rough width of `text` at font `size` [px]: DejaVu Sans averages ~0.6 em per glyph.
/// Used for the legend box and the margins; a slight overestimate is harmless.
pub(crate) fn text_width(text: &str, size: f64) -> f64 {
    text.chars().count() as f64 * size * 0.6
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escape_replaces_markup_and_controls() {
        assert_eq!(
            escape("a<b & \"c\" 'd'>"),
            "a&lt;b &amp; &quot;c&quot; &apos;d&apos;&gt;"
        );
        assert_eq!(escape("x\u{0}y\u{1b}"), "x y ");
        assert_eq!(escape("σ [Pa]"), "σ [Pa]");
    }

    #[test]
    fn num_is_short_and_always_finite() {
        assert_eq!(num(1.0), "1");
        assert_eq!(num(1.5), "1.5");
        assert_eq!(num(1.23456), "1.23");
        assert_eq!(num(-0.001), "0");
        assert_eq!(num(f64::NAN), "0");
        assert_eq!(num(f64::INFINITY), "0");
        assert_eq!(num(1e300), "1000000");
        assert_eq!(num(100.0), "100");
    }

    #[test]
    fn polyline_skips_single_points() {
        let runs = vec![vec![(0.0, 0.0), (1.0, 2.0)], vec![(5.0, 5.0)]];
        assert_eq!(polyline_data(&runs, false), "M0 0 L1 2");
        assert_eq!(polyline_data(&runs, true), "M0 0 L1 2 Z");
    }

    #[test]
    fn writer_escapes_text() {
        let mut w = SvgWriter::new(10, 10);
        w.text(1.0, 2.0, 12.0, Anchor::Start, "<&>", "");
        let s = w.finish();
        assert!(s.contains("&lt;&amp;&gt;"));
        assert!(s.ends_with("</svg>\n"));
    }
}
