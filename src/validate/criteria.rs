//! The procedure's claims checked against the telemetry: `pre-strain` (the `prestrain`
//! mark) and `end of test` (each `test_end` mark). A mark says what the procedure meant to
//! do; the row passes only when the instrument's own event and its telemetry show it done.

use crate::math::Real;

use super::data::{Data, Mark, Telemetry};
use super::report::{Check, Status};
use super::shaker::Run;
use super::show::{duration, instant, sig};
use super::TIME_EPS;

/// Relative tolerance of a criterion's target (pre-strain, strain, extension, load): the
/// instruments stop exactly on position targets, so this only covers unit conversions and
/// the few digits a procedure may round its mark's values to.
pub const TARGET_TOLERANCE: Real = 1e-3;

/// Samples before the end from which a load's sample-to-sample change is taken.
const LOAD_SAMPLES: usize = 10;

/// The `pre-strain` rows: one per `prestrain` mark.
pub(crate) fn prestrain(data: &Data) -> Vec<Check> {
    let name = "pre-strain";
    if !data.has_marks {
        return vec![Check::skip(
            name,
            "/procedure/mark",
            "the recording has no /procedure/mark topic",
        )];
    }
    let marks: Vec<&Mark> = data.marks("prestrain").collect();
    if marks.is_empty() {
        return vec![Check::skip(name, "/procedure/mark", "no `prestrain` mark")];
    }
    let Some(inst) = data.instruments.get("instron") else {
        return vec![Check::skip(
            name,
            "/instron/telemetry",
            "no Instron in the recording",
        )];
    };
    let t = &inst.telemetry;
    let Some(extension) = t.channel("extension").filter(|_| !t.time.is_empty()) else {
        return vec![Check::skip(
            name,
            &t.topic,
            "no Instron extension telemetry",
        )];
    };
    marks
        .into_iter()
        .map(|m| {
            let row = Check::new(name, &t.topic, Status::Pass);
            let (Some(target), Some(height)) = (m.number("target"), m.number("height_mm")) else {
                return row.verdict(Some(format!(
                    "the prestrain mark at t = {} lacks `target` or `height_mm`",
                    instant(m.time)
                )));
            };
            // The first sample at or after the mark: pre-straining has ended, so it shows
            // where the crosshead stopped.
            let k = t.index_at_or_after(m.time - TIME_EPS).min(t.time.len() - 1);
            let x_mm = extension[k] * 1e3;
            let strain = x_mm / height;
            let row = row
                .measured(format!(
                    "{} % = extension {} mm (sample at t = {}) / height {} mm",
                    sig(strain * 100.0),
                    sig(x_mm),
                    instant(t.time[k]),
                    sig(height)
                ))
                .expected(format!(
                    ">= eps0 = {} % (within {} % of it); the mark's extension within {} %",
                    sig(target * 100.0),
                    sig(TARGET_TOLERANCE * 100.0),
                    sig(TARGET_TOLERANCE * 100.0)
                ));
            let mut why = None;
            let reached = strain >= target * (1.0 - TARGET_TOLERANCE);
            if !reached {
                why = Some(format!(
                    "pre-strain not reached: the Instron extension at the mark (t = {}) is {} \
                     mm, {} % of the {} mm column; eps0 is {} %",
                    instant(m.time),
                    sig(x_mm),
                    sig(strain * 100.0),
                    sig(height),
                    sig(target * 100.0)
                ));
            } else if let Some(said) = m.number("extension_mm") {
                if (said - x_mm).abs() > TARGET_TOLERANCE * x_mm.abs().max(1.0) {
                    why = Some(format!(
                        "the prestrain mark says the extension was {} mm; the telemetry shows \
                         {} mm",
                        sig(said),
                        sig(x_mm)
                    ));
                }
            }
            row.verdict(why)
        })
        .collect()
}

/// Whether an instrument's reason text (`END:STRAIN`, `CONTACT`, an event's
/// `ENDED CONTACT: ...`) names `criterion` (`strain`, `contact`, ...).
fn names_criterion(reason: &str, criterion: &str) -> bool {
    let r = reason.trim().to_ascii_uppercase();
    let r = r.strip_prefix("ENDED ").unwrap_or(&r);
    let r = r.strip_prefix("END:").unwrap_or(r);
    let k = criterion.to_ascii_uppercase();
    r.strip_prefix(&k)
        .is_some_and(|rest| rest.is_empty() || rest.starts_with([':', ' ', ';', ',']))
}

