//! The adaptive high-accuracy integrator (references, experiments): diffsol's BDF or ESDIRK solvers on
//! the first-order form `x = [q; q̇]`, `x′ = [q̇; a(t, q, q̇)]`, restarted at the system's breakpoints.

use super::config::ConfigError;
use super::error::{StepError, StepFailure};
use super::trajectory::Trajectory;
use crate::linalg;
use crate::system::SecondOrderSystem;
use diffsol::{
    NalgebraLU, NalgebraMat, NalgebraVec, OdeBuilder, OdeEquations, OdeSolverMethod, OdeSolverStopReason,
    Vector,
};
use serde::{Deserialize, Serialize};
use std::cell::RefCell;

type Mat = NalgebraMat<f64>;
type Lu = NalgebraLU<f64>;

/// Which diffsol method integrates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum AdaptiveMethod {
    /// Variable-order (1–5) BDF with an error estimate from the predictor–corrector difference
    /// (the closest to MATLAB's `ode15s`). The default.
    #[default]
    Bdf,
    /// Adaptive TR-BDF2 (embedded third-order error estimate).
    TrBdf2,
    /// ESDIRK3(4) (Kennedy & Carpenter; embedded error estimate).
    Esdirk34,
}

/// How the Newton iteration of the adaptive solver gets the Jacobian `∂x′/∂x`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum JacobianSource {
    /// Forward differences of the acceleration, step `√ε · (1 + ‖x‖₂) / ‖v‖₂` along each direction `v`
    /// (2n + 1 evaluations per Jacobian). The default: exact to `O(√ε)` for any system.
    #[default]
    FiniteDifference,
    /// `[[0, I], [−M⁻¹K, −M⁻¹D]]` from [`SecondOrderSystem::iteration_matrices`] (one evaluation and one
    /// LU of M per Jacobian). Only as good as the system's `K`, `D`.
    IterationMatrices,
}

/// Options of [`integrate_adaptive`] (plain data, serde). Default: high accuracy, BDF, FD Jacobian.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AdaptiveConfig {
    /// The method. Default [`AdaptiveMethod::Bdf`].
    pub method: AdaptiveMethod,
    /// Relative tolerance (–). Default 1e-8 (high accuracy).
    pub rtol: f64,
    /// Absolute tolerance, in the units of each state entry (m or rad, and per second). Default 1e-10.
    pub atol: f64,
    /// Jacobian for the Newton iteration. Default [`JacobianSource::FiniteDifference`].
    pub jacobian: JacobianSource,
    /// Maximum number of accepted steps per segment between breakpoints. Default 1,000,000.
    pub max_steps: usize,
}

/// SoRoSim's `ode15s` tolerances (hard-coded in its `dynamics.m`): rtol 1e-3, atol 1e-6.
pub const SOROSIM_RTOL: f64 = 1e-3;
/// See [`SOROSIM_RTOL`].
pub const SOROSIM_ATOL: f64 = 1e-6;
/// Tolerances for converged references: rtol 1e-8, atol 1e-10.
pub const HIGH_ACCURACY_RTOL: f64 = 1e-8;
/// See [`HIGH_ACCURACY_RTOL`].
pub const HIGH_ACCURACY_ATOL: f64 = 1e-10;

impl Default for AdaptiveConfig {
    fn default() -> Self {
        Self::high_accuracy()
    }
}

impl AdaptiveConfig {
    /// BDF at rtol 1e-8, atol 1e-10, FD Jacobian.
    pub fn high_accuracy() -> Self {
        Self {
            method: AdaptiveMethod::Bdf,
            rtol: HIGH_ACCURACY_RTOL,
            atol: HIGH_ACCURACY_ATOL,
            jacobian: JacobianSource::FiniteDifference,
            max_steps: 1_000_000,
        }
    }

    /// SoRoSim parity: BDF at rtol 1e-3, atol 1e-6 (as its `ode15s` call).
    pub fn sorosim_parity() -> Self {
        Self {
            rtol: SOROSIM_RTOL,
            atol: SOROSIM_ATOL,
            ..Self::high_accuracy()
        }
    }

    /// Checks the fields: tolerances positive and finite, `max_steps ≥ 1`.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if !(self.rtol > 0.0 && self.rtol.is_finite() && self.atol > 0.0 && self.atol.is_finite()) {
            return Err(ConfigError(format!(
                "rtol = {} and atol = {} must be positive and finite",
                self.rtol, self.atol
            )));
        }
        if self.max_steps == 0 {
            return Err(ConfigError("max_steps must be at least 1".into()));
        }
        Ok(())
    }
}

