//! Numbers for messages: the one rule by which every error and report of smqt writes a float.
//!
//! Rust's `{}` and `{:.3}` never switch to an exponent: `1e300` prints as 301 digits and
//! `1e-300` at three decimals as `0.000`. A message quotes what the user wrote, so it needs the
//! shortest text that reads back as the value, and a report needs fixed decimals where they are
//! readable. Both wrappers below switch to scientific notation outside a readable range and are
//! `core::fmt::Display` (no allocation, usable from `no_std` code and the firmware).

use core::fmt;

use crate::Real;

/// `x` as the shortest text that reads back as `x` (Rust's `{}`), in scientific notation when
/// |x| is outside [1e-4, 1e15): `1e300` prints `1e300`, `1.5e-7` prints `1.5e-7`, `0.025` prints
/// `0.025`; `inf`, `-inf`, `NaN` as they are.
#[derive(Clone, Copy, Debug)]
pub struct Num(pub Real);

impl fmt::Display for Num {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let x = self.0;
        if x == 0.0 || !x.is_finite() || (1e-4..1e15).contains(&x.abs()) {
            write!(f, "{x}")
        } else {
            write!(f, "{x:e}")
        }
    }
}

/// `x` with a fixed number of decimals where that is readable (|x| in [1e-3, 1e6), or 0),
/// else in scientific notation with three decimals of mantissa (`1.000e308`, `2.500e-7`);
/// `-0` prints as `0`. With `sign`, a `+` is written for non-negative values.
#[derive(Clone, Copy, Debug)]
pub struct Fixed {
    /// The value.
    pub value: Real,
    /// Decimals in the readable range.
    pub decimals: usize,
    /// Write `+` for non-negative values.
    pub sign: bool,
}

/// [`Fixed`] without a forced sign: `fixed(x, 3)` is the readable `{x:.3}`.
pub fn fixed(value: Real, decimals: usize) -> Fixed {
    Fixed {
        value,
        decimals,
        sign: false,
    }
}

impl fmt::Display for Fixed {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let x = self.value + 0.0; // no "-0"
        let d = self.decimals;
        let readable = x == 0.0 || (1e-3..1e6).contains(&x.abs());
        match (x.is_finite(), readable, self.sign) {
            (false, _, _) => write!(f, "{x}"),
            (true, true, true) => write!(f, "{x:+.d$}"),
            (true, true, false) => write!(f, "{x:.d$}"),
            (true, false, true) => write!(f, "{x:+.3e}"),
            (true, false, false) => write!(f, "{x:.3e}"),
        }
    }
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use std::format;

    #[test]
    fn shortest_numbers_are_short_and_read_back() {
        let cases = [
            (1e300, "1e300"),
            (-1e308, "-1e308"),
            (Real::MAX, "1.7976931348623157e308"),
            (5e-324, "5e-324"),
            (1.5e-7, "1.5e-7"),
            (0.0001, "0.0001"),
            (0.025, "0.025"),
            (123456.5, "123456.5"),
            (1e15, "1e15"),
            (0.0, "0"),
            (Real::INFINITY, "inf"),
        ];
        for (x, want) in cases {
            let s = format!("{}", Num(x));
            assert_eq!(s, want);
            assert_eq!(s.parse::<Real>().unwrap(), x);
        }
        assert_eq!(format!("{}", Num(Real::NAN)), "NaN");
    }

    #[test]
    fn fixed_numbers_switch_to_an_exponent_outside_the_readable_range() {
        assert_eq!(format!("{}", fixed(9.4371, 2)), "9.44");
        assert_eq!(format!("{}", fixed(-0.0, 3)), "0.000");
        assert_eq!(format!("{}", fixed(1e308, 3)), "1.000e308");
        assert_eq!(format!("{}", fixed(2.5e-7, 3)), "2.500e-7");
        assert_eq!(format!("{}", fixed(Real::NEG_INFINITY, 3)), "-inf");
        let signed = Fixed {
            value: 0.5,
            decimals: 1,
            sign: true,
        };
        assert_eq!(format!("{signed}"), "+0.5");
    }
}
