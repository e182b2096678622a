//! What the technician does by hand, between instrument commands: the steps of a lab
//! session that no instrument performs.
//!
//! - [`turn_onto_supports`]: the column, held at its pre-strain between its end caps, is
//!   turned 90 degrees about y so that it lies along x on the 3-point bending supports.
//!   The caps become the walls `cap-x` and `cap+x` (fixed, frictionless planes at the
//!   column's ends, so the pre-strain is held while the column bends), the supports become
//!   active, and the column is lowered until its lowest sphere is a small gap above them.
//!   The tangential springs between its spheres turn with it; those on walls end.
//! - [`place_hook`]: a hook particle is laid, backbone along x, on the axis of an as-poured
//!   bed, as deep as it goes into the top layer without overlapping a particle, and tied
//!   by a wire (the world's first tether, critically damped for the hook's mass) to the
//!   crosshead straight above it.
//! - [`count_above`]: how many particles have their centre above a height (the cluster a
//!   pull lifted clear of the bed); [`count_beyond`]: how many lie farther than a radius
//!   from the axis (a column that bulges or leans).
//!
//! Each works on the world between two control ticks, at rest: velocities are zeroed.

use crate::dem::{BodyId, BodyState, Tether, World};
use crate::math::{vector, Real, Rotation, Vector};

/// The walls a hand operation needs, by name.
fn wall(world: &World, name: &str) -> Result<usize, String> {
    world
        .walls
        .find(name)
        .map(|id| id.0 as usize)
        .ok_or_else(|| format!("the rig has no wall `{name}`"))
}

/// The turned column's dimensions.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Turned {
    /// Column length between the caps [m].
    pub length: Real,
    /// Height of the column's top after turning [m].
    pub top: Real,
    /// Height of the column's axis after turning [m].
    pub axis: Real,
}

