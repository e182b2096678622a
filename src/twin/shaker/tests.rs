//! The VG-100 twin on tiny worlds, driven the way the lab bench drives it: lines handed to
//! the front panel at control ticks (1 ms), held `*OPC?` resumed, `tick`, then `drive`
//! before every DEM step and a sample whenever one is due at the twin's rate.
//!
//! Checked, in simulation time: the power-on replies (byte-exact); the state transitions
//! STARTING -> RUNNING -> CHANGING -> RUNNING -> STOPPING -> IDLE at the ramp ends; the
//! level schedule (level k starts at exactly t_start + k T, steps by dGamma, 200 cycles of
//! displacement per 10 s level at 20 Hz, ENDED/MAXIMUM after the last); refusals of levels
//! over the stroke, velocity and inertial-force limits and of commands in the wrong state;
//! a schedule aborting at the step whose level needs too much stroke; a limit lowered under
//! a running level; the force limit tripped by the particles' load on the table; the
//! tolerance abort with a faulty accelerometer; the contact end with its debounce (a short
//! loss passes, a long one ends the test with the level held); the telemetry's channels and
//! rate; the table walls driven along the axis only and given back at rest.

use super::motion::{table_motion, Ramp};
use super::*;
use crate::dem::{
    BodyId, BodyState, BodyTemplate, Material, Pipeline, Shape, Wall, WallId, WallMotion,
    WallShape, World, WorldParams,
};
use crate::math::{vector, Real, Vector};
use crate::twin::testing::TwinLab as Lab;
use crate::twin::InstrumentDefinition;
use crate::units::STANDARD_GRAVITY as G;
use std::f64::consts::PI;

const SHIPPED: &str = include_str!("../../../instruments/vg-100.toml");

/// The shipped definition with some text replaced.
fn edited(replacements: &[(&str, &str)]) -> InstrumentDefinition {
    let mut text = SHIPPED.to_string();
    for (from, to) in replacements {
        assert!(text.contains(from), "{from}");
        text = text.replace(from, to);
    }
    InstrumentDefinition::parse("test vg-100.toml", &text, &SPEC).expect("valid edit")
}

fn grain() -> Material {
    Material {
        name: "grain".into(),
        young: 1e7,
        poisson: 0.3,
        density: 1000.0,
        friction: 0.5,
        restitution: 0.5,
    }
}

/// End caps only: a floor at z = 0 and a top cap at 50 mm, no particles.
fn empty_table(dt: Real) -> (World, TableRig) {
    let mut w = World::new(WorldParams {
        dt,
        skin: 1e-3,
        ..WorldParams::default()
    });
    let m = w.add_material(grain()).unwrap();
    let z = vector(0.0, 0.0, 1.0);
    let floor = w.add_wall(Wall::new(
        "floor",
        WallShape::Plane { normal: z },
        m,
        Vector::zeros(),
    ));
    let top = w.add_wall(Wall::new(
        "top",
        WallShape::Plane { normal: -z },
        m,
        vector(0.0, 0.0, 0.05),
    ));
    (w, TableRig::new(floor, top))
}

/// A sphere of 10 mm clamped between pinned end caps (gravity off): the table must carry it.
fn clamped_sphere() -> (World, TableRig) {
    let r = 5e-3;
    let overlap = 1e-5;
    let mut w = World::new(WorldParams {
        dt: 5e-5,
        gravity: Vector::zeros(),
        energy_check_interval: 0,
        ..WorldParams::default()
    });
    let m = w.add_material(grain()).unwrap();
    let z = vector(0.0, 0.0, 1.0);
    let mut floor = Wall::new("floor", WallShape::Plane { normal: z }, m, Vector::zeros());
    floor.pinned = true;
    let mut top = Wall::new(
        "top",
        WallShape::Plane { normal: -z },
        m,
        vector(0.0, 0.0, 2.0 * r - 2.0 * overlap),
    );
    top.pinned = true;
    let (floor, top) = (w.add_wall(floor), w.add_wall(top));
    let t = w.add_template(BodyTemplate::new(&Shape::sphere(2.0 * r), 1000.0));
    w.add_body(t, m, BodyState::at(vector(0.0, 0.0, r - overlap)));
    (w, TableRig::new(floor, top))
}

