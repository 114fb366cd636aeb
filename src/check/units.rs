//! Units and dimensions of the surface language.
//!
//! A unit is written as factors joined by `/`, each a base unit with an optional integer
//! power: `m`, `km/h`, `m/s^2`, `deg/s`. Values are converted to SI (metres, seconds,
//! radians) as soon as they are read. Radians are dimensionless in SI; islc still tracks the
//! angle as its own dimension so that `theta <= 3 m` is caught, but a plain number (or a
//! dimensionless result such as `tan(delta)`) is accepted where an angle is expected, and
//! taken in radians (see [`compatible`]).

use crate::model::Dimension;

/// A unit read from its text: multiply a number by `factor` to get SI.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UnitValue {
    pub factor: f64,
    pub dim: Dimension,
}

/// The base units; the grammar admits exactly these.
pub const BASE_UNITS: &[(&str, f64, Dimension)] = &[
    ("m", 1.0, Dimension::LENGTH),
    ("cm", 0.01, Dimension::LENGTH),
    ("mm", 0.001, Dimension::LENGTH),
    ("km", 1000.0, Dimension::LENGTH),
    ("s", 1.0, Dimension::TIME),
    ("ms", 0.001, Dimension::TIME),
    ("h", 3600.0, Dimension::TIME),
    ("rad", 1.0, Dimension::ANGLE),
    ("deg", std::f64::consts::PI / 180.0, Dimension::ANGLE),
];

/// Parse a unit's text (as the grammar accepted it). `None` only for text the grammar rejects.
pub fn parse_unit(text: &str) -> Option<UnitValue> {
    let mut out = UnitValue { factor: 1.0, dim: Dimension::NONE };
    for (k, part) in text.split('/').enumerate() {
        let (base, pow) = match part.split_once('^') {
            Some((b, p)) => (b, p.parse::<i32>().ok()?),
            None => (part, 1),
        };
        let &(_, f, d) = BASE_UNITS.iter().find(|(n, _, _)| *n == base)?;
        let pow = if k == 0 { pow } else { -pow };
        let p8 = i8::try_from(pow).ok()?;
        out.factor *= f.powi(pow);
        out.dim = out.dim.mul(d.powi(p8));
    }
    Some(out)
}

/// The dimension named by a type keyword (`length`, `speed`, ...).
pub fn dimension_named(name: &str) -> Option<Dimension> {
    Some(match name {
        "length" => Dimension::LENGTH,
        "time" => Dimension::TIME,
        "angle" => Dimension::ANGLE,
        "speed" => Dimension::SPEED,
        "acceleration" => Dimension::ACCELERATION,
        "angular_rate" => Dimension::ANGULAR_RATE,
        "angular_acceleration" => Dimension { length: 0, time: -2, angle: 1 },
        "dimensionless" => Dimension::NONE,
        _ => return None,
    })
}

/// Whether a value of dimension `found` may stand where `expected` is required: equal, or
/// differing only in the angle exponent with one side angle-free (radians are dimensionless).
pub fn compatible(expected: Dimension, found: Dimension) -> bool {
    expected == found
        || (expected.length == found.length
            && expected.time == found.time
            && (expected.angle == 0 || found.angle == 0))
}

/// The more specific of two compatible dimensions (the one that carries an angle).
pub fn join(a: Dimension, b: Dimension) -> Dimension {
    if a.angle != 0 { a } else { b }
}

/// A suggestion of a unit to write for a dimension, for help lines.
pub fn example_unit(d: Dimension) -> String {
    match d {
        Dimension::LENGTH => "m".into(),
        Dimension::TIME => "s".into(),
        Dimension::ANGLE => "deg".into(),
        Dimension::SPEED => "m/s".into(),
        Dimension::ACCELERATION => "m/s^2".into(),
        Dimension::ANGULAR_RATE => "rad/s".into(),
        d => d.si_unit(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn converts_common_units() {
        let kmh = parse_unit("km/h").unwrap();
        assert!((50.0 * kmh.factor - 13.888_888_888_888_89).abs() < 1e-9);
        assert_eq!(kmh.dim, Dimension::SPEED);
        assert_eq!(parse_unit("m/s^2").unwrap().dim, Dimension::ACCELERATION);
        assert!((parse_unit("deg").unwrap().factor * 180.0 - std::f64::consts::PI).abs() < 1e-12);
        assert_eq!(parse_unit("deg/s").unwrap().dim, Dimension::ANGULAR_RATE);
        assert!((parse_unit("cm").unwrap().factor - 0.01).abs() < 1e-15);
        assert!((parse_unit("ms").unwrap().factor - 0.001).abs() < 1e-15);
        assert_eq!(parse_unit("furlong"), None);
    }

    #[test]
    fn plain_numbers_stand_for_radians_only() {
        assert!(compatible(Dimension::ANGLE, Dimension::NONE));
        assert!(compatible(Dimension::ANGULAR_RATE, Dimension::TIME.powi(-1)));
        assert!(!compatible(Dimension::LENGTH, Dimension::NONE));
        assert!(!compatible(Dimension::ANGLE, Dimension::LENGTH));
    }
}
