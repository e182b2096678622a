//! The SCPI front panel of a twin: lines in, replies out, the error queue and status registers.
//!
//! A [`Device`] sits between a transport and a [`Twin`]. For each line it parses the program
//! message, answers what every IEEE 488.2 / SCPI-99 instrument answers itself, matches the
//! rest against the twin's definition, checks and converts the arguments, and hands the twin a
//! [`Command`]. Replies of one line's queries are joined with `;` into one reply line, as
//! IEEE 488.2 says; a line without queries gets no reply.
//!
//! Answered here, for every twin:
//!
//! | wire form | reply / effect |
//! |---|---|
//! | `*IDN?` | `manufacturer,model,serial,firmware` from the definition |
//! | `*RST` | the twin's power-on settings (the error queue and ESR are kept) |
//! | `*CLS` | clears the error queue and the ESR |
//! | `*OPC` | sets ESR bit 0 (OPC) once no operation is pending |
//! | `*OPC?` | `1` once no operation is pending (the reply waits in simulation time) |
//! | `*WAI` | later commands wait until no operation is pending |
//! | `*ESR?` | the ESR as a decimal number, then clears it |
//! | `*ESE <n>`, `*ESE?` | event status enable mask |
//! | `*SRE <n>`, `*SRE?` | service request enable mask |
//! | `*STB?` | the status byte (bit 2 error queue not empty, bit 5 ESB, bit 6 MSS) |
//! | `*TST?` | `0` (self-test passed) |
//! | `SYSTem:ERRor[:NEXT]?` | the oldest error, `-113,"Undefined header;..."`, or `0,"No error"` |
//! | `SYSTem:ERRor:COUNt?` | the number of queued errors |
//! | `SYSTem:VERSion?` | `1999.0` (the SCPI version followed) |
//!
//! Errors are queued, never replied: `-102` syntax, `-104` a string where a number goes,
//! `-108` too many parameters, `-109` a missing one, `-113` an unknown header (or a query form
//! that does not exist), `-131` a unit that does not fit, `-221` a state conflict, `-222` a
//! value out of range, `-224` a keyword not in the list, `-363` an over-long line. Each entry
//! carries a detail after `;` that says what was wrong and what is allowed.
//!
//! `*OPC?` and `*WAI` hold the rest of their line, and later lines of the same client, until
//! the twin is no longer busy; the bench calls [`Device::resume_for`] at each control tick.
//! Each client is held on its own (IEEE 488.2: the wait is the sender's): while one waits,
//! the others' lines are taken as usual, and one of them may end the operation waited for
//! (`TEST:STOP`, `ABORt`). [`Device::release`] lets a held line go (a device clear, a
//! client that hung up). The error queue and the status registers are the instrument's,
//! shared by all its clients, as on the real thing.

use std::collections::{BTreeMap, VecDeque};

use crate::math::Real;
use crate::protocol::{
    parse_number, parse_program_message, CommonCommand, ErrorCode, ErrorEntry, ErrorQueue,
    FrameError, HeaderPattern, Parameter, ProgramUnit, StatusRegisters,
};

use super::definition::{CommandDef, ParamKind};
use super::Twin;

/// A parsed, checked argument, in SI.
#[derive(Clone, Debug, PartialEq)]
pub enum Arg {
    /// A number [SI].
    Number(Real),
    /// An integer.
    Integer(i64),
    /// A keyword: the index of the matching choice and its long form in capitals.
    Keyword(usize, String),
    /// ON/OFF.
    Bool(bool),
    /// A string.
    Text(String),
}

impl Arg {
    /// The number [SI]; a programming error for another kind (the definition check makes
    /// the kinds match the code).
    pub fn number(&self) -> Real {
        match self {
            Arg::Number(x) => *x,
            Arg::Integer(i) => *i as Real,
            other => panic!("expected a number argument, got {other:?}"),
        }
    }

    /// The keyword's long form in capitals.
    pub fn keyword(&self) -> &str {
        match self {
            Arg::Keyword(_, k) => k,
            other => panic!("expected a keyword argument, got {other:?}"),
        }
    }

    /// The boolean.
    pub fn flag(&self) -> bool {
        match self {
            Arg::Bool(b) => *b,
            other => panic!("expected an ON/OFF argument, got {other:?}"),
        }
    }

