//! Rotor-disk clearance at every tilt inside the cones: can two quadrotors' rotor disks touch
//! while each thrust axis moves anywhere inside its joint cone?
//!
//! ## The swept footprint
//! Quadrotor $i$'s rotors lie in its body plane through its centre of mass, which is the joint
//! point $r_i$ (tool frame); with its yaw free, the rotors fill the disk of radius
//! $\rho_i = \ell_i + \rho_{\text{rotor}}$ (arm length plus propeller radius) about $r_i$,
//! normal to the thrust axis $n_i$. The joint keeps $n_i$ inside the cone of axis $p_i$ and
//! half-angle $\phi_i$ (tool frame). A unit vector $u$ lies in the disk's plane for some
//! $n_i$ of the cone iff the angle between $u$ and $p_i$ is within $90^\circ \pm \phi_i$,
//! i.e. $|u^\top p_i| \le \sin\phi_i$. So the union of every disk the quadrotor can take is
//! $$ S_i = \{\, x : |x - r_i| \le \rho_i,\ |(x - r_i)^\top p_i| \le \sin\phi_i\,|x - r_i| \,\}, $$
//! the ball of radius $\rho_i$ without the two open cones $K_i^\pm = \{x : \pm(x-r_i)^\top p_i >
//! \sin\phi_i |x - r_i|\}$ about $\pm p_i$ (half-angle $90^\circ - \phi_i$; convex). The two
//! quadrotors move independently, so their disks can touch iff $S_i \cap S_j \ne \emptyset$:
//! a common point is on disk $i$ at some tilt and on disk $j$ at some tilt, at once.
//!
//! ## A certified test
//! $S_i\cap S_j$ lies in the lens $B_i\cap B_j$ of the two balls; it is empty iff the four
//! convex cones $K_i^\pm, K_j^\pm$ cover the lens. [`footprints_touch`] decides this by
//! subdividing the lens' bounding box into octants: a cell outside either ball, or inside one
//! cone (its eight corners inside: the cone is convex), holds no common point and is dropped; a
//! cell whose centre is in both footprints is a **witness** (they touch); a cell smaller than
//! the resolution $h$ that is neither is **undecided** and counts as touching. So "clear" is a
//! proof (no common point anywhere), and "touch" without a witness is a false alarm only for
//! footprints less than $3\sqrt3\,h$ apart: an undecided cell (diagonal $\delta = \sqrt3 h$)
//! meets ball $B_i$ and has a corner outside both cones $K_i^\pm$; that corner, moved along its
//! ray from $r_i$ onto the ball (which keeps it outside the cones), is a point of $S_i$ within
//! $\delta$ of the cell; the same for $S_j$, so the two are within $3\delta$.
//!
//! Two analytic cases check it (tests): coplanar disks with $\phi = 0$ touch iff
//! $|r_i - r_j| \le \rho_i + \rho_j$; two equal quadrotors stacked along their common cone
//! axis at distance $s$ touch iff $s \le 2\rho\sin\phi$ (the bands reach $\rho\sin\phi$ up and
//! down, met at the mid-plane).

use smqt_core::{Real, Vec3};

/// Resolution $h$ of the certified test (m): an undecided cell is at most this wide, so a pair
/// reported touching without a witness is less than $3\sqrt3\,h$ ≈ 10 mm apart (module doc).
/// Rotor disks are tenths of a metre; a centimetre is within what an airframe's own tolerances
/// (propeller flex, the joint's play) hold.
pub const RESOLUTION_M: Real = 0.002;

/// The distance below which [`footprints_touch`] may report two clear footprints as touching:
/// $3\sqrt3\,h$ (module doc).
pub const FALSE_ALARM_BAND_M: Real = 3.0 * 1.732_050_807_568_877_2 * RESOLUTION_M;

