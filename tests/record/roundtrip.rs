//! A run's worth of recording read back exactly: three instruments (telemetry at 1 kHz,
//! 1 kHz and 100 Hz for 2 s of simulated time, one rate change), commands with and without
//! replies, events, procedure log lines at every level, procedure marks, engine statistics,
//! particle snapshots; run metadata and attachments. Our reader must give back every count, log
//! time and value bit for bit; every message must fit its channel's JSON schema; and both
//! independent readers must accept the file.

use std::collections::BTreeMap;

use granlab::record::{
    self, seconds_to_ns, Attachment, ContactSnapshot, InstrumentInfo, LogLevel, ParticleSnapshot,
    RecordOptions, Recorder, RunInfo, StatsRecord, TemplateSnapshot, WallSnapshot,
};
use serde_json::{json, Value};

use super::{check_whole, count, jsonschema, TempDir};

fn ch(list: &[(&str, &str)]) -> Vec<(String, String)> {
    list.iter()
        .map(|(n, u)| (n.to_string(), u.to_string()))
        .collect()
}

fn instruments() -> Vec<InstrumentInfo> {
    vec![
        InstrumentInfo {
            name: "instron".into(),
            channels: ch(&[
                ("time", "s"),
                ("extension", "mm"),
                ("load", "N"),
                ("strain", "%"),
                ("stress", "kPa"),
            ]),
            rate: 1000.0,
        },
        InstrumentInfo {
            name: "shaker".into(),
            channels: ch(&[("time", "s"), ("demand", "g"), ("acceleration", "g")]),
            rate: 1000.0,
        },
        InstrumentInfo {
            name: "clamshell".into(),
            channels: ch(&[("time", "s"), ("state", "1"), ("force", "N")]),
            rate: 100.0,
        },
    ]
}

/// The values of sample `k` of instrument `i` at time `t`.
fn values(i: usize, k: u64, t: f64) -> Vec<f64> {
    let x = k as f64;
    match i {
        0 => vec![t, 0.005 * x, 12.5 * (x * 0.01).sin(), x / 3.0, 1e-7 * x * x],
        1 => vec![t, (x * 0.1).sin(), (x * 0.1).sin() * 0.97 + 1e-3],
        _ => vec![t, if t < 1.0 { 0.0 } else { 1.0 }, 0.25 * x],
    }
}

/// Sample times of instrument `i`: 1 kHz for the first two, 100 Hz then 50 Hz from 1 s.
fn sample_times(i: usize) -> Vec<f64> {
    match i {
        0 | 1 => (0..2000).map(|k| k as f64 / 1000.0).collect(),
        _ => (0..100)
            .map(|k| k as f64 / 100.0)
            .chain((0..50).map(|k| 1.0 + k as f64 / 50.0))
            .collect(),
    }
}

fn snapshot(t: f64) -> ParticleSnapshot {
    ParticleSnapshot {
        positions: (0..5)
            .map(|s| [0.001 * s as f64, t * 0.01, 0.002])
            .collect(),
        radii: vec![0.0005, 0.0005, 0.0007, 0.0007, 0.0007],
        body: vec![0, 0, 1, 1, 1],
        body_positions: vec![[0.0005, t * 0.01, 0.002], [0.003, t * 0.01, 0.002]],
        body_orientations: vec![
            [0.0, 0.0, 0.0, 1.0],
            [0.0, 0.0, (t * 0.3).sin(), (t * 0.3).cos()],
        ],
        walls: vec![
            WallSnapshot {
                name: "floor".into(),
                kind: "plane".into(),
                origin: [0.0; 3],
                active: true,
                force: [0.0, 0.0, 0.12 + t],
            },
            WallSnapshot {
                name: "mould".into(),
                kind: "cylinder".into(),
                origin: [0.0, 0.0, 0.0],
                active: t < 1.0,
                force: [0.0; 3],
            },
        ],
        body_template: vec![0, 0],
        templates: vec![TemplateSnapshot {
            name: "pair".into(),
            spheres: vec![[-0.0005, 0.0, 0.0, 0.0005], [0.0005, 0.0, 0.0, 0.0005]],
            volume: 5.2e-10,
            mass: 6.1e-7,
        }],
        contacts: vec![ContactSnapshot {
            body: 0,
            sphere: 1,
            other: 0,
            other_sphere: None,
            point: [0.001, t * 0.01, 0.0015],
            normal: [0.0, 0.0, -1.0],
            overlap: 1e-6,
            normal_force: 0.12 + t,
            tangential_force: [0.0; 3],
        }],
    }
}

