//! Second-moment (fabric) tensors of unit directions and their anisotropy.
//!
//! For unit vectors n_k with weights w_k >= 0 the tensor is R = Σ w_k n_k⊗n_k / Σ w_k
//! (trace 1; R = I/3 for an isotropic set). With unit weights and contact normals this is
//! the fabric tensor; with normal-force weights it is the force-weighted fabric, whose
//! anisotropy combines the contact and normal-force anisotropies (a_c + a_n to first order).
//! With particle axes it is the orientation tensor, whose largest eigenvalue λ₁ and the
//! nematic order S relate by S = (3λ₁ − 1)/2 for uniaxial order.
//!
//! Anisotropy follows the second-order Fourier approximation of Rothenburg & Bathurst (1989),
//! in 3D: E(n) = (1/4π)(1 + a_ij n_i n_j) with the deviatoric tensor a_ij = (15/2)(R_ij −
//! δ_ij/3) (e.g. Ouadfel & Rothenburg 2001, Guo & Zhao 2013). Two scalars are reported:
//! `anisotropy` = sqrt((2/3) a_ij a_ij), which for a fabric symmetric about one axis equals
//! the axial component |a_zz| (5 when all directions coincide, 2.5 for directions isotropic in
//! a plane, 0 for an isotropic set); and `major_anisotropy` = (15/2)(λ₁ − 1/3), the largest
//! principal value of a (also 5 when all directions coincide).

use super::error::AnalysisError;
use crate::math::{principal_axes, Matrix, Real, Vector};

/// A weighted second-moment tensor of unit directions and its principal values.
#[derive(Clone, Debug, PartialEq)]
pub struct FabricTensor {
    /// R = Σ w n⊗n / Σ w [-], symmetric, trace 1.
    pub tensor: Matrix,
    /// Eigenvalues of R, descending [-].
    pub eigenvalues: [Real; 3],
    /// Unit eigenvectors, in the order of `eigenvalues` (sign arbitrary).
    pub eigenvectors: [Vector; 3],
    /// The Rothenburg-Bathurst deviatoric tensor a = (15/2)(R − I/3) [-].
    pub deviator: Matrix,
    /// sqrt((2/3) a:a) [-]: 0 isotropic, 5 for one common direction.
    pub anisotropy: Real,
    /// (15/2)(λ₁ − 1/3) [-]: 0 isotropic, 5 for one common direction.
    pub major_anisotropy: Real,
    /// Number of directions with positive weight.
    pub n: usize,
    /// Sum of the weights [unit of weight].
    pub weight: Real,
}

/// The weighted second-moment tensor of `directions` (normalised here; zero or non-finite
/// vectors, and non-finite or non-positive weights, are skipped). `weights = None` weighs every
/// direction 1. Needs at least one usable direction.
pub fn fabric_tensor(
    directions: &[Vector],
    weights: Option<&[Real]>,
) -> Result<FabricTensor, AnalysisError> {
    if let Some(w) = weights {
        if w.len() != directions.len() {
            return Err(AnalysisError::LengthMismatch {
                what: "fabric directions and weights",
                left: directions.len(),
                right: w.len(),
            });
        }
    }
    let mut sum = Matrix::zeros();
    let mut total = 0.0;
    let mut n = 0;
    for (k, d) in directions.iter().enumerate() {
        let w = weights.map_or(1.0, |w| w[k]);
        let len = d.norm();
        if !(w.is_finite() && w > 0.0 && len.is_finite() && len > 0.0) {
            continue;
        }
        let u = d / len;
        sum += u * u.transpose() * w;
        total += w;
        n += 1;
    }
    if n == 0 {
        return Err(AnalysisError::TooFewPoints {
            what: "fabric tensor directions",
            needed: 1,
            got: 0,
        });
    }
    let tensor = sum / total;
    let (values, axes) = principal_axes(&tensor);
    let m = axes.to_rotation_matrix();
    let eigenvalues = [values[2], values[1], values[0]];
    let eigenvectors = [
        m.matrix().column(2).into_owned(),
        m.matrix().column(1).into_owned(),
        m.matrix().column(0).into_owned(),
    ];
    let deviator = (tensor - Matrix::identity() / 3.0) * 7.5;
    let anisotropy = ((2.0 / 3.0) * deviator.component_mul(&deviator).sum()).sqrt();
    Ok(FabricTensor {
        tensor,
        eigenvalues,
        eigenvectors,
        deviator,
        anisotropy,
        major_anisotropy: 7.5 * (eigenvalues[0] - 1.0 / 3.0),
        n,
        weight: total,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::vector;

    #[test]
    fn one_common_direction_gives_the_maximum_anisotropy() {
        let d = vec![vector(0.0, 0.0, 2.0), vector(0.0, 0.0, -1.0)];
        let f = fabric_tensor(&d, None).unwrap();
        assert!((f.eigenvalues[0] - 1.0).abs() < 1e-12);
        assert!(f.eigenvalues[1].abs() < 1e-12 && f.eigenvalues[2].abs() < 1e-12);
        assert!((f.anisotropy - 5.0).abs() < 1e-12);
        assert!((f.major_anisotropy - 5.0).abs() < 1e-12);
        assert!((f.eigenvectors[0].z.abs() - 1.0).abs() < 1e-12);
        assert!((f.deviator[(2, 2)] - 5.0).abs() < 1e-12);
    }

    #[test]
    fn cube_axes_are_isotropic_and_a_plane_gives_two_and_a_half() {
        let axes = vec![
            vector(1.0, 0.0, 0.0),
            vector(0.0, 1.0, 0.0),
            vector(0.0, 0.0, 1.0),
        ];
        let f = fabric_tensor(&axes, None).unwrap();
        assert!(f.anisotropy < 1e-12 && f.major_anisotropy.abs() < 1e-12);
        assert!((f.tensor - Matrix::identity() / 3.0).norm() < 1e-15);
        // Four directions isotropic in the horizontal plane (second moments of a circle).
        let s = std::f64::consts::FRAC_1_SQRT_2;
        let plane = vec![
            vector(1.0, 0.0, 0.0),
            vector(0.0, 1.0, 0.0),
            vector(s, s, 0.0),
            vector(-s, s, 0.0),
        ];
        let p = fabric_tensor(&plane, None).unwrap();
        assert!((p.anisotropy - 2.5).abs() < 1e-12);
        assert!((p.eigenvalues[2]).abs() < 1e-12);
    }

    #[test]
    fn weights_shift_the_tensor_and_bad_entries_are_skipped() {
        let d = vec![
            vector(1.0, 0.0, 0.0),
            vector(0.0, 0.0, 1.0),
            Vector::zeros(),
        ];
        let f = fabric_tensor(&d, Some(&[1.0, 3.0, 5.0])).unwrap();
        assert_eq!(f.n, 2);
        assert!((f.tensor[(2, 2)] - 0.75).abs() < 1e-15);
        assert!((f.tensor[(0, 0)] - 0.25).abs() < 1e-15);
        assert!(fabric_tensor(&[Vector::zeros()], None).is_err());
        assert!(fabric_tensor(&d, Some(&[1.0])).is_err());
    }
}
