//! The benchmark scenes, built in code so that `granlab bench` needs no files.
//!
//! Both follow the peer measurements in `shared/research/peers-dem-bench.md`: spheres of
//! d = 1.3 mm, density 1170 kg/m^3, E = 10 MPa, Poisson 0.3, restitution 0.5, friction 0.5
//! between particles and with the floor, a frictionless cylinder of radius 25 mm about the z
//! axis, a floor at z = 0, gravity, dt = 5e-6 s (0.13 Rayleigh times), skin 0.2 d.
//!
//! - `spheres-20k`: 20,000 spheres on a jittered simple-cubic lattice (spacing 1.1 d) in the
//!   cylinder, collapsed under gravity until at rest;
//! - `z-1000`: 1,000 Z clumps (22 spheres each) placed by random sequential addition in
//!   0 < z < 260 mm with tilts of at most 20 degrees, poured and settled.
//!
//! The preparation (collapse, pour) is not timed by the bench; only the stepping of the
//! settled bed is.

use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64;

use crate::dem::pour::{
    pour, settle, CylinderRegion, PourError, PourParams, SettleError, SettleParams,
};
use crate::dem::{
    BodyState, BodyTemplate, Material, Pipeline, Shape, TemplateId, Wall, WallShape, World,
    WorldParams,
};
use crate::math::{vector, Real};

/// Sphere diameter of the bench scenes [m].
pub const D: Real = 1.3e-3;
/// Cylinder radius [m].
pub const CYLINDER_RADIUS: Real = 0.025;

/// A benchmark scene by name.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BenchScene {
    /// 20,000 settled spheres.
    Spheres20k,
    /// 1,000 settled Z clumps.
    Z1000,
}

impl BenchScene {
    /// All scenes, in the order `granlab bench --list` shows them.
    pub const ALL: [BenchScene; 2] = [BenchScene::Spheres20k, BenchScene::Z1000];

    /// The scene's name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            BenchScene::Spheres20k => "spheres-20k",
            BenchScene::Z1000 => "z-1000",
        }
    }

    /// Looks a scene up by name.
    pub fn from_name(name: &str) -> Option<BenchScene> {
        BenchScene::ALL.into_iter().find(|s| s.name() == name)
    }
}

