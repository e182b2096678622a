//! The JSON body of every message, and simulation time as MCAP log time.
//!
//! Floats are written by serde_json in their shortest round-trip form, so a value read back
//! is bit-for-bit the value recorded. JSON has no NaN or infinity: a non-finite value is
//! written as `null` (the granlab schemas allow it), except in the Foxglove scene, whose
//! schema wants numbers, where it is written as 0 (the scene is for looking at;
//! `/dem/bodies` keeps the `null`).

use serde::ser::{SerializeMap, SerializeSeq};
use serde::{Serialize, Serializer};

use super::payload::{ContactSnapshot, LogLevel, ParticleSnapshot, StatsRecord, WallSnapshot};
use super::schema::{FRAME_ID, PARTICLES_ENTITY};

/// Simulation time [s] as MCAP log time [ns], rounded to the nearest nanosecond. Negative
/// and NaN times give 0, times past `u64::MAX` ns (585 years) saturate.
pub fn seconds_to_ns(seconds: f64) -> u64 {
    if seconds > 0.0 {
        // `as` saturates at u64::MAX.
        (seconds * 1e9).round() as u64
    } else {
        0
    }
}

/// MCAP log time [ns] as simulation time [s].
pub fn ns_to_seconds(ns: u64) -> f64 {
    ns as f64 * 1e-9
}

/// A Foxglove `time`: {sec, nsec}.
#[derive(Serialize)]
struct Stamp {
    sec: u64,
    nsec: u32,
}

impl Stamp {
    fn of(ns: u64) -> Stamp {
        Stamp {
            sec: ns / 1_000_000_000,
            nsec: (ns % 1_000_000_000) as u32,
        }
    }
}

/// `value` if finite, else 0 (for the Foxglove scene only).
fn finite(value: f64) -> f64 {
    if value.is_finite() {
        value
    } else {
        0.0
    }
}

/// Appends `value` as JSON to `out`. Every type here serialises: the error case is
/// unreachable, and an empty body would be caught by any reader.
fn write(out: &mut Vec<u8>, value: &impl Serialize) {
    out.clear();
    let _ = serde_json::to_writer(&mut *out, value);
}

#[derive(Serialize)]
struct Command<'a> {
    request: u64,
    client: u64,
    time: f64,
    line: &'a str,
}

/// `/<instrument>/command`.
pub(crate) fn command(out: &mut Vec<u8>, request: u64, client: u64, time: f64, line: &str) {
    write(
        out,
        &Command {
            request,
            client,
            time,
            line,
        },
    );
}

#[derive(Serialize)]
struct Reply<'a> {
    request: u64,
    received: f64,
    answered: f64,
    latency: f64,
    reply: Option<&'a str>,
}

/// `/<instrument>/reply`.
pub(crate) fn reply(
    out: &mut Vec<u8>,
    request: u64,
    received: f64,
    answered: f64,
    reply: Option<&str>,
) {
    write(
        out,
        &Reply {
            request,
            received,
            answered,
            latency: answered - received,
            reply,
        },
    );
}

/// A telemetry sample: `seq`, `time`, then one field per channel in order. A channel named
/// `time` is the sample time and is not repeated; a missing value is `null`.
struct Telemetry<'a> {
    seq: u64,
    time: f64,
    channels: &'a [String],
    values: &'a [f64],
}

impl Serialize for Telemetry<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut map = s.serialize_map(None)?;
        map.serialize_entry("seq", &self.seq)?;
        map.serialize_entry("time", &self.time)?;
        for (i, name) in self.channels.iter().enumerate() {
            if name != "time" {
                map.serialize_entry(name, &self.values.get(i))?;
            }
        }
        map.end()
    }
}

/// `/<instrument>/telemetry`.
pub(crate) fn telemetry(
    out: &mut Vec<u8>,
    seq: u64,
    time: f64,
    channels: &[String],
    values: &[f64],
) {
    write(
        out,
        &Telemetry {
            seq,
            time,
            channels,
            values,
        },
    );
}

#[derive(Serialize)]
struct Event<'a> {
    time: f64,
    message: &'a str,
}

/// `/<instrument>/event`.
pub(crate) fn event(out: &mut Vec<u8>, time: f64, message: &str) {
    write(out, &Event { time, message });
}

#[derive(Serialize)]
struct Rate {
    time: f64,
    rate: f64,
}

/// `/<instrument>/rate`.
pub(crate) fn rate(out: &mut Vec<u8>, time: f64, rate: f64) {
    write(out, &Rate { time, rate });
}

