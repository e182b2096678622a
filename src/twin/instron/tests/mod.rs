//! The Instron twin driven through its front panel in simulation time, on tiny worlds.
//!
//! A local loop follows the lab bench's timing model: at each 1 ms control tick the lines
//! are handed to the [`Device`], held `*OPC?` lines are resumed, then the twin ticks; before
//! every DEM step the twin drives its fixtures, and after each step a sample is taken when
//! one is due at the twin's rate. Errors the frame raises on its own are moved to the
//! device's queue after each tick, as the bench does.
//!
//! Checked: the shipped file loads and round-trips; power-on replies byte for byte; the
//! state machine (unlock, the caution timeout, start only from READY, stop, continue from
//! STOPPED, return) with each refusal's exact error; jogs and their travel check; every
//! end criterion (extension and strain land exactly, load, drop and contact against the
//! closed-form motion of a mass on a wire); limits (load, extension, travel) and the
//! overload protection stopping a jog, each with its error; fixtures and which wall is
//! active; sign conventions; telemetry channel count, units and rate; `*RST`.

use super::*;
use crate::dem::{
    BodyState, BodyTemplate, Material, MaterialId, Pipeline, Shape, Tether, Wall, WallId,
    WallShape, World, WorldParams,
};
use crate::math::{vector, Real, Vector};
use crate::twin::{Device, InstrumentDefinition, Response, TwinEvent};

mod criteria;
mod frame;

/// Sphere radius of the test specimens [m].
pub(super) const R: Real = 2e-3;
/// Crosshead position at power-on [m]: 1 mm above the top of a sphere resting on the floor.
pub(super) const START: Real = 5e-3;
/// Stiffness of the hook's wire [N/m].
pub(super) const WIRE: Real = 100.0;

pub(super) const SHIPPED: &str = include_str!("../../../../instruments/instron-5800.toml");
pub(super) const NO_ERROR: &str = r#"0,"No error""#;

/// A world, a frame on it and the bench's loop.
pub(super) struct Lab {
    pub(super) world: World,
    pipeline: Pipeline,
    pub(super) device: Device,
    ticks: u64,
    steps_per_tick: u64,
    rate: Real,
    anchor: Real,
    index: u64,
    pub(super) samples: Vec<(Real, Vec<Real>)>,
    pub(super) events: Vec<TwinEvent>,
    resumed: Option<(Real, Option<String>)>,
}

const CONTROL_DT: Real = 1e-3;

impl Lab {
    pub(super) fn new(world: World, rig: FrameRig, def: InstrumentDefinition) -> Lab {
        rig.check(&world).expect("a valid rig");
        let device = Device::new(Box::new(Instron::new(def, rig)));
        let rate = device.twin().sample_rate();
        let steps_per_tick = (CONTROL_DT / world.dt()).round() as u64;
        Lab {
            world,
            pipeline: Pipeline::new(1),
            device,
            ticks: 0,
            steps_per_tick,
            rate,
            anchor: 0.0,
            index: 0,
            samples: Vec::new(),
            events: Vec::new(),
            resumed: None,
        }
    }

    /// Time of the next control tick [s]: lines said now are taken up there.
    pub(super) fn now(&self) -> Real {
        self.ticks as Real * CONTROL_DT
    }

    pub(super) fn say(&mut self, line: &str) -> Option<String> {
        match self.device.handle_line(Ok(line), self.now()) {
            Response::Done(reply) => reply,
            Response::Held => panic!("{line}: held"),
        }
    }

    pub(super) fn ask(&mut self, line: &str) -> String {
        self.say(line).unwrap_or_else(|| panic!("{line}: no reply"))
    }

    pub(super) fn number(&mut self, line: &str) -> Real {
        let reply = self.ask(line);
        reply
            .parse()
            .unwrap_or_else(|_| panic!("{line}: {reply} is not a number"))
    }

    pub(super) fn error(&mut self) -> String {
        self.ask("SYST:ERR?")
    }

    /// Sends a line that waits (`...;*OPC?`) and runs ticks until it is answered; returns
    /// the reply and the time it came.
    pub(super) fn wait(&mut self, line: &str, max: Real) -> (Option<String>, Real) {
        let t0 = self.now();
        if let Response::Done(reply) = self.device.handle_line(Ok(line), t0) {
            return (reply, t0);
        }
        self.resumed = None;
        while self.resumed.is_none() {
            assert!(self.now() - t0 < max, "{line}: still held after {max} s");
            self.tick();
        }
        self.resumed.take().map(|(t, r)| (r, t)).unwrap()
    }

