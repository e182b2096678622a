//! The normal-force distribution P(f), f = F_n / ⟨F_n⟩, and the weak-force network.
//!
//! Over the contacts carrying force (F_n > 0 and finite), f = F_n / ⟨F_n⟩ (so ⟨f⟩ = 1) and
//! P(f) is its probability density on linear or logarithmic bins. Following Radjai et al.
//! (PRL 80, 61, 1998), contacts with f < 1 form the weak network: `weak_fraction` is their
//! share of the contacts and `weak_force_share` their share of Σ F_n (strong contacts carry
//! the rest). Values of f beyond the binned range stay in the histogram's `above`/`below`.

use super::contact::ContactRecord;
use super::error::AnalysisError;
use super::histogram::Histogram;
use crate::math::Real;

/// How P(f) is binned.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ForceBinning {
    /// `bins` equal bins over [0, f_max] [-].
    Linear {
        /// Number of bins.
        bins: usize,
        /// Upper limit of f [-].
        f_max: Real,
    },
    /// `bins` logarithmically equal bins over [f_min, f_max] [-], 0 < f_min.
    Log {
        /// Number of bins.
        bins: usize,
        /// Lower limit of f [-].
        f_min: Real,
        /// Upper limit of f [-].
        f_max: Real,
    },
}

impl Default for ForceBinning {
    /// 50 linear bins over [0, 5].
    fn default() -> Self {
        ForceBinning::Linear {
            bins: 50,
            f_max: 5.0,
        }
    }
}

/// P(f) and the weak-force statistics.
#[derive(Clone, Debug, PartialEq)]
pub struct ForceDistribution {
    /// Number of contacts with F_n > 0.
    pub n: usize,
    /// ⟨F_n⟩ over them [N].
    pub mean_force: Real,
    /// Largest f [-].
    pub max_f: Real,
    /// Histogram of f; `density()` is P(f).
    pub histogram: Histogram,
    /// Share of the contacts with f < 1 [-].
    pub weak_fraction: Real,
    /// Share of Σ F_n carried by contacts with f < 1 [-].
    pub weak_force_share: Real,
}

/// The normal forces [N] of the counted contacts (particle-particle; walls if asked), in order.
pub fn contact_normal_forces(contacts: &[ContactRecord], include_walls: bool) -> Vec<Real> {
    contacts
        .iter()
        .filter(|c| c.counts(include_walls))
        .map(|c| c.normal_force)
        .collect()
}

/// P(f) of `forces` [N]; zero, negative and non-finite forces are left out. Needs one
/// positive force.
pub fn normal_force_distribution(
    forces: &[Real],
    binning: ForceBinning,
) -> Result<ForceDistribution, AnalysisError> {
    let positive: Vec<Real> = forces
        .iter()
        .copied()
        .filter(|f| f.is_finite() && *f > 0.0)
        .collect();
    if positive.is_empty() {
        return Err(AnalysisError::TooFewPoints {
            what: "contacts with a positive normal force",
            needed: 1,
            got: 0,
        });
    }
    let total: Real = positive.iter().sum();
    let mean = total / positive.len() as Real;
    let mut histogram = match binning {
        ForceBinning::Linear { bins, f_max } => Histogram::new(0.0, f_max, bins)?,
        ForceBinning::Log { bins, f_min, f_max } => Histogram::new_log(f_min, f_max, bins)?,
    };
    let (mut weak_n, mut weak_sum, mut max_f) = (0usize, 0.0, 0.0);
    for &force in &positive {
        let f = force / mean;
        histogram.add(f, 1.0);
        max_f = Real::max(max_f, f);
        if f < 1.0 {
            weak_n += 1;
            weak_sum += force;
        }
    }
    Ok(ForceDistribution {
        n: positive.len(),
        mean_force: mean,
        max_f,
        histogram,
        weak_fraction: weak_n as Real / positive.len() as Real,
        weak_force_share: weak_sum / total,
    })
}

#[cfg(test)]
mod tests {
    use super::super::contact::tests::pair;
    use super::*;

    #[test]
    fn known_force_list() {
        // Forces 1, 1, 1, 5: mean 2, f = 0.5 ×3 and 2.5; weak share 3/8 of the load.
        let d = normal_force_distribution(
            &[1.0, 1.0, 0.0, 1.0, 5.0, Real::NAN, -1.0],
            ForceBinning::Linear {
                bins: 5,
                f_max: 5.0,
            },
        )
        .unwrap();
        assert_eq!(d.n, 4);
        assert_eq!(d.mean_force, 2.0);
        assert_eq!(d.weak_fraction, 0.75);
        assert_eq!(d.weak_force_share, 0.375);
        assert_eq!(d.max_f, 2.5);
        assert_eq!(d.histogram.counts, vec![3.0, 0.0, 1.0, 0.0, 0.0]);
        // Density: 3/4 of the contacts in a bin of width 1.
        assert_eq!(d.histogram.density()[0], 0.75);
    }

    #[test]
    fn exponential_forces_have_the_known_weak_fraction() {
        // F = −ln(1 − u) on a fine deterministic grid of u: exponential with mean 1, so
        // P(f < 1) = 1 − 1/e and the weak share of the load is 1 − 2/e.
        let n = 200_000;
        let forces: Vec<Real> = (0..n)
            .map(|i| -(1.0 - (i as Real + 0.5) / n as Real).ln())
            .collect();
        let d = normal_force_distribution(
            &forces,
            ForceBinning::Log {
                bins: 30,
                f_min: 1e-4,
                f_max: 20.0,
            },
        )
        .unwrap();
        let e = std::f64::consts::E;
        assert!((d.mean_force - 1.0).abs() < 1e-3);
        assert!((d.weak_fraction - (1.0 - 1.0 / e)).abs() < 1e-3);
        assert!((d.weak_force_share - (1.0 - 2.0 / e)).abs() < 1e-3);
        // Log-binned density is the bin average of e^(−f), (e^(−a) − e^(−b)) / (b − a).
        let h = &d.histogram;
        for (i, p) in h.density().iter().enumerate().skip(5) {
            let (a, b) = (h.edges[i], h.edges[i + 1]);
            let exact = ((-a).exp() - (-b).exp()) / (b - a);
            if exact * (b - a) * (n as Real) < 2000.0 {
                continue; // too few samples on the grid for a 2 % check
            }
            assert!((p / exact - 1.0).abs() < 0.02, "bin {i}: {p} vs {exact}");
        }
    }

    #[test]
    fn forces_are_read_from_contacts_and_empty_input_refused() {
        let c = [
            pair(0, 1, [0.0, 0.0, 1.0], 2.0),
            pair(2, 2, [0.0, 0.0, 1.0], 9.0),
        ];
        assert_eq!(contact_normal_forces(&c, true), vec![2.0]);
        assert!(normal_force_distribution(&[0.0], ForceBinning::default()).is_err());
    }
}