#[derive(Serialize)]
struct Log<'a> {
    timestamp: Stamp,
    level: u8,
    message: &'a str,
    name: &'a str,
    file: &'a str,
    line: u32,
}

/// `/log` as a `foxglove.Log`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn log(
    out: &mut Vec<u8>,
    log_time_ns: u64,
    level: LogLevel,
    name: &str,
    message: &str,
    file: &str,
    line: u32,
) {
    write(
        out,
        &Log {
            timestamp: Stamp::of(log_time_ns),
            level: level.foxglove(),
            message,
            name,
            file,
            line,
        },
    );
}

#[derive(Serialize)]
struct Mark<'a> {
    time: f64,
    name: &'a str,
    values: &'a serde_json::Map<String, serde_json::Value>,
}

/// `/procedure/mark`.
pub(crate) fn mark(
    out: &mut Vec<u8>,
    time: f64,
    name: &str,
    values: &serde_json::Map<String, serde_json::Value>,
) {
    write(out, &Mark { time, name, values });
}

#[derive(Serialize)]
struct Stats {
    time: f64,
    step: u64,
    dt: f64,
    kinetic_energy: f64,
    contacts: u64,
    wall_contacts: u64,
    max_overlap: f64,
    max_overlap_fraction: f64,
    bodies: u64,
    spheres: u64,
}

/// `/dem/stats`.
pub(crate) fn stats(out: &mut Vec<u8>, time: f64, s: &StatsRecord) {
    write(
        out,
        &Stats {
            time,
            step: s.step,
            dt: s.dt,
            kinetic_energy: s.kinetic_energy,
            contacts: s.contacts,
            wall_contacts: s.wall_contacts,
            max_overlap: s.max_overlap,
            max_overlap_fraction: s.max_overlap_fraction,
            bodies: s.bodies,
            spheres: s.spheres,
        },
    );
}

/// A colour per body, the same in every snapshot: hues a golden angle apart, so
/// neighbouring body numbers differ clearly [-] (r, g, b, a in 0..1).
pub fn body_color(body: u32) -> [f64; 4] {
    let hue = (f64::from(body) * 0.618_033_988_749_895).fract() * 6.0;
    let (s, v) = (0.65, 0.9);
    let c = v * s;
    let x = c * (1.0 - (hue % 2.0 - 1.0).abs());
    let (r, g, b) = match hue as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    let m = v - c;
    [r + m, g + m, b + m, 1.0]
}

/// How many spheres of a snapshot are whole (a position and a radius each).
pub(crate) fn sphere_count(s: &ParticleSnapshot) -> usize {
    s.positions.len().min(s.radii.len())
}

#[derive(Serialize)]
struct Xyz {
    x: f64,
    y: f64,
    z: f64,
}

#[derive(Serialize)]
struct Xyzw {
    x: f64,
    y: f64,
    z: f64,
    w: f64,
}

#[derive(Serialize)]
struct Pose {
    position: Xyz,
    orientation: Xyzw,
}

#[derive(Serialize)]
struct Rgba {
    r: f64,
    g: f64,
    b: f64,
    a: f64,
}

#[derive(Serialize)]
struct Sphere {
    pose: Pose,
    size: Xyz,
    color: Rgba,
}

/// The spheres of a snapshot as `foxglove.SpherePrimitive`s: size = diameter, orientation
/// = the body's, colour by body.
struct Spheres<'a>(&'a ParticleSnapshot);

impl Serialize for Spheres<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let snap = self.0;
        let n = sphere_count(snap);
        let mut seq = s.serialize_seq(Some(n))?;
        for i in 0..n {
            let [x, y, z] = snap.positions[i];
            let d = finite(2.0 * snap.radii[i]);
            let body = snap.body.get(i).copied();
            let [qx, qy, qz, qw] = body
                .and_then(|b| snap.body_orientations.get(b as usize))
                .copied()
                .unwrap_or([0.0, 0.0, 0.0, 1.0]);
            let [r, g, b, a] = body.map(body_color).unwrap_or([0.5, 0.5, 0.5, 1.0]);
            seq.serialize_element(&Sphere {
                pose: Pose {
                    position: Xyz {
                        x: finite(x),
                        y: finite(y),
                        z: finite(z),
                    },
                    orientation: Xyzw {
                        x: finite(qx),
                        y: finite(qy),
                        z: finite(qz),
                        w: finite(qw),
                    },
                },
                size: Xyz { x: d, y: d, z: d },
                color: Rgba { r, g, b, a },
            })?;
        }
        seq.end()
    }
}

