//! Units at the edges: SI inside, "<number> <unit>" strings in files and on the command line.
//!
//! Everything inside granlab is SI. Where a person writes a quantity (a scene file, a command
//! line), it may be a bare number, meaning SI, or a string of a number and a unit from the
//! short list of its [`Dimension`]: `"10 MPa"`, `"1.3 mm"`, `"5 us"`, `"0.05 m/s"`,
//! `"20 Hz"`, `"20 deg"`, `"0.1 g"`. The space is optional (`"1.3mm"`). The lists are short
//! on purpose: a unit that is not listed is an error that names the units that are, never a
//! guess. A string without a unit is an error too (write a bare number for SI), so that a
//! forgotten unit is never read as SI by accident.
//!
//! ```
//! use granlab::units::{parse, Dimension};
//! assert_eq!(parse("10 MPa", Dimension::Pressure).unwrap(), 1.0e7);
//! assert!((parse("20 deg", Dimension::Angle).unwrap() - 20f64.to_radians()).abs() < 1e-15);
//! assert_eq!(
//!     parse("3 Hzz", Dimension::Frequency).unwrap_err().to_string(),
//!     "unknown unit `Hzz` for a frequency; allowed units: Hz, kHz, 1/s"
//! );
//! ```

use crate::math::{Real, Vector};

/// Standard gravity [m/s^2] (the unit `g` of an acceleration).
pub const STANDARD_GRAVITY: Real = 9.80665;

/// A physical dimension, with the units accepted for it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Dimension {
    /// Length [m].
    Length,
    /// Time [s].
    Time,
    /// Velocity [m/s].
    Velocity,
    /// Acceleration [m/s^2].
    Acceleration,
    /// Frequency or rate [Hz = 1/s].
    Frequency,
    /// Angle [rad].
    Angle,
    /// Angular velocity [rad/s].
    AngularVelocity,
    /// Mass [kg].
    Mass,
    /// Density [kg/m^3].
    Density,
    /// Pressure, stress, elastic modulus [Pa].
    Pressure,
    /// Force [N].
    Force,
    /// Energy [J].
    Energy,
}

const MICRO: &str = "\u{b5}";

