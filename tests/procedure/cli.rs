//! `granlab run` from the command line: bad parameters are refused before anything runs,
//! with what is allowed; a run stopped by Ctrl-C finishes its recording; a killed run's
//! recording is readable up to its last flush and `granlab recover` restores it.

use std::io::Read;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use granlab::record::{self, RecordError};

use super::{check_stream, check_whole, fixture, granlab, TempDir};

fn run(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(granlab())
        .arg("run")
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn bad_parameters_are_refused_with_what_is_allowed() {
    let (code, _, err) = run(&["compression", "--set", "eps0=2"]);
    assert_eq!(code, 2, "{err}");
    assert_eq!(
        err.trim(),
        "granlab: --set eps0=2: 2 is out of range: a number from 0 to 0.3 (`eps0` is a number from 0 to 0.3; default 0.03)"
    );
    let (code, _, err) = run(&["compression", "--set", "shape=W"]);
    assert_eq!(code, 2);
    assert!(
        err.contains("`W` is not one of Z, U, Z90, ROD, SPHERE"),
        "{err}"
    );
    let (code, _, err) = run(&["compression", "--set", "colour=red"]);
    assert_eq!(code, 2);
    assert!(
        err.contains("compression has no parameter `colour`"),
        "{err}"
    );
    let (code, _, err) = run(&["no-such-procedure"]);
    assert_eq!(code, 2);
    assert!(err.contains("no shipped procedure of that name"), "{err}");
    let (code, out, _) = run(&["vibration", "--list"]);
    assert_eq!(code, 0);
    assert!(out.contains("time_scale") && out.contains("pull"), "{out}");
}

/// Starts the long fixture recording to `path`; returns the child once it has written
/// for a while (its file has grown past a first flush).
fn start_long(path: &std::path::Path) -> std::process::Child {
    let child = Command::new(granlab())
        .args(["run", &fixture("long.rhai"), "--quiet", "-o"])
        .arg(path)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    // Flushes come every second of wall time; wait for two.
    while start.elapsed() < Duration::from_secs(60) {
        std::thread::sleep(Duration::from_millis(200));
        if start.elapsed() > Duration::from_secs(3)
            && std::fs::metadata(path).is_ok_and(|m| m.len() > 4096)
        {
            break;
        }
    }
    child
}

#[test]
fn ctrl_c_finishes_the_recording() {
    let dir = TempDir::new("procedure-ctrl-c");
    let path = dir.file("stopped.mcap");
    let mut child = start_long(&path);
    let status = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    let code = child.wait().unwrap().code();
    let mut err = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains("stopped by the user at t = "), "{err}");
    // A whole file: the indexed readers open it, and the stop is the log's last entry.
    let info = super::counts(&path);
    assert!(info["/instron/reply"] > 10, "{:?}", info);
    let last = record::messages(&path, Some(&["/log"]))
        .unwrap()
        .map(|m| m.unwrap())
        .last()
        .unwrap();
    assert!(
        last.data["message"]
            .as_str()
            .unwrap()
            .contains("stopped by the user"),
        "{}",
        last.data
    );
    check_whole(&path);
}

#[test]
fn a_killed_run_is_readable_and_recoverable() {
    let dir = TempDir::new("procedure-kill");
    let path = dir.file("killed.mcap");
    let mut child = start_long(&path);
    child.kill().unwrap();
    child.wait().unwrap();
    let e = record::info(&path).unwrap_err();
    assert!(matches!(e, RecordError::Incomplete { .. }), "{e:?}");
    // The official reader reads a killed run to its last flushed chunk (written whole,
    // with a provisional end), in every mode.
    if let Some(v) = check_stream(&path) {
        assert_eq!(v["ok"], true, "{v}");
        assert!(v["message_count"].as_u64().unwrap() > 10, "{v}");
    }
    let out = Command::new(granlab())
        .arg("recover")
        .arg(&path)
        .arg(dir.file("recovered.mcap"))
        .output()
        .unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    // Data was lost (the unflushed tail): recover says so and exits 1.
    assert_eq!(out.status.code(), Some(1), "{text}");
    assert!(
        text.contains("data was lost") && text.contains("complete up to log time"),
        "{text}"
    );
    let info = super::counts(&dir.file("recovered.mcap"));
    assert!(info["/instron/reply"] > 10, "{:?}", info);
    check_whole(&dir.file("recovered.mcap"));
}
