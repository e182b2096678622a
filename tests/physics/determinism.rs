//! Same scene, same seed: bitwise the same state, whatever the number of threads.
//!
//! The engine sums forces in a fixed order (pairs in list order, chunks of fixed size in
//! order) and builds its neighbour list in sphere order, so floating-point round-off is the
//! same in every run: a pour of 100 Z clumps and 100 spheres into a cylinder, stepped a few
//! thousand times through its first impacts on the floor and on each other, must end in
//! bitwise identical states (equal `state_hash`, equal positions) with one thread, with two,
//! again with two, and with two when the world is small enough to be stepped on the calling
//! thread (`Pipeline::serial_below`; the other runs split the passes all the same). A
//! different seed places the particles differently and must give a different state: the
//! hash is not blind.
//!
//! A bed laid layer by layer (spheres ordered in space, as a settled bed is), moving at
//! random so that few pairs touch at a time (many shares go to the far lists), exercises
//! the two ways the contact pass finishes bodies: on one thread it sweeps all chunks in
//! order and finishes (sums, kicks and drifts) each body as soon as its sums are complete,
//! recycling the windows of finished chunks; on several, each thread takes its own range
//! of chunks in order, and one done with its range takes over the upper half of the
//! largest range left; whichever thread completes the last chunk a group of bodies needs
//! finishes that group. Each step but the last of a `run` also does the next step's drift.
//! The same sums in the same order must come out whichever way: the bed stepped by one
//! `run` on 1, 2, 3 and 9 threads (more threads than chunks, and than cores: a thread is
//! put off at any point), and one step per call (no drift ahead), and with its far shares
//! kept in wider blocks than one per chunk (as in a world of many chunks), must end
//! bitwise the same; so must the bed with viscous damping and frequent energy checks, by
//! one `run` and one step per call (within a run a plain sphere's drift writes only its
//! records, and the world's copies catch up before anything reads them). A run bounds the
//! spheres' displacements since the list build by the steps of its drifts, where one step
//! per call measures them: both must build the list as often.
//!
//! The contact pass tests only the near lists (the listed pairs that were within a small
//! margin when it last tested the whole list) while no sphere can have moved half that
//! margin: the pour and the bed must step to the same bits with near lists and with the
//! whole list tested every step (`Pipeline::near_margin` = 0), with near lists held over
//! most steps. A sphere moved by hand between two runs (its position written, without
//! `World::touch`) onto a neighbour that its near list left out must still be pushed back.

use granlab::dem::pipeline::{FAR_BLOCKS, NEAR_MARGIN};
use granlab::dem::{
    pour, BodyTemplate, CylinderRegion, EngineStats, Pipeline, PourParams, Shape, Wall, WallShape,
    World, WorldParams,
};
use granlab::dem::{BodyState, MaterialId, SphereSpec};
use granlab::math::{vector, Real, Vector};

use super::support::material;

const D: Real = 1.3e-3;
const STEPS: u64 = 3000;

/// A floor at z = 0 of material `floor` and, around the z axis, a cylinder of `radius` [m]
/// of material `side`, holding the particles inside.
fn add_container(world: &mut World, floor: MaterialId, side: MaterialId, radius: Real) {
    world.add_wall(Wall::new(
        "floor",
        WallShape::Plane {
            normal: vector(0.0, 0.0, 1.0),
        },
        floor,
        Vector::zeros(),
    ));
    world.add_wall(Wall::new(
        "cylinder",
        WallShape::Cylinder {
            axis: vector(0.0, 0.0, 1.0),
            radius,
            inside: true,
            half_length: None,
        },
        side,
        Vector::zeros(),
    ));
}

/// The bodies of `a` and `b` are bitwise in the same state (the hash aside): positions,
/// velocities, orientations, angular momenta and velocities, their spheres' centres, and
/// the forces and torques of the last step (which a step within a run that goes on with
/// the next drift does not store for a plain sphere: the run's last step does).
fn assert_same_bodies(a: &World, b: &World) {
    assert!(
        a.spheres.position == b.spheres.position,
        "sphere centres differ"
    );
    let (a, b) = (&a.bodies, &b.bodies);
    assert!(a.position == b.position, "positions differ");
    assert!(a.velocity == b.velocity, "velocities differ");
    assert!(a.orientation == b.orientation, "orientations differ");
    assert!(
        a.angular_momentum == b.angular_momentum,
        "angular momenta differ"
    );
    assert!(
        a.angular_velocity == b.angular_velocity,
        "angular velocities differ"
    );
    assert!(a.force == b.force, "forces differ");
    assert!(a.torque == b.torque, "torques differ");
}

