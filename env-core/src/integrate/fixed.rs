//! The fixed-step implicit integrator for RL stepping (TR-BDF2, SDIRK2, Rosenbrock Euler).
//!
//! The system `q̈ = a(t, q, q̇)` is integrated as the first-order system `y = [q; v]`, `y′ = [v; a]`.
//! An implicit stage `Y = Ŷ + c F(Y)` (with `c = h·a_ii` and `Ŷ` its explicit part) is reduced to the
//! velocity: `Q = q̂ + c V` holds exactly, and the unknown `V` solves
//! `G(V) = V − v̂ − c a(t, q̂ + cV, V) = 0`. Since `∂a/∂q ≈ −M⁻¹K` and `∂a/∂q̇ ≈ −M⁻¹D`,
//! `M ∂G/∂V ≈ N = M + c D + c² K`, and a simplified Newton iteration is `N ΔV = −M G(V)`.
//! The stage derivative is then taken from the stage equation, `a_stage = (V − v̂)/c`, which costs no
//! evaluation (and is the consistent one when Newton is stopped after a fixed count).
//! The iterations start from the explicit guess `V = v̂ + c a_p`, or with [`Predictor::Linearized`] from that
//! guess corrected by one solve with `N` for the linear forces it ignores (the Rosenbrock stage).

use super::config::{ConfigError, Predictor, Scheme, StepperConfig, SDIRK2_GAMMA, TR_BDF2_GAMMA};
use super::error::{StepError, StepFailure};
use crate::linalg;
use crate::system::SecondOrderSystem;

/// Two step start times closer than this (relative, floor 1 s) are the same for FSAL: `t + h` and
/// `t0 + (k + 1)·h` differ by rounding only. The state itself must match bit for bit.
const FSAL_TIME_RTOL: f64 = 1e-12;

/// A breakpoint within this (relative, floor 1 s) of a step's end is on it: the step is not split.
const BREAKPOINT_RTOL: f64 = 1e-12;

/// Work done by one step (or summed over several).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct StepStats {
    /// Calls of [`SecondOrderSystem::acceleration`].
    pub rhs_evaluations: u32,
    /// LU factorizations of the Newton matrix.
    pub factorizations: u32,
    /// Simplified-Newton iterations (each one evaluation).
    pub newton_iterations: u32,
    /// Scheme steps taken (a step split at a breakpoint counts 2).
    pub steps: u32,
}

impl std::ops::AddAssign for StepStats {
    fn add_assign(&mut self, o: Self) {
        self.rhs_evaluations += o.rhs_evaluations;
        self.factorizations += o.factorizations;
        self.newton_iterations += o.newton_iterations;
        self.steps += o.steps;
    }
}

/// Fixed-step implicit stepper with a workspace sized at construction: [`step`](Self::step) does no
/// heap allocation (except when it builds a [`StepError`]).
///
/// FSAL: the end-of-step acceleration of one step is reused as the start-of-step acceleration of the next
/// only if the next step starts from bit-identical `(t, q, q̇)` and [`invalidate`](Self::invalidate) was
/// not called in between. Call `invalidate` whenever the system changes without the state changing (e.g.
/// a new action or tension is applied at a control step); a changed state is detected by itself.
#[derive(Debug, Clone)]
pub struct FixedStepper {
    config: StepperConfig,
    n: usize,
    m: Vec<f64>,
    k: Vec<f64>,
    d: Vec<f64>,
    newton: Vec<f64>,
    pivots: Vec<usize>,
    /// The leading block of the factorized Newton matrix ([`linalg::lu_factor_block`]; 0: dense).
    newton_leading: usize,
    q0: Vec<f64>,
    v0: Vec<f64>,
    a0: Vec<f64>,
    q_hat: Vec<f64>,
    v_hat: Vec<f64>,
    q_stage: Vec<f64>,
    v_stage: Vec<f64>,
    acc: Vec<f64>,
    work: Vec<f64>,
    v_prev: Vec<f64>,
    a_prev: Vec<f64>,
    q_start: Vec<f64>,
    v_start: Vec<f64>,
    breakpoints: Vec<f64>,
    fsal_valid: bool,
    fsal_t: f64,
    fsal_q: Vec<f64>,
    fsal_v: Vec<f64>,
    fsal_a: Vec<f64>,
    q_prev: Vec<f64>,
    guess_dq: Vec<f64>,
    guess_dv: Vec<f64>,
}

