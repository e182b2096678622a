// Building a column (SPEC section 2): close the clamshell, pour the particles in layers
// (each settled under gravity), bring the Instron's platen down onto the packing,
// compress it to the pre-strain eps0 (strain = axial displacement / initial height),
// then open and remove the mould and count the particles that fall off.
//
// Every function takes the procedure's PARAMS map; the keys it reads are listed with each.
// Two parameters shape the packing: `tilt` (POUR:TILT, how far a poured particle may tilt
// from lying flat; 90 = any orientation) and `young`, the grains' Young's modulus [MPa],
// which the runner builds the rig with (the DEM step shrinks as 1/sqrt(E)). On the small rig
// no setting tried makes a Z column that stands once the mould is gone (see
// RigParams::small in src/lab/rig.rs): bending and vibration then stop after un-moulding.

/// Ends the script unless the map `p` has every key in `keys`.
fn require(p, keys) {
    let missing = [];
    for k in keys {
        if !(k in p) { missing.push(k); }
    }
    if missing.len() > 0 {
        throw `the parameters lack ${missing}; they have ${p.keys()}`;
    }
}

/// Pours PARAMS.count particles of PARAMS.shape in PARAMS.layers pours (pour k seeded with
/// 1000 PARAMS.seed + k), each into the space between the packing and the platen, each
/// particle tilted at most PARAMS.tilt [deg] from lying flat (90: any orientation). Returns
/// the fill height [mm].
fn pour(p) {
    require(p, ["shape", "count", "layers", "seed", "tilt"]);
    stage("pour");
    command("clamshell", "MOUL:CLOS");
    command("clamshell", `POUR:SHAP ${p.shape};TILT ${p.tilt}`);
    let platen = query_num("instron", "CROS:POS?");
    let left = p.count;
    for k in 0..p.layers {
        let n = left / (p.layers - k);
        if n < 1 { break; }
        let fill = query_num("clamshell", "MEAS:HEIG?");
        // The hopper region holds the particles' centres: it ends half a particle (12 mm)
        // below the platen, and is at least 30 mm high (the crosshead goes up if need be).
        if platen < fill + 42.0 {
            platen = fill + 42.0;
            command("instron", "CROS:SPE 1000");
            command("instron", `CROS:MOVE:ABS ${platen}`);
            query("instron", "*OPC?");
        }
        let room = platen - fill - 12.0;
        command("clamshell", `POUR:COUN ${n}`);
        command("clamshell", `POUR:SEED ${p.seed * 1000 + k}`);
        command("clamshell", `POUR:HEIG ${room} MM`);
        command("clamshell", "POUR:STAR");
        query("clamshell", "*OPC?");
        let state = query("clamshell", "POUR:STAT?");
        if state != "SETTLED" {
            throw `pour ${k + 1} of ${p.layers} did not settle (POUR:STAT? ${state})`;
        }
        left -= n;
        log(`pour ${k + 1} of ${p.layers}: ${n} ${p.shape}, fill ${fixed(query_num("clamshell", "MEAS:HEIG?"), 2)} mm`);
    }
    let height = query_num("clamshell", "MEAS:HEIG?");
    mark("pour", #{ shape: p.shape, count: p.count, seed: p.seed, height_mm: height });
    snapshot();
    height
}

/// Brings the mounted fixture down at PARAMS.speed [mm/min] from `above_mm` (an absolute
/// crosshead position) until the load reaches PARAMS.touch_load [N]; returns the crosshead
/// position at contact [mm]. The frame ends STOPPED, holding there.
fn approach(p, above_mm) {
    require(p, ["speed", "touch_load"]);
    command("instron", "CROS:SPE 1000");
    command("instron", `CROS:MOVE:ABS ${above_mm}`);
    query("instron", "*OPC?");
    command("instron", "LCEL:BAL");
    command("instron", "TEST:END:CLE");
    command("instron", `TEST:END:LOAD ${p.touch_load}`);
    command("instron", `CROS:SPE ${p.speed}`);
    command("instron", "FRAM:UNL");
    command("instron", "TEST:STAR");
    query("instron", "*OPC?");
    let reason = query("instron", "TEST:REAS?");
    if reason != "END:LOAD" {
        throw `approach: the fixture found nothing to touch (TEST:REAS? ${reason})`;
    }
    query_num("instron", "CROS:POS?")
}

/// Pours, then compresses the packing to PARAMS.eps0 with the platen and holds it there.
/// Returns #{ height_mm, diameter_mm, fill_mm }: the column's height at first contact
/// (its initial height) and its diameter.
fn prestrain(p) {
    require(p, ["eps0"]);
    let fill = pour(p);
    stage("pre-strain");
    let diameter = rig().mould_diameter_mm;
    let height = approach(p, fill + 2.0);
    if height < 2.0 * diameter {
        warn(`the column is ${fixed(height, 2)} mm high and ${fixed(diameter, 2)} mm across: an aspect ratio below 2:1 (pour more particles)`);
    }
    command("instron", "EXT:ZERO");
    command("instron", `GAUG:LENG ${height}`);
    command("instron", `SPEC:DIAM ${diameter}`);
    command("instron", "TEST:END:CLE");
    command("instron", `TEST:END:STR ${p.eps0 * 100.0}`);
    command("instron", "FRAM:UNL");
    command("instron", "TEST:STAR");
    query("instron", "*OPC?");
    let reason = query("instron", "TEST:REAS?");
    if reason != "END:STRAIN" {
        throw `pre-strain: the test ended with ${reason} before the strain reached ${p.eps0}`;
    }
    let extension = query_num("instron", "MEAS:EXT?");
    mark("prestrain", #{ target: p.eps0, height_mm: height, extension_mm: extension });
    snapshot();
    log(`pre-strained to ${fixed(extension / height, 4)} (${fixed(extension, 3)} mm of ${fixed(height, 3)} mm)`);
    #{ height_mm: height, diameter_mm: diameter, fill_mm: fill }
}

/// Opens the mould at PARAMS.mould_speed [mm/s], removes it, lets the column stand for
/// PARAMS.stand [s], counts the particles lost and checks that the column still touches
/// the platen (marked `standing`). Returns the count.
fn unmould(p) {
    require(p, ["mould_speed", "stand"]);
    stage("un-mould");
    command("clamshell", `MOUL:SPE ${p.mould_speed}`);
    command("clamshell", "MOUL:OPEN");
    query("clamshell", "*OPC?");
    command("clamshell", "MOUL:REM");
    wait(p.stand);
    let lost = query_num("clamshell", "MEAS:LOST?").to_int();
    let standing = query("instron", "MEAS:CONT?") == "1";
    mark("unmould", #{ lost: lost, standing: standing });
    log(`un-moulded: ${lost} particles fell off`);
    if !standing {
        warn("the column no longer touches the platen: it collapsed when the mould came off");
    }
    snapshot();
    lost
}

/// The whole column: pour, pre-strain, un-mould. Returns the pre-strain's map with `lost`.
fn build(p) {
    let column = prestrain(p);
    column.lost = unmould(p);
    column
}
