//! The controller's demand: a level that ramps by a raised cosine, times a sine of constant
//! frequency, with its exact time derivatives; and the per-cycle fit of a measured level.
//!
//! With the level `Gamma(t)` [m/s^2] and `w = 2 pi f`, the table displacement is
//! `x = A(t) sin(phi)`, `A = Gamma / w^2`, `phi = w (t - t_start)`. Differentiating exactly
//! (the frequency is constant during a test):
//!
//! ```text
//! v = (Gamma' / w^2) sin(phi) + (Gamma / w) cos(phi)
//! a = (Gamma'' / w^2) sin(phi) + 2 (Gamma' / w) cos(phi) - Gamma sin(phi)
//! ```
//!
//! A ramp from `G0` to `G1` over `D` seconds is `Gamma = G0 + (G1 - G0) s(u)`, `u = (t -
//! t0) / D`, `s = (1 - cos(pi u)) / 2`: level, velocity and acceleration are continuous at
//! both ends (`s'(0) = s'(1) = 0`), so a start from rest has no jerk in displacement or
//! velocity. A ramp started while another one runs begins at the level reached, so the
//! displacement stays continuous; its velocity changes by `(G1_old - G0_old) s'/w^2`, a small
//! kink, which only happens when a level is commanded in the middle of a ramp.

use std::f64::consts::PI;

use crate::math::Real;

/// Times closer than this are the same instant [s] (control ticks are sums of DEM steps).
pub(crate) const TIME_EPS: Real = 1e-9;

/// A raised-cosine ramp of the level [m/s^2], then a hold at its end value.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Ramp {
    /// Start time [s].
    pub start: Real,
    /// Duration [s] (0: a hold).
    pub duration: Real,
    /// Level at the start [m/s^2].
    pub from: Real,
    /// Level at the end and after [m/s^2].
    pub to: Real,
}

impl Ramp {
    /// A ramp from `from` to `to` [m/s^2] starting at `start` [s], lasting `duration` [s].
    pub fn new(from: Real, to: Real, start: Real, duration: Real) -> Ramp {
        Ramp {
            start,
            duration: duration.max(0.0),
            from,
            to,
        }
    }

    /// The end of the ramp [s].
    pub fn end(&self) -> Real {
        self.start + self.duration
    }

    /// The level [m/s^2] and its first [m/s^3] and second [m/s^4] time derivatives at `t`.
    pub fn eval(&self, t: Real) -> (Real, Real, Real) {
        if self.duration <= 0.0 || t >= self.end() {
            return (self.to, 0.0, 0.0);
        }
        if t <= self.start {
            return (self.from, 0.0, 0.0);
        }
        let d = self.duration;
        let u = (t - self.start) / d;
        let delta = self.to - self.from;
        let (sin, cos) = (PI * u).sin_cos();
        (
            self.from + delta * 0.5 * (1.0 - cos),
            delta * 0.5 * PI / d * sin,
            delta * 0.5 * PI * PI / (d * d) * cos,
        )
    }
}

/// The table's motion along its axis at one instant.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct Motion {
    /// Displacement from rest [m].
    pub x: Real,
    /// Velocity [m/s].
    pub v: Real,
    /// Acceleration [m/s^2].
    pub a: Real,
    /// Phase of the sine in `0..2 pi` [rad].
    pub phase: Real,
}

/// Cycles since `t_start` at `t` (a real number; cycle `n` spans `[n, n + 1)`).
pub(crate) fn cycles(frequency: Real, t_start: Real, t: Real) -> Real {
    frequency * (t - t_start)
}

/// The table's motion at `t` [s] for a sine of `frequency` [Hz] started at `t_start` [s]
/// with the level following `ramp`.
pub(crate) fn table_motion(ramp: &Ramp, frequency: Real, t_start: Real, t: Real) -> Motion {
    let w = 2.0 * PI * frequency;
    // The phase from the fractional cycle count, which keeps its precision over long runs.
    let c = cycles(frequency, t_start, t);
    let phase = 2.0 * PI * (c - c.floor());
    let (g, g1, g2) = ramp.eval(t);
    let (sin, cos) = phase.sin_cos();
    Motion {
        x: g / (w * w) * sin,
        v: g1 / (w * w) * sin + g / w * cos,
        a: g2 / (w * w) * sin + 2.0 * g1 / w * cos - g * sin,
        phase,
    }
}

