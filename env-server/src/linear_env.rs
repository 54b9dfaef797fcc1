//! `softrod/LinearTest-v0`: a deterministic point mass for testing the protocol, not physics.
//!
//! Each environment is a damped point mass in `dim` dimensions, `x' = x + dt v`,
//! `v' = (1 − dt c) v + dt g a`, with the action `a` clipped to `[-1, 1]^dim` (as the registered tasks
//! clip theirs). Observation `[x; v]`.
//! Reward `−‖x‖² − w ‖a‖²`, split into `reward_position` and `reward_action` in the info.
//! Terminated when `‖x‖∞ > bound`, truncated after `max_episode_steps`. Resets draw `x` uniformly in
//! `[-init_range, init_range]` from a per-environment ChaCha RNG, `v = 0`, or start at the reset option `x0`.
//! A [`SingleEnv`] batched by the same driver as the registered tasks (`softrod_core::batch`), so the
//! protocol tests exercise the real driver. The server serves it only with `--test-task`.

use std::sync::Arc;

use rand::{rngs::StdRng, Rng, SeedableRng};
use rayon::ThreadPool;
use serde::{Deserialize, Serialize};
use softrod_core::batch::{Outcome, SingleEnv, VecBatch};
use softrod_core::env::{AutoresetMode, BoxSpace, EnvError, EnvSpec, NamedSlice, VecEnv};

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
pub struct PointMass {
    cfg: Arc<LinearConfig>,
    x: Vec<f64>,
    v: Vec<f64>,
    steps: u64,
    rng: StdRng,
}

/// The reset options of one point mass.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinearOptions {
    /// The initial position (`dim` finite values within ±`bound_m`) instead of a random one.
    pub x0: Option<Vec<f64>>,
}

impl PointMass {
    /// A point mass of `cfg` whose stream starts from `seed`.
    pub fn new(cfg: Arc<LinearConfig>, seed: u64) -> Self {
        let d = cfg.dim;
        Self {
            cfg,
            x: vec![0.0; d],
            v: vec![0.0; d],
            steps: 0,
            rng: StdRng::seed_from_u64(seed),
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

impl SingleEnv for PointMass {
    type Options = LinearOptions;

    /// Point masses are cheap: batches smaller than this step inline (the pool's hand-off costs more).
    const PARALLEL_MIN_ENVS: usize = PARALLEL_MIN_ENVS;

    fn parse_options(&self, options: &serde_json::Value) -> Result<LinearOptions, EnvError> {
        let bad = |m: String| EnvError::InvalidRequest(m);
        if !options.is_object() {
            return Err(bad(format!("reset options must be objects, got {options}")));
        }
        let o: LinearOptions = serde_json::from_value(options.clone())
            .map_err(|e| bad(format!("reset options: {e} (known: x0)")))?;
        let (d, bound) = (self.cfg.dim, self.cfg.bound_m);
        if let Some(x) = &o.x0 {
            if x.len() != d || x.iter().any(|v| !v.is_finite() || v.abs() > bound) {
                return Err(bad(format!(
                    "x0 must be {d} finite values within ±bound_m = {bound}"
                )));
            }
        }
        Ok(o)
    }

    fn reset(
        &mut self,
        seed: Option<u64>,
        options: Option<&LinearOptions>,
        obs: &mut [f32],
        info: &mut [f32],
    ) -> Result<(), EnvError> {
        if let Some(s) = seed {
            self.rng = StdRng::seed_from_u64(s);
        }
        match options.and_then(|o| o.x0.as_deref()) {
            Some(x0) => self.x.copy_from_slice(x0),
            None => {
                let r = self.cfg.init_range_m;
                for x in &mut self.x {
                    *x = if r > 0.0 {
                        self.rng.random_range(-r..=r)
                    } else {
                        0.0
                    };
                }
            }
        }
        self.v.fill(0.0);
        self.steps = 0;
        self.write_obs(obs);
        info.fill(0.0);
        Ok(())
    }

    fn step(&mut self, action: &[f32], obs: &mut [f32], info: &mut [f32]) -> Result<Outcome, EnvError> {
        let cfg = &*self.cfg;
        let (dt, c, g) = (cfg.dt_s, cfg.damping, cfg.gain);
        let a = |k: usize| f64::from(action[k].clamp(-1.0, 1.0));
        for k in 0..self.x.len() {
            self.x[k] += dt * self.v[k];
            self.v[k] = (1.0 - dt * c) * self.v[k] + dt * g * a(k);
        }
        self.steps += 1;
        let reward_position = -self.x.iter().map(|x| x * x).sum::<f64>();
        let reward_action = -cfg.action_weight * (0..self.x.len()).map(|k| a(k) * a(k)).sum::<f64>();
        let terminated = self.x.iter().any(|x| x.abs() > cfg.bound_m);
        let truncated = !terminated && self.steps >= cfg.max_episode_steps;
        self.write_obs(obs);
        info[0] = reward_position as f32;
        info[1] = reward_action as f32;
        info[2] = self.steps as f32;
        Ok(Outcome {
            reward: reward_position + reward_action,
            terminated,
            truncated,
            failure: None,
        })
    }
}

/// A batch of point masses.
pub type LinearBatch = VecBatch<PointMass>;

/// A batch of `num_envs` point masses of a validated `cfg`, on `pool`; each env's stream starts from seed
/// `i` until the first seeded reset.
pub fn linear_batch(
    cfg: LinearConfig,
    num_envs: usize,
    autoreset: AutoresetMode,
    pool: Arc<ThreadPool>,
) -> Result<LinearBatch, EnvError> {
    cfg.validate()?;
    let spec = cfg.spec(num_envs, autoreset);
    let cfg = Arc::new(cfg);
    let masses = (0..num_envs)
        .map(|i| PointMass::new(cfg.clone(), i as u64))
        .collect();
    VecBatch::from_envs(spec, masses, pool)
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
        Ok(Box::new(linear_batch(cfg, num_envs, autoreset, pool)?))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use softrod_core::env::{Seeds, StepBuffers};

    fn pool(threads: usize) -> Arc<ThreadPool> {
        Arc::new(
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap(),
        )
    }

    fn batch(n: usize, mode: AutoresetMode, cfg: LinearConfig) -> (LinearBatch, StepBuffers) {
        let b = linear_batch(cfg, n, mode, pool(2)).unwrap();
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
            let mut b = linear_batch(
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
