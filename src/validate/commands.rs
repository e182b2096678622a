//! Recorded command lines read back the way the instrument read them: split into program
//! units, matched against the instrument's definition, arguments converted to SI with the
//! same code the twin's front panel uses ([`crate::twin::device`]). A unit the front panel
//! would have refused (an unknown header, a value out of range) is left out: it changed
//! nothing.

use crate::math::Real;
use crate::protocol::{parse_program_message, CommonCommand};
use crate::twin::device::parse_args;
use crate::twin::{Arg, InstrumentDefinition};

/// One program unit of a recorded line.
#[derive(Clone, Debug, PartialEq)]
pub(crate) enum Unit {
    /// A common command (`*RST`, `*OPC?`, ...), and whether it was the query form.
    Common(CommonCommand, bool),
    /// A set command of the definition: its id and arguments [SI].
    Set(String, Vec<Arg>),
    /// A query of the definition, by id.
    Query(String),
}

impl Unit {
    /// Whether this unit holds the rest of its line until the instrument is idle.
    pub fn waits(&self) -> bool {
        matches!(
            self,
            Unit::Common(CommonCommand::Opc, true) | Unit::Common(CommonCommand::Wai, _)
        )
    }
}

/// The units of `line` the instrument with `definition` would have taken (all the common
/// ones when there is no definition).
pub(crate) fn decode(definition: Option<&InstrumentDefinition>, line: &str) -> Vec<Unit> {
    let (units, _) = parse_program_message(line);
    units
        .iter()
        .filter_map(|unit| {
            if let Some(common) = unit.common() {
                return Some(Unit::Common(common, unit.query));
            }
            let def = definition?.lookup(unit).ok()?;
            if unit.query {
                return def.query.then(|| Unit::Query(def.id.clone()));
            }
            if !def.set {
                return None;
            }
            let args = parse_args(def, &unit.params).ok()?;
            Some(Unit::Set(def.id.clone(), args))
        })
        .collect()
}

/// Whether `line` holds (has an `*OPC?` or a `*WAI`).
pub(crate) fn holds(line: &str) -> bool {
    decode(None, line).iter().any(Unit::waits)
}

/// The first argument as a number [SI].
pub(crate) fn number(args: &[Arg]) -> Option<Real> {
    match args.first()? {
        Arg::Number(x) => Some(*x),
        Arg::Integer(i) => Some(*i as Real),
        _ => None,
    }
}

/// The first argument as ON/OFF.
pub(crate) fn flag(args: &[Arg]) -> Option<bool> {
    match args.first()? {
        Arg::Bool(b) => Some(*b),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::twin::Shaker;
    use crate::units::STANDARD_GRAVITY as G;

    #[test]
    fn lines_read_as_the_shaker_reads_them() {
        let def = Shaker::builtin_definition().unwrap();
        let units = decode(
            Some(&def),
            "SOUR:FREQ 20;:SOURce:LEVel 0.3 G;:SCHED:STAT ON;INT 10 s;:INIT;*OPC?",
        );
        assert_eq!(units.len(), 6, "{units:?}");
        assert_eq!(
            units[0],
            Unit::Set("source.frequency".into(), vec![Arg::Number(20.0)])
        );
        let Unit::Set(id, args) = &units[1] else {
            panic!("{units:?}")
        };
        assert_eq!(id, "source.level");
        assert!((number(args).unwrap() - 0.3 * G).abs() < 1e-12);
        assert_eq!(
            flag(match &units[2] {
                Unit::Set(_, a) => a,
                _ => panic!(),
            }),
            Some(true)
        );
        assert_eq!(units[4], Unit::Set("initiate".into(), vec![]));
        assert_eq!(
            units[3],
            Unit::Set("schedule.interval".into(), vec![Arg::Number(10.0)])
        );
        assert!(units[5].waits());
        // SCPI's compound headers: `LEV` after `SOUR:FREQ` is `SOUR:LEV`, `INIT` after it is
        // `SOUR:INIT`, which the shaker does not have.
        assert_eq!(decode(Some(&def), "SOUR:FREQ 20;LEV 1;INIT").len(), 2);
        // Refused units change nothing: out of range, unknown header.
        assert!(decode(Some(&def), "SOUR:FREQ 3 kHz;FOO:BAR 1").is_empty());
        assert!(holds("TEST:STAR;*OPC?"));
        assert!(holds("*WAI;MEAS:LOAD?"));
        assert!(!holds("*OPC;MEAS:LOAD?"));
    }
}
