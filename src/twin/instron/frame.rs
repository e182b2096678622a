//! The frame's state and its attachment to the world: the [`Instron`] struct, its readings,
//! how it places its fixtures, and the [`Twin`] calls. The control logic (what stops the
//! crosshead and where) is in [`super::control`], the commands in [`super::command`].

use crate::dem::{WallMotion, World};
use crate::math::Real;
use crate::protocol::ErrorEntry;
use crate::twin::definition::{DefinitionError, InstrumentDefinition};
use crate::twin::{Command, Twin, TwinEvent};

use super::rig::{Fixture, FrameRig};
use super::spec::{FrameConfig, SPEC};
use super::state::{FrameState, Method, Motion, StopReason};

/// The Instron 5800 twin. See the [module docs](super) for its commands and behaviour.
pub struct Instron {
    pub(super) def: InstrumentDefinition,
    pub(super) rig: FrameRig,
    pub(super) config: FrameConfig,
    // The hardware: kept by *RST.
    /// Crosshead position [m], absolute, up positive; at the end of the last DEM step.
    pub(super) position: Real,
    pub(super) fixture: Fixture,
    /// Capacity of the fitted cell [N] (infinite: no cell, no overload protection).
    pub(super) capacity: Real,
    /// Each fixture's offset from the crosshead [m] (platen, indenter, hook); taken from
    /// the world at the first tick or drive.
    pub(super) offsets: Option<[Real; 3]>,
    /// Whether the hook's wire is in the world (as of the last tick or drive): a rig may
    /// name a wire that is placed later, once there is a bed to place the hook in.
    pub(super) hook_in_world: bool,
    pub(super) active_dirty: bool,
    /// The current stretch of constant-velocity motion: where it started [m], the DEM step
    /// it was timed with [s] and the steps taken since, so that positions are
    /// `origin + u dt n` without round-off piling up.
    pub(super) segment: (Real, Real, u64),
    // The method and the zero references: set back by *RST.
    pub(super) method: Method,
    /// Crosshead position where extension is 0 [m].
    pub(super) extension_zero: Real,
    /// Crosshead position where strain is 0 [m].
    pub(super) strain_zero: Real,
    /// Raw load that reads 0 [N].
    pub(super) balance: Real,
    // The state machine.
    pub(super) state: FrameState,
    pub(super) motion: Motion,
    pub(super) reason: StopReason,
    /// When READY was entered [s].
    pub(super) unlocked_at: Real,
    /// READY came from STOPPED: the next start continues the same test.
    pub(super) continuing: bool,
    /// Crosshead position where the current test started [m].
    pub(super) test_origin: Option<Real>,
    /// When the current test started [s].
    pub(super) test_started: Option<Real>,
    /// When its last segment ended [s] (`None` while it runs).
    pub(super) test_ended: Option<Real>,
    // Acquisition, as of the last tick or drive.
    /// Raw load in the fixture's sign convention, before the balance [N].
    pub(super) raw_load: Real,
    pub(super) in_contact: bool,
    /// Highest load since the last TEST:STARt [N].
    pub(super) peak: Real,
    pub(super) had_contact: bool,
    pub(super) lost_since: Option<Real>,
    pub(super) events: Vec<TwinEvent>,
    pub(super) errors: Vec<ErrorEntry>,
}

impl Instron {
    /// The frame as after power-on, on `rig` (a power-on fixture the rig does not have is
    /// replaced by compression; [`FrameRig::check`] reports it).
    pub fn new(definition: InstrumentDefinition, rig: FrameRig) -> Instron {
        let config = FrameConfig::from_definition(&definition);
        let fixture = if rig.has(rig.fixture) {
            rig.fixture
        } else {
            Fixture::Compression
        };
        let capacity = config.capacities.last().copied().unwrap_or(Real::INFINITY);
        let start = rig.crosshead_start;
        Instron {
            method: Method::power_on(&config, fixture),
            def: definition,
            rig,
            config,
            position: start,
            fixture,
            capacity,
            offsets: None,
            hook_in_world: false,
            active_dirty: true,
            segment: (start, 0.0, 0),
            extension_zero: start,
            strain_zero: start,
            balance: 0.0,
            state: FrameState::Setup,
            motion: Motion::Idle,
            reason: StopReason::None,
            unlocked_at: 0.0,
            continuing: false,
            test_origin: None,
            test_started: None,
            test_ended: None,
            raw_load: 0.0,
            in_contact: false,
            peak: 0.0,
            had_contact: false,
            lost_since: None,
            events: Vec::new(),
            errors: Vec::new(),
        }
    }