/// Turns the column standing between `floor` and `platen` onto the bending supports: the
/// bodies centred within `reach` [m] of the axis (the particles that fell off stay where
/// they lie). See the module docs.
pub fn turn_onto_supports(world: &mut World, reach: Real) -> Result<Turned, String> {
    let floor = wall(world, "floor")?;
    let platen = wall(world, "platen")?;
    let supports = [wall(world, "support-x")?, wall(world, "support+x")?];
    let caps = [wall(world, "cap-x")?, wall(world, "cap+x")?];
    for m in ["mould+x", "mould-x"] {
        if let Ok(k) = wall(world, m) {
            if world.walls.walls[k].active {
                return Err(format!(
                    "the mould (`{m}`) is still in place: remove it (MOULd:OPEN, MOULd:REMove) before turning the column"
                ));
            }
        }
    }
    if world.bodies.is_empty() {
        return Err("there is no column to turn (no particles)".into());
    }
    let bottom = world.walls.walls[floor].origin.z;
    let top = world.walls.walls[platen].origin.z;
    let length = top - bottom;
    let (s_lo, s_hi) = (
        world.walls.walls[supports[0]].origin,
        world.walls.walls[supports[1]].origin,
    );
    let span = s_hi.x - s_lo.x;
    let support_top = s_lo.z
        + match world.walls.walls[supports[0]].shape {
            crate::dem::WallShape::Cylinder { radius, .. } => radius,
            _ => 0.0,
        };
    if length <= span {
        return Err(format!(
            "the column is {:.1} mm long, no longer than the {:.1} mm span between the supports",
            length * 1e3,
            span * 1e3
        ));
    }
    // The turn: (x, y, z) about the column's centre -> (z, y, -x), so the floor end goes to
    // -x and the platen end to +x.
    let centre = vector(0.0, 0.0, 0.5 * (bottom + top));
    let turn = Rotation::from_axis_angle(&Vector::y_axis(), 0.5 * std::f64::consts::PI);
    // Held by particle: a flexible particle's beads go with its centre.
    let centres = particle_centres(world);
    let held: Vec<bool> = world
        .particle_of_bodies()
        .iter()
        .map(|&k| {
            let p = centres[k as usize];
            p.x.hypot(p.y) <= reach
        })
        .collect();
    let s = &world.spheres;
    let d_min = 2.0 * world.min_radius();
    let turned: Vec<usize> = (0..s.len()).filter(|&k| held[s.body[k] as usize]).collect();
    if turned.is_empty() {
        return Err("there is no column to turn (no particle on the axis)".into());
    }
    let lowest = turned
        .iter()
        .map(|&k| (turn * (s.position[k] - centre)).z - s.radius[k])
        .fold(Real::INFINITY, Real::min);
    let highest = turned
        .iter()
        .map(|&k| (turn * (s.position[k] - centre)).z + s.radius[k])
        .fold(Real::NEG_INFINITY, Real::max);
    let gap = 0.05 * d_min;
    let axis = support_top + gap - lowest;
    let platen_z = world.walls.walls[platen].origin.z;
    if world.walls.walls[platen].active && axis + highest >= platen_z {
        return Err(format!(
            "turned, the column would reach {:.1} mm, into the platen at {:.1} mm: it is no \
             longer a column (did it collapse when the mould came off?)",
            (axis + highest) * 1e3,
            platen_z * 1e3
        ));
    }
    let new_centre = vector(0.0, 0.0, axis);
    for i in (0..world.bodies.len()).filter(|&i| held[i]) {
        let p = world.bodies.position[i];
        let q = world.bodies.orientation[i];
        world.set_body_state(
            BodyId(i as u32),
            BodyState {
                position: new_centre + turn * (p - centre),
                orientation: turn * q,
                velocity: Vector::zeros(),
                angular_velocity: Vector::zeros(),
            },
        );
    }
    for (k, x) in [(caps[0], -0.5 * length), (caps[1], 0.5 * length)] {
        let w = &mut world.walls.walls[k];
        w.origin = vector(x, 0.0, axis);
        w.velocity = Vector::zeros();
        w.active = true;
    }
    for k in supports {
        world.walls.walls[k].active = true;
    }
    // The tangential springs are world-frame displacements: those between two turned
    // spheres turn with them (left as they were, each would push 90 degrees off its
    // contact's slip, and the hooks' friction would start from a wrong state). The turned
    // spheres leave the walls they touched, whose springs end.
    let sphere_held: Vec<bool> = {
        let s = &world.spheres;
        (0..s.len()).map(|k| held[s.body[k] as usize]).collect()
    };
    let c = &mut world.contacts;
    for k in 0..c.history.len() {
        if sphere_held[c.pair_i[k] as usize] && sphere_held[c.pair_j[k] as usize] {
            c.history[k] = turn * c.history[k];
        }
    }
    let nw = c.wall_history_walls;
    if nw > 0 {
        for (k, h) in c.wall_history.iter_mut().enumerate() {
            if sphere_held[k / nw] {
                *h = Vector::zeros();
            }
        }
    }
    world.contacts.invalidate();
    world.touch();
    Ok(Turned {
        length,
        top: axis + highest,
        axis,
    })
}

/// Where the hook went.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hook {
    /// The hook particle.
    pub body: BodyId,
    /// Height of its centre [m].
    pub z: Real,
    /// Height of the bed's top before it was placed [m].
    pub bed_top: Real,
}

