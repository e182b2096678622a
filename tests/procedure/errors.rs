//! Script errors: each fixture script fails in one way, and its message (file, line,
//! column, what was wrong, the calls it went through) is pinned in `<name>.expected`. Set
//! `GRANLAB_BLESS=1` to rewrite the expected files after a deliberate change of wording,
//! then review the diff.
//!
//! A run that fails keeps its recording: everything before the error is in it, the error
//! is the last `/log` entry (level fatal, with its file and line), and the file is whole
//! (both independent readers accept it).

use granlab::procedure::{self, params, Procedure, ProcedureError, RunOptions};
use granlab::record::{self, LogLevel};

use super::{check_whole, fixture, TempDir};

/// Runs a fixture on the small rig with no particles; the error's text and the recording
/// (if the run got as far as starting).
fn fail(name: &str, dir: &TempDir) -> (String, Option<std::path::PathBuf>) {
    let p = Procedure::load(&fixture(&format!("{name}.rhai"))).unwrap();
    let compiled = match procedure::compile(&p) {
        Ok(c) => c,
        Err(e) => return (e.to_string(), None),
    };
    let values = params::resolve(&compiled.params, &p.name, &[]).unwrap();
    let path = dir.file(&format!("{name}.mcap"));
    let mut options = RunOptions::new(&path);
    options.stats_rate = 0.0;
    options.snapshot_rate = 0.0;
    let outcome = procedure::run(&p, &compiled, &values, &options).unwrap();
    let error = outcome.error.expect("the fixture fails");
    (error.to_string(), Some(path))
}

fn pinned(name: &str, got: &str) {
    let file = fixture(&format!("{name}.expected"));
    if std::env::var_os("GRANLAB_BLESS").is_some() {
        std::fs::write(&file, format!("{got}\n")).unwrap();
        return;
    }
    let want = std::fs::read_to_string(&file)
        .unwrap_or_else(|e| panic!("{file}: {e} (GRANLAB_BLESS=1 writes it)"));
    assert_eq!(
        got,
        want.trim_end_matches('\n'),
        "{name}: the message changed"
    );
}

#[test]
fn every_script_error_is_located_and_pinned() {
    let dir = TempDir::new("procedure-errors");
    for name in [
        "syntax",
        "throw_in_function",
        "unknown_instrument",
        "refused",
        "undefined_header",
        "no_such_function",
        "eval",
        "import_file",
        "bad_params",
        "wait_negative",
        "timeout",
        "module_error",
        "sleep",
        "library_import",
    ] {
        let (got, _) = fail(name, &dir);
        // Every message starts with the file, then line and column.
        let file = fixture(&format!("{name}.rhai"));
        let located = name == "bad_params" || name == "module_error";
        assert!(
            got.starts_with(&format!("{file}:")) || (located && got.contains(".rhai")),
            "{name}: {got}"
        );
        pinned(name, &got);
    }
}

#[test]
fn a_failed_run_keeps_everything_up_to_its_error() {
    let dir = TempDir::new("procedure-kept");
    let (error, path) = fail("throw_in_function", &dir);
    let path = path.unwrap();
    assert!(error.contains(":5:9: load 0.0 N is below 1.0 N"), "{error}");
    let info = super::counts(&path);
    assert_eq!(info["/instron/command"], 2, "*IDN? and MEAS:LOAD?");
    assert_eq!(info["/instron/reply"], 2);
    assert!(info["/instron/telemetry"] >= 1, "10 ms at 100 Hz");
    let log: Vec<_> = record::messages(&path, Some(&["/log"]))
        .unwrap()
        .map(|m| m.unwrap())
        .collect();
    let texts: Vec<&str> = log
        .iter()
        .map(|m| m.data["message"].as_str().unwrap())
        .collect();
    assert_eq!(texts[0], "before");
    assert!(!texts.contains(&"never reached"));
    let last = log.last().unwrap();
    assert_eq!(last.data["level"], LogLevel::Fatal.foxglove());
    assert_eq!(last.data["line"], 5);
    assert!(last.data["file"]
        .as_str()
        .unwrap()
        .ends_with("throw_in_function.rhai"));
    assert!(
        last.data["message"]
            .as_str()
            .unwrap()
            .starts_with("load 0.0 N is below 1.0 N"),
        "{}",
        last.data
    );
    // The script and everything else needed to run it again.
    let attached = record::attachments(&path).unwrap();
    let names: Vec<&str> = attached.iter().map(|a| a.name.as_str()).collect();
    assert!(
        names.contains(&"procedure/throw_in_function.rhai"),
        "{names:?}"
    );
    assert!(names.contains(&"procedure/lib/column.rhai"), "{names:?}");
    assert_eq!(
        names
            .iter()
            .filter(|n| n.starts_with("instruments/"))
            .count(),
        3,
        "{names:?}"
    );
    check_whole(&path);
}

#[test]
fn compile_errors_are_input_errors() {
    let p = Procedure::load(&fixture("syntax.rhai")).unwrap();
    let e = procedure::compile(&p).err().unwrap();
    assert!(matches!(e, ProcedureError::Script { line: 3, .. }), "{e}");
    let e = Procedure::load("no-such-procedure").unwrap_err();
    assert!(e.is_input());
    let text = e.to_string();
    assert!(
        text.contains("compression") && text.contains("no such file"),
        "{text}"
    );
}

#[test]
fn a_library_module_cannot_import_files() {
    // The library is user input too (a recording's attachments, for `granlab rerun`).
    let mut p = Procedure::new("x", "x.rhai", "import \"evil\" as e;");
    p.library = vec![(
        "evil".into(),
        "procedures/lib/evil.rhai".into(),
        "import \"src/main\" as m;".into(),
    )];
    let e = procedure::compile(&p).err().unwrap().to_string();
    assert!(e.contains("Module not found: src/main"), "{e}");
}
