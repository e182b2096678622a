//! The results of bending, vibration and pull tests from constructed recordings whose
//! answers are known, through the report's loader and analyses:
//!
//! - bending: the load rises linearly to 0.2 N at 5 mm, falls linearly to zero at 10 mm and
//!   stays there: peak 0.2 N at 5 mm, initial slope 40 N/m, failure at 10 mm;
//! - vibration: the table follows level(t) sin(2 pi 20 t) with level 0.5 g + 0.1 g every
//!   second from t0 = 1 s; contact is lost after t = 4.5 s: failure at the fourth level,
//!   0.8 g, and the measured amplitude of the last period is 0.8 g;
//! - pull: above the bed are the hook, two bodies touching it in a chain, and one apart:
//!   four lifted, a cluster of three.

use granlab::record::{ContactSnapshot, ParticleSnapshot, TemplateSnapshot};
use granlab::report::{analyse, load};
use serde_json::json;

use super::{instron, instrument, map, recorder, TempDir};

/// The bending recording of the module docs, its `test_start` mark `mark`, analysed.
fn bending_run(name: &str, mark: serde_json::Value) -> granlab::report::RunAnalysis {
    let dir = TempDir::new(name);
    let path = dir.file("bending.mcap");
    let rec = recorder(
        &path,
        "bending",
        &[("shape", "Z"), ("eps0", "0.03"), ("touch_load", "0.002")],
        &[instron()],
    );
    rec.mark(1.0, "test_start", &map(mark));
    for k in 0..=150u64 {
        let x = 0.1 * k as f64; // mm
        let f = if x <= 5.0 {
            0.04 * x
        } else if x <= 10.0 {
            0.2 * (10.0 - x) / 5.0
        } else {
            0.0
        };
        let t = 1.0 + 0.01 * k as f64;
        rec.sample(0, k, t, &[t, x, f, 0.0, 0.0, 1.0]);
    }
    rec.mark(2.5, "test_end", &map(json!({"test": "bending"})));
    rec.finish().unwrap();
    analyse(&load(&path).unwrap())
}

fn close(a: &granlab::report::RunAnalysis, key: &str, want: f64) {
    let got = a
        .scalar(key)
        .unwrap_or_else(|| panic!("{key}: {:?}", a.notes));
    assert!(
        (got - want).abs() < 1e-9 * want.abs().max(1e-3),
        "{key}: {got} vs {want}"
    );
}

#[test]
fn a_bending_curve_gives_its_peak_slope_and_failure() {
    let a = bending_run("report-bending", json!({"test": "bending"}));
    close(&a, "bending_peak_force", 0.2);
    close(&a, "bending_peak_indentation", 5e-3);
    close(&a, "bending_failure_indentation", 10e-3);
    close(&a, "bending_initial_slope", 40.0);
    // Under the full weight the test's forces are the lab's: no second set.
    assert!(a.scalar("lab_scale").is_none() && a.scalar("bending_peak_force_lab").is_none());
}

/// A test run under a twelfth of the weight (`column::lighten`) bears every force twelve
/// times smaller: the report gives the lab's forces beside the test's.
#[test]
fn a_test_under_scaled_gravity_is_also_given_in_the_labs_units() {
    let a = bending_run(
        "report-bending-light",
        json!({"test": "bending", "gravity": 0.08}),
    );
    close(&a, "bending_peak_force", 0.2);
    close(&a, "lab_scale", 12.5);
    close(&a, "bending_peak_force_lab", 2.5);
    close(&a, "bending_initial_slope_lab", 500.0);
    // Lengths do not scale.
    close(&a, "bending_peak_indentation", 5e-3);
}

#[test]
fn a_vibration_run_fails_at_the_level_in_effect() {
    let dir = TempDir::new("report-vibration");
    let path = dir.file("vibration.mcap");
    let shaker = instrument(
        "shaker",
        &[
            ("time", "s"),
            ("demand", "g"),
            ("acceleration", "g"),
            ("displacement", "mm"),
            ("drive", "1"),
            ("level", "g"),
            ("contact", "1"),
        ],
        2000.0,
    );
    let rec = recorder(
        &path,
        "vibration",
        &[("shape", "Z"), ("eps0", "0.05")],
        &[shaker],
    );
    rec.mark(1.0, "test_start", &map(json!({"test": "vibration"})));
    rec.mark(
        1.0,
        "schedule",
        &map(json!({"frequency_hz": 20.0, "start_g": 0.5, "step_g": 0.1, "interval_s": 1.0})),
    );
    for k in 0..=7200u64 {
        let t = 1.0 + k as f64 / 2000.0;
        let level = 0.5 + 0.1 * ((t - 1.0 + 1e-9).floor());
        let a = level * (2.0 * std::f64::consts::PI * 20.0 * t).sin();
        let contact = if t <= 4.5 + 1e-9 { 1.0 } else { 0.0 };
        rec.sample(0, k, t, &[t, a, a, 0.0, 0.0, level, contact]);
    }
    rec.mark(
        4.6,
        "test_end",
        &map(json!({"test": "vibration", "criterion": "contact", "failure_g": 0.8})),
    );
    rec.finish().unwrap();
    let a = analyse(&load(&path).unwrap());
    assert_eq!(a.scalar("failure_gamma"), Some(0.8));
    let level = a.scalar("failure_level").unwrap();
    assert!((level - 0.8).abs() < 1e-12, "{level}");
    let measured = a.scalar("failure_measured").unwrap();
    assert!((measured - 0.8).abs() < 1e-3, "{measured}");
    assert!((a.scalar("failure_time").unwrap() - 4.5).abs() < 1e-9);
    let v = a.vibration.as_ref().unwrap();
    let levels: Vec<f64> = v.levels.iter().map(|l| l.1).collect();
    assert_eq!(levels.len(), 4, "{levels:?}");
    for (got, want) in levels.iter().zip([0.5, 0.6, 0.7, 0.8]) {
        assert!((got - want).abs() < 1e-12);
    }
    // The envelope of each period is the level.
    for &(t, peak) in &v.envelope[..v.envelope.len() - 1] {
        let want = 0.5 + 0.1 * ((t - 1.0 + 1e-9).floor());
        assert!((peak - want).abs() < 0.01, "t = {t}: {peak} vs {want}");
    }
}