/// A sphere resting under gravity on a pinned plate, the plate being the contact sensor.
fn sphere_on_sensor() -> (World, TableRig, BodyId) {
    let r = 5e-3;
    let mut w = World::new(WorldParams {
        dt: 5e-5,
        energy_check_interval: 0,
        ..WorldParams::default()
    });
    let m = w.add_material(grain()).unwrap();
    let mut plate = Wall::new(
        "plate",
        WallShape::Plane {
            normal: vector(0.0, 0.0, 1.0),
        },
        m,
        Vector::zeros(),
    );
    plate.pinned = true;
    let plate = w.add_wall(plate);
    let t = w.add_template(BodyTemplate::new(&Shape::sphere(2.0 * r), 1000.0));
    let body = w.add_body(t, m, BodyState::at(vector(0.0, 0.0, r)));
    let mut p = Pipeline::new(1);
    p.run(&mut w, 2000).unwrap(); // 0.1 s: at rest on the plate
    let rig = TableRig {
        table: vec![plate],
        axis: vector(1.0, 0.0, 0.0),
        top_cap: plate,
        payload_mass: 0.0,
    };
    (w, rig, body)
}

fn shaker(world: World, rig: TableRig) -> Lab {
    Lab::new(
        world,
        Shaker::new(Shaker::builtin_definition().unwrap(), rig),
    )
}

#[test]
fn the_shipped_file_loads_and_fits_the_code() {
    let def = Shaker::builtin_definition().expect("the shipped file loads");
    assert_eq!(def.origin, "built-in instruments/vg-100.toml");
    ShakerConfig::check(&def).expect("its settings make a shaker");
    let cfg = ShakerConfig::from_definition(&def);
    assert_eq!(
        (cfg.rated_force, cfg.stroke_max, cfg.frequency),
        (445.0, 6.35e-3, 20.0)
    );
    assert_eq!(def.telemetry.channels.len(), 7);
    assert_eq!(
        (def.telemetry.rate, def.telemetry.min_rate),
        (2000.0, 100.0)
    );
    assert_eq!(def.telemetry.max_rate, 10_000.0);
    let bad = edited(&[("ramp_cycles = 3", "ramp_cycles = 0")]);
    assert_eq!(
        ShakerConfig::check(&bad).unwrap_err().to_string(),
        "test vg-100.toml: settings.ramp_cycles = 0 (SI): must be a finite number above 0"
    );
    assert_eq!(ShakerConfig::from_definition(&bad).ramp_cycles, 3.0);
    let odd = edited(&[(
        "{ name = \"displacement\", unit = \"mm\"",
        "{ name = \"displacement\", unit = \"N\"",
    )]);
    assert_eq!(
        ShakerConfig::check(&odd).unwrap_err().to_string(),
        "test vg-100.toml: telemetry channel `displacement`: `N` is not a unit of it; allowed: \
         m, cm, mm, um, nm"
    );
    let (world, rig) = empty_table(1e-3);
    rig.check(&world).expect("the rig fits");
    let mut up = rig.clone();
    up.axis = vector(0.0, 0.0, 1.0);
    assert!(up
        .check(&world)
        .unwrap_err()
        .to_string()
        .contains("perpendicular to gravity"));
    let mut gone = rig;
    gone.top_cap = WallId(9);
    assert_eq!(
        gone.check(&world).unwrap_err().to_string(),
        "shaker table rig: top_cap: wall 9 is not in the world (it has 2 walls)"
    );
}