/// The point an implicit stage's guess is linearized about: its acceleration is the one the explicit guess
/// advances with.
#[derive(Debug, Clone, Copy)]
enum KnownPoint {
    /// The step's start `(q0, v0, a0)`.
    Start,
    /// The previous implicit stage `(q_prev, v_prev, a_prev)`.
    PreviousStage,
}

impl FixedStepper {
    /// A stepper for systems with `dof` coordinates.
    pub fn new(dof: usize, config: StepperConfig) -> Result<Self, ConfigError> {
        config.validate()?;
        let v = || vec![0.0; dof];
        let mat = || vec![0.0; dof * dof];
        Ok(Self {
            config,
            n: dof,
            m: mat(),
            k: mat(),
            d: mat(),
            newton: mat(),
            pivots: vec![0; dof],
            newton_leading: 0,
            q0: v(),
            v0: v(),
            a0: v(),
            q_hat: v(),
            v_hat: v(),
            q_stage: v(),
            v_stage: v(),
            acc: v(),
            work: v(),
            v_prev: v(),
            a_prev: v(),
            q_start: v(),
            v_start: v(),
            breakpoints: Vec::new(),
            fsal_valid: false,
            fsal_t: f64::NAN,
            fsal_q: v(),
            fsal_v: v(),
            fsal_a: v(),
            q_prev: v(),
            guess_dq: v(),
            guess_dv: v(),
        })
    }

    /// Number of coordinates this stepper was built for.
    pub fn dof(&self) -> usize {
        self.n
    }

    /// The configuration.
    pub fn config(&self) -> &StepperConfig {
        &self.config
    }

    /// Forgets the stored end-of-step acceleration, so that the next step evaluates it afresh.
    pub fn invalidate(&mut self) {
        self.fsal_valid = false;
    }

    /// The stored end-of-step acceleration the next step would reuse, if there is one, for a caller that
    /// knows exactly how a change of the system moves it (e.g. a new input through a known input matrix):
    /// adjusting it in place replaces [`invalidate`](Self::invalidate) and saves the fresh evaluation.
    /// It is still reused only if the next step starts from the state it was stored for.
    pub fn carried_acceleration_mut(&mut self) -> Option<&mut [f64]> {
        self.fsal_valid.then_some(self.fsal_a.as_mut_slice())
    }

    /// Sets the times (s) at which the system's forcing jumps (e.g. `sys.breakpoints()`, once per
    /// episode: this allocates). A step that reaches a breakpoint `b` evaluates its last stage at the
    /// left limit `b⁻` (the previous float) and the next step starts afresh at `b` (no FSAL across it);
    /// a step that straddles `b` is split at `b`. Without this a fixed step that ends on a jump samples
    /// the forcing after it, an `O(h)` error.
    pub fn set_breakpoints(&mut self, times: &[f64]) {
        self.breakpoints.clear();
        self.breakpoints
            .extend(times.iter().copied().filter(|b| b.is_finite()));
        self.breakpoints.sort_by(f64::total_cmp);
        self.breakpoints.dedup();
    }

    /// Advances `(q, q̇)` in place from `t` to `t + h` (s).
    ///
    /// On error `q` and `q̇` are restored to their values at `t`, and the error carries them too.
    pub fn step<S: SecondOrderSystem + ?Sized>(
        &mut self,
        sys: &mut S,
        t: f64,
        h: f64,
        q: &mut [f64],
        qd: &mut [f64],
    ) -> Result<StepStats, StepError> {
        if let Err(msg) = self.check_args(sys.dof(), t, h, q, qd) {
            return Err(StepError::new(t, q, qd, StepFailure::InvalidArgument(msg)));
        }
        self.q_start.copy_from_slice(q);
        self.v_start.copy_from_slice(qd);
        self.q0.copy_from_slice(q);
        self.v0.copy_from_slice(qd);
        let mut stats = StepStats::default();
        match self.advance(sys, t, h, &mut stats) {
            Ok(()) => {
                q.copy_from_slice(&self.q_stage);
                qd.copy_from_slice(&self.v_stage);
                Ok(stats)
            }
            Err(cause) => {
                self.fsal_valid = false;
                q.copy_from_slice(&self.q_start);
                qd.copy_from_slice(&self.v_start);
                Err(StepError::new(t, &self.q_start, &self.v_start, cause))
            }
        }
    }

