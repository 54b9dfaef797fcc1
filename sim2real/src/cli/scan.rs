//! `softrod-real scan`: the motors on a bus.

use super::{CliResult, PortArgs};
use crate::xm430::{model_name, MAX_MOTOR_ID};
use std::io::Write;

/// Flags of `scan`.
#[derive(Debug, clap::Args)]
pub struct ScanArgs {
    /// The port.
    #[command(flatten)]
    pub port: PortArgs,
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
    let mut bus = args.port.open()?;
    let motors = bus.scan(args.first_id..=args.last_id)?;
    if args.json {
        let rows: Vec<serde_json::Value> = motors
            .iter()
            .map(|m| serde_json::json!({"id": m.id, "model_number": m.model_number, "model": model_name(m.model_number), "firmware": m.firmware}))
            .collect();
        writeln!(
            out,
            "{}",
            serde_json::json!({"port": args.port.port, "baud": args.port.baud, "motors": rows})
        )?;
    } else if motors.is_empty() {
        writeln!(
            out,
            "no motors answered on {} at {} baud (check power, wiring and baud rate)",
            args.port.port.display(),
            args.port.baud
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