impl Dimension {
    /// The accepted units and their factors to SI, SI unit first.
    pub fn units(self) -> &'static [(&'static str, Real)] {
        use std::f64::consts::PI;
        match self {
            Dimension::Length => &[
                ("m", 1.0),
                ("cm", 1e-2),
                ("mm", 1e-3),
                ("um", 1e-6),
                ("\u{b5}m", 1e-6),
                ("nm", 1e-9),
            ],
            Dimension::Time => &[
                ("s", 1.0),
                ("ms", 1e-3),
                ("us", 1e-6),
                ("\u{b5}s", 1e-6),
                ("ns", 1e-9),
                ("min", 60.0),
                ("h", 3600.0),
            ],
            Dimension::Velocity => &[
                ("m/s", 1.0),
                ("cm/s", 1e-2),
                ("mm/s", 1e-3),
                ("um/s", 1e-6),
                ("mm/min", 1e-3 / 60.0),
                ("m/min", 1.0 / 60.0),
            ],
            Dimension::Acceleration => &[
                ("m/s^2", 1.0),
                ("m/s2", 1.0),
                ("mm/s^2", 1e-3),
                ("g", STANDARD_GRAVITY),
            ],
            Dimension::Frequency => &[("Hz", 1.0), ("kHz", 1e3), ("1/s", 1.0)],
            Dimension::Angle => &[
                ("rad", 1.0),
                ("mrad", 1e-3),
                ("deg", PI / 180.0),
                ("\u{b0}", PI / 180.0),
            ],
            Dimension::AngularVelocity => &[
                ("rad/s", 1.0),
                ("deg/s", PI / 180.0),
                ("rpm", 2.0 * PI / 60.0),
                ("rev/s", 2.0 * PI),
            ],
            Dimension::Mass => &[
                ("kg", 1.0),
                ("g", 1e-3),
                ("mg", 1e-6),
                ("ug", 1e-9),
                ("\u{b5}g", 1e-9),
            ],
            Dimension::Density => &[
                ("kg/m^3", 1.0),
                ("kg/m3", 1.0),
                ("g/cm^3", 1e3),
                ("g/cm3", 1e3),
            ],
            Dimension::Pressure => &[("Pa", 1.0), ("kPa", 1e3), ("MPa", 1e6), ("GPa", 1e9)],
            Dimension::Force => &[("N", 1.0), ("mN", 1e-3), ("uN", 1e-6), ("kN", 1e3)],
            Dimension::Energy => &[
                ("J", 1.0),
                ("mJ", 1e-3),
                ("uJ", 1e-6),
                ("\u{b5}J", 1e-6),
                ("nJ", 1e-9),
                ("pJ", 1e-12),
            ],
        }
    }

    /// The SI unit of this dimension.
    pub fn si_unit(self) -> &'static str {
        self.units()[0].0
    }

    /// The dimension in words, with its article ("a length", "an angle").
    pub fn noun(self) -> &'static str {
        match self {
            Dimension::Length => "a length",
            Dimension::Time => "a time",
            Dimension::Velocity => "a velocity",
            Dimension::Acceleration => "an acceleration",
            Dimension::Frequency => "a frequency",
            Dimension::Angle => "an angle",
            Dimension::AngularVelocity => "an angular velocity",
            Dimension::Mass => "a mass",
            Dimension::Density => "a density",
            Dimension::Pressure => "a pressure",
            Dimension::Force => "a force",
            Dimension::Energy => "an energy",
        }
    }

    /// A typical value as a person would write it, for messages.
    pub fn example(self) -> &'static str {
        match self {
            Dimension::Length => "1.3 mm",
            Dimension::Time => "5 us",
            Dimension::Velocity => "0.05 m/s",
            Dimension::Acceleration => "9.81 m/s^2",
            Dimension::Frequency => "20 Hz",
            Dimension::Angle => "20 deg",
            Dimension::AngularVelocity => "10 rad/s",
            Dimension::Mass => "29.6 mg",
            Dimension::Density => "1170 kg/m^3",
            Dimension::Pressure => "10 MPa",
            Dimension::Force => "1.5 N",
            Dimension::Energy => "1e-9 J",
        }
    }

    /// The accepted units, comma separated, for messages. The micro sign spellings are
    /// left out (they are accepted, and the ASCII `u` spelling is listed).
    pub fn allowed(self) -> String {
        let names: Vec<&str> = self
            .units()
            .iter()
            .map(|u| u.0)
            .filter(|u| !u.starts_with(MICRO))
            .collect();
        names.join(", ")
    }

    /// Every dimension, for lookups by name.
    pub const ALL: [Dimension; 12] = [
        Dimension::Length,
        Dimension::Time,
        Dimension::Velocity,
        Dimension::Acceleration,
        Dimension::Frequency,
        Dimension::Angle,
        Dimension::AngularVelocity,
        Dimension::Mass,
        Dimension::Density,
        Dimension::Pressure,
        Dimension::Force,
        Dimension::Energy,
    ];

    /// The dimension's name in files (`"length"`, `"angular_velocity"`).
    pub fn name(self) -> &'static str {
        match self {
            Dimension::Length => "length",
            Dimension::Time => "time",
            Dimension::Velocity => "velocity",
            Dimension::Acceleration => "acceleration",
            Dimension::Frequency => "frequency",
            Dimension::Angle => "angle",
            Dimension::AngularVelocity => "angular_velocity",
            Dimension::Mass => "mass",
            Dimension::Density => "density",
            Dimension::Pressure => "pressure",
            Dimension::Force => "force",
            Dimension::Energy => "energy",
        }
    }

    /// The dimension named `name` (see [`Dimension::name`]).
    pub fn from_name(name: &str) -> Option<Dimension> {
        Dimension::ALL.into_iter().find(|d| d.name() == name)
    }

    /// Factor to SI of `unit` compared without regard to case, as SCPI suffixes are
    /// (`MM/MIN`, `HZ`, `G`); `None` when no unit or more than one unit matches (for
    /// pressure, `MPA` could be read only as `MPa`, since `mPa` is not listed).
    pub fn factor_ignore_case(self, unit: &str) -> Option<Real> {
        let mut found = self
            .units()
            .iter()
            .filter(|u| u.0.eq_ignore_ascii_case(unit));
        match (found.next(), found.next()) {
            (Some(u), None) => Some(u.1),
            _ => None,
        }
    }

    /// Factor to SI of `unit`, if it is one of this dimension's units (case-sensitive:
    /// `mm` is not `Mm`).
    pub fn factor(self, unit: &str) -> Option<Real> {
        self.units().iter().find(|u| u.0 == unit).map(|u| u.1)
    }
}

