//! `granlab validate` against recordings whose timing is known exactly. Each recording is
//! written with the [`Recorder`] the way the bench writes one: samples due on the grid
//! `k / rate` and stamped within half a DEM step of it, commands answered at their tick
//! (lines with `*OPC?` held until the operation ends), the instruments' own events, and the
//! procedure's marks. A correct Instron compression session (pre-strain to 3 %, un-mould,
//! compression to 10 % strain) and a correct shaker session (20 Hz, 0.1 g + k 0.1 g from
//! `t0 + k 10 s`, ended by loss of contact) pass every check; each altered copy fails
//! exactly the check that covers the alteration, for the reason it names: a dropped sample,
//! a level step 0.3 s late, a demand at 21 Hz for `SOUR:FREQ 20`, a pre-strain stopped short,
//! a reply answered late. A time-compressed run passes and says so. Last, a real bench (the
//! small rig, no particles) runs a short shaker schedule into a recording that passes.

use std::f64::consts::PI;
use std::path::Path;

use granlab::lab::setup::{standard_bench, InstrumentFiles};
use granlab::lab::{recording, BenchParams, RigParams};
use granlab::record::{Attachment, InstrumentInfo, RecordOptions, Recorder, RunInfo};
use granlab::twin::{Instron, Shaker};
use granlab::validate::{validate_recording, Report, Status};
use serde_json::{json, Map, Value};

use super::{check_whole, TempDir};

/// DEM step [s] of the synthetic sessions.
const DT: f64 = 2e-5;
/// Control tick [s].
const TICK: f64 = 1e-3;
/// Standard gravity [m/s^2].
const G: f64 = 9.80665;

fn channels(list: &[(&str, &str)]) -> Vec<(String, String)> {
    list.iter()
        .map(|(n, u)| (n.to_string(), u.to_string()))
        .collect()
}

fn values(v: Value) -> Map<String, Value> {
    v.as_object().cloned().unwrap_or_default()
}

/// A sample's offset from its grid point: deterministic, within +-0.45 dt.
fn jitter(k: u64) -> f64 {
    let x = ((k as f64 * 12.9898).sin() * 43758.5453).fract();
    0.45 * DT * x
}

/// Sample times `k / rate + jitter`, k = 1, 2, ... up to `end` [s].
fn grid(rate: f64, end: f64) -> impl Iterator<Item = (u64, f64)> {
    (1u64..)
        .map(move |k| (k, k as f64 / rate + jitter(k)))
        .take_while(move |(_, t)| *t <= end)
}

/// The `run` and `procedure` metadata, and instrument definitions as attachments.
fn run_info(procedure: &str, time_scale: f64, attachments: Vec<Attachment>) -> RunInfo {
    let map = |pairs: &[(&str, String)]| {
        pairs
            .iter()
            .map(|(k, v)| (k.to_string(), v.clone()))
            .collect()
    };
    RunInfo {
        metadata: vec![
            (
                "run".into(),
                map(&[
                    ("granlab", "0.1.0".into()),
                    ("dt", format!("{DT}")),
                    ("control_dt", format!("{TICK}")),
                ]),
            ),
            (
                "procedure".into(),
                map(&[
                    ("name", procedure.into()),
                    ("time_scale", format!("{time_scale}")),
                ]),
            ),
        ],
        attachments,
    }
}

fn attachment(name: &str, text: String) -> Attachment {
    Attachment {
        name: format!("instruments/{name}.toml"),
        media_type: "application/toml".into(),
        data: text.into_bytes(),
    }
}

/// Records lines with their answers, request numbers counted up.
struct Lines {
    next: u64,
}

impl Lines {
    /// A line taken up at `at` and answered at `answered`.
    fn send(&mut self, rec: &Recorder, at: f64, answered: f64, line: &str, reply: Option<&str>) {
        self.next += 1;
        rec.command(0, self.next, 1, at, line);
        rec.reply(0, self.next, at, answered, reply);
    }
}

