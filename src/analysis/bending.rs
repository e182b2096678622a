//! 3-point bending: contact, peak, failure and initial slope of a force-indentation curve.
//!
//! Input: samples of indenter travel x [m] (increasing into the column: indentation or
//! crosshead extension) and force F [N]. Contact is the last sample before the force first
//! exceeds `contact_threshold` (the last one still "at zero"; the first sample if the force is
//! above the threshold from the start), and indentation is counted from it: δ = x − x_contact.
//! The peak is the largest force after contact (first if repeated). Failure is the first
//! sample after the peak where F <= max(`contact_threshold`, `failure_fraction` × peak): by
//! default the load has dropped to zero (SPEC §2: "failure when the load drops to zero"), with
//! the threshold standing for zero under noise; `None` when the data ends first. The initial
//! slope [N/m] is a least-squares line through the samples from contact up to the first one
//! reaching `slope_fraction` × peak.

use super::error::AnalysisError;
use super::fit::{linear_fit, LinearFit};
use super::stress_strain::first_max;
use crate::math::Real;

/// How a bending curve is analysed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BendingOptions {
    /// Force above which the indenter touches [N] (default: 0.01); also the "zero" load of
    /// failure.
    pub contact_threshold: Real,
    /// Failure when the load falls to this share of the peak, if above the threshold [-]
    /// (default: 0, i.e. to the threshold).
    pub failure_fraction: Real,
    /// The initial slope is fitted up to this share of the peak force [-] (default: 0.3).
    pub slope_fraction: Real,
}

impl Default for BendingOptions {
    fn default() -> Self {
        BendingOptions {
            contact_threshold: 0.01,
            failure_fraction: 0.0,
            slope_fraction: 0.3,
        }
    }
}

/// The failure point of a bending curve.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FailurePoint {
    /// Index into [`BendingAnalysis::indentation`].
    pub index: usize,
    /// Indentation at failure [m].
    pub indentation: Real,
    /// Force at failure [N].
    pub force: Real,
}

/// Result of a bending analysis. Indices are into `indentation` / `force`, which start at
/// contact.
#[derive(Clone, Debug, PartialEq)]
pub struct BendingAnalysis {
    /// Indenter travel at contact [m].
    pub contact_position: Real,
    /// Indentation from contact on [m].
    pub indentation: Vec<Real>,
    /// Force from contact on [N].
    pub force: Vec<Real>,
    /// Index of the peak.
    pub peak_index: usize,
    /// Peak force [N].
    pub peak_force: Real,
    /// Indentation at the peak [m].
    pub peak_indentation: Real,
    /// Where the load dropped to zero after the peak; `None` if it did not before the end.
    pub failure: Option<FailurePoint>,
    /// Line F = c0 + c1 δ through the rise to `slope_fraction` × peak (c1: slope [N/m]);
    /// `None` with fewer than two such samples.
    pub initial_slope: Option<LinearFit>,
}

