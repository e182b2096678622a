//! A recording read into what the analyses need: the procedure and its parameters, each
//! instrument's telemetry as columns, the procedure's marks, and the DEM snapshots (body
//! poses and templates, walls, contacts with their forces).
//!
//! Everything comes from the recording itself; nothing is re-simulated. A recording made
//! before snapshots carried contacts and templates still loads: those analyses then say
//! that the recording lacks what they need.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde_json::Value;

use crate::analysis::{ContactOther, ContactRecord};
use crate::record::{self, RecordError};

/// What went wrong reading a recording for a report.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    /// The recording could not be read.
    #[error(transparent)]
    Record(#[from] RecordError),
    /// A message lacks a field or has one of the wrong type.
    #[error("{path}: message on {topic} at t = {time} s: {what}")]
    Malformed {
        /// The recording.
        path: PathBuf,
        /// The message's topic.
        topic: String,
        /// Its log time [s].
        time: f64,
        /// What is wrong.
        what: String,
    },
    /// The recording was not made by `granlab run` (no procedure metadata).
    #[error("{path}: not a procedure run (no `procedure` metadata); `granlab report` reads recordings of `granlab run`")]
    NotAProcedureRun {
        /// The recording.
        path: PathBuf,
    },
}

/// One instrument's telemetry as columns.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Telemetry {
    /// Channel names (`time` first, then sorted).
    pub channels: Vec<String>,
    /// Channel units, one per channel (e.g. `mm`, `N`, `%`).
    pub units: Vec<String>,
    /// One column per channel, one entry per sample (`NaN` for a missing value).
    pub columns: Vec<Vec<f64>>,
}

impl Telemetry {
    /// The column of channel `name`, if recorded.
    pub fn column(&self, name: &str) -> Option<&[f64]> {
        let k = self.channels.iter().position(|c| c == name)?;
        Some(&self.columns[k])
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.columns.first().map_or(0, Vec::len)
    }

    /// Whether there are no samples.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// A procedure mark (`/procedure/mark`).
#[derive(Clone, Debug, PartialEq)]
pub struct Mark {
    /// Simulation time [s].
    pub time: f64,
    /// The mark's name, e.g. `prestrain`, `test_start`.
    pub name: String,
    /// Its values.
    pub values: serde_json::Map<String, Value>,
}

impl Mark {
    /// A numeric value of the mark.
    pub fn number(&self, key: &str) -> Option<f64> {
        self.values.get(key).and_then(Value::as_f64)
    }
}

/// A body template in a snapshot.
#[derive(Clone, Debug, PartialEq)]
pub struct Template {
    /// Shape name, e.g. `z`.
    pub name: String,
    /// Sphere centres in the body frame and radii [m]: x, y, z, r.
    pub spheres: Vec<[f64; 4]>,
    /// Volume of the union of the spheres [m^3].
    pub volume: f64,
}

/// A wall in a snapshot.
#[derive(Clone, Debug, PartialEq)]
pub struct WallState {
    /// The wall's name, e.g. `platen`, `floor`, `mould-x`.
    pub name: String,
    /// A point of the wall [m].
    pub origin: [f64; 3],
    /// Whether it takes part in contacts.
    pub active: bool,
    /// Force of the particles on it [N].
    pub force: [f64; 3],
}

/// One DEM snapshot.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Snapshot {
    /// Simulation time [s].
    pub time: f64,
    /// Body centres of mass [m].
    pub positions: Vec<[f64; 3]>,
    /// Body orientations as quaternions x, y, z, w.
    pub orientations: Vec<[f64; 4]>,
    /// Each body's template index (empty when the recording predates templates).
    pub template: Vec<usize>,
    /// The templates.
    pub templates: Vec<Template>,
    /// The walls.
    pub walls: Vec<WallState>,
    /// The contacts (`None` when the recording predates contact lists).
    pub contacts: Option<Vec<ContactRecord>>,
}

impl Snapshot {
    /// The wall named `name`.
    pub fn wall(&self, name: &str) -> Option<&WallState> {
        self.walls.iter().find(|w| w.name == name)
    }

    /// Whether the snapshot has what the particle analyses need (templates).
    pub fn has_templates(&self) -> bool {
        !self.templates.is_empty() && self.template.len() == self.positions.len()
    }
}

/// A recording of a procedure run, loaded.
#[derive(Clone, Debug, Default)]
pub struct Run {
    /// The file it came from.
    pub path: PathBuf,
    /// The procedure's name (e.g. `compression`).
    pub procedure: String,
    /// The parameters as recorded (`name -> value`).
    pub params: BTreeMap<String, String>,
    /// The `run` metadata (version, dt, threads ...).
    pub run: BTreeMap<String, String>,
    /// Telemetry by instrument name.
    pub telemetry: BTreeMap<String, Telemetry>,
    /// Marks in time order.
    pub marks: Vec<Mark>,
    /// Snapshots in time order.
    pub snapshots: Vec<Snapshot>,
    /// The last log time in the file [s].
    pub end_time: f64,
    /// Error lines of the procedure's log (a run that stopped with an error).
    pub errors: Vec<String>,
}