    /// Advances one control period: `substeps` equal steps of `dt / substeps` from `t` (times computed as
    /// `t + j·h`). Pass `system_changed = true` when the system was changed since the last step without
    /// the state changing (a new action): the stored end-of-step acceleration is then not reused.
    ///
    /// On error `q`, `q̇` hold the state at the start of the failing substep, as does the error.
    pub fn step_period<S: SecondOrderSystem + ?Sized>(
        &mut self,
        sys: &mut S,
        t: f64,
        dt: f64,
        substeps: u32,
        system_changed: bool,
        q: &mut [f64],
        qd: &mut [f64],
    ) -> Result<StepStats, StepError> {
        if substeps == 0 {
            let msg = "substeps must be at least 1".to_string();
            return Err(StepError::new(t, q, qd, StepFailure::InvalidArgument(msg)));
        }
        if system_changed {
            self.invalidate();
        }
        let h = dt / f64::from(substeps);
        let mut stats = StepStats::default();
        for j in 0..substeps {
            stats += self.step(sys, t + f64::from(j) * h, h, q, qd)?;
        }
        Ok(stats)
    }

    /// From `(t, q0, v0)` to `t + h`, split at the first breakpoint inside (recursively).
    fn advance<S: SecondOrderSystem + ?Sized>(
        &mut self,
        sys: &mut S,
        t: f64,
        h: f64,
        stats: &mut StepStats,
    ) -> Result<(), StepFailure> {
        let t_end = t + h;
        let tol = BREAKPOINT_RTOL * t_end.abs().max(1.0);
        let jump = self
            .breakpoints
            .iter()
            .copied()
            .find(|&b| b > t + tol && b < t_end + tol);
        match jump {
            None => self.substep(sys, t, h, t_end, stats),
            Some(b) if b >= t_end - tol => {
                self.substep(sys, t, h, b.next_down(), stats)?;
                self.fsal_valid = false;
                Ok(())
            }
            Some(b) => {
                self.substep(sys, t, b - t, b.next_down(), stats)?;
                self.fsal_valid = false;
                self.q0.copy_from_slice(&self.q_stage);
                self.v0.copy_from_slice(&self.v_stage);
                self.advance(sys, b, t_end - b, stats)
            }
        }
    }

    /// One step of the scheme from `(t, q0, v0)`, result in `(q_stage, v_stage)`; stages at the end of the
    /// step are evaluated at `t_last` (`t + h`, or the left limit of a breakpoint).
    fn substep<S: SecondOrderSystem + ?Sized>(
        &mut self,
        sys: &mut S,
        t: f64,
        h: f64,
        t_last: f64,
        stats: &mut StepStats,
    ) -> Result<(), StepFailure> {
        stats.steps += 1;
        match self.config.scheme {
            Scheme::TrBdf2 => self.tr_bdf2(sys, t, h, t_last, stats)?,
            Scheme::Sdirk2 => self.sdirk2(sys, t, h, t_last, stats)?,
            Scheme::RosenbrockEuler => self.rosenbrock_euler(sys, t, h, stats)?,
        }
        self.check_finite_end()
    }

    fn check_args(&self, sys_dof: usize, t: f64, h: f64, q: &[f64], qd: &[f64]) -> Result<(), String> {
        if sys_dof != self.n {
            return Err(format!(
                "system has {sys_dof} dof, stepper was built for {}",
                self.n
            ));
        }
        if q.len() != self.n || qd.len() != self.n {
            return Err(format!(
                "q has length {}, q̇ has length {}, expected {}",
                q.len(),
                qd.len(),
                self.n
            ));
        }
        if !t.is_finite() {
            return Err(format!("time t = {t} is not finite"));
        }
        if !(h > 0.0 && h.is_finite()) {
            return Err(format!("step h = {h} s must be positive and finite"));
        }
        if let Some(i) = q.iter().chain(qd).position(|x| !x.is_finite()) {
            return Err(format!("initial state entry {i} is not finite"));
        }
        Ok(())
    }

