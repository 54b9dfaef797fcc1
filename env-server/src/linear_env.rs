//! `softrod/LinearTest-v0`: a deterministic point mass for testing the protocol, not physics.
//!
//! Each environment is a damped point mass in `dim` dimensions, `x' = x + dt v`,
//! `v' = (1 − dt c) v + dt g a`, with action `a ∈ [-1, 1]^dim`. Observation `[x; v]`.
//! Reward `−‖x‖² − w ‖a‖²`, split into `reward_position` and `reward_action` in the info.
//! Terminated when `‖x‖∞ > bound`, truncated after `max_episode_steps`. Resets draw `x` uniformly in
//! `[-init_range, init_range]` from a per-environment ChaCha RNG, `v = 0`.
//! The server serves it only with `--test-task`.

use std::sync::Arc;

use rand::{rngs::StdRng, Rng, SeedableRng};
use rayon::prelude::*;
use rayon::ThreadPool;
use serde::{Deserialize, Serialize};
use softrod_core::env::{AutoresetMode, BoxSpace, EnvError, EnvSpec, NamedSlice, Seeds, StepBuffers, VecEnv};

use crate::factory::{merge_config, EnvFactory};
use crate::messages::TaskInfo;

/// Task id of the protocol test task.
pub const LINEAR_TASK_ID: &str = "softrod/LinearTest-v0";
/// Info entries per environment: reward_position, reward_action, episode_step.
const INFO_SIZE: usize = 3;
/// Batches at least this large step on the rayon pool; smaller ones step inline (the pool's hand-off
/// costs more than stepping a few point masses).
const PARALLEL_MIN_ENVS: usize = 256;

/// Largest value of `dt_s`, `gain`, `damping`, `bound_m`, `action_weight` and of the largest speed
/// `gain / damping`: keeps every space bound finite in float32.
const MAX_MAGNITUDE: f64 = 1e6;
/// Largest `max_episode_steps`.
const MAX_EPISODE_STEPS: u64 = 10_000_000;

/// Configuration of the test task; every field has a default (ranges in `validate`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LinearConfig {
    /// Dimensions of the point mass (1..=64). Default 2.
    pub dim: usize,
    /// Time step, in s. Default 0.05.
    pub dt_s: f64,
    /// Acceleration per unit action, in m/s². Default 1.0.
    pub gain: f64,
    /// Velocity damping rate, in 1/s (> 0, `dt_s · damping < 1`). Default 0.5.
    pub damping: f64,
    /// Termination bound on `‖x‖∞`, in m. Default 2.0.
    pub bound_m: f64,
    /// Half-width of the initial position range, in m (< bound). Default 0.5.
    pub init_range_m: f64,
    /// Episode length in steps. Default 200.
    pub max_episode_steps: u64,
    /// Weight of the action penalty. Default 0.01.
    pub action_weight: f64,
}

impl Default for LinearConfig {
    fn default() -> Self {
        Self {
            dim: 2,
            dt_s: 0.05,
            gain: 1.0,
            damping: 0.5,
            bound_m: 2.0,
            init_range_m: 0.5,
            max_episode_steps: 200,
            action_weight: 0.01,
        }
    }
}

