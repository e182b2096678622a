//! The rig: the physical layout the twins act on, built as a DEM world.
//!
//! Coordinates: z up, the floor (the bottom platen, on the shaker table) at z = 0, the
//! column's axis on the z axis. Walls, by name:
//!
//! | wall | shape | material | moved by |
//! |---|---|---|---|
//! | `floor` | plane, normal +z, pinned (contacts never slide) | grain | the shaker table (x) |
//! | `mould+x`, `mould-x` | the two clamshell halves: half-cylinders of the mould radius about z | frictionless | the clamshell (apart in x, then removed) |
//! | `platen` | plane, normal -z, pinned, above the mould | grain | the Instron crosshead (z); the shaker table (x), as the column's top cap |
//! | `indenter` | outside cylinder along y, radius 8 mm, inactive until the bending fixture is mounted | grain | the Instron crosshead (z) |
//! | `support-x`, `support+x` | the 3-point bending supports: outside cylinders along y, radius 8 mm, at x = -span/2 and +span/2, axes 30 mm above the floor (on the fixture's anvil, so that a column that bulged where the mould came off hangs clear of the floor between them); inactive until a column is laid on them | grain | fixed |
//! | `cap-x`, `cap+x` | the end caps that hold a column turned for bending at its pre-strain: disks of 1.5 times the mould's radius (plates: they cannot cut a particle that fell off and lies on the floor beyond the column's end) with normals +x and -x, pinned (the SPEC's tacks: the column's end faces cannot slide on them), inactive until a column is laid on the supports | grain | fixed |
//!
//! The pinned platens are the "compression platens with pinned ends": particles touching them
//! cannot slide on them. Nothing is poured: the clamshell twin pours from its hopper.
//!
//! Defaults are the reference scale of SPEC §2 with the soft material of the peer benchmark
//! (E = 10 MPa, dt = 5 us; see `scenes/mould-pour.toml` for why it is soft): a mould of 50 mm
//! diameter and 100 mm height (aspect ratio 2:1). A full column of Z particles at that size
//! holds about 2,000 particles (44,000 spheres); smaller rigs ([`RigParams::small`]) keep
//! interactive runs and tests fast.

use crate::dem::{
    BodyTemplate, Material, MaterialId, Shape, TemplateId, Wall, WallId, WallMotion, WallShape,
    World, WorldParams,
};
use crate::math::{vector, Real};

/// The control tick the DEM step must divide [s] (the bench's default control tick).
const TICK: Real = 1e-3;

/// The rig's dimensions and materials.
#[derive(Clone, Debug, PartialEq)]
pub struct RigParams {
    /// Particle material (default: E = 10 MPa, Poisson 0.3, 1170 kg/m^3, friction 0.5,
    /// restitution 0.5).
    pub grain: Material,
    /// Sphere diameter of the particle shapes [m] (default: 1.3e-3).
    pub d: Real,
    /// Mould radius [m] (default: 0.025).
    pub mould_radius: Real,
    /// Mould height [m] (default: 0.1).
    pub mould_height: Real,
    /// Height of the platen above the floor at power-on [m] (default: mould height + 60 mm,
    /// leaving room for the hopper above the mould).
    pub platen_start: Real,
    /// Indenter radius [m] (default: 8e-3).
    pub indenter_radius: Real,
    /// Radius of the bending supports [m] (default: 8e-3).
    pub support_radius: Real,
    /// Height of the bending supports' axes above the floor [m] (default: 30e-3, on the
    /// fixture's anvil: their tops 38 mm up, so that a column lying on them clears the floor
    /// by 38 mm less how far it bulges below them; resting on the floor, tops 16 mm up, the
    /// column poured at random (`tilt=90`), which bulges where the mould came off, would hang
    /// 7.7 mm into it).
    pub support_height: Real,
    /// Span between the bending supports' axes [m] (default: 80 mm, for a column 100 mm
    /// long lying on them).
    pub span: Real,
    /// DEM time step [s] (default: 5e-6).
    pub dt: Real,
}

impl Default for RigParams {
    fn default() -> Self {
        RigParams {
            grain: Material {
                name: "grain".into(),
                young: 1e7,
                poisson: 0.3,
                density: 1170.0,
                friction: 0.5,
                restitution: 0.5,
            },
            d: 1.3e-3,
            mould_radius: 0.025,
            mould_height: 0.1,
            platen_start: 0.16,
            indenter_radius: 8e-3,
            support_radius: 8e-3,
            support_height: 30e-3,
            span: 0.08,
            dt: 5e-6,
        }
    }
}

