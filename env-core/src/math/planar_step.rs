//! The five coefficients an SE(2) Magnus step needs at rotation angle θ: the exponential's
//! a₁ = sin θ/θ, a₂ = (1 − cos θ)/θ², a₃ = (θ − sin θ)/θ³ and the derivatives a₂′/θ, a₃′/θ (Ṫ's θ̇ terms).
//!
//! Below [`SMALL_ANGLE_RAD`] (1 rad) they are the Taylor series of [`super::series`] (no sin/cos, no
//! division, no branch at the angles a rod bends through per interval); above it, closed forms from one
//! sin/cos.

use super::exp::exp_closed;
use super::lanes::Lane;
use super::{series, SMALL_ANGLE_RAD};

/// a₁, a₂, a₃, a₂′/θ and a₃′/θ at one angle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanarStepCoefficients {
    /// sin θ/θ.
    pub a1: f64,
    /// (1 − cos θ)/θ².
    pub a2: f64,
    /// (θ − sin θ)/θ³.
    pub a3: f64,
    /// a₂′(θ)/θ = (θ sin θ − 2(1 − cos θ))/θ⁴.
    pub da2: f64,
    /// a₃′(θ)/θ = (3 sin θ − 2θ − θ cos θ)/θ⁵.
    pub da3: f64,
}

impl PlanarStepCoefficients {
    /// The coefficients at θ ≥ 0.
    #[inline(always)]
    pub fn new(theta: f64) -> Self {
        if theta < SMALL_ANGLE_RAD {
            Self::series(theta * theta)
        } else {
            Self::closed(theta)
        }
    }

    /// The Taylor branch at t = θ²: the five series side by side ([`PLANAR_STEP_SERIES`]).
    #[inline(always)]
    pub fn series(t: f64) -> Self {
        let [a1, a2, a3, da2, da3] = PLANAR_STEP_SERIES.evaluate(t);
        Self { a1, a2, a3, da2, da3 }
    }

    /// The closed branch (θ > 0).
    #[inline(never)]
    pub fn closed(theta: f64) -> Self {
        let (s, c) = theta.sin_cos();
        let (a1, a2, a3) = exp_closed(theta, s, c);
        let inv = 1.0 / theta;
        let inv2 = inv * inv;
        let inv3 = inv2 * inv;
        Self {
            a1,
            a2,
            a3,
            da2: (theta * s - 2.0 * (1.0 - c)) * (inv2 * inv2),
            da3: (3.0 * s - 2.0 * theta - theta * c) * (inv3 * inv2),
        }
    }

    /// (a₁, a₂, a₃), as [`super::exp_coefficients`] gives them.
    #[inline(always)]
    pub fn exp(&self) -> (f64, f64, f64) {
        (self.a1, self.a2, self.a3)
    }
}

/// a₁, a₂, a₃, a₂′/θ and a₃′/θ side by side: each lane is [`series::evaluate`] of its series, bit for bit.
const PLANAR_STEP_SERIES: series::Packed<5> = series::Packed::new([
    &series::EXP[0],
    &series::EXP[1],
    &series::EXP[2],
    &series::EXP_DERIVATIVE[0],
    &series::EXP_DERIVATIVE[1],
]);

/// Room for the widest lane type in the per-lane arrays (their length cannot be `T::WIDTH` itself).
const MAX_WIDTH: usize = 8;

/// [`PlanarStepCoefficients`] in lanes: lane l holds the coefficients at lane l's angle, bit for bit.
#[derive(Debug, Clone, Copy)]
pub(crate) struct PlanarStepLanes<T> {
    pub a1: T,
    pub a2: T,
    pub a3: T,
    pub da2: T,
    pub da3: T,
}

impl<T: Lane> PlanarStepLanes<T> {
    /// The coefficients at θ ≥ 0 in every lane: the series in every lane when every angle is below
    /// [`SMALL_ANGLE_RAD`] (the common case, which vectorizes), each lane's own branch otherwise.
    #[inline(always)]
    pub fn new(theta: T) -> Self {
        if theta.all_below(SMALL_ANGLE_RAD) {
            let t = theta * theta;
            // Room for the widest lane type, as in `lane_by_lane`.
            let mut c = [[0.0; 5]; MAX_WIDTH];
            for (l, c) in c.iter_mut().enumerate().take(T::WIDTH) {
                *c = PLANAR_STEP_SERIES.evaluate(t.lane(l));
            }
            Self {
                a1: T::from_fn(|l| c[l][0]),
                a2: T::from_fn(|l| c[l][1]),
                a3: T::from_fn(|l| c[l][2]),
                da2: T::from_fn(|l| c[l][3]),
                da3: T::from_fn(|l| c[l][4]),
            }
        } else {
            Self::lane_by_lane(theta)
        }
    }

