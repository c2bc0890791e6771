//! Wrenches: a force and a moment about the tool's centre of mass, both in the tool frame {T}.

use crate::{Real, Vec3, Vec6};

/// A wrench $[F; M]$ on the tool: force (N) and moment about the tool's centre of mass (N·m),
/// both in the tool frame. This is the right side of eq. (7), $B\Gamma = [F_d; M_d]$.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Wrench {
    /// Force, tool frame (N).
    pub force: Vec3,
    /// Moment about the tool's centre of mass, tool frame (N·m).
    pub moment: Vec3,
}

impl Wrench {
    /// A wrench from its force and moment (tool frame).
    pub const fn new(force: Vec3, moment: Vec3) -> Self {
        Self { force, moment }
    }
    /// The zero wrench.
    pub fn zero() -> Self {
        Self::default()
    }
    /// Stacked as $[F; M]$.
    pub fn to_vector(&self) -> Vec6 {
        Vec6::new(
            self.force.x,
            self.force.y,
            self.force.z,
            self.moment.x,
            self.moment.y,
            self.moment.z,
        )
    }
    /// From a stacked $[F; M]$.
    pub fn from_vector(v: &Vec6) -> Self {
        Self {
            force: Vec3::new(v[0], v[1], v[2]),
            moment: Vec3::new(v[3], v[4], v[5]),
        }
    }
    /// True when every component is finite.
    pub fn is_finite(&self) -> bool {
        self.force
            .iter()
            .chain(self.moment.iter())
            .all(|x| x.is_finite())
    }
    /// Euclidean norm of $[F; M]$ (mixed units; for residual reports).
    pub fn norm(&self) -> Real {
        self.to_vector().norm()
    }
}

impl core::ops::Sub for Wrench {
    type Output = Wrench;
    fn sub(self, rhs: Wrench) -> Wrench {
        Wrench::new(self.force - rhs.force, self.moment - rhs.moment)
    }
}

impl core::ops::Add for Wrench {
    type Output = Wrench;
    fn add(self, rhs: Wrench) -> Wrench {
        Wrench::new(self.force + rhs.force, self.moment + rhs.moment)
    }
}