/// The scene poured from `seed`, stepped `STEPS` times on `threads` threads, with the
/// parallel passes split even though the world is small (`split`), or not.
fn run(seed: u64, threads: usize, split: bool) -> World {
    run_with(seed, threads, split, NEAR_MARGIN, None).0
}

/// [`run`] with the given near-list margin (a fraction of the skin), and (`one_by_one`)
/// that many steps one per call instead; also returns the pipeline's counters (how many
/// contact passes took the near lists anew, how many list builds).
fn run_with(
    seed: u64,
    threads: usize,
    split: bool,
    near_margin: Real,
    one_by_one: Option<u64>,
) -> (World, EngineStats) {
    let mut world = World::new(WorldParams::default());
    let grain = world
        .add_material(material("resin", 1.0e7, 0.5, 0.5))
        .expect("valid material");
    let slick = world
        .add_material(material("mould", 1.0e7, 0.0, 0.5))
        .expect("valid material");
    add_container(&mut world, grain, slick, 0.02);
    let z = world.add_template(BodyTemplate::new(&Shape::z(D), 1170.0));
    let s = world.add_template(BodyTemplate::new(&Shape::sphere(1.5 * D), 1170.0));
    let region = CylinderRegion {
        base: Vector::zeros(),
        radius: 0.0199,
        height: 0.04,
    };
    let mut p = PourParams::new(100, seed);
    p.max_tilt = Some(20f64.to_radians());
    p.velocity = vector(0.0, 0.0, -0.8);
    pour(&mut world, z, grain, &region, &p).expect("room for the clumps");
    let mut p = PourParams::new(100, seed + 1000);
    p.velocity = vector(0.2, -0.1, -0.8);
    pour(&mut world, s, grain, &region, &p).expect("room for the spheres");
    let mut pipeline = Pipeline::new(threads);
    pipeline.serial_below = if split { 0 } else { usize::MAX };
    pipeline.near_margin = near_margin;
    assert_eq!(pipeline.threads(), threads);
    match one_by_one {
        Some(steps) => {
            for _ in 0..steps {
                pipeline.step(&mut world).expect("no blow-up");
            }
        }
        None => pipeline.run(&mut world, STEPS).expect("no blow-up"),
    }
    (world, pipeline.stats)
}

#[test]
fn near_lists_change_no_bit() {
    // The pour falls at 0.8 m/s: its near lists last a step or two.
    let (near, renewals) = run_with(5, 2, true, NEAR_MARGIN, None);
    let (whole, every) = run_with(5, 2, true, 0.0, None);
    let (renewals, every) = (renewals.near_renewals, every.near_renewals);
    assert_eq!(every, STEPS + 1, "no margin: the whole list at every pass");
    assert!(renewals < STEPS, "the pour's near lists never held");
    assert_eq!(
        near.state_hash(),
        whole.state_hash(),
        "the pour, near lists vs whole list"
    );
    assert_same_bodies(&near, &whole);
    // The bed's gas moves at up to 0.2 m/s a component: its near lists last several steps.
    let steps = 1500;
    let (bed, bed_stats) = layered_bed_in(
        WorldParams::default(),
        2,
        steps,
        false,
        FAR_BLOCKS,
        NEAR_MARGIN,
    );
    let (whole_bed, _) = layered_bed_in(WorldParams::default(), 2, steps, false, FAR_BLOCKS, 0.0);
    let bed_renewals = bed_stats.near_renewals;
    println!(
        "near lists taken anew {renewals} times in {STEPS} steps of the pour, \
         {bed_renewals} in {steps} of the bed"
    );
    assert!(
        bed_renewals < steps / 3,
        "the bed's near lists held over too few steps ({bed_renewals} renewals)"
    );
    assert_eq!(
        bed.state_hash(),
        whole_bed.state_hash(),
        "the bed, near lists vs whole list"
    );
    assert_same_bodies(&bed, &whole_bed);
}

