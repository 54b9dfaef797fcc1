//! The `softrod-real` command line: one [`Command`] variant per subcommand, one module each.
//!
//! Every subcommand writes its result to the given output (stdout in the binary), as text or, with
//! `--json`, as one JSON document; errors come back as values and the binary prints them and exits 1.

pub mod args;
#[cfg(feature = "emulate")]
pub mod bench;
pub mod calibrate;
#[cfg(feature = "emulate")]
pub mod emulate;
pub mod hold;
pub mod ports;
#[cfg(feature = "camera")]
pub mod replay;
pub mod scan;
pub mod serve;

use clap::{Parser, Subcommand};
use std::io::Write;

/// Result of a subcommand.
pub type CliResult = Result<(), Box<dyn std::error::Error + Send + Sync>>;

/// softrod-real: the real tendon-driven arm (Dynamixel XM430 bus) for softrod.
#[derive(Debug, Parser)]
#[command(name = "softrod-real", version, about)]
pub struct Cli {
    /// The subcommand.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
// Parsed once per process: the size of the largest variant (serve's flags) does not matter.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Subcommand)]
pub enum Command {
    /// List serial ports (U2D2 boards show up as USB ports, e.g. /dev/ttyUSB0).
    Ports(ports::PortsArgs),
    /// Find the motors on a bus: id, model number, model name, firmware.
    Scan(scan::ScanArgs),
    /// Move motors to goal positions (current-based or extended position mode, with the motion profile) and hold them until reached or a time limit.
    Hold(hold::HoldArgs),
    /// Record the zero calibration (rod straight, tendons just taut; torque off) to a JSON file.
    Calibrate(calibrate::CalibrateArgs),
    /// Run an emulated XM430 bus on a pseudo-terminal until killed; prints the port path to open.
    #[cfg(feature = "emulate")]
    Emulate(emulate::EmulateArgs),
    /// Measure the bus cycle rate (sync write + sync read of the motors) over the emulated bus, as JSON.
    #[cfg(feature = "emulate")]
    Bench(bench::BenchArgs),
    /// Serve the arm (or its emulation) as softrod/RealArm-v0 on the softrod-server Zenoh API.
    Serve(serve::ServeRealArgs),
    /// Play a tendon-length trajectory on the motors and compare camera-tracked with simulated linkages.
    #[cfg(feature = "camera")]
    Replay(replay::ReplayArgs),
    /// Track the linkage markers in an image, a video or a camera device.
    #[cfg(feature = "camera")]
    Track(crate::camera::cli::TrackArgs),
    /// Calibrate the camera from checkerboard images.
    #[cfg(feature = "camera")]
    CalibrateCamera(crate::camera::cli::CalibrateCameraArgs),
}

pub use args::{ArmArgs, BusArgs, CameraArgs, CameraChoice, LimitArgs};

/// Runs a parsed command line, writing results to `out`.
pub fn run(cli: Cli, out: &mut dyn Write) -> CliResult {
    match cli.command {
        Command::Ports(a) => ports::run(a, out),
        Command::Scan(a) => scan::run(a, out),
        Command::Hold(a) => hold::run(a, out),
        Command::Calibrate(a) => calibrate::run(a, out),
        #[cfg(feature = "emulate")]
        Command::Emulate(a) => emulate::run(a, out),
        #[cfg(feature = "emulate")]
        Command::Bench(a) => bench::run(a, out),
        Command::Serve(a) => serve::run(a, out),
        #[cfg(feature = "camera")]
        Command::Replay(a) => replay::run(a, out),
        #[cfg(feature = "camera")]
        Command::Track(a) => {
            let mut out = out;
            crate::camera::cli::run_track(&a, &mut out)?;
            Ok(())
        }
        #[cfg(feature = "camera")]
        Command::CalibrateCamera(a) => {
            let mut out = out;
            crate::camera::cli::run_calibrate_camera(&a, &mut out)?;
            Ok(())
        }
    }
}
