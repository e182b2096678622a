//! Recordings end to end: a [`granlab::record::Recorder`] writes, our readers read back,
//! the validator checks their protocol timing ([`validate`]), and the files are also checked
//! by two readers that share no code with ours: the official Python `mcap` reader with CRC
//! validation (`check_mcap.py`) and a standard-library walk of the format from its
//! specification (`walk_mcap.py`), both in `tests/clients/`.
//!
//! The Python is `GRANLAB_PYTHON`, else `.venv/bin/python` in the repository (`.ci/run`
//! creates it and installs `mcap`). When `GRANLAB_REQUIRE_CLIENTS` is set, a missing Python
//! or `mcap` module fails the test; otherwise the check prints "skipped: ..." and the Rust
//! side of the test still runs.

mod crash;
mod damage;
mod jsonschema;
mod roundtrip;
mod validate;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::{AtomicU32, Ordering};

use serde_json::Value;

/// A folder under the system temp dir, removed on drop.
pub struct TempDir(PathBuf);

impl TempDir {
    pub fn new(name: &str) -> TempDir {
        static N: AtomicU32 = AtomicU32::new(0);
        let dir = std::env::temp_dir().join(format!(
            "granlab-record-{name}-{}-{}",
            std::process::id(),
            N.fetch_add(1, Ordering::Relaxed)
        ));
        std::fs::create_dir_all(&dir).unwrap();
        TempDir(dir)
    }

    pub fn file(&self, name: &str) -> PathBuf {
        self.0.join(name)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn clients_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/clients")
}

/// A Python that can run the checkers, and whether it has the `mcap` module; or why not.
fn python() -> Result<(PathBuf, bool), String> {
    let python = match std::env::var_os("GRANLAB_PYTHON") {
        Some(p) => PathBuf::from(p),
        None => PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(".venv/bin/python"),
    };
    let works = |code: &str| {
        Command::new(&python)
            .args(["-c", code])
            .output()
            .is_ok_and(|o| o.status.success())
    };
    if !works("import json, zlib, struct") {
        return Err(format!("no Python at {}", python.display()));
    }
    Ok((
        python.clone(),
        works("import mcap.reader, mcap.stream_reader"),
    ))
}

/// Skips (prints why) or, with `GRANLAB_REQUIRE_CLIENTS`, fails.
fn skip(why: &str) {
    if std::env::var_os("GRANLAB_REQUIRE_CLIENTS").is_some() {
        panic!("{why}");
    }
    eprintln!("skipped: {why}; `.venv/bin/pip install mcap` enables this check");
}

/// Runs a checker script; its JSON output and exit status.
fn run(python: &Path, script: &str, args: &[&str], path: &Path) -> (Value, bool) {
    let out = Command::new(python)
        .arg(clients_dir().join(script))
        .args(args)
        .arg(path)
        .output()
        .unwrap_or_else(|e| panic!("{script}: {e}"));
    let stdout = String::from_utf8_lossy(&out.stdout);
    let value = serde_json::from_str(stdout.trim()).unwrap_or_else(|e| {
        panic!(
            "{script} {}: no JSON ({e}): {stdout}\n{}",
            path.display(),
            String::from_utf8_lossy(&out.stderr)
        )
    });
    (value, out.status.success())
}

/// The verdicts of both independent readers on a whole file, which must both pass:
/// (`check_mcap.py`, `walk_mcap.py`), `None` for a reader that is not there.
pub fn check_whole(path: &Path) -> (Option<Value>, Option<Value>) {
    let (python, has_mcap) = match python() {
        Ok(p) => p,
        Err(why) => {
            skip(&why);
            return (None, None);
        }
    };
    let walk = {
        let (v, ok) = run(&python, "walk_mcap.py", &[], path);
        assert!(
            ok && v["ok"] == true,
            "walk_mcap.py {}: {v}",
            path.display()
        );
        Some(v)
    };
    let check = if has_mcap {
        let (v, ok) = run(&python, "check_mcap.py", &[], path);
        assert!(
            ok && v["ok"] == true,
            "check_mcap.py {}: {v}",
            path.display()
        );
        Some(v)
    } else {
        skip(&format!("{} has no `mcap` module", python.display()));
        None
    };
    (check, walk)
}

/// Both independent readers must refuse a damaged file; returns their complaints (`None`
/// for a reader that is not there), so a checker that accepts anything fails the tests.
pub fn check_rejects(path: &Path) -> (Option<String>, Option<String>) {
    let (python, has_mcap) = match python() {
        Ok(p) => p,
        Err(why) => {
            skip(&why);
            return (None, None);
        }
    };
    let verdict = |script: &str| {
        let (v, ok) = run(&python, script, &[], path);
        assert!(
            !ok && v["ok"] == false,
            "{script} accepted {}: {v}",
            path.display()
        );
        v["error"].as_str().map(str::to_string)
    };
    let walk = verdict("walk_mcap.py");
    let check = has_mcap.then(|| verdict("check_mcap.py")).flatten();
    (check, walk)
}

/// What the official streaming reader gets out of a possibly truncated file, `None` if it
/// is not there.
pub fn check_stream(path: &Path) -> Option<Value> {
    match python() {
        Ok((python, true)) => Some(run(&python, "check_mcap.py", &["--stream"], path).0),
        Ok((python, false)) => {
            skip(&format!("{} has no `mcap` module", python.display()));
            None
        }
        Err(why) => {
            skip(&why);
            None
        }
    }
}

/// The number at `v[key]`, as u64.
pub fn count(v: &Value, key: &str) -> u64 {
    v[key].as_u64().unwrap_or_else(|| panic!("{key} in {v}"))
}
