"""Task ids registered with gymnasium at import, generated from the Rust registries (do not edit).

Regenerate with ``SOFTROD_WRITE_TASK_IDS=1 cargo test --release -p softrod-sim2real --test python_task_ids``;
that test fails when this file and the registries disagree."""

#: The simulated tasks of softrod-core's registry (``softrod_core::registry::TASK_IDS``), served by softrod-server.
TASK_IDS = (
    "softrod/GravComp-v0",
    "softrod/GravCompLateral-v0",
    "softrod/GravComp-v1",
    "softrod/GravCompLateral-v1",
    "softrod/GravCompLateral-v2",
    "softrod/GravComp-v2",
    "softrod/GravCompLateral-v3",
)

#: The real arm, served by ``softrod-real serve`` (sim2real), not by softrod-server: pass its ``connect``/``name``.
REAL_TASK_IDS = ("softrod/RealArm-v0",)
