//! Instrument twins as synchronous state machines on simulation time.
//!
//! A twin (the Instron 5800 frame, the VG-100 shaker, the clamshell mould) never touches a
//! socket or a clock of its own. The lab bench (`crate::lab`) owns the simulation clock and
//! calls, in simulation time:
//!
//! - [`Twin::execute`] for each command a client sent, at the first control tick after it
//!   arrived (the [`Device`] in front of the twin parses lines, answers the IEEE 488.2 common
//!   commands and keeps the error queue; the twin sees only its own, already checked
//!   commands);
//! - [`Twin::tick`] once per control tick, where the twin applies its state to the DEM world
//!   (wall motions, pours, removals) and reads it back (loads, positions) to run its control
//!   logic: limits, end-of-test criteria, level schedules;
//! - [`Twin::drive`] before every DEM step (with the time at the step's end), for twins whose
//!   walls follow a law finer than the control tick (the crosshead, the shaker table's sine);
//! - [`Twin::take_errors`] after each tick: errors the twin raised on its own go to its
//!   error queue;
//! - [`Twin::sample`] at the twin's acquisition rate, for its telemetry;
//! - [`Twin::interlock`] in the live lab, when a step blew up: the world is rolled back to
//!   the tick's start and every twin stops what it drives.
//!
//! What each twin is (identity, commands with units and ranges, telemetry channels, limits)
//! is data: its definition file under `instruments/` ([`definition`]).

pub mod clamshell;
pub mod definition;
pub mod device;
pub mod instron;
pub mod reference;
pub mod shaker;
#[cfg(test)]
pub(crate) mod testing;

pub use clamshell::{Clamshell, MouldRig};
pub use definition::{
    ChannelDef, CommandDef, CommandSpec, DefinitionError, Identity, InstrumentDefinition, ParamDef,
    ParamKind, ParamKindSpec, ParamSpec, TelemetryDef, TwinSpec,
};
pub use device::{Arg, Command, Device, Response};
pub use instron::Instron;
pub use shaker::{Shaker, TableRig};

use crate::dem::World;
use crate::math::Real;
use crate::protocol::ErrorEntry;

/// Something a twin did on its own (a limit tripped, a test ended, a level step), for the
/// log and the recording.
#[derive(Clone, Debug, PartialEq)]
pub struct TwinEvent {
    /// Simulation time [s].
    pub time: Real,
    /// What happened, in the instrument's words.
    pub message: String,
}

/// An instrument twin. See the module docs for when the bench calls what.
pub trait Twin: Send {
    /// The definition the twin was built from.
    fn definition(&self) -> &InstrumentDefinition;

    /// Executes one command (already matched to its definition, its arguments parsed,
    /// converted to SI and range-checked) at simulation time `now` [s]. A query returns
    /// `Ok(Some(reply))`, a command `Ok(None)`. A command the instrument cannot obey in its
    /// state, or over one of its limits, is refused with an error-queue entry (usually
    /// `-221 Settings conflict` or `-222 Data out of range`, with a detail saying why).
    fn execute(&mut self, command: &Command, now: Real) -> Result<Option<String>, ErrorEntry>;

    /// `*RST`: back to the power-on settings (motion stopped, limits and rates to their
    /// defaults). What is physically in the world stays where it is.
    fn reset(&mut self, now: Real);

    /// Whether an overlapped operation is in progress (a move, a return, a pour settling, a
    /// mould opening): `*OPC?` waits until it is not.
    fn busy(&self) -> bool;

    /// One control tick at `now` [s]: apply the twin's state to `world` and read it back.
    /// Returns what happened on its own.
    fn tick(&mut self, world: &mut World, now: Real) -> Vec<TwinEvent>;

    /// Called before each DEM step with `t_end` [s], the time at the end of that step: set
    /// driven walls to their position and velocity at `t_end`, since the step evaluates its
    /// forces there (the pipeline does not move `External` walls). The default does nothing.
    fn drive(&mut self, _world: &mut World, _t_end: Real) {}

    /// Errors the twin raised on its own since the last call (an overload, a limit that
    /// stopped the crosshead, an abort): the bench queues them at each control tick, after
    /// [`Twin::tick`], as if a command had failed. The default has none.
    fn take_errors(&mut self) -> Vec<ErrorEntry> {
        Vec::new()
    }

    /// An interlock: the DEM's blow-up guard tripped (`cause` says what it found) and the
    /// bench rolled `world` back to the start of the control tick at `now` [s], as if the
    /// tick had not happened. The twin stops every motion and operation it drives, as a
    /// real instrument's interlock does (the crosshead holds, the table stops, the hopper
    /// closes and the halves stop), takes back from `world` where its walls stand, queues
    /// an error (through [`Twin::take_errors`]) and reports an event. Settings are kept.
    /// The default (a twin that drives nothing) does nothing.
    fn interlock(&mut self, _world: &World, _now: Real, _cause: &str) {}

    /// Current acquisition rate [Hz].
    fn sample_rate(&self) -> Real;

    /// One telemetry sample at `now` [s]: a value per channel of the definition, in order.
    fn sample(&mut self, world: &World, now: Real) -> Vec<Real>;
}