    /// The shipped definition, `instruments/instron-5800.toml`.
    pub fn builtin_definition() -> Result<InstrumentDefinition, DefinitionError> {
        InstrumentDefinition::parse(
            "built-in instruments/instron-5800.toml",
            include_str!("../../../instruments/instron-5800.toml"),
            &SPEC,
        )
    }

    /// The frame's state.
    pub fn state(&self) -> FrameState {
        self.state
    }

    /// Why the crosshead last stopped.
    pub fn reason(&self) -> StopReason {
        self.reason
    }

    /// The mounted fixture.
    pub fn fixture(&self) -> Fixture {
        self.fixture
    }

    /// Crosshead position [m], absolute, up positive.
    pub fn position(&self) -> Real {
        self.position
    }

    /// The settings in SI.
    pub fn config(&self) -> &FrameConfig {
        &self.config
    }

    /// The rig.
    pub fn rig(&self) -> &FrameRig {
        &self.rig
    }

    /// Load reading [N]: the raw load minus the balance.
    pub(super) fn load(&self) -> Real {
        self.raw_load - self.balance
    }

    /// Extension [m] in the fixture's sign convention.
    pub(super) fn extension(&self) -> Real {
        // `+ 0.0` turns -0 into 0, so a zero reads `0`.
        self.fixture.working_sign() * (self.position - self.extension_zero) + 0.0
    }

    /// Strain [-].
    pub(super) fn strain(&self) -> Real {
        self.fixture.working_sign() * (self.position - self.strain_zero) / self.method.gauge_length
            + 0.0
    }

    /// Test time at `now` [s]: since the test started, frozen when it stopped; 0 before
    /// the first test.
    pub(super) fn test_time(&self, now: Real) -> Real {
        match (self.test_started, self.test_ended) {
            (Some(t0), Some(t1)) => t1 - t0,
            (Some(t0), None) => now - t0,
            _ => 0.0,
        }
    }

    /// Stress [Pa] for a load [N].
    pub(super) fn stress_of(&self, load: Real) -> Real {
        let d = self.method.diameter;
        load / (std::f64::consts::PI * d * d / 4.0)
    }

    /// Raw load on the mounted fixture [N], in its sign convention.
    fn raw_load_of(&self, world: &World) -> Real {
        let wall_z = |id: crate::dem::WallId| {
            world
                .walls
                .walls
                .get(id.0 as usize)
                .map_or(0.0, |w| w.force.z)
        };
        match self.fixture {
            Fixture::Compression => wall_z(self.rig.platen),
            Fixture::Bending => self.rig.indenter.map_or(0.0, wall_z),
            Fixture::Hook => self
                .rig
                .hook
                .and_then(|i| world.tethers.get(i))
                .map_or(0.0, |t| t.tension()),
        }
    }

    /// Whether the mounted fixture touches the specimen (the hook: its wire is taut).
    fn contact_of(&self, world: &World) -> bool {
        let touching = |id: crate::dem::WallId| {
            world
                .walls
                .walls
                .get(id.0 as usize)
                .is_some_and(|w| w.contacts > 0)
        };
        match self.fixture {
            Fixture::Compression => touching(self.rig.platen),
            Fixture::Bending => self.rig.indenter.is_some_and(touching),
            Fixture::Hook => self
                .rig
                .hook
                .and_then(|i| world.tethers.get(i))
                .is_some_and(|t| t.tension() > 0.0),
        }
    }

    /// Refreshes the cached readings from the world.
    fn read(&mut self, world: &World) {
        self.raw_load = self.raw_load_of(world);
        self.in_contact = self.contact_of(world);
    }

    /// Starts a new stretch of constant-velocity motion here (a new motion, a new speed).
    pub(super) fn rebase(&mut self) {
        self.segment = (self.position, 0.0, 0);
    }

    /// Takes the fixtures' offsets from the world once, hands their walls to the crosshead,
    /// and sets which wall is active after a fixture change.
    fn attach(&mut self, world: &mut World) {
        self.hook_in_world = self.rig.hook.is_some_and(|i| i < world.tethers.len());
        if self.offsets.is_none() {
            let start = self.rig.crosshead_start;
            let mut offsets = [0.0; 3];
            let mut walls = vec![(0, self.rig.platen)];
            walls.extend(self.rig.indenter.map(|id| (1, id)));
            for (k, id) in walls {
                if let Some(w) = world.walls.walls.get_mut(id.0 as usize) {
                    offsets[k] = w.origin.z - start;
                    w.motion = WallMotion::External;
                }
            }
            if let Some(t) = self.rig.hook.and_then(|i| world.tethers.get(i)) {
                offsets[2] = t.anchor.z - start;
            }
            self.offsets = Some(offsets);
        }
        if self.active_dirty {
            self.active_dirty = false;
            let mut changed = false;
            let mut set = |id: crate::dem::WallId, active: bool| {
                if let Some(w) = world.walls.walls.get_mut(id.0 as usize) {
                    changed |= w.active != active;
                    w.active = active;
                }
            };
            set(self.rig.platen, self.fixture == Fixture::Compression);
            if let Some(id) = self.rig.indenter {
                set(id, self.fixture == Fixture::Bending);
            }
            if changed {
                world.contacts.invalidate();
            }
        }
    }

