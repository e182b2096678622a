//! From a parsed scene file to a runnable [`Scene`]: units converted to SI, ranges, the keys
//! that apply to each `kind` and the names that entries refer to checked, the world built
//! (materials, templates, walls, placed bodies), pours and wall motions scheduled, the time
//! step fixed.
//!
//! Every check reports through [`Source::error`], so that the message names the file, the
//! line, the key path, the value as written and what is allowed. Checks that only advise
//! (a time step above the Rayleigh time) become [`Scene::warnings`].
//!
//! The time step is fixed here, once, for the whole run: `simulation.dt`, or
//! `simulation.rayleigh_fraction` (default 0.2) times the smallest Rayleigh time over every
//! (shape, material) pair that a body or a pour uses, so that it does not change when a pour
//! adds particles. Each (shape, material) pair used becomes one body template (the density,
//! and so the mass, comes from the material, unless the shape sets `mass`).

use std::collections::BTreeMap;

use crate::dem::pour::{CylinderRegion, PourParams, SettleParams};
use crate::dem::timestep::rayleigh_time;
use crate::dem::{
    BodyId, BodyState, BodyTemplate, Material, MaterialId, Pipeline, Shape, SphereSpec, TemplateId,
    Wall, WallId, WallMotion, WallShape, World, WorldParams,
};
use crate::math::{rotation_about, Real, Rotation, Vector};
use crate::units::Dimension;

use super::file::{
    InputError, MotionEntry, MotionKind, OrientationEntry, ParsedScene, ParticleSelection,
    PourEntry, Quantity, ShapeEntry, ShapeKind, Source, VectorQuantity, WallEntry, WallKind,
    WallSelection,
};
pub use super::plan::{
    OutputPlan, ParticlePlan, PourStage, Sampling, Scene, SettleStage, WallAction, WallEvent,
};

/// Options that the command line may override.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BuildOptions {
    /// Worker threads (0: one per core); `None`: the scene's `simulation.threads`
    /// (default: `None`).
    pub threads: Option<usize>,
}

