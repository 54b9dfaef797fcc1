//! Static equilibrium `R(q; λ) = 0` of any [`StaticSystem`]: damped Newton with a Levenberg–Marquardt
//! fallback, inside a continuation in the load `λ` from 0 to 1 that halves its load step on failure.
//!
//! Per Newton iteration (at a fixed `λ`): the Jacobian `J = ∂R/∂q` (analytic if the system gives one,
//! else forward differences with step `h_j = fd_rel_step · max(|q_j|, 1)`), the Newton step
//! `J δ = −R` capped to `‖δ‖∞ ≤ max_newton_step`, then a backtracking line search on `‖R‖₂`
//! (Armijo, `‖R(q + αδ)‖ ≤ (1 − 1e-4 α)‖R(q)‖`, `α = 1, ½, … ≥ 2⁻¹⁰`). If `J` is singular or the line
//! search fails, a Levenberg–Marquardt step `(JᵀJ + μ diag(JᵀJ)) δ = −JᵀR` with `μ` raised ×10 until `‖R‖`
//! drops. Converged when `‖R‖₂ ≤ residual_tol`, or when a full Newton step is relatively tiny
//! (`‖δ‖₂ ≤ step_rtol · (1 + ‖q‖₂)`: the residual is then at its rounding floor).

use crate::linalg;
use crate::system::{StaticSystem, SystemError};
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Armijo sufficient-decrease constant of the line search (Nocedal & Wright, §3.1, typical 1e-4).
const ARMIJO_C: f64 = 1e-4;
/// Halvings of the line search before giving up on the Newton direction (α ≥ 2⁻¹⁰ ≈ 1e-3).
const LINE_SEARCH_HALVINGS: u32 = 10;
/// Initial Levenberg–Marquardt damping, relative to `diag(JᵀJ)` (Marquardt 1963 used 1e-2..1e-3).
const LM_MU_INIT: f64 = 1e-3;
/// Attempts of Levenberg–Marquardt with `μ` ×10 each (μ up to 1e-3·10¹⁵): beyond, no descent exists.
const LM_ATTEMPTS: u32 = 16;

/// Options of [`solve_static`] (plain data, serde).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StaticsConfig {
    /// Converged when `‖R‖₂ ≤ residual_tol`, in the residual's generalized-force units (N or N·m).
    /// Default 1e-10 (`docs/model.md` §6: no 1e6 magnifier is needed with this test).
    pub residual_tol: f64,
    /// Also converged when a full Newton step has `‖δ‖₂ ≤ step_rtol · (1 + ‖q‖₂)`. Default 1e-12.
    pub step_rtol: f64,
    /// Newton iterations allowed per load step before the load step counts as failed. Default 50.
    pub max_iterations: u32,
    /// Cap on each Newton correction, `‖δ‖∞` in the units of `q`; `f64::INFINITY` turns it off.
    /// Default 1.0 (a trust radius of one radian of bending, as fsolve's dogleg starts with a unit
    /// radius).
    pub max_newton_step: f64,
    /// First load increment `Δλ`. Default 1.0 (try the full load at once); it halves on failure and
    /// doubles after a success.
    pub initial_load_step: f64,
    /// Smallest `Δλ` before giving up. Default 1/1024 (10 halvings).
    pub min_load_step: f64,
    /// Relative forward-difference step for a finite-difference Jacobian. Default `√ε ≈ 1.5e-8`
    /// (balances truncation and rounding for forward differences).
    pub fd_rel_step: f64,
}

impl Default for StaticsConfig {
    fn default() -> Self {
        Self {
            residual_tol: 1e-10,
            step_rtol: 1e-12,
            max_iterations: 50,
            max_newton_step: 1.0,
            initial_load_step: 1.0,
            min_load_step: 1.0 / 1024.0,
            fd_rel_step: f64::EPSILON.sqrt(),
        }
    }
}

/// A converged static solve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StaticSolution {
    /// Newton iterations over all load steps (failed attempts included).
    pub iterations: u32,
    /// `‖R(q; 1)‖₂` at the solution.
    pub residual_norm: f64,
    /// Load steps that converged (1 when the full load converged at once).
    pub load_steps: u32,
    /// Load steps that failed and were refined.
    pub refinements: u32,
    /// Whether the Jacobian came from the system (`false`: finite differences).
    pub analytic_jacobian: bool,
}

