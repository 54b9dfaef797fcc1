//! softrod-baselines: the thesis experiments as commands (static and dynamic gravity-compensation sweeps
//! over the reference tension, CSV and SVG figures, a short demo).

mod bench;

use clap::{Parser, Subcommand, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use softrod_baselines::agreement::compare;
use softrod_baselines::demo::{render, run_demo};
use softrod_baselines::dynamic_sweep::{dynamic_sweep, Integrator};
use softrod_baselines::figures::{write_dynamic, write_static};
use softrod_baselines::manifest::{manifest, write_manifest};
use softrod_baselines::output::{dynamic_json, static_json};
use softrod_baselines::static_sweep::static_sweep;
use softrod_baselines::table::{dynamic_table, static_table};
use softrod_baselines::{ExperimentError, ExperimentSetup, URefRange};
use softrod_core::preset::Preset;
use std::path::PathBuf;
use std::process::ExitCode;

/// The thesis experiments on the softrod model (Dourleijn, §V: gravity compensation of a tendon-driven
/// soft continuum rod by a feedforward controller).
#[derive(Debug, Parser)]
#[command(name = "softrod-baselines", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Measure the engine's cost and accuracy and print one JSON object (docs/benchmarks.md).
    Bench(bench::BenchArgs),
    /// Sweep the reference tension u_r and compare the reference rod (no gravity, linear tendon at u_r),
    /// the baseline (same tendon, gravity, no compensation) and the plant (gravity, all tendons driven by
    /// the feedforward). Prints a table, or JSON with --json; --out DIR adds CSV, SVG figures, a manifest.
    Sweep(SweepArgs),
    /// A short readable tour: static equilibria at u_r = 0, 2, 4, 8 N and a 2 s dynamic run at 2 N.
    Demo {
        /// Rod preset: a built-in name (thesis) or a path to a preset file ending in .toml.
        #[arg(long, default_value = "thesis")]
        preset: String,
    },
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Mode {
    /// Static equilibria (Newton with load continuation); the plant's bending equals the reference's.
    Static,
    /// The thesis' dynamic experiment: the eq. (33) step (0 until 1 s, then u_r), 5 s, feedforward on the
    /// plant; steady state = mean over the last second, plus full-run means and bending-q error statistics.
    Dynamic,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum IntegratorArg {
    /// Fixed-step TR-BDF2, one control period at a time.
    Fixed,
    /// Adaptive BDF (diffsol), high accuracy.
    Adaptive,
}

#[derive(Debug, clap::Args)]
struct SweepArgs {
    /// Rod preset: a built-in name (thesis) or a path to a preset file ending in .toml (presets/thesis.toml
    /// shows every field).
    #[arg(long, default_value = "thesis")]
    preset: String,
    /// Static equilibria or the dynamic step experiment.
    #[arg(long, value_enum, default_value = "static")]
    mode: Mode,
    /// Reference tensions START:STOP:STEP in N (STOP included), or one value.
    #[arg(long = "u-ref", default_value = "0:8:0.5")]
    u_ref: String,
    /// Print the results as one JSON object (keys `rows`, ...) on stdout instead of a table.
    #[arg(long)]
    json: bool,
    /// Write CSV tables, SVG figures (thesis Figs. 8–12 analogues) and manifest.json into this directory.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Tension ceiling of every tendon (N; default 20). Below what compensation needs, rows report
    /// `saturated: true` and the plant no longer matches the reference's bending.
    #[arg(long = "tension-max")]
    tension_max_n: Option<f64>,
    /// Dynamic run length (s; default 5, the thesis').
    #[arg(long = "duration")]
    duration_s: Option<f64>,
    /// Reference rise time (s): 0 is the thesis' eq. (33) step at 1 s; > 0 ramps u_r linearly from 1 s
    /// to 1 s + RISE (a slower reference, to separate inertial from static tracking errors).
    #[arg(long = "rise", default_value_t = 0.0)]
    rise_s: f64,
    /// Task-config overrides as a JSON object (e.g. '{"substeps": 4}'), or @FILE holding one.
    #[arg(long)]
    config: Option<String>,
    /// Dynamic-mode integrator: `fixed` (the task's fixed-step stepping, as an RL client sees it) or
    /// `adaptive` (diffsol BDF at rtol 1e-8, the high-accuracy reference).
    #[arg(long, value_enum, default_value = "adaptive")]
    integrator: IntegratorArg,
    /// Seed of the task instances (recorded in the manifest).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// u_r (N) of the run shown in the DOF-evolution and rod-shape figures (nearest in the sweep).
    #[arg(long = "figure-u-ref", default_value_t = 2.0)]
    figure_u_ref_n: f64,
}

fn parse_config(text: &str) -> Result<serde_json::Value, ExperimentError> {
    let body = match text.strip_prefix('@') {
        Some(path) => std::fs::read_to_string(path)
            .map_err(|e| ExperimentError::Input(format!("--config file `{path}`: {e}")))?,
        None => text.to_string(),
    };
    serde_json::from_str(&body).map_err(|e| {
        ExperimentError::Input(format!(
            "--config is not valid JSON ({e}); NaN and Infinity are not JSON numbers"
        ))
    })
}

fn setup_from(args: &SweepArgs) -> Result<ExperimentSetup, ExperimentError> {
    Preset::resolve(&args.preset)?;
    let mut setup = ExperimentSetup::new(&args.preset);
    setup.tension_max_n = args.tension_max_n;
    setup.seed = args.seed;
    setup.rise_s = args.rise_s;
    let mut overrides = match &args.config {
        Some(c) => parse_config(c)?,
        None => serde_json::json!({}),
    };
    if let Some(d) = args.duration_s {
        if !(d.is_finite() && d > 0.0) {
            return Err(ExperimentError::Input(format!(
                "--duration = {d} s must be finite and > 0"
            )));
        }
        softrod_core::task::config::merge(&mut overrides, &serde_json::json!({ "episode_s": d }));
    }
    setup.overrides = Some(overrides);
    Ok(setup)
}

fn progress_bar(len: usize, what: &str) -> ProgressBar {
    // indicatif draws on stderr only when it is a terminal, so pipes and tests see nothing.
    let bar = ProgressBar::new(len as u64);
    bar.set_style(
        ProgressStyle::with_template("{msg} [{bar:30}] {pos}/{len} ({elapsed})")
            .expect("static template")
            .progress_chars("=> "),
    );
    bar.set_message(what.to_string());
    bar
}

fn sweep(args: &SweepArgs) -> Result<(), ExperimentError> {
    let range = URefRange::parse(&args.u_ref)?;
    let u_refs = range.points()?;
    if !args.figure_u_ref_n.is_finite() {
        return Err(ExperimentError::Input("--figure-u-ref must be finite".into()));
    }
    let setup = setup_from(args)?;
    // Validate every point's config before any work, so bad input fails at once.
    for &u in &u_refs {
        setup.task(u)?;
    }
    let tension_max = setup.task_config(u_refs[0])?.tension_max_n;
    let mode = match args.mode {
        Mode::Static => "static",
        Mode::Dynamic => "dynamic",
    };
    let bar = progress_bar(u_refs.len(), &format!("{mode} sweep"));
    let tick = || bar.inc(1);
    let (doc, table, files) = match args.mode {
        Mode::Static => {
            let rows = static_sweep(&setup, &u_refs, &tick)?;
            bar.finish_and_clear();
            let files = match &args.out {
                Some(dir) => write_static(dir, &setup, &rows)?,
                None => vec![],
            };
            (
                static_json(&args.preset, tension_max, &rows),
                static_table(&rows),
                files,
            )
        }
        Mode::Dynamic => {
            let integrator = match args.integrator {
                IntegratorArg::Fixed => Integrator::Fixed,
                IntegratorArg::Adaptive => Integrator::Adaptive,
            };
            let runs = dynamic_sweep(&setup, &u_refs, integrator, &tick)?;
            bar.finish_and_clear();
            let statics = static_sweep(&setup, &u_refs, &|| {})?;
            let rows: Vec<_> = runs.iter().map(|r| r.1.clone()).collect();
            let agreement = compare(&statics, &rows);
            let files = match &args.out {
                Some(dir) => write_dynamic(dir, &setup, &runs, args.figure_u_ref_n)?,
                None => vec![],
            };
            let mut table = dynamic_table(&rows);
            table.push_str(&format!(
                "\nsteady state vs static equilibria: max |dq| = {:.2e} ({} at u_r = {} N); per rod (reference, baseline, plant) {:.2e}, {:.2e}, {:.2e}; max linkage distance {:.3} mm\n",
                agreement.max_abs_q_diff,
                agreement.at_coordinate,
                agreement.at_u_ref,
                agreement.max_abs_q_diff_by_rod[0],
                agreement.max_abs_q_diff_by_rod[1],
                agreement.max_abs_q_diff_by_rod[2],
                agreement.max_linkage_diff_mm
            ));
            (
                dynamic_json(&args.preset, tension_max, &rows, &agreement),
                table,
                files,
            )
        }
    };
    let mut doc = doc;
    doc["controller"] = serde_json::to_value(setup.task_config(u_refs[0])?.controller).expect("serializes");
    if let Some(dir) = &args.out {
        write_manifest(dir, &manifest(&setup, mode, &u_refs)?)?;
    }
    if args.json {
        println!("{}", serde_json::to_string(&doc).expect("results serialize"));
    } else {
        println!("controller: {}", doc["controller"].as_str().unwrap_or("?"));
        print!("{table}");
        for f in &files {
            println!("wrote {}", f.display());
        }
    }
    let saturated = doc["saturated_u_ref"].as_array().map_or(0, Vec::len);
    if saturated > 0 {
        eprintln!(
            "warning: the feedforward saturated at {saturated} of {} u_r values (tension ceiling {tension_max} N): see `saturated` in the rows",
            u_refs.len()
        );
    }
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    if let Command::Bench(args) = &cli.command {
        return run_bench(args);
    }
    let result = match &cli.command {
        Command::Bench(_) => unreachable_bench(),
        Command::Sweep(args) => sweep(args),
        Command::Demo { preset } => Preset::resolve(preset)
            .map_err(ExperimentError::from)
            .and_then(|_| run_demo(preset))
            .map(|d| print!("{}", render(preset, &d))),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

/// Runs `bench` and prints its JSON (compact with --json, pretty otherwise).
fn run_bench(args: &bench::BenchArgs) -> ExitCode {
    match bench::run(args) {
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
    }
}

/// `bench` is dispatched before the experiment commands.
fn unreachable_bench() -> Result<(), ExperimentError> {
    Ok(())
}
