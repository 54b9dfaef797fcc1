//! The flag groups the subcommands share: the bus ([`BusArgs`]), the safety limits ([`LimitArgs`]) and the
//! camera ([`CameraArgs`]), each defined once.

use std::path::PathBuf;

use clap::{Args, ValueEnum};

use crate::safety::{
    PositionMode, DEFAULT_MAX_ACCELERATION_RPM2, DEFAULT_MAX_CURRENT_A, DEFAULT_MAX_SPEED_RPM,
};
use crate::xm430::FACTORY_BAUD;

/// The serial bus flags.
#[derive(Debug, Clone, Args)]
pub struct BusArgs {
    /// Serial port of the U2D2 (e.g. /dev/ttyUSB0), or an emulator's pty path.
    #[arg(long, value_name = "PATH")]
    pub port: Option<PathBuf>,
    /// Baud rate of the motors (the XM430's factory setting by default).
    #[arg(long, value_name = "BAUD", default_value_t = FACTORY_BAUD)]
    pub baud: u32,
    /// Wait for a motor's reply beyond its transfer time, ms (34 as in ROBOTIS' SDK; raise it for an
    /// emulated bus on a loaded machine).
    #[arg(long, value_name = "MS", default_value_t = crate::bus::DEFAULT_REPLY_TIMEOUT.as_millis() as u64)]
    pub reply_timeout_ms: u64,
}

impl BusArgs {
    /// The port, which this subcommand needs.
    pub fn required_port(&self) -> Result<&std::path::Path, String> {
        self.port
            .as_deref()
            .ok_or_else(|| "--port is required (see `softrod-real ports`)".to_string())
    }

    /// Opens the bus at `--port` with these settings.
    pub fn open(&self) -> Result<crate::bus::MotorBus, Box<dyn std::error::Error + Send + Sync>> {
        let mut bus = crate::bus::MotorBus::open(self.required_port()?, self.baud)?;
        bus.set_reply_timeout(std::time::Duration::from_millis(self.reply_timeout_ms));
        Ok(bus)
    }
}

/// The safety limits (docs/hardware.md, "Safety"); for `serve` they are the ceiling of every client.
#[derive(Debug, Clone, Args)]
pub struct LimitArgs {
    /// How the motors hold a goal: current-based (mode 5, the motor caps its own current) or
    /// extended-position (mode 4, only the host checks the current).
    #[arg(long, value_enum, default_value_t = PositionMode::CurrentBased)]
    pub position_mode: PositionMode,
    /// Travel limit: goals may be at most this far from the zero (the calibration's, else the present position), ticks.
    #[arg(long, default_value_t = 8192, value_name = "TICKS")]
    pub max_travel_ticks: i32,
    /// Current (tension) limit, A: the motors' Current Limit and Goal Current in current-based mode; above it
    /// the host turns torque off.
    #[arg(long, default_value_t = DEFAULT_MAX_CURRENT_A, value_name = "A")]
    pub max_current_a: f64,
    /// Profile Velocity: the fastest a motor approaches a goal, rev/min at the horn.
    #[arg(long, default_value_t = DEFAULT_MAX_SPEED_RPM, value_name = "RPM")]
    pub max_speed_rpm: f64,
    /// Profile Acceleration: the largest acceleration towards a goal, rev/min².
    #[arg(long, default_value_t = DEFAULT_MAX_ACCELERATION_RPM2, value_name = "RPM2")]
    pub max_acceleration_rpm2: f64,
    /// Host watchdog: torque goes off if no command is sent for this long, ms.
    #[arg(long, default_value_t = 500, value_name = "MS")]
    pub watchdog_ms: u64,
    /// The motors' own Bus Watchdog, ms (20..=2540, 0 = off): if the bus is silent this long (the host died),
    /// they stop and hold where they are.
    #[arg(long, default_value_t = 1000, value_name = "MS")]
    pub motor_watchdog_ms: u64,
}

