//! The Instron's commands: what each one does in each frame state, and the replies of its
//! queries. The wire forms are listed in the [module docs](super).

use crate::math::Real;
use crate::protocol::{ErrorCode, ErrorEntry};
use crate::twin::definition::ParamKind;
use crate::twin::device::fmt_number;
use crate::twin::Command;

use super::frame::Instron;
use super::rig::Fixture;
use super::state::{FrameState, Motion, StopReason};

/// The wire unit of a command's first parameter: its SI factor and its name.
fn wire_unit<'a>(c: &'a Command) -> (Real, &'a str) {
    match c.def.params.first().map(|p| &p.kind) {
        Some(ParamKind::Number { factor, unit, .. }) => (*factor, unit.as_str()),
        _ => (1.0, ""),
    }
}

/// A value [SI] in the command's wire unit.
fn reply(c: &Command, si: Real) -> String {
    fmt_number(si / wire_unit(c).0)
}

/// A value that may be off.
fn reply_or_off(c: &Command, si: Option<Real>) -> String {
    si.map_or_else(|| "OFF".to_string(), |x| reply(c, x))
}

fn flag(on: bool) -> String {
    if on { "1" } else { "0" }.to_string()
}

/// A refusal in the current state (`-221`).
fn conflict(c: &Command, why: impl std::fmt::Display) -> ErrorEntry {
    ErrorEntry::with_detail(
        ErrorCode::SettingsConflict,
        format!("{}: {why}", c.def.header.as_str()),
    )
}

/// A keyword the twin does not know (a definition file that renamed a choice).
fn unknown_keyword(c: &Command, keyword: &str) -> ErrorEntry {
    ErrorEntry::with_detail(
        ErrorCode::IllegalParameterValue,
        format!(
            "{} {keyword}: not a keyword this frame implements",
            c.def.header.as_str()
        ),
    )
}

impl Instron {
    /// Refused while a test runs: the command would change it.
    fn not_testing(&self, c: &Command) -> Result<(), ErrorEntry> {
        if self.state == FrameState::Testing {
            return Err(conflict(
                c,
                "refused while TESTING (it would change the running test); TEST:STOP first",
            ));
        }
        Ok(())
    }

    /// Allowed in SETUP with the crosshead at rest only.
    fn setup_at_rest(&self, c: &Command, what: &str) -> Result<(), ErrorEntry> {
        if self.state != FrameState::Setup {
            return Err(conflict(
                c,
                format_args!(
                    "the frame is {}; {what} in SETUP only ({})",
                    self.state.keyword(),
                    self.state.hint()
                ),
            ));
        }
        if self.motion != Motion::Idle {
            return Err(conflict(
                c,
                "the crosshead is jogging; wait for it or CROSshead:STOP",
            ));
        }
        Ok(())
    }