/// A snapshot of spheres of 1 mm radius at `positions`, touching as `contacts` says.
fn snap(positions: Vec<[f64; 3]>, contacts: Vec<ContactSnapshot>) -> ParticleSnapshot {
    let sphere = TemplateSnapshot {
        name: "sphere".into(),
        spheres: vec![[0.0, 0.0, 0.0, 1e-3]],
        volume: 4.19e-9,
        mass: 5e-6,
    };
    ParticleSnapshot {
        body_orientations: vec![[0.0, 0.0, 0.0, 1.0]; positions.len()],
        body_template: vec![0; positions.len()],
        templates: vec![sphere],
        body_positions: positions,
        contacts,
        ..ParticleSnapshot::default()
    }
}

/// A contact between bodies `a` and `b`.
fn c(a: u32, b: u32) -> ContactSnapshot {
    ContactSnapshot {
        body: a,
        sphere: 0,
        other: b,
        other_sphere: Some(0),
        normal_force: 0.01,
        ..ContactSnapshot::default()
    }
}

#[test]
fn the_pull_cluster_is_what_hangs_on_the_hook() {
    let dir = TempDir::new("report-pull");
    let path = dir.file("pull.mcap");
    let rec = recorder(&path, "pull", &[("shape", "SPHERE")], &[instron()]);
    // A bed of 5 spheres, top at 11 mm.
    let bed: Vec<[f64; 3]> = (0..5).map(|k| [0.002 * k as f64, 0.0, 0.01]).collect();
    rec.mark(0.5, "pour", &map(json!({"count": 5})));
    rec.snapshot(0.5, &snap(bed.clone(), Vec::new()));
    rec.mark(1.0, "test_start", &map(json!({"test": "pull"})));
    // At the end: bodies 0 and 1 and 4 lifted to 30 mm, 40 mm; the hook (body 5, last)
    // at 50 mm; 0 touches 1, 1 touches the hook; 4 floats apart; 2 and 3 stay in the bed
    // and touch each other and body 0.
    let mut end = bed.clone();
    end[0] = [0.0, 0.0, 0.03];
    end[1] = [0.0, 0.0, 0.04];
    end[4] = [0.01, 0.0, 0.03];
    end.push([0.0, 0.0, 0.05]);
    rec.mark(2.0, "test_end", &map(json!({"test": "pull", "lifted": 4})));
    rec.snapshot(2.0, &snap(end, vec![c(0, 1), c(1, 5), c(2, 3), c(3, 0)]));
    rec.finish().unwrap();
    let a = analyse(&load(&path).unwrap());
    assert_eq!(a.scalar("pull_lifted"), Some(4.0));
    assert_eq!(a.scalar("pull_cluster"), Some(3.0), "{:?}", a.notes);
}

/// A hook covered by a later pour is not the last body: the test_start mark names its
/// particle and the bed's top after the cover, and the cluster is counted from them.
#[test]
fn a_covered_hook_is_found_by_the_mark() {
    let dir = TempDir::new("report-pull-covered");
    let path = dir.file("pull.mcap");
    let rec = recorder(&path, "pull", &[("shape", "SPHERE")], &[instron()]);
    // A bed of 5 spheres (top 11 mm) whose middle one, body 2, is the hook; then two more
    // poured over it (bodies 5 and 6): the bed's top is 13 mm.
    let bed: Vec<[f64; 3]> = (0..5).map(|k| [0.002 * k as f64, 0.0, 0.01]).collect();
    rec.mark(0.5, "pour", &map(json!({"count": 5})));
    rec.snapshot(0.5, &snap(bed.clone(), Vec::new()));
    rec.mark(
        1.0,
        "test_start",
        &map(json!({"test": "pull", "hook": 2, "bed_top_mm": 13.0})),
    );
    // At the end: the hook at 50 mm, 5 on it at 40 mm, 6 on 5 at 30 mm; body 1 touches the
    // hook at 14 mm, above the bed as poured + 2 mm but not above the covered bed + 2 mm.
    let mut end = bed.clone();
    end[2] = [0.0, 0.0, 0.05];
    end[1] = [0.0, 0.0, 0.014];
    end.push([0.0, 0.0, 0.04]);
    end.push([0.0, 0.0, 0.03]);
    rec.mark(2.0, "test_end", &map(json!({"test": "pull", "lifted": 3})));
    rec.snapshot(2.0, &snap(end, vec![c(2, 5), c(5, 6), c(1, 2)]));
    rec.finish().unwrap();
    let a = analyse(&load(&path).unwrap());
    assert_eq!(a.scalar("pull_cluster"), Some(3.0), "{:?}", a.notes);
}
