//! `softrod-server`: parses flags, opens the Zenoh session and serves until SIGINT/SIGTERM.
//! `softrod-server spec <task>` prints a task's resolved spec; `softrod-server tasks` lists tasks.

use std::process::ExitCode;
use std::sync::Arc;

use clap::Parser;
use softrod_core::env::AutoresetMode;
use softrod_server::config::{describe, Cli, Command, ServeArgs};
use softrod_server::core_tasks::core_factory;
use softrod_server::factory::{EnvFactory, JoinedFactory};
use softrod_server::handler::Handler;
use softrod_server::lifetime;
use softrod_server::messages::TaskInfo;

/// Most requests handled at once (tokio's blocking pool); more wait in its queue. Requests of one batch
/// serialize on its mutex and stepping shares the rayon pool, so more threads only add memory.
const MAX_CONCURRENT_REQUESTS: usize = 64;

fn factory(args: &ServeArgs) -> JoinedFactory {
    let mut parts: Vec<Box<dyn EnvFactory>> = Vec::new();
    parts.extend(core_factory());
    // `validate` refuses --test-task in a build without the feature.
    #[cfg(feature = "test-task")]
    if args.test_task {
        parts.push(Box::new(softrod_server::linear_env::LinearFactory));
    }
    JoinedFactory::new(parts)
}

fn pool(args: &ServeArgs) -> Result<Arc<rayon::ThreadPool>, String> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(args.thread_count())
        .thread_name(|i| format!("softrod-step-{i}"))
        .build()
        .map(Arc::new)
        .map_err(|e| format!("cannot build the rayon pool: {e}"))
}

fn print_spec(args: &ServeArgs, task: &str, num_envs: usize, config_json: &str) -> Result<(), String> {
    let f = factory(args);
    if !f.list_tasks().iter().any(|t| t.id == task) {
        let ids: Vec<String> = f.list_tasks().into_iter().map(|t: TaskInfo| t.id).collect();
        return Err(format!("unknown task {task:?} (served: {})", ids.join(", ")));
    }
    let config: serde_json::Value =
        serde_json::from_str(config_json).map_err(|e| format!("--config-json: {e}"))?;
    let env = f
        .make(task, num_envs, &config, AutoresetMode::NextStep, pool(args)?)
        .map_err(|e| e.to_string())?;
    println!(
        "{}",
        serde_json::to_string_pretty(env.spec()).map_err(|e| e.to_string())?
    );
    Ok(())
}

fn runtime() -> Result<tokio::runtime::Runtime, String> {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .max_blocking_threads(MAX_CONCURRENT_REQUESTS)
        .enable_all()
        .build()
        .map_err(|e| format!("cannot start the tokio runtime: {e}"))
}

/// `--route-only`: a Zenoh router until SIGINT/SIGTERM (or the end of stdin with `--exit-on-stdin-close`).
fn route_only(zconf: zenoh::Config, args: &ServeArgs) -> Result<(), String> {
    tracing::info!(
        version = env!("CARGO_PKG_VERSION"),
        "softrod-server starting as a router only"
    );
    let rt = runtime()?;
    let routed = rt.block_on(softrod_server::route::route(
        zconf,
        lifetime::stop_requested(args.exit_on_stdin_close),
    ));
    rt.shutdown_timeout(lifetime::SHUTDOWN_GRACE);
    routed?;
    tracing::info!("stopped");
    Ok(())
}

fn run(cli: Cli) -> Result<(), String> {
    let args = cli.serve;
    args.validate()?;
    match cli.command {
        Some(Command::Spec {
            task,
            num_envs,
            config_json,
        }) => return print_spec(&args, &task, num_envs, &config_json),
        Some(Command::Tasks) => {
            let tasks = factory(&args).list_tasks();
            println!(
                "{}",
                serde_json::to_string_pretty(&tasks).map_err(|e| e.to_string())?
            );
            return Ok(());
        }
        None => {}
    }
    let zconf = args.zenoh_config()?;
    if args.route_only {
        eprintln!("softrod-server: router only, {}", describe(&zconf));
        return route_only(zconf, &args);
    }
    let f = factory(&args);
    let ids: Vec<String> = f.list_tasks().into_iter().map(|t| t.id).collect();
    if ids.is_empty() {
        tracing::warn!("serving no tasks: the core registry lists none and --test-task is off");
    }
    eprintln!("softrod-server: {}", describe(&zconf));
    tracing::info!(
        version = env!("CARGO_PKG_VERSION"),
        name = %args.name,
        threads = args.thread_count(),
        limits = ?args.limits(),
        tasks = ?ids,
        "softrod-server starting"
    );
    let handler = Arc::new(Handler::new(&args.name, Box::new(f), pool(&args)?, args.limits()));
    let runtime = runtime()?;
    let served = runtime.block_on(softrod_server::serve::serve(
        handler,
        zconf,
        args.reap_period(),
        lifetime::stop_requested(args.exit_on_stdin_close),
    ));
    // A request still running (a long step) must not hold the exit: its thread dies with the process.
    runtime.shutdown_timeout(lifetime::SHUTDOWN_GRACE);
    served?;
    tracing::info!("stopped");
    Ok(())
}

fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info,zenoh=warn")),
        )
        .with_writer(std::io::stderr)
        .init();
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            tracing::error!("{e}");
            eprintln!("softrod-server: {e}");
            ExitCode::FAILURE
        }
    }
}
