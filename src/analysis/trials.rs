//! Averaging over trials: summaries of scalars, mean curves on a common grid, and grouping.
//!
//! [`summarize`] skips non-finite values and reports n, the mean, the sample standard
//! deviation (divisor n − 1), the standard error of the mean std/√n, min, max and the median
//! (mean of the two middle values for even n); std and sem are NaN for n = 1. [`mean_curve`]
//! first keeps, of each curve, the points whose x exceeds every x kept before it (so a
//! non-monotone stretch, e.g. a crosshead jitter, is dropped deterministically), then
//! interpolates every curve linearly onto `grid_points` equally spaced x over the range all
//! curves share, [max of the first x, min of the last x], and reports the pointwise mean and
//! sample standard deviation. [`group_by_key`] groups in first-seen key order, so outputs
//! never depend on hash-map iteration order.

use super::error::AnalysisError;
use crate::math::Real;

/// Summary statistics of a set of scalars.
#[derive(Clone, Debug, PartialEq)]
pub struct Summary {
    /// Number of finite values.
    pub n: usize,
    /// Number of non-finite values skipped.
    pub skipped: usize,
    /// Mean [unit of the values].
    pub mean: Real,
    /// Sample standard deviation (n − 1) [unit]; NaN for n = 1.
    pub std: Real,
    /// Standard error of the mean, std / √n [unit]; NaN for n = 1.
    pub sem: Real,
    /// Smallest value [unit].
    pub min: Real,
    /// Largest value [unit].
    pub max: Real,
    /// Median [unit].
    pub median: Real,
}

/// Summary of the finite `values`; needs at least one.
pub fn summarize(values: &[Real]) -> Result<Summary, AnalysisError> {
    let mut v: Vec<Real> = values.iter().copied().filter(|x| x.is_finite()).collect();
    let n = v.len();
    if n == 0 {
        return Err(AnalysisError::TooFewPoints {
            what: "finite values to summarize",
            needed: 1,
            got: 0,
        });
    }
    let mean = v.iter().sum::<Real>() / n as Real;
    let std = if n > 1 {
        (v.iter().map(|x| (x - mean) * (x - mean)).sum::<Real>() / (n - 1) as Real).sqrt()
    } else {
        Real::NAN
    };
    v.sort_by(Real::total_cmp);
    let median = if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    };
    Ok(Summary {
        n,
        skipped: values.len() - n,
        mean,
        std,
        sem: std / (n as Real).sqrt(),
        min: v[0],
        max: v[n - 1],
        median,
    })
}

/// Pointwise mean of several curves on a common grid.
#[derive(Clone, Debug, PartialEq)]
pub struct MeanCurve {
    /// Grid [unit of x].
    pub x: Vec<Real>,
    /// Mean of the curves at each grid point [unit of y].
    pub mean: Vec<Real>,
    /// Sample standard deviation (n − 1) at each grid point [unit of y]; NaN for n = 1.
    pub std: Vec<Real>,
    /// Number of curves averaged.
    pub n: usize,
}

/// The monotone part of a curve: finite points whose x exceeds every x kept before.
pub fn monotone_part(x: &[Real], y: &[Real]) -> (Vec<Real>, Vec<Real>) {
    let (mut xs, mut ys) = (Vec::new(), Vec::new());
    for (&a, &b) in x.iter().zip(y) {
        if a.is_finite() && b.is_finite() && xs.last().is_none_or(|&l| a > l) {
            xs.push(a);
            ys.push(b);
        }
    }
    (xs, ys)
}

