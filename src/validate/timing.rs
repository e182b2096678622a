//! Acquisition timing of one telemetry topic: `seq`, `missed samples`, `rate`, `jitter`.
//!
//! The bench samples an instrument on the grid `t_a + k / rate` (k = 1, 2, ..., `t_a` where
//! the rate was last set) after the first DEM step that reaches `t_k - dt/2`, and stamps the
//! sample with that step's time, so every sample lies in `[t_k - dt/2, t_k + dt/2)`. Two
//! consecutive samples are therefore `1/rate` apart to within `dt` (the jitter bound), and
//! over a run of `n` consecutive intervals the mean interval is `1/rate` to within `dt / n`
//! (only the run's two ends count). A rate change re-anchors the grid at the control tick
//! where it was recorded: the first sample after it is due one new period later.

use std::collections::BTreeMap;

use crate::math::Real;

use super::data::{Instrument, Telemetry};
use super::report::{Check, Status};
use super::show::{duration, instant, sig};
use super::TIME_EPS;

/// An interval longer than this many periods is a missed sample.
const MISSED_PERIODS: Real = 1.5;

/// A stretch of samples at one configured rate.
struct Segment {
    rate: Real,
    /// Where the grid was anchored, when the recording says (a rate change).
    anchor: Option<Real>,
    /// Sample indices.
    range: std::ops::Range<usize>,
}

fn segments(t: &Telemetry) -> Option<Vec<Segment>> {
    let mut out = Vec::new();
    let first = t.rate?;
    let mut start = 0;
    let mut rate = first;
    let mut anchor = None;
    for &(at, r) in &t.rate_changes {
        // A sample at the change's own tick belongs to the old rate.
        let end = t.time.partition_point(|&s| s <= at).max(start);
        out.push(Segment {
            rate,
            anchor,
            range: start..end,
        });
        start = end;
        rate = r;
        anchor = Some(at);
    }
    out.push(Segment {
        rate,
        anchor,
        range: start..t.time.len(),
    });
    Some(out)
}

/// A place where samples are missing.
#[derive(Clone, Copy, Debug)]
struct Gap {
    before: Real,
    after: Real,
    missing: u64,
    seq: Option<(u64, u64)>,
}

/// Interval statistics of one segment.
#[derive(Default)]
struct Intervals {
    /// Intervals between consecutive samples (no gap), their runs and sum [s].
    n: usize,
    runs: usize,
    sum: Real,
    /// Intervals whose deviation is counted: those, and the one from the anchor.
    jitter_n: usize,
    max_dev: Real,
    max_dev_at: Real,
    sum_dev2: Real,
}

