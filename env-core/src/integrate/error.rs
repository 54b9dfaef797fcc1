//! Errors of the integrators: the cause, and the last good state to restart from.

use crate::linalg::LinalgError;
use crate::system::SystemError;
use thiserror::Error;

/// What made a step (or an adaptive run) fail.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum StepFailure {
    /// An argument is unusable (wrong length, non-finite or non-positive step, unsorted times...).
    #[error("invalid argument: {0}")]
    InvalidArgument(String),
    /// The system reported an error while being evaluated.
    #[error("system evaluation failed: {0}")]
    System(#[from] SystemError),
    /// A value computed by the step went non-finite (NaN or ±inf).
    #[error("non-finite {what}")]
    NonFinite {
        /// Which quantity, e.g. "acceleration" or "Newton update".
        what: &'static str,
    },
    /// The Newton matrix `M + c D + c² K` could not be factorized.
    #[error("Newton matrix: {0}")]
    NewtonMatrix(LinalgError),
    /// The adaptive solver (diffsol) gave up, with its message.
    #[error("adaptive solver: {0}")]
    Solver(String),
}

/// A failed integration: the cause and the last good state `(t, q, q̇)`.
///
/// For the fixed-step integrator the last good state is the start of the failed step, and the caller's
/// `q`, `q̇` are restored to it; for the adaptive one it is the last accepted step.
#[derive(Debug, Clone, PartialEq, Error)]
#[error("integration failed at t = {t} s: {cause}")]
pub struct StepError {
    /// Time of the last good state (s).
    pub t: f64,
    /// Generalized coordinates of the last good state.
    pub q: Vec<f64>,
    /// Generalized velocities of the last good state.
    pub qd: Vec<f64>,
    /// Why it failed.
    pub cause: StepFailure,
}

impl StepError {
    /// An error with the given last good state.
    pub fn new(t: f64, q: &[f64], qd: &[f64], cause: StepFailure) -> Self {
        Self {
            t,
            q: q.to_vec(),
            qd: qd.to_vec(),
            cause,
        }
    }
}
