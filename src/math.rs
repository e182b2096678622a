//! The one place that names nalgebra types.
//!
//! Everything inside granlab is SI and double precision. The aliases below are what the rest
//! of the crate uses, so that the linear-algebra backend is named in exactly one file.

/// Scalar type of every physical quantity.
pub type Real = f64;
/// A 3-vector: positions [m], velocities [m/s], forces [N], torques [N m], ...
pub type Vector = nalgebra::Vector3<Real>;
/// A 3x3 matrix (inertia tensors [kg m^2], rotation matrices).
pub type Matrix = nalgebra::Matrix3<Real>;
/// A unit quaternion: the orientation of a rigid body (body frame -> world frame).
pub type Rotation = nalgebra::UnitQuaternion<Real>;
/// A quaternion that is not necessarily of unit length.
pub type Quaternion = nalgebra::Quaternion<Real>;

/// Shorthand constructor for a [`Vector`].
#[inline]
pub fn vector(x: Real, y: Real, z: Real) -> Vector {
    Vector::new(x, y, z)
}

/// Rotation by `angle` [rad] about the (not necessarily unit) `axis`.
pub fn rotation_about(axis: Vector, angle: Real) -> Rotation {
    Rotation::from_axis_angle(&nalgebra::Unit::new_normalize(axis), angle)
}

/// The identity orientation.
pub fn identity_rotation() -> Rotation {
    Rotation::identity()
}

/// Symmetric eigen-decomposition of an inertia tensor: returns the principal moments and the
/// rotation whose columns are the principal axes (a proper rotation, det = +1), moments sorted
/// ascending.
pub fn principal_axes(inertia: &Matrix) -> (Vector, Rotation) {
    let eig = nalgebra::SymmetricEigen::new(*inertia);
    let mut idx = [0usize, 1, 2];
    idx.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
    let mut axes = Matrix::zeros();
    let mut moments = Vector::zeros();
    for (k, &i) in idx.iter().enumerate() {
        moments[k] = eig.eigenvalues[i];
        axes.set_column(k, &eig.eigenvectors.column(i));
    }
    if axes.determinant() < 0.0 {
        let c = -axes.column(2);
        axes.set_column(2, &c);
    }
    let rot = nalgebra::Rotation3::from_matrix_unchecked(axes);
    (moments, Rotation::from_rotation_matrix(&rot))
}
