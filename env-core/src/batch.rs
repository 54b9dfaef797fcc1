//! The one vector-env driver: a batch of independent single environments over flat buffers sized once,
//! stepped in parallel on a rayon pool (gymnasium `VectorEnv` semantics, next-step or same-step
//! autoreset). Every environment is stepped sequentially by one thread, so results are bit-identical for
//! any pool size or split.
//!
//! The contract is written here once for every task (the gravity-compensation task, the server's protocol
//! test task, the real arm): seed fan-out, reset options parsed once into the task's typed options, input
//! validation before anything is touched, autoreset, final observations and per-environment notes. A task
//! implements [`SingleEnv`].

use crate::env::{AutoresetMode, EnvError, EnvNote, EnvSpec, NoteCode, Seeds, StepBuffers, VecEnv};
use rayon::prelude::*;
use std::sync::Arc;

/// A batch of the gravity-compensation task (`registry::make_batch` builds it).
pub type Batch = VecBatch<crate::task::TaskInstance>;

/// What one step of one environment produced.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    /// Reward.
    pub reward: f64,
    /// The episode ended by the task's own condition.
    pub terminated: bool,
    /// The episode was cut (time limit, numerical failure).
    pub truncated: bool,
    /// Why the step failed numerically, if it did (reported as a [`NoteCode::Nonfinite`] note).
    pub failure: Option<String>,
}

/// One environment as a [`VecBatch`] drives it.
pub trait SingleEnv: Send {
    /// Typed reset options, parsed from the request's JSON once per reset (see [`parse_options`](Self::parse_options)).
    type Options: Sync;

    /// Batches of fewer environments step inline on the caller's thread: the pool's hand-off would cost
    /// more than stepping them (results are the same either way).
    const PARALLEL_MIN_ENVS: usize = 2;

    /// Whether a failed automatic reset fails the whole step with its error (hardware faults), instead of
    /// being reported as an [`NoteCode::AutoresetFailed`] note and retried on the next step.
    const AUTORESET_FAILURE_IS_FATAL: bool = false;

    /// Parses and validates one environment's reset options (a JSON object) against this environment's task.
    fn parse_options(&self, options: &serde_json::Value) -> Result<Self::Options, EnvError>;

    /// Starts an episode: `seed` reseeds the environment's stream (`None`: continue it). Fills `obs`, `info`.
    fn reset(
        &mut self,
        seed: Option<u64>,
        options: Option<&Self::Options>,
        obs: &mut [f32],
        info: &mut [f32],
    ) -> Result<(), EnvError>;

    /// Steps one control period with `action` (finite, `action_size` values). Fills `obs`, `info`. An error is
    /// a failure of the backend (hardware) and fails the batch's step.
    fn step(&mut self, action: &[f32], obs: &mut [f32], info: &mut [f32]) -> Result<Outcome, EnvError>;

    /// The work of one step in units of one integrator substep × Newton iteration (a server bounds it).
    fn work_per_step(&self) -> u64 {
        1
    }
}

/// One environment and the batch's bookkeeping of it between steps.
#[derive(Debug, Clone)]
struct Slot<E> {
    env: E,
    /// The episode ended (next-step mode), the batch was never reset, or the last reset failed: the next
    /// step resets instead of stepping.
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

/// The rows of every environment, in order.
fn rows(out: &mut StepBuffers, obs_size: usize, info_size: usize) -> Vec<Rows<'_>> {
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
    obs.chunks_mut(obs_size)
        .zip(info.chunks_mut(info_size))
        .zip(final_obs.chunks_mut(obs_size))
        .zip(final_info.chunks_mut(info_size))
        .zip(rewards.iter_mut())
        .zip(terminated.iter_mut())
        .zip(truncated.iter_mut())
        .zip(has_final.iter_mut())
        .map(
            |(((((((obs, info), final_obs), final_info), reward), terminated), truncated), has_final)| Rows {
                obs,
                info,
                final_obs,
                final_info,
                reward,
                terminated,
                truncated,
                has_final,
            },
        )
        .collect()
}

