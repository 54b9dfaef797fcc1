//! A vectorized batch of task instances stepped in parallel on a rayon pool, over flat buffers sized once
//! (gymnasium `VectorEnv` semantics, next-step or same-step autoreset). Every instance is independent
//! and stepped sequentially by one thread, so results are bit-identical for any pool size or split.

use crate::env::{AutoresetMode, EnvError, EnvSpec, Seeds, StepBuffers, VecEnv};
use crate::task::instance::parse_reset_options;
use crate::task::{CompiledTask, ReferenceSpec, TaskConfig, TaskInstance};
use rayon::prelude::*;
use std::sync::Arc;

/// A batch of gravity-compensation environments.
pub struct Batch {
    spec: EnvSpec,
    task: Arc<CompiledTask>,
    envs: Vec<TaskInstance>,
    needs_reset: Vec<bool>,
    pool: Arc<rayon::ThreadPool>,
    closed: bool,
}

/// A rayon pool of `threads` threads (0: one per core).
pub fn thread_pool(threads: usize) -> Result<Arc<rayon::ThreadPool>, EnvError> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map(Arc::new)
        .map_err(|e| EnvError::Backend(format!("cannot build the thread pool: {e}")))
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
        let lay = &task.layout;
        let np = lay.n_plant_tendons;
        let names = task
            .plant_tendons
            .iter()
            .map(|t| format!("residual_{}", t.name))
            .collect();
        let spec = EnvSpec {
            task_id: task_id.into(),
            num_envs,
            observation_space: lay.observation.clone(),
            observation_slices: lay.observation_slices.clone(),
            action_space: crate::env::BoxSpace::new_f32(vec![-1.0; np], vec![1.0; np]),
            action_names: names,
            info_slices: lay.info_slices.clone(),
            info_size: lay.info_size,
            max_episode_steps: task.config.episode_steps(),
            control_period_s: task.config.control_period_s,
            autoreset_mode: autoreset,
            planar: task.nominal.planar() && task.config.randomization.keeps_plane(),
            config: serde_json::to_value(&task.config).expect("config serializes"),
        };
        Ok(Self {
            spec,
            task,
            needs_reset: vec![true; num_envs],
            envs,
            pool,
            closed: false,
        })
    }

    /// The compiled task shared by the instances.
    pub fn task(&self) -> &Arc<CompiledTask> {
        &self.task
    }

    /// The instances (read-only), e.g. for experiments that inspect states.
    pub fn instances(&self) -> &[TaskInstance] {
        &self.envs
    }

    fn check_open(&self) -> Result<(), EnvError> {
        if self.closed {
            Err(EnvError::Closed)
        } else {
            Ok(())
        }
    }

    fn check_buffers(&self, out: &StepBuffers) -> Result<(), EnvError> {
        let want = StepBuffers::for_spec(&self.spec);
        if out.obs.len() != want.obs.len()
            || out.info.len() != want.info.len()
            || out.rewards.len() != want.rewards.len()
            || out.final_obs.len() != want.final_obs.len()
            || out.final_info.len() != want.final_info.len()
        {
            return Err(EnvError::InvalidRequest(
                "output buffers do not match the spec".into(),
            ));
        }
        Ok(())
    }
}