impl LinearConfig {
    /// Checks the fields against each other; the message names the fields.
    pub fn validate(&self) -> Result<(), EnvError> {
        let bad = |m: String| Err(EnvError::InvalidConfig(m));
        if !(1..=64).contains(&self.dim) {
            return bad(format!("dim = {} must be in 1..=64", self.dim));
        }
        let positive = [
            ("dt_s", self.dt_s),
            ("gain", self.gain),
            ("damping", self.damping),
            ("bound_m", self.bound_m),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0 && v <= MAX_MAGNITUDE) {
                return bad(format!("{name} = {v} must be finite, > 0 and ≤ {MAX_MAGNITUDE}"));
            }
        }
        if self.max_speed() > MAX_MAGNITUDE {
            return bad(format!(
                "gain / damping = {} (the largest speed) must be ≤ {MAX_MAGNITUDE}",
                self.max_speed()
            ));
        }
        if self.dt_s * self.damping >= 1.0 {
            return bad(format!(
                "dt_s · damping = {} · {} must be < 1 (else the velocity update is unstable)",
                self.dt_s, self.damping
            ));
        }
        if !(self.init_range_m.is_finite() && self.init_range_m >= 0.0 && self.init_range_m < self.bound_m) {
            return bad(format!(
                "init_range_m = {} must be in [0, bound_m = {})",
                self.init_range_m, self.bound_m
            ));
        }
        if !(1..=MAX_EPISODE_STEPS).contains(&self.max_episode_steps) {
            return bad(format!(
                "max_episode_steps = {} must be in 1..={MAX_EPISODE_STEPS}",
                self.max_episode_steps
            ));
        }
        if !(self.action_weight.is_finite() && (0.0..=MAX_MAGNITUDE).contains(&self.action_weight)) {
            return bad(format!(
                "action_weight = {} must be in [0, {MAX_MAGNITUDE}]",
                self.action_weight
            ));
        }
        Ok(())
    }

    /// Largest speed reachable from rest with `|a| ≤ 1`: the fixed point `g / c`, in m/s.
    fn max_speed(&self) -> f64 {
        self.gain / self.damping
    }

    /// The spec of a batch of `num_envs`.
    pub fn spec(&self, num_envs: usize, autoreset: AutoresetMode) -> EnvSpec {
        let d = self.dim;
        // |x| can pass the bound by at most one step of travel before termination.
        let x_max = (self.bound_m + self.dt_s * self.max_speed()) as f32;
        let v_max = self.max_speed() as f32;
        let mut low = vec![-x_max; d];
        low.extend(vec![-v_max; d]);
        let high: Vec<f32> = low.iter().map(|v| -v).collect();
        let slice = |name: &str, start, len, unit: &str, doc: &str| NamedSlice {
            name: name.into(),
            start,
            len,
            unit: unit.into(),
            doc: doc.into(),
        };
        EnvSpec {
            task_id: LINEAR_TASK_ID.into(),
            num_envs,
            observation_space: BoxSpace::new_f32(low, high),
            observation_slices: vec![
                slice("x", 0, d, "m", "Position."),
                slice("v", d, d, "m/s", "Velocity."),
            ],
            action_space: BoxSpace::new_f32(vec![-1.0; d], vec![1.0; d]),
            action_names: (0..d).map(|k| format!("accel_{k}")).collect(),
            info_slices: vec![
                slice("reward_position", 0, 1, "-", "−‖x‖² term of the reward."),
                slice("reward_action", 1, 1, "-", "−w‖a‖² term of the reward."),
                slice("episode_step", 2, 1, "-", "Steps since the last reset."),
            ],
            info_size: INFO_SIZE,
            max_episode_steps: self.max_episode_steps,
            control_period_s: self.dt_s,
            autoreset_mode: autoreset,
            // A point mass, no rod pass.
            planar: false,
            config: serde_json::to_value(self).unwrap_or(serde_json::Value::Null),
        }
    }
}

/// One point mass.
#[derive(Debug, Clone)]
struct Mass {
    x: Vec<f64>,
    v: Vec<f64>,
    steps: u64,
    rng: StdRng,
    /// Next-step autoreset: the episode ended on the last step.
    ended: bool,
}

/// Per-environment results of one step, written into the batch buffers afterwards.
struct Outcome {
    reward_position: f64,
    reward_action: f64,
    terminated: bool,
    truncated: bool,
}

impl Mass {
    fn new(dim: usize, seed: u64) -> Self {
        Self {
            x: vec![0.0; dim],
            v: vec![0.0; dim],
            steps: 0,
            rng: StdRng::seed_from_u64(seed),
            ended: false,
        }
    }

    fn reset(&mut self, cfg: &LinearConfig, x0: Option<&[f64]>) {
        match x0 {
            Some(x0) => self.x.copy_from_slice(x0),
            None => {
                let r = cfg.init_range_m;
                for x in &mut self.x {
                    *x = if r > 0.0 {
                        self.rng.random_range(-r..=r)
                    } else {
                        0.0
                    };
                }
            }
        }
        self.v.iter_mut().for_each(|v| *v = 0.0);
        self.steps = 0;
        self.ended = false;
    }