impl LimitArgs {
    /// Copies these limits into a hardware config.
    pub fn apply(&self, hw: &mut crate::env::config::HardwareConfig) {
        hw.position_mode = self.position_mode;
        hw.max_travel_ticks = self.max_travel_ticks;
        hw.max_current_a = self.max_current_a;
        hw.max_speed_rpm = self.max_speed_rpm;
        hw.max_acceleration_rpm2 = self.max_acceleration_rpm2;
        hw.watchdog_ms = self.watchdog_ms;
        hw.motor_watchdog_ms = self.motor_watchdog_ms;
    }
}

/// Where the camera frames come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum CameraChoice {
    /// No camera: the tracking fields stay masked.
    None,
    /// The synthetic camera filming the emulated arm's digital twin (needs --emulate).
    Synthetic,
    /// A V4L2 device, /dev/video<--camera-device> (needs --intrinsics).
    Device,
}

/// The camera flags.
#[derive(Debug, Clone, Args)]
pub struct CameraArgs {
    /// The camera source.
    #[arg(long, value_enum, default_value_t = CameraChoice::None)]
    pub camera: CameraChoice,
    /// The V4L2 device index of `--camera device`.
    #[arg(long, default_value_t = 0, value_name = "N")]
    pub camera_device: i32,
    /// Camera calibration JSON (softrod-real calibrate-camera).
    #[arg(long, value_name = "FILE")]
    pub intrinsics: Option<PathBuf>,
    /// Tracker config JSON (model_from_base_marker, corner refinement).
    #[arg(long, value_name = "FILE")]
    pub tracker_config: Option<PathBuf>,
    /// Track a frame every this many steps.
    #[arg(long, default_value_t = 1, value_name = "N")]
    pub camera_every_steps: u32,
}

impl CameraArgs {
    /// Copies the camera settings into a hardware config.
    pub fn apply(&self, hw: &mut crate::env::config::HardwareConfig) {
        use crate::env::config::CameraSource;
        hw.camera.source = match self.camera {
            CameraChoice::None => CameraSource::None,
            CameraChoice::Synthetic => CameraSource::Synthetic,
            CameraChoice::Device => CameraSource::Device(self.camera_device),
        };
        hw.camera.intrinsics = self.intrinsics.clone();
        hw.camera.tracker = self.tracker_config.clone();
        hw.camera.every_steps = self.camera_every_steps;
    }
}

/// Everything that opens the arm for an environment or a replay: the bus or its emulation, the motors, the
/// zero calibration, the limits, the camera and the torque permission.
#[derive(Debug, Clone, Args)]
pub struct ArmArgs {
    /// Emulate the bus on a pty (with the digital twin) instead of opening --port.
    #[arg(long)]
    pub emulate: bool,
    /// The bus (--port is ignored with --emulate).
    #[command(flatten)]
    pub bus: BusArgs,
    /// Motor ids in tendon order.
    #[arg(long, value_delimiter = ',', default_value = "1,2,3", value_name = "ID,...")]
    pub ids: Vec<u8>,
    /// Zero calibration file (softrod-real calibrate).
    #[arg(long, value_name = "FILE")]
    pub calibration: Option<PathBuf>,
    /// The safety limits.
    #[command(flatten)]
    pub limits: LimitArgs,
    /// The camera.
    #[command(flatten)]
    pub camera: CameraArgs,
    /// Allow torque. Without it nothing moves.
    #[arg(long)]
    pub enable_torque: bool,
}

impl ArmArgs {
    /// The hardware settings these flags give (checked).
    pub fn hardware(&self) -> Result<crate::env::config::HardwareConfig, String> {
        let mut hw = crate::env::config::HardwareConfig {
            emulate: self.emulate,
            port: self.bus.port.clone(),
            baud: self.bus.baud,
            reply_timeout_ms: self.bus.reply_timeout_ms,
            ids: self.ids.clone(),
            calibration: self.calibration.clone(),
            enable_torque: self.enable_torque,
            ..Default::default()
        };
        if hw.spools.len() != hw.ids.len() {
            hw.spools = vec![hw.spools[0]; hw.ids.len()];
        }
        self.limits.apply(&mut hw);
        self.camera.apply(&mut hw);
        hw.validate()?;
        Ok(hw)
    }
}