impl VecEnv for Batch {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(
        &mut self,
        seeds: &Seeds,
        options: Option<&serde_json::Value>,
        out: &mut StepBuffers,
    ) -> Result<(), EnvError> {
        self.check_open()?;
        self.check_buffers(out)?;
        let n = self.envs.len();
        let seed_of: Vec<Option<u64>> = match seeds {
            Seeds::None => vec![None; n],
            Seeds::Base(b) => (0..n).map(|i| Some(b.wrapping_add(i as u64))).collect(),
            Seeds::PerEnv(list) => {
                if list.len() != n {
                    return Err(EnvError::InvalidRequest(format!(
                        "{} seeds for {n} environments",
                        list.len()
                    )));
                }
                list.iter().map(|s| Some(*s)).collect()
            }
        };
        // Parse every option before touching any environment, so a bad one leaves the batch unchanged.
        let per_env: Vec<Option<serde_json::Value>> = match options {
            None | Some(serde_json::Value::Null) => vec![None; n],
            Some(serde_json::Value::Array(a)) => {
                if a.len() != n {
                    return Err(EnvError::InvalidRequest(format!(
                        "{} option objects for {n} environments",
                        a.len()
                    )));
                }
                a.iter().map(|v| Some(v.clone())).collect()
            }
            Some(v) => vec![Some(v.clone()); n],
        };
        let parsed: Vec<Option<ReferenceSpec>> = per_env
            .iter()
            .map(|o| parse_reset_options(&self.task, o.as_ref()))
            .collect::<Result<_, _>>()
            .map_err(|e| EnvError::InvalidRequest(e.to_string()))?;
        let (o, i) = (self.spec.observation_space.size(), self.spec.info_size);
        let envs = &mut self.envs;
        let result: Result<(), EnvError> = self.pool.install(|| {
            envs.par_iter_mut()
                .zip(out.obs.par_chunks_mut(o))
                .zip(out.info.par_chunks_mut(i))
                .enumerate()
                .try_for_each(|(k, ((env, obs), info))| {
                    let opts = parsed[k].as_ref().map(|r| serde_json::json!({ "reference": r }));
                    env.reset(seed_of[k], opts.as_ref(), obs, info)
                        .map_err(|e| EnvError::Backend(format!("env {k}: {e}")))
                })
        });
        result?;
        out.rewards.fill(0.0);
        out.terminated.fill(0);
        out.truncated.fill(0);
        out.has_final.fill(0);
        self.needs_reset.fill(false);
        Ok(())
    }

    fn step(&mut self, actions: &[f32], out: &mut StepBuffers) -> Result<(), EnvError> {
        self.check_open()?;
        self.check_buffers(out)?;
        let n = self.envs.len();
        let a = self.spec.action_space.size();
        if actions.len() != n * a {
            return Err(EnvError::InvalidRequest(format!(
                "{} action values for {n} environments × {a} actions",
                actions.len()
            )));
        }
        if let Some(k) = actions.iter().position(|v| !v.is_finite()) {
            return Err(EnvError::InvalidRequest(format!(
                "non-finite action {} of environment {} (entry {})",
                actions[k],
                k / a,
                k % a
            )));
        }
        let (o, i) = (self.spec.observation_space.size(), self.spec.info_size);
        let mode = self.spec.autoreset_mode;
        let envs = &mut self.envs;
        let needs = &mut self.needs_reset;
        let StepBuffers {
            obs,
            rewards,
            terminated,
            truncated,
            info,
            final_obs,
            has_final,
            final_info,
        } = out;
        self.pool.install(|| {
            envs.par_iter_mut()
                .zip(needs.par_iter_mut())
                .zip(actions.par_chunks(a))
                .zip(obs.par_chunks_mut(o))
                .zip(info.par_chunks_mut(i))
                .zip(final_obs.par_chunks_mut(o))
                .zip(final_info.par_chunks_mut(i))
                .zip(rewards.par_iter_mut())
                .zip(terminated.par_iter_mut())
                .zip(truncated.par_iter_mut())
                .zip(has_final.par_iter_mut())
                .for_each(
                    |((((((((((env, need), act), obs), info), fobs), finfo), rew), term), trunc), hf)| {
                        *hf = 0;
                        if *need && mode == AutoresetMode::NextStep {
                            // The step after an episode ended resets; its action is ignored.
                            let _ = env.reset(None, None, obs, info);
                            *need = false;
                            *rew = 0.0;
                            *term = 0;
                            *trunc = 0;
                            return;
                        }
                        let r = env.step(act, obs, info);
                        *rew = r.reward;
                        *term = r.terminated as u8;
                        *trunc = r.truncated as u8;
                        if r.terminated || r.truncated {
                            match mode {
                                AutoresetMode::NextStep => *need = true,
                                AutoresetMode::SameStep => {
                                    fobs.copy_from_slice(obs);
                                    finfo.copy_from_slice(info);
                                    *hf = 1;
                                    let _ = env.reset(None, None, obs, info);
                                }
                            }
                        }
                    },
                );
        });
        Ok(())
    }

    fn close(&mut self) {
        self.closed = true;
        self.envs.clear();
        self.envs.shrink_to_fit();
    }
}
