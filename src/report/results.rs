//! The tests' own results, from the telemetry between a run's `test_start` and `test_end`
//! marks: the stress-strain curve and its quadratic fit (compression), the indenter's force
//! against indentation with its peak and failure (bending), Gamma at failure with the level
//! in effect and the measured amplitude (vibration), and the cluster lifted by the hook
//! (pull). Units are converted to SI from the instruments' channel units (%, kPa, mm, g).

use crate::analysis::{
    self, analyse_bending, analyse_stress_strain, peak_acceleration_g, BendingOptions,
    ContactRecord, StressStrainOptions, STANDARD_GRAVITY,
};
use crate::math::{Real, Vector};

use super::analyse::RunAnalysis;
use super::load::{Run, Snapshot};

/// The vibration test's result.
#[derive(Clone, Debug, PartialEq)]
pub struct Vibration {
    /// Gamma at failure as the shaker reported it (`MEAS:FAIL?`) [g].
    pub failure_g: Option<Real>,
    /// Time of failure: the last sample with contact before it was lost for good [s].
    pub failure_time: Option<Real>,
    /// The level in effect then, from the `level` channel [g].
    pub level_g: Option<Real>,
    /// Measured peak acceleration over the last drive period before failure [g].
    pub measured_g: Option<Real>,
    /// Whether the test ended at the schedule's maximum without failing.
    pub survived: bool,
    /// Envelope of the measured acceleration: (time [s], peak |a| over one period [g]).
    pub envelope: Vec<(Real, Real)>,
    /// The level against time: (time [s], level [g]), where it changes.
    pub levels: Vec<(Real, Real)>,
}

/// The pull test's result.
#[derive(Clone, Debug, PartialEq)]
pub struct Pull {
    /// Bodies whose centre ended above the bed (the procedure's count, hook included).
    pub lifted: Option<usize>,
    /// The largest cluster lifted: bodies above the bed connected to the hook through
    /// contacts, hook included.
    pub cluster: Option<usize>,
    /// Load against extension: (extension [m], load [N]).
    pub curve: Vec<(Real, Real)>,
}

/// Telemetry of `instrument` between the marks `test_start` and `test_end` (to the end of
/// the recording without `test_end`): the named columns.
fn test_window<const N: usize>(
    run: &Run,
    instrument: &str,
    names: [&str; N],
) -> Option<[Vec<Real>; N]> {
    let start = run.mark("test_start")?.time;
    let end = run.mark("test_end").map_or(Real::INFINITY, |m| m.time);
    let t = run.telemetry.get(instrument)?;
    let time = t.column("time")?;
    let cols: Vec<&[Real]> = names.iter().map(|n| t.column(n)).collect::<Option<_>>()?;
    let mut out: [Vec<Real>; N] = std::array::from_fn(|_| Vec::new());
    for (k, &tk) in time.iter().enumerate() {
        if tk >= start - 1e-9 && tk <= end + 1e-9 {
            for (o, c) in out.iter_mut().zip(&cols) {
                o.push(c[k]);
            }
        }
    }
    Some(out)
}

/// The scale from an instrument channel's unit to SI.
fn to_si(run: &Run, instrument: &str, channel: &str) -> Real {
    let unit = run.telemetry.get(instrument).and_then(|t| {
        let k = t.channels.iter().position(|c| c == channel)?;
        Some(t.units[k].as_str())
    });
    match unit {
        Some("mm") => 1e-3,
        Some("%") => 1e-2,
        Some("kPa") => 1e3,
        Some("MPa") => 1e6,
        Some("g") => STANDARD_GRAVITY,
        _ => 1.0,
    }
}

/// The factor from the test's stresses and forces to the lab's: a test run under gravity
/// scaled to `g` of 9.81 m/s^2 (the `test_start` mark's `gravity`, set by
/// `column::lighten` for grains softer than the lab's) bears every load `g` times smaller,
/// so they are `1 / g` times the test's; `None` under the full weight.
fn lab_scale(run: &Run) -> Option<Real> {
    let g = run.mark("test_start")?.number("gravity")?;
    (g > 0.0 && g < 1.0).then(|| 1.0 / g)
}