    /// One control tick and the DEM steps to the next one.
    pub(super) fn tick(&mut self) {
        let t = self.now();
        if self.device.is_held() {
            if let Some(reply) = self.device.resume(t) {
                self.resumed = Some((t, reply));
            }
        }
        let events = self.device.twin_mut().tick(&mut self.world, t);
        self.events.extend(events);
        for e in self.device.twin_mut().take_errors() {
            self.device.report(e);
        }
        let rate = self.device.twin().sample_rate();
        if rate != self.rate {
            self.rate = rate;
            self.anchor = t;
            self.index = 0;
        }
        let dt = self.world.dt();
        for _ in 0..self.steps_per_tick {
            let t_end = self.world.time + dt;
            self.device.twin_mut().drive(&mut self.world, t_end);
            self.pipeline.step(&mut self.world).expect("stable");
            let t = self.world.time;
            while self.anchor + self.index as Real / self.rate <= t + 0.5 * dt {
                let values = self.device.twin_mut().sample(&self.world, t);
                self.samples.push((t, values));
                self.index += 1;
            }
        }
        self.ticks += 1;
    }

    pub(super) fn run(&mut self, duration: Real) {
        let end = self.now() + duration;
        while self.now() < end - 1e-9 {
            self.tick();
        }
    }

    /// The time of the last event whose message starts with `prefix`.
    pub(super) fn event(&self, prefix: &str) -> Real {
        self.events
            .iter()
            .rev()
            .find(|e| e.message.starts_with(prefix))
            .unwrap_or_else(|| panic!("no {prefix} event in {:?}", self.events))
            .time
    }
}

pub(super) fn grain() -> Material {
    Material {
        name: "grain".into(),
        young: 1e8,
        poisson: 0.3,
        density: 1000.0,
        friction: 0.5,
        restitution: 0.5,
    }
}

/// A gravity-free world with a floor at z = 0 and a platen at `platen_z` [m].
pub(super) fn world(dt: Real, platen_z: Real) -> (World, WallId) {
    let mut world = World::new(WorldParams {
        gravity: Vector::zeros(),
        dt,
        ..WorldParams::default()
    });
    let m = world.add_material(grain()).unwrap();
    world.add_wall(Wall::new(
        "floor",
        WallShape::Plane {
            normal: vector(0.0, 0.0, 1.0),
        },
        m,
        Vector::zeros(),
    ));
    let platen = world.add_wall(Wall::new(
        "platen",
        WallShape::Plane {
            normal: vector(0.0, 0.0, -1.0),
        },
        m,
        vector(0.0, 0.0, platen_z),
    ));
    (world, platen)
}

pub(super) fn add_sphere(world: &mut World, at: Vector) {
    let t = world.add_template(BodyTemplate::new(&Shape::sphere(2.0 * R), 1000.0));
    world.add_body(t, MaterialId(0), BodyState::at(at));
}

/// No particles, a coarse step: for the state machine, jogs and telemetry.
pub(super) fn empty_lab() -> Lab {
    let (w, platen) = world(1e-4, START);
    Lab::new(w, FrameRig::compression(platen, START), shipped())
}

/// One sphere on the floor under the platen, 1 mm below it.
pub(super) fn sphere_lab(def: InstrumentDefinition) -> Lab {
    let (mut w, platen) = world(5e-6, START);
    add_sphere(&mut w, vector(0.0, 0.0, R));
    Lab::new(w, FrameRig::compression(platen, START), def)
}

/// A free sphere hanging on a just-taut wire from the hook at z = 20 mm.
pub(super) fn hook_lab() -> Lab {
    let (mut w, platen) = world(5e-6, 0.1);
    add_sphere(&mut w, vector(0.0, 0.0, 0.01));
    let body = crate::dem::BodyId(0);
    let anchor = vector(0.0, 0.0, 0.02);
    w.tethers.push(Tether::new(
        "hook",
        body,
        Vector::zeros(),
        anchor,
        WIRE,
        0.01,
    ));
    let rig = FrameRig {
        platen,
        indenter: None,
        hook: Some(0),
        crosshead_start: 0.02,
        fixture: Fixture::Hook,
    };
    Lab::new(w, rig, shipped())
}

pub(super) fn shipped() -> InstrumentDefinition {
    Instron::builtin_definition().expect("the shipped file loads")
}

/// The shipped file with some lines replaced.
pub(super) fn edited(replacements: &[(&str, &str)]) -> InstrumentDefinition {
    let mut text = SHIPPED.to_string();
    for (from, to) in replacements {
        assert!(text.contains(from), "{from}");
        text = text.replace(from, to);
    }
    InstrumentDefinition::parse("edited.toml", &text, &SPEC).expect("edited file loads")
}
