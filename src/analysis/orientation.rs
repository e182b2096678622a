//! Orientation order of particles: polar angle of a body axis to the vertical, P(cos θ),
//! P(θ), the nematic order parameter and the orientation tensor.
//!
//! Each body has an orientation quaternion (x, y, z, w), mapping body frame to world frame
//! (normalised here), and a body-frame axis: the backbone for P(θ), the plane normal of a
//! planar particle for P(Ω) (both from [`super::geometry`]). The world axis is u = q a q⁻¹;
//! its polar angle θ to the vertical `up` (gravity along −z, so usually +z) has
//! cos θ = |u·up| / |up|: an axis has no sign, so cos θ ∈ [0, 1] and θ ∈ [0, π/2]. For
//! isotropic axes cos θ is uniform on [0, 1] and P(θ) = sin θ. The nematic order parameter is
//! S = ⟨P₂(cos θ)⟩ = ⟨3 cos² θ − 1⟩/2: 1 for axes along `up`, 0 isotropic, −1/2 for axes all
//! perpendicular to it. The orientation tensor is Q = ⟨u⊗u⟩ ([`super::tensor`]).

use super::error::AnalysisError;
use super::histogram::Histogram;
use super::tensor::{fabric_tensor, FabricTensor};
use crate::math::{Quaternion, Real, Rotation, Vector};

/// The rotation of a quaternion given as (x, y, z, w), normalised; `None` if its norm is zero
/// or not finite.
pub fn rotation_from_xyzw(q: [Real; 4]) -> Option<Rotation> {
    let quat = Quaternion::new(q[3], q[0], q[1], q[2]);
    let n = quat.norm();
    (n > 0.0 && n.is_finite()).then(|| Rotation::new_normalize(quat))
}

/// World-frame unit axes of the bodies that have one: `axis_of_body[i]` is body i's axis in
/// its body frame (`None`: skipped), `orientations[i]` its (x, y, z, w) quaternion.
pub fn world_axes(
    orientations: &[[Real; 4]],
    axis_of_body: &[Option<Vector>],
) -> Result<Vec<Vector>, AnalysisError> {
    if orientations.len() != axis_of_body.len() {
        return Err(AnalysisError::LengthMismatch {
            what: "orientations and body axes",
            left: orientations.len(),
            right: axis_of_body.len(),
        });
    }
    let mut out = Vec::with_capacity(orientations.len());
    for (index, (q, axis)) in orientations.iter().zip(axis_of_body).enumerate() {
        let Some(axis) = axis else { continue };
        let rot = rotation_from_xyzw(*q).ok_or(AnalysisError::NonFinite {
            what: "orientation quaternion",
            index,
        })?;
        let len = axis.norm();
        if !(len.is_finite() && len > 0.0) {
            return Err(AnalysisError::NonFinite {
                what: "body axis",
                index,
            });
        }
        out.push(rot * (axis / len));
    }
    Ok(out)
}

/// |cos θ| of each body's world axis to `up`, for the bodies that have an axis, in body order.
pub fn axis_polar_cosines(
    orientations: &[[Real; 4]],
    axis_of_body: &[Option<Vector>],
    up: Vector,
) -> Result<Vec<Real>, AnalysisError> {
    let len = up.norm();
    if !(len.is_finite() && len > 0.0) {
        return Err(AnalysisError::InvalidParameter {
            name: "up",
            value: len,
            reason: "the vertical must be a finite, non-zero vector",
        });
    }
    let up = up / len;
    Ok(world_axes(orientations, axis_of_body)?
        .iter()
        .map(|u| u.dot(&up).abs().min(1.0))
        .collect())
}

/// Histogram of |cos θ| over [0, 1] in `bins` equal bins (density: P(cos θ), flat = 1 for
/// isotropic axes).
pub fn p_cos_theta(cosines: &[Real], bins: usize) -> Result<Histogram, AnalysisError> {
    let mut h = Histogram::new(0.0, 1.0, bins)?;
    for &c in cosines {
        h.add(c.abs().min(1.0), 1.0);
    }
    Ok(h)
}

/// Histogram of θ = arccos |cos θ| over [0, π/2] [rad] in `bins` equal bins (density: P(θ)
/// [1/rad], sin θ for isotropic axes).
pub fn p_theta(cosines: &[Real], bins: usize) -> Result<Histogram, AnalysisError> {
    let mut h = Histogram::new(0.0, std::f64::consts::FRAC_PI_2, bins)?;
    for &c in cosines {
        h.add(c.abs().min(1.0).acos(), 1.0);
    }
    Ok(h)
}

/// Nematic order parameter S = ⟨3 cos² θ − 1⟩/2 [-] over the finite cosines.
pub fn nematic_order(cosines: &[Real]) -> Result<Real, AnalysisError> {
    let (sum, n) = cosines
        .iter()
        .filter(|c| c.is_finite())
        .fold((0.0, 0usize), |(s, n), &c| {
            (s + 0.5 * (3.0 * c * c - 1.0), n + 1)
        });
    if n == 0 {
        return Err(AnalysisError::TooFewPoints {
            what: "nematic order cosines",
            needed: 1,
            got: 0,
        });
    }
    Ok(sum / n as Real)
}

