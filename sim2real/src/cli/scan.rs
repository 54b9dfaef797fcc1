//! `softrod-real scan`: the motors on a bus.

use super::{BusArgs, CliResult};
use crate::xm430::{model_name, MAX_MOTOR_ID};
use std::io::Write;

/// Flags of `scan`.
#[derive(Debug, clap::Args)]
pub struct ScanArgs {
    /// The bus.
    #[command(flatten)]
    pub bus: BusArgs,
    /// Lowest id to look for.
    #[arg(long, default_value_t = 0)]
    pub first_id: u8,
    /// Highest id to look for (at most 252).
    #[arg(long, default_value_t = MAX_MOTOR_ID)]
    pub last_id: u8,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Scans and prints the motors found.
pub fn run(args: ScanArgs, out: &mut dyn Write) -> CliResult {
    let mut bus = args.bus.open()?;
    let motors = bus.scan(args.first_id..=args.last_id)?;
    if args.json {
        let rows: Vec<serde_json::Value> = motors
            .iter()
            .map(|m| serde_json::json!({"id": m.id, "model_number": m.model_number, "model": model_name(m.model_number), "firmware": m.firmware}))
            .collect();
        writeln!(
            out,
            "{}",
            serde_json::json!({"port": args.bus.port, "baud": args.bus.baud, "motors": rows})
        )?;
    } else if motors.is_empty() {
        writeln!(
            out,
            "no motors answered on {} at {} baud (check power, wiring and baud rate)",
            args.bus.required_port()?.display(),
            args.bus.baud
        )?;
    } else {
        writeln!(out, "id\tmodel\tname\tfirmware")?;
        for m in &motors {
            writeln!(
                out,
                "{}\t{}\t{}\t{}",
                m.id,
                m.model_number,
                model_name(m.model_number),
                m.firmware
            )?;
        }
    }
    Ok(())
}
