//! The dynamic experiment (thesis §V, Figs. 8–12): per reference tension u_r, the eq. (33) step (0 until
//! 1 s, then u_r) on the reference, the configured feedforward (default `gravity_compensation`) on the plant,
//! the static optimum on a second plant run, the reference tension alone on
//! the gravity-loaded baseline, stepped together either by diffsol's adaptive BDF on the task ODE (the
//! high-accuracy default of the command) or by the task's fixed-step integrator with a zero residual (the
//! RL stepping). Errors are reported at steady state (mean over the last second) and over the full run.

use crate::error::ExperimentError;
use crate::linkages::{mean, xz_errors_mm, Linkages};
use crate::setup::ExperimentSetup;
use crate::static_sweep::{row, OptimalRow, StaticRow};
use crate::stats::{error_stats, mean_vec, ErrorStats};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::Serialize;
use softrod_core::control::ControllerKind;
use softrod_core::integrate::{integrate_adaptive, AdaptiveConfig};
use softrod_core::rod::MAX_TENDONS;
use softrod_core::system::SecondOrderSystem;
use softrod_core::task::{Actuation, CompiledTask, TaskDynamics, TaskInstance};

/// How a dynamic run is integrated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Integrator {
    /// The task's fixed-step integrator, one control period at a time (the RL stepping).
    #[default]
    Fixed,
    /// diffsol's adaptive BDF at rtol 1e-8, atol 1e-10 on the task ODE ([`TaskDynamics`]), sampled at the
    /// control period (the high-accuracy reference).
    Adaptive,
}

/// The window of the steady state: the last second of the run (thesis Fig. 10).
pub const STEADY_WINDOW_S: f64 = 1.0;

/// One recorded control step.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    /// Time (s).
    pub t_s: f64,
    /// Reference q.
    pub q_reference: Vec<f64>,
    /// Plant q.
    pub q_plant: Vec<f64>,
    /// Baseline q.
    pub q_baseline: Vec<f64>,
    /// Plant tensions (N).
    pub tension_plant: Vec<f64>,
    /// Reference tension (N).
    pub tension_reference: f64,
    /// Whether the feedforward saturated.
    pub saturated: bool,
    /// Per-linkage X–Z error of the plant (mm).
    pub err_linkage_plant_mm: Vec<f64>,
    /// Per-linkage X–Z error of the baseline (mm).
    pub err_linkage_baseline_mm: Vec<f64>,
}

/// A full dynamic run at one u_r.
#[derive(Debug, Clone, PartialEq)]
pub struct Run {
    /// Reference tension (N).
    pub u_ref: f64,
    /// The state after each control step (the initial state at t = 0 first).
    pub samples: Vec<Sample>,
    /// Controlled (bending) rows of q.
    pub bending_rows: Vec<usize>,
}

/// The summary of a run: the static-sweep keys at steady state, plus full-run means and statistics.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DynamicRow {
    /// Steady-state (last-second mean) values under the static sweep's keys.
    #[serde(flatten)]
    pub steady: StaticRow,
    /// Mean X–Z linkage error of the plant over the full run (mm).
    pub err_plant_mm_full: f64,
    /// Mean X–Z linkage error of the baseline over the full run (mm).
    pub err_baseline_mm_full: f64,
    /// Per-linkage plant error averaged over the full run (mm; thesis Fig. 11).
    pub err_linkage_plant_mm_full: Vec<f64>,
    /// Per-linkage baseline error averaged over the full run (mm; thesis Fig. 11).
    pub err_linkage_baseline_mm_full: Vec<f64>,
    /// Statistics of q_plant − q_reference on the bending rows over the full run (rad; thesis Fig. 9).
    pub bending_error_full: ErrorStats,
    /// The same over the last second (rad; thesis Fig. 10).
    pub bending_error_steady: ErrorStats,
    /// Standard deviation of q_plant over the last second (a settling check: ~0 when at rest).
    pub q_plant_std_steady: Vec<f64>,
    /// Fraction of control steps at which the feedforward saturated.
    pub saturated_fraction: f64,
    /// Simulated time (s).
    pub duration_s: f64,
    /// Mean X–Z linkage error over the full run of the plant under the static-optimal controller (mm), the
    /// fourth rod configuration (its steady state is `static_optimal` among the steady keys).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub err_static_optimal_mm_full: Option<f64>,
}

