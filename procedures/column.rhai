// Building a column and nothing else (SPEC section 2): close the clamshell, pour, bring
// the platen down and pre-strain the packing to eps0, open and remove the mould, count
// the particles that fell off. The column is left standing between the platens.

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
        speed: #{ value: 600.0, min: 0.001, max: 1000.0, doc: "crosshead speed [mm/min]" },
        touch_load: #{ value: 0.002, min: 0.0, max: 100.0, doc: "load that marks first contact with the packing [N]" },
        mould_speed: #{ value: 50.0, min: 0.01, max: 100.0, doc: "speed of the mould halves when opening [mm/s]" },
        sag_max: #{ value: 0.2, min: 0.01, max: 1.0, doc: "a column stands if, after un-moulding, the platen finds it again within this fraction of its height" },
        stand: #{ value: 0.3, min: 0.0, max: 10.0, doc: "time the column stands free once the mould is off, before the particles lost are counted [s]" },
        rig: #{ value: "full", choices: ["full", "small"], doc: "rig size: full (50 x 100 mm mould) or small (30 x 60 mm: too narrow for a Z column to stand)" },
        friction: #{ value: 0.5, min: 0.0, max: 2.0, doc: "friction coefficient of the grains (on each other and on the platens)" },
        particles: #{ value: "rigid", choices: ["rigid", "flexible"], doc: "particle model: rigid clumps of spheres, or flexible (each sphere a bead, held in the shape by bonds that bend and twist at the grains' modulus; docs/specimen.md)" },
        young: #{ value: 10.0, min: 1.0, max: 10000.0, doc: "Young's modulus of the grains in the test [MPa]; the DEM step shrinks as 1/sqrt(E)" },
        young_build: #{ value: 0.0, min: 0.0, max: 10000.0, doc: "Young's modulus of the grains while the column is built (pour, pre-strain, un-mould) [MPa] (0: young); stiffened to young, without a kick, once the column stands" },
        trials: #{ value: 1, min: 1, max: 100, doc: "runs, seeds seed, seed + 1, ... (one recording each)" },
    }
}

let p = PARAMS;
p.test_s = PARAMS.stand;
let col = column::build(p);
log(`column: ${fixed(col.height_mm, 2)} mm high, ${fixed(col.diameter_mm, 1)} mm across, ${col.lost} particles lost`);