    fn check_finite_end(&self) -> Result<(), StepFailure> {
        if self.q_stage.iter().chain(&self.v_stage).all(|x| x.is_finite()) {
            Ok(())
        } else {
            Err(StepFailure::NonFinite {
                what: "end-of-step state",
            })
        }
    }

    /// `acc = a(t, q, v)`, counted and checked for finiteness.
    fn eval<S: SecondOrderSystem + ?Sized>(
        sys: &mut S,
        t: f64,
        q: &[f64],
        v: &[f64],
        acc: &mut [f64],
        stats: &mut StepStats,
    ) -> Result<(), StepFailure> {
        stats.rhs_evaluations += 1;
        sys.acceleration(t, q, v, acc)?;
        if acc.iter().all(|x| x.is_finite()) {
            Ok(())
        } else {
            Err(StepFailure::NonFinite { what: "acceleration" })
        }
    }

    /// The start-of-step acceleration `a0`: the stored FSAL value if the state is unchanged, else a fresh
    /// evaluation at `(t, q0, v0)`.
    fn start_acceleration<S: SecondOrderSystem + ?Sized>(
        &mut self,
        sys: &mut S,
        t: f64,
        stats: &mut StepStats,
    ) -> Result<(), StepFailure> {
        let same_time = (t - self.fsal_t).abs() <= FSAL_TIME_RTOL * t.abs().max(1.0);
        let reuse = self.fsal_valid && same_time && self.fsal_q == self.q0 && self.fsal_v == self.v0;
        if reuse {
            self.a0.copy_from_slice(&self.fsal_a);
            Ok(())
        } else {
            Self::eval(sys, t, &self.q0, &self.v0, &mut self.a0, stats)
        }
    }

    /// Fetches `M, K, D` from the system and factorizes `N = M + c D + c² K`.
    fn factor_newton<S: SecondOrderSystem + ?Sized>(
        &mut self,
        sys: &S,
        c: f64,
        stats: &mut StepStats,
    ) -> Result<(), StepFailure> {
        sys.iteration_matrices(&mut self.m, &mut self.k, &mut self.d);
        let c2 = c * c;
        for (((nij, &mij), &dij), &kij) in self.newton.iter_mut().zip(&self.m).zip(&self.d).zip(&self.k) {
            *nij = mij + c * dij + c2 * kij;
        }
        stats.factorizations += 1;
        let leading = sys.decoupled_leading();
        self.newton_leading = linalg::lu_factor_block(&mut self.newton, self.n, leading, &mut self.pivots)
            .map_err(StepFailure::NewtonMatrix)?;
        Ok(())
    }

    /// `work ← N⁻¹ work` with the factorized Newton matrix.
    fn newton_solve(&mut self) -> Result<(), StepFailure> {
        let (n, leading) = (self.n, self.newton_leading);
        linalg::lu_solve_block(&self.newton, n, leading, &self.pivots, &mut self.work)
            .map_err(StepFailure::NewtonMatrix)
    }

    /// Solves the implicit stage `V = v̂ + c a(t, q̂ + cV, V)` from the guess in `v_stage`, with the
    /// configured number of simplified-Newton iterations. Leaves `Q` in `q_stage`, `V` in `v_stage` and
    /// the stage acceleration `(V − v̂)/c` in `acc`.
    fn solve_stage<S: SecondOrderSystem + ?Sized>(
        &mut self,
        sys: &mut S,
        t_stage: f64,
        c: f64,
        stats: &mut StepStats,
    ) -> Result<(), StepFailure> {
        let n = self.n;
        for _ in 0..self.config.newton_iterations {
            for ((qs, &qh), &vs) in self.q_stage.iter_mut().zip(&self.q_hat).zip(&self.v_stage) {
                *qs = qh + c * vs;
            }
            Self::eval(sys, t_stage, &self.q_stage, &self.v_stage, &mut self.acc, stats)?;
            stats.newton_iterations += 1;
            // acc ← G(V) = V − v̂ − c a, then work ← −M G.
            for ((g, &vs), &vh) in self.acc.iter_mut().zip(&self.v_stage).zip(&self.v_hat) {
                *g = vs - vh - c * *g;
            }
            linalg::mat_vec(&self.m, n, &self.acc, &mut self.work).map_err(StepFailure::NewtonMatrix)?;
            for w in self.work.iter_mut() {
                *w = -*w;
            }
            self.newton_solve()?;
            for (vs, &dv) in self.v_stage.iter_mut().zip(&self.work) {
                *vs += dv;
            }
            if !self.v_stage.iter().all(|x| x.is_finite()) {
                return Err(StepFailure::NonFinite {
                    what: "Newton update",
                });
            }
        }
        let inv_c = 1.0 / c;
        for (((qs, &qh), &vs), (a, &vh)) in self
            .q_stage
            .iter_mut()
            .zip(&self.q_hat)
            .zip(&self.v_stage)
            .zip(self.acc.iter_mut().zip(&self.v_hat))
        {
            *qs = qh + c * vs;
            *a = (vs - vh) * inv_c;
        }
        Ok(())
    }

