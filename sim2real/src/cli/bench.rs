//! `softrod-real bench`: bus cycle rate (one sync write of Goal Position + one sync read of Present
//! Position) over the emulated pty bus, printed as JSON. A pty ignores the baud rate, so the figures are
//! the software + kernel floor; the `wire_us` field gives what the bytes alone would take on RS-485.

use super::CliResult;
use crate::bus::MotorBus;
use crate::emulated::{EmulatedBus, EmulatorConfig};
use crate::xm430::OperatingMode;
use std::io::Write;
use std::time::Instant;

/// Warm-up cycles before timing.
const WARMUP_CYCLES: usize = 50;

/// Flags of `bench`.
#[derive(Debug, clap::Args)]
pub struct BenchArgs {
    /// Timed cycles per baud rate.
    #[arg(long, default_value_t = 2000)]
    pub cycles: usize,
    /// Baud rates to run at, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "57600,1000000")]
    pub bauds: Vec<u32>,
    /// Emulated motor ids.
    #[arg(long, value_delimiter = ',', default_value = "1,2,3")]
    pub ids: Vec<u8>,
}

/// Bytes on the wire per cycle for `n` motors: sync write of a 4-byte register (14 + 5n), sync read
/// instruction (14 + n), and n status packets of 4 data bytes (15 each).
pub fn cycle_bytes(n: usize) -> usize {
    (14 + 5 * n) + (14 + n) + 15 * n
}

/// Runs the benchmark.
pub fn run(args: BenchArgs, out: &mut dyn Write) -> CliResult {
    if args.cycles == 0 || args.ids.is_empty() {
        return Err("--cycles and --ids must be non-empty".into());
    }
    let mut results = Vec::new();
    for &baud in &args.bauds {
        let emulator = EmulatedBus::spawn(EmulatorConfig::new(&args.ids, baud))?;
        let mut bus = MotorBus::open(emulator.path(), baud)?;
        // Generous: the benchmark measures cycles, it does not test timeouts (a loaded machine can
        // deschedule the emulator thread for tens of ms).
        bus.set_reply_timeout(std::time::Duration::from_secs(1));
        for &id in &args.ids {
            bus.set_return_delay_time(id, 0)?;
            bus.set_operating_mode(id, OperatingMode::ExtendedPosition)?;
        }
        bus.set_torque(&args.ids, true)?;
        let mut samples_us = Vec::with_capacity(args.cycles);
        for i in 0..WARMUP_CYCLES + args.cycles {
            let goal = ((i % 200) as i32) * 10;
            let goals: Vec<(u8, i32)> = args.ids.iter().map(|&id| (id, goal)).collect();
            let t = Instant::now();
            bus.sync_write_goal_positions(&goals)?;
            bus.sync_read_present_positions(&args.ids)?;
            if i >= WARMUP_CYCLES {
                samples_us.push(t.elapsed().as_secs_f64() * 1e6);
            }
        }
        bus.set_torque(&args.ids, false)?;
        let total_s: f64 = samples_us.iter().sum::<f64>() / 1e6;
        samples_us.sort_by(f64::total_cmp);
        let pct = |p: f64| samples_us[((samples_us.len() - 1) as f64 * p).round() as usize];
        let bytes = cycle_bytes(args.ids.len());
        results.push(serde_json::json!({
            "baud": baud,
            "cycles": args.cycles,
            "cycles_per_s": args.cycles as f64 / total_s,
            "us_per_cycle_mean": total_s * 1e6 / args.cycles as f64,
            "us_per_cycle_p50": pct(0.5),
            "us_per_cycle_p99": pct(0.99),
            "bytes_per_cycle": bytes,
            "wire_us": (bytes * 10) as f64 / f64::from(baud) * 1e6,
        }));
    }
    let doc = serde_json::json!({
        "benchmark": "bus_cycle",
        "cycle": "sync write Goal Position + sync read Present Position",
        "motors": args.ids.len(),
        "transport": "emulated XM430 on a pseudo-terminal: the baud rate is ignored, return delay time 0",
        "results": results,
    });
    writeln!(out, "{doc}")?;
    Ok(())
}

#[cfg(test)]
mod tests {
    #[test] // 3 motors: sync write 29 B, sync read 17 B, 3 replies × 15 B = 45 B → 91 B (see docs/hardware.md).
    fn cycle_bytes_for_three_motors() {
        assert_eq!(super::cycle_bytes(3), 91);
    }
}