/// Why a static solve failed.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum StaticsFailure {
    /// An argument or option is unusable.
    #[error("invalid argument: {0}")]
    InvalidArgument(String),
    /// The system reported an error.
    #[error("system evaluation failed: {0}")]
    System(#[from] SystemError),
    /// The load step could not be refined further: no convergence at `load_attempted`.
    #[error("no convergence at load {load_attempted} even with load step {load_step}")]
    NotConverged {
        /// The load `λ` of the last failed attempt.
        load_attempted: f64,
        /// Its (smallest allowed) increment.
        load_step: f64,
    },
}

/// A failed static solve, with what was reached.
#[derive(Debug, Clone, PartialEq, Error)]
#[error("static solve failed after {iterations} iterations (last converged load {load}, residual {residual_norm:e}): {cause}")]
pub struct StaticsError {
    /// Why.
    pub cause: StaticsFailure,
    /// Newton iterations spent.
    pub iterations: u32,
    /// `‖R‖₂` at the end of the last failed attempt.
    pub residual_norm: f64,
    /// The last load `λ` that converged (0 if none).
    pub load: f64,
    /// The solution at that load (the initial guess if none).
    pub q: Vec<f64>,
}

/// Solves `R(q; 1) = 0` by continuation from `λ = 0`, where `q` (in/out) must be the solution
/// (or a good guess). On success `q` holds the root; on error it holds the last converged `q`.
pub fn solve_static<S: StaticSystem + ?Sized>(
    sys: &mut S,
    q: &mut [f64],
    config: &StaticsConfig,
) -> Result<StaticSolution, StaticsError> {
    let n = sys.dof();
    let fail = |cause, q: &[f64]| StaticsError {
        cause,
        iterations: 0,
        residual_norm: f64::NAN,
        load: 0.0,
        q: q.to_vec(),
    };
    if let Err(msg) = validate(config, n, q) {
        return Err(fail(StaticsFailure::InvalidArgument(msg), q));
    }
    let mut ws = Workspace::new(n);
    let mut solution = StaticSolution {
        iterations: 0,
        residual_norm: f64::NAN,
        load_steps: 0,
        refinements: 0,
        analytic_jacobian: true,
    };
    let mut q_good = q.to_vec();
    let mut load = 0.0;
    let mut step = config.initial_load_step.min(1.0);
    while load < 1.0 {
        let target = if load + step >= 1.0 - 1e-15 {
            1.0
        } else {
            load + step
        };
        let attempt = newton(sys, q, target, config, &mut ws, &mut solution);
        match attempt {
            Ok(r_norm) => {
                load = target;
                q_good.copy_from_slice(q);
                solution.load_steps += 1;
                solution.residual_norm = r_norm;
                step = (2.0 * step).min(1.0);
            }
            Err(Attempt::System(e)) => {
                q.copy_from_slice(&q_good);
                return Err(StaticsError {
                    cause: StaticsFailure::System(e),
                    iterations: solution.iterations,
                    residual_norm: ws.last_norm,
                    load,
                    q: q_good,
                });
            }
            Err(Attempt::Diverged) => {
                q.copy_from_slice(&q_good);
                solution.refinements += 1;
                step *= 0.5;
                if step < config.min_load_step {
                    return Err(StaticsError {
                        cause: StaticsFailure::NotConverged {
                            load_attempted: target,
                            load_step: 2.0 * step,
                        },
                        iterations: solution.iterations,
                        residual_norm: ws.last_norm,
                        load,
                        q: q_good,
                    });
                }
            }
        }
    }
    Ok(solution)
}

