// 3-point bending (SPEC section 2): build a column, hold it at its pre-strain between
// fixed end caps, turn it 90 degrees onto the supports (by hand), mount the indenter and
// push it down at mid-span at a constant speed until the indentation reaches half the
// column's diameter. The force-indentation curve is the Instron's telemetry (linear rise,
// peak, decay; failure where the load drops to zero).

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
        eps0: #{ value: 0.06, min: 0.0, max: 0.3, doc: "pre-strain (fraction of the initial height); 0.06 by default, the pre-strain at which the column lies on the supports as a beam: at 0.03 it slumps between them within 0.1 s (docs/specimen.md, Bending)" },
        speed: #{ value: 600.0, min: 0.001, max: 1000.0, doc: "crosshead speed [mm/min]" },
        lab_speed: #{ value: 5.0, min: 0.001, max: 1000.0, doc: "the lab protocol's crosshead speed [mm/min]" },
        touch_load: #{ value: 0.002, min: 0.0, max: 100.0, doc: "load that marks first contact [N]" },
        mould_speed: #{ value: 50.0, min: 0.01, max: 100.0, doc: "speed of the mould halves when opening [mm/s]" },
        sag_max: #{ value: 0.2, min: 0.01, max: 1.0, doc: "a column stands if, after un-moulding, the platen finds it again within this fraction of its height" },
        stand: #{ value: 0.05, min: 0.0, max: 10.0, doc: "time the column stands before it is turned [s]" },
        settle: #{ value: 0.1, min: 0.0, max: 10.0, doc: "time the turned column settles on the supports [s] (under gravity scaled to g, times 1 / sqrt(g): the same motion, slower)" },
        slump: #{ value: 0.1, min: 0.0, max: 1.0, doc: "the lying column has slumped (a failed specimen) if its top at mid-span falls by more than this fraction of the mould's diameter while it settles on the supports" },
        clamp: #{ value: 0.0, min: 0.0, max: 1000.0, doc: "load the end caps clamp the column with before it is turned [N, the lab's; scaled with gravity in the test] (0: as the re-seat left it: at eps0 = 0.06 the column keeps about 0.4 N of its pre-strain's load, at 0.03 a few mN, and lying on the supports it slumps between them within 0.1 s, clamped to 1 N or not; docs/specimen.md, Bending)" },
        time_scale: #{ value: 120.0, min: 1.0, max: 1e6, doc: "speed / lab_speed (recorded for the validator)" },
        rig: #{ value: "full", choices: ["full", "small"], doc: "rig size: full (50 x 100 mm mould) or small (30 x 60 mm: too narrow for a Z column to stand)" },
        friction: #{ value: 0.5, min: 0.0, max: 2.0, doc: "friction coefficient of the grains (on each other and on the platens)" },
        particles: #{ value: "rigid", choices: ["rigid", "flexible"], doc: "particle model: rigid clumps of spheres, or flexible (each sphere a bead, held in the shape by bonds that bend and twist at the grains' modulus; docs/specimen.md)" },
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
p.test_s = PARAMS.settle + 0.3 + 0.5 * rig().mould_diameter_mm / (PARAMS.speed / 60.0);
let col = column::build(p);
if !col.standing {
    return;
}
column::clamp(PARAMS, col);
stage("turn onto the supports");
let turned = turn_onto_supports();
log(`turned: ${fixed(turned.length_mm, 2)} mm long, laid on the supports tilted ${fixed(turned.tilt_deg, 2)} deg, top at ${fixed(turned.top_mm, 2)} mm`);
// Whether it lies on the supports as a beam: its top at mid-span (the highest sphere top
// within the mould's radius of the vertical axis) before and after it settles.
// Under gravity scaled to g (column::lighten) everything moves sqrt(1 / g) times slower.
// (The clamshell measures at its control ticks: one tick after the turn, not before.)
let settle = PARAMS.settle / col.gravity.sqrt();
wait(0.005);
let lying = query_num("clamshell", "MEAS:HEIG?");
wait(settle);
snapshot();
let settled = query_num("clamshell", "MEAS:HEIG?");
if lying - settled > PARAMS.slump * col.diameter_mm {
    specimen_failed(`the column slumped on the supports: its top at mid-span fell from ${fixed(lying, 2)} to ${fixed(settled, 2)} mm in ${fixed(settle, 3)} s (more than ${PARAMS.slump} of its ${fixed(col.diameter_mm, 1)} mm diameter)`);
    return;
}
log(`the column lies on the supports: its top at mid-span ${fixed(lying, 2)} mm, ${fixed(settled, 2)} mm after ${fixed(settle, 3)} s`);
// Back to SETUP to change fixtures (the column no longer touches the platen), and the
// indenter down to 2 mm above the column's top: moves through air, which the operator makes
// fast. The lying column is calmed meanwhile (the damping that brings a bed to rest while
// it is poured, off since un-moulding), so that it comes to rest and the DEM skips the
// steps of those moves instead of integrating a column that only rocks in place; the
// damping is off again before the indenter comes down onto it at the test's speed.
set_calm(20.0);
command("instron", "FRAM:RET");
query("instron", "*OPC?");
command("instron", "FIXT BEND");
stage("bending");
let depth = col.diameter_mm / 2.0;
column::move_to(turned.top_mm + 2.0);
set_calm(0.0);
let touch = column::approach(PARAMS, turned.top_mm + 2.0);
// Gravity in the test, as a fraction of 9.81 m/s^2 (column::lighten).
mark("test_start", #{ test: "bending", gravity: col.gravity, young_mpa: PARAMS.young });
command("instron", "EXT:ZERO");
command("instron", "TEST:END:CLE");
command("instron", `TEST:END:EXT ${depth}`);
command("instron", `CROS:SPE ${PARAMS.speed}`);
command("instron", "FRAM:UNL");
command("instron", "TEST:STAR");
query("instron", "*OPC?");
let reason = query("instron", "TEST:REAS?");
let reached = query_num("instron", "MEAS:EXT?");
let peak = query_num("instron", "MEAS:PEAK?");
mark("test_end", #{
    test: "bending", instrument: "instron", criterion: "extension",
    target: depth, reached: reached, reason: reason, peak_n: peak,
});
// Hold a few samples after the end, so the recording shows the stopped state.
wait(0.03);
snapshot();
if reason != "END:EXTENSION" {
    throw `bending ended with ${reason} at ${reached} mm instead of ${depth} mm`;
}
log(`indented ${fixed(reached, 3)} mm; peak ${fixed(peak, 5)} N`);
