//! `softrod-real`: the real arm's command line (see `softrod_sim2real::cli` and docs/hardware.md).

use clap::Parser;

fn main() {
    let cli = softrod_sim2real::cli::Cli::parse();
    let mut stdout = std::io::stdout().lock();
    if let Err(e) = softrod_sim2real::cli::run(cli, &mut stdout) {
        eprintln!("softrod-real: error: {e}");
        std::process::exit(1);
    }
}