/// Why a quantity string could not be read.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum UnitError {
    /// Nothing but blanks.
    #[error("empty value; expected {} such as \"{}\"", .dimension.noun(), .dimension.example())]
    Empty {
        /// What was expected.
        dimension: Dimension,
    },
    /// The text does not start with a number.
    #[error(
        "`{text}` is not a number and a unit; expected {} such as \"{}\"",
        .dimension.noun(),
        .dimension.example()
    )]
    BadNumber {
        /// The text given.
        text: String,
        /// What was expected.
        dimension: Dimension,
    },
    /// NaN or infinite.
    #[error("`{text}` is not a finite number")]
    NonFinite {
        /// The text given.
        text: String,
    },
    /// A number in a string, but no unit.
    #[error(
        "`{text}` has no unit; write {} as a bare number in {} or with one of the units: {}",
        .dimension.noun(),
        .dimension.si_unit(),
        .dimension.allowed()
    )]
    MissingUnit {
        /// The text given.
        text: String,
        /// What was expected.
        dimension: Dimension,
    },
    /// A unit that is not in the dimension's list.
    #[error("unknown unit `{unit}` for {}; allowed units: {}", .dimension.noun(), .dimension.allowed())]
    UnknownUnit {
        /// The unit given.
        unit: String,
        /// What was expected.
        dimension: Dimension,
    },
    /// A vector string without exactly three components.
    #[error(
        "`{text}` has {count} numbers; a vector needs 3, e.g. \"0 0 {}\"",
        .dimension.example()
    )]
    VectorLength {
        /// The text given.
        text: String,
        /// Numbers found.
        count: usize,
        /// What was expected.
        dimension: Dimension,
    },
}

/// Parses `"<number> <unit>"` (space optional) into SI.
pub fn parse(text: &str, dimension: Dimension) -> Result<Real, UnitError> {
    let t = text.trim();
    if t.is_empty() {
        return Err(UnitError::Empty { dimension });
    }
    let (text_number, number, unit) = split_number(t).ok_or_else(|| UnitError::BadNumber {
        text: t.to_string(),
        dimension,
    })?;
    if !number.is_finite() {
        return Err(UnitError::NonFinite {
            text: t.to_string(),
        });
    }
    let unit = unit.trim();
    if unit.is_empty() {
        return Err(UnitError::MissingUnit {
            text: t.to_string(),
            dimension,
        });
    }
    let factor = dimension
        .factor(unit)
        .ok_or_else(|| UnitError::UnknownUnit {
            unit: unit.to_string(),
            dimension,
        })?;
    Ok(scale(text_number, number, factor))
}

/// The number written as `text` (whose value is `x`) times `factor`. For a power-of-ten
/// factor (`mm`, `us`, `MPa`) the decimal exponent is shifted in the text and the text parsed
/// again, so that "5.1 mm" is the double nearest to 0.0051 (`5.1 * 1e-3` and `5.1 / 1000`
/// are not); other factors (`deg`, `mm/min`, `g`) multiply.
fn scale(text: &str, x: Real, factor: Real) -> Real {
    let k = factor.log10().round();
    if (10f64.powi(k as i32) / factor - 1.0).abs() < 1e-12 {
        let (mantissa, exponent) = match text.find(['e', 'E']) {
            Some(i) => (&text[..i], text[i + 1..].parse::<i32>().ok()),
            None => (text, Some(0)),
        };
        if let Some(e) = exponent {
            if let Ok(y) = format!("{mantissa}e{}", e + k as i32).parse::<Real>() {
                return y;
            }
        }
    }
    x * factor
}

