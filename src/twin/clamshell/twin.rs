//! The clamshell twin: its states, the mould's halves, the commands and the [`Twin`] calls.
//! The hopper's pours and the measurements are in [`super::hopper`]; the behaviour is
//! documented in [`super`].

use crate::dem::{WallMotion, WallShape, World};
use crate::math::{vector, Real, Vector};
use crate::protocol::{ErrorCode, ErrorEntry};
use crate::twin::definition::ParamKind;
use crate::twin::device::fmt_number;
use crate::twin::{Command, DefinitionError, InstrumentDefinition, Twin, TwinEvent};

use super::spec::{channel_scale, ClamshellConfig, MouldRig, SPEC};

/// Times closer than this are the same instant [s] (control ticks are sums of DEM steps).
pub(super) const TIME_EPS: Real = 1e-9;

/// The hopper region's radius as a fraction of the mould's: just inside the wall.
pub(super) const HOPPER_RADIUS: Real = 0.999;

/// `POUR:TILT` at the top of its range, 90 deg [rad]: uniformly random orientations.
pub(super) const FULL_TILT: Real = std::f64::consts::FRAC_PI_2;

/// The mould's state (`MOULd:STATe?`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MouldState {
    /// Both halves at their closed position (power-on).
    Closed,
    /// The halves move apart.
    Opening,
    /// The halves stand apart.
    Open,
    /// The halves move back.
    Closing,
    /// The halves are gone (take no part in contacts).
    Removed,
}

impl MouldState {
    /// The wire keyword.
    pub fn keyword(self) -> &'static str {
        match self {
            MouldState::Closed => "CLOSED",
            MouldState::Opening => "OPENING",
            MouldState::Open => "OPEN",
            MouldState::Closing => "CLOSING",
            MouldState::Removed => "REMOVED",
        }
    }

    /// The telemetry code: 0 CLOSED, 1 OPENING, 2 OPEN, 3 CLOSING, 4 REMOVED.
    pub fn code(self) -> Real {
        match self {
            MouldState::Closed => 0.0,
            MouldState::Opening => 1.0,
            MouldState::Open => 2.0,
            MouldState::Closing => 3.0,
            MouldState::Removed => 4.0,
        }
    }
}

/// How the hopper pours (`POUR:METHod?`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PourMethod {
    /// A stream from the hopper's outlet, held `POUR:DROP` above the pile as it grows, at
    /// `POUR:RATE` particles a second (power-on).
    Stream,
    /// All particles placed at once at random in the hopper region above the fill, then
    /// falling together.
    Cloud,
}

impl PourMethod {
    /// The wire keyword.
    pub fn keyword(self) -> &'static str {
        match self {
            PourMethod::Stream => "STREAM",
            PourMethod::Cloud => "CLOUD",
        }
    }
}

/// The pour's state (`POUR:STATe?`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PourState {
    /// No pour yet (power-on, `*RST`).
    Idle,
    /// A stream is running: particles enter above the pile.
    Pouring,
    /// Particles placed, falling and settling.
    Settling,
    /// The last pour came to rest.
    Settled,
    /// The last pour was still moving at the rig's settle time (an error was queued).
    Unsettled,
    /// The lab's interlock stopped the last pour (the simulation's blow-up guard tripped).
    Aborted,
}

impl PourState {
    /// The wire keyword.
    pub fn keyword(self) -> &'static str {
        match self {
            PourState::Idle => "IDLE",
            PourState::Pouring => "POURING",
            PourState::Settling => "SETTLING",
            PourState::Settled => "SETTLED",
            PourState::Unsettled => "UNSETTLED",
            PourState::Aborted => "ABORTED",
        }
    }
}

/// A move of the halves: the opening (how far each half is from closed) goes from `from` to
/// `to` [m] at `speed` [m/s] from `start` [s].
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Move {
    start: Real,
    from: Real,
    to: Real,
    speed: Real,
}

impl Move {
    fn end(&self) -> Real {
        self.start + (self.to - self.from).abs() / self.speed
    }