/// Pushes `lab_scale` ([`lab_scale`]), if the test ran under scaled gravity.
fn push_lab_scale(run: &Run, a: &mut RunAnalysis) {
    if let Some(scale) = lab_scale(run) {
        a.push(
            "lab_scale",
            scale,
            "1",
            "the lab's stresses and forces over the test's: the test ran under gravity scaled by young / young_lab (docs/specimen.md)",
        );
    }
}

/// Pushes `key_lab`, the scalar `key` times the lab's scale ([`lab_scale`]), if the test
/// ran under scaled gravity and `key` was computed.
fn push_lab(
    run: &Run,
    a: &mut RunAnalysis,
    key: &'static str,
    key_lab: &'static str,
    doc: &'static str,
) {
    let Some(scale) = lab_scale(run) else {
        return;
    };
    let Some(s) = a.scalars.iter().find(|s| s.key == key) else {
        return;
    };
    let (value, unit) = (s.value * scale, s.unit);
    a.push(key_lab, value, unit, doc);
}

/// Compression: the stress-strain curve of the test and its quadratic fit for eps <= 0.05.
pub(crate) fn compression(run: &Run, a: &mut RunAnalysis) {
    let Some([strain, stress]) = test_window(run, "instron", ["strain", "stress"]) else {
        a.notes.push(
            "compression: no test in the recording (no test_start mark or Instron telemetry)"
                .into(),
        );
        return;
    };
    let (ks, kp) = (
        to_si(run, "instron", "strain"),
        to_si(run, "instron", "stress"),
    );
    let strain: Vec<Real> = strain.iter().map(|v| v * ks).collect();
    let stress: Vec<Real> = stress.iter().map(|v| v * kp).collect();
    match analyse_stress_strain(&strain, &stress, StressStrainOptions::default()) {
        Ok(r) => {
            a.push(
                "initial_stiffness",
                r.initial_stiffness(),
                "Pa",
                "c1 of the quadratic fit sigma = c0 + c1 eps + c2 eps^2 for eps <= 0.05",
            );
            a.push(
                "stiffening",
                r.stiffening(),
                "Pa",
                "c2 of the quadratic fit (strain-stiffening coefficient)",
            );
            a.push("fit_intercept", r.fit.c0, "Pa", "c0 of the quadratic fit");
            a.push(
                "fit_r_squared",
                r.fit.stats.r_squared,
                "1",
                "r^2 of the quadratic fit",
            );
            a.push(
                "peak_stress",
                r.peak_stress,
                "Pa",
                "largest stress in the test",
            );
            a.push(
                "peak_stress_strain",
                r.peak_strain,
                "1",
                "strain at the largest stress",
            );
            a.compression = Some(r);
            push_lab_scale(run, a);
            push_lab(
                run,
                a,
                "initial_stiffness",
                "initial_stiffness_lab",
                "c1 in the lab's units (times lab_scale)",
            );
            push_lab(
                run,
                a,
                "stiffening",
                "stiffening_lab",
                "c2 in the lab's units (times lab_scale)",
            );
            push_lab(
                run,
                a,
                "peak_stress",
                "peak_stress_lab",
                "largest stress in the lab's units (times lab_scale)",
            );
        }
        Err(e) => a.notes.push(format!("compression: {e}")),
    }
}

/// Bending: the indenter's force against indentation, its peak, failure and initial slope.
pub(crate) fn bending(run: &Run, a: &mut RunAnalysis) {
    let Some([ext, load]) = test_window(run, "instron", ["extension", "load"]) else {
        a.notes.push("bending: no test in the recording".into());
        return;
    };
    let k = to_si(run, "instron", "extension");
    let ext: Vec<Real> = ext.iter().map(|v| v * k).collect();
    let options = BendingOptions {
        contact_threshold: run
            .param_number("touch_load")
            .unwrap_or(BendingOptions::default().contact_threshold),
        ..BendingOptions::default()
    };
    match analyse_bending(&ext, &load, options) {
        Ok(b) => {
            a.push(
                "bending_peak_force",
                b.peak_force,
                "N",
                "peak indenter force",
            );
            a.push(
                "bending_peak_indentation",
                b.peak_indentation,
                "m",
                "indentation at the peak",
            );
            if let Some(f) = &b.failure {
                a.push(
                    "bending_failure_indentation",
                    f.indentation,
                    "m",
                    "indentation where the load dropped to zero after the peak",
                );
            }
            if let Some(s) = &b.initial_slope {
                a.push(
                    "bending_initial_slope",
                    s.c1,
                    "N/m",
                    "slope of the linear rise (up to 30 % of the peak)",
                );
            }
            a.bending = Some(b);
            push_lab_scale(run, a);
            push_lab(
                run,
                a,
                "bending_peak_force",
                "bending_peak_force_lab",
                "peak indenter force in the lab's units (times lab_scale)",
            );
            push_lab(
                run,
                a,
                "bending_initial_slope",
                "bending_initial_slope_lab",
                "slope of the linear rise in the lab's units (times lab_scale)",
            );
        }
        Err(e) => a.notes.push(format!("bending: {e}")),
    }
}

