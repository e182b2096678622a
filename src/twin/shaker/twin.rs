//! The VG-100 twin: its states, what a test holds, the constructor and the [`Twin`] calls.
//! Commands are in [`super::command`], the control loop in [`super::control`]; the
//! behaviour is documented in [`super`].

use crate::dem::{WallId, World};
use crate::math::Real;
use crate::protocol::{ErrorCode, ErrorEntry};
use crate::twin::definition::ParamKind;
use crate::twin::device::fmt_number;
use crate::twin::{Command, DefinitionError, InstrumentDefinition, Twin, TwinEvent};

use super::motion::{table_motion, CycleFit, Motion, Ramp};
use super::spec::{channel_scale, ShakerConfig, TableRig, SPEC};

/// The controller's state (`SHAKer:STATe?`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ShakerState {
    /// At rest, ready to start.
    Idle,
    /// Ramping up to the first level.
    Starting,
    /// Holding a level.
    Running,
    /// Ramping to a new level (commanded or scheduled).
    Changing,
    /// Ramping down after `ABORt`, then [`ShakerState::Idle`].
    Stopping,
    /// A limit tripped (`ABORt:REASon?`); ramps down, stays until the next `INITiate`.
    Aborted,
    /// The schedule's end (contact lost, or its maximum held); stays until `INITiate`.
    Ended,
}

impl ShakerState {
    /// The wire keyword.
    pub fn keyword(self) -> &'static str {
        match self {
            ShakerState::Idle => "IDLE",
            ShakerState::Starting => "STARTING",
            ShakerState::Running => "RUNNING",
            ShakerState::Changing => "CHANGING",
            ShakerState::Stopping => "STOPPING",
            ShakerState::Aborted => "ABORTED",
            ShakerState::Ended => "ENDED",
        }
    }

    /// Whether a test is running (the table follows a level, limits and end criteria apply).
    pub fn is_testing(self) -> bool {
        matches!(
            self,
            ShakerState::Starting | ShakerState::Running | ShakerState::Changing
        )
    }
}

/// Why the last test stopped (`ABORt:REASon?`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StopReason {
    /// Power-on, or a test is running.
    None,
    /// `ABORt` (or `*RST`).
    User,
    /// A level needed more stroke than `LIMit:STROke`.
    Stroke,
    /// A level needed more velocity than `LIMit:VELocity`.
    Velocity,
    /// The drive needed more force than `LIMit:FORCe`.
    Force,
    /// The measured level left `LIMit:TOLerance` of the demand.
    Tolerance,
    /// The top cap lost contact (`SCHEDule:END:CONTact`).
    Contact,
    /// The schedule held its maximum level for one interval.
    Maximum,
    /// The lab's interlock: the DEM's blow-up guard tripped.
    Interlock,
}

impl StopReason {
    /// The wire keyword.
    pub fn keyword(self) -> &'static str {
        match self {
            StopReason::None => "NONE",
            StopReason::User => "USER",
            StopReason::Stroke => "STROKE",
            StopReason::Velocity => "VELOCITY",
            StopReason::Force => "FORCE",
            StopReason::Tolerance => "TOLERANCE",
            StopReason::Contact => "CONTACT",
            StopReason::Maximum => "MAXIMUM",
            StopReason::Interlock => "INTERLOCK",
        }
    }
}

/// What the commands set, SI (levels [m/s^2], stroke [m], ...).
#[derive(Clone, Debug, PartialEq)]
pub(super) struct Settings {
    pub(super) frequency: Real,
    pub(super) level: Real,
    pub(super) ramp_cycles: Real,
    pub(super) step: Real,
    pub(super) interval: Real,
    pub(super) maximum: Real,
    pub(super) schedule: bool,
    pub(super) end_contact: bool,
    pub(super) debounce: Real,
    pub(super) stroke: Real,
    pub(super) velocity: Real,
    pub(super) force: Real,
    pub(super) tolerance: Real,
    pub(super) rate: Real,
}

impl Settings {
    pub(super) fn power_on(cfg: &ShakerConfig, rate: Real) -> Settings {
        Settings {
            frequency: cfg.frequency,
            level: cfg.level,
            ramp_cycles: cfg.ramp_cycles,
            step: cfg.schedule_step,
            interval: cfg.schedule_interval,
            maximum: cfg.schedule_maximum,
            schedule: false,
            end_contact: false,
            debounce: cfg.contact_debounce,
            stroke: cfg.stroke_max,
            velocity: cfg.velocity_max,
            force: cfg.rated_force,
            tolerance: cfg.tolerance,
            rate,
        }
    }
}

/// A running level schedule: level k = `start + k step` from `t_start + k interval`.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct Schedule {
    pub(super) start: Real,
    pub(super) step: Real,
    pub(super) interval: Real,
    /// Index of the last level (`None`: no maximum, a zero step).
    pub(super) last: Option<u64>,
    /// Index of the next level to start.
    pub(super) next: u64,
}

/// A wall on the table: its rest coordinate along the axis, and whether the shaker took it
/// over from a fixed motion (and gives it back fixed at rest).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct TableWall {
    pub(super) id: WallId,
    pub(super) rest: Real,
    pub(super) took_over: bool,
}

