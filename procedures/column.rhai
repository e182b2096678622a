// Building a column and nothing else (SPEC section 2): close the clamshell, pour, bring
// the platen down and pre-strain the packing to eps0, open and remove the mould, count
// the particles that fell off. The column is left standing between the platens.

import "column" as column;

fn params() {
    #{
        shape: #{ value: "Z", choices: ["Z", "U", "Z90", "ROD", "SPHERE"], doc: "particle shape" },
        count: #{ value: 190, min: 1, max: 100000, doc: "particles poured" },
        layers: #{ value: 4, min: 1, max: 100, doc: "pours the count is split into" },
        seed: #{ value: 1, min: 0, max: 2000000, doc: "seed of the pours" },
        tilt: #{ value: 20.0, min: 0.0, max: 90.0, doc: "largest tilt of a poured particle from lying flat [deg] (90: any orientation)" },
        eps0: #{ value: 0.03, min: 0.0, max: 0.3, doc: "pre-strain (fraction of the initial height)" },
        speed: #{ value: 600.0, min: 0.001, max: 1000.0, doc: "crosshead speed [mm/min]" },
        touch_load: #{ value: 0.002, min: 0.0, max: 100.0, doc: "load that marks first contact with the packing [N]" },
        mould_speed: #{ value: 50.0, min: 0.01, max: 100.0, doc: "speed of the mould halves when opening [mm/s]" },
        stand: #{ value: 0.05, min: 0.0, max: 10.0, doc: "time the column stands free at the end [s]" },
        rig: #{ value: "small", choices: ["small", "full"], doc: "rig size" },
        young: #{ value: 10.0, min: 1.0, max: 10000.0, doc: "Young's modulus of the grains [MPa]; the DEM step shrinks as 1/sqrt(E)" },
        trials: #{ value: 1, min: 1, max: 100, doc: "runs, seeds seed, seed + 1, ... (one recording each)" },
    }
}

plan(1.0);
let col = column::build(PARAMS);
log(`column: ${fixed(col.height_mm, 2)} mm high, ${fixed(col.diameter_mm, 1)} mm across, ${col.lost} particles lost`);