/// Vibration: Gamma at failure, the level in effect and the measured amplitude then, the
/// envelope of the table's acceleration and the schedule's levels.
pub(crate) fn vibration(run: &Run, a: &mut RunAnalysis) {
    let Some([t, acc, level, contact]) =
        test_window(run, "shaker", ["time", "acceleration", "level", "contact"])
    else {
        a.notes.push("vibration: no test in the recording".into());
        return;
    };
    let end = run.mark("test_end");
    let frequency = run
        .mark("schedule")
        .and_then(|m| m.number("frequency_hz"))
        .or_else(|| run.param_number("frequency"))
        .unwrap_or(20.0);
    // Failure: the last sample with contact before contact is lost for good.
    let failure_k = contact.iter().rposition(|&c| c >= 0.5);
    let failed = end
        .and_then(|m| m.values.get("criterion"))
        .and_then(|v| v.as_str())
        == Some("contact");
    let mut v = Vibration {
        failure_g: end.and_then(|m| m.number("failure_g")).filter(|_| failed),
        failure_time: None,
        level_g: None,
        measured_g: None,
        survived: !failed && end.is_some(),
        envelope: envelope(&t, &acc, frequency),
        levels: Vec::new(),
    };
    for (k, &l) in level.iter().enumerate() {
        if v.levels.last().is_none_or(|&(_, last)| last != l) && l.is_finite() {
            v.levels.push((t[k], l));
        }
    }
    if let (true, Some(k)) = (failed, failure_k) {
        v.failure_time = Some(t[k]);
        v.level_g = Some(level[k]);
        let a_si: Vec<Real> = acc
            .iter()
            .map(|x| x * to_si(run, "shaker", "acceleration"))
            .collect();
        match peak_acceleration_g(&t, &a_si, t[k], frequency) {
            Ok(p) => v.measured_g = Some(p.fitted_g.unwrap_or(p.peak_g)),
            Err(e) => a.notes.push(format!("vibration: measured peak: {e}")),
        }
    }
    if let Some(g) = v.failure_g {
        a.push(
            "failure_gamma",
            g,
            "g",
            "Gamma at failure (the shaker's MEAS:FAIL?)",
        );
    }
    if let Some(g) = v.level_g {
        a.push(
            "failure_level",
            g,
            "g",
            "the level in effect at failure (telemetry)",
        );
    }
    if let Some(g) = v.measured_g {
        a.push(
            "failure_measured",
            g,
            "g",
            "measured peak acceleration over the last period before failure",
        );
    }
    if let Some(t) = v.failure_time {
        a.push(
            "failure_time",
            t,
            "s",
            "time of failure (last sample with contact)",
        );
    }
    a.vibration = Some(v);
}

/// Peak |a| per drive period: (period's start time [s], peak [channel unit]).
fn envelope(t: &[Real], a: &[Real], frequency: Real) -> Vec<(Real, Real)> {
    let period = 1.0 / frequency.max(1e-6);
    let mut out: Vec<(Real, Real)> = Vec::new();
    let mut start = None;
    let mut peak: Real = 0.0;
    for (&tk, &ak) in t.iter().zip(a) {
        let s = *start.get_or_insert(tk);
        if tk >= s + period {
            out.push((s, peak));
            start = Some(tk);
            peak = 0.0;
        }
        if ak.is_finite() {
            peak = peak.max(ak.abs());
        }
    }
    if let Some(s) = start {
        out.push((s, peak));
    }
    out
}

