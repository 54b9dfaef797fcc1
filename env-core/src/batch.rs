//! A vectorized batch of task instances stepped in parallel on a rayon pool, over flat buffers sized once
//! (gymnasium `VectorEnv` semantics, next-step or same-step autoreset). Every instance is independent
//! and stepped sequentially by one thread, so results are bit-identical for any pool size or split.

use crate::env::{AutoresetMode, EnvError, EnvNote, EnvSpec, NoteCode, Seeds, StepBuffers, VecEnv};
use crate::task::instance::{parse_reset_options, StepResult};
use crate::task::{CompiledTask, ReferenceSpec, TaskConfig, TaskInstance};
use rayon::prelude::*;
use std::sync::Arc;

/// One environment as the batch drives it (the task instance; a scripted one in the unit tests).
trait Episode: Send {
    /// Resets with the instance's own stream and the task's reference; fills `obs`, `info` on success only.
    fn autoreset(&mut self, obs: &mut [f32], info: &mut [f32]) -> Result<(), String>;
    /// Steps one control period.
    fn step(&mut self, action: &[f32], obs: &mut [f32], info: &mut [f32]) -> StepResult;
    /// Why the last step failed numerically, if it did.
    fn failure(&self) -> Option<&str>;
}

impl Episode for TaskInstance {
    fn autoreset(&mut self, obs: &mut [f32], info: &mut [f32]) -> Result<(), String> {
        self.reset(None, None, obs, info).map_err(|e| e.to_string())
    }
    fn step(&mut self, action: &[f32], obs: &mut [f32], info: &mut [f32]) -> StepResult {
        TaskInstance::step(self, action, obs, info)
    }
    fn failure(&self) -> Option<&str> {
        TaskInstance::failure(self)
    }
}

/// The batch's bookkeeping of one environment between steps.
#[derive(Debug, Clone, Default)]
struct Slot {
    /// The episode ended (next-step mode) or its autoreset failed: the next step resets instead of stepping.
    needs_reset: bool,
    /// What the last step reports about this environment.
    note: Option<EnvNote>,
}

/// One environment's rows of the output buffers.
struct Rows<'a> {
    obs: &'a mut [f32],
    info: &'a mut [f32],
    final_obs: &'a mut [f32],
    final_info: &'a mut [f32],
    reward: &'a mut f64,
    terminated: &'a mut u8,
    truncated: &'a mut u8,
    has_final: &'a mut u8,
}

/// Resets `env` for the step after its episode ended. A failed reset leaves `obs`/`info` at the last
/// complete step, flags the environment truncated with an [`NoteCode::AutoresetFailed`] note, and keeps
/// `needs_reset` so the next step tries again (with fresh draws from the instance's stream); the
/// half-reset instance is never stepped.
fn reset_in_step<E: Episode>(k: usize, env: &mut E, slot: &mut Slot, out: &mut Rows<'_>) {
    *out.reward = 0.0;
    *out.terminated = 0;
    match env.autoreset(out.obs, out.info) {
        Ok(()) => {
            slot.needs_reset = false;
            *out.truncated = 0;
        }
        Err(e) => {
            slot.needs_reset = true;
            *out.truncated = 1;
            slot.note = Some(EnvNote {
                env: k,
                code: NoteCode::AutoresetFailed,
                message: e,
            });
        }
    }
}

/// Steps environment `k` (or resets it, see [`AutoresetMode`]) and records its note.
fn step_one<E: Episode>(
    k: usize,
    env: &mut E,
    slot: &mut Slot,
    action: &[f32],
    mode: AutoresetMode,
    out: &mut Rows<'_>,
) {
    *out.has_final = 0;
    slot.note = None;
    if slot.needs_reset {
        // Next-step mode: the step after an episode ended resets; its action is ignored. Same-step mode gets
        // here only after a failed autoreset.
        reset_in_step(k, env, slot, out);
        if slot.needs_reset && mode == AutoresetMode::SameStep {
            out.final_obs.copy_from_slice(out.obs);
            out.final_info.copy_from_slice(out.info);
            *out.has_final = 1;
        }
        return;
    }
    let r = env.step(action, out.obs, out.info);
    *out.reward = r.reward;
    *out.terminated = r.terminated as u8;
    *out.truncated = r.truncated as u8;
    if let Some(why) = env.failure() {
        slot.note = Some(EnvNote {
            env: k,
            code: NoteCode::Nonfinite,
            message: why.to_string(),
        });
    }
    if r.terminated || r.truncated {
        match mode {
            AutoresetMode::NextStep => slot.needs_reset = true,
            AutoresetMode::SameStep => {
                out.final_obs.copy_from_slice(out.obs);
                out.final_info.copy_from_slice(out.info);
                *out.has_final = 1;
                let (reward, terminated, truncated, note) =
                    (*out.reward, *out.terminated, *out.truncated, slot.note.take());
                reset_in_step(k, env, slot, out);
                // The ending step's own outcome stands; a failed reset adds its note over the step's.
                *out.reward = reward;
                *out.terminated = terminated;
                *out.truncated = truncated;
                if slot.note.is_none() {
                    slot.note = note;
                }
            }
        }
    }
}

