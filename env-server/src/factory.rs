//! What the server serves: a small trait that lists tasks and makes batches, so the request handling
//! does not depend on which tasks exist (the core registry, the protocol test task, or several joined).

use std::sync::Arc;

use rayon::ThreadPool;
use softrod_core::env::{AutoresetMode, EnvError, VecEnv};

use crate::messages::TaskInfo;

/// A source of batches.
pub trait EnvFactory: Send + Sync {
    /// The tasks this factory can make.
    fn list_tasks(&self) -> Vec<TaskInfo>;

    /// Makes a batch of `num_envs` environments of `task_id` with `config` overrides (a JSON object
    /// merged over the task's defaults), stepping on `pool`. Only called with ids from
    /// [`list_tasks`](Self::list_tasks).
    fn make(
        &self,
        task_id: &str,
        num_envs: usize,
        config: &serde_json::Value,
        autoreset: AutoresetMode,
        pool: Arc<ThreadPool>,
    ) -> Result<Box<dyn VecEnv>, EnvError>;
}

/// Several factories served side by side; a task id goes to the first factory that lists it.
pub struct JoinedFactory {
    parts: Vec<Box<dyn EnvFactory>>,
}

impl JoinedFactory {
    /// Joins `parts` (earlier parts win on duplicate ids).
    pub fn new(parts: Vec<Box<dyn EnvFactory>>) -> Self {
        Self { parts }
    }
}

impl EnvFactory for JoinedFactory {
    fn list_tasks(&self) -> Vec<TaskInfo> {
        let mut out: Vec<TaskInfo> = Vec::new();
        for t in self.parts.iter().flat_map(|p| p.list_tasks()) {
            if !out.iter().any(|o| o.id == t.id) {
                out.push(t);
            }
        }
        out
    }

    fn make(
        &self,
        task_id: &str,
        num_envs: usize,
        config: &serde_json::Value,
        autoreset: AutoresetMode,
        pool: Arc<ThreadPool>,
    ) -> Result<Box<dyn VecEnv>, EnvError> {
        let part = self
            .parts
            .iter()
            .find(|p| p.list_tasks().iter().any(|t| t.id == task_id));
        match part {
            Some(p) => p.make(task_id, num_envs, config, autoreset, pool),
            None => Err(EnvError::InvalidRequest(format!("unknown task id {task_id:?}"))),
        }
    }
}

/// Merges `overrides` (a JSON object) over `defaults` key by key (nested objects merge recursively),
/// refusing keys the defaults do not have, so a typo is an error that names the key.
pub fn merge_config(
    defaults: &serde_json::Value,
    overrides: &serde_json::Value,
) -> Result<serde_json::Value, EnvError> {
    fn merge(
        path: &str,
        d: &serde_json::Value,
        o: &serde_json::Value,
    ) -> Result<serde_json::Value, EnvError> {
        match (d, o) {
            (serde_json::Value::Object(dm), serde_json::Value::Object(om)) => {
                let mut out = dm.clone();
                for (k, v) in om {
                    let p = if path.is_empty() {
                        k.clone()
                    } else {
                        format!("{path}.{k}")
                    };
                    let Some(dv) = dm.get(k) else {
                        let known: Vec<&str> = dm.keys().map(|s| s.as_str()).collect();
                        return Err(EnvError::InvalidConfig(format!(
                            "unknown config key {p:?} (known: {})",
                            known.join(", ")
                        )));
                    };
                    out.insert(k.clone(), merge(&p, dv, v)?);
                }
                Ok(serde_json::Value::Object(out))
            }
            (_, o) => Ok(o.clone()),
        }
    }
    if !overrides.is_object() {
        return Err(EnvError::InvalidConfig(format!(
            "config must be a JSON object, got {overrides}"
        )));
    }
    merge("", defaults, overrides)
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn merge_overrides_and_nested() {
        let d = json!({"a": 1, "b": {"c": 2, "d": 3}});
        let m = merge_config(&d, &json!({"b": {"d": 4}})).unwrap();
        assert_eq!(m, json!({"a": 1, "b": {"c": 2, "d": 4}}));
    }

    #[test]
    fn merge_rejects_unknown_key_by_path() {
        let d = json!({"a": 1, "b": {"c": 2}});
        let e = merge_config(&d, &json!({"b": {"x": 1}})).unwrap_err();
        assert!(e.to_string().contains("\"b.x\""), "{e}");
        assert!(merge_config(&d, &json!([1])).is_err());
    }
}
