//! Scalar maths that works without `std` (through `libm`), plus small numeric helpers.

use crate::Real;

/// √x.
#[inline]
pub fn sqrt(x: Real) -> Real {
    libm::sqrt(x)
}
/// sin x.
#[inline]
pub fn sin(x: Real) -> Real {
    libm::sin(x)
}
/// cos x.
#[inline]
pub fn cos(x: Real) -> Real {
    libm::cos(x)
}
/// tan x.
#[inline]
pub fn tan(x: Real) -> Real {
    libm::tan(x)
}
/// acos x, with x clamped to [-1, 1] first (so rounding never gives NaN).
#[inline]
pub fn acos(x: Real) -> Real {
    libm::acos(x.clamp(-1.0, 1.0))
}
/// asin x, with x clamped to [-1, 1] first.
#[inline]
pub fn asin(x: Real) -> Real {
    libm::asin(x.clamp(-1.0, 1.0))
}
/// atan2(y, x).
#[inline]
pub fn atan2(y: Real, x: Real) -> Real {
    libm::atan2(y, x)
}
/// |x|.
#[inline]
pub fn abs(x: Real) -> Real {
    libm::fabs(x)
}
/// e^x.
#[inline]
pub fn exp(x: Real) -> Real {
    libm::exp(x)
}
/// xʸ.
#[inline]
pub fn powf(x: Real, y: Real) -> Real {
    libm::pow(x, y)
}

/// True when every entry of the slice-like matrix or vector is finite.
#[inline]
pub fn all_finite<R: nalgebra::Dim, C: nalgebra::Dim, S: nalgebra::RawStorage<Real, R, C>>(
    m: &nalgebra::Matrix<Real, R, C, S>,
) -> bool {
    m.iter().all(|x| x.is_finite())
}

/// `x` limited to `[lo, hi]`: `lo` if `x < lo`, `hi` if `x > hi`, else `x` (NaN stays NaN).
///
/// The same result as `f64::clamp` whenever `lo <= hi`, but without its assertion, so that a
/// bound computed at run time (a parameter) never puts a panic on the control path; with
/// `lo > hi` it returns `hi` (NaN stays NaN).
#[inline]
pub fn clamp(x: Real, lo: Real, hi: Real) -> Real {
    let mut y = x;
    if y < lo {
        y = lo;
    }
    if y > hi {
        y = hi;
    }
    y
}

/// ⌊x⌋.
#[inline]
pub fn floor(x: Real) -> Real {
    libm::floor(x)
}