    /// The integer.
    pub fn integer(&self) -> i64 {
        match self {
            Arg::Integer(i) => *i,
            other => panic!("expected an integer argument, got {other:?}"),
        }
    }

    /// The string.
    pub fn text(&self) -> &str {
        match self {
            Arg::Text(s) => s,
            other => panic!("expected a string argument, got {other:?}"),
        }
    }
}

/// One instrument command, ready for [`Twin::execute`].
#[derive(Clone, Debug)]
pub struct Command<'a> {
    /// Its definition (`def.id` says which command).
    pub def: &'a CommandDef,
    /// The query form.
    pub query: bool,
    /// Arguments of the set form, in order (optional ones left out are absent).
    pub args: Vec<Arg>,
}

impl Command<'_> {
    /// The command's id.
    pub fn id(&self) -> &str {
        &self.def.id
    }
}

/// What a line produced.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Response {
    /// Done: the reply line, if the line had queries.
    Done(Option<String>),
    /// Waiting for a pending operation (`*OPC?`, `*WAI`): see [`Device::resume`].
    Held,
}

struct Held {
    units: VecDeque<ProgramUnit>,
    replies: Vec<String>,
    trailing: Option<ErrorEntry>,
}

/// Who sent a line: each client's `*OPC?` or `*WAI` holds that client's line alone (the
/// lab numbers its connections from 1).
pub type Client = u64;

/// The client of [`Device::handle_line`] and [`Device::resume`]: the front panel (a
/// procedure, a test).
pub const PANEL: Client = 0;

/// The front panel of one twin. See the module docs.
pub struct Device {
    twin: Box<dyn Twin>,
    errors: ErrorQueue,
    status: StatusRegisters,
    /// The rest of each client's line that waits for an operation.
    held: BTreeMap<Client, Held>,
    opc_armed: bool,
    system: [HeaderPattern; 3],
}

impl Device {
    /// A device in front of `twin`, as after power-on.
    pub fn new(twin: Box<dyn Twin>) -> Device {
        let pattern = |p| HeaderPattern::new(p).expect("valid pattern");
        Device {
            twin,
            errors: ErrorQueue::new(),
            status: StatusRegisters::power_on(),
            held: BTreeMap::new(),
            opc_armed: false,
            system: [
                pattern("SYSTem:ERRor[:NEXT]"),
                pattern("SYSTem:ERRor:COUNt"),
                pattern("SYSTem:VERSion"),
            ],
        }
    }

    /// The twin.
    pub fn twin(&self) -> &dyn Twin {
        self.twin.as_ref()
    }

    /// The twin, to tick it.
    pub fn twin_mut(&mut self) -> &mut dyn Twin {
        self.twin.as_mut()
    }

    /// Whether a line of any client is waiting for a pending operation.
    pub fn is_held(&self) -> bool {
        !self.held.is_empty()
    }

    /// Whether a line of `client` is waiting for a pending operation (its next lines must
    /// wait too).
    pub fn is_held_by(&self, client: Client) -> bool {
        self.held.contains_key(&client)
    }

    /// Queues an error, setting its ESR bit.
    pub fn report(&mut self, entry: impl Into<ErrorEntry>) {
        self.status.report(&mut self.errors, entry);
    }

    /// Number of queued errors.
    pub fn error_count(&self) -> usize {
        self.errors.len()
    }

    /// Handles one line of the front panel ([`PANEL`]); see [`Device::handle_line_from`].
    pub fn handle_line(&mut self, line: Result<&str, &FrameError>, now: Real) -> Response {
        self.handle_line_from(PANEL, line, now)
    }

    /// Handles one line of `client` (or the framing error that replaced it) at `now` [s].
    /// Must not be called while [`Device::is_held_by`] that client.
    pub fn handle_line_from(
        &mut self,
        client: Client,
        line: Result<&str, &FrameError>,
        now: Real,
    ) -> Response {
        debug_assert!(
            !self.held.contains_key(&client),
            "a held client sends no new lines"
        );
        let line = match line {
            Ok(line) => line,
            Err(e) => {
                self.report(ErrorEntry::with_detail(e.scpi_code(), e.to_string()));
                return Response::Done(None);
            }
        };
        let (units, error) = parse_program_message(line);
        self.held.insert(
            client,
            Held {
                units: units.into(),
                replies: Vec::new(),
                trailing: error.map(|e| e.to_entry()),
            },
        );
        self.run(client, now)
    }

