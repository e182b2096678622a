//! Reports on constructed recordings whose answers are known, written through the same
//! recorder a run uses and read back by `granlab report`'s loader:
//!
//! - the Instron's telemetry follows an exact quadratic sigma = c0 + c1 eps + c2 eps^2 (in
//!   the instrument's units, % and kPa): the report's fit gives c1 and c2 back;
//! - the snapshot's rods all stand vertical: P(|cos theta|) is all in the last bin and the
//!   nematic order S is 1;
//! - four particle-particle contacts carry normal forces 1, 1, 1 and 5 N: mean 2 N, weak
//!   fraction 3/4, the weak contacts carry 3/8 of the force;
//! - spheres fully inside the mould's cylinder below the platen: the packing fraction is
//!   their volume over the cylinder's;
//! - bodies placed beyond the mould radius + 5 mm after un-moulding are counted as lost;
//! - two trials with different stiffness average to their mean, with the sample standard
//!   deviation of two values.

use std::path::Path;

use granlab::record::{ContactSnapshot, ParticleSnapshot, TemplateSnapshot, WallSnapshot};
use granlab::report::{self, analyse, load};
use serde_json::json;

use super::{instron, map, recorder, TempDir};

const C0: f64 = 20.0;
const C2: f64 = 4.0e5;
const R: f64 = 0.5e-3;

/// A rod of 22 spheres along the body's x axis.
fn rod() -> TemplateSnapshot {
    TemplateSnapshot {
        name: "rod".into(),
        spheres: (0..22)
            .map(|k| [(k as f64 - 10.5) * 2.0 * R, 0.0, 0.0, R])
            .collect(),
        volume: 22.0 * 4.0 / 3.0 * std::f64::consts::PI * R.powi(3),
        mass: 1e-5,
    }
}

fn sphere() -> TemplateSnapshot {
    TemplateSnapshot {
        name: "sphere".into(),
        spheres: vec![[0.0, 0.0, 0.0, 1e-3]],
        volume: 4.0 / 3.0 * std::f64::consts::PI * 1e-9,
        mass: 5e-6,
    }
}

fn wall(name: &str, z: f64) -> WallSnapshot {
    WallSnapshot {
        name: name.into(),
        kind: "plane".into(),
        origin: [0.0, 0.0, z],
        active: true,
        force: [0.0; 3],
    }
}

fn contact(a: u32, b: u32, f: f64) -> ContactSnapshot {
    ContactSnapshot {
        body: a,
        sphere: 0,
        other: b,
        other_sphere: Some(21),
        point: [0.0, 0.0, 0.01],
        normal: [1.0, 0.0, 0.0],
        overlap: 1e-7,
        normal_force: f,
        tangential_force: [0.0; 3],
    }
}

/// Writes a compression run: a column of 10 spheres, 4 vertical rods, 3 lost spheres; the
/// Instron's curve with initial stiffness `c1` [Pa].
fn write_run(path: &Path, c1: f64, seed: u32) {
    let seed = seed.to_string();
    let params = [
        ("shape", "Z"),
        ("eps0", "0.03"),
        ("seed", seed.as_str()),
        ("rig", "small"),
    ];
    let rec = recorder(path, "compression", &params, &[instron()]);
    // The column: 10 spheres on the axis below the platen at 30 mm, 4 vertical rods
    // (body x along world z: a quarter turn about y), 3 spheres 25 mm off the axis (beyond
    // the small rig's 15 mm + 5 mm).
    let mut positions = Vec::new();
    let mut orientations = Vec::new();
    let mut template = Vec::new();
    for k in 0..10 {
        positions.push([0.0, 0.0, 2e-3 + 2.5e-3 * k as f64]);
        orientations.push([0.0, 0.0, 0.0, 1.0]);
        template.push(1);
    }
    let (s, c) = (
        std::f64::consts::FRAC_PI_4.sin(),
        std::f64::consts::FRAC_PI_4.cos(),
    );
    for k in 0..4 {
        positions.push([8e-3 * (k as f64 - 1.5), 6e-3, 0.015]);
        orientations.push([0.0, s, 0.0, c]);
        template.push(0);
    }
    let column = ParticleSnapshot {
        body_positions: positions.clone(),
        body_orientations: orientations.clone(),
        body_template: template.clone(),
        templates: vec![rod(), sphere()],
        walls: vec![wall("floor", 0.0), wall("platen", 0.03)],
        contacts: vec![
            contact(10, 11, 1.0),
            contact(11, 12, 1.0),
            contact(12, 13, 1.0),
            contact(13, 10, 5.0),
        ],
        ..ParticleSnapshot::default()
    };
    rec.mark(0.5, "prestrain", &map(json!({"target": 0.03})));
    rec.snapshot(0.5, &column);
    rec.mark(0.8, "unmould", &map(json!({"lost": 3, "standing": true})));
    let mut after = column.clone();
    for k in 0..3 {
        after
            .body_positions
            .push([0.025, 0.0, 1e-3 + 2e-3 * k as f64]);
        after.body_orientations.push([0.0, 0.0, 0.0, 1.0]);
        after.body_template.push(1);
    }
    rec.snapshot(0.85, &after);
    rec.mark(1.0, "test_start", &map(json!({"test": "compression"})));
    for k in 0..=100 {
        let t = 1.0 + 0.01 * k as f64;
        let eps = 0.001 * k as f64;
        let sigma = C0 + c1 * eps + C2 * eps * eps;
        rec.sample(0, k, t, &[t, 0.0, 0.0, 100.0 * eps, sigma * 1e-3, 1.0]);
    }
    rec.mark(2.0, "test_end", &map(json!({"test": "compression"})));
    rec.snapshot(2.0, &after);
    rec.finish().unwrap();
}