/// Work done by an adaptive run, summed over its segments.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct AdaptiveStats {
    /// Accepted steps.
    pub steps: usize,
    /// Calls of [`SecondOrderSystem::acceleration`] (including those of finite differences).
    pub rhs_evaluations: usize,
    /// Steps rejected by the error test.
    pub error_test_failures: usize,
    /// Newton iterations.
    pub newton_iterations: usize,
    /// Jacobian/LU setups.
    pub linear_solver_setups: usize,
    /// Segments between breakpoints (each one a fresh start of the solver).
    pub segments: usize,
}

/// The system and the scratch that diffsol's closures share (they are `Fn`, hence the `RefCell`).
struct Shared<'s, S: ?Sized> {
    sys: &'s mut S,
    n: usize,
    failure: Option<StepFailure>,
    rhs_evaluations: usize,
    /// `(t, x)` at which `base_acc` (and, for matrix Jacobians, `m_lu`, `k`, `d`) were evaluated.
    base_key: Option<(f64, Vec<f64>)>,
    base_acc: Vec<f64>,
    acc: Vec<f64>,
    x_pert: Vec<f64>,
    m_lu: Vec<f64>,
    pivots: Vec<usize>,
    k: Vec<f64>,
    d: Vec<f64>,
    tmp: Vec<f64>,
}

impl<S: SecondOrderSystem + ?Sized> Shared<'_, S> {
    fn eval(&mut self, t: f64, x: &[f64], out: Acc) -> Result<(), StepFailure> {
        let n = self.n;
        self.rhs_evaluations += 1;
        let buf = match out {
            Acc::Base => &mut self.base_acc,
            Acc::Scratch => &mut self.acc,
        };
        self.sys.acceleration(t, &x[..n], &x[n..], buf)?;
        if buf.iter().all(|v| v.is_finite()) {
            Ok(())
        } else {
            Err(StepFailure::NonFinite { what: "acceleration" })
        }
    }

    fn record(&mut self, cause: StepFailure) {
        if self.failure.is_none() {
            self.failure = Some(cause);
        }
    }

    /// `y = [q̇; a(t, q, q̇)]`.
    fn rhs(&mut self, x: &[f64], t: f64, y: &mut [f64]) {
        let n = self.n;
        match self.eval(t, x, Acc::Scratch) {
            Ok(()) => {
                y[..n].copy_from_slice(&x[n..]);
                y[n..].copy_from_slice(&self.acc);
            }
            Err(cause) => {
                self.record(cause);
                y.fill(f64::NAN);
            }
        }
    }

    /// Evaluates the acceleration (and the iteration matrices if `matrices`) at `(t, x)` unless cached.
    fn ensure_base(&mut self, t: f64, x: &[f64], matrices: bool) -> Result<(), StepFailure> {
        if matches!(&self.base_key, Some((tb, xb)) if *tb == t && xb.as_slice() == x) {
            return Ok(());
        }
        self.base_key = None;
        self.eval(t, x, Acc::Base)?;
        if matrices {
            let n = self.n;
            self.sys
                .iteration_matrices(&mut self.m_lu, &mut self.k, &mut self.d);
            linalg::lu_factor(&mut self.m_lu, n, &mut self.pivots).map_err(StepFailure::NewtonMatrix)?;
        }
        self.base_key = Some((t, x.to_vec()));
        Ok(())
    }

    /// `y = J v`, `J = ∂x′/∂x`.
    fn jac_action(&mut self, x: &[f64], t: f64, v: &[f64], y: &mut [f64], source: JacobianSource) {
        let n = self.n;
        y[..n].copy_from_slice(&v[n..]);
        let result = match source {
            JacobianSource::FiniteDifference => self.fd_action(x, t, v, &mut y[n..]),
            JacobianSource::IterationMatrices => self.matrix_action(x, t, v, &mut y[n..]),
        };
        if let Err(cause) = result {
            self.record(cause);
            y.fill(f64::NAN);
        }
    }

    fn fd_action(&mut self, x: &[f64], t: f64, v: &[f64], y: &mut [f64]) -> Result<(), StepFailure> {
        let v_norm = v.iter().map(|a| a * a).sum::<f64>().sqrt();
        if v_norm == 0.0 {
            y.fill(0.0);
            return Ok(());
        }
        self.ensure_base(t, x, false)?;
        let x_norm = x.iter().map(|a| a * a).sum::<f64>().sqrt();
        let eps = f64::EPSILON.sqrt() * (1.0 + x_norm) / v_norm;
        for ((p, &xi), &vi) in self.x_pert.iter_mut().zip(x).zip(v) {
            *p = xi + eps * vi;
        }
        let x_pert = std::mem::take(&mut self.x_pert);
        let r = self.eval(t, &x_pert, Acc::Scratch);
        self.x_pert = x_pert;
        r?;
        for ((yi, &a), &a0) in y.iter_mut().zip(&self.acc).zip(&self.base_acc) {
            *yi = (a - a0) / eps;
        }
        Ok(())
    }

    fn matrix_action(&mut self, x: &[f64], t: f64, v: &[f64], y: &mut [f64]) -> Result<(), StepFailure> {
        let n = self.n;
        self.ensure_base(t, x, true)?;
        // y = −M⁻¹ (K v_q + D v_q̇)
        linalg::mat_vec(&self.k, n, &v[..n], &mut self.tmp).map_err(StepFailure::NewtonMatrix)?;
        linalg::mat_vec_add(1.0, &self.d, n, &v[n..], &mut self.tmp).map_err(StepFailure::NewtonMatrix)?;
        linalg::lu_solve(&self.m_lu, n, &self.pivots, &mut self.tmp).map_err(StepFailure::NewtonMatrix)?;
        for (yi, &w) in y.iter_mut().zip(&self.tmp) {
            *yi = -w;
        }
        Ok(())
    }
}