    /// At a control tick: `*OPC` (the command) sets the ESR's OPC bit once no operation is
    /// pending.
    pub fn poll(&mut self) {
        if self.opc_armed && !self.twin.busy() {
            self.opc_armed = false;
            self.status.set_operation_complete();
        }
    }

    /// At a control tick, for the front panel alone: [`Device::poll`], then
    /// [`Device::resume_for`] the front panel.
    pub fn resume(&mut self, now: Real) -> Option<Option<String>> {
        self.poll();
        self.resume_for(PANEL, now)
    }

    /// At a control tick (after [`Device::poll`]): continues `client`'s held line if the
    /// operation it waits for is done. `Some(reply)` when the line finished (the reply line,
    /// if any); `None` while still held or when nothing was held.
    pub fn resume_for(&mut self, client: Client, now: Real) -> Option<Option<String>> {
        if !self.held.contains_key(&client) || self.twin.busy() {
            return None;
        }
        match self.run(client, now) {
            Response::Done(reply) => Some(reply),
            Response::Held => None,
        }
    }

    /// Lets `client`'s held line go (a device clear, or the client hung up): the rest of it
    /// is not executed, its replies are dropped. Returns whether a line was held.
    pub fn release(&mut self, client: Client) -> bool {
        self.held.remove(&client).is_some()
    }

    /// Runs `client`'s held units until one has to wait or all are done.
    fn run(&mut self, client: Client, now: Real) -> Response {
        loop {
            let Some(held) = self.held.get_mut(&client) else {
                return Response::Done(None);
            };
            let Some(unit) = held.units.pop_front() else {
                let held = self.held.remove(&client).expect("held");
                if let Some(e) = held.trailing {
                    self.report(e);
                }
                let reply = (!held.replies.is_empty()).then(|| held.replies.join(";"));
                return Response::Done(reply);
            };
            match self.unit(&unit, now) {
                Step::Reply(r) => self.held.get_mut(&client).expect("held").replies.push(r),
                Step::Nothing => {}
                Step::Error(e) => self.report(e),
                Step::Wait(unit) => {
                    // Put the waiting unit back; resume_for() retries it when the twin is
                    // idle.
                    self.held
                        .get_mut(&client)
                        .expect("held")
                        .units
                        .push_front(unit);
                    return Response::Held;
                }
            }
        }
    }

    fn unit(&mut self, unit: &ProgramUnit, now: Real) -> Step {
        if let Some(common) = unit.common() {
            return self.common(common, unit, now);
        }
        if matches!(unit.header, crate::protocol::Header::Common(_)) {
            return Step::Error(ErrorEntry::with_detail(
                ErrorCode::UndefinedHeader,
                format!("{} is not a common command of this instrument", unit.header),
            ));
        }
        let path = unit.path();
        if self.system[0].match_path(path).is_some() {
            return self.system_query(unit, || Step::Reply(String::new()), true);
        }
        if self.system[1].match_path(path).is_some() {
            let n = self.errors.len();
            return self.system_query(unit, || Step::Reply(n.to_string()), false);
        }
        if self.system[2].match_path(path).is_some() {
            return self.system_query(unit, || Step::Reply("1999.0".to_string()), false);
        }
        let def = match self.twin.definition().lookup(unit) {
            Ok(def) => def.clone(),
            Err(e) => return Step::Error(e.to_entry()),
        };
        if unit.query && !def.query {
            return Step::Error(ErrorEntry::with_detail(
                ErrorCode::UndefinedHeader,
                format!("{} has no query form", def.header.as_str()),
            ));
        }
        if !unit.query && !def.set {
            return Step::Error(ErrorEntry::with_detail(
                ErrorCode::UndefinedHeader,
                format!("{} is a query only; add ?", def.header.as_str()),
            ));
        }
        let args = if unit.query {
            if !unit.params.is_empty() {
                return Step::Error(ErrorEntry::with_detail(
                    ErrorCode::ParameterNotAllowed,
                    format!("{}? takes no parameters", def.header.as_str()),
                ));
            }
            Vec::new()
        } else {
            match parse_args(&def, &unit.params) {
                Ok(args) => args,
                Err(e) => return Step::Error(e),
            }
        };
        let command = Command {
            def: &def,
            query: unit.query,
            args,
        };
        match self.twin.execute(&command, now) {
            Ok(Some(reply)) => Step::Reply(reply),
            Ok(None) => Step::Nothing,
            Err(e) => Step::Error(e),
        }
    }

