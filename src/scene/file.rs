//! Scene files: the TOML schema of an input deck, and errors that point into the file.
//!
//! A scene file describes a run declaratively: `[simulation]` (duration, time step, gravity),
//! `[[material]]`, `[[shape]]`, `[[wall]]` (geometry and motion), `[[body]]` (particles
//! placed one by one), `[[pour]]` (particles poured at random, optionally settled) and
//! `[output]` (which CSV files to write, how often). The structs below mirror the file one
//! to one; every table denies unknown keys. Quantities are kept as written
//! ([`Quantity`], [`VectorQuantity`]: a bare number in SI, or a string with a unit) and
//! converted, with the key path at hand for the error message, by [`super::build`], which
//! also checks ranges, the keys that apply to each `kind`, and cross references. The shipped
//! `scenes/*.toml` are commented examples of every section.
//!
//! # Errors
//!
//! Every error names the file, the line and column, the key path (`wall[2].motion.frequency`,
//! indices counting from 0 in file order) and, where there is one, the value as written,
//! then the problem and what is allowed:
//!
//! ```text
//! bad.toml:12:13: wall[2].motion.frequency = "20 Hzz": unknown unit `Hzz` for a frequency; allowed units: Hz, kHz, 1/s
//! bad.toml:4:1: simulation.dtt: unknown key; allowed keys: duration, dt, rayleigh_fraction, ...
//! ```
//!
//! Syntax errors come from the TOML parser with its line and column. Data errors from serde
//! carry the byte span of the offending key or value; the key path is recovered by finding
//! the innermost key or value of the parsed document whose span holds it (see
//! [`crate::input`]).

use std::fmt;

use serde::de::{self, Deserializer, SeqAccess, Visitor};
use serde::Deserialize;

use crate::math::{Real, Vector};
use crate::units::{self, Dimension, UnitError};

use crate::input::parse_toml;
pub use crate::input::{InputError, Quantity, Source};

/// A vector as written: `[x, y, z]` (each a number in SI or a string with a unit) or one
/// string `"x y z <unit>"`.
#[derive(Clone, Debug, PartialEq)]
pub enum VectorQuantity {
    /// Three components.
    Components(Box<[Quantity; 3]>),
    /// `"x y z unit"`.
    Text(String),
}

impl VectorQuantity {
    /// The vector in SI, read as a quantity of `dimension`.
    pub fn to_si(&self, dimension: Dimension) -> Result<Vector, UnitError> {
        match self {
            VectorQuantity::Components(c) => Ok(Vector::new(
                c[0].to_si(dimension)?,
                c[1].to_si(dimension)?,
                c[2].to_si(dimension)?,
            )),
            VectorQuantity::Text(t) => units::parse_vector(t, dimension),
        }
    }
}

impl<'de> Deserialize<'de> for VectorQuantity {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = VectorQuantity;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a vector: [x, y, z] or a string such as \"0 0 -9.81 m/s^2\"")
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<VectorQuantity, E> {
                Ok(VectorQuantity::Text(v.to_string()))
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<VectorQuantity, A::Error> {
                let mut items = Vec::with_capacity(3);
                while let Some(q) = seq.next_element::<Quantity>()? {
                    items.push(q);
                }
                let n = items.len();
                let arr: [Quantity; 3] = items.try_into().map_err(|_| {
                    de::Error::custom(format!("a vector needs 3 components, found {n}"))
                })?;
                Ok(VectorQuantity::Components(Box::new(arr)))
            }
        }
        d.deserialize_any(V)
    }
}

/// The root of a scene file.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    /// A one-line description, printed when the scene runs (optional).
    #[serde(default)]
    pub title: Option<String>,
    /// Time stepping and global parameters.
    pub simulation: SimulationEntry,
    /// Materials (`[[material]]`).
    #[serde(default)]
    pub material: Vec<MaterialEntry>,
    /// Particle shapes (`[[shape]]`).
    #[serde(default)]
    pub shape: Vec<ShapeEntry>,
    /// Walls and fixtures (`[[wall]]`).
    #[serde(default)]
    pub wall: Vec<WallEntry>,
    /// Particles placed one by one (`[[body]]`).
    #[serde(default)]
    pub body: Vec<BodyEntry>,
    /// Random pours (`[[pour]]`), run in file order before the main phase.
    #[serde(default)]
    pub pour: Vec<PourEntry>,
    /// What to write (`[output]`; absent: walls, energy and contacts every 100 steps).
    #[serde(default)]
    pub output: Option<OutputEntry>,
}

