//! softrod-baselines: baseline policies, the thesis experiments and benchmarks.

mod bench;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// Baseline policies, the thesis experiments and benchmarks for softrod.
#[derive(Debug, Parser)]
#[command(name = "softrod-baselines", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Measure the engine's cost and accuracy and print one JSON object (docs/benchmarks.md).
    Bench(bench::BenchArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Bench(args) => match bench::run(&args) {
            Ok(v) => {
                let text = if args.json {
                    serde_json::to_string(&v)
                } else {
                    serde_json::to_string_pretty(&v)
                };
                match text {
                    Ok(t) => {
                        println!("{t}");
                        ExitCode::SUCCESS
                    }
                    Err(e) => {
                        eprintln!("error: cannot serialize the bench report: {e}");
                        ExitCode::FAILURE
                    }
                }
            }
            Err(e) => {
                eprintln!("error: bench failed: {e}");
                ExitCode::FAILURE
            }
        },
    }
}