/// Mean of `curves` ((x, y) pairs, x increasing) on `grid_points` (>= 2) points over their
/// shared x range.
pub fn mean_curve(
    curves: &[(Vec<Real>, Vec<Real>)],
    grid_points: usize,
) -> Result<MeanCurve, AnalysisError> {
    if grid_points < 2 {
        return Err(AnalysisError::InvalidParameter {
            name: "grid_points",
            value: grid_points as Real,
            reason: "must be at least 2",
        });
    }
    if curves.is_empty() {
        return Err(AnalysisError::TooFewPoints {
            what: "curves to average",
            needed: 1,
            got: 0,
        });
    }
    let mut parts = Vec::with_capacity(curves.len());
    for (x, y) in curves {
        if x.len() != y.len() {
            return Err(AnalysisError::LengthMismatch {
                what: "curve x and y",
                left: x.len(),
                right: y.len(),
            });
        }
        let part = monotone_part(x, y);
        if part.0.len() < 2 {
            return Err(AnalysisError::TooFewPoints {
                what: "monotone points of a curve",
                needed: 2,
                got: part.0.len(),
            });
        }
        parts.push(part);
    }
    let lo = parts
        .iter()
        .map(|p| p.0[0])
        .fold(Real::NEG_INFINITY, Real::max);
    let hi = parts
        .iter()
        .map(|p| p.0[p.0.len() - 1])
        .fold(Real::INFINITY, Real::min);
    if hi <= lo {
        return Err(AnalysisError::InvalidParameter {
            name: "shared x range",
            value: hi - lo,
            reason: "the curves share no x range",
        });
    }
    let x: Vec<Real> = (0..grid_points)
        .map(|i| {
            if i + 1 == grid_points {
                hi
            } else {
                lo + (hi - lo) * i as Real / (grid_points - 1) as Real
            }
        })
        .collect();
    let n = parts.len();
    let values: Vec<Vec<Real>> = parts
        .iter()
        .map(|(px, py)| x.iter().map(|&g| interpolate(px, py, g)).collect())
        .collect();
    let mut mean = vec![0.0; grid_points];
    let mut std = vec![0.0; grid_points];
    for i in 0..grid_points {
        let m = values.iter().map(|v| v[i]).sum::<Real>() / n as Real;
        mean[i] = m;
        std[i] = if n > 1 {
            (values.iter().map(|v| (v[i] - m).powi(2)).sum::<Real>() / (n - 1) as Real).sqrt()
        } else {
            Real::NAN
        };
    }
    Ok(MeanCurve { x, mean, std, n })
}

/// Linear interpolation of increasing `xs` at `g` (inside their range).
fn interpolate(xs: &[Real], ys: &[Real], g: Real) -> Real {
    let k = xs.partition_point(|&v| v <= g).clamp(1, xs.len() - 1);
    let (x0, x1, y0, y1) = (xs[k - 1], xs[k], ys[k - 1], ys[k]);
    y0 + (y1 - y0) * (g - x0) / (x1 - x0)
}

/// Groups `items` by key, in the order each key is first seen; items keep their order.
pub fn group_by_key<K: PartialEq, T>(items: impl IntoIterator<Item = (K, T)>) -> Vec<(K, Vec<T>)> {
    let mut groups: Vec<(K, Vec<T>)> = Vec::new();
    for (k, t) in items {
        match groups.iter_mut().find(|(g, _)| *g == k) {
            Some((_, v)) => v.push(t),
            None => groups.push((k, vec![t])),
        }
    }
    groups
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn summary_of_known_values() {
        let s = summarize(&[2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0, Real::NAN]).unwrap();
        assert_eq!((s.n, s.skipped), (8, 1));
        assert_eq!(s.mean, 5.0);
        // Σ (x − 5)² = 32, sample variance 32/7.
        assert!((s.std - (32.0_f64 / 7.0).sqrt()).abs() < 1e-15);
        assert!((s.sem - s.std / 8.0_f64.sqrt()).abs() < 1e-15);
        assert_eq!((s.min, s.max, s.median), (2.0, 9.0, 4.5));
        let one = summarize(&[3.0]).unwrap();
        assert!(one.std.is_nan() && one.median == 3.0);
        assert!(summarize(&[Real::NAN]).is_err());
    }

    #[test]
    fn mean_of_lines_on_the_shared_range() {
        // y = x on [0, 2] and y = x + 2 on [0.5, 3] with a backwards jitter that is dropped.
        let a = (vec![0.0, 1.0, 2.0], vec![0.0, 1.0, 2.0]);
        let b = (
            vec![0.5, 1.5, 1.2, 2.5, 3.0],
            vec![2.5, 3.5, 99.0, 4.5, 5.0],
        );
        let m = mean_curve(&[a, b], 4).unwrap();
        assert_eq!(m.x, vec![0.5, 1.0, 1.5, 2.0]);
        for (x, y) in m.x.iter().zip(&m.mean) {
            assert!((y - (x + 1.0)).abs() < 1e-14);
        }
        for s in &m.std {
            assert!((s - 2.0_f64.sqrt()).abs() < 1e-14);
        }
        assert_eq!(m.n, 2);
        let disjoint = [
            (vec![0.0, 1.0], vec![0.0, 1.0]),
            (vec![2.0, 3.0], vec![0.0, 1.0]),
        ];
        assert!(mean_curve(&disjoint, 5).is_err());
        assert!(mean_curve(&disjoint, 1).is_err());
    }

    #[test]
    fn groups_keep_first_seen_order() {
        let items = [
            (("z", 0.03), 1),
            (("u", 0.03), 2),
            (("z", 0.03), 3),
            (("z", 0.05), 4),
        ];
        let g = group_by_key(items);
        assert_eq!(
            g,
            vec![
                (("z", 0.03), vec![1, 3]),
                (("u", 0.03), vec![2]),
                (("z", 0.05), vec![4])
            ]
        );
    }
}