    /// Opening [m] and its rate [m/s] at `t`.
    fn at(&self, t: Real) -> (Real, Real) {
        let sign = (self.to - self.from).signum();
        let travelled = (self.speed * (t - self.start)).max(0.0);
        if travelled >= (self.to - self.from).abs() {
            (self.to, 0.0)
        } else {
            (self.from + sign * travelled, sign * self.speed)
        }
    }
}

/// The halves as found in the world: closed origins and opening directions.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Halves {
    pub(super) closed: [Vector; 2],
    pub(super) sides: [Vector; 2],
}

/// A pour ordered, placed at the next tick.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct Order {
    pub(super) shape: usize,
    pub(super) count: usize,
    pub(super) seed: u64,
    pub(super) height: Real,
    /// Largest tilt [rad]; `None`: uniformly random orientations.
    pub(super) tilt: Option<Real>,
    pub(super) before: PourState,
    pub(super) method: PourMethod,
    /// A stream's rate [1/s], drop [m] and level [m] (0: none).
    pub(super) rate: Real,
    pub(super) drop: Real,
    pub(super) level: Real,
}

/// A stream running: what it pours, how far it has got.
#[derive(Clone, Debug)]
pub(super) struct Streaming {
    pub(super) order: Order,
    pub(super) start: Real,
    /// Particles placed so far.
    pub(super) placed: usize,
    /// The outlet's height [m] (absolute z): it only rises.
    pub(super) release: Real,
    pub(super) rng: rand_pcg::Pcg64,
}

/// A pour settling (times [s]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Settling {
    pub(super) start: Real,
    pub(super) earliest: Real,
    pub(super) quiet_since: Option<Real>,
}

/// The clamshell mould twin. See the module docs of [`super`].
pub struct Clamshell {
    pub(super) def: InstrumentDefinition,
    pub(super) cfg: ClamshellConfig,
    pub(super) rig: MouldRig,
    pub(super) speed: Real,
    pub(super) gap: Real,
    pub(super) shape: Option<usize>,
    pub(super) count: usize,
    pub(super) seed: u64,
    pub(super) hopper_height: Real,
    /// `POUR:TILT` [rad]; `None` (90 deg): uniformly random orientations.
    pub(super) tilt: Option<Real>,
    /// `POUR:METHod`.
    pub(super) method: PourMethod,
    /// `POUR:RATE` [1/s], `POUR:DROP` [m], `POUR:LEVel` [m] (0: off).
    pub(super) pour_rate: Real,
    pub(super) drop: Real,
    pub(super) level: Real,
    /// The stream running, if one is.
    pub(super) streaming: Option<Streaming>,
    pub(super) rate: Real,
    pub(super) mould: MouldState,
    pub(super) opening: Real,
    pub(super) moving: Option<Move>,
    /// The halves' motion must be written (a move began or ended).
    pub(super) halves_dirty: bool,
    pub(super) halves: Option<Halves>,
    pub(super) remove_pending: bool,
    pub(super) pour: PourState,
    pub(super) order: Option<Order>,
    /// A pour settling: when it was placed, the time before which it cannot count as
    /// settled, and since when the kinetic energy has been below the threshold [s].
    pub(super) settling: Option<Settling>,
    pub(super) force: Real,
    pub(super) bodies: usize,
    pub(super) fill: Real,
    pub(super) lost: usize,
    pub(super) events: Vec<TwinEvent>,
    pub(super) errors: Vec<ErrorEntry>,
    /// SI value of one unit of each telemetry channel.
    pub(super) scale: [Real; 5],
}

fn conflict(detail: String) -> ErrorEntry {
    ErrorEntry::with_detail(ErrorCode::SettingsConflict, detail)
}

/// A number for messages: four significant digits, then the shortest form (with an
/// exponent when very small or large).
pub(super) fn show(x: Real) -> String {
    let rounded: Real = format!("{x:.3e}").parse().unwrap_or(x);
    if rounded == 0.0 || (1e-3..1e6).contains(&rounded.abs()) || !rounded.is_finite() {
        fmt_number(rounded)
    } else {
        format!("{rounded:e}")
    }
}

impl Clamshell {
    /// The shipped definition, `instruments/clamshell.toml`.
    pub fn builtin_definition() -> Result<InstrumentDefinition, DefinitionError> {
        InstrumentDefinition::parse(
            "built-in instruments/clamshell.toml",
            include_str!("../../../instruments/clamshell.toml"),
            &SPEC,
        )
    }

