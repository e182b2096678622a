//! Shipped procedures run end to end on small scenes: the pull test (a bed of 30 Z, the
//! hook pulled 10 mm), the column build (40 Z, pre-strain, un-mould) and the vibration
//! test's clamp (40 Z clamped at 0.05 N, shaken for one level).
//!
//! Physics and protocol checked from the recording: the crosshead moved exactly the
//! commanded distance at the commanded speed (extension = v t between the test's start
//! and end, to the DEM step), the pre-strain is the extension over the initial height,
//! the wire is taut while it lifts the hook, and the run is deterministic: running the
//! recorded procedure again reproduces every message bit for bit.

use granlab::procedure::{self, params, rerun, Procedure, RunOptions};
use granlab::record;

use super::{check_whole, counts, TempDir};

fn run(name: &str, sets: &[&str], path: &std::path::Path) -> procedure::RunOutcome {
    let p = Procedure::builtin(name).unwrap();
    let compiled = procedure::compile(&p).unwrap();
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    let values = params::resolve(&compiled.params, &p.name, &sets).unwrap();
    let mut options = RunOptions::new(path);
    options.snapshot_rate = 5.0;
    let outcome = procedure::run(&p, &compiled, &values, &options).unwrap();
    assert!(outcome.error.is_none(), "{name}: {:?}", outcome.error);
    // The default budget is far beyond what a shipped procedure takes.
    assert!(
        outcome.operations < procedure::runner::MAX_OPERATIONS / 1000,
        "{name}: {} script operations",
        outcome.operations
    );
    eprintln!("{name}: {} script operations", outcome.operations);
    outcome
}

/// `granlab validate` passes the recording, and the named checks ran (passed, not skipped).
fn validated(path: &std::path::Path, ran: &[&str]) {
    let report = granlab::validate::validate_recording(path).unwrap();
    assert!(report.passed(), "{report}");
    for name in ran {
        let checks: Vec<_> = report.named(name).collect();
        assert!(
            !checks.is_empty()
                && checks
                    .iter()
                    .all(|c| c.status == granlab::validate::Status::Pass),
            "{name}: {report}"
        );
    }
}

fn telemetry(path: &std::path::Path, topic: &str) -> Vec<serde_json::Value> {
    record::messages(path, Some(&[topic]))
        .unwrap()
        .map(|m| m.unwrap().data)
        .collect()
}

#[test]
fn pull_test_lifts_the_hook_and_reruns_identically() {
    let dir = TempDir::new("procedure-pull");
    let path = dir.file("pull.mcap");
    run(
        "pull",
        &["rig=small", "count=30", "cover=10", "lift=10"],
        &path,
    );
    let n = counts(&path);
    assert!(n["/dem/particles"] >= 3 && n["/dem/stats"] > 100, "{n:?}");
    let samples = telemetry(&path, "/instron/telemetry");
    let last = samples.last().unwrap();
    // The pull ended at 10 mm of extension; the wire never pushes.
    let ext: Vec<f64> = samples
        .iter()
        .map(|s| s["extension"].as_f64().unwrap())
        .collect();
    assert!(
        ext.iter().cloned().fold(0.0, f64::max) >= 10.0 - 1e-9,
        "{last}"
    );
    // The wire was taut while the crosshead lifted the hook (when the crosshead stops at
    // 10 mm the hook rides on by its momentum and may slacken the wire for a moment).
    assert!(
        samples
            .iter()
            .filter(|s| (2.0..10.0 - 1e-6).contains(&s["extension"].as_f64().unwrap()))
            .all(|s| s["contact"].as_f64().unwrap() == 1.0),
        "slack while pulling"
    );
    // Constant speed: 600 mm/min = 10 mm/s, so between two samples while pulling the
    // extension grows by 10 mm/s times their time difference.
    let moving: Vec<&serde_json::Value> = samples
        .iter()
        .filter(|s| {
            let e = s["extension"].as_f64().unwrap();
            e > 1.0 && e < 9.0
        })
        .collect();
    assert!(moving.len() > 50);
    for w in moving.windows(2) {
        let de = w[1]["extension"].as_f64().unwrap() - w[0]["extension"].as_f64().unwrap();
        let dt = w[1]["time"].as_f64().unwrap() - w[0]["time"].as_f64().unwrap();
        assert!((de - 10.0 * dt).abs() < 1e-6, "{de} mm in {dt} s");
    }
    check_whole(&path);
    validated(&path, &["end of test"]);

    // The recording holds everything needed to run it again, and the rerun is identical.
    let recorded = rerun::from_recording(&path).unwrap();
    assert_eq!(recorded.procedure.name, "pull");
    assert!(
        recorded.sets.contains(&"count=30".to_string()),
        "{:?}",
        recorded.sets
    );
    let again = dir.file("again.mcap");
    let compiled = procedure::compile(&recorded.procedure).unwrap();
    let values = params::resolve(&compiled.params, "pull", &recorded.sets).unwrap();
    let mut options = RunOptions::new(&again);
    options.threads = 1;
    options.instruments = recorded.instruments;
    options.snapshot_rate = recorded.snapshot_rate;
    options.stats_rate = recorded.stats_rate;
    procedure::run(&recorded.procedure, &compiled, &values, &options).unwrap();
    let diffs = rerun::compare(&path, &again).unwrap();
    assert!(diffs.len() > 15);
    for d in &diffs {
        assert_eq!(d.first_difference, None, "{}", d.topic);
    }
}

