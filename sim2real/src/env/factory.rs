//! The [`EnvFactory`] that serves the real arm as `softrod/RealArm-v0` (one batch of one env at a time: the
//! arm is one physical thing).

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use rayon::ThreadPool;
use softrod_core::env::{AutoresetMode, EnvError, VecEnv};
use softrod_core::registry;
use softrod_server::factory::EnvFactory;
use softrod_server::messages::TaskInfo;

use super::config::{HardwareConfig, RealArmConfig, MODEL_TASK, REAL_ARM_V0};
use super::RealArmEnv;

/// The doc of the task (the client's `tasks` listing shows it).
pub const REAL_ARM_DOC: &str = "real: the tendon-driven arm (Dynamixel XM430 bus + ArUco camera), or its emulation. Spaces and model are those of softrod/GravComp-v0 with the same config; actions are residual tensions converted to tendon lengths through the GVS model (thesis position control); info adds encoder lengths, tracked markers and a seen mask.";

/// Makes real-arm batches with the server's hardware defaults.
pub struct RealArmFactory {
    hardware: HardwareConfig,
    torque_allowed: bool,
    in_use: Arc<AtomicBool>,
}

impl RealArmFactory {
    /// A factory whose batches default to `hardware`; `torque_allowed` is the operator's `--enable-torque`.
    pub fn new(hardware: HardwareConfig, torque_allowed: bool) -> Self {
        Self {
            hardware,
            torque_allowed,
            in_use: Arc::new(AtomicBool::new(false)),
        }
    }

    /// Makes the env directly (for tests and `replay`): as [`EnvFactory::make`] with one env.
    pub fn make_env(
        &self,
        config: &serde_json::Value,
        autoreset: AutoresetMode,
    ) -> Result<RealArmEnv, EnvError> {
        let resolved = RealArmConfig::resolve(config, &self.hardware, self.torque_allowed)?;
        if self
            .in_use
            .compare_exchange(false, true, Ordering::SeqCst, Ordering::SeqCst)
            .is_err()
        {
            return Err(EnvError::InvalidRequest(
                "the arm is in use by another batch; close it first".into(),
            ));
        }
        RealArmEnv::open(resolved, autoreset, Some(Arc::clone(&self.in_use))).inspect_err(|_| {
            self.in_use.store(false, Ordering::SeqCst);
        })
    }
}

impl EnvFactory for RealArmFactory {
    fn list_tasks(&self) -> Vec<TaskInfo> {
        let task = registry::default_config(MODEL_TASK).expect("the model task is registered");
        let config = RealArmConfig {
            task,
            hardware: self.hardware.clone(),
        };
        vec![TaskInfo {
            id: REAL_ARM_V0.into(),
            doc: REAL_ARM_DOC.into(),
            default_config: config.to_json(),
        }]
    }

    fn make(
        &self,
        task_id: &str,
        num_envs: usize,
        config: &serde_json::Value,
        autoreset: AutoresetMode,
        _pool: Arc<ThreadPool>,
    ) -> Result<Box<dyn VecEnv>, EnvError> {
        if task_id != REAL_ARM_V0 {
            return Err(EnvError::InvalidRequest(format!(
                "unknown task id {task_id:?} (served: {REAL_ARM_V0})"
            )));
        }
        if num_envs != 1 {
            return Err(EnvError::InvalidRequest(format!(
                "num_envs = {num_envs}: the real arm is one environment"
            )));
        }
        Ok(Box::new(self.make_env(config, autoreset)?))
    }
}