/// Parses a vector written as three numbers and one unit, `"0 0 -1 g"` (commas allowed as
/// separators: `"0, 0, -1 g"`), into SI.
pub fn parse_vector(text: &str, dimension: Dimension) -> Result<Vector, UnitError> {
    let t = text.trim();
    if t.is_empty() {
        return Err(UnitError::Empty { dimension });
    }
    let cleaned = t.replace(',', " ");
    let mut tokens: Vec<&str> = cleaned.split_whitespace().collect();
    let last = *tokens.last().expect("not empty");
    // The unit is the last token, or glued to the last number ("-1g").
    let (last_number, unit) = match last.parse::<Real>() {
        Ok(_) => (None, ""),
        Err(_) => match split_number(last) {
            Some((n, x, u)) if !u.is_empty() => (Some((n, x)), u),
            _ => (None, last),
        },
    };
    if last_number.is_some() || !unit.is_empty() {
        tokens.pop();
    }
    let mut values = Vec::with_capacity(3);
    for tok in &tokens {
        let x = tok.parse::<Real>().map_err(|_| UnitError::BadNumber {
            text: t.to_string(),
            dimension,
        })?;
        values.push((*tok, x));
    }
    values.extend(last_number);
    if values.len() != 3 {
        return Err(UnitError::VectorLength {
            text: t.to_string(),
            count: values.len(),
            dimension,
        });
    }
    if values.iter().any(|(_, x)| !x.is_finite()) {
        return Err(UnitError::NonFinite {
            text: t.to_string(),
        });
    }
    if unit.is_empty() {
        return Err(UnitError::MissingUnit {
            text: t.to_string(),
            dimension,
        });
    }
    let factor = dimension
        .factor(unit)
        .ok_or_else(|| UnitError::UnknownUnit {
            unit: unit.to_string(),
            dimension,
        })?;
    let c = |k: usize| scale(values[k].0, values[k].1, factor);
    Ok(Vector::new(c(0), c(1), c(2)))
}

