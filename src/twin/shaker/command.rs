//! The VG-100's commands: queries, settings, starting and stopping a test, and the checks of
//! a level against the limits. The behaviour is documented in [`super`].

use std::f64::consts::PI;

use crate::math::Real;
use crate::protocol::{ErrorCode, ErrorEntry};
use crate::twin::device::fmt_number;
use crate::twin::Command;
use crate::units::STANDARD_GRAVITY as G;

use super::motion::{CycleFit, Ramp, TIME_EPS};
use super::twin::{
    conflict, flag, out_of_range, show, show_floor, Run, Schedule, Shaker, ShakerState, StopReason,
};

/// SCPI's not-a-number, the reply of a measurement that has no value.
const NOT_A_NUMBER: &str = "9.91E37";

impl Shaker {
    /// Whether a level [m/s^2] at `frequency` [Hz] needs more than the limits allow: the
    /// reason and the numbers.
    pub(super) fn level_need(&self, level: Real, frequency: Real) -> Option<(StopReason, String)> {
        let w = 2.0 * PI * frequency;
        let head = format!("{} g at {} Hz needs", show(level / G), show(frequency));
        let stroke = level / (w * w);
        if stroke > self.set.stroke * (1.0 + 1e-9) {
            return Some((
                StopReason::Stroke,
                format!(
                    "{head} {} mm peak stroke; LIMit:STROke is {} mm (at most {} g at {} Hz)",
                    show(stroke * 1e3),
                    show(self.set.stroke * 1e3),
                    show_floor(self.set.stroke * w * w / G),
                    show(frequency)
                ),
            ));
        }
        let velocity = level / w;
        if velocity > self.set.velocity * (1.0 + 1e-9) {
            return Some((
                StopReason::Velocity,
                format!(
                    "{head} {} m/s peak velocity; LIMit:VELocity is {} m/s (at most {} g at {} Hz)",
                    show(velocity),
                    show(self.set.velocity),
                    show_floor(self.set.velocity * w / G),
                    show(frequency)
                ),
            ));
        }
        let force = self.moving_mass() * level;
        if force > self.set.force * (1.0 + 1e-9) {
            return Some((
                StopReason::Force,
                format!(
                    "{head} {} N to move the armature and payload ({} kg); LIMit:FORCe is {} N",
                    show(force),
                    show(self.moving_mass()),
                    show(self.set.force)
                ),
            ));
        }
        None
    }

    fn query(&self, id: &str) -> Result<String, ErrorEntry> {
        let s = &self.set;
        let run_level = |r: &Run| (r.index, r.level);
        Ok(match id {
            "source.frequency" => self.wire(id, s.frequency),
            "source.level" => self.wire(id, s.level),
            "control.ramp" => self.wire(id, s.ramp_cycles),
            "schedule.step" => self.wire(id, s.step),
            "schedule.interval" => self.wire(id, s.interval),
            "schedule.maximum" => self.wire(id, s.maximum),
            "schedule.state" => flag(s.schedule),
            "schedule.level" => {
                let (k, level) = self.run.as_ref().map_or((0, s.level), run_level);
                format!("{k},{}", fmt_number(level / G))
            }
            "schedule.end.contact" => flag(s.end_contact),
            "schedule.end.debounce" => self.wire(id, s.debounce),
            "limit.stroke" => self.wire(id, s.stroke),
            "limit.velocity" => self.wire(id, s.velocity),
            "limit.force" => self.wire(id, s.force),
            "limit.tolerance" => self.wire(id, s.tolerance),
            "abort.reason" => self.reason.keyword().to_string(),
            "shaker.state" => self.state.keyword().to_string(),
            "measure.level" => fmt_number(self.measured_level / G),
            "measure.contact" => flag(self.contact),
            "measure.failure" => self
                .failure
                .map_or(NOT_A_NUMBER.to_string(), |g| fmt_number(g / G)),
            "measure.drive" => fmt_number(self.drive),
            "data.rate" => self.wire(id, s.rate),
            other => return Err(unknown(other)),
        })
    }

