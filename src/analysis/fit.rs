//! Least-squares polynomial fits: y = c0 + c1 x + c2 x² (and the straight line).
//!
//! The fit minimises Σ (y_i − p(x_i))² over the finite points with x_i <= `x_max` (SPEC §2:
//! the stress-strain curve is fitted for ε <= 0.05; c1 is the initial stiffness [Pa] and c2
//! the strain-stiffening coefficient [Pa]). It is solved without forming the normal equations
//! on raw data: x is first centred and scaled, t = (x − m)/s with m the mean and s the largest
//! |x − m|, so that t ∈ [−1, 1]; the design matrix [1, t, t², ...] is factorised by modified
//! Gram-Schmidt QR with the right-hand side carried along as an extra column (backward stable
//! for least squares, Björck 1967), and the coefficients in t are mapped back to x exactly
//! through the binomial expansion of ((x − m)/s)^j. Standard errors are the square roots of
//! the diagonal of σ² (XᵀX)⁻¹ with σ² = SSR/(n − p), mapped by the same linear map.

use super::error::AnalysisError;
use crate::math::Real;

/// A least-squares fit of y = c0 + c1 x + c2 x².
#[derive(Clone, Debug, PartialEq)]
pub struct QuadraticFit {
    /// Constant term c0 [unit of y].
    pub c0: Real,
    /// Linear coefficient c1 [unit of y / unit of x] (stress-strain: initial stiffness [Pa]).
    pub c1: Real,
    /// Quadratic coefficient c2 [unit of y / unit of x²] (stress-strain: strain-stiffening
    /// coefficient [Pa]).
    pub c2: Real,
    /// Standard errors of (c0, c1, c2) [same units]; `None` when n = 3 (no degree of freedom
    /// left to estimate the noise).
    pub std_errors: Option<[Real; 3]>,
    /// Statistics of the fit.
    pub stats: FitStats,
}

impl QuadraticFit {
    /// The fitted polynomial at `x`.
    pub fn eval(&self, x: Real) -> Real {
        self.c0 + x * (self.c1 + x * self.c2)
    }
}

/// A least-squares straight line y = c0 + c1 x.
#[derive(Clone, Debug, PartialEq)]
pub struct LinearFit {
    /// Intercept c0 [unit of y].
    pub c0: Real,
    /// Slope c1 [unit of y / unit of x].
    pub c1: Real,
    /// Standard errors of (c0, c1) [same units]; `None` when n = 2.
    pub std_errors: Option<[Real; 2]>,
    /// Statistics of the fit.
    pub stats: FitStats,
}

impl LinearFit {
    /// The fitted line at `x`.
    pub fn eval(&self, x: Real) -> Real {
        self.c0 + x * self.c1
    }
}

/// Goodness of a fit and which points it used.
#[derive(Clone, Debug, PartialEq)]
pub struct FitStats {
    /// Number of points fitted.
    pub n: usize,
    /// Number of points skipped because x or y was not finite.
    pub skipped_non_finite: usize,
    /// Coefficient of determination 1 − SSR/SST [-]; 1 when y is constant and fitted exactly.
    pub r_squared: Real,
    /// Root-mean-square residual sqrt(SSR / n) [unit of y].
    pub rms_residual: Real,
    /// Smallest x fitted [unit of x].
    pub x_min: Real,
    /// Largest x fitted [unit of x].
    pub x_max: Real,
}

/// Fits y = c0 + c1 x + c2 x² to the points with x <= `x_max` (use `Real::INFINITY` for all).
/// Points with a non-finite x or y are skipped. Needs at least 3 distinct x.
pub fn quadratic_fit(x: &[Real], y: &[Real], x_max: Real) -> Result<QuadraticFit, AnalysisError> {
    let (c, se, stats) = polynomial_fit(x, y, 2, x_max, "quadratic fit")?;
    Ok(QuadraticFit {
        c0: c[0],
        c1: c[1],
        c2: c[2],
        std_errors: se.map(|s| [s[0], s[1], s[2]]),
        stats,
    })
}

/// Fits y = c0 + c1 x to the points with x <= `x_max` (use `Real::INFINITY` for all).
/// Points with a non-finite x or y are skipped. Needs at least 2 distinct x.
pub fn linear_fit(x: &[Real], y: &[Real], x_max: Real) -> Result<LinearFit, AnalysisError> {
    let (c, se, stats) = polynomial_fit(x, y, 1, x_max, "linear fit")?;
    Ok(LinearFit {
        c0: c[0],
        c1: c[1],
        std_errors: se.map(|s| [s[0], s[1]]),
        stats,
    })
}