/// Deepest subdivision (the lens' box halved this often): a box at most 2ρ wide reaches
/// 2·1 m / 2¹² < 0.5 mm, finer than [`RESOLUTION_M`] for disks up to 1 m; it bounds the
/// recursion (a cell left at this depth is undecided: counted as touching).
const MAX_DEPTH: u32 = 12;

/// One quadrotor's swept footprint: joint point, cone axis (unit), $\sin\phi$, disk radius.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Footprint {
    /// Joint point $r_i$ = the quadrotor's centre of mass (tool frame, m).
    pub centre: Vec3,
    /// Cone axis $p_i$ (tool frame, unit).
    pub axis: Vec3,
    /// Cone half-angle $\phi_i$ (rad, in [0, π/2]).
    pub half_angle: Real,
    /// Radius of the disk the rotors sweep, $\rho_i$ (m).
    pub radius: Real,
}

impl Footprint {
    /// Whether `x` is in $S_i$ (closed).
    pub fn contains(&self, x: &Vec3) -> bool {
        let v = x - self.centre;
        let d = v.norm();
        d <= self.radius && v.dot(&self.axis).abs() <= self.half_angle.sin() * d
    }

    /// Whether the whole box [lo, hi] is inside one excluded cone (every corner in the same
    /// cone: the cone is convex, so the box is too).
    fn box_in_cone(&self, lo: &Vec3, hi: &Vec3) -> bool {
        let s = self.half_angle.sin();
        for sign in [1.0, -1.0] {
            let all = corners(lo, hi).iter().all(|c| {
                let v = c - self.centre;
                sign * v.dot(&self.axis) > s * v.norm()
            });
            if all {
                return true;
            }
        }
        false
    }

    /// Whether the box [lo, hi] misses the ball of radius ρ.
    fn box_outside_ball(&self, lo: &Vec3, hi: &Vec3) -> bool {
        let nearest = Vec3::new(
            self.centre.x.clamp(lo.x, hi.x),
            self.centre.y.clamp(lo.y, hi.y),
            self.centre.z.clamp(lo.z, hi.z),
        );
        (nearest - self.centre).norm() > self.radius
    }
}

fn corners(lo: &Vec3, hi: &Vec3) -> [Vec3; 8] {
    core::array::from_fn(|k| {
        Vec3::new(
            if k & 1 == 0 { lo.x } else { hi.x },
            if k & 2 == 0 { lo.y } else { hi.y },
            if k & 4 == 0 { lo.z } else { hi.z },
        )
    })
}

/// Whether two swept footprints may touch (module doc: `false` is a proof that no tilts inside
/// the cones bring the disks together; `true` is a witness or a cell below [`RESOLUTION_M`]
/// left undecided).
pub fn footprints_touch(a: &Footprint, b: &Footprint) -> bool {
    if (a.centre - b.centre).norm() > a.radius + b.radius {
        return false;
    }
    // the bounding box of the lens: the intersection of the two balls' boxes
    let r = |f: &Footprint| Vec3::repeat(f.radius);
    let lo = (a.centre - r(a)).sup(&(b.centre - r(b)));
    let hi = (a.centre + r(a)).inf(&(b.centre + r(b)));
    cell_touches(a, b, lo, hi, 0)
}

fn cell_touches(a: &Footprint, b: &Footprint, lo: Vec3, hi: Vec3, depth: u32) -> bool {
    if a.box_outside_ball(&lo, &hi) || b.box_outside_ball(&lo, &hi) {
        return false;
    }
    if a.box_in_cone(&lo, &hi) || b.box_in_cone(&lo, &hi) {
        return false;
    }
    let mid = 0.5 * (lo + hi);
    if a.contains(&mid) && b.contains(&mid) {
        return true;
    }
    let size = (hi - lo).max();
    if size <= RESOLUTION_M || depth >= MAX_DEPTH {
        // neither dropped nor a witness: undecided, counted as touching (conservative)
        return true;
    }
    for k in 0..8 {
        let clo = Vec3::new(
            if k & 1 == 0 { lo.x } else { mid.x },
            if k & 2 == 0 { lo.y } else { mid.y },
            if k & 4 == 0 { lo.z } else { mid.z },
        );
        let chi = Vec3::new(
            if k & 1 == 0 { mid.x } else { hi.x },
            if k & 2 == 0 { mid.y } else { hi.y },
            if k & 4 == 0 { mid.z } else { hi.z },
        );
        if cell_touches(a, b, clo, chi, depth + 1) {
            return true;
        }
    }
    false
}