/// The `end of test` rows: one per `test_end` mark.
pub(crate) fn end_of_test(data: &Data, shaker_runs: &[Run]) -> Vec<Check> {
    let name = "end of test";
    if !data.has_marks {
        return vec![Check::skip(
            name,
            "/procedure/mark",
            "the recording has no /procedure/mark topic",
        )];
    }
    let marks: Vec<&Mark> = data.marks("test_end").collect();
    if marks.is_empty() {
        return vec![Check::skip(name, "/procedure/mark", "no `test_end` mark")];
    }
    marks
        .into_iter()
        .map(|m| end_row(data, m, shaker_runs))
        .collect()
}

fn end_row(data: &Data, m: &Mark, shaker_runs: &[Run]) -> Check {
    let name = "end of test";
    let instrument = m.text("instrument").unwrap_or(match m.text("test") {
        Some("vibration") => "shaker",
        _ => "instron",
    });
    let subject = format!("/{instrument}/telemetry");
    let row = Check::new(name, &subject, Status::Pass);
    let fail = |row: Check, why: String| row.verdict(Some(why));
    let Some(criterion) = m.text("criterion") else {
        return fail(
            row,
            format!(
                "the test_end mark at t = {} names no criterion",
                instant(m.time)
            ),
        );
    };
    let Some(inst) = data.instruments.get(instrument) else {
        return fail(
            row,
            format!("the test_end mark names the {instrument}, which is not in the recording"),
        );
    };
    let reason = m.text("reason").unwrap_or_default();
    let known = ["strain", "extension", "load", "drop", "contact", "maximum"];
    if !known.contains(&criterion) {
        return fail(
            row,
            format!("criterion `{criterion}` is not one of {}", known.join(", ")),
        );
    }
    // The test's window: from its test_start mark (the last one before) to the end.
    let start = data
        .marks("test_start")
        .filter(|s| s.time <= m.time + TIME_EPS)
        .map(|s| s.time)
        .last()
        .unwrap_or(Real::NEG_INFINITY);
    let event = inst.events.iter().rev().find(|(t, msg)| {
        *t >= start - TIME_EPS && *t <= m.time + TIME_EPS && names_criterion(msg, criterion)
    });
    let keyword = criterion.to_ascii_uppercase();
    let Some((t_end, message)) = event else {
        return fail(
            row,
            format!(
                "the {instrument} reported no end by {criterion} (no END:{keyword} or ENDED \
                 {keyword} event) between the test start and the test_end mark at t = {}",
                instant(m.time)
            ),
        );
    };
    let t_end = *t_end;
    let head = message.split(';').next().unwrap_or(message).to_string();
    let mut row = row.measured(format!("{head} at t = {}", instant(t_end)));
    if !names_criterion(reason, criterion) {
        return fail(
            row,
            format!(
                "the test_end mark gives the reason `{reason}`, which is not the `{criterion}` \
                 criterion"
            ),
        );
    }
    let t = &inst.telemetry;
    let period = t.rate_at(t_end).map_or(0.0, |r| 1.0 / r);
    let late = period + data.control_dt.unwrap_or(0.0) + TIME_EPS;
    let hi = t.index_at_or_after(t_end + late);
    let lo = t.index_at_or_after(start).min(hi);
    let target = m.number("target");
    let why = match criterion {
        "strain" | "extension" => {
            let (channel, scale, unit) = if criterion == "strain" {
                ("strain", 1.0, "%")
            } else {
                ("extension", 1e-3, "mm")
            };
            let shown = |x: Real| {
                if unit == "%" {
                    format!("{} %", sig(x * 100.0))
                } else {
                    format!("{} mm", sig(x * 1e3))
                }
            };
            match (t.channel(channel), target) {
                (None, _) => Some(format!("the {instrument} telemetry has no `{channel}`")),
                (_, None) => Some("the test_end mark has no `target`".to_string()),
                _ if lo >= hi => Some(format!("no {channel} sample during the test")),
                (Some(values), Some(target)) => {
                    let target = target * scale;
                    let tol = TARGET_TOLERANCE * target.abs();
                    let reached = |x: Real| {
                        if target >= 0.0 {
                            x >= target - tol
                        } else {
                            x <= target + tol
                        }
                    };
                    row.expected = format!(
                        "{channel} {} {} (within {} %) by the end, reached at most a sample \
                         period + control tick before it; reason END:{keyword}",
                        if target >= 0.0 { ">=" } else { "<=" },
                        shown(target),
                        sig(TARGET_TOLERANCE * 100.0)
                    );
                    // A recording that stops before the first sample after the end: the
                    // last two samples, extended at their rate to the end, stand for it.
                    let extended = (hi == values.len()
                        && hi >= lo + 2
                        && t.time[hi - 1] < t_end
                        && t_end - t.time[hi - 1] <= late)
                        .then(|| {
                            let k = hi - 1;
                            let rate = (values[k] - values[k - 1]) / (t.time[k] - t.time[k - 1]);
                            values[k] + rate * (t_end - t.time[k])
                        })
                        .filter(|&x| reached(x));
                    if let Some(x) = extended {
                        row.measured += &format!(
                            "; {channel} {} at the end, extended from the last two samples (the \
                             recording stops before a sample after it)",
                            shown(x)
                        );
                        None
                    } else {
                        match (lo..hi).find(|&k| reached(values[k])) {
                            None => {
                                let best = values[lo..hi].iter().copied().fold(
                                    if target >= 0.0 {
                                        Real::NEG_INFINITY
                                    } else {
                                        Real::INFINITY
                                    },
                                    |a, b| if target >= 0.0 { a.max(b) } else { a.min(b) },
                                );
                                Some(format!(
                                    "the {channel} never reached {}: at most {} by t = {}",
                                    shown(target),
                                    shown(best),
                                    instant(t_end)
                                ))
                            }
                            Some(k) => {
                                row.measured += &format!(
                                    "; {channel} reached {} at t = {}",
                                    shown(values[k]),
                                    instant(t.time[k])
                                );
                                (t_end - t.time[k] > late).then(|| {
                                    format!(
                                        "the {channel} reached {} at t = {}, {} before the test \
                                     ended at t = {}",
                                        shown(target),
                                        instant(t.time[k]),
                                        duration(t_end - t.time[k]),
                                        instant(t_end)
                                    )
                                })
                            }
                        }
                    }
                }
            }
        }
        "load" | "drop" => load_end(&mut row, t, criterion, target, lo, hi, t_end),
        "contact" => {
            let debounce = if instrument == "shaker" {
                shaker_runs
                    .iter()
                    .rev()
                    .find(|r| r.t0 <= t_end)
                    .map(|r| r.settings.debounce)
            } else {
                inst.definition
                    .as_ref()
                    .and_then(|d| d.settings.get("contact_debounce").copied())
            };
            contact_end(
                &mut row,
                t,
                debounce,
                data.dt.unwrap_or(0.0),
                lo,
                t_end,
                instrument,
            )
        }
        // "maximum": the schedule rows check the levels; here the event and the reason.
        _ => {
            row.expected = format!("an ENDED {keyword} event; reason {keyword}");
            None
        }
    };
    row.verdict(why)
}

