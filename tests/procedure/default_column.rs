//! The README's first command, as a test: the default compression on the full rig builds a
//! column that stands and compresses it to its end strain. About 24 minutes on 2 cores, so
//! ignored by default (a documented benchmark, `docs/specimen.md`):
//!
//! ```sh
//! cargo test --release -- --ignored the_default_column_stands
//! ```
//!
//! Checked from the recording: the pour filled the mould to its height; once the mould was
//! off the platen found the column within a fifth of its height, fewer than 1 % of the
//! particles fell off and fewer than 1 % lie beyond the mould's radius; the compression
//! ended on its strain criterion at the default 10 % with the column carrying load, no guard
//! tripped (the largest overlap stayed below 0.2 r in every statistics sample), and
//! `granlab validate` passes the recording.

use granlab::procedure::{self, params, Procedure, RunOptions};
use granlab::record;

use super::TempDir;

#[test]
#[ignore = "a full-rig run of about 24 minutes on 2 cores: cargo test --release -- --ignored"]
fn the_default_column_stands() {
    let dir = TempDir::new("default-column");
    let path = dir.file("compression.mcap");
    let p = Procedure::builtin("compression").unwrap();
    let compiled = procedure::compile(&p).unwrap();
    let values = params::resolve(&compiled.params, &p.name, &[]).unwrap();
    let outcome = procedure::run(&p, &compiled, &values, &RunOptions::new(&path)).unwrap();
    assert!(outcome.error.is_none(), "{:?}", outcome.error);
    assert!(outcome.specimen.is_none(), "{:?}", outcome.specimen);

    let marks: Vec<serde_json::Value> = record::messages(&path, Some(&["/procedure/mark"]))
        .unwrap()
        .map(|m| m.unwrap().data)
        .collect();
    let mark = |name: &str| {
        marks
            .iter()
            .find(|m| m["name"] == name)
            .unwrap_or_else(|| panic!("no mark {name}: {marks:?}"))["values"]
            .clone()
    };
    let rig = granlab::lab::rig::RigParams::default();
    let pour = mark("pour");
    let count = pour["count"].as_f64().unwrap();
    assert!(
        pour["height_mm"].as_f64().unwrap() >= 1e3 * rig.mould_height,
        "{pour}"
    );
    let un = mark("unmould");
    assert_eq!(un["standing"], true, "{un}");
    assert!(un["lost"].as_f64().unwrap() < 0.01 * count, "{un}");
    assert!(un["spread"].as_f64().unwrap() < 0.01 * count, "{un}");
    let end = mark("test_end");
    assert_eq!(end["reason"], "END:STRAIN", "{end}");
    let number = |key: &str| match values[key] {
        params::Value::Number(n) => n,
        ref other => panic!("{key} = {other:?}"),
    };
    assert!(
        (end["reached"].as_f64().unwrap() - number("strain_end") / 100.0).abs() < 1e-3,
        "{end}"
    );

    let last = |topic: &str| {
        record::messages(&path, Some(&[topic]))
            .unwrap()
            .map(|m| m.unwrap().data)
            .collect::<Vec<_>>()
    };
    let telemetry = last("/instron/telemetry");
    let touch = number("touch_load");
    let load = telemetry.last().unwrap()["load"].as_f64().unwrap();
    assert!(
        load > 10.0 * touch,
        "the column carries {load} N at the end"
    );
    for s in last("/dem/stats") {
        assert!(s["max_overlap_fraction"].as_f64().unwrap() < 0.2, "{s}");
    }
    let report = granlab::validate::validate_recording(&path).unwrap();
    assert!(report.passed(), "{report}");
}
