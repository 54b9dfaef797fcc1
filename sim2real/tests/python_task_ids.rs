//! The Python package's task ids (`env-server/python/softrod/_task_ids.py`) are generated from the Rust
//! registries: this test renders the module and fails when the file differs (set `SOFTROD_WRITE_TASK_IDS=1`
//! to rewrite it).

use softrod_core::registry::TASK_IDS;
use softrod_sim2real::env::config::REAL_ARM_V0;

/// The generated module for `sim` (softrod-server's ids) and `real` (softrod-real's).
fn render(sim: &[&str], real: &[&str]) -> String {
    let tuple = |ids: &[&str]| match ids {
        [one] => format!("(\"{one}\",)"),
        _ => format!(
            "(\n{})",
            ids.iter()
                .map(|id| format!("    \"{id}\",\n"))
                .collect::<String>()
        ),
    };
    format!(
        r#""""Task ids registered with gymnasium at import, generated from the Rust registries (do not edit).

Regenerate with ``SOFTROD_WRITE_TASK_IDS=1 cargo test --release -p softrod-sim2real --test python_task_ids``;
that test fails when this file and the registries disagree."""

#: The simulated tasks of softrod-core's registry (``softrod_core::registry::TASK_IDS``), served by softrod-server.
TASK_IDS = {}

#: The real arm, served by ``softrod-real serve`` (sim2real), not by softrod-server: pass its ``connect``/``name``.
REAL_TASK_IDS = {}
"#,
        tuple(sim),
        tuple(real)
    )
}

#[test]
fn python_task_ids_match_the_registries() {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../env-server/python/softrod/_task_ids.py");
    let want = render(&TASK_IDS, &[REAL_ARM_V0]);
    if std::env::var_os("SOFTROD_WRITE_TASK_IDS").is_some() {
        std::fs::write(&path, &want).expect("write _task_ids.py");
    }
    let have = std::fs::read_to_string(&path).expect("read _task_ids.py");
    assert_eq!(
        have,
        want,
        "{} is stale: rerun with SOFTROD_WRITE_TASK_IDS=1",
        path.display()
    );
}
