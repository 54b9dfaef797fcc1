//! softrod-sim2real: the real arm (Dynamixel XM430 bus and ArUco camera) behind the softrod API.
//!
//! - [`xm430`]: the control table, modes, units, tendon spool (pure).
//! - [`bus`]: the motor bus over dynamixel2 (protocol 2.0).
//! - [`calib`]: the zero calibration file.
//! - [`safety`]: limits, watchdog, torque-off on every exit path.
//! - `emulated` (feature `emulate`, default): an emulated XM430 bus on a pseudo-terminal and the rod's digital
//!   twin, for tests and demos.
//! - [`env`]: `softrod/RealArm-v0`, the arm as a `VecEnv`, and its server factory (the camera is optional).
//! - [`markers`]: the linkage marker layout.
//! - `camera` (feature `camera`, default; system OpenCV): ArUco tracking, calibration, synthetic camera.
//!
//! A motors-only build (`--no-default-features`) needs neither OpenCV nor clang: `softrod-real` with `ports`,
//! `scan`, `hold`, `calibrate` and `serve` (RealArm-v0 with `hardware.camera.source = none`).
//! - [`output`]: output files written atomically (temporary file + rename).
//! - [`cli`]: the `softrod-real` subcommands.

pub mod bus;
pub mod calib;
#[cfg(feature = "camera")]
pub mod camera;
pub mod cli;
#[cfg(feature = "emulate")]
pub mod emulated;
pub mod env;
pub mod markers;
pub mod output;
pub mod safety;
pub mod xm430;