#[test]
fn known_inputs_give_known_results() {
    let dir = TempDir::new("report-known");
    let path = dir.file("known.mcap");
    let c1 = 3.0e4;
    write_run(&path, c1, 1);
    let run = load(&path).unwrap();
    assert_eq!(run.procedure, "compression");
    assert_eq!(run.snapshots.len(), 3);
    let a = analyse(&run);
    assert!(a.errors.is_empty() && a.notes.is_empty(), "{:?}", a.notes);

    // The exact quadratic, back from % and kPa.
    let fitted = a.scalar("initial_stiffness").unwrap();
    assert!((fitted - c1).abs() < 1e-6 * c1, "c1 = {fitted}");
    let c2 = a.scalar("stiffening").unwrap();
    assert!((c2 - C2).abs() < 1e-6 * C2, "c2 = {c2}");
    assert!((a.scalar("fit_intercept").unwrap() - C0).abs() < 1e-6 * C0);

    // Vertical rods: every backbone in the last |cos| bin, S = 1; spheres have no axis.
    let s = &a.structures[0];
    assert_eq!(s.instant, "pre-strained");
    let p = s.p_theta.as_ref().unwrap();
    assert_eq!(p.total, 4.0);
    assert_eq!(*p.counts.last().unwrap(), 4.0);
    assert!((s.nematic.unwrap() - 1.0).abs() < 1e-12);
    assert!(s.p_omega.is_none(), "rods and spheres have no plane");

    // Forces 1, 1, 1, 5 N.
    let f = s.forces.as_ref().unwrap();
    assert_eq!(f.n, 4);
    assert!((f.mean_force - 2.0).abs() < 1e-12);
    assert!((f.weak_fraction - 0.75).abs() < 1e-12);
    assert!((f.weak_force_share - 3.0 / 8.0).abs() < 1e-12);
    // All normals horizontal: the whole count in the first |cos| bin.
    let d = s.directions.as_ref().unwrap();
    assert_eq!(d.count_weighted.counts[0], 4.0);
    // Contacts at the rods' sphere 0 and sphere 21: the two tips, s = 0 and 1.
    let rods = s.locations.iter().find(|l| l.shape == "rod").unwrap();
    assert_eq!(rods.counts[0], 4);
    assert_eq!(rods.counts[21], 4);
    let arc = rods.arc.as_ref().unwrap();
    assert_eq!(arc.first().unwrap(), &(0.0, 0.5));
    assert_eq!(arc.last().unwrap(), &(1.0, 0.5));

    // Ten spheres of 1 mm radius and four rods, all wholly inside the 15 mm x 30 mm
    // cylinder: their volume over the cylinder's. The real rod is the 22 mm cylinder of
    // 1 mm diameter (pi d^2 / 4 x 22 d); a sphere is itself.
    let (instant, pf) = &a.packing[0];
    assert_eq!(instant, "pre-strained");
    assert_eq!(pf.bodies_cut, 0);
    let v_region = std::f64::consts::PI * 0.015f64.powi(2) * 0.03;
    assert!((pf.region_volume - v_region).abs() < 1e-12 * v_region);
    let v_spheres = 10.0 * 4.0 / 3.0 * std::f64::consts::PI * 1e-9;
    let v_rods = 4.0 * rod().volume;
    let v_solid_rods = 4.0 * 22.0 * std::f64::consts::PI / 4.0 * 1e-9;
    let close = |a: f64, b: f64| (a - b).abs() < 1e-9 * b;
    assert!(close(pf.spheres, (v_spheres + v_rods) / v_region), "{pf:?}");
    assert!(
        close(pf.solid, (v_spheres + v_solid_rods) / v_region),
        "{pf:?}"
    );

    // Lost: the instrument's count and the snapshot's agree.
    assert_eq!(a.scalar("lost_instrument"), Some(3.0));
    assert_eq!(a.scalar("lost_snapshot"), Some(3.0));
}