/// `[simulation]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimulationEntry {
    /// Simulated time of the main phase, after all pours have settled [s].
    pub duration: Quantity,
    /// Time step [s]; exclusive with `rayleigh_fraction`.
    #[serde(default)]
    pub dt: Option<Quantity>,
    /// Time step as a fraction of the smallest sphere's Rayleigh time [-] (default 0.2).
    #[serde(default)]
    pub rayleigh_fraction: Option<Real>,
    /// Gravitational acceleration [m/s^2] (default [0, 0, -9.81]).
    #[serde(default)]
    pub gravity: Option<VectorQuantity>,
    /// Neighbour-list skin [m] (default 0.4 times the smallest radius).
    #[serde(default)]
    pub skin: Option<Quantity>,
    /// Worker threads, 0 = one per core (default 0; `--threads` overrides).
    #[serde(default)]
    pub threads: Option<usize>,
    /// Seed of the pours; pour `i` uses `seed + i` unless it sets its own (default 1).
    #[serde(default)]
    pub seed: Option<u64>,
    /// Largest overlap as a fraction of the smaller radius before the run stops (default 0.2).
    #[serde(default)]
    pub max_overlap: Option<Real>,
    /// Viscous damping rate on every body [1/s] (default 0).
    #[serde(default)]
    pub viscous_damping: Option<Quantity>,
}

/// `[[material]]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialEntry {
    /// Name that shapes, walls, bodies and pours refer to.
    pub name: String,
    /// Young's modulus [Pa].
    pub young: Quantity,
    /// Poisson ratio [-].
    pub poisson: Real,
    /// Density [kg/m^3].
    pub density: Quantity,
    /// Coulomb friction coefficient [-].
    pub friction: Real,
    /// Coefficient of restitution [-].
    pub restitution: Real,
}

/// The kinds of `[[shape]]`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ShapeKind {
    /// The Z (arms at gamma = 180 deg).
    Z,
    /// The U (gamma = 0).
    U,
    /// The Z90 (gamma = 90 deg).
    Z90,
    /// A straight rod of 22 spheres.
    Rod,
    /// One sphere.
    Sphere,
    /// The Z family at any arm angle `gamma`.
    Zfamily,
    /// A user list of spheres.
    Custom,
}

impl ShapeKind {
    /// The name as written in a file.
    pub fn name(self) -> &'static str {
        match self {
            ShapeKind::Z => "z",
            ShapeKind::U => "u",
            ShapeKind::Z90 => "z90",
            ShapeKind::Rod => "rod",
            ShapeKind::Sphere => "sphere",
            ShapeKind::Zfamily => "zfamily",
            ShapeKind::Custom => "custom",
        }
    }
}

/// `[[shape]]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShapeEntry {
    /// Name that bodies and pours refer to.
    pub name: String,
    /// Which shape.
    pub kind: ShapeKind,
    /// Sphere diameter [m] (all kinds but `custom`).
    #[serde(default)]
    pub d: Option<Quantity>,
    /// Arm angle [rad] (`zfamily` only).
    #[serde(default)]
    pub gamma: Option<Quantity>,
    /// The spheres (`custom` only).
    #[serde(default)]
    pub spheres: Option<Vec<SphereEntry>>,
    /// Particle mass [kg], to match a real particle (default: from the material's density).
    #[serde(default)]
    pub mass: Option<Quantity>,
}

/// One sphere of a custom shape.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SphereEntry {
    /// Centre [m].
    pub centre: VectorQuantity,
    /// Radius [m].
    pub radius: Quantity,
}

