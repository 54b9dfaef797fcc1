//! `softrod-real serve`: the real arm (or, with `--emulate`, the emulated bus + its digital twin filmed by the
//! synthetic camera) served as `softrod/RealArm-v0` on the same Zenoh key space and frames as
//! `softrod-server` (its handler and serve loop), so clients only change the address/name.

use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::Duration;

use softrod_server::config::{zenoh_config, ServeArgs};
use softrod_server::handler::Handler;

use super::CliResult;
use crate::env::config::{CameraSource, HardwareConfig};
use crate::env::factory::RealArmFactory;
use crate::safety::interrupt_flag;

/// How often the shutdown future looks at the interrupt flag.
const SHUTDOWN_POLL: Duration = Duration::from_millis(50);

/// Flags of `serve`.
#[derive(Debug, clap::Args)]
pub struct ServeRealArgs {
    /// The server flags of softrod-server (listen, name, limits).
    #[command(flatten)]
    pub serve: ServeArgs,
    /// Emulate the bus on a pty (with the digital twin) instead of opening --port.
    #[arg(long)]
    pub emulate: bool,
    /// Serial port of the U2D2 (e.g. /dev/ttyUSB0).
    #[arg(long, value_name = "PATH")]
    pub port: Option<PathBuf>,
    /// Baud rate of the motors.
    #[arg(long, default_value_t = 57_600)]
    pub baud: u32,
    /// Motor ids in tendon order.
    #[arg(long, value_delimiter = ',', default_value = "1,2,3", value_name = "ID,...")]
    pub ids: Vec<u8>,
    /// Zero calibration file (softrod-real calibrate).
    #[arg(long, value_name = "FILE")]
    pub calibration: Option<PathBuf>,
    /// Camera: none, synthetic (films the twin; needs --emulate) or a V4L2 device index.
    #[arg(long, default_value = "none", value_name = "none|synthetic|N")]
    pub camera: String,
    /// Camera calibration JSON (softrod-real calibrate-camera).
    #[arg(long, value_name = "FILE")]
    pub intrinsics: Option<PathBuf>,
    /// Tracker config JSON (model_from_base_marker, corner refinement).
    #[arg(long, value_name = "FILE")]
    pub tracker_config: Option<PathBuf>,
    /// Track a frame every this many steps.
    #[arg(long, default_value_t = 1, value_name = "N")]
    pub camera_every_steps: u32,
    /// Allow torque (clients cannot enable torque otherwise).
    #[arg(long)]
    pub enable_torque: bool,
    /// Do not pace steps to the wall clock (emulation only makes sense of this).
    #[arg(long)]
    pub no_realtime: bool,
}

impl ServeRealArgs {
    /// The hardware defaults these flags give (clients may override fields in `config.hardware`).
    pub fn hardware(&self) -> Result<HardwareConfig, String> {
        let mut hw = HardwareConfig {
            emulate: self.emulate,
            port: self.port.clone(),
            baud: self.baud,
            ids: self.ids.clone(),
            calibration: self.calibration.clone(),
            enable_torque: self.enable_torque,
            realtime: !self.no_realtime,
            ..HardwareConfig::default()
        };
        if hw.spools.len() != hw.ids.len() {
            hw.spools = vec![hw.spools[0]; hw.ids.len()];
        }
        hw.camera.source = match self.camera.as_str() {
            "none" => CameraSource::None,
            "synthetic" => CameraSource::Synthetic,
            n => CameraSource::Device(
                n.parse()
                    .map_err(|_| format!("--camera {n:?}: expected none, synthetic or a device index"))?,
            ),
        };
        hw.camera.intrinsics = self.intrinsics.clone();
        hw.camera.tracker = self.tracker_config.clone();
        hw.camera.every_steps = self.camera_every_steps;
        hw.validate()?;
        Ok(hw)
    }
}

/// Runs `serve` until Ctrl-C/SIGTERM (the arm's torque goes off when its batch is dropped).
pub fn run(args: ServeRealArgs, out: &mut dyn std::io::Write) -> CliResult {
    args.serve.validate()?;
    let hardware = args.hardware()?;
    let interrupted = interrupt_flag()?;
    let zconf = zenoh_config(&args.serve.zenoh)?;
    let factory = RealArmFactory::new(hardware, args.enable_torque);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .thread_name(|i| format!("softrod-real-{i}"))
        .build()
        .map(Arc::new)
        .map_err(|e| format!("cannot build the thread pool: {e}"))?;
    let handler = Arc::new(Handler::new(
        &args.serve.name,
        Box::new(factory),
        pool,
        args.serve.limits(),
    ));
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .map_err(|e| format!("cannot start the tokio runtime: {e}"))?;
    writeln!(
        out,
        "{}",
        serde_json::json!({"serving": crate::env::config::REAL_ARM_V0, "name": args.serve.name,
                           "emulate": args.emulate, "camera": args.camera})
    )?;
    out.flush()?;
    let shutdown = async move {
        while !interrupted.load(Ordering::SeqCst) {
            tokio::time::sleep(SHUTDOWN_POLL).await;
        }
    };
    runtime.block_on(softrod_server::serve::serve(
        Arc::clone(&handler),
        zconf,
        args.serve.reap_period(),
        shutdown,
    ))?;
    handler.close_all();
    Ok(())
}
