//! The live lab survives its clients: `granlab serve` run as a user runs it (the binary, on
//! free ports, unpaced), driven by raw sockets and PyVISA (`faults.py` beside this file)
//! into each fault that used to take it down or lose data, and shown to survive it with
//! every port answering `*IDN?` afterwards:
//!
//! - a pour into the platen (refused, `-222`), a hopper past the frame (out of range), the
//!   crosshead driven into a bed at 1000 mm/min with no end criterion (the interlock stops
//!   it: `-200 INTERLOCK` on every twin, the world rolled back), then SIGTERM: the
//!   recording is whole (the official reader, seeking and streaming), and holds the DEM's
//!   statistics, snapshots and the interlock in `/log`;
//! - `*OPC?` holds only its own client: others are served meanwhile (20 at once), another
//!   client's `TEST:STOP` ends the wait at once, `*DCL` lets it go, a hang-up releases it;
//! - 120 connections under `prlimit --nofile=64`: the port keeps accepting afterwards;
//! - SIGKILL while recording: the official reader, in every mode (streaming with CRCs, and
//!   `make_reader` with its defaults on a pipe and on the file), reads the file up to its
//!   last flushed chunk, and `granlab recover` makes it whole with those messages;
//! - `granlab validate --json` into a closed pipe: no panic, a quiet non-zero exit;
//! - SIGTERM ends `granlab run` with its recording finished; a procedure's `loop {}` ends on
//!   its operations budget, and a waiting loop on its wall-time budget, each naming its
//!   line.
//!
//! The Python cases need `pyvisa`, `pyvisa-py` and `mcap` (see [`super::pyvisa::python`]);
//! without them they are skipped, unless `GRANLAB_REQUIRE_CLIENTS` is set.

use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use crate::procedure::granlab;
use crate::record::{check_stream, TempDir};

fn scripts() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/clients")
}

/// The Python with the clients, or `None` when the test is to be skipped.
fn python() -> Option<PathBuf> {
    match super::pyvisa::python() {
        Ok(p) => Some(p),
        Err(why) if std::env::var_os("GRANLAB_REQUIRE_CLIENTS").is_some() => panic!("{why}"),
        Err(why) => {
            eprintln!("skipped: {why}");
            None
        }
    }
}

/// `granlab serve` as a child process on free ports.
struct Served {
    child: Child,
    /// Command ports: instron, shaker, clamshell.
    ports: [u16; 3],
    stderr: PathBuf,
}

impl Served {
    /// Starts `granlab serve --rig small` on free ports, with `extra` arguments (`--pace
    /// free` unless they set a pace), under `prefix` (e.g. `prlimit --nofile=64:64`).
    fn start(scratch: &TempDir, prefix: &[&str], extra: &[&str]) -> Served {
        let stderr = scratch.file("serve.stderr");
        let mut args: Vec<&str> = prefix.to_vec();
        let exe = granlab();
        args.push(exe.to_str().unwrap());
        args.extend([
            "serve",
            "--rig",
            "small",
            "--instron-port",
            "0",
            "--shaker-port",
            "0",
            "--clamshell-port",
            "0",
        ]);
        if !extra.contains(&"--pace") {
            args.extend(["--pace", "free"]);
        }
        args.extend(extra);
        let mut child = Command::new(args[0])
            .args(&args[1..])
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(std::fs::File::create(&stderr).unwrap())
            .spawn()
            .unwrap();
        let mut lines = BufReader::new(child.stdout.take().unwrap()).lines();
        let mut ports = [0u16; 3];
        for (k, name) in ["instron", "shaker", "clamshell"].iter().enumerate() {
            let line = lines
                .next()
                .unwrap_or_else(|| panic!("serve printed no port for {name}"))
                .unwrap();
            let prefix = format!("{name} listening on ");
            let addr = line
                .strip_prefix(&prefix)
                .unwrap_or_else(|| panic!("unexpected line {line:?}"));
            ports[k] = addr.rsplit(':').next().unwrap().parse().unwrap();
        }
        Served {
            child,
            ports,
            stderr,
        }
    }

