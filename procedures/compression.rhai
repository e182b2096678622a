// Uniaxial compression of a column (SPEC section 2): build the column (pour, pre-strain
// to eps0, un-mould, re-seat the platen), reset the strain to zero, and compress it at a
// constant crosshead speed until the strain reaches strain_end. The stress-strain curve is
// the Instron's telemetry; the analyses fit it for eps <= 0.05. A column that does not
// stand once the mould is gone is a failed specimen: there is nothing to compress.
//
// The column is built soft (`young_build`, 10 MPa) of rigid particles, and tested stiffer
// (`young`, 100 MPa) with the particles flexible (beads held by bonds that bend at the
// grains' modulus, from the stiffening on), to the lab's 10 % (SPEC section 2; 20 % for
// printed particles with `strain_end=20`). `particles=rigid` keeps them rigid clumps: a
// packing of those locks, and past about 7 % its largest overlap passes the guard's fifth
// of a radius at any modulus (docs/specimen.md has the measurements and the reason), so
// run them to 5 % at most. With flexible particles, gravity in the test is scaled by
// young / young_lab (column::lighten), so that the soft model's weight bears on its
// stiffness as the lab's does on the 1260 MPa resin: the test's stresses times
// young_lab / young are the lab's.
//
// The lab compresses at a few mm/min; here the crosshead runs at `speed` (default
// 600 mm/min, still quasi-static for these soft grains: the inertial number stays below
// 1e-3), and `time_scale` records how much faster than the lab protocol that is.

import "column" as column;

fn params() {
    #{
        shape: #{ value: "Z", choices: ["Z", "U", "Z90", "ROD", "SPHERE"], doc: "particle shape" },
        pour: #{ value: "stream", choices: ["stream", "cloud"], doc: "how the mould is filled: a stream from the hopper (the lab's way) or clouds placed at random" },
        count: #{ value: 0, min: 0, max: 100000, doc: "particles poured (0: until the mould is full)" },
        rate: #{ value: 2000.0, min: 1.0, max: 100000.0, doc: "particles a second the stream pours" },
        drop: #{ value: 30.0, min: 1.0, max: 500.0, doc: "height the stream's particles fall onto the pile [mm]" },
        layers: #{ value: 4, min: 1, max: 100, doc: "pours a cloud pour of `count` particles is split into" },
        seed: #{ value: 1, min: 0, max: 2000000, doc: "seed of the pour" },
        tilt: #{ value: 20.0, min: 0.0, max: 90.0, doc: "largest tilt of a poured particle from lying flat [deg] (90: any orientation)" },
        eps0: #{ value: 0.03, min: 0.0, max: 0.3, doc: "pre-strain (fraction of the initial height)" },
        strain_end: #{ value: 10.0, min: 0.1, max: 50.0, doc: "strain at which compression ends [%], counted from the re-seat after un-moulding (rigid particles: past about 7 % the overlap guard ends the run, docs/specimen.md)" },
        speed: #{ value: 600.0, min: 0.001, max: 1000.0, doc: "crosshead speed [mm/min]" },
        lab_speed: #{ value: 5.0, min: 0.001, max: 1000.0, doc: "the lab protocol's crosshead speed [mm/min]" },
        touch_load: #{ value: 0.002, min: 0.0, max: 100.0, doc: "load that marks first contact with the packing [N]" },
        mould_speed: #{ value: 50.0, min: 0.01, max: 100.0, doc: "speed of the mould halves when opening [mm/s]" },
        sag_max: #{ value: 0.2, min: 0.01, max: 1.0, doc: "a column stands if, after un-moulding, the platen finds it again within this fraction of its height" },
        stand: #{ value: 0.3, min: 0.0, max: 10.0, doc: "time the column stands free before the test [s]" },
        time_scale: #{ value: 120.0, min: 1.0, max: 1e6, doc: "speed / lab_speed (recorded for the validator)" },
        rig: #{ value: "full", choices: ["full", "small"], doc: "rig size: full (50 x 100 mm mould) or small (30 x 60 mm: too narrow for a Z column to stand)" },
        friction: #{ value: 0.5, min: 0.0, max: 2.0, doc: "friction coefficient of the grains (on each other and on the platens)" },
        particles: #{ value: "flexible", choices: ["rigid", "flexible"], doc: "particle model in the test: rigid clumps of spheres, or flexible (each sphere a bead, held in the shape by bonds that bend and twist at the grains' modulus, from the stiffening on; docs/specimen.md)" },
        young: #{ value: 100.0, min: 1.0, max: 10000.0, doc: "Young's modulus of the grains in the test [MPa]; the DEM step shrinks as 1/sqrt(E)" },
        young_lab: #{ value: 1260.0, min: 0.0, max: 100000.0, doc: "Young's modulus of the lab's particles [MPa] (printed resin, 1260 +/- 120): with flexible particles, gravity in the test is scaled by young / young_lab, so that the column's weight bears on the softer model as on the lab's (0: the full weight; docs/specimen.md)" },
        young_build: #{ value: 10.0, min: 0.0, max: 10000.0, doc: "Young's modulus of the grains while the column is built (pour, pre-strain, un-mould) [MPa] (0: young); stiffened to young, without a kick, once the column stands" },
        trials: #{ value: 1, min: 1, max: 100, doc: "runs, seeds seed, seed + 1, ... (one recording each)" },
    }
}

if (PARAMS.speed / PARAMS.lab_speed - PARAMS.time_scale).abs() > 1e-6 * PARAMS.time_scale {
    throw `time_scale is ${PARAMS.time_scale}, but speed / lab_speed = ${PARAMS.speed / PARAMS.lab_speed}; set them consistently`;
}
let p = PARAMS;
p.test_s = PARAMS.strain_end / 100.0 * rig().mould_height_mm / (PARAMS.speed / 60.0) + 0.05;
let col = column::build(p);
if !col.standing {
    return;
}
stage("compression");
// Gravity in the test, as a fraction of 9.81 m/s^2 (column::lighten).
mark("test_start", #{ test: "compression", gravity: col.gravity, young_mpa: PARAMS.young });
command("instron", "STR:RES");
command("instron", "TEST:END:CLE");
command("instron", `TEST:END:STR ${PARAMS.strain_end}`);
command("instron", `CROS:SPE ${PARAMS.speed}`);
command("instron", "FRAM:UNL");
command("instron", "TEST:STAR");
query("instron", "*OPC?");
let reason = query("instron", "TEST:REAS?");
let strain = query_num("instron", "MEAS:STR?");
mark("test_end", #{
    test: "compression", instrument: "instron", criterion: "strain",
    target: PARAMS.strain_end / 100.0, reached: strain / 100.0, reason: reason,
});
// Hold a few samples after the end, so the recording shows the stopped state.
wait(0.03);
snapshot();
if reason != "END:STRAIN" {
    throw `compression ended with ${reason} at ${strain} % instead of reaching ${PARAMS.strain_end} %`;
}
log(`compressed to ${fixed(strain, 3)} %; peak load ${fixed(query_num("instron", "MEAS:PEAK?"), 5)} N`);