    /// A mould at power-on (CLOSED, pour IDLE) from a definition checked against [`SPEC`],
    /// acting on `rig`. Settings it cannot use are reported by [`ClamshellConfig::check`]
    /// (and replaced by their defaults), a rig that does not fit the world by
    /// [`MouldRig::check`]; the twin never panics on either.
    pub fn new(definition: InstrumentDefinition, rig: MouldRig) -> Clamshell {
        let cfg = ClamshellConfig::from_definition(&definition);
        let rate = definition.telemetry.rate;
        let scale = channel_scale(&definition);
        let mut c = Clamshell {
            def: definition,
            cfg,
            rig,
            speed: 0.0,
            gap: 0.0,
            shape: None,
            count: 0,
            seed: 0,
            hopper_height: 0.0,
            tilt: None,
            method: PourMethod::Stream,
            pour_rate: 0.0,
            drop: 0.0,
            level: 0.0,
            streaming: None,
            rate,
            mould: MouldState::Closed,
            opening: 0.0,
            moving: None,
            halves_dirty: false,
            halves: None,
            remove_pending: false,
            pour: PourState::Idle,
            order: None,
            settling: None,
            force: 0.0,
            bodies: 0,
            fill: 0.0,
            lost: 0,
            events: Vec::new(),
            errors: Vec::new(),
            scale,
        };
        c.power_on_settings();
        c
    }

    fn power_on_settings(&mut self) {
        self.speed = self.cfg.speed;
        self.gap = self.cfg.gap;
        self.shape = (!self.rig.shapes.is_empty()).then_some(0);
        self.count = self.cfg.count as usize;
        self.seed = self.cfg.seed as u64;
        self.hopper_height = self.cfg.hopper_height;
        self.tilt = self.rig.max_tilt;
        self.method = PourMethod::Stream;
        self.pour_rate = self.cfg.rate;
        self.drop = self.cfg.drop;
        self.level = 0.0;
        self.rate = self.def.telemetry.rate;
    }

    /// The mould's state.
    pub fn mould_state(&self) -> MouldState {
        self.mould
    }

    /// The pour's state.
    pub fn pour_state(&self) -> PourState {
        self.pour
    }

    /// The settings read from the definition, SI.
    pub fn config(&self) -> &ClamshellConfig {
        &self.cfg
    }

    pub(super) fn event(&mut self, time: Real, message: String) {
        self.events.push(TwinEvent { time, message });
    }

    fn wire(&self, id: &str, si: Real) -> String {
        let factor = self
            .def
            .commands
            .iter()
            .find(|c| c.id == id)
            .and_then(|c| c.params.first())
            .map_or(1.0, |p| match p.kind {
                ParamKind::Number { factor, .. } => factor,
                _ => 1.0,
            });
        fmt_number(si / factor)
    }

    fn shape_name(&self) -> String {
        self.shape
            .and_then(|i| self.rig.shapes.get(i))
            .map_or("NONE".to_string(), |(k, _)| k.to_ascii_uppercase())
    }

    fn pour_busy(&self) -> bool {
        self.order.is_some()
            || self.streaming.is_some()
            || matches!(self.pour, PourState::Settling | PourState::Pouring)
    }

    /// Starts moving the halves to opening `to` [m] at `now`.
    fn start_move(&mut self, now: Real, to: Real) {
        let from = self.moving.map_or(self.opening, |m| m.at(now).0);
        self.opening = from;
        if (to - from).abs() <= 0.0 {
            self.moving = None;
            self.mould = if to > 0.0 {
                MouldState::Open
            } else {
                MouldState::Closed
            };
            return;
        }
        self.moving = Some(Move {
            start: now,
            from,
            to,
            speed: self.speed,
        });
        self.halves_dirty = true;
        self.mould = if to > from {
            MouldState::Opening
        } else {
            MouldState::Closing
        };
        let state = self.mould.keyword();
        self.event(now, format!("{state}: to {} mm", show(to * 1e3)));
    }

