// Building a column (SPEC section 2): close the clamshell, pour the particles in, bring
// the Instron's platen down onto the packing, compress it to the pre-strain eps0 (strain =
// axial displacement / initial height), open and remove the mould, count the particles
// that fall off, and re-seat the platen on the column as an operator does.
//
// Every function takes the procedure's PARAMS map; the keys it reads are listed with each.
//
// Two ways to pour (`pour`): "stream", the lab's way (the particles leave the hopper one
// after another at `rate` a second and fall `drop` mm onto the pile, the outlet following
// the pile up, until the mould is full or `count` are in), and "cloud" (`count` particles
// placed at random above the fill in `layers` pours, each falling as one cloud). `tilt`
// limits how far a poured particle may tilt from lying flat (90: any orientation). `count`
// 0 fills the mould to its height. `young`, the grains' Young's modulus in the test [MPa]
// (the DEM step shrinks as 1/sqrt(E)); `young_build`, if set, is the modulus while the
// column is built: the runner builds the rig with it, and the grains are stiffened to
// `young` once the column stands, the change ramped so that it kicks nothing, before the
// test zeroes its strain. Building soft and testing stiff pays the small step only while
// the column carries load. On the small rig (30 mm mould) no setting tried
// makes a Z column that stands once the mould is gone (see RigParams::small in
// src/lab/rig.rs): it is too narrow for the particles to entangle.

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

/// Roughly how many particles fill the mould (a packing of a fifth of the mould's volume
/// by the real particle's), or PARAMS.count: for the progress bar's plan.
fn expected_count(p) {
    if p.count > 0 { return p.count; }
    let r = rig();
    let mould = 0.25 * 3.14159 * r.mould_diameter_mm * r.mould_diameter_mm * r.mould_height_mm;
    let particle = 0.25 * 3.14159 * r.d_mm * r.d_mm * 22.0 * r.d_mm;
    (0.2 * mould / particle).to_int()
}

/// Simulated time the pour steps [s] (roughly, for `plan`): the stream, the last particles'
/// fall, the settling.
fn pour_s(p) {
    if p.pour == "stream" { expected_count(p) / p.rate + 0.2 } else { 0.3 * p.layers }
}

/// Simulated time the column's stages after the pour step [s] (roughly, for `plan`): the
/// approach and the calming of the bed, the pre-strain at `speed`, the mould opening, the
/// stand until the column rests, the re-seat.
fn after_pour_s(p, height_mm) {
    0.3 + p.eps0 * height_mm / (p.speed / 60.0) + 10.0 / p.mould_speed + 0.5
}

/// Moves the crosshead at its top speed to `z_mm` (absolute) and waits for it.
fn move_to(z_mm) {
    command("instron", "CROS:SPE 1000");
    command("instron", `CROS:MOVE:ABS ${z_mm}`);
    query("instron", "*OPC?");
}

/// Pours a stream until the mould is full (or PARAMS.count particles are in): keys `rate`,
/// `drop`, `count`, `seed`. The stream stops when the pile reaches the mould's top; a pile
/// that settles below it is topped up (at most three times), as an operator tops up a mould.
fn stream(p, full_mm) {
    require(p, ["rate", "drop", "count", "seed"]);
    // The outlet rises with the pile to the mould's top plus the drop; the particles enter
    // up to a particle's reach above it, and a few more land once the level is reached.
    move_to(full_mm + p.drop + 30.0);
    let left = if p.count == 0 { 100000 } else { p.count };
    for round in 0..4 {
        command("clamshell", `POUR:METH STR;RATE ${p.rate};DROP ${p.drop} MM;LEV ${full_mm} MM;COUN ${left};SEED ${p.seed * 1000 + round}`);
        let before = query_num("clamshell", "MEAS:COUN?").to_int();
        command("clamshell", "POUR:STAR");
        query("clamshell", "*OPC?");
        check("clamshell");
        let state = query("clamshell", "POUR:STAT?");
        if state != "SETTLED" {
            throw `the stream did not settle (POUR:STAT? ${state})`;
        }
        let n = query_num("clamshell", "MEAS:COUN?").to_int();
        let fill = query_num("clamshell", "MEAS:HEIG?");
        log(`${if round == 0 { "poured" } else { "topped up with" }} a stream of ${n - before} ${p.shape} at ${p.rate}/s from ${p.drop} mm: fill ${fixed(fill, 2)} mm`);
        left -= n - before;
        if fill >= full_mm || left <= 0 { break; }
    }
}