/// What to get wrong in the Instron session.
#[derive(Clone, Copy, Default)]
struct InstronFaults {
    /// Stop the pre-strain at this extension [mm] instead of 3 mm.
    prestrain_mm: Option<f64>,
    /// Drop the sample with this seq.
    drop_seq: Option<u64>,
    /// Answer `CROS:SPE 60` this much later [s].
    late_reply: Option<f64>,
    /// Stop recording samples this long after the compression's end [s] (negative:
    /// before it), as a run whose script ends right after the test does.
    samples_until: Option<f64>,
}

/// A compression session: pre-strain a 100 mm column to eps0 = 3 % at 1 mm/s (extension
/// end criterion), un-mould, reset strain, compress on to 10 % (strain end criterion).
fn write_compression(path: &Path, faults: InstronFaults) {
    let rate = 100.0;
    let instron = InstrumentInfo {
        name: "instron".into(),
        channels: channels(&[
            ("time", "s"),
            ("extension", "mm"),
            ("load", "N"),
            ("strain", "%"),
            ("stress", "kPa"),
            ("contact", "1"),
        ]),
        rate,
    };
    let def = Instron::builtin_definition().unwrap();
    let info = run_info(
        "compression",
        1.0,
        vec![attachment("instron-5800", def.text.clone())],
    );
    let mut options = RecordOptions::new(path);
    options.flush_every = std::time::Duration::ZERO;
    let rec = Recorder::create(options, info, &[instron]).unwrap();
    let mut lines = Lines { next: 0 };
    let height = 100.0;
    let pre = faults.prestrain_mm.unwrap_or(3.0);
    let v = 1.0; // mm/s
    let start1 = 0.003;
    let stop1 = start1 + pre / v;
    let gauge = height - pre;
    let start2 = 4.501;
    let end_ext = pre + 0.1 * gauge;
    let stop2 = start2 + (end_ext - pre) / v;
    let extension = |t: f64| {
        if t <= start1 {
            0.0
        } else if t <= start2 {
            (v * (t - start1)).min(pre)
        } else {
            (pre + v * (t - start2)).min(end_ext)
        }
    };

    lines.send(&rec, 0.001, 0.001, "*IDN?", Some("granlab,5800"));
    let late = faults.late_reply.unwrap_or(0.0);
    lines.send(&rec, 0.002, 0.002 + late, "CROS:SPE 60", None);
    lines.send(&rec, 0.002, 0.002, "TEST:END:EXT 3", None);
    lines.send(&rec, 0.002, 0.002, "FRAM:UNL", None);
    lines.send(
        &rec,
        start1,
        stop1.ceil_tick(),
        "TEST:STAR;*OPC?",
        Some("1"),
    );
    rec.event(
        0,
        stop1,
        &format!(
            "END:EXTENSION: extension {pre} mm reached {pre} mm; crosshead at {} mm; STOPPED",
            90.0 - pre
        ),
    );
    rec.mark(
        stop1.ceil_tick(),
        "prestrain",
        &values(json!({"target": 0.03, "height_mm": height, "extension_mm": pre})),
    );
    rec.mark(4.0, "unmould", &values(json!({"lost": 2})));
    lines.send(
        &rec,
        4.5,
        4.5,
        "STR:RES;:GAUG:LENG 97;:TEST:END:STR 10",
        None,
    );
    lines.send(&rec, 4.5, 4.5, "FRAM:UNL", None);
    rec.mark(4.5, "test_start", &values(json!({"test": "compression"})));
    lines.send(
        &rec,
        start2,
        stop2.ceil_tick(),
        "TEST:STAR;*OPC?",
        Some("1"),
    );
    rec.event(
        0,
        stop2,
        &format!(
            "END:STRAIN: strain 10 % reached 10 %; crosshead at {} mm; STOPPED",
            90.0 - end_ext
        ),
    );
    rec.mark(
        stop2.ceil_tick(),
        "test_end",
        &values(
            json!({"test": "compression", "instrument": "instron", "criterion": "strain",
                       "target": 0.1, "reason": "END:STRAIN"}),
        ),
    );
    for (k, t) in grid(rate, stop2 + 1.0) {
        let seq = k - 1;
        let x = extension(t);
        let strain = if t < 4.5 {
            x / 100.0
        } else {
            (x - pre) / gauge
        };
        let load = 40.0 * (x - 0.5).max(0.0);
        let stress = load / (PI * 0.05f64.powi(2) / 4.0) / 1e3;
        let contact = if x > 0.5 { 1.0 } else { 0.0 };
        let cut = faults.samples_until.is_some_and(|d| t > stop2 + d);
        if faults.drop_seq != Some(seq) && !cut {
            rec.sample(0, seq, t, &[t, x, load, strain * 100.0, stress, contact]);
        }
    }
    rec.finish().unwrap();
}

