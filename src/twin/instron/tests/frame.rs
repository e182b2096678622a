//! The frame's own behaviour on an empty world (or none): the definition file, power-on
//! replies, the state machine and its refusals, jogs, travel and extension limits, `*RST`,
//! rig checks and telemetry.

use super::*;

#[test]
fn the_shipped_file_loads_and_round_trips() {
    let def = shipped();
    assert_eq!(def.text, SHIPPED);
    assert_eq!(def.origin, "built-in instruments/instron-5800.toml");
    let again = InstrumentDefinition::parse(&def.origin, &def.text, &SPEC).unwrap();
    let ids =
        |d: &InstrumentDefinition| d.commands.iter().map(|c| c.id.clone()).collect::<Vec<_>>();
    assert_eq!(ids(&again), ids(&def));
    assert_eq!(again.settings, def.settings);
    assert_eq!(again.text, def.text);
    assert_eq!(def.commands.len(), SPEC.commands.len());
    FrameConfig::check(&def).unwrap();
    let c = FrameConfig::from_definition(&def);
    assert_eq!((c.travel_lower, c.travel_upper), (0.0, 1.079));
    assert_eq!(c.caution_timeout, 2.0);
    assert_eq!(c.overload, 1.1);
    assert_eq!(c.capacities, vec![100.0, 500.0, 1e3, 5e3, 30e3, 50e3]);
    assert!((c.speed - 5e-3 / 60.0).abs() < 1e-18);
    assert_eq!(c.channel_scale, [1.0, 1e-3, 1.0, 0.01, 1e3, 1.0]);
    let units: Vec<&str> = def
        .telemetry
        .channels
        .iter()
        .map(|c| c.unit.as_str())
        .collect();
    assert_eq!(units, ["s", "mm", "N", "%", "kPa", "1"]);
    assert_eq!(def.telemetry.rate, 100.0);
    // A file a frame cannot run from is caught, naming the key.
    let bad = edited(&[(
        "return_speed = \"1000 mm/min\"",
        "return_speed = \"0 mm/min\"",
    )]);
    assert_eq!(
        FrameConfig::check(&bad).unwrap_err().to_string(),
        "edited.toml: settings.return_speed: must be above 0"
    );
    let empty: Vec<(String, String)> = (1..=CAPACITY_SLOTS)
        .map(|k| {
            let line = SHIPPED
                .lines()
                .find(|l| l.starts_with(&format!("capacity_{k} =")))
                .unwrap();
            (line.to_string(), format!("capacity_{k} = \"0 N\""))
        })
        .collect();
    let pairs: Vec<(&str, &str)> = empty
        .iter()
        .map(|(a, b)| (a.as_str(), b.as_str()))
        .collect();
    assert!(FrameConfig::check(&edited(&pairs))
        .unwrap_err()
        .to_string()
        .contains("every load-cell slot is empty"));
}

