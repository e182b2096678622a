//! One data set in a figure and how it is drawn.

/// How a [`Series`] is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Style {
    /// A line through `(x[i], y[i])`; a NaN or infinite value breaks it into segments.
    Line,
    /// A dot at each `(x[i], y[i])`.
    Points,
    /// A line with a dot at each point.
    LinePoints,
    /// Histogram outline: `x` are bin edges (`x.len() == y.len() + 1`), `y[i]` the height
    /// of the bin `[x[i], x[i+1]]`; the outline starts and ends on the baseline.
    Steps,
    /// Filled histogram bars: `x` are bin edges as for [`Style::Steps`].
    Bars,
    /// Translucent area between `y_low[i]` and `y_high[i]` along `x[i]` (`y` unused),
    /// e.g. a ±σ band over trials; a NaN breaks the band.
    Band,
    /// A dot at `(x[i], y[i])` with a vertical bar from `y_low[i]` to `y_high[i]`.
    ErrorBars,
    /// Labelled points: `labels[i]` is written next to the marker at `(x[i], y[i])`,
    /// e.g. the peak and the residual on a stress-strain curve.
    Markers,
}

/// One data set: values, style and legend entry.
///
/// Lengths need not match: each style uses as many points as all its arrays provide
/// and ignores the rest.
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    /// Legend text; empty keeps the series out of the legend.
    pub label: String,
    /// How the data are drawn.
    pub style: Style,
    /// Abscissae [x axis units] (bin edges for [`Style::Steps`] and [`Style::Bars`]).
    pub x: Vec<f64>,
    /// Ordinates [y axis units].
    pub y: Vec<f64>,
    /// Lower ends for [`Style::Band`] and [`Style::ErrorBars`] [y axis units].
    pub y_low: Vec<f64>,
    /// Upper ends for [`Style::Band`] and [`Style::ErrorBars`] [y axis units].
    pub y_high: Vec<f64>,
    /// Point labels for [`Style::Markers`].
    pub labels: Vec<String>,
    /// Palette index (wraps); `None` (the default) takes the next colour no other series
    /// names. A band and its mean line share a colour by naming the same index.
    pub color: Option<usize>,
    /// Dashed line (default: false), e.g. for a fit or a reference curve.
    pub dashed: bool,
}

impl Series {
    /// A series of `style` with only `x` and `y` set.
    pub fn new(label: impl Into<String>, style: Style, x: Vec<f64>, y: Vec<f64>) -> Series {
        Series {
            label: label.into(),
            style,
            x,
            y,
            y_low: Vec::new(),
            y_high: Vec::new(),
            labels: Vec::new(),
            color: None,
            dashed: false,
        }
    }

    /// A line through the points.
    pub fn line(label: impl Into<String>, x: Vec<f64>, y: Vec<f64>) -> Series {
        Series::new(label, Style::Line, x, y)
    }

    /// Dots at the points.
    pub fn points(label: impl Into<String>, x: Vec<f64>, y: Vec<f64>) -> Series {
        Series::new(label, Style::Points, x, y)
    }

    /// A line with dots at the points.
    pub fn line_points(label: impl Into<String>, x: Vec<f64>, y: Vec<f64>) -> Series {
        Series::new(label, Style::LinePoints, x, y)
    }

    /// A histogram outline over bin `edges` (one more than `heights`).
    pub fn steps(label: impl Into<String>, edges: Vec<f64>, heights: Vec<f64>) -> Series {
        Series::new(label, Style::Steps, edges, heights)
    }

    /// Filled histogram bars over bin `edges` (one more than `heights`).
    pub fn bars(label: impl Into<String>, edges: Vec<f64>, heights: Vec<f64>) -> Series {
        Series::new(label, Style::Bars, edges, heights)
    }

    /// A translucent band between `low` and `high` along `x`.
    pub fn band(label: impl Into<String>, x: Vec<f64>, low: Vec<f64>, high: Vec<f64>) -> Series {
        Series {
            y_low: low,
            y_high: high,
            ..Series::new(label, Style::Band, x, Vec::new())
        }
    }