    fn system_query(
        &mut self,
        unit: &ProgramUnit,
        reply: impl FnOnce() -> Step,
        pop_error: bool,
    ) -> Step {
        if !unit.query {
            return Step::Error(ErrorEntry::with_detail(
                ErrorCode::UndefinedHeader,
                format!("{} is a query only; add ?", unit.header),
            ));
        }
        if !unit.params.is_empty() {
            return Step::Error(ErrorEntry::new(ErrorCode::ParameterNotAllowed));
        }
        if pop_error {
            return Step::Reply(self.errors.pop().to_string());
        }
        reply()
    }

    fn common(&mut self, common: CommonCommand, unit: &ProgramUnit, now: Real) -> Step {
        if !common.accepts(unit.query) {
            let form = if unit.query {
                "a query form"
            } else {
                "a set form"
            };
            return Step::Error(ErrorEntry::with_detail(
                ErrorCode::UndefinedHeader,
                format!(
                    "{}{} has no {form}",
                    unit.header,
                    if unit.query { "?" } else { "" }
                ),
            ));
        }
        let takes_mask = matches!(common, CommonCommand::Ese | CommonCommand::Sre) && !unit.query;
        if !takes_mask && !unit.params.is_empty() {
            return Step::Error(ErrorEntry::with_detail(
                ErrorCode::ParameterNotAllowed,
                format!("{} takes no parameters", unit.header),
            ));
        }
        match common {
            CommonCommand::Idn => Step::Reply(self.twin.definition().identity.idn()),
            CommonCommand::Rst => {
                self.twin.reset(now);
                self.opc_armed = false;
                Step::Nothing
            }
            CommonCommand::Cls => {
                self.errors.clear();
                self.status.clear();
                Step::Nothing
            }
            CommonCommand::Opc if unit.query => {
                if self.twin.busy() {
                    Step::Wait(unit.clone())
                } else {
                    Step::Reply("1".to_string())
                }
            }
            CommonCommand::Opc => {
                if self.twin.busy() {
                    self.opc_armed = true;
                } else {
                    self.status.set_operation_complete();
                }
                Step::Nothing
            }
            CommonCommand::Wai => {
                if self.twin.busy() {
                    Step::Wait(unit.clone())
                } else {
                    Step::Nothing
                }
            }
            CommonCommand::Esr => Step::Reply(self.status.read_and_clear_esr().to_string()),
            CommonCommand::Stb => {
                Step::Reply(self.status.stb(!self.errors.is_empty(), false).to_string())
            }
            CommonCommand::Tst => Step::Reply("0".to_string()),
            CommonCommand::Ese | CommonCommand::Sre if unit.query => {
                let mask = if common == CommonCommand::Ese {
                    self.status.ese()
                } else {
                    self.status.sre()
                };
                Step::Reply(mask.to_string())
            }
            CommonCommand::Ese | CommonCommand::Sre => {
                let mask = match mask_param(unit) {
                    Ok(m) => m,
                    Err(e) => return Step::Error(e),
                };
                if common == CommonCommand::Ese {
                    self.status.set_ese(mask);
                } else {
                    self.status.set_sre(mask);
                }
                Step::Nothing
            }
        }
    }
}

enum Step {
    Reply(String),
    Nothing,
    Error(ErrorEntry),
    Wait(ProgramUnit),
}

fn mask_param(unit: &ProgramUnit) -> Result<u8, ErrorEntry> {
    match unit.params.as_slice() {
        [] => Err(ErrorEntry::with_detail(
            ErrorCode::MissingParameter,
            format!("{} needs a mask 0..255", unit.header),
        )),
        [p] => {
            let (x, suffix) = p.to_number().map_err(|e| e.to_entry())?;
            if suffix.is_some() || x.fract() != 0.0 || !(0.0..=255.0).contains(&x) {
                return Err(ErrorEntry::with_detail(
                    ErrorCode::DataOutOfRange,
                    format!(
                        "{} {}: the mask is an integer 0..255",
                        unit.header,
                        p.as_str()
                    ),
                ));
            }
            Ok(x as u8)
        }
        _ => Err(ErrorEntry::new(ErrorCode::ParameterNotAllowed)),
    }
}

