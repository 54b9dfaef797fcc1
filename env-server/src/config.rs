//! Server configuration: command-line flags, their defaults (one constant each), and the Zenoh config
//! they resolve to (the config file first, flags override it).

use std::path::PathBuf;
use std::time::Duration;

use clap::{Args, Parser, Subcommand};

use crate::handler::ServerLimits;
use crate::keys::{validate_server_name, DEFAULT_SERVER_NAME};

/// Endpoint the server listens on by default: loopback only (docs/protocol.md, Zenoh configuration).
pub const DEFAULT_LISTEN: &str = "tcp/127.0.0.1:7447";
/// Default `--idle-timeout-s`: a batch with no request for 10 min is freed.
pub const DEFAULT_IDLE_TIMEOUT_S: f64 = 600.0;
/// Default `--max-envs-per-batch` (a 64 Ki batch of the thesis task is ~40 MB of buffers).
pub const DEFAULT_MAX_ENVS_PER_BATCH: usize = 65_536;
/// Default `--max-batches`.
pub const DEFAULT_MAX_BATCHES: usize = 256;
/// How often idle batches are looked for, as a fraction of the idle timeout (and at most 1 s).
pub const REAP_PERIOD_FRACTION: f64 = 0.25;

/// Zenoh flags shared with the other softrod binaries (zenoh's `CommonArgs` pattern).
#[derive(Debug, Clone, Args, Default)]
pub struct ZenohArgs {
    /// A Zenoh JSON5 config file, loaded first; the flags below override it.
    #[arg(long, value_name = "FILE.json5")]
    pub config: Option<PathBuf>,
    /// Endpoints to listen on (repeatable). Default without a config file: tcp/127.0.0.1:7447.
    #[arg(long, value_name = "ENDPOINT")]
    pub listen: Vec<String>,
    /// Endpoints to connect to (repeatable), e.g. a router or another peer.
    #[arg(long, value_name = "ENDPOINT")]
    pub connect: Vec<String>,
    /// Zenoh mode: peer (default), client or router.
    #[arg(long, value_name = "MODE")]
    pub mode: Option<String>,
}

/// `softrod-server`: softrod environments served over Zenoh (docs/protocol.md).
#[derive(Debug, Parser)]
#[command(version, about)]
pub struct Cli {
    /// What to do; without a subcommand the server runs.
    #[command(subcommand)]
    pub command: Option<Command>,
    /// Server options.
    #[command(flatten)]
    pub serve: ServeArgs,
}

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Prints the resolved spec (spaces, slices, full config) of a task as JSON, and exits.
    Spec {
        /// Task id, e.g. softrod/GravComp-v0.
        task: String,
        /// Number of environments.
        #[arg(long, default_value_t = 1)]
        num_envs: usize,
        /// Config overrides as a JSON object.
        #[arg(long, default_value = "{}", value_name = "JSON")]
        config_json: String,
    },
    /// Lists the served tasks with their default configs as JSON, and exits.
    Tasks,
}

/// Flags of the running server.
#[derive(Debug, Clone, Args)]
pub struct ServeArgs {
    /// Zenoh options.
    #[command(flatten)]
    pub zenoh: ZenohArgs,
    /// Namespace of this server in the key space: softrod/v1/<NAME>/...
    #[arg(long, default_value = DEFAULT_SERVER_NAME)]
    pub name: String,
    /// Size of the rayon pool that steps the batches (default: the number of cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Seconds without a request after which a batch is freed.
    #[arg(long, default_value_t = DEFAULT_IDLE_TIMEOUT_S)]
    pub idle_timeout_s: f64,
    /// Largest number of environments in one batch.
    #[arg(long, default_value_t = DEFAULT_MAX_ENVS_PER_BATCH)]
    pub max_envs_per_batch: usize,
    /// Largest number of live batches.
    #[arg(long, default_value_t = DEFAULT_MAX_BATCHES)]
    pub max_batches: usize,
    /// Also serve the protocol test task softrod/LinearTest-v0 (a point mass, not physics).
    #[arg(long)]
    pub test_task: bool,
}

impl ServeArgs {
    /// Checks the flags; the message names the flag.
    pub fn validate(&self) -> Result<(), String> {
        validate_server_name(&self.name).map_err(|e| format!("--name: {e}"))?;
        if !(self.idle_timeout_s.is_finite() && self.idle_timeout_s > 0.0) {
            return Err(format!(
                "--idle-timeout-s = {} must be finite and > 0",
                self.idle_timeout_s
            ));
        }
        if self.max_envs_per_batch == 0 || self.max_batches == 0 {
            return Err("--max-envs-per-batch and --max-batches must be ≥ 1".into());
        }
        if self.threads == Some(0) {
            return Err("--threads must be ≥ 1".into());
        }
        Ok(())
    }

