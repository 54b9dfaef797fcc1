//! softrod-sim2real: the real arm (Dynamixel XM430 bus and ArUco camera) behind the softrod API.
//!
//! - [`xm430`]: the control table, modes, units, tendon spool (pure).
//! - [`bus`]: the motor bus over dynamixel2 (protocol 2.0).
//! - [`calib`]: the zero calibration file.
//! - [`safety`]: limits, watchdog, torque-off on every exit path.
//! - [`emulated`]: an emulated XM430 bus on a pseudo-terminal, for tests and demos.
//! - `env` (feature `camera`): `softrod/RealArm-v0`, the arm as a `VecEnv`, and its server factory.
//! - `camera` (feature `camera`, default): ArUco tracking, calibration, synthetic camera.
//! - [`cli`]: the `softrod-real` subcommands.

pub mod bus;
pub mod calib;
#[cfg(feature = "camera")]
pub mod camera;
pub mod cli;
pub mod emulated;
#[cfg(feature = "camera")]
pub mod env;
pub mod safety;
pub mod xm430;
