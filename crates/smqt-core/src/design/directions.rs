//! Direction sets of the guaranteed tip force ([`super::guaranteed_tip_force`]): deterministic
//! point sets on the unit sphere (world NED frame, unit vectors).
//!
//! ## Fibonacci sphere
//! The $n$ points $d_k = (\sqrt{1-z_k^2}\cos\theta_k,\ \sqrt{1-z_k^2}\sin\theta_k,\ z_k)$ with
//! $z_k = 1 - (2k+1)/n$ and $\theta_k = k\,\pi(3-\sqrt5)$ (the golden angle), $k = 0..n-1$: equal
//! area per point (Archimedes: $z$ uniform is area uniform), no pole clustering, the same points
//! for the same $n$ on every machine (González, *Measurement of areas on a sphere using
//! Fibonacci and latitude–longitude lattices*, Math. Geosci. 2010).
//!
//! ## Fibonacci hemisphere
//! The same construction with $z_k = (2k+1)/(2n)$ (so $z_k\in(0,1)$) about $+e_3$, then rotated by
//! the shortest rotation taking $e_3$ to the given axis $a$: $n$ points with $a^\top d_k > 0$.

use crate::{math, Real, Rot3, Vec3};

/// The golden angle $\pi(3-\sqrt5)$ (rad).
const GOLDEN_ANGLE: Real = 2.399_963_229_728_653;

fn spiral_point(z: Real, k: usize) -> Vec3 {
    let rho = math::sqrt((1.0 - z * z).max(0.0));
    let theta = GOLDEN_ANGLE * (k as Real);
    Vec3::new(rho * math::cos(theta), rho * math::sin(theta), z)
}

/// `n` points of the Fibonacci sphere (module doc); empty for `n = 0`.
pub fn fibonacci_sphere(n: usize) -> Vec<Vec3> {
    (0..n)
        .map(|k| spiral_point(1.0 - (2 * k + 1) as Real / n as Real, k))
        .collect()
}

/// `n` points of the Fibonacci hemisphere about `axis` (module doc; `axis` of any non-zero
/// length; `None` if it is zero or not finite).
pub fn fibonacci_hemisphere(n: usize, axis: &Vec3) -> Option<Vec<Vec3>> {
    let a = axis.try_normalize(1e-12)?;
    if !a.iter().all(|x| x.is_finite()) {
        return None;
    }
    // the shortest rotation e3 → a; for a = −e3 any half-turn about a horizontal axis
    let rot = Rot3::rotation_between(&Vec3::z(), &a)
        .unwrap_or_else(|| Rot3::from_axis_angle(&Vec3::x_axis(), core::f64::consts::PI));
    Some(
        (0..n)
            .map(|k| rot * spiral_point((2 * k + 1) as Real / (2 * n) as Real, k))
            .collect(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sphere_points_are_unit_and_balanced() {
        let d = fibonacci_sphere(200);
        assert_eq!(d.len(), 200);
        let mean: Vec3 = d.iter().sum::<Vec3>() / 200.0;
        for p in &d {
            assert!((p.norm() - 1.0).abs() < 1e-12);
        }
        // equal-area points: the centroid is near the centre (O(1/n))
        assert!(mean.norm() < 1e-2, "{mean}");
    }

    #[test]
    fn hemisphere_points_lie_on_the_side_of_the_axis() {
        for axis in [Vec3::z(), -Vec3::z(), Vec3::new(1.0, 2.0, -0.5)] {
            let d = fibonacci_hemisphere(50, &axis).unwrap();
            let a = axis.normalize();
            assert_eq!(d.len(), 50);
            assert!(d
                .iter()
                .all(|p| p.dot(&a) > 0.0 && (p.norm() - 1.0).abs() < 1e-12));
        }
        assert!(fibonacci_hemisphere(5, &Vec3::zeros()).is_none());
    }
}