/// Rounds a time up to the next control tick.
trait CeilTick {
    fn ceil_tick(self) -> f64;
}

impl CeilTick for f64 {
    fn ceil_tick(self) -> f64 {
        // Less a hair, so that a time on a tick stays there despite rounding.
        (self / TICK - 1e-6).ceil() * TICK
    }
}

/// What to get wrong in the shaker session.
#[derive(Clone, Copy)]
struct ShakerSession {
    /// `SCHEDule:INTerval` [s] (10: the lab's).
    interval: f64,
    /// The `procedure.time_scale` metadata.
    time_scale: f64,
    /// The frequency the demand really has [Hz] (`SOUR:FREQ` is 20).
    demand_hz: f64,
    /// Drop the sample with this seq.
    drop_seq: Option<u64>,
    /// Level k starts this much late [s] (in the `level` channel and its event).
    late_level: Option<(usize, f64)>,
}

impl Default for ShakerSession {
    fn default() -> Self {
        ShakerSession {
            interval: 10.0,
            time_scale: 1.0,
            demand_hz: 20.0,
            drop_seq: None,
            late_level: None,
        }
    }
}

/// A vibration session: 20 Hz, 0.1 g + k 0.1 g from `t0 + k T` (`T` the interval), the
/// column losing contact 40 % into level 2 and the test ending by contact after the debounce
/// (0.5 s scaled like the interval).
fn write_vibration(path: &Path, s: ShakerSession) {
    let rate = 2000.0;
    let shaker = InstrumentInfo {
        name: "shaker".into(),
        channels: channels(&[
            ("time", "s"),
            ("demand", "g"),
            ("acceleration", "g"),
            ("displacement", "mm"),
            ("drive", "1"),
            ("level", "g"),
            ("contact", "1"),
        ]),
        rate,
    };
    let def = Shaker::builtin_definition().unwrap();
    let info = run_info(
        "vibration",
        s.time_scale,
        vec![attachment("vg-100", def.text.clone())],
    );
    let mut options = RecordOptions::new(path);
    options.flush_every = std::time::Duration::ZERO;
    let rec = Recorder::create(options, info, &[shaker]).unwrap();
    let mut lines = Lines { next: 0 };
    let t_interval = s.interval;
    let debounce = 0.5 * t_interval / 10.0;
    let t0 = 0.002;
    for line in [
        "*IDN?",
        "SOUR:FREQ 20",
        "SOURce:LEVel 0.1",
        "SCHED:STEP 0.1",
        &format!("SCHED:INT {t_interval}"),
        "SCHED:STAT ON",
        &format!(":SCHEDule:END:CONTact ON;DEB {debounce}"),
    ] {
        let reply = line
            .ends_with('?')
            .then_some("granlab,VG-100-TWIN,VG100-0001,0.1.0");
        lines.send(&rec, 0.001, 0.001, line, reply);
    }
    let start = |k: usize| {
        let late = match s.late_level {
            Some((j, d)) if j == k => d,
            _ => 0.0,
        };
        t0 + k as f64 * t_interval + late
    };
    let lost = start(2) + 0.4 * t_interval;
    let ended = lost + debounce + DT;
    let at_rest = ended + 3.0 / 20.0;
    rec.event(
        0,
        t0,
        &format!("INITiate: 0.1 g at 20 Hz, schedule +0.1 g every {t_interval} s up to 10 g"),
    );
    rec.mark(t0, "test_start", &values(json!({"test": "vibration"})));
    rec.mark(
        t0,
        "schedule",
        &values(json!({"frequency_hz": 20.0, "start_g": 0.1, "step_g": 0.1,
                       "interval_s": t_interval, "nominal_interval_s": 10.0})),
    );
    for k in 1..=2 {
        let level = 0.1 + 0.1 * k as f64;
        rec.event(0, start(k), &format!("level {k}: {level} g"));
    }
    rec.event(
        0,
        ended,
        &format!(
            "ENDED CONTACT: the top cap lost contact at {lost} s at 0.3 g and had none for \
             {debounce} s"
        ),
    );
    rec.event(0, at_rest, "table at rest (ENDED)");
    lines.send(&rec, t0, at_rest.ceil_tick(), "INIT;*OPC?", Some("1"));
    rec.mark(
        at_rest.ceil_tick(),
        "test_end",
        &values(
            json!({"test": "vibration", "instrument": "shaker", "criterion": "contact",
                       "target": 0, "reason": "CONTACT"}),
        ),
    );
    let w = 2.0 * PI * s.demand_hz;
    for (k, t) in grid(rate, at_rest + 0.2) {
        let seq = k - 1;
        let level = if t <= t0 || t >= ended {
            0.0
        } else if t >= start(2) {
            0.1 + 0.1 * 2.0
        } else if t >= start(1) {
            0.1 + 0.1
        } else {
            0.1
        };
        // After the end the table keeps shaking at the last level until it is at rest.
        let amplitude = if t <= t0 || t >= at_rest {
            0.0
        } else if t >= ended {
            0.3
        } else {
            level
        };
        let demand = amplitude * (w * (t - t0)).sin();
        let displacement = -demand * G / (w * w) * 1e3;
        let contact = if t < lost { 1.0 } else { 0.0 };
        if s.drop_seq != Some(seq) {
            let v = [
                t,
                demand,
                demand,
                displacement,
                0.1 * demand,
                level,
                contact,
            ];
            rec.sample(0, seq, t, &v);
        }
    }
    rec.finish().unwrap();
}