/// Checks and converts the parameters of a set command (also how the validator reads the
/// settings a recorded line made).
pub(crate) fn parse_args(def: &CommandDef, params: &[Parameter]) -> Result<Vec<Arg>, ErrorEntry> {
    let header = def.header.as_str();
    if params.len() > def.params.len() {
        return Err(ErrorEntry::with_detail(
            ErrorCode::ParameterNotAllowed,
            format!(
                "{header} takes {} parameter{}, {} given",
                def.params.len(),
                if def.params.len() == 1 { "" } else { "s" },
                params.len()
            ),
        ));
    }
    if let Some(missing) = def.params.get(params.len()).filter(|p| !p.optional) {
        return Err(ErrorEntry::with_detail(
            ErrorCode::MissingParameter,
            format!("{header} needs <{}>", missing.name),
        ));
    }
    let mut args = Vec::with_capacity(params.len());
    for (p, value) in def.params.iter().zip(params) {
        let text = value.as_str();
        let arg = match &p.kind {
            ParamKind::Number {
                dimension,
                unit,
                factor,
                min,
                max,
                default,
            } => {
                if let Parameter::Quoted(_) = value {
                    return Err(ErrorEntry::with_detail(
                        ErrorCode::DataTypeError,
                        format!("{header} <{}>: a number, not a string", p.name),
                    ));
                }
                let keyword = text.trim().to_ascii_uppercase();
                let x = match keyword.as_str() {
                    "MIN" | "MINIMUM" => *min,
                    "MAX" | "MAXIMUM" => *max,
                    "DEF" | "DEFAULT" => default.ok_or_else(|| {
                        ErrorEntry::with_detail(
                            ErrorCode::IllegalParameterValue,
                            format!("{header} <{}> has no default", p.name),
                        )
                    })?,
                    _ => {
                        let (x, suffix) = parse_number(text).map_err(|e| e.to_entry())?;
                        let f = match suffix.as_deref() {
                            None => *factor,
                            Some(s) => suffix_factor(*dimension, s).ok_or_else(|| {
                                ErrorEntry::with_detail(
                                    ErrorCode::InvalidSuffix,
                                    format!(
                                        "{header} <{}>: unit {s} is not {}",
                                        p.name,
                                        match dimension {
                                            Some(d) =>
                                                format!("{}; allowed: {}", d.noun(), d.allowed()),
                                            None => "allowed for a pure number; allowed: PCT"
                                                .to_string(),
                                        }
                                    ),
                                )
                            })?,
                        };
                        x * f
                    }
                };
                // Compare with a relative slack so that "1000 MM/MIN" is not refused for
                // being one rounding above a max of 1000 mm/min converted to SI.
                let slack = 1e-12 * min.abs().max(max.abs());
                if !(x >= min - slack && x <= max + slack) {
                    return Err(ErrorEntry::with_detail(
                        ErrorCode::DataOutOfRange,
                        format!(
                            "{header} {text}: <{}> must be {} to {} {unit}",
                            p.name,
                            fmt_number(min / factor),
                            fmt_number(max / factor)
                        ),
                    ));
                }
                Arg::Number(x.clamp(*min, *max))
            }
            ParamKind::Integer { min, max } => {
                let (x, suffix) = parse_number(text).map_err(|e| e.to_entry())?;
                if suffix.is_some() || x.fract() != 0.0 {
                    return Err(ErrorEntry::with_detail(
                        ErrorCode::DataTypeError,
                        format!("{header} <{}>: an integer, not {text}", p.name),
                    ));
                }
                if x < *min as Real || x > *max as Real {
                    return Err(ErrorEntry::with_detail(
                        ErrorCode::DataOutOfRange,
                        format!("{header} {text}: <{}> must be {min} to {max}", p.name),
                    ));
                }
                Arg::Integer(x as i64)
            }
            ParamKind::Keyword { choices } => {
                let found = choices
                    .iter()
                    .position(|c| matches!(value, Parameter::Token(_)) && c.matches(text.trim()));
                match found {
                    Some(i) => Arg::Keyword(i, choices[i].as_str().to_ascii_uppercase()),
                    None => {
                        let names: Vec<&str> = choices.iter().map(|c| c.as_str()).collect();
                        return Err(ErrorEntry::with_detail(
                            ErrorCode::IllegalParameterValue,
                            format!(
                                "{header} {text}: <{}> must be one of {}",
                                p.name,
                                names.join("|")
                            ),
                        ));
                    }
                }
            }
            ParamKind::Bool => match text.trim().to_ascii_uppercase().as_str() {
                "ON" | "1" => Arg::Bool(true),
                "OFF" | "0" => Arg::Bool(false),
                _ => {
                    return Err(ErrorEntry::with_detail(
                        ErrorCode::IllegalParameterValue,
                        format!("{header} {text}: <{}> must be ON|OFF|1|0", p.name),
                    ))
                }
            },
            ParamKind::Text => match value {
                Parameter::Quoted(s) => Arg::Text(s.clone()),
                Parameter::Token(_) => {
                    return Err(ErrorEntry::with_detail(
                        ErrorCode::DataTypeError,
                        format!("{header} <{}>: a quoted string", p.name),
                    ))
                }
            },
        };
        args.push(arg);
    }
    Ok(args)
}

