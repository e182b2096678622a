//! The frame's states and the settings of its test method: the frame state machine's states,
//! the reasons the crosshead stops, what it is doing, and what `*RST` sets back.

use crate::math::Real;

use super::rig::Fixture;
use super::spec::FrameConfig;

/// The frame's operating state (`FRAMe:STATe?`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum FrameState {
    /// Restricted: power-on, `*RST`, after a return, after the caution timeout. Jogs,
    /// fixture and load-cell changes are allowed here only.
    Setup,
    /// Caution ("ready to test"): `TEST:STARt` must follow within the caution timeout.
    Ready,
    /// A test is running.
    Testing,
    /// A test ended; the crosshead holds its position.
    Stopped,
    /// `FRAMe:RETurn` is moving the crosshead back.
    Returning,
}

impl FrameState {
    /// The keyword `FRAMe:STATe?` replies.
    pub fn keyword(self) -> &'static str {
        match self {
            FrameState::Setup => "SETUP",
            FrameState::Ready => "READY",
            FrameState::Testing => "TESTING",
            FrameState::Stopped => "STOPPED",
            FrameState::Returning => "RETURNING",
        }
    }

    /// What to do to get out of this state, for refusals.
    pub(super) fn hint(self) -> &'static str {
        match self {
            FrameState::Setup => "FRAMe:UNLock first",
            FrameState::Ready => "TEST:STARt, or wait for the caution timeout",
            FrameState::Testing => "TEST:STOP first",
            FrameState::Stopped => "FRAMe:RETurn first",
            FrameState::Returning => "wait for the return, or CROSshead:STOP",
        }
    }
}

/// Why the crosshead last stopped (`TEST:REASon?`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum StopReason {
    /// Power-on, `*RST`, or while it moves.
    None,
    /// `TEST:END:EXTension` reached.
    EndExtension,
    /// `TEST:END:STRain` reached.
    EndStrain,
    /// `TEST:END:LOAD` reached.
    EndLoad,
    /// `TEST:END:DROP`: the load dropped from its peak.
    EndDrop,
    /// `TEST:END:CONTact`: the fixture lost contact.
    EndContact,
    /// `LIMit:LOAD` tripped.
    LimitLoad,
    /// `LIMit:EXTension:UPPer` or `:LOWer` reached.
    LimitExtension,
    /// The frame's travel ends there.
    LimitTravel,
    /// The load cell's overload protection tripped.
    Overload,
    /// `TEST:STOP` or `CROSshead:STOP`.
    Stop,
    /// A jog arrived.
    Target,
    /// A return arrived.
    Return,
    /// The lab's interlock: the DEM's blow-up guard tripped (a command drove the
    /// crosshead where the simulation cannot follow).
    Interlock,
}

impl StopReason {
    /// The keyword `TEST:REASon?` replies.
    pub fn keyword(self) -> &'static str {
        match self {
            StopReason::None => "NONE",
            StopReason::EndExtension => "END:EXTENSION",
            StopReason::EndStrain => "END:STRAIN",
            StopReason::EndLoad => "END:LOAD",
            StopReason::EndDrop => "END:DROP",
            StopReason::EndContact => "END:CONTACT",
            StopReason::LimitLoad => "LIMIT:LOAD",
            StopReason::LimitExtension => "LIMIT:EXTENSION",
            StopReason::LimitTravel => "LIMIT:TRAVEL",
            StopReason::Overload => "OVERLOAD",
            StopReason::Stop => "STOP",
            StopReason::Target => "TARGET",
            StopReason::Return => "RETURN",
            StopReason::Interlock => "INTERLOCK",
        }
    }

    /// Whether the stop is a protection that queues an error (`-200`).
    pub fn is_fault(self) -> bool {
        matches!(
            self,
            StopReason::LimitLoad
                | StopReason::LimitExtension
                | StopReason::LimitTravel
                | StopReason::Overload
                | StopReason::Interlock
        )
    }
}

/// What the crosshead is doing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Motion {
    /// Holding its position.
    Idle,
    /// A test at the set speed and direction.
    Test,
    /// A jog to a position [m].
    Jog(Real),
    /// A return to a position [m].
    Return(Real),
}

/// The end-of-test criteria (OR-ed), SI.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct EndCriteria {
    /// Extension [m].
    pub extension: Option<Real>,
    /// Strain [-].
    pub strain: Option<Real>,
    /// Load [N].
    pub load: Option<Real>,
    /// Drop from the peak [-].
    pub drop: Option<Real>,
    /// Peak the drop criterion needs first [N].
    pub drop_minimum: Real,
    /// Loss of contact.
    pub contact: bool,
}

/// The operator's limits, SI.
#[derive(Clone, Debug, Default, PartialEq)]
pub(super) struct Limits {
    /// |load| [N].
    pub load: Option<Real>,
    /// Upper extension [m].
    pub upper: Option<Real>,
    /// Lower extension [m].
    pub lower: Option<Real>,
}

/// Everything `*RST` sets back: the test method.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct Method {
    /// Crosshead speed [m/s].
    pub speed: Real,
    /// Test direction: +1 up, -1 down.
    pub direction: Real,
    /// Gauge length [m].
    pub gauge_length: Real,
    /// Specimen diameter [m].
    pub diameter: Real,
    /// Sample rate [Hz].
    pub rate: Real,
    /// End criteria.
    pub end: EndCriteria,
    /// Limits.
    pub limits: Limits,
}

impl Method {
    pub(super) fn power_on(config: &FrameConfig, fixture: Fixture) -> Method {
        Method {
            speed: config.speed,
            direction: fixture.working_sign(),
            gauge_length: config.gauge_length,
            diameter: config.diameter,
            rate: config.rate,
            end: EndCriteria {
                extension: None,
                strain: None,
                load: None,
                drop: None,
                drop_minimum: config.drop_minimum,
                contact: false,
            },
            limits: Limits::default(),
        }
    }
}
