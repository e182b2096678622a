//! Replays of small recordings written with the [`Recorder`], over TCP on free ports. Time
//! is tokio's paused time: a sleep advances it at once, so the timing checks are exact in
//! virtual time (to tokio's timer resolution of 1 ms) and never wait on the wall clock.

use std::net::{Ipv4Addr, SocketAddr};
use std::path::Path;
use std::time::Duration;

use tokio::io::{AsyncBufReadExt, BufReader};
use tokio::net::TcpStream;
use tokio::time::Instant;

use super::*;
use crate::protocol::{parse_sample_line, ScpiClient, TelemetryFormat};
use crate::record::testing::{instruments, TempDir};
use crate::record::{LogLevel, RecordOptions, Recorder, RunInfo};
use crate::twin::Instron;

/// Tokio's timer resolution: a sleep ends on the first millisecond tick at or after its
/// deadline.
const TICK: Duration = Duration::from_millis(1);

fn any() -> SocketAddr {
    SocketAddr::new(Ipv4Addr::LOCALHOST.into(), 0)
}

/// Values that only come back if nothing on the way rounds, reformats or clamps them.
const TRICKY: [f64; 12] = [
    0.1 + 0.2,
    1.0e-7,
    2.5e6,
    -0.0,
    f64::MIN_POSITIVE,
    1.0 / 3.0,
    f64::MAX,
    -123.456,
    5.0e-324,
    12.5,
    f64::NAN,
    f64::INFINITY,
];

/// One recorded Instron sample: time [s] and the five channel values.
type InstronSample = (u64, f64, [f64; 5]);

/// An Instron recording as `granlab serve --record` writes one: the definition attached,
/// `samples` samples at 100 Hz with [`TRICKY`] values, and an exchange. Returns the samples.
fn write_instron(path: &Path, samples: u64) -> Vec<InstronSample> {
    let definition = Instron::builtin_definition().unwrap();
    let info = crate::lab::recording::instrument_info("instron", &definition, 100.0);
    let run = RunInfo {
        metadata: Vec::new(),
        attachments: vec![crate::lab::recording::definition_attachment(&definition)],
    };
    let rec = Recorder::create(RecordOptions::new(path), run, &[info]).unwrap();
    rec.command(0, 0, 1, 0.0, "CROS:SPE?");
    rec.reply(0, 0, 0.0, 0.001, Some("5"));
    let mut out = Vec::new();
    for k in 0..samples {
        let t = k as f64 * 0.01;
        let v = |i: u64| TRICKY[((k + i) % TRICKY.len() as u64) as usize];
        let values = [v(0), v(1), v(2), v(3), v(4)];
        rec.sample(
            0,
            k,
            t,
            &[t, values[0], values[1], values[2], values[3], values[4]],
        );
        out.push((k, t, values));
    }
    rec.finish().unwrap();
    out
}

/// A recorded exchange: line, taken up [s], answered [s], reply.
type Exchange<'a> = (&'a str, f64, f64, Option<&'a str>);

/// A recording of the test instruments `press` (time, load [N]) and `door`: press samples
/// at `times` with load = 2 t, the exchanges on the press, and a log line at `end` [s].
fn write_press(path: &Path, times: &[f64], exchanges: &[Exchange], end: f64) {
    let rec =
        Recorder::create(RecordOptions::new(path), RunInfo::default(), &instruments()).unwrap();
    for (k, (line, received, answered, reply)) in exchanges.iter().enumerate() {
        rec.command(0, k as u64, 1, *received, line);
        rec.reply(0, k as u64, *received, *answered, *reply);
    }
    for (k, &t) in times.iter().enumerate() {
        rec.sample(0, k as u64, t, &[t, 2.0 * t]);
    }
    rec.log(end, LogLevel::Info, "test", "end", "test.rhai", 1);
    rec.finish().unwrap();
}

/// Reads one line without its LF.
async fn line(reader: &mut BufReader<TcpStream>) -> String {
    let mut text = String::new();
    reader.read_line(&mut text).await.unwrap();
    text.trim_end_matches('\n').to_string()
}

/// Every further line until EOF, each with when it came.
async fn lines_until_eof(mut reader: BufReader<TcpStream>) -> Vec<(Instant, String)> {
    let mut out = Vec::new();
    loop {
        let text = line(&mut reader).await;
        if text.is_empty() {
            return out;
        }
        out.push((Instant::now(), text));
    }
}

/// Connects a telemetry viewer and reads its header (after which it is subscribed).
async fn viewer(addr: SocketAddr) -> (String, BufReader<TcpStream>) {
    let mut reader = BufReader::new(TcpStream::connect(addr).await.unwrap());
    let header = line(&mut reader).await;
    (header, reader)
}