/// The report of `path`, printed (the test output shows it on failure).
fn report(path: &Path) -> Report {
    let r = validate_recording(path).unwrap();
    println!("{r}");
    r
}

/// Asserts that exactly the rows `(name, subject)` failed, each with a reason containing
/// every `|`-separated part of the given text (sample times carry their jitter in the
/// microseconds).
fn assert_fails(r: &Report, expected: &[(&str, &str, &str)]) {
    let failed: Vec<(&str, &str)> = r
        .failures()
        .map(|c| (c.name.as_str(), c.subject.as_str()))
        .collect();
    let wanted: Vec<(&str, &str)> = expected.iter().map(|(n, s, _)| (*n, *s)).collect();
    assert_eq!(failed, wanted, "\n{r}");
    for ((_, _, text), c) in expected.iter().zip(r.failures()) {
        for part in text.split('|') {
            assert!(
                c.reason.contains(part),
                "{} on {}: {:?} lacks {part:?}",
                c.name,
                c.subject,
                c.reason
            );
        }
    }
}

fn status(r: &Report, name: &str) -> Status {
    let rows: Vec<_> = r.named(name).collect();
    assert_eq!(rows.len(), 1, "{name}\n{r}");
    rows[0].status
}

#[test]
fn a_correct_compression_session_passes_and_an_altered_one_fails_for_its_reason() {
    let dir = TempDir::new("validate-instron");
    let good = dir.file("good.mcap");
    write_compression(&good, InstronFaults::default());
    check_whole(&good);
    let r = report(&good);
    assert!(r.passed(), "{r}");
    for name in [
        "seq",
        "missed samples",
        "rate",
        "jitter",
        "reply latency",
        "pre-strain",
        "end of test",
        "time scale",
    ] {
        assert_eq!(status(&r, name), Status::Pass, "{name}\n{r}");
    }
    // No shaker in this recording: its rows are skipped, not failed.
    for name in ["schedule levels", "schedule timing", "frequency"] {
        assert_eq!(status(&r, name), Status::Skip, "{name}\n{r}");
    }
    let latency = r.named("reply latency").next().unwrap();
    assert!(latency.measured.contains("2 held by *OPC?/*WAI"), "{r}");

    let short = dir.file("short.mcap");
    write_compression(
        &short,
        InstronFaults {
            prestrain_mm: Some(2.5),
            ..InstronFaults::default()
        },
    );
    assert_fails(
        &report(&short),
        &[(
            "pre-strain",
            "/instron/telemetry",
            "pre-strain not reached: the Instron extension at the mark (t = 2.503 s) is 2.5 mm, \
             2.5 % of the 100 mm column; eps0 is 3 %",
        )],
    );

    let missed = dir.file("missed.mcap");
    write_compression(
        &missed,
        InstronFaults {
            drop_seq: Some(700),
            ..InstronFaults::default()
        },
    );
    assert_fails(
        &report(&missed),
        &[(
            "missed samples",
            "/instron/telemetry",
            "1 sample missing between t = |(seq 699 -> 701)",
        )],
    );

    let late = dir.file("late-reply.mcap");
    write_compression(
        &late,
        InstronFaults {
            late_reply: Some(0.005),
            ..InstronFaults::default()
        },
    );
    assert_fails(
        &report(&late),
        &[(
            "reply latency",
            "/instron/reply",
            "request 2 `CROS:SPE 60` taken up at t = 0.002 s was answered 5 ms later",
        )],
    );

    // A recording that stops just after the test ended (the script was done) has no
    // sample after the end: the last two, extended at their rate, show the strain reached.
    let stops = dir.file("stops-at-end.mcap");
    write_compression(
        &stops,
        InstronFaults {
            samples_until: Some(0.004),
            ..InstronFaults::default()
        },
    );
    let r = report(&stops);
    assert!(r.passed(), "{r}");
    let end = r.named("end of test").next().unwrap();
    assert!(
        end.measured.contains("extended from the last two samples"),
        "{r}"
    );
    // Samples that stop 50 ms before the end are not extended over that gap.
    let early = dir.file("stops-early.mcap");
    write_compression(
        &early,
        InstronFaults {
            samples_until: Some(-0.05),
            ..InstronFaults::default()
        },
    );
    assert_fails(
        &report(&early),
        &[(
            "end of test",
            "/instron/telemetry",
            "the strain never reached 10 %",
        )],
    );
}