/// One test, from `INITiate` until the next (kept after its end for the queries).
#[derive(Clone, Debug)]
pub(super) struct Run {
    pub(super) t_start: Real,
    pub(super) frequency: Real,
    pub(super) ramp: Ramp,
    pub(super) ramping: bool,
    /// The level the test holds or heads for (level k of a schedule) [m/s^2].
    pub(super) level: Real,
    /// `level` while testing, 0 while the table ramps down [m/s^2].
    pub(super) target: Real,
    /// Index of the schedule's current level.
    pub(super) index: u64,
    pub(super) schedule: Option<Schedule>,
    /// When the current hold began (RUNNING).
    pub(super) running_since: Option<Real>,
    pub(super) at_rest: bool,
    pub(super) walls: Option<Vec<TableWall>>,
    pub(super) released: bool,
    pub(super) cycle: i64,
    pub(super) fit_measured: CycleFit,
    pub(super) fit_demand: CycleFit,
    /// Since when the top cap has had no contact, and the level held then.
    pub(super) lost_since: Option<(Real, Real)>,
}

/// The VG-100 shaker twin. See the module docs of [`super`].
pub struct Shaker {
    pub(super) def: InstrumentDefinition,
    pub(super) cfg: ShakerConfig,
    pub(super) rig: TableRig,
    pub(super) set: Settings,
    pub(super) state: ShakerState,
    pub(super) reason: StopReason,
    pub(super) run: Option<Run>,
    pub(super) measured_level: Real,
    pub(super) contact: bool,
    pub(super) drive: Real,
    pub(super) failure: Option<Real>,
    pub(super) events: Vec<TwinEvent>,
    pub(super) errors: Vec<ErrorEntry>,
    pub(super) sensor_gain: Real,
    pub(super) missing_reported: bool,
    /// SI value of one unit of each telemetry channel.
    pub(super) scale: [Real; 7],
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

/// A bound for messages: four significant digits, rounded towards zero (a value the user can
/// enter and have accepted).
pub(super) fn show_floor(x: Real) -> String {
    if !(x.is_finite() && x > 0.0) {
        return show(x);
    }
    let scale = 10f64.powi(3 - x.log10().floor() as i32);
    fmt_number((x * scale * (1.0 + 1e-12)).floor() / scale)
}

pub(super) fn flag(b: bool) -> String {
    if b { "1" } else { "0" }.to_string()
}

pub(super) fn conflict(detail: String) -> ErrorEntry {
    ErrorEntry::with_detail(ErrorCode::SettingsConflict, detail)
}

pub(super) fn out_of_range(detail: String) -> ErrorEntry {
    ErrorEntry::with_detail(ErrorCode::DataOutOfRange, detail)
}

impl Shaker {
    /// The shipped definition, `instruments/vg-100.toml`.
    pub fn builtin_definition() -> Result<InstrumentDefinition, DefinitionError> {
        InstrumentDefinition::parse(
            "built-in instruments/vg-100.toml",
            include_str!("../../../instruments/vg-100.toml"),
            &SPEC,
        )
    }

    /// A shaker at power-on (IDLE) from a definition checked against [`SPEC`], driving `rig`.
    /// Settings it cannot use are reported by [`ShakerConfig::check`], a rig that does not
    /// fit the world by [`TableRig::check`]; the twin never panics on either.
    pub fn new(definition: InstrumentDefinition, mut rig: TableRig) -> Shaker {
        let cfg = ShakerConfig::from_definition(&definition);
        rig.axis = rig.unit_axis();
        let set = Settings::power_on(&cfg, definition.telemetry.rate);
        let scale = channel_scale(&definition);
        Shaker {
            def: definition,
            cfg,
            rig,
            set,
            state: ShakerState::Idle,
            reason: StopReason::None,
            run: None,
            measured_level: 0.0,
            contact: false,
            drive: 0.0,
            failure: None,
            events: Vec::new(),
            errors: Vec::new(),
            sensor_gain: 1.0,
            missing_reported: false,
            scale,
        }
    }

    /// The controller's state.
    pub fn state(&self) -> ShakerState {
        self.state
    }

    /// Why the last test stopped.
    pub fn reason(&self) -> StopReason {
        self.reason
    }

    /// The settings read from the definition, SI.
    pub fn config(&self) -> &ShakerConfig {
        &self.cfg
    }

    /// Fault injection for tests: the control accelerometer reads `gain` times the truth.
    #[cfg(test)]
    pub(crate) fn set_sensor_gain(&mut self, gain: Real) {
        self.sensor_gain = gain;
    }

    /// Armature plus payload [kg].
    pub(super) fn moving_mass(&self) -> Real {
        self.cfg.armature_mass + self.rig.payload_mass
    }

    pub(super) fn event(&mut self, time: Real, message: String) {
        self.events.push(TwinEvent { time, message });
    }

    /// Whether the table is moving (or about to).
    pub(super) fn in_motion(&self) -> bool {
        self.run.as_ref().is_some_and(|r| !r.at_rest)
    }