    /// With [`Predictor::Linearized`], corrects the explicit guess in `v_stage` (whose explicit part is in
    /// `q_hat`) for the linear restoring forces between the known point and the guess:
    /// `N δV = −c [K (q̂ + cV − q_p) + D (V − v_p)]`, with the factorized Newton matrix. Exact for a
    /// linear system whose iteration matrices are its own; no evaluation.
    fn linearize_guess(&mut self, c: f64, at: KnownPoint) -> Result<(), StepFailure> {
        if self.config.predictor == Predictor::Explicit {
            return Ok(());
        }
        let (qp, vp) = match at {
            KnownPoint::Start => (&self.q0, &self.v0),
            KnownPoint::PreviousStage => (&self.q_prev, &self.v_prev),
        };
        for i in 0..self.n {
            self.guess_dq[i] = self.q_hat[i] + c * self.v_stage[i] - qp[i];
            self.guess_dv[i] = self.v_stage[i] - vp[i];
        }
        let n = self.n;
        linalg::mat_vec(&self.k, n, &self.guess_dq, &mut self.work).map_err(StepFailure::NewtonMatrix)?;
        linalg::mat_vec_add(1.0, &self.d, n, &self.guess_dv, &mut self.work)
            .map_err(StepFailure::NewtonMatrix)?;
        for w in self.work.iter_mut() {
            *w *= -c;
        }
        self.newton_solve()?;
        for (vs, &dv) in self.v_stage.iter_mut().zip(&self.work) {
            *vs += dv;
        }
        Ok(())
    }

    /// Keeps the stage just solved as the next stage's known point.
    fn keep_stage(&mut self) {
        self.q_prev.copy_from_slice(&self.q_stage);
        self.v_prev.copy_from_slice(&self.v_stage);
        self.a_prev.copy_from_slice(&self.acc);
    }

    fn store_fsal(&mut self, t_end: f64) {
        self.fsal_valid = true;
        self.fsal_t = t_end;
        self.fsal_q.copy_from_slice(&self.q_stage);
        self.fsal_v.copy_from_slice(&self.v_stage);
        self.fsal_a.copy_from_slice(&self.acc);
    }