fn stats(k: u64) -> StatsRecord {
    StatsRecord {
        step: k * 100,
        dt: 1e-4,
        kinetic_energy: 1e-6 / (1.0 + k as f64),
        contacts: 4 + k % 3,
        wall_contacts: 2,
        max_overlap: 1e-6 * k as f64,
        max_overlap_fraction: 2e-3 * k as f64,
        bodies: 2,
        spheres: 5,
    }
}

fn run_info() -> RunInfo {
    let map = |pairs: &[(&str, &str)]| -> BTreeMap<String, String> {
        pairs
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect()
    };
    RunInfo {
        metadata: vec![
            (
                "run".into(),
                map(&[
                    ("procedure", "compression"),
                    ("seed", "42"),
                    ("version", "0.1.0"),
                ]),
            ),
            ("params".into(), map(&[("eps0", "0.2"), ("trials", "3")])),
        ],
        attachments: vec![
            Attachment {
                name: "procedures/compression.rhai".into(),
                media_type: "text/plain".into(),
                data: b"move(5.0);\nwait_until_failure();\n".to_vec(),
            },
            Attachment {
                name: "instruments/instron-5800.toml".into(),
                media_type: "application/toml".into(),
                data: (0..=255u8).collect(),
            },
        ],
    }
}

const LEVELS: [LogLevel; 5] = [
    LogLevel::Debug,
    LogLevel::Info,
    LogLevel::Warning,
    LogLevel::Error,
    LogLevel::Fatal,
];

/// The procedure marks: (time, name, values).
fn marks() -> Vec<(f64, &'static str, Value)> {
    vec![
        (
            0.4,
            "prestrain",
            json!({"target": 0.03, "height_mm": 100.0, "extension_mm": 3.0000000000000004}),
        ),
        (0.6, "test_start", json!({"test": "compression"})),
        (1.9, "test_end", json!({"test": "compression", "ok": true})),
    ]
}

/// Writes the run; returns its summary.
fn write(path: &std::path::Path, compression: bool) -> record::RecordSummary {
    let mut options = RecordOptions::new(path);
    options.compression = compression;
    let rec = Recorder::create(options, run_info(), &instruments()).unwrap();
    // Commands go first in time order within each instrument; the bench interleaves them
    // with samples, the recorder does not care.
    for i in 0..3 {
        for r in 1..=10u64 {
            let t = r as f64 * 0.15;
            let line = format!("CMD{r}{}", if r % 2 == 1 { "?" } else { "" });
            rec.command(i, r, 100 + i as u64, t, &line);
            let reply = (r % 2 == 1).then(|| format!("reply {r}"));
            rec.reply(i, r, t, t + 0.002, reply.as_deref());
        }
    }
    for i in 0..3 {
        for (k, t) in sample_times(i).into_iter().enumerate() {
            rec.sample(i, k as u64, t, &values(i, k as u64, t));
        }
    }
    rec.rate_changed(2, 1.0, 50.0);
    rec.event(2, 1.0, "OPENING");
    rec.event(2, 1.5, "OPEN");
    for (n, level) in LEVELS.into_iter().enumerate() {
        rec.log(
            0.1 * n as f64,
            level,
            "compression",
            &format!("line {n}"),
            "compression.rhai",
            n as u32 + 1,
        );
    }
    for (t, name, values) in marks() {
        rec.mark(t, name, values.as_object().unwrap());
    }
    for k in 0..200u64 {
        rec.stats(k as f64 / 100.0, &stats(k));
    }
    for t in [0.0, 1.0, 2.0] {
        rec.snapshot(t, &snapshot(t));
    }
    rec.finish().unwrap()
}