fn validate(c: &StaticsConfig, n: usize, q: &[f64]) -> Result<(), String> {
    if q.len() != n {
        return Err(format!("q has length {}, the system has {n} unknowns", q.len()));
    }
    if q.iter().any(|v| !v.is_finite()) {
        return Err("initial q is not finite".into());
    }
    let positive = |v: f64| v > 0.0 && v.is_finite();
    if !(positive(c.residual_tol) && c.step_rtol >= 0.0 && c.max_newton_step > 0.0 && positive(c.fd_rel_step))
    {
        return Err(
            "residual_tol, fd_rel_step must be positive and finite, max_newton_step > 0 (may be \
                    infinite), step_rtol ≥ 0"
                .into(),
        );
    }
    if !(positive(c.min_load_step) && c.min_load_step <= c.initial_load_step && c.initial_load_step <= 1.0) {
        return Err(format!(
            "need 0 < min_load_step ≤ initial_load_step ≤ 1, got {} and {}",
            c.min_load_step, c.initial_load_step
        ));
    }
    if c.max_iterations == 0 {
        return Err("max_iterations must be at least 1".into());
    }
    Ok(())
}

/// Scratch of one solve.
struct Workspace {
    n: usize,
    r: Vec<f64>,
    r_trial: Vec<f64>,
    q_trial: Vec<f64>,
    jac: Vec<f64>,
    lu: Vec<f64>,
    pivots: Vec<usize>,
    delta: Vec<f64>,
    normal: Vec<f64>,
    last_norm: f64,
}

impl Workspace {
    fn new(n: usize) -> Self {
        Self {
            n,
            r: vec![0.0; n],
            r_trial: vec![0.0; n],
            q_trial: vec![0.0; n],
            jac: vec![0.0; n * n],
            lu: vec![0.0; n * n],
            pivots: vec![0; n],
            delta: vec![0.0; n],
            normal: vec![0.0; n * n],
            last_norm: f64::NAN,
        }
    }
}

enum Attempt {
    Diverged,
    System(SystemError),
}

impl From<SystemError> for Attempt {
    fn from(e: SystemError) -> Self {
        Attempt::System(e)
    }
}

