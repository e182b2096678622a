//! The shaker's rows: `schedule levels` (each level is the start level plus k steps),
//! `schedule timing` (level k starts at `t0 + k T`) and `frequency` (zero crossings of the
//! `demand` channel against `SOURce:FREQuency`).

use crate::math::Real;
use crate::units::STANDARD_GRAVITY as G;

use super::data::{Data, Instrument};
use super::report::{Check, Status};
use super::shaker::{levels, runs, zero_crossings, Level, Run};
use super::show::{digits, duration, instant, level_g, sig};
use super::TIME_EPS;

/// A level equals `start + k step` to within this [g]: the telemetry carries the level at
/// full precision, so this only covers the unit conversions.
pub const LEVEL_TOLERANCE_G: Real = 1e-6;

/// Relative tolerance of the measured frequency. Zero crossings interpolated linearly between
/// samples are off by about `(2 pi f / rate)^3 / (12 pi f)` (3e-7 s at 20 Hz and 2 kHz), so
/// a hold of a few cycles gives the frequency to 1e-5; 0.1 % leaves room for short holds and
/// catches a wrong frequency (21 Hz for 20 Hz is 5 %).
pub const FREQUENCY_TOLERANCE: Real = 1e-3;

/// Subject of the shaker's rows.
const SUBJECT: &str = "/shaker/telemetry";

/// The three rows, and the shaker's tests (for the time-scale and end-of-test rows).
pub(crate) fn check(data: &Data) -> (Vec<Check>, Vec<Run>) {
    let names = ["schedule levels", "schedule timing", "frequency"];
    let skip_all =
        |why: &str| -> Vec<Check> { names.iter().map(|n| Check::skip(n, SUBJECT, why)).collect() };
    let Some(inst) = data.instruments.get("shaker") else {
        return (skip_all("no shaker in the recording"), Vec::new());
    };
    if inst.definition.is_none() {
        return (skip_all("no definition of the shaker"), Vec::new());
    }
    let runs = runs(inst);
    if runs.is_empty() {
        return (
            skip_all("no INITiate in /shaker/command: the shaker ran no test"),
            runs,
        );
    }
    if inst.telemetry.channel("level").is_none() {
        return (
            skip_all("the shaker telemetry has no `level` channel"),
            runs,
        );
    }
    let control_dt = data.control_dt;
    let mut rows = Vec::new();
    let scheduled: Vec<&Run> = runs.iter().filter(|r| r.settings.schedule).collect();
    if scheduled.is_empty() {
        let why = "no scheduled test (SCHEDule:STATe was OFF at every INITiate)";
        rows.push(Check::skip(names[0], SUBJECT, why));
        rows.push(Check::skip(names[1], SUBJECT, why));
    } else {
        rows.push(levels_row(inst, &scheduled));
        rows.push(match control_dt {
            Some(c) => timing_row(inst, &scheduled, c),
            None => Check::skip(
                names[1],
                SUBJECT,
                "the `run` metadata has no control tick `control_dt` to derive the tolerance \
                 from",
            ),
        });
    }
    rows.push(frequency_row(inst, &runs));
    (rows, runs)
}