impl RigParams {
    /// A small rig for interactive runs and tests: a mould of 30 mm diameter and 60 mm
    /// height (aspect 2:1; a Z of d = 1.3 mm is 20.6 mm across, so no narrower), platen at
    /// 90 mm.
    ///
    /// A column of Z particles built on it does not stand once the mould is removed
    /// (the shipped procedures, 190 Z in 4 layers, seed 1, eps0 = 0.03). Poured nearly
    /// flat (`tilt` 20 deg, E = 10 MPa) it fills the mould to 68 mm, at a packing fraction
    /// of only ~0.10 (the SPEC's 5 cm columns hold ~0.3), carries 0.03 N at eps0, and 108
    /// particles fall off. Poured at random (`tilt` 90) it carries 0.40 N at 2.8 % with
    /// E = 10 MPa but overlaps past the 0.2 r guard before 3 %; with E = 30 MPa (`young`
    /// 30; 1.7 times the steps) it fills to 65 mm, as loose, and carries 0.08 N at eps0, or
    /// 0.41 N after a 0.05 N seating load (`touch_load`). Either way it presses on the mould twice as hard as on the platen
    /// and spreads as the halves open, however slowly (at 10 mm/s the load is gone 0.4 mm
    /// into the opening, the top has sunk 5 mm by 5 mm); eight thinner layers pack looser
    /// still (0.014 N). The mould is 1.5 particle lengths across, against 2.4 in the lab's
    /// 5 cm columns: too narrow for the particles to entangle. The full rig
    /// ([`RigParams::default`]) keeps the lab's ratio.
    pub fn small() -> RigParams {
        RigParams {
            mould_radius: 0.015,
            mould_height: 0.06,
            platen_start: 0.09,
            span: 0.048,
            ..RigParams::default()
        }
    }

    /// The same rig with grains of Young's modulus `young` [Pa], and a time step that keeps
    /// the rig's fraction of the Rayleigh time (which goes as 1/sqrt(E)): `dt sqrt(E / young)`,
    /// rounded down to a whole fraction 1 ms / n of the control tick.
    pub fn with_young(&self, young: Real) -> RigParams {
        let dt = self.dt * (self.grain.young / young).sqrt();
        let mut rig = self.clone();
        rig.grain.young = young;
        rig.dt = TICK / (TICK / dt - 1e-9).ceil();
        rig
    }
}

/// The built rig: the world and what is where in it.
#[derive(Clone, Debug)]
pub struct Rig {
    /// The parameters it was built from.
    pub params: RigParams,
    /// The world, walls in place, no particles.
    pub world: World,
    /// The particle material.
    pub grain: MaterialId,
    /// The floor (bottom platen, on the shaker table).
    pub floor: WallId,
    /// The clamshell halves (+x side, -x side).
    pub mould: [WallId; 2],
    /// The top platen (on the crosshead).
    pub platen: WallId,
    /// The bending indenter (on the crosshead, inactive until mounted).
    pub indenter: WallId,
    /// The bending supports (-x, +x), inactive until a column is laid on them.
    pub supports: [WallId; 2],
    /// The end caps of a turned column (-x end, +x end), inactive until it is turned.
    pub caps: [WallId; 2],
    /// Pourable shapes by keyword: Z, U, Z90, ROD, SPHERE.
    pub shapes: Vec<(String, TemplateId)>,
}