    /// Ends a move that is over by `until` [s], at its exact end time.
    fn advance(&mut self, until: Real) {
        if let Some(m) = self.moving {
            let end = m.end();
            if end <= until + TIME_EPS {
                self.moving = None;
                self.opening = m.to;
                self.halves_dirty = true;
                self.mould = if m.to > 0.0 {
                    MouldState::Open
                } else {
                    MouldState::Closed
                };
                let state = self.mould.keyword();
                self.event(end, state.to_string());
            }
        }
    }

    /// The first time the world is seen: where the halves are closed and which way each
    /// opens (its `side`; +x and -x if the wall is not a half cylinder).
    fn attach(&mut self, world: &World) {
        if self.halves.is_some() {
            return;
        }
        let mut h = Halves {
            closed: [Vector::zeros(); 2],
            sides: [vector(1.0, 0.0, 0.0), vector(-1.0, 0.0, 0.0)],
        };
        let mut active = 0;
        for k in 0..2 {
            if let Some(w) = world.walls.walls.get(self.rig.halves[k].0 as usize) {
                h.closed[k] = w.origin;
                if let WallShape::HalfCylinder { side, .. } = w.shape {
                    h.sides[k] = side;
                }
                active += w.active as usize;
            }
        }
        self.halves = Some(h);
        if active == 0 && self.mould == MouldState::Closed {
            // A scene that starts without its mould.
            self.mould = MouldState::Removed;
        }
    }

    /// Writes the halves' positions at `t` while they move, and their rest at the end.
    fn place_halves(&mut self, world: &mut World, t: Real) {
        let Some(h) = self.halves else {
            return;
        };
        let (p, v, moving) = match self.moving {
            Some(m) => {
                let (p, v) = m.at(t);
                (p, v, true)
            }
            None if self.halves_dirty => (self.opening, 0.0, false),
            None => return,
        };
        for k in 0..2 {
            if let Some(w) = world.walls.walls.get_mut(self.rig.halves[k].0 as usize) {
                if moving && w.motion != WallMotion::External {
                    w.set_motion(WallMotion::External, t);
                }
                w.set_state(h.closed[k] + h.sides[k] * p, h.sides[k] * v);
                w.edges = p > 0.0;
                if !moving {
                    w.set_motion(WallMotion::Fixed, t);
                }
            }
        }
        if !moving {
            self.halves_dirty = false;
        }
    }

    /// Stops the halves where they are at `now` and any pour (its state then `after`):
    /// what stopped, in words ("the halves stop (OPEN)", "the stream stops after N
    /// particles").
    fn stop_all(&mut self, now: Real, after: PourState) -> Vec<String> {
        let mut stopped = Vec::new();
        if let Some(m) = self.moving.take() {
            self.opening = m.at(now).0;
            self.halves_dirty = true;
            self.mould = if self.opening > 0.0 {
                MouldState::Open
            } else {
                MouldState::Closed
            };
            stopped.push(format!("the halves stop ({})", self.mould.keyword()));
        }
        if self.pour_busy() {
            if let Some(s) = self.streaming.take() {
                stopped.push(format!("the stream stops after {} particles", s.placed));
            }
            self.order = None;
            self.settling = None;
            self.pour = after;
        }
        stopped
    }

    fn query(&self, id: &str) -> Result<String, ErrorEntry> {
        Ok(match id {
            "mould.state" => self.mould.keyword().to_string(),
            "mould.speed" => self.wire(id, self.speed),
            "mould.gap" => self.wire(id, self.gap),
            "pour.shape" => self.shape_name(),
            "pour.count" => self.count.to_string(),
            "pour.seed" => self.seed.to_string(),
            "pour.height" => self.wire(id, self.hopper_height),
            "pour.tilt" => self.wire(id, self.tilt.unwrap_or(FULL_TILT)),
            "pour.method" => self.method.keyword().to_string(),
            "pour.rate" => self.wire(id, self.pour_rate),
            "pour.drop" => self.wire(id, self.drop),
            "pour.level" => self.wire(id, self.level),
            "pour.state" => self.pour.keyword().to_string(),
            "measure.force" => fmt_number(self.force),
            "measure.count" => self.bodies.to_string(),
            "measure.height" => fmt_number(self.fill * 1e3),
            "measure.lost" => self.lost.to_string(),
            "data.rate" => self.wire(id, self.rate),
            other => return Err(unknown(other)),
        })
    }
}

