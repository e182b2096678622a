//! The `granlab` binary replays a recording written with the [`Recorder`]: it prints where
//! each instrument is served, streams the recorded samples in the live format, answers a
//! recorded query, and exits when the recording ends. The recording's samples start 1 s in,
//! so the viewer, which connects once the ports are printed, has that long to get there
//! (a line it missed anyway is not an error: the lines it got must be the recording's last
//! ones, in order).

use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

use granlab::protocol::TelemetryFormat;
use granlab::record::{InstrumentInfo, LogLevel, RecordOptions, Recorder, RunInfo};
use granlab::twin::Instron;

use crate::record::TempDir;

fn granlab() -> Command {
    Command::new(env!("CARGO_BIN_EXE_granlab"))
}

/// An Instron recording: the definition attached, a `CROS:SPE?` exchange at 0 s, samples at
/// 100 Hz from 1 s to 1.5 s. Returns the sample lines the live twin would have streamed.
fn write_recording(path: &Path) -> Vec<String> {
    let definition = Instron::builtin_definition().unwrap();
    let channels: Vec<(String, String)> = definition
        .telemetry
        .channels
        .iter()
        .map(|c| (c.name.clone(), c.unit.clone()))
        .collect();
    let run = RunInfo {
        metadata: Vec::new(),
        attachments: vec![granlab::lab::recording::definition_attachment(&definition)],
    };
    let info = InstrumentInfo {
        name: "instron".into(),
        channels: channels.clone(),
        rate: 100.0,
    };
    let rec = Recorder::create(RecordOptions::new(path), run, &[info]).unwrap();
    rec.log(0.0, LogLevel::Info, "test", "start", "test.rhai", 1);
    rec.command(0, 0, 1, 0.0, "CROS:SPE?");
    rec.reply(0, 0, 0.0, 0.001, Some("5"));
    let format = TelemetryFormat {
        twin: "instron".into(),
        channels: channels[1..].to_vec(),
    };
    let mut lines = Vec::new();
    for k in 0..=50u64 {
        let t = 1.0 + k as f64 * 0.01;
        let values = [
            0.1 * k as f64,
            1.0 / (k + 1) as f64,
            1.0e-7 * k as f64,
            2.5e6,
            1.0,
        ];
        rec.sample(0, k, t, &[&[t][..], &values[..]].concat());
        lines.push(format.line(k, t, &values));
    }
    rec.finish().unwrap();
    lines
}

/// `<twin> replaying on <addr> (telemetry on <addr>)` read back.
fn addresses(line: &str) -> (String, SocketAddr, SocketAddr) {
    let (name, rest) = line.split_once(" replaying on ").expect(line);
    let (command, telemetry) = rest.split_once(" (telemetry on ").expect(line);
    let telemetry = telemetry.strip_suffix(')').expect(line);
    (
        name.to_string(),
        command.parse().unwrap(),
        telemetry.parse().unwrap(),
    )
}

#[test]
fn granlab_replay_serves_a_recording_until_its_end() {
    let dir = TempDir::new("replay-cli");
    let path = dir.file("run.mcap");
    let recorded = write_recording(&path);
    let mut child = granlab()
        .arg("replay")
        .arg(&path)
        .args([
            "--instron-port",
            "0",
            "--shaker-port",
            "0",
            "--clamshell-port",
            "0",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdout = BufReader::new(child.stdout.take().unwrap());
    let mut first = String::new();
    stdout.read_line(&mut first).unwrap();
    let (name, command, telemetry) = addresses(first.trim_end());
    assert_eq!(name, "instron");

    let viewer = TcpStream::connect(telemetry).unwrap();
    viewer
        .set_read_timeout(Some(Duration::from_secs(30)))
        .unwrap();
    let mut viewer = BufReader::new(viewer);
    let mut header = String::new();
    viewer.read_line(&mut header).unwrap();
    assert_eq!(
        header,
        "# instron telemetry: seq,time[s],extension[mm],load[N],strain[%],stress[kPa],contact[1]\n"
    );

    let mut client = TcpStream::connect(command).unwrap();
    client
        .set_read_timeout(Some(Duration::from_secs(30)))
        .unwrap();
    client.write_all(b"cros:spe?\nBOGUS?\nSYST:ERR?\n").unwrap();
    let mut replies = BufReader::new(client.try_clone().unwrap());
    let mut reply = String::new();
    replies.read_line(&mut reply).unwrap();
    assert_eq!(reply, "5\n");
    reply.clear();
    replies.read_line(&mut reply).unwrap();
    assert!(
        reply.starts_with("-200,\"Execution error;replay: BOGUS? not in the recording before t = "),
        "{reply}"
    );

    let mut streamed = String::new();
    viewer.read_to_string(&mut streamed).unwrap();
    let streamed: Vec<&str> = streamed.lines().collect();
    assert!(!streamed.is_empty());
    assert_eq!(
        streamed,
        recorded[recorded.len() - streamed.len()..],
        "the lines streamed are the recording's last ones"
    );
    let status = child.wait().unwrap();
    let mut stderr = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut stderr)
        .unwrap();
    assert!(status.success(), "{status}: {stderr}");
    assert!(
        stderr.contains("replayed to t = 1.500 s: 51 telemetry lines"),
        "{stderr}"
    );
}

#[test]
fn granlab_replay_says_what_it_cannot_replay() {
    let dir = TempDir::new("replay-cli-errors");
    let path = dir.file("run.mcap");
    write_recording(&path);
    let bytes = std::fs::read(&path).unwrap();
    let cut = dir.file("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() - 100]).unwrap();
    let fails = |args: &[&str], file: &Path, code: i32, says: &str| {
        let out = granlab()
            .arg("replay")
            .arg(file)
            .args(args)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(code), "{args:?}: {stderr}");
        assert!(stderr.contains(says), "{args:?}: {stderr}");
        assert!(out.stdout.is_empty(), "{args:?}");
    };
    fails(&[], &dir.file("none.mcap"), 3, "none.mcap");
    fails(&[], &cut, 2, "granlab recover");
    fails(
        &["--rate", "0"],
        &path,
        2,
        "--rate: replay rate 0: it must be a positive number",
    );
    fails(
        &["--start", "2"],
        &path,
        2,
        "--start: start time 2 s is outside the recording, which runs from 0.000000 s to \
         1.500000 s of simulation time",
    );
    fails(
        &["--topics", "/instron/telemetry,/press/reply"],
        &path,
        2,
        "--topics: no topic /press/reply in the recording; its topics are: /dem/bodies",
    );
}
