//! Mass properties of rigid multi-sphere clumps, and the body templates made from them.
//!
//! [`mass_properties`] computes the volume, mass, centre of mass and principal inertia of
//! the *union* of a [`Shape`]'s spheres at uniform density (a point covered by several
//! spheres counts once), and [`BodyTemplate`] re-expresses a shape in its principal frame,
//! which is what the engine instantiates.
//!
//! # How the mass properties are computed
//!
//! All three methods accumulate the same additive moments of the occupied region `U`:
//! `V = ∫ dV`, `F = ∫ x dV` and `S = ∫ x xᵀ dV` (about the mean of the sphere centres, to keep
//! rounding small). Then the centre of mass is `c = F / V`, `S_c = S - V c cᵀ`, and the
//! inertia tensor is `ρ (tr(S_c) 1 - S_c)`, diagonalised by [`principal_axes`].
//!
//! 1. **No overlapping pair** (touching allowed): the sum over spheres of `V = 4/3 π r³`,
//!    `F = V c`, `S = V c cᵀ + (4/15) π r⁵ 1` (the parallel-axis theorem). Exact.
//! 2. **Pairwise overlaps only** (no point lies inside three spheres): inclusion-exclusion
//!    stops after the pair terms, so `U = Σ spheres - Σ lenses`. A lens of spheres at
//!    distance `s` is the smaller sphere when one contains the other, otherwise two spherical
//!    caps cut by the plane at `x₁ = (s² + r₁² - r₂²) / 2s` from centre 1. For a cap of
//!    height `h` of a sphere of radius `r` (axis `n`, the region `z ≥ r - h`, `z` measured
//!    from the sphere's centre, slices of radius² `r² - z²`):
//!    `V = π h² (3r - h) / 3`, `∫ z dV = π h² (2r - h)² / 4`,
//!    `∫ z² dV = π h² (15r³ - 25r²h + 15rh² - 3h³) / 15`,
//!    `∫ x² dV = ∫ y² dV = π h³ (20r² - 15rh + 3h²) / 60`;
//!    these are shifted to the reference point with the parallel-axis theorem. Exact up to
//!    rounding (`relative_error_bound = 0`).
//! 3. **Triple overlaps**: detected exactly. Three pairwise-overlapping balls share a point
//!    of positive volume iff the distance from the third centre to the (convex) lens of the
//!    other two is below the third radius; the closest point of a lens to a point is the
//!    projection onto one ball (if it lies in the other ball) or onto their intersection
//!    circle. Then the moments come from a quadrature: the union's bounding box is swept along
//!    its longest axis by lines on a 2D midpoint grid of spacing `≤ r_min / K` (default
//!    `K =` [`DEFAULT_CELLS_PER_RADIUS`]); along each line the union of the sphere chords
//!    (found through a 2D bin lookup) is integrated exactly. The 2D rule sees a continuous
//!    integrand (chord length) with square-root edges, so its error falls roughly as
//!    `K^-1.5`. Measured against the exact method on the built-in shapes, overlapping pairs
//!    and 300 random chains (K = 8..80), the relative error of the volume, of the inertia
//!    tensor (Frobenius norm) and of each principal moment stayed below `0.18 K^-1.5`; the
//!    reported bound is [`QUADRATURE_ERROR_COEFFICIENT`]` K^-1.5` (`≈ 5.9e-4` at the
//!    default `K = 64`; a Z-sized clump takes ~15 ms in a release build). The grid is capped at
//!    [`MAX_QUADRATURE_LINES`] lines; a shape that would need more gets a coarser grid and a
//!    correspondingly larger bound. The bound is stated for the volume, the mass and the
//!    inertia tensor's norm: a principal moment far smaller than the largest (the axial
//!    moment of a long thin chain) can carry a larger relative error.
//!
//!
//! A pair whose centres are closer than `(r₁ + r₂)(1 - 1e-9)` overlaps (the touching
//! tolerance of [`super::shape`]). The lens left out by this tolerance is negligible
//! (~1e-18 of a sphere's volume for equal radii).

use crate::math::{principal_axes, Matrix, Real, Rotation, Vector};
use std::f64::consts::PI;

use super::shape::{Shape, SphereSpec, TOUCH_TOLERANCE};

/// Default quadrature resolution: grid lines per smallest sphere radius.
pub const DEFAULT_CELLS_PER_RADIUS: Real = 64.0;

/// Most lines a quadrature grid may have (bounds its time to ~0.1 s).
pub const MAX_QUADRATURE_LINES: usize = 2_000_000;

/// The quadrature's relative error bound is this coefficient times `K^-1.5`, `K` the grid
/// lines per smallest radius (measured worst case: 0.18).
pub const QUADRATURE_ERROR_COEFFICIENT: Real = 0.3;

/// How [`mass_properties`] computed its result.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum MassMethod {
    /// No overlaps, or only pairwise overlaps: closed-form sphere and lens moments.
    Exact,
    /// Some point lies in three or more spheres: numerical quadrature (see the module docs).
    Quadrature,
}

/// Mass properties of a rigid union of spheres of uniform density.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MassProperties {
    /// Volume [m³] of the union (overlaps counted once).
    pub volume: Real,
    /// Mass [kg].
    pub mass: Real,
    /// Centre of mass [m] in the shape's frame.
    pub centre_of_mass: Vector,
    /// Principal moments of inertia [kg m²] about the centre of mass, ascending.
    pub principal_inertia: Vector,
    /// Principal axes: the columns of its matrix are the axes in the shape's frame, in the
    /// order of `principal_inertia` (a proper rotation).
    pub principal_axes: Rotation,
    /// How the properties were computed.
    pub method: MassMethod,
    /// Bound on the relative error of volume, mass and inertia tensor (norm) [-]; 0 for
    /// [`MassMethod::Exact`] (exact up to rounding).
    pub relative_error_bound: Real,
}