#[test]
fn same_seed_gives_bitwise_identical_states_on_any_number_of_threads() {
    let one = run(5, 1, true);
    let (two, two_stats) = run_with(5, 2, true, NEAR_MARGIN, None);
    let again = run(5, 2, true);
    let serial = run(5, 2, false);
    let other = run(6, 2, true);
    // Within a run the drifts leave the world's sphere centres (and a plain sphere's
    // motion) to be written before anything reads them: one step per call must end the
    // same, clumps' sphere centres included.
    let (stepped, stepped_stats) = run_with(5, 2, true, NEAR_MARGIN, Some(STEPS));
    println!(
        "determinism: {} bodies, {} spheres, {} touching pairs and {} wall contacts after {STEPS} \
         steps; hashes {:016x} {:016x} {:016x}, other seed {:016x}",
        one.bodies.len(),
        one.spheres.len(),
        one.contacts.touching,
        one.contacts.wall_touching,
        one.state_hash(),
        two.state_hash(),
        again.state_hash(),
        other.state_hash()
    );
    assert!(
        one.contacts.touching > 100 && one.contacts.wall_touching > 50,
        "too few contacts ({} pairs, {} walls) to exercise the force sums",
        one.contacts.touching,
        one.contacts.wall_touching
    );
    assert_eq!(one.state_hash(), two.state_hash(), "1 thread vs 2 threads");
    assert_eq!(two.state_hash(), again.state_hash(), "2 threads, twice");
    assert_eq!(
        two.state_hash(),
        serial.state_hash(),
        "2 threads, split vs on the calling thread"
    );
    assert_eq!(
        two.state_hash(),
        stepped.state_hash(),
        "one run vs one step per call"
    );
    // Within a run the drifts bound the spheres' displacements instead of measuring them;
    // the list must still be rebuilt at the same steps (as often, here) as when each step
    // measures them.
    assert!(
        two_stats.rebuilds > 3,
        "too few list builds ({})",
        two_stats.rebuilds
    );
    assert_eq!(
        two_stats.rebuilds, stepped_stats.rebuilds,
        "list builds, one run vs one step per call"
    );
    for (a, b) in [
        (&one, &two),
        (&two, &again),
        (&two, &serial),
        (&two, &stepped),
    ] {
        assert_same_bodies(a, b);
    }
    assert_ne!(
        one.state_hash(),
        other.state_hash(),
        "a different seed gave the same hash"
    );
    assert!(
        one.bodies.position != other.bodies.position,
        "a different seed gave the same positions"
    );
}

/// Two spheres at rest without gravity, a twentieth of a diameter apart (listed, but
/// beyond the near lists' margin), stepped on near lists; then one is moved by hand onto
/// the other (its position written, without `World::touch`) and the world stepped again,
/// with the given near-list margin.
fn moved_by_hand(near_margin: Real) -> World {
    let mut world = World::new(WorldParams {
        gravity: Vector::zeros(),
        ..WorldParams::default()
    });
    let grain = world
        .add_material(material("resin", 1.0e7, 0.5, 0.5))
        .expect("valid material");
    let t = world.add_template(BodyTemplate::new(&Shape::sphere(D), 1170.0));
    world.add_body(t, grain, BodyState::at(Vector::zeros()));
    world.add_body(t, grain, BodyState::at(vector(1.05 * D, 0.0, 0.0)));
    let mut pipeline = Pipeline::new(1);
    pipeline.near_margin = near_margin;
    pipeline.run(&mut world, 20).expect("no blow-up");
    assert_eq!(world.contacts.touching, 0);
    world.bodies.position[1].x -= 0.06 * D;
    pipeline.run(&mut world, 20).expect("no blow-up");
    world
}

#[test]
fn near_lists_see_a_body_moved_by_hand() {
    let near = moved_by_hand(NEAR_MARGIN);
    let whole = moved_by_hand(0.0);
    assert!(
        near.bodies.velocity[1].x > 0.0,
        "the sphere moved onto the other was not pushed back: {:?}",
        near.bodies.velocity[1]
    );
    assert_same_bodies(&near, &whole);
}