    /// Executes one command at `now` [s] (the READY timeout already applied).
    pub(super) fn run_command(
        &mut self,
        c: &Command,
        now: Real,
    ) -> Result<Option<String>, ErrorEntry> {
        if c.query {
            return self.query(c, now).map(Some);
        }
        let x = || c.args.first().map_or(0.0, |a| a.number());
        match c.id() {
            "frame.unlock" => {
                if !matches!(self.state, FrameState::Setup | FrameState::Stopped) {
                    return Err(conflict(
                        c,
                        format_args!(
                            "the frame is {}; unlock from SETUP or STOPPED",
                            self.state.keyword()
                        ),
                    ));
                }
                if self.motion != Motion::Idle {
                    return Err(conflict(
                        c,
                        "the crosshead is jogging; wait for it or CROSshead:STOP",
                    ));
                }
                self.continuing = self.state == FrameState::Stopped;
                self.state = FrameState::Ready;
                self.unlocked_at = now;
            }
            "frame.return" => {
                let target = match self.state {
                    FrameState::Stopped => self.test_origin.unwrap_or(self.extension_zero),
                    FrameState::Setup => self.extension_zero,
                    other => {
                        return Err(conflict(
                            c,
                            format_args!(
                                "the frame is {}; return from STOPPED or SETUP",
                                other.keyword()
                            ),
                        ))
                    }
                };
                self.start_return(target, now);
            }
            "test.start" => {
                if self.state != FrameState::Ready {
                    let why = if self.state == FrameState::Testing {
                        "a test is already running".to_string()
                    } else {
                        format!(
                            "the frame is {}; FRAMe:UNLock (from SETUP or STOPPED), then \
                             TEST:STARt within {} s",
                            self.state.keyword(),
                            fmt_number(self.config.caution_timeout)
                        )
                    };
                    return Err(conflict(c, why));
                }
                self.start_test(now);
            }
            "test.stop" => {
                if self.state == FrameState::Testing {
                    self.finish(StopReason::Stop, now, "TEST:STOP".into());
                }
            }
            "crosshead.stop" => {
                if self.motion != Motion::Idle {
                    self.finish(StopReason::Stop, now, "CROSshead:STOP".into());
                }
            }
            "crosshead.speed" => {
                self.method.speed = x();
                self.rebase();
            }
            "data.rate" => {
                let t = &self.def.telemetry;
                let rate = x();
                let slack = 1e-12 * t.max_rate;
                if !(rate >= t.min_rate - slack && rate <= t.max_rate + slack) {
                    return Err(ErrorEntry::with_detail(
                        ErrorCode::DataOutOfRange,
                        format!(
                            "{} {}: <rate> must be {} to {} Hz (the telemetry block's range)",
                            c.def.header.as_str(),
                            reply(c, rate),
                            fmt_number(t.min_rate),
                            fmt_number(t.max_rate)
                        ),
                    ));
                }
                self.method.rate = rate.clamp(t.min_rate, t.max_rate);
            }
            "crosshead.move.absolute" | "crosshead.move.relative" => {
                self.setup_jog(c, now)?;
            }
            "fixture" => {
                let keyword = c.args[0].keyword();
                let fixture =
                    Fixture::from_keyword(keyword).ok_or_else(|| unknown_keyword(c, keyword))?;
                self.setup_at_rest(c, "change fixtures")?;
                let placed = fixture != Fixture::Hook || self.hook_in_world;
                if !self.rig.has(fixture) || !placed {
                    let what = match fixture {
                        Fixture::Bending => "no bending indenter",
                        _ if self.rig.has(fixture) => "no hook yet (its wire is not placed)",
                        _ => "no hook (no wire)",
                    };
                    return Err(conflict(
                        c,
                        format_args!("{keyword}: this frame's rig has {what}"),
                    ));
                }
                self.fixture = fixture;
                self.method.direction = fixture.working_sign();
                self.balance = 0.0;
                self.active_dirty = true;
            }
            "lcell.capacity" => {
                self.setup_at_rest(c, "change load cells")?;
                let value = x();
                let fitted = self
                    .config
                    .capacities
                    .iter()
                    .copied()
                    .find(|cap| (cap - value).abs() <= 1e-9 * cap);
                let Some(cap) = fitted else {
                    let (factor, unit) = wire_unit(c);
                    let list: Vec<String> = self
                        .config
                        .capacities
                        .iter()
                        .map(|cap| fmt_number(cap / factor))
                        .collect();
                    return Err(ErrorEntry::with_detail(
                        ErrorCode::IllegalParameterValue,
                        format!(
                            "{} {}: <capacity> must be one of {} {unit} (the cells this frame has)",
                            c.def.header.as_str(),
                            fmt_number(value / factor),
                            list.join("|")
                        ),
                    ));
                };
                self.capacity = cap;
                self.balance = 0.0;
            }
            id => {
                self.not_testing(c)?;
                self.set_method(c, id)?;
            }
        }
        Ok(None)
    }

    /// Jogs (SETUP only, within the frame's travel).
    fn setup_jog(&mut self, c: &Command, now: Real) -> Result<(), ErrorEntry> {
        if self.state != FrameState::Setup {
            return Err(conflict(
                c,
                format_args!(
                    "the frame is {}; jog in SETUP only ({})",
                    self.state.keyword(),
                    self.state.hint()
                ),
            ));
        }
        let x = c.args[0].number();
        let target = if c.id() == "crosshead.move.absolute" {
            x
        } else {
            self.position + x
        };
        let (lower, upper) = (self.config.travel_lower, self.config.travel_upper);
        let slack = 1e-12 * lower.abs().max(upper.abs()).max(1.0);
        if !(target >= lower - slack && target <= upper + slack) {
            return Err(ErrorEntry::with_detail(
                ErrorCode::DataOutOfRange,
                format!(
                    "{} {}: the target {} mm is outside the frame's travel {} to {} mm",
                    c.def.header.as_str(),
                    reply(c, x),
                    fmt_number(target * 1e3),
                    fmt_number(lower * 1e3),
                    fmt_number(upper * 1e3)
                ),
            ));
        }
        self.jog(target.clamp(lower, upper), now);
        Ok(())
    }