/// The kinds of `[[wall]]`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WallKind {
    /// Infinite plane.
    Plane,
    /// Plane disk.
    Disk,
    /// Cylinder, touched from inside or outside.
    Cylinder,
    /// One half of a split cylinder, touched from inside.
    HalfCylinder,
}

impl WallKind {
    /// The name as written in a file.
    pub fn name(self) -> &'static str {
        match self {
            WallKind::Plane => "plane",
            WallKind::Disk => "disk",
            WallKind::Cylinder => "cylinder",
            WallKind::HalfCylinder => "half_cylinder",
        }
    }
}

/// `[[wall]]`. Which geometry keys apply depends on `kind` (checked in [`super::build`]).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WallEntry {
    /// Name used in messages and output columns.
    pub name: String,
    /// Geometry.
    pub kind: WallKind,
    /// Contact material.
    pub material: String,
    /// Reference point (moves with the wall) [m] (default [0, 0, 0]).
    #[serde(default)]
    pub point: Option<VectorQuantity>,
    /// Normal towards the particles (plane, disk) [-].
    #[serde(default)]
    pub normal: Option<[Real; 3]>,
    /// Axis direction (cylinder, half_cylinder) [-].
    #[serde(default)]
    pub axis: Option<[Real; 3]>,
    /// Radius (disk, cylinder, half_cylinder) [m].
    #[serde(default)]
    pub radius: Option<Quantity>,
    /// Whether particles are inside the cylinder (cylinder only; default true).
    #[serde(default)]
    pub inside: Option<bool>,
    /// Length along the axis, centred on `point` (cylinder only; default infinite) [m].
    #[serde(default)]
    pub length: Option<Quantity>,
    /// Direction from the axis into this half (half_cylinder only) [-].
    #[serde(default)]
    pub side: Option<[Real; 3]>,
    /// Whether contacts never slide (an end cap, a "tack"; default false).
    #[serde(default)]
    pub pinned: Option<bool>,
    /// Prescribed motion during the main phase (default fixed).
    #[serde(default)]
    pub motion: Option<MotionEntry>,
    /// Time of the main phase at which the wall is removed [s] (default never).
    #[serde(default)]
    pub remove_at: Option<Quantity>,
}

/// The kinds of wall motion.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MotionKind {
    /// At rest.
    Fixed,
    /// Constant velocity.
    Velocity,
    /// Sinusoidal oscillation.
    Sine,
}

impl MotionKind {
    /// The name as written in a file.
    pub fn name(self) -> &'static str {
        match self {
            MotionKind::Fixed => "fixed",
            MotionKind::Velocity => "velocity",
            MotionKind::Sine => "sine",
        }
    }
}

/// A wall's `motion = { kind = ..., ... }`. Which keys apply depends on `kind`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MotionEntry {
    /// The motion law.
    pub kind: MotionKind,
    /// Velocity (velocity) [m/s].
    #[serde(default)]
    pub velocity: Option<VectorQuantity>,
    /// Displacement amplitude (sine) [m].
    #[serde(default)]
    pub amplitude: Option<VectorQuantity>,
    /// Frequency (sine) [Hz].
    #[serde(default)]
    pub frequency: Option<Quantity>,
    /// Phase at the start (sine) [rad] (default 0).
    #[serde(default)]
    pub phase: Option<Quantity>,
    /// Time of the main phase at which the motion starts [s] (default 0).
    #[serde(default)]
    pub start: Option<Quantity>,
    /// How long the motion lasts; the wall then stops where it is [s] (default: to the end).
    #[serde(default)]
    pub duration: Option<Quantity>,
}

/// `[[body]]`: one particle.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BodyEntry {
    /// Shape name.
    pub shape: String,
    /// Material name.
    pub material: String,
    /// Centre of mass [m].
    pub position: VectorQuantity,
    /// Velocity [m/s] (default 0).
    #[serde(default)]
    pub velocity: Option<VectorQuantity>,
    /// Angular velocity [rad/s] (default 0).
    #[serde(default)]
    pub angular_velocity: Option<VectorQuantity>,
    /// Orientation of the body's principal frame (default identity).
    #[serde(default)]
    pub orientation: Option<OrientationEntry>,
}