/// Builds the rig. See the module docs for the layout.
pub fn build(params: &RigParams) -> Result<Rig, crate::dem::material::MaterialError> {
    let mut world = World::new(WorldParams {
        dt: params.dt,
        skin: 0.2 * params.d,
        ..WorldParams::default()
    });
    let grain = world.add_material(params.grain.clone())?;
    let slick = world.add_material(Material {
        name: "mould".into(),
        friction: 0.0,
        ..params.grain.clone()
    })?;
    let z = vector(0.0, 0.0, 1.0);
    let mut floor = Wall::new(
        "floor",
        WallShape::Plane { normal: z },
        grain,
        vector(0.0, 0.0, 0.0),
    );
    floor.pinned = true;
    let floor = world.add_wall(floor);
    let mut mould = [WallId(0); 2];
    for (k, (name, sx)) in [("mould+x", 1.0), ("mould-x", -1.0)]
        .into_iter()
        .enumerate()
    {
        mould[k] = world.add_wall(Wall::new(
            name,
            WallShape::HalfCylinder {
                axis: z,
                radius: params.mould_radius,
                side: vector(sx, 0.0, 0.0),
            },
            slick,
            vector(0.0, 0.0, 0.0),
        ));
    }
    let mut platen = Wall::new(
        "platen",
        WallShape::Plane { normal: -z },
        grain,
        vector(0.0, 0.0, params.platen_start),
    );
    platen.pinned = true;
    platen.motion = WallMotion::External;
    let platen = world.add_wall(platen);
    let mut indenter = Wall::new(
        "indenter",
        WallShape::Cylinder {
            axis: vector(0.0, 1.0, 0.0),
            radius: params.indenter_radius,
            inside: false,
            half_length: None,
        },
        grain,
        vector(0.0, 0.0, params.platen_start + params.indenter_radius),
    );
    indenter.active = false;
    indenter.motion = WallMotion::External;
    let indenter = world.add_wall(indenter);
    let mut supports = [WallId(0); 2];
    for (k, (name, sx)) in [("support-x", -0.5), ("support+x", 0.5)]
        .into_iter()
        .enumerate()
    {
        let mut support = Wall::new(
            name,
            WallShape::Cylinder {
                axis: vector(0.0, 1.0, 0.0),
                radius: params.support_radius,
                inside: false,
                half_length: None,
            },
            grain,
            vector(sx * params.span, 0.0, params.support_height),
        );
        support.active = false;
        supports[k] = world.add_wall(support);
    }
    // Plates, not planes: a plane through the column's end would cut the particles that
    // fell off and lie on the floor beyond it.
    const CAP_RADIUS: Real = 1.5;
    let mut caps = [WallId(0); 2];
    for (k, (name, sx)) in [("cap-x", 1.0), ("cap+x", -1.0)].into_iter().enumerate() {
        let mut cap = Wall::new(
            name,
            WallShape::Disk {
                normal: vector(sx, 0.0, 0.0),
                radius: CAP_RADIUS * params.mould_radius,
            },
            grain,
            vector(-0.5 * sx * params.mould_height, 0.0, 0.0),
        );
        cap.pinned = true;
        cap.active = false;
        caps[k] = world.add_wall(cap);
    }
    let mut shapes = Vec::new();
    for (keyword, shape) in [
        ("Z", Shape::z(params.d)),
        ("U", Shape::u(params.d)),
        ("Z90", Shape::z90(params.d)),
        ("ROD", Shape::rod(params.d)),
        ("SPHERE", Shape::sphere(params.d)),
    ] {
        let t = world.add_template(BodyTemplate::new(&shape, params.grain.density));
        shapes.push((keyword.to_string(), t));
    }
    Ok(Rig {
        params: params.clone(),
        world,
        grain,
        floor,
        mould,
        platen,
        indenter,
        supports,
        caps,
        shapes,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_rig_has_its_walls_and_shapes() {
        let rig = build(&RigParams::small()).unwrap();
        let w = &rig.world.walls;
        assert_eq!(w.get(rig.platen).name, "platen");
        assert_eq!(w.get(rig.mould[1]).name, "mould-x");
        assert!(!w.get(rig.indenter).active);
        assert!(!w.get(rig.supports[0]).active && !w.get(rig.supports[1]).active);
        assert_eq!(w.get(rig.supports[1]).origin.x, 0.024);
        assert!(!w.get(rig.caps[0]).active && w.get(rig.caps[1]).name == "cap+x");
        assert_eq!(rig.shapes.len(), 5);
        assert_eq!(rig.world.bodies.len(), 0);
        assert_eq!(rig.world.dt(), 5e-6);
    }

    #[test]
    fn a_stiffer_grain_gets_a_shorter_step_at_the_same_rayleigh_fraction() {
        use crate::dem::timestep::rayleigh_time;
        let small = RigParams::small();
        let stiff = small.with_young(4e7);
        assert_eq!((stiff.grain.young, stiff.dt), (4e7, 2.5e-6));
        let fraction = |r: &RigParams| r.dt / rayleigh_time(0.5 * r.d, &r.grain);
        let e30 = small.with_young(3e7);
        // 5 us / sqrt(3) = 2.887 us, rounded down to 1 ms / 347.
        assert_eq!(e30.dt, 1e-3 / 347.0);
        assert!(fraction(&e30) <= fraction(&small) && fraction(&e30) > 0.99 * fraction(&small));
        assert_eq!(small.with_young(small.grain.young), small);
    }
}