impl MassProperties {
    /// The same shape scaled to total `mass` [kg] (density changed; volume and centre of mass
    /// kept; inertia scales with mass).
    ///
    /// # Panics
    /// If `mass` is not finite and positive.
    pub fn with_mass(&self, mass: Real) -> MassProperties {
        assert!(
            mass.is_finite() && mass > 0.0,
            "mass must be finite and > 0, got {mass} kg"
        );
        let factor = mass / self.mass;
        MassProperties {
            mass,
            principal_inertia: self.principal_inertia * factor,
            ..*self
        }
    }

    /// Density [kg/m³] implied by mass and volume.
    pub fn density(&self) -> Real {
        self.mass / self.volume
    }

    /// Inertia tensor [kg m²] about the centre of mass, in the shape's frame.
    pub fn inertia_tensor(&self) -> Matrix {
        let axes = self.principal_axes.to_rotation_matrix().into_inner();
        axes * Matrix::from_diagonal(&self.principal_inertia) * axes.transpose()
    }
}

/// The mass properties of `shape` at uniform `density` [kg/m³]; see the module docs for the
/// method chosen and its accuracy.
///
/// # Panics
/// If the shape has no spheres, or `density` is not finite and positive.
pub fn mass_properties(shape: &Shape, density: Real) -> MassProperties {
    let (origin, local) = centred(shape, density);
    if has_triple_overlap(&local) {
        let (moments, bound) = quadrature_moments(&local, DEFAULT_CELLS_PER_RADIUS);
        finish(&moments, origin, density, MassMethod::Quadrature, bound)
    } else {
        finish(
            &exact_moments(&local),
            origin,
            density,
            MassMethod::Exact,
            0.0,
        )
    }
}

/// The mass properties of `shape` at `density` [kg/m³] by quadrature with `cells_per_radius`
/// grid lines per smallest radius, whatever the overlaps (for checks and convergence studies).
///
/// # Panics
/// As [`mass_properties`], or if `cells_per_radius` is not finite and positive.
pub fn quadrature_mass_properties(
    shape: &Shape,
    density: Real,
    cells_per_radius: Real,
) -> MassProperties {
    assert!(cells_per_radius.is_finite() && cells_per_radius > 0.0);
    let (origin, local) = centred(shape, density);
    let (moments, bound) = quadrature_moments(&local, cells_per_radius);
    finish(&moments, origin, density, MassMethod::Quadrature, bound)
}

/// A shape expressed in its principal frame: sphere centres relative to the centre of mass
/// and rotated so that the principal axes are x, y, z; with its mass properties. This is what
/// the engine instantiates.
#[derive(Clone, Debug)]
pub struct BodyTemplate {
    /// The shape's name.
    pub name: String,
    /// Spheres [m] in the principal frame (centroid at the origin, inertia diagonal).
    pub spheres: Vec<SphereSpec>,
    /// Mass [kg].
    pub mass: Real,
    /// Principal moments of inertia [kg m²] about x, y, z of the body frame, ascending.
    pub principal_inertia: Vector,
    /// Volume [m³] of the union of the spheres.
    pub volume: Real,
    /// How the mass properties were computed.
    pub method: MassMethod,
}

impl BodyTemplate {
    /// The template of `shape` at `density` [kg/m³].
    pub fn new(shape: &Shape, density: Real) -> BodyTemplate {
        BodyTemplate::with_mass(shape, density, None)
    }

    /// The template of `shape` at `density` [kg/m³]; `mass` [kg], if given, overrides the
    /// mass (to match a real particle's) and scales the inertia with it.
    pub fn with_mass(shape: &Shape, density: Real, mass: Option<Real>) -> BodyTemplate {
        let mut props = mass_properties(shape, density);
        if let Some(mass) = mass {
            props = props.with_mass(mass);
        }
        let to_body = props.principal_axes.inverse();
        let spheres = shape
            .spheres
            .iter()
            .map(|s| SphereSpec::new(to_body * (s.centre - props.centre_of_mass), s.radius))
            .collect();
        BodyTemplate {
            name: shape.name.clone(),
            spheres,
            mass: props.mass,
            principal_inertia: props.principal_inertia,
            volume: props.volume,
            method: props.method,
        }
    }

    /// Radius [m] of the smallest sphere about the centre of mass that holds the whole body:
    /// the largest `|centre| + radius`.
    pub fn bounding_radius(&self) -> Real {
        self.spheres
            .iter()
            .map(|s| s.centre.norm() + s.radius)
            .fold(0.0, Real::max)
    }

    /// Smallest sphere radius [m] (sets the stable time step).
    pub fn min_radius(&self) -> Real {
        self.spheres
            .iter()
            .map(|s| s.radius)
            .fold(Real::INFINITY, Real::min)
    }
}

