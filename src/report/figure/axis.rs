//! An axis as the user describes it ([`Axis`]) and as it is drawn ([`Scale`]): the
//! resolved range, the data-to-pixel mapping and the ticks.

use super::ticks;

/// One axis of a [`Figure`](super::Figure).
#[derive(Clone, Debug, PartialEq)]
pub struct Axis {
    /// Axis label, including the unit, e.g. `"strain [-]"`, `"stress [Pa]"`.
    pub label: String,
    /// Range shown, `(min, max)` in data units; `None` (the default) fits the data with
    /// a little padding. A range that is empty, non-finite, or not positive on a log
    /// axis is ignored in favour of the automatic one.
    pub range: Option<(f64, f64)>,
    /// Logarithmic (base 10) axis (default: false); non-positive values are skipped.
    pub log: bool,
}

impl Axis {
    /// A linear axis with automatic range.
    pub fn new(label: impl Into<String>) -> Axis {
        Axis {
            label: label.into(),
            range: None,
            log: false,
        }
    }

    /// Sets a fixed range `[min, max]` in data units.
    pub fn range(mut self, min: f64, max: f64) -> Axis {
        self.range = Some((min, max));
        self
    }

    /// Makes the axis logarithmic.
    pub fn log_scale(mut self) -> Axis {
        self.log = true;
        self
    }
}

/// Fraction of the data span added on each side of an automatic linear range.
const PAD: f64 = 0.04;

/// A resolved axis: data range, pixel span and ticks.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Scale {
    /// Lower end of the range [data units] (> 0 on a log axis).
    pub lo: f64,
    /// Upper end of the range [data units], > `lo`.
    pub hi: f64,
    /// Logarithmic mapping.
    pub log: bool,
    /// Pixel position of `lo` [px].
    pub px0: f64,
    /// Pixel position of `hi` [px].
    pub px1: f64,
}

impl Scale {
    /// Resolves `axis` against the values it has to show, mapped to `[px0, px1]`.
    pub fn resolve(axis: &Axis, data: impl Iterator<Item = f64>, px0: f64, px1: f64) -> Scale {
        let (lo, hi) = match axis.range.and_then(|r| explicit_range(r, axis.log)) {
            Some(r) => r,
            None if axis.log => auto_log(data),
            None => auto_linear(data),
        };
        Scale {
            lo,
            hi,
            log: axis.log,
            px0,
            px1,
        }
    }

    /// Transforms a data value to the axis' working coordinate (log10 on log axes).
    fn forward(&self, v: f64) -> Option<f64> {
        if !v.is_finite() || (self.log && v <= 0.0) {
            None
        } else if self.log {
            Some(v.log10())
        } else {
            Some(v)
        }
    }

    /// Pixel position of data value `v`, `None` for a value the axis cannot show
    /// (NaN, infinite, non-positive on a log axis). Values outside the range map
    /// outside the pixel span; the plot clips them.
    pub fn map(&self, v: f64) -> Option<f64> {
        let t = self.forward(v)?;
        let (a, b) = (self.forward(self.lo)?, self.forward(self.hi)?);
        let px = self.px0 + (t - a) / (b - a) * (self.px1 - self.px0);
        px.is_finite().then_some(px)
    }

    /// Pixel position of `v`, clamped into the pixel span; for baselines of bars.
    pub fn map_clamped(&self, v: f64) -> f64 {
        let (lo, hi) = (self.px0.min(self.px1), self.px0.max(self.px1));
        match self.map(v) {
            Some(px) => px.clamp(lo, hi),
            None => self.px0,
        }
    }

    /// Tick values inside the range.
    pub fn ticks(&self) -> Vec<f64> {
        if self.log {
            ticks::log_ticks(self.lo, self.hi)
        } else {
            ticks::linear_ticks(self.lo, self.hi)
        }
    }

    /// The label of tick value `v`.
    pub fn tick_label(&self, v: f64) -> String {
        if self.log {
            ticks::format_tick(v, v)
        } else {
            ticks::format_tick(v, ticks::linear_step(self.lo, self.hi))
        }
    }
}

/// A user range, ordered, if usable.
fn explicit_range((a, b): (f64, f64), log: bool) -> Option<(f64, f64)> {
    let (lo, hi) = (a.min(b), a.max(b));
    let ok = lo.is_finite() && hi.is_finite() && hi > lo && (!log || lo > 0.0);
    ok.then_some((lo, hi))
}

