//! Tests of the Lie-group kernels: identities, series/closed-form continuity, and finite-difference checks
//! of the tangent operator (T vs exp, Ṫ vs T).

use super::*;
use approx::assert_relative_eq;
use nalgebra::Matrix4;
use proptest::prelude::*;

/// exp of a 4×4 matrix by its Taylor series (reference; converges for the small norms used here).
fn expm_series(a: &Matrix4<f64>) -> Matrix4<f64> {
    let mut sum = Matrix4::identity();
    let mut term = Matrix4::identity();
    for n in 1..40 {
        term = term * a / n as f64;
        sum += term;
    }
    sum
}

fn vec6(v: [f64; 6]) -> Vec6 {
    Vec6::from_row_slice(&v)
}

/// Bounded twists: angles up to 2 rad, lengths up to 0.5 m (beyond any Magnus step of a rod).
fn twist() -> impl Strategy<Value = Vec6> {
    prop::array::uniform6(-1.0f64..1.0).prop_map(|a| {
        vec6([
            2.0 * a[0],
            2.0 * a[1],
            2.0 * a[2],
            0.5 * a[3],
            0.5 * a[4],
            0.5 * a[5],
        ])
    })
}

#[test] // ã b = a × b.
fn skew_is_cross_product() {
    let a = Vec3::new(0.3, -1.2, 2.0);
    let b = Vec3::new(-0.7, 0.4, 1.1);
    assert_relative_eq!(skew(&a) * b, a.cross(&b), epsilon = 1e-15);
}

#[test] // A quarter turn about z maps x to y; exp(0) is the identity.
fn exp_so3_quarter_turn() {
    let r = exp_so3(&Vec3::new(0.0, 0.0, std::f64::consts::FRAC_PI_2));
    assert_relative_eq!(r * Vec3::x(), Vec3::y(), epsilon = 1e-15);
    assert_eq!(exp_so3(&Vec3::zeros()), Mat3::identity());
}

#[test] // The closed form matches the matrix exponential series of hat(Ω) to 1e-12, above and below the branch.
fn exp_se3_matches_series() {
    for omega in [
        vec6([0.3, -0.8, 0.5, 0.1, 0.02, -0.05]),
        vec6([1e-3, 2e-3, -1e-3, 0.03, 0.0, 0.01]),
        vec6([0.0, 0.0, 0.0, 0.1, 0.2, 0.3]),
        vec6([0.06, 0.05, -0.04, 0.03, 0.0, 0.01]),
    ] {
        let g = exp_se3(&omega).to_homogeneous();
        assert_relative_eq!(g, expm_series(&hat(&omega)), epsilon = 1e-12);
    }
}

#[test] // Branch continuity: series and closed forms agree at the switching angle to 1e-12 (exp and T, Ṫ).
fn small_angle_branches_are_continuous() {
    let dir = Vec3::new(0.3, -0.5, 0.81).normalize();
    let below = SMALL_ANGLE_RAD * (1.0 - 4.0 * f64::EPSILON);
    let above = SMALL_ANGLE_RAD * (1.0 + 4.0 * f64::EPSILON);
    let mk = |t: f64| join(&(dir * t), &Vec3::new(0.03, -0.01, 0.02));
    let od = vec6([0.2, -0.1, 0.4, 0.05, 0.01, -0.02]);
    let (e0, e1) = (exp_se3(&mk(below)), exp_se3(&mk(above)));
    assert_relative_eq!(e0.rot, e1.rot, epsilon = 1e-12);
    assert_relative_eq!(e0.pos, e1.pos, epsilon = 1e-12);
    let (t0, td0) = tangent_and_derivative(&mk(below), &od);
    let (t1, td1) = tangent_and_derivative(&mk(above), &od);
    assert_relative_eq!(t0, t1, epsilon = 1e-12);
    assert_relative_eq!(td0, td1, epsilon = 1e-11);
}

#[test] // T(Ω) equals its defining series Σ adⁿ/(n+1)! to 1e-13.
fn tangent_matches_series() {
    for omega in [
        vec6([0.7, -0.2, 0.4, 0.1, -0.3, 0.2]),
        vec6([1e-4, 0.0, 2e-4, 0.03, 0.0, 0.0]),
    ] {
        let a = ad(&omega);
        let mut sum = Mat6::identity();
        let mut term = Mat6::identity();
        let mut fact = 1.0;
        for n in 1..30 {
            term *= a;
            fact *= (n + 1) as f64;
            sum += term / fact;
        }
        assert_relative_eq!(tangent(&omega), sum, epsilon = 1e-13);
    }
}