#[allow(clippy::too_many_arguments)]
fn load_end(
    row: &mut Check,
    t: &Telemetry,
    criterion: &str,
    target: Option<Real>,
    lo: usize,
    hi: usize,
    t_end: Real,
) -> Option<String> {
    let Some(load) = t.channel("load") else {
        return Some("the telemetry has no `load`".to_string());
    };
    let Some(target) = target else {
        return Some("the test_end mark has no `target`".to_string());
    };
    if lo >= hi {
        return Some("no load sample during the test".to_string());
    }
    // The load is sampled: between two samples it moves by about what it moved from one
    // sample to the next just before the end.
    let from = hi.saturating_sub(LOAD_SAMPLES).max(lo + 1);
    let swing = (from..hi)
        .map(|k| (load[k] - load[k - 1]).abs())
        .fold(0.0, Real::max);
    let (peak_at, peak) = (lo..hi)
        .map(|k| (k, load[k]))
        .fold(
            (lo, Real::NEG_INFINITY),
            |a, b| if b.1 > a.1 { b } else { a },
        );
    if criterion == "load" {
        let tol = TARGET_TOLERANCE * target.abs() + swing;
        row.expected = format!(
            "load >= {} N (within 0.1 % + the last sample-to-sample change {} N); reason \
             END:LOAD",
            sig(target),
            sig(swing)
        );
        row.measured += &format!(
            "; peak load {} N at t = {}",
            sig(peak),
            instant(t.time[peak_at])
        );
        return (peak < target - tol).then(|| {
            format!(
                "the load never reached {} N: its peak was {} N by t = {}",
                sig(target),
                sig(peak),
                instant(t_end)
            )
        });
    }
    // A drop: target is the fraction of the peak lost (a number above 1 is a percentage).
    let drop = if target > 1.0 { target / 100.0 } else { target };
    let floor = peak * (1.0 - drop);
    let least = (peak_at..hi)
        .map(|k| load[k])
        .fold(Real::INFINITY, Real::min);
    row.expected = format!(
        "load falls to <= peak x (1 - {} %) (within the last sample-to-sample change {} N); \
         reason END:DROP",
        sig(drop * 100.0),
        sig(swing)
    );
    row.measured += &format!("; peak {} N, then down to {} N", sig(peak), sig(least));
    (least > floor + swing + TARGET_TOLERANCE * peak.abs()).then(|| {
        format!(
            "the load fell only to {} N after its peak {} N; a {} % drop needs {} N",
            sig(least),
            sig(peak),
            sig(drop * 100.0),
            sig(floor)
        )
    })
}