/// The automatic linear range: data span padded by [`PAD`] on each side and rounded
/// outward to a tenth of the tick step; a single value is widened by 10 % (or ±1 at 0).
fn auto_linear(data: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in data.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if lo > hi {
        return (0.0, 1.0);
    }
    let scale = lo.abs().max(hi.abs());
    if hi - lo <= scale * 1e-9 {
        let mid = 0.5 * (lo + hi);
        let half = if mid == 0.0 { 1.0 } else { 0.1 * mid.abs() };
        return (mid - half, mid + half);
    }
    let pad = (hi - lo) * PAD;
    let (plo, phi) = (lo - pad, hi + pad);
    let minor = ticks::linear_step(plo, phi) / 10.0;
    let (rlo, rhi) = ((plo / minor).floor() * minor, (phi / minor).ceil() * minor);
    if rlo.is_finite() && rhi.is_finite() && rhi > rlo {
        (rlo, rhi)
    } else if plo.is_finite() && phi.is_finite() && phi > plo {
        (plo, phi)
    } else {
        (lo, hi)
    }
}

/// The automatic log range: whole decades around the positive data; a single value
/// gets a decade on each side.
fn auto_log(data: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in data.filter(|v| v.is_finite() && *v > 0.0) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if lo > hi {
        return (1.0, 10.0);
    }
    let mut a = lo.log10().floor();
    let mut b = hi.log10().ceil();
    if b <= a {
        a -= 1.0;
        b += 1.0;
    }
    let (rlo, rhi) = (10f64.powf(a), 10f64.powf(b));
    if rlo > 0.0 && rhi.is_finite() && rhi > rlo {
        (rlo, rhi)
    } else {
        (f64::MIN_POSITIVE.max(lo), hi.max(lo * 10.0).min(f64::MAX))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scale(axis: &Axis, data: &[f64]) -> Scale {
        Scale::resolve(axis, data.iter().copied(), 100.0, 500.0)
    }

    #[test]
    fn range_ends_map_to_pixel_ends() {
        let s = scale(&Axis::new("x").range(0.0, 2.0), &[]);
        assert_eq!(s.map(0.0), Some(100.0));
        assert_eq!(s.map(2.0), Some(500.0));
        assert_eq!(s.map(1.0), Some(300.0));
        assert_eq!(s.map(f64::NAN), None);
    }

    #[test]
    fn log_mapping_is_by_decade() {
        let s = scale(&Axis::new("x").range(1.0, 100.0).log_scale(), &[]);
        assert_eq!(s.map(10.0), Some(300.0));
        assert_eq!(s.map(0.0), None);
        assert_eq!(s.map(-1.0), None);
        assert_eq!(s.ticks(), [1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0]);
    }

    #[test]
    fn auto_range_pads_and_rounds() {
        let s = scale(&Axis::new("x"), &[0.0, 1.0, f64::NAN, f64::INFINITY]);
        assert!(s.lo < 0.0 && s.lo > -0.1, "{s:?}");
        assert!(s.hi > 1.0 && s.hi < 1.1, "{s:?}");
        assert_eq!(s.ticks().first(), Some(&0.0));
    }

    #[test]
    fn equal_values_are_widened() {
        let s = scale(&Axis::new("x"), &[5.0, 5.0]);
        assert!(s.lo < 5.0 && s.hi > 5.0);
        let s = scale(&Axis::new("x"), &[0.0]);
        assert_eq!((s.lo, s.hi), (-1.0, 1.0));
        let s = scale(&Axis::new("x").range(3.0, 3.0), &[]);
        assert!(s.hi > s.lo);
    }

    #[test]
    fn empty_and_bad_inputs_fall_back() {
        assert_eq!(scale(&Axis::new("x"), &[]).lo, 0.0);
        let s = scale(&Axis::new("x").log_scale(), &[-1.0, 0.0]);
        assert_eq!((s.lo, s.hi), (1.0, 10.0));
        let s = scale(&Axis::new("x").range(-1.0, 10.0).log_scale(), &[0.5, 50.0]);
        assert_eq!((s.lo, s.hi), (0.1, 100.0));
        let s = scale(&Axis::new("x"), &[-f64::MAX, f64::MAX]);
        assert!(s.lo.is_finite() && s.hi.is_finite() && s.hi > s.lo);
    }
}