    /// Points with vertical error bars from `low` to `high`.
    pub fn error_bars(
        label: impl Into<String>,
        x: Vec<f64>,
        y: Vec<f64>,
        low: Vec<f64>,
        high: Vec<f64>,
    ) -> Series {
        Series {
            y_low: low,
            y_high: high,
            ..Series::new(label, Style::ErrorBars, x, y)
        }
    }

    /// Markers with a text label each.
    pub fn markers(
        label: impl Into<String>,
        x: Vec<f64>,
        y: Vec<f64>,
        labels: Vec<String>,
    ) -> Series {
        Series {
            labels,
            ..Series::new(label, Style::Markers, x, y)
        }
    }

    /// Sets the palette index.
    pub fn color(mut self, index: usize) -> Series {
        self.color = Some(index);
        self
    }

    /// Draws the line dashed.
    pub fn dashed(mut self) -> Series {
        self.dashed = true;
        self
    }

    /// Number of bins of a [`Style::Steps`] or [`Style::Bars`] series.
    pub(crate) fn bin_count(&self) -> usize {
        self.y.len().min(self.x.len().saturating_sub(1))
    }

    /// Number of usable points for the other styles.
    pub(crate) fn point_count(&self) -> usize {
        let n = self.x.len();
        match self.style {
            Style::Band => n.min(self.y_low.len()).min(self.y_high.len()),
            Style::Markers | Style::ErrorBars | Style::Line | Style::Points | Style::LinePoints => {
                n.min(self.y.len())
            }
            Style::Steps | Style::Bars => self.bin_count(),
        }
    }

    /// The x values the axis must show.
    pub(crate) fn x_extent(&self) -> Vec<f64> {
        match self.style {
            Style::Steps | Style::Bars => {
                let n = self.bin_count();
                if n == 0 {
                    Vec::new()
                } else {
                    self.x[..=n].to_vec()
                }
            }
            _ => self.x[..self.point_count()].to_vec(),
        }
    }

    /// The y values the axis must show (histograms include their zero baseline).
    pub(crate) fn y_extent(&self) -> Vec<f64> {
        let n = self.point_count();
        match self.style {
            Style::Steps | Style::Bars => {
                let mut v = self.y[..n].to_vec();
                if n > 0 {
                    v.push(0.0);
                }
                v
            }
            Style::Band => {
                let mut v = self.y_low[..n].to_vec();
                v.extend_from_slice(&self.y_high[..n]);
                v
            }
            Style::ErrorBars => {
                let mut v = self.y[..n].to_vec();
                v.extend(self.y_low.iter().take(n));
                v.extend(self.y_high.iter().take(n));
                v
            }
            _ => self.y[..n].to_vec(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mismatched_lengths_use_the_common_part() {
        let s = Series::line("a", vec![1.0, 2.0, 3.0], vec![1.0]);
        assert_eq!(s.point_count(), 1);
        assert_eq!(s.x_extent(), [1.0]);
        let h = Series::steps("h", vec![0.0, 1.0, 2.0], vec![5.0, 6.0, 7.0]);
        assert_eq!(h.bin_count(), 2);
        assert_eq!(h.x_extent(), [0.0, 1.0, 2.0]);
        assert_eq!(h.y_extent(), [5.0, 6.0, 0.0]);
        let e = Series::steps("h", vec![], vec![5.0]);
        assert!(e.x_extent().is_empty() && e.y_extent().is_empty());
    }

    #[test]
    fn builders_set_fields() {
        let s = Series::band("b", vec![0.0], vec![1.0], vec![2.0])
            .color(3)
            .dashed();
        assert_eq!(s.style, Style::Band);
        assert_eq!(s.color, Some(3));
        assert!(s.dashed);
        assert_eq!(s.y_extent(), [1.0, 2.0]);
    }
}