#[derive(Serialize)]
struct KeyValue {
    key: &'static str,
    value: String,
}

/// A `foxglove.SceneEntity` with spheres only; every other primitive list is empty.
#[derive(Serialize)]
struct Entity<'a> {
    timestamp: Stamp,
    frame_id: &'static str,
    id: &'static str,
    lifetime: Stamp,
    frame_locked: bool,
    metadata: [KeyValue; 2],
    arrows: [(); 0],
    cubes: [(); 0],
    spheres: Spheres<'a>,
    cylinders: [(); 0],
    lines: [(); 0],
    triangles: [(); 0],
    texts: [(); 0],
    models: [(); 0],
}

#[derive(Serialize)]
struct SceneUpdate<'a> {
    deletions: [(); 0],
    entities: [Entity<'a>; 1],
}

/// `/dem/particles` as a `foxglove.SceneUpdate`: one entity, `particles`, in frame `world`,
/// that each update replaces (lifetime 0 = until replaced).
pub(crate) fn particles(out: &mut Vec<u8>, log_time_ns: u64, snap: &ParticleSnapshot) {
    write(
        out,
        &SceneUpdate {
            deletions: [],
            entities: [Entity {
                timestamp: Stamp::of(log_time_ns),
                frame_id: FRAME_ID,
                id: PARTICLES_ENTITY,
                lifetime: Stamp::of(0),
                frame_locked: false,
                metadata: [
                    KeyValue {
                        key: "spheres",
                        value: sphere_count(snap).to_string(),
                    },
                    KeyValue {
                        key: "bodies",
                        value: snap.body_positions.len().to_string(),
                    },
                ],
                arrows: [],
                cubes: [],
                spheres: Spheres(snap),
                cylinders: [],
                lines: [],
                triangles: [],
                texts: [],
                models: [],
            }],
        },
    );
}

#[derive(Serialize)]
struct Template<'a> {
    name: &'a str,
    spheres: &'a [[f64; 4]],
    volume: f64,
    mass: f64,
}

struct TemplateList<'a>(&'a [super::payload::TemplateSnapshot]);

impl Serialize for TemplateList<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut seq = s.serialize_seq(Some(self.0.len()))?;
        for t in self.0 {
            seq.serialize_element(&Template {
                name: &t.name,
                spheres: &t.spheres,
                volume: t.volume,
                mass: t.mass,
            })?;
        }
        seq.end()
    }
}

#[derive(Serialize)]
struct Bodies<'a> {
    time: f64,
    positions: &'a [[f64; 3]],
    orientations: &'a [[f64; 4]],
    template: &'a [u32],
    templates: TemplateList<'a>,
}

/// `/dem/bodies`.
pub(crate) fn bodies(out: &mut Vec<u8>, time: f64, snap: &ParticleSnapshot) {
    write(
        out,
        &Bodies {
            time,
            positions: &snap.body_positions,
            orientations: &snap.body_orientations,
            template: &snap.body_template,
            templates: TemplateList(&snap.templates),
        },
    );
}

/// A column of the contact list: `f` maps a contact to one JSON value.
struct Column<'a, T: Serialize, F: Fn(&ContactSnapshot) -> T>(&'a [ContactSnapshot], F);

impl<T: Serialize, F: Fn(&ContactSnapshot) -> T> Serialize for Column<'_, T, F> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut seq = s.serialize_seq(Some(self.0.len()))?;
        for c in self.0 {
            seq.serialize_element(&(self.1)(c))?;
        }
        seq.end()
    }
}

type Field<T> = fn(&ContactSnapshot) -> T;

#[derive(Serialize)]
struct Contacts<'a> {
    time: f64,
    count: usize,
    body: Column<'a, u32, Field<u32>>,
    sphere: Column<'a, u32, Field<u32>>,
    other: Column<'a, u32, Field<u32>>,
    other_sphere: Column<'a, i64, Field<i64>>,
    point: Column<'a, [f64; 3], Field<[f64; 3]>>,
    normal: Column<'a, [f64; 3], Field<[f64; 3]>>,
    overlap: Column<'a, f64, Field<f64>>,
    normal_force: Column<'a, f64, Field<f64>>,
    tangential_force: Column<'a, [f64; 3], Field<[f64; 3]>>,
}

