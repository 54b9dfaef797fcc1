//! The interfaces between the physics and the numerical solvers.
//!
//! A rod (or a task that couples several rods) presents itself to the integrators as a
//! [`SecondOrderSystem`] `M(q) q̈ = f(t, q, q̇)`, and to the static solver as a [`StaticSystem`]
//! `R(q; λ) = 0`. The solvers in [`crate::integrate`] and [`crate::statics`] know nothing else about rods.

use thiserror::Error;

/// Why an evaluation of a system failed. Solvers turn it into their own error, keeping the last good state.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SystemError {
    /// A state or a derived quantity went non-finite (NaN or ±inf).
    #[error("non-finite value in {what}")]
    NonFinite {
        /// What went non-finite, e.g. "acceleration" or "mass matrix".
        what: &'static str,
    },
    /// The mass matrix (or another matrix that must be positive definite) could not be factorized.
    #[error("singular or indefinite {what}")]
    Singular {
        /// The matrix that failed.
        what: &'static str,
    },
    /// Any other failure, with a message.
    #[error("{0}")]
    Other(String),
}

/// A mechanical system `q̈ = a(t, q, q̇)` with `n` generalized coordinates, as the integrators see it.
///
/// Implementations are deterministic pure functions of their arguments (plus fixed parameters):
/// no clock, no global RNG, so that integration is bit-reproducible.
pub trait SecondOrderSystem {
    /// Number of generalized coordinates `n`.
    fn dof(&self) -> usize;

    /// Evaluates the acceleration `q̈` (length `n`) at `(t, q, q̇)`.
    fn acceleration(&mut self, t: f64, q: &[f64], qd: &[f64], qdd: &mut [f64]) -> Result<(), SystemError>;

    /// Matrices for an implicit integrator's Newton iteration, `n × n`, row-major, evaluated at the most
    /// recent call of [`acceleration`](Self::acceleration): the mass matrix `M`, and the stiffness-like
    /// `K = −∂f/∂q` and damping-like `D = −∂f/∂q̇` of the force `f = M q̈`. Approximations are allowed
    /// (e.g. the constant elastic `K` and `D` of a rod); they change the convergence, not the solution.
    fn iteration_matrices(&self, m: &mut [f64], k: &mut [f64], d: &mut [f64]);

    /// The number `s` of leading coordinates whose iteration matrices do not reach past them: rows `0..s` of
    /// `M`, `K` and `D` are zero in columns `s..n` (e.g. a reference rod that does not feel the rods after
    /// it). The Newton matrix is then block lower triangular and the integrators skip its zero block. 0 (the
    /// default) claims nothing; a claim is checked on the factors, never trusted.
    fn decoupled_leading(&self) -> usize {
        0
    }

    /// Times at which the forcing is discontinuous (e.g. a reference step at t = 1 s), sorted.
    /// Adaptive integrators restart there; fixed-step ones may ignore them.
    fn breakpoints(&self) -> Vec<f64> {
        Vec::new()
    }
}

/// A static equilibrium problem `R(q; λ) = 0` with `n` unknowns, `λ ∈ [0, 1]` scaling the load
/// (continuation: `λ = 0` must have the known solution `q = 0` or the given initial guess).
pub trait StaticSystem {
    /// Number of unknowns `n`.
    fn dof(&self) -> usize;

    /// Evaluates the residual `R(q; λ)` (length `n`, in generalized-force units).
    fn residual(&mut self, q: &[f64], load: f64, r: &mut [f64]) -> Result<(), SystemError>;

    /// The Jacobian `∂R/∂q` (row-major `n × n`) if the system has an analytic one; `Ok(false)` means
    /// the solver must use finite differences.
    fn jacobian(&mut self, _q: &[f64], _load: f64, _jac: &mut [f64]) -> Result<bool, SystemError> {
        Ok(false)
    }
}