#[test]
fn a_correct_shaker_session_passes_and_altered_timing_fails_for_its_reason() {
    let dir = TempDir::new("validate-shaker");
    let good = dir.file("good.mcap");
    write_vibration(&good, ShakerSession::default());
    check_whole(&good);
    let r = report(&good);
    assert!(r.passed(), "{r}");
    for name in [
        "seq",
        "missed samples",
        "rate",
        "jitter",
        "reply latency",
        "schedule levels",
        "schedule timing",
        "frequency",
        "end of test",
        "time scale",
    ] {
        assert_eq!(status(&r, name), Status::Pass, "{name}\n{r}");
    }
    assert_eq!(status(&r, "pre-strain"), Status::Skip, "{r}");
    let levels = r.named("schedule levels").next().unwrap();
    assert_eq!(levels.measured, "3 levels, 0.1 g to 0.3 g");

    let missed = dir.file("missed.mcap");
    write_vibration(
        &missed,
        ShakerSession {
            drop_seq: Some(30_000),
            ..ShakerSession::default()
        },
    );
    assert_fails(
        &report(&missed),
        &[(
            "missed samples",
            "/shaker/telemetry",
            "1 sample missing between t = |(seq 29999 -> 30001)",
        )],
    );

    let late = dir.file("late.mcap");
    write_vibration(
        &late,
        ShakerSession {
            late_level: Some((2, 0.3)),
            ..ShakerSession::default()
        },
    );
    assert_fails(
        &report(&late),
        &[(
            "schedule timing",
            "/shaker/telemetry",
            "level 2 (0.3 g) starts at t = 20.302| ms after t0 + 2 T = 20.002 s",
        )],
    );

    let wrong = dir.file("21hz.mcap");
    write_vibration(
        &wrong,
        ShakerSession {
            demand_hz: 21.0,
            ..ShakerSession::default()
        },
    );
    assert_fails(
        &report(&wrong),
        &[(
            "frequency",
            "/shaker/telemetry",
            "the demand crosses zero at 21 Hz",
        )],
    );
    let row = report(&wrong).failures().next().unwrap().clone();
    assert!(
        row.reason.contains("not at SOURce:FREQuency 20 Hz"),
        "{row:?}"
    );
}