/// `/dem/contacts`: the contact list as columns (one array per field, one entry per
/// contact; `other_sphere` is -1 for a wall contact, whose `other` is then the wall's index
/// in `/dem/walls`), a third of the size of a list of objects.
pub(crate) fn contacts(out: &mut Vec<u8>, time: f64, snap: &ParticleSnapshot) {
    let c = &snap.contacts;
    write(
        out,
        &Contacts {
            time,
            count: c.len(),
            body: Column(c, |c| c.body),
            sphere: Column(c, |c| c.sphere),
            other: Column(c, |c| c.other),
            other_sphere: Column(c, |c| c.other_sphere.map_or(-1, i64::from)),
            point: Column(c, |c| c.point),
            normal: Column(c, |c| c.normal),
            overlap: Column(c, |c| c.overlap),
            normal_force: Column(c, |c| c.normal_force),
            tangential_force: Column(c, |c| c.tangential_force),
        },
    );
}

#[derive(Serialize)]
struct Wall<'a> {
    name: &'a str,
    kind: &'a str,
    origin: [f64; 3],
    active: bool,
    force: [f64; 3],
}

struct WallList<'a>(&'a [WallSnapshot]);

impl Serialize for WallList<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut seq = s.serialize_seq(Some(self.0.len()))?;
        for w in self.0 {
            seq.serialize_element(&Wall {
                name: &w.name,
                kind: &w.kind,
                origin: w.origin,
                active: w.active,
                force: w.force,
            })?;
        }
        seq.end()
    }
}

#[derive(Serialize)]
struct Walls<'a> {
    time: f64,
    walls: WallList<'a>,
}