#[test]
fn power_on_replies_state_transitions_and_telemetry() {
    let (world, rig) = empty_table(2.5e-4);
    let mut lab = shaker(world, rig);
    for (q, a) in [
        ("*IDN?", "granlab,VG-100-TWIN,VG100-0001,0.1.0"),
        ("SHAK:STAT?", "IDLE"),
        ("SOUR:FREQ?", "20"),
        ("SOUR:LEV?", "0.1"),
        ("CONT:RAMP?", "3"),
        ("SCHED:STEP?;INT?;MAX?;STAT?", "0.1;10;10;0"),
        ("SCHED:LEV?", "0,0.1"),
        ("SCHED:END:CONT?;DEB?", "0;0.5"),
        ("LIM:STRO?;VEL?;FORC?;TOL?", "6.35;1.5;445;6"),
        ("ABOR:REAS?", "NONE"),
        ("MEAS:LEV?;CONT?;FAIL?;DRIV?", "0;0;9.91E37;0"),
        ("DATA:RATE?", "2000"),
    ] {
        assert_eq!(lab.ask(q), a, "{q}");
    }
    lab.run_until(0.1);
    let t0 = lab.now();
    // A dwell without an end of its own: *OPC? returns once the level is reached.
    let (reply, at) = lab.wait("SOUR:LEV 0.5 G;:INIT;*OPC?", 1.0);
    assert_eq!(reply.as_deref(), Some("1"));
    let ramp = 3.0 / 20.0;
    assert!(at >= t0 + ramp - 1e-9 && at < t0 + ramp + 1.001e-3, "{at}");
    // The measured level is that of the last whole cycle: the ramp's last, then the hold's.
    assert_eq!(lab.ask("SHAK:STAT?"), "RUNNING");
    assert_ne!(lab.ask("MEAS:LEV?"), "0.5");
    lab.run_until(at + 0.051);
    assert_eq!(lab.ask("MEAS:LEV?"), "0.5");
    lab.run_until(t0 + 0.5);
    let t1 = lab.now();
    assert_eq!(
        lab.say("SOUR:LEV 0.3;:SHAK:STAT?").as_deref(),
        Some("CHANGING")
    );
    lab.run_until(t1 + ramp - 2e-3);
    assert_eq!(lab.ask("SHAK:STAT?"), "CHANGING");
    lab.run_until(t1 + ramp + 2e-3);
    assert_eq!(lab.ask("SHAK:STAT?"), "RUNNING");
    lab.run_until(t1 + ramp + 0.11);
    assert_eq!(lab.ask("MEAS:LEV?"), "0.3");
    // Refusals while running.
    lab.say("INIT");
    assert_eq!(
        lab.error(),
        r#"-221,"Settings conflict;INITiate: a test is running (state RUNNING); ABORt first""#
    );
    lab.say("SOUR:FREQ 30");
    assert_eq!(
        lab.error(),
        "-221,\"Settings conflict;SOURce:FREQuency: the frequency can be changed only with the \
         table at rest (state RUNNING); the controller runs a sine dwell, not a sweep\""
    );
    lab.say("SCHED:STAT ON");
    assert!(lab
        .error()
        .starts_with("-221,\"Settings conflict;SCHEDule:STATe ON"));
    // ABORt: STOPPING for three cycles, then IDLE, the table back at rest.
    let t2 = lab.now();
    let (reply, at) = lab.wait("ABOR;*OPC?", 1.0);
    assert_eq!(reply.as_deref(), Some("1"));
    assert!(at >= t2 + ramp - 1e-9 && at < t2 + ramp + 1.001e-3, "{at}");
    assert_eq!(lab.ask("SHAK:STAT?;:ABOR:REAS?;:MEAS:LEV?"), "IDLE;USER;0");
    assert_eq!(lab.event_at("table at rest (IDLE)"), t2 + ramp);
    let floor = &lab.world.walls.walls[0];
    assert_eq!(
        (floor.origin, floor.velocity),
        (Vector::zeros(), Vector::zeros())
    );
    assert_eq!(floor.motion, WallMotion::Fixed);
    let top = &lab.world.walls.walls[1];
    assert_eq!(top.origin, vector(0.0, 0.0, 0.05));
    // Telemetry: seven channels at 2 kHz, the table's displacement on both caps.
    let in_second: Vec<_> = lab
        .samples
        .iter()
        .filter(|(t, _)| *t > t0 + 0.2 && *t <= t0 + 0.7)
        .collect();
    assert_eq!(in_second.len(), 1000);
    assert!(in_second.iter().all(|(_, v)| v.len() == 7));
    let peak = in_second
        .iter()
        .map(|(_, v)| v[1].abs())
        .fold(0.0, Real::max);
    assert!((peak - 0.5).abs() < 1e-6, "{peak}");
    let (t, v) = in_second[123];
    assert_eq!(v[0], *t);
    assert_eq!(v[1], v[2]);
    let m = table_motion(&Ramp::new(0.0, 0.5 * G, t0, ramp), 20.0, t0, *t);
    assert!((v[3] - m.x * 1e3).abs() < 1e-12 && (v[1] - m.a / G).abs() < 1e-12);
    assert!((v[4] - 0.5 * m.a / 445.0).abs() < 1e-12);
    assert_eq!((v[5], v[6]), (0.5, 0.0));
    // The same run with the displacement streamed in um and the level in m/s^2.
    let def = edited(&[
        (
            "{ name = \"displacement\", unit = \"mm\"",
            "{ name = \"displacement\", unit = \"um\"",
        ),
        (
            "{ name = \"level\", unit = \"g\"",
            "{ name = \"level\", unit = \"m/s^2\"",
        ),
    ]);
    let (world, rig) = empty_table(2.5e-4);
    let mut um = Lab::new(world, Shaker::new(def, rig));
    um.run_until(t0);
    um.say("SOUR:LEV 0.5 G;:INIT");
    um.run_until(*t + 2e-3);
    let w = &um.samples.iter().find(|(u, _)| u == t).unwrap().1;
    assert!((w[3] - 1e3 * v[3]).abs() < 1e-9 && (w[5] - 0.5 * G).abs() < 1e-12);
    // A rate change re-anchors the grid: 1 kHz from here.
    lab.say("DATA:RATE 1 KHZ");
    let from = lab.samples.len();
    let t3 = lab.now();
    lab.run_until(t3 + 0.1);
    let grid: Vec<Real> = lab.samples[from..].iter().map(|(t, _)| *t).collect();
    // Grid points t3, t3 + 1 ms, ..., t3 + 100 ms; the first is taken after the first step.
    assert_eq!(grid.len(), 101);
    assert!((grid[0] - t3 - 2.5e-4).abs() < 1e-9);
    assert!(grid[1..]
        .windows(2)
        .all(|w| (w[1] - w[0] - 1e-3).abs() < 1e-9));
    // *RST while running stops the table and restores the settings.
    lab.say("SOUR:LEV 0.2;:INIT");
    lab.run_until(lab.now() + 0.2);
    lab.say("*RST");
    assert_eq!(
        lab.ask("SHAK:STAT?;:DATA:RATE?;:SOUR:LEV?"),
        "STOPPING;2000;0.1"
    );
}

