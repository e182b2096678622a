//! Pairs built by hand from the real templates (spheres of diameter d = 1.3 mm in the
//! principal frame), placed by where their shape frame goes: in the shape frame of the Z
//! family the backbone runs along +x from 0 to 11d, arm 1 along +y at x = 0, arm 2 at
//! x = 11d along −y (Z), +y (U) or +z (Z90). Hand-made pairs are checked not to overlap
//! (they are configurations real particles can take), except where a test pushes one
//! particle into another on purpose. The physics checked: a chain threaded through a Z's,
//! U's or Z90's pocket hooks, one lying beside, across, on top or beyond the open chord does
//! not; convex particles never hook; hooks join clusters; the measure does not change under
//! a rigid motion of the scene or a reordering of the bodies; the cell grid misses no pair.

use super::*;
use crate::dem::mass::{mass_properties, BodyTemplate};
use crate::dem::shape::Shape;
use crate::math::{rotation_about, Quaternion, Rotation};
use std::f64::consts::PI;

const D: Real = 1.3e-3;
const DENSITY: Real = 1170.0;

struct Kind {
    shape: Shape,
    template: PackingTemplate,
    /// Shape frame → body frame: body = axes⁻¹ (shape − com).
    com: Vector,
    axes: Rotation,
}

fn kind(shape: Shape) -> Kind {
    let body = BodyTemplate::new(&shape, DENSITY);
    let props = mass_properties(&shape, DENSITY);
    Kind {
        template: PackingTemplate::new(&shape.name, body.spheres, body.volume),
        com: props.centre_of_mass,
        axes: props.principal_axes,
        shape,
    }
}

/// Templates 0..5: Z, U, Z90, rod, sphere.
fn kinds() -> Vec<Kind> {
    [
        Shape::z(D),
        Shape::u(D),
        Shape::z90(D),
        Shape::rod(D),
        Shape::sphere(D),
    ]
    .into_iter()
    .map(kind)
    .collect()
}

const Z: usize = 0;
const U: usize = 1;
const Z90: usize = 2;
const ROD: usize = 3;
const SPHERE: usize = 4;

/// A body of template `t` whose shape-frame point s sits at `origin·d + rotation s`.
fn place(k: &[Kind], t: usize, rotation: Rotation, origin: [Real; 3]) -> PackedBody {
    let origin = Vector::new(origin[0], origin[1], origin[2]) * D;
    let body = PackedBody {
        template: t,
        position: origin + rotation * k[t].com,
        orientation: rotation * k[t].axes,
    };
    for (s, b) in k[t].shape.spheres.iter().zip(&k[t].template.spheres) {
        let world = body.position + body.orientation * b.centre;
        assert!((world - (origin + rotation * s.centre)).norm() < 1e-12 * D);
    }
    body
}

fn templates(k: &[Kind]) -> Vec<PackingTemplate> {
    k.iter().map(|k| k.template.clone()).collect()
}

fn run(k: &[Kind], bodies: &[PackedBody]) -> Entanglement {
    entanglement(&templates(k), bodies).unwrap()
}

/// Smallest surface gap [d] between spheres of different bodies (negative: overlap).
fn min_gap(k: &[Kind], bodies: &[PackedBody]) -> Real {
    let world = |b: &PackedBody| -> Vec<(Vector, Real)> {
        k[b.template]
            .template
            .spheres
            .iter()
            .map(|s| (b.position + b.orientation * s.centre, s.radius))
            .collect()
    };
    let mut gap = Real::INFINITY;
    for (i, a) in bodies.iter().enumerate() {
        for b in &bodies[i + 1..] {
            for (ca, ra) in world(a) {
                for (cb, rb) in world(b) {
                    gap = gap.min(((ca - cb).norm() - ra - rb) / D);
                }
            }
        }
    }
    gap
}

fn id() -> Rotation {
    Rotation::identity()
}

/// x → −y, y → z (so z → −x): B's arm 1 runs along +z, its backbone along −y.
fn upright() -> Rotation {
    rotation_about(Vector::z(), -PI / 2.0) * rotation_about(Vector::x(), PI / 2.0)
}