impl Run {
    /// The first mark named `name`.
    pub fn mark(&self, name: &str) -> Option<&Mark> {
        self.marks.iter().find(|m| m.name == name)
    }

    /// A parameter parsed as a number.
    pub fn param_number(&self, name: &str) -> Option<f64> {
        self.params.get(name).and_then(|v| v.trim().parse().ok())
    }

    /// The last snapshot at or before `time` (within a microsecond), else the first after.
    pub fn snapshot_at(&self, time: f64) -> Option<&Snapshot> {
        self.snapshots
            .iter()
            .rev()
            .find(|s| s.time <= time + 1e-6)
            .or_else(|| self.snapshots.first())
    }

    /// The first snapshot at or after `time` (within a microsecond).
    pub fn snapshot_after(&self, time: f64) -> Option<&Snapshot> {
        self.snapshots.iter().find(|s| s.time >= time - 1e-6)
    }

    /// A short label: the file name without its extension.
    pub fn label(&self) -> String {
        self.path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default()
    }
}

/// Reads the recording at `path`.
pub fn load(path: &Path) -> Result<Run, LoadError> {
    let meta = record::metadata(path)?;
    let get = |name: &str| meta.iter().find(|(n, _)| n == name).map(|(_, m)| m.clone());
    let procedure = get("procedure")
        .and_then(|m| m.get("name").cloned())
        .ok_or_else(|| LoadError::NotAProcedureRun { path: path.into() })?;
    let info = record::info(path)?;
    let mut telemetry = BTreeMap::new();
    for c in &info.channels {
        if let Some(name) = c
            .topic
            .strip_prefix('/')
            .and_then(|t| t.strip_suffix("/telemetry"))
        {
            let channels = channel_order(&c.metadata);
            let units = channels
                .iter()
                .map(|ch| {
                    c.metadata
                        .get(&format!("{}{ch}", record::schema::UNIT_PREFIX))
                        .cloned()
                        .unwrap_or_default()
                })
                .collect();
            telemetry.insert(
                name.to_string(),
                Telemetry {
                    columns: vec![Vec::new(); channels.len()],
                    channels,
                    units,
                },
            );
        }
    }
    let mut run = Run {
        path: path.into(),
        procedure,
        params: get("params").unwrap_or_default(),
        run: get("run").unwrap_or_default(),
        ..Run::default()
    };
    // Bodies, walls and contacts of one snapshot share a log time and come in that order.
    let mut pending: Option<Snapshot> = None;
    for m in record::messages(path, None)? {
        let m = m?;
        let time = record::ns_to_seconds(m.log_time_ns);
        run.end_time = run.end_time.max(time);
        let bad = |what: &str| LoadError::Malformed {
            path: path.into(),
            topic: m.topic.clone(),
            time,
            what: what.to_string(),
        };
        let topic = m.topic.as_str();
        if let Some(name) = topic
            .strip_prefix('/')
            .and_then(|t| t.strip_suffix("/telemetry"))
        {
            if let Some(t) = telemetry.get_mut(name) {
                for (k, ch) in t.channels.iter().enumerate() {
                    let v = m.data.get(ch).and_then(Value::as_f64).unwrap_or(f64::NAN);
                    t.columns[k].push(v);
                }
            }
            continue;
        }
        match topic {
            record::schema::MARK_TOPIC => {
                let name = m.data["name"].as_str().ok_or_else(|| bad("no name"))?;
                let values = m.data["values"].as_object().cloned().unwrap_or_default();
                run.marks.push(Mark {
                    time,
                    name: name.to_string(),
                    values,
                });
            }
            // foxglove.Log: 4 is ERROR, 5 FATAL (the error a script stopped with).
            record::schema::LOG_TOPIC if m.data["level"].as_u64() >= Some(4) => {
                if let Some(text) = m.data["message"].as_str() {
                    run.errors.push(text.to_string());
                }
            }
            record::schema::BODIES_TOPIC => {
                if let Some(s) = pending.take() {
                    run.snapshots.push(s);
                }
                pending = Some(bodies(&m.data, time).map_err(|w| bad(&w))?);
            }
            record::schema::WALLS_TOPIC => {
                if let Some(s) = pending.as_mut() {
                    s.walls = walls(&m.data).map_err(|w| bad(&w))?;
                }
            }
            record::schema::CONTACTS_TOPIC => {
                if let Some(s) = pending.as_mut() {
                    s.contacts = Some(contacts(&m.data).map_err(|w| bad(&w))?);
                }
            }
            _ => {}
        }
    }
    if let Some(s) = pending.take() {
        run.snapshots.push(s);
    }
    run.telemetry = telemetry;
    Ok(run)
}