/// Coefficients, their standard errors and the statistics of a polynomial fit.
type PolyResult = (Vec<Real>, Option<Vec<Real>>, FitStats);

/// Polynomial of `degree` fitted over finite points with x <= `x_max`.
fn polynomial_fit(
    x: &[Real],
    y: &[Real],
    degree: usize,
    x_max: Real,
    what: &'static str,
) -> Result<PolyResult, AnalysisError> {
    if x.len() != y.len() {
        return Err(AnalysisError::LengthMismatch {
            what: "fit x and y",
            left: x.len(),
            right: y.len(),
        });
    }
    if x_max.is_nan() {
        return Err(AnalysisError::InvalidParameter {
            name: "x_max",
            value: x_max,
            reason: "must not be NaN",
        });
    }
    let p = degree + 1;
    let mut xs = Vec::with_capacity(x.len());
    let mut ys = Vec::with_capacity(y.len());
    let mut skipped = 0;
    for (&xi, &yi) in x.iter().zip(y) {
        if !xi.is_finite() || !yi.is_finite() {
            skipped += 1;
        } else if xi <= x_max {
            xs.push(xi);
            ys.push(yi);
        }
    }
    let mut distinct = xs.clone();
    distinct.sort_by(Real::total_cmp);
    distinct.dedup();
    if distinct.len() < p {
        return Err(AnalysisError::TooFewPoints {
            what,
            needed: p,
            got: distinct.len(),
        });
    }
    let n = xs.len();
    let m = xs.iter().sum::<Real>() / n as Real;
    let s = xs.iter().map(|&v| (v - m).abs()).fold(0.0, Real::max);
    if s <= 0.0 || !s.is_finite() {
        return Err(AnalysisError::Singular { what });
    }
    let t: Vec<Real> = xs.iter().map(|&v| (v - m) / s).collect();
    let columns: Vec<Vec<Real>> = (0..p)
        .map(|j| t.iter().map(|&tv| tv.powi(j as i32)).collect())
        .collect();
    let ls = least_squares(&columns, &ys).ok_or(AnalysisError::Singular { what })?;

    // c = T b with T[i][j] = C(j, i) (−m)^(j−i) / s^j for i <= j.
    let mut tmat = vec![vec![0.0; p]; p];
    for (j, row_j) in (0..p).map(|j| (j, s.powi(j as i32))) {
        for (i, row) in tmat.iter_mut().enumerate().take(j + 1) {
            row[j] = binomial(j, i) * (-m).powi((j - i) as i32) / row_j;
        }
    }
    let coef: Vec<Real> = (0..p)
        .map(|i| (0..p).map(|j| tmat[i][j] * ls.coefficients[j]).sum())
        .collect();
    let std_errors = ls.covariance_unscaled.as_ref().and_then(|cov| {
        if n <= p {
            return None;
        }
        let sigma2 = ls.residual_ss / (n - p) as Real;
        Some(
            (0..p)
                .map(|i| {
                    let mut v = 0.0;
                    for a in 0..p {
                        for b in 0..p {
                            v += tmat[i][a] * cov[a][b] * tmat[i][b];
                        }
                    }
                    (sigma2 * v).max(0.0).sqrt()
                })
                .collect(),
        )
    });
    let mean_y = ys.iter().sum::<Real>() / n as Real;
    let sst: Real = ys.iter().map(|&v| (v - mean_y) * (v - mean_y)).sum();
    let r_squared = if sst > 0.0 {
        1.0 - ls.residual_ss / sst
    } else {
        1.0
    };
    let stats = FitStats {
        n,
        skipped_non_finite: skipped,
        r_squared,
        rms_residual: (ls.residual_ss / n as Real).sqrt(),
        x_min: distinct[0],
        x_max: distinct[distinct.len() - 1],
    };
    Ok((coef, std_errors, stats))
}

/// Binomial coefficient C(n, k) as a real.
fn binomial(n: usize, k: usize) -> Real {
    (0..k).fold(1.0, |acc, i| acc * (n - i) as Real / (i + 1) as Real)
}

/// Solution of a dense least-squares problem min |X b − y|.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct LeastSquares {
    /// The coefficients b, one per column.
    pub coefficients: Vec<Real>,
    /// Sum of squared residuals |X b − y|².
    pub residual_ss: Real,
    /// (XᵀX)⁻¹ = R⁻¹ R⁻ᵀ; multiply by σ² for the covariance of b.
    pub covariance_unscaled: Option<Vec<Vec<Real>>>,
}