/// The four rows of one telemetry topic. `dt` is the DEM step [s].
pub(crate) fn check(inst: &Instrument, dt: Option<Real>) -> Vec<Check> {
    let t = &inst.telemetry;
    let topic = t.topic.as_str();
    let names = ["seq", "missed samples", "rate", "jitter"];
    if t.time.len() < 2 {
        let why = format!(
            "{} sample{} recorded: nothing to time",
            t.time.len(),
            if t.time.len() == 1 { "" } else { "s" }
        );
        return names
            .iter()
            .map(|n| Check::skip(n, topic, why.clone()))
            .collect();
    }
    let mut rows = vec![seq_row(t)];

    // Gaps by the sample after them: seq jumps, and intervals over 1.5 periods.
    let mut gaps: BTreeMap<usize, Gap> = BTreeMap::new();
    for k in 1..t.seq.len() {
        let (a, b) = (t.seq[k - 1], t.seq[k]);
        if b > a + 1 {
            gaps.insert(
                k,
                Gap {
                    before: t.time[k - 1],
                    after: t.time[k],
                    missing: b - a - 1,
                    seq: Some((a, b)),
                },
            );
        }
    }
    let Some(segments) = segments(t) else {
        rows.push(missed_row(t, &gaps, None));
        let why = "the telemetry channel has no `rate` metadata";
        rows.push(Check::skip("rate", topic, why));
        rows.push(Check::skip("jitter", topic, why));
        return rows;
    };
    let mut stats: Vec<Intervals> = Vec::new();
    for seg in &segments {
        let period = 1.0 / seg.rate;
        let mut s = Intervals::default();
        let mut in_run = false;
        for k in seg.range.clone() {
            let prev = if k > seg.range.start {
                t.time[k - 1]
            } else if let Some(a) = seg.anchor {
                a
            } else {
                continue;
            };
            let d = t.time[k] - prev;
            let by_time = if d > MISSED_PERIODS * period {
                ((d / period).round() as u64).saturating_sub(1).max(1)
            } else {
                0
            };
            let seq_gap = gaps.get(&k).map_or(0, |g| g.missing);
            if by_time > 0 || seq_gap > 0 {
                let g = gaps.entry(k).or_insert(Gap {
                    before: prev,
                    after: t.time[k],
                    missing: 0,
                    seq: None,
                });
                g.missing = g.missing.max(by_time);
                in_run = false;
                continue;
            }
            let dev = d - period;
            s.jitter_n += 1;
            s.sum_dev2 += dev * dev;
            if dev.abs() > s.max_dev {
                s.max_dev = dev.abs();
                s.max_dev_at = t.time[k];
            }
            // The interval from the anchor places the grid (jitter), it does not time the
            // rate: the mean counts intervals between samples only.
            if k == seg.range.start {
                continue;
            }
            if !in_run {
                s.runs += 1;
                in_run = true;
            }
            s.n += 1;
            s.sum += d;
        }
        stats.push(s);
    }
    rows.push(missed_row(t, &gaps, Some(&segments)));
    match dt {
        Some(dt) => {
            rows.push(rate_row(topic, &segments, &stats, dt));
            rows.push(jitter_row(topic, &segments, &stats, dt));
        }
        None => {
            let why = "the `run` metadata has no DEM step `dt` to derive the tolerance from";
            rows.push(Check::skip("rate", topic, why));
            rows.push(Check::skip("jitter", topic, why));
        }
    }
    rows
}

fn seq_row(t: &Telemetry) -> Check {
    let n = t.seq.len();
    let row =
        Check::new("seq", &t.topic, Status::Pass).expected("seq and time strictly increasing");
    let mut why = None;
    for k in 1..n {
        if t.seq[k] <= t.seq[k - 1] {
            why = Some(format!(
                "seq {} follows seq {} at t = {}",
                t.seq[k],
                t.seq[k - 1],
                instant(t.time[k])
            ));
            break;
        }
        let later = t.time[k] > t.time[k - 1];
        if !later {
            why = Some(format!(
                "sample seq {} at t = {} is not after the one before it (t = {})",
                t.seq[k],
                instant(t.time[k]),
                instant(t.time[k - 1])
            ));
            break;
        }
    }
    row.measured(format!(
        "{n} samples, seq {}..{}, t = {} to {}",
        t.seq[0],
        t.seq[n - 1],
        instant(t.time[0]),
        instant(t.time[n - 1])
    ))
    .verdict(why)
}

fn missed_row(t: &Telemetry, gaps: &BTreeMap<usize, Gap>, segments: Option<&[Segment]>) -> Check {
    let expected = match segments {
        Some(s) if s.len() == 1 => format!(
            "seq steps by 1 and no interval over {MISSED_PERIODS}/rate = {}",
            duration(MISSED_PERIODS / s[0].rate)
        ),
        Some(_) => format!("seq steps by 1 and no interval over {MISSED_PERIODS}/rate"),
        None => "seq steps by 1".to_string(),
    };
    let row = Check::new("missed samples", &t.topic, Status::Pass).expected(expected);
    if gaps.is_empty() {
        return row
            .measured(format!("none in {} samples", t.seq.len()))
            .verdict(None);
    }
    let missing: u64 = gaps.values().map(|g| g.missing).sum();
    let describe = |g: &Gap| {
        let seq = g
            .seq
            .map(|(a, b)| format!(" (seq {a} -> {b})"))
            .unwrap_or_default();
        format!(
            "{} sample{} missing between t = {} and {}{seq}",
            g.missing,
            if g.missing == 1 { "" } else { "s" },
            instant(g.before),
            instant(g.after)
        )
    };
    let listed: Vec<String> = gaps.values().take(3).map(describe).collect();
    let more = if gaps.len() > 3 {
        format!("; {} more gaps", gaps.len() - 3)
    } else {
        String::new()
    };
    row.measured(format!(
        "{missing} missing in {} gap{}",
        gaps.len(),
        if gaps.len() == 1 { "" } else { "s" }
    ))
    .verdict(Some(format!("{}{more}", listed.join("; "))))
}

