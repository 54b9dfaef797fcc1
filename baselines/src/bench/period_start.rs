//! The accuracy of the environment's stepping under a changing action, per `period_start` (evaluate or
//! carry) and substep count: a real `TaskInstance` of the thesis task (stable feedforward) steps the
//! thesis experiment while a seeded random policy changes the residual on every tendon every period (the
//! roughest a policy gets), against the converged adaptive reference of the same piecewise-constant
//! residual (one adaptive run per control period). This is what `PeriodStart::Carry` has to survive: with
//! zero actions (the other tables) the carried correction is zero.

use super::stepping::LinkageDeviation;
use super::task_cost::{reference_config, thesis_task_config, THESIS_EXPERIMENT_S};
use rand::{Rng, SeedableRng};
use serde::Serialize;
use softrod_core::integrate::integrate_adaptive;
use softrod_core::rod::MAX_TENDONS;
use softrod_core::task::{CompiledTask, PeriodStart, TaskDynamics, TaskInstance};
use std::sync::Arc;

/// (substeps, Newton iterations) of the scan.
pub const STEPPINGS: [(u32, u32); 7] = [(1, 1), (1, 2), (2, 1), (2, 2), (3, 1), (4, 1), (6, 1)];
/// The policy's seed.
const POLICY_SEED: u64 = 11;

/// One entry of the table.
#[derive(Debug, Clone, Serialize)]
pub struct PeriodStartAccuracy {
    /// Where a period's first step takes its start acceleration.
    pub period_start: PeriodStart,
    /// Substeps per control period.
    pub substeps: u32,
    /// Newton iterations per implicit stage.
    pub newton_iterations: u32,
    /// Largest linkage deviation (mm) of reference and plant rods over the 5 s experiment.
    pub accuracy_mm: f64,
    /// Task-ODE evaluations per env-step the environment paid.
    pub evaluations_per_env_step: f64,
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

/// The table over `period_start` × [`STEPPINGS`].
pub fn scan() -> Result<Vec<PeriodStartAccuracy>, String> {
    let base = Arc::new(CompiledTask::new(thesis_task_config(false)).map_err(|e| e.to_string())?);
    let mut probe = TaskInstance::new(base.clone(), 0).map_err(|e| e.to_string())?;
    let mut obs = vec![0.0f32; base.layout.observation.size()];
    let mut info = vec![0.0f32; base.layout.info_size];
    probe
        .reset(None, None, &mut obs, &mut info)
        .map_err(|e| e.to_string())?;
    let (rods, profile) = (probe.rods().clone(), probe.profile().clone());
    let cfg = &base.config;
    let (n, np) = (rods.reference.dof(), rods.plant.n_tendons());
    let dt = cfg.control_period_s;
    let periods = (THESIS_EXPERIMENT_S / dt).round() as usize;
    let actions = policy(periods, np);
    // The reference: one adaptive run per period with that period's residual held.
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
    let deviation = LinkageDeviation::new(&rods, &base.markers_s)?;
    let mut table = Vec::new();
    for period_start in [PeriodStart::Evaluate, PeriodStart::Carry] {
        for (substeps, newton_iterations) in STEPPINGS {
            let mut config = thesis_task_config(false);
            config.period_start = period_start;
            config.substeps = substeps;
            config.integrator.newton_iterations = newton_iterations;
            let task = Arc::new(CompiledTask::new(config).map_err(|e| e.to_string())?);
            let mut env = TaskInstance::new(task.clone(), 0).map_err(|e| e.to_string())?;
            env.reset(None, None, &mut obs, &mut info)
                .map_err(|e| e.to_string())?;
            let mut worst: f64 = 0.0;
            for (action, want) in actions.iter().zip(&want) {
                env.step(&action[..np], &mut obs, &mut info);
                if let Some(f) = env.failure() {
                    return Err(format!("{period_start:?}, {substeps} substeps: {f}"));
                }
                worst = worst.max(deviation.max_m(env.q(), want));
            }
            table.push(PeriodStartAccuracy {
                period_start,
                substeps,
                newton_iterations,
                accuracy_mm: worst * 1e3,
                evaluations_per_env_step: env.evaluations() as f64 / periods as f64,
            });
        }
    }
    Ok(table)
}