fn expected_counts() -> BTreeMap<String, u64> {
    let mut m = BTreeMap::new();
    for (name, samples) in [("instron", 2000), ("shaker", 2000), ("clamshell", 150)] {
        m.insert(format!("/{name}/command"), 10);
        m.insert(format!("/{name}/reply"), 10);
        m.insert(format!("/{name}/telemetry"), samples);
        m.insert(
            format!("/{name}/event"),
            if name == "clamshell" { 2 } else { 0 },
        );
        m.insert(
            format!("/{name}/rate"),
            if name == "clamshell" { 1 } else { 0 },
        );
    }
    m.insert("/log".into(), 5);
    m.insert("/procedure/mark".into(), 3);
    m.insert("/dem/stats".into(), 200);
    for t in [
        "/dem/particles",
        "/dem/bodies",
        "/dem/walls",
        "/dem/contacts",
    ] {
        m.insert(t.into(), 3);
    }
    m
}

/// Every message of one topic, in order.
fn on(all: &[record::RecordedMessage], topic: &str) -> Vec<(u64, Value)> {
    all.iter()
        .filter(|m| m.topic == topic)
        .map(|m| (m.log_time_ns, m.data.clone()))
        .collect()
}

fn check_contents(path: &std::path::Path) {
    let all: Vec<_> = record::messages(path, None)
        .unwrap()
        .collect::<Result<_, _>>()
        .unwrap();
    let infos = instruments();
    for (i, info) in infos.iter().enumerate() {
        let samples = on(&all, &format!("/{}/telemetry", info.name));
        let times = sample_times(i);
        assert_eq!(samples.len(), times.len());
        for (k, ((log_time, v), t)) in samples.iter().zip(times).enumerate() {
            assert_eq!(*log_time, seconds_to_ns(t), "{} sample {k}", info.name);
            assert_eq!(v["seq"], k as u64);
            assert_eq!(v["time"].as_f64(), Some(t));
            let expected = values(i, k as u64, t);
            for (c, (name, _)) in info.channels.iter().enumerate().skip(1) {
                assert_eq!(
                    v[name].as_f64(),
                    Some(expected[c]),
                    "{} {name} {k}",
                    info.name
                );
            }
            assert_eq!(v.as_object().unwrap().len(), info.channels.len() + 1);
        }
        let commands = on(&all, &format!("/{}/command", info.name));
        let replies = on(&all, &format!("/{}/reply", info.name));
        for (r, ((ct, c), (rt, reply))) in (1u64..).zip(commands.iter().zip(&replies)) {
            let t = r as f64 * 0.15;
            assert_eq!(*ct, seconds_to_ns(t));
            assert_eq!(*rt, seconds_to_ns(t + 0.002));
            assert_eq!(c["request"], r);
            assert_eq!(c["client"], 100 + i as u64);
            assert_eq!(c["time"].as_f64(), Some(t));
            assert_eq!(reply["request"], r);
            assert_eq!(reply["latency"].as_f64(), Some((t + 0.002) - t));
            if r % 2 == 1 {
                assert_eq!(c["line"], format!("CMD{r}?"));
                assert_eq!(reply["reply"], format!("reply {r}"));
            } else {
                assert_eq!(reply["reply"], Value::Null);
            }
        }
    }
    assert_eq!(
        on(&all, "/clamshell/rate"),
        [(1_000_000_000, json!({"time": 1.0, "rate": 50.0}))]
    );
    assert_eq!(
        on(&all, "/clamshell/event")[1],
        (1_500_000_000, json!({"time": 1.5, "message": "OPEN"}))
    );
    for (n, (t, v)) in on(&all, "/log").into_iter().enumerate() {
        assert_eq!(t, seconds_to_ns(0.1 * n as f64));
        assert_eq!(v["level"], n as u64 + 1);
        assert_eq!(v["timestamp"]["sec"], 0);
        assert_eq!(v["timestamp"]["nsec"], seconds_to_ns(0.1 * n as f64));
        assert_eq!(v["line"], n as u64 + 1);
        assert_eq!(v["file"], "compression.rhai");
    }
    let got = on(&all, "/procedure/mark");
    assert_eq!(got.len(), 3);
    for ((t, v), (time, name, values)) in got.into_iter().zip(marks()) {
        assert_eq!(t, seconds_to_ns(time));
        assert_eq!(v, json!({"time": time, "name": name, "values": values}));
    }
    for (k, (_, v)) in on(&all, "/dem/stats").into_iter().enumerate() {
        let s = stats(k as u64);
        assert_eq!(v["step"], s.step);
        assert_eq!(v["kinetic_energy"].as_f64(), Some(s.kinetic_energy));
        assert_eq!(
            v["max_overlap_fraction"].as_f64(),
            Some(s.max_overlap_fraction)
        );
    }
    for (n, (_, v)) in on(&all, "/dem/bodies").into_iter().enumerate() {
        let s = snapshot(n as f64);
        let got: Vec<[f64; 4]> = serde_json::from_value(v["orientations"].clone()).unwrap();
        assert_eq!(got, s.body_orientations);
        let got: Vec<[f64; 3]> = serde_json::from_value(v["positions"].clone()).unwrap();
        assert_eq!(got, s.body_positions);
        assert_eq!(v["template"], json!([0, 0]));
        let got: Vec<[f64; 4]> =
            serde_json::from_value(v["templates"][0]["spheres"].clone()).unwrap();
        assert_eq!(got, s.templates[0].spheres);
    }
    for (n, (_, v)) in on(&all, "/dem/contacts").into_iter().enumerate() {
        let s = snapshot(n as f64);
        assert_eq!(v["count"], 1);
        assert_eq!(v["other_sphere"], json!([-1]));
        let got: Vec<[f64; 3]> = serde_json::from_value(v["point"].clone()).unwrap();
        assert_eq!(got[0], s.contacts[0].point);
        assert_eq!(
            v["normal_force"][0].as_f64(),
            Some(s.contacts[0].normal_force)
        );
    }
    let (t, scene) = on(&all, "/dem/particles").remove(2);
    assert_eq!(t, 2_000_000_000);
    let spheres = scene["entities"][0]["spheres"].as_array().unwrap();
    assert_eq!(spheres.len(), 5);
    assert_eq!(spheres[4]["size"]["x"].as_f64(), Some(0.0014));
    assert_eq!(
        spheres[4]["pose"]["orientation"]["z"].as_f64(),
        Some((0.6f64).sin())
    );
    let walls = &on(&all, "/dem/walls")[1].1["walls"];
    assert_eq!(walls[0]["force"][2].as_f64(), Some(0.12 + 1.0));
    assert_eq!(walls[1]["active"], false);

    // Every message fits its channel's schema.
    let bytes = std::fs::read(path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let schemas: BTreeMap<String, Value> = summary
        .channels
        .values()
        .map(|c| {
            let s = c.schema.as_ref().unwrap();
            assert_eq!(s.encoding, "jsonschema");
            assert_eq!(c.message_encoding, "json");
            (c.topic.clone(), serde_json::from_slice(&s.data).unwrap())
        })
        .collect();
    for m in &all {
        jsonschema::validate(&schemas[&m.topic], &m.data, &m.topic)
            .unwrap_or_else(|e| panic!("{e}"));
    }
}

fn check_info(path: &std::path::Path) {
    let info = record::info(path).unwrap();
    let counts: BTreeMap<String, u64> = info
        .channels
        .iter()
        .map(|c| (c.topic.clone(), c.messages))
        .collect();
    assert_eq!(counts, expected_counts());
    assert_eq!(info.messages, expected_counts().values().sum::<u64>());
    assert_eq!((info.start_ns, info.end_ns), (Some(0), Some(2_000_000_000)));
    assert_eq!(info.duration, 2.0);
    assert!(info.finished);
    let names: Vec<&str> = info.metadata.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(names, ["run", "params", "recording_end"]);
    assert_eq!(info.metadata[0].1["seed"], "42");
    let attachments: Vec<(&str, u64)> = info
        .attachments
        .iter()
        .map(|a| (a.name.as_str(), a.size))
        .collect();
    assert_eq!(
        attachments,
        [
            ("procedures/compression.rhai", 33),
            ("instruments/instron-5800.toml", 256)
        ]
    );
    let t = info.channel("/instron/telemetry").unwrap();
    assert_eq!(t.schema, "granlab.Telemetry.instron");
    assert_eq!(t.metadata["unit.load"], "N");
    assert_eq!(t.metadata["unit.stress"], "kPa");
    assert_eq!(t.metadata["rate"], "1000");
    assert_eq!(t.first_log_time_ns, Some(0));
    assert_eq!(t.last_log_time_ns, Some(1_999_000_000));
    let c = info.channel("/clamshell/telemetry").unwrap();
    assert_eq!(c.metadata["rate"], "100");
    assert_eq!(c.last_log_time_ns, Some(1_980_000_000));
    assert_eq!(
        info.channel("/instron/event").unwrap().first_log_time_ns,
        None
    );
    assert_eq!(info.channel("/log").unwrap().schema, "foxglove.Log");
    assert_eq!(
        info.channel("/dem/particles").unwrap().schema,
        "foxglove.SceneUpdate"
    );
    assert_eq!(
        info.channel("/dem/particles").unwrap().metadata["frame_id"],
        "world"
    );
    assert_eq!(record::metadata(path).unwrap(), info.metadata);
    assert_eq!(record::attachments(path).unwrap(), run_info().attachments);
}

#[test]
fn a_recording_reads_back_exactly_and_passes_independent_readers() {
    let dir = TempDir::new("roundtrip");
    {
        let path = dir.file("run.mcap");
        let summary = write(&path, true);
        assert_eq!(summary.messages, expected_counts());
        assert_eq!(summary.rejected, 0, "{:?}", summary.rejections);
        assert_eq!((summary.start, summary.end), (0.0, 2.0));
        assert!(summary.bytes < 1 << 20, "{} bytes", summary.bytes);
        check_info(&path);
        check_contents(&path);
        let (check, walk) = check_whole(&path);
        let expected: Value = serde_json::to_value(expected_counts()).unwrap();
        if let Some(check) = check {
            assert_eq!(check["messages"], expected, "check_mcap.py");
            assert_eq!(check["metadata"], json!(["run", "params", "recording_end"]));
            assert_eq!(
                check["attachments"],
                json!([
                    "procedures/compression.rhai",
                    "instruments/instron-5800.toml"
                ])
            );
            assert_eq!(check["schemas"]["/log"], "foxglove.Log");
            assert_eq!(check["schemas"]["/dem/particles"], "foxglove.SceneUpdate");
            assert_eq!(
                check["schemas"]["/shaker/telemetry"],
                "granlab.Telemetry.shaker"
            );
            assert_eq!(
                check["library"],
                concat!("granlab/", env!("CARGO_PKG_VERSION"))
            );
            assert_eq!(count(&check, "end_time"), 2_000_000_000);
        }
        if let Some(walk) = walk {
            assert_eq!(walk["messages"], expected, "walk_mcap.py");
            assert_eq!(walk["compression"], json!(["zstd"]), "{walk}");
            assert_eq!(walk["chunks"], walk["chunks_decompressed"], "{walk}");
            assert_eq!(count(&walk, "attachments"), 2);
            assert_eq!(count(&walk, "metadata"), 3);
        }
    }
}