    /// Runs `faults.py CASE` against the server; returns what it printed.
    fn client(&self, python: &Path, case: &str) -> String {
        let out = Command::new(python)
            .arg(scripts().join("faults.py"))
            .arg(case)
            .args(self.ports.map(|p| p.to_string()))
            .output()
            .unwrap();
        let stdout = String::from_utf8_lossy(&out.stdout).to_string();
        assert!(
            out.status.success(),
            "faults.py {case} failed:\nstdout: {stdout}\nstderr: {}\nserver stderr: {}",
            String::from_utf8_lossy(&out.stderr),
            self.stderr_text()
        );
        eprintln!("faults.py {case}: {stdout}");
        stdout
    }

    fn stderr_text(&self) -> String {
        std::fs::read_to_string(&self.stderr).unwrap_or_default()
    }

    /// Sends `signal` (a `kill` name: TERM, KILL) and waits for the exit; returns its code
    /// (`None`: killed by the signal) and the server's stderr.
    fn signal(mut self, signal: &str) -> (Option<i32>, String) {
        signal_pid(self.child.id(), signal);
        let status = wait_for(&mut self.child, Duration::from_secs(30));
        (status, self.stderr_text())
    }
}

impl Drop for Served {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn signal_pid(pid: u32, signal: &str) {
    let ok = Command::new("kill")
        .args([&format!("-{signal}"), &pid.to_string()])
        .status()
        .unwrap()
        .success();
    assert!(ok, "kill -{signal} {pid}");
}

fn wait_for(child: &mut Child, limit: Duration) -> Option<i32> {
    let start = Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            return status.code();
        }
        assert!(start.elapsed() < limit, "the process did not end");
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// Both independent readers over a whole file (`check_mcap.py`: seeking with CRCs and
/// linear; `walk_mcap.py`): the official reader's verdict.
fn check_whole(file: &Path) -> serde_json::Value {
    crate::record::check_whole(file)
        .0
        .expect("the official reader, which these tests need")
}

fn count(report: &serde_json::Value, topic: &str) -> u64 {
    report["messages"][topic].as_u64().unwrap_or(0)
}

#[test]
fn commands_that_would_crash_the_lab_are_refused_or_interlocked() {
    let Some(python) = python() else { return };
    let scratch = TempDir::new("faults-commands");
    let recording = scratch.file("serve.mcap");
    let served = Served::start(&scratch, &[], &["--record", recording.to_str().unwrap()]);
    served.client(&python, "commands");
    let (code, stderr) = served.signal("TERM");
    assert_eq!(code, Some(0), "serve ends cleanly on SIGTERM:\n{stderr}");
    assert!(stderr.contains("SIGTERM"), "{stderr}");
    assert!(stderr.contains("interlock"), "{stderr}");
    let report = check_whole(&recording);
    for topic in [
        "/dem/stats",
        "/dem/bodies",
        "/dem/walls",
        "/log",
        "/instron/event",
    ] {
        assert!(count(&report, topic) > 0, "{topic} recorded: {report}");
    }
    // The interlock is in the log, as it was told on stderr.
    let log: Vec<_> = granlab::record::messages(&recording, Some(&["/log"]))
        .unwrap()
        .collect::<Result<_, _>>()
        .unwrap();
    assert!(
        log.iter().any(|m| m.data["message"]
            .as_str()
            .is_some_and(|t| t.contains("interlock"))),
        "{log:?}"
    );

    // The tick that blew up left no samples: the telemetry's sequence has no gap and its
    // time never goes back.
    let samples: Vec<_> = granlab::record::messages(&recording, Some(&["/instron/telemetry"]))
        .unwrap()
        .collect::<Result<_, _>>()
        .unwrap();
    assert!(samples.len() > 100);
    for w in samples.windows(2) {
        assert!(
            w[1].log_time_ns > w[0].log_time_ns,
            "time goes on: {:?}",
            &w
        );
        assert_eq!(
            w[1].data["seq"].as_u64(),
            w[0].data["seq"].as_u64().map(|s| s + 1),
            "no gap in the sequence"
        );
    }

    // `granlab validate --json` into a pipe whose reader has gone: no panic.
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let out = Command::new(granlab())
        .args(["validate", recording.to_str().unwrap(), "--json"])
        .stdout(writer)
        .stderr(Stdio::piped())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(!out.status.success(), "a closed stdout is not a success");
}

#[test]
fn opc_holds_only_its_client_and_device_clear_or_hang_up_release_it() {
    let Some(python) = python() else { return };
    let scratch = TempDir::new("faults-opc");
    let served = Served::start(&scratch, &[], &[]);
    served.client(&python, "opc");
    let (code, stderr) = served.signal("TERM");
    assert_eq!(code, Some(0), "{stderr}");
}

#[test]
fn a_port_survives_running_out_of_file_descriptors() {
    let Some(python) = python() else { return };
    let scratch = TempDir::new("faults-fds");
    let served = Served::start(&scratch, &["prlimit", "--nofile=64:64", "--"], &[]);
    let out = served.client(&python, "fds");
    let (code, stderr) = served.signal("TERM");
    assert_eq!(code, Some(0), "{stderr}");
    let report: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert!(
        report["refused"].as_u64().unwrap_or(0) > 0 || stderr.contains("accept failed"),
        "the descriptors ran out: {report}\n{stderr}"
    );
    if stderr.contains("accept failed") {
        assert!(stderr.contains("accepting again"), "{stderr}");
    }
}

#[test]
fn sigkill_while_serving_leaves_a_recording_the_default_reader_reads() {
    if python().is_none() {
        return;
    }
    let scratch = TempDir::new("faults-kill");
    let recording = scratch.file("killed.mcap");
    let served = Served::start(&scratch, &[], &["--record", recording.to_str().unwrap()]);
    // Let it record a few flushes (one a second), then kill it.
    std::thread::sleep(Duration::from_millis(3500));
    let (code, _) = served.signal("KILL");
    assert_eq!(code, None, "killed by the signal");
    // Every mode of the official reader: the streaming reader with CRCs, and
    // `make_reader(f).iter_messages()` with its defaults on a pipe and on the file.
    let report = check_stream(&recording).expect("the official reader");
    let read = report["message_count"].as_u64().unwrap_or(0);
    assert!(report["ok"] == true && read > 0, "{report}");
    for mode in ["default_stream", "seeking"] {
        assert_eq!(report[mode]["ok"], true, "{mode}: {report}");
        assert_eq!(
            report[mode]["message_count"].as_u64(),
            Some(read),
            "{mode}: {report}"
        );
    }
    assert!(count(&report, "/dem/stats") > 0, "{report}");
    let whole = scratch.file("recovered.mcap");
    // `recover` makes it whole, saying what the kill lost (the summary; exit code 1).
    let out = Command::new(granlab())
        .args(["recover"])
        .args([&recording, &whole])
        .output()
        .unwrap();
    let said = String::from_utf8_lossy(&out.stdout);
    assert!(said.contains("lost"), "{said}");
    let whole_report = check_whole(&whole);
    assert_eq!(
        whole_report["message_count"].as_u64(),
        Some(read),
        "{whole_report}"
    );
}

#[test]
fn sigterm_ends_a_run_with_its_recording_finished() {
    if python().is_none() {
        return;
    }
    let scratch = TempDir::new("faults-run-term");
    let recording = scratch.file("run.mcap");
    let mut child = Command::new(granlab())
        .args(["run", "column", "--set", "rig=small", "-q", "-o"])
        .arg(&recording)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_secs(3));
    signal_pid(child.id(), "TERM");
    let code = wait_for(&mut child, Duration::from_secs(60));
    let mut stdout = String::new();
    child
        .stdout
        .take()
        .unwrap()
        .read_to_string(&mut stdout)
        .unwrap();
    assert_ne!(code, None, "the run ended by itself, not by the signal");
    assert!(stdout.contains("stopped by the user"), "{stdout}");
    let report = check_whole(&recording);
    assert!(count(&report, "/clamshell/telemetry") > 0, "{report}");
}