    fn step(&mut self, cfg: &LinearConfig, a: &[f32]) -> Outcome {
        let (dt, c, g) = (cfg.dt_s, cfg.damping, cfg.gain);
        for k in 0..self.x.len() {
            self.x[k] += dt * self.v[k];
            self.v[k] = (1.0 - dt * c) * self.v[k] + dt * g * a[k] as f64;
        }
        self.steps += 1;
        let reward_position = -self.x.iter().map(|x| x * x).sum::<f64>();
        let reward_action = -cfg.action_weight * a.iter().map(|&u| (u as f64) * (u as f64)).sum::<f64>();
        let terminated = self.x.iter().any(|x| x.abs() > cfg.bound_m);
        let truncated = !terminated && self.steps >= cfg.max_episode_steps;
        Outcome {
            reward_position,
            reward_action,
            terminated,
            truncated,
        }
    }

    fn write_obs(&self, obs: &mut [f32]) {
        let d = self.x.len();
        for k in 0..d {
            obs[k] = self.x[k] as f32;
            obs[d + k] = self.v[k] as f32;
        }
    }
}

/// One environment's rows of the batch buffers.
struct Row<'a> {
    obs: &'a mut [f32],
    rew: &'a mut f64,
    term: &'a mut u8,
    trunc: &'a mut u8,
    info: &'a mut [f32],
}

/// Steps one environment and fills its rows; true when its episode ended and it must be reset in
/// this same step (same-step autoreset; the caller keeps the final observation first).
fn step_env(cfg: &LinearConfig, a: &[f32], same_step: bool, m: &mut Mass, out: Row<'_>) -> bool {
    if m.ended {
        // Next-step autoreset: this step only resets; action ignored, reward 0, flags clear.
        m.reset(cfg, None);
        m.write_obs(out.obs);
        *out.rew = 0.0;
        (*out.term, *out.trunc) = (0, 0);
        out.info.iter_mut().for_each(|v| *v = 0.0);
        return false;
    }
    let r = m.step(cfg, a);
    m.write_obs(out.obs);
    *out.rew = r.reward_position + r.reward_action;
    (*out.term, *out.trunc) = (r.terminated as u8, r.truncated as u8);
    LinearBatch::write_info(out.info, &r, m.steps);
    let ended = r.terminated || r.truncated;
    if ended && !same_step {
        m.ended = true;
    }
    ended && same_step
}

/// A batch of point masses.
pub struct LinearBatch {
    cfg: LinearConfig,
    spec: EnvSpec,
    masses: Vec<Mass>,
    pool: Arc<ThreadPool>,
    closed: bool,
}

impl LinearBatch {
    /// A batch of `num_envs` with a validated config; each env's RNG starts from seed `i` until reset.
    pub fn new(
        cfg: LinearConfig,
        num_envs: usize,
        autoreset: AutoresetMode,
        pool: Arc<ThreadPool>,
    ) -> Result<Self, EnvError> {
        cfg.validate()?;
        if num_envs == 0 {
            return Err(EnvError::InvalidConfig("num_envs must be ≥ 1".into()));
        }
        let spec = cfg.spec(num_envs, autoreset);
        let masses = (0..num_envs).map(|i| Mass::new(cfg.dim, i as u64)).collect();
        Ok(Self {
            cfg,
            spec,
            masses,
            pool,
            closed: false,
        })
    }

    /// Parses reset options: `{"x0": [..dim..]}` for all envs, or an array of such objects (one per env).
    fn parse_options(&self, options: Option<&serde_json::Value>) -> Result<Vec<Option<Vec<f64>>>, EnvError> {
        let n = self.masses.len();
        let d = self.cfg.dim;
        let one = |v: &serde_json::Value| -> Result<Option<Vec<f64>>, EnvError> {
            let obj = v
                .as_object()
                .ok_or_else(|| EnvError::InvalidRequest(format!("reset options must be objects, got {v}")))?;
            if let Some(k) = obj.keys().find(|k| k.as_str() != "x0") {
                return Err(EnvError::InvalidRequest(format!(
                    "unknown reset option {k:?} (known: x0)"
                )));
            }
            match obj.get("x0") {
                None => Ok(None),
                Some(x0) => {
                    let x: Vec<f64> = serde_json::from_value(x0.clone())
                        .map_err(|e| EnvError::InvalidRequest(format!("x0: {e}")))?;
                    if x.len() != d || x.iter().any(|v| !v.is_finite() || v.abs() > self.cfg.bound_m) {
                        return Err(EnvError::InvalidRequest(format!(
                            "x0 must be {d} finite values within ±bound_m = {}",
                            self.cfg.bound_m
                        )));
                    }
                    Ok(Some(x))
                }
            }
        };
        match options {
            None => Ok(vec![None; n]),
            Some(serde_json::Value::Array(items)) => {
                if items.len() != n {
                    return Err(EnvError::InvalidRequest(format!(
                        "{} per-env option objects for {n} envs",
                        items.len()
                    )));
                }
                items.iter().map(one).collect()
            }
            Some(v) => {
                let x = one(v)?;
                Ok(vec![x; n])
            }
        }
    }