#[derive(Clone, Copy)]
enum Acc {
    Base,
    Scratch,
}

/// Integrates `q̈ = a(t, q, q̇)` from `(t0, q0, q̇0)` and returns the state at each time of `t_out`
/// (sorted, each ≥ `t0`; a time equal to `t0` gives the initial state).
///
/// The run is split at the system's [`breakpoints`](SecondOrderSystem::breakpoints) inside
/// `(t0, t_out.last())`: the solver stops exactly at each one and starts afresh from the state there, so
/// a discontinuous forcing costs no accuracy. A system error or a non-finite value ends the run with
/// the last accepted state in the error.
pub fn integrate_adaptive<S: SecondOrderSystem + ?Sized>(
    sys: &mut S,
    config: &AdaptiveConfig,
    t0: f64,
    q0: &[f64],
    qd0: &[f64],
    t_out: &[f64],
) -> Result<(Trajectory, AdaptiveStats), StepError> {
    let n = sys.dof();
    let invalid = |msg: String| StepError::new(t0, q0, qd0, StepFailure::InvalidArgument(msg));
    config.validate().map_err(|e| invalid(e.0))?;
    if q0.len() != n || qd0.len() != n {
        return Err(invalid(format!(
            "q0 has length {}, q̇0 has length {}, the system has {n} dof",
            q0.len(),
            qd0.len()
        )));
    }
    if n == 0 {
        return Err(invalid("the system has no coordinates".into()));
    }
    if !t0.is_finite() || q0.iter().chain(qd0).any(|v| !v.is_finite()) {
        return Err(invalid("initial time or state is not finite".into()));
    }
    if t_out.iter().any(|t| !t.is_finite() || *t < t0) || t_out.windows(2).any(|w| w[1] < w[0]) {
        return Err(invalid("output times must be finite, sorted and ≥ t0".into()));
    }
    let t_end = t_out.last().copied().unwrap_or(t0);
    let mut bounds = vec![t0];
    bounds.extend(sys.breakpoints().into_iter().filter(|&b| b > t0 && b < t_end));
    bounds.sort_by(f64::total_cmp);
    bounds.dedup();
    if t_end > t0 {
        bounds.push(t_end);
    }

    let mut traj = Trajectory::with_capacity(n, t_out.len());
    let mut stats = AdaptiveStats::default();
    let mut x = [q0, qd0].concat();
    let mut next_out = 0;
    while next_out < t_out.len() && t_out[next_out] == t0 {
        traj.push(t0, q0, qd0);
        next_out += 1;
    }
    let shared = RefCell::new(Shared {
        sys,
        n,
        failure: None,
        rhs_evaluations: 0,
        base_key: None,
        base_acc: vec![0.0; n],
        acc: vec![0.0; n],
        x_pert: vec![0.0; 2 * n],
        m_lu: vec![0.0; n * n],
        pivots: vec![0; n],
        k: vec![0.0; n * n],
        d: vec![0.0; n * n],
        tmp: vec![0.0; n],
    });
    for seg in bounds.windows(2) {
        let (a, b) = (seg[0], seg[1]);
        stats.segments += 1;
        let seg_result = integrate_segment(
            &shared,
            config,
            a,
            b,
            &mut x,
            t_out,
            &mut next_out,
            &mut traj,
            &mut stats,
        );
        stats.rhs_evaluations = shared.borrow().rhs_evaluations;
        if let Err((t_good, cause)) = seg_result {
            return Err(StepError::new(t_good, &x[..n], &x[n..], cause));
        }
    }
    Ok((traj, stats))
}

