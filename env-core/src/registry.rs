//! The registered task ids and their default configurations.

use crate::batch::Batch;
use crate::control::{feedforward_tensions, ControllerKind};
use crate::env::{AutoresetMode, EnvError, VecEnv};
use crate::rod::{RodTerms, StrainBasis};
use crate::task::{CompiledTask, Randomization, ReferenceSpec, TaskConfig};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// A registered task: its id, a description and its default config.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TaskInfo {
    /// The id, e.g. `softrod/GravComp-v0`.
    pub id: String,
    /// What the task is.
    pub doc: String,
    /// The default configuration (every field), as JSON; `make_batch` merges overrides over it.
    pub default_config: serde_json::Value,
}

/// Planar gravity compensation on the thesis rod (docs/tasks.md).
pub const GRAV_COMP_V0: &str = "softrod/GravComp-v0";
/// Gravity compensation with lateral fabrication errors and a 3D basis (docs/tasks.md).
pub const GRAV_COMP_LATERAL_V0: &str = "softrod/GravCompLateral-v0";

/// The default config of a registered task id.
pub fn default_config(task_id: &str) -> Result<TaskConfig, EnvError> {
    match task_id {
        GRAV_COMP_V0 => Ok(TaskConfig {
            episode_s: 3.0,
            // The thesis' eq. (32). It cancels the plant's restoring forces on the bending rows, so the plant
            // drifts and a residual must also stabilize it; `controller: "gravity_compensation"` is the stable
            // variant (docs/tasks.md, docs/model.md).
            controller: ControllerKind::ThesisEq32,
            reference: ReferenceSpec::RandomStep {
                min_n: 0.0,
                max_n: 8.0,
                time_min_s: 0.2,
                time_max_s: 1.0,
            },
            ..TaskConfig::default()
        }),
        GRAV_COMP_LATERAL_V0 => {
            let mut c = default_config(GRAV_COMP_V0)?;
            c.basis = Some(StrainBasis {
                torsion: Some(0),
                bending_y: Some(2),
                bending_z: Some(2),
                elongation: Some(0),
                ..StrainBasis::default()
            });
            c.randomization = Randomization {
                tendon_offset_out_of_plane_m: 1e-3,
                ..Randomization::default()
            };
            c.reward.error_3d = true;
            Ok(c)
        }
        other => Err(EnvError::InvalidConfig(format!(
            "unknown task `{other}` (known: {GRAV_COMP_V0}, {GRAV_COMP_LATERAL_V0})"
        ))),
    }
}

/// The registered tasks.
pub fn list_tasks() -> Vec<TaskInfo> {
    [
        (GRAV_COMP_V0, "Thesis rod, planar basis: a gravity-loaded plant tracks a gravity-free reference; action = residual tensions on the feedforward (eq. 32)."),
        (GRAV_COMP_LATERAL_V0, "As GravComp-v0 with a 3D basis (torsion, both bendings, elongation) and out-of-plane tendon fabrication errors per episode; error in 3D."),
    ]
    .iter()
    .map(|(id, doc)| TaskInfo {
        id: (*id).into(),
        doc: (*doc).into(),
        default_config: serde_json::to_value(default_config(id).expect("registered")).expect("serializes"),
    })
    .collect()
}

/// A batch of `num_envs` environments of `task_id` with `overrides` (a JSON object, or null) merged over
/// the task's default config.
pub fn make_batch(
    task_id: &str,
    num_envs: usize,
    overrides: &serde_json::Value,
    autoreset: AutoresetMode,
    pool: Arc<rayon::ThreadPool>,
) -> Result<Box<dyn VecEnv>, EnvError> {
    let base = default_config(task_id)?;
    let config = if overrides.is_null() {
        base
    } else {
        if !overrides.is_object() {
            return Err(EnvError::InvalidConfig(
                "config overrides must be a JSON object".into(),
            ));
        }
        base.with_overrides(overrides)
            .map_err(|e| EnvError::InvalidConfig(e.to_string()))?
    };
    check_solvable(&config)?;
    Ok(Box::new(Batch::new(task_id, config, num_envs, autoreset, pool)?))
}