    fn write_info(info: &mut [f32], o: &Outcome, steps: u64) {
        info[0] = o.reward_position as f32;
        info[1] = o.reward_action as f32;
        info[2] = steps as f32;
    }
}

impl VecEnv for LinearBatch {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(
        &mut self,
        seeds: &Seeds,
        options: Option<&serde_json::Value>,
        out: &mut StepBuffers,
    ) -> Result<(), EnvError> {
        if self.closed {
            return Err(EnvError::Closed);
        }
        let n = self.masses.len();
        let per_env_seeds: Option<Vec<u64>> = match seeds {
            Seeds::None => None,
            Seeds::Base(b) => Some((0..n as u64).map(|i| b.wrapping_add(i)).collect()),
            Seeds::PerEnv(v) if v.len() == n => Some(v.clone()),
            Seeds::PerEnv(v) => {
                return Err(EnvError::InvalidRequest(format!(
                    "{} seeds for {n} envs",
                    v.len()
                )))
            }
        };
        let x0 = self.parse_options(options)?;
        let (o, d) = (self.spec.observation_space.size(), self.cfg.dim);
        let cfg = &self.cfg;
        for (i, m) in self.masses.iter_mut().enumerate() {
            if let Some(s) = &per_env_seeds {
                m.rng = StdRng::seed_from_u64(s[i]);
            }
            m.reset(cfg, x0[i].as_deref());
            m.write_obs(&mut out.obs[i * o..(i + 1) * o]);
            debug_assert_eq!(o, 2 * d);
        }
        out.rewards.iter_mut().for_each(|r| *r = 0.0);
        out.terminated.iter_mut().for_each(|f| *f = 0);
        out.truncated.iter_mut().for_each(|f| *f = 0);
        out.info.iter_mut().for_each(|v| *v = 0.0);
        out.has_final.iter_mut().for_each(|f| *f = 0);
        out.final_obs.iter_mut().for_each(|v| *v = 0.0);
        out.final_info.iter_mut().for_each(|v| *v = 0.0);
        Ok(())
    }