/// Builds the runnable scene.
pub fn build(parsed: &ParsedScene, options: &BuildOptions) -> Result<Scene, InputError> {
    let src = &parsed.source;
    let f = &parsed.file;
    let sim = &f.simulation;
    let mut warnings = Vec::new();

    // [simulation]
    let at = At::new(src, "simulation");
    let duration = at.q(
        "duration",
        &sim.duration,
        Dimension::Time,
        Allowed::NonNegative,
    )?;
    let mut params = WorldParams::default();
    if let Some(g) = &sim.gravity {
        params.gravity = at.v("gravity", g, Dimension::Acceleration)?;
    }
    let dt = match (&sim.dt, sim.rayleigh_fraction) {
        (Some(_), Some(_)) => {
            return Err(at.err(
                "rayleigh_fraction",
                "set either simulation.dt or simulation.rayleigh_fraction, not both",
            ))
        }
        (Some(dt), None) => Some(at.q("dt", dt, Dimension::Time, Allowed::Positive)?),
        (None, Some(fr)) => {
            params.rayleigh_fraction = at.number("rayleigh_fraction", fr, Allowed::Positive)?;
            None
        }
        (None, None) => None,
    };
    params.skin = at.q_or("skin", &sim.skin, Dimension::Length, Allowed::Positive, 0.0)?;
    if let Some(m) = sim.max_overlap {
        if !(m > 0.0 && m <= 1.0) {
            return Err(at.err("max_overlap", "outside the allowed range (0, 1]"));
        }
        params.max_overlap = m;
    }
    let viscous_damping = at.q_or(
        "viscous_damping",
        &sim.viscous_damping,
        Dimension::Frequency,
        Allowed::NonNegative,
        0.0,
    )?;
    params.viscous_damping = viscous_damping;
    let seed = sim.seed.unwrap_or(1);
    let mut world = World::new(params);

    // [[material]]
    let mut names = BTreeMap::new();
    let mut materials = BTreeMap::new();
    for (i, m) in f.material.iter().enumerate() {
        let at = At::new(src, &format!("material[{i}]"));
        at.name(&m.name, &mut names)?;
        let material = Material {
            name: m.name.clone(),
            young: at.q("young", &m.young, Dimension::Pressure, Allowed::Any)?,
            poisson: m.poisson,
            density: at.q("density", &m.density, Dimension::Density, Allowed::Any)?,
            friction: m.friction,
            restitution: m.restitution,
        };
        let id = world
            .add_material(material)
            .map_err(|e| at.err(e.field, format!("outside the allowed range {}", e.allowed)))?;
        materials.insert(m.name.clone(), id);
    }

    // [[shape]]
    let mut names = BTreeMap::new();
    let mut shapes = BTreeMap::new();
    let mut shape_list = Vec::new();
    for (i, s) in f.shape.iter().enumerate() {
        let at = At::new(src, &format!("shape[{i}]"));
        at.name(&s.name, &mut names)?;
        shapes.insert(s.name.clone(), i);
        shape_list.push(shape(&at, s)?);
    }
    // One template per (shape, material) pair used, in order of first use.
    let mut templates: BTreeMap<(usize, MaterialId), TemplateId> = BTreeMap::new();
    let mut used = Vec::new();
    let mut template_for = |world: &mut World, shape: usize, material: MaterialId| {
        let id = *templates.entry((shape, material)).or_insert_with(|| {
            let (s, mass) = &shape_list[shape];
            let density = world.materials.get(material).density;
            world.add_template(BodyTemplate::with_mass(s, density, *mass))
        });
        used.push((id, material));
        id
    };

    // [[wall]]
    let mut names = BTreeMap::new();
    let mut walls = BTreeMap::new();
    let mut schedule = Vec::new();
    for (i, w) in f.wall.iter().enumerate() {
        let at = At::new(src, &format!("wall[{i}]"));
        at.name(&w.name, &mut names)?;
        let material = at.lookup("material", "material", &w.material, &materials)?;
        let (shape, origin) = wall_shape(&at, w)?;
        let mut wall = Wall::new(&w.name, shape, material, origin);
        wall.pinned = w.pinned.unwrap_or(false);
        let id = world.add_wall(wall);
        walls.insert(w.name.clone(), id);
        if let Some(m) = &w.motion {
            motion(&at.child("motion"), m, id, &mut schedule)?;
        }
        if let Some(q) = &w.remove_at {
            let t = at.q("remove_at", q, Dimension::Time, Allowed::NonNegative)?;
            schedule.push(WallEvent {
                at: t,
                wall: id,
                action: WallAction::Remove,
            });
        }
    }
    // By time; the sort is stable, so at equal times the file's order holds.
    schedule.sort_by(|a, b| a.at.total_cmp(&b.at));

    // [[body]]
    for (i, b) in f.body.iter().enumerate() {
        let at = At::new(src, &format!("body[{i}]"));
        let shape = at.lookup("shape", "shape", &b.shape, &shapes)?;
        let material = at.lookup("material", "material", &b.material, &materials)?;
        let template = template_for(&mut world, shape, material);
        let state = BodyState {
            position: at.v("position", &b.position, Dimension::Length)?,
            velocity: at.v_or("velocity", &b.velocity, Dimension::Velocity)?,
            angular_velocity: at.v_or(
                "angular_velocity",
                &b.angular_velocity,
                Dimension::AngularVelocity,
            )?,
            orientation: match &b.orientation {
                Some(o) => orientation(&at.child("orientation"), o)?,
                None => Rotation::identity(),
            },
        };
        world.add_body(template, material, state);
    }

    // [[pour]]
    let mut pours = Vec::new();
    for (i, p) in f.pour.iter().enumerate() {
        let at = At::new(src, &format!("pour[{i}]"));
        let shape = at.lookup("shape", "shape", &p.shape, &shapes)?;
        let material = at.lookup("material", "material", &p.material, &materials)?;
        let template = template_for(&mut world, shape, material);
        let (region, params, settle) = pour(&at, p, seed.wrapping_add(i as u64))?;
        pours.push(PourStage {
            index: i,
            template,
            material,
            region,
            params,
            settle,
        });
    }

    // The time step.
    let mut t_r = Real::INFINITY;
    let mut smallest = None;
    for &(template, material) in &used {
        let t = &world.templates[template.0 as usize];
        let m = world.materials.get(material);
        let tr = rayleigh_time(t.min_radius(), m);
        if tr < t_r {
            t_r = tr;
            smallest = Some((t.name.clone(), m.name.clone()));
        }
    }
    let at = At::new(src, "simulation");
    world.params.dt = match (dt, &smallest) {
        (Some(dt), Some((shape, material))) if dt > t_r => {
            let advice = format!(
                "larger than the Rayleigh time {t_r:.3e} s of the smallest sphere (shape \
                 '{shape}', material '{material}'); the run is likely to blow up; 0.2 of it \
                 is {:.3e} s",
                0.2 * t_r
            );
            warnings.push(at.err("dt", advice).to_string());
            dt
        }
        (Some(dt), _) => dt,
        (None, None) => {
            return Err(at.err(
                "dt",
                "missing; a scene without particles has no Rayleigh time, so it needs dt",
            ))
        }
        (None, Some(_)) => world.params.rayleigh_fraction * t_r,
    };

    let bodies = world.bodies.len() + pours.iter().map(|p| p.params.count).sum::<usize>();
    let output = output(src, parsed, &walls, bodies)?;
    let threads = options.threads.or(sim.threads).unwrap_or(0);
    Ok(Scene {
        title: f.title.clone(),
        file: src.name.clone(),
        text: src.text.clone(),
        world,
        pipeline: Pipeline::new(threads),
        pours,
        schedule,
        duration,
        viscous_damping,
        rayleigh_time: t_r,
        output,
        warnings,
    })
}