#[test]
fn a_time_compressed_run_passes_and_is_reported_as_such() {
    let dir = TempDir::new("validate-compressed");
    let path = dir.file("x20.mcap");
    write_vibration(
        &path,
        ShakerSession {
            interval: 0.5,
            time_scale: 20.0,
            ..ShakerSession::default()
        },
    );
    let r = report(&path);
    assert!(r.passed(), "{r}");
    let row = r.named("time scale").next().unwrap();
    assert_eq!(row.status, Status::Info);
    assert_eq!(
        row.reason,
        "protocol time-compressed x20: schedule interval 0.5 s against the lab's 10 s"
    );
    assert_eq!(status(&r, "schedule timing"), Status::Pass);
    assert_eq!(status(&r, "end of test"), Status::Pass);
}

#[test]
fn the_command_exits_by_the_verdict_and_names_the_failed_checks() {
    use granlab::cli::validate::{run, ValidateArgs};
    use granlab::cli::Failure;
    let dir = TempDir::new("validate-cli");
    let good = dir.file("good.mcap");
    write_compression(&good, InstronFaults::default());
    for json in [false, true] {
        let args = ValidateArgs {
            file: good.clone(),
            json,
        };
        assert!(run(&args).is_ok());
    }
    let bad = dir.file("bad.mcap");
    write_compression(
        &bad,
        InstronFaults {
            prestrain_mm: Some(2.0),
            ..InstronFaults::default()
        },
    );
    let args = |file: &Path| ValidateArgs {
        file: file.to_path_buf(),
        json: false,
    };
    match run(&args(&bad)) {
        Err(Failure::Run(m)) => {
            assert!(
                m.ends_with("1 check failed: pre-strain on /instron/telemetry"),
                "{m}"
            )
        }
        other => panic!("{other:?}"),
    }
    let missing = dir.file("missing.mcap");
    match run(&args(&missing)) {
        Err(Failure::Io(m)) => assert!(m.contains("missing.mcap"), "{m}"),
        other => panic!("{other:?}"),
    }
    let cut = dir.file("cut.mcap");
    let bytes = std::fs::read(&good).unwrap();
    std::fs::write(&cut, &bytes[..bytes.len() - 100]).unwrap();
    match run(&args(&cut)) {
        Err(Failure::Input(m)) => {
            assert!(
                m.contains("cut.mcap") && m.contains("granlab recover"),
                "{m}"
            )
        }
        other => panic!("{other:?}"),
    }
}

/// The Instron at 100 Hz, set to 200 Hz at t = 0.5 s: the new grid is anchored there, its
/// first sample due at 0.505 s; `late` [s] shifts the new grid.
fn write_rate_change(path: &Path, late: f64) {
    let instron = InstrumentInfo {
        name: "instron".into(),
        channels: channels(&[("time", "s"), ("load", "N")]),
        rate: 100.0,
    };
    let rec = Recorder::create(
        RecordOptions::new(path),
        run_info("compression", 1.0, vec![]),
        &[instron],
    )
    .unwrap();
    let mut lines = Lines { next: 0 };
    lines.send(&rec, 0.5, 0.5, "DATA:RATE 200", None);
    rec.rate_changed(0, 0.5, 200.0);
    let mut seq = 0u64;
    for (k, t) in grid(100.0, 0.5) {
        rec.sample(0, seq, t, &[t, k as f64]);
        seq += 1;
    }
    for (k, t) in grid(200.0, 0.5) {
        let t = 0.5 + late + t;
        rec.sample(0, seq, t, &[t, k as f64]);
        seq += 1;
    }
    rec.finish().unwrap();
}