#[test]
fn column_is_prestrained_from_its_initial_height() {
    let dir = TempDir::new("procedure-column");
    let path = dir.file("column.mcap");
    run(
        "column",
        &[
            "rig=small",
            "pour=cloud",
            "count=40",
            "layers=1",
            "eps0=0.05",
        ],
        &path,
    );
    let samples = telemetry(&path, "/instron/telemetry");
    let log: Vec<String> = record::messages(&path, Some(&["/log"]))
        .unwrap()
        .map(|m| m.unwrap().data["message"].as_str().unwrap().to_string())
        .collect();
    assert!(
        log.iter().any(|l| l.starts_with("pre-strained to 0.0500 ")),
        "{log:?}"
    );
    // At the end of pre-straining the strain channel (extension since the zero at first
    // contact, over the gauge length set to the initial height) reads eps0, and so does
    // the mark's extension over its height.
    let marks: Vec<serde_json::Value> = record::messages(&path, Some(&["/procedure/mark"]))
        .unwrap()
        .map(|m| m.unwrap().data)
        .collect();
    let pre = marks.iter().find(|m| m["name"] == "prestrain").unwrap();
    let v = &pre["values"];
    let eps = v["extension_mm"].as_f64().unwrap() / v["height_mm"].as_f64().unwrap();
    assert!((eps - 0.05).abs() < 1e-6, "{pre}");
    let t = pre["time"].as_f64().unwrap();
    let at = samples
        .iter()
        .find(|s| s["time"].as_f64().unwrap() >= t)
        .unwrap();
    assert!((at["strain"].as_f64().unwrap() - 5.0).abs() < 1e-3, "{at}");
    assert!(marks.iter().any(|m| m["name"] == "unmould"), "{marks:?}");
    validated(&path, &["pre-strain"]);
    let n = counts(&path);
    assert!(n["/clamshell/telemetry"] > 100, "{n:?}");
    check_whole(&path);
}

/// The vibration test's end caps clamp the column at `clamp` before it is shaken: the
/// platen comes down until the load cell reads the clamp (rigid particles: the full
/// weight, so the lab's newtons are the model's), and the shaking starts with the column
/// pressed.
#[test]
fn vibration_clamps_the_column_before_it_shakes() {
    let dir = TempDir::new("procedure-vibration-clamp");
    let path = dir.file("vibration.mcap");
    run(
        "vibration",
        &[
            "rig=small",
            "pour=cloud",
            "count=40",
            "layers=1",
            "sag_max=1",
            "clamp=0.05",
            "start=0.5",
            "maximum=0.5",
            "time_scale=100",
            "ramp=1",
        ],
        &path,
    );
    let log: Vec<(f64, String)> = record::messages(&path, Some(&["/log"]))
        .unwrap()
        .map(|m| {
            let d = m.unwrap().data;
            let t = &d["timestamp"];
            (
                t["sec"].as_f64().unwrap() + 1e-9 * t["nsec"].as_f64().unwrap(),
                d["message"].as_str().unwrap().to_string(),
            )
        })
        .collect();
    let clamped = log
        .iter()
        .find(|(_, l)| l.starts_with("clamped the column at 0.0500 N"))
        .unwrap_or_else(|| panic!("{log:?}"));
    let marks: Vec<serde_json::Value> = record::messages(&path, Some(&["/procedure/mark"]))
        .unwrap()
        .map(|m| m.unwrap().data)
        .collect();
    let start = marks.iter().find(|m| m["name"] == "test_start").unwrap()["time"]
        .as_f64()
        .unwrap();
    assert!(
        clamped.0 <= start,
        "clamped at {} s, shaking from {start} s",
        clamped.0
    );
    // Before the clamp the re-seated column carried about the touch load (2 mN); the
    // press stopped on the clamp's load, and the column carries it (less a little
    // relaxation once the platen stops) as the shaking starts.
    let samples = telemetry(&path, "/instron/telemetry");
    let load_at = |t: f64| {
        samples
            .iter()
            .find(|s| s["time"].as_f64().unwrap() >= t)
            .unwrap()["load"]
            .as_f64()
            .unwrap()
    };
    let before = samples
        .iter()
        .rfind(|s| s["time"].as_f64().unwrap() < clamped.0 - 0.01)
        .unwrap()["load"]
        .as_f64()
        .unwrap();
    assert!(before < 0.01, "{before} N before the clamp");
    let shaken = load_at(start);
    assert!(
        (0.045..0.06).contains(&shaken),
        "{shaken} N as the shaking starts"
    );
    check_whole(&path);
}
