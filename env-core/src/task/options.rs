//! The reset options of a gravity-compensation episode: parsed and validated once from the request's JSON,
//! then passed typed to every instance.

use super::reference::ReferenceSpec;
use super::CompiledTask;
use crate::rod::ModelError;

/// What a reset may change for one episode.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ResetOptions {
    /// This episode's reference instead of the task's (validated against the task).
    pub reference: Option<ReferenceSpec>,
}

/// Parses reset options: `null`, or an object whose only known key is `"reference"` (a [`ReferenceSpec`]
/// for this episode, checked against `task`).
pub fn parse_reset_options(
    task: &CompiledTask,
    options: Option<&serde_json::Value>,
) -> Result<ResetOptions, ModelError> {
    let Some(opts) = options else {
        return Ok(ResetOptions::default());
    };
    if opts.is_null() {
        return Ok(ResetOptions::default());
    }
    let Some(map) = opts.as_object() else {
        return Err(ModelError::invalid("options", "must be a JSON object"));
    };
    let mut parsed = ResetOptions::default();
    for (k, v) in map {
        match k.as_str() {
            "reference" => {
                let r = serde_json::from_value::<ReferenceSpec>(v.clone())
                    .map_err(|e| ModelError::invalid("options.reference", e.to_string()))?;
                r.validate(task.reference_tendons.len(), task.config.tension_max_n)?;
                if let Some(table) = &task.static_optimum {
                    super::static_optimal::check_covered(table, &r)?;
                }
                parsed.reference = Some(r);
            }
            other => {
                return Err(ModelError::invalid(
                    format!("options.{other}"),
                    "unknown reset option (known: reference)",
                ))
            }
        }
    }
    Ok(parsed)
}