fn levels_row(inst: &Instrument, runs: &[&Run]) -> Check {
    let mut why = None;
    let mut seen = 0;
    let (mut lo, mut hi) = (Real::INFINITY, Real::NEG_INFINITY);
    let mut starts = Vec::new();
    let mut steps = Vec::new();
    for run in runs {
        let s = &run.settings;
        starts.push(level_g(s.level));
        steps.push(level_g(s.step));
        let (ls, _) = levels(inst, run);
        if ls.is_empty() {
            why.get_or_insert(format!(
                "no level in the `level` channel after INITiate at t0 = {}",
                instant(run.t0)
            ));
        }
        for (k, l) in ls.iter().enumerate() {
            seen += 1;
            lo = lo.min(l.value);
            hi = hi.max(l.value);
            let expected = s.level + k as Real * s.step;
            if (l.value - expected).abs() > LEVEL_TOLERANCE_G * G {
                let t = inst.telemetry.time[l.first];
                why.get_or_insert(format!(
                    "level {k} (from t = {}) is {}, not start + k dGamma = {}{}",
                    instant(t),
                    level_g(l.value),
                    level_g(expected),
                    if k > 0 {
                        format!(
                            " (a step of {} from {})",
                            level_g(l.value - ls[k - 1].value),
                            level_g(ls[k - 1].value)
                        )
                    } else {
                        String::new()
                    }
                ));
            }
            if let Some(last) = s.last_level() {
                if k as u64 > last {
                    why.get_or_insert(format!(
                        "level {k} ({}) is above SCHEDule:MAXimum {}",
                        level_g(l.value),
                        level_g(s.maximum)
                    ));
                }
            }
        }
    }
    starts.dedup();
    steps.dedup();
    Check::new("schedule levels", SUBJECT, Status::Pass)
        .measured(if seen == 0 {
            "no level".to_string()
        } else {
            format!("{seen} levels, {} to {}", level_g(lo), level_g(hi))
        })
        .expected(format!(
            "level k = {} + k x {} (within {} g)",
            starts.join("/"),
            steps.join("/"),
            sig(LEVEL_TOLERANCE_G)
        ))
        .verdict(why)
}

/// The tolerance of a level start at sample index `k`: a control tick (steps are taken
/// at ticks and shown by the next sample) plus the sample period there.
fn start_tolerance(inst: &Instrument, k: usize, control_dt: Real) -> Real {
    let t = &inst.telemetry;
    let period = t.rate_at(t.time[k]).map_or(0.0, |r| 1.0 / r);
    control_dt + period + TIME_EPS
}

fn timing_row(inst: &Instrument, runs: &[&Run], control_dt: Real) -> Check {
    let t = &inst.telemetry;
    let mut why = None;
    let (mut lo, mut hi) = (Real::INFINITY, Real::NEG_INFINITY);
    let mut tolerance = 0.0_f64;
    let mut described = Vec::new();
    for run in runs {
        let s = &run.settings;
        described.push(format!(
            "t0 = {}, T = {}",
            instant(run.t0),
            duration(s.interval)
        ));
        let (ls, ended) = levels(inst, run);
        for (k, l) in ls.iter().enumerate() {
            let due = run.t0 + k as Real * s.interval;
            let at = t.time[l.first];
            let delay = at - due;
            let tol = start_tolerance(inst, l.first, control_dt);
            tolerance = tolerance.max(tol);
            lo = lo.min(delay);
            hi = hi.max(delay);
            if delay.abs() > tol {
                why.get_or_insert(format!(
                    "level {k} ({}) starts at t = {}, {} {} t0 + {k} T = {}",
                    level_g(l.value),
                    instant(at),
                    duration(delay.abs()),
                    if delay > 0.0 { "after" } else { "before" },
                    instant(due)
                ));
            }
        }
        // A level that was due while the test still ran but never came.
        let Some(last_seen) = ls.last() else { continue };
        let k = ls.len();
        let end = ended
            .map(|e| t.time[e])
            .unwrap_or_else(|| t.time[last_seen.last]);
        let end = run.stopped.map_or(end, |s| s.min(end));
        let due = run.t0 + k as Real * s.interval;
        let tol = start_tolerance(inst, last_seen.last, control_dt);
        // (A zero step repeats the start level: the channel cannot show its steps.)
        let more = s.last_level().is_some_and(|last| (k as u64) <= last);
        if more && end > due + tol {
            why.get_or_insert(format!(
                "level {k} was due at t0 + {k} T = {} but the level stayed {} until t = {}",
                instant(due),
                level_g(last_seen.value),
                instant(end)
            ));
        }
        // The maximum is held one interval, then the test ends.
        if let (Some(e), Some(last)) = (ended, s.last_level()) {
            if k as u64 == last + 1 && run.stopped.is_none() {
                let end_due = run.t0 + k as Real * s.interval;
                let delay = t.time[e] - end_due;
                if delay > tol {
                    why.get_or_insert(format!(
                        "the maximum level {} was held until t = {}, {} past t0 + {k} T = {}",
                        level_g(last_seen.value),
                        instant(t.time[e]),
                        duration(delay),
                        instant(end_due)
                    ));
                }
            }
        }
    }
    let measured = if lo.is_finite() {
        format!(
            "level starts {} to {} after t0 + k T ({})",
            duration(lo),
            duration(hi),
            described.join("; ")
        )
    } else {
        "no level".to_string()
    };
    Check::new("schedule timing", SUBJECT, Status::Pass)
        .measured(measured)
        .expected(format!(
            "|start - (t0 + k T)| <= control tick + sample period = {}",
            duration(tolerance - TIME_EPS)
        ))
        .verdict(why)
}

