//! Recording a bench: the [`BenchObserver`] that writes every command, reply, telemetry
//! sample, event and rate change to a [`Recorder`] (one MCAP file, see [`crate::record`]),
//! the run's description (version, rig, instrument definitions) as its metadata and
//! attachments, and the DEM's statistics and snapshots as they are recorded
//! (`/dem/stats`, `/dem/particles`, `/dem/bodies`, `/dem/walls`, `/dem/contacts`).

use std::collections::BTreeMap;

use crate::dem::{contact_list, ContactPartner, WallShape, World};
use crate::math::Real;
use crate::record::{
    Attachment, ContactSnapshot, InstrumentInfo, ParticleSnapshot, RecordError, RecordOptions,
    Recorder, RunInfo, StatsRecord, TemplateSnapshot, WallSnapshot,
};
use crate::twin::TwinEvent;

use super::bench::{Bench, BenchObserver, InstrumentId, RequestId};

/// The recorder's view of an instrument called `name` with `definition`: its telemetry
/// channels with their units, at `rate` [Hz].
pub fn instrument_info(
    name: &str,
    definition: &crate::twin::InstrumentDefinition,
    rate: Real,
) -> InstrumentInfo {
    InstrumentInfo {
        name: name.to_string(),
        channels: definition
            .telemetry
            .channels
            .iter()
            .map(|c| (c.name.clone(), c.unit.clone()))
            .collect(),
        rate,
    }
}

/// A definition file as a recording's attachment, `instruments/<twin>.toml`.
pub fn definition_attachment(definition: &crate::twin::InstrumentDefinition) -> Attachment {
    Attachment {
        name: format!("instruments/{}.toml", definition.twin),
        media_type: "application/toml".into(),
        data: definition.text.clone().into_bytes(),
    }
}

/// The recorder's view of each instrument on `bench`: names, channels with units, rates.
pub fn instruments(bench: &Bench) -> Vec<InstrumentInfo> {
    bench
        .names()
        .iter()
        .enumerate()
        .map(|(k, name)| {
            let twin = bench.device(InstrumentId(k)).twin();
            instrument_info(name, twin.definition(), twin.sample_rate())
        })
        .collect()
}

/// The run's description: a `run` metadata record (`extra` plus the granlab version and the
/// DEM time step) and each instrument's definition file as an attachment
/// (`instruments/<twin>.toml`).
pub fn run_info(bench: &Bench, extra: &[(&str, String)]) -> RunInfo {
    let mut run = BTreeMap::new();
    run.insert("granlab".to_string(), env!("CARGO_PKG_VERSION").to_string());
    run.insert("dt".to_string(), format!("{}", bench.world.dt()));
    run.insert("control_dt".to_string(), format!("{}", bench.control_dt()));
    for (k, v) in extra {
        run.insert(k.to_string(), v.clone());
    }
    let attachments = (0..bench.names().len())
        .map(|k| definition_attachment(bench.device(InstrumentId(k)).twin().definition()))
        .collect();
    RunInfo {
        metadata: vec![("run".to_string(), run)],
        attachments,
    }
}

/// A rate in simulation time, for what is recorded periodically (`/dem/stats`, snapshots):
/// due at the start, then every `1 / rate`; never for a rate of 0.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Every {
    period: Real,
    next: Real,
}

impl Every {
    /// `rate` [Hz of simulation time] from `t0` [s].
    pub fn new(rate: Real, t0: Real) -> Every {
        Every {
            period: if rate > 0.0 { 1.0 / rate } else { 0.0 },
            next: t0,
        }
    }

    /// Whether a point of the grid fell due by `t` [s] (to within `half` a step); if so,
    /// the grid moves past every point up to `t`.
    pub fn due(&mut self, t: Real, half: Real) -> bool {
        if self.period <= 0.0 || t + half < self.next {
            return false;
        }
        while self.next <= t + half {
            self.next += self.period;
        }
        true
    }
}

/// Opens a recording of `bench`.
pub fn create(
    bench: &Bench,
    options: RecordOptions,
    extra: &[(&str, String)],
) -> Result<Recorder, RecordError> {
    Recorder::create(options, run_info(bench, extra), &instruments(bench))
}

impl BenchObserver for Recorder {
    fn sample(&mut self, instrument: InstrumentId, seq: u64, time: Real, values: &[Real]) {
        Recorder::sample(self, instrument.0, seq, time, values);
    }

    fn event(&mut self, instrument: InstrumentId, event: &TwinEvent) {
        Recorder::event(self, instrument.0, event.time, &event.message);
    }

    fn exchange(
        &mut self,
        instrument: InstrumentId,
        request: RequestId,
        line: &str,
        received: Real,
        answered: Real,
        reply: Option<&str>,
    ) {
        Recorder::command(self, instrument.0, request.0, 0, received, line);
        Recorder::reply(self, instrument.0, request.0, received, answered, reply);
    }