    fn step(&mut self, actions: &[f32], out: &mut StepBuffers) -> Result<(), EnvError> {
        if self.closed {
            return Err(EnvError::Closed);
        }
        let (n, d) = (self.masses.len(), self.cfg.dim);
        if actions.len() != n * d {
            return Err(EnvError::InvalidRequest(format!(
                "{} action values for {n} envs × {d}",
                actions.len()
            )));
        }
        if let Some(k) = actions.iter().position(|a| !a.is_finite() || a.abs() > 1.0) {
            return Err(EnvError::InvalidRequest(format!(
                "action {} of env {} is {}, must be finite and in [-1, 1]",
                k % d,
                k / d,
                actions[k]
            )));
        }
        let cfg = &self.cfg;
        let same_step = self.spec.autoreset_mode == AutoresetMode::SameStep;
        let (o, i_sz) = (2 * d, INFO_SIZE);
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
        let row = |k: usize| k * d..(k + 1) * d;
        let ended: Vec<usize> = if n >= PARALLEL_MIN_ENVS {
            let zipped = self.masses.par_iter_mut().zip(
                obs.par_chunks_mut(o).zip(
                    rewards.par_iter_mut().zip(
                        terminated
                            .par_iter_mut()
                            .zip(truncated.par_iter_mut().zip(info.par_chunks_mut(i_sz))),
                    ),
                ),
            );
            self.pool.install(|| {
                zipped
                    .enumerate()
                    .filter_map(|(k, (m, (obs, (rew, (term, (trunc, info))))))| {
                        let out = Row {
                            obs,
                            rew,
                            term,
                            trunc,
                            info,
                        };
                        step_env(cfg, &actions[row(k)], same_step, m, out).then_some(k)
                    })
                    .collect()
            })
        } else {
            // The same, inline: small batches would spend more on the pool's hand-off than on stepping.
            let seq = self.masses.iter_mut().zip(
                obs.chunks_mut(o).zip(
                    rewards.iter_mut().zip(
                        terminated
                            .iter_mut()
                            .zip(truncated.iter_mut().zip(info.chunks_mut(i_sz))),
                    ),
                ),
            );
            seq.enumerate()
                .filter_map(|(k, (m, (obs, (rew, (term, (trunc, info))))))| {
                    let out = Row {
                        obs,
                        rew,
                        term,
                        trunc,
                        info,
                    };
                    step_env(cfg, &actions[row(k)], same_step, m, out).then_some(k)
                })
                .collect()
        };
        if same_step {
            has_final.iter_mut().for_each(|f| *f = 0);
            for k in ended {
                let m = &mut self.masses[k];
                final_obs[k * o..(k + 1) * o].copy_from_slice(&obs[k * o..(k + 1) * o]);
                final_info[k * i_sz..(k + 1) * i_sz].copy_from_slice(&info[k * i_sz..(k + 1) * i_sz]);
                has_final[k] = 1;
                m.reset(cfg, None);
                m.write_obs(&mut obs[k * o..(k + 1) * o]);
            }
        }
        Ok(())
    }

    fn close(&mut self) {
        self.closed = true;
    }
}

/// Serves [`LINEAR_TASK_ID`].
#[derive(Debug, Clone, Copy, Default)]
pub struct LinearFactory;

impl EnvFactory for LinearFactory {
    fn list_tasks(&self) -> Vec<TaskInfo> {
        vec![TaskInfo {
            id: LINEAR_TASK_ID.into(),
            doc: "Protocol test task: a damped point mass per environment (not physics).".into(),
            default_config: serde_json::to_value(LinearConfig::default()).unwrap_or_default(),
        }]
    }