/// Checks the inputs and returns the reference point (mean centre) and the spheres about it.
fn centred(shape: &Shape, density: Real) -> (Vector, Vec<SphereSpec>) {
    assert!(
        !shape.spheres.is_empty(),
        "shape `{}` has no spheres",
        shape.name
    );
    assert!(
        density.is_finite() && density > 0.0,
        "density must be > 0, got {density} kg/m3"
    );
    let origin =
        shape.spheres.iter().map(|s| s.centre).sum::<Vector>() / shape.spheres.len() as Real;
    let local = shape
        .spheres
        .iter()
        .map(|s| SphereSpec::new(s.centre - origin, s.radius));
    (origin, local.collect())
}

/// Turns the moments about `origin` into mass properties.
fn finish(
    m: &Moments,
    origin: Vector,
    density: Real,
    method: MassMethod,
    relative_error_bound: Real,
) -> MassProperties {
    let c = m.first / m.volume;
    let s = m.second - c * c.transpose() * m.volume;
    let tensor = (Matrix::identity() * s.trace() - s) * density;
    let (principal_inertia, principal_axes) =
        principal_axes(&(0.5 * (tensor + tensor.transpose())));
    MassProperties {
        volume: m.volume,
        mass: density * m.volume,
        centre_of_mass: origin + c,
        principal_inertia,
        principal_axes,
        method,
        relative_error_bound,
    }
}

/// Additive geometric moments of a region: `∫ dV` [m³], `∫ x dV` [m⁴], `∫ x xᵀ dV` [m⁵].
#[derive(Clone, Copy, Debug)]
struct Moments {
    volume: Real,
    first: Vector,
    second: Matrix,
}

impl Moments {
    fn zero() -> Moments {
        Moments {
            volume: 0.0,
            first: Vector::zeros(),
            second: Matrix::zeros(),
        }
    }

    fn add(&mut self, other: &Moments, sign: Real) {
        self.volume += sign * other.volume;
        self.first += other.first * sign;
        self.second += other.second * sign;
    }

    /// Moments about `c` (`first` = 0 there, `second = s_c`) shifted to the origin.
    fn shifted(c: Vector, volume: Real, first_c: Vector, s_c: Matrix) -> Moments {
        let second =
            s_c + c * first_c.transpose() + first_c * c.transpose() + c * c.transpose() * volume;
        Moments {
            volume,
            first: c * volume + first_c,
            second,
        }
    }

    fn sphere(s: &SphereSpec) -> Moments {
        let r = s.radius;
        let volume = 4.0 / 3.0 * PI * r.powi(3);
        let s_c = Matrix::identity() * (4.0 / 15.0 * PI * r.powi(5));
        Moments::shifted(s.centre, volume, Vector::zeros(), s_c)
    }

    /// The cap of height `h` [m] of sphere `s` on the side of unit axis `n`: the points with
    /// `(x - centre)·n ≥ radius - h`. Closed forms in the module docs.
    fn cap(s: &SphereSpec, n: Vector, h: Real) -> Moments {
        let r = s.radius;
        let h = h.clamp(0.0, 2.0 * r);
        let volume = PI * h * h * (3.0 * r - h) / 3.0;
        let first_z = PI * h * h * (2.0 * r - h).powi(2) / 4.0;
        let s_zz =
            PI * h * h * (15.0 * r.powi(3) - 25.0 * r * r * h + 15.0 * r * h * h - 3.0 * h.powi(3))
                / 15.0;
        let s_xx = PI * h.powi(3) * (20.0 * r * r - 15.0 * r * h + 3.0 * h * h) / 60.0;
        let s_c = Matrix::identity() * s_xx + n * n.transpose() * (s_zz - s_xx);
        Moments::shifted(s.centre, volume, n * first_z, s_c)
    }

    /// The intersection of two spheres, or `None` if they do not overlap.
    fn lens(a: &SphereSpec, b: &SphereSpec) -> Option<Moments> {
        if !overlapping(a, b) {
            return None;
        }
        let axis = b.centre - a.centre;
        let s = axis.norm();
        let (small, big) = if a.radius <= b.radius { (a, b) } else { (b, a) };
        if s + small.radius <= big.radius {
            return Some(Moments::sphere(small));
        }
        // s > |ra - rb| >= 0 here, so the division is safe.
        let u = axis / s;
        let x_a = (s * s + a.radius * a.radius - b.radius * b.radius) / (2.0 * s);
        let mut lens = Moments::cap(a, u, a.radius - x_a);
        lens.add(&Moments::cap(b, -u, b.radius - (s - x_a)), 1.0);
        Some(lens)
    }
}

fn overlapping(a: &SphereSpec, b: &SphereSpec) -> bool {
    (a.centre - b.centre).norm() < (a.radius + b.radius) * (1.0 - TOUCH_TOLERANCE)
}

/// Exact moments when no point lies in three spheres: spheres minus pair lenses.
fn exact_moments(spheres: &[SphereSpec]) -> Moments {
    let mut total = Moments::zero();
    for (i, a) in spheres.iter().enumerate() {
        total.add(&Moments::sphere(a), 1.0);
        for b in &spheres[i + 1..] {
            if let Some(lens) = Moments::lens(a, b) {
                total.add(&lens, -1.0);
            }
        }
    }
    total
}

/// Distance [m] from `p` to the ball `s` (0 inside).
fn distance_to_ball(p: Vector, s: &SphereSpec) -> Real {
    ((p - s.centre).norm() - s.radius).max(0.0)
}

