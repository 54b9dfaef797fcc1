//! Rigid transformations g = (R, r) ∈ SE(3) and their adjoint maps.

use super::{skew, Mat3, Mat6, Vec3, Vec6};
use nalgebra::{Isometry3, Matrix4, Rotation3, Translation3, UnitQuaternion};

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

/// The same transformation as nalgebra's isometry (the camera code's type): R becomes a unit quaternion.
impl From<Pose> for Isometry3<f64> {
    fn from(p: Pose) -> Self {
        Isometry3::from_parts(
            Translation3::from(p.pos),
            UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix(&p.rot)),
        )
    }
}

/// A nalgebra isometry as a pose (R from its unit quaternion).
impl From<Isometry3<f64>> for Pose {
    fn from(g: Isometry3<f64>) -> Self {
        Pose {
            rot: *g.rotation.to_rotation_matrix().matrix(),
            pos: g.translation.vector,
        }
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::exp_se3;

    // Guards: the conversions to and from nalgebra's isometry are the same transformation: a generic pose
    // (exp of a twist with every component set) maps points identically (1e-15 m) and survives the round
    // trip to 1e-15 in R and r.
    #[test]
    fn isometry_conversion_is_the_same_transformation() {
        let pose = exp_se3(&Vec6::new(0.3, -1.1, 0.7, 0.05, -0.2, 0.4));
        let iso = Isometry3::from(pose);
        let x = Vec3::new(0.2, -0.5, 1.5);
        let mapped = iso.transform_point(&x.into()).coords;
        assert!((mapped - (pose.rot * x + pose.pos)).norm() < 1e-15);
        let back = Pose::from(iso);
        assert!(
            (back.rot - pose.rot).abs().max() < 1e-15,
            "{:?}",
            back.rot - pose.rot
        );
        assert!((back.pos - pose.pos).abs().max() < 1e-15);
    }
}