/// A rod's axis (shape +x) along +z.
fn along_z() -> Rotation {
    rotation_about(Vector::y(), -PI / 2.0)
}

/// Z `A` in the plane z = 0 and Z `B` upright in the plane x = 2d, B's arm 1 running up
/// through A's pocket between A's arm 1 and backbone, at (2d, 2d, 0); A's backbone in
/// turn runs through B's pocket.
fn hooked_zs(k: &[Kind]) -> Vec<PackedBody> {
    vec![
        place(k, Z, id(), [0.0; 3]),
        place(k, Z, upright(), [2.0, 2.0, -2.5]),
    ]
}

#[test]
fn pocket_kinds_of_the_builtin_shapes() {
    let k = kinds();
    let kind_of = |t: usize| pocket_kind(&k[t].template.spheres);
    assert_eq!(kind_of(Z), PocketKind::Planar);
    assert_eq!(kind_of(U), PocketKind::Planar);
    assert_eq!(kind_of(Z90), PocketKind::Solid);
    assert_eq!(kind_of(ROD), PocketKind::None);
    assert_eq!(kind_of(SPHERE), PocketKind::None);
    // The hulls: a Z's is a parallelogram (4 edges), a U's a rectangle, a Z90's a
    // tetrahedron (4 faces); the centreline is the 21 links of the chain.
    for (t, want) in [(Z, 4), (U, 4), (Z90, 4)] {
        let h = Hooks::new(&k[t].template.spheres).unwrap();
        let got = match h.pocket {
            Pocket::Planar { edges, .. } => edges.len(),
            Pocket::Solid { faces, .. } => faces.len(),
            Pocket::None => 0,
        };
        assert_eq!((got, h.segments.len()), (want, 21), "template {t}");
    }
}

#[test]
fn a_z_arm_threaded_through_another_zs_pocket_is_hooked() {
    let k = kinds();
    let bodies = hooked_zs(&k);
    assert!(min_gap(&k, &bodies) > 0.0);
    let e = run(&k, &bodies);
    assert_eq!(e.hooked, vec![(0, 1)]);
    assert_eq!((e.pairs, e.bodies, e.largest_cluster), (1, 2, 2));
    assert_eq!((e.per_particle, e.fraction_hooked), (1.0, 1.0));
    // Both ways: B's arm pierces A's pocket and A's backbone pierces B's.
    let scene = Scene::new(&templates(&k), &bodies).unwrap();
    let mut s = Vec::new();
    assert!(scene.pierces(0, 1, &mut s) && scene.pierces(1, 0, &mut s));
}

#[test]
fn zs_pulled_out_of_the_pocket_or_far_apart_are_not_hooked() {
    let k = kinds();
    // B slid 6d along A's arm: its arm now crosses A's plane at (2d, 8d), beyond the
    // chord from A's arm tip (0, 5d) to A's far corner (11d, 0); the bounding spheres
    // still overlap, so the pair is tested.
    let slid = vec![
        place(&k, Z, id(), [0.0; 3]),
        place(&k, Z, upright(), [2.0, 8.0, -2.5]),
    ];
    let scene = Scene::new(&templates(&k), &slid).unwrap();
    assert_eq!(scene.candidate_pairs(), vec![(0, 1)]);
    assert!(run(&k, &slid).hooked.is_empty());
    let far = vec![
        place(&k, Z, id(), [0.0; 3]),
        place(&k, Z, upright(), [40.0, 2.0, -2.5]),
    ];
    let e = run(&k, &far);
    assert!(e.hooked.is_empty());
    assert_eq!(
        (e.per_particle, e.fraction_hooked, e.largest_cluster),
        (0.0, 0.0, 1)
    );
}

