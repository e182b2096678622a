//! What the technician does by hand, between instrument commands: the steps of a lab
//! session that no instrument performs.
//!
//! - [`turn_onto_supports`]: the column, held at its pre-strain between its end caps, is
//!   turned 90 degrees about y so that it lies along x on the 3-point bending supports.
//!   The caps become the walls `cap-x` and `cap+x` (fixed plates at the column's ends,
//!   pinned as the platens are: the SPEC's tacks, so the pre-strain is held and the end
//!   faces cannot slide while the column bends), the supports become active, and the
//!   column is laid on them: lowered, and tilted a little about y, until it is a small gap
//!   above each.
//!   The tangential springs between its spheres turn with it, and so do those on the
//!   floor and the platen, onto the caps that take their place; those on other walls end.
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
    /// Height of the column's centre after turning [m].
    pub axis: Real,
    /// Its tilt about y, so that it rests on both supports [rad] (positive: the +x end
    /// lower).
    pub tilt: Real,
}

/// Turns the column standing between `floor` and `platen` onto the bending supports: every
/// body but those that fell off (lying on the floor, centred beyond `reach` [m] of the
/// axis), which stay where they lie. See the module docs.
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
    if length <= span {
        return Err(format!(
            "the column is {:.1} mm long, no longer than the {:.1} mm span between the supports",
            length * 1e3,
            span * 1e3
        ));
    }
    // The turn: (x, y, z) about the column's centre -> (z, y, -x), so the floor end goes to
    // -x and the platen end to +x; then tilted about y by a small angle so that it rests
    // on both supports (`lay`).
    let centre = vector(0.0, 0.0, 0.5 * (bottom + top));
    let quarter = Rotation::from_axis_angle(&Vector::y_axis(), 0.5 * std::f64::consts::PI);
    // Held by particle (a flexible particle's beads go with its centre). A particle fell off if it lies on the floor beyond `reach`: its centre is lower than
    // its own reach (its template's bounding radius). One beyond `reach` but higher hangs
    // on the column and turns with it (left where it was, it would float where the lying
    // column comes to be).
    let centres = particle_centres(world);
    let fallen: Vec<bool> = world
        .particles()
        .iter()
        .zip(&centres)
        .map(|(part, p)| {
            let t = &world.templates[part.template.0 as usize];
            let size = t
                .spheres
                .iter()
                .map(|sp| sp.centre.norm() + sp.radius)
                .fold(0.0, Real::max);
            p.x.hypot(p.y) > reach && p.z <= bottom + size
        })
        .collect();
    let held: Vec<bool> = world
        .particle_of_bodies()
        .iter()
        .map(|&k| !fallen[k as usize])
        .collect();
    let s = &world.spheres;
    let d_min = 2.0 * world.min_radius();
    let turned: Vec<usize> = (0..s.len()).filter(|&k| held[s.body[k] as usize]).collect();
    if turned.is_empty() {
        return Err("there is no column to turn (no particle on the axis)".into());
    }
    let support_radius = match world.walls.walls[supports[0]].shape {
        crate::dem::WallShape::Cylinder { radius, .. } => radius,
        _ => 0.0,
    };
    let spheres: Vec<(Vector, Real)> = turned
        .iter()
        .map(|&k| (quarter * (s.position[k] - centre), s.radius[k]))
        .collect();
    let gap = 0.05 * d_min;
    let laid = lay(&spheres, [s_lo, s_hi], support_radius, bottom, gap)?;
    let turn = laid.tilt * quarter;
    let axis = laid.axis;
    let highest = spheres
        .iter()
        .map(|&(q, r)| (laid.tilt * q).z + r)
        .fold(Real::NEG_INFINITY, Real::max);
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
    // The particles that fell off stay on the floor: none may lie where the column comes
    // to rest.
    {
        let s = &world.spheres;
        for k in (0..s.len()).filter(|&k| !held[s.body[k] as usize]) {
            let hit = turned.iter().find(|&&j| {
                let p = new_centre + turn * (s.position[j] - centre);
                (p - s.position[k]).norm() < s.radius[j] + s.radius[k]
            });
            if let Some(&j) = hit {
                return Err(format!(
                    "turned, the column (body {}) would lie on body {}, which fell off and lies at ({:.1}, {:.1}, {:.1}) mm",
                    s.body[j],
                    s.body[k],
                    s.position[k].x * 1e3,
                    s.position[k].y * 1e3,
                    s.position[k].z * 1e3
                ));
            }
        }
    }
    turn_held(world, &held, turn, centre, new_centre);
    // The caps hold the ends where the floor and the platen held them, tilted with the
    // column: cap-x (normal +x) at the floor's end, cap+x (normal -x) at the platen's.
    for (k, sign) in [(caps[0], -1.0), (caps[1], 1.0)] {
        let w = &mut world.walls.walls[k];
        w.origin = new_centre + laid.tilt * vector(sign * 0.5 * length, 0.0, 0.0);
        if let crate::dem::WallShape::Plane { normal }
        | crate::dem::WallShape::Disk { normal, .. } = &mut w.shape
        {
            *normal = laid.tilt * vector(-sign, 0.0, 0.0);
        }
        w.velocity = Vector::zeros();
        w.active = true;
    }
    for k in supports {
        world.walls.walls[k].active = true;
    }
    // The caps are the floor and the platen turned with the column: the springs of the
    // spheres pinned on those (turned with them by `turn_held`) go onto the caps (cap-x
    // from the floor, cap+x from the platen), so the column's ends stay held as they were;
    // the turned spheres leave the other walls they touched, whose springs end.
    let nw = world.contacts.wall_history_walls;
    if nw > 0 {
        let bodies = &world.spheres.body;
        let h = &mut world.contacts.wall_history;
        for (slots, _) in h
            .chunks_mut(nw)
            .zip(bodies)
            .filter(|(_, &b)| held[b as usize])
        {
            let ends = [floor, platen].map(|w| slots.get(w).copied());
            slots.fill(Vector::zeros());
            for (cap, end) in caps.iter().zip(ends) {
                if let (Some(slot), Some(v)) = (slots.get_mut(*cap), end) {
                    *slot = v;
                }
            }
        }
    }
    world.contacts.invalidate();
    world.touch();
    Ok(Turned {
        length,
        top: axis + highest,
        axis,
        tilt: laid.angle,
    })
}