/// Ceiling of the unbounded solve in [`straight_holding_tensions`] (N): far above any tendon the rods
/// could carry, so that it never binds.
const UNBOUNDED_TENSION_N: f64 = 1e9;

/// The feedforward tensions (N, one per plant tendon) that hold the nominal plant straight and at rest
/// against gravity, with no ceiling: the load the tendons must carry when the reference is at rest.
pub fn straight_holding_tensions(config: &TaskConfig) -> Result<Vec<f64>, EnvError> {
    let task = CompiledTask::new(config.clone()).map_err(|e| EnvError::InvalidConfig(e.to_string()))?;
    let plant = &task.nominal.plant;
    let n = plant.dof();
    let zeros = vec![0.0; n];
    let mut terms = RodTerms::default();
    plant.evaluate(&zeros, &zeros, &task.nominal.gravity, &mut terms);
    // At rest and straight τ_p = τ_r = 0 and T_r = 0, so eq. (32)'s target is f* = −F_g,p.
    let target = -terms.gravity;
    let ff = feedforward_tensions(plant, &terms, &task.controlled_rows, &target, UNBOUNDED_TENSION_N);
    Ok(ff.tensions[..plant.n_tendons()].to_vec())
}

/// Refuses a config whose tension ceiling is below the gravity load: with the feedforward on, the plant
/// could not even be held straight (every episode starts there), so no policy could solve the task.
pub fn check_solvable(config: &TaskConfig) -> Result<(), EnvError> {
    if !config.feedforward {
        return Ok(());
    }
    let need = straight_holding_tensions(config)?;
    if let Some((i, t)) = need.iter().enumerate().find(|(_, t)| **t > config.tension_max_n) {
        return Err(EnvError::InvalidConfig(format!(
            "unsolvable task: holding the plant straight against gravity needs {t:.3} N on plant tendon {i} \
             (all: {need:.3?} N), above tension_max_n = {} N; raise tension_max_n or lower the gravity",
            config.tension_max_n
        )));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pool() -> Arc<rayon::ThreadPool> {
        Arc::new(
            rayon::ThreadPoolBuilder::new()
                .num_threads(1)
                .build()
                .expect("pool"),
        )
    }

    #[test] // The thesis rod is held straight by pulling tendons only, each well under the 20 N ceiling.
    fn holding_tensions_are_pulls_within_the_ceiling() {
        let c = default_config(GRAV_COMP_V0).expect("registered");
        let t = straight_holding_tensions(&c).expect("holds");
        assert_eq!(t.len(), 3);
        assert!(t.iter().all(|x| x.is_finite() && *x >= 0.0), "{t:?}");
        assert!(t.iter().any(|x| *x > 0.01), "gravity needs some tension: {t:?}");
        assert!(t.iter().all(|x| *x < c.tension_max_n), "{t:?}");
        check_solvable(&c).expect("the default task is solvable");
    }

    #[test] // A ceiling at 90% of the largest holding tension is refused, naming the cause.
    fn ceiling_below_the_gravity_load_is_refused() {
        let c = default_config(GRAV_COMP_V0).expect("registered");
        let need = straight_holding_tensions(&c).expect("holds");
        let max = need.iter().cloned().fold(0.0, f64::max);
        let ceiling = 0.9 * max;
        let overrides = serde_json::json!({
            "tension_max_n": ceiling,
            "reference": {"max_n": ceiling}
        });
        let err = make_batch(GRAV_COMP_V0, 1, &overrides, AutoresetMode::NextStep, pool())
            .err()
            .expect("refused");
        let msg = err.to_string();
        assert!(
            msg.contains("unsolvable") && msg.contains("tension_max_n"),
            "{msg}"
        );
        // Without the feedforward nothing needs holding: the same ceiling is accepted.
        let mut off = overrides.clone();
        off["feedforward"] = serde_json::json!(false);
        make_batch(GRAV_COMP_V0, 1, &off, AutoresetMode::NextStep, pool()).expect("accepted");
    }

    #[test]
    fn unknown_task_is_named() {
        let err = default_config("softrod/Nope-v0").expect_err("unknown");
        assert!(err.to_string().contains("softrod/Nope-v0"), "{err}");
    }
}
