//! Time integration of a [`SecondOrderSystem`](crate::system::SecondOrderSystem).
//!
//! - [`FixedStepper`]: fixed-step implicit schemes for RL stepping (TR-BDF2 by default, SDIRK2,
//!   Rosenbrock Euler), allocation-free, deterministic; [`integrate_fixed`] records a trajectory.
//! - [`integrate_adaptive`]: diffsol's adaptive BDF / ESDIRK for references, restarted at breakpoints.
//!
//! The schemes, their Newton matrix and the test tolerances are written out in `docs/solvers.md`.

mod adaptive;
mod config;
mod error;
mod fixed;
#[cfg(test)]
mod test_systems;
mod trajectory;

pub use adaptive::{
    integrate_adaptive, AdaptiveConfig, AdaptiveMethod, AdaptiveStats, JacobianSource, HIGH_ACCURACY_ATOL,
    HIGH_ACCURACY_RTOL, SOROSIM_ATOL, SOROSIM_RTOL,
};
pub use config::{ConfigError, Predictor, Scheme, StepperConfig, SDIRK2_GAMMA, TR_BDF2_GAMMA};
pub use error::{StepError, StepFailure};
pub use fixed::{FixedStepper, StepStats};
pub use trajectory::{integrate_fixed, FixedRun, Trajectory};