/// SI factor of a wire suffix: units of the dimension compared without case; `PCT` for a
/// pure number.
fn suffix_factor(dimension: Option<crate::units::Dimension>, suffix: &str) -> Option<Real> {
    match dimension {
        Some(d) => d.factor_ignore_case(suffix),
        None if suffix.eq_ignore_ascii_case("PCT") => Some(0.01),
        None => None,
    }
}

/// A number for messages and replies: the shortest text that reads back to the same `f64`.
pub fn fmt_number(x: Real) -> String {
    // Round away the last-digit noise of unit conversions (1000 mm/min -> 999.9999999999999).
    let rounded: Real = format!("{x:.12e}").parse().unwrap_or(x);
    format!("{rounded}")
}

#[cfg(test)]
mod tests {
    //! The front panel over a tiny twin: common commands, argument checks, the error queue,
    //! and `*OPC?` waiting for a pending operation in simulation time.
    use super::*;
    use crate::dem::World;
    use crate::twin::definition::{
        CommandSpec, InstrumentDefinition, ParamKindSpec, ParamSpec, TwinSpec,
    };
    use crate::twin::TwinEvent;
    use crate::units::Dimension;

    const SPEC: TwinSpec = TwinSpec {
        twin: "demo",
        commands: &[
            CommandSpec {
                id: "speed",
                set: true,
                query: true,
                params: &[ParamSpec::required(ParamKindSpec::Number(Some(
                    Dimension::Velocity,
                )))],
            },
            CommandSpec {
                id: "move",
                set: true,
                query: false,
                params: &[ParamSpec::required(ParamKindSpec::Number(Some(
                    Dimension::Length,
                )))],
            },
            CommandSpec {
                id: "mode",
                set: true,
                query: true,
                params: &[ParamSpec::required(ParamKindSpec::Keyword)],
            },
        ],
        settings: &[],
        channels: &["time"],
    };

    const FILE: &str = r#"
twin = "demo"
[identity]
manufacturer = "granlab"
model = "DEMO"
serial = "7"
firmware = "1.0"
[telemetry]
rate = "100 Hz"
min_rate = "1 Hz"
max_rate = "1 kHz"
channels = [{ name = "time", unit = "s" }]
[[command]]
id = "speed"
header = "CROSshead:SPEed"
set = true
query = true
doc = "speed"
params = [{ name = "speed", kind = "number", dimension = "velocity", unit = "mm/min", min = "0.001 mm/min", max = "1000 mm/min", default = "5 mm/min" }]
[[command]]
id = "move"
header = "CROSshead:MOVE"
set = true
doc = "move by a distance at the speed"
params = [{ name = "distance", kind = "number", dimension = "length", unit = "mm", min = "-100 mm", max = "100 mm" }]
[[command]]
id = "mode"
header = "MODE"
set = true
query = true
doc = "mode"
params = [{ name = "mode", kind = "keyword", choices = ["COMPression", "BENDing"] }]
"#;

    /// Moves take |distance| / speed of simulation time.
    struct Demo {
        def: InstrumentDefinition,
        speed: Real,
        busy_until: Real,
        mode: String,
    }

