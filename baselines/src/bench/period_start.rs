//! The accuracy of the environment's stepping under a changing action: a real `TaskInstance` steps an
//! episode while a seeded random policy changes the residual on every tendon every period (the roughest a
//! policy gets), against the converged adaptive reference of the same piecewise-constant residual (one
//! adaptive run per control period). Two tables:
//! - `accuracy_by_period_start`: the thesis experiment per `period_start` (evaluate or carry), guess
//!   (`Predictor`) and (substeps, Newton iterations). This is what `PeriodStart::Carry` and the linearized
//!   guess have to survive: with zero actions (the other tables) nothing jumps.
//! - `accuracy_by_task`: every registered id with its own defaults (episode, residual scale, stepping).

use super::stepping::LinkageDeviation;
use super::task_cost::{reference_config, thesis_task_config, THESIS_EXPERIMENT_S};
use rand::{Rng, SeedableRng};
use serde::Serialize;
use softrod_core::integrate::{integrate_adaptive, Predictor};
use softrod_core::registry::{default_config, TASK_IDS};
use softrod_core::rod::MAX_TENDONS;
use softrod_core::task::{CompiledTask, PeriodStart, TaskConfig, TaskDynamics, TaskInstance, TaskRods};
use std::sync::Arc;

/// (substeps, Newton iterations) of the thesis-experiment scan.
pub const STEPPINGS: [(u32, u32); 7] = [(1, 1), (1, 2), (2, 1), (2, 2), (3, 1), (4, 1), (6, 1)];
/// (period start, guess) of the thesis-experiment scan.
const STARTS: [(PeriodStart, Predictor); 3] = [
    (PeriodStart::Evaluate, Predictor::Explicit),
    (PeriodStart::Carry, Predictor::Explicit),
    (PeriodStart::Carry, Predictor::Linearized),
];
/// The policy's seed.
const POLICY_SEED: u64 = 11;
/// The episode seed of `accuracy_by_task` (its reference profile and randomized rods).
const EPISODE_SEED: u64 = 0;

/// One entry of `accuracy_by_period_start`.
#[derive(Debug, Clone, Serialize)]
pub struct PeriodStartAccuracy {
    /// Where a period's first step takes its start acceleration.
    pub period_start: PeriodStart,
    /// The implicit stages' initial guess.
    pub predictor: Predictor,
    /// Substeps per control period.
    pub substeps: u32,
    /// Newton iterations per implicit stage.
    pub newton_iterations: u32,
    /// Largest linkage deviation (mm) of reference and plant rods over the 5 s experiment.
    pub accuracy_mm: f64,
    /// Task-ODE evaluations per env-step the environment paid.
    pub evaluations_per_env_step: f64,
}

/// One entry of `accuracy_by_task`.
#[derive(Debug, Clone, Serialize)]
pub struct TaskAccuracy {
    /// The registered id, with its default config.
    pub task: &'static str,
    /// Residual per unit action (N): the policy's jumps are up to twice this.
    pub residual_scale_n: f64,
    /// Substeps per control period.
    pub substeps: u32,
    /// Where a period's first step takes its start acceleration.
    pub period_start: PeriodStart,
    /// The implicit stages' initial guess.
    pub predictor: Predictor,
    /// Largest linkage deviation (mm) of reference and plant rods over one episode (`None` if it failed).
    pub accuracy_mm: Option<f64>,
    /// Task-ODE evaluations per env-step the environment paid (`None` if it failed).
    pub evaluations_per_env_step: Option<f64>,
    /// Why the episode failed, if it did (the eq. (32) ids can diverge under this policy).
    pub failure: Option<String>,
}

/// The random policy: a normalized action in [−1, 1] per plant tendon, for each control period.
fn policy(periods: usize, tendons: usize) -> Vec<[f32; MAX_TENDONS]> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(POLICY_SEED);
    (0..periods)
        .map(|_| {
            let mut a = [0.0f32; MAX_TENDONS];
            for x in a.iter_mut().take(tendons) {
                *x = rng.random_range(-1.0..=1.0);
            }
            a
        })
        .collect()
}

/// A task's episode (seed [`EPISODE_SEED`]) under the random policy, and its converged solution.
struct RoughEpisode {
    rods: TaskRods,
    markers_s: Vec<f64>,
    actions: Vec<[f32; MAX_TENDONS]>,
    /// The converged task state at the end of every period.
    want: Vec<Vec<f64>>,
}

