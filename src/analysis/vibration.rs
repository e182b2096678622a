//! Vibration: the ramp level in effect at failure, and the measured peak acceleration.
//!
//! The shaker's schedule (SPEC §2, §3) starts level 0 at t0 and steps every `interval`: level
//! k = floor((t − t0)/interval) has peak acceleration Γ_k = start + step · k [g]. Times are
//! simulation times; a time within 1e-9 of an interval before a step counts as the new level,
//! so that nanosecond-rounded timestamps land on the level they were meant for. From the
//! measured acceleration samples (t [s], a [m/s²]) the amplitude in the last full drive period
//! before failure, [t_fail − 1/f, t_fail], is reported twice: the largest |a| sampled, and the
//! amplitude of a least-squares fit a = A sin ωt + B cos ωt + C at the drive frequency
//! (sqrt(A² + B²), which does not underestimate between samples). Both in units of standard
//! gravity g = 9.80665 m/s².

use super::error::AnalysisError;
use super::fit::least_squares;
use crate::math::Real;

/// Standard gravity [m/s²] (CGPM 1901).
pub const STANDARD_GRAVITY: Real = 9.80665;

/// A stepped acceleration schedule.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RampSchedule {
    /// Peak acceleration of level 0 [g].
    pub start_g: Real,
    /// Increase per level [g] (SPEC: 0.1).
    pub step_g: Real,
    /// Duration of a level [s] (SPEC: 10).
    pub interval_s: Real,
    /// Start of level 0 [s].
    pub t0_s: Real,
}

impl RampSchedule {
    /// Index of the level in effect at `t` [s]; `None` before t0, for a non-finite `t` or a
    /// schedule whose interval is not finite and positive.
    pub fn level_index(&self, t: Real) -> Option<u64> {
        if !(self.interval_s > 0.0 && self.interval_s.is_finite() && t.is_finite()) {
            return None;
        }
        let k = ((t - self.t0_s) / self.interval_s + 1e-9).floor();
        (k >= 0.0).then_some(k as u64)
    }

    /// Peak acceleration of the level in effect at `t` [g]; `None` as for [`Self::level_index`].
    pub fn level_at(&self, t: Real) -> Option<Real> {
        self.level_index(t)
            .map(|k| self.start_g + self.step_g * k as Real)
    }
}

/// Amplitude of the measured acceleration over the last period before failure.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PeakAcceleration {
    /// Largest |a| sampled in the window [g].
    pub peak_g: Real,
    /// Amplitude of the sine fit at the drive frequency [g]; `None` with fewer than 4 samples.
    pub fitted_g: Option<Real>,
    /// Samples in the window.
    pub n: usize,
    /// Window start [s].
    pub window_start: Real,
}

/// Amplitude of `a` [m/s²] sampled at `t` [s] over [t_fail − 1/f, t_fail], f the drive
/// frequency [Hz]. Non-finite samples are skipped.
pub fn peak_acceleration_g(
    t: &[Real],
    a: &[Real],
    t_fail: Real,
    frequency_hz: Real,
) -> Result<PeakAcceleration, AnalysisError> {
    if t.len() != a.len() {
        return Err(AnalysisError::LengthMismatch {
            what: "acceleration times and values",
            left: t.len(),
            right: a.len(),
        });
    }
    if !(frequency_hz > 0.0 && frequency_hz.is_finite()) {
        return Err(AnalysisError::InvalidParameter {
            name: "frequency_hz",
            value: frequency_hz,
            reason: "must be finite and > 0",
        });
    }
    if !t_fail.is_finite() {
        return Err(AnalysisError::InvalidParameter {
            name: "t_fail",
            value: t_fail,
            reason: "must be finite",
        });
    }
    let start = t_fail - 1.0 / frequency_hz;
    let (wt, wa): (Vec<Real>, Vec<Real>) = t
        .iter()
        .zip(a)
        .filter(|(ti, ai)| ti.is_finite() && ai.is_finite() && **ti >= start && **ti <= t_fail)
        .map(|(&ti, &ai)| (ti, ai))
        .unzip();
    if wt.is_empty() {
        return Err(AnalysisError::TooFewPoints {
            what: "acceleration samples in the last period before failure",
            needed: 1,
            got: 0,
        });
    }
    let peak = wa.iter().fold(0.0, |m: Real, v| m.max(v.abs()));
    let omega = std::f64::consts::TAU * frequency_hz;
    // Phase measured from the window start keeps sin/cos arguments small.
    let fitted = (wt.len() >= 4)
        .then(|| {
            let s: Vec<Real> = wt.iter().map(|&x| (omega * (x - start)).sin()).collect();
            let c: Vec<Real> = wt.iter().map(|&x| (omega * (x - start)).cos()).collect();
            let one = vec![1.0; wt.len()];
            least_squares(&[s, c, one], &wa)
                .map(|ls| ls.coefficients[0].hypot(ls.coefficients[1]) / STANDARD_GRAVITY)
        })
        .flatten();
    Ok(PeakAcceleration {
        peak_g: peak / STANDARD_GRAVITY,
        fitted_g: fitted,
        n: wt.len(),
        window_start: start,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn levels_step_on_schedule() {
        let s = RampSchedule {
            start_g: 0.2,
            step_g: 0.1,
            interval_s: 10.0,
            t0_s: 3.0,
        };
        assert_eq!(s.level_at(2.9), None);
        assert_eq!(s.level_index(3.0), Some(0));
        assert_eq!(s.level_index(12.999), Some(0));
        assert_eq!(s.level_index(13.0), Some(1));
        // 3 + 10·7 written as a nanosecond-rounded time just under the step.
        assert_eq!(s.level_index(72.999_999_999_9), Some(7));
        assert!((s.level_at(75.0).unwrap() - 0.9).abs() < 1e-12);
        assert_eq!(s.level_at(Real::NAN), None);
    }

    #[test]
    fn amplitude_of_a_sampled_sine() {
        // 1.3 g at 20 Hz sampled at 1 kHz with an offset phase, then failure at t = 4.0123 s.
        let g = STANDARD_GRAVITY;
        let (amp, f, fs) = (1.3 * g, 20.0, 1000.0);
        let t: Vec<Real> = (0..5000).map(|i| i as Real / fs).collect();
        let a: Vec<Real> = t
            .iter()
            .map(|&x| amp * (std::f64::consts::TAU * f * x + 0.4).sin() + 0.05)
            .collect();
        let p = peak_acceleration_g(&t, &a, 4.0123, f).unwrap();
        assert_eq!(p.n, 50);
        assert!((p.fitted_g.unwrap() - 1.3).abs() < 1e-9);
        // Sampled peak: within (1 − cos(π f / fs)) of the amplitude, offset included.
        let tol = 1.3 * (1.0 - (std::f64::consts::PI * f / fs).cos()) + 0.05 / g + 1e-12;
        assert!((p.peak_g - 1.3).abs() <= tol, "{}", p.peak_g);
        assert!(peak_acceleration_g(&t, &a, 100.0, f).is_err());
        assert!(peak_acceleration_g(&t, &a, 1.0, 0.0).is_err());
    }
}
