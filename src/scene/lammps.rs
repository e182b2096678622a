//! Export of a world as a LAMMPS data file (`atom_style sphere`, `units si`), so that LAMMPS
//! can be run from exactly the same configuration (benches/lammps-compare.sh).
//!
//! Atoms are the spheres: `id type diameter density x y z`, with the density chosen so that
//! each sphere's mass is its share of the body mass (the body mass over its sphere count:
//! LAMMPS `fix rigid/small` sums atom masses, so clump masses agree). Bodies of more than one
//! sphere are written as molecules (a `Molecules` section `atom-id molecule-id`, read with
//! `fix property/atom mol ghost yes` and `read_data ... fix ID NULL Molecules`). Velocities
//! are written too.

use std::fmt::Write as _;

use crate::dem::World;
use crate::math::Real;

/// The data file text. `margin` [m] pads the box around the spheres.
pub fn data_file(world: &World, title: &str, margin: Real) -> String {
    let s = &world.spheres;
    let b = &world.bodies;
    let mut lo = [Real::INFINITY; 3];
    let mut hi = [Real::NEG_INFINITY; 3];
    for (p, r) in s.position.iter().zip(&s.radius) {
        for k in 0..3 {
            lo[k] = lo[k].min(p[k] - r);
            hi[k] = hi[k].max(p[k] + r);
        }
    }
    let clumps = b.sphere_count.iter().any(|&c| c > 1);
    let mut out = String::new();
    let _ = writeln!(out, "LAMMPS data file written by granlab: {title}\n");
    let _ = writeln!(out, "{} atoms\n1 atom types\n", s.len());
    let axes = ["x", "y", "z"];
    for k in 0..3 {
        let _ = writeln!(
            out,
            "{:.9e} {:.9e} {}lo {}hi",
            lo[k] - margin,
            hi[k] + margin,
            axes[k],
            axes[k]
        );
    }
    let _ = writeln!(out, "\nAtoms # sphere\n");
    for i in 0..s.len() {
        let body = s.body[i] as usize;
        let r = s.radius[i];
        let mass = b.mass[body] / b.sphere_count[body] as Real;
        let density = mass / (4.0 / 3.0 * std::f64::consts::PI * r * r * r);
        let p = s.position[i];
        let _ = writeln!(
            out,
            "{} 1 {:.9e} {:.9e} {:.12e} {:.12e} {:.12e}",
            i + 1,
            2.0 * r,
            density,
            p.x,
            p.y,
            p.z
        );
    }
    let _ = writeln!(out, "\nVelocities\n");
    for i in 0..s.len() {
        let id = crate::dem::SphereId(i as u32);
        let (v, w) = (world.sphere_velocity(id), world.sphere_angular_velocity(id));
        let _ = writeln!(
            out,
            "{} {:.9e} {:.9e} {:.9e} {:.9e} {:.9e} {:.9e}",
            i + 1,
            v.x,
            v.y,
            v.z,
            w.x,
            w.y,
            w.z
        );
    }
    if clumps {
        let _ = writeln!(out, "\nMolecules\n");
        for i in 0..s.len() {
            let _ = writeln!(out, "{} {}", i + 1, s.body[i] + 1);
        }
    }
    out
}