/// Reset options parsed once for the whole batch: one reference override shared by every environment,
/// or one per environment.
enum ParsedOptions {
    Shared(Option<serde_json::Value>),
    PerEnv(Vec<Option<ReferenceSpec>>),
}

/// Wraps a parsed reference as the instance's reset options.
fn reference_options(r: &ReferenceSpec) -> serde_json::Value {
    serde_json::json!({ "reference": r })
}

/// A batch of gravity-compensation environments.
pub struct Batch {
    spec: EnvSpec,
    task: Arc<CompiledTask>,
    envs: Vec<TaskInstance>,
    slots: Vec<Slot>,
    notes: Vec<EnvNote>,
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
            slots: vec![
                Slot {
                    needs_reset: true,
                    note: None
                };
                num_envs
            ],
            notes: Vec::new(),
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

    /// Parses `options` (null, one object for every environment, or an array of one per environment) once,
    /// before any environment is touched, so a bad option leaves the batch unchanged and a large shared
    /// object is never copied per environment.
    fn parse_options(&self, options: Option<&serde_json::Value>) -> Result<ParsedOptions, EnvError> {
        let n = self.envs.len();
        let invalid = |e: crate::rod::ModelError| EnvError::InvalidRequest(e.to_string());
        match options {
            None | Some(serde_json::Value::Null) => Ok(ParsedOptions::Shared(None)),
            Some(serde_json::Value::Array(a)) => {
                if a.len() != n {
                    return Err(EnvError::InvalidRequest(format!(
                        "{} option objects for {n} environments",
                        a.len()
                    )));
                }
                a.iter()
                    .map(|o| parse_reset_options(&self.task, Some(o)))
                    .collect::<Result<_, _>>()
                    .map(ParsedOptions::PerEnv)
                    .map_err(invalid)
            }
            Some(v) => parse_reset_options(&self.task, Some(v))
                .map(|r| ParsedOptions::Shared(r.as_ref().map(reference_options)))
                .map_err(invalid),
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
        let parsed = self.parse_options(options)?;
        let (o, i) = (self.spec.observation_space.size(), self.spec.info_size);
        let envs = &mut self.envs;
        let result: Result<(), EnvError> = self.pool.install(|| {
            envs.par_iter_mut()
                .zip(out.obs.par_chunks_mut(o))
                .zip(out.info.par_chunks_mut(i))
                .enumerate()
                .try_for_each(|(k, ((env, obs), info))| {
                    let own;
                    let opts = match &parsed {
                        ParsedOptions::Shared(v) => v.as_ref(),
                        ParsedOptions::PerEnv(list) => {
                            own = list[k].as_ref().map(reference_options);
                            own.as_ref()
                        }
                    };
                    env.reset(seed_of[k], opts, obs, info)
                        .map_err(|e| EnvError::Backend(format!("env {k}: {e}")))
                })
        });
        if let Err(e) = result {
            // Some instances may be reset and others not: every one must be reset again before stepping.
            self.slots.iter_mut().for_each(|s| s.needs_reset = true);
            return Err(e);
        }
        out.rewards.fill(0.0);
        out.terminated.fill(0);
        out.truncated.fill(0);
        out.has_final.fill(0);
        self.slots.fill(Slot::default());
        self.notes.clear();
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
        let slots = &mut self.slots;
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
                .zip(slots.par_iter_mut())
                .zip(actions.par_chunks(a))
                .zip(obs.par_chunks_mut(o))
                .zip(info.par_chunks_mut(i))
                .zip(final_obs.par_chunks_mut(o))
                .zip(final_info.par_chunks_mut(i))
                .zip(rewards.par_iter_mut())
                .zip(terminated.par_iter_mut())
                .zip(truncated.par_iter_mut())
                .zip(has_final.par_iter_mut())
                .enumerate()
                .for_each(
                    |(
                        k,
                        ((((((((((env, slot), act), obs), info), fobs), finfo), rew), term), trunc), hf),
                    )| {
                        let mut rows = Rows {
                            obs,
                            info,
                            final_obs: fobs,
                            final_info: finfo,
                            reward: rew,
                            terminated: term,
                            truncated: trunc,
                            has_final: hf,
                        };
                        step_one(k, env, slot, act, mode, &mut rows);
                    },
                );
        });
        self.notes.clear();
        self.notes
            .extend(self.slots.iter().filter_map(|s| s.note.clone()));
        Ok(())
    }

    fn close(&mut self) {
        self.closed = true;
        self.envs.clear();
        self.envs.shrink_to_fit();
    }

    fn notes(&self) -> &[EnvNote] {
        &self.notes
    }

    fn work_per_step(&self) -> u64 {
        let c = &self.task.config;
        (self.envs.len() as u64)
            .saturating_mul(u64::from(c.substeps))
            .saturating_mul(u64::from(c.integrator.newton_iterations))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An episode of two steps whose observation is its step count; its next `failing` resets fail.
    struct Scripted {
        steps: u32,
        failing: u32,
    }

    impl Episode for Scripted {
        fn autoreset(&mut self, obs: &mut [f32], _info: &mut [f32]) -> Result<(), String> {
            if self.failing > 0 {
                self.failing -= 1;
                self.steps = 99; // a failed reset may leave anything behind: the batch must not step it
                return Err("scripted reset failure".into());
            }
            self.steps = 0;
            obs[0] = 0.0;
            Ok(())
        }
        fn step(&mut self, _action: &[f32], obs: &mut [f32], _info: &mut [f32]) -> StepResult {
            assert!(self.steps < 2, "stepped a half-reset episode");
            self.steps += 1;
            obs[0] = self.steps as f32;
            StepResult {
                reward: 1.0,
                terminated: false,
                truncated: self.steps == 2,
            }
        }
        fn failure(&self) -> Option<&str> {
            None
        }
    }

    /// Steps `env` once in `mode`; returns (obs, reward, truncated, has_final, final obs, note code).
    fn run(
        env: &mut Scripted,
        slot: &mut Slot,
        mode: AutoresetMode,
    ) -> (f32, f64, u8, u8, f32, Option<NoteCode>) {
        let (mut obs, mut info, mut fobs, mut finfo) = ([-1.0f32], [0.0f32], [-1.0f32], [0.0f32]);
        let (mut rew, mut term, mut trunc, mut hf) = (0.0, 0, 0, 0);
        let mut rows = Rows {
            obs: &mut obs,
            info: &mut info,
            final_obs: &mut fobs,
            final_info: &mut finfo,
            reward: &mut rew,
            terminated: &mut term,
            truncated: &mut trunc,
            has_final: &mut hf,
        };
        // Keep the previous observation in the buffer, as the batch's reused buffers do.
        rows.obs[0] = env.steps as f32;
        step_one(3, env, slot, &[0.0], mode, &mut rows);
        (
            obs[0],
            rew,
            trunc,
            hf,
            fobs[0],
            slot.note.as_ref().map(|n| n.code),
        )
    }

    #[test] // Next-step mode: a failed autoreset is truncated and noted, the episode is not stepped, and the
            // following step retries the reset.
    fn next_step_autoreset_failure_is_reported_and_retried() {
        let mut env = Scripted { steps: 0, failing: 2 };
        let mut slot = Slot::default();
        let m = AutoresetMode::NextStep;
        assert_eq!(run(&mut env, &mut slot, m), (1.0, 1.0, 0, 0, -1.0, None));
        assert_eq!(run(&mut env, &mut slot, m), (2.0, 1.0, 1, 0, -1.0, None));
        let failed = run(&mut env, &mut slot, m);
        assert_eq!(
            (failed.1, failed.2, failed.5),
            (0.0, 1, Some(NoteCode::AutoresetFailed))
        );
        assert_eq!(slot.note.as_ref().unwrap().env, 3);
        assert!(slot.needs_reset);
        let again = run(&mut env, &mut slot, m);
        assert_eq!((again.2, again.5), (1, Some(NoteCode::AutoresetFailed)));
        assert_eq!(run(&mut env, &mut slot, m), (0.0, 0.0, 0, 0, -1.0, None));
        assert_eq!(run(&mut env, &mut slot, m), (1.0, 1.0, 0, 0, -1.0, None));
    }

    #[test] // Same-step mode: the ending step keeps its outcome and final observation; a failed reset adds the
            // note, and the next step retries the reset instead of stepping the half-reset episode.
    fn same_step_autoreset_failure_is_reported_and_retried() {
        let mut env = Scripted { steps: 0, failing: 1 };
        let mut slot = Slot::default();
        let m = AutoresetMode::SameStep;
        run(&mut env, &mut slot, m);
        let end = run(&mut env, &mut slot, m);
        assert_eq!(
            (end.1, end.2, end.3, end.4, end.5),
            (1.0, 1, 1, 2.0, Some(NoteCode::AutoresetFailed))
        );
        assert!(slot.needs_reset);
        assert_eq!(run(&mut env, &mut slot, m), (0.0, 0.0, 0, 0, -1.0, None));
        assert_eq!(run(&mut env, &mut slot, m), (1.0, 1.0, 0, 0, -1.0, None));
    }
}
