//! Rigid transformations g = (R, r) ∈ SE(3) and their adjoint maps.

use super::{skew, Mat3, Mat6, Vec3, Vec6};
use nalgebra::Matrix4;

/// An element g = (R, r) of SE(3): rotation `rot` (orthonormal, det +1) and position `pos` (m).
/// It maps body coordinates to the parent frame: x ↦ R x + r.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// Rotation matrix R.
    pub rot: Mat3,
    /// Position r (m).
    pub pos: Vec3,
}

impl Default for Pose {
    fn default() -> Self {
        Self::identity()
    }
}

impl Pose {
    /// The identity transformation.
    pub fn identity() -> Self {
        Self {
            rot: Mat3::identity(),
            pos: Vec3::zeros(),
        }
    }

    /// The composition `self · other` (apply `other` first).
    #[inline]
    pub fn compose(&self, other: &Pose) -> Pose {
        Pose {
            rot: self.rot * other.rot,
            pos: self.rot * other.pos + self.pos,
        }
    }

    /// The inverse g⁻¹ = (Rᵀ, −Rᵀ r).
    #[inline]
    pub fn inverse(&self) -> Pose {
        let rt = self.rot.transpose();
        Pose {
            rot: rt,
            pos: -(rt * self.pos),
        }
    }

    /// The 4×4 homogeneous matrix [[R, r], [0, 1]].
    pub fn to_homogeneous(&self) -> Matrix4<f64> {
        let mut m = Matrix4::identity();
        m.fixed_view_mut::<3, 3>(0, 0).copy_from(&self.rot);
        m.fixed_view_mut::<3, 1>(0, 3).copy_from(&self.pos);
        m
    }

    /// Ad_g = [[R, 0], [r̃R, R]], mapping body twists of `g`'s frame to the parent frame.
    pub fn adjoint(&self) -> Mat6 {
        let mut m = Mat6::zeros();
        m.fixed_view_mut::<3, 3>(0, 0).copy_from(&self.rot);
        m.fixed_view_mut::<3, 3>(3, 0)
            .copy_from(&(skew(&self.pos) * self.rot));
        m.fixed_view_mut::<3, 3>(3, 3).copy_from(&self.rot);
        m
    }

    /// Ad_{g⁻¹} = [[Rᵀ, 0], [−Rᵀ r̃, Rᵀ]].
    pub fn adjoint_inv(&self) -> Mat6 {
        let rt = self.rot.transpose();
        let mut m = Mat6::zeros();
        m.fixed_view_mut::<3, 3>(0, 0).copy_from(&rt);
        m.fixed_view_mut::<3, 3>(3, 0)
            .copy_from(&(-(rt * skew(&self.pos))));
        m.fixed_view_mut::<3, 3>(3, 3).copy_from(&rt);
        m
    }

    /// Ad_{g⁻¹} x without forming the matrix: [Rᵀ ω; Rᵀ (v − r × ω)] for x = [ω; v].
    #[inline]
    pub fn adjoint_inv_apply(&self, x: &Vec6) -> Vec6 {
        let rt = self.rot.transpose();
        let w = super::angular(x);
        let v = super::linear(x);
        super::join(&(rt * w), &(rt * (v - self.pos.cross(&w))))
    }

    /// The coadjoint coAd_g = Ad_g⁻ᵀ, mapping body wrenches of `g`'s frame to the parent frame.
    pub fn coadjoint(&self) -> Mat6 {
        self.adjoint_inv().transpose()
    }
}