#[test]
fn zs_lying_side_by_side_and_touching_are_not_hooked() {
    let k = kinds();
    let a = place(&k, Z, id(), [0.0; 3]);
    for (what, origin) in [
        // Stacked flat on A, touching sphere on sphere.
        ("stacked", [0.0, 0.0, 1.0]),
        // In A's plane, beside it: A's arm tip touches B's backbone and B's arm tip A's.
        ("coplanar, beside", [0.0, 6.0, 0.0]),
        // In A's plane with B's arm 2 lying inside A's pocket (touching A's backbone):
        // interlocked in the plane, but free to separate across it.
        ("coplanar, nested", [-9.0, 6.0, 0.0]),
    ] {
        let bodies = vec![a, place(&k, Z, id(), origin)];
        assert!(min_gap(&k, &bodies).abs() < 1e-9, "{what}: touching");
        assert!(run(&k, &bodies).hooked.is_empty(), "{what}");
    }
    // A short chain lying in A's pocket, in A's plane but for rounding-sized offsets
    // (±1e-12 d, alternating): lying in the plane is not crossing it.
    let wobbly: Vec<SphereSpec> = (1..=4)
        .map(|i| {
            let z = if i % 2 == 0 { 1e-12 } else { -1e-12 };
            SphereSpec::new(Vector::new(2.0, i as Real, z) * D, 0.5 * D)
        })
        .collect();
    let mut t = templates(&k);
    t.push(PackingTemplate::new("wobbly", wobbly, 1.0));
    let chain = PackedBody {
        template: t.len() - 1,
        position: Vector::zeros(),
        orientation: id(),
    };
    assert!(entanglement(&t, &[a, chain]).unwrap().hooked.is_empty());
}

#[test]
fn a_rod_through_a_us_opening_is_hooked_a_rod_across_it_is_not() {
    let k = kinds();
    let u = place(&k, U, id(), [0.0; 3]);
    // Rods along z through the U's plane (rod centres at half-integer heights), and one
    // along y resting across the U's backbone.
    for (what, rod, want) in [
        (
            "through the middle of the opening",
            place(&k, ROD, along_z(), [5.5, 2.5, -10.5]),
            true,
        ),
        (
            "through the opening beside the backbone",
            place(&k, ROD, along_z(), [5.5, 1.0, -10.5]),
            true,
        ),
        (
            "through the plane beyond the arm tips",
            place(&k, ROD, along_z(), [5.5, 8.0, -10.5]),
            false,
        ),
        (
            "through the plane outside an arm",
            place(&k, ROD, along_z(), [-1.5, 2.5, -10.5]),
            false,
        ),
        (
            "across the U, on top",
            place(
                &k,
                ROD,
                rotation_about(Vector::z(), PI / 2.0),
                [5.5, -8.0, 1.0],
            ),
            false,
        ),
    ] {
        let bodies = vec![u, rod];
        assert!(min_gap(&k, &bodies) > -1e-9, "{what}: no overlap");
        let e = run(&k, &bodies);
        assert_eq!(e.pairs == 1, want, "{what}");
        // The rod first: the same.
        assert_eq!(run(&k, &[rod, u]).pairs == 1, want, "{what}, swapped");
    }
}

#[test]
fn a_chain_crossing_inside_the_pocket_owners_spheres_is_not_threading() {
    // A rod pushed through the U's backbone spheres (0.3d from the backbone's line, less
    // than the radius 0.5d) crosses the plane inside the hull but within the U's own
    // material: an interpenetration, not a hook. At 0.7d, still overlapping the U but
    // outside its core, it counts.
    let k = kinds();
    let u = place(&k, U, id(), [0.0; 3]);
    let through = vec![u, place(&k, ROD, along_z(), [5.5, 0.3, -10.5])];
    assert!(min_gap(&k, &through) < -0.2);
    assert!(run(&k, &through).hooked.is_empty());
    let beside = vec![u, place(&k, ROD, along_z(), [5.5, 0.7, -10.5])];
    assert_eq!(run(&k, &beside).pairs, 1);
    // A rod pushed through a Z90's corner sphere, at (0.3d, 0.3d): it enters the Z90's
    // tetrahedron only for 0 < z < 0.14d, all within 0.33d of the backbone's line.
    let z90 = place(&k, Z90, id(), [0.0; 3]);
    let corner = vec![z90, place(&k, ROD, along_z(), [0.3, 0.3, -10.5])];
    assert!(run(&k, &corner).hooked.is_empty());
}

