//! Tick positions at "nice" values and their compact labels.
//!
//! Linear axes take a step of 1, 2 or 5 x 10^k chosen so that about
//! [`TARGET_TICKS`] ticks fall in the range; log axes take decades (every decade, or
//! every few decades on a wide range, with 2 and 5 added on a range under two decades).
//! Labels are plain decimals, switching to `1e-3`-style scientific notation when
//! |value| < 1e-3 or |value| >= 1e5.

/// How many ticks a linear axis aims for.
pub const TARGET_TICKS: f64 = 6.0;

/// The most ticks any axis gets; a guard against degenerate ranges.
const MAX_TICKS: usize = 64;

/// The nice step (1, 2 or 5 x 10^k) nearest to `raw` (> 0, finite; anything else
/// gives 1): the mantissa is rounded at 1.5, 3 and 7, roughly the geometric midpoints.
pub fn nice_step(raw: f64) -> f64 {
    if !(raw.is_finite() && raw > 0.0) {
        return 1.0;
    }
    let exp = raw.log10().floor();
    let base = 10f64.powf(exp);
    let frac = raw / base;
    let nice = if frac < 1.5 {
        1.0
    } else if frac < 3.0 {
        2.0
    } else if frac < 7.0 {
        5.0
    } else {
        10.0
    };
    nice * base
}

/// The step used for linear ticks over `[lo, hi]`.
pub fn linear_step(lo: f64, hi: f64) -> f64 {
    nice_step((hi - lo).abs() / (TARGET_TICKS - 1.0))
}

/// Ticks at multiples of [`linear_step`] inside `[lo, hi]` (inclusive, with a tolerance
/// of a millionth of a step); values within that tolerance of zero are exactly zero.
pub fn linear_ticks(lo: f64, hi: f64) -> Vec<f64> {
    if !(lo.is_finite() && hi.is_finite()) || hi <= lo {
        return Vec::new();
    }
    let step = linear_step(lo, hi);
    let eps = step * 1e-6;
    let first = ((lo - eps) / step).ceil();
    let last = ((hi + eps) / step).floor();
    if !(first.is_finite() && last.is_finite()) || last - first > MAX_TICKS as f64 {
        return vec![lo, hi];
    }
    // Counting with an integer: at 1e16, `first + 1.0 == first`.
    let count = (last - first).max(-1.0) as i64 + 1;
    (0..count)
        .map(|k| {
            let v = (first + k as f64) * step;
            if v.abs() < eps {
                0.0
            } else {
                v
            }
        })
        .collect()
}

/// `m` x 10^`e`, correctly rounded (`powi` is not for negative `e`).
fn decade(m: u32, e: i64) -> f64 {
    format!("{m}e{e}").parse().unwrap_or(0.0)
}

/// Ticks of a log axis over `[lo, hi]` (both > 0): decades, thinned to at most about
/// ten on wide ranges, with 2 x and 5 x added when the range spans up to 2.5 decades.
pub fn log_ticks(lo: f64, hi: f64) -> Vec<f64> {
    if !(lo.is_finite() && hi.is_finite()) || lo <= 0.0 || hi <= lo {
        return Vec::new();
    }
    let (a, b) = (lo.log10(), hi.log10());
    let first = (a - 1e-9).ceil() as i64;
    let last = (b + 1e-9).floor() as i64;
    let decades = b - a;
    let mut ticks = Vec::new();
    if decades < 2.5 {
        for e in (first - 1)..=last {
            for m in [1, 2, 5] {
                let v = decade(m, e);
                if v >= lo * (1.0 - 1e-9) && v <= hi * (1.0 + 1e-9) {
                    ticks.push(v);
                }
            }
        }
    } else {
        let every = ((last - first) / 10 + 1).max(1);
        let mut e = first;
        while e <= last && ticks.len() < MAX_TICKS {
            if e.rem_euclid(every) == 0 || every == 1 {
                ticks.push(decade(1, e));
            }
            e += 1;
        }
    }
    ticks
}

/// A compact label for tick value `v` on an axis whose ticks are `step` apart
/// (for log axes pass the value itself): as few decimals as the step needs, scientific
/// (`2.5e-4`, `1e6`) when |v| < 1e-3 or |v| >= 1e5, and `0` for zero.
pub fn format_tick(v: f64, step: f64) -> String {
    if !v.is_finite() {
        return String::new();
    }
    let step = if step.is_finite() && step > 0.0 {
        step
    } else {
        v.abs().max(f64::MIN_POSITIVE)
    };
    if v == 0.0 || v.abs() < step * 1e-6 {
        return "0".to_string();
    }
    let step_exp = step.log10().floor() as i32;
    if v.abs() < 1e-3 || v.abs() >= 1e5 {
        let mut exp = v.abs().log10().floor() as i32;
        let decimals = (exp - step_exp).clamp(0, 6) as usize;
        let mut mant = v / 10f64.powi(exp);
        let mut s = format!("{mant:.decimals$}");
        if s.trim_start_matches('-').starts_with("10") {
            // Rounding carried the mantissa to 10: renormalise.
            exp += 1;
            mant = v / 10f64.powi(exp);
            s = format!("{mant:.decimals$}");
        }
        format!("{}e{exp}", trim_zeros(s))
    } else {
        let decimals = (-step_exp).clamp(0, 12) as usize;
        trim_zeros(format!("{v:.decimals$}"))
    }
}