    fn make(
        &self,
        task_id: &str,
        num_envs: usize,
        config: &serde_json::Value,
        autoreset: AutoresetMode,
        pool: Arc<ThreadPool>,
    ) -> Result<Box<dyn VecEnv>, EnvError> {
        if task_id != LINEAR_TASK_ID {
            return Err(EnvError::InvalidRequest(format!("unknown task id {task_id:?}")));
        }
        let defaults = serde_json::to_value(LinearConfig::default())
            .map_err(|e| EnvError::Backend(format!("default config: {e}")))?;
        let merged = merge_config(&defaults, config)?;
        let cfg: LinearConfig =
            serde_json::from_value(merged).map_err(|e| EnvError::InvalidConfig(e.to_string()))?;
        Ok(Box::new(LinearBatch::new(cfg, num_envs, autoreset, pool)?))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pool(threads: usize) -> Arc<ThreadPool> {
        Arc::new(
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap(),
        )
    }

    fn batch(n: usize, mode: AutoresetMode, cfg: LinearConfig) -> (LinearBatch, StepBuffers) {
        let b = LinearBatch::new(cfg, n, mode, pool(2)).unwrap();
        let buf = StepBuffers::for_spec(b.spec());
        (b, buf)
    }

    #[test] // x0 = 0.5, a = 1, dt = 0.05, g = 1: x' = 0.5 (v was 0), v' = 0.05; reward = −0.25 − 0.01.
    fn one_step_by_hand() {
        let cfg = LinearConfig {
            dim: 1,
            ..Default::default()
        };
        let (mut b, mut buf) = batch(1, AutoresetMode::NextStep, cfg);
        b.reset(&Seeds::None, Some(&serde_json::json!({"x0": [0.5]})), &mut buf)
            .unwrap();
        b.step(&[1.0], &mut buf).unwrap();
        assert_eq!(buf.obs, vec![0.5, 0.05]);
        assert!((buf.rewards[0] - (-0.26)).abs() < 1e-12);
        assert_eq!(buf.info[2], 1.0);
    }

    #[test] // Bit-identical results for 1 and 2 threads, on a batch large enough to go parallel.
    fn thread_count_determinism() {
        let run = |threads| {
            let mut b = LinearBatch::new(
                LinearConfig::default(),
                300,
                AutoresetMode::SameStep,
                pool(threads),
            )
            .unwrap();
            let mut buf = StepBuffers::for_spec(b.spec());
            b.reset(&Seeds::Base(11), None, &mut buf).unwrap();
            for t in 0..50 {
                let a: Vec<f32> = (0..600).map(|k| ((k * 7 + t) % 13) as f32 / 6.5 - 1.0).collect();
                b.step(&a, &mut buf).unwrap();
            }
            buf
        };
        assert_eq!(run(1), run(2));
    }

    #[test] // Push out with a = 1 from x = 1.9: x passes 2.0 within a few steps → terminated.
    fn termination_and_next_step_autoreset() {
        let cfg = LinearConfig {
            dim: 1,
            ..Default::default()
        };
        let (mut b, mut buf) = batch(1, AutoresetMode::NextStep, cfg);
        b.reset(
            &Seeds::Base(0),
            Some(&serde_json::json!({"x0": [1.99]})),
            &mut buf,
        )
        .unwrap();
        let mut steps = 0;
        while buf.terminated[0] == 0 {
            b.step(&[1.0], &mut buf).unwrap();
            steps += 1;
            assert!(steps < 20, "never terminated");
        }
        b.step(&[1.0], &mut buf).unwrap(); // the reset step
        assert_eq!((buf.rewards[0], buf.terminated[0], buf.truncated[0]), (0.0, 0, 0));
        assert!(buf.obs[0].abs() <= 0.5 && buf.obs[1] == 0.0, "{:?}", buf.obs);
    }

    #[test] // Same-step: the ending step returns the reset obs and keeps the last one in final_obs.
    fn truncation_same_step_keeps_final_obs() {
        let cfg = LinearConfig {
            dim: 1,
            max_episode_steps: 3,
            ..Default::default()
        };
        let (mut b, mut buf) = batch(2, AutoresetMode::SameStep, cfg);
        b.reset(&Seeds::Base(5), None, &mut buf).unwrap();
        for _ in 0..3 {
            b.step(&[0.0, 0.0], &mut buf).unwrap();
        }
        assert_eq!(buf.truncated, vec![1, 1]);
        assert_eq!(buf.has_final, vec![1, 1]);
        assert_eq!(buf.final_info[2], 3.0);
        assert_eq!(buf.obs[1], 0.0); // velocity of the fresh episode
    }

    #[test]
    fn bad_actions_and_config_rejected() {
        let (mut b, mut buf) = batch(2, AutoresetMode::NextStep, LinearConfig::default());
        b.reset(&Seeds::None, None, &mut buf).unwrap();
        let e = b.step(&[0.0, f32::NAN, 0.0, 0.0], &mut buf).unwrap_err();
        assert!(
            e.to_string().contains("env 0") && e.to_string().contains("NaN"),
            "{e}"
        );
        assert!(b.step(&[0.0; 3], &mut buf).is_err());
        let bad = LinearConfig {
            dt_s: 1.0,
            damping: 2.0,
            ..Default::default()
        };
        assert!(bad.validate().unwrap_err().to_string().contains("dt_s · damping"));
        let f = LinearFactory;
        let e = f
            .make(
                LINEAR_TASK_ID,
                1,
                &serde_json::json!({"dimm": 3}),
                AutoresetMode::NextStep,
                pool(1),
            )
            .err()
            .unwrap();
        assert!(e.to_string().contains("dimm"), "{e}");
    }

    #[test] // envpool's seed test: same seed → same start, different seed → different start.
    fn seeds_are_honoured() {
        let start = |seed| {
            let (mut b, mut buf) = batch(4, AutoresetMode::NextStep, LinearConfig::default());
            b.reset(&Seeds::Base(seed), None, &mut buf).unwrap();
            buf.obs
        };
        assert_eq!(start(1), start(1));
        assert_ne!(start(1), start(2));
    }
}