#[test]
fn a_rod_through_a_z90s_pocket_is_hooked() {
    // The Z90's hull is the tetrahedron of (0,0,0), (0,5d,0), (11d,0,0), (11d,0,5d).
    // A rod along z at (4d, 1.5d) enters it for 0 < z < 1.8d, 1.5d or more from the
    // Z90's centreline; at (4d, 4d) it passes beyond the open face.
    let k = kinds();
    let z90 = place(&k, Z90, id(), [0.0; 3]);
    let inside = vec![z90, place(&k, ROD, along_z(), [4.0, 1.5, -10.5])];
    assert!(min_gap(&k, &inside) > 0.0);
    assert_eq!(run(&k, &inside).hooked, vec![(0, 1)]);
    let outside = vec![z90, place(&k, ROD, along_z(), [4.0, 4.0, -10.5])];
    assert!(run(&k, &outside).hooked.is_empty());
    // At (4d, −1.5d) a Z's second pocket would hold the rod; the Z90's arm 2 points
    // along +z, so there is no pocket on that side of the backbone.
    let other_side = vec![z90, place(&k, ROD, along_z(), [4.0, -1.5, -10.5])];
    assert!(min_gap(&k, &other_side) > 0.0);
    assert!(run(&k, &other_side).hooked.is_empty());
    let z = place(&k, Z, id(), [0.0; 3]);
    assert_eq!(run(&k, &[z, other_side[1]]).pairs, 1);
}

#[test]
fn crossing_rods_and_spheres_are_never_hooked() {
    let k = kinds();
    let rod = place(&k, ROD, id(), [0.0; 3]);
    // Touching crossways, and pushed right through each other: no pocket either way.
    for origin in [[10.5, -10.5, 1.0], [10.5, -10.5, 0.0]] {
        let other = place(&k, ROD, rotation_about(Vector::z(), PI / 2.0), origin);
        assert!(run(&k, &[rod, other]).hooked.is_empty());
    }
    // A sphere in the middle of a U's opening, and a tight cluster of spheres.
    let u = place(&k, U, id(), [0.0; 3]);
    let ball = place(&k, SPHERE, id(), [5.5, 2.5, 0.0]);
    assert!(min_gap(&k, &[u, ball]) > 0.0);
    assert!(run(&k, &[u, ball]).hooked.is_empty());
    let cluster: Vec<PackedBody> = (0..8)
        .map(|i| {
            place(
                &k,
                SPHERE,
                id(),
                [(i % 2) as Real, ((i / 2) % 2) as Real, (i / 4) as Real],
            )
        })
        .collect();
    let e = run(&k, &cluster);
    assert_eq!((e.pairs, e.largest_cluster), (0, 1));
}

/// A–B hooked as in [`hooked_zs`], and C = B's half-turn symmetry (about the x axis
/// through B's centre, (2d, −3.5d, −2.5d)) applied to A: hooked to B the same way, and
/// lying in the plane z = −5d, parallel to A and clear of it.
fn chain_of_three(k: &[Kind]) -> Vec<PackedBody> {
    let mut bodies = hooked_zs(k);
    bodies.push(place(
        k,
        Z,
        rotation_about(Vector::x(), PI),
        [0.0, -7.0, -5.0],
    ));
    bodies
}

