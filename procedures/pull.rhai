// Pull test (SPEC section 2): pour an aggregate into the closed mould, lay a hook particle
// on it on a wire to the crosshead, pour a thin stream (`cover`) over it so that it lies in
// the top layer, and pull it out at a constant speed. The result is the size of the
// entangled cluster lifted: the particles whose centre ends up above the bed. A hook laid
// on top of a poured bed, not covered (`cover=0`), hooks nothing and comes out alone.

fn params() {
    #{
        shape: #{ value: "Z", choices: ["Z", "U", "Z90", "ROD", "SPHERE"], doc: "particle shape of the bed" },
        hook: #{ value: "Z", choices: ["Z", "U", "Z90", "ROD", "SPHERE"], doc: "shape of the hook particle" },
        pour: #{ value: "stream", choices: ["stream", "cloud"], doc: "how the bed is poured: a stream from the hopper (the lab's way) or clouds placed at random" },
        count: #{ value: 300, min: 0, max: 100000, doc: "particles poured (0: until the mould is full)" },
        rate: #{ value: 2000.0, min: 1.0, max: 100000.0, doc: "particles a second the stream pours" },
        drop: #{ value: 30.0, min: 1.0, max: 500.0, doc: "height the stream's particles fall onto the pile [mm]" },
        layers: #{ value: 2, min: 1, max: 100, doc: "pours a cloud pour of `count` particles is split into" },
        seed: #{ value: 1, min: 0, max: 2000000, doc: "seed of the pour" },
        tilt: #{ value: 20.0, min: 0.0, max: 90.0, doc: "largest tilt of a poured particle from lying flat [deg] (90: any orientation)" },
        wire: #{ value: 200.0, min: 0.001, max: 1e6, doc: "the wire's stiffness [N/m]" },
        settle: #{ value: 0.1, min: 0.0, max: 10.0, doc: "time the hook settles into the bed [s]" },
        cover: #{ value: 60, min: 0, max: 100000, doc: "particles poured over the hook once it lies on the bed, as a stream (0: the hook lies on top)" },
        lift: #{ value: 30.0, min: 1.0, max: 500.0, doc: "how far the hook is pulled up [mm]" },
        speed: #{ value: 600.0, min: 0.001, max: 1000.0, doc: "crosshead speed [mm/min]" },
        rig: #{ value: "full", choices: ["full", "small"], doc: "rig size: full (50 x 100 mm mould) or small (30 x 60 mm)" },
        friction: #{ value: 0.5, min: 0.0, max: 2.0, doc: "friction coefficient of the grains (on each other and on the platens)" },
        particles: #{ value: "rigid", choices: ["rigid", "flexible"], doc: "particle model: rigid clumps of spheres, or flexible (each sphere a bead, held in the shape by bonds that bend and twist at the grains' modulus; docs/specimen.md)" },
        young: #{ value: 10.0, min: 1.0, max: 10000.0, doc: "Young's modulus of the grains in the test [MPa]; the DEM step shrinks as 1/sqrt(E)" },
        young_build: #{ value: 0.0, min: 0.0, max: 10000.0, doc: "Young's modulus of the grains while the column is built (pour, pre-strain, un-mould) [MPa] (0: young); stiffened to young, without a kick, once the column stands" },
        trials: #{ value: 1, min: 1, max: 100, doc: "runs, seeds seed, seed + 1, ... (one recording each)" },
    }
}

import "column" as column;

plan(1.0 + PARAMS.lift / (PARAMS.speed / 60.0));
column::pour(PARAMS);
stage("place the hook");
// The cover's stream needs the crosshead (the wire's anchor) clear above the mould: it goes
// up before the hook is tied.
if PARAMS.cover > 0 {
    column::move_to(rig().mould_height_mm + PARAMS.drop + 30.0);
}
let hook = place_hook(PARAMS.hook, PARAMS.wire);
log(`hook laid at ${fixed(hook.z_mm, 2)} mm on a bed ${fixed(hook.bed_top_mm, 2)} mm high`);
wait(PARAMS.settle);
// The hook in the top layer: a stream of `cover` particles poured over it.
let bed_top = hook.bed_top_mm;
if PARAMS.cover > 0 {
    stage("cover the hook");
    command("clamshell", `POUR:METH STR;RATE ${PARAMS.rate};DROP ${PARAMS.drop} MM;LEV ${rig().mould_height_mm} MM;COUN ${PARAMS.cover};SEED ${PARAMS.seed * 1000 + 999}`);
    let before = query_num("clamshell", "MEAS:COUN?").to_int();
    command("clamshell", "POUR:STAR");
    query("clamshell", "*OPC?");
    check("clamshell");
    let state = query("clamshell", "POUR:STAT?");
    if state != "SETTLED" {
        throw `the cover did not settle (POUR:STAT? ${state})`;
    }
    bed_top = query_num("clamshell", "MEAS:HEIG?");
    log(`covered the hook with ${query_num("clamshell", "MEAS:COUN?").to_int() - before} ${PARAMS.shape}: bed ${fixed(bed_top, 2)} mm high`);
}
snapshot();
command("instron", "FIXT HOOK");
command("instron", "LCEL:BAL");
command("instron", "EXT:ZERO");
stage("pull");
// The hook's particle and the bed's top, for the report's cluster.
mark("test_start", #{ test: "pull", hook: hook.particle, bed_top_mm: bed_top });
command("instron", "TEST:END:CLE");
command("instron", `TEST:END:EXT ${PARAMS.lift}`);
command("instron", `CROS:SPE ${PARAMS.speed}`);
command("instron", "FRAM:UNL");
command("instron", "TEST:STAR");
query("instron", "*OPC?");
let reason = query("instron", "TEST:REAS?");
let reached = query_num("instron", "MEAS:EXT?");
let peak = query_num("instron", "MEAS:PEAK?");
let lifted = count_above(bed_top + 2.0);
mark("test_end", #{
    test: "pull", instrument: "instron", criterion: "extension",
    target: PARAMS.lift, reached: reached, reason: reason, peak_n: peak, lifted: lifted,
});
// Hold a few samples after the end, so the recording shows the stopped state.
wait(0.03);
snapshot();
if reason != "END:EXTENSION" {
    throw `the pull ended with ${reason} at ${reached} mm instead of ${PARAMS.lift} mm`;
}
log(`pulled ${fixed(reached, 3)} mm; peak ${fixed(peak, 5)} N; ${lifted} particles lifted above the bed (the hook included)`);