/// Runs the dynamic experiment at `u_ref_n` with `integrator`.
pub fn run_with(
    setup: &ExperimentSetup,
    u_ref_n: f64,
    integrator: Integrator,
) -> Result<Run, ExperimentError> {
    match integrator {
        Integrator::Fixed => run(setup, u_ref_n),
        Integrator::Adaptive => run_adaptive(setup, u_ref_n),
    }
}

/// The sample at `t_s` of the stacked state `q` = [reference, plant, baseline] (each `n` coordinates) under
/// `act` (`np` plant tendons): coordinates, tensions and the X–Z linkage errors against the reference.
fn sample(
    task: &CompiledTask,
    linkages: &Linkages,
    (n, np): (usize, usize),
    t_s: f64,
    q: &[f64],
    act: &Actuation,
) -> Sample {
    let (qr, qp, qb) = (&q[..n], &q[n..2 * n], &q[2 * n..3 * n]);
    let pos = linkages.positions(task, qr, qb, qp);
    Sample {
        t_s,
        q_reference: qr.to_vec(),
        q_plant: qp.to_vec(),
        q_baseline: qb.to_vec(),
        tension_plant: act.plant_tensions_n[..np].to_vec(),
        tension_reference: act.reference_tensions_n[0],
        saturated: act.feedforward.saturated,
        err_linkage_plant_mm: xz_errors_mm(&pos.plant, &pos.reference),
        err_linkage_baseline_mm: xz_errors_mm(&pos.baseline, &pos.reference),
    }
}

/// Runs the dynamic experiment at `u_ref_n` with the adaptive BDF integrator on the task ODE.
pub fn run_adaptive(setup: &ExperimentSetup, u_ref_n: f64) -> Result<Run, ExperimentError> {
    let task = setup.task(u_ref_n)?;
    let linkages = Linkages::new(&task)?;
    let cfg = &task.config;
    let rods = &task.nominal;
    let n = rods.reference.dof();
    let np = rods.plant.n_tendons();
    let mut rng = ChaCha8Rng::seed_from_u64(setup.seed);
    let profile = cfg
        .reference
        .sample(rods.reference.n_tendons(), cfg.tension_max_n, &mut rng);
    let residual = [0.0; MAX_TENDONS];
    let mut dynamics = TaskDynamics::new(&task, rods, &profile, &residual);
    let steps = cfg.episode_steps();
    let t_out: Vec<f64> = (0..=steps).map(|k| k as f64 * cfg.control_period_s).collect();
    let dof = dynamics.dof();
    let zeros = vec![0.0; dof];
    let (traj, _) = integrate_adaptive(
        &mut dynamics,
        &AdaptiveConfig::high_accuracy(),
        0.0,
        &zeros,
        &zeros,
        &t_out,
    )
    .map_err(|e| ExperimentError::Dynamics {
        u_ref_n,
        time_s: e.t,
        reason: e.to_string(),
    })?;
    let mut samples = Vec::with_capacity(traj.len());
    let mut qdd = vec![0.0; dof];
    for k in 0..traj.len() {
        let (q, qd) = (traj.q_at(k).expect("in range"), traj.qd_at(k).expect("in range"));
        let t = traj.t[k];
        dynamics
            .acceleration(t, q, qd, &mut qdd)
            .map_err(|e| ExperimentError::Dynamics {
                u_ref_n,
                time_s: t,
                reason: e.to_string(),
            })?;
        samples.push(sample(&task, &linkages, (n, np), t, q, dynamics.last()));
    }
    Ok(Run {
        u_ref: u_ref_n,
        samples,
        bending_rows: task.controlled_rows.clone(),
    })
}

