//! The gravity-compensation task as a [`SingleEnv`], and its batch ([`Batch`]).

use super::options::{parse_reset_options, ResetOptions};
use super::{CompiledTask, TaskConfig, TaskInstance};
use crate::batch::{Batch, Outcome, SingleEnv, VecBatch};
use crate::env::{AutoresetMode, BoxSpace, EnvError, EnvSpec};
use std::sync::Arc;

impl SingleEnv for TaskInstance {
    type Options = ResetOptions;

    fn parse_options(&self, options: &serde_json::Value) -> Result<ResetOptions, EnvError> {
        parse_reset_options(self.task(), Some(options)).map_err(|e| EnvError::InvalidRequest(e.to_string()))
    }

    fn reset(
        &mut self,
        seed: Option<u64>,
        options: Option<&ResetOptions>,
        obs: &mut [f32],
        info: &mut [f32],
    ) -> Result<(), EnvError> {
        TaskInstance::reset(self, seed, options, obs, info).map_err(|e| EnvError::Backend(e.to_string()))
    }

    fn step(&mut self, action: &[f32], obs: &mut [f32], info: &mut [f32]) -> Result<Outcome, EnvError> {
        let r = TaskInstance::step(self, action, obs, info);
        Ok(Outcome {
            reward: r.reward,
            terminated: r.terminated,
            truncated: r.truncated,
            failure: self.failure().map(str::to_string),
        })
    }

    fn work_per_step(&self) -> u64 {
        let c = &self.task().config;
        u64::from(c.substeps).saturating_mul(u64::from(c.integrator.newton_iterations))
    }
}

/// The spec of a batch of `num_envs` instances of `task` served as `task_id`.
pub fn task_spec(task_id: &str, task: &CompiledTask, num_envs: usize, autoreset: AutoresetMode) -> EnvSpec {
    let lay = &task.layout;
    let np = lay.n_plant_tendons;
    EnvSpec {
        task_id: task_id.into(),
        num_envs,
        observation_space: lay.observation.clone(),
        observation_slices: lay.observation_slices.clone(),
        action_space: BoxSpace::new_f32(vec![-1.0; np], vec![1.0; np]),
        action_names: task
            .plant_tendons
            .iter()
            .map(|t| format!("residual_{}", t.name))
            .collect(),
        info_slices: lay.info_slices.clone(),
        info_size: lay.info_size,
        max_episode_steps: task.config.episode_steps(),
        control_period_s: task.config.control_period_s,
        autoreset_mode: autoreset,
        planar: task.nominal.planar() && task.config.randomization.keeps_plane(),
        config: serde_json::to_value(&task.config).expect("config serializes"),
    }
}

impl Batch {
    /// A batch of `num_envs` instances of the task `task_id` configured by `config`, on `pool`.
    /// Instances are seeded 0, 1, … until the first seeded reset.
    pub fn new(
        task_id: &str,
        config: TaskConfig,
        num_envs: usize,
        autoreset: AutoresetMode,
        pool: Arc<rayon::ThreadPool>,
    ) -> Result<Self, EnvError> {
        if num_envs == 0 {
            return Err(EnvError::InvalidConfig("num_envs must be at least 1".into()));
        }
        let task = Arc::new(CompiledTask::new(config).map_err(|e| EnvError::InvalidConfig(e.to_string()))?);
        let envs = (0..num_envs)
            .map(|i| TaskInstance::new(task.clone(), i as u64))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| EnvError::InvalidConfig(e.to_string()))?;
        VecBatch::from_envs(task_spec(task_id, &task, num_envs, autoreset), envs, pool)
    }
}