/// Splits off the longest leading number: `"1.5e-3m"` -> `("1.5e-3", 1.5e-3, "m")`; `None`
/// if the text does not start with one. Words that Rust reads as numbers (`inf`, `NaN`)
/// count as numbers here and are rejected as non-finite by the callers.
fn split_number(t: &str) -> Option<(&str, Real, &str)> {
    if let Some((head, tail)) = t.split_once(char::is_whitespace) {
        if let Ok(x) = head.parse::<Real>() {
            return Some((head, x, tail));
        }
    }
    let mut best = None;
    for (i, _) in t
        .char_indices()
        .skip(1)
        .chain(std::iter::once((t.len(), ' ')))
    {
        if let Ok(x) = t[..i].parse::<Real>() {
            best = Some((&t[..i], x, &t[i..]));
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: Real, b: Real) -> bool {
        (a - b).abs() <= 1e-12 * b.abs().max(1e-300)
    }

    #[test]
    fn each_dimension_reads_its_units() {
        let cases = [
            ("1.3 mm", Dimension::Length, 1.3e-3),
            ("1.3mm", Dimension::Length, 1.3e-3),
            ("50 \u{b5}m", Dimension::Length, 5e-5),
            ("5 us", Dimension::Time, 5e-6),
            ("0.2 s", Dimension::Time, 0.2),
            ("2 min", Dimension::Time, 120.0),
            ("0.05 m/s", Dimension::Velocity, 0.05),
            ("5 mm/min", Dimension::Velocity, 5e-3 / 60.0),
            ("1 g", Dimension::Acceleration, 9.80665),
            ("-9.81 m/s^2", Dimension::Acceleration, -9.81),
            ("20 Hz", Dimension::Frequency, 20.0),
            ("50 1/s", Dimension::Frequency, 50.0),
            ("180 deg", Dimension::Angle, std::f64::consts::PI),
            (
                "60 rpm",
                Dimension::AngularVelocity,
                2.0 * std::f64::consts::PI,
            ),
            ("29.6 mg", Dimension::Mass, 29.6e-6),
            ("1.17 g/cm^3", Dimension::Density, 1170.0),
            ("10 MPa", Dimension::Pressure, 1e7),
            ("1e3 MPa", Dimension::Pressure, 1e9),
            ("2 kN", Dimension::Force, 2000.0),
            ("1e-9 J", Dimension::Energy, 1e-9),
        ];
        for (text, dim, want) in cases {
            let got = parse(text, dim).unwrap_or_else(|e| panic!("{text}: {e}"));
            assert!(close(got, want), "{text}: {got} vs {want}");
        }
    }

    #[test]
    fn every_listed_unit_parses_and_the_si_unit_is_one() {
        for dim in Dimension::ALL {
            assert_eq!(dim.factor(dim.si_unit()), Some(1.0), "{dim:?}");
            for (unit, factor) in dim.units() {
                let got = parse(&format!("2 {unit}"), dim).unwrap();
                assert!(close(got, 2.0 * factor), "{unit}");
            }
            // The example in messages is itself valid.
            assert!(parse(dim.example(), dim).is_ok(), "{dim:?}");
        }
    }

    #[test]
    fn decimal_prefixes_round_like_the_decimal_number() {
        assert_eq!(parse("5.1 mm", Dimension::Length).unwrap(), 0.0051);
        assert_eq!(parse("1.3 mm", Dimension::Length).unwrap(), 0.0013);
        assert_eq!(parse("5 us", Dimension::Time).unwrap(), 5e-6);
        assert_eq!(parse("1.2e-1 mm", Dimension::Length).unwrap(), 1.2e-4);
        assert_eq!(parse("1e3 MPa", Dimension::Pressure).unwrap(), 1e9);
        assert_eq!(parse("0.3 ms", Dimension::Time).unwrap(), 3e-4);
        assert_eq!(
            parse_vector("0 0 -5.1 mm", Dimension::Length).unwrap().z,
            -0.0051
        );
    }

    #[test]
    fn errors_name_the_problem_and_the_allowed_units() {
        let msg = |t: &str, d| parse(t, d).unwrap_err().to_string();
        assert_eq!(
            msg("10 MPx", Dimension::Pressure),
            "unknown unit `MPx` for a pressure; allowed units: Pa, kPa, MPa, GPa"
        );
        assert_eq!(
            msg("5 Mm", Dimension::Length),
            "unknown unit `Mm` for a length; allowed units: m, cm, mm, um, nm"
        );
        assert_eq!(
            msg("5", Dimension::Time),
            "`5` has no unit; write a time as a bare number in s or with one of the units: s, \
             ms, us, ns, min, h"
        );
        assert_eq!(
            msg("fast", Dimension::Velocity),
            "`fast` is not a number and a unit; expected a velocity such as \"0.05 m/s\""
        );
        assert_eq!(
            msg("  ", Dimension::Angle),
            "empty value; expected an angle such as \"20 deg\""
        );
        assert_eq!(
            msg("inf Pa", Dimension::Pressure),
            "`inf Pa` is not a finite number"
        );
        // Units are case-sensitive: a millimetre is not a megametre.
        assert!(parse("1 MM", Dimension::Length).is_err());
    }

    #[test]
    fn vectors_take_three_numbers_and_one_unit() {
        let g = parse_vector("0 0 -1 g", Dimension::Acceleration).unwrap();
        assert_eq!(g, Vector::new(0.0, 0.0, -STANDARD_GRAVITY));
        let p = parse_vector("1, 2, 3 mm", Dimension::Length).unwrap();
        assert!((p - Vector::new(1e-3, 2e-3, 3e-3)).norm() < 1e-18);
        let v = parse_vector("0 0 -50mm/s", Dimension::Velocity).unwrap();
        assert!((v.z + 0.05).abs() < 1e-15);
        let msg = |t: &str| parse_vector(t, Dimension::Length).unwrap_err().to_string();
        assert_eq!(
            msg("1 2 mm"),
            "`1 2 mm` has 2 numbers; a vector needs 3, e.g. \"0 0 1.3 mm\""
        );
        assert_eq!(
            msg("1 2 3"),
            "`1 2 3` has no unit; write a length as a bare number in m or with one of the \
             units: m, cm, mm, um, nm"
        );
        assert_eq!(
            msg("1 2 3 inch"),
            "unknown unit `inch` for a length; allowed units: m, cm, mm, um, nm"
        );
    }
}