/// Telemetry channel names, from the channel's `unit.<name>` metadata: `time` first, the
/// others sorted (the analyses look channels up by name).
fn channel_order(metadata: &BTreeMap<String, String>) -> Vec<String> {
    let mut names: Vec<String> = metadata
        .keys()
        .filter_map(|k| k.strip_prefix(record::schema::UNIT_PREFIX))
        .map(str::to_string)
        .collect();
    names.sort_by_key(|n| (n != "time", n.clone()));
    names
}

fn array<'a>(v: &'a Value, key: &str) -> Result<&'a Vec<Value>, String> {
    v.get(key)
        .and_then(Value::as_array)
        .ok_or_else(|| format!("no array `{key}`"))
}

fn numbers<const N: usize>(v: &Value, what: &str) -> Result<[f64; N], String> {
    let a = v
        .as_array()
        .filter(|a| a.len() == N)
        .ok_or_else(|| format!("`{what}` is not a list of {N} numbers"))?;
    let mut out = [0.0; N];
    for (o, x) in out.iter_mut().zip(a) {
        *o = x.as_f64().unwrap_or(f64::NAN);
    }
    Ok(out)
}

fn bodies(v: &Value, time: f64) -> Result<Snapshot, String> {
    let positions = array(v, "positions")?
        .iter()
        .map(|p| numbers::<3>(p, "positions"))
        .collect::<Result<_, _>>()?;
    let orientations = array(v, "orientations")?
        .iter()
        .map(|p| numbers::<4>(p, "orientations"))
        .collect::<Result<_, _>>()?;
    let template = match v.get("template").and_then(Value::as_array) {
        Some(a) => a
            .iter()
            .map(|t| t.as_u64().map(|t| t as usize).ok_or("`template` entry"))
            .collect::<Result<_, _>>()?,
        None => Vec::new(),
    };
    let templates = match v.get("templates").and_then(Value::as_array) {
        Some(a) => a
            .iter()
            .map(|t| {
                Ok(Template {
                    name: t["name"].as_str().unwrap_or_default().to_string(),
                    spheres: array(t, "spheres")?
                        .iter()
                        .map(|s| numbers::<4>(s, "templates.spheres"))
                        .collect::<Result<_, String>>()?,
                    volume: t["volume"].as_f64().unwrap_or(f64::NAN),
                })
            })
            .collect::<Result<_, String>>()?,
        None => Vec::new(),
    };
    let s = Snapshot {
        time,
        positions,
        orientations,
        template,
        templates,
        ..Snapshot::default()
    };
    if s.orientations.len() != s.positions.len() {
        return Err("positions and orientations differ in length".into());
    }
    if s.template.iter().any(|&t| t >= s.templates.len()) {
        return Err("a body's template index is out of range".into());
    }
    Ok(s)
}

fn walls(v: &Value) -> Result<Vec<WallState>, String> {
    array(v, "walls")?
        .iter()
        .map(|w| {
            Ok(WallState {
                name: w["name"].as_str().unwrap_or_default().to_string(),
                origin: numbers::<3>(&w["origin"], "origin")?,
                active: w["active"].as_bool().unwrap_or(false),
                force: numbers::<3>(&w["force"], "force")?,
            })
        })
        .collect()
}

fn contacts(v: &Value) -> Result<Vec<ContactRecord>, String> {
    let n = v["count"].as_u64().ok_or("no `count`")? as usize;
    let col = |key: &str| -> Result<&Vec<Value>, String> {
        let a = array(v, key)?;
        if a.len() != n {
            return Err(format!("`{key}` has {} entries for {n} contacts", a.len()));
        }
        Ok(a)
    };
    let (body, sphere, other, other_sphere) = (
        col("body")?,
        col("sphere")?,
        col("other")?,
        col("other_sphere")?,
    );
    let (point, normal, fnorm, ft) = (
        col("point")?,
        col("normal")?,
        col("normal_force")?,
        col("tangential_force")?,
    );
    let index = |x: &Value, what: &str| {
        x.as_u64()
            .and_then(|x| u32::try_from(x).ok())
            .ok_or_else(|| format!("`{what}` entry is not an index"))
    };
    (0..n)
        .map(|k| {
            let o = index(&other[k], "other")?;
            let other = match other_sphere[k].as_i64() {
                Some(s) if s >= 0 => ContactOther::Body {
                    body: o,
                    sphere: s as u32,
                },
                _ => ContactOther::Wall { wall: o },
            };
            Ok(ContactRecord {
                body_a: index(&body[k], "body")?,
                sphere_a: index(&sphere[k], "sphere")?,
                other,
                point: numbers::<3>(&point[k], "point")?,
                normal: numbers::<3>(&normal[k], "normal")?,
                normal_force: fnorm[k].as_f64().unwrap_or(f64::NAN),
                tangential_force: numbers::<3>(&ft[k], "tangential_force")?,
            })
        })
        .collect()
}
