//! The closed-form exponential of se(3) (`docs/model.md` §3), with Taylor branches below
//! [`SMALL_ANGLE_RAD`](super::SMALL_ANGLE_RAD).

use super::{angular, linear, series, skew, Mat3, Pose, Vec3, Vec6, SMALL_ANGLE_RAD};

/// The coefficients a₁ = sin θ/θ, a₂ = (1 − cos θ)/θ², a₃ = (θ − sin θ)/θ³ of the exponential.
#[inline]
pub fn exp_coefficients(theta: f64) -> (f64, f64, f64) {
    if theta < SMALL_ANGLE_RAD {
        exp_series(theta * theta)
    } else {
        let (s, c) = theta.sin_cos();
        exp_closed(theta, s, c)
    }
}

/// The Taylor branch of [`exp_coefficients`] at θ².
#[inline]
pub(super) fn exp_series(theta2: f64) -> (f64, f64, f64) {
    // a₁, a₂, a₃ side by side (each lane is `series::evaluate` of its series, bit for bit).
    const EXP_SERIES: series::Packed<3> =
        series::Packed::new([&series::EXP[0], &series::EXP[1], &series::EXP[2]]);
    let [a1, a2, a3] = EXP_SERIES.evaluate(theta2);
    (a1, a2, a3)
}

/// The closed branch of [`exp_coefficients`] from θ, sin θ and cos θ.
#[inline]
pub(super) fn exp_closed(theta: f64, s: f64, c: f64) -> (f64, f64, f64) {
    // One division: the powers of 1/θ by products (a Magnus step's coefficients share it once inlined).
    let inv = 1.0 / theta;
    let inv2 = inv * inv;
    (s * inv, (1.0 - c) * inv2, (theta - s) * (inv2 * inv))
}

/// exp of a rotation vector `k` (rad): R = I + a₁ k̃ + a₂ k̃² (Rodrigues).
pub fn exp_so3(k: &Vec3) -> Mat3 {
    let (a1, a2, _) = exp_coefficients(k.norm());
    let kt = skew(k);
    Mat3::identity() + kt * a1 + kt * kt * a2
}

/// exp(Ω̂) for Ω = [k; p] ∈ se(3): R as in [`exp_so3`], r = (I + a₂ k̃ + a₃ k̃²) p.
/// Equal to I + Ω̂ + ((1−c)/θ²) Ω̂² + ((θ−s)/θ³) Ω̂³ of SoRoSim's `variable_expmap_g`.
pub fn exp_se3(omega: &Vec6) -> Pose {
    let k = angular(omega);
    exp_from_coefficients(&k, &linear(omega), exp_coefficients(k.norm()))
}

/// K² = k̃² = k kᵀ − (k·k) I, without a 3×3 product.
#[inline]
pub(super) fn k2_matrix(k: &Vec3) -> Mat3 {
    k * k.transpose() - Mat3::from_diagonal_element(k.dot(k))
}

/// exp(Ω̂) for Ω = [k; p] from its coefficients (a₁, a₂, a₃) at θ = |k|:
/// R = I + a₁ k̃ + a₂ k̃², r = p + a₂ k × p + a₃ k × (k × p).
#[inline]
pub(super) fn exp_from_coefficients(k: &Vec3, p: &Vec3, (a1, a2, a3): (f64, f64, f64)) -> Pose {
    let kp = k.cross(p);
    Pose {
        rot: Mat3::identity() + skew(k) * a1 + k2_matrix(k) * a2,
        pos: p + kp * a2 + k.cross(&kp) * a3,
    }
}
