//! Test problems with known answers for the integrator tests (diffsol's "ship each problem with its
//! answer" pattern): uncoupled and rotated linear modes, a forcing step, a pendulum, a failing system.

use crate::system::{SecondOrderSystem, SystemError};

/// Exact solution of one mode `p̈ + c ṗ + k p = 0` from `(p0, v0)` after time `t`: `(p, ṗ)`.
///
/// Underdamped: `p = e^{−αt}(A cos βt + B sin βt)`, `α = c/2`, `β = √(k − α²)`, `A = p0`,
/// `B = (v0 + α p0)/β`. Overdamped (or `k = 0`): `p = C₁e^{r₁t} + C₂e^{r₂t}`, `r = −α ± √(α² − k)`,
/// `C₁ = (v0 − r₂ p0)/(r₁ − r₂)`, `C₂ = p0 − C₁`. (Critical damping is not used by the tests.)
pub fn mode_exact(k: f64, c: f64, p0: f64, v0: f64, t: f64) -> (f64, f64) {
    let alpha = 0.5 * c;
    let disc = alpha * alpha - k;
    if disc < 0.0 {
        let beta = (-disc).sqrt();
        let (a, b) = (p0, (v0 + alpha * p0) / beta);
        let (s, co) = (beta * t).sin_cos();
        let e = (-alpha * t).exp();
        (
            e * (a * co + b * s),
            e * ((-alpha * a + beta * b) * co + (-alpha * b - beta * a) * s),
        )
    } else {
        let sq = disc.sqrt();
        let (r1, r2) = (-alpha + sq, -alpha - sq);
        let c1 = (v0 - r2 * p0) / (r1 - r2);
        let c2 = p0 - c1;
        let (e1, e2) = ((r1 * t).exp(), (r2 * t).exp());
        (c1 * e1 + c2 * e2, r1 * c1 * e1 + r2 * c2 * e2)
    }
}

/// `q = R p` with `R` the 2-D rotation by `theta` (for `n = 2`) or the identity (`n = 1`), and modes `p`
/// with stiffness `k_i`, damping `c_i`, unit mass: `q̈ = −K q − D q̇ + f(t)`, `K = R diag(k) Rᵀ`,
/// `D = R diag(c) Rᵀ`, `f = R diag(k) p_eq` for `t ≥ t_step` (else 0), i.e. the force moves the mode
/// equilibria from 0 to `p_eq` at `t_step`.
#[derive(Debug, Clone)]
pub struct LinearModes {
    pub k: Vec<f64>,
    pub c: Vec<f64>,
    pub theta: f64,
    pub t_step: f64,
    pub p_eq: Vec<f64>,
    /// Whether `breakpoints()` reports `t_step`.
    pub declare_breakpoint: bool,
    kq: Vec<f64>,
    dq: Vec<f64>,
    p: Vec<f64>,
}

impl LinearModes {
    pub fn new(k: &[f64], c: &[f64], theta: f64) -> Self {
        let n = k.len();
        Self {
            k: k.to_vec(),
            c: c.to_vec(),
            theta,
            t_step: f64::INFINITY,
            p_eq: vec![0.0; n],
            declare_breakpoint: false,
            kq: vec![0.0; n * n],
            dq: vec![0.0; n * n],
            p: vec![0.0; n],
        }
        .assembled()
    }

    /// The same modes with a forcing step at `t_step` (declared as a breakpoint).
    pub fn with_step(mut self, t_step: f64, p_eq: &[f64]) -> Self {
        self.t_step = t_step;
        self.p_eq = p_eq.to_vec();
        self.declare_breakpoint = true;
        self
    }

    fn rot(&self) -> [[f64; 2]; 2] {
        let (s, c) = self.theta.sin_cos();
        [[c, -s], [s, c]]
    }

    fn assembled(mut self) -> Self {
        let n = self.k.len();
        if n == 1 {
            self.kq[0] = self.k[0];
            self.dq[0] = self.c[0];
        } else {
            let r = self.rot();
            for i in 0..2 {
                for j in 0..2 {
                    self.kq[i * 2 + j] = (0..2).map(|m| r[i][m] * self.k[m] * r[j][m]).sum();
                    self.dq[i * 2 + j] = (0..2).map(|m| r[i][m] * self.c[m] * r[j][m]).sum();
                }
            }
        }
        self
    }

