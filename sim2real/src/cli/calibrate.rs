//! `softrod-real calibrate`: record the zero (rod straight, tendons just taut, torque off) to a JSON file.

use super::{BusArgs, CliResult};
use crate::calib::Calibration;
use crate::xm430::{SpoolDirection, TendonSpool, MODEL_NUMBER_XM430_W210};
use std::io::Write;

/// Flags of `calibrate`.
#[derive(Debug, clap::Args)]
pub struct CalibrateArgs {
    /// The bus.
    #[command(flatten)]
    pub bus: BusArgs,
    /// Motor ids in tendon order, comma-separated.
    #[arg(long, value_delimiter = ',', required = true, value_name = "ID,...")]
    pub ids: Vec<u8>,
    /// Effective spool radius of every motor, m.
    #[arg(long, value_name = "M")]
    pub spool_radius_m: f64,
    /// Per motor, `+` if increasing ticks wind the tendon in, `-` if decreasing ticks do (default all `+`).
    #[arg(
        long,
        value_delimiter = ',',
        allow_hyphen_values = true,
        value_name = "+|-,..."
    )]
    pub directions: Vec<String>,
    /// Where to write the calibration JSON.
    #[arg(long, value_name = "FILE")]
    pub out: std::path::PathBuf,
}

/// Turns torque off, reads the present positions and saves them as the zero.
pub fn run(args: CalibrateArgs, out: &mut dyn Write) -> CliResult {
    let directions: Vec<SpoolDirection> = if args.directions.is_empty() {
        vec![SpoolDirection::WindOnPositive; args.ids.len()]
    } else {
        args.directions
            .iter()
            .map(|d| match d.trim() {
                "+" => Ok(SpoolDirection::WindOnPositive),
                "-" => Ok(SpoolDirection::WindOnNegative),
                other => Err(format!("direction {other:?} must be + or -")),
            })
            .collect::<Result<_, _>>()?
    };
    if directions.len() != args.ids.len() {
        return Err(format!("{} directions for {} motors", directions.len(), args.ids.len()).into());
    }
    let spools = directions
        .iter()
        .map(|&d| TendonSpool::new(args.spool_radius_m, d))
        .collect::<Result<Vec<_>, _>>()?;
    let mut bus = args.bus.open()?;
    for &id in &args.ids {
        bus.expect_model(id, MODEL_NUMBER_XM430_W210)?;
    }
    bus.set_torque(&args.ids, false)?;
    let zeros = bus.sync_read_present_positions(&args.ids)?.values;
    let calibration = Calibration::new(&args.ids, &zeros, &spools)?;
    calibration.save(&args.out)?;
    writeln!(
        out,
        "zero of motors {:?} = {:?} ticks, written to {}",
        args.ids,
        zeros,
        args.out.display()
    )?;
    Ok(())
}