/// Which values a quantity may take.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Allowed {
    Any,
    Positive,
    NonNegative,
}

/// One entry of the file (`simulation`, `wall[2]`, `wall[2].motion`): converts its keys,
/// and names them in errors.
struct At<'a> {
    src: &'a Source,
    path: String,
}

impl<'a> At<'a> {
    fn new(src: &'a Source, path: &str) -> At<'a> {
        At {
            src,
            path: path.to_string(),
        }
    }

    fn child(&self, key: &str) -> At<'a> {
        At {
            src: self.src,
            path: self.key(key),
        }
    }

    fn key(&self, key: &str) -> String {
        if key.is_empty() {
            self.path.clone()
        } else {
            format!("{}.{key}", self.path)
        }
    }

    fn err(&self, key: &str, message: impl Into<String>) -> InputError {
        self.src.error(&self.key(key), message)
    }

    /// A dimensionless number checked against `allowed`.
    fn number(&self, key: &str, x: Real, allowed: Allowed) -> Result<Real, InputError> {
        self.check(key, x, allowed, "")
    }

    fn check(&self, key: &str, x: Real, allowed: Allowed, unit: &str) -> Result<Real, InputError> {
        let range = match allowed {
            Allowed::Positive if x.is_nan() || x <= 0.0 => "(0, inf)",
            Allowed::NonNegative if x.is_nan() || x < 0.0 => "[0, inf)",
            _ if !x.is_finite() => return Err(self.err(key, "not a finite number")),
            _ => return Ok(x),
        };
        let unit = if unit.is_empty() {
            String::new()
        } else {
            format!(" {unit}")
        };
        Err(self.err(key, format!("outside the allowed range {range}{unit}")))
    }

    fn q(
        &self,
        key: &str,
        q: &Quantity,
        dim: Dimension,
        allowed: Allowed,
    ) -> Result<Real, InputError> {
        let x = q.to_si(dim).map_err(|e| self.err(key, e.to_string()))?;
        self.check(key, x, allowed, dim.si_unit())
    }

    fn q_or(
        &self,
        key: &str,
        q: &Option<Quantity>,
        dim: Dimension,
        allowed: Allowed,
        default: Real,
    ) -> Result<Real, InputError> {
        q.as_ref()
            .map_or(Ok(default), |q| self.q(key, q, dim, allowed))
    }