/// Writes a procedure file and runs it with `args`; returns (exit code, stdout + stderr).
fn run_procedure(scratch: &TempDir, text: &str, args: &[&str]) -> (Option<i32>, String) {
    let file = scratch.file("budget.rhai");
    std::fs::write(&file, text).unwrap();
    let out = Command::new(granlab())
        .arg("run")
        .arg(&file)
        .args(["-q", "-o"])
        .arg(scratch.file("budget.mcap"))
        .args(args)
        .output()
        .unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    (out.status.code(), text)
}

#[test]
fn a_runaway_procedure_ends_on_its_budget_at_its_line() {
    let scratch = TempDir::new("faults-budget");
    let start = Instant::now();
    let (code, text) = run_procedure(
        &scratch,
        "// spins\nlet n = 0;\nloop {\n    n += 1;\n}\n",
        &["--max-operations", "200000"],
    );
    assert_eq!(code, Some(1), "{text}");
    assert!(text.contains("budget.rhai:4"), "names the line: {text}");
    assert!(text.contains("200000 script operations"), "{text}");
    // Waiting in simulation time costs few operations: the wall-time budget ends it.
    let (code, text) = run_procedure(
        &scratch,
        "let k = 0;\nloop {\n    wait(0.01);\n    k += 1;\n}\n",
        &["--max-wall", "2 s"],
    );
    assert_eq!(code, Some(1), "{text}");
    assert!(text.contains("wall-time budget of 2 s"), "{text}");
    assert!(text.contains("budget.rhai:3"), "names the line: {text}");
    assert!(start.elapsed() < Duration::from_secs(60));
}