/// Runs the dynamic experiment at `u_ref_n` with the task's fixed-step integrator (the RL stepping).
pub fn run(setup: &ExperimentSetup, u_ref_n: f64) -> Result<Run, ExperimentError> {
    let task = setup.task(u_ref_n)?;
    let linkages = Linkages::new(&task)?;
    let lay = task.layout.clone();
    let n = lay.n;
    let np = lay.n_plant_tendons;
    let mut inst = TaskInstance::new(task.clone(), setup.seed)?;
    let mut obs = vec![0.0f32; lay.observation.low.len()];
    let mut info = vec![0.0f32; lay.info_size];
    inst.reset(Some(setup.seed), None, &mut obs, &mut info)?;
    let action = vec![0.0f32; np];
    let steps = task.config.episode_steps();
    let mut samples = Vec::with_capacity(steps as usize + 1);
    let record = |inst: &TaskInstance, samples: &mut Vec<Sample>| {
        let s = sample(
            &task,
            &linkages,
            (n, np),
            inst.time_s(),
            inst.q(),
            inst.actuation(),
        );
        samples.push(s);
    };
    record(&inst, &mut samples);
    for _ in 0..steps {
        let r = inst.step(&action, &mut obs, &mut info);
        if info[lay.info.nonfinite] != 0.0 {
            return Err(ExperimentError::Dynamics {
                u_ref_n,
                time_s: inst.time_s(),
                reason: "the integrator failed or the state became non-finite".into(),
            });
        }
        record(&inst, &mut samples);
        if r.truncated {
            break;
        }
    }
    Ok(Run {
        u_ref: u_ref_n,
        samples,
        bending_rows: task.controlled_rows.clone(),
    })
}

/// Summarizes a run (steady state = samples with t > duration − [`STEADY_WINDOW_S`]).
pub fn summarize(setup: &ExperimentSetup, run: &Run) -> Result<DynamicRow, ExperimentError> {
    let task = setup.task(run.u_ref)?;
    let linkages = Linkages::new(&task)?;
    let moving = &run.samples[1..];
    let duration = moving.last().map_or(0.0, |s| s.t_s);
    let steady_from = duration - STEADY_WINDOW_S - 1e-9;
    let steady: Vec<&Sample> = moving.iter().filter(|s| s.t_s > steady_from).collect();
    let pick = |f: &dyn Fn(&Sample) -> Vec<f64>, set: &[&Sample]| {
        mean_vec(&set.iter().map(|s| f(s)).collect::<Vec<_>>())
    };
    let all: Vec<&Sample> = moving.iter().collect();
    let q_ref = pick(&|s| s.q_reference.clone(), &steady);
    let q_plant = pick(&|s| s.q_plant.clone(), &steady);
    let q_base = pick(&|s| s.q_baseline.clone(), &steady);
    let tensions = pick(&|s| s.tension_plant.clone(), &steady);
    let pos = linkages.positions(&task, &q_ref, &q_base, &q_plant);
    let mut steady_row = row(run.u_ref, q_ref, q_base, q_plant.clone(), tensions, false, pos);
    // Errors at steady state are the time means of the errors (not the errors of the mean shape).
    steady_row.err_linkage_plant_mm = pick(&|s| s.err_linkage_plant_mm.clone(), &steady);
    steady_row.err_linkage_baseline_mm = pick(&|s| s.err_linkage_baseline_mm.clone(), &steady);
    steady_row.err_plant_mm = mean(&steady_row.err_linkage_plant_mm);
    steady_row.err_baseline_mm = mean(&steady_row.err_linkage_baseline_mm);
    steady_row.saturated = moving.iter().any(|s| s.saturated);
    let bend = |set: &[&Sample]| {
        let e: Vec<Vec<f64>> = set
            .iter()
            .map(|s| {
                run.bending_rows
                    .iter()
                    .map(|&j| s.q_plant[j] - s.q_reference[j])
                    .collect()
            })
            .collect();
        error_stats(&e, run.bending_rows.len())
    };
    let plant_steady: Vec<Vec<f64>> = steady.iter().map(|s| s.q_plant.clone()).collect();
    let lp = pick(&|s| s.err_linkage_plant_mm.clone(), &all);
    let lb = pick(&|s| s.err_linkage_baseline_mm.clone(), &all);
    Ok(DynamicRow {
        steady: steady_row,
        err_plant_mm_full: mean(&lp),
        err_baseline_mm_full: mean(&lb),
        err_linkage_plant_mm_full: lp,
        err_linkage_baseline_mm_full: lb,
        bending_error_full: bend(&all),
        bending_error_steady: bend(&steady),
        q_plant_std_steady: error_stats(&plant_steady, q_plant.len()).std,
        saturated_fraction: moving.iter().filter(|s| s.saturated).count() as f64 / moving.len().max(1) as f64,
        duration_s: duration,
        err_static_optimal_mm_full: None,
    })
}