    fn v(&self, key: &str, v: &VectorQuantity, dim: Dimension) -> Result<Vector, InputError> {
        v.to_si(dim).map_err(|e| self.err(key, e.to_string()))
    }

    /// An optional vector, zero by default.
    fn v_or(
        &self,
        key: &str,
        v: &Option<VectorQuantity>,
        dim: Dimension,
    ) -> Result<Vector, InputError> {
        v.as_ref()
            .map_or(Ok(Vector::zeros()), |v| self.v(key, v, dim))
    }

    /// A required direction (presence checked by [`At::keys`]), normalised.
    fn dir(&self, key: &str, v: &Option<[Real; 3]>) -> Result<Vector, InputError> {
        let v = v.expect("presence checked");
        let d = Vector::new(v[0], v[1], v[2]);
        let n = d.norm();
        if !(n.is_finite() && n > 0.0) {
            return Err(self.err(key, "a direction needs a finite, non-zero length"));
        }
        Ok(d / n)
    }

    fn at_least_one<T: Into<u64> + Copy>(&self, key: &str, n: T) -> Result<T, InputError> {
        if n.into() == 0 {
            return Err(self.err(key, "outside the allowed range [1, inf)"));
        }
        Ok(n)
    }

    /// Checks the entry's `name`: allowed characters (names become CSV columns), unique.
    fn name(&self, name: &str, seen: &mut BTreeMap<String, String>) -> Result<(), InputError> {
        let ok = |c: char| c.is_ascii_alphanumeric() || c == '_' || c == '-';
        if name.is_empty() || !name.chars().all(ok) {
            return Err(self.err("name", "names may use only letters, digits, '_' and '-'"));
        }
        if let Some(first) = seen.insert(name.to_string(), self.key("name")) {
            return Err(self.err("name", format!("duplicate name (also {first})")));
        }
        Ok(())
    }

    /// The keys that depend on `kind`: every one set must be in `takes`, every one in `needs`
    /// must be set. `what` names the kind ("a plane wall").
    fn keys(
        &self,
        what: &str,
        set: &[(&str, bool)],
        takes: &[&str],
        needs: &[&str],
    ) -> Result<(), InputError> {
        if let Some((key, _)) = set.iter().find(|(k, s)| *s && !takes.contains(k)) {
            let message = format!("not used by {what}; {what} takes: {}", takes.join(", "));
            return Err(self.err(key, message));
        }
        if let Some(key) = needs
            .iter()
            .find(|k| !set.iter().any(|(n, s)| n == *k && *s))
        {
            return Err(self.err(key, format!("missing; {what} needs: {}", needs.join(", "))));
        }
        Ok(())
    }

    /// Looks up a name that `key` refers to.
    fn lookup<T: Copy>(
        &self,
        key: &str,
        kind: &str,
        name: &str,
        table: &BTreeMap<String, T>,
    ) -> Result<T, InputError> {
        table.get(name).copied().ok_or_else(|| {
            let names: Vec<&str> = table.keys().map(String::as_str).collect();
            let defined = if names.is_empty() {
                format!("the file defines no [[{kind}]]")
            } else {
                format!("defined: {}", names.join(", "))
            };
            self.err(key, format!("no {kind} of this name; {defined}"))
        })
    }
}

