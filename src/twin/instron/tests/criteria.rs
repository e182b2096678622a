//! The frame against specimens: a sphere squeezed by the platen or the indenter (end on
//! extension, strain, load; the load limit; overload), and a mass on the hook's wire (end on
//! a drop from the peak, on loss of contact) against its closed-form motion.

use super::*;

#[test]
fn compression_ends_exactly_at_extension_and_returns() {
    let mut lab = sphere_lab(shipped());
    lab.tick();
    lab.say("CROS:SPE 600;:TEST:END:EXT 1.05;:SPEC:DIAM 4;:FRAM:UNL;:TEST:STAR");
    let t0 = lab.now();
    let (reply, t) = lab.wait("*OPC?", 1.0);
    assert_eq!(reply.as_deref(), Some("1"));
    assert!(t - t0 < 0.107, "{t}");
    let dt = lab.world.dt();
    assert!((lab.event("END:EXTENSION") - (t0 + 0.105)).abs() <= 1.5 * dt);
    assert_eq!(
        lab.ask("FRAM:STAT?;:TEST:REAS?;:CROS:POS?;:MEAS:EXT?;CONT?"),
        "STOPPED;END:EXTENSION;3.95;1.05;1"
    );
    // The sphere is squeezed between platen and floor: positive load in compression.
    let load = lab.number("MEAS:LOAD?");
    assert!(load > 0.1 && load < 2.0, "{load}");
    let peak = lab.number("MEAS:PEAK?");
    assert!(peak >= load * 0.99, "{peak} {load}");
    let stress = lab.number("MEAS:STRE?");
    let area = std::f64::consts::PI * 4e-3 * 4e-3 / 4.0;
    assert!(
        (stress - load / area * 1e-3).abs() < 1e-9 * stress,
        "{stress}"
    );
    // The test's time stopped with it.
    assert!((lab.number("MEAS:TIME?") - 0.105).abs() <= 1.5 * dt);
    assert_eq!(lab.error(), NO_ERROR);
    // Return at 1000 mm/min: 1.05 mm in 63 ms.
    let t1 = lab.now();
    let (reply, t2) = lab.wait("FRAM:RET;*OPC?;:FRAM:STAT?;:CROS:POS?", 1.0);
    assert_eq!(reply.as_deref(), Some("1;SETUP;5"));
    assert!((t2 - t1 - 0.063).abs() <= 1.5e-3, "{}", t2 - t1);
}

#[test]
fn pre_strain_then_reset_strain_and_continue() {
    let mut lab = sphere_lab(shipped());
    lab.tick();
    // Gauge length 4 mm: 25 % strain is the 1 mm gap, then 1 % more is 0.04 mm.
    lab.say("CROS:SPE 600;:GAUG:LENG 4;:TEST:END:STR 25;:FRAM:UNL;:TEST:STAR");
    let (_, _) = lab.wait("*OPC?", 1.0);
    assert_eq!(
        lab.ask("TEST:REAS?;:CROS:POS?;:MEAS:STR?"),
        "END:STRAIN;4;25"
    );
    lab.say("STR:RES;:TEST:END:STR 1;:FRAM:UNL;:TEST:STAR");
    assert_eq!(lab.error(), NO_ERROR);
    let (_, _) = lab.wait("*OPC?", 1.0);
    assert_eq!(
        lab.ask("TEST:REAS?;:CROS:POS?;:MEAS:STR?;EXT?"),
        "END:STRAIN;3.96;1;1.04"
    );
    // The continued test kept its start: the return goes back above the sphere.
    let (reply, _) = lab.wait("FRAM:RET;*OPC?;:CROS:POS?", 1.0);
    assert_eq!(reply.as_deref(), Some("1;5"));
}

