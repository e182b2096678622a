//! A killed run: a child process (this test binary, re-run on one ignored test) records,
//! flushes, records on into the open chunk, says how far it flushed, and is killed with
//! SIGKILL, so no destructor, `finish` or buffer flush runs. The file it leaves must be
//! readable by the official streaming reader up to exactly the last flush; the indexed
//! readers (ours and Python's `make_reader`) refuse it, ours pointing at `granlab
//! recover`; and `recover` must write a whole file with exactly the flushed messages that
//! both independent readers accept, reporting the unfinished chunk and the missing footer.
//!
//! The child uses a queue of one message: when a send returns, the writer thread has taken
//! the message before it off the queue, so every message but the last two has been handed
//! to the MCAP writer. Uncompressed, the messages after the flush overflow the 8 KiB file
//! buffer, so the open chunk's placeholder header is on disk when the child dies.

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::Duration;

use granlab::record::{self, InstrumentInfo, Loss, RecordError, RecordOptions, Recorder, RunInfo};

use super::{check_stream, check_whole, count, TempDir};

const CHILD_ENV: &str = "GRANLAB_RECORD_CRASH_CHILD";
const FLUSHED: u64 = 500;
const AFTER: u64 = 1000;

fn instrument() -> Vec<InstrumentInfo> {
    vec![InstrumentInfo {
        name: "instron".into(),
        channels: vec![("time".into(), "s".into()), ("load".into(), "N".into())],
        rate: 1000.0,
    }]
}

/// The child's side; does nothing unless started by the test below.
#[test]
#[ignore = "run as a child process by killed_run_leaves_a_recording_readable_to_its_last_flush"]
fn crash_child_records_then_waits_to_be_killed() {
    let Some(path) = std::env::var_os(CHILD_ENV) else {
        return;
    };
    let mut options = RecordOptions::new(path);
    options.compression = false;
    options.queue = 1;
    options.flush_every = Duration::ZERO;
    let mut info = RunInfo::default();
    info.metadata
        .push(("run".into(), [("seed".to_string(), "7".to_string())].into()));
    let rec = Recorder::create(options, info, &instrument()).unwrap();
    let sample = |k: u64| {
        let t = k as f64 / 1000.0;
        rec.sample(0, k, t, &[t, 3.0 * t]);
    };
    (0..FLUSHED).for_each(sample);
    rec.flush();
    (FLUSHED..FLUSHED + AFTER).for_each(sample);
    println!("flushed {FLUSHED}");
    // Blocks until killed (or until the parent goes away and stdin closes).
    let _ = std::io::stdin().read_line(&mut String::new());
    std::mem::forget(rec);
    std::process::abort();
}

#[test]
fn killed_run_leaves_a_recording_readable_to_its_last_flush() {
    let dir = TempDir::new("crash");
    let path = dir.file("killed.mcap");
    let mut child = Command::new(std::env::current_exe().unwrap())
        .args([
            "record::crash::crash_child_records_then_waits_to_be_killed",
            "--exact",
            "--ignored",
            "--nocapture",
            "--test-threads=1",
        ])
        .env(CHILD_ENV, &path)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // libtest prints the test's name and our line on one line: look for ours in it. A
    // thread reads, so that a child that hangs fails the test instead of hanging it.
    let stdout = BufReader::new(child.stdout.take().unwrap());
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let said = stdout
            .lines()
            .map_while(Result::ok)
            .find_map(|l| l.split_once("flushed ").map(|(_, n)| n.trim().to_string()));
        let _ = tx.send(said);
    });
    let said = rx.recv_timeout(Duration::from_secs(120));
    child.kill().unwrap();
    child.wait().unwrap();
    assert_eq!(
        said,
        Ok(Some(FLUSHED.to_string())),
        "the child did not get to its flush"
    );

    // Indexed readers need the summary: ours says to recover.
    let e = record::info(&path).unwrap_err();
    assert!(matches!(e, RecordError::Incomplete { .. }), "{e:?}");
    assert!(e.to_string().contains("granlab recover"), "{e}");

    // The official streaming reader reads exactly what was flushed, then stops.
    if let Some(v) = check_stream(&path) {
        assert_eq!(v["ok"], false, "{v}");
        assert_eq!(count(&v, "message_count"), FLUSHED, "{v}");
        assert_eq!(count(&v, "last_log_time"), (FLUSHED - 1) * 1_000_000);
        assert_eq!(v["metadata"], serde_json::json!(["run"]));
        assert!(v["indexed_error"].is_string(), "make_reader opened it: {v}");
    }

    let recovered = dir.file("recovered.mcap");
    let report = record::recover(&path, &recovered).unwrap();
    assert_eq!(report.messages["/instron/telemetry"], FLUSHED, "{report}");
    assert_eq!(report.last_log_time_ns, Some((FLUSHED - 1) * 1_000_000));
    assert_eq!(report.metadata, ["run"]);
    assert!(!report.lossless());
    assert!(
        matches!(report.lost[..], [Loss::UnfinishedChunk { bytes, .. }, Loss::NoFooter] if bytes > 8192),
        "{report}"
    );
    let text = report.to_string();
    assert!(
        text.contains("unfinished chunk") && text.contains("never finished"),
        "{text}"
    );

    let info = record::info(&recovered).unwrap();
    assert!(!info.finished, "a killed run has no recording_end");
    assert_eq!(
        info.channel("/instron/telemetry").unwrap().messages,
        FLUSHED
    );
    assert_eq!(
        info.channel("/instron/telemetry").unwrap().metadata["unit.load"],
        "N"
    );
    let (check, walk) = check_whole(&recovered);
    for v in [check, walk].into_iter().flatten() {
        assert_eq!(count(&v["messages"], "/instron/telemetry"), FLUSHED, "{v}");
    }
    let last = record::messages(&recovered, Some(&["/instron/telemetry"]))
        .unwrap()
        .last()
        .unwrap()
        .unwrap();
    assert_eq!(last.data["seq"], FLUSHED - 1);
}
