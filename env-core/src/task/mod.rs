//! Gravity-compensation tasks: a gravity-free reference rod, a gravity-loaded plant rod driven by the
//! model-based feedforward (by default the stable `gravity_compensation` law) plus a residual action, and
//! optionally an uncompensated baseline.

pub mod batch;
pub mod compiled;
pub mod config;
pub mod dynamics;
pub mod instance;
pub mod layout;
pub mod metrics;
pub mod options;
pub mod randomization;
pub mod reference;
pub mod render;
pub mod static_optimal;

pub use compiled::CompiledTask;
pub use config::{LateralTendons, PeriodStart, RewardWeights, TaskConfig};
pub use dynamics::{Actuation, TaskDynamics, TaskRods};
pub use instance::{StepResult, TaskInstance};
pub use layout::Layout;
pub use options::{parse_reset_options, ResetOptions};
pub use randomization::{Randomization, RandomizationSample};
pub use reference::{ReferenceProfile, ReferenceSpec};