#[test]
fn three_zs_hooked_in_a_chain_form_one_cluster() {
    let k = kinds();
    let mut bodies = chain_of_three(&k);
    assert!(min_gap(&k, &bodies) > 0.0);
    let e = run(&k, &bodies);
    assert_eq!(e.hooked, vec![(0, 1), (1, 2)]);
    assert_eq!(e.largest_cluster, 3);
    assert!((e.per_particle - 4.0 / 3.0).abs() < 1e-15);
    assert_eq!(e.fraction_hooked, 1.0);
    // A fourth Z well away: in no pair, a cluster of its own.
    bodies.push(place(&k, Z, id(), [0.0, 30.0, 0.0]));
    let e = run(&k, &bodies);
    assert_eq!((e.pairs, e.largest_cluster, e.bodies), (2, 3, 4));
    assert_eq!((e.per_particle, e.fraction_hooked), (1.0, 0.75));
}

/// Hooked and unhooked pairs side by side, 100d apart: Z–Z hooked, Z–Z stacked, U–rod
/// hooked, U–rod across, Z90–rod hooked, Z–Z coplanar nested, Z–Z coplanar beside. The
/// coplanar pairs, turned by a rigid motion, have centres off each other's plane by
/// rounding only, which must not read as crossings.
fn mixed_scene(k: &[Kind]) -> Vec<PackedBody> {
    let at = |b: PackedBody, dx: Real| PackedBody {
        position: b.position + Vector::x() * dx * D,
        ..b
    };
    let mut bodies = hooked_zs(k);
    bodies.extend([
        at(place(k, Z, id(), [0.0; 3]), 100.0),
        at(place(k, Z, id(), [0.0, 0.0, 1.0]), 100.0),
        at(place(k, U, id(), [0.0; 3]), 200.0),
        at(place(k, ROD, along_z(), [5.5, 2.5, -10.5]), 200.0),
        at(place(k, U, id(), [0.0; 3]), 300.0),
        at(
            place(
                k,
                ROD,
                rotation_about(Vector::z(), PI / 2.0),
                [5.5, -8.0, 1.0],
            ),
            300.0,
        ),
        at(place(k, Z90, id(), [0.0; 3]), 400.0),
        at(place(k, ROD, along_z(), [4.0, 1.5, -10.5]), 400.0),
        at(place(k, Z, id(), [0.0; 3]), 500.0),
        at(place(k, Z, id(), [-9.0, 6.0, 0.0]), 500.0),
        at(place(k, Z, id(), [0.0; 3]), 600.0),
        at(place(k, Z, id(), [0.0, 6.0, 0.0]), 600.0),
    ]);
    bodies
}

#[test]
fn a_rigid_motion_of_the_whole_scene_changes_nothing() {
    let k = kinds();
    let bodies = mixed_scene(&k);
    let before = run(&k, &bodies);
    assert_eq!(before.hooked, vec![(0, 1), (4, 5), (8, 9)]);
    for (axis, angle, shift) in [
        (
            Vector::new(0.3, -1.1, 0.7),
            2.1,
            Vector::new(0.05, -0.2, 1.3),
        ),
        (
            Vector::new(1.0, 1.0, 1.0),
            PI / 3.0,
            Vector::new(-7.0, 3.0, 0.0),
        ),
    ] {
        let g = rotation_about(axis, angle);
        let moved: Vec<PackedBody> = bodies
            .iter()
            .map(|b| PackedBody {
                position: g * b.position + shift,
                orientation: g * b.orientation,
                ..*b
            })
            .collect();
        assert_eq!(run(&k, &moved), before);
    }
}

#[test]
fn the_order_of_the_bodies_does_not_change_the_result() {
    let k = kinds();
    let mut bodies = chain_of_three(&k);
    bodies.extend(mixed_scene(&k).into_iter().map(|b| PackedBody {
        position: b.position + Vector::y() * 50.0 * D,
        ..b
    }));
    let before = run(&k, &bodies);
    assert_eq!(before.pairs, 5);
    // Reversed, and a stride permutation: pairs map back through the permutation.
    let n = bodies.len();
    for perm in [
        (0..n).rev().collect::<Vec<_>>(),
        (0..n).map(|i| (i * 5) % n).collect(),
    ] {
        let permuted: Vec<PackedBody> = perm.iter().map(|&i| bodies[i]).collect();
        let after = run(&k, &permuted);
        let mut back: Vec<(usize, usize)> = after
            .hooked
            .iter()
            .map(|&(a, b)| (perm[a].min(perm[b]), perm[a].max(perm[b])))
            .collect();
        back.sort_unstable();
        assert_eq!(back, before.hooked);
        assert_eq!(
            (
                after.per_particle,
                after.fraction_hooked,
                after.largest_cluster
            ),
            (
                before.per_particle,
                before.fraction_hooked,
                before.largest_cluster
            )
        );
    }
}