/// Resets environment `k` for the step after its episode ended. A failed reset leaves `obs`/`info` at the
/// last complete step, flags the environment truncated with an [`NoteCode::AutoresetFailed`] note, and keeps
/// `needs_reset` so the next step tries again (with fresh draws from the environment's stream); the
/// half-reset environment is never stepped. With [`SingleEnv::AUTORESET_FAILURE_IS_FATAL`] the error is
/// returned instead.
fn reset_in_step<E: SingleEnv>(k: usize, slot: &mut Slot<E>, out: &mut Rows<'_>) -> Result<(), EnvError> {
    *out.reward = 0.0;
    *out.terminated = 0;
    match slot.env.reset(None, None, out.obs, out.info) {
        Ok(()) => {
            slot.needs_reset = false;
            *out.truncated = 0;
        }
        Err(e) if E::AUTORESET_FAILURE_IS_FATAL => return Err(e),
        Err(e) => {
            slot.needs_reset = true;
            *out.truncated = 1;
            slot.note = Some(EnvNote {
                env: k,
                code: NoteCode::AutoresetFailed,
                message: e.reason().to_string(),
            });
        }
    }
    Ok(())
}

/// Steps environment `k` (or resets it, see [`AutoresetMode`]) and records its note.
fn step_one<E: SingleEnv>(
    k: usize,
    slot: &mut Slot<E>,
    action: &[f32],
    mode: AutoresetMode,
    out: &mut Rows<'_>,
) -> Result<(), EnvError> {
    *out.has_final = 0;
    slot.note = None;
    if slot.needs_reset {
        // Next-step mode: the step after an episode ended resets; its action is ignored. Same-step mode gets
        // here only before the first reset or after a failed autoreset.
        reset_in_step(k, slot, out)?;
        if slot.needs_reset && mode == AutoresetMode::SameStep {
            out.final_obs.copy_from_slice(out.obs);
            out.final_info.copy_from_slice(out.info);
            *out.has_final = 1;
        }
        return Ok(());
    }
    let r = slot.env.step(action, out.obs, out.info)?;
    *out.reward = r.reward;
    *out.terminated = r.terminated as u8;
    *out.truncated = r.truncated as u8;
    slot.note = r.failure.map(|why| EnvNote {
        env: k,
        code: NoteCode::Nonfinite,
        message: why,
    });
    if r.terminated || r.truncated {
        match mode {
            AutoresetMode::NextStep => slot.needs_reset = true,
            AutoresetMode::SameStep => {
                out.final_obs.copy_from_slice(out.obs);
                out.final_info.copy_from_slice(out.info);
                *out.has_final = 1;
                let note = slot.note.take();
                reset_in_step(k, slot, out)?;
                // The ending step's own outcome stands; a failed reset adds its note over the step's.
                *out.reward = r.reward;
                *out.terminated = r.terminated as u8;
                *out.truncated = r.truncated as u8;
                if slot.note.is_none() {
                    slot.note = note;
                }
            }
        }
    }
    Ok(())
}

/// Reset options parsed once for the whole batch: one set shared by every environment, or one per
/// environment (`None`: that environment's defaults).
enum ParsedOptions<O> {
    Shared(Option<O>),
    PerEnv(Vec<Option<O>>),
}

impl<O> ParsedOptions<O> {
    fn of(&self, k: usize) -> Option<&O> {
        match self {
            Self::Shared(o) => o.as_ref(),
            Self::PerEnv(list) => list[k].as_ref(),
        }
    }
}

/// The environments' seeds of one reset: none, `base + i`, or one per environment.
fn fan_out(seeds: &Seeds, n: usize) -> Result<Vec<Option<u64>>, EnvError> {
    match seeds {
        Seeds::None => Ok(vec![None; n]),
        Seeds::Base(b) => Ok((0..n).map(|i| Some(b.wrapping_add(i as u64))).collect()),
        Seeds::PerEnv(list) if list.len() == n => Ok(list.iter().map(|s| Some(*s)).collect()),
        Seeds::PerEnv(list) => Err(EnvError::InvalidRequest(format!(
            "{} seeds for {n} environments",
            list.len()
        ))),
    }
}

/// The error of the lowest-numbered environment that failed, if any (the same whatever the thread count).
type FirstError = Option<(usize, EnvError)>;

/// A batch of environments of one task.
pub struct VecBatch<E: SingleEnv> {
    spec: EnvSpec,
    slots: Vec<Slot<E>>,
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

impl<E: SingleEnv> VecBatch<E> {
    /// A batch of `envs` described by `spec` (`spec.num_envs` must be their number, at least 1), stepping on
    /// `pool`. Every environment is reset by the first step if no reset comes first.
    pub fn from_envs(spec: EnvSpec, envs: Vec<E>, pool: Arc<rayon::ThreadPool>) -> Result<Self, EnvError> {
        if envs.is_empty() {
            return Err(EnvError::InvalidConfig("num_envs must be at least 1".into()));
        }
        if envs.len() != spec.num_envs {
            return Err(EnvError::InvalidConfig(format!(
                "{} environments for a spec of {}",
                envs.len(),
                spec.num_envs
            )));
        }
        let slots = envs
            .into_iter()
            .map(|env| Slot {
                env,
                needs_reset: true,
                note: None,
            })
            .collect();
        Ok(Self {
            spec,
            slots,
            notes: Vec::new(),
            pool,
            closed: false,
        })
    }

