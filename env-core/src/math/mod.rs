//! Lie-group kernels for SE(3)/se(3) used by the GVS rod: hat, ad, coadjoint, Ad, the closed-form
//! exponential, the tangent (dexp) operator T and its time derivative.
//!
//! Conventions (SoRoSim's, `docs/model.md` §1): 6-vectors are angular first, then linear:
//! strain ξ = [k; p], twist η = [ω; v], wrench [m; f].

mod exp;
pub(crate) mod lanes;
mod planar_step;
mod pose;
mod series;
mod tangent;

pub use exp::{exp_coefficients, exp_se3, exp_so3};
pub(crate) use lanes::{F64x2, Lane};
pub use planar_step::PlanarStepCoefficients;
pub(crate) use planar_step::PlanarStepLanes;
pub use pose::Pose;
pub use tangent::{tangent, tangent_and_derivative, MagnusStep, StepCoefficients, TangentOps};

use nalgebra::{Matrix3, Matrix4, Matrix6, Vector3, Vector6};

/// A 3-vector of `f64`.
pub type Vec3 = Vector3<f64>;
/// A 6-vector of `f64` (twist, strain or wrench; angular first).
pub type Vec6 = Vector6<f64>;
/// A 3×3 matrix of `f64` (rotations, skew matrices).
pub type Mat3 = Matrix3<f64>;
/// A 6×6 matrix of `f64` (adjoint maps).
pub type Mat6 = Matrix6<f64>;

/// Angle below which every coefficient of the exponential and the tangent operator is its Taylor series
/// (`series`, twelve terms in θ², exact to ~1e-17 there) instead of its closed form (rad). The closed forms
/// lose up to ~1e-11 to cancellation just above 0.1 rad (the gₙ), ~1e-12 at 1 rad: the branches agree to
/// far better than 1e-11 at the switch (tested), and the angles a rod bends through per interval stay on the
/// series.
pub const SMALL_ANGLE_RAD: f64 = 1.0;

/// The skew matrix ã of `a`, with ã b = a × b.
#[inline]
pub fn skew(a: &Vec3) -> Mat3 {
    Mat3::new(0.0, -a.z, a.y, a.z, 0.0, -a.x, -a.y, a.x, 0.0)
}

/// Angular part (first three entries) of a 6-vector.
#[inline]
pub fn angular(x: &Vec6) -> Vec3 {
    Vec3::new(x[0], x[1], x[2])
}

/// Linear part (last three entries) of a 6-vector.
#[inline]
pub fn linear(x: &Vec6) -> Vec3 {
    Vec3::new(x[3], x[4], x[5])
}

/// The 6-vector [a; b].
#[inline]
pub fn join(a: &Vec3, b: &Vec3) -> Vec6 {
    Vec6::new(a.x, a.y, a.z, b.x, b.y, b.z)
}

/// hat(ξ) = [[k̃, p], [0, 0]] ∈ se(3), the 4×4 matrix of a twist or strain.
pub fn hat(xi: &Vec6) -> Matrix4<f64> {
    let k = skew(&angular(xi));
    let mut m = Matrix4::zeros();
    m.fixed_view_mut::<3, 3>(0, 0).copy_from(&k);
    m[(0, 3)] = xi[3];
    m[(1, 3)] = xi[4];
    m[(2, 3)] = xi[5];
    m
}

/// The adjoint of se(3), ad_ξ = [[k̃, 0], [p̃, k̃]], so that ad_a b is the Lie bracket [a, b].
pub fn ad(xi: &Vec6) -> Mat6 {
    let k = skew(&angular(xi));
    let p = skew(&linear(xi));
    let mut m = Mat6::zeros();
    m.fixed_view_mut::<3, 3>(0, 0).copy_from(&k);
    m.fixed_view_mut::<3, 3>(3, 0).copy_from(&p);
    m.fixed_view_mut::<3, 3>(3, 3).copy_from(&k);
    m
}

/// ad_a b without forming the matrix: [k_a × k_b; p_a × k_b + k_a × p_b].
#[inline]
pub fn ad_apply(a: &Vec6, b: &Vec6) -> Vec6 {
    let (ka, pa) = (angular(a), linear(a));
    let (kb, pb) = (angular(b), linear(b));
    join(&ka.cross(&kb), &(pa.cross(&kb) + ka.cross(&pb)))
}

/// The coadjoint ad*_ξ := −ad_ξᵀ = [[k̃, p̃], [0, k̃]] (SoRoSim's `dinamico_coadj`).
pub fn coad(xi: &Vec6) -> Mat6 {
    -ad(xi).transpose()
}

/// ad*_a w without forming the matrix: [k_a × m + p_a × f; k_a × f] for w = [m; f].
#[inline]
pub fn coad_apply(a: &Vec6, w: &Vec6) -> Vec6 {
    let (ka, pa) = (angular(a), linear(a));
    let (m, f) = (angular(w), linear(w));
    join(&(ka.cross(&m) + pa.cross(&f)), &ka.cross(&f))
}

#[cfg(test)]
mod tests;