    /// The limits the flags set.
    pub fn limits(&self) -> ServerLimits {
        ServerLimits {
            max_envs_per_batch: self.max_envs_per_batch,
            max_batches: self.max_batches,
            idle_timeout: Duration::from_secs_f64(self.idle_timeout_s),
        }
    }

    /// Period of the idle-batch sweep.
    pub fn reap_period(&self) -> Duration {
        Duration::from_secs_f64((self.idle_timeout_s * REAP_PERIOD_FRACTION).clamp(0.01, 1.0))
    }

    /// The rayon pool size: `--threads`, else the number of cores.
    pub fn thread_count(&self) -> usize {
        self.threads
            .unwrap_or_else(|| std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1))
    }
}

fn json_list(items: &[String]) -> String {
    serde_json::to_string(items).unwrap_or_else(|_| "[]".into())
}

/// Resolves the Zenoh config: the file if given (as is), else softrod's loopback defaults (peer,
/// listen on [`DEFAULT_LISTEN`], multicast scouting and gossip off); then the flags; shared memory
/// is always off (docs/protocol.md, Zenoh configuration).
pub fn zenoh_config(args: &ZenohArgs) -> Result<zenoh::Config, String> {
    let mut c = match &args.config {
        Some(path) => {
            zenoh::Config::from_file(path).map_err(|e| format!("--config {}: {e}", path.display()))?
        }
        None => {
            let mut c = zenoh::Config::default();
            let defaults = [
                ("mode", "\"peer\"".to_string()),
                ("listen/endpoints", json_list(&[DEFAULT_LISTEN.to_string()])),
                ("connect/endpoints", "[]".to_string()),
                ("scouting/multicast/enabled", "false".to_string()),
                ("scouting/gossip/enabled", "false".to_string()),
            ];
            for (k, v) in defaults {
                c.insert_json5(k, &v).map_err(|e| format!("default {k}: {e}"))?;
            }
            c
        }
    };
    if let Some(mode) = &args.mode {
        c.insert_json5("mode", &serde_json::to_string(mode).unwrap_or_default())
            .map_err(|e| format!("--mode {mode}: {e}"))?;
    }
    if !args.listen.is_empty() {
        c.insert_json5("listen/endpoints", &json_list(&args.listen))
            .map_err(|e| format!("--listen {:?}: {e}", args.listen))?;
    }
    if !args.connect.is_empty() {
        c.insert_json5("connect/endpoints", &json_list(&args.connect))
            .map_err(|e| format!("--connect {:?}: {e}", args.connect))?;
    }
    c.insert_json5("transport/shared_memory/enabled", "false")
        .map_err(|e| format!("transport/shared_memory/enabled: {e}"))?;
    Ok(c)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn get(c: &zenoh::Config, key: &str) -> String {
        c.get_json(key).unwrap()
    }

    #[test]
    fn defaults_are_loopback_only() {
        let c = zenoh_config(&ZenohArgs::default()).unwrap();
        assert_eq!(get(&c, "listen/endpoints"), r#"["tcp/127.0.0.1:7447"]"#);
        assert_eq!(get(&c, "scouting/multicast/enabled"), "false");
        assert_eq!(get(&c, "scouting/gossip/enabled"), "false");
        assert_eq!(get(&c, "transport/shared_memory/enabled"), "false");
    }

    #[test]
    fn file_first_then_flags() {
        let dir = std::env::temp_dir().join(format!("softrod-cfg-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("z.json5");
        std::fs::write(
            &path,
            "{ mode: 'peer', listen: { endpoints: ['tcp/127.0.0.1:17001'] }, connect: { endpoints: ['tcp/127.0.0.1:17002'] } }",
        )
        .unwrap();
        let args = ZenohArgs {
            config: Some(path.clone()),
            listen: vec!["tcp/127.0.0.1:17003".into()],
            ..Default::default()
        };
        let c = zenoh_config(&args).unwrap();
        assert_eq!(get(&c, "listen/endpoints"), r#"["tcp/127.0.0.1:17003"]"#);
        assert_eq!(get(&c, "connect/endpoints"), r#"["tcp/127.0.0.1:17002"]"#);
        std::fs::remove_dir_all(&dir).ok();
        let missing = ZenohArgs {
            config: Some(dir.join("nope.json5")),
            ..Default::default()
        };
        assert!(zenoh_config(&missing).unwrap_err().contains("nope.json5"));
    }

    #[test]
    fn flags_validated() {
        let cli = Cli::try_parse_from(["softrod-server", "--name", "a/b"]).unwrap();
        assert!(cli.serve.validate().unwrap_err().contains("--name"));
        let cli = Cli::try_parse_from(["softrod-server", "--idle-timeout-s", "0"]).unwrap();
        assert!(cli.serve.validate().unwrap_err().contains("--idle-timeout-s"));
        let cli = Cli::try_parse_from(["softrod-server", "--threads", "2", "--test-task"]).unwrap();
        assert!(cli.serve.validate().is_ok());
        assert_eq!(cli.serve.thread_count(), 2);
    }
}