/// A deterministic stream of numbers in [0, 1) (a 64-bit LCG).
fn stream(seed: u64) -> impl FnMut() -> Real {
    let mut s = seed;
    move || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (s >> 11) as Real / (1u64 << 53) as Real
    }
}

/// `n` bodies of the five kinds, random positions in a cube of side `side·d` (overlaps
/// allowed) and random orientations.
fn random_bodies(n: usize, side: Real, seed: u64) -> Vec<PackedBody> {
    let mut u = stream(seed);
    (0..n)
        .map(|i| {
            let q = Quaternion::new(u() - 0.5, u() - 0.5, u() - 0.5, u() - 0.5);
            PackedBody {
                template: i % 5,
                position: Vector::new(u(), u(), u()) * side * D,
                orientation: Rotation::new_normalize(q),
            }
        })
        .collect()
}

#[test]
fn the_cell_grid_finds_every_hooked_pair_that_all_pairs_find() {
    let k = kinds();
    let bodies = random_bodies(150, 60.0, 7);
    let t = templates(&k);
    let scene = Scene::new(&t, &bodies).unwrap();
    let mut s = Vec::new();
    let mut all = Vec::new();
    for i in 0..bodies.len() {
        for j in i + 1..bodies.len() {
            if scene.hooked(i, j, &mut s) {
                all.push((i, j));
            }
        }
    }
    assert!(
        all.len() >= 10,
        "the test needs hooked pairs: {}",
        all.len()
    );
    assert_eq!(run(&k, &bodies).hooked, all);
}

#[test]
fn unusable_input_is_refused_and_no_bodies_give_zeros() {
    let k = kinds();
    let t = templates(&k);
    let mut bodies = hooked_zs(&k);
    bodies[1].template = 5;
    assert_eq!(
        entanglement(&t, &bodies),
        Err(AnalysisError::IndexOutOfRange {
            what: "template",
            index: 5,
            len: 5
        })
    );
    let mut bodies = hooked_zs(&k);
    bodies[1].position.y = Real::NAN;
    assert!(matches!(
        entanglement(&t, &bodies),
        Err(AnalysisError::NonFinite { index: 1, .. })
    ));
    let mut bad = t.clone();
    bad[2].spheres[3].radius = 0.0;
    assert!(matches!(
        entanglement(&bad, &hooked_zs(&k)),
        Err(AnalysisError::NonFinite { index: 2, .. })
    ));
    let e = entanglement(&t, &[]).unwrap();
    assert_eq!(
        (
            e.bodies,
            e.pairs,
            e.per_particle,
            e.fraction_hooked,
            e.largest_cluster
        ),
        (0, 0, 0.0, 0.0, 0)
    );
}

/// Not a check (timings belong in benchmarks): run with `--ignored --nocapture` to see
/// the time for 2,000 Z at a packing-like density.
#[test]
#[ignore]
fn time_two_thousand_zs() {
    let k = kinds();
    let t = templates(&k);
    // 2,000 Z of solid volume 22·π/4·d³ at φ ≈ 0.3: a cube of side ≈ 50d.
    let mut bodies = random_bodies(2000, 50.0, 11);
    for b in &mut bodies {
        b.template = Z;
    }
    let start = std::time::Instant::now();
    let e = entanglement(&t, &bodies).unwrap();
    let elapsed = start.elapsed();
    println!(
        "2000 Z: {} candidate pairs, {} hooked, {:?}",
        Scene::new(&t, &bodies).unwrap().candidate_pairs().len(),
        e.pairs,
        elapsed
    );
}