/// Least squares by modified Gram-Schmidt QR of the columns of X with y carried along.
/// `None` when a column is (numerically) a combination of the previous ones.
pub(crate) fn least_squares(columns: &[Vec<Real>], y: &[Real]) -> Option<LeastSquares> {
    let p = columns.len();
    let n = y.len();
    if p == 0 || n < p || columns.iter().any(|c| c.len() != n) {
        return None;
    }
    let mut q: Vec<Vec<Real>> = columns.to_vec();
    let mut r = vec![vec![0.0; p]; p];
    let mut z = vec![0.0; p];
    let mut res = y.to_vec();
    for k in 0..p {
        let original = norm(&columns[k]);
        let rkk = norm(&q[k]);
        if !(rkk.is_finite() && rkk > 1e-12 * original) {
            return None;
        }
        r[k][k] = rkk;
        for v in q[k].iter_mut() {
            *v /= rkk;
        }
        let (head, tail) = q.split_at_mut(k + 1);
        let qk = &head[k];
        for (j, qj) in tail.iter_mut().enumerate() {
            let rkj = dot(qk, qj);
            r[k][k + 1 + j] = rkj;
            for (a, b) in qj.iter_mut().zip(qk) {
                *a -= rkj * b;
            }
        }
        z[k] = dot(qk, &res);
        for (a, b) in res.iter_mut().zip(qk) {
            *a -= z[k] * b;
        }
    }
    let mut b = vec![0.0; p];
    for i in (0..p).rev() {
        let s: Real = (i + 1..p).map(|j| r[i][j] * b[j]).sum();
        b[i] = (z[i] - s) / r[i][i];
    }
    // R⁻¹ by back substitution, column by column.
    let mut rinv = vec![vec![0.0; p]; p];
    #[allow(clippy::needless_range_loop)] // column c of R⁻¹ is read while it is written
    for c in 0..p {
        for i in (0..=c).rev() {
            let e = if i == c { 1.0 } else { 0.0 };
            let s: Real = (i + 1..=c).map(|j| r[i][j] * rinv[j][c]).sum();
            rinv[i][c] = (e - s) / r[i][i];
        }
    }
    let cov: Vec<Vec<Real>> = (0..p)
        .map(|i| {
            (0..p)
                .map(|j| (0..p).map(|k| rinv[i][k] * rinv[j][k]).sum())
                .collect()
        })
        .collect();
    Some(LeastSquares {
        coefficients: b,
        residual_ss: res.iter().map(|v| v * v).sum(),
        covariance_unscaled: Some(cov),
    })
}

