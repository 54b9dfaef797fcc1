//! The tangent (dexp) operator T(Ω) = Σₙ ad_Ωⁿ/(n+1)! of se(3) and its time derivative
//! (`docs/model.md` §3), with continuous Taylor branches below
//! [`SMALL_ANGLE_RAD`](super::SMALL_ANGLE_RAD).

use super::exp::{exp_closed, exp_from_coefficients, k2_matrix};
use super::{ad, ad_apply, angular, linear, series, skew, Mat3, Mat6, Pose, Vec3, Vec6, SMALL_ANGLE_RAD};

/// f₁..f₄ of T = I + f₁ ad + f₂ ad² + f₃ ad³ + f₄ ad⁴.
#[inline]
fn f_coefficients(theta: f64) -> [f64; 4] {
    if theta < SMALL_ANGLE_RAD {
        f_series(theta * theta)
    } else {
        let (s, c) = theta.sin_cos();
        f_closed(theta, s, c)
    }
}

#[inline]
fn f_series(t2: f64) -> [f64; 4] {
    let c = &series::F;
    [
        series::evaluate(&c[0], t2),
        series::evaluate(&c[1], t2),
        series::evaluate(&c[2], t2),
        series::evaluate(&c[3], t2),
    ]
}

#[inline]
fn f_closed(theta: f64, s: f64, c: f64) -> [f64; 4] {
    // Powers of 1/θ by products from one division (shared with exp_closed and g_closed once inlined).
    let inv = 1.0 / theta;
    let h2 = 0.5 * inv * inv;
    let h3 = h2 * inv;
    [
        (4.0 - 4.0 * c - theta * s) * h2,
        (4.0 * theta - 5.0 * s + theta * c) * h3,
        (2.0 - 2.0 * c - theta * s) * (h2 * inv * inv),
        (2.0 * theta - 3.0 * s + theta * c) * (h3 * inv * inv),
    ]
}

/// gₙ = f′ₙ(θ)/θ, so that d fₙ/dt = gₙ (k · k̇).
#[inline]
fn g_coefficients(theta: f64) -> [f64; 4] {
    if theta < SMALL_ANGLE_RAD {
        g_series(theta * theta)
    } else {
        let (s, c) = theta.sin_cos();
        g_closed(theta, s, c)
    }
}

#[inline]
fn g_series(t2: f64) -> [f64; 4] {
    let c = &series::G;
    [
        series::evaluate(&c[0], t2),
        series::evaluate(&c[1], t2),
        series::evaluate(&c[2], t2),
        series::evaluate(&c[3], t2),
    ]
}

#[inline]
fn g_closed(theta: f64, s: f64, c: f64) -> [f64; 4] {
    let t2 = theta * theta;
    let n1 = -8.0 + (8.0 - t2) * c + 5.0 * theta * s;
    let n2 = -8.0 * theta + (15.0 - t2) * s - 7.0 * theta * c;
    let inv = 1.0 / theta;
    let inv2 = inv * inv;
    let h4 = 0.5 * inv2 * inv2;
    let h5 = h4 * inv;
    [n1 * h4, n2 * h5, n1 * (h4 * inv2), n2 * (h5 * inv2)]
}

/// Every coefficient one Magnus step needs at rotation angle θ, from one sin/cos: the exponential's
/// (a₁, a₂, a₃), T's f₁..f₄ and Ṫ's g₁..g₄ (each as its own function computes it).
#[derive(Debug, Clone, Copy)]
pub struct StepCoefficients {
    /// a₁ = sin θ/θ, a₂ = (1 − cos θ)/θ², a₃ = (θ − sin θ)/θ³.
    pub exp: (f64, f64, f64),
    /// f₁..f₄ of T.
    pub f: [f64; 4],
    /// g₁..g₄ = f′ₙ/θ.
    pub g: [f64; 4],
}