/// The frequency of one hold: (crossings, first, last).
struct Hold {
    crossings: usize,
    first: Real,
    last: Real,
}

impl Hold {
    fn frequency(&self) -> Real {
        (self.crossings - 1) as Real / (2.0 * (self.last - self.first))
    }
}

/// Holds of `run`: each level from the end of its ramp to the sample before the next
/// level's step. A hold needs three crossings (a whole cycle).
fn holds(inst: &Instrument, run: &Run, ls: &[Level], demand: &[Real]) -> Vec<Hold> {
    let t = &inst.telemetry;
    let ramp = run.settings.ramp_cycles / run.settings.frequency;
    let mut out = Vec::new();
    for l in ls {
        let from = t.index_at_or_after(t.time[l.first] + ramp);
        let to = l.last + 1;
        if from >= to {
            continue;
        }
        let c = zero_crossings(&t.time, demand, from..to);
        if c.len() >= 3 {
            out.push(Hold {
                crossings: c.len(),
                first: c[0],
                last: c[c.len() - 1],
            });
        }
    }
    out
}

fn frequency_row(inst: &Instrument, runs: &[Run]) -> Check {
    let row = Check::new("frequency", SUBJECT, Status::Pass);
    let t = &inst.telemetry;
    let Some(demand) = t.channel("demand") else {
        return Check::skip(
            "frequency",
            SUBJECT,
            "the shaker telemetry has no `demand` channel",
        );
    };
    let mut why = None;
    let mut commanded = Vec::new();
    let (mut lo, mut hi) = (Real::INFINITY, Real::NEG_INFINITY);
    let (mut n_holds, mut crossings, mut ramps) = (0, 0, false);
    for run in runs {
        let f = run.settings.frequency;
        commanded.push(format!("{} Hz", sig(f)));
        let (ls, _) = levels(inst, run);
        let mut hs = holds(inst, run, &ls, demand);
        if hs.is_empty() {
            // No whole cycle in any hold: every crossing of the test, ramps included.
            if let (Some(a), Some(b)) = (ls.first(), ls.last()) {
                let c = zero_crossings(&t.time, demand, a.first..b.last + 1);
                if c.len() >= 3 {
                    ramps = true;
                    hs.push(Hold {
                        crossings: c.len(),
                        first: c[0],
                        last: c[c.len() - 1],
                    });
                }
            }
        }
        if hs.is_empty() {
            continue;
        }
        for h in &hs {
            let fm = h.frequency();
            n_holds += 1;
            crossings += h.crossings;
            lo = lo.min(fm);
            hi = hi.max(fm);
            if (fm / f - 1.0).abs() > FREQUENCY_TOLERANCE {
                why.get_or_insert(format!(
                    "the demand crosses zero at {} Hz from t = {} to {} ({} crossings), \
                     not at SOURce:FREQuency {} Hz of the test from t0 = {} ({:+} %)",
                    sig(fm),
                    instant(h.first),
                    instant(h.last),
                    h.crossings,
                    sig(f),
                    instant(run.t0),
                    sig((fm / f - 1.0) * 100.0)
                ));
            }
        }
    }
    commanded.dedup();
    if n_holds == 0 {
        return Check::skip(
            "frequency",
            SUBJECT,
            "fewer than three zero crossings of `demand` in any test",
        );
    }
    row.measured(format!(
        "{} to {} Hz over {n_holds} hold{}{}, {crossings} zero crossings",
        digits(lo, 6),
        digits(hi, 6),
        if n_holds == 1 { "" } else { "s" },
        if ramps { " (ramps included)" } else { "" }
    ))
    .expected(format!(
        "SOURce:FREQuency {} within {} %",
        commanded.join("/"),
        sig(FREQUENCY_TOLERANCE * 100.0)
    ))
    .verdict(why)
}