#[test]
fn power_on_replies_byte_for_byte() {
    let mut lab = empty_lab();
    lab.tick();
    for (query, reply) in [
        ("*IDN?", "granlab,INSTRON-5800-TWIN,5800-0001,0.1.0"),
        ("FRAM:STAT?", "SETUP"),
        ("FIXT?", "COMPRESSION"),
        ("CROS:SPE?", "5"),
        ("CROS:DIR?", "DOWN"),
        ("CROS:POS?", "5"),
        ("LCEL:CAP?", "50000"),
        ("TEST:REAS?", "NONE"),
        ("TEST:END:EXT?", "OFF"),
        ("TEST:END:STR?", "OFF"),
        ("TEST:END:LOAD?", "OFF"),
        ("TEST:END:DROP?", "OFF"),
        ("TEST:END:DROP:MIN?", "1"),
        ("TEST:END:CONT?", "0"),
        ("LIM:LOAD?", "OFF"),
        ("LIM:EXT:UPP?", "OFF"),
        ("LIM:EXT:LOW?", "OFF"),
        ("GAUG:LENG?", "100"),
        ("SPEC:DIAM?", "50"),
        ("DATA:RATE?", "100"),
        ("MEAS:LOAD?", "0"),
        ("MEAS:EXT?", "0"),
        ("MEAS:STR?", "0"),
        ("MEAS:STRE?", "0"),
        ("MEAS:TIME?", "0"),
        ("MEAS:CONT?", "0"),
        ("MEAS:PEAK?", "0"),
    ] {
        assert_eq!(lab.say(query).as_deref(), Some(reply), "{query}");
    }
    assert_eq!(
        lab.say("FRAMe:STATe?;:FIXTure?;:CROSshead:SPEed?;DIR?")
            .as_deref(),
        Some("SETUP;COMPRESSION;5;DOWN")
    );
    lab.say("CROS:SPE 1 MM/S;:TEST:END:STR 3;LOAD 2.5 N;:GAUG:LENG 4 CM");
    assert_eq!(
        lab.say("CROS:SPE?;:TEST:END:STR?;LOAD?;:GAUG:LENG?")
            .as_deref(),
        Some("60;3;2.5;40")
    );
    lab.say("TEST:END:CLE STR");
    assert_eq!(lab.say("TEST:END:STR?;LOAD?").as_deref(), Some("OFF;2.5"));
    lab.say("TEST:END:CLE");
    assert_eq!(lab.say("TEST:END:LOAD?").as_deref(), Some("OFF"));
    assert_eq!(lab.error(), NO_ERROR);
    // Strain and stress have distinct short forms.
    assert_eq!(lab.say("MEASURE:STRAIN?;STRESS?").as_deref(), Some("0;0"));
}

#[test]
fn the_frame_state_machine_and_its_refusals() {
    let mut lab = empty_lab();
    lab.tick();
    lab.say("TEST:STAR");
    assert_eq!(
        lab.error(),
        "-221,\"Settings conflict;TEST:STARt: the frame is SETUP; FRAMe:UNLock (from SETUP or \
         STOPPED), then TEST:STARt within 2 s\""
    );
    // READY falls back to SETUP after the caution timeout, in simulation time.
    let unlocked = lab.now();
    lab.say("FRAM:UNL");
    assert_eq!(lab.ask("FRAM:STAT?"), "READY");
    lab.say("FRAM:UNL");
    assert_eq!(
        lab.error(),
        "-221,\"Settings conflict;FRAMe:UNLock: the frame is READY; unlock from SETUP or STOPPED\""
    );
    lab.say("FIXT BEND");
    assert_eq!(
        lab.error(),
        "-221,\"Settings conflict;FIXTure: the frame is READY; change fixtures in SETUP only \
         (TEST:STARt, or wait for the caution timeout)\""
    );
    lab.run(1.999);
    assert_eq!(lab.ask("FRAM:STAT?"), "READY");
    lab.run(0.002);
    assert_eq!(lab.ask("FRAM:STAT?"), "SETUP");
    lab.tick();
    assert!((lab.event("READY timed out") - (unlocked + 2.0)).abs() < 1e-9);
    assert_eq!(
        lab.events.last().unwrap().message,
        "READY timed out: no TEST:STARt within 2 s; SETUP"
    );
    // A start at exactly the timeout is still accepted.
    lab.say("FRAM:UNL");
    lab.run(2.0);
    lab.say("TEST:STAR");
    assert_eq!(lab.error(), NO_ERROR);
    assert_eq!(lab.ask("FRAM:STAT?"), "TESTING");
    let started = lab.now();
    let p0 = lab.number("CROS:POS?");
    // While testing: the direction (and the other test settings) are refused, speed is not.
    lab.say("CROS:DIR UP");
    assert_eq!(
        lab.error(),
        "-221,\"Settings conflict;CROSshead:DIRection: refused while TESTING (it would change \
         the running test); TEST:STOP first\""
    );
    for line in [
        "TEST:END:EXT 1",
        "LIM:LOAD 5",
        "LCEL:BAL",
        "EXT:ZERO",
        "STR:RES",
        "GAUG:LENG 10",
    ] {
        lab.say(line);
        assert!(lab.error().starts_with("-221,"), "{line}");
    }
    lab.say("TEST:STAR");
    assert_eq!(
        lab.error(),
        "-221,\"Settings conflict;TEST:STARt: a test is already running\""
    );
    lab.run(0.1); // 5 mm/min
    let p1 = lab.number("CROS:POS?");
    assert!((p0 - p1 - 5.0 / 600.0).abs() < 1e-9, "{p0} {p1}");
    lab.say("CROS:SPE 50");
    assert_eq!(lab.error(), NO_ERROR);
    lab.run(0.1);
    let p2 = lab.number("CROS:POS?");
    assert!((p1 - p2 - 50.0 / 600.0).abs() < 1e-9, "{p1} {p2}");
    assert!((lab.number("MEAS:TIME?") - (lab.now() - started)).abs() < 1e-12);
    assert!(lab.device.twin().busy());
    // TEST:STOP ends it; jogs are refused in STOPPED; the return goes back to the start.
    lab.say("TEST:STOP");
    assert_eq!(lab.ask("FRAM:STAT?;:TEST:REAS?"), "STOPPED;STOP");
    assert!(!lab.device.twin().busy());
    lab.say("CROS:MOVE:ABS 3");
    assert_eq!(
        lab.error(),
        "-221,\"Settings conflict;CROSshead:MOVE:ABSolute: the frame is STOPPED; jog in SETUP \
         only (FRAMe:RETurn first)\""
    );
    let (reply, _) = lab.wait("FRAM:RET;:FRAM:STAT?;*OPC?;:FRAM:STAT?", 1.0);
    assert_eq!(reply.as_deref(), Some("RETURNING;1;SETUP"));
    assert_eq!(lab.ask("CROS:POS?;:TEST:REAS?"), "5;RETURN");
    assert_eq!(lab.error(), NO_ERROR);
    // TEST:STOP outside a test does nothing.
    lab.say("TEST:STOP");
    assert_eq!(lab.ask("FRAM:STAT?;:TEST:REAS?"), "SETUP;RETURN");
    assert_eq!(lab.error(), NO_ERROR);
}