/// Pull: the bodies lifted, the cluster hanging on the hook, the load on the wire.
pub(crate) fn pull(run: &Run, a: &mut RunAnalysis) {
    let end = run.mark("test_end");
    let mut p = Pull {
        lifted: end.and_then(|m| m.number("lifted")).map(|n| n as usize),
        cluster: None,
        curve: Vec::new(),
    };
    if let Some([ext, load]) = test_window(run, "instron", ["extension", "load"]) {
        let k = to_si(run, "instron", "extension");
        p.curve = ext.iter().zip(&load).map(|(e, l)| (e * k, *l)).collect();
        let peak = load
            .iter()
            .copied()
            .filter(|x| x.is_finite())
            .fold(Real::NAN, Real::max);
        a.push(
            "pull_peak_sampled",
            peak,
            "N",
            "largest load on the wire among the telemetry samples",
        );
    }
    // The cluster: bodies centred above the bed top + 2 mm (the procedure's criterion)
    // connected to the hook through contacts. The test_start mark names the hook's
    // particle and the bed's top (the top after the hook was covered); recordings made
    // before it did have the hook as the last body and the bed as poured.
    let start = run.mark("test_start");
    let bed = start
        .and_then(|m| m.number("bed_top_mm"))
        .map(|mm| mm * 1e-3)
        .or_else(|| {
            run.mark("pour")
                .and_then(|m| run.snapshot_after(m.time))
                .and_then(bed_top)
        });
    let last = end.and_then(|m| run.snapshot_after(m.time));
    match (bed, last) {
        (Some(bed), Some(s)) if s.contacts.is_some() && !s.positions.is_empty() => {
            let contacts: &[ContactRecord] = s.contacts.as_deref().unwrap_or_default();
            let include: Vec<bool> = s.positions.iter().map(|q| q[2] > bed + 2e-3).collect();
            let hook = start
                .and_then(|m| m.number("hook"))
                .map_or(s.positions.len() - 1, |h| h as usize) as u32;
            if hook as usize >= s.positions.len() {
                a.notes.push(format!(
                    "pull: the hook, particle {hook}, is not in the last snapshot ({} particles)",
                    s.positions.len()
                ));
                a.pull = Some(p);
                return;
            }
            match analysis::cluster_containing(contacts, s.positions.len(), Some(&include), hook) {
                Ok(Some(c)) => p.cluster = Some(c.len()),
                Ok(None) => p.cluster = Some(0),
                Err(e) => a.notes.push(format!("pull: cluster: {e}")),
            }
        }
        _ => a.notes.push(
            "pull: the cluster needs a snapshot after the pour and one with contacts at the end"
                .into(),
        ),
    }
    if let Some(f) = end.and_then(|m| m.number("peak_n")) {
        a.push(
            "pull_peak_load",
            f,
            "N",
            "peak load on the wire (the Instron's MEAS:PEAK?, tracked every control tick)",
        );
    }
    if let Some(n) = p.lifted {
        a.push(
            "pull_lifted",
            n as Real,
            "1",
            "bodies centred above the bed at the end (hook included)",
        );
    }
    if let Some(n) = p.cluster {
        a.push("pull_cluster", n as Real, "1", "largest entangled cluster lifted: bodies above the bed connected to the hook (hook included)");
    }
    a.pull = Some(p);
}

/// Top of the bed in snapshot `s`: the highest sphere top [m].
fn bed_top(s: &Snapshot) -> Option<Real> {
    if !s.has_templates() {
        return None;
    }
    let mut top = Real::NEG_INFINITY;
    for ((p, q), &t) in s.positions.iter().zip(&s.orientations).zip(&s.template) {
        let r = analysis::rotation_from_xyzw(*q)?;
        for x in &s.templates[t].spheres {
            let c = Vector::new(p[0], p[1], p[2]) + r * Vector::new(x[0], x[1], x[2]);
            top = top.max(c.z + x[3]);
        }
    }
    top.is_finite().then_some(top)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_envelope_holds_the_peak_of_each_period() {
        let f = 20.0;
        let t: Vec<Real> = (0..2000).map(|k| k as Real / 2000.0).collect();
        let a: Vec<Real> = t
            .iter()
            .map(|&t| (1.0 + t) * (2.0 * std::f64::consts::PI * f * t).sin())
            .collect();
        let e = envelope(&t, &a, f);
        assert_eq!(e.len(), 20);
        for (t0, peak) in &e {
            // The amplitude grows linearly: the period's peak lies between its ends'.
            assert!(*peak <= 1.0 + t0 + 1.0 / f + 1e-9 && *peak >= (1.0 + t0) * 0.99);
        }
    }
}
