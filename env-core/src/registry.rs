//! The registered task ids and their default configurations.

use crate::batch::Batch;
use crate::control::ControllerKind;
use crate::env::{AutoresetMode, EnvError, VecEnv};
use crate::rod::StrainBasis;
use crate::task::{Randomization, ReferenceSpec, TaskConfig};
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
            // Eq. (32) as written cancels the plant's restoring forces, so any residual action would run away
            // (docs/tasks.md); its τ-free form equals it on the ideal trajectory and is stable off it.
            controller: ControllerKind::GravityCompensation,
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
    Ok(Box::new(Batch::new(task_id, config, num_envs, autoreset, pool)?))
}