fn shape(at: &At, s: &ShapeEntry) -> Result<(Shape, Option<Real>), InputError> {
    let what = format!("a \"{}\" shape", s.kind.name());
    let set = [
        ("d", s.d.is_some()),
        ("gamma", s.gamma.is_some()),
        ("spheres", s.spheres.is_some()),
        ("mass", s.mass.is_some()),
    ];
    let (takes, needs): (&[&str], &[&str]) = match s.kind {
        ShapeKind::Custom => (&["name", "kind", "spheres", "mass"], &["spheres"]),
        ShapeKind::Zfamily => (&["name", "kind", "d", "gamma", "mass"], &["d", "gamma"]),
        _ => (&["name", "kind", "d", "mass"], &["d"]),
    };
    at.keys(&what, &set, takes, needs)?;
    let d = at.q_or("d", &s.d, Dimension::Length, Allowed::Positive, 0.0)?;
    let mut shape = match s.kind {
        ShapeKind::Z => Shape::z(d),
        ShapeKind::U => Shape::u(d),
        ShapeKind::Z90 => Shape::z90(d),
        ShapeKind::Rod => Shape::rod(d),
        ShapeKind::Sphere => Shape::sphere(d),
        ShapeKind::Zfamily => Shape::z_family(
            d,
            at.q_or("gamma", &s.gamma, Dimension::Angle, Allowed::Any, 0.0)?,
        ),
        ShapeKind::Custom => {
            let list = s.spheres.as_deref().unwrap_or_default();
            let mut spheres = Vec::with_capacity(list.len());
            for (k, e) in list.iter().enumerate() {
                let sp = at.child(&format!("spheres[{k}]"));
                let centre = sp.v("centre", &e.centre, Dimension::Length)?;
                let radius = sp.q("radius", &e.radius, Dimension::Length, Allowed::Positive)?;
                spheres.push(SphereSpec::new(centre, radius));
            }
            Shape::custom(&s.name, spheres).map_err(|e| at.err("spheres", e.to_string()))?
        }
    };
    shape.name = s.name.clone();
    let mass = match &s.mass {
        Some(m) => Some(at.q("mass", m, Dimension::Mass, Allowed::Positive)?),
        None => None,
    };
    Ok((shape, mass))
}

fn wall_shape(at: &At, w: &WallEntry) -> Result<(WallShape, Vector), InputError> {
    let what = format!("a {} wall", w.kind.name());
    let set = [
        ("normal", w.normal.is_some()),
        ("axis", w.axis.is_some()),
        ("radius", w.radius.is_some()),
        ("inside", w.inside.is_some()),
        ("length", w.length.is_some()),
        ("side", w.side.is_some()),
    ];
    let (own, needs): (&[&str], &[&str]) = match w.kind {
        WallKind::Plane => (&["normal"], &["normal"]),
        WallKind::Disk => (&["normal", "radius"], &["normal", "radius"]),
        WallKind::Cylinder => (&["axis", "radius", "inside", "length"], &["axis", "radius"]),
        WallKind::HalfCylinder => (&["axis", "radius", "side"], &["axis", "radius", "side"]),
    };
    let common = (
        ["name", "kind", "material", "point"],
        ["pinned", "motion", "remove_at"],
    );
    let takes: Vec<&str> = common
        .0
        .iter()
        .chain(own)
        .chain(&common.1)
        .copied()
        .collect();
    at.keys(&what, &set, &takes, needs)?;
    let origin = at.v_or("point", &w.point, Dimension::Length)?;
    let radius = || {
        at.q_or(
            "radius",
            &w.radius,
            Dimension::Length,
            Allowed::Positive,
            0.0,
        )
    };
    let shape = match w.kind {
        WallKind::Plane => WallShape::Plane {
            normal: at.dir("normal", &w.normal)?,
        },
        WallKind::Disk => WallShape::Disk {
            normal: at.dir("normal", &w.normal)?,
            radius: radius()?,
        },
        WallKind::Cylinder => WallShape::Cylinder {
            axis: at.dir("axis", &w.axis)?,
            radius: radius()?,
            inside: w.inside.unwrap_or(true),
            half_length: match &w.length {
                Some(l) => Some(0.5 * at.q("length", l, Dimension::Length, Allowed::Positive)?),
                None => None,
            },
        },
        WallKind::HalfCylinder => {
            let axis = at.dir("axis", &w.axis)?;
            let side = at.dir("side", &w.side)?;
            let across = side - axis * side.dot(&axis);
            if across.norm() < 1e-6 {
                return Err(at.err("side", "parallel to the axis; it must point across it"));
            }
            WallShape::HalfCylinder {
                axis,
                radius: radius()?,
                side: across.normalize(),
            }
        }
    };
    Ok((shape, origin))
}