/// Distance [m] from `p` to the intersection of two overlapping balls (0 inside).
///
/// The closest point either projects `p` onto one ball and lies in the other, or lies on the
/// circle where the two spheres meet; all candidates are in the lens, so the minimum wins.
fn distance_to_lens(p: Vector, a: &SphereSpec, b: &SphereSpec) -> Real {
    let axis = b.centre - a.centre;
    let s = axis.norm();
    if s + b.radius <= a.radius {
        return distance_to_ball(p, b);
    }
    if s + a.radius <= b.radius {
        return distance_to_ball(p, a);
    }
    let (da, db) = ((p - a.centre).norm(), (p - b.centre).norm());
    if da <= a.radius && db <= b.radius {
        return 0.0;
    }
    let mut best = Real::INFINITY;
    for (this, other, dist) in [(a, b, da), (b, a, db)] {
        if dist > this.radius {
            let q = this.centre + (p - this.centre) * (this.radius / dist);
            if (q - other.centre).norm() <= other.radius {
                best = best.min(dist - this.radius);
            }
        }
    }
    let u = axis / s;
    let x_a = (s * s + a.radius * a.radius - b.radius * b.radius) / (2.0 * s);
    let circle_centre = a.centre + u * x_a;
    let circle_radius = (a.radius * a.radius - x_a * x_a).max(0.0).sqrt();
    let w = p - circle_centre;
    let along = w.dot(&u);
    let across = (w - u * along).norm();
    best.min((along * along + (across - circle_radius).powi(2)).sqrt())
}

/// Whether some region of positive volume lies in three spheres (exact test).
fn has_triple_overlap(spheres: &[SphereSpec]) -> bool {
    let n = spheres.len();
    let neighbours: Vec<Vec<usize>> = (0..n)
        .map(|i| {
            (i + 1..n)
                .filter(|&j| overlapping(&spheres[i], &spheres[j]))
                .collect()
        })
        .collect();
    for (i, later) in neighbours.iter().enumerate() {
        for (x, &j) in later.iter().enumerate() {
            for &k in &later[x + 1..] {
                if !neighbours[j].contains(&k) {
                    continue;
                }
                let (a, b, c) = (&spheres[i], &spheres[j], &spheres[k]);
                if distance_to_lens(c.centre, a, b) < c.radius * (1.0 - TOUCH_TOLERANCE) {
                    return true;
                }
            }
        }
    }
    false
}

/// Quadrature moments of the union (module docs, method 3) and their relative error bound.
fn quadrature_moments(spheres: &[SphereSpec], cells_per_radius: Real) -> (Moments, Real) {
    let mut lo = Vector::repeat(Real::INFINITY);
    let mut hi = Vector::repeat(Real::NEG_INFINITY);
    for s in spheres {
        lo = lo.inf(&s.centre.add_scalar(-s.radius));
        hi = hi.sup(&s.centre.add_scalar(s.radius));
    }
    let extent = hi - lo;
    // Sweep along the longest axis `a` so that the 2D grid of lines is smallest.
    let a = extent.imax();
    let (b, c) = ((a + 1) % 3, (a + 2) % 3);
    let r_min = spheres
        .iter()
        .map(|s| s.radius)
        .fold(Real::INFINITY, Real::min);
    let r_max = spheres.iter().map(|s| s.radius).fold(0.0, Real::max);
    let mut spacing = r_min / cells_per_radius;
    let wanted = (extent[b] / spacing).ceil() * (extent[c] / spacing).ceil();
    if wanted > MAX_QUADRATURE_LINES as Real {
        spacing *= (wanted / MAX_QUADRATURE_LINES as Real).sqrt() * 1.001;
    }
    let lines = |e: Real| ((e / spacing).ceil() as usize).max(1);
    let (nb, nc) = (lines(extent[b]), lines(extent[c]));
    let (hb, hc) = (extent[b] / nb as Real, extent[c] / nc as Real);
    let effective = r_min / hb.max(hc);
    let bound = QUADRATURE_ERROR_COEFFICIENT * effective.powf(-1.5);

    // Bins of width ~2 r_max in the (b, c) plane; a sphere is listed in every bin its
    // footprint's bounding square touches, so a line finds all its spheres in its own bin.
    let bins_along = |e: Real| ((e / (2.0 * r_max)).ceil() as usize).max(1);
    let (mb, mc) = (bins_along(extent[b]), bins_along(extent[c]));
    let (wb, wc) = (extent[b] / mb as Real, extent[c] / mc as Real);
    let bin_of =
        |x: Real, l: Real, w: Real, m: usize| (((x - l) / w).floor().max(0.0) as usize).min(m - 1);
    let mut bins: Vec<Vec<usize>> = vec![Vec::new(); mb * mc];
    for (k, s) in spheres.iter().enumerate() {
        let (pb, pc, r) = (s.centre[b], s.centre[c], s.radius);
        for ib in bin_of(pb - r, lo[b], wb, mb)..=bin_of(pb + r, lo[b], wb, mb) {
            for ic in bin_of(pc - r, lo[c], wc, mc)..=bin_of(pc + r, lo[c], wc, mc) {
                bins[ib * mc + ic].push(k);
            }
        }
    }

    // Sums of: L, ∫x_a, y_b L, y_c L, ∫x_a², y_b ∫x_a, y_c ∫x_a, y_b² L, y_b y_c L, y_c² L.
    let mut total = [0.0; 10];
    let mut chords: Vec<(Real, Real)> = Vec::new();
    for ib in 0..nb {
        let yb = lo[b] + (ib as Real + 0.5) * hb;
        let bin_b = bin_of(yb, lo[b], wb, mb);
        let mut row = [0.0; 10];
        for ic in 0..nc {
            let yc = lo[c] + (ic as Real + 0.5) * hc;
            chords.clear();
            for &k in &bins[bin_b * mc + bin_of(yc, lo[c], wc, mc)] {
                let s = &spheres[k];
                let q =
                    s.radius * s.radius - (yb - s.centre[b]).powi(2) - (yc - s.centre[c]).powi(2);
                if q > 0.0 {
                    let half = q.sqrt();
                    chords.push((s.centre[a] - half, s.centre[a] + half));
                }
            }
            if chords.is_empty() {
                continue;
            }
            chords.sort_by(|x, y| x.0.total_cmp(&y.0));
            let (mut len, mut x1, mut x2) = (0.0, 0.0, 0.0);
            let mut integrate = |p: Real, q: Real| {
                len += q - p;
                x1 += (q - p) * (q + p) / 2.0;
                x2 += (q - p) * (q * q + q * p + p * p) / 3.0;
            };
            let (mut start, mut end) = chords[0];
            for &(p, q) in &chords[1..] {
                if p > end {
                    integrate(start, end);
                    (start, end) = (p, q);
                } else {
                    end = end.max(q);
                }
            }
            integrate(start, end);
            let terms = [
                len,
                x1,
                yb * len,
                yc * len,
                x2,
                yb * x1,
                yc * x1,
                yb * yb * len,
                yb * yc * len,
                yc * yc * len,
            ];
            for (sum, t) in row.iter_mut().zip(terms) {
                *sum += t;
            }
        }
        for (sum, t) in total.iter_mut().zip(row) {
            *sum += t;
        }
    }
    let t = total.map(|v| v * hb * hc);
    let mut first = Vector::zeros();
    (first[a], first[b], first[c]) = (t[1], t[2], t[3]);
    let mut second = Matrix::zeros();
    for (i, j, v) in [
        (a, a, t[4]),
        (a, b, t[5]),
        (a, c, t[6]),
        (b, b, t[7]),
        (b, c, t[8]),
        (c, c, t[9]),
    ] {
        second[(i, j)] = v;
        second[(j, i)] = v;
    }
    (
        Moments {
            volume: t[0],
            first,
            second,
        },
        bound,
    )
}