    fn q_to_modes(&self, q: &[f64]) -> Vec<f64> {
        if q.len() == 1 {
            return q.to_vec();
        }
        let r = self.rot();
        vec![r[0][0] * q[0] + r[1][0] * q[1], r[0][1] * q[0] + r[1][1] * q[1]]
    }

    fn modes_to_q(&self, p: &[f64]) -> Vec<f64> {
        if p.len() == 1 {
            return p.to_vec();
        }
        let r = self.rot();
        vec![r[0][0] * p[0] + r[0][1] * p[1], r[1][0] * p[0] + r[1][1] * p[1]]
    }

    /// Exact `(q(t), q̇(t))` from `(q0, q̇0)` at `t = 0`.
    pub fn exact(&self, q0: &[f64], v0: &[f64], t: f64) -> (Vec<f64>, Vec<f64>) {
        let (p0, w0) = (self.q_to_modes(q0), self.q_to_modes(v0));
        let mut p = vec![0.0; p0.len()];
        let mut w = vec![0.0; p0.len()];
        for i in 0..p0.len() {
            let (k, c) = (self.k[i], self.c[i]);
            let (mut pi, mut wi) = mode_exact(k, c, p0[i], w0[i], t.min(self.t_step));
            if t > self.t_step {
                let (dp, dw) = mode_exact(k, c, pi - self.p_eq[i], wi, t - self.t_step);
                pi = dp + self.p_eq[i];
                wi = dw;
            }
            p[i] = pi;
            w[i] = wi;
        }
        (self.modes_to_q(&p), self.modes_to_q(&w))
    }
}

impl SecondOrderSystem for LinearModes {
    fn dof(&self) -> usize {
        self.k.len()
    }

    fn acceleration(&mut self, t: f64, q: &[f64], qd: &[f64], qdd: &mut [f64]) -> Result<(), SystemError> {
        let n = self.k.len();
        // Forcing in mode space: f_p = k p_eq after the step.
        for i in 0..n {
            self.p[i] = if t >= self.t_step {
                self.k[i] * self.p_eq[i]
            } else {
                0.0
            };
        }
        let f0 = if n == 1 {
            [self.p[0], 0.0]
        } else {
            let r = self.rot();
            [
                r[0][0] * self.p[0] + r[0][1] * self.p[1],
                r[1][0] * self.p[0] + r[1][1] * self.p[1],
            ]
        };
        for i in 0..n {
            let mut a = f0[i];
            for j in 0..n {
                a -= self.kq[i * n + j] * q[j] + self.dq[i * n + j] * qd[j];
            }
            qdd[i] = a;
        }
        Ok(())
    }

    fn iteration_matrices(&self, m: &mut [f64], k: &mut [f64], d: &mut [f64]) {
        let n = self.k.len();
        m.fill(0.0);
        for i in 0..n {
            m[i * n + i] = 1.0;
        }
        k.copy_from_slice(&self.kq);
        d.copy_from_slice(&self.dq);
    }

    fn breakpoints(&self) -> Vec<f64> {
        if self.declare_breakpoint && self.t_step.is_finite() {
            vec![self.t_step]
        } else {
            Vec::new()
        }
    }
}

/// A damped pendulum `q̈ = −(g/l) sin q − c q̇` whose iteration matrices are the constant linearisation at
/// `q = 0` (`K = g/l`, `D = c`): a nonlinear system with an approximate Newton matrix.
#[derive(Debug, Clone)]
pub struct Pendulum {
    pub g_over_l: f64,
    pub c: f64,
}

impl SecondOrderSystem for Pendulum {
    fn dof(&self) -> usize {
        1
    }

    fn acceleration(&mut self, _t: f64, q: &[f64], qd: &[f64], qdd: &mut [f64]) -> Result<(), SystemError> {
        qdd[0] = -self.g_over_l * q[0].sin() - self.c * qd[0];
        Ok(())
    }

    fn iteration_matrices(&self, m: &mut [f64], k: &mut [f64], d: &mut [f64]) {
        m[0] = 1.0;
        k[0] = self.g_over_l;
        d[0] = self.c;
    }
}

/// How [`FailingAfter`] fails.
#[derive(Debug, Clone, Copy)]
pub enum FailMode {
    /// Returns `Ok` with NaN accelerations.
    NanValues,
    /// Returns `Err(SystemError::NonFinite)`.
    Error,
}