fn motion(
    at: &At,
    m: &MotionEntry,
    wall: WallId,
    schedule: &mut Vec<WallEvent>,
) -> Result<(), InputError> {
    let what = format!("a \"{}\" motion", m.kind.name());
    let set = [
        ("velocity", m.velocity.is_some()),
        ("amplitude", m.amplitude.is_some()),
        ("frequency", m.frequency.is_some()),
        ("phase", m.phase.is_some()),
        ("start", m.start.is_some()),
        ("duration", m.duration.is_some()),
    ];
    let (takes, needs): (&[&str], &[&str]) = match m.kind {
        MotionKind::Fixed => (&["kind"], &[]),
        MotionKind::Velocity => (&["kind", "velocity", "start", "duration"], &["velocity"]),
        MotionKind::Sine => (
            &[
                "kind",
                "amplitude",
                "frequency",
                "phase",
                "start",
                "duration",
            ],
            &["amplitude", "frequency"],
        ),
    };
    at.keys(&what, &set, takes, needs)?;
    let start = at.q_or(
        "start",
        &m.start,
        Dimension::Time,
        Allowed::NonNegative,
        0.0,
    )?;
    let motion = match m.kind {
        MotionKind::Fixed => return Ok(()),
        MotionKind::Velocity => {
            WallMotion::Velocity(at.v_or("velocity", &m.velocity, Dimension::Velocity)?)
        }
        MotionKind::Sine => WallMotion::Sine {
            amplitude: at.v_or("amplitude", &m.amplitude, Dimension::Length)?,
            frequency: at.q_or(
                "frequency",
                &m.frequency,
                Dimension::Frequency,
                Allowed::Positive,
                0.0,
            )?,
            phase: at.q_or("phase", &m.phase, Dimension::Angle, Allowed::Any, 0.0)?,
            // Referred to the moment the motion starts, when it starts (see super::run).
            t0: 0.0,
        },
    };
    schedule.push(WallEvent {
        at: start,
        wall,
        action: WallAction::Move(motion),
    });
    if let Some(q) = &m.duration {
        let d = at.q("duration", q, Dimension::Time, Allowed::Positive)?;
        schedule.push(WallEvent {
            at: start + d,
            wall,
            action: WallAction::Stop,
        });
    }
    Ok(())
}

fn orientation(at: &At, o: &OrientationEntry) -> Result<Rotation, InputError> {
    match (&o.axis, &o.angle, &o.quaternion) {
        (Some(_), Some(angle), None) => {
            let angle = at.q("angle", angle, Dimension::Angle, Allowed::Any)?;
            Ok(rotation_about(at.dir("axis", &o.axis)?, angle))
        }
        (None, None, Some(q)) => {
            let quat = nalgebra::Quaternion::new(q[0], q[1], q[2], q[3]);
            let n = quat.norm();
            if !(n.is_finite() && n > 0.0) {
                return Err(at.err("quaternion", "a quaternion needs a finite, non-zero length"));
            }
            Ok(Rotation::from_quaternion(quat / n))
        }
        (Some(_), None, None) => Err(at.err("angle", "missing; an axis needs an angle")),
        (None, Some(_), None) => Err(at.err("axis", "missing; an angle needs an axis")),
        (None, None, None) => Err(at.err("", "give either axis and angle, or quaternion")),
        _ => Err(at.err(
            "quaternion",
            "give either axis and angle, or quaternion, not both",
        )),
    }
}