/// Why a bench scene could not be prepared.
#[derive(Debug, thiserror::Error)]
pub enum PrepareError {
    /// Placement failed.
    #[error(transparent)]
    Pour(#[from] PourError),
    /// Settling failed.
    #[error(transparent)]
    Settle(#[from] SettleError),
}

/// The empty container world shared by both scenes: material, cylinder, floor.
pub fn container_world() -> World {
    let params = WorldParams {
        dt: 5e-6,
        skin: 0.2 * D,
        ..WorldParams::default()
    };
    let mut world = World::new(params);
    let grain = Material {
        name: "grain".into(),
        young: 1e7,
        poisson: 0.3,
        density: 1170.0,
        friction: 0.5,
        restitution: 0.5,
    };
    let slick = Material {
        name: "cylinder".into(),
        friction: 0.0,
        ..grain.clone()
    };
    let g = world.add_material(grain).expect("valid material");
    let c = world.add_material(slick).expect("valid material");
    world.add_wall(Wall::new(
        "cylinder",
        WallShape::Cylinder {
            axis: vector(0.0, 0.0, 1.0),
            radius: CYLINDER_RADIUS,
            inside: true,
            half_length: None,
        },
        c,
        vector(0.0, 0.0, 0.0),
    ));
    world.add_wall(Wall::new(
        "floor",
        WallShape::Plane {
            normal: vector(0.0, 0.0, 1.0),
        },
        g,
        vector(0.0, 0.0, 0.0),
    ));
    world
}

/// Adds the scene's body template (template 0) to a container world.
pub fn add_templates(world: &mut World, scene: BenchScene) -> TemplateId {
    let shape = match scene {
        BenchScene::Spheres20k => Shape::sphere(D),
        BenchScene::Z1000 => Shape::z(D),
    };
    world.add_template(BodyTemplate::new(&shape, 1170.0))
}

/// Builds the unsettled initial state of a scene.
pub fn initial(scene: BenchScene, seed: u64) -> Result<World, PrepareError> {
    let mut world = container_world();
    let grain = world.materials.find("grain").expect("grain material");
    let t = add_templates(&mut world, scene);
    match scene {
        BenchScene::Spheres20k => {
            let a = 1.1 * D;
            let rmax = CYLINDER_RADIUS - 0.55 * D;
            let mut layer = Vec::new();
            let m = (rmax / a).floor() as i64;
            for ix in -m..=m {
                for iy in -m..=m {
                    let (x, y) = (ix as Real * a, iy as Real * a);
                    if x * x + y * y <= rmax * rmax {
                        layer.push((x, y));
                    }
                }
            }
            let mut rng = Pcg64::seed_from_u64(seed);
            let mut k = 0;
            let mut placed = 0;
            'fill: loop {
                let z = 0.6 * D + k as Real * a;
                for &(x, y) in &layer {
                    if placed == 20_000 {
                        break 'fill;
                    }
                    let jx = (rng.random::<Real>() * 0.04 - 0.02) * D;
                    let jy = (rng.random::<Real>() * 0.04 - 0.02) * D;
                    let (mut px, mut py) = (x + jx, y + jy);
                    let r = (px * px + py * py).sqrt();
                    if r > rmax {
                        px *= rmax / r;
                        py *= rmax / r;
                    }
                    world.add_body(t, grain, BodyState::at(vector(px, py, z)));
                    placed += 1;
                }
                k += 1;
            }
        }
        BenchScene::Z1000 => {
            let region = CylinderRegion {
                base: vector(0.0, 0.0, 0.0),
                radius: CYLINDER_RADIUS - 0.05 * D,
                height: 0.26,
            };
            let mut p = PourParams::new(1000, seed);
            p.max_tilt = Some(20f64.to_radians());
            pour(&mut world, t, grain, &region, &p)?;
        }
    }
    Ok(world)
}

/// Builds and settles a scene: the state the bench times.
///
/// To keep the preparation short it runs at a larger step (0.26 Rayleigh times for spheres,
/// 0.52 for clumps, where the research notes found LAMMPS trajectories unchanged to 2-3
/// digits), then ends with 2,000 steps at the bench step of 5e-6 s.
/// - spheres: undamped collapse until the mean kinetic energy per sphere is below 1e-12 J
///   (the bed is then jammed: damping it artificially leaves it under-compacted);
/// - Z clumps: 0.3 s of free fall and first impacts, then a viscous phase (damping rate
///   50 1/s) until the mean kinetic energy per clump is below 1e-10 J; the clump bed is
///   held by entanglement and friction and stays put when the damping is removed.
pub fn prepare(
    scene: BenchScene,
    seed: u64,
    pipeline: &mut Pipeline,
) -> Result<World, PrepareError> {
    let mut world = initial(scene, seed)?;
    match scene {
        BenchScene::Spheres20k => {
            world.params.dt = 1e-5;
            let p = SettleParams {
                kinetic_energy_per_body: 1e-12,
                min_time: 0.05,
                max_time: 1.0,
                check_every: 500,
            };
            settle(&mut world, pipeline, &p)?;
        }
        BenchScene::Z1000 => {
            world.params.dt = 2e-5;
            // Clumps of these soft grains land at up to 2.3 m/s after the 0.26 m fall: a
            // head-on sphere-sphere impact of two such clumps overlaps by a third of the
            // radius (Hertz), beyond the default guard of 0.2; the bed settles far below it.
            let guard = world.params.max_overlap;
            world.params.max_overlap = 0.5;
            pipeline
                .run(&mut world, 15_000)
                .map_err(SettleError::from)?;
            world.params.viscous_damping = 50.0;
            let p = SettleParams {
                kinetic_energy_per_body: 1e-10,
                min_time: 0.0,
                max_time: 2.0,
                check_every: 500,
            };
            settle(&mut world, pipeline, &p)?;
            world.params.viscous_damping = 0.0;
            world.params.max_overlap = guard;
        }
    }
    world.params.dt = 5e-6;
    pipeline.run(&mut world, 2000).map_err(SettleError::from)?;
    Ok(world)
}
