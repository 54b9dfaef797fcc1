//! `softrod-real serve`: the real arm (or, with `--emulate`, the emulated bus + its digital twin filmed by the
//! synthetic camera) served as `softrod/RealArm-v0` on the same Zenoh key space and frames as
//! `softrod-server` (its handler and serve loop), so clients only change the address/name.

use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::Duration;

use softrod_server::config::{zenoh_config, ServeArgs};
use softrod_server::handler::Handler;

use super::ArmArgs;
use super::CliResult;
use crate::env::config::HardwareConfig;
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
    /// The arm: bus or emulation, motors, calibration, limits (the ceiling of every client's `hardware`
    /// settings), camera, torque permission (clients cannot enable torque otherwise).
    #[command(flatten)]
    pub arm: ArmArgs,
    /// Do not pace steps to the wall clock (emulation only makes sense of this).
    #[arg(long)]
    pub no_realtime: bool,
}

impl ServeRealArgs {
    /// The hardware settings these flags give: every batch's defaults and the ceiling of its limits.
    pub fn hardware(&self) -> Result<HardwareConfig, String> {
        let mut hw = self.arm.hardware()?;
        hw.realtime = !self.no_realtime;
        Ok(hw)
    }
}

/// Runs `serve` until Ctrl-C/SIGTERM (the arm's torque goes off when its batch is dropped).
pub fn run(args: ServeRealArgs, out: &mut dyn std::io::Write) -> CliResult {
    args.serve.validate()?;
    let hardware = args.hardware()?;
    let interrupted = interrupt_flag()?;
    let zconf = zenoh_config(&args.serve.zenoh)?;
    let factory = RealArmFactory::new(hardware.clone(), args.arm.enable_torque);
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
                           "emulate": args.arm.emulate, "camera": hardware.camera.source,
                           "limits": {"position_mode": hardware.position_mode, "max_travel_ticks": hardware.max_travel_ticks,
                                      "max_current_a": hardware.max_current_a, "max_speed_rpm": hardware.max_speed_rpm,
                                      "max_acceleration_rpm2": hardware.max_acceleration_rpm2,
                                      "watchdog_ms": hardware.watchdog_ms, "motor_watchdog_ms": hardware.motor_watchdog_ms}})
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