/// Places a hook particle of `template` on the bed's axis and ties it to the crosshead
/// (straight above, at the platen's height) by a wire of `stiffness` [N/m]. The bed's top
/// is the highest sphere top among spheres centred within `within` [m] of the axis (the
/// mould radius). See the module docs.
pub fn place_hook(
    world: &mut World,
    template: crate::dem::TemplateId,
    material: crate::dem::MaterialId,
    stiffness: Real,
    within: Real,
) -> Result<Hook, String> {
    if !world.tethers.is_empty() {
        return Err("the hook is already placed".into());
    }
    let platen = wall(world, "platen")?;
    let s = &world.spheres;
    let bed_top = (0..s.len())
        .filter(|&k| s.position[k].x.hypot(s.position[k].y) <= within)
        .map(|k| s.position[k].z + s.radius[k])
        .fold(0.0, Real::max);
    let t = world
        .templates
        .get(template.0 as usize)
        .ok_or("no such hook shape")?;
    let local: Vec<(Vector, Real)> = t.spheres.iter().map(|sp| (sp.centre, sp.radius)).collect();
    // Lay the hook flat: its principal frame as the world's (the backbone of a Z lies along
    // the axis of least inertia, x of the principal frame).
    let q = Rotation::identity();
    let overlaps = |z: Real| {
        local.iter().any(|(c, r)| {
            let p = vector(0.0, 0.0, z) + q * c;
            (0..s.len()).any(|k| (s.position[k] - p).norm() < s.radius[k] + r)
        })
    };
    let lowest = local
        .iter()
        .map(|(c, r)| (q * c).z - r)
        .fold(Real::INFINITY, Real::min);
    let step = 0.1 * 2.0 * world.min_radius();
    let mut z = bed_top - lowest + step;
    if overlaps(z) {
        return Err("no room for the hook above the bed".into());
    }
    while z - step > -lowest && !overlaps(z - step) {
        z -= step;
    }
    let anchor_z = world.walls.walls[platen].origin.z;
    if anchor_z <= z {
        return Err(format!(
            "the crosshead ({:.1} mm) is below the hook ({:.1} mm)",
            anchor_z * 1e3,
            z * 1e3
        ));
    }
    let first = world.add_body(template, material, BodyState::at(vector(0.0, 0.0, z)));
    // A flexible hook is tied at its bead nearest its centre of mass.
    let (body, mass) = match world.flex.shape_of(template) {
        Some(k) => {
            let shape = &world.flex.shapes[k];
            let nearest = (0..shape.len())
                .min_by(|&a, &b| shape.local[a].norm().total_cmp(&shape.local[b].norm()))
                .unwrap_or(0);
            let mass = shape.bead_mass * shape.len() as Real;
            (BodyId(first.0 + nearest as u32), mass)
        }
        None => (first, world.bodies.mass[first.0 as usize]),
    };
    let mut wire = Tether::new(
        "hook",
        body,
        Vector::zeros(),
        vector(0.0, 0.0, anchor_z),
        stiffness,
        anchor_z - z,
    );
    // Critically damped for the hook alone, so the hook on its wire does not ring (an
    // undamped wire goes slack twice a period when the pull starts).
    wire.damping = 2.0 * (stiffness * mass).sqrt();
    world.tethers.push(wire);
    world.contacts.invalidate();
    world.touch();
    Ok(Hook { body, z, bed_top })
}

/// The centre of mass of every particle [m] (a flexible particle's beads as one).
fn particle_centres(world: &World) -> Vec<Vector> {
    world
        .particles()
        .iter()
        .map(|p| world.particle_motion(p).0)
        .collect()
}

/// Particles whose centre of mass is above `z` [m].
pub fn count_above(world: &World, z: Real) -> usize {
    particle_centres(world).iter().filter(|p| p.z > z).count()
}

/// How many particles have their centre farther than `r` [m] from the vertical axis
/// through the origin (the mould's): a column that bulges or leans once the mould is gone.
pub fn count_beyond(world: &World, r: Real) -> usize {
    particle_centres(world)
        .iter()
        .filter(|p| p.x * p.x + p.y * p.y > r * r)
        .count()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dem::Pipeline;
    use crate::lab::rig::{self, RigParams};

    /// Two spheres stacked on the axis, in contact, with a tangential spring along x: turned
    /// 90 degrees about y onto the supports, the spring turns with them (x to -z, normal to
    /// the new contact normal, x), and the bottom sphere's spring on the floor ends.
    #[test]
    fn the_tangential_springs_turn_with_the_column() {
        let params = RigParams::small();
        let mut rig = rig::build(&params).unwrap();
        let sphere = rig.shapes.iter().find(|(k, _)| k == "SPHERE").unwrap().1;
        let world = &mut rig.world;
        for m in rig.mould {
            world.walls.walls[m.0 as usize].active = false;
        }
        let r = 0.5 * params.d;
        for z in [r, 3.0 * r - 1e-3 * r] {
            world.add_body(sphere, rig.grain, BodyState::at(vector(0.0, 0.0, z)));
        }
        Pipeline::new(1).run(world, 1).unwrap();
        let c = &mut world.contacts;
        let k = (0..c.history.len())
            .find(|&k| (c.pair_i[k], c.pair_j[k]) == (0, 1))
            .expect("the pair is listed");
        let h = vector(1e-6, 0.0, 0.0);
        c.history[k] = h;
        let nw = c.wall_history_walls;
        c.wall_history[rig.floor.0 as usize] = vector(0.0, 2e-6, 0.0);
        turn_onto_supports(world, 1.0).unwrap();
        let turned = world.contacts.history[k];
        assert!(
            (turned - vector(0.0, 0.0, -1e-6)).norm() < 1e-15,
            "{turned:?}"
        );
        assert!(world.contacts.wall_history[..nw]
            .iter()
            .all(|w| *w == Vector::zeros()));
    }
}