#[tokio::test(start_paused = true)]
async fn telemetry_is_the_recorded_samples_bit_for_bit_in_order() {
    let dir = TempDir::new("replay-telemetry");
    let path = dir.file("a.mcap");
    let recorded = write_instron(&path, 60);
    let mut replay = Replay::open(&path, &ReplayOptions::default()).unwrap();
    assert_eq!(replay.instruments(), ["instron"]);
    assert_eq!(
        (replay.start(), replay.end()),
        (0.0, crate::record::ns_to_seconds(590_000_000))
    );
    let e = replay.listen("instron", any(), any()).await.unwrap();
    let (header, reader) = viewer(e.telemetry).await;
    // The columns in the definition's order, with its units: the live header.
    assert_eq!(
        header,
        "# instron telemetry: seq,time[s],extension[mm],load[N],strain[%],stress[kPa],contact[1]"
    );
    let format = TelemetryFormat::parse_header(&header).unwrap();
    let live = Instron::builtin_definition().unwrap();
    assert_eq!(format.channels.len(), live.telemetry.channels.len() - 1);
    let mut client = ScpiClient::new(TcpStream::connect(e.command).await.unwrap());
    assert_eq!(
        client.query("*IDN?").await.unwrap(),
        live.identity.idn(),
        "the identity of the attached definition"
    );
    let run = tokio::spawn(replay.run());
    let lines = lines_until_eof(reader).await;
    let summary = run.await.unwrap().unwrap();
    assert_eq!(summary.samples, recorded.len() as u64);
    assert_eq!(summary.cycles, 1);
    assert_eq!(lines.len(), recorded.len());
    for ((_, text), (seq, t, values)) in lines.iter().zip(&recorded) {
        let (got_seq, got_t, got) = parse_sample_line(text).unwrap();
        assert_eq!((got_seq, format!("{got_t:.9}")), (*seq, format!("{t:.9}")));
        assert_eq!(got.len(), 5, "{text}");
        for (g, v) in got.iter().zip(values) {
            if v.is_finite() {
                assert_eq!(g.to_bits(), v.to_bits(), "{text}");
            } else {
                // JSON kept only that it was not finite.
                assert!(g.is_nan(), "{text}");
            }
        }
    }
}

#[tokio::test(start_paused = true)]
async fn at_rate_10_from_a_start_time_each_sample_comes_at_t_minus_start_over_10() {
    let dir = TempDir::new("replay-timing");
    let path = dir.file("a.mcap");
    let times: Vec<f64> = (0..=20).map(|k| k as f64 * 0.05).collect();
    write_press(&path, &times, &[], 1.0);
    let options = ReplayOptions {
        rate: 10.0,
        start: Some(0.3),
        ..ReplayOptions::default()
    };
    let mut replay = Replay::open(&path, &options).unwrap();
    let e = replay.listen("press", any(), any()).await.unwrap();
    let (header, reader) = viewer(e.telemetry).await;
    assert_eq!(header, "# press telemetry: seq,time[s],load[N]");
    let clock = replay.clock();
    let run = tokio::spawn(replay.run());
    let lines = lines_until_eof(reader).await;
    let began = clock.began().expect("the clock began");
    let expected: Vec<(usize, f64)> = times
        .iter()
        .copied()
        .enumerate()
        .filter(|(_, t)| *t >= 0.3 - 1e-12)
        .collect();
    assert_eq!(lines.len(), expected.len());
    for ((at, text), (k, t)) in lines.iter().zip(&expected) {
        let (seq, time, values) = parse_sample_line(text).unwrap();
        assert_eq!(
            (seq, format!("{time:.9}"), values),
            (*k as u64, format!("{t:.9}"), vec![2.0 * t])
        );
        let due = Duration::from_secs_f64((t - 0.3) / 10.0);
        let came = *at - began;
        assert!(
            came + Duration::from_nanos(1) >= due && came < due + TICK,
            "sample {k} at t = {t} s came {came:?} after the start, due {due:?}"
        );
    }
    let summary = run.await.unwrap().unwrap();
    // Ends with the recording (its last message, the log line at 1 s), 70 ms in.
    assert_eq!(summary.time, crate::record::ns_to_seconds(1_000_000_000));
    assert!(Instant::now() - began >= Duration::from_millis(70));
}