/// One segment `[a, b]` from the state `x` (updated to the last good state as the run goes).
#[allow(clippy::type_complexity)]
fn integrate_segment<S: SecondOrderSystem + ?Sized>(
    shared: &RefCell<Shared<'_, S>>,
    config: &AdaptiveConfig,
    a: f64,
    b: f64,
    x: &mut [f64],
    t_out: &[f64],
    next_out: &mut usize,
    traj: &mut Trajectory,
    stats: &mut AdaptiveStats,
) -> Result<(), (f64, StepFailure)> {
    let n = x.len() / 2;
    let x_start = x.to_vec();
    let source = config.jacobian;
    let solver_err = |t: f64, e: diffsol::DiffsolError| (t, StepFailure::Solver(e.to_string()));
    let mut problem = OdeBuilder::<Mat>::new()
        .t0(a)
        .rtol(config.rtol)
        .atol([config.atol])
        .rhs_implicit(
            |x: &[f64], _p: &[f64], t: f64, y: &mut [f64]| shared.borrow_mut().rhs(x, t, y),
            |x: &[f64], _p: &[f64], t: f64, v: &[f64], y: &mut [f64]| {
                shared.borrow_mut().jac_action(x, t, v, y, source)
            },
        )
        .init(
            move |_p: &[f64], _t: f64, y: &mut [f64]| y.copy_from_slice(&x_start),
            2 * n,
        )
        .build()
        .map_err(|e| solver_err(a, e))?;
    problem.ode_options.max_number_timesteps = config.max_steps;
    let check = |t_good: f64| match shared.borrow_mut().failure.take() {
        Some(cause) => Err((t_good, cause)),
        None => Ok(()),
    };
    match config.method {
        AdaptiveMethod::Bdf => {
            let solver = problem.bdf::<Lu>();
            check(a)?;
            run_solver(
                solver.map_err(|e| solver_err(a, e))?,
                &check,
                a,
                b,
                x,
                t_out,
                next_out,
                traj,
                stats,
            )
        }
        AdaptiveMethod::TrBdf2 => {
            let solver = problem.tr_bdf2::<Lu>();
            check(a)?;
            run_solver(
                solver.map_err(|e| solver_err(a, e))?,
                &check,
                a,
                b,
                x,
                t_out,
                next_out,
                traj,
                stats,
            )
        }
        AdaptiveMethod::Esdirk34 => {
            let solver = problem.esdirk34::<Lu>();
            check(a)?;
            run_solver(
                solver.map_err(|e| solver_err(a, e))?,
                &check,
                a,
                b,
                x,
                t_out,
                next_out,
                traj,
                stats,
            )
        }
    }
}

/// Steps `solver` from `a` to exactly `b`, recording outputs in `(a, b]` by diffsol's interpolant.
fn run_solver<'p, Eqn, Sol>(
    mut solver: Sol,
    check: &dyn Fn(f64) -> Result<(), (f64, StepFailure)>,
    a: f64,
    b: f64,
    x: &mut [f64],
    t_out: &[f64],
    next_out: &mut usize,
    traj: &mut Trajectory,
    stats: &mut AdaptiveStats,
) -> Result<(), (f64, StepFailure)>
where
    Eqn: OdeEquations<T = f64, V = NalgebraVec<f64>> + 'p,
    Sol: OdeSolverMethod<'p, Eqn>,
{
    let n = x.len() / 2;
    let mut t_good = a;
    let solver_err = |t: f64, e: diffsol::DiffsolError| (t, StepFailure::Solver(e.to_string()));
    solver.set_stop_time(b).map_err(|e| solver_err(a, e))?;
    loop {
        let step = solver.step();
        check(t_good)?;
        let reason = step.map_err(|e| solver_err(t_good, e))?;
        let state = solver.state();
        let t_now = state.t;
        let y = state.y.clone_as_vec();
        if y.iter().any(|v| !v.is_finite()) {
            return Err((
                t_good,
                StepFailure::NonFinite {
                    what: "adaptive solver state",
                },
            ));
        }
        while *next_out < t_out.len() && t_out[*next_out] <= t_now {
            let t = t_out[*next_out];
            if t == t_now {
                traj.push(t, &y[..n], &y[n..]);
            } else {
                let yi = solver
                    .interpolate(t)
                    .map_err(|e| solver_err(t_good, e))?
                    .clone_as_vec();
                traj.push(t, &yi[..n], &yi[n..]);
            }
            *next_out += 1;
        }
        x.copy_from_slice(&y);
        t_good = t_now;
        if matches!(reason, OdeSolverStopReason::TstopReached) || t_now >= b {
            break;
        }
    }
    let s = solver.get_statistics();
    stats.steps += s.number_of_steps;
    stats.error_test_failures += s.number_of_error_test_failures;
    stats.newton_iterations += s.number_of_nonlinear_solver_iterations;
    stats.linear_solver_setups += s.number_of_linear_solver_setups;
    Ok(())
}

#[cfg(test)]
#[path = "adaptive_tests.rs"]
mod tests;