/// Pours PARAMS.count particles (0: pours of 150 until the mould is full) in PARAMS.layers
/// pours, each placed at once in the space between the fill and the platen: keys `count`,
/// `layers`.
fn cloud(p, full_mm) {
    require(p, ["count", "layers"]);
    let platen = query_num("instron", "CROS:POS?");
    let left = if p.count == 0 { 100000 } else { p.count };
    let layers = if p.count == 0 { 100 } else { p.layers };
    command("clamshell", "POUR:METH CLO");
    for k in 0..layers {
        let n = if p.count == 0 { 150 } else { left / (layers - k) };
        let fill = query_num("clamshell", "MEAS:HEIG?");
        if n < 1 || fill >= full_mm { break; }
        // The hopper region holds the particles' centres: it ends half a particle (12 mm)
        // below the platen, and is at least 30 mm high (the crosshead goes up if need be).
        if platen < fill + 42.0 {
            platen = fill + 42.0;
            move_to(platen);
        }
        let room = platen - fill - 12.0;
        command("clamshell", `POUR:COUN ${n};SEED ${p.seed * 1000 + k};HEIG ${room} MM`);
        command("clamshell", "POUR:STAR");
        query("clamshell", "*OPC?");
        check("clamshell");
        let state = query("clamshell", "POUR:STAT?");
        if state != "SETTLED" {
            throw `pour ${k + 1} did not settle (POUR:STAT? ${state})`;
        }
        left -= n;
        log(`pour ${k + 1}: ${n} ${p.shape}, fill ${fixed(query_num("clamshell", "MEAS:HEIG?"), 2)} mm`);
    }
}

