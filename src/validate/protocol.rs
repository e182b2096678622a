//! `time scale`: whether the run kept the lab's timing. A procedure may compress its
//! protocol to save simulated time (a shaker level held 0.5 s instead of 10 s); such a run is
//! valid but not the lab's, and the report says so in an [`Status::Info`] row, never a
//! failure.

use crate::math::Real;

use super::data::Data;
use super::report::{Check, Status};
use super::shaker::Run;
use super::show::sig;

/// The lab protocol's schedule interval [s] (SPEC: "rises by 0.1 every 10 s"), used when no
/// `schedule` mark gives `nominal_interval_s`.
pub const LAB_INTERVAL: Real = 10.0;

/// The row.
pub(crate) fn check(data: &Data, runs: &[Run]) -> Check {
    let name = "time scale";
    let subject = "procedure";
    let scale = data
        .meta(crate::record::schema::PROCEDURE_METADATA, "time_scale")
        .and_then(|v| v.trim().parse::<Real>().ok())
        .filter(|s| s.is_finite() && *s > 0.0);
    let nominal = data
        .marks("schedule")
        .find_map(|m| m.number("nominal_interval_s"))
        .filter(|n| n.is_finite() && *n > 0.0)
        .unwrap_or(LAB_INTERVAL);
    let mut intervals: Vec<Real> = runs
        .iter()
        .filter(|r| r.settings.schedule)
        .map(|r| r.settings.interval)
        .collect();
    intervals.dedup();
    let differs = |x: Real, y: Real| (x / y - 1.0).abs() > 1e-9;
    let compressed_interval = intervals.iter().find(|&&t| differs(t, nominal)).copied();
    let scaled = scale.filter(|&s| differs(s, 1.0));
    let row = Check::new(name, subject, Status::Info).expected(format!(
        "lab timing: time_scale 1, schedule interval {} s",
        sig(nominal)
    ));
    match (scaled, compressed_interval) {
        (None, None) if scale.is_none() && intervals.is_empty() => Check::skip(
            name,
            subject,
            "no `procedure` metadata with a time_scale and no scheduled shaker test",
        ),
        (None, None) => row
            .measured(match intervals.first() {
                Some(t) => format!("x1: schedule interval {} s", sig(*t)),
                None => "x1 (procedure.time_scale)".to_string(),
            })
            .verdict(None),
        (scale, interval) => {
            let factor = scale.or(interval.map(|t| nominal / t)).unwrap_or(1.0);
            let mut note = format!("protocol time-compressed x{}", sig(factor));
            match interval {
                Some(t) => {
                    note += &format!(
                        ": schedule interval {} s against the lab's {} s",
                        sig(t),
                        sig(nominal)
                    );
                    if let Some(s) = scale {
                        if differs(s, nominal / t) {
                            note += &format!(
                                " (x{} by the interval; procedure.time_scale says x{})",
                                sig(nominal / t),
                                sig(s)
                            );
                        }
                    }
                }
                None => note += " (procedure.time_scale)",
            }
            row.measured(format!("x{}", sig(factor))).reason(note)
        }
    }
}
