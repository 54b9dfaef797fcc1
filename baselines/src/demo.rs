//! `softrod-baselines demo`: a short readable tour of the thesis experiments (static equilibria at a few
//! tensions and one short dynamic run), in seconds.

use crate::dynamic_sweep::{dynamic_sweep, DynamicRow, Integrator};
use crate::error::ExperimentError;
use crate::setup::ExperimentSetup;
use crate::static_sweep::{static_sweep, StaticRow};
use crate::table::{dynamic_table, static_table};
use std::fmt::Write;

/// Reference tensions of the demo's static table (N).
pub const DEMO_STATIC_U_REF_N: [f64; 4] = [0.0, 2.0, 4.0, 8.0];
/// Reference tension of the demo's dynamic run (N; the thesis' Fig. 8 case).
pub const DEMO_DYNAMIC_U_REF_N: f64 = 2.0;
/// Length of the demo's dynamic run (s): the step at 1 s and one second of motion.
pub const DEMO_DYNAMIC_S: f64 = 2.0;

/// What the demo computed.
#[derive(Debug, Clone)]
pub struct Demo {
    /// Static rows at [`DEMO_STATIC_U_REF_N`].
    pub statics: Vec<StaticRow>,
    /// The dynamic row at [`DEMO_DYNAMIC_U_REF_N`].
    pub dynamic: DynamicRow,
}

/// Runs the demo on `preset`.
pub fn run_demo(preset: &str) -> Result<Demo, ExperimentError> {
    let setup = ExperimentSetup::new(preset);
    let statics = static_sweep(&setup, &DEMO_STATIC_U_REF_N, &|| {})?;
    let mut dyn_setup = setup.clone();
    dyn_setup.overrides = Some(serde_json::json!({ "episode_s": DEMO_DYNAMIC_S }));
    let (_, dynamic) = dynamic_sweep(&dyn_setup, &[DEMO_DYNAMIC_U_REF_N], Integrator::Adaptive, &|| {})?
        .pop()
        .expect("one run");
    Ok(Demo { statics, dynamic })
}

/// The demo as text.
pub fn render(preset: &str, demo: &Demo) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "softrod demo: preset `{preset}`, gravity compensation by the feedforward of thesis eq. (32)\n"
    );
    let _ = writeln!(
        s,
        "Static equilibria (reference: gravity-free, linear tendon at u_r; baseline: same tendon + gravity;"
    );
    let _ = writeln!(
        s,
        "plant: gravity + all three tendons at the static feedforward; errors: mean X-Z linkage distance)"
    );
    s.push_str(&static_table(&demo.statics));
    let _ = writeln!(
        s,
        "\nDynamic run: eq. (33) step to u_r = {} N at t = 1 s, {} s simulated (steady columns: last second,\nstill in motion at this length; `softrod-baselines sweep --mode dynamic` runs the thesis' 5 s)",
        DEMO_DYNAMIC_U_REF_N, DEMO_DYNAMIC_S
    );
    s.push_str(&dynamic_table(std::slice::from_ref(&demo.dynamic)));
    s
}