/// An orientation: `{ axis = [x, y, z], angle = "30 deg" }` or `{ quaternion = [w, x, y, z] }`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OrientationEntry {
    /// Rotation axis [-].
    #[serde(default)]
    pub axis: Option<[Real; 3]>,
    /// Rotation angle [rad].
    #[serde(default)]
    pub angle: Option<Quantity>,
    /// Unit quaternion `[w, x, y, z]` (normalised if it is not).
    #[serde(default)]
    pub quaternion: Option<[Real; 4]>,
}

/// `[[pour]]`: particles placed at random in a region, then optionally settled.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PourEntry {
    /// Shape name.
    pub shape: String,
    /// Material name.
    pub material: String,
    /// Number of particles.
    pub count: usize,
    /// Where they are placed.
    pub region: RegionEntry,
    /// Largest tilt from the shape's frame, about a random horizontal axis after a random
    /// yaw [rad] (default: fully random orientations).
    #[serde(default)]
    pub max_tilt: Option<Quantity>,
    /// Extra gap at placement, as a fraction of the sum of radii [-] (default 0.15).
    #[serde(default)]
    pub clearance: Option<Real>,
    /// Seed of the placement (default `simulation.seed` + the pour's index).
    #[serde(default)]
    pub seed: Option<u64>,
    /// Initial velocity [m/s] (default 0).
    #[serde(default)]
    pub velocity: Option<VectorQuantity>,
    /// Settle after placing (default: go on at once).
    #[serde(default)]
    pub settle: Option<SettleEntry>,
}

/// The kinds of pour region.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RegionKind {
    /// A vertical cylinder.
    Cylinder,
}

/// A pour region: a vertical cylinder.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RegionEntry {
    /// Only `cylinder` (default).
    #[serde(default)]
    pub kind: Option<RegionKind>,
    /// Centre of the bottom face [m] (default [0, 0, 0]).
    #[serde(default)]
    pub base: Option<VectorQuantity>,
    /// Radius [m].
    pub radius: Quantity,
    /// Height [m].
    pub height: Quantity,
}

/// `settle = { ... }` of a pour.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SettleEntry {
    /// Mean kinetic energy per body below which the packing is at rest [J] (default 1e-9).
    #[serde(default)]
    pub ke_per_body: Option<Quantity>,
    /// Simulated time before the first check [s] (default 0.02).
    #[serde(default)]
    pub min_time: Option<Quantity>,
    /// The run fails if still moving after this long [s] (default 2).
    #[serde(default)]
    pub max_time: Option<Quantity>,
    /// Steps between checks (default 500).
    #[serde(default)]
    pub check_every: Option<u64>,
    /// Viscous damping rate while settling [1/s] (default 0).
    #[serde(default)]
    pub damping: Option<Quantity>,
}

/// Which walls to write.
#[derive(Clone, Debug, PartialEq)]
pub enum WallSelection {
    /// `true`: all, `false`: none.
    All(bool),
    /// By name.
    Names(Vec<String>),
}

impl<'de> Deserialize<'de> for WallSelection {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = WallSelection;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("true, false or a list of wall names")
            }
            fn visit_bool<E: de::Error>(self, v: bool) -> Result<WallSelection, E> {
                Ok(WallSelection::All(v))
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<WallSelection, A::Error> {
                let mut names = Vec::new();
                while let Some(n) = seq.next_element::<String>()? {
                    names.push(n);
                }
                Ok(WallSelection::Names(names))
            }
        }
        d.deserialize_any(V)
    }
}

/// Which particles to write.
#[derive(Clone, Debug, PartialEq)]
pub enum ParticleSelection {
    /// `"all"`.
    All,
    /// Body ids: `[[body]]` entries count from 0 in file order, then each pour's particles.
    Ids(Vec<u32>),
}