    #[inline(never)]
    fn lane_by_lane(theta: T) -> Self {
        assert!(T::WIDTH <= MAX_WIDTH);
        let mut c = [PlanarStepCoefficients::series(0.0); MAX_WIDTH];
        for (l, c) in c.iter_mut().enumerate().take(T::WIDTH) {
            *c = PlanarStepCoefficients::new(theta.lane(l));
        }
        Self {
            a1: T::from_fn(|l| c[l].a1),
            a2: T::from_fn(|l| c[l].a2),
            a3: T::from_fn(|l| c[l].a3),
            da2: T::from_fn(|l| c[l].da2),
            da3: T::from_fn(|l| c[l].da3),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::StepCoefficients;

    fn rel(a: f64, b: f64) -> f64 {
        (a - b).abs() / b.abs()
    }

    #[test] // Series and closed forms agree where the closed forms are well conditioned, and at the switch.
    fn series_meet_the_closed_forms() {
        for &(theta, tol) in &[(0.5, 2e-12), (0.7, 5e-13), (0.999_999, 1e-13), (1.0, 1e-13)] {
            let (s, c) = (
                PlanarStepCoefficients::series(theta * theta),
                PlanarStepCoefficients::closed(theta),
            );
            for (a, b) in [
                (s.a1, c.a1),
                (s.a2, c.a2),
                (s.a3, c.a3),
                (s.da2, c.da2),
                (s.da3, c.da3),
            ] {
                assert!(rel(a, b) < tol, "θ = {theta}: series {a} closed {b}");
            }
        }
    }

    #[test] // a₂′/θ and a₃′/θ are the derivatives of a₂ and a₃ (central differences, both branches).
    fn derivative_coefficients_are_derivatives() {
        for &theta in &[0.05, 0.4, 0.95, 1.3, 2.5] {
            let e = 1e-5;
            let (p, m) = (
                PlanarStepCoefficients::new(theta + e),
                PlanarStepCoefficients::new(theta - e),
            );
            let here = PlanarStepCoefficients::new(theta);
            let fd2 = (p.a2 - m.a2) / (2.0 * e) / theta;
            let fd3 = (p.a3 - m.a3) / (2.0 * e) / theta;
            assert!(rel(fd2, here.da2) < 1e-8, "θ = {theta}: {fd2} vs {}", here.da2);
            assert!(rel(fd3, here.da3) < 1e-8, "θ = {theta}: {fd3} vs {}", here.da3);
        }
    }

    #[test] // Each lane is the scalar coefficients bit for bit, on the series and across the switch.
    fn lanes_are_the_scalar_coefficients() {
        for angles in [[0.3, 0.999], [1e-9, 0.0], [0.2, 1.0], [2.5, 0.7]] {
            let lanes = PlanarStepLanes::new(crate::math::F64x2::new(angles));
            for (l, &theta) in angles.iter().enumerate() {
                let s = PlanarStepCoefficients::new(theta);
                let got = [lanes.a1, lanes.a2, lanes.a3, lanes.da2, lanes.da3].map(|x| x.lane(l).to_bits());
                assert_eq!(
                    got,
                    [s.a1, s.a2, s.a3, s.da2, s.da3].map(f64::to_bits),
                    "θ = {theta}"
                );
            }
        }
    }

    // The same values as the 6-D step's coefficients (a₂′/θ = g₁ − 2f₃ − θ²g₃, a₃′/θ = g₂ − 2f₄ − θ²g₄): to
    // 1e-14 on the series (below 1 rad), to 1e-11 above, where the 6-D closed forms of g₄ lose ~1e-12.
    #[test]
    fn equal_to_the_6d_step_coefficients() {
        for &theta in &[0.0, 1e-3, 0.09, 0.11, 0.5, 0.99, 1.01, 2.0, 3.0] {
            let (p, q) = (PlanarStepCoefficients::new(theta), StepCoefficients::new(theta));
            let t2 = theta * theta;
            let da2 = q.g[0] - 2.0 * q.f[2] - t2 * q.g[2];
            let da3 = q.g[1] - 2.0 * q.f[3] - t2 * q.g[3];
            for (a, b) in [
                (p.a1, q.exp.0),
                (p.a2, q.exp.1),
                (p.a3, q.exp.2),
                (p.da2, da2),
                (p.da3, da3),
            ] {
                let tol = if theta < SMALL_ANGLE_RAD { 1e-14 } else { 1e-11 };
                assert!(rel(a, b) < tol, "θ = {theta}: {a} vs {b}");
            }
        }
    }
}
