//! The tangent (dexp) operator T(Ω) = Σₙ ad_Ωⁿ/(n+1)! of se(3) and its time derivative
//! (`docs/model.md` §3), with continuous Taylor branches below
//! [`SMALL_ANGLE_RAD`](super::SMALL_ANGLE_RAD).

use super::exp::series;
use super::{ad, angular, Mat6, Vec6, SMALL_ANGLE_RAD};

// Taylor coefficients in powers of θ² (θ⁰ … θ¹⁰) of f₁..f₄ and of gₙ = f′ₙ(θ)/θ, from sympy.
const F: [[f64; 6]; 4] = [
    [
        0.5,
        0.0,
        -1.0 / 720.0,
        1.0 / 20160.0,
        -1.0 / 1209600.0,
        1.0 / 119750400.0,
    ],
    [
        1.0 / 6.0,
        0.0,
        -1.0 / 5040.0,
        1.0 / 181440.0,
        -1.0 / 13305600.0,
        1.0 / 1556755200.0,
    ],
    [
        1.0 / 24.0,
        -1.0 / 360.0,
        1.0 / 13440.0,
        -1.0 / 907200.0,
        1.0 / 95800320.0,
        -1.0 / 14529715200.0,
    ],
    [
        1.0 / 120.0,
        -1.0 / 2520.0,
        1.0 / 120960.0,
        -1.0 / 9979200.0,
        1.0 / 1245404160.0,
        -1.0 / 217945728000.0,
    ],
];
const G: [[f64; 6]; 4] = [
    [
        0.0,
        -1.0 / 180.0,
        1.0 / 3360.0,
        -1.0 / 151200.0,
        1.0 / 11975040.0,
        -1.0 / 1452971520.0,
    ],
    [
        0.0,
        -1.0 / 1260.0,
        1.0 / 30240.0,
        -1.0 / 1663200.0,
        1.0 / 155675520.0,
        -1.0 / 21794572800.0,
    ],
    [
        -1.0 / 180.0,
        1.0 / 3360.0,
        -1.0 / 151200.0,
        1.0 / 11975040.0,
        -1.0 / 1452971520.0,
        1.0 / 249080832000.0,
    ],
    [
        -1.0 / 1260.0,
        1.0 / 30240.0,
        -1.0 / 1663200.0,
        1.0 / 155675520.0,
        -1.0 / 21794572800.0,
        1.0 / 4234374144000.0,
    ],
];

/// f₁..f₄ of T = I + f₁ ad + f₂ ad² + f₃ ad³ + f₄ ad⁴.
#[inline]
fn f_coefficients(theta: f64) -> [f64; 4] {
    if theta < SMALL_ANGLE_RAD {
        let t2 = theta * theta;
        [
            series(&F[0], t2),
            series(&F[1], t2),
            series(&F[2], t2),
            series(&F[3], t2),
        ]
    } else {
        let (s, c) = theta.sin_cos();
        let t2 = theta * theta;
        let t3 = t2 * theta;
        [
            (4.0 - 4.0 * c - theta * s) / (2.0 * t2),
            (4.0 * theta - 5.0 * s + theta * c) / (2.0 * t3),
            (2.0 - 2.0 * c - theta * s) / (2.0 * t2 * t2),
            (2.0 * theta - 3.0 * s + theta * c) / (2.0 * t2 * t3),
        ]
    }
}

/// gₙ = f′ₙ(θ)/θ, so that d fₙ/dt = gₙ (k · k̇).
#[inline]
fn g_coefficients(theta: f64) -> [f64; 4] {
    if theta < SMALL_ANGLE_RAD {
        let t2 = theta * theta;
        [
            series(&G[0], t2),
            series(&G[1], t2),
            series(&G[2], t2),
            series(&G[3], t2),
        ]
    } else {
        let (s, c) = theta.sin_cos();
        let t2 = theta * theta;
        let t3 = t2 * theta;
        let n1 = -8.0 + (8.0 - t2) * c + 5.0 * theta * s;
        let n2 = -8.0 * theta + (15.0 - t2) * s - 7.0 * theta * c;
        [
            n1 / (2.0 * t3 * theta),
            n2 / (2.0 * t3 * t2),
            n1 / (2.0 * t3 * t3),
            n2 / (2.0 * t3 * t3 * theta),
        ]
    }
}

