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
/// e^x − 1, accurate for small x.
#[inline]
pub fn exp_m1(x: Real) -> Real {
    libm::expm1(x)
}
/// xʸ.
#[inline]
pub fn powf(x: Real, y: Real) -> Real {
    libm::pow(x, y)
}

/// True when every entry of the slice-like matrix or vector is finite.
///
/// Branch-free: $x - x$ is $+0$ for a finite $x$ and NaN for $\pm\infty$ or NaN, so the sum of
/// the $x - x$ is 0 exactly when every entry is finite (NaN propagates; the sum never overflows).
/// The same answer as `iter().all(|x| x.is_finite())` (tested), without its per-entry branch and
/// move to the integer registers (`is_finite` masks the bits): on the Cortex-M7 the checks of a
/// robust tick cost about 900 instructions that way.
#[inline]
pub fn all_finite<R: nalgebra::Dim, C: nalgebra::Dim, S: nalgebra::RawStorage<Real, R, C>>(
    m: &nalgebra::Matrix<Real, R, C, S>,
) -> bool {
    // x − x on purpose: 0 for finite x, NaN otherwise (the doc above)
    #[allow(clippy::eq_op)]
    let all = m.iter().fold(0.0, |acc: Real, &x| acc + (x - x)) == 0.0;
    all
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

#[cfg(test)]
mod tests {
    use super::*;

    /// `all_finite` against `is_finite` on every entry, for vectors mixing finite values (the
    /// largest and smallest included) with infinities and NaN at every position.
    #[test]
    fn all_finite_is_every_entry_finite() {
        let specials = [
            0.0,
            -0.0,
            1.0,
            Real::MAX,
            -Real::MAX,
            Real::MIN_POSITIVE,
            5e-324,
            Real::INFINITY,
            Real::NEG_INFINITY,
            Real::NAN,
        ];
        for &a in &specials {
            for &b in &specials {
                for &c in &specials {
                    let v = crate::Vec3::new(a, b, c);
                    assert_eq!(
                        all_finite(&v),
                        v.iter().all(|x| x.is_finite()),
                        "{a} {b} {c}"
                    );
                }
            }
        }
    }
}