fn unknown(id: &str) -> ErrorEntry {
    ErrorEntry::with_detail(
        ErrorCode::UndefinedHeader,
        format!("the clamshell twin does not implement `{id}`"),
    )
}

impl Twin for Clamshell {
    fn definition(&self) -> &InstrumentDefinition {
        &self.def
    }

    fn execute(&mut self, command: &Command, now: Real) -> Result<Option<String>, ErrorEntry> {
        let id = command.id();
        if command.query {
            return self.query(id).map(Some);
        }
        let arg = command.args.first();
        let state = self.mould.keyword();
        match id {
            "mould.close" => {
                match self.mould {
                    MouldState::Removed => return Err(conflict(
                        "MOULd:CLOSe: the mould has been removed; it cannot be put back around \
                         the column"
                            .to_string(),
                    )),
                    MouldState::Closed => {}
                    _ => self.start_move(now, 0.0),
                }
            }
            "mould.open" => {
                if self.mould == MouldState::Removed {
                    return Err(conflict(
                        "MOULd:OPEN: the mould has been removed".to_string(),
                    ));
                }
                if self.pour_busy() {
                    return Err(conflict(
                        "MOULd:OPEN: a pour is settling; wait for it (*OPC?)".to_string(),
                    ));
                }
                let target = self.moving.map_or(self.opening, |m| m.to);
                if target != self.gap {
                    self.start_move(now, self.gap);
                }
            }
            "mould.remove" => {
                if self.mould != MouldState::Open {
                    return Err(conflict(format!(
                        "MOULd:REMove: the mould must be OPEN to be removed (it is {state}); \
                         MOULd:OPEN first"
                    )));
                }
                self.mould = MouldState::Removed;
                self.remove_pending = true;
                self.event(now, "REMOVED".to_string());
            }
            "mould.speed" | "mould.gap" if self.moving.is_some() => {
                return Err(conflict(format!(
                    "{}: the halves are moving ({state}); wait for them (*OPC?)",
                    if id == "mould.speed" {
                        "MOULd:SPEed"
                    } else {
                        "MOULd:GAP"
                    }
                )))
            }
            "mould.speed" => self.speed = arg.map_or(self.speed, |a| a.number()),
            "mould.gap" => self.gap = arg.map_or(self.gap, |a| a.number()),
            "pour.shape" => {
                let keyword = arg.map_or("", |a| a.keyword());
                match self
                    .rig
                    .shapes
                    .iter()
                    .position(|(k, _)| k.eq_ignore_ascii_case(keyword))
                {
                    Some(i) => self.shape = Some(i),
                    None => {
                        let loaded: Vec<String> = self
                            .rig
                            .shapes
                            .iter()
                            .map(|(k, _)| k.to_ascii_uppercase())
                            .collect();
                        return Err(conflict(format!(
                            "POUR:SHAPe {keyword}: the hopper holds no {keyword} particles; it \
                             holds: {}",
                            if loaded.is_empty() {
                                "nothing".to_string()
                            } else {
                                loaded.join(", ")
                            }
                        )));
                    }
                }
            }
            "pour.count" => {
                self.count = arg.map_or(self.count as i64, |a| a.integer()).max(1) as usize
            }
            "pour.seed" => self.seed = arg.map_or(self.seed as i64, |a| a.integer()).max(0) as u64,
            "pour.height" => self.hopper_height = arg.map_or(self.hopper_height, |a| a.number()),
            "pour.method" => {
                self.method = match arg.map_or("STREAM", |a| a.keyword()) {
                    "CLOUD" => PourMethod::Cloud,
                    _ => PourMethod::Stream,
                }
            }
            "pour.rate" => self.pour_rate = arg.map_or(self.pour_rate, |a| a.number()),
            "pour.drop" => self.drop = arg.map_or(self.drop, |a| a.number()),
            "pour.level" => self.level = arg.map_or(self.level, |a| a.number()),
            "pour.tilt" => {
                let tilt = arg.map_or(self.tilt.unwrap_or(FULL_TILT), |a| a.number());
                // 90 deg (the range's top) is "any orientation": uniform on SO(3), not a
                // uniform tilt angle, which would favour near-vertical backbones.
                self.tilt = (tilt < FULL_TILT - 1e-9).then_some(tilt.max(0.0));
            }
            "pour.start" => {
                if self.mould != MouldState::Closed {
                    return Err(conflict(format!(
                        "POUR:STARt: the mould must be CLOSED to pour into (it is {state})"
                    )));
                }
                if self.pour_busy() {
                    return Err(conflict(
                        "POUR:STARt: a pour is settling; wait for it (*OPC?)".to_string(),
                    ));
                }
                let Some(shape) = self.shape else {
                    return Err(conflict(
                        "POUR:STARt: the hopper is empty (the scene loaded no shapes)".to_string(),
                    ));
                };
                if self.fill >= self.rig.height {
                    return Err(conflict(format!(
                        "POUR:STARt: the mould is full (fill {} mm, mould {} mm high)",
                        show(self.fill * 1e3),
                        show(self.rig.height * 1e3)
                    )));
                }
                let order = Order {
                    shape,
                    count: self.count,
                    seed: self.seed,
                    height: self.hopper_height,
                    tilt: self.tilt,
                    before: self.pour,
                    method: self.method,
                    rate: self.pour_rate,
                    drop: self.drop,
                    level: self.level,
                };
                self.pour = match order.method {
                    PourMethod::Stream => PourState::Pouring,
                    PourMethod::Cloud => PourState::Settling,
                };
                self.order = Some(order);
            }
            "data.rate" => self.rate = arg.map_or(self.rate, |a| a.number()),
            other => return Err(unknown(other)),
        }
        Ok(None)
    }