/// The dynamic sweep over `u_refs` (N), one run per u_r in parallel; `progress` is called after each run.
/// Unless the setup's controller already is `static_optimal`, each u_r is also run under it (the fourth rod
/// configuration), and its plant errors are added to the row.
pub fn dynamic_sweep(
    setup: &ExperimentSetup,
    u_refs: &[f64],
    integrator: Integrator,
    progress: &(dyn Fn() + Sync),
) -> Result<Vec<(Run, DynamicRow)>, ExperimentError> {
    let optimal = optimal_setup(setup, u_refs)?;
    u_refs
        .par_iter()
        .map(|&u| {
            let r = run_with(setup, u, integrator).and_then(|run| {
                let mut row = summarize(setup, &run)?;
                if let Some(o) = &optimal {
                    let other = summarize(o, &run_with(o, u, integrator)?)?;
                    row.steady.static_optimal = Some(OptimalRow {
                        tension_plant: other.steady.tension_plant,
                        q_plant: other.steady.q_plant,
                        err_plant_mm: other.steady.err_plant_mm,
                        err_linkage_plant_mm: other.steady.err_linkage_plant_mm,
                        linkages_plant: other.steady.linkages_plant,
                    });
                    row.err_static_optimal_mm_full = Some(other.err_plant_mm_full);
                }
                Ok((run, row))
            });
            progress();
            r
        })
        .collect()
}

