// Vibration to failure (SPEC section 2): build a column, keep it clamped between the
// platens (its end caps) at its pre-strain, and shake it horizontally on the VG-100 at
// `frequency`; the peak acceleration Gamma starts at `start` and rises by `step` every
// `interval` until the top of the column loses contact with the upper cap. The failure
// Gamma is the level held when contact was lost.
//
// The lab steps every 10 s; a step every `interval` = 10 s / time_scale keeps a run
// affordable (the default 0.5 s is 10 cycles per level at 20 Hz) and is recorded as a
// time-compressed protocol.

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
        speed: #{ value: 600.0, min: 0.001, max: 1000.0, doc: "crosshead speed while pre-straining [mm/min]" },
        touch_load: #{ value: 0.002, min: 0.0, max: 100.0, doc: "load that marks first contact with the packing [N]" },
        mould_speed: #{ value: 50.0, min: 0.01, max: 100.0, doc: "speed of the mould halves when opening [mm/s]" },
        sag_max: #{ value: 0.2, min: 0.01, max: 1.0, doc: "a column stands if, after un-moulding, the platen finds it again within this fraction of its height" },
        stand: #{ value: 0.05, min: 0.0, max: 10.0, doc: "time the column stands free before shaking [s]" },
        clamp: #{ value: 0.0, min: 0.0, max: 1000.0, doc: "load the end caps clamp the column with before it is shaken [N, the lab's; scaled with gravity in the test] (0: as the re-seat left it: the model's column keeps a few mN of a 3 % pre-strain's load once free, about 0.4 N of a 6 % one; 0.15 N at 3 % failed at the same Gamma as 0: docs/specimen.md, Vibration)" },
        frequency: #{ value: 20.0, min: 5.0, max: 2000.0, doc: "shaking frequency [Hz]" },
        start: #{ value: 0.5, min: 0.001, max: 100.0, doc: "first level Gamma [g]" },
        step: #{ value: 0.1, min: 0.0, max: 10.0, doc: "level step dGamma [g]" },
        maximum: #{ value: 6.0, min: 0.001, max: 100.0, doc: "highest level [g]: the test ends there without failure" },
        time_scale: #{ value: 20.0, min: 1.0, max: 1e4, doc: "the lab's 10 s interval over the interval used" },
        ramp: #{ value: 2.0, min: 0.5, max: 1000.0, doc: "cycles of each level change's ramp" },
        debounce: #{ value: 0.15, min: 0.001, max: 60.0, doc: "how long the top must be free to count as lost contact [s]: a few cycles, since a column that only bounces loses contact for part of every cycle" },
        rig: #{ value: "full", choices: ["full", "small"], doc: "rig size: full (50 x 100 mm mould) or small (30 x 60 mm: too narrow for a Z column to stand)" },
        friction: #{ value: 0.5, min: 0.0, max: 2.0, doc: "friction coefficient of the grains (on each other and on the platens)" },
        particles: #{ value: "rigid", choices: ["rigid", "flexible"], doc: "particle model: rigid clumps of spheres, or flexible (each sphere a bead, held in the shape by bonds that bend and twist at the grains' modulus; docs/specimen.md)" },
        young: #{ value: 100.0, min: 1.0, max: 10000.0, doc: "Young's modulus of the grains in the test [MPa]; the DEM step shrinks as 1/sqrt(E)" },
        young_build: #{ value: 10.0, min: 0.0, max: 10000.0, doc: "Young's modulus of the grains while the column is built (pour, pre-strain, un-mould) [MPa] (0: young); stiffened to young, without a kick, once the column stands" },
        trials: #{ value: 1, min: 1, max: 100, doc: "runs, seeds seed, seed + 1, ... (one recording each)" },
    }
}

let interval = 10.0 / PARAMS.time_scale;
if PARAMS.start > PARAMS.maximum {
    throw `start = ${PARAMS.start} g is above maximum = ${PARAMS.maximum} g`;
}
// With a zero step the level is held; plan for ten intervals.
let levels = if PARAMS.step > 0.0 {
    ((PARAMS.maximum - PARAMS.start) / PARAMS.step).floor() + 1.0
} else {
    10.0
};
let p = PARAMS;
p.test_s = levels * interval;
let col = column::build(p);
if !col.standing {
    return;
}
column::clamp(PARAMS, col);
if query("shaker", "MEAS:CONT?") != "1" {
    specimen_failed(`the column no longer touches its top cap after re-seating (${col.lost} particles fell off): there is nothing to shake to failure`);
    return;
}
stage("vibration");
mark("test_start", #{ test: "vibration" });
command("shaker", `SOUR:FREQ ${PARAMS.frequency}`);
command("shaker", `SOUR:LEV ${PARAMS.start}`);
command("shaker", `CONT:RAMP ${PARAMS.ramp}`);
command("shaker", `SCHED:STEP ${PARAMS.step}`);
command("shaker", `SCHED:INT ${interval}`);
command("shaker", `SCHED:MAX ${PARAMS.maximum}`);
command("shaker", "SCHED:STAT ON");
command("shaker", `SCHED:END:DEB ${PARAMS.debounce}`);
command("shaker", "SCHED:END:CONT ON");
mark("schedule", #{
    frequency_hz: PARAMS.frequency, start_g: PARAMS.start, step_g: PARAMS.step,
    interval_s: interval, nominal_interval_s: 10.0,
});
command("shaker", "INIT");
query("shaker", "*OPC?");
let reason = query("shaker", "ABOR:REAS?");
let failure = query_num("shaker", "MEAS:FAIL?");
mark("test_end", #{
    test: "vibration", instrument: "shaker",
    criterion: if reason == "MAXIMUM" { "maximum" } else { "contact" },
    target: 0.0, reason: reason, failure_g: failure,
});
snapshot();
if reason == "CONTACT" {
    log(`failure at Gamma = ${fixed(failure, 2)} g`);
} else if reason == "MAXIMUM" {
    warn(`no failure up to Gamma = ${PARAMS.maximum} g`);
} else {
    throw `the shaker stopped with ${reason} before the column failed`;
}