/// The orientation tensor Q = ⟨u⊗u⟩ of world axes (from [`world_axes`]) and its eigenvalues.
pub fn orientation_tensor(axes: &[Vector]) -> Result<FabricTensor, AnalysisError> {
    fabric_tensor(axes, None)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::{rotation_about, vector};
    use rand::{RngExt, SeedableRng};
    use rand_pcg::Pcg64;

    fn xyzw(r: Rotation) -> [Real; 4] {
        [r.i, r.j, r.k, r.w]
    }

    /// Shoemake's uniform random unit quaternion, as (x, y, z, w).
    fn uniform_quaternions(n: usize, seed: u64) -> Vec<[Real; 4]> {
        let mut rng = Pcg64::seed_from_u64(seed);
        let tau = std::f64::consts::TAU;
        (0..n)
            .map(|_| {
                let (u1, u2, u3): (Real, Real, Real) = (rng.random(), rng.random(), rng.random());
                let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
                [
                    a * (tau * u2).sin(),
                    a * (tau * u2).cos(),
                    b * (tau * u3).sin(),
                    b * (tau * u3).cos(),
                ]
            })
            .collect()
    }

    #[test]
    fn isotropic_axes_give_a_flat_p_cos_theta_and_sin_theta() {
        let n = 200_000;
        let q = uniform_quaternions(n, 7);
        let axes = vec![Some(vector(0.3, -1.0, 0.5)); n];
        let c = axis_polar_cosines(&q, &axes, Vector::z()).unwrap();
        assert_eq!(c.len(), n);
        let bins = 20;
        let h = p_cos_theta(&c, bins).unwrap();
        let p = 1.0 / bins as Real;
        let expected = n as Real * p;
        let sigma = (n as Real * p * (1.0 - p)).sqrt();
        let mut chi2 = 0.0;
        for &k in &h.counts {
            assert!((k - expected).abs() < 4.0 * sigma, "{k} vs {expected}");
            chi2 += (k - expected).powi(2) / expected;
        }
        // 19 degrees of freedom: chi² > 43.8 has probability 1e-3.
        assert!(chi2 < 43.8, "chi2 = {chi2}");
        let t = p_theta(&c, 10).unwrap();
        for (i, &k) in t.counts.iter().enumerate() {
            let (a, b) = (t.edges[i], t.edges[i + 1]);
            let pi = a.cos() - b.cos(); // ∫ sin θ dθ over the bin
            let s = (n as Real * pi * (1.0 - pi)).sqrt();
            assert!((k - n as Real * pi).abs() < 4.0 * s, "bin {i}");
        }
        // Var P₂ = 1/5 for isotropic axes.
        let s = nematic_order(&c).unwrap();
        assert!(s.abs() < 4.0 * (0.2 / n as Real).sqrt(), "S = {s}");
        let world = world_axes(&q, &axes).unwrap();
        let t = orientation_tensor(&world).unwrap();
        for l in t.eigenvalues {
            assert!((l - 1.0 / 3.0).abs() < 0.01, "{l}");
        }
    }

    #[test]
    fn vertical_and_horizontal_axes() {
        // Rotation about y by −π/2 takes body x to world z.
        let up = xyzw(rotation_about(Vector::y(), -std::f64::consts::FRAC_PI_2));
        let axes = vec![Some(Vector::x()); 3];
        let c = axis_polar_cosines(&[up; 3], &axes, vector(0.0, 0.0, 2.0)).unwrap();
        assert!(c.iter().all(|&v| (v - 1.0).abs() < 1e-15));
        assert!((nematic_order(&c).unwrap() - 1.0).abs() < 1e-14);
        let h = p_cos_theta(&c, 10).unwrap();
        assert_eq!(h.counts[9], 3.0);
        // Identity orientations keep x horizontal, whatever the yaw.
        let yaws: Vec<[Real; 4]> = (0..8)
            .map(|k| xyzw(rotation_about(Vector::z(), k as Real * 0.7)))
            .collect();
        let c = axis_polar_cosines(&yaws, &[Some(Vector::x()); 8], Vector::z()).unwrap();
        assert!((nematic_order(&c).unwrap() + 0.5).abs() < 1e-14);
    }

    #[test]
    fn bodies_without_axis_are_skipped_and_bad_input_refused() {
        let q = [[0.0, 0.0, 0.0, 2.0], [0.0, 0.0, 0.0, 0.0]];
        let c = axis_polar_cosines(&q, &[Some(Vector::z()), None], Vector::z()).unwrap();
        assert_eq!(c, vec![1.0]);
        assert_eq!(
            axis_polar_cosines(&q, &[None, Some(Vector::z())], Vector::z()),
            Err(AnalysisError::NonFinite {
                what: "orientation quaternion",
                index: 1
            })
        );
        assert!(axis_polar_cosines(&q, &[None], Vector::z()).is_err());
        assert!(axis_polar_cosines(&q, &[None, None], Vector::zeros()).is_err());
        assert!(nematic_order(&[]).is_err());
    }
}