#[test]
fn a_rate_change_re_anchors_the_sample_grid() {
    let dir = TempDir::new("validate-rate");
    let good = dir.file("good.mcap");
    write_rate_change(&good, 0.0);
    let r = report(&good);
    assert!(r.passed(), "{r}");
    let rate = r.named("rate").next().unwrap();
    assert!(
        rate.measured.starts_with("at the start: 100 Hz")
            && rate.measured.contains("from 0.5 s: 200 Hz"),
        "{rate:?}"
    );
    let late = dir.file("late.mcap");
    write_rate_change(&late, 0.002);
    assert_fails(
        &report(&late),
        &[(
            "jitter",
            "/instron/telemetry",
            "the interval ending at t = 0.507| is 2| ms off 1/rate = 5 ms, more than a DEM step",
        )],
    );
}

#[test]
fn a_recording_without_instruments_or_marks_skips_what_it_lacks() {
    let dir = TempDir::new("validate-empty");
    let path = dir.file("empty.mcap");
    Recorder::create(RecordOptions::new(&path), RunInfo::default(), &[])
        .unwrap()
        .finish()
        .unwrap();
    let r = report(&path);
    assert!(r.passed(), "{r}");
    assert!(!r.checks.is_empty());
    assert!(r.checks.iter().all(|c| c.status == Status::Skip), "{r}");
    let cut = dir.file("cut.mcap");
    let bytes = std::fs::read(&path).unwrap();
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let e = validate_recording(&cut).unwrap_err().to_string();
    assert!(e.contains("granlab recover"), "{e}");
}

#[test]
fn a_real_shaker_schedule_on_the_bench_passes() {
    let dir = TempDir::new("validate-bench");
    let path = dir.file("bench.mcap");
    let mut bench = standard_bench(
        &RigParams::small(),
        BenchParams::default(),
        &InstrumentFiles::default(),
    )
    .unwrap();
    let shaker = bench.find("shaker").unwrap();
    let instron = bench.find("instron").unwrap();
    let mut rec = recording::create(&bench, RecordOptions::new(&path), &[]).unwrap();
    for line in [
        "SOUR:FREQ 20",
        "SOUR:LEV 0.1",
        "CONT:RAMP 1",
        "SCHED:STEP 0.1;INT 0.25;MAX 0.4",
        "SCHED:STAT ON",
    ] {
        bench.query(shaker, line, 1.0, &mut rec).unwrap().unwrap();
    }
    // A rate change on the way: the Instron's grid is re-anchored where it was set.
    bench
        .query(instron, "DATA:RATE 250", 1.0, &mut rec)
        .unwrap();
    // Levels 0.1 .. 0.4 g, 0.25 s each, then the end (MAXIMUM) and one cycle down.
    let reply = bench.query(shaker, "INIT;*OPC?", 5.0, &mut rec).unwrap();
    assert_eq!(reply, Some(Some("1".into())));
    bench.query(shaker, "ABOR:REAS?", 1.0, &mut rec).unwrap();
    rec.finish().unwrap();
    let r = report(&path);
    assert!(r.passed(), "{r}");
    for name in ["schedule levels", "schedule timing", "frequency"] {
        assert_eq!(status(&r, name), Status::Pass, "{name}\n{r}");
    }
    let levels = r.named("schedule levels").next().unwrap();
    assert_eq!(levels.measured, "4 levels, 0.1 g to 0.4 g");
    let row = r.named("time scale").next().unwrap();
    assert_eq!(row.status, Status::Info);
    assert!(
        row.reason
            .starts_with("protocol time-compressed x40: schedule interval 0.25 s"),
        "{row:?}"
    );
    let rate = r
        .named("rate")
        .find(|c| c.subject == "/instron/telemetry")
        .unwrap();
    assert!(rate.measured.contains(": 250 Hz"), "{rate:?}");
}