/// Analyses a bending curve: `position` [m] (increasing into the column), `force` [N].
/// Non-finite samples are skipped.
pub fn analyse_bending(
    position: &[Real],
    force: &[Real],
    options: BendingOptions,
) -> Result<BendingAnalysis, AnalysisError> {
    if position.len() != force.len() {
        return Err(AnalysisError::LengthMismatch {
            what: "bending position and force",
            left: position.len(),
            right: force.len(),
        });
    }
    for (name, value) in [
        ("contact_threshold", options.contact_threshold),
        ("failure_fraction", options.failure_fraction),
        ("slope_fraction", options.slope_fraction),
    ] {
        if !(value.is_finite() && value >= 0.0) {
            return Err(AnalysisError::InvalidParameter {
                name,
                value,
                reason: "must be finite and >= 0",
            });
        }
    }
    let (x, f): (Vec<Real>, Vec<Real>) = position
        .iter()
        .zip(force)
        .filter(|(a, b)| a.is_finite() && b.is_finite())
        .map(|(&a, &b)| (a, b))
        .unzip();
    let threshold = options.contact_threshold;
    let first_above = f
        .iter()
        .position(|&v| v > threshold)
        .ok_or(AnalysisError::TooFewPoints {
            what: "samples above the contact threshold",
            needed: 1,
            got: 0,
        })?;
    let start = first_above.saturating_sub(1);
    let contact_position = x[start];
    let indentation: Vec<Real> = x[start..].iter().map(|v| v - contact_position).collect();
    let force: Vec<Real> = f[start..].to_vec();
    let peak_index = first_max(&force).unwrap_or(0);
    let peak_force = force[peak_index];
    let zero = threshold.max(options.failure_fraction * peak_force);
    let failure = (peak_index + 1..force.len())
        .find(|&i| force[i] <= zero)
        .map(|index| FailurePoint {
            index,
            indentation: indentation[index],
            force: force[index],
        });
    let slope_target = options.slope_fraction * peak_force;
    let slope_end = (0..=peak_index)
        .find(|&i| force[i] >= slope_target)
        .unwrap_or(peak_index);
    let initial_slope = linear_fit(
        &indentation[..=slope_end],
        &force[..=slope_end],
        Real::INFINITY,
    )
    .ok();
    Ok(BendingAnalysis {
        contact_position,
        peak_indentation: indentation[peak_index],
        indentation,
        force,
        peak_index,
        peak_force,
        failure,
        initial_slope,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Zero until 2 mm, rise 1000 N/m to 5 N at 7 mm, decay 250 N/m to zero at 27 mm, zero.
    fn curve(x: Real) -> Real {
        let (x0, xp, xf) = (2e-3, 7e-3, 27e-3);
        if x <= x0 {
            0.0
        } else if x <= xp {
            1000.0 * (x - x0)
        } else if x <= xf {
            5.0 - 250.0 * (x - xp)
        } else {
            0.0
        }
    }

    fn samples(end: Real) -> (Vec<Real>, Vec<Real>) {
        let x: Vec<Real> = (0..)
            .map(|i| i as Real * 1e-4)
            .take_while(|&v| v <= end)
            .collect();
        let f = x.iter().map(|&v| curve(v)).collect();
        (x, f)
    }

    #[test]
    fn rise_peak_decay_and_failure() {
        let (x, f) = samples(30e-3);
        let b = analyse_bending(&x, &f, BendingOptions::default()).unwrap();
        assert!((b.contact_position - 2e-3).abs() < 1e-12);
        assert!((b.peak_force - 5.0).abs() < 1e-9);
        assert!((b.peak_indentation - 5e-3).abs() < 1e-12);
        // Zero (0.01 N) is reached 0.01/250 m before 27 mm: first sample at or after 26.96 mm.
        let fail = b.failure.unwrap();
        assert!(
            (fail.indentation - 25e-3).abs() < 1e-4 + 1e-12,
            "{}",
            fail.indentation
        );
        assert!(fail.force <= 0.01);
        assert!(b.force[fail.index - 1] > 0.01);
        let s = b.initial_slope.unwrap();
        assert!((s.c1 - 1000.0).abs() < 1e-6 && s.c0.abs() < 1e-9);
        // Half the peak as the failure criterion: 2.5 N at 17 mm travel.
        let half = BendingOptions {
            failure_fraction: 0.5,
            ..BendingOptions::default()
        };
        let fail = analyse_bending(&x, &f, half).unwrap().failure.unwrap();
        assert!((fail.indentation - 15e-3).abs() < 1e-4 + 1e-12);
    }

    #[test]
    fn no_failure_before_the_end_and_no_contact_is_an_error() {
        let (x, f) = samples(20e-3);
        let b = analyse_bending(&x, &f, BendingOptions::default()).unwrap();
        assert!(b.failure.is_none());
        let zeros = vec![0.0; x.len()];
        assert!(analyse_bending(&x, &zeros, BendingOptions::default()).is_err());
        let bad = BendingOptions {
            contact_threshold: Real::NAN,
            ..BendingOptions::default()
        };
        assert!(analyse_bending(&x, &f, bad).is_err());
    }
}
