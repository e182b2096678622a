//! Numbers for the report's cells: four significant digits, durations in a fitting unit,
//! instants to the microsecond.

use crate::math::Real;
use crate::twin::device::fmt_number;

/// Four significant digits, in the shortest form: `0.1`, `19.99`, `2.5e-7`.
pub(crate) fn sig(x: Real) -> String {
    digits(x, 4)
}

/// `n` significant digits (at least 1), in the shortest form: `19.9999` for 19.999912 at
/// six digits.
pub(crate) fn digits(x: Real, n: usize) -> String {
    if !x.is_finite() {
        return format!("{x}");
    }
    let rounded: Real = format!("{x:.*e}", n.max(1) - 1).parse().unwrap_or(x);
    if rounded == 0.0 || (1e-4..1e7).contains(&rounded.abs()) {
        fmt_number(rounded)
    } else {
        format!("{rounded:e}")
    }
}

/// A duration [s] in s, ms, us or ns, four significant digits: `1.5 ms`, `9.8 us`. Under a
/// picosecond is rounding noise of sums of time steps: `0 s`.
pub(crate) fn duration(seconds: Real) -> String {
    let a = seconds.abs();
    if a < 1e-12 {
        "0 s".to_string()
    } else if a >= 1.0 || !a.is_finite() {
        format!("{} s", sig(seconds))
    } else if a >= 1e-3 {
        format!("{} ms", sig(seconds * 1e3))
    } else if a >= 1e-6 {
        format!("{} us", sig(seconds * 1e6))
    } else {
        format!("{} ns", sig(seconds * 1e9))
    }
}

/// An instant [s] to the microsecond, trailing zeros dropped: `20.3005 s`.
pub(crate) fn instant(t: Real) -> String {
    if !t.is_finite() {
        return format!("{t} s");
    }
    let text = format!("{t:.6}");
    let text = text.trim_end_matches('0').trim_end_matches('.');
    match text {
        "" | "-" | "-0" => "0 s".to_string(),
        text => format!("{text} s"),
    }
}

/// A level [m/s^2] in g: `0.3 g`.
pub(crate) fn level_g(level: Real) -> String {
    format!("{} g", sig(level / crate::units::STANDARD_GRAVITY))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cells_read_naturally() {
        assert_eq!(sig(0.1), "0.1");
        assert_eq!(sig(19.994999), "19.99");
        assert_eq!(sig(2.5e-7), "2.5e-7");
        assert_eq!(digits(19.999912, 6), "19.9999");
        assert_eq!(digits(20.0000004, 6), "20");
        assert_eq!(duration(0.0015), "1.5 ms");
        assert_eq!(duration(9.8e-6), "9.8 us");
        assert_eq!(duration(0.3), "300 ms");
        assert_eq!(duration(12.0), "12 s");
        assert_eq!(duration(0.0), "0 s");
        assert_eq!(duration(-9e-13), "0 s");
        assert_eq!(instant(20.3005), "20.3005 s");
        assert_eq!(instant(0.0205000001), "0.0205 s");
        assert_eq!(instant(3.0), "3 s");
        assert_eq!(instant(0.0), "0 s");
        assert_eq!(instant(-1e-12), "0 s");
        assert_eq!(level_g(0.3 * crate::units::STANDARD_GRAVITY), "0.3 g");
    }
}
