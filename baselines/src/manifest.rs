//! The manifest every run writes beside its output: the command, the resolved config, the seed and the
//! source version, so that a figure can be traced back and reproduced.

use crate::error::ExperimentError;
use crate::setup::ExperimentSetup;
use serde_json::{json, Value};
use std::path::Path;
use std::process::Command;

/// The git commit of the source tree this binary was built from (with `-dirty` when modified), if git
/// and the tree are available.
pub fn git_version() -> Option<String> {
    let out = Command::new("git")
        .args([
            "-C",
            env!("CARGO_MANIFEST_DIR"),
            "describe",
            "--always",
            "--dirty",
            "--abbrev=40",
        ])
        .output()
        .ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
        .filter(|s| !s.is_empty())
}

/// The manifest of a run of `mode` over `u_refs`, with the resolved task config of the first u_r.
pub fn manifest(setup: &ExperimentSetup, mode: &str, u_refs: &[f64]) -> Result<Value, ExperimentError> {
    let first = u_refs.first().copied().unwrap_or(0.0);
    let config = setup.task_config(first)?;
    Ok(json!({
        "command": std::env::args().collect::<Vec<_>>(),
        "mode": mode,
        "u_ref_n": u_refs,
        "seed": setup.seed,
        "setup": setup,
        "task_config": config,
        "task_config_note": "resolved at the first u_ref; the others differ only in reference.tensions_n",
        "git_version": git_version(),
        "crate_version": env!("CARGO_PKG_VERSION"),
    }))
}

/// Writes `manifest.json` into `dir`.
pub fn write_manifest(dir: &Path, manifest: &Value) -> Result<(), ExperimentError> {
    let path = dir.join("manifest.json");
    let text = serde_json::to_string_pretty(manifest).map_err(|e| ExperimentError::output(&path, e))?;
    crate::atomic::write_bytes(&path, text.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test] // The manifest records the seed and the resolved reference of the first point.
    fn manifest_records_seed_and_config() {
        let mut s = ExperimentSetup::new("thesis");
        s.seed = 7;
        let m = manifest(&s, "static", &[1.5, 2.0]).unwrap();
        assert_eq!(m["seed"], 7);
        assert_eq!(m["task_config"]["reference"]["tensions_n"][0], 1.5);
        assert_eq!(m["task_config"]["preset"], "thesis");
    }
}