    /// The method's settings and the zero references (refused while testing by the caller).
    fn set_method(&mut self, c: &Command, id: &str) -> Result<(), ErrorEntry> {
        let x = || c.args.first().map_or(0.0, |a| a.number());
        let m = &mut self.method;
        match id {
            "test.end.extension" => m.end.extension = Some(x()),
            "test.end.strain" => m.end.strain = Some(x()),
            "test.end.load" => m.end.load = Some(x()),
            "test.end.drop" => m.end.drop = Some(x()),
            "test.end.drop.minimum" => m.end.drop_minimum = x(),
            "test.end.contact" => m.end.contact = c.args[0].flag(),
            "test.end.clear" => {
                let which = c.args.first().map_or("ALL", |a| a.keyword());
                let e = &mut m.end;
                match which {
                    "EXTENSION" => e.extension = None,
                    "STRAIN" => e.strain = None,
                    "LOAD" => e.load = None,
                    "DROP" => e.drop = None,
                    "CONTACT" => e.contact = false,
                    "ALL" => {
                        e.extension = None;
                        e.strain = None;
                        e.load = None;
                        e.drop = None;
                        e.contact = false;
                    }
                    other => return Err(unknown_keyword(c, other)),
                }
            }
            "limit.load" => m.limits.load = Some(x()),
            "limit.extension.upper" => m.limits.upper = Some(x()),
            "limit.extension.lower" => m.limits.lower = Some(x()),
            "limit.clear" => {
                let which = c.args.first().map_or("ALL", |a| a.keyword());
                let l = &mut m.limits;
                match which {
                    "LOAD" => l.load = None,
                    "UPPER" => l.upper = None,
                    "LOWER" => l.lower = None,
                    "ALL" => *l = Default::default(),
                    other => return Err(unknown_keyword(c, other)),
                }
            }
            "crosshead.direction" => {
                m.direction = match c.args[0].keyword() {
                    "UP" => 1.0,
                    "DOWN" => -1.0,
                    other => return Err(unknown_keyword(c, other)),
                }
            }
            "gauge.length" => m.gauge_length = x(),
            "specimen.diameter" => m.diameter = x(),
            "lcell.balance" => self.balance = self.raw_load,
            "extension.zero" => {
                self.extension_zero = self.position;
                self.strain_zero = self.position;
            }
            "strain.reset" => self.strain_zero = self.position,
            other => {
                return Err(ErrorEntry::with_detail(
                    ErrorCode::UndefinedHeader,
                    format!(
                        "{}: no set form in this frame ({other})",
                        c.def.header.as_str()
                    ),
                ))
            }
        }
        Ok(())
    }

    /// The reply of a query at `now` [s].
    fn query(&self, c: &Command, now: Real) -> Result<String, ErrorEntry> {
        let m = &self.method;
        Ok(match c.id() {
            "frame.state" => self.state.keyword().to_string(),
            "test.reason" => self.reason.keyword().to_string(),
            "test.end.extension" => reply_or_off(c, m.end.extension),
            "test.end.strain" => reply_or_off(c, m.end.strain),
            "test.end.load" => reply_or_off(c, m.end.load),
            "test.end.drop" => reply_or_off(c, m.end.drop),
            "test.end.drop.minimum" => reply(c, m.end.drop_minimum),
            "test.end.contact" => flag(m.end.contact),
            "limit.load" => reply_or_off(c, m.limits.load),
            "limit.extension.upper" => reply_or_off(c, m.limits.upper),
            "limit.extension.lower" => reply_or_off(c, m.limits.lower),
            "crosshead.speed" => reply(c, m.speed),
            "crosshead.direction" => if m.direction > 0.0 { "UP" } else { "DOWN" }.to_string(),
            "crosshead.position" => fmt_number(self.position * 1e3),
            "lcell.capacity" => reply_or_off(c, Some(self.capacity).filter(|cap| cap.is_finite())),
            "gauge.length" => reply(c, m.gauge_length),
            "specimen.diameter" => reply(c, m.diameter),
            "fixture" => self.fixture.keyword().to_string(),
            "data.rate" => reply(c, m.rate),
            "measure.load" => fmt_number(self.load()),
            "measure.extension" => fmt_number(self.extension() * 1e3),
            "measure.strain" => fmt_number(self.strain() * 100.0),
            "measure.stress" => fmt_number(self.stress_of(self.load()) * 1e-3),
            "measure.time" => fmt_number(self.test_time(now)),
            "measure.contact" => flag(self.in_contact),
            "measure.peak" => fmt_number(self.peak),
            other => {
                return Err(ErrorEntry::with_detail(
                    ErrorCode::UndefinedHeader,
                    format!(
                        "{}? has no query form in this frame ({other})",
                        c.def.header.as_str()
                    ),
                ))
            }
        })
    }
}