#[cfg(test)]
mod tests {
    //! Every expected value here is an analytic result: sphere moments, the parallel-axis
    //! theorem, the closed-form lens volume, hand sums over the Z's sphere centres, or the
    //! exact method where it applies; quadrature is checked against those within its bound.
    use super::*;

    const D: Real = 1.3e-3;
    const RHO: Real = 1170.0;

    fn rel(a: Real, b: Real) -> Real {
        (a - b).abs() / b.abs()
    }

    fn sph(x: Real, y: Real, z: Real, r: Real) -> SphereSpec {
        SphereSpec::new(Vector::new(x, y, z), r)
    }

    fn ball_volume(r: Real) -> Real {
        4.0 / 3.0 * PI * r.powi(3)
    }

    /// Closed-form lens volume of two spheres at distance s (|r1 - r2| < s < r1 + r2).
    fn lens_volume(r1: Real, r2: Real, s: Real) -> Real {
        PI * (r1 + r2 - s).powi(2)
            * (s * s + 2.0 * s * r2 - 3.0 * r2 * r2 + 2.0 * s * r1 + 6.0 * r1 * r2 - 3.0 * r1 * r1)
            / (12.0 * s)
    }

    /// Relative difference of two inertia tensors in Frobenius norm.
    fn tensor_error(a: &MassProperties, b: &MassProperties) -> Real {
        (a.inertia_tensor() - b.inertia_tensor()).norm() / b.inertia_tensor().norm()
    }

    /// A pair with radii r1, r2 at distance s, along a skew direction away from the origin.
    fn pair(r1: Real, r2: Real, s: Real) -> Shape {
        let c = Vector::new(0.3, -0.2, 0.5);
        let dir = Vector::new(1.0, 2.0, -0.5).normalize();
        let spheres = vec![SphereSpec::new(c, r1), SphereSpec::new(c + dir * s, r2)];
        Shape::custom("pair", spheres).unwrap()
    }

    fn triangle(side: Real) -> Shape {
        let h = side * 3.0_f64.sqrt() / 2.0;
        let spheres = vec![
            sph(0.0, 0.0, 0.0, 1.0),
            sph(side, 0.0, 0.0, 1.0),
            sph(side / 2.0, h, 0.0, 1.0),
        ];
        Shape::custom("triangle", spheres).unwrap()
    }

    #[test]
    fn single_sphere_mass_and_inertia() {
        let p = mass_properties(&Shape::sphere(D), RHO);
        let r = D / 2.0;
        let m = RHO * ball_volume(r);
        assert!(rel(p.mass, m) < 1e-12);
        for k in 0..3 {
            assert!(rel(p.principal_inertia[k], 0.4 * m * r * r) < 1e-12);
        }
        assert!(p.centre_of_mass.norm() < 1e-18);
        assert_eq!((p.method, p.relative_error_bound), (MassMethod::Exact, 0.0));
    }