/// 8,000 spheres laid in layers in a narrow cylinder, 2 % of a diameter apart with a
/// random jitter, moving at random (up to 0.2 m/s a component) and falling, so that they
/// collide with each other and the walls; stepped `steps` times on `threads` threads, by
/// one `run` or (`one_by_one`) one step per call, the far shares in at most `far_blocks`
/// blocks.
fn layered_bed(threads: usize, steps: u64, one_by_one: bool, far_blocks: usize) -> World {
    layered_bed_in(
        WorldParams::default(),
        threads,
        steps,
        one_by_one,
        far_blocks,
        NEAR_MARGIN,
    )
    .0
}

/// [`layered_bed`] in a world of the given parameters, with the given near-list margin (a
/// fraction of the skin); also returns the pipeline's counters.
fn layered_bed_in(
    params: WorldParams,
    threads: usize,
    steps: u64,
    one_by_one: bool,
    far_blocks: usize,
    near_margin: Real,
) -> (World, EngineStats) {
    let mut world = World::new(params);
    let grain = world
        .add_material(material("resin", 1.0e7, 0.5, 0.5))
        .expect("valid material");
    let radius = 0.012;
    add_container(&mut world, grain, grain, radius);
    let t = world.add_template(BodyTemplate::new(&Shape::sphere(D), 1170.0));
    let a = 1.02 * D;
    let rmax = radius - 0.6 * D;
    let m = (rmax / a).floor() as i64;
    let mut state: u64 = 12345;
    let mut jitter = || {
        // A 64-bit LCG: enough to break the lattice's symmetry.
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((state >> 11) as Real / (1u64 << 53) as Real - 0.5) * 0.01 * D
    };
    let mut placed = 0;
    'fill: for k in 0.. {
        for ix in -m..=m {
            for iy in -m..=m {
                let (x, y) = (ix as Real * a, iy as Real * a);
                if x * x + y * y > rmax * rmax {
                    continue;
                }
                if placed == 8000 {
                    break 'fill;
                }
                let z = 0.51 * D + k as Real * a;
                let mut s = BodyState::at(vector(x + jitter(), y + jitter(), z));
                // A granular gas over the lattice: few pairs touch at any one time.
                let spread = 40.0 / D;
                s.velocity = vector(jitter(), jitter(), jitter() - 0.01 * D) * spread;
                world.add_body(t, grain, s);
                placed += 1;
            }
        }
    }
    let mut pipeline = Pipeline::new(threads);
    pipeline.serial_below = 0;
    pipeline.far_blocks = far_blocks;
    pipeline.near_margin = near_margin;
    if one_by_one {
        for _ in 0..steps {
            pipeline.step(&mut world).expect("no blow-up");
        }
    } else {
        pipeline.run(&mut world, steps).expect("no blow-up");
    }
    (world, pipeline.stats)
}

#[test]
fn a_bed_ordered_in_space_steps_to_the_same_bits_on_any_number_of_threads() {
    let steps = 1500;
    let one = layered_bed(1, steps, false, FAR_BLOCKS);
    let two = layered_bed(2, steps, false, FAR_BLOCKS);
    let three = layered_bed(3, steps, false, FAR_BLOCKS);
    let nine = layered_bed(9, steps, false, FAR_BLOCKS);
    let stepped = layered_bed(2, steps, true, FAR_BLOCKS);
    // The 8 chunks' far shares in 3 blocks of 3 chunks (as in a world of more than
    // FAR_BLOCKS chunks), on 1 thread and on 2.
    let wide_one = layered_bed(1, steps, false, 3);
    let wide_two = layered_bed(2, steps, false, 3);
    println!(
        "layered bed: {} spheres, {} touching pairs, {} wall contacts after {steps} steps; \
         hashes {:016x} {:016x} {:016x} {:016x}",
        one.spheres.len(),
        one.contacts.touching,
        one.contacts.wall_touching,
        one.state_hash(),
        two.state_hash(),
        three.state_hash(),
        stepped.state_hash()
    );
    assert!(
        one.contacts.touching > 2000,
        "too few contacts ({}) to exercise the sums",
        one.contacts.touching
    );
    assert_eq!(one.state_hash(), two.state_hash(), "1 thread vs 2 threads");
    assert_eq!(
        one.state_hash(),
        three.state_hash(),
        "1 thread vs 3 threads"
    );
    assert_eq!(one.state_hash(), nine.state_hash(), "1 thread vs 9 threads");
    assert_eq!(
        two.state_hash(),
        stepped.state_hash(),
        "one run vs one step per call"
    );
    assert_eq!(
        one.state_hash(),
        wide_one.state_hash(),
        "wide far blocks, 1 thread"
    );
    assert_eq!(
        one.state_hash(),
        wide_two.state_hash(),
        "wide far blocks, 2 threads"
    );
    for w in [&two, &three, &nine, &stepped, &wide_one, &wide_two] {
        assert_same_bodies(&one, w);
    }
}