#[test]
fn jogs_take_distance_over_speed_and_stay_within_the_travel() {
    let mut lab = empty_lab();
    lab.tick();
    lab.say("CROS:SPE 60"); // 1 mm/s
    let t0 = lab.now();
    assert_eq!(
        lab.device.handle_line(Ok("CROS:MOVE:REL -2"), t0),
        Response::Done(None)
    );
    lab.run(1.0);
    assert_eq!(lab.ask("FRAM:STAT?"), "SETUP");
    assert!((lab.number("CROS:POS?") - 4.0).abs() < 1e-9);
    let (reply, t) = lab.wait("*OPC?", 2.0);
    assert_eq!(reply.as_deref(), Some("1"));
    assert!((t - (t0 + 2.0)).abs() <= 1.5e-3, "{t}");
    assert_eq!(lab.ask("CROS:POS?;:TEST:REAS?;:MEAS:EXT?"), "3;TARGET;2");
    let (reply, t1) = lab.wait("CROS:MOVE:ABS 4.5 MM;*OPC?;:CROS:POS?", 2.0);
    assert_eq!(reply.as_deref(), Some("1;4.5"));
    assert!((t1 - t - 1.5).abs() <= 1.5e-3);
    lab.say("CROS:MOVE:ABS 2000");
    assert_eq!(
        lab.error(),
        "-222,\"Data out of range;CROSshead:MOVE:ABSolute 2000: the target 2000 mm is outside \
         the frame's travel 0 to 1079 mm\""
    );
    lab.say("CROS:MOVE:REL -5");
    assert_eq!(
        lab.error(),
        "-222,\"Data out of range;CROSshead:MOVE:RELative -5: the target -0.5 mm is outside \
         the frame's travel 0 to 1079 mm\""
    );
    // CROSshead:STOP ends a jog where it is.
    lab.say("CROS:MOVE:ABS 10");
    lab.run(0.5);
    lab.say("CROS:STOP");
    assert_eq!(lab.ask("CROS:POS?;:TEST:REAS?;:FRAM:STAT?"), "5;STOP;SETUP");
    // FRAMe:RETurn from SETUP goes to the zero of extension.
    lab.say("EXT:ZERO;:CROS:MOVE:REL -1");
    lab.run(1.1);
    assert_eq!(lab.ask("MEAS:EXT?"), "1");
    let (reply, _) = lab.wait("FRAM:RET;*OPC?;:CROS:POS?;:MEAS:EXT?", 1.0);
    assert_eq!(reply.as_deref(), Some("1;5;0"));
}