fn norm2(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// The residual, with non-finite values reported as an error of the system.
fn residual<S: StaticSystem + ?Sized>(
    sys: &mut S,
    q: &[f64],
    load: f64,
    r: &mut [f64],
) -> Result<f64, SystemError> {
    sys.residual(q, load, r)?;
    let norm = norm2(r);
    if norm.is_finite() {
        Ok(norm)
    } else {
        Err(SystemError::NonFinite {
            what: "static residual",
        })
    }
}

/// `ws.jac = ∂R/∂q` at `q` (whose residual is in `ws.r`).
fn jacobian<S: StaticSystem + ?Sized>(
    sys: &mut S,
    q: &[f64],
    load: f64,
    config: &StaticsConfig,
    ws: &mut Workspace,
    analytic: &mut bool,
) -> Result<(), SystemError> {
    let n = ws.n;
    if sys.jacobian(q, load, &mut ws.jac)? {
        if ws.jac.iter().all(|v| v.is_finite()) {
            return Ok(());
        }
        return Err(SystemError::NonFinite {
            what: "static Jacobian",
        });
    }
    *analytic = false;
    ws.q_trial.copy_from_slice(q);
    for j in 0..n {
        let h = config.fd_rel_step * q[j].abs().max(1.0);
        ws.q_trial[j] = q[j] + h;
        let hj = ws.q_trial[j] - q[j]; // the step actually represented
        residual(sys, &ws.q_trial, load, &mut ws.r_trial)?;
        for i in 0..n {
            ws.jac[i * n + j] = (ws.r_trial[i] - ws.r[i]) / hj;
        }
        ws.q_trial[j] = q[j];
    }
    Ok(())
}

/// Newton at a fixed load from the current `q`; returns `‖R‖₂` at convergence.
fn newton<S: StaticSystem + ?Sized>(
    sys: &mut S,
    q: &mut [f64],
    load: f64,
    config: &StaticsConfig,
    ws: &mut Workspace,
    sol: &mut StaticSolution,
) -> Result<f64, Attempt> {
    let n = ws.n;
    let mut r_norm = residual(sys, q, load, &mut ws.r)?;
    ws.last_norm = r_norm;
    for _ in 0..config.max_iterations {
        if r_norm <= config.residual_tol {
            return Ok(r_norm);
        }
        sol.iterations += 1;
        jacobian(sys, q, load, config, ws, &mut sol.analytic_jacobian)?;
        // Newton direction, capped.
        ws.lu.copy_from_slice(&ws.jac);
        let newton_ok = linalg::lu_factor(&mut ws.lu, n, &mut ws.pivots).is_ok() && {
            for (d, &r) in ws.delta.iter_mut().zip(&ws.r) {
                *d = -r;
            }
            linalg::lu_solve(&ws.lu, n, &ws.pivots, &mut ws.delta).is_ok()
                && ws.delta.iter().all(|d| d.is_finite())
        };
        let mut accepted = None;
        if newton_ok {
            let inf = ws.delta.iter().fold(0.0_f64, |m, d| m.max(d.abs()));
            let cap = if inf > config.max_newton_step {
                config.max_newton_step / inf
            } else {
                1.0
            };
            let full_step_norm = norm2(&ws.delta);
            let mut alpha = cap;
            for _ in 0..=LINE_SEARCH_HALVINGS {
                for ((qt, &qi), &d) in ws.q_trial.iter_mut().zip(q.iter()).zip(&ws.delta) {
                    *qt = qi + alpha * d;
                }
                let trial = residual(sys, &ws.q_trial, load, &mut ws.r_trial)?;
                if trial <= (1.0 - ARMIJO_C * alpha) * r_norm {
                    let tiny = alpha == 1.0 && full_step_norm <= config.step_rtol * (1.0 + norm2(q));
                    accepted = Some((trial, tiny));
                    break;
                }
                alpha *= 0.5;
            }
        }
        if accepted.is_none() {
            accepted = levenberg_marquardt(sys, q, load, r_norm, ws)?.map(|t| (t, false));
        }
        let Some((trial, tiny_step)) = accepted else {
            return Err(Attempt::Diverged);
        };
        q.copy_from_slice(&ws.q_trial);
        ws.r.copy_from_slice(&ws.r_trial);
        r_norm = trial;
        ws.last_norm = r_norm;
        if tiny_step {
            return Ok(r_norm);
        }
    }
    if r_norm <= config.residual_tol {
        Ok(r_norm)
    } else {
        Err(Attempt::Diverged)
    }
}

/// One Levenberg–Marquardt step from `q` (Jacobian in `ws.jac`, residual in `ws.r`). On a decrease of
/// `‖R‖₂` leaves the trial point in `ws.q_trial`/`ws.r_trial` and returns its norm; `None` if no `μ` gives
/// a decrease (a local minimum of `‖R‖` that is not a root).
fn levenberg_marquardt<S: StaticSystem + ?Sized>(
    sys: &mut S,
    q: &[f64],
    load: f64,
    r_norm: f64,
    ws: &mut Workspace,
) -> Result<Option<f64>, SystemError> {
    let n = ws.n;
    // g = Jᵀ R (into q_trial as scratch), A = Jᵀ J.
    let mut g = vec![0.0; n];
    for i in 0..n {
        for j in 0..n {
            g[j] += ws.jac[i * n + j] * ws.r[i];
        }
    }
    let mut a = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..n {
            a[i * n + j] = (0..n).map(|k| ws.jac[k * n + i] * ws.jac[k * n + j]).sum();
        }
    }
    let diag_max = (0..n).map(|i| a[i * n + i]).fold(0.0_f64, f64::max);
    if diag_max == 0.0 || g.iter().all(|x| *x == 0.0) {
        return Ok(None);
    }
    let mut mu = LM_MU_INIT;
    for _ in 0..LM_ATTEMPTS {
        ws.normal.copy_from_slice(&a);
        for i in 0..n {
            let dii = a[i * n + i].max(1e-12 * diag_max);
            ws.normal[i * n + i] += mu * dii;
        }
        if linalg::cholesky_factor(&mut ws.normal, n).is_ok() {
            for (d, &gi) in ws.delta.iter_mut().zip(&g) {
                *d = -gi;
            }
            if linalg::cholesky_solve(&ws.normal, n, &mut ws.delta).is_ok() {
                for ((qt, &qi), &d) in ws.q_trial.iter_mut().zip(q).zip(&ws.delta) {
                    *qt = qi + d;
                }
                let trial = residual(sys, &ws.q_trial, load, &mut ws.r_trial)?;
                if trial < r_norm {
                    return Ok(Some(trial));
                }
            }
        }
        mu *= 10.0;
    }
    Ok(None)
}

#[cfg(test)]
#[path = "statics_tests.rs"]
mod tests;