#[test]
fn end_on_load_and_the_load_limit() {
    let mut lab = sphere_lab(shipped());
    lab.tick();
    lab.say("CROS:SPE 600;:TEST:END:LOAD 0.3;:FRAM:UNL;:TEST:STAR");
    lab.wait("*OPC?", 1.0);
    assert_eq!(lab.ask("TEST:REAS?"), "END:LOAD");
    let peak = lab.number("MEAS:PEAK?");
    assert!((0.3..0.303).contains(&peak), "{peak}");
    assert_eq!(lab.error(), NO_ERROR);
    // Balance: the load reads from here.
    lab.say("LCEL:BAL");
    lab.tick();
    assert!(lab.number("MEAS:LOAD?").abs() < 0.01);
    lab.say("LCEL:CAP?");
    lab.wait("FRAM:RET;*OPC?", 1.0);
    // The load limit stops the test and queues an error.
    lab.say("LCEL:BAL;:TEST:END:CLE;:LIM:LOAD 0.1;:FRAM:UNL;:TEST:STAR");
    lab.wait("*OPC?", 1.0);
    assert_eq!(
        lab.ask("TEST:REAS?;:FRAM:STAT?;:LIM:LOAD?"),
        "LIMIT:LOAD;STOPPED;0.1"
    );
    let peak = lab.number("MEAS:PEAK?");
    assert!((0.1..0.103).contains(&peak), "{peak}");
    let e = lab.error();
    assert!(
        e.starts_with("-200,\"Execution error;LIMIT:LOAD: |load| 0.10")
            && e.contains(" N is over the limit 0.1 N; crosshead stopped at "),
        "{e}"
    );
    lab.say("LIM:CLE");
    assert_eq!(lab.ask("LIM:LOAD?"), "OFF");
}

#[test]
fn overload_stops_a_jog_and_allows_moving_away() {
    let def = edited(&[("capacity_1 = \"100 N\"", "capacity_1 = \"0.2 N\"")]);
    let mut lab = sphere_lab(def);
    lab.tick();
    assert_eq!(lab.ask("LCEL:CAP?"), "50000");
    lab.say("LCEL:CAP 2000");
    assert_eq!(
        lab.error(),
        "-224,\"Illegal parameter value;LCELl:CAPacity 2000: <capacity> must be one of \
         0.2|500|1000|5000|30000|50000 N (the cells this frame has)\""
    );
    lab.say("LCEL:CAP 0.2;:CROS:SPE 600");
    assert_eq!(lab.ask("LCEL:CAP?"), "0.2");
    let (reply, _) = lab.wait("CROS:MOVE:ABS 3.8;*OPC?;:TEST:REAS?", 1.0);
    assert_eq!(reply.as_deref(), Some("1;OVERLOAD"));
    let stopped = lab.number("CROS:POS?");
    assert!(stopped > 3.8 && stopped < 4.0, "{stopped}");
    let e = lab.error();
    assert!(
        e.starts_with("-200,\"Execution error;OVERLOAD: |load| 0.22")
            && e.contains(
                " N on the 0.2 N cell is over 110 % of its capacity; crosshead stopped at "
            ),
        "{e}"
    );
    // Further down: stopped again within a hair (the sphere has relaxed a little since);
    // up: free.
    lab.say("CROS:MOVE:REL -0.01");
    lab.run(0.01);
    assert_eq!(lab.ask("TEST:REAS?"), "OVERLOAD");
    let again = lab.number("CROS:POS?");
    assert!(again <= stopped && stopped - again < 1e-3, "{again}");
    assert!(lab.error().starts_with("-200,\"Execution error;OVERLOAD:"));
    let (reply, _) = lab.wait("CROS:MOVE:ABS 5;*OPC?;:TEST:REAS?;:CROS:POS?", 1.0);
    assert_eq!(reply.as_deref(), Some("1;TARGET;5"));
    assert_eq!(lab.error(), NO_ERROR);
}