#[test]
fn a_test_stops_exactly_at_the_frames_travel_and_at_extension_limits() {
    let mut lab = empty_lab();
    lab.tick();
    lab.say("CROS:SPE 1000;:FRAM:UNL;:TEST:STAR");
    let t0 = lab.now();
    let (reply, _) = lab.wait("*OPC?", 1.0);
    assert_eq!(reply.as_deref(), Some("1"));
    assert!((lab.event("LIMIT:TRAVEL") - (t0 + 0.3)).abs() < 2e-4);
    assert_eq!(
        lab.ask("CROS:POS?;:TEST:REAS?;:FRAM:STAT?"),
        "0;LIMIT:TRAVEL;STOPPED"
    );
    assert_eq!(
        lab.error(),
        "-200,\"Execution error;LIMIT:TRAVEL: the frame's travel ends at 0 mm; crosshead \
         stopped at 0 mm\""
    );
    assert_eq!(lab.error(), NO_ERROR);
    let (reply, _) = lab.wait("FRAM:RET;*OPC?;:CROS:POS?", 1.0);
    assert_eq!(reply.as_deref(), Some("1;5"));
    // An extension limit stops a jog exactly there; moving back is allowed.
    lab.say("LIM:EXT:UPP 1;:CROS:SPE 120;:CROS:MOVE:REL -3");
    lab.run(2.0);
    assert_eq!(
        lab.ask("CROS:POS?;:MEAS:EXT?;:TEST:REAS?"),
        "4;1;LIMIT:EXTENSION"
    );
    assert_eq!(
        lab.error(),
        "-200,\"Execution error;LIMIT:EXTENSION: extension limit 1 mm; crosshead stopped at 4 mm\""
    );
    lab.say("CROS:MOVE:REL -1");
    lab.run(0.1);
    assert!(lab
        .error()
        .starts_with("-200,\"Execution error;LIMIT:EXTENSION:"));
    assert_eq!(lab.ask("CROS:POS?"), "4");
    let (reply, _) = lab.wait("CROS:MOVE:REL 0.5;*OPC?;:TEST:REAS?;:LIM:EXT:UPP?", 1.0);
    assert_eq!(reply.as_deref(), Some("1;TARGET;1"));
    lab.say("LIM:CLE UPP");
    assert_eq!(lab.ask("LIM:EXT:UPP?"), "OFF");
}

#[test]
fn telemetry_channels_units_and_rate() {
    let mut lab = empty_lab();
    assert_eq!(lab.device.twin().definition().telemetry.channels.len(), 6);
    lab.say("CROS:SPE 60;:CROS:MOVE:REL -1");
    lab.run(1.0);
    // Due at 0, 10 ms, ..., 1 s.
    assert_eq!(lab.samples.len(), 101);
    let (t, last) = lab.samples.last().unwrap().clone();
    assert_eq!(last.len(), 6);
    assert_eq!(last[0], t);
    assert!((t - 1.0).abs() < 1e-9);
    // extension [mm]: the 1 mm jog down has just arrived; strain [%] over the 100 mm gauge
    // is numerically the same; no particles: no load, stress or contact.
    assert!((last[1] - 1.0).abs() < 1e-9, "{last:?}");
    assert!((lab.number("MEAS:EXT?") - last[1]).abs() < 1e-9);
    assert!((last[3] - last[1]).abs() < 1e-12, "{last:?}");
    assert_eq!([last[2], last[4], last[5]], [0.0, 0.0, 0.0]);
    lab.say("DATA:RATE 1 KHZ");
    assert_eq!(lab.ask("DATA:RATE?"), "1000");
    let n = lab.samples.len();
    lab.run(0.1);
    // Re-anchored at the tick that took the command: due at 1 s, 1.001 s, ..., 1.1 s.
    assert_eq!(lab.samples.len() - n, 101);
    lab.say("DATA:RATE 2000");
    assert_eq!(
        lab.error(),
        "-222,\"Data out of range;DATA:RATE 2000: <rate> must be 1 to 1000 Hz\""
    );
    assert_eq!(lab.device.twin().sample_rate(), 1000.0);
}