impl<'de> Deserialize<'de> for ParticleSelection {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = ParticleSelection;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a list of body ids or \"all\"")
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<ParticleSelection, E> {
                if v == "all" {
                    Ok(ParticleSelection::All)
                } else {
                    Err(E::invalid_value(de::Unexpected::Str(v), &self))
                }
            }
            fn visit_seq<A: SeqAccess<'de>>(
                self,
                mut seq: A,
            ) -> Result<ParticleSelection, A::Error> {
                let mut ids = Vec::new();
                while let Some(n) = seq.next_element::<u32>()? {
                    ids.push(n);
                }
                Ok(ParticleSelection::Ids(ids))
            }
        }
        d.deserialize_any(V)
    }
}

/// `[output]`.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputEntry {
    /// Sample every this many steps (default 100; exclusive with `interval`).
    #[serde(default)]
    pub every: Option<u64>,
    /// Sample every this much simulated time [s].
    #[serde(default)]
    pub interval: Option<Quantity>,
    /// `walls.csv`: `true` (all, the default), `false`, or a list of names.
    #[serde(default)]
    pub walls: Option<WallSelection>,
    /// `particles.csv`: a list of body ids or `"all"` (default none).
    #[serde(default)]
    pub particles: Option<ParticleSelection>,
    /// `energy.csv` (default true).
    #[serde(default)]
    pub energy: Option<bool>,
    /// `contacts.csv` (default true).
    #[serde(default)]
    pub contacts: Option<bool>,
    /// `final.csv`: every body at the end of the run (default false).
    #[serde(default, rename = "final")]
    pub final_state: Option<bool>,
    /// Whether samples are also taken while pours settle (default true).
    #[serde(default)]
    pub settling: Option<bool>,
}

/// A parsed scene file and its source.
#[derive(Clone, Debug)]
pub struct ParsedScene {
    /// The scene as written.
    pub file: SceneFile,
    /// Where it came from.
    pub source: Source,
}

/// Parses scene text; `name` is how errors name the file.
pub fn parse(name: &str, text: &str) -> Result<ParsedScene, InputError> {
    let (file, source) = parse_toml::<SceneFile>(name, text)?;
    Ok(ParsedScene { file, source })
}

/// Reads and parses a scene file.
pub fn read(path: &std::path::Path) -> Result<ParsedScene, ReadError> {
    let text = std::fs::read_to_string(path).map_err(|e| ReadError::Io {
        file: path.display().to_string(),
        error: e.to_string(),
    })?;
    parse(&path.display().to_string(), &text).map_err(ReadError::Scene)
}

/// Why a scene file could not be read.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum ReadError {
    /// The file could not be read.
    #[error("{file}: {error}")]
    Io {
        /// The file.
        file: String,
        /// The system's message.
        error: String,
    },
    /// The file is not a valid scene.
    #[error(transparent)]
    Scene(#[from] InputError),
}

#[cfg(test)]
mod tests {
    //! Good and bad scene files. The fixtures under `tests/fixtures/scenes/` each pin the exact
    //! message a user sees: a bad file starts with a comment line `# error: <message>`, the
    //! message of `granlab sim tests/fixtures/scenes/<file>` run in the repository root.
    use super::*;

    const FIXTURES: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/scenes");

    fn scene(text: &str) -> Result<ParsedScene, InputError> {
        parse("t.toml", text)
    }

    fn err(text: &str) -> String {
        scene(text).unwrap_err().to_string()
    }

    #[test]
    fn syntax_errors_give_line_and_column() {
        let e = scene("[simulation]\nduration = 1\n[wall\n").unwrap_err();
        assert_eq!(e.location.map(|l| l.0), Some(3));
        assert!(e.to_string().starts_with("t.toml:3:"), "{e}");
        assert!(e.message.starts_with("TOML syntax error: "), "{e}");
    }

    #[test]
    fn unknown_keys_list_the_allowed_ones() {
        assert_eq!(
            err("[simulation]\nduration = 1\ndtt = 3\n"),
            "t.toml:3:1: simulation.dtt: unknown key; allowed keys: duration, dt, \
             rayleigh_fraction, gravity, skin, threads, seed, max_overlap, viscous_damping"
        );
        // A key that happens to end its table's name ("n" in "simulation").
        assert!(err("[simulation]\nduration = 1\nn = 2\n")
            .starts_with("t.toml:3:1: simulation.n: unknown key"));
        assert_eq!(
            err("sim = 1\n[simulation]\nduration = 1\n"),
            "t.toml:1:1: sim: unknown key; allowed keys: title, simulation, material, shape, \
             wall, body, pour, output"
        );
    }