#[test]
fn the_hook_ends_on_a_drop_from_its_peak() {
    // A free mass m on a wire of stiffness k whose anchor starts moving up at v: the
    // tension is k (v / w) sin(w t), w = sqrt(k / m); it falls to half its peak at
    // w t = 5 pi / 6.
    let mut lab = hook_lab();
    lab.tick();
    assert_eq!(lab.ask("FIXT?;:CROS:DIR?;:CROS:POS?"), "HOOK;UP;20");
    assert!(
        !lab.world.walls.get(WallId(1)).active,
        "the platen is parked"
    );
    let m = lab.world.bodies.mass[0];
    let w = (WIRE / m).sqrt();
    let v = 0.01;
    lab.say("CROS:SPE 600;:TEST:END:DROP 50;DROP:MIN 0.1 mN;:FRAM:UNL;:TEST:STAR");
    let t0 = lab.now();
    lab.wait("*OPC?", 1.0);
    assert_eq!(lab.ask("TEST:REAS?;:TEST:END:DROP?"), "END:DROP;50");
    let t = lab.event("END:DROP") - t0;
    assert!(
        (t - 5.0 * std::f64::consts::PI / (6.0 * w)).abs() < 3e-5,
        "{t}"
    );
    let peak = lab.number("MEAS:PEAK?");
    assert!((peak / (WIRE * v / w) - 1.0).abs() < 2e-3, "{peak}");
    // Tension and upward travel are positive with the hook.
    let ext = lab.number("MEAS:EXT?");
    assert!((ext - v * t * 1e3).abs() < 1e-6, "{ext}");
    // The mass outruns the stopped hook: the wire goes slack, the load reads 0.
    assert!(lab.number("MEAS:LOAD?") >= 0.0);
    assert_eq!(lab.error(), NO_ERROR);
}

#[test]
fn the_hook_ends_on_loss_of_contact_after_the_debounce() {
    // The same mass leaves the wire slack at w t = pi, moving at twice the anchor's speed;
    // the test ends 10 ms (the debounce) later.
    let mut lab = hook_lab();
    lab.tick();
    let m = lab.world.bodies.mass[0];
    let w = (WIRE / m).sqrt();
    lab.say("CROS:SPE 600;:TEST:END:CONT ON;:FRAM:UNL;:TEST:STAR");
    let t0 = lab.now();
    lab.run(0.005);
    assert_eq!(lab.ask("FRAM:STAT?;:MEAS:CONT?"), "TESTING;0");
    lab.wait("*OPC?", 1.0);
    assert_eq!(lab.ask("TEST:REAS?;:TEST:END:CONT?"), "END:CONTACT;1");
    let t = lab.event("END:CONTACT") - t0;
    assert!((t - std::f64::consts::PI / w - 0.01).abs() < 3e-5, "{t}");
    assert_eq!(lab.error(), NO_ERROR);
}

#[test]
fn fixtures_mount_only_what_the_rig_has() {
    let (mut w, platen) = world(5e-6, 0.05);
    add_sphere(&mut w, vector(0.0, 0.0, R));
    let indenter = w.add_wall(Wall::new(
        "indenter",
        WallShape::Cylinder {
            axis: vector(0.0, 1.0, 0.0),
            radius: 8e-3,
            inside: false,
            half_length: None,
        },
        MaterialId(0),
        vector(0.0, 0.0, START + 8e-3),
    ));
    let rig = FrameRig {
        platen,
        indenter: Some(indenter),
        hook: None,
        crosshead_start: START,
        fixture: Fixture::Bending,
    };
    let mut lab = Lab::new(w, rig, shipped());
    lab.tick();
    assert!(!lab.world.walls.get(platen).active);
    assert!(lab.world.walls.get(indenter).active);
    assert_eq!(lab.ask("FIXT?;:CROS:DIR?"), "BENDING;DOWN");
    // The indenter pushes the sphere down: positive deflection and load.
    lab.wait("CROS:SPE 600;:CROS:MOVE:ABS 3.95;*OPC?", 1.0);
    assert_eq!(lab.ask("MEAS:EXT?;CONT?"), "1.05;1");
    assert!(lab.number("MEAS:LOAD?") > 0.05);
    // The platen rode along at its offset.
    assert!((lab.world.walls.get(platen).origin.z - (0.05 - 1.05e-3)).abs() < 1e-12);
    lab.say("FIXT HOOK");
    assert_eq!(
        lab.error(),
        "-221,\"Settings conflict;FIXTure: HOOK: this frame's rig has no hook (no wire)\""
    );
    lab.say("FIXT COMP");
    lab.tick();
    lab.tick();
    assert!(lab.world.walls.get(platen).active);
    assert!(!lab.world.walls.get(indenter).active);
    assert_eq!(lab.ask("FIXT?;:MEAS:CONT?;LOAD?"), "COMPRESSION;0;0");
    assert_eq!(lab.error(), NO_ERROR);
}