fn dot(a: &[Real], b: &[Real]) -> Real {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn norm(a: &[Real]) -> Real {
    dot(a, a).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rel(a: Real, b: Real) -> Real {
        (a - b).abs() / b.abs().max(1e-300)
    }

    #[test]
    fn exact_quadratic_is_recovered_even_far_from_the_origin() {
        // Data on [1000, 1001]: raw normal equations would lose ~12 digits here.
        let (c0, c1, c2) = (1.5e3, -2.25, 3.0e-3);
        let x: Vec<Real> = (0..50).map(|i| 1000.0 + i as Real / 49.0).collect();
        let y: Vec<Real> = x.iter().map(|&v| c0 + c1 * v + c2 * v * v).collect();
        let f = quadratic_fit(&x, &y, Real::INFINITY).unwrap();
        // Coefficients of a far-off-centre polynomial are ill-determined by the data in
        // proportion to the cancellation; evaluated values are the well-posed check.
        for &v in &x {
            assert!(rel(f.eval(v), c0 + c1 * v + c2 * v * v) < 1e-12);
        }
        assert!(rel(f.c2, c2) < 1e-6, "c2 = {}", f.c2);
        assert!(f.stats.r_squared > 1.0 - 1e-12);
        let se = f.std_errors.unwrap();
        assert!(se.iter().all(|s| s.is_finite()));
    }

    #[test]
    fn exact_stress_strain_quadratic_gives_coefficients_to_1e_9() {
        let (c0, c1, c2) = (1.0e3, 5.0e7, 2.0e8);
        let x: Vec<Real> = (0..=100).map(|i| 0.05 * i as Real / 100.0).collect();
        let y: Vec<Real> = x.iter().map(|&v| c0 + c1 * v + c2 * v * v).collect();
        let f = quadratic_fit(&x, &y, 0.05).unwrap();
        assert!(rel(f.c0, c0) < 1e-9, "{}", f.c0);
        assert!(rel(f.c1, c1) < 1e-9, "{}", f.c1);
        assert!(rel(f.c2, c2) < 1e-9, "{}", f.c2);
        assert_eq!(f.stats.n, 101);
        assert!(f.stats.rms_residual < 1e-9 * 1e6);
    }

    #[test]
    fn noise_free_line_gives_zero_quadratic_term() {
        let x: Vec<Real> = (0..20).map(|i| i as Real * 0.1).collect();
        let y: Vec<Real> = x.iter().map(|&v| 3.0 - 2.0 * v).collect();
        let f = quadratic_fit(&x, &y, Real::INFINITY).unwrap();
        assert!(f.c2.abs() < 1e-12);
        assert!((f.c1 + 2.0).abs() < 1e-12);
        assert!((f.c0 - 3.0).abs() < 1e-12);
        let l = linear_fit(&x, &y, Real::INFINITY).unwrap();
        assert!((l.c1 + 2.0).abs() < 1e-12 && (l.c0 - 3.0).abs() < 1e-12);
    }

    #[test]
    fn x_max_excludes_points_and_non_finite_are_skipped() {
        // A quadratic up to x = 1, then garbage that must be excluded.
        let mut x: Vec<Real> = (0..=10).map(|i| i as Real * 0.1).collect();
        let mut y: Vec<Real> = x.iter().map(|&v| 1.0 + v * v).collect();
        x.extend([1.5, 2.0, 0.5]);
        y.extend([100.0, -100.0, Real::NAN]);
        let f = quadratic_fit(&x, &y, 1.0).unwrap();
        assert_eq!(f.stats.n, 11);
        assert_eq!(f.stats.skipped_non_finite, 1);
        assert!((f.c2 - 1.0).abs() < 1e-10 && f.c1.abs() < 1e-10);
        assert_eq!(f.stats.x_max, 1.0);
    }

    #[test]
    fn standard_errors_match_the_textbook_line_formula() {
        // y = x ± 1 alternating on x = 0..5; the closed forms: slope = Σ(x − x̄)y / Sxx,
        // se(slope) = σ / sqrt(Sxx), se(c0) = σ sqrt(1/n + x̄²/Sxx), σ² = SSR / (n − 2).
        let x: Vec<Real> = (0..6).map(|i| i as Real).collect();
        let y: Vec<Real> = x
            .iter()
            .enumerate()
            .map(|(i, &v)| v + if i % 2 == 0 { 1.0 } else { -1.0 })
            .collect();
        let l = linear_fit(&x, &y, Real::INFINITY).unwrap();
        let xm = 2.5;
        let sxx: Real = x.iter().map(|v| (v - xm) * (v - xm)).sum();
        let slope: Real = x.iter().zip(&y).map(|(a, b)| (a - xm) * b).sum::<Real>() / sxx;
        let ym = y.iter().sum::<Real>() / 6.0;
        let icpt = ym - slope * xm;
        let ssr: Real = x
            .iter()
            .zip(&y)
            .map(|(a, b)| (b - icpt - slope * a).powi(2))
            .sum();
        let sigma = (ssr / 4.0).sqrt();
        let se = l.std_errors.unwrap();
        assert!(rel(l.c1, slope) < 1e-12);
        assert!(rel(se[1], sigma / sxx.sqrt()) < 1e-12);
        assert!(rel(se[0], sigma * (1.0 / 6.0 + xm * xm / sxx).sqrt()) < 1e-12);
    }

    #[test]
    fn too_few_distinct_points_is_an_error() {
        let e = quadratic_fit(&[1.0, 1.0, 2.0, 2.0], &[1.0, 2.0, 3.0, 4.0], 10.0).unwrap_err();
        assert_eq!(
            e,
            AnalysisError::TooFewPoints {
                what: "quadratic fit",
                needed: 3,
                got: 2
            }
        );
        assert!(matches!(
            linear_fit(&[1.0], &[1.0, 2.0], 1.0),
            Err(AnalysisError::LengthMismatch { .. })
        ));
        let f = quadratic_fit(&[0.0, 1.0, 2.0], &[0.0, 1.0, 4.0], 2.0).unwrap();
        assert!(f.std_errors.is_none());
        assert!((f.c2 - 1.0).abs() < 1e-12);
    }
}
