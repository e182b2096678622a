//! The frame's control: what stops the crosshead and exactly where.
//!
//! Control runs in [`Twin::drive`](crate::twin::Twin::drive), before every DEM step, so every
//! stop is exact to one step: the loads the last step left on the fixture's wall (or wire)
//! are checked first (overload, load limit, then the load, drop and contact criteria of a
//! running test), and a trip stops the crosshead where it is; then the crosshead advances by
//! `u dt` unless a position-based stop (the frame's travel, an extension limit, the
//! extension or strain criterion, a jog's or a return's target) falls within that step, in
//! which case it lands exactly on it. The fixtures are then placed for the end of the step
//! (the DEM evaluates the forces of a step at its end, after the walls have moved).

use crate::math::Real;
use crate::protocol::{ErrorCode, ErrorEntry};
use crate::twin::device::fmt_number;
use crate::twin::TwinEvent;

use super::frame::Instron;
use super::state::{FrameState, Motion, StopReason};

impl Instron {
    /// The crosshead's velocity of the current motion [m/s], up positive.
    pub(super) fn velocity(&self) -> Real {
        match self.motion {
            Motion::Idle => 0.0,
            Motion::Test => self.method.speed * self.method.direction,
            Motion::Jog(q) => self.method.speed * sign(q - self.position),
            Motion::Return(q) => self.config.return_speed * sign(q - self.position),
        }
    }

    /// READY falls back to SETUP after the caution timeout (checked lazily, so a start at
    /// exactly the timeout is accepted whatever the tick).
    pub(super) fn expire(&mut self, now: Real) {
        let timeout = self.config.caution_timeout;
        if self.state == FrameState::Ready && now - self.unlocked_at > timeout + 1e-9 {
            self.state = FrameState::Setup;
            self.continuing = false;
            self.events.push(TwinEvent {
                time: self.unlocked_at + timeout,
                message: format!(
                    "READY timed out: no TEST:STARt within {} s; SETUP",
                    fmt_number(timeout)
                ),
            });
        }
    }

    /// Ends the current motion for `reason` at `time` [s], with the state transition, the
    /// event and, for a protection, the error.
    pub(super) fn finish(&mut self, reason: StopReason, time: Real, detail: String) {
        self.motion = Motion::Idle;
        self.reason = reason;
        if self.state == FrameState::Testing {
            self.test_ended = Some(time);
        }
        self.state = match self.state {
            FrameState::Testing => FrameState::Stopped,
            FrameState::Returning => FrameState::Setup,
            other => other,
        };
        let at = fmt_number(self.position * 1e3);
        if reason.is_fault() {
            self.errors.push(ErrorEntry::with_detail(
                ErrorCode::ExecutionError,
                format!(
                    "{}: {detail}; crosshead stopped at {at} mm",
                    reason.keyword()
                ),
            ));
        }
        self.events.push(TwinEvent {
            time,
            message: format!(
                "{}: {detail}; crosshead at {at} mm; {}",
                reason.keyword(),
                self.state.keyword()
            ),
        });
    }

    /// Peak and contact bookkeeping of a running test, at `now` [s].
    pub(super) fn track(&mut self, now: Real) {
        self.peak = self.peak.max(self.load());
        if self.in_contact {
            self.had_contact = true;
            self.lost_since = None;
        } else if self.had_contact && self.lost_since.is_none() {
            self.lost_since = Some(now);
        }
    }

    /// A load-based stop due at `now` [s]: overload, the load limit, and the load, drop and
    /// contact criteria of a running test.
    pub(super) fn load_stop(&self, now: Real) -> Option<(StopReason, String)> {
        let s = sign(self.velocity());
        let w = self.fixture.working_sign();
        // Motion that makes |x| grow: x grows when the crosshead moves the fixture's way.
        let into = |x: Real| x != 0.0 && s != 0.0 && s == w * sign(x);
        let trip = self.config.overload * self.capacity;
        if self.raw_load.abs() > trip && into(self.raw_load) {
            return Some((
                StopReason::Overload,
                format!(
                    "|load| {} N on the {} N cell is over {} % of its capacity",
                    sig(self.raw_load.abs()),
                    fmt_number(self.capacity),
                    fmt_number(self.config.overload * 100.0)
                ),
            ));
        }
        let load = self.load();
        if let Some(limit) = self.method.limits.load {
            if load.abs() > limit && into(load) {
                return Some((
                    StopReason::LimitLoad,
                    format!(
                        "|load| {} N is over the limit {} N",
                        sig(load.abs()),
                        fmt_number(limit)
                    ),
                ));
            }
        }
        if self.state != FrameState::Testing {
            return None;
        }
        let end = &self.method.end;
        if let Some(value) = end.load {
            if load >= value {
                return Some((
                    StopReason::EndLoad,
                    format!("load {} N reached {} N", sig(load), fmt_number(value)),
                ));
            }
        }
        if let Some(drop) = end.drop {
            let peak = self.peak;
            if peak > 0.0 && peak >= end.drop_minimum && load <= peak * (1.0 - drop) {
                return Some((
                    StopReason::EndDrop,
                    format!(
                        "load {} N is {} % below the peak {} N",
                        sig(load),
                        sig(100.0 * (1.0 - load / peak)),
                        sig(peak)
                    ),
                ));
            }
        }
        if end.contact {
            if let Some(since) = self.lost_since {
                if now - since >= self.config.contact_debounce {
                    return Some((
                        StopReason::EndContact,
                        format!(
                            "no contact since {} s (debounce {} ms)",
                            sig(since),
                            fmt_number(self.config.contact_debounce * 1e3)
                        ),
                    ));
                }
            }
        }
        None
    }