    #[test]
    fn two_touching_spheres_follow_the_parallel_axis_theorem() {
        let shape = Shape::custom(
            "two",
            vec![sph(0.0, 0.0, 0.0, 1.0), sph(1.5, 0.0, 0.0, 0.5)],
        );
        let p = mass_properties(&shape.unwrap(), 2.0);
        let (m1, m2) = (2.0 * ball_volume(1.0), 2.0 * ball_volume(0.5));
        let xc = m2 * 1.5 / (m1 + m2);
        let axial = 0.4 * (m1 + m2 * 0.25);
        let transverse = axial + m1 * xc * xc + m2 * (1.5 - xc).powi(2);
        assert_eq!(p.method, MassMethod::Exact);
        assert!(rel(p.mass, m1 + m2) < 1e-12);
        assert!((p.centre_of_mass - Vector::new(xc, 0.0, 0.0)).norm() < 1e-12);
        assert!(rel(p.principal_inertia[0], axial) < 1e-12);
        assert!(rel(p.principal_inertia[1], transverse) < 1e-12);
        assert!(rel(p.principal_inertia[2], transverse) < 1e-12);
        // The axial principal axis is x.
        let axis = p.principal_axes * Vector::x();
        assert!((axis.x.abs() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn cap_moments_reduce_to_known_solids() {
        let s = sph(0.0, 0.0, 0.0, 2.0);
        let n = Vector::z();
        let full = Moments::sphere(&s);
        let whole = Moments::cap(&s, n, 4.0);
        assert!(rel(whole.volume, full.volume) < 1e-14);
        assert!((whole.second - full.second).norm() < 1e-12 * full.second.norm());
        // Hemisphere: half the volume, centroid 3r/8, half of each second moment.
        let half = Moments::cap(&s, n, 2.0);
        assert!(rel(half.volume, full.volume / 2.0) < 1e-14);
        assert!(rel(half.first.z / half.volume, 3.0 * 2.0 / 8.0) < 1e-14);
        assert!((half.second * 2.0 - full.second).norm() < 1e-12 * full.second.norm());
        // A cap and its complement on the other side make the whole sphere.
        let mut sum = Moments::cap(&s, n, 0.7);
        sum.add(&Moments::cap(&s, -n, 4.0 - 0.7), 1.0);
        assert!(rel(sum.volume, full.volume) < 1e-14);
        assert!(sum.first.norm() < 1e-12);
        assert!((sum.second - full.second).norm() < 1e-12 * full.second.norm());
    }

    #[test]
    fn overlapping_pair_volume_matches_the_lens_formula() {
        for (r1, r2, s) in [
            (1.0, 1.0, 1.0),
            (1.0, 0.7, 1.5),
            (1.0, 0.7, 0.4),
            (0.5, 1.2, 1.0),
            (1.0, 0.2, 1.15),
        ] {
            let p = mass_properties(&pair(r1, r2, s), 1.0);
            let union = ball_volume(r1) + ball_volume(r2) - lens_volume(r1, r2, s);
            assert_eq!(p.method, MassMethod::Exact);
            assert!(
                rel(p.volume, union) < 1e-12,
                "r1={r1} r2={r2} s={s}: {} vs {union}",
                p.volume
            );
        }
        // One sphere inside the other (also concentric): the union is the big sphere.
        for (r1, r2, s) in [(1.0, 0.3, 0.5), (0.3, 1.0, 0.7), (1.0, 1.0, 0.0)] {
            let p = mass_properties(&pair(r1, r2, s), 1.0);
            let big = if r1 >= r2 { r1 } else { r2 };
            assert!(rel(p.volume, ball_volume(big)) < 1e-12);
            assert!(rel(p.principal_inertia[0], 0.4 * p.mass * big * big) < 1e-12);
        }
    }

    #[test]
    fn exact_pair_inertia_agrees_with_quadrature() {
        for (r1, r2, s) in [
            (1.0, 1.0, 1.0),
            (1.0, 0.7, 1.5),
            (1.0, 0.7, 0.4),
            (0.5, 1.2, 1.0),
            (1.0, 0.3, 0.5),
        ] {
            let shape = pair(r1, r2, s);
            let exact = mass_properties(&shape, 1.0);
            let quad = quadrature_mass_properties(&shape, 1.0, DEFAULT_CELLS_PER_RADIUS);
            let bound = quad.relative_error_bound;
            assert!(bound > 0.0 && bound < 1e-3);
            assert!(rel(quad.volume, exact.volume) < bound);
            assert!(tensor_error(&quad, &exact) < bound, "r1={r1} r2={r2} s={s}");
            let size = r1 + r2 + s;
            assert!((quad.centre_of_mass - exact.centre_of_mass).norm() < bound * size);
        }
    }

    #[test]
    fn quadrature_meets_its_bound_on_shapes_with_exact_answers() {
        let chain: Vec<SphereSpec> = (0..8)
            .map(|i| sph(0.7 * i as Real, 0.1 * (i as Real).sin(), 0.0, 0.5))
            .collect();
        let shapes = [
            Shape::sphere(D),
            Shape::z(D),
            Shape::z90(D),
            Shape::rod(D),
            Shape::custom("chain", chain).unwrap(),
        ];
        for shape in &shapes {
            let exact = mass_properties(shape, RHO);
            assert_eq!(exact.method, MassMethod::Exact);
            let quad = quadrature_mass_properties(shape, RHO, DEFAULT_CELLS_PER_RADIUS);
            assert!(
                rel(quad.mass, exact.mass) < quad.relative_error_bound,
                "{}",
                shape.name
            );
            assert!(
                tensor_error(&quad, &exact) < quad.relative_error_bound,
                "{}",
                shape.name
            );
        }
    }

    #[test]
    fn sphere_inside_one_of_an_overlapping_pair_goes_to_quadrature() {
        // The small sphere lies inside sphere 0 and overlaps sphere 1: a triple overlap, but
        // the union is just that of the pair, which the exact method gives.
        let spheres = vec![
            sph(0.0, 0.0, 0.0, 1.0),
            sph(1.2, 0.0, 0.0, 1.0),
            sph(0.5, 0.1, 0.0, 0.3),
        ];
        let triple = mass_properties(&Shape::custom("triple", spheres.clone()).unwrap(), 1.0);
        let pair = mass_properties(&Shape::custom("pair", spheres[..2].to_vec()).unwrap(), 1.0);
        assert_eq!(
            (triple.method, pair.method),
            (MassMethod::Quadrature, MassMethod::Exact)
        );
        let bound = triple.relative_error_bound;
        // The quadrature's grid is set by the small sphere, so its bound is the default one.
        assert!(
            rel(
                bound,
                QUADRATURE_ERROR_COEFFICIENT * DEFAULT_CELLS_PER_RADIUS.powf(-1.5)
            ) < 1e-2
        );
        assert!(rel(triple.volume, pair.volume) < bound);
        assert!(tensor_error(&triple, &pair) < bound);
        assert!((triple.centre_of_mass - pair.centre_of_mass).norm() < bound);
    }

    #[test]
    fn triple_overlap_is_detected_exactly() {
        // Equal unit spheres on an equilateral triangle of side s overlap pairwise for s < 2,
        // and all three share a point iff the circumradius s/sqrt(3) is below 1.
        let edge = 3.0_f64.sqrt();
        assert_eq!(
            mass_properties(&triangle(edge * (1.0 + 1e-6)), 1.0).method,
            MassMethod::Exact
        );
        assert_eq!(
            mass_properties(&triangle(edge * (1.0 - 1e-6)), 1.0).method,
            MassMethod::Quadrature
        );
        // A big sphere centred on the axis beyond sphere 1 first meets the lens of spheres 0
        // and 1 at (1, 0, 0), the tip of sphere 0 (not on their circle): triple iff r > 2.
        let beyond = |r: Real| {
            let spheres = vec![
                sph(0.0, 0.0, 0.0, 1.0),
                sph(1.5, 0.0, 0.0, 1.0),
                sph(3.0, 0.0, 0.0, r),
            ];
            mass_properties(&Shape::custom("beyond", spheres).unwrap(), 1.0).method
        };
        assert_eq!(beyond(2.0 * (1.0 - 1e-6)), MassMethod::Exact);
        assert_eq!(beyond(2.0 * (1.0 + 1e-6)), MassMethod::Quadrature);
        // Pairwise only: three lenses, checked against the closed form and the quadrature.
        let p = mass_properties(&triangle(1.9), 1.0);
        assert!(
            rel(
                p.volume,
                3.0 * ball_volume(1.0) - 3.0 * lens_volume(1.0, 1.0, 1.9)
            ) < 1e-12
        );
        let q = quadrature_mass_properties(&triangle(1.9), 1.0, DEFAULT_CELLS_PER_RADIUS);
        assert!(rel(q.volume, p.volume) < q.relative_error_bound);
        assert!(tensor_error(&q, &p) < q.relative_error_bound);
    }

    #[test]
    fn triple_overlap_quadrature_converges_and_keeps_the_symmetry() {
        let shape = triangle(1.6);
        let p = mass_properties(&shape, 1.0);
        assert_eq!(p.method, MassMethod::Quadrature);
        // Inclusion-exclusion without the triple term undercounts: the union is bigger.
        assert!(p.volume > 3.0 * ball_volume(1.0) - 3.0 * lens_volume(1.0, 1.0, 1.6));
        let fine = quadrature_mass_properties(&shape, 1.0, 4.0 * DEFAULT_CELLS_PER_RADIUS);
        assert!(rel(p.volume, fine.volume) < p.relative_error_bound);
        assert!(tensor_error(&p, &fine) < p.relative_error_bound);
        // Threefold symmetry: the two in-plane moments are equal, the centroid is the centre.
        assert!(rel(p.principal_inertia[0], p.principal_inertia[1]) < p.relative_error_bound);
        let centre = Vector::new(0.8, 1.6 / (2.0 * 3.0_f64.sqrt()), 0.0);
        assert!((p.centre_of_mass - centre).norm() < p.relative_error_bound);
    }

    /// The Z's inertia per sphere mass, in units of d^2, from sums over its centres about
    /// the centroid (5.5d, 0, 0): backbone x = (i - 5.5)d, arms at x = -5.5d (y = +k d) and
    /// x = +5.5d (y = -k d), k = 1..5. Sum x^2 = 143 + 10 * 5.5^2 = 445.5, sum y^2 = 110,
    /// sum xy = -165, and each sphere adds 2/5 r^2 = 0.1 d^2 about any axis.
    #[test]
    fn reference_z_mass_properties() {
        let z = Shape::z(D);
        assert_eq!((z.name.as_str(), z.spheres.len()), ("z", 22));
        let p = mass_properties(&z, RHO);
        let m_sphere = RHO * PI / 6.0 * D.powi(3);
        assert!(rel(p.mass, 22.0 * m_sphere) < 1e-12);
        assert!((p.mass - 2.961e-5).abs() < 0.001e-5);
        assert!((p.centre_of_mass - Vector::new(5.5 * D, 0.0, 0.0)).norm() < 1e-12 * D);
        let (ixx, iyy, izz, ixy): (Real, Real, Real, Real) =
            (110.0 + 2.2, 445.5 + 2.2, 445.5 + 110.0 + 2.2, 165.0);
        let mean = (ixx + iyy) / 2.0;
        let radius = (((iyy - ixx) / 2.0).powi(2) + ixy * ixy).sqrt();
        let expected = [mean - radius, mean + radius, izz].map(|v| v * m_sphere * D * D);
        for (got, want) in p.principal_inertia.iter().zip(expected) {
            assert!(rel(*got, want) < 1e-12, "{got} vs {want}");
        }
        // The largest moment is about the normal of the Z's plane (z).
        assert!(((p.principal_axes * Vector::z()).z.abs() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn body_template_is_in_the_principal_frame() {
        let triple = vec![
            sph(0.0, 0.0, 0.0, 1.0),
            sph(1.2, 0.3, 0.0, 0.8),
            sph(0.5, 0.7, 0.4, 0.6),
        ];
        let shapes = [
            Shape::z(D),
            Shape::u(D),
            Shape::z90(D),
            Shape::z_family(D, 2.0),
            Shape::custom("t", triple).unwrap(),
        ];
        for shape in &shapes {
            let t = BodyTemplate::new(shape, RHO);
            let again = mass_properties(
                &Shape {
                    name: t.name.clone(),
                    spheres: t.spheres.clone(),
                },
                RHO,
            );
            let scale = t.bounding_radius();
            let tol = 1e-12 + again.relative_error_bound;
            assert!(again.centre_of_mass.norm() < tol * scale, "{}", shape.name);
            let tensor = again.inertia_tensor();
            let largest = t.principal_inertia.max();
            for i in 0..3 {
                assert!(
                    rel(tensor[(i, i)], t.principal_inertia[i]) < 1e-9 + tol,
                    "{}",
                    shape.name
                );
                for j in (0..3).filter(|&j| j != i) {
                    assert!(
                        tensor[(i, j)].abs() < (1e-9 + tol) * largest,
                        "{}",
                        shape.name
                    );
                }
            }
            assert_eq!(t.spheres.len(), shape.spheres.len());
        }
        // The Z's farthest spheres are the arm tips, at (-5.5d, 5d) and (5.5d, -5d).
        let t = BodyTemplate::new(&Shape::z(D), RHO);
        assert!(
            rel(
                t.bounding_radius(),
                (5.5_f64.powi(2) + 25.0).sqrt() * D + D / 2.0
            ) < 1e-12
        );
        assert_eq!((t.method, t.min_radius()), (MassMethod::Exact, D / 2.0));
    }

    #[test]
    fn symmetries_of_the_builtin_shapes() {
        // Z: centrosymmetric about its centroid.
        let z = Shape::z(D);
        let com = mass_properties(&z, RHO).centre_of_mass;
        for s in &z.spheres {
            let image = com * 2.0 - s.centre;
            assert!(z
                .spheres
                .iter()
                .any(|t| (t.centre - image).norm() < 1e-12 * D));
        }
        // U: mirror plane x = 5.5d; centroid at y = 2 (1 + ... + 5) d / 22.
        let u = Shape::u(D);
        for s in &u.spheres {
            let image = Vector::new(11.0 * D - s.centre.x, s.centre.y, s.centre.z);
            assert!(u
                .spheres
                .iter()
                .any(|t| (t.centre - image).norm() < 1e-12 * D));
        }
        let pu = mass_properties(&u, RHO);
        assert!(
            (pu.centre_of_mass - Vector::new(5.5 * D, 30.0 / 22.0 * D, 0.0)).norm() < 1e-12 * D
        );
        // Z90: the second arm runs along +z.
        assert!(Shape::z90(D).spheres[17..]
            .iter()
            .all(|s| s.centre.y == 0.0 && s.centre.z > 0.0));
        // Rod: 22 spheres, the Z's volume, moments 22 * 0.1 and sum (i - 10.5)^2 + 2.2 = 887.7.
        let rod = Shape::rod(D);
        let p = mass_properties(&rod, RHO);
        let m_sphere = RHO * PI / 6.0 * D.powi(3);
        assert_eq!(rod.spheres.len(), 22);
        assert!(rel(p.volume, mass_properties(&z, RHO).volume) < 1e-12);
        assert!(rel(p.principal_inertia[0], 2.2 * m_sphere * D * D) < 1e-12);
        assert!(rel(p.principal_inertia[1], 887.7 * m_sphere * D * D) < 1e-12);
        assert!(rel(p.principal_inertia[2], p.principal_inertia[1]) < 1e-12);
        assert_eq!(Shape::sphere(D).spheres.len(), 1);
    }

    #[test]
    fn with_mass_scales_inertia_linearly() {
        let p = mass_properties(&Shape::z(D), RHO);
        let q = p.with_mass(3.0 * p.mass);
        assert!(rel(q.mass, 3.0 * p.mass) < 1e-15);
        assert_eq!(
            (q.volume, q.centre_of_mass, q.principal_axes),
            (p.volume, p.centre_of_mass, p.principal_axes)
        );
        for k in 0..3 {
            assert!(rel(q.principal_inertia[k], 3.0 * p.principal_inertia[k]) < 1e-15);
        }
        assert!(rel(q.density(), 3.0 * RHO) < 1e-12);
        let t = BodyTemplate::with_mass(&Shape::z(D), RHO, Some(2.0e-5));
        assert!(rel(t.mass, 2.0e-5) < 1e-15);
        assert!(
            rel(
                t.principal_inertia[2],
                p.principal_inertia[2] * 2.0e-5 / p.mass
            ) < 1e-12
        );
    }
}
