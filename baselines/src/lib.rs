//! softrod-baselines: the thesis experiments (static and dynamic gravity-compensation sweeps over the
//! reference tension u_r, thesis §V, Figs. 8–12) as library calls, with CSV, SVG plots and manifests.

pub mod agreement;
pub mod atomic;
pub mod demo;
pub mod dynamic_sweep;
pub mod error;
pub mod figures;
pub mod linkages;
pub mod manifest;
pub mod output;
pub mod plots;
pub mod range;
pub mod setup;
pub mod static_sweep;
pub mod stats;
pub mod table;

pub use error::ExperimentError;
pub use range::URefRange;
pub use setup::ExperimentSetup;
