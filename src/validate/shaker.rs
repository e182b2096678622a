//! The shaker's tests as the recording shows them: the settings each `INITiate` ran with
//! (replayed from the command lines over the definition's power-on values), and the levels
//! the `level` telemetry channel shows after it.
//!
//! The twin (see [`crate::twin::shaker`]) starts a test at the control tick `t0` where
//! `INITiate` is taken up (the command's time; a line that waited on `*OPC?`/`*WAI` first
//! runs it when answered). Its `level` channel is the level the controller heads for: level
//! k (`SOURce:LEVel + k SCHEDule:STEP`) from the instant it starts, `t0 + k SCHEDule:INTerval`,
//! and 0 once the test ends. A sample shows a step taken at or before its own time, so
//! level k first shows in the first sample at or after its start: up to a sample period
//! later.

use crate::math::Real;
use crate::protocol::CommonCommand;

use super::commands::{decode, flag, number, Unit};
use super::data::Instrument;
use super::TIME_EPS;

/// The settings a test runs with, SI.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Settings {
    /// `SOURce:FREQuency` [Hz].
    pub frequency: Real,
    /// `SOURce:LEVel`, the start level [m/s^2].
    pub level: Real,
    /// `SCHEDule:STEP` [m/s^2].
    pub step: Real,
    /// `SCHEDule:INTerval` [s].
    pub interval: Real,
    /// `SCHEDule:MAXimum` [m/s^2].
    pub maximum: Real,
    /// `SCHEDule:STATe`.
    pub schedule: bool,
    /// `CONTrol:RAMP` [cycles].
    pub ramp_cycles: Real,
    /// `SCHEDule:END:CONTact`.
    pub end_contact: bool,
    /// `SCHEDule:END:DEBounce` [s].
    pub debounce: Real,
}

impl Settings {
    /// The power-on values of the instrument's definition (also what `*RST` restores).
    fn power_on(inst: &Instrument) -> Option<Settings> {
        let s = &inst.definition.as_ref()?.settings;
        let get = |k: &str| s.get(k).copied();
        Some(Settings {
            frequency: get("frequency")?,
            level: get("level")?,
            step: get("schedule_step")?,
            interval: get("schedule_interval")?,
            maximum: get("schedule_maximum")?,
            schedule: false,
            ramp_cycles: get("ramp_cycles")?,
            end_contact: false,
            debounce: get("contact_debounce")?,
        })
    }

    /// Index of the schedule's last level (`None`: no maximum applies, a zero step).
    pub fn last_level(&self) -> Option<u64> {
        (self.step > 0.0).then(|| ((self.maximum - self.level) / self.step + 1e-9).floor() as u64)
    }
}

/// One test: from an `INITiate` the twin took to the next.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Run {
    /// The tick it started [s].
    pub t0: Real,
    /// The line that started it.
    pub line: String,
    /// What it ran with.
    pub settings: Settings,
    /// When the next test started (infinity for the last).
    pub next: Real,
    /// When the schedule was stopped by a command (`SCHEDule:STATe OFF`, `ABORt`, `*RST`),
    /// if it was.
    pub stopped: Option<Real>,
}

/// A level as the `level` channel shows it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Level {
    /// The level [m/s^2].
    pub value: Real,
    /// Index of the first sample showing it.
    pub first: usize,
    /// Index of the last sample showing it.
    pub last: usize,
}

