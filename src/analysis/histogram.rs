//! Weighted histograms over fixed bin edges, with out-of-range weight kept apart.
//!
//! Bins are half-open, [e_i, e_{i+1}), except the last, which is closed, [e_{n−1}, e_n], so
//! that a value exactly at the upper limit (|cos θ| = 1, say) is counted. Weight outside
//! [lo, hi] goes to `below` or `above` (never silently dropped); values or weights that are not
//! finite are counted in `rejected`. [`Histogram::density`] divides by the in-range weight and
//! the bin width, so that Σ density_i × width_i = 1 over [lo, hi]; [`Histogram::fractions`]
//! divides by the in-range weight only.

use super::error::AnalysisError;
use crate::math::Real;

/// A weighted histogram.
#[derive(Clone, Debug, PartialEq)]
pub struct Histogram {
    /// Bin edges [unit of x], strictly increasing; `counts.len() + 1` of them.
    pub edges: Vec<Real>,
    /// Weight in each bin [unit of weight; a count when every weight is 1].
    pub counts: Vec<Real>,
    /// Weight of values below `edges[0]`.
    pub below: Real,
    /// Weight of values above the last edge.
    pub above: Real,
    /// Total weight added: in range + below + above (not `rejected`).
    pub total: Real,
    /// Number of `add` calls rejected because the value or weight was not finite.
    pub rejected: usize,
}

impl Histogram {
    /// `bins` equal bins over [lo, hi].
    pub fn new(lo: Real, hi: Real, bins: usize) -> Result<Histogram, AnalysisError> {
        check_range(lo, hi, bins)?;
        let w = (hi - lo) / bins as Real;
        let mut edges: Vec<Real> = (0..bins).map(|i| lo + w * i as Real).collect();
        edges.push(hi);
        Histogram::from_edges(edges)
    }

    /// `bins` logarithmically equal bins over [lo, hi], 0 < lo < hi (edges lo·(hi/lo)^(i/bins)).
    pub fn new_log(lo: Real, hi: Real, bins: usize) -> Result<Histogram, AnalysisError> {
        check_range(lo, hi, bins)?;
        if lo <= 0.0 {
            return Err(AnalysisError::InvalidParameter {
                name: "lo",
                value: lo,
                reason: "a logarithmic histogram needs lo > 0",
            });
        }
        let ratio = (hi / lo).ln();
        let mut edges: Vec<Real> = (0..bins)
            .map(|i| lo * (ratio * i as Real / bins as Real).exp())
            .collect();
        edges.push(hi);
        Histogram::from_edges(edges)
    }

    /// A histogram over given edges (at least two, finite, strictly increasing).
    pub fn from_edges(edges: Vec<Real>) -> Result<Histogram, AnalysisError> {
        if edges.len() < 2 {
            return Err(AnalysisError::TooFewPoints {
                what: "histogram edges",
                needed: 2,
                got: edges.len(),
            });
        }
        for w in edges.windows(2) {
            if !w[0].is_finite() || !w[1].is_finite() || w[1] <= w[0] {
                return Err(AnalysisError::InvalidParameter {
                    name: "histogram edge",
                    value: w[1],
                    reason: "edges must be finite and strictly increasing",
                });
            }
        }
        let bins = edges.len() - 1;
        Ok(Histogram {
            edges,
            counts: vec![0.0; bins],
            below: 0.0,
            above: 0.0,
            total: 0.0,
            rejected: 0,
        })
    }

    /// Number of bins.
    pub fn bins(&self) -> usize {
        self.counts.len()
    }

    /// Lower limit of the range [unit of x].
    pub fn lo(&self) -> Real {
        self.edges[0]
    }

    /// Upper limit of the range [unit of x].
    pub fn hi(&self) -> Real {
        self.edges[self.edges.len() - 1]
    }

    /// Adds `x` with `weight` (1 for a plain count).
    pub fn add(&mut self, x: Real, weight: Real) {
        if !x.is_finite() || !weight.is_finite() {
            self.rejected += 1;
            return;
        }
        self.total += weight;
        match self.bin_of(x) {
            Some(i) => self.counts[i] += weight,
            None if x < self.lo() => self.below += weight,
            None => self.above += weight,
        }
    }

    /// Adds every value of `xs` with weight 1.
    pub fn add_all(&mut self, xs: &[Real]) {
        for &x in xs {
            self.add(x, 1.0);
        }
    }