    /// Places every fixture at the crosshead position, moving at `v` [m/s] (z only: the
    /// shaker moves the platen in x).
    fn place(&self, world: &mut World, v: Real) {
        let Some(offsets) = self.offsets else {
            return;
        };
        let z = self.position;
        let mut walls = vec![(0, self.rig.platen)];
        walls.extend(self.rig.indenter.map(|id| (1, id)));
        for (k, id) in walls {
            if let Some(w) = world.walls.walls.get_mut(id.0 as usize) {
                w.origin.z = z + offsets[k];
                w.velocity.z = v;
            }
        }
        if let Some(t) = self.rig.hook.and_then(|i| world.tethers.get_mut(i)) {
            t.anchor.z = z + offsets[2];
            t.anchor_velocity.z = v;
        }
    }
}

impl Twin for Instron {
    fn definition(&self) -> &InstrumentDefinition {
        &self.def
    }

    fn execute(&mut self, command: &Command, now: Real) -> Result<Option<String>, ErrorEntry> {
        self.expire(now);
        self.run_command(command, now)
    }

    fn reset(&mut self, _now: Real) {
        self.method = Method::power_on(&self.config, self.fixture);
        self.motion = Motion::Idle;
        self.state = FrameState::Setup;
        self.reason = StopReason::None;
        self.extension_zero = self.position;
        self.strain_zero = self.position;
        self.balance = 0.0;
        self.continuing = false;
        self.test_origin = None;
        self.test_started = None;
        self.test_ended = None;
        self.peak = 0.0;
        self.had_contact = false;
        self.lost_since = None;
    }

    fn busy(&self) -> bool {
        self.motion != Motion::Idle
    }

    fn tick(&mut self, world: &mut World, now: Real) -> Vec<TwinEvent> {
        self.attach(world);
        self.read(world);
        self.expire(now);
        std::mem::take(&mut self.events)
    }

    fn drive(&mut self, world: &mut World, t_end: Real) {
        self.attach(world);
        // The readings are those of the step's start (the forces the last step left).
        let now = world.time;
        let dt = world.dt();
        if !(dt > 0.0 && dt.is_finite()) {
            return;
        }
        self.read(world);
        let p0 = self.position;
        if self.motion != Motion::Idle {
            if self.state == FrameState::Testing {
                self.track(now);
            }
            if let Some((reason, detail)) = self.load_stop(now) {
                self.finish(reason, now, detail);
            } else {
                self.advance(now, dt, t_end);
            }
        }
        self.place(world, (self.position - p0) / dt);
    }

    fn take_errors(&mut self) -> Vec<ErrorEntry> {
        std::mem::take(&mut self.errors)
    }

    fn interlock(&mut self, world: &World, now: Real, cause: &str) {
        // The crosshead stands where the rolled-back world has the fixtures.
        if let Some(offsets) = self.offsets {
            if let Some(w) = world.walls.walls.get(self.rig.platen.0 as usize) {
                self.position = w.origin.z - offsets[0];
            }
        }
        self.read(world);
        if self.motion != Motion::Idle {
            self.finish(
                StopReason::Interlock,
                now,
                format!("the simulation {cause}"),
            );
        } else {
            self.errors.push(ErrorEntry::with_detail(
                crate::protocol::ErrorCode::ExecutionError,
                format!("INTERLOCK: the simulation {cause}"),
            ));
        }
        self.rebase();
        self.active_dirty = true;
    }

    fn sample_rate(&self) -> Real {
        self.method.rate
    }

    fn sample(&mut self, world: &World, now: Real) -> Vec<Real> {
        let load = self.raw_load_of(world) - self.balance;
        let contact = if self.contact_of(world) { 1.0 } else { 0.0 };
        let si = [
            now,
            self.extension(),
            load,
            self.strain(),
            self.stress_of(load),
            contact,
        ];
        si.iter()
            .zip(self.config.channel_scale)
            .map(|(x, scale)| x / scale)
            .collect()
    }
}
