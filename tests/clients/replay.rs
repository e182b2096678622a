//! PyVISA on a replay: `pyvisa_replay.py` (beside this file) queries a replayed Instron over
//! TCP as it would query the live twin: the recorded replies, a reply held until its
//! recorded time, the replay's error for a line that was never recorded. The recording is
//! written here with the [`Recorder`] (the Instron definition attached, as `granlab serve
//! --record` attaches it) and replayed in this process at the recorded timing.

use std::net::{Ipv4Addr, SocketAddr};
use std::path::PathBuf;
use std::process::Command;

use granlab::lab::replay::{Replay, ReplayOptions};
use granlab::record::{LogLevel, RecordOptions, Recorder, RunInfo};
use granlab::twin::Instron;

use super::pyvisa::python;

/// The recording: exchanges at 0 s, one sample a second, and a log line at 600 s, so the
/// replay outlasts the client.
fn write_recording(path: &std::path::Path) {
    let definition = Instron::builtin_definition().unwrap();
    let info = granlab::lab::recording::instrument_info("instron", &definition, 1.0);
    let run = RunInfo {
        metadata: Vec::new(),
        attachments: vec![granlab::lab::recording::definition_attachment(&definition)],
    };
    let rec = Recorder::create(RecordOptions::new(path), run, &[info]).unwrap();
    let exchanges = [
        (
            "*IDN?",
            0.0,
            0.001,
            Some("granlab,INSTRON-5800-TWIN,5800-0001,0.1.0"),
        ),
        ("CROS:SPE?", 0.0, 0.001, Some("5")),
        ("MEAS:LOAD?", 0.0, 0.001, Some("12.5")),
        ("TEST:STAR", 0.0, 0.001, None),
        ("*OPC?", 0.0, 0.5, Some("1")),
    ];
    for (k, (line, received, answered, reply)) in exchanges.into_iter().enumerate() {
        rec.command(0, k as u64, 1, received, line);
        rec.reply(0, k as u64, received, answered, reply);
    }
    for k in 0..600u64 {
        let t = k as f64;
        rec.sample(0, k, t, &[t, 0.0, 12.5, 0.0, 0.0, 1.0]);
    }
    rec.log(600.0, LogLevel::Info, "test", "end", "test.rhai", 1);
    rec.finish().unwrap();
}

#[test]
fn pyvisa_queries_a_replayed_instron_over_tcp() {
    let python = match python() {
        Ok(p) => p,
        Err(why) if std::env::var_os("GRANLAB_REQUIRE_CLIENTS").is_some() => panic!("{why}"),
        Err(why) => {
            eprintln!("skipped: {why}");
            return;
        }
    };
    let dir = std::env::temp_dir().join(format!("granlab-pyvisa-replay-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let recording = dir.join("replay.mcap");
    write_recording(&recording);
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()
        .unwrap();
    let port = runtime.block_on(async {
        let mut replay = Replay::open(&recording, &ReplayOptions::default()).unwrap();
        let any = SocketAddr::new(Ipv4Addr::LOCALHOST.into(), 0);
        let endpoint = replay.listen("instron", any, any).await.unwrap();
        tokio::spawn(replay.run());
        endpoint.command.port()
    });
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/clients/pyvisa_replay.py");
    let output = Command::new(&python)
        .arg(&script)
        .arg(port.to_string())
        .output()
        .unwrap();
    drop(runtime);
    let stdout = String::from_utf8_lossy(&output.stdout);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        output.status.success(),
        "the PyVISA client failed:\nstdout: {stdout}\nstderr: {stderr}"
    );
    eprintln!("pyvisa client read: {stdout}");
    let _ = std::fs::remove_dir_all(&dir);
}
