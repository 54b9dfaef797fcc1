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
use softrod_core::rod::Rod;
use softrod_core::rod::MAX_TENDONS;
use softrod_core::system::SecondOrderSystem;
use softrod_core::task::metrics::Markers;
use softrod_core::task::{CompiledTask, TaskDynamics, TaskRods};

/// (substeps per control period, Newton iterations per stage) of the scan; (1, ·) and (2, 1) are the
/// candidates with at most 4 evaluations per env-step.
pub const STEPPINGS: [(u32, u32); 7] = [(1, 1), (1, 2), (1, 3), (2, 1), (2, 2), (3, 1), (4, 1)];
/// The controllers compared.
pub const CONTROLLERS: [ControllerKind; 2] =
    [ControllerKind::ThesisEq32, ControllerKind::GravityCompensation];

/// The largest linkage (marker) distance between two states of the reference and plant rods.
pub struct LinkageDeviation<'a> {
    rods: [&'a Rod; 2],
    markers: [Markers; 2],
}

impl<'a> LinkageDeviation<'a> {
    /// For the reference and plant rods of `rods`, at the arc lengths `markers_s`.
    pub fn new(rods: &'a TaskRods, markers_s: &[f64]) -> Result<Self, String> {
        let markers = [
            Markers::new(&rods.reference, markers_s).map_err(|e| e.to_string())?,
            Markers::new(&rods.plant, markers_s).map_err(|e| e.to_string())?,
        ];
        Ok(Self {
            rods: [&rods.reference, &rods.plant],
            markers,
        })
    }

    /// max over both rods and every marker of |x_got − x_want| (m); `got`, `want` are task states [q_ref, q_plant, …].
    pub fn max_m(&self, got: &[f64], want: &[f64]) -> f64 {
        let n = self.rods[0].dof();
        let mut worst: f64 = 0.0;
        for r in 0..2 {
            let a = self.markers[r].positions(self.rods[r], &got[r * n..(r + 1) * n]);
            let b = self.markers[r].positions(self.rods[r], &want[r * n..(r + 1) * n]);
            for (x, y) in a.iter().zip(&b).take(self.markers[r].len()) {
                worst = worst.max((x - y).norm());
            }
        }
        worst
    }
}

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
    let dt = cfg.control_period_s;
    let periods = (THESIS_EXPERIMENT_S / dt).round() as usize;
    let t_out: Vec<f64> = (0..=periods).map(|i| i as f64 * dt).collect();
    let zero = vec![0.0; dof];
    let (reference, _) = integrate_adaptive(&mut dynamics, &reference_config(), 0.0, &zero, &zero, &t_out)
        .map_err(|e| e.to_string())?;
    let deviation = LinkageDeviation::new(rods, &task.markers_s)?;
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
                worst = worst.max(deviation.max_m(&q, want));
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