#[test] // Ad_g Ad_{g⁻¹} = I, hat(Ad_g x) = g hat(x) g⁻¹, coAd_g = Ad_g⁻ᵀ, and the vector forms agree.
fn adjoint_identities() {
    let g = exp_se3(&vec6([0.4, -0.3, 0.9, 0.2, -0.1, 0.3]));
    let x = vec6([0.1, 0.2, -0.3, 0.5, -0.4, 0.6]);
    assert_relative_eq!(g.adjoint() * g.adjoint_inv(), Mat6::identity(), epsilon = 1e-14);
    let lhs = hat(&(g.adjoint() * x));
    let rhs = g.to_homogeneous() * hat(&x) * g.inverse().to_homogeneous();
    assert_relative_eq!(lhs, rhs, epsilon = 1e-14);
    assert_relative_eq!(g.adjoint_inv_apply(&x), g.adjoint_inv() * x, epsilon = 1e-15);
    assert_relative_eq!(
        g.coadjoint(),
        g.adjoint().try_inverse().unwrap().transpose(),
        epsilon = 1e-13
    );
    let y = vec6([-0.2, 0.7, 0.1, 0.3, 0.3, -0.1]);
    assert_relative_eq!(ad_apply(&x, &y), ad(&x) * y, epsilon = 1e-15);
    assert_relative_eq!(coad_apply(&x, &y), coad(&x) * y, epsilon = 1e-15);
    assert_relative_eq!(coad(&x), -ad(&x).transpose(), epsilon = 0.0);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// T vs exp: the body-frame derivative exp(Ω)⁻¹ d/dε exp(Ω + εδ) equals hat(T(−Ω) δ)
    /// (central differences, ε = 1e-6: truncation ~1e-12, round-off ~1e-10 → tolerance 1e-8).
    #[test]
    fn tangent_vs_finite_difference_of_exp(omega in twist(), delta in twist()) {
        let eps = 1e-6;
        let ginv = exp_se3(&omega).inverse().to_homogeneous();
        let gp = exp_se3(&(omega + delta * eps)).to_homogeneous();
        let gm = exp_se3(&(omega - delta * eps)).to_homogeneous();
        let fd = ginv * (gp - gm) / (2.0 * eps);
        let want = hat(&(tangent(&(-omega)) * delta));
        prop_assert!((fd - want).abs().max() < 1e-8, "fd {fd} vs {want}");
    }

    /// Ṫ vs T: central difference of T along Ω̇ (tolerance 1e-8 as above).
    #[test]
    fn tangent_derivative_vs_finite_difference(omega in twist(), od in twist()) {
        let eps = 1e-6;
        let fd = (tangent(&(omega + od * eps)) - tangent(&(omega - od * eps))) / (2.0 * eps);
        let (_, tdot) = tangent_and_derivative(&omega, &od);
        prop_assert!((fd - tdot).abs().max() < 1e-8, "fd {fd} vs {tdot}");
    }

    /// The allocation-free vector forms equal the matrix forms to 1e-13.
    #[test]
    fn tangent_ops_match_matrices(omega in twist(), od in twist(), v in twist()) {
        let (t, tdot) = tangent_and_derivative(&omega, &od);
        let ops = TangentOps::new(&omega, &od);
        prop_assert!((ops.apply(&v) - t * v).abs().max() < 1e-13);
        prop_assert!((ops.apply_dot(&v) - tdot * v).abs().max() < 1e-13);
    }

    /// The per-interval step of the lean pass (one sin/cos, T as blocks, T Ω̇ and Ṫ Ω̇ from shared
    /// powers of ad) equals exp and the matrix forms to 1e-13; small angles take the series branch.
    #[test]
    fn magnus_step_matches_matrices(omega in twist(), od in twist(), v in twist(), small in any::<bool>()) {
        let omega = if small { omega * 0.01 } else { omega };
        let (t, tdot) = tangent_and_derivative(&omega, &od);
        let step = MagnusStep::new(&omega, &od);
        let e = exp_se3(&omega);
        prop_assert_eq!(step.pose, e);
        prop_assert!((step.tangent_apply(&v) - t * v).abs().max() < 1e-13);
        prop_assert!((step.t_omega_dot - t * od).abs().max() < 1e-13);
        prop_assert!((step.tdot_omega_dot - tdot * od).abs().max() < 1e-13);
    }
}