#[test]
fn levels_start_on_schedule_and_step_exactly() {
    let (world, rig) = empty_table(1e-3);
    let mut lab = shaker(world, rig);
    lab.run_until(0.25);
    let t0 = lab.now();
    lab.say("SOUR:LEV 0.1;:SCHED:STEP 0.1;INT 10 S;MAX 0.3;STAT ON");
    assert_eq!(lab.say("INIT;*OPC?"), None);
    assert!(lab.held);
    let (reply, at) = lab.finish(40.0);
    assert_eq!(reply.as_deref(), Some("1"));
    // Three levels of 10 s, then the maximum's end and a three-cycle ramp down.
    let end = t0 + 30.0;
    assert_eq!(lab.event_at("ENDED MAXIMUM"), end);
    assert!(
        at >= end + 0.15 - 1e-9 && at < end + 0.15 + 1.001e-3,
        "{at}"
    );
    assert_eq!(
        lab.ask("SHAK:STAT?;:ABOR:REAS?;:SCHED:LEV?"),
        "ENDED;MAXIMUM;2,0.3"
    );
    for k in 1..=2u32 {
        let tk = t0 + k as Real * 10.0;
        assert_eq!(lab.event_at(&format!("level {k}:")), tk, "level {k}");
    }
    // The level channel holds Gamma_k from t_k on; steps of exactly 0.1 g.
    let level_in = |a: Real, b: Real| -> Vec<Real> {
        let mut v: Vec<Real> = lab
            .samples
            .iter()
            .filter(|(t, _)| *t > a + 1e-9 && *t < b - 1e-9)
            .map(|(_, s)| s[5])
            .collect();
        v.dedup();
        v
    };
    let levels: Vec<Vec<Real>> = (0..3)
        .map(|k| level_in(t0 + 10.0 * k as Real, t0 + 10.0 * (k + 1) as Real))
        .collect();
    for (k, l) in levels.iter().enumerate() {
        assert_eq!(l.len(), 1, "level {k}: {l:?}");
        assert!((l[0] - 0.1 * (k + 1) as Real).abs() < 1e-12, "{l:?}");
    }
    assert!(((levels[2][0] - levels[1][0]) - (levels[1][0] - levels[0][0])).abs() < 1e-12);
    // 200 cycles per level: upward zero crossings of the displacement between the steps.
    for k in 0..3 {
        let (a, b) = (t0 + 10.0 * k as Real, t0 + 10.0 * (k + 1) as Real);
        let xs: Vec<(Real, Real)> = lab
            .samples
            .iter()
            .filter(|(t, _)| *t > a - 0.02 && *t < b + 0.02)
            .map(|(t, s)| (*t, s[3]))
            .collect();
        let crossings = xs
            .windows(2)
            .filter(|w| w[0].1 < 0.0 && w[1].1 >= 0.0 && w[1].0 > a + 0.01 && w[1].0 <= b + 0.01)
            .count();
        assert_eq!(crossings, 200, "level {k}");
    }
    // The accelerometer in the last hold: 0.3 g peak, sampled 50 times a cycle (the largest
    // sample is 3.6 degrees from the peak).
    let peak = lab
        .samples
        .iter()
        .filter(|(t, _)| *t > t0 + 25.0 && *t < t0 + 26.0)
        .map(|(_, s)| s[2].abs())
        .fold(0.0, Real::max);
    assert!((peak - 0.3 * (PI / 50.0).cos()).abs() < 1e-9, "{peak}");
}