/// Wraps a system and fails every evaluation at `t ≥ t_fail`.
#[derive(Debug, Clone)]
pub struct FailingAfter<S> {
    pub inner: S,
    pub t_fail: f64,
    pub mode: FailMode,
}

impl<S: SecondOrderSystem> SecondOrderSystem for FailingAfter<S> {
    fn dof(&self) -> usize {
        self.inner.dof()
    }

    fn acceleration(&mut self, t: f64, q: &[f64], qd: &[f64], qdd: &mut [f64]) -> Result<(), SystemError> {
        self.inner.acceleration(t, q, qd, qdd)?;
        if t >= self.t_fail {
            match self.mode {
                FailMode::NanValues => qdd.fill(f64::NAN),
                FailMode::Error => {
                    return Err(SystemError::NonFinite {
                        what: "test acceleration",
                    })
                }
            }
        }
        Ok(())
    }

    fn iteration_matrices(&self, m: &mut [f64], k: &mut [f64], d: &mut [f64]) {
        self.inner.iteration_matrices(m, k, d)
    }
}

/// Wraps a system and claims that its first `leading` coordinates are decoupled
/// ([`SecondOrderSystem::decoupled_leading`]), truly or not.
#[derive(Debug, Clone)]
pub struct ClaimingLeading<S> {
    pub inner: S,
    pub leading: usize,
}

impl<S: SecondOrderSystem> SecondOrderSystem for ClaimingLeading<S> {
    fn dof(&self) -> usize {
        self.inner.dof()
    }

    fn acceleration(&mut self, t: f64, q: &[f64], qd: &[f64], qdd: &mut [f64]) -> Result<(), SystemError> {
        self.inner.acceleration(t, q, qd, qdd)
    }

    fn iteration_matrices(&self, m: &mut [f64], k: &mut [f64], d: &mut [f64]) {
        self.inner.iteration_matrices(m, k, d)
    }

    fn decoupled_leading(&self) -> usize {
        self.leading
    }
}

#[test] // Guards the reference itself: mode_exact satisfies p̈ + c ṗ + k p = 0 (central difference of ṗ,
        // h = 1e-5 → truncation ~1e-8 relative) in both regimes, and starts at (p0, v0).
fn mode_exact_solves_its_ode() {
    for (k, c) in [(39.5, 1.2), (1e4, 1e4), (0.0, 2.0)] {
        let (p0, v0) = (0.3, -0.7);
        assert_eq!(mode_exact(k, c, p0, v0, 0.0).0, p0);
        assert!((mode_exact(k, c, p0, v0, 0.0).1 - v0).abs() < 1e-12);
        let (t, h) = (0.37, 1e-5);
        let (p, v) = mode_exact(k, c, p0, v0, t);
        let acc = (mode_exact(k, c, p0, v0, t + h).1 - mode_exact(k, c, p0, v0, t - h).1) / (2.0 * h);
        let scale = (k * p).abs() + (c * v).abs() + acc.abs() + 1e-3;
        assert!((acc + c * v + k * p).abs() <= 1e-6 * scale, "k = {k}, c = {c}");
    }
}

/// A configuration-dependent mass, as a rod has: `M(q) q̈ = −k q − c q̇ + sin(3t)` with
/// `M(q) = 1 + q²` (1 dof, forcing smooth in t). The iteration matrices are `M` at the most recent
/// evaluation, constant `K = k` and `D = c` (the rod's pattern: constant elastic K and D).
#[derive(Debug, Clone)]
pub struct VariableMass {
    pub k: f64,
    pub c: f64,
    last_q: f64,
}

impl VariableMass {
    pub fn new(k: f64, c: f64) -> Self {
        Self { k, c, last_q: 0.0 }
    }
}

impl SecondOrderSystem for VariableMass {
    fn dof(&self) -> usize {
        1
    }

    fn acceleration(&mut self, t: f64, q: &[f64], qd: &[f64], qdd: &mut [f64]) -> Result<(), SystemError> {
        self.last_q = q[0];
        qdd[0] = (-self.k * q[0] - self.c * qd[0] + (3.0 * t).sin()) / (1.0 + q[0] * q[0]);
        Ok(())
    }

    fn iteration_matrices(&self, m: &mut [f64], k: &mut [f64], d: &mut [f64]) {
        m[0] = 1.0 + self.last_q * self.last_q;
        k[0] = self.k;
        d[0] = self.c;
    }
}