fn contact_end(
    row: &mut Check,
    t: &Telemetry,
    debounce: Option<Real>,
    dt: Real,
    lo: usize,
    t_end: Real,
    instrument: &str,
) -> Option<String> {
    let Some(contact) = t.channel("contact") else {
        return Some("the telemetry has no `contact`".to_string());
    };
    let Some(debounce) = debounce else {
        return Some(format!("no contact debounce known for the {instrument}"));
    };
    row.expected = format!(
        "contact 0 in every sample of the debounce {} before the end, after contact earlier; \
         reason CONTACT",
        duration(debounce)
    );
    // Contact was lost at `since` and the test ended once `t_end - since > debounce`: every
    // sample in [t_end - debounce, t_end] reads 0 (a DEM step of slack at the start).
    let from = t.index_at_or_after(t_end - debounce + dt + TIME_EPS);
    let to = t.index_at_or_after(t_end + TIME_EPS);
    let window: Vec<usize> = if from < to {
        (from..to).collect()
    } else {
        // No sample inside the debounce: the last one before the end.
        (to.saturating_sub(1)..to).collect()
    };
    if window.is_empty() {
        return Some("no contact sample before the end".to_string());
    }
    if let Some(&k) = window
        .iter()
        .find(|&&k| contact[k] >= 0.5 || contact[k].is_nan())
    {
        return Some(format!(
            "contact was {} at t = {}, within the debounce {} before the end at t = {}",
            sig(contact[k]),
            instant(t.time[k]),
            duration(debounce),
            instant(t_end)
        ));
    }
    let had = (lo..window[0]).any(|k| contact[k] >= 0.5);
    row.measured += &format!(
        "; contact 0 in the {} samples from t = {}",
        window.len(),
        instant(t.time[window[0]])
    );
    (!had).then(|| {
        format!(
            "the telemetry shows no contact before it was lost (none from the test start to t \
             = {})",
            instant(t.time[window[0]])
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reasons_name_criteria_by_their_keyword() {
        assert!(names_criterion("END:STRAIN", "strain"));
        assert!(names_criterion(
            "END:STRAIN: strain 10 % reached; crosshead at 3 mm; STOPPED",
            "strain"
        ));
        assert!(names_criterion(
            "ENDED CONTACT: the top cap lost contact",
            "contact"
        ));
        assert!(names_criterion("CONTACT", "contact"));
        assert!(names_criterion("end:load", "load"));
        assert!(!names_criterion("LIMIT:LOAD: |load| 5 N is over", "load"));
        assert!(!names_criterion("END:EXTENSION", "strain"));
        assert!(!names_criterion("ABORTED FORCE: ...", "contact"));
        assert!(!names_criterion("END:LOADS", "load"));
    }
}