/// The server's resident memory [kB] and open file descriptors, from `/proc`.
fn usage(pid: u32) -> (u64, usize) {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
    let rss = status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.split_whitespace().next()?.parse().ok())
        .unwrap_or(0);
    let fds = std::fs::read_dir(format!("/proc/{pid}/fd")).map_or(0, |d| d.count());
    (rss, fds)
}

/// A soak of `granlab serve`: `GRANLAB_SOAK_S` seconds (default 60) of short-lived
/// connections with random valid and invalid lines from 8 client threads, on loopback.
/// Prints the server's memory and descriptors before and after; fails if descriptors leak
/// or memory grows by more than 64 MB.
/// `cargo test --release --test main soak -- --ignored --nocapture`.
#[test]
#[ignore = "a soak of minutes: run by hand"]
fn soak_serve_with_short_lived_clients() {
    let Some(python) = python() else { return };
    let seconds: f64 = std::env::var("GRANLAB_SOAK_S")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(60.0);
    let scratch = TempDir::new("faults-soak");
    let served = Served::start(&scratch, &[], &["--pace", "realtime"]);
    let pid = served.child.id();
    // Warm up: one connection per port, so buffers and tasks exist before the baseline.
    std::thread::sleep(Duration::from_secs(1));
    let before = usage(pid);
    let start = Instant::now();
    let out = Command::new(&python)
        .arg(scripts().join("faults.py"))
        .arg("soak")
        .args(served.ports.map(|p| p.to_string()))
        .arg(seconds.to_string())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(
        out.status.success(),
        "soak: {stdout}{}\n{}",
        String::from_utf8_lossy(&out.stderr),
        served.stderr_text()
    );
    std::thread::sleep(Duration::from_secs(2));
    let after = usage(pid);
    let report: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
    eprintln!(
        "soak of {:.0} s: {} connections, {} lines, {} replies; server RSS {} -> {} kB, \
         open descriptors {} -> {}",
        start.elapsed().as_secs_f64(),
        report["connections"],
        report["lines"],
        report["replies"],
        before.0,
        after.0,
        before.1,
        after.1
    );
    let (code, stderr) = served.signal("TERM");
    assert_eq!(code, Some(0), "{stderr}");
    assert!(
        after.1 <= before.1 + 2,
        "descriptors leak: {before:?} -> {after:?}"
    );
    assert!(
        after.0 < before.0 + 64 * 1024,
        "memory grows: {before:?} -> {after:?}"
    );
}
