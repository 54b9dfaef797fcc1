//! The one error type of the experiments: every variant names its cause.

use softrod_core::rod::ModelError;
use softrod_core::statics::StaticsError;
use thiserror::Error;

/// Why an experiment could not run.
#[derive(Debug, Error)]
pub enum ExperimentError {
    /// A command-line value is unusable (the message names the option).
    #[error("invalid input: {0}")]
    Input(String),
    /// The task or rod configuration failed validation.
    #[error("invalid configuration: {0}")]
    Model(#[from] ModelError),
    /// A static solve did not converge.
    #[error("static solve of the {rod} at u_r = {u_ref_n} N failed: {source}")]
    Statics {
        /// Which rod (reference, baseline, plant).
        rod: &'static str,
        /// The reference tension (N).
        u_ref_n: f64,
        /// The solver's error.
        source: StaticsError,
    },
    /// A dynamic run failed numerically.
    #[error("dynamic run at u_r = {u_ref_n} N failed at t = {time_s} s: {reason}")]
    Dynamics {
        /// The reference tension (N).
        u_ref_n: f64,
        /// Simulated time of the failure (s).
        time_s: f64,
        /// What failed.
        reason: String,
    },
    /// Writing output failed.
    #[error("cannot write {path}: {reason}")]
    Output {
        /// The file.
        path: String,
        /// The I/O or encoding error.
        reason: String,
    },
}

impl ExperimentError {
    /// An output error for `path`.
    pub fn output(path: &std::path::Path, reason: impl std::fmt::Display) -> Self {
        Self::Output {
            path: path.display().to_string(),
            reason: reason.to_string(),
        }
    }
}