/// The shaker's tests, from its command lines. An `INITiate` without its `INITiate:` event,
/// where the recording has the shaker's events, was refused and started nothing.
pub(crate) fn runs(inst: &Instrument) -> Vec<Run> {
    let Some(mut s) = Settings::power_on(inst) else {
        return Vec::new();
    };
    let def = inst.definition.as_ref();
    let mut order: Vec<usize> = (0..inst.exchanges.len()).collect();
    order.sort_by(|&a, &b| {
        inst.exchanges[a]
            .received
            .total_cmp(&inst.exchanges[b].received)
    });
    let mut runs: Vec<Run> = Vec::new();
    for k in order {
        let e = &inst.exchanges[k];
        let Some(line) = &e.line else { continue };
        let mut waited = false;
        for unit in decode(def, line) {
            let at = if waited {
                e.answered.unwrap_or(e.received)
            } else {
                e.received
            };
            let stop = |runs: &mut Vec<Run>| {
                if let Some(r) = runs.last_mut() {
                    r.stopped.get_or_insert(at);
                }
            };
            match &unit {
                Unit::Common(CommonCommand::Rst, _) => {
                    stop(&mut runs);
                    if let Some(p) = Settings::power_on(inst) {
                        s = p;
                    }
                }
                u if u.waits() => waited = true,
                Unit::Set(id, args) => match id.as_str() {
                    "source.frequency" => s.frequency = number(args).unwrap_or(s.frequency),
                    "source.level" => s.level = number(args).unwrap_or(s.level),
                    "schedule.step" => s.step = number(args).unwrap_or(s.step),
                    "schedule.interval" => s.interval = number(args).unwrap_or(s.interval),
                    "schedule.maximum" => s.maximum = number(args).unwrap_or(s.maximum),
                    "control.ramp" => s.ramp_cycles = number(args).unwrap_or(s.ramp_cycles),
                    "schedule.end.debounce" => s.debounce = number(args).unwrap_or(s.debounce),
                    "schedule.end.contact" => s.end_contact = flag(args).unwrap_or(false),
                    "schedule.state" => {
                        s.schedule = flag(args).unwrap_or(false);
                        if !s.schedule {
                            stop(&mut runs);
                        }
                    }
                    "abort" => stop(&mut runs),
                    "initiate" => {
                        let taken = inst.events.is_empty()
                            || inst.events.iter().any(|(t, m)| {
                                (t - at).abs() <= TIME_EPS && m.starts_with("INITiate")
                            });
                        if taken {
                            if let Some(r) = runs.last_mut() {
                                r.next = at;
                            }
                            runs.push(Run {
                                t0: at,
                                line: line.clone(),
                                settings: s.clone(),
                                next: Real::INFINITY,
                                stopped: None,
                            });
                        }
                    }
                    _ => {}
                },
                _ => {}
            }
        }
    }
    runs
}

/// The levels the `level` channel shows during `run`, in order, up to the first sample at
/// which it falls to 0 (the test ended); the index of the sample where it ended (or the
/// end of the run's samples).
pub(crate) fn levels(inst: &Instrument, run: &Run) -> (Vec<Level>, Option<usize>) {
    let t = &inst.telemetry;
    let Some(level) = t.channel("level") else {
        return (Vec::new(), None);
    };
    // The sample at t0 itself was taken before the tick that started the test.
    let lo = t.time.partition_point(|&s| s <= run.t0);
    let hi = t.time.partition_point(|&s| s <= run.next);
    let mut out: Vec<Level> = Vec::new();
    for (k, &v) in level.iter().enumerate().take(hi).skip(lo) {
        if !(v.is_finite() && v != 0.0) {
            if !out.is_empty() {
                return (out, Some(k));
            }
            continue;
        }
        match out.last_mut() {
            Some(l) if l.value == v => l.last = k,
            _ => out.push(Level {
                value: v,
                first: k,
                last: k,
            }),
        }
    }
    (out, None)
}

/// Zero crossings of `values` at `times` over the index range: times interpolated
/// linearly between the two samples of opposite sign around each crossing (exact zeros are
/// stepped over).
pub(crate) fn zero_crossings(
    times: &[Real],
    values: &[Real],
    range: std::ops::Range<usize>,
) -> Vec<Real> {
    let mut out = Vec::new();
    let mut last: Option<(Real, Real)> = None;
    for k in range {
        let (t, v) = (times[k], values[k]);
        if !v.is_finite() || v == 0.0 {
            continue;
        }
        if let Some((t0, v0)) = last {
            if (v0 < 0.0) != (v < 0.0) {
                out.push(t0 + (t - t0) * v0 / (v0 - v));
            }
        }
        last = Some((t, v));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crossings_of_a_sampled_sine_are_where_the_sine_is_zero() {
        let f = 20.0;
        let times: Vec<Real> = (0..2000).map(|k| k as Real / 2000.0 + 1e-4).collect();
        let values: Vec<Real> = times
            .iter()
            .map(|t| (2.0 * std::f64::consts::PI * f * t).sin())
            .collect();
        let c = zero_crossings(&times, &values, 0..times.len());
        assert_eq!(c.len(), 39);
        for (n, t) in c.iter().enumerate() {
            let exact = (n + 1) as Real / (2.0 * f);
            assert!((t - exact).abs() < 1e-6, "{n}: {t} vs {exact}");
        }
    }
}