    fn initiate(&mut self, now: Real) -> Result<(), ErrorEntry> {
        if let Some(run) = &self.run {
            if !run.at_rest {
                let state = self.state.keyword();
                return Err(conflict(if self.state.is_testing() {
                    format!("INITiate: a test is running (state {state}); ABORt first")
                } else {
                    format!(
                        "INITiate: the table is still coming to rest (state {state}); wait \
                         for it (*OPC?)"
                    )
                }));
            }
        }
        let s = self.set.clone();
        if let Some((_, why)) = self.level_need(s.level, s.frequency) {
            return Err(out_of_range(format!("INITiate: {why}")));
        }
        let ramp_time = s.ramp_cycles / s.frequency;
        let schedule = if s.schedule {
            if s.level > s.maximum * (1.0 + 1e-12) {
                return Err(conflict(format!(
                    "INITiate: the start level SOURce:LEVel {} g is above SCHEDule:MAXimum {} g",
                    show(s.level / G),
                    show(s.maximum / G)
                )));
            }
            if s.interval <= ramp_time + TIME_EPS {
                return Err(conflict(format!(
                    "INITiate: SCHEDule:INTerval {} s must be longer than the ramp \
                     (CONTrol:RAMP {} cycles = {} s at {} Hz)",
                    show(s.interval),
                    show(s.ramp_cycles),
                    show(ramp_time),
                    show(s.frequency)
                )));
            }
            let last =
                (s.step > 0.0).then(|| ((s.maximum - s.level) / s.step + 1e-9).floor() as u64);
            Some(Schedule {
                start: s.level,
                step: s.step,
                interval: s.interval,
                last,
                next: 1,
            })
        } else {
            None
        };
        let mut message = format!(
            "INITiate: {} g at {} Hz",
            show(s.level / G),
            show(s.frequency)
        );
        if let Some(sc) = &schedule {
            message += &format!(
                ", schedule +{} g every {} s up to {} g",
                show(sc.step / G),
                show(sc.interval),
                show(s.maximum / G)
            );
        }
        self.run = Some(Run {
            t_start: now,
            frequency: s.frequency,
            ramp: Ramp::new(0.0, s.level, now, ramp_time),
            ramping: true,
            level: s.level,
            target: s.level,
            index: 0,
            schedule,
            running_since: None,
            at_rest: false,
            walls: None,
            released: false,
            cycle: 0,
            fit_measured: CycleFit::default(),
            fit_demand: CycleFit::default(),
            lost_since: None,
        });
        self.state = ShakerState::Starting;
        self.reason = StopReason::None;
        self.failure = None;
        self.measured_level = 0.0;
        self.event(now, message);
        Ok(())
    }

    fn set_level(&mut self, level: Real, now: Real) -> Result<(), ErrorEntry> {
        if self.schedule_running() {
            return Err(conflict(
                "SOURce:LEVel: the schedule sets the level while it runs; SCHEDule:STATe OFF \
                 first"
                    .to_string(),
            ));
        }
        if let Some((_, why)) = self.level_need(level, self.set.frequency) {
            return Err(out_of_range(format!(
                "SOURce:LEVel {} g: {why}",
                show(level / G)
            )));
        }
        self.set.level = level;
        if self.state.is_testing() {
            let cycles = self.set.ramp_cycles;
            if let Some(run) = self.run.as_mut() {
                let current = run.ramp.eval(now).0;
                run.ramp = Ramp::new(current, level, now, cycles / run.frequency);
                run.ramping = true;
                run.level = level;
                run.target = level;
                run.running_since = None;
            }
            self.state = ShakerState::Changing;
            self.event(now, format!("level {} g", show(level / G)));
        }
        Ok(())
    }

