//! Distribution of contact-force directions and the contact fabric.
//!
//! For each counted contact (particle-particle, and wall contacts if asked) the polar angle of
//! its normal to the vertical is taken as |cos θ| = |n·up| ∈ [0, 1] (a normal's sign only
//! says which body is "a"). Two histograms of |cos θ| are made: by count, and weighted by the
//! normal force F_n (the share of the load carried in each direction). The fabric tensor is
//! R = ⟨n⊗n⟩ over contacts (count-weighted) and the force-weighted tensor
//! Σ F_n n⊗n / Σ F_n; their Rothenburg-Bathurst anisotropies are defined in
//! [`super::tensor`]. Isotropic normals give a flat |cos θ| histogram, R = I/3 and anisotropy 0.

use super::contact::ContactRecord;
use super::error::AnalysisError;
use super::histogram::Histogram;
use super::tensor::{fabric_tensor, FabricTensor};
use crate::math::Vector;

/// Contact-direction statistics.
#[derive(Clone, Debug, PartialEq)]
pub struct ContactDirections {
    /// Histogram of |cos θ| of the normals to `up`, one count per contact.
    pub count_weighted: Histogram,
    /// Histogram of |cos θ| weighted by the normal force [N].
    pub force_weighted: Histogram,
    /// Fabric tensor ⟨n⊗n⟩ (count-weighted).
    pub fabric: FabricTensor,
    /// Force-weighted fabric Σ F_n n⊗n / Σ F_n; `None` when no counted contact carries force.
    pub force_fabric: Option<FabricTensor>,
}

/// Contact-direction statistics of `contacts` with `bins` bins of |cos θ| over [0, 1].
/// Contacts with a zero or non-finite normal are skipped; needs one usable contact.
pub fn contact_directions(
    contacts: &[ContactRecord],
    up: Vector,
    bins: usize,
    include_walls: bool,
) -> Result<ContactDirections, AnalysisError> {
    let up_len = up.norm();
    if !(up_len.is_finite() && up_len > 0.0) {
        return Err(AnalysisError::InvalidParameter {
            name: "up",
            value: up_len,
            reason: "the vertical must be a finite, non-zero vector",
        });
    }
    let up = up / up_len;
    let mut count_weighted = Histogram::new(0.0, 1.0, bins)?;
    let mut force_weighted = Histogram::new(0.0, 1.0, bins)?;
    let mut normals = Vec::new();
    let mut forces = Vec::new();
    for c in contacts.iter().filter(|c| c.counts(include_walls)) {
        let n = c.normal_vector();
        let len = n.norm();
        if !(len.is_finite() && len > 0.0) {
            continue;
        }
        let cos = (n.dot(&up) / len).abs().min(1.0);
        let f = if c.normal_force.is_finite() {
            c.normal_force.max(0.0)
        } else {
            0.0
        };
        count_weighted.add(cos, 1.0);
        force_weighted.add(cos, f);
        normals.push(n);
        forces.push(f);
    }
    let fabric = fabric_tensor(&normals, None)?;
    let force_fabric = fabric_tensor(&normals, Some(&forces)).ok();
    Ok(ContactDirections {
        count_weighted,
        force_weighted,
        fabric,
        force_fabric,
    })
}

#[cfg(test)]
mod tests {
    use super::super::contact::tests::pair;
    use super::*;
    use crate::math::{Matrix, Real};
    use rand::{RngExt, SeedableRng};
    use rand_pcg::Pcg64;

    #[test]
    fn isotropic_normals_give_a_flat_histogram_and_an_isotropic_fabric() {
        let mut rng = Pcg64::seed_from_u64(11);
        let n = 100_000;
        let contacts: Vec<ContactRecord> = (0..n)
            .map(|i| {
                // Uniform on the sphere: z uniform in [−1, 1], azimuth uniform (Archimedes).
                let z: Real = 2.0 * rng.random::<Real>() - 1.0;
                let phi: Real = std::f64::consts::TAU * rng.random::<Real>();
                let r = (1.0 - z * z).sqrt();
                pair(i, i + 1, [r * phi.cos(), r * phi.sin(), z], 1.0)
            })
            .collect();
        let d = contact_directions(&contacts, Vector::z(), 10, false).unwrap();
        let sigma = (n as Real * 0.1 * 0.9).sqrt();
        for &k in &d.count_weighted.counts {
            assert!((k - n as Real * 0.1).abs() < 4.0 * sigma);
        }
        assert_eq!(d.force_weighted.counts, d.count_weighted.counts);
        assert!((d.fabric.tensor - Matrix::identity() / 3.0).abs().max() < 0.01);
        assert!(d.fabric.anisotropy < 0.05, "{}", d.fabric.anisotropy);
    }

    #[test]
    fn vertical_normals_give_maximal_anisotropy_and_forces_weigh() {
        let mut contacts = vec![
            pair(0, 1, [0.0, 0.0, 1.0], 3.0),
            pair(1, 2, [0.0, 0.0, -1.0], 1.0),
        ];
        let d = contact_directions(&contacts, Vector::z(), 4, false).unwrap();
        assert!((d.fabric.anisotropy - 5.0).abs() < 1e-12);
        assert_eq!(d.count_weighted.counts, vec![0.0, 0.0, 0.0, 2.0]);
        // A horizontal contact carrying 4 N: by count 1/3 horizontal, by force 1/2.
        contacts.push(pair(2, 3, [1.0, 0.0, 0.0], 4.0));
        let d = contact_directions(&contacts, Vector::z(), 4, false).unwrap();
        assert_eq!(d.count_weighted.fractions()[0], 1.0 / 3.0);
        assert_eq!(d.force_weighted.fractions()[0], 0.5);
        let ff = d.force_fabric.unwrap();
        assert!((ff.tensor[(0, 0)] - 0.5).abs() < 1e-15);
        assert!(contact_directions(&[], Vector::z(), 4, false).is_err());
    }
}