impl RoughEpisode {
    /// The episode of `config` over `duration_s`: one adaptive run per period with that period's residual held.
    fn new(config: TaskConfig, duration_s: f64) -> Result<Self, String> {
        let base = Arc::new(CompiledTask::new(config).map_err(|e| e.to_string())?);
        let probe = Self::instance(&base)?;
        let (rods, profile) = (probe.rods().clone(), probe.profile().clone());
        let cfg = &base.config;
        let (n, np) = (rods.reference.dof(), rods.plant.n_tendons());
        let dt = cfg.control_period_s;
        let periods = (duration_s / dt).round() as usize;
        let actions = policy(periods, np);
        let dof = n * rods.count();
        let (mut q, mut qd) = (vec![0.0; dof], vec![0.0; dof]);
        let mut want = Vec::with_capacity(periods);
        for (i, action) in actions.iter().enumerate() {
            let mut residual = [0.0; MAX_TENDONS];
            for j in 0..np {
                residual[j] = f64::from(action[j]) * cfg.residual_scale_n;
            }
            let mut dynamics = TaskDynamics::new(&base, &rods, &profile, &residual);
            let t = [i as f64 * dt, (i + 1) as f64 * dt];
            let (run, _) = integrate_adaptive(&mut dynamics, &reference_config(), t[0], &q, &qd, &t)
                .map_err(|e| e.to_string())?;
            q.copy_from_slice(run.q_at(1).ok_or("reference sample missing")?);
            qd.copy_from_slice(run.qd_at(1).ok_or("reference sample missing")?);
            want.push(q.clone());
        }
        Ok(Self {
            rods,
            markers_s: base.markers_s.clone(),
            actions,
            want,
        })
    }

    /// An instance of `task` reset to the episode.
    fn instance(task: &Arc<CompiledTask>) -> Result<TaskInstance, String> {
        let mut env = TaskInstance::new(task.clone(), EPISODE_SEED).map_err(|e| e.to_string())?;
        let mut obs = vec![0.0f32; task.layout.observation.size()];
        let mut info = vec![0.0f32; task.layout.info_size];
        env.reset(None, None, &mut obs, &mut info)
            .map_err(|e| e.to_string())?;
        Ok(env)
    }

    /// (largest linkage deviation in mm, evaluations per env-step) of `config`'s stepping, which must
    /// describe the same physics as the config the episode was built from.
    fn deviation(&self, config: TaskConfig) -> Result<(f64, f64), String> {
        let task = Arc::new(CompiledTask::new(config).map_err(|e| e.to_string())?);
        let mut env = Self::instance(&task)?;
        let mut obs = vec![0.0f32; task.layout.observation.size()];
        let mut info = vec![0.0f32; task.layout.info_size];
        let deviation = LinkageDeviation::new(&self.rods, &self.markers_s)?;
        let np = self.rods.plant.n_tendons();
        let mut worst: f64 = 0.0;
        for (action, want) in self.actions.iter().zip(&self.want) {
            env.step(&action[..np], &mut obs, &mut info);
            if let Some(f) = env.failure() {
                return Err(f.to_string());
            }
            worst = worst.max(deviation.max_m(env.q(), want));
        }
        let periods = self.actions.len() as f64;
        Ok((worst * 1e3, env.evaluations() as f64 / periods))
    }
}

/// `base` with another stepping.
fn stepped(
    base: TaskConfig,
    period_start: PeriodStart,
    predictor: Predictor,
    substeps: u32,
    newton_iterations: u32,
) -> TaskConfig {
    let mut config = base;
    config.period_start = period_start;
    config.substeps = substeps;
    config.integrator.newton_iterations = newton_iterations;
    config.integrator.predictor = predictor;
    config
}

/// `accuracy_by_period_start`: the thesis experiment over [`STARTS`] × [`STEPPINGS`].
pub fn scan() -> Result<Vec<PeriodStartAccuracy>, String> {
    let episode = RoughEpisode::new(thesis_task_config(false), THESIS_EXPERIMENT_S)?;
    let mut table = Vec::new();
    for (period_start, predictor) in STARTS {
        for (substeps, newton_iterations) in STEPPINGS {
            let config = stepped(
                thesis_task_config(false),
                period_start,
                predictor,
                substeps,
                newton_iterations,
            );
            let (accuracy_mm, evaluations_per_env_step) = episode
                .deviation(config)
                .map_err(|e| format!("{period_start:?}, {predictor:?}, {substeps} substeps: {e}"))?;
            table.push(PeriodStartAccuracy {
                period_start,
                predictor,
                substeps,
                newton_iterations,
                accuracy_mm,
                evaluations_per_env_step,
            });
        }
    }
    Ok(table)
}

/// `accuracy_by_task`: one episode of every registered id under the random policy, with its defaults; an
/// episode that fails (the stepping or the reference) is reported as such.
pub fn by_task() -> Result<Vec<TaskAccuracy>, String> {
    TASK_IDS
        .iter()
        .map(|&task| {
            let config = default_config(task).map_err(|e| e.to_string())?;
            let outcome = RoughEpisode::new(config.clone(), config.episode_s)
                .and_then(|episode| episode.deviation(config.clone()));
            Ok(TaskAccuracy {
                task,
                residual_scale_n: config.residual_scale_n,
                substeps: config.substeps,
                period_start: config.period_start,
                predictor: config.integrator.predictor,
                accuracy_mm: outcome.as_ref().ok().map(|o| o.0),
                evaluations_per_env_step: outcome.as_ref().ok().map(|o| o.1),
                failure: outcome.err(),
            })
        })
        .collect()
}