    fn rate(&mut self, instrument: InstrumentId, time: Real, rate: Real) {
        Recorder::rate_changed(self, instrument.0, time, rate);
    }
}

/// The engine's statistics of `world` as it stands: contacts from the last neighbour
/// list, the largest overlap by a scan of the listed pairs and the active walls.
pub fn stats(world: &World) -> StatsRecord {
    let s = &world.spheres;
    let mut max_overlap: Real = 0.0;
    let mut max_fraction: Real = 0.0;
    let mut note = |overlap: Real, r: Real| {
        if overlap > max_overlap {
            max_overlap = overlap;
        }
        if r > 0.0 && overlap / r > max_fraction {
            max_fraction = overlap / r;
        }
    };
    for (i, j, _) in world.contacts.pairs() {
        let (i, j) = (i as usize, j as usize);
        let d = (s.position[i] - s.position[j]).norm();
        note(s.radius[i] + s.radius[j] - d, s.radius[i].min(s.radius[j]));
    }
    for wall in world.walls.walls.iter().filter(|w| w.active) {
        for k in 0..s.len() {
            // The contact test itself: `gap` is only a conservative bound (a mould half
            // gives every sphere beyond its seam a negative one).
            if let Some(touch) = wall.touch(&s.position[k], s.radius[k]) {
                note(touch.delta, s.radius[k]);
            }
        }
    }
    StatsRecord {
        step: world.step,
        dt: world.dt(),
        kinetic_energy: world.kinetic_energy(),
        contacts: world.contacts.touching,
        wall_contacts: world.contacts.wall_touching,
        max_overlap,
        max_overlap_fraction: max_fraction,
        bodies: world.bodies.len() as u64,
        spheres: s.len() as u64,
    }
}

/// A snapshot of `world`'s particles and walls. A flexible particle's beads are one body of
/// the snapshot, its rigid template's, at the pose that best fits its beads
/// ([`World::particle_pose`]); its spheres are the beads where they are.
pub fn snapshot(world: &World) -> ParticleSnapshot {
    let s = &world.spheres;
    let b = &world.bodies;
    let v3 = |v: &crate::math::Vector| [v.x, v.y, v.z];
    let particles = world.particles();
    let owner = world.particle_of_bodies();
    let poses: Vec<_> = particles.iter().map(|p| world.particle_pose(p)).collect();
    // A sphere's index within its particle, from its body's and its index within the body.
    let within = |body: u32, sphere: u32| {
        let p = &particles[owner[body as usize] as usize];
        b.first_sphere[body as usize] - b.first_sphere[p.first] + sphere
    };
    ParticleSnapshot {
        positions: s.position.iter().map(v3).collect(),
        radii: s.radius.clone(),
        body: s.body.iter().map(|&i| owner[i as usize]).collect(),
        body_positions: poses.iter().map(|(c, _)| v3(c)).collect(),
        body_orientations: poses
            .iter()
            .map(|(_, q)| {
                let q = q.quaternion();
                [q.i, q.j, q.k, q.w]
            })
            .collect(),
        walls: world
            .walls
            .walls
            .iter()
            .map(|w| WallSnapshot {
                name: w.name.clone(),
                kind: match w.shape {
                    WallShape::Plane { .. } => "plane",
                    WallShape::HalfCylinder { .. } => "half-cylinder",
                    WallShape::Cylinder { .. } => "cylinder",
                    WallShape::Disk { .. } => "disk",
                }
                .to_string(),
                origin: v3(&w.origin),
                active: w.active,
                force: v3(&w.force),
            })
            .collect(),
        body_template: particles.iter().map(|p| p.template.0).collect(),
        templates: world
            .templates
            .iter()
            .map(|t| TemplateSnapshot {
                name: t.name.clone(),
                spheres: t
                    .spheres
                    .iter()
                    .map(|s| [s.centre.x, s.centre.y, s.centre.z, s.radius])
                    .collect(),
                volume: t.volume,
                mass: t.mass,
            })
            .collect(),
        contacts: contact_list(world)
            .iter()
            .map(|c| {
                let (other, other_sphere) = match c.partner {
                    ContactPartner::Sphere { body, sphere } => {
                        (owner[body as usize], Some(within(body, sphere)))
                    }
                    ContactPartner::Wall { wall } => (wall, None),
                };
                ContactSnapshot {
                    body: owner[c.body as usize],
                    sphere: within(c.body, c.sphere),
                    other,
                    other_sphere,
                    point: v3(&c.point),
                    normal: v3(&c.normal),
                    overlap: c.overlap,
                    normal_force: c.normal_force,
                    tangential_force: v3(&c.tangential_force),
                }
            })
            .collect(),
    }
}