#[cfg(test)]
mod tests {
    use super::*;

    fn quad(centre: Vec3, axis: Vec3, phi_deg: Real, radius: Real) -> Footprint {
        Footprint {
            centre,
            axis: axis.normalize(),
            half_angle: phi_deg.to_radians(),
            radius,
        }
    }

    /// φ = 0: the footprints are the flat disks themselves; coplanar disks touch iff their
    /// centres are at most ρ_a + ρ_b apart (checked outside the false-alarm band).
    #[test]
    fn coplanar_flat_disks_touch_iff_their_radii_reach() {
        let band = FALSE_ALARM_BAND_M;
        for (ra, rb) in [(0.27, 0.27), (0.2, 0.35)] {
            for s in [0.2, 0.4, ra + rb - band - 1e-4, ra + rb + 1e-4, 0.8] {
                let a = quad(Vec3::zeros(), Vec3::z(), 0.0, ra);
                let b = quad(Vec3::new(s, 0.0, 0.0), Vec3::z(), 0.0, rb);
                let touch = footprints_touch(&a, &b);
                assert_eq!(touch, s <= ra + rb, "ρ {ra}, {rb}, s {s}");
            }
        }
    }

    /// Two equal quadrotors on one vertical axis, distance s apart: their bands reach ρ sin φ
    /// up and down, so they touch iff s ≤ 2ρ sin φ (module doc); the footprints are then s − 2ρ sin φ
    /// apart (rim to rim), so the reference is checked outside the false-alarm band.
    #[test]
    fn stacked_quadrotors_touch_iff_their_bands_meet() {
        let band = FALSE_ALARM_BAND_M;
        let rho = 0.27;
        for phi in [10.0, 30.0, 60.0] {
            let limit = 2.0 * rho * Real::to_radians(phi).sin();
            for s in [0.5 * limit, limit - 1e-4, limit + band + 1e-4, 1.5 * limit] {
                let a = quad(Vec3::zeros(), Vec3::z(), phi, rho);
                let b = quad(Vec3::new(0.0, 0.0, s), Vec3::z(), phi, rho);
                assert_eq!(footprints_touch(&a, &b), s <= limit, "φ {phi}, s {s}");
            }
        }
    }

    /// Against sampling (one-sided, independent of the subdivision): wherever random points
    /// find a common point of the two footprints the test must say they touch; where the test
    /// says clear, no sample may be common. Random pairs of random poses and cones.
    #[test]
    fn a_common_sampled_point_is_never_missed() {
        let mut seed = 0x9e37_79b9_7f4a_7c15_u64;
        let mut rnd = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as Real / (1u64 << 53) as Real
        };
        let mut touched = 0;
        for _ in 0..200 {
            let mut v = || Vec3::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5);
            let a = quad(Vec3::zeros(), v(), 0.0, 0.27);
            let (c, ax) = (v() * 1.2, v());
            let a = Footprint {
                half_angle: rnd() * 1.2,
                ..a
            };
            let b = quad(c, ax, (rnd() * 1.2).to_degrees(), 0.27);
            let touch = footprints_touch(&a, &b);
            touched += usize::from(touch);
            if !touch {
                for _ in 0..20_000 {
                    let x = Vec3::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5) * 0.6 + 0.5 * c;
                    assert!(!(a.contains(&x) && b.contains(&x)), "{a:?} {b:?} at {x:?}");
                }
            }
        }
        // the sample has both kinds of pairs
        assert!(touched > 20 && touched < 180, "{touched} of 200 touch");
    }
}
