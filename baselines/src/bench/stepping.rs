//! The accuracy of the RL environment's own stepping, per feedforward controller and (substeps, Newton
//! iterations): the thesis experiment stepped exactly as `TaskInstance::step` does it (one control period at
//! a time, the stepper invalidated at every period because the action may change, breakpoints of the
//! reference set), against the converged adaptive reference of the same task ODE. Unlike
//! `accuracy_by_stepping` (one `integrate_fixed` run, FSAL carried across periods), the evaluation count
//! here includes the fresh start-of-period evaluation the environment pays.

use super::task_cost::{reference_config, reference_profile, thesis_task_config, THESIS_EXPERIMENT_S};
use serde::Serialize;
use softrod_core::control::ControllerKind;
use softrod_core::integrate::{integrate_adaptive, FixedStepper, StepperConfig};
use softrod_core::rod::MAX_TENDONS;
use softrod_core::system::SecondOrderSystem;
use softrod_core::task::metrics::Markers;
use softrod_core::task::{CompiledTask, TaskDynamics};

/// (substeps per control period, Newton iterations per stage) of the scan; (1, ·) and (2, 1) are the
/// candidates with at most 4 evaluations per env-step.
pub const STEPPINGS: [(u32, u32); 7] = [(1, 1), (1, 2), (1, 3), (2, 1), (2, 2), (3, 1), (4, 1)];
/// The controllers compared.
pub const CONTROLLERS: [ControllerKind; 2] =
    [ControllerKind::ThesisEq32, ControllerKind::GravityCompensation];

/// One entry of the table.
#[derive(Debug, Clone, Serialize)]
pub struct SteppingAccuracy {
    /// Feedforward law.
    pub controller: ControllerKind,
    /// Substeps per control period.
    pub substeps: u32,
    /// Newton iterations per implicit stage.
    pub newton_iterations: u32,
    /// Largest linkage deviation (mm) of reference and plant rods over the 5 s experiment.
    pub accuracy_mm: f64,
    /// Task-ODE evaluations (each evaluates every rod once) per control period, as the environment pays them.
    pub evaluations_per_env_step: f64,
}

/// The table for `controller` over `steppings` (one adaptive reference run, then one fixed run per entry).
pub fn scan(controller: ControllerKind, steppings: &[(u32, u32)]) -> Result<Vec<SteppingAccuracy>, String> {
    let mut config = thesis_task_config(false);
    config.controller = controller;
    let task = CompiledTask::new(config).map_err(|e| e.to_string())?;
    let cfg = &task.config;
    let rods = &task.nominal;
    let profile = reference_profile(&task);
    let residual = [0.0; MAX_TENDONS];
    let mut dynamics = TaskDynamics::new(&task, rods, &profile, &residual);
    let dof = dynamics.dof();
    let n = rods.reference.dof();
    let dt = cfg.control_period_s;
    let periods = (THESIS_EXPERIMENT_S / dt).round() as usize;
    let t_out: Vec<f64> = (0..=periods).map(|i| i as f64 * dt).collect();
    let zero = vec![0.0; dof];
    let (reference, _) = integrate_adaptive(&mut dynamics, &reference_config(), 0.0, &zero, &zero, &t_out)
        .map_err(|e| e.to_string())?;
    let markers = [
        Markers::new(&rods.reference, &task.markers_s).map_err(|e| e.to_string())?,
        Markers::new(&rods.plant, &task.markers_s).map_err(|e| e.to_string())?,
    ];
    let rod_list = [&rods.reference, &rods.plant];
    let count = task.markers_s.len();
    let deviation = |got: &[f64], want: &[f64]| -> f64 {
        let mut worst: f64 = 0.0;
        for r in 0..2 {
            let a = markers[r].positions(rod_list[r], &got[r * n..(r + 1) * n]);
            let b = markers[r].positions(rod_list[r], &want[r * n..(r + 1) * n]);
            for m in 0..count {
                worst = worst.max((a[m] - b[m]).norm());
            }
        }
        worst
    };
    let breakpoints = dynamics.breakpoints();
    steppings
        .iter()
        .map(|&(substeps, newton_iterations)| {
            let mut stepper = FixedStepper::new(
                dof,
                StepperConfig {
                    newton_iterations,
                    ..cfg.integrator
                },
            )
            .map_err(|e| e.to_string())?;
            stepper.set_breakpoints(&breakpoints);
            let (mut q, mut qd) = (zero.clone(), zero.clone());
            let (mut worst, mut evaluations) = (0.0f64, 0u64);
            for i in 0..periods {
                let stats = stepper
                    .step_period(&mut dynamics, t_out[i], dt, substeps, true, &mut q, &mut qd)
                    .map_err(|e| e.to_string())?;
                evaluations += u64::from(stats.rhs_evaluations);
                let want = reference.q_at(i + 1).ok_or("reference sample missing")?;
                worst = worst.max(deviation(&q, want));
            }
            Ok(SteppingAccuracy {
                controller,
                substeps,
                newton_iterations,
                accuracy_mm: worst * 1e3,
                evaluations_per_env_step: evaluations as f64 / periods as f64,
            })
        })
        .collect()
}
