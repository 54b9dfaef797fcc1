//! The five coefficients an SE(2) Magnus step needs at rotation angle θ: the exponential's
//! a₁ = sin θ/θ, a₂ = (1 − cos θ)/θ², a₃ = (θ − sin θ)/θ³ and the derivatives a₂′/θ, a₃′/θ (Ṫ's θ̇ terms).
//!
//! Below [`SERIES_ANGLE_RAD`] they are Taylor series in θ² (no sin/cos, no division, no branch at the
//! angles a rod actually bends through); above it, closed forms from one sin/cos.

/// Angle below which the series are used (rad). With ten terms they are exact to ~1e-17 relative there,
/// where the closed forms lose up to ~1e-13 (a₃′/θ) to cancellation; at the switch the two agree to
/// 1e-13 (tested).
pub const SERIES_ANGLE_RAD: f64 = 1.0;

/// Terms of each series (powers θ⁰ … θ¹⁸).
const TERMS: usize = 10;

/// (−1)ᵏ m(k) / (2k + o)! for k < TERMS: the Taylor coefficients in θ² of the five functions.
const fn coefficients(offset: u64, derivative: bool) -> [f64; TERMS] {
    let mut c = [0.0; TERMS];
    let mut k = 0;
    while k < TERMS {
        // m = k + 1 and the series shifted by one for the derivative forms: a′(θ)/θ = 2 da/d(θ²).
        let (index, factor) = if derivative {
            (k + 1, 2.0 * (k + 1) as f64)
        } else {
            (k, 1.0)
        };
        let mut factorial = 1.0;
        let mut i = 2;
        while i <= 2 * index as u64 + offset {
            factorial *= i as f64;
            i += 1;
        }
        let sign = if index % 2 == 0 { 1.0 } else { -1.0 };
        c[k] = sign * factor / factorial;
        k += 1;
    }
    c
}

const A1: [f64; TERMS] = coefficients(1, false);
const A2: [f64; TERMS] = coefficients(2, false);
const A3: [f64; TERMS] = coefficients(3, false);
const DA2: [f64; TERMS] = coefficients(2, true);
const DA3: [f64; TERMS] = coefficients(3, true);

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

/// Σ cₖ tᵏ by Estrin's scheme: pairs first, so the dependent chain is four products long (Horner's is ten).
#[inline(always)]
fn estrin(c: &[f64; TERMS], t: f64) -> f64 {
    let (t2, t4) = (t * t, t * t * t * t);
    let pair = |k: usize| c[k] + c[k + 1] * t;
    let low = (pair(0) + pair(2) * t2) + (pair(4) + pair(6) * t2) * t4;
    low + pair(8) * (t4 * t4)
}

impl PlanarStepCoefficients {
    /// The coefficients at θ ≥ 0.
    #[inline(always)]
    pub fn new(theta: f64) -> Self {
        if theta < SERIES_ANGLE_RAD {
            Self::series(theta * theta)
        } else {
            Self::closed(theta)
        }
    }

    /// The Taylor branch at t = θ².
    #[inline(always)]
    pub fn series(t: f64) -> Self {
        Self {
            a1: estrin(&A1, t),
            a2: estrin(&A2, t),
            a3: estrin(&A3, t),
            da2: estrin(&DA2, t),
            da3: estrin(&DA3, t),
        }
    }

    /// The closed branch (θ > 0).
    #[inline(never)]
    pub fn closed(theta: f64) -> Self {
        let (s, c) = theta.sin_cos();
        let inv = 1.0 / theta;
        let inv2 = inv * inv;
        let inv3 = inv2 * inv;
        Self {
            a1: s * inv,
            a2: (1.0 - c) * inv2,
            a3: (theta - s) * inv3,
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::StepCoefficients;

    fn rel(a: f64, b: f64) -> f64 {
        (a - b).abs() / b.abs()
    }

    #[test] // The series' first coefficients are the known ones (1, −1/6; 1/2, −1/24; 1/6; −1/12; −1/60).
    fn series_coefficients_are_the_taylor_ones() {
        assert_eq!(A1[0], 1.0);
        assert_eq!(A1[1], -1.0 / 6.0);
        assert_eq!(A2[0], 0.5);
        assert_eq!(A2[1], -1.0 / 24.0);
        assert_eq!(A3[0], 1.0 / 6.0);
        assert_eq!(DA2[0], -1.0 / 12.0);
        assert_eq!(DA3[0], -1.0 / 60.0);
        assert_eq!(DA3[1], 4.0 / 5040.0);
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

    // The same values as the 6-D step's coefficients (a₂′/θ = g₁ − 2f₃ − θ²g₃, a₃′/θ = g₂ − 2f₄ − θ²g₄), to
    // 1e-10: just above their series switch (0.1) the 6-D closed forms lose ~1e-11 to cancellation.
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
                assert!(rel(a, b) < 1e-10, "θ = {theta}: {a} vs {b}");
            }
        }
    }
}
