//! `reply latency`: how long each line took from being taken up to being answered.
//!
//! The bench answers a line at the control tick where it takes it up (see
//! [`crate::lab::bench`]): latency 0, and within one control tick whatever the transport.
//! A line with `*OPC?` or `*WAI` holds until the instrument is idle, which is the point of
//! it: those are reported (how many, the longest hold), never failed.

use crate::math::Real;

use super::commands::holds;
use super::data::Instrument;
use super::report::{Check, Status};
use super::show::{duration, instant};
use super::TIME_EPS;

/// The row of one instrument's replies; `control_dt` is the control tick [s].
pub(crate) fn check(inst: &Instrument, control_dt: Option<Real>) -> Check {
    let subject = format!("/{}/reply", inst.name);
    let name = "reply latency";
    if !inst.has_replies {
        return Check::skip(name, &subject, "the recording has no reply topic");
    }
    let Some(tick) = control_dt else {
        return Check::skip(
            name,
            &subject,
            "the `run` metadata has no control tick `control_dt` to derive the tolerance from",
        );
    };
    let mut plain = (0usize, 0.0_f64);
    let mut held = (0usize, 0.0_f64);
    let mut unanswered = 0usize;
    let mut worst: Option<(Real, String)> = None;
    for e in &inst.exchanges {
        let Some(answered) = e.answered else {
            unanswered += 1;
            continue;
        };
        let latency = answered - e.received;
        let line = e.line.as_deref().unwrap_or("?");
        if holds(line) {
            held.0 += 1;
            held.1 = held.1.max(latency);
            continue;
        }
        plain.0 += 1;
        plain.1 = plain.1.max(latency);
        let late = latency > tick + TIME_EPS || latency < -TIME_EPS;
        if late && worst.as_ref().is_none_or(|(w, _)| latency.abs() > w.abs()) {
            worst = Some((
                latency,
                format!(
                    "request {} `{line}` taken up at t = {} was answered {} later",
                    e.request,
                    instant(e.received),
                    duration(latency)
                ),
            ));
        }
    }
    if plain.0 + held.0 == 0 {
        return Check::skip(name, &subject, "no answered line");
    }
    let mut measured = format!(
        "max {} over {} line{}",
        duration(plain.1),
        plain.0,
        if plain.0 == 1 { "" } else { "s" }
    );
    if held.0 > 0 {
        measured += &format!(
            "; {} held by *OPC?/*WAI (longest {})",
            held.0,
            duration(held.1)
        );
    }
    let mut row = Check::new(name, &subject, Status::Pass)
        .measured(measured)
        .expected(format!(
            "<= one control tick = {} (lines without *OPC?/*WAI)",
            duration(tick)
        ))
        .verdict(worst.map(|(_, why)| why));
    if unanswered > 0 && row.status == Status::Pass {
        row = row.reason(format!(
            "{unanswered} line{} had no reply when the recording ended",
            if unanswered == 1 { "" } else { "s" }
        ));
    }
    row
}
