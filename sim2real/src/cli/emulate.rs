//! `softrod-real emulate`: an emulated XM430 bus on a pty, running until killed (for demos and
//! cross-language tests: open the printed path, or the `--link`, as the serial port).

use super::CliResult;
use crate::emulated::{EmulatedBus, EmulatorConfig};
use crate::safety::interrupt_flag;
use std::io::Write;
use std::sync::atomic::Ordering;
use std::time::Duration;

/// Flags of `emulate`.
#[derive(Debug, clap::Args)]
pub struct EmulateArgs {
    /// Emulated motor ids, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "1,2,3", value_name = "ID,...")]
    pub ids: Vec<u8>,
    /// Nominal baud rate (a pty ignores it; clients may pass any).
    #[arg(long, default_value_t = crate::xm430::FACTORY_BAUD)]
    pub baud: u32,
    /// Power-on positions in ticks, one per id (default all 0).
    #[arg(
        long,
        value_delimiter = ',',
        allow_negative_numbers = true,
        value_name = "TICKS,..."
    )]
    pub initial_ticks: Vec<i32>,
    /// Also create this symlink to the pty (removed on exit), e.g. /tmp/softrod-tty.
    #[arg(long, value_name = "PATH")]
    pub link: Option<std::path::PathBuf>,
}

/// Starts the emulator, prints `{"port": ..., "link": ..., "ids": [...]}` on one line, runs until Ctrl-C/kill.
pub fn run(args: EmulateArgs, out: &mut dyn Write) -> CliResult {
    let interrupted = interrupt_flag()?;
    let mut config = EmulatorConfig::new(&args.ids, args.baud);
    config.initial_ticks = args.initial_ticks;
    let mut emulator = EmulatedBus::spawn(config)?;
    if let Some(link) = &args.link {
        emulator = emulator.with_link(link)?;
    }
    writeln!(
        out,
        "{}",
        serde_json::json!({"port": emulator.path(), "link": args.link, "ids": args.ids, "baud": args.baud})
    )?;
    out.flush()?;
    while !interrupted.load(Ordering::SeqCst) {
        std::thread::sleep(Duration::from_millis(50));
    }
    Ok(())
}