/// The setup with the `static_optimal` controller, or `None` when `setup` already uses it.
fn optimal_setup(
    setup: &ExperimentSetup,
    u_refs: &[f64],
) -> Result<Option<ExperimentSetup>, ExperimentError> {
    let Some(&u) = u_refs.first() else { return Ok(None) };
    if setup.task_config(u)?.controller == ControllerKind::StaticOptimal {
        return Ok(None);
    }
    let mut o = setup.clone();
    let mut overrides = o.overrides.take().unwrap_or_else(|| serde_json::json!({}));
    softrod_core::task::config::merge(
        &mut overrides,
        &serde_json::json!({ "controller": "static_optimal" }),
    );
    o.overrides = Some(overrides);
    Ok(Some(o))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn short(episode_s: f64) -> ExperimentSetup {
        let mut s = ExperimentSetup::new("thesis");
        s.overrides = Some(serde_json::json!({ "episode_s": episode_s }));
        s
    }

    #[test] // Before the step (t < 1 s) the reference stays straight and the plant, compensated, stays
            // near it: its bending error is a small fraction of the baseline's sag.
    fn before_the_step_plant_holds_straight() {
        let setup = short(0.8);
        let run = run(&setup, 2.0).unwrap();
        assert_eq!(run.samples.len(), 81);
        let last = run.samples.last().unwrap();
        assert!(last.q_reference.iter().all(|v| v.abs() < 1e-12));
        assert_eq!(last.tension_reference, 0.0);
        let ep = mean(&last.err_linkage_plant_mm);
        let eb = mean(&last.err_linkage_baseline_mm);
        assert!(ep < 0.2 * eb, "plant {ep} mm, baseline {eb} mm");
    }

    /// The four feedforward laws by their config names.
    const CONTROLLERS: [&str; 4] = [
        "thesis_eq32",
        "gravity_compensation",
        "inertia_corrected",
        "static_optimal",
    ];

    #[test] // The config is the only source of the controller, for both integrators: the four laws give four
            // different adaptive runs (they differed not at all when the adaptive run ignored the override),
            // and each law's fixed-step run agrees with its adaptive run at steady state to the fixed stepping's
            // accuracy (0.1 mm of linkage error; the laws differ from each other by millimetres).
    fn every_controller_reaches_both_integrators() {
        let mut finals: Vec<(String, Vec<f64>)> = vec![];
        for kind in CONTROLLERS {
            let mut s = ExperimentSetup::new("thesis");
            s.overrides = Some(serde_json::json!({ "controller": kind, "episode_s": 2.5 }));
            let adaptive = summarize(&s, &run_adaptive(&s, 2.0).unwrap()).unwrap();
            let fixed = summarize(&s, &run(&s, 2.0).unwrap()).unwrap();
            let d = (adaptive.steady.err_plant_mm - fixed.steady.err_plant_mm).abs();
            // The neutrally stable laws have no restoring force on the bending rows, so they carry the two
            // integrators' step-level differences along instead of damping them (measured 1.2 mm for
            // inertia_corrected after 1.5 s at 2 N); the stable ones agree to the stepping's 0.1 mm.
            let tol = match kind {
                "thesis_eq32" | "inertia_corrected" => 1.5,
                _ => 0.1,
            };
            assert!(
                d < tol,
                "{kind}: adaptive {} mm vs fixed {} mm",
                adaptive.steady.err_plant_mm,
                fixed.steady.err_plant_mm
            );
            finals.push((kind.into(), adaptive.steady.q_plant));
        }
        for i in 0..finals.len() {
            for j in i + 1..finals.len() {
                let diff = finals[i]
                    .1
                    .iter()
                    .zip(&finals[j].1)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max);
                assert!(
                    diff > 1e-6,
                    "{} and {} give the same plant ({diff})",
                    finals[i].0,
                    finals[j].0
                );
            }
        }
    }

    #[test] // The steady state of the stable law is the static sweep's plant (the thesis' "same curve"), and the
            // static optimum's plant is closer to the reference than the feedforward's, in both sweeps.
    fn stable_law_settles_on_the_static_sweep() {
        let mut s = ExperimentSetup::new("thesis");
        s.overrides = Some(serde_json::json!({ "episode_s": 4.0 }));
        let rows = dynamic_sweep(&s, &[4.0], Integrator::Adaptive, &|| {}).unwrap();
        let dynamic = &rows[0].1;
        let stat = crate::static_sweep::static_point(&s, 4.0).unwrap();
        assert!(
            (dynamic.steady.err_plant_mm - stat.err_plant_mm).abs() < 0.05,
            "dynamic {} mm vs static {} mm",
            dynamic.steady.err_plant_mm,
            stat.err_plant_mm
        );
        let (d_opt, s_opt) = (
            dynamic.steady.static_optimal.as_ref().unwrap().err_plant_mm,
            stat.static_optimal.as_ref().unwrap().err_plant_mm,
        );
        assert!(
            (d_opt - s_opt).abs() < 0.05,
            "static optimum: dynamic {d_opt} mm vs static {s_opt} mm"
        );
        assert!(
            s_opt < 0.9 * stat.err_plant_mm,
            "optimum {s_opt} mm vs feedforward {} mm",
            stat.err_plant_mm
        );
    }

    #[test] // The summary's steady window holds the last second: 100 steps of 10 ms.
    fn steady_window_is_last_second() {
        let setup = short(1.5);
        let r = run(&setup, 1.0).unwrap();
        let row = summarize(&setup, &r).unwrap();
        assert!((row.duration_s - 1.5).abs() < 1e-9);
        assert_eq!(row.bending_error_full.mean.len(), 3);
        // The steady mean of q_reference over (0.5, 1.5] s is between 0 and its final value.
        let fin = r.samples.last().unwrap().q_reference[0];
        let m = row.steady.q_reference[0];
        assert!(m.abs() > 0.0 && m.abs() < fin.abs(), "{m} vs {fin}");
    }
}