#[test]
fn a_damped_bed_steps_to_the_same_bits_by_one_run_and_one_step_per_call() {
    // Within a run, the drift done with each contact pass moves a plain sphere in its
    // records alone and the world's copies catch up before anything reads them (a step
    // that checks the energy, a list build, the end of the run): with viscous damping
    // (which reads the velocity) and an energy check every 50 steps, the run must end as
    // one step per call does, on one thread and on two.
    let params = WorldParams {
        viscous_damping: 20.0,
        energy_check_interval: 50,
        ..WorldParams::default()
    };
    let steps = 600;
    let run = |threads, one_by_one| {
        layered_bed_in(
            params.clone(),
            threads,
            steps,
            one_by_one,
            FAR_BLOCKS,
            NEAR_MARGIN,
        )
    };
    let (stepped, stepped_stats) = run(2, true);
    for threads in [1, 2] {
        let (whole, whole_stats) = run(threads, false);
        assert_eq!(
            whole.state_hash(),
            stepped.state_hash(),
            "one run on {threads} threads vs one step per call"
        );
        assert_same_bodies(&whole, &stepped);
        assert_eq!(
            whole_stats.rebuilds, stepped_stats.rebuilds,
            "list builds, one run on {threads} threads vs one step per call"
        );
    }
    let undamped = layered_bed(2, steps, true, FAR_BLOCKS);
    assert_ne!(
        undamped.state_hash(),
        stepped.state_hash(),
        "the damping changed nothing"
    );
}

/// The layered bed with, on top of it, a rigid cube of 11 x 11 x 11 overlapping spheres
/// (more than a chunk of the contact pass: one chunk lies wholly inside it) falling onto it: a body that spans chunks, and
/// chunks in which no body ends.
fn bed_with_a_big_block(threads: usize, steps: u64) -> World {
    let mut world = layered_bed(threads, 0, false, FAR_BLOCKS);
    let grain = world.materials.find("resin").expect("the bed's material");
    let mut block = Vec::new();
    for i in 0..11 {
        for j in 0..11 {
            for k in 0..11 {
                // 0.8 D apart: the cube fits the cylinder in any orientation.
                let c = vector(i as Real - 5.0, j as Real - 5.0, k as Real - 5.0) * (0.8 * D);
                block.push(SphereSpec::new(c, 0.5 * D));
            }
        }
    }
    let t = world.add_template(BodyTemplate::new(
        &Shape::custom("block", block).expect("a valid block"),
        1170.0,
    ));
    let top = world
        .spheres
        .position
        .iter()
        .map(|p| p.z)
        .fold(0.0, Real::max);
    // Clear of the bed whatever the orientation its principal axes give it.
    let mut s = BodyState::at(vector(0.0, 0.0, top + 7.5 * D));
    s.velocity = vector(0.0, 0.0, -1.0);
    world.add_body(t, grain, s);
    let mut pipeline = Pipeline::new(threads);
    pipeline.serial_below = 0;
    pipeline.run(&mut world, steps).expect("no blow-up");
    world
}

#[test]
fn a_body_spanning_chunks_steps_to_the_same_bits_on_any_number_of_threads() {
    let steps = 2000;
    let one = bed_with_a_big_block(1, steps);
    let two = bed_with_a_big_block(2, steps);
    println!(
        "bed with a block: {} spheres, {} touching pairs; hashes {:016x} {:016x}",
        one.spheres.len(),
        one.contacts.touching,
        one.state_hash(),
        two.state_hash()
    );
    let block = one.bodies.len() - 1;
    assert!(
        one.bodies.velocity[block].z > -0.9,
        "the block never landed on the bed (v_z = {})",
        one.bodies.velocity[block].z
    );
    assert_eq!(one.state_hash(), two.state_hash(), "1 thread vs 2 threads");
    assert_same_bodies(&one, &two);
}