#[test]
fn levels_over_a_limit_are_refused_with_the_numbers() {
    let (world, rig) = empty_table(1e-3);
    let mut lab = shaker(world, rig);
    lab.say("SOUR:LEV 11");
    assert_eq!(
        lab.error(),
        "-222,\"Data out of range;SOURce:LEVel 11 g: 11 g at 20 Hz needs 6.831 mm peak stroke; \
         LIMit:STROke is 6.35 mm (at most 10.22 g at 20 Hz)\""
    );
    lab.say("LIM:VEL 0.05;:SOUR:LEV 1");
    assert_eq!(
        lab.error(),
        "-222,\"Data out of range;SOURce:LEVel 1 g: 1 g at 20 Hz needs 0.07804 m/s peak \
         velocity; LIMit:VELocity is 0.05 m/s (at most 0.6407 g at 20 Hz)\""
    );
    lab.say("*RST;:LIM:FORC 4;:SOUR:LEV 1");
    assert_eq!(
        lab.error(),
        "-222,\"Data out of range;SOURce:LEVel 1 g: 1 g at 20 Hz needs 4.903 N to move the \
         armature and payload (0.5 kg); LIMit:FORCe is 4 N\""
    );
    lab.say("*RST;:SOUR:LEV 2;:SOUR:FREQ 5");
    assert_eq!(
        lab.error(),
        "-222,\"Data out of range;SOURce:FREQuency 5 Hz: SOURce:LEVel 2 g at 5 Hz needs 19.87 \
         mm peak stroke; LIMit:STROke is 6.35 mm (at most 0.639 g at 5 Hz)\""
    );
    lab.say("LIM:STRO 7");
    assert_eq!(
        lab.error(),
        r#"-222,"Data out of range;LIMit:STROke 7: <stroke> must be 0.001 to 6.35 mm""#
    );
    // A limit lowered after the level was set: INITiate refuses.
    lab.say("LIM:STRO 1");
    lab.say("INIT");
    assert!(lab
        .error()
        .starts_with("-222,\"Data out of range;INITiate: 2 g at 20 Hz needs"));
    lab.say("LIM:STRO 6.35;:SCHED:STAT ON;MAX 1");
    lab.say("INIT");
    assert_eq!(
        lab.error(),
        "-221,\"Settings conflict;INITiate: the start level SOURce:LEVel 2 g is above \
         SCHEDule:MAXimum 1 g\""
    );
    lab.say("SCHED:MAX 5;INT 0.1");
    lab.say("INIT");
    assert_eq!(
        lab.error(),
        "-221,\"Settings conflict;INITiate: SCHEDule:INTerval 0.1 s must be longer than the \
         ramp (CONTrol:RAMP 3 cycles = 0.15 s at 20 Hz)\""
    );
    assert_eq!(lab.error(), r#"0,"No error""#);
    assert_eq!(lab.ask("SHAK:STAT?;:SOUR:LEV?"), "IDLE;2");
}

#[test]
fn a_schedule_aborts_at_the_step_that_needs_too_much_stroke() {
    let (world, rig) = empty_table(1e-3);
    let mut lab = shaker(world, rig);
    lab.run_until(0.1);
    let t0 = lab.now();
    // 1.0, 1.3, 1.6 g need 0.62, 0.81, 0.99 mm; 1.9 g needs 1.18 mm > 1 mm.
    lab.say("LIM:STRO 1 MM;:SOUR:LEV 1;:SCHED:STEP 0.3;INT 1;MAX 5;STAT ON;:INIT");
    lab.run_until(t0 + 1.5);
    lab.say("SCHED:STEP 0.2");
    assert!(lab.error().starts_with(
        "-221,\"Settings conflict;SCHEDule:STEP: the schedule's settings are fixed while it runs"
    ));
    lab.say("SOUR:LEV 1.2");
    assert!(lab
        .error()
        .starts_with("-221,\"Settings conflict;SOURce:LEVel: the schedule"));
    let (reply, at) = lab.wait("*OPC?", 5.0);
    assert_eq!(reply.as_deref(), Some("1"));
    let trip = lab.event_at("ABORTED STROKE");
    assert_eq!(trip, t0 + 3.0);
    // One shutdown cycle (50 ms) to rest.
    assert!(
        at >= trip + 0.05 - 1e-9 && at < trip + 0.05 + 1.001e-3,
        "{at}"
    );
    assert_eq!(
        lab.ask("SHAK:STAT?;:ABOR:REAS?;:SCHED:LEV?"),
        "ABORTED;STROKE;2,1.6"
    );
    assert_eq!(
        lab.error(),
        format!(
            "-200,\"Execution error;STROKE: level 3 of the schedule: 1.9 g at 20 Hz needs 1.18 \
             mm peak stroke; LIMit:STROke is 1 mm (at most 1.61 g at 20 Hz); aborted at {} s\"",
            crate::twin::device::fmt_number(trip)
        )
    );
    // Nothing demanded after the trip but the ramp down; displacement within the limit.
    assert!(lab.samples.iter().all(|(_, s)| s[3].abs() <= 1.0 + 1e-12));
    assert!(lab
        .samples
        .iter()
        .filter(|(t, _)| *t > trip)
        .all(|(_, s)| s[5] == 0.0));
    // A limit lowered under a running level trips at the same control tick.
    lab.say("SCHED:STAT OFF;:INIT");
    lab.run_until(lab.now() + 0.3);
    let t = lab.now();
    lab.say("LIM:STRO 0.5");
    lab.run_until(t + 0.01);
    assert_eq!(lab.event_at("ABORTED STROKE: the running level"), t);
    assert_eq!(lab.ask("ABOR:REAS?"), "STROKE");
}

#[test]
fn the_particles_load_trips_the_force_limit() {
    let (world, rig) = clamped_sphere();
    let def = edited(&[("armature_mass = \"0.5 kg\"", "armature_mass = \"1 g\"")]);
    let mut lab = Lab::new(world, Shaker::new(def, rig));
    let sphere = lab.world.bodies.mass[0];
    // The armature alone needs 0.0098 N at 1 g: accepted; with the sphere 0.0149 N.
    lab.say("SOUR:LEV 1;:LIM:FORC 0.012;:INIT");
    assert_eq!(lab.error(), r#"0,"No error""#);
    lab.run_until(0.2);
    let trip = lab.event_at("ABORTED FORCE");
    assert_eq!(lab.ask("SHAK:STAT?;:ABOR:REAS?"), "ABORTED;FORCE");
    assert!(lab
        .error()
        .starts_with("-200,\"Execution error;FORCE: the drive needs 0.012"));
    // It tripped during the start ramp, where the armature's part alone was below the limit.
    let m = table_motion(&Ramp::new(0.0, G, 0.0, 0.15), 20.0, 0.0, trip);
    assert!(trip < 0.15 && 1e-3 * m.a.abs() < 0.012, "{trip}");
    assert!((1e-3 + sphere) * m.a.abs() > 0.0119, "{}", m.a);
    // Up to the trip the drive stayed under the limit.
    let mut before = lab.samples.iter().filter(|(t, _)| *t < trip - 1e-9);
    assert!(before.clone().count() > 100);
    assert!(before.clone().all(|(_, s)| s[4].abs() * 445.0 <= 0.012));
    let last = before.next_back().unwrap().1[4].abs() * 445.0;
    assert!(last > 0.0115, "{last}");
}

#[test]
fn a_faulty_accelerometer_trips_the_tolerance() {
    let run = |gain: Real| {
        let (world, rig) = empty_table(5e-4);
        let mut s = Shaker::new(Shaker::builtin_definition().unwrap(), rig);
        s.set_sensor_gain(gain);
        let mut lab = Lab::new(world, s);
        lab.say("SOUR:LEV 0.5;:INIT");
        lab.run_until(0.5);
        lab
    };
    // -4.4 dB passes a 6 dB tolerance.
    let mut lab = run(0.6);
    assert_eq!(lab.ask("SHAK:STAT?;:MEAS:LEV?"), "RUNNING;0.3");
    // -8 dB: the first whole cycle of the hold, [0.15 s, 0.2 s), trips it at its end.
    let mut lab = run(0.4);
    assert_eq!(lab.ask("SHAK:STAT?;:ABOR:REAS?"), "ABORTED;TOLERANCE");
    let trip = lab.event_at("ABORTED TOLERANCE");
    assert!((trip - 0.2).abs() < 1e-9, "{trip}");
    assert_eq!(
        lab.error(),
        "-200,\"Execution error;TOLERANCE: measured 0.2 g against a demand of 0.5 g over the \
         cycle from 0.15 s (-7.959 dB); LIMit:TOLerance is 6 dB; aborted at 0.2 s\""
    );
}

#[test]
fn the_contact_end_waits_out_its_debounce() {
    let (world, rig, body) = sphere_on_sensor();
    let mut lab = shaker(world, rig);
    lab.tick();
    let t0 = lab.now();
    assert_eq!(lab.ask("MEAS:CONT?"), "1");
    lab.say("SOUR:LEV 0.5;:SCHED:END:CONT ON;DEB 0.25;:INIT");
    lab.run_until(t0 + 0.4);
    let launch = |lab: &mut Lab, vz: Real| {
        let w = &mut lab.world;
        let i = body.0 as usize;
        let mut state = BodyState::at(w.bodies.position[i] + vector(0.0, 0.0, 1e-4));
        state.velocity = w.bodies.velocity[i] + vector(0.0, 0.0, vz);
        w.set_body_state(body, state);
    };
    // A hop of about 40 ms: the contact comes back well within the debounce.
    launch(&mut lab, 0.2);
    lab.run_until(t0 + 0.42);
    assert_eq!(lab.ask("MEAS:CONT?"), "0");
    lab.run_until(t0 + 1.0);
    assert_eq!(lab.ask("SHAK:STAT?;:MEAS:CONT?"), "RUNNING;1");
    // A flight of about 0.4 s: the test ends 0.25 s after the contact went.
    lab.run_until(t0 + 1.3);
    launch(&mut lab, 2.0);
    // Armed, the contact end keeps the test busy until it ends and the table is at rest.
    let (reply, _) = lab.wait("*OPC?", 2.0);
    assert_eq!(reply.as_deref(), Some("1"));
    let lost = lab
        .samples
        .iter()
        .filter(|(t, _)| *t > t0 + 1.3)
        .find(|(_, s)| s[6] == 0.0)
        .unwrap()
        .0;
    let end = lab.event_at("ENDED CONTACT");
    // The twin saw the loss at a DEM step (50 us) no later than the first sample (0.5 ms).
    let message = &lab.events.iter().find(|e| e.time == end).unwrap().message;
    let since: Real = message
        .split("lost contact at ")
        .nth(1)
        .and_then(|r| r.split(" s at").next())
        .and_then(|x| x.parse().ok())
        .unwrap();
    assert!(since <= lost && since > lost - 0.5e-3, "{since} {lost}");
    assert!(
        end - since > 0.25 && end - since <= 0.25 + 5e-5 + 1e-9,
        "{since} {end}"
    );
    assert_eq!(
        lab.ask("SHAK:STAT?;:ABOR:REAS?;:MEAS:FAIL?"),
        "ENDED;CONTACT;0.5"
    );
    assert_eq!(lab.error(), r#"0,"No error""#);
}

#[test]
fn the_table_axis_is_the_only_component_written() {
    let (world, rig) = empty_table(2.5e-4);
    let mut lab = shaker(world, rig);
    lab.say("SOUR:LEV 1;:INIT");
    lab.run_until(0.3);
    // The crosshead (another twin) moves the top cap in z: the shaker keeps it.
    lab.world.walls.walls[1].origin.z = 0.04;
    lab.world.walls.walls[1].velocity.z = -0.01;
    lab.run_until(0.3125);
    let top = &lab.world.walls.walls[1];
    let m = table_motion(&Ramp::new(0.0, G, 0.0, 0.15), 20.0, 0.0, lab.now());
    let w = 2.0 * PI * 20.0;
    assert!(m.x > 0.99 * G / (w * w)); // near a quarter period: near the peak
    assert!((top.origin.x - m.x).abs() < 1e-15, "{}", top.origin.x);
    assert!((top.velocity.x - m.v).abs() < 1e-12);
    assert_eq!(
        (top.origin.y, top.origin.z, top.velocity.z),
        (0.0, 0.04, -0.01)
    );
}