    impl Twin for Demo {
        fn definition(&self) -> &InstrumentDefinition {
            &self.def
        }
        fn execute(&mut self, c: &Command, now: Real) -> Result<Option<String>, ErrorEntry> {
            match (c.id(), c.query) {
                ("speed", false) => self.speed = c.args[0].number(),
                ("speed", true) => return Ok(Some(fmt_number(self.speed * 60e3))),
                ("move", _) => self.busy_until = now + c.args[0].number().abs() / self.speed,
                ("mode", false) => self.mode = c.args[0].keyword().to_string(),
                ("mode", true) => return Ok(Some(self.mode.clone())),
                _ => unreachable!(),
            }
            Ok(None)
        }
        fn reset(&mut self, _now: Real) {
            self.speed = 5e-3 / 60.0;
        }
        fn busy(&self) -> bool {
            self.busy_until > 0.0
        }
        fn tick(&mut self, _world: &mut World, now: Real) -> Vec<TwinEvent> {
            if self.busy_until > 0.0 && now >= self.busy_until {
                self.busy_until = 0.0;
            }
            Vec::new()
        }
        fn sample_rate(&self) -> Real {
            100.0
        }
        fn sample(&mut self, _world: &World, now: Real) -> Vec<Real> {
            vec![now]
        }
    }

    fn device() -> Device {
        let def = InstrumentDefinition::parse("demo.toml", FILE, &SPEC).unwrap();
        Device::new(Box::new(Demo {
            def,
            speed: 5e-3 / 60.0,
            busy_until: 0.0,
            mode: "COMPRESSION".into(),
        }))
    }

    fn say(d: &mut Device, line: &str) -> Option<String> {
        match d.handle_line(Ok(line), 0.0) {
            Response::Done(r) => r,
            Response::Held => panic!("held"),
        }
    }

