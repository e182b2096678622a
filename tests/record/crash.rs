//! A killed run: a child process (this test binary, re-run on one ignored test) records,
//! flushes, records on into the open chunk, says how far it flushed and how long the file
//! was then, and is killed with SIGKILL, so no destructor, `finish` or buffer flush runs.
//! The recorder writes chunks whole, each followed by a provisional end (a data end and a
//! footer without summary), so the file it leaves must be exactly the bytes on disk at the
//! flush: the header, the run's metadata, the one closed chunk with its message index, the
//! provisional end. The official Python reader must read exactly the flushed messages in
//! every mode a user would try first (`make_reader(f).iter_messages()` with its defaults,
//! on a stream that cannot seek and on the file, and `StreamReader`); our indexed readers
//! refuse it, pointing at `granlab recover`; and `recover` must write a whole file with
//! exactly the flushed messages that both independent readers accept, reporting that the
//! writer never finished.
//!
//! The child uses a queue of one message: when a send returns, the writer thread has taken
//! the message before it off the queue, so every message but the last two has been handed
//! to the MCAP writer. Uncompressed, the messages after the flush are some 80 kB: more than
//! the 8 KiB file buffer the recorder once wrote through (which left the open chunk's
//! placeholder header on disk), less than a 1 MiB chunk, so none of them may reach the file.

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::Duration;

use granlab::record::{self, InstrumentInfo, Loss, RecordError, RecordOptions, Recorder, RunInfo};
use mcap::records::op;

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
    let mut options = RecordOptions::new(&path);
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
    let flushed_bytes = std::fs::metadata(&path).unwrap().len();
    (FLUSHED..FLUSHED + AFTER).for_each(sample);
    println!("flushed {FLUSHED} in {flushed_bytes} bytes");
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
        let said = said.and_then(|s| {
            let (n, bytes) = s.split_once(" in ")?;
            Some((
                n.to_string(),
                bytes.strip_suffix(" bytes")?.parse::<u64>().ok()?,
            ))
        });
        let _ = tx.send(said);
    });
    let said = rx.recv_timeout(Duration::from_secs(120));
    child.kill().unwrap();
    child.wait().unwrap();
    let flushed_bytes = match said {
        Ok(Some((n, bytes))) if n == FLUSHED.to_string() => bytes,
        other => panic!("the child did not get to its flush: {other:?}"),
    };

    // On disk: exactly what was there at the flush, whole records ending in the
    // provisional end; nothing of the open chunk.
    let bytes = std::fs::read(&path).unwrap();
    assert_eq!(bytes.len() as u64, flushed_bytes);
    assert_eq!(
        opcodes(&bytes),
        [
            op::HEADER,
            op::METADATA,
            op::CHUNK,
            op::MESSAGE_INDEX,
            op::DATA_END,
            op::FOOTER
        ]
    );
    let mut provisional_end = vec![op::DATA_END, 4, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0];
    provisional_end.extend([op::FOOTER, 20, 0, 0, 0, 0, 0, 0, 0]);
    provisional_end.extend([0; 20]);
    provisional_end.extend(mcap::MAGIC);
    assert!(
        bytes.ends_with(&provisional_end),
        "{:?}",
        &bytes[bytes.len() - 50..]
    );

    // Indexed readers need the summary: ours says to recover.
    let e = record::info(&path).unwrap_err();
    assert!(matches!(e, RecordError::Incomplete { .. }), "{e:?}");
    assert!(e.to_string().contains("granlab recover"), "{e}");

    // The official reader reads exactly what was flushed, in every mode: the
    // `StreamReader` with CRCs checked, and `make_reader(f).iter_messages()` with its
    // defaults on a stream that cannot seek and on the file (the seeking reader finds no
    // summary and reads the file from the start). The indexed summary is not there.
    if let Some(v) = check_stream(&path) {
        for read in [&v, &v["default_stream"], &v["seeking"]] {
            assert_eq!(read["ok"], true, "{v}");
            assert_eq!(count(read, "message_count"), FLUSHED, "{v}");
            assert_eq!(count(read, "last_log_time"), (FLUSHED - 1) * 1_000_000);
        }
        assert_eq!(v["metadata"], serde_json::json!(["run"]));
        assert_eq!(v["indexed_error"], "no summary", "{v}");
    }

    let recovered = dir.file("recovered.mcap");
    let report = record::recover(&path, &recovered).unwrap();
    assert_eq!(report.messages["/instron/telemetry"], FLUSHED, "{report}");
    assert_eq!(report.last_log_time_ns, Some((FLUSHED - 1) * 1_000_000));
    assert_eq!(report.metadata, ["run"]);
    assert_eq!(report.valid_bytes, flushed_bytes, "{report}");
    // Every record on disk is kept; what the writer held in memory is counted lost.
    assert!(!report.lossless());
    assert_eq!(report.lost, [Loss::NoSummary], "{report}");
    let text = report.to_string();
    assert!(
        text.contains("no summary") && text.contains("never finished"),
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

/// The opcodes of the records of a file whose records are whole, in order.
fn opcodes(bytes: &[u8]) -> Vec<u8> {
    assert_eq!(bytes[..8], *mcap::MAGIC);
    let mut at = 8;
    let mut ops = Vec::new();
    while at + 9 <= bytes.len() {
        let length = u64::from_le_bytes(bytes[at + 1..at + 9].try_into().unwrap()) as usize;
        ops.push(bytes[at]);
        at += 9 + length;
        if bytes[at - 9 - length] == op::FOOTER {
            break;
        }
    }
    assert_eq!(at + 8, bytes.len(), "the end magic, and nothing after it");
    ops
}