#[tokio::test(start_paused = true)]
async fn queries_get_the_recorded_reply_at_the_recorded_time() {
    let dir = TempDir::new("replay-commands");
    let path = dir.file("a.mcap");
    let exchanges: [Exchange; 5] = [
        ("TEST:STAR", 0.05, 0.051, None),
        ("MEAS:LOAD?", 0.1, 0.101, Some("1.5")),
        ("*OPC?", 0.2, 0.6, Some("1")),
        ("MEAS:LOAD?", 0.5, 0.501, Some("2.5")),
        ("*IDN?", 0.9, 0.901, Some("ACME,PRESS,1,2")),
    ];
    write_press(&path, &[0.0, 1.0], &exchanges, 1.0);
    let options = ReplayOptions {
        start: Some(0.3),
        ..ReplayOptions::default()
    };
    let mut replay = Replay::open(&path, &options).unwrap();
    let e = replay.listen("press", any(), any()).await.unwrap();
    let mut client = ScpiClient::new(TcpStream::connect(e.command).await.unwrap());
    // Before `run` the clock stands at the start, 0.3 s.
    assert_eq!(client.query("MEAS:LOAD?").await.unwrap(), "1.5");
    assert_eq!(client.query("meas:load?").await.unwrap(), "1.5");
    // No definition attached: the recorded identity, although recorded later.
    assert_eq!(client.query("*IDN?").await.unwrap(), "ACME,PRESS,1,2");
    // A recorded command without reply: no reply, no error.
    client.send("TEST:STAR").await.unwrap();
    assert_eq!(client.query("SYST:ERR?").await.unwrap(), r#"0,"No error""#);
    client.send("MEAS:POS?").await.unwrap();
    assert_eq!(client.query("SYST:ERR:COUN?").await.unwrap(), "1");
    assert_eq!(
        client.query("SYST:ERR?").await.unwrap(),
        r#"-200,"Execution error;replay: MEAS:POS? not in the recording before t = 0.300000 s""#
    );
    let clock = replay.clock();
    let run = tokio::spawn(replay.run());
    tokio::time::sleep(Duration::from_millis(50)).await;
    // At 0.35 s the recorded *OPC? (taken up at 0.2 s) is still waiting: its reply comes
    // when the clock reaches 0.6 s, 250 ms later.
    let asked = Instant::now();
    assert_eq!(client.query("*OPC?").await.unwrap(), "1");
    let waited = Instant::now() - asked;
    assert!(
        waited >= Duration::from_millis(250) && waited < Duration::from_millis(250) + TICK,
        "{waited:?}"
    );
    assert_eq!(client.query("MEAS:LOAD?").await.unwrap(), "2.5");
    let summary = run.await.unwrap().unwrap();
    assert_eq!(summary.lines, 10);
    assert_eq!(clock.at(Instant::now()), 1_000_000_000);
}

#[tokio::test(start_paused = true)]
async fn topics_pick_what_is_served() {
    let dir = TempDir::new("replay-topics");
    let path = dir.file("a.mcap");
    let exchanges: [Exchange; 1] = [("MEAS:LOAD?", 0.1, 0.101, Some("1.5"))];
    write_press(&path, &[0.0, 0.1, 0.2], &exchanges, 0.2);
    let topics = |t: &[&str]| ReplayOptions {
        topics: t.iter().map(|s| s.to_string()).collect(),
        ..ReplayOptions::default()
    };
    let all = Replay::open(&path, &ReplayOptions::default()).unwrap();
    assert_eq!(all.instruments(), ["door", "press"]);
    let doors = Replay::open(&path, &topics(&["/door/reply"])).unwrap();
    assert_eq!(doors.instruments(), ["door"]);

    // Only the press telemetry: the door is not served, the press command port knows no
    // recorded line.
    let mut replay = Replay::open(&path, &topics(&["/press/telemetry"])).unwrap();
    assert_eq!(replay.instruments(), ["press"]);
    let e = replay.listen("door", any(), any()).await.unwrap_err();
    assert_eq!(
        e.to_string(),
        "no instrument called door in the replay; it replays: press"
    );
    let e = replay.listen("press", any(), any()).await.unwrap();
    let mut client = ScpiClient::new(TcpStream::connect(e.command).await.unwrap());
    tokio::time::sleep(Duration::from_millis(150)).await;
    client.send("MEAS:LOAD?").await.unwrap();
    assert_eq!(
        client.query("SYST:ERR?").await.unwrap(),
        r#"-200,"Execution error;replay: MEAS:LOAD?: /press/reply is not replayed""#
    );
    let (_, reader) = viewer(e.telemetry).await;
    tokio::spawn(replay.run());
    assert_eq!(lines_until_eof(reader).await.len(), 3);

    // Only the press replies: answered, and the telemetry stream has nothing but its header.
    let mut replay = Replay::open(&path, &topics(&["/press/reply"])).unwrap();
    let e = replay.listen("press", any(), any()).await.unwrap();
    let (header, reader) = viewer(e.telemetry).await;
    assert_eq!(header, "# press telemetry: seq,time[s],load[N]");
    let mut client = ScpiClient::new(TcpStream::connect(e.command).await.unwrap());
    let run = tokio::spawn(replay.run());
    tokio::time::sleep(Duration::from_millis(150)).await;
    assert_eq!(client.query("MEAS:LOAD?").await.unwrap(), "1.5");
    assert!(lines_until_eof(reader).await.is_empty());
    assert_eq!(run.await.unwrap().unwrap().samples, 0);
}

#[tokio::test(start_paused = true)]
async fn looping_starts_over_at_the_start_time() {
    let dir = TempDir::new("replay-loop");
    let path = dir.file("a.mcap");
    write_press(&path, &[0.0, 0.1, 0.2, 0.3], &[], 0.3);
    let options = ReplayOptions {
        start: Some(0.1),
        looping: true,
        ..ReplayOptions::default()
    };
    let mut replay = Replay::open(&path, &options).unwrap();
    let (header, mut rx) = replay.telemetry("press").unwrap();
    assert_eq!(header, "# press telemetry: seq,time[s],load[N]");
    let clock = replay.clock();
    let run = tokio::spawn(replay.run());
    let mut got = Vec::new();
    for _ in 0..8 {
        let text = rx.recv().await.unwrap();
        let at = Instant::now() - clock.began().unwrap();
        got.push((parse_sample_line(&text).unwrap().0, at.as_millis()));
    }
    // Passes of 0.2 s (0.1 s to 0.3 s): the last sample of a pass and the first of the
    // next are both due at the pass boundary.
    assert_eq!(
        got,
        [
            (1, 0),
            (2, 100),
            (3, 200),
            (1, 200),
            (2, 300),
            (3, 400),
            (1, 400),
            (2, 500)
        ]
    );
    assert!(!run.is_finished());
    run.abort();
}

#[test]
fn what_cannot_be_replayed_says_why() {
    let dir = TempDir::new("replay-errors");
    let path = dir.file("a.mcap");
    write_press(&path, &[0.0, 0.5], &[], 1.0);
    let open = |options: ReplayOptions| Replay::open(&path, &options).unwrap_err();
    let message = |options| open(options).to_string();

    let missing = Replay::open(dir.file("none.mcap"), &ReplayOptions::default()).unwrap_err();
    assert!(
        matches!(
            missing,
            ReplayError::Record(crate::record::RecordError::Io { .. })
        ),
        "{missing:?}"
    );
    let bytes = std::fs::read(&path).unwrap();
    let cut = dir.file("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let e = Replay::open(&cut, &ReplayOptions::default()).unwrap_err();
    assert!(e.to_string().contains("granlab recover"), "{e}");

    for rate in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        assert!(
            matches!(
                open(ReplayOptions {
                    rate,
                    ..ReplayOptions::default()
                }),
                ReplayError::BadRate { .. }
            ),
            "{rate}"
        );
    }
    assert_eq!(
        message(ReplayOptions {
            rate: 0.0,
            ..ReplayOptions::default()
        }),
        "replay rate 0: it must be a positive number (1 = the recorded timing, 10 = ten times \
         faster)"
    );
    assert_eq!(
        message(ReplayOptions {
            start: Some(1.5),
            ..ReplayOptions::default()
        }),
        "start time 1.5 s is outside the recording, which runs from 0.000000 s to 1.000000 s \
         of simulation time"
    );
    assert!(matches!(
        open(ReplayOptions {
            start: Some(-0.1),
            ..ReplayOptions::default()
        }),
        ReplayError::StartOutside { .. }
    ));
    assert_eq!(
        message(ReplayOptions {
            start: Some(1.0),
            looping: true,
            ..ReplayOptions::default()
        }),
        "cannot loop from t = 1.000000 s: the recording ends there (it runs from 0.000000 s \
         to 1.000000 s)"
    );
    let topics = |t: &str| ReplayOptions {
        topics: vec![t.to_string()],
        ..ReplayOptions::default()
    };
    assert_eq!(
        message(topics("/press/telemtry")),
        "no topic /press/telemtry in the recording; its topics are: /dem/bodies, \
         /dem/contacts, /dem/particles, /dem/stats, /dem/walls, /door/command, /door/event, /door/rate, \
         /door/reply, /door/telemetry, /log, /press/command, /press/event, /press/rate, \
         /press/reply, /press/telemetry, /procedure/mark"
    );
    assert_eq!(
        message(topics("/log")),
        "topic /log is not replayed: only instrument telemetry and reply topics are \
         (/door/reply, /door/telemetry, /press/reply, /press/telemetry)"
    );
    // Starting before the first message is fine: the replay waits for it.
    let replay = Replay::open(
        &path,
        &ReplayOptions {
            start: Some(0.0),
            ..ReplayOptions::default()
        },
    )
    .unwrap();
    assert_eq!(replay.first(), 0.0);
}
