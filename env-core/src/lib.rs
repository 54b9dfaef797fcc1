//! softrod-core: a geometric-variable-strain (GVS) Cosserat rod engine for tendon-driven soft continuum
//! robots, the gravity-compensation tasks built on it, and their vectorized batches.
//!
//! Conventions (see `docs/model.md`): 6-vectors are angular first, then linear; SI units inside;
//! the public tendon API speaks tension `T ≥ 0` (pull), the core's generalized input is `u = −T`.

pub mod batch;
pub mod control;
pub mod env;
pub mod equilibrium;
pub mod integrate;
pub mod linalg;
pub mod math;
pub mod preset;
pub mod registry;
pub mod rod;
pub mod rod_system;
pub mod static_optimum;
pub mod statics;
pub mod system;
pub mod task;
pub mod tendon;