    #[test]
    fn errors_inside_arrays_of_tables_name_the_entry() {
        let text = "[simulation]\nduration = 1\n[[wall]]\nname = \"a\"\nkind = \"plane\"\n\
                    material = \"m\"\n[[wall]]\nname = \"b\"\nkind = \"plan\"\nmaterial = \"m\"\n";
        assert_eq!(
            err(text),
            "t.toml:9:8: wall[1].kind = \"plan\": unknown value; allowed values: plane, disk, \
             cylinder, half_cylinder"
        );
        let text = "[simulation]\nduration = 1\n[[wall]]\nname = \"a\"\nkind = \"plane\"\n\
                    material = \"m\"\nmotion = { kind = \"sine\", frequncy = 3 }\n";
        assert_eq!(
            err(text),
            "t.toml:7:27: wall[0].motion.frequncy: unknown key; allowed keys: kind, velocity, \
             amplitude, frequency, phase, start, duration"
        );
        let text = "[simulation]\nduration = 1\n[[wall]]\nkind = \"plane\"\nmaterial = \"m\"\n";
        assert_eq!(
            err(text),
            "t.toml:3:1: wall[0].name: missing; this key is required"
        );
    }

    #[test]
    fn type_errors_say_what_was_expected() {
        assert_eq!(
            err("[simulation]\nduration = true\n"),
            "t.toml:2:12: simulation.duration = true: expected a number (SI) or a string with a \
             unit such as \"1.3 mm\", found boolean `true`"
        );
        assert_eq!(
            err("[simulation]\nduration = 1\nthreads = -2\n"),
            "t.toml:3:11: simulation.threads = -2: expected a non-negative integer, found \
             integer `-2`"
        );
        assert_eq!(
            err("[simulation]\nduration = 1\ngravity = [0, -9.81]\n"),
            "t.toml:3:11: simulation.gravity = [0, -9.81]: a vector needs 3 components, found 2"
        );
    }

    /// Every fixture: a good one builds; a bad one fails with exactly the message in its
    /// first line.
    #[test]
    fn fixtures_pin_their_messages() {
        let mut seen = 0;
        let mut entries: Vec<_> = std::fs::read_dir(FIXTURES)
            .expect("fixture folder")
            .map(|e| e.expect("entry").path())
            .filter(|p| p.extension().is_some_and(|x| x == "toml"))
            .collect();
        entries.sort();
        for path in entries {
            let text = std::fs::read_to_string(&path).unwrap();
            let name = path.file_name().unwrap().to_string_lossy().to_string();
            // As a user in the repository root would name it.
            let shown = format!("tests/fixtures/scenes/{name}");
            let result = parse(&shown, &text).and_then(|p| {
                crate::scene::build::build(&p, &crate::scene::build::BuildOptions::default())
                    .map(|_| ())
            });
            let first = text.lines().next().unwrap_or("");
            if let Some(expected) = first.strip_prefix("# error: ") {
                let got = result
                    .expect_err(&format!("{name} should fail"))
                    .to_string();
                assert_eq!(got, expected, "{name}");
            } else {
                assert!(
                    name.starts_with("good-"),
                    "{name}: a bad fixture needs '# error: '"
                );
                result.unwrap_or_else(|e| panic!("{name}: {e}"));
            }
            seen += 1;
        }
        assert!(seen >= 10, "only {seen} fixtures");
    }

    /// The shipped scenes parse and build.
    #[test]
    fn shipped_scenes_build() {
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes");
        let mut n = 0;
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|x| x == "toml") {
                let p = read(&path).unwrap_or_else(|e| panic!("{e}"));
                crate::scene::build::build(&p, &crate::scene::build::BuildOptions::default())
                    .unwrap_or_else(|e| panic!("{e}"));
                n += 1;
            }
        }
        assert!(n >= 3);
    }
}