    /// The bin `x` falls in, `None` outside [lo, hi] or for a non-finite x.
    pub fn bin_of(&self, x: Real) -> Option<usize> {
        if !(x >= self.lo() && x <= self.hi()) {
            return None;
        }
        // Number of edges <= x, minus one; the closed last bin takes x == hi.
        let k = self.edges.partition_point(|&e| e <= x);
        Some((k - 1).min(self.bins() - 1))
    }

    /// Weight inside [lo, hi].
    pub fn in_range(&self) -> Real {
        self.counts.iter().sum()
    }

    /// Bin centres (arithmetic midpoints) [unit of x].
    pub fn centres(&self) -> Vec<Real> {
        self.edges.windows(2).map(|w| 0.5 * (w[0] + w[1])).collect()
    }

    /// Bin widths [unit of x].
    pub fn widths(&self) -> Vec<Real> {
        self.edges.windows(2).map(|w| w[1] - w[0]).collect()
    }

    /// Probability density per bin [1 / unit of x]: counts / (in-range weight × width), so
    /// that it integrates to 1 over [lo, hi]. All zeros when nothing is in range.
    pub fn density(&self) -> Vec<Real> {
        let total = self.in_range();
        self.counts
            .iter()
            .zip(self.widths())
            .map(|(&c, w)| if total > 0.0 { c / (total * w) } else { 0.0 })
            .collect()
    }

    /// Share of the in-range weight per bin [-], summing to 1 (all zeros when empty).
    pub fn fractions(&self) -> Vec<Real> {
        let total = self.in_range();
        self.counts
            .iter()
            .map(|&c| if total > 0.0 { c / total } else { 0.0 })
            .collect()
    }
}

fn check_range(lo: Real, hi: Real, bins: usize) -> Result<(), AnalysisError> {
    if bins == 0 {
        return Err(AnalysisError::InvalidParameter {
            name: "bins",
            value: 0.0,
            reason: "must be at least 1",
        });
    }
    if !lo.is_finite() || !hi.is_finite() || hi <= lo {
        return Err(AnalysisError::InvalidParameter {
            name: "hi",
            value: hi,
            reason: "the range must be finite with hi > lo",
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_land_in_their_bins_and_the_upper_edge_is_included() {
        let mut h = Histogram::new(0.0, 1.0, 4).unwrap();
        for x in [0.0, 0.1, 0.25, 0.6, 0.99, 1.0] {
            h.add(x, 1.0);
        }
        assert_eq!(h.counts, vec![2.0, 1.0, 1.0, 2.0]);
        assert_eq!(h.centres(), vec![0.125, 0.375, 0.625, 0.875]);
        assert_eq!(h.total, 6.0);
    }

    #[test]
    fn out_of_range_and_non_finite_are_kept_apart() {
        let mut h = Histogram::new(-1.0, 1.0, 2).unwrap();
        h.add(-2.0, 1.5);
        h.add(3.0, 2.0);
        h.add(Real::NAN, 1.0);
        h.add(0.5, Real::INFINITY);
        h.add(0.5, 1.0);
        assert_eq!((h.below, h.above, h.rejected), (1.5, 2.0, 2));
        assert_eq!(h.total, 4.5);
        assert_eq!(h.in_range(), 1.0);
        assert_eq!(h.fractions(), vec![0.0, 1.0]);
    }

    #[test]
    fn density_integrates_to_one_also_for_log_bins() {
        let mut h = Histogram::new_log(0.01, 100.0, 8).unwrap();
        for i in 0..1000 {
            h.add(
                0.01 * (1.0 + i as Real * 0.37) % 100.0 + 0.01,
                0.5 + (i % 3) as Real,
            );
        }
        let integral: Real = h.density().iter().zip(h.widths()).map(|(d, w)| d * w).sum();
        assert!((integral - 1.0).abs() < 1e-12);
        assert!((h.edges[4] - 1.0).abs() < 1e-12, "geometric midpoint edge");
        let f: Real = h.fractions().iter().sum();
        assert!((f - 1.0).abs() < 1e-12);
    }

    #[test]
    fn weights_are_summed() {
        let mut h = Histogram::new(0.0, 2.0, 2).unwrap();
        h.add(0.5, 2.0);
        h.add(1.5, 6.0);
        assert_eq!(h.fractions(), vec![0.25, 0.75]);
        assert_eq!(h.density(), vec![0.25, 0.75]);
    }

    #[test]
    fn bad_ranges_are_refused() {
        assert!(Histogram::new(1.0, 1.0, 3).is_err());
        assert!(Histogram::new(0.0, 1.0, 0).is_err());
        assert!(Histogram::new_log(0.0, 1.0, 3).is_err());
        assert!(Histogram::from_edges(vec![0.0, 2.0, 1.0]).is_err());
    }
}
