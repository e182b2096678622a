//! Uniaxial compression: the loading part of a stress-strain curve, its quadratic fit and peak.
//!
//! Input: samples (ε [-], σ [Pa]) recorded after the strain was zeroed at un-moulding (SPEC
//! §2). The loading part is the finite samples up to and including the first sample of
//! largest strain (what follows is unloading or a return of the crosshead). On it
//! σ = c0 + c1 ε + c2 ε² is fitted for ε <= `fit_max_strain` ([`super::fit::quadratic_fit`]):
//! c1 is the initial stiffness [Pa], c2 the strain-stiffening coefficient [Pa]. The peak is
//! the largest stress of the loading part (first sample if repeated) and its strain.

use super::error::AnalysisError;
use super::fit::{quadratic_fit, QuadraticFit};
use crate::math::Real;

/// How a compression curve is analysed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StressStrainOptions {
    /// Largest strain included in the quadratic fit [-] (default: 0.05).
    pub fit_max_strain: Real,
}

impl Default for StressStrainOptions {
    fn default() -> Self {
        StressStrainOptions {
            fit_max_strain: 0.05,
        }
    }
}

/// Result of a compression analysis.
#[derive(Clone, Debug, PartialEq)]
pub struct StressStrain {
    /// Strain of the loading part [-].
    pub strain: Vec<Real>,
    /// Stress of the loading part [Pa].
    pub stress: Vec<Real>,
    /// σ = c0 + c1 ε + c2 ε² for ε <= `fit_max_strain`.
    pub fit: QuadraticFit,
    /// Largest stress of the loading part [Pa].
    pub peak_stress: Real,
    /// Strain at the peak stress [-].
    pub peak_strain: Real,
}

impl StressStrain {
    /// Initial stiffness c1 [Pa].
    pub fn initial_stiffness(&self) -> Real {
        self.fit.c1
    }

    /// Strain-stiffening coefficient c2 [Pa].
    pub fn stiffening(&self) -> Real {
        self.fit.c2
    }
}

/// Analyses a compression curve (`strain` [-], `stress` [Pa]).
pub fn analyse_stress_strain(
    strain: &[Real],
    stress: &[Real],
    options: StressStrainOptions,
) -> Result<StressStrain, AnalysisError> {
    if strain.len() != stress.len() {
        return Err(AnalysisError::LengthMismatch {
            what: "strain and stress",
            left: strain.len(),
            right: stress.len(),
        });
    }
    let (mut eps, mut sig): (Vec<Real>, Vec<Real>) = strain
        .iter()
        .zip(stress)
        .filter(|(e, s)| e.is_finite() && s.is_finite())
        .map(|(&e, &s)| (e, s))
        .unzip();
    let Some(end) = first_max(&eps) else {
        return Err(AnalysisError::TooFewPoints {
            what: "finite stress-strain samples",
            needed: 3,
            got: 0,
        });
    };
    eps.truncate(end + 1);
    sig.truncate(end + 1);
    let fit = quadratic_fit(&eps, &sig, options.fit_max_strain)?;
    let peak = first_max(&sig).unwrap_or(0);
    Ok(StressStrain {
        peak_stress: sig[peak],
        peak_strain: eps[peak],
        strain: eps,
        stress: sig,
        fit,
    })
}

/// Index of the first largest value.
pub(crate) fn first_max(v: &[Real]) -> Option<usize> {
    let mut best: Option<usize> = None;
    for (i, &x) in v.iter().enumerate() {
        if best.is_none_or(|b| x > v[b]) {
            best = Some(i);
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_quadratic_loading_then_unloading() {
        // σ = 2 kPa + 8 MPa ε + 60 MPa ε² up to ε = 0.2, then unloading back to 0.15.
        let (c0, c1, c2) = (2.0e3, 8.0e6, 6.0e7);
        let sigma = |e: Real| c0 + c1 * e + c2 * e * e;
        let mut strain: Vec<Real> = (0..=200).map(|i| i as Real / 1000.0).collect();
        let mut stress: Vec<Real> = strain.iter().map(|&e| sigma(e)).collect();
        for k in 1..=50 {
            let e = 0.2 - k as Real * 1e-3;
            strain.push(e);
            stress.push(sigma(e) * 0.5);
        }
        strain.insert(10, Real::NAN);
        stress.insert(10, 1.0);
        let r = analyse_stress_strain(&strain, &stress, StressStrainOptions::default()).unwrap();
        assert_eq!(r.strain.len(), 201);
        assert_eq!(r.fit.stats.n, 51);
        assert!((r.initial_stiffness() / c1 - 1.0).abs() < 1e-9);
        assert!((r.stiffening() / c2 - 1.0).abs() < 1e-9);
        assert!((r.fit.c0 / c0 - 1.0).abs() < 1e-9);
        assert!((r.peak_strain - 0.2).abs() < 1e-15);
        assert!((r.peak_stress - sigma(0.2)).abs() < 1e-6);
    }

    #[test]
    fn a_softening_curve_peaks_inside_and_too_little_data_is_refused() {
        // σ = ε − 5 ε² peaks at ε = 0.1.
        let strain: Vec<Real> = (0..=40).map(|i| i as Real / 200.0).collect();
        let stress: Vec<Real> = strain.iter().map(|&e| e - 5.0 * e * e).collect();
        let opts = StressStrainOptions {
            fit_max_strain: 0.2,
        };
        let r = analyse_stress_strain(&strain, &stress, opts).unwrap();
        assert!((r.peak_strain - 0.1).abs() < 1e-12);
        assert!((r.fit.c2 + 5.0).abs() < 1e-9);
        assert!(analyse_stress_strain(&[0.0, 0.1], &[0.0, 1.0], opts).is_err());
        assert!(analyse_stress_strain(&[], &[], opts).is_err());
        assert!(analyse_stress_strain(&[0.0], &[], opts).is_err());
    }
}