fn segment_label(seg: &Segment, segments: &[Segment]) -> String {
    match seg.anchor {
        _ if segments.len() == 1 => String::new(),
        None => "at the start: ".to_string(),
        Some(a) => format!("from {}: ", instant(a)),
    }
}

fn rate_row(topic: &str, segments: &[Segment], stats: &[Intervals], dt: Real) -> Check {
    let mut measured = Vec::new();
    let mut expected = Vec::new();
    let mut why = None;
    for (seg, s) in segments.iter().zip(stats) {
        let label = segment_label(seg, segments);
        let period = 1.0 / seg.rate;
        if period < dt * (1.0 - 1e-12) {
            why.get_or_insert(format!(
                "{label}the configured {} Hz is above 1/dt = {} Hz: one sample per DEM step \
                 at most",
                sig(seg.rate),
                sig(1.0 / dt)
            ));
        }
        if s.n == 0 {
            measured.push(format!("{label}no whole interval"));
            continue;
        }
        let mean = s.sum / s.n as Real;
        let tol = dt * s.runs as Real / s.n as Real + TIME_EPS;
        measured.push(format!(
            "{label}{} Hz (mean interval {} over {} intervals)",
            sig(1.0 / mean),
            duration(mean),
            s.n
        ));
        expected.push(format!(
            "{label}{} Hz: mean interval within dt x runs / intervals = {} of {}",
            sig(seg.rate),
            duration(tol),
            duration(period)
        ));
        if (mean - period).abs() > tol {
            why.get_or_insert(format!(
                "{label}samples come at {} Hz, not the configured {} Hz: the mean interval {} \
                 is {} off 1/rate",
                sig(1.0 / mean),
                sig(seg.rate),
                duration(mean),
                duration(mean - period)
            ));
        }
    }
    Check::new("rate", topic, Status::Pass)
        .measured(measured.join("; "))
        .expected(expected.join("; "))
        .verdict(why)
}

fn jitter_row(topic: &str, segments: &[Segment], stats: &[Intervals], dt: Real) -> Check {
    let (mut n, mut sum2, mut max, mut max_at) = (0usize, 0.0, 0.0, Real::NAN);
    for s in stats {
        n += s.jitter_n;
        sum2 += s.sum_dev2;
        if s.max_dev > max {
            max = s.max_dev;
            max_at = s.max_dev_at;
        }
    }
    let row = Check::new("jitter", topic, Status::Pass).expected(format!(
        "max |interval - 1/rate| < dt = {} (each sample within dt/2 of its grid point)",
        duration(dt)
    ));
    if n == 0 {
        return row.verdict(Some("no interval between consecutive samples".into()));
    }
    let rms = (sum2 / n as Real).sqrt();
    let why = (max >= dt + TIME_EPS).then(|| {
        let seg = segments
            .iter()
            .rev()
            .find(|s| s.anchor.is_none_or(|a| a < max_at))
            .map_or(Real::NAN, |s| s.rate);
        format!(
            "the interval ending at t = {} is {} off 1/rate = {}, more than a DEM step",
            instant(max_at),
            duration(max),
            duration(1.0 / seg)
        )
    });
    row.measured(format!(
        "max {}, rms {} over {n} intervals",
        duration(max),
        duration(rms)
    ))
    .verdict(why)
}