#[test]
fn reset_restores_the_method_but_not_the_hardware() {
    let def = edited(&[("capacity_1 = \"100 N\"", "capacity_1 = \"0.2 N\"")]);
    let (w, platen) = world(1e-4, START);
    let mut lab = Lab::new(w, FrameRig::compression(platen, START), def);
    lab.tick();
    lab.say("LCEL:CAP 0.2;:CROS:SPE 120;:CROS:DIR UP;:GAUG:LENG 7;:SPEC:DIAM 9");
    lab.say("TEST:END:EXT 3;DROP 20;CONT ON;DROP:MIN 2;:LIM:LOAD 4;EXT:LOW -1;:DATA:RATE 10");
    assert_eq!(lab.error(), NO_ERROR);
    lab.say("CROS:MOVE:REL -1");
    lab.run(0.25);
    assert!(lab.device.twin().busy());
    lab.say("*RST");
    assert!(!lab.device.twin().busy());
    assert_eq!(
        lab.ask("CROS:SPE?;DIR?;:GAUG:LENG?;:SPEC:DIAM?;:DATA:RATE?;:FRAM:STAT?;:TEST:REAS?"),
        "5;DOWN;100;50;100;SETUP;NONE"
    );
    assert_eq!(
        lab.ask("TEST:END:EXT?;DROP?;CONT?;DROP:MIN?;:LIM:LOAD?;EXT:LOW?"),
        "OFF;OFF;0;1;OFF;OFF"
    );
    // The crosshead stays where it was, extension reads 0 there; the cell stays fitted.
    assert_eq!(
        lab.ask("CROS:POS?;:MEAS:EXT?;STR?;:LCEL:CAP?;:FIXT?"),
        "4.5;0;0;0.2;COMPRESSION"
    );
    lab.run(0.1);
    assert_eq!(lab.ask("CROS:POS?"), "4.5");
    assert_eq!(lab.error(), NO_ERROR);
}

#[test]
fn a_rig_is_checked_against_its_world() {
    let (w, platen) = world(1e-4, START);
    let floor = WallId(0);
    assert_eq!(FrameRig::compression(platen, START).check(&w), Ok(()));
    let e = FrameRig::compression(WallId(7), START)
        .check(&w)
        .unwrap_err();
    assert_eq!(
        e.to_string(),
        "the COMPRESSION fixture's wall 7 is not in the world (it has 2 walls)"
    );
    let e = FrameRig::compression(floor, START).check(&w).unwrap_err();
    assert_eq!(
        e.to_string(),
        "the COMPRESSION fixture's wall must be a plane with normal -z"
    );
    let mut rig = FrameRig::compression(platen, START);
    rig.indenter = Some(floor);
    assert_eq!(
        rig.check(&w).unwrap_err().to_string(),
        "the BENDING fixture's wall must be an outside cylinder with a horizontal axis"
    );
    let mut rig = FrameRig::compression(platen, START);
    rig.hook = Some(0);
    assert_eq!(
        rig.check(&w).unwrap_err().to_string(),
        "the hook's wire is tether 0, but the world has 0 tethers"
    );
    let mut rig = FrameRig::compression(platen, START);
    rig.fixture = Fixture::Hook;
    assert_eq!(
        rig.check(&w).unwrap_err().to_string(),
        "the power-on fixture HOOK is not part of the rig"
    );
    // The twin itself falls back to compression rather than fail.
    let frame = Instron::new(shipped(), rig);
    assert_eq!(frame.fixture(), Fixture::Compression);
}
