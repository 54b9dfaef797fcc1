//! The tasks of `softrod-core` as an [`EnvFactory`].
//!

use std::sync::Arc;

use rayon::ThreadPool;
use softrod_core::env::{AutoresetMode, EnvError, VecEnv};

use crate::factory::EnvFactory;
use crate::messages::TaskInfo;

/// Signature of a batch constructor (that of `softrod_core::registry::make_batch`).
pub type MakeFn =
    fn(&str, usize, &serde_json::Value, AutoresetMode, Arc<ThreadPool>) -> Result<Box<dyn VecEnv>, EnvError>;

/// A factory made of two plain functions, the shape of the core registry.
pub struct FnFactory {
    /// Lists the tasks.
    pub list: fn() -> Vec<TaskInfo>,
    /// Makes a batch.
    pub make: MakeFn,
}

impl EnvFactory for FnFactory {
    fn list_tasks(&self) -> Vec<TaskInfo> {
        (self.list)()
    }

    fn make(
        &self,
        task_id: &str,
        num_envs: usize,
        config: &serde_json::Value,
        autoreset: AutoresetMode,
        pool: Arc<ThreadPool>,
    ) -> Result<Box<dyn VecEnv>, EnvError> {
        (self.make)(task_id, num_envs, config, autoreset, pool)
    }
}

/// The core registry's tasks (`softrod_core::registry`).
pub fn core_factory() -> Option<Box<dyn EnvFactory>> {
    use softrod_core::registry;
    Some(Box::new(FnFactory {
        list: || {
            registry::list_tasks()
                .into_iter()
                .map(|t| TaskInfo {
                    id: t.id,
                    doc: t.doc,
                    default_config: t.default_config,
                })
                .collect()
        },
        make: registry::make_batch,
    }))
}