/// Least-squares fit of `y = p sin(phase) + q cos(phase)` over one cycle's samples: the
/// amplitude of the component at the drive frequency (what a tracking filter passes), exact
/// for a pure sine whatever the sampling.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct CycleFit {
    n: u32,
    ss: Real,
    cc: Real,
    sc: Real,
    ys: Real,
    yc: Real,
    peak: Real,
}

impl CycleFit {
    /// Adds a sample `y` at `phase` [rad].
    pub fn add(&mut self, phase: Real, y: Real) {
        let (s, c) = phase.sin_cos();
        self.n += 1;
        self.ss += s * s;
        self.cc += c * c;
        self.sc += s * c;
        self.ys += y * s;
        self.yc += y * c;
        self.peak = self.peak.max(y.abs());
    }

    /// Number of samples.
    pub fn len(&self) -> u32 {
        self.n
    }

    /// The fitted amplitude; the peak |y| when there are too few samples for a fit.
    pub fn amplitude(&self) -> Real {
        let det = self.ss * self.cc - self.sc * self.sc;
        if self.n < 4 || det <= 1e-9 * self.ss * self.cc {
            return self.peak;
        }
        let p = (self.ys * self.cc - self.yc * self.sc) / det;
        let q = (self.yc * self.ss - self.ys * self.sc) / det;
        p.hypot(q)
    }
}

#[cfg(test)]
mod tests {
    //! The ramp's ends and derivatives, the exactness of the kinematics (finite differences
    //! of x give v and a), and the cycle fit of a sampled sine.
    use super::*;

    #[test]
    fn the_ramp_is_smooth_at_both_ends() {
        let r = Ramp::new(1.0, 3.0, 2.0, 0.5);
        assert_eq!(r.eval(1.0), (1.0, 0.0, 0.0));
        assert_eq!(r.eval(2.6), (3.0, 0.0, 0.0));
        let (g, g1, _) = r.eval(2.25);
        assert!((g - 2.0).abs() < 1e-12);
        assert!((g1 - 2.0 * 0.5 * PI / 0.5).abs() < 1e-12);
        let (_, g1, _) = r.eval(2.0 + 1e-9);
        assert!(g1.abs() < 1e-6);
    }

    #[test]
    fn velocity_and_acceleration_are_the_derivatives_of_displacement() {
        let r = Ramp::new(0.0, 9.80665, 0.1, 0.15);
        let (f, t0) = (20.0, 0.1);
        let h = 1e-6;
        for k in 0..40 {
            let t = 0.1 + k as Real * 0.005 + 0.0013;
            let m = table_motion(&r, f, t0, t);
            let (p, q) = (
                table_motion(&r, f, t0, t + h),
                table_motion(&r, f, t0, t - h),
            );
            let v = (p.x - q.x) / (2.0 * h);
            let a = (p.x - 2.0 * m.x + q.x) / (h * h);
            assert!((v - m.v).abs() < 1e-6 * (1.0 + m.v.abs()), "v at {t}");
            assert!(
                (a - m.a).abs() < 2e-3 * (1.0 + m.a.abs()),
                "a at {t}: {a} vs {}",
                m.a
            );
        }
        // Holding: a = -Gamma sin(phi), peak displacement Gamma / w^2.
        let m = table_motion(&r, f, t0, t0 + 10.0 + 0.25 / f);
        assert!((m.a + 9.80665).abs() < 1e-9);
        let w = 2.0 * PI * f;
        assert!((m.x - 9.80665 / (w * w)).abs() < 1e-15);
    }

    #[test]
    fn the_fit_recovers_the_amplitude_of_a_sampled_sine() {
        let mut fit = CycleFit::default();
        for k in 0..17 {
            let phase = 2.0 * PI * (k as Real + 0.3) / 17.0;
            fit.add(phase, -2.5 * (phase + 0.4).sin());
        }
        assert!((fit.amplitude() - 2.5).abs() < 1e-12);
        let mut few = CycleFit::default();
        few.add(1.0, -0.7);
        assert_eq!(few.amplitude(), 0.7);
    }
}
