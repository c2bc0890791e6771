//! Scalar checks shared by the validators (model parameters, trajectories, allocator limits).
//!
//! Each caller maps [`Bad`] to its own error type, naming its own field; no allocation, no panic.

use crate::Real;

/// Why a scalar failed a check.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Bad {
    /// NaN or ±∞.
    NonFinite,
    /// Finite but ≤ 0 (the value).
    NonPositive(Real),
}

/// `value` is finite and > 0.
#[inline]
pub(crate) fn positive(value: Real) -> Result<(), Bad> {
    if !value.is_finite() {
        Err(Bad::NonFinite)
    } else if value <= 0.0 {
        Err(Bad::NonPositive(value))
    } else {
        Ok(())
    }
}

/// `value` is finite (not NaN, not ±∞).
#[inline]
pub(crate) fn finite(value: Real) -> Result<(), Bad> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(Bad::NonFinite)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn positive_rejects_non_finite_zero_and_negative() {
        assert_eq!(positive(1e-300), Ok(()));
        assert_eq!(positive(0.0), Err(Bad::NonPositive(0.0)));
        assert_eq!(positive(-2.0), Err(Bad::NonPositive(-2.0)));
        assert_eq!(positive(Real::NAN), Err(Bad::NonFinite));
        assert_eq!(positive(Real::INFINITY), Err(Bad::NonFinite));
        assert_eq!(positive(Real::NEG_INFINITY), Err(Bad::NonFinite));
    }

    #[test]
    fn finite_rejects_nan_and_infinities_only() {
        assert_eq!(finite(-3.0), Ok(()));
        assert_eq!(finite(0.0), Ok(()));
        assert_eq!(finite(Real::NAN), Err(Bad::NonFinite));
        assert_eq!(finite(Real::INFINITY), Err(Bad::NonFinite));
    }
}