impl StepCoefficients {
    /// The coefficients at θ ≥ 0 (Taylor branches below [`SMALL_ANGLE_RAD`]).
    #[inline(always)]
    pub fn new(theta: f64) -> Self {
        if theta < SMALL_ANGLE_RAD {
            // The eleven series side by side: a₁..a₃, f₁..f₄, g₁..g₄ (the values of exp_series, f_series
            // and g_series, bit for bit).
            const STEP_SERIES: series::Packed<11> = series::Packed::new([
                &series::EXP[0],
                &series::EXP[1],
                &series::EXP[2],
                &series::F[0],
                &series::F[1],
                &series::F[2],
                &series::F[3],
                &series::G[0],
                &series::G[1],
                &series::G[2],
                &series::G[3],
            ]);
            let v = STEP_SERIES.evaluate(theta * theta);
            Self {
                exp: (v[0], v[1], v[2]),
                f: [v[3], v[4], v[5], v[6]],
                g: [v[7], v[8], v[9], v[10]],
            }
        } else {
            let (s, c) = theta.sin_cos();
            Self {
                exp: exp_closed(theta, s, c),
                f: f_closed(theta, s, c),
                g: g_closed(theta, s, c),
            }
        }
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

/// One Magnus step Ω = [k; p] (with rate Ω̇) of the kinematic pass, prepared once per interval: the step
/// exp(Ω), T(Ω) as its two 3×3 blocks for the n Jacobian columns, T Ω̇ and Ṫ Ω̇.
///
/// ad_Ωⁿ = [[Kⁿ, 0], [Cₙ, Kⁿ]] with K = k̃, C₁ = p̃, Cₙ₊₁ = Cₙ K + Kⁿ p̃. With θ² = k·k, c = k·p and the
/// identities K² = k kᵀ − θ² I, K³ = −θ² K, C₂ = S := k pᵀ + p kᵀ − 2c I, C₃ = −θ² p̃ − 2c K and
/// C₄ = −θ² S − 2c K², T = [[A, 0], [C, A]] takes the closed forms A = I + α K + β K² and
/// C = α p̃ + β S − 2c (f₃ K + f₄ K²), α = f₁ − θ² f₃, β = f₂ − θ² f₄ (no 3×3 products). The same
/// identities give ad_Ω³ = −θ² ad_Ω − 2c [[0, 0], [K, 0]] and ad_Ω⁴ = −θ² ad_Ω² − 2c [[0, 0], [K², 0]],
/// so only two powers of ad_Ω are applied to Ω̇.
#[derive(Debug, Clone, Copy)]
pub struct MagnusStep {
    /// exp(Ω).
    pub pose: Pose,
    /// T(Ω) Ω̇.
    pub t_omega_dot: Vec6,
    /// Ṫ(Ω, Ω̇) Ω̇.
    pub tdot_omega_dot: Vec6,
    /// T's diagonal blocks A (T = [[A, 0], [C, A]]).
    pub(crate) a: Mat3,
    /// T's lower-left block C.
    pub(crate) c: Mat3,
}

/// (0; v): a purely linear 6-vector.
#[inline(always)]
fn linear_only(v: &Vec3) -> Vec6 {
    Vec6::new(0.0, 0.0, 0.0, v.x, v.y, v.z)
}

impl MagnusStep {
    /// Prepares the step Ω with rate Ω̇.
    #[inline(always)]
    pub fn new(omega: &Vec6, omega_dot: &Vec6) -> Self {
        let k = angular(omega);
        let p = linear(omega);
        let kd = angular(omega_dot);
        let theta = k.norm();
        let co = StepCoefficients::new(theta);
        let f = co.f;
        let kk = k.dot(&kd);
        let t2 = theta * theta;
        let c = k.dot(&p);
        let kt = skew(&k);
        let k2 = k2_matrix(&k);
        let kp = k * p.transpose();
        let s = kp + kp.transpose() - Mat3::from_diagonal_element(2.0 * c);
        let alpha = f[0] - t2 * f[2];
        let beta = f[1] - t2 * f[3];
        let a = Mat3::identity() + kt * alpha + k2 * beta;
        let cm = skew(&p) * alpha + s * beta - (kt * f[2] + k2 * f[3]) * (2.0 * c);
        // uₘ = ad_Ωᵐ Ω̇ and wₘ = ad_Ω̇ uₘ (w₀ = ad_Ω̇ Ω̇ = 0): T Ω̇ = Ω̇ + Σ fₘ uₘ and
        // Ṫ Ω̇ = Σ gₘ (k·k̇) uₘ + f₂ w₁ + f₃ w₂ + f₄ w₃ + ad_Ω (f₃ w₁ + f₄ w₂ + ad_Ω (f₄ w₁)).
        let u1 = ad_apply(omega, omega_dot);
        let u2 = ad_apply(omega, &u1);
        let (u1k, u2k) = (angular(&u1), angular(&u2));
        let u3 = u1 * -t2 - linear_only(&u1k) * (2.0 * c);
        let u4 = u2 * -t2 - linear_only(&u2k) * (2.0 * c);
        let w1 = ad_apply(omega_dot, &u1);
        let w2 = ad_apply(omega_dot, &u2);
        let w3 = w1 * -t2 - linear_only(&kd.cross(&u1k)) * (2.0 * c);
        let g = co.g;
        let inner = w1 * f[2] + w2 * f[3] + ad_apply(omega, &(w1 * f[3]));
        let tdot_omega_dot = u1 * (g[0] * kk)
            + u2 * (g[1] * kk)
            + u3 * (g[2] * kk)
            + u4 * (g[3] * kk)
            + w1 * f[1]
            + w2 * f[2]
            + w3 * f[3]
            + ad_apply(omega, &inner);
        Self {
            pose: exp_from_coefficients(&k, &p, co.exp),
            t_omega_dot: omega_dot + u1 * f[0] + u2 * f[1] + u3 * f[2] + u4 * f[3],
            tdot_omega_dot,
            a,
            c: cm,
        }
    }

    /// T(Ω) v = [A v_ang; C v_ang + A v_lin].
    #[inline(always)]
    pub fn tangent_apply(&self, v: &Vec6) -> Vec6 {
        let w = angular(v);
        super::join(&(self.a * w), &(self.c * w + self.a * linear(v)))
    }
}
