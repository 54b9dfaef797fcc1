//! `softrod-real hold`: move motors to goal ticks in extended position mode, wait until reached or a time
//! limit, then turn torque off. Torque is enabled only with `--enable-torque`.

use super::{CliResult, PortArgs};
use crate::calib::Calibration;
use crate::safety::{interrupt_flag, SafeBus, SafetyLimits, TorquePermission};
use crate::xm430::{current_a_to_raw, OperatingMode, MODEL_NUMBER_XM430_W210};
use std::io::Write;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

/// Pause between position reads while waiting, s (well inside the default 500 ms watchdog).
const POLL_PERIOD: Duration = Duration::from_millis(10);

/// Flags of `hold`.
#[derive(Debug, clap::Args)]
pub struct HoldArgs {
    /// The port.
    #[command(flatten)]
    pub port: PortArgs,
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
    /// Travel limit: goals may be at most this far from the zero (the calibration's, else the present position), ticks.
    #[arg(long, default_value_t = 8192, value_name = "TICKS")]
    pub max_travel_ticks: i32,
    /// Current (tension) limit, A: above it torque goes off.
    #[arg(long, default_value_t = crate::safety::DEFAULT_MAX_CURRENT_A, value_name = "A")]
    pub max_current_a: f64,
    /// Use current-based position mode (5) with Current Limit set to --max-current-a, instead of extended position (4).
    #[arg(long)]
    pub current_based: bool,
    /// Watchdog: torque goes off if the loop sends no command for this long, ms.
    #[arg(long, default_value_t = 500, value_name = "MS")]
    pub watchdog_ms: u64,
    /// The motors' own Bus Watchdog, ms (20..=2540, 0 = off): they stop if the bus is silent this long.
    #[arg(long, default_value_t = 1000, value_name = "MS")]
    pub motor_watchdog_ms: u64,
    /// Zero calibration file: travel limits are centred on its zeros (its ids must match --ids).
    #[arg(long, value_name = "FILE")]
    pub calibration: Option<std::path::PathBuf>,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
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
    if args.tolerance_ticks < 0 || args.max_travel_ticks < 0 {
        return Err("--tolerance-ticks and --max-travel-ticks must not be negative".into());
    }
    let interrupted = interrupt_flag()?;
    let mut bus = args.port.open()?;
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
    let mut limits = SafetyLimits::symmetric(&args.ids, &centers, args.max_travel_ticks);
    limits.max_current_a = args.max_current_a;
    let mut arm = SafeBus::new(
        bus,
        &args.ids,
        limits,
        TorquePermission::Granted,
        Some(Duration::from_millis(args.watchdog_ms)),
    )?;

    let (mode, current_raw) = if args.current_based {
        let raw = current_a_to_raw(args.max_current_a)
            .ok_or("--max-current-a must be a non-negative number of amperes")?;
        (OperatingMode::CurrentBasedPosition, Some(raw))
    } else {
        (OperatingMode::ExtendedPosition, None)
    };
    arm.configure(|bus, ids| {
        for &id in ids {
            bus.set_operating_mode(id, mode)?;
            if let Some(raw) = current_raw {
                bus.set_current_limit(id, raw)?;
            }
        }
        Ok(())
    })?;
    if args.motor_watchdog_ms > 0 {
        arm.arm_motor_watchdog(Duration::from_millis(args.motor_watchdog_ms))?;
    }
    arm.enable_torque()?;
    arm.write_goals(&args.ticks)?;

    let start = Instant::now();
    let (present, reached) = loop {
        if interrupted.load(Ordering::SeqCst) {
            return Err(arm.interrupt().into());
        }
        let present = arm.read_positions()?;
        arm.read_currents()?;
        let reached = present
            .iter()
            .zip(&args.ticks)
            .all(|(p, g)| (p - g).abs() <= args.tolerance_ticks);
        if reached || start.elapsed().as_secs_f64() >= args.seconds {
            break (present, reached);
        }
        std::thread::sleep(POLL_PERIOD);
    };
    let elapsed_s = start.elapsed().as_secs_f64();
    arm.disable_torque()?;

    if args.json {
        let doc = serde_json::json!({
            "port": args.port.port, "ids": args.ids, "goal_ticks": args.ticks, "present_ticks": present,
            "reached": reached, "tolerance_ticks": args.tolerance_ticks, "elapsed_s": elapsed_s, "torque": "off",
        });
        writeln!(out, "{doc}")?;
    } else {
        writeln!(
            out,
            "{} after {elapsed_s:.3} s (tolerance {} ticks); torque off",
            if reached { "reached" } else { "NOT reached" },
            args.tolerance_ticks
        )?;
        writeln!(out, "id\tgoal\tpresent")?;
        for ((id, g), p) in args.ids.iter().zip(&args.ticks).zip(&present) {
            writeln!(out, "{id}\t{g}\t{p}")?;
        }
    }
    Ok(())
}
