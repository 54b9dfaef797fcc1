//! What every experiment shares: the preset, the tension ceiling, config overrides and the seed, resolved
//! into a task per reference tension (reference, baseline and plant rods of the thesis, §V).

use crate::error::ExperimentError;
use serde::Serialize;
use softrod_core::statics::StaticsConfig;
use softrod_core::task::{CompiledTask, ReferenceSpec, TaskConfig};
use std::sync::Arc;

/// Inputs shared by the static and dynamic sweeps.
#[derive(Debug, Clone, Serialize)]
pub struct ExperimentSetup {
    /// Rod preset name (`thesis`).
    pub preset: String,
    /// Tension ceiling of every tendon (N); `None`: the task default (20 N).
    pub tension_max_n: Option<f64>,
    /// A JSON object merged over the default [`TaskConfig`] before the experiment's own fields.
    pub overrides: Option<serde_json::Value>,
    /// Seed of the task instances (the thesis tasks draw nothing, but the manifest records it).
    pub seed: u64,
    /// Static solver options.
    pub statics: StaticsConfig,
    /// Rise time of the reference tension (s): 0 is the eq. (33) step at 1 s; > 0 a linear ramp from 0
    /// at 1 s to u_r at 1 s + rise (a slower, quasi-static reference).
    pub rise_s: f64,
}

/// The thesis' step time (s), eq. (33).
pub const STEP_TIME_S: f64 = 1.0;

impl ExperimentSetup {
    /// The thesis setup on `preset` with the default ceiling, no overrides, seed 0.
    pub fn new(preset: &str) -> Self {
        Self {
            preset: preset.into(),
            tension_max_n: None,
            overrides: None,
            seed: 0,
            statics: StaticsConfig::default(),
            rise_s: 0.0,
        }
    }

    /// The task config at reference tension `u_ref_n`: defaults, then the overrides, then the preset, the
    /// ceiling, the thesis step of eq. (33) at `u_ref_n` and the uncompensated baseline (the experiment's
    /// definition, so these always win).
    pub fn task_config(&self, u_ref_n: f64) -> Result<TaskConfig, ExperimentError> {
        if let Some(t) = self.tension_max_n {
            if !(t.is_finite() && t > 0.0) {
                return Err(ExperimentError::Input(format!(
                    "--tension-max = {t} N must be finite and > 0"
                )));
            }
        }
        let mut cfg = match &self.overrides {
            Some(o) => {
                if !o.is_object() {
                    return Err(ExperimentError::Input(
                        "--config must be a JSON object of task-config fields".into(),
                    ));
                }
                TaskConfig::default().with_overrides(o)?
            }
            None => TaskConfig::default(),
        };
        cfg.preset = self.preset.clone();
        if let Some(t) = self.tension_max_n {
            cfg.tension_max_n = t;
        }
        if !(self.rise_s.is_finite() && self.rise_s >= 0.0) {
            return Err(ExperimentError::Input(format!(
                "--rise = {} s must be finite and >= 0",
                self.rise_s
            )));
        }
        let nr = cfg.reference_tendons.len();
        cfg.reference = if self.rise_s == 0.0 {
            ReferenceSpec::thesis_step(u_ref_n, nr)
        } else {
            let mut to = vec![0.0; nr];
            to[0] = u_ref_n;
            ReferenceSpec::Ramp {
                start_s: STEP_TIME_S,
                end_s: STEP_TIME_S + self.rise_s,
                from_n: vec![0.0; nr],
                to_n: to,
            }
        };
        cfg.baseline = true;
        cfg.feedforward = true;
        Ok(cfg)
    }

    /// The compiled task at `u_ref_n` (validates everything; the error names the field).
    pub fn task(&self, u_ref_n: f64) -> Result<Arc<CompiledTask>, ExperimentError> {
        Ok(Arc::new(CompiledTask::new(self.task_config(u_ref_n)?)?))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test] // The experiment's own fields win over the overrides; the others come through.
    fn overrides_then_experiment_fields() {
        let mut s = ExperimentSetup::new("thesis");
        s.overrides = Some(serde_json::json!({"baseline": false, "episode_s": 2.0}));
        let cfg = s.task_config(3.0).unwrap();
        assert!(cfg.baseline);
        assert_eq!(cfg.episode_s, 2.0);
        assert_eq!(cfg.reference, ReferenceSpec::thesis_step(3.0, 1));
    }

    #[test] // Unknown preset, bad ceiling, a u_r above the ceiling and unknown fields name their cause.
    fn bad_input_names_cause() {
        let e = ExperimentSetup::new("nope").task(1.0).unwrap_err().to_string();
        assert!(e.contains("unknown preset `nope`"), "{e}");
        let mut s = ExperimentSetup::new("thesis");
        s.tension_max_n = Some(f64::NAN);
        assert!(s.task(1.0).unwrap_err().to_string().contains("--tension-max"));
        s.tension_max_n = Some(5.0);
        let e = s.task(6.0).unwrap_err().to_string();
        assert!(e.contains("reference.tensions_n"), "{e}");
        s.overrides = Some(serde_json::json!({"bogus": 1}));
        let e = s.task(1.0).unwrap_err().to_string();
        assert!(e.contains("bogus"), "{e}");
    }
}