/// `/dem/walls`.
pub(crate) fn walls(out: &mut Vec<u8>, time: f64, snap: &ParticleSnapshot) {
    write(
        out,
        &Walls {
            time,
            walls: WallList(&snap.walls),
        },
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::payload::TemplateSnapshot;
    use serde_json::{json, Value};

    fn parse(out: &[u8]) -> Value {
        serde_json::from_slice(out).unwrap()
    }

    #[test]
    fn time_rounds_to_the_nearest_nanosecond() {
        assert_eq!(seconds_to_ns(0.0), 0);
        assert_eq!(seconds_to_ns(1.0), 1_000_000_000);
        assert_eq!(seconds_to_ns(0.001 * 3.0), 3_000_000);
        assert_eq!(seconds_to_ns(1.2345678904), 1_234_567_890);
        assert_eq!(seconds_to_ns(1.2345678906), 1_234_567_891);
        assert_eq!(seconds_to_ns(-1.0), 0);
        assert_eq!(seconds_to_ns(f64::NAN), 0);
        assert_eq!(seconds_to_ns(f64::INFINITY), u64::MAX);
        for k in 0..5000u64 {
            assert_eq!(seconds_to_ns(k as f64 * 1e-3), k * 1_000_000);
        }
    }

    #[test]
    fn telemetry_is_flat_with_time_once_and_nan_as_null() {
        let mut out = Vec::new();
        let channels = ["time", "load", "strain", "stress"].map(String::from);
        telemetry(&mut out, 7, 0.25, &channels, &[0.25, 1.5, f64::NAN]);
        assert_eq!(
            std::str::from_utf8(&out).unwrap(),
            r#"{"seq":7,"time":0.25,"load":1.5,"strain":null,"stress":null}"#
        );
    }

    #[test]
    fn replies_carry_latency_and_a_null_for_no_text() {
        let mut out = Vec::new();
        reply(&mut out, 3, 1.0, 1.25, None);
        assert_eq!(
            parse(&out),
            json!({"request": 3, "received": 1.0, "answered": 1.25, "latency": 0.25, "reply": null})
        );
        reply(&mut out, 4, 1.0, 1.0, Some("0,\"No error\""));
        assert_eq!(parse(&out)["reply"], "0,\"No error\"");
    }

    #[test]
    fn marks_carry_their_values_as_given() {
        let mut out = Vec::new();
        let values = json!({"target": 0.03, "test": "compression", "ok": true});
        mark(&mut out, 2.5, "prestrain", values.as_object().unwrap());
        assert_eq!(
            parse(&out),
            json!({"time": 2.5, "name": "prestrain", "values": values})
        );
    }

    #[test]
    fn log_uses_foxglove_time_and_levels() {
        let mut out = Vec::new();
        log(
            &mut out,
            12_000_000_345,
            LogLevel::Warning,
            "proc",
            "hi",
            "a.rhai",
            9,
        );
        assert_eq!(
            parse(&out),
            json!({"timestamp": {"sec": 12, "nsec": 345}, "level": 3, "message": "hi",
                   "name": "proc", "file": "a.rhai", "line": 9})
        );
    }

    #[test]
    fn particles_are_a_scene_of_spheres_by_body() {
        let snap = ParticleSnapshot {
            positions: vec![[0.0, 0.0, 0.01], [0.0, 0.002, 0.01], [f64::NAN, 0.0, 0.0]],
            radii: vec![0.001, 0.0015, 0.001],
            body: vec![0, 0, 1],
            body_positions: vec![[0.0, 0.001, 0.01], [0.0, 0.0, 0.0]],
            body_orientations: vec![[0.0, 0.0, 0.6, 0.8], [0.0, 0.0, 0.0, 1.0]],
            body_template: vec![1, 0],
            templates: vec![
                TemplateSnapshot {
                    name: "sphere".into(),
                    spheres: vec![[0.0, 0.0, 0.0, 0.001]],
                    volume: 4.19e-9,
                    mass: 4.9e-6,
                },
                TemplateSnapshot {
                    name: "pair".into(),
                    spheres: vec![[0.0, -0.001, 0.0, 0.001], [0.0, 0.001, 0.0, 0.0015]],
                    volume: 1.8e-8,
                    mass: 2.1e-5,
                },
            ],
            walls: vec![],
            contacts: vec![
                ContactSnapshot {
                    body: 0,
                    sphere: 1,
                    other: 1,
                    other_sphere: Some(0),
                    point: [0.0, 0.001, 0.005],
                    normal: [0.0, 0.0, -1.0],
                    overlap: 1e-6,
                    normal_force: 0.25,
                    tangential_force: [0.01, 0.0, 0.0],
                },
                ContactSnapshot {
                    body: 1,
                    sphere: 0,
                    other: 3,
                    other_sphere: None,
                    point: [0.0, 0.0, -0.001],
                    normal: [0.0, 0.0, -1.0],
                    overlap: 2e-6,
                    normal_force: 0.5,
                    tangential_force: [0.0; 3],
                },
            ],
        };
        let mut out = Vec::new();
        particles(&mut out, 1_500_000_000, &snap);
        let v = parse(&out);
        assert_eq!(v["deletions"], json!([]));
        let e = &v["entities"][0];
        assert_eq!(e["frame_id"], "world");
        assert_eq!(e["timestamp"], json!({"sec": 1, "nsec": 500_000_000}));
        let spheres = e["spheres"].as_array().unwrap();
        assert_eq!(spheres.len(), 3);
        assert_eq!(
            spheres[1]["size"],
            json!({"x": 0.003, "y": 0.003, "z": 0.003})
        );
        assert_eq!(spheres[1]["pose"]["orientation"]["w"], 0.8);
        assert_eq!(spheres[0]["color"], spheres[1]["color"]);
        assert_ne!(spheres[0]["color"], spheres[2]["color"]);
        assert_eq!(spheres[2]["pose"]["position"]["x"], 0.0, "NaN drawn at 0");
        for list in [
            "arrows",
            "cubes",
            "cylinders",
            "lines",
            "triangles",
            "texts",
            "models",
        ] {
            assert_eq!(e[list], json!([]), "{list}");
        }
        bodies(&mut out, 1.5, &snap);
        let v = parse(&out);
        assert_eq!(v["orientations"][0], json!([0.0, 0.0, 0.6, 0.8]));
        assert_eq!(v["positions"][0], json!([0.0, 0.001, 0.01]));
        assert_eq!(v["template"], json!([1, 0]));
        assert_eq!(v["templates"][1]["name"], "pair");
        assert_eq!(
            v["templates"][1]["spheres"][1],
            json!([0.0, 0.001, 0.0, 0.0015])
        );
        contacts(&mut out, 1.5, &snap);
        let v = parse(&out);
        assert_eq!(v["count"], 2);
        assert_eq!(v["body"], json!([0, 1]));
        assert_eq!(v["sphere"], json!([1, 0]));
        assert_eq!(v["other"], json!([1, 3]));
        assert_eq!(v["other_sphere"], json!([0, -1]), "-1 marks a wall");
        assert_eq!(v["normal_force"], json!([0.25, 0.5]));
        assert_eq!(v["point"][0], json!([0.0, 0.001, 0.005]));
        assert_eq!(v["tangential_force"][0], json!([0.01, 0.0, 0.0]));
    }

    #[test]
    fn body_colours_are_valid_and_differ_between_neighbours() {
        for b in 0..200 {
            let c = body_color(b);
            assert!(c.iter().all(|v| (0.0..=1.0).contains(v)), "{c:?}");
            assert_ne!(c, body_color(b + 1));
        }
    }
}