/// The tangent operator T(Ω) = Σₙ ad_Ωⁿ/(n+1)!, so that a body-frame variation of exp(Ω) is T(−Ω) δΩ
/// and, with A = Ad_{exp(Ω)⁻¹}, A T(Ω) = T(−Ω).
pub fn tangent(omega: &Vec6) -> Mat6 {
    let f = f_coefficients(angular(omega).norm());
    let a = ad(omega);
    let a2 = a * a;
    let a3 = a2 * a;
    let a4 = a3 * a;
    Mat6::identity() + a * f[0] + a2 * f[1] + a3 * f[2] + a4 * f[3]
}

/// T(Ω) and its time derivative Ṫ for Ω̇ = `omega_dot`:
/// Ṫ = Σₙ [f′ₙ(θ) θ̇ adⁿ + fₙ d(adⁿ)/dt], θ̇ = k·k̇/θ, d(ad)/dt = ad_{Ω̇}.
pub fn tangent_and_derivative(omega: &Vec6, omega_dot: &Vec6) -> (Mat6, Mat6) {
    let k = angular(omega);
    let kdot = angular(omega_dot);
    let theta = k.norm();
    let f = f_coefficients(theta);
    let g = g_coefficients(theta);
    let kk = k.dot(&kdot);
    let a = ad(omega);
    let ad_ = ad(omega_dot);
    let a2 = a * a;
    let a3 = a2 * a;
    let a4 = a3 * a;
    let d1 = ad_;
    let d2 = d1 * a + a * ad_;
    let d3 = d2 * a + a2 * ad_;
    let d4 = d3 * a + a3 * ad_;
    let t = Mat6::identity() + a * f[0] + a2 * f[1] + a3 * f[2] + a4 * f[3];
    let tdot =
        (a * g[0] + a2 * g[1] + a3 * g[2] + a4 * g[3]) * kk + d1 * f[0] + d2 * f[1] + d3 * f[2] + d4 * f[3];
    (t, tdot)
}

/// T(Ω) and Ṫ(Ω, Ω̇) prepared for applying to vectors without forming 6×6 matrices (the hot path of the
/// kinematic pass needs T·Zⱼ for each basis column and Ṫ·Ω̇ only).
#[derive(Debug, Clone, Copy)]
pub struct TangentOps {
    omega: Vec6,
    omega_dot: Vec6,
    f: [f64; 4],
    /// gₙ · (k·k̇), the θ̇ terms of Ṫ.
    gk: [f64; 4],
}

impl TangentOps {
    /// Prepares T(Ω) and Ṫ for Ω̇ = `omega_dot`.
    #[inline]
    pub fn new(omega: &Vec6, omega_dot: &Vec6) -> Self {
        let k = angular(omega);
        let theta = k.norm();
        let kk = k.dot(&angular(omega_dot));
        let g = g_coefficients(theta);
        Self {
            omega: *omega,
            omega_dot: *omega_dot,
            f: f_coefficients(theta),
            gk: [g[0] * kk, g[1] * kk, g[2] * kk, g[3] * kk],
        }
    }

    /// T(Ω) v.
    #[inline]
    pub fn apply(&self, v: &Vec6) -> Vec6 {
        let a1 = super::ad_apply(&self.omega, v);
        let a2 = super::ad_apply(&self.omega, &a1);
        let a3 = super::ad_apply(&self.omega, &a2);
        let a4 = super::ad_apply(&self.omega, &a3);
        v + a1 * self.f[0] + a2 * self.f[1] + a3 * self.f[2] + a4 * self.f[3]
    }

    /// Ṫ v, with d(adⁿ)/dt v = Σᵢ adⁱ ad_{Ω̇} ad^{n−1−i} v.
    #[inline]
    pub fn apply_dot(&self, v: &Vec6) -> Vec6 {
        let o = &self.omega;
        let od = &self.omega_dot;
        let mut u = [*v; 4]; // u[j] = adʲ v
        for j in 1..4 {
            u[j] = super::ad_apply(o, &u[j - 1]);
        }
        let u4 = super::ad_apply(o, &u[3]);
        let mut out = (u[1] * self.gk[0]) + (u[2] * self.gk[1]) + (u[3] * self.gk[2]) + (u4 * self.gk[3]);
        // w[m] = ad_{Ω̇} adᵐ v; d_n v = Σ_{i<n} adⁱ w[n−1−i].
        let w = [
            super::ad_apply(od, &u[0]),
            super::ad_apply(od, &u[1]),
            super::ad_apply(od, &u[2]),
            super::ad_apply(od, &u[3]),
        ];
        for n in 1..=4 {
            let mut dn = Vec6::zeros();
            for i in 0..n {
                let mut x = w[n - 1 - i];
                for _ in 0..i {
                    x = super::ad_apply(o, &x);
                }
                dn += x;
            }
            out += dn * self.f[n - 1];
        }
        out
    }
}