/// Removes trailing zeros after a decimal point (and the point itself if bare).
pub(crate) fn trim_zeros(mut s: String) -> String {
    if s.contains('.') {
        while s.ends_with('0') {
            s.pop();
        }
        if s.ends_with('.') {
            s.pop();
        }
    }
    if s == "-0" {
        s = "0".to_string();
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn labels(ticks: &[f64]) -> Vec<String> {
        let step = if ticks.len() > 1 {
            ticks[1] - ticks[0]
        } else {
            1.0
        };
        ticks.iter().map(|&v| format_tick(v, step)).collect()
    }

    #[test]
    fn nice_steps() {
        assert_eq!(nice_step(0.2), 0.2);
        assert_eq!(nice_step(0.3), 0.2);
        assert_eq!(nice_step(0.4), 0.5);
        assert_eq!(nice_step(0.0094), 0.01);
        assert_eq!(nice_step(7.0), 10.0);
        assert_eq!(nice_step(1.5e6), 2e6);
        assert_eq!(nice_step(f64::NAN), 1.0);
        assert_eq!(nice_step(0.0), 1.0);
    }

    #[test]
    fn unit_range_gives_fifths() {
        let t = linear_ticks(0.0, 1.0);
        assert_eq!(labels(&t), ["0", "0.2", "0.4", "0.6", "0.8", "1"]);
        assert!((t[5] - 1.0).abs() < 1e-12);
    }

    #[test]
    fn small_range_gives_hundredths() {
        let t = linear_ticks(0.0, 0.047);
        assert_eq!(labels(&t), ["0", "0.01", "0.02", "0.03", "0.04"]);
    }

    #[test]
    fn negative_and_offset_ranges() {
        assert_eq!(
            labels(&linear_ticks(-1.0, 1.0)),
            ["-1", "-0.5", "0", "0.5", "1"]
        );
        assert_eq!(
            labels(&linear_ticks(101.0, 109.0)),
            ["102", "104", "106", "108"]
        );
        // Zero lands on exactly zero, not on -1e-17.
        assert!(linear_ticks(-0.3, 0.3).contains(&0.0));
    }

    #[test]
    fn scientific_labels_for_tiny_and_huge() {
        assert_eq!(
            labels(&linear_ticks(0.0, 5e-4)),
            ["0", "1e-4", "2e-4", "3e-4", "4e-4", "5e-4"]
        );
        assert_eq!(
            labels(&linear_ticks(0.0, 1e6)),
            ["0", "2e5", "4e5", "6e5", "8e5", "1e6"]
        );
        assert_eq!(format_tick(1.2e5, 2e4), "1.2e5");
        assert_eq!(format_tick(-2.5e-4, 5e-5), "-2.5e-4");
        assert_eq!(format_tick(9.99e5, 1e3), "9.99e5");
        assert_eq!(format_tick(99999.0, 1.0), "99999");
    }

    #[test]
    fn degenerate_ranges_do_not_loop() {
        assert!(linear_ticks(1.0, 1.0).is_empty());
        assert!(linear_ticks(f64::NAN, 1.0).is_empty());
        assert!(linear_ticks(1e16, 1e16 + 4.0).len() <= MAX_TICKS + 1);
        assert!(log_ticks(-1.0, 10.0).is_empty());
    }

    #[test]
    fn log_ticks_are_decades() {
        assert_eq!(log_ticks(1e-3, 1e2), [1e-3, 1e-2, 1e-1, 1.0, 10.0, 100.0]);
        let l: Vec<String> = log_ticks(1e-3, 1e2)
            .iter()
            .map(|&v| format_tick(v, v))
            .collect();
        assert_eq!(l, ["0.001", "0.01", "0.1", "1", "10", "100"]);
        assert_eq!(format_tick(1e-4, 1e-4), "1e-4");
    }

    #[test]
    fn narrow_log_range_adds_two_and_five() {
        assert_eq!(log_ticks(1.0, 10.0), [1.0, 2.0, 5.0, 10.0]);
        assert_eq!(log_ticks(3.0, 40.0), [5.0, 10.0, 20.0]);
    }

    #[test]
    fn wide_log_range_is_thinned() {
        let t = log_ticks(1e-30, 1e30);
        assert!(t.len() <= 12, "{t:?}");
        assert!(t.contains(&1.0));
    }
}