/// Number of fields of a CSV line (commas inside quotes do not count).
fn field_count(line: &str) -> usize {
    let mut quoted = false;
    1 + line
        .chars()
        .filter(|&c| {
            if c == '"' {
                quoted = !quoted;
            }
            c == ',' && !quoted
        })
        .count()
}

#[test]
fn trials_are_averaged_and_every_file_is_written() {
    let dir = TempDir::new("report-trials");
    let (a, b) = (dir.file("a.mcap"), dir.file("b.mcap"));
    write_run(&a, 2.0e4, 1);
    write_run(&b, 4.0e4, 2);
    let out = dir.file("report");
    let summary = report::write_report(&[a, b], &out).unwrap();
    assert_eq!(summary.runs, 2);
    let groups = std::fs::read_to_string(out.join("groups.csv")).unwrap();
    let row = groups
        .lines()
        .find(|l| l.contains(",initial_stiffness,"))
        .unwrap();
    let fields: Vec<&str> = row.split(',').collect();
    // procedure, group, quantity, unit, n, mean, std, ...
    assert_eq!(fields[4], "2");
    let mean: f64 = fields[5].parse().unwrap();
    let std: f64 = fields[6].parse().unwrap();
    assert!((mean - 3.0e4).abs() < 1e-6 * 3.0e4);
    // Sample standard deviation of {2e4, 4e4}: 1e4 sqrt(2).
    assert!((std - 1.0e4 * 2f64.sqrt()).abs() < 1e-6 * std);

    // Every CSV is rectangular; every figure the page shows exists, as SVG and PNG.
    let html = std::fs::read_to_string(&summary.index).unwrap();
    for f in &summary.files {
        let name = f.file_name().unwrap().to_string_lossy().into_owned();
        if name.ends_with(".csv") {
            let text = std::fs::read_to_string(f).unwrap();
            let mut lines = text.lines();
            let width = field_count(lines.next().unwrap());
            for l in lines {
                assert_eq!(field_count(l), width, "{name}: {l}");
            }
            assert!(html.contains(&format!("href=\"{name}\"")), "{name}");
        }
        if let Some(stem) = name.strip_suffix(".svg") {
            assert!(html.contains(&format!("src=\"{stem}.svg\"")), "{name}");
            let svg = std::fs::read_to_string(f).unwrap();
            assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
            let png = std::fs::read(out.join(format!("{stem}.png"))).unwrap();
            assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
        }
    }
    for stem in [
        "compression-stress_strain",
        "compression-stiffness",
        "compression-p_theta-pre-strained",
        "compression-p_f-pre-strained",
        "compression-contact_directions-pre-strained",
        "compression-rose-pre-strained",
        "compression-contact_locations-pre-strained",
    ] {
        assert!(out.join(format!("{stem}.svg")).exists(), "{stem}");
    }
}

#[test]
fn a_file_that_is_not_a_run_is_named_and_nothing_is_written() {
    let dir = TempDir::new("report-bad");
    let good = dir.file("good.mcap");
    write_run(&good, 1e4, 1);
    let bad = dir.file("bad.mcap");
    std::fs::write(&bad, b"not an mcap file").unwrap();
    let out = dir.file("report");
    let e = report::write_report(&[good, bad.clone()], &out).unwrap_err();
    assert!(e.to_string().contains("bad.mcap"), "{e}");
    assert!(!out.exists(), "nothing written");
    let e = report::write_report(&[], &out).unwrap_err();
    assert!(e.to_string().contains("no recordings"), "{e}");
}