    /// Moves the crosshead through the step from `now` to `t_end` [s] (`dt` long), landing
    /// exactly on a position-based stop within it. Returns the new position [m].
    pub(super) fn advance(&mut self, now: Real, dt: Real, t_end: Real) -> Real {
        let p = self.position;
        let target = match self.motion {
            Motion::Idle => return p,
            Motion::Test => None,
            Motion::Jog(q) => Some((q, StopReason::Target)),
            Motion::Return(q) => Some((q, StopReason::Return)),
        };
        let u = self.velocity();
        if u == 0.0 {
            // A jog or return to where the crosshead already is.
            if let Some((q, reason)) = target {
                self.finish(reason, now, format!("at {} mm", fmt_number(q * 1e3)));
            }
            return p;
        }
        let s = sign(u);
        let w = self.fixture.working_sign();
        if self.segment.1 != dt {
            self.segment = (p, dt, 0);
        }
        let steps = self.segment.2 + 1;
        let next = self.segment.0 + u * dt * steps as Real;
        // Candidates (position, reason), in priority order for ties.
        let mut stops: Vec<(Real, StopReason)> = Vec::with_capacity(6);
        let travel = if s > 0.0 {
            self.config.travel_upper
        } else {
            self.config.travel_lower
        };
        stops.push((travel, StopReason::LimitTravel));
        let limits = &self.method.limits;
        // Extension grows when the crosshead moves the fixture's way (s == w).
        let bound = if s == w { limits.upper } else { limits.lower };
        if let Some(x) = bound {
            stops.push((self.extension_zero + w * x, StopReason::LimitExtension));
        }
        if self.motion == Motion::Test {
            let end = &self.method.end;
            if let Some(x) = end.extension {
                stops.push((self.extension_zero + w * x, StopReason::EndExtension));
            }
            if let Some(e) = end.strain {
                let q = self.strain_zero + w * e * self.method.gauge_length;
                stops.push((q, StopReason::EndStrain));
            }
        }
        stops.extend(target);
        let reach = (next - p) * s;
        let mut best: Option<(Real, Real, StopReason)> = None;
        for (q, reason) in stops {
            let d = (q - p) * s;
            if d <= reach && best.is_none_or(|b| d < b.0) {
                best = Some((d, q, reason));
            }
        }
        let Some((d, q, reason)) = best else {
            self.segment.2 = steps;
            self.position = next;
            return next;
        };
        let (at, time) = if d > 0.0 { (q, t_end) } else { (p, now) };
        self.position = at;
        let detail = self.stop_detail(reason, q);
        self.finish(reason, time, detail);
        at
    }

    /// Why a position-based stop at `q` [m] stopped the crosshead, in words.
    fn stop_detail(&self, reason: StopReason, q: Real) -> String {
        let end = &self.method.end;
        let mm = |x: Real| fmt_number(x * 1e3);
        match reason {
            StopReason::LimitTravel => format!("the frame's travel ends at {} mm", mm(q)),
            StopReason::LimitExtension => {
                let x = self.fixture.working_sign() * (q - self.extension_zero);
                format!("extension limit {} mm", mm(x))
            }
            StopReason::EndExtension => {
                format!("extension reached {} mm", mm(end.extension.unwrap_or(0.0)))
            }
            StopReason::EndStrain => format!(
                "strain reached {} %",
                fmt_number(end.strain.unwrap_or(0.0) * 100.0)
            ),
            _ => format!("arrived at {} mm", mm(q)),
        }
    }

    /// Starts a jog to `target` [m] (already checked against the travel).
    pub(super) fn jog(&mut self, target: Real, now: Real) {
        if target == self.position {
            self.motion = Motion::Idle;
            self.finish(
                StopReason::Target,
                now,
                format!("at {} mm", fmt_number(target * 1e3)),
            );
        } else {
            self.motion = Motion::Jog(target);
            self.reason = StopReason::None;
            self.rebase();
        }
    }

    /// Starts a return to `target` [m] (from SETUP or STOPPED).
    pub(super) fn start_return(&mut self, target: Real, now: Real) {
        if target == self.position {
            self.motion = Motion::Idle;
            self.state = FrameState::Setup;
            self.finish(
                StopReason::Return,
                now,
                format!("at {} mm", fmt_number(target * 1e3)),
            );
        } else {
            self.state = FrameState::Returning;
            self.motion = Motion::Return(target);
            self.reason = StopReason::None;
            self.rebase();
        }
    }

    /// READY -> TESTING at `now` [s].
    pub(super) fn start_test(&mut self, now: Real) {
        if !self.continuing || self.test_origin.is_none() {
            self.test_origin = Some(self.position);
            self.test_started = Some(now);
        }
        self.continuing = false;
        self.test_ended = None;
        self.state = FrameState::Testing;
        self.motion = Motion::Test;
        self.reason = StopReason::None;
        self.rebase();
        self.peak = self.load();
        self.had_contact = false;
        self.lost_since = None;
    }
}

/// -1, 0 or +1.
fn sign(x: Real) -> Real {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// A measured value for messages: four significant digits.
pub(super) fn sig(x: Real) -> String {
    if x == 0.0 || !x.is_finite() {
        return fmt_number(x);
    }
    let rounded: Real = format!("{x:.3e}").parse().unwrap_or(x);
    format!("{rounded}")
}