    fn reset(&mut self, now: Real) {
        self.power_on_settings();
        for what in self.stop_all(now, PourState::Idle) {
            self.event(now, format!("*RST: {what}"));
        }
    }

    fn busy(&self) -> bool {
        self.moving.is_some() || self.pour_busy()
    }

    fn tick(&mut self, world: &mut World, now: Real) -> Vec<TwinEvent> {
        self.attach(world);
        self.advance(now);
        self.place_halves(world, now);
        if self.remove_pending {
            self.remove_pending = false;
            for id in self.rig.halves {
                if let Some(w) = world.walls.walls.get_mut(id.0 as usize) {
                    w.active = false;
                }
            }
            world.contacts.invalidate();
        }
        self.pour_now(world, now);
        self.stream(world, now);
        self.watch(world, now);
        self.force = self.outward_force(world);
        self.bodies = world.particle_count();
        self.fill = self.fill_height(world);
        self.lost = self.lost_count(world);
        std::mem::take(&mut self.events)
    }

    fn drive(&mut self, world: &mut World, t_end: Real) {
        if self.moving.is_none() && !self.halves_dirty {
            return;
        }
        // The halves are placed where they are at the end of the step, where the step
        // evaluates its forces.
        self.attach(world);
        self.advance(t_end);
        self.place_halves(world, t_end);
    }

    fn take_errors(&mut self) -> Vec<ErrorEntry> {
        std::mem::take(&mut self.errors)
    }

    fn interlock(&mut self, world: &World, now: Real, cause: &str) {
        let settling_cloud = self.pour_busy() && self.streaming.is_none();
        let mut stopped = self.stop_all(now, PourState::Aborted);
        if settling_cloud {
            stopped.push("the pour stops".to_string());
        }
        self.bodies = world.particle_count();
        self.fill = self.fill_height(world);
        self.lost = self.lost_count(world);
        let detail = format!("INTERLOCK: the simulation {cause}");
        if !stopped.is_empty() {
            self.event(now, format!("{detail}; {}", stopped.join("; ")));
        }
        self.errors
            .push(ErrorEntry::with_detail(ErrorCode::ExecutionError, detail));
    }

    fn sample_rate(&self) -> Real {
        self.rate
    }

    fn sample(&mut self, world: &World, now: Real) -> Vec<Real> {
        let si = [
            now,
            self.mould.code(),
            self.outward_force(world),
            world.particle_count() as Real,
            self.fill_height(world),
        ];
        si.iter().zip(&self.scale).map(|(x, s)| x / s).collect()
    }
}