    pub(super) fn schedule_running(&self) -> bool {
        self.state.is_testing() && self.run.as_ref().is_some_and(|r| r.schedule.is_some())
    }

    /// SI value of one wire unit of command `id`'s first parameter (1 if it has none).
    pub(super) fn factor(&self, id: &str) -> Real {
        self.def
            .commands
            .iter()
            .find(|c| c.id == id)
            .and_then(|c| c.params.first())
            .map_or(1.0, |p| match p.kind {
                ParamKind::Number { factor, .. } => factor,
                _ => 1.0,
            })
    }

    pub(super) fn wire(&self, id: &str, si: Real) -> String {
        fmt_number(si / self.factor(id))
    }
}

impl Twin for Shaker {
    fn definition(&self) -> &InstrumentDefinition {
        &self.def
    }

    fn execute(&mut self, command: &Command, now: Real) -> Result<Option<String>, ErrorEntry> {
        self.command(command, now)
    }

    fn reset(&mut self, now: Real) {
        self.set = Settings::power_on(&self.cfg, self.def.telemetry.rate);
        if self.state.is_testing() {
            self.state = ShakerState::Stopping;
            self.reason = StopReason::User;
            self.ramp_down(now, self.set.ramp_cycles);
            self.event(now, "*RST: stopping".to_string());
        }
    }

    fn busy(&self) -> bool {
        let run = self.run.as_ref();
        match self.state {
            ShakerState::Starting | ShakerState::Changing | ShakerState::Stopping => true,
            ShakerState::Running => {
                self.set.end_contact || run.is_some_and(|r| r.schedule.is_some())
            }
            ShakerState::Aborted | ShakerState::Ended => run.is_some_and(|r| !r.at_rest),
            ShakerState::Idle => false,
        }
    }

    fn tick(&mut self, world: &mut World, now: Real) -> Vec<TwinEvent> {
        self.contact = self.top_contact(world);
        if self.run.is_some() {
            self.attach(world, now);
            self.advance(now);
            if self.state.is_testing() {
                // A limit lowered below the running level trips here.
                let (level, f) = self
                    .run
                    .as_ref()
                    .map_or((0.0, 1.0), |r| (r.level, r.frequency));
                if let Some((reason, why)) = self.level_need(level, f) {
                    self.trip(reason, now, format!("the running level {why}"));
                }
            }
            if self.run.as_ref().is_some_and(|r| r.at_rest) {
                self.move_table(world, now);
            }
        }
        std::mem::take(&mut self.events)
    }

    fn drive(&mut self, world: &mut World, t_end: Real) {
        if self.run.is_none() {
            return;
        }
        // The sensors are read, and the checks run, at the start of the step (the world's
        // state); the walls are placed where the table is at its end, where the step
        // evaluates its forces.
        let now = world.time;
        self.attach(world, now);
        self.advance(now);
        self.observe(world, now);
        self.advance(t_end);
        self.move_table(world, t_end);
    }

    fn take_errors(&mut self) -> Vec<ErrorEntry> {
        std::mem::take(&mut self.errors)
    }

    fn interlock(&mut self, world: &World, now: Real, cause: &str) {
        let axis = self.rig.axis;
        let moving = self.run.as_ref().is_some_and(|r| !r.at_rest);
        if let Some(run) = self.run.as_mut() {
            // The amplifier is cut: the table stops where the rolled-back world has it
            // (its rest position is taken there, so it does not jump), and is given back.
            if let Some(walls) = run.walls.as_mut() {
                for tw in walls.iter_mut() {
                    if let Some(w) = world.walls.walls.get(tw.id.0 as usize) {
                        tw.rest = w.origin.dot(&axis);
                    }
                }
            }
            run.ramping = false;
            run.schedule = None;
            run.target = 0.0;
            run.running_since = None;
            run.lost_since = None;
            run.at_rest = true;
        }
        let detail = format!("INTERLOCK: the simulation {cause}");
        if moving {
            self.state = if self.state.is_testing() || self.state == ShakerState::Stopping {
                ShakerState::Aborted
            } else {
                self.state
            };
            self.reason = StopReason::Interlock;
            self.measured_level = 0.0;
            self.drive = 0.0;
            self.event(now, format!("ABORTED {detail}; table stopped"));
        }
        self.errors
            .push(ErrorEntry::with_detail(ErrorCode::ExecutionError, detail));
    }

    fn sample_rate(&self) -> Real {
        self.set.rate
    }

    fn sample(&mut self, world: &World, now: Real) -> Vec<Real> {
        let (m, level) = match &self.run {
            Some(run) if !run.at_rest => (
                table_motion(&run.ramp, run.frequency, run.t_start, now),
                run.target,
            ),
            _ => (Motion::default(), 0.0),
        };
        let required = self.moving_mass() * m.a - self.particle_force(world);
        let contact = if self.top_contact(world) { 1.0 } else { 0.0 };
        let si = [
            now,
            m.a,
            m.a * self.sensor_gain,
            m.x,
            required / self.cfg.rated_force,
            level,
            contact,
        ];
        si.iter().zip(&self.scale).map(|(x, s)| x / s).collect()
    }
}