    #[test]
    fn common_commands_and_the_error_queue() {
        let mut d = device();
        assert_eq!(say(&mut d, "*IDN?").as_deref(), Some("granlab,DEMO,7,1.0"));
        assert_eq!(say(&mut d, "*RST"), None);
        assert_eq!(say(&mut d, "*ESR?").as_deref(), Some("128")); // PON
        assert_eq!(say(&mut d, "BOGUS"), None);
        assert_eq!(say(&mut d, "*STB?").as_deref(), Some("4"));
        assert_eq!(say(&mut d, "SYST:ERR:COUN?").as_deref(), Some("1"));
        assert_eq!(
            say(&mut d, "SYST:ERR?").as_deref(),
            Some(r#"-113,"Undefined header;undefined header "":BOGUS""""#)
        );
        assert_eq!(say(&mut d, "syst:err?").as_deref(), Some(r#"0,"No error""#));
        assert_eq!(say(&mut d, "*ESR?").as_deref(), Some("32")); // CME
        assert_eq!(
            say(&mut d, "*IDN?;*OPC?;*TST?").as_deref(),
            Some("granlab,DEMO,7,1.0;1;0")
        );
        assert_eq!(say(&mut d, "*ESE 36;*ESE?").as_deref(), Some("36"));
        say(&mut d, "*IDN");
        say(&mut d, "*CLS");
        assert_eq!(say(&mut d, "SYST:ERR?").as_deref(), Some(r#"0,"No error""#));
        assert_eq!(say(&mut d, "SYST:VERS?").as_deref(), Some("1999.0"));
    }

    #[test]
    fn arguments_are_checked_and_converted() {
        let mut d = device();
        let err = |d: &mut Device| say(d, "SYST:ERR?").unwrap();
        say(&mut d, "CROS:SPE 10");
        assert_eq!(say(&mut d, "CROS:SPE?").as_deref(), Some("10"));
        say(&mut d, "CROSSHEAD:SPEED 1 mm/s");
        assert_eq!(say(&mut d, "CROS:SPE?").as_deref(), Some("60"));
        say(&mut d, "CROS:SPE MAX");
        assert_eq!(say(&mut d, "CROS:SPE?").as_deref(), Some("1000"));
        say(&mut d, "CROS:SPE 1000 MM/MIN");
        assert_eq!(err(&mut d), r#"0,"No error""#);
        say(&mut d, "CROS:SPE 1001");
        assert_eq!(
            err(&mut d),
            r#"-222,"Data out of range;CROSshead:SPEed 1001: <speed> must be 0.001 to 1000 mm/min""#
        );
        say(&mut d, "CROS:SPE 5 HZ");
        assert!(err(&mut d).starts_with("-131,"));
        say(&mut d, "CROS:SPE fast");
        assert!(err(&mut d).starts_with("-104,"));
        say(&mut d, "CROS:SPE");
        assert_eq!(
            err(&mut d),
            r#"-109,"Missing parameter;CROSshead:SPEed needs <speed>""#
        );
        say(&mut d, "CROS:SPE 1,2");
        assert!(err(&mut d).starts_with("-108,"));
        say(&mut d, "CROS:MOVE?");
        assert!(err(&mut d).starts_with("-113,"));
        say(&mut d, "MODE BEND");
        assert_eq!(say(&mut d, "MODE?").as_deref(), Some("BENDING"));
        say(&mut d, "MODE TWIST");
        assert_eq!(
            err(&mut d),
            r#"-224,"Illegal parameter value;MODE TWIST: <mode> must be one of COMPression|BENDing""#
        );
        // A unit after a bad one still runs; the reply keeps the good queries.
        assert_eq!(say(&mut d, "FOO;MODE?").as_deref(), Some("BENDING"));
        assert!(err(&mut d).starts_with("-113,"));
    }

    #[test]
    fn opc_query_waits_for_the_move_in_simulation_time() {
        let mut d = device();
        let mut world = World::new(Default::default());
        say(&mut d, "CROS:SPE 60"); // 1 mm/s
        assert_eq!(
            d.handle_line(Ok("CROS:MOVE 2;*OPC?;:MODE?"), 0.0),
            Response::Held
        );
        assert!(d.is_held());
        let mut t = 0.0;
        let mut reply = None;
        while reply.is_none() {
            t += 1e-3;
            d.twin_mut().tick(&mut world, t);
            reply = d.resume(t);
        }
        assert!((t - 2.0).abs() < 1.5e-3, "finished at {t}");
        assert_eq!(reply.unwrap().as_deref(), Some("1;COMPRESSION"));
        assert!(!d.is_held());
    }

    #[test]
    fn a_held_client_does_not_hold_the_others() {
        let mut d = device();
        let mut world = World::new(Default::default());
        say(&mut d, "CROS:SPE 60"); // 1 mm/s
        assert_eq!(
            d.handle_line_from(1, Ok("CROS:MOVE 1;*OPC?;:MODE?"), 0.0),
            Response::Held
        );
        assert!(d.is_held_by(1) && !d.is_held_by(2));
        // Client 2 is answered at once, and may wait on its own.
        assert_eq!(
            d.handle_line_from(2, Ok("*IDN?"), 0.0),
            Response::Done(Some("granlab,DEMO,7,1.0".into()))
        );
        assert_eq!(d.handle_line_from(2, Ok("*OPC?"), 0.0), Response::Held);
        // A device clear of client 2 lets its wait go; client 1 still waits.
        assert!(d.release(2));
        assert!(!d.release(2));
        assert!(d.is_held_by(1) && !d.is_held_by(2));
        let mut t = 0.0;
        let mut reply = None;
        while reply.is_none() {
            t += 1e-3;
            d.twin_mut().tick(&mut world, t);
            assert_eq!(d.resume_for(2, t), None, "nothing held for client 2");
            reply = d.resume_for(1, t);
        }
        assert!((t - 1.0).abs() < 1.5e-3, "finished at {t}");
        assert_eq!(reply.unwrap().as_deref(), Some("1;COMPRESSION"));
        assert!(!d.is_held());
    }

    #[test]
    fn a_released_line_runs_no_further() {
        let mut d = device();
        say(&mut d, "CROS:SPE 60");
        assert_eq!(
            d.handle_line_from(3, Ok("CROS:MOVE 1;*WAI;MODE BEND"), 0.0),
            Response::Held
        );
        assert!(d.release(3));
        assert_eq!(say(&mut d, "MODE?").as_deref(), Some("COMPRESSION"));
    }

    #[test]
    fn framing_errors_are_queued() {
        let mut d = device();
        let e = FrameError::TooLong {
            length_so_far: 1025,
            max: 1024,
        };
        assert_eq!(d.handle_line(Err(&e), 0.0), Response::Done(None));
        assert!(say(&mut d, "SYST:ERR?").unwrap().starts_with("-363,"));
    }
}