/// Moves the bodies flagged in `held` rigidly by `turn` about `centre`, to `new_centre`,
/// at rest. The tangential springs are world-frame displacements: those between two held
/// spheres, and those of held spheres on walls, turn with them (left as they were, each
/// would push off its contact's slip, and the hooks' friction would start from a wrong
/// state). The caller ends those on walls that did not turn with the bodies.
fn turn_held(world: &mut World, held: &[bool], turn: Rotation, centre: Vector, new_centre: Vector) {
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
        for (slots, _) in c
            .wall_history
            .chunks_mut(nw)
            .zip(&sphere_held)
            .filter(|(_, held)| **held)
        {
            for h in slots {
                *h = turn * *h;
            }
        }
    }
    world.contacts.invalidate();
    world.touch();
}

/// Where a turned column rests on the supports: its axis's height and tilt.
#[derive(Clone, Copy, Debug)]
struct Laid {
    /// Height of the column's centre [m].
    axis: Real,
    /// The tilt about y [rad] (positive lowers the +x end)...
    angle: Real,
    /// ... as a rotation.
    tilt: Rotation,
}

/// Lays a turned column (its spheres' centres about its centre, lying along x, and radii)
/// onto the two supports (cylinders along y of `radius`, axes at `at`), as the technician
/// does: lowered until it touches one support with a `gap` [m] to spare, and tilted about y
/// until it touches the other one as closely. A column's underside is uneven (it bulges
/// where the mould came off), so its lowest sphere is seldom over a support: lowered until
/// that sphere were a gap above the supports' tops, it would drop the rest of the way.
/// Fails if no sphere lies over a support, or if the column would hang onto the `floor`.
fn lay(
    spheres: &[(Vector, Real)],
    at: [Vector; 2],
    radius: Real,
    floor: Real,
    gap: Real,
) -> Result<Laid, String> {
    // The height of the column's centre at which it touches support `s` (tilted by `tilt`).
    let rest_on = |tilt: &Rotation, s: Vector| {
        spheres
            .iter()
            .filter_map(|&(q, r)| {
                let q = tilt * q;
                let reach = radius + r;
                let dx = q.x - s.x;
                (dx.abs() < reach).then(|| s.z + (reach * reach - dx * dx).sqrt() - q.z)
            })
            .fold(None, |a: Option<Real>, h| Some(a.map_or(h, |a| a.max(h))))
    };
    let span = at[1].x - at[0].x;
    let mut angle: Real = 0.0;
    let mut heights = [0.0; 2];
    // Each pass tilts by the difference left over the span; the spheres over a support
    // hardly change with a tilt of a few degrees, so a few passes settle it.
    for pass in 0..8 {
        let tilt = Rotation::from_axis_angle(&Vector::y_axis(), angle);
        for (h, s) in heights.iter_mut().zip(at) {
            *h = rest_on(&tilt, s).ok_or_else(|| {
                format!(
                    "the turned column does not reach the support at x = {:.1} mm",
                    s.x * 1e3
                )
            })?;
        }
        let rise = heights[1] - heights[0];
        if rise.abs() < 1e-3 * gap || pass == 7 {
            break;
        }
        // A tilt by `a` (about y) lowers a point at x by about x a.
        angle -= (rise / span).atan();
    }
    let tilt = Rotation::from_axis_angle(&Vector::y_axis(), angle);
    let axis = heights[0].max(heights[1]) + gap;
    let lowest = spheres
        .iter()
        .map(|&(q, r)| (tilt * q).z - r)
        .fold(Real::INFINITY, Real::min);
    if axis + lowest < floor {
        return Err(format!(
            "laid on the supports, the column would hang {:.1} mm into the floor",
            (floor - axis - lowest) * 1e3
        ));
    }
    Ok(Laid { axis, angle, tilt })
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

    /// The small rig with its mould removed, and its sphere template.
    fn unmoulded_small_rig() -> (RigParams, rig::Rig, crate::dem::TemplateId) {
        let params = RigParams::small();
        let mut rig = rig::build(&params).unwrap();
        let sphere = rig.shapes.iter().find(|(k, _)| k == "SPHERE").unwrap().1;
        for m in rig.mould {
            rig.world.walls.walls[m.0 as usize].active = false;
        }
        (params, rig, sphere)
    }

    /// Two spheres stacked on the axis, in contact, with a tangential spring along x: turned
    /// 90 degrees about y onto the supports, the spring turns with them (x to -z, normal to
    /// the new contact normal, x), and the bottom sphere's spring on the floor turns onto
    /// the cap that takes the floor's place (`cap-x`), tilted with the column; its other
    /// wall springs are none.
    #[test]
    fn the_tangential_springs_turn_with_the_column() {
        let (params, mut rig, sphere) = unmoulded_small_rig();
        let world = &mut rig.world;
        let r = 0.5 * params.d;
        for z in [r, 3.0 * r - 1e-3 * r] {
            world.add_body(sphere, rig.grain, BodyState::at(vector(0.0, 0.0, z)));
        }
        // Two more, far apart, so that the turned "column" reaches both supports.
        let middle = 0.5 * world.walls.walls[rig.platen.0 as usize].origin.z;
        for dz in [-0.6, 0.6] {
            let z = middle + dz * params.span;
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
        let floor_spring = vector(2e-6, 0.0, 0.0);
        c.wall_history[rig.floor.0 as usize] = floor_spring;
        let laid = turn_onto_supports(world, 1.0).unwrap();
        let turned = world.contacts.history[k];
        assert!(
            (turned - vector(0.0, 0.0, -1e-6)).norm() < 1e-15,
            "{turned:?}"
        );
        let cap = rig.caps[0].0 as usize;
        let walls = &world.contacts.wall_history[..nw];
        let tilt = Rotation::from_axis_angle(&Vector::y_axis(), laid.tilt);
        let expected = tilt * vector(0.0, 0.0, -2e-6);
        assert!(
            (walls[cap] - expected).norm() < 1e-15,
            "{:?} against {expected:?}",
            walls[cap]
        );
        assert!(walls
            .iter()
            .enumerate()
            .all(|(w, h)| w == cap || *h == Vector::zeros()));
    }

    /// A particle that fell off (on the floor, beyond the reach) stays where it lies; one
    /// beyond the reach that hangs on the column, above the floor, turns with it. One lying
    /// on the floor where the end cap `cap+x` comes to stand, across its plane, is not cut
    /// by it: the caps are plates about the column's axis, not planes (a plane there ended
    /// a run on the overlap guard, the cap 4 radii into a particle that had fallen off).
    #[test]
    fn fallen_particles_stay_and_hanging_ones_turn() {
        let (params, mut rig, sphere) = unmoulded_small_rig();
        let world = &mut rig.world;
        let r = 0.5 * params.d;
        let middle = 0.5 * world.walls.walls[rig.platen.0 as usize].origin.z;
        for dz in [-0.6, 0.0, 0.6] {
            let z = middle + dz * params.span;
            world.add_body(sphere, rig.grain, BodyState::at(vector(0.0, 0.0, z)));
        }
        let reach = 0.02;
        let fallen = vector(0.025, 0.0, r);
        let hanging = vector(0.0, 0.025, middle);
        for p in [fallen, hanging] {
            world.add_body(sphere, rig.grain, BodyState::at(p));
        }
        let length = world.walls.walls[rig.platen.0 as usize].origin.z;
        let across = vector(0.5 * length, 0.0, r);
        world.add_body(sphere, rig.grain, BodyState::at(across));
        turn_onto_supports(world, reach).unwrap();
        assert_eq!(world.bodies.position[3], fallen);
        let cap = &world.walls.walls[rig.caps[1].0 as usize];
        assert!(cap.active);
        assert!(
            (cap.origin.x - 0.5 * length).abs() < 0.1 * length,
            "cap+x at {:?}",
            cap.origin
        );
        assert_eq!(world.bodies.position[5], across);
        assert!(
            cap.touch(&across, r).is_none(),
            "the cap cuts the fallen sphere"
        );
        // The hanging one turned with the column: it was level with the middle sphere, 25 mm
        // aside in y, and is so still.
        let middle_sphere = world.bodies.position[1];
        let turned = world.bodies.position[4];
        assert!(
            (turned - middle_sphere - vector(0.0, 0.025, 0.0)).norm() < 1e-9,
            "{turned:?} against {middle_sphere:?}"
        );
    }

    /// A bed of rigid Z poured onto a floor and left to settle, turned by hand by half a
    /// turn about the vertical (under which the floor and gravity are the same), goes on
    /// as the bed left alone does, turned: every body within a thousandth of a sphere
    /// radius after 2000 steps. The hand's turn changes nothing of the physics: the
    /// contacts, their tangential springs (between the spheres and on the floor) and the
    /// forces all turn with the bodies.
    #[test]
    fn a_bed_turned_by_hand_about_the_vertical_goes_on_as_it_was() {
        use crate::dem::{
            pour, BodyTemplate, CylinderRegion, Material, PourParams, Shape, Wall, WallShape,
            WorldParams,
        };
        let d = 1.3e-3;
        let mut world = World::new(WorldParams::default());
        let grain = world
            .add_material(Material {
                name: "grain".into(),
                young: 1e7,
                poisson: 0.3,
                density: 1170.0,
                friction: 0.5,
                restitution: 0.5,
            })
            .unwrap();
        world.add_wall(Wall::new(
            "floor",
            WallShape::Plane {
                normal: vector(0.0, 0.0, 1.0),
            },
            grain,
            Vector::zeros(),
        ));
        let z = world.add_template(BodyTemplate::new(&Shape::z(d), 1170.0));
        let region = CylinderRegion {
            base: Vector::zeros(),
            radius: 0.015,
            height: 0.06,
        };
        pour(&mut world, z, grain, &region, &PourParams::new(60, 3)).unwrap();
        let mut pipeline = Pipeline::new(1);
        pipeline.run(&mut world, 20_000).unwrap();
        assert!(world.contacts.touching > 60, "a bed, not a gas");
        let mut turned = world.clone();
        let half = Rotation::from_axis_angle(&Vector::z_axis(), std::f64::consts::PI);
        let held = vec![true; world.bodies.len()];
        // At rest, as the hand leaves it: the bed left alone is stopped too.
        for i in 0..world.bodies.len() {
            let (p, q) = (world.bodies.position[i], world.bodies.orientation[i]);
            let state = BodyState {
                orientation: q,
                ..BodyState::at(p)
            };
            world.set_body_state(BodyId(i as u32), state);
        }
        turn_held(&mut turned, &held, half, Vector::zeros(), Vector::zeros());
        let mut other = Pipeline::new(1);
        pipeline.run(&mut world, 2000).unwrap();
        other.run(&mut turned, 2000).unwrap();
        let r = 0.5 * d;
        let worst = (0..world.bodies.len())
            .map(|i| (half * world.bodies.position[i] - turned.bodies.position[i]).norm())
            .fold(0.0, Real::max);
        assert!(
            worst < 1e-3 * r,
            "a body {worst} m from where the bed left alone put it"
        );
        assert_eq!(world.contacts.touching, turned.contacts.touching);
    }

    /// A column of spheres whose `profile(x)` gives its radius at x (lying along x, centred
    /// on the origin): rings of spheres of radius `r` on its surface, and one on the axis
    /// at each ring.
    fn lying_column(length: Real, r: Real, profile: impl Fn(Real) -> Real) -> Vec<(Vector, Real)> {
        let mut out = Vec::new();
        let rings = (length / (2.0 * r)) as usize;
        for i in 0..=rings {
            let x = -0.5 * length + i as Real * length / rings as Real;
            let rho = profile(x) - r;
            out.push((vector(x, 0.0, 0.0), r));
            for k in 0..24 {
                let a = k as Real * std::f64::consts::TAU / 24.0;
                out.push((vector(x, rho * a.sin(), rho * a.cos()), r));
            }
        }
        out
    }

    /// The nearest any sphere comes to support `s` (radius `radius`), less the contact
    /// distance: the gap it is laid at.
    fn clearance(spheres: &[(Vector, Real)], laid: &Laid, s: Vector, radius: Real) -> Real {
        spheres
            .iter()
            .map(|&(q, r)| {
                let p = vector(0.0, 0.0, laid.axis) + laid.tilt * q;
                (p - s).xz_norm() - radius - r
            })
            .fold(Real::INFINITY, Real::min)
    }

    trait XzNorm {
        fn xz_norm(&self) -> Real;
    }
    impl XzNorm for Vector {
        fn xz_norm(&self) -> Real {
            self.x.hypot(self.z)
        }
    }

    /// A column that bulges in the middle (as one does where the mould came off) is laid
    /// onto both supports, a gap above each, not by its lowest sphere: lowered until the
    /// bulge were a gap above the supports' tops, it would hang 3 mm above them and drop.
    #[test]
    fn a_bulging_column_is_laid_on_both_supports() {
        let (radius, span, gap, r) = (8e-3, 0.08, 5e-5, 5e-4);
        let at = [
            vector(-0.5 * span, 0.0, radius),
            vector(0.5 * span, 0.0, radius),
        ];
        let bulge = |x: Real| 0.025 + 0.003 * (1.0 - (2.0 * x / 0.1).powi(2));
        let spheres = lying_column(0.1, r, bulge);
        let laid = lay(&spheres, at, radius, 0.0, gap).unwrap();
        assert!(
            laid.angle.abs() < 1e-9,
            "symmetric, not tilted: {}",
            laid.angle
        );
        for s in at {
            let c = clearance(&spheres, &laid, s, radius);
            // The gap is a lift: along the contact's normal, a little less.
            assert!(c > 0.95 * gap && c <= gap, "clearance {c} for a gap {gap}");
        }
        // Its underside over a support is the bulge's radius there, lower in the middle.
        let under = bulge(0.5 * span);
        let lowest = 2.0 * radius + bulge(0.0) - under;
        assert!(
            laid.axis > lowest + 1e-3,
            "axis {} vs {}",
            laid.axis,
            lowest
        );
    }

    /// A column thicker at one end is tilted until it rests on both supports, a gap above
    /// each; a column too short for the span, or one that would hang onto the floor, is
    /// refused with the reason.
    #[test]
    fn a_tapered_column_is_tilted_onto_both_supports() {
        let (radius, span, gap, r) = (8e-3, 0.08, 5e-5, 5e-4);
        let at = [
            vector(-0.5 * span, 0.0, radius),
            vector(0.5 * span, 0.0, radius),
        ];
        let spheres = lying_column(0.1, r, |x| 0.025 + 0.02 * x);
        let laid = lay(&spheres, at, radius, 0.0, gap).unwrap();
        // The thick +x end is lifted: the column tilts that end up (negative angle), by
        // about the difference of the radii over the span.
        let expected = -(0.02 * span / span).atan();
        assert!(
            (laid.angle - expected).abs() < 0.1 * expected.abs(),
            "tilt {} vs about {}",
            laid.angle,
            expected
        );
        for s in at {
            let c = clearance(&spheres, &laid, s, radius);
            assert!(
                c > 0.95 * gap && c <= gap * 1.001,
                "clearance {c} for a gap {gap}"
            );
        }
        let short = lying_column(0.05, r, |_| 0.025);
        let e = lay(&short, at, radius, 0.0, gap).unwrap_err();
        assert!(e.contains("does not reach the support"), "{e}");
        let fat = lying_column(0.1, r, |x| 0.025 + 0.04 * (1.0 - (2.0 * x / 0.1).powi(2)));
        let e = lay(&fat, at, radius, 0.0, gap).unwrap_err();
        assert!(e.contains("into the floor"), "{e}");
    }
}