    /// Sets a limit [SI], refusing values above the rating.
    fn set_limit(&mut self, id: &str, value: Real) -> Result<(), ErrorEntry> {
        let (header, rated, setting) = match id {
            "limit.stroke" => ("LIMit:STROke", self.cfg.stroke_max, "stroke_max"),
            "limit.velocity" => ("LIMit:VELocity", self.cfg.velocity_max, "velocity_max"),
            _ => ("LIMit:FORCe", self.cfg.rated_force, "rated_force"),
        };
        if value > rated * (1.0 + 1e-12) {
            let unit = match id {
                "limit.stroke" => "mm",
                "limit.velocity" => "m/s",
                _ => "N",
            };
            return Err(out_of_range(format!(
                "{header} {}: above the shaker's rating {} {unit} (settings.{setting})",
                self.wire(id, value),
                self.wire(id, rated)
            )));
        }
        match id {
            "limit.stroke" => self.set.stroke = value,
            "limit.velocity" => self.set.velocity = value,
            _ => self.set.force = value,
        }
        Ok(())
    }

    /// Executes one command of the definition (see [`crate::twin::Twin::execute`]).
    pub(super) fn command(
        &mut self,
        command: &Command,
        now: Real,
    ) -> Result<Option<String>, ErrorEntry> {
        let id = command.id();
        if command.query {
            return self.query(id).map(Some);
        }
        let number = || command.args.first().map_or(Real::NAN, |a| a.number());
        let on = || command.args.first().is_some_and(|a| a.flag());
        let schedule_fixed = |what: &str| {
            conflict(format!(
                "{what}: the schedule's settings are fixed while it runs; ABORt or \
                 SCHEDule:STATe OFF first"
            ))
        };
        match id {
            "source.frequency" => {
                let f = number();
                if self.in_motion() {
                    return Err(conflict(format!(
                        "SOURce:FREQuency: the frequency can be changed only with the table at \
                         rest (state {}); the controller runs a sine dwell, not a sweep",
                        self.state.keyword()
                    )));
                }
                if let Some((_, why)) = self.level_need(self.set.level, f) {
                    return Err(out_of_range(format!(
                        "SOURce:FREQuency {} Hz: SOURce:LEVel {why}",
                        show(f)
                    )));
                }
                self.set.frequency = f;
            }
            "source.level" => self.set_level(number(), now)?,
            "control.ramp" if self.schedule_running() => {
                return Err(schedule_fixed("CONTrol:RAMP"))
            }
            "control.ramp" => self.set.ramp_cycles = number(),
            "schedule.step" | "schedule.interval" | "schedule.maximum"
                if self.schedule_running() =>
            {
                let header = self.def.commands.iter().find(|c| c.id == id);
                return Err(schedule_fixed(header.map_or(id, |c| c.header.as_str())));
            }
            "schedule.step" => self.set.step = number(),
            "schedule.interval" => self.set.interval = number(),
            "schedule.maximum" => self.set.maximum = number(),
            "schedule.state" => {
                let on = on();
                if on && self.state.is_testing() {
                    return Err(conflict(
                        "SCHEDule:STATe ON: a schedule starts with INITiate; ABORt first"
                            .to_string(),
                    ));
                }
                if !on && self.schedule_running() {
                    if let Some(run) = self.run.as_mut() {
                        run.schedule = None;
                    }
                    let level = self.run.as_ref().map_or(0.0, |r| r.level);
                    self.event(
                        now,
                        format!("schedule stopped; holding {} g", fmt_number(level / G)),
                    );
                }
                self.set.schedule = on;
            }
            "schedule.end.contact" => {
                self.set.end_contact = on();
                if let Some(run) = self.run.as_mut() {
                    run.lost_since = None;
                }
            }
            "schedule.end.debounce" => self.set.debounce = number(),
            "limit.stroke" | "limit.velocity" | "limit.force" => self.set_limit(id, number())?,
            "limit.tolerance" => self.set.tolerance = number(),
            "initiate" => self.initiate(now)?,
            "abort" => {
                if self.state.is_testing() {
                    self.state = ShakerState::Stopping;
                    self.reason = StopReason::User;
                    self.ramp_down(now, self.set.ramp_cycles);
                    self.event(now, "ABORt: stopping".to_string());
                }
            }
            "data.rate" => self.set.rate = number(),
            other => return Err(unknown(other)),
        }
        Ok(None)
    }
}

fn unknown(id: &str) -> ErrorEntry {
    ErrorEntry::with_detail(
        ErrorCode::UndefinedHeader,
        format!("the VG-100 twin does not implement `{id}`"),
    )
}