    /// The environments (read-only; empty once closed), e.g. for experiments that inspect states.
    pub fn envs(&self) -> impl ExactSizeIterator<Item = &E> {
        self.slots.iter().map(|s| &s.env)
    }

    /// The environments, mutably (e.g. fault injection in tests); empty once closed.
    pub fn envs_mut(&mut self) -> impl ExactSizeIterator<Item = &mut E> {
        self.slots.iter_mut().map(|s| &mut s.env)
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
    /// object is parsed once.
    fn parse_options(
        &self,
        options: Option<&serde_json::Value>,
    ) -> Result<ParsedOptions<E::Options>, EnvError> {
        let n = self.slots.len();
        let one = |k: usize, v: &serde_json::Value| match v {
            serde_json::Value::Null => Ok(None),
            v => self.slots[k].env.parse_options(v).map(Some),
        };
        match options {
            None => Ok(ParsedOptions::Shared(None)),
            Some(serde_json::Value::Array(a)) => {
                if a.len() != n {
                    return Err(EnvError::InvalidRequest(format!(
                        "{} option objects for {n} environments",
                        a.len()
                    )));
                }
                a.iter()
                    .enumerate()
                    .map(|(k, o)| one(k, o).map_err(|e| e.for_env(k)))
                    .collect::<Result<_, _>>()
                    .map(ParsedOptions::PerEnv)
            }
            Some(v) => one(0, v).map(ParsedOptions::Shared),
        }
    }

    fn check_buffers(&self, out: &StepBuffers) -> Result<(), EnvError> {
        let want = StepBuffers::for_spec(&self.spec);
        if out.obs.len() != want.obs.len()
            || out.info.len() != want.info.len()
            || out.rewards.len() != want.rewards.len()
            || out.terminated.len() != want.terminated.len()
            || out.truncated.len() != want.truncated.len()
            || out.final_obs.len() != want.final_obs.len()
            || out.has_final.len() != want.has_final.len()
            || out.final_info.len() != want.final_info.len()
        {
            return Err(EnvError::InvalidRequest(
                "output buffers do not match the spec".into(),
            ));
        }
        Ok(())
    }

    fn check_actions(&self, actions: &[f32]) -> Result<(), EnvError> {
        let n = self.slots.len();
        let a = self.spec.action_space.size();
        if actions.len() != n * a {
            return Err(EnvError::InvalidRequest(format!(
                "{} action values for {n} environments × {a} actions",
                actions.len()
            )));
        }
        if let Some(k) = actions.iter().position(|v| !v.is_finite()) {
            return Err(EnvError::InvalidRequest(format!(
                "non-finite action {} of env {} (entry {})",
                actions[k],
                k / a,
                k % a
            )));
        }
        Ok(())
    }

    /// Runs `f` on every (environment index, slot, rows), on the pool when the batch is large enough;
    /// returns the error of the lowest-numbered environment that failed.
    fn for_each_env<F>(&mut self, out: &mut StepBuffers, f: F) -> FirstError
    where
        F: Fn(usize, &mut Slot<E>, &mut Rows<'_>) -> Result<(), EnvError> + Sync,
    {
        let (o, i) = (self.spec.observation_space.size(), self.spec.info_size);
        let rows = rows(out, o, i);
        let run = |(k, (slot, mut rows)): (usize, (&mut Slot<E>, Rows<'_>))| {
            f(k, slot, &mut rows).err().map(|e| (k, e))
        };
        let slots = &mut self.slots;
        if slots.len() >= E::PARALLEL_MIN_ENVS {
            self.pool.install(|| {
                slots
                    .par_iter_mut()
                    .zip(rows)
                    .enumerate()
                    .with_max_len(LEAF_ENVS)
                    .filter_map(run)
                    .min_by_key(|(k, _)| *k)
            })
        } else {
            slots
                .iter_mut()
                .zip(rows)
                .enumerate()
                .filter_map(run)
                .min_by_key(|(k, _)| *k)
        }
    }
}

/// The most environments a pool thread steps in one run before the rest of its share may go to a thread
/// that is idle. Uncapped, the pool's adaptive split leaves runs of a quarter of the batch or so, and a
/// thread that finishes first waits out the other's last run at the end of every step: the threads' busy
/// times were 1.3–3 % apart at batch 256 on a quiet machine, 0.2 % with this cap, and further apart when one
/// core is slowed by the host. Each environment's result does not depend on which thread steps it.
const LEAF_ENVS: usize = 4;

impl<E: SingleEnv> VecEnv for VecBatch<E> {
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
        let seed_of = fan_out(seeds, self.slots.len())?;
        let parsed = self.parse_options(options)?;
        let failed = self.for_each_env(out, |k, slot, rows| {
            slot.env
                .reset(seed_of[k], parsed.of(k), rows.obs, rows.info)
                .map_err(|e| e.for_env(k))
        });
        if let Some((_, e)) = failed {
            // Some environments may be reset and others not: every one must be reset again before stepping.
            self.slots.iter_mut().for_each(|s| s.needs_reset = true);
            return Err(e);
        }
        out.rewards.fill(0.0);
        out.terminated.fill(0);
        out.truncated.fill(0);
        out.has_final.fill(0);
        out.final_obs.fill(0.0);
        out.final_info.fill(0.0);
        for s in &mut self.slots {
            s.needs_reset = false;
            s.note = None;
        }
        self.notes.clear();
        Ok(())
    }

    fn step(&mut self, actions: &[f32], out: &mut StepBuffers) -> Result<(), EnvError> {
        self.check_open()?;
        self.check_buffers(out)?;
        self.check_actions(actions)?;
        let a = self.spec.action_space.size();
        let mode = self.spec.autoreset_mode;
        let failed = self.for_each_env(out, |k, slot, rows| {
            step_one(k, slot, &actions[k * a..(k + 1) * a], mode, rows).map_err(|e| e.for_env(k))
        });
        self.notes.clear();
        self.notes
            .extend(self.slots.iter().filter_map(|s| s.note.clone()));
        match failed {
            Some((_, e)) => Err(e),
            None => Ok(()),
        }
    }

    fn close(&mut self) {
        self.closed = true;
        // Dropping the environments releases what they hold (memory, the real arm's torque and claim).
        self.slots.clear();
        self.slots.shrink_to_fit();
    }

    fn notes(&self) -> &[EnvNote] {
        &self.notes
    }

    fn work_per_step(&self) -> u64 {
        self.slots
            .iter()
            .fold(0u64, |w, s| w.saturating_add(s.env.work_per_step()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::BoxSpace;

    /// An episode of two steps whose observation is its step count; its next `failing` resets fail.
    struct Scripted {
        steps: u32,
        failing: u32,
    }

    impl SingleEnv for Scripted {
        type Options = ();

        fn parse_options(&self, _options: &serde_json::Value) -> Result<(), EnvError> {
            Ok(())
        }
        fn reset(
            &mut self,
            _seed: Option<u64>,
            _options: Option<&()>,
            obs: &mut [f32],
            _info: &mut [f32],
        ) -> Result<(), EnvError> {
            if self.failing > 0 {
                self.failing -= 1;
                self.steps = 99; // a failed reset may leave anything behind: the batch must not step it
                return Err(EnvError::Backend("scripted reset failure".into()));
            }
            self.steps = 0;
            obs[0] = 0.0;
            Ok(())
        }
        fn step(&mut self, _action: &[f32], obs: &mut [f32], _info: &mut [f32]) -> Result<Outcome, EnvError> {
            assert!(self.steps < 2, "stepped a half-reset episode");
            self.steps += 1;
            obs[0] = self.steps as f32;
            Ok(Outcome {
                reward: 1.0,
                terminated: false,
                truncated: self.steps == 2,
                failure: None,
            })
        }
    }

    /// Steps `slot` once in `mode`; returns (obs, reward, truncated, has_final, final obs, note code).
    fn run(slot: &mut Slot<Scripted>, mode: AutoresetMode) -> (f32, f64, u8, u8, f32, Option<NoteCode>) {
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
        rows.obs[0] = slot.env.steps as f32;
        step_one(3, slot, &[0.0], mode, &mut rows).unwrap();
        (
            obs[0],
            rew,
            trunc,
            hf,
            fobs[0],
            slot.note.as_ref().map(|n| n.code),
        )
    }

    fn slot(failing: u32) -> Slot<Scripted> {
        Slot {
            env: Scripted { steps: 0, failing },
            needs_reset: false,
            note: None,
        }
    }

    #[test] // Next-step mode: a failed autoreset is truncated and noted, the episode is not stepped, and the
            // following step retries the reset.
    fn next_step_autoreset_failure_is_reported_and_retried() {
        let mut slot = slot(2);
        let m = AutoresetMode::NextStep;
        assert_eq!(run(&mut slot, m), (1.0, 1.0, 0, 0, -1.0, None));
        assert_eq!(run(&mut slot, m), (2.0, 1.0, 1, 0, -1.0, None));
        let failed = run(&mut slot, m);
        assert_eq!(
            (failed.1, failed.2, failed.5),
            (0.0, 1, Some(NoteCode::AutoresetFailed))
        );
        assert_eq!(slot.note.as_ref().unwrap().env, 3);
        assert_eq!(slot.note.as_ref().unwrap().message, "scripted reset failure");
        assert!(slot.needs_reset);
        let again = run(&mut slot, m);
        assert_eq!((again.2, again.5), (1, Some(NoteCode::AutoresetFailed)));
        assert_eq!(run(&mut slot, m), (0.0, 0.0, 0, 0, -1.0, None));
        assert_eq!(run(&mut slot, m), (1.0, 1.0, 0, 0, -1.0, None));
    }

    #[test] // Same-step mode: the ending step keeps its outcome and final observation; a failed reset adds the
            // note, and the next step retries the reset instead of stepping the half-reset episode.
    fn same_step_autoreset_failure_is_reported_and_retried() {
        let mut slot = slot(1);
        let m = AutoresetMode::SameStep;
        run(&mut slot, m);
        let end = run(&mut slot, m);
        assert_eq!(
            (end.1, end.2, end.3, end.4, end.5),
            (1.0, 1, 1, 2.0, Some(NoteCode::AutoresetFailed))
        );
        assert!(slot.needs_reset);
        assert_eq!(run(&mut slot, m), (0.0, 0.0, 0, 0, -1.0, None));
        assert_eq!(run(&mut slot, m), (1.0, 1.0, 0, 0, -1.0, None));
    }

    /// A batch of `n` scripted environments whose resets fail `failing(k)` times.
    fn scripted_batch(n: usize, threads: usize, failing: impl Fn(usize) -> u32) -> VecBatch<Scripted> {
        let spec = EnvSpec {
            task_id: "test/Scripted".into(),
            num_envs: n,
            observation_space: BoxSpace::new_f32(vec![0.0], vec![99.0]),
            observation_slices: vec![],
            action_space: BoxSpace::new_f32(vec![-1.0], vec![1.0]),
            action_names: vec!["a".into()],
            info_slices: vec![],
            info_size: 1,
            max_episode_steps: 2,
            control_period_s: 1.0,
            autoreset_mode: AutoresetMode::NextStep,
            planar: false,
            config: serde_json::Value::Null,
        };
        let envs = (0..n)
            .map(|k| Scripted {
                steps: 0,
                failing: failing(k),
            })
            .collect();
        VecBatch::from_envs(spec, envs, thread_pool(threads).unwrap()).unwrap()
    }

    #[test] // A failed explicit reset names the lowest failing environment whatever the thread count, and
            // bad input (seeds, options, actions, buffers) is refused before anything is touched.
    fn reset_errors_name_the_first_env_and_bad_input_is_refused() {
        for threads in [1, 2] {
            let mut b = scripted_batch(8, threads, |k| u32::from(k == 3 || k == 6));
            let mut out = StepBuffers::for_spec(b.spec());
            let e = b.reset(&Seeds::Base(0), None, &mut out).unwrap_err();
            assert_eq!(e, EnvError::Backend("env 3: scripted reset failure".into()));
            b.reset(&Seeds::Base(0), None, &mut out).unwrap();
            let before = out.clone();
            assert!(b.reset(&Seeds::PerEnv(vec![1; 7]), None, &mut out).is_err());
            let opts = serde_json::json!([{}, {}]);
            assert!(b.reset(&Seeds::None, Some(&opts), &mut out).is_err());
            assert!(b.step(&[0.0; 7], &mut out).is_err());
            assert!(b.step(&[f32::NAN; 8], &mut out).is_err());
            assert_eq!(out, before, "a refused request wrote into the buffers");
            let mut small = StepBuffers {
                obs: vec![0.0; 7],
                ..out.clone()
            };
            assert!(b.step(&[0.0; 8], &mut small).is_err());
            b.step(&[0.0; 8], &mut out).unwrap();
            assert_eq!(out.obs, vec![1.0; 8]);
            assert_eq!(b.work_per_step(), 8);
        }
    }
}
