//! `softrod-real hold`: move motors to goal ticks in a position mode (current-based by default), wait until
//! reached or a time limit, then turn torque off. Torque is enabled only with `--enable-torque`; a torque-off
//! that fails is an error (non-zero exit) whatever happened before.

use super::{BusArgs, CliResult, LimitArgs};
use crate::calib::Calibration;
use crate::safety::{interrupt_flag, MotionProfile, SafeBus, SafetyError, SafetyLimits, TorquePermission};
use crate::xm430::MODEL_NUMBER_XM430_W210;
use std::io::Write;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Pause between position reads while waiting, s (well inside the default 500 ms watchdog).
const POLL_PERIOD: Duration = Duration::from_millis(10);

/// Flags of `hold`.
#[derive(Debug, clap::Args)]
pub struct HoldArgs {
    /// The bus.
    #[command(flatten)]
    pub bus: BusArgs,
    /// Motor ids, comma-separated (e.g. 1,2,3).
    #[arg(long, value_delimiter = ',', required = true, value_name = "ID,...")]
    pub ids: Vec<u8>,
    /// Goal positions in ticks, one per id (4096 per revolution; may be negative).
    #[arg(
        long,
        value_delimiter = ',',
        required = true,
        allow_negative_numbers = true,
        value_name = "TICKS,..."
    )]
    pub ticks: Vec<i32>,
    /// Allow torque. Without this flag nothing moves and the command refuses.
    #[arg(long)]
    pub enable_torque: bool,
    /// Longest time to hold, s.
    #[arg(long, value_name = "S")]
    pub seconds: f64,
    /// A motor has reached its goal when |present − goal| ≤ this, ticks.
    #[arg(long, default_value_t = 10, value_name = "TICKS")]
    pub tolerance_ticks: i32,
    /// The safety limits.
    #[command(flatten)]
    pub limits: LimitArgs,
    /// Zero calibration file: travel limits are centred on its zeros (its ids must match --ids).
    #[arg(long, value_name = "FILE")]
    pub calibration: Option<std::path::PathBuf>,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

/// What a hold ended with.
struct Held {
    present: Vec<i32>,
    reached: bool,
    elapsed_s: f64,
}

/// Runs `hold`.
pub fn run(args: HoldArgs, out: &mut dyn Write) -> CliResult {
    if !args.enable_torque {
        return Err("refusing to hold: torque is never enabled without --enable-torque (nothing was written to the motors)".into());
    }
    if args.ids.len() != args.ticks.len() {
        return Err(format!(
            "{} ids but {} goal ticks; give one goal per id",
            args.ids.len(),
            args.ticks.len()
        )
        .into());
    }
    if !(args.seconds.is_finite() && args.seconds > 0.0) {
        return Err(format!("--seconds must be a positive number, got {}", args.seconds).into());
    }
    if args.tolerance_ticks < 0 || args.limits.max_travel_ticks < 0 {
        return Err("--tolerance-ticks and --max-travel-ticks must not be negative".into());
    }
    let profile = MotionProfile::from_limits(args.limits.max_speed_rpm, args.limits.max_acceleration_rpm2)
        .map_err(|e| format!("--{}", e.replace('_', "-")))?;
    let interrupted = interrupt_flag()?;
    let mut bus = args.bus.open()?;
    for &id in &args.ids {
        bus.expect_model(id, MODEL_NUMBER_XM430_W210)?;
    }
    bus.set_torque(&args.ids, false)?;
    let centers = match &args.calibration {
        Some(path) => {
            let c = Calibration::load(path)?;
            if c.ids() != args.ids {
                return Err(format!(
                    "calibration {} is for motors {:?}, not {:?}",
                    path.display(),
                    c.ids(),
                    args.ids
                )
                .into());
            }
            c.motors.iter().map(|m| m.zero_ticks).collect()
        }
        None => bus.sync_read_present_positions(&args.ids)?.values,
    };
    let mut limits = SafetyLimits::symmetric(&args.ids, &centers, args.limits.max_travel_ticks);
    limits.max_current_a = args.limits.max_current_a;
    limits.profile = profile;
    let mut arm = SafeBus::new(
        bus,
        &args.ids,
        limits,
        TorquePermission::Granted,
        Some(Duration::from_millis(args.limits.watchdog_ms)),
    )?;
    let held = hold(&mut arm, &args, &interrupted);
    // Torque off on every path; its failure outranks whatever the hold ended with.
    let off = arm.shutdown();
    let held = match (held, off) {
        (_, Err(off)) => return Err(off.into()),
        (Err(e), Ok(())) => return Err(e.into()),
        (Ok(h), Ok(())) => h,
    };
    if args.json {
        let doc = serde_json::json!({
            "port": args.bus.port, "ids": args.ids, "goal_ticks": args.ticks, "present_ticks": held.present,
            "reached": held.reached, "tolerance_ticks": args.tolerance_ticks, "elapsed_s": held.elapsed_s,
            "position_mode": args.limits.position_mode, "torque": "off",
        });
        writeln!(out, "{doc}")?;
    } else {
        writeln!(
            out,
            "{} after {:.3} s (tolerance {} ticks); torque off",
            if held.reached { "reached" } else { "NOT reached" },
            held.elapsed_s,
            args.tolerance_ticks
        )?;
        writeln!(out, "id\tgoal\tpresent")?;
        for ((id, g), p) in args.ids.iter().zip(&args.ticks).zip(&held.present) {
            writeln!(out, "{id}\t{g}\t{p}")?;
        }
    }
    Ok(())
}

/// Sets the mode, arms the motors' watchdog, enables torque, writes the goals and polls until reached or timed out.
fn hold(arm: &mut SafeBus, args: &HoldArgs, interrupted: &AtomicBool) -> Result<Held, SafetyError> {
    arm.set_position_mode(args.limits.position_mode)?;
    if args.limits.motor_watchdog_ms > 0 {
        arm.arm_motor_watchdog(Duration::from_millis(args.limits.motor_watchdog_ms))?;
    }
    arm.enable_torque()?;
    arm.write_goals(&args.ticks)?;
    let start = Instant::now();
    loop {
        if interrupted.load(Ordering::SeqCst) {
            return Err(arm.interrupt());
        }
        let present = arm.read_positions()?;
        arm.read_currents()?;
        let reached = present
            .iter()
            .zip(&args.ticks)
            .all(|(p, g)| (p - g).abs() <= args.tolerance_ticks);
        if reached || start.elapsed().as_secs_f64() >= args.seconds {
            return Ok(Held {
                present,
                reached,
                elapsed_s: start.elapsed().as_secs_f64(),
            });
        }
        std::thread::sleep(POLL_PERIOD);
    }
}