fn pour(
    at: &At,
    p: &PourEntry,
    default_seed: u64,
) -> Result<(CylinderRegion, PourParams, Option<SettleStage>), InputError> {
    at.at_least_one("count", p.count as u64)?;
    let r = at.child("region");
    let region = CylinderRegion {
        base: r.v_or("base", &p.region.base, Dimension::Length)?,
        radius: r.q(
            "radius",
            &p.region.radius,
            Dimension::Length,
            Allowed::Positive,
        )?,
        height: r.q(
            "height",
            &p.region.height,
            Dimension::Length,
            Allowed::Positive,
        )?,
    };
    let mut params = PourParams::new(p.count, p.seed.unwrap_or(default_seed));
    if let Some(q) = &p.max_tilt {
        params.max_tilt = Some(at.q("max_tilt", q, Dimension::Angle, Allowed::NonNegative)?);
    }
    if let Some(c) = p.clearance {
        params.clearance = at.number("clearance", c, Allowed::NonNegative)?;
    }
    params.velocity = at.v_or("velocity", &p.velocity, Dimension::Velocity)?;
    let Some(s) = &p.settle else {
        return Ok((region, params, None));
    };
    let at = at.child("settle");
    let d = SettleParams::default();
    let (energy, time, rate) = (Dimension::Energy, Dimension::Time, Dimension::Frequency);
    let settle = SettleParams {
        kinetic_energy_per_body: at.q_or(
            "ke_per_body",
            &s.ke_per_body,
            energy,
            Allowed::Positive,
            d.kinetic_energy_per_body,
        )?,
        min_time: at.q_or(
            "min_time",
            &s.min_time,
            time,
            Allowed::NonNegative,
            d.min_time,
        )?,
        max_time: at.q_or("max_time", &s.max_time, time, Allowed::Positive, d.max_time)?,
        check_every: at.at_least_one("check_every", s.check_every.unwrap_or(d.check_every))?,
    };
    if settle.min_time > settle.max_time {
        return Err(at.err("min_time", "larger than max_time"));
    }
    let damping = at.q_or("damping", &s.damping, rate, Allowed::NonNegative, 0.0)?;
    Ok((
        region,
        params,
        Some(SettleStage {
            params: settle,
            damping,
        }),
    ))
}

fn output(
    src: &Source,
    parsed: &ParsedScene,
    walls: &BTreeMap<String, WallId>,
    bodies: usize,
) -> Result<OutputPlan, InputError> {
    let at = At::new(src, "output");
    let o = parsed.file.output.clone().unwrap_or_default();
    let sampling = match (o.every, &o.interval) {
        (Some(_), Some(_)) => {
            return Err(at.err(
                "interval",
                "set either output.every or output.interval, not both",
            ))
        }
        (Some(n), None) => Sampling::Steps(at.at_least_one("every", n)?),
        (None, Some(q)) => {
            Sampling::Interval(at.q("interval", q, Dimension::Time, Allowed::Positive)?)
        }
        (None, None) => Sampling::Steps(100),
    };
    let wall_ids = match o.walls.unwrap_or(WallSelection::All(true)) {
        WallSelection::All(all) => {
            let mut ids: Vec<WallId> = if all {
                walls.values().copied().collect()
            } else {
                Vec::new()
            };
            ids.sort();
            ids
        }
        WallSelection::Names(list) => {
            let mut ids = Vec::new();
            for (k, n) in list.iter().enumerate() {
                ids.push(at.lookup(&format!("walls[{k}]"), "wall", n, walls)?);
            }
            ids
        }
    };
    let particles = match o.particles {
        None => ParticlePlan::None,
        Some(ParticleSelection::All) => ParticlePlan::All,
        Some(ParticleSelection::Ids(list)) => {
            if let Some(k) = list.iter().position(|&id| id as usize >= bodies) {
                let range = match bodies {
                    0 => "the scene has no bodies".to_string(),
                    1 => "the scene has 1 body, id 0".to_string(),
                    n => format!("the scene has {n} bodies, ids 0 to {}", n - 1),
                };
                let message = format!(
                    "no such body; {range} ([[body]] entries count first, then each pour's \
                     particles)"
                );
                return Err(at.err(&format!("particles[{k}]"), message));
            }
            ParticlePlan::Ids(list.into_iter().map(BodyId).collect())
        }
    };
    Ok(OutputPlan {
        sampling,
        walls: wall_ids,
        particles,
        energy: o.energy.unwrap_or(true),
        contacts: o.contacts.unwrap_or(true),
        final_state: o.final_state.unwrap_or(false),
        settling: o.settling.unwrap_or(true),
    })
}