/// Pours by PARAMS.pour ("stream" or "cloud") into the closed mould: keys `shape`, `seed`,
/// `tilt`, `pour` and the method's. Returns the fill height [mm].
fn pour(p) {
    require(p, ["shape", "seed", "tilt", "pour"]);
    stage("pour");
    command("clamshell", "MOUL:CLOS");
    command("clamshell", `POUR:SHAP ${p.shape};TILT ${p.tilt};SEED ${p.seed}`);
    let full = rig().mould_height_mm;
    if p.pour == "stream" {
        stream(p, full);
    } else if p.pour == "cloud" {
        cloud(p, full);
    } else {
        throw `pour = ${p.pour}: the pour is "stream" or "cloud"`;
    }
    let height = query_num("clamshell", "MEAS:HEIG?");
    let count = query_num("clamshell", "MEAS:COUN?").to_int();
    mark("pour", #{ shape: p.shape, count: count, seed: p.seed, height_mm: height, method: p.pour });
    snapshot();
    if "test_s" in p {
        plan_rest(p, after_pour_s(p, height));
    }
    height
}

/// Brings the mounted fixture down at PARAMS.speed [mm/min] from `above_mm` (an absolute
/// crosshead position) until the load reaches PARAMS.touch_load [N]; returns the crosshead
/// position at contact [mm]. The frame ends STOPPED, holding there.
fn approach(p, above_mm) {
    require(p, ["speed", "touch_load"]);
    move_to(above_mm);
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
/// Returns #{ height_mm, diameter_mm, fill_mm, count }: the column's height at first
/// contact (its initial height), its diameter, the fill and the particles poured.
fn prestrain(p) {
    require(p, ["eps0"]);
    let fill = pour(p);
    stage("pre-strain");
    let diameter = rig().mould_diameter_mm;
    let height = approach(p, fill + 2.0);
    // The lab's columns are twice as high as they are wide; a fill a few per cent short of
    // the mould's top is a full mould.
    if height < 1.8 * diameter {
        warn(`the column is ${fixed(height, 2)} mm high and ${fixed(diameter, 2)} mm across: an aspect ratio below 1.8, short of the lab's 2:1 (pour more particles)`);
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
    #{ height_mm: height, diameter_mm: diameter, fill_mm: fill, count: query_num("clamshell", "MEAS:COUN?").to_int() }
}

/// Opens the mould at PARAMS.mould_speed [mm/s], removes it, lets the column stand for
/// PARAMS.stand [s], counts the particles lost, and re-seats the platen: if the column has
/// settled away from it, the platen comes down at PARAMS.speed until it carries
/// PARAMS.touch_load again, at most PARAMS.sag_max of the column's height (default 0.2).
/// Standing is measured, not guessed: the column stands when the platen finds it again
/// within that travel, fewer than half the particles fell off, and fewer than a fifth lie
/// outside the mould's radius (a column that bulges or leans over is not standing). Marks
/// `unmould` with the count lost, the count outside the radius (`spread`), `standing`, the
/// sag (how far the platen came down to re-seat) and the column's height. `column` is what
/// `prestrain` returned. Returns #{ lost, spread, standing, sag_mm, height_mm }.
fn unmould(p, column) {
    require(p, ["mould_speed", "stand", "speed", "touch_load"]);
    stage("un-mould");
    // Whether the column stands is judged without the damping that brings a calm bed to
    // rest sooner (it would slow a column starting to topple).
    set_calm(0.0);
    command("clamshell", `MOUL:SPE ${p.mould_speed}`);
    command("clamshell", "MOUL:OPEN");
    query("clamshell", "*OPC?");
    command("clamshell", "MOUL:REM");
    wait(p.stand);
    let lost = query_num("clamshell", "MEAS:LOST?").to_int();
    let top = query_num("instron", "CROS:POS?");
    let touching = query("instron", "MEAS:CONT?") == "1" && query_num("instron", "MEAS:LOAD?") >= p.touch_load;
    let seated = top;
    let found = touching;
    if !touching {
        stage("re-seat");
        let travel = (if "sag_max" in p { p.sag_max } else { 0.2 }) * column.height_mm;
        found = reseat(p, travel) == "END:LOAD";
        seated = query_num("instron", "CROS:POS?");
    }
    let sag = top - seated;
    let spread = count_beyond(0.5 * column.diameter_mm);
    let standing = found && lost * 2 < column.count && spread * 5 < column.count;
    mark("unmould", #{ lost: lost, spread: spread, standing: standing, touching: touching, sag_mm: sag, height_mm: seated });
    log(`un-moulded: ${lost} particles fell off, ${spread} lie outside the mould's radius; ${if touching { "the platen still carries the column" } else if found { `re-seated ${fixed(sag, 3)} mm lower` } else { "the platen found no column" }}`);
    snapshot();
    #{ lost: lost, spread: spread, standing: standing, sag_mm: sag, height_mm: seated, found: found }
}

/// The cost per simulated second of the test after the build, in units of the build's
/// (for `plan`): the step shrinks by sqrt(young / young_build), and a step of flexible
/// particles costs about 2.4 times a rigid one's (1.2 against 0.5 ms for the default
/// column's 22,800 spheres on 2 cores, `granlab bench --scene z-1000 --flexible`).
fn test_cost(p) {
    let cost = if "young_build" in p && p.young_build > 0.0 && "young" in p {
        (p.young / p.young_build).sqrt()
    } else {
        1.0
    };
    if "particles" in p && p.particles == "flexible" { cost * 2.4 } else { cost }
}

/// Simulated time the test's preparation steps on its grain once the column stands [s]
/// (roughly, for `plan`): the stiffening, and with flexible particles the lightening and
/// the settling under the new weight (about 0.3 s on the default column), the re-seat.
fn prepare_s(p) {
    if "particles" in p && p.particles == "flexible" { 0.45 } else { 0.1 }
}

/// The plan from here: `build_s` more of the build, then the test at its cost.
fn plan_rest(p, build_s) {
    plan([[build_s, 1.0], [prepare_s(p) + p.test_s, test_cost(p)]]);
}

/// The whole column: pour, pre-strain, un-mould, re-seat; `p.test_s`, if given, is the
/// simulated time the test after it will step [s], for the progress bar's plan. Returns the pre-strain's map with
/// `lost`, `standing`, `sag_mm`, `seated_mm` (the column's height once re-seated) and
/// `settled_mm` (how far a flexible column's top sank before the platen re-seated on it) and
/// `gravity` (the test's, a fraction of 9.81 m/s^2: `lighten`; set if it stands). A
/// column that does not stand is reported as a failed specimen (`specimen_failed`); the
/// caller then ends.
fn build(p) {
    if "test_s" in p {
        plan_rest(p, pour_s(p) + after_pour_s(p, rig().mould_height_mm));
    }
    let column = prestrain(p);
    let free = unmould(p, column);
    column.lost = free.lost;
    column.standing = free.standing;
    column.sag_mm = free.sag_mm;
    column.seated_mm = free.height_mm;
    column.spread = free.spread;
    if free.standing {
        let stiffened = stiffen(p, column);
        column.settled_mm = stiffened.settled_mm;
        column.gravity = stiffened.gravity;
    } else {
        let platen = if free.found {
            `found it ${fixed(free.sag_mm, 2)} mm lower`
        } else {
            `came down ${fixed(free.sag_mm, 2)} mm without finding it`
        };
        specimen_failed(`the column collapsed when the mould came off: ${free.lost} of ${column.count} particles fell off, ${free.spread} lie outside the mould's radius, the platen ${platen}`);
    }
    column
}

/// Stiffens the grains from PARAMS.young_build to PARAMS.young (if they differ) on the
/// standing column, over 50 ms so that the change injects no energy (`set_young`), and
/// makes the particles flexible (PARAMS.particles "flexible"). The platen is lifted 1 mm
/// clear first, so that the column, whose contacts relax as the grains stiffen, expands
/// freely instead of pressing on it (held in place, it would start the test preloaded, its
/// largest overlap 0.03 r higher at every strain), and then re-seated at PARAMS.speed to
/// PARAMS.touch_load. A flexible column sags under its own weight (its particles bend):
/// the platen waits until the column's top has come to rest before it re-seats, at most
/// PARAMS.sag_max of the column's height (`column` is what `prestrain` returned). Returns
/// #{ settled_mm, gravity }: how far the top sank while it waited [mm] (0 for rigid
/// particles) and the gravity of the test (`lighten`).
fn stiffen(p, column) {
    let flexible = "particles" in p && p.particles == "flexible";
    let soft = !("young_build" in p) || p.young_build <= 0.0 || p.young_build == p.young;
    if soft && !flexible {
        return #{ settled_mm: 0.0, gravity: 1.0 };
    }
    let top = query_num("instron", "CROS:POS?");
    command("instron", "TEST:END:CLE");
    command("instron", "CROS:DIR UP");
    command("instron", `TEST:END:EXT ${query_num("instron", "MEAS:EXT?") - 1.0}`);
    command("instron", "CROS:SPE 1000");
    command("instron", "FRAM:UNL");
    command("instron", "TEST:STAR");
    query("instron", "*OPC?");
    command("instron", "CROS:DIR DOWN");
    if !soft {
        let stiffened = set_young(p.young);
        log(`grains stiffened from ${p.young_build} to ${p.young} MPa over 50 ms: kinetic energy ${fixed(stiffened.ke_before_uj, 4)} uJ before, at most ${fixed(stiffened.ke_peak_uj, 4)} uJ while stiffening (${fixed(stiffened.energy_uj, 4)} uJ of elastic energy added in steps as the contacts stood); step ${fixed(stiffened.dt_us, 3)} us`);
    }
    let sank = 0.0;
    let gravity = 1.0;
    let travel = 3.0;
    if "test_s" in p {
        // From here on the steps are the test's.
        plan([[prepare_s(p) + p.test_s, test_cost(p)]]);
    }
    if flexible {
        gravity = lighten(p);
        bend(p);
        sank = settle_top(2.0);
        travel = p.sag_max * column.height_mm;
    }
    let reason = reseat(p, travel);
    if reason != "END:LOAD" {
        throw `re-seating on the stiffened column: the platen came ${fixed(travel, 2)} mm down without finding it (TEST:REAS? ${reason})`;
    }
    log(`re-seated on the stiffened column ${fixed(top - query_num("instron", "CROS:POS?"), 3)} mm below where it was`);
    #{ settled_mm: sank, gravity: gravity }
}

/// Scales gravity by PARAMS.young / PARAMS.young_lab (if `young_lab` is given and larger),
/// in ten steps over 50 ms: the soft model's weight is then in the lab's proportion to its
/// stiffness. In a quasi-static packing of Hertz contacts, Coulomb friction and elastic
/// particles, the state depends on the loads only through sigma / E: grains s times softer
/// than the lab's under s times less gravity stand and deform as the lab's do, every stress
/// s times smaller (the test's stresses times young_lab / young are the lab's). Under the
/// full weight, flexible particles at 100 MPa bend 13 times more than the lab's 1260 MPa
/// resin and a column of them sinks and spreads (docs/specimen.md). Returns the fraction.
fn lighten(p) {
    if !("young_lab" in p) || p.young_lab <= p.young {
        return 1.0;
    }
    let g = p.young / p.young_lab;
    for k in 1..11 {
        set_gravity(1.0 + (g - 1.0) * k / 10.0);
        wait(0.005);
    }
    log(`gravity scaled to ${fixed(g, 4)} g (${p.young} MPa grains for the lab's ${p.young_lab} MPa): stresses times ${fixed(1.0 / g, 2)} are the lab's`);
    g
}

/// Waits, at most `max_s` seconds, until the column's top (the clamshell's MEAS:HEIG?, the
/// highest sphere top within the mould's radius) has moved less than 0.02 mm in each of two
/// successive 50 ms: until the column has stopped settling. Returns how far it sank [mm].
fn settle_top(max_s) {
    let start = query_num("clamshell", "MEAS:HEIG?");
    let last = start;
    let still = 0;
    let waited = 0.0;
    while waited < max_s && still < 2 {
        wait(0.05);
        waited += 0.05;
        let now = query_num("clamshell", "MEAS:HEIG?");
        still = if (now - last).abs() < 0.02 { still + 1 } else { 0 };
        last = now;
    }
    let sank = start - last;
    if still < 2 {
        warn(`the column's top was still moving after ${fixed(max_s, 2)} s (it sank ${fixed(sank, 3)} mm)`);
    }
    log(`the column settled ${fixed(sank, 3)} mm in ${fixed(waited, 2)} s`);
    sank
}

/// Makes the particles flexible (PARAMS.particles "flexible"): each sphere a bead, held in
/// the particle's shape by bonds that bend at the grains' modulus (`make_flexible`; nothing
/// moves, every contact carries on). They are poured and stand rigid, as printed particles,
/// a hundred times stiffer than the soft grains, hardly bend under the column's weight; at
/// the soft modulus of the pour a flexible particle would bend under it a hundred times
/// more than a real one (a bend goes as F / E, a contact's overlap only as (F / E)^(2/3)),
/// and a flexible pour packs 1.7 times denser than a rigid one (docs/specimen.md). Under the
/// test's load both scale alike: the column's strain at a given load over E is that of the
/// real one.
fn bend(p) {
    let n = make_flexible();
    log(`${n} particles made flexible (beads held by bonds at ${p.young} MPa) for the test`);
}

/// Brings the platen down at PARAMS.speed until it carries PARAMS.touch_load, at most
/// `travel_mm` further; returns TEST:REAS? (END:LOAD when it found the column).
fn reseat(p, travel_mm) {
    press(p, p.touch_load, travel_mm)
}

/// Clamps the standing column between the platen and the floor (the end caps of bending
/// and vibration) with PARAMS.clamp [N, the lab's] times the test's gravity (`column`'s
/// `gravity`, from `lighten`: the clamp bears on the column in the lab's proportion to its
/// weight). The caps hold a column "at its pre-strain" in the lab; the model's column,
/// soft while built, keeps a few mN of a 3 % pre-strain's load once the mould is off (and
/// lying on the supports it slumps within 0.1 s, clamped to 1 N or not), about 0.4 N of
/// a 6 % one (and it lies there as a beam; docs/specimen.md, Bending). The
/// platen comes down at PARAMS.speed until the load is reached, at most PARAMS.sag_max of
/// the column's height. Returns how far it pressed [mm].
fn clamp(p, column) {
    let load = p.clamp * column.gravity;
    if load <= p.touch_load {
        return 0.0;
    }
    let start = query_num("instron", "CROS:POS?");
    let reason = press(p, load, p.sag_max * column.height_mm);
    if reason != "END:LOAD" {
        throw `clamping the column to ${fixed(load, 4)} N: the platen came ${fixed(p.sag_max * column.height_mm, 2)} mm down without reaching it (TEST:REAS? ${reason})`;
    }
    let pressed = start - query_num("instron", "CROS:POS?");
    log(`clamped the column at ${fixed(load, 4)} N (${p.clamp} N in the lab's proportion to its weight): pressed ${fixed(pressed, 3)} mm`);
    pressed
}

/// Brings the platen down at PARAMS.speed until it carries `load` [N], at most `travel_mm`
/// further; returns TEST:REAS? (END:LOAD when it got there).
fn press(p, load, travel_mm) {
    command("instron", "TEST:END:CLE");
    command("instron", `TEST:END:LOAD ${load}`);
    command("instron", `TEST:END:EXT ${query_num("instron", "MEAS:EXT?") + travel_mm}`);
    command("instron", `CROS:SPE ${p.speed}`);
    command("instron", "FRAM:UNL");
    command("instron", "TEST:STAR");
    query("instron", "*OPC?");
    query("instron", "TEST:REAS?")
}