    /// TR-BDF2 as an ESDIRK: `c = [0, γ, 1]`, `A = [[0,0,0],[d,d,0],[w,w,d]]`, `d = γ/2`,
    /// `w = (1 − d)/2 = √2/4`, `b` = last row (stiffly accurate, FSAL).
    fn tr_bdf2<S: SecondOrderSystem + ?Sized>(
        &mut self,
        sys: &mut S,
        t: f64,
        h: f64,
        t_last: f64,
        stats: &mut StepStats,
    ) -> Result<(), StepFailure> {
        let d = 0.5 * TR_BDF2_GAMMA;
        let w = 0.5 * (1.0 - d);
        let c = h * d;
        self.start_acceleration(sys, t, stats)?;
        self.factor_newton(sys, c, stats)?;
        // Stage 2 (trapezoidal rule to t + γh): explicit part y0 + c k1, guess k2 ≈ k1.
        for i in 0..self.n {
            self.q_hat[i] = self.q0[i] + c * self.v0[i];
            self.v_hat[i] = self.v0[i] + c * self.a0[i];
            self.v_stage[i] = self.v_hat[i] + c * self.a0[i];
        }
        self.linearize_guess(c, KnownPoint::Start)?;
        self.solve_stage(sys, t + TR_BDF2_GAMMA * h, c, stats)?;
        self.keep_stage();
        // Stage 3 (BDF2 to t + h): explicit part y0 + h w (k1 + k2), guess k3 ≈ k2.
        let hw = h * w;
        for i in 0..self.n {
            self.q_hat[i] = self.q0[i] + hw * (self.v0[i] + self.v_prev[i]);
            self.v_hat[i] = self.v0[i] + hw * (self.a0[i] + self.a_prev[i]);
            self.v_stage[i] = self.v_hat[i] + c * self.a_prev[i];
        }
        self.linearize_guess(c, KnownPoint::PreviousStage)?;
        self.solve_stage(sys, t_last, c, stats)?;
        self.store_fsal(t + h);
        Ok(())
    }

    /// SDIRK2: `c = [γ, 1]`, `A = [[γ, 0], [1 − γ, γ]]`, `b` = last row (stiffly accurate).
    fn sdirk2<S: SecondOrderSystem + ?Sized>(
        &mut self,
        sys: &mut S,
        t: f64,
        h: f64,
        t_last: f64,
        stats: &mut StepStats,
    ) -> Result<(), StepFailure> {
        let g = SDIRK2_GAMMA;
        let c = h * g;
        self.start_acceleration(sys, t, stats)?;
        self.factor_newton(sys, c, stats)?;
        // Stage 1: explicit part y0, guess k1 ≈ a(y0).
        for i in 0..self.n {
            self.q_hat[i] = self.q0[i];
            self.v_hat[i] = self.v0[i];
            self.v_stage[i] = self.v0[i] + c * self.a0[i];
        }
        self.linearize_guess(c, KnownPoint::Start)?;
        self.solve_stage(sys, t + g * h, c, stats)?;
        self.keep_stage();
        // Stage 2: explicit part y0 + h(1 − γ) k1, guess k2 ≈ k1.
        let hb = h * (1.0 - g);
        for i in 0..self.n {
            self.q_hat[i] = self.q0[i] + hb * self.v_prev[i];
            self.v_hat[i] = self.v0[i] + hb * self.a_prev[i];
            self.v_stage[i] = self.v_hat[i] + c * self.a_prev[i];
        }
        self.linearize_guess(c, KnownPoint::PreviousStage)?;
        self.solve_stage(sys, t_last, c, stats)?;
        self.store_fsal(t + h);
        Ok(())
    }

    /// Linearly implicit Euler, `(I − hJ) Δy = h F(y0)` with `J = [[0, I], [−M⁻¹K, −M⁻¹D]]`, reduced to
    /// `(M + hD + h²K) Δv = h M a0 − h² K v0`, `Δq = h (v0 + Δv)`.
    fn rosenbrock_euler<S: SecondOrderSystem + ?Sized>(
        &mut self,
        sys: &mut S,
        t: f64,
        h: f64,
        stats: &mut StepStats,
    ) -> Result<(), StepFailure> {
        let n = self.n;
        // The end-of-step acceleration is never evaluated by this scheme, so there is nothing to reuse.
        self.fsal_valid = false;
        Self::eval(sys, t, &self.q0, &self.v0, &mut self.a0, stats)?;
        self.factor_newton(sys, h, stats)?;
        linalg::mat_vec(&self.m, n, &self.a0, &mut self.work).map_err(StepFailure::NewtonMatrix)?;
        linalg::mat_vec(&self.k, n, &self.v0, &mut self.acc).map_err(StepFailure::NewtonMatrix)?;
        for (w, &kv) in self.work.iter_mut().zip(&self.acc) {
            *w = h * *w - h * h * kv;
        }
        self.newton_solve()?;
        for i in 0..n {
            self.v_stage[i] = self.v0[i] + self.work[i];
            self.q_stage[i] = self.q0[i] + h * self.v_stage[i];
        }
        Ok(())
    }
}

#[cfg(test)]
#[path = "fixed_tests.rs"]
mod tests;
