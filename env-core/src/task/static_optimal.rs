//! The `static_optimal` controller of a task: which reference tensions its table must cover (the levels
//! of a step reference), building the table on the task's nominal model, and refusing references it
//! cannot tabulate.

use super::compiled::CompiledTask;
use super::reference::ReferenceSpec;
use crate::control::feedforward_tensions;
use crate::rod::{ModelError, RodTerms};
use crate::static_optimum::{StaticOptimumTable, TableProblem};
use crate::task::metrics::Markers;

/// Spacing of the initial table nodes over a random step's range (N); bisection refines from there.
const START_SPACING_N: f64 = 1.0;

/// The reference tensions a step reference takes (0 before the step), and whether values in between occur
/// (a random level: the table is refined for interpolation). Other references are refused by name.
fn levels(spec: &ReferenceSpec) -> Result<(Vec<f64>, bool), ModelError> {
    match spec {
        ReferenceSpec::Step { tensions_n, .. } => Ok((vec![0.0, tensions_n[0]], false)),
        ReferenceSpec::RandomStep { min_n, max_n, .. } => {
            let mut v = vec![0.0, *min_n, *max_n];
            let mut x = *min_n + START_SPACING_N;
            while x < *max_n {
                v.push(x);
                x += START_SPACING_N;
            }
            Ok((v, true))
        }
        other => Err(ModelError::invalid(
            "controller",
            format!(
                "static_optimal tabulates the static optimum over the levels of a step reference (`step`, \
                 `random_step`); the reference `{}` is not piecewise constant",
                reference_type(other)
            ),
        )),
    }
}

/// The serde tag of a reference spec (`ramp`, `sines`, …).
pub fn reference_type(spec: &ReferenceSpec) -> String {
    serde_json::to_value(spec)
        .ok()
        .and_then(|v| v.get("type").and_then(|t| t.as_str()).map(str::to_owned))
        .unwrap_or_else(|| "unknown".into())
}

/// The static-optimum problem of `task` on its nominal plant model (the controller's model), measured as
/// the task measures its error (X–Z plane, or 3D with `reward.error_3d`).
pub fn problem(task: &CompiledTask) -> Result<TableProblem<'_>, ModelError> {
    let cfg = &task.config;
    if task.reference_tendons.len() != 1 {
        return Err(ModelError::invalid(
            "controller",
            format!(
                "static_optimal tabulates one reference tendon, the task has {}",
                task.reference_tendons.len()
            ),
        ));
    }
    let rods = &task.nominal;
    let plant = &rods.plant;
    // First guess at u_r = 0: the tensions that hold the straight plant against gravity.
    let zeros = vec![0.0; plant.dof()];
    let mut terms = RodTerms::default();
    plant.evaluate(&zeros, &zeros, &rods.model_gravity, &mut terms);
    let hold = feedforward_tensions(
        plant,
        &terms,
        &task.controlled_rows,
        &(-terms.gravity),
        cfg.tension_max_n,
        cfg.allocation_damping,
    );
    Ok(TableProblem {
        reference: &rods.reference,
        reference_markers: &task.reference_markers,
        plant,
        plant_markers: Markers::new(plant, &task.markers_s)?,
        controlled_rows: &task.controlled_rows,
        gravity: rods.model_gravity,
        from: task.first_marker(),
        plane_xz: !cfg.reward.error_3d,
        tension_max_n: cfg.tension_max_n,
        allocation_damping: cfg.allocation_damping,
        holding_tensions_n: hold.tensions[..plant.n_tendons()].to_vec(),
    })
}

/// Builds the table of `task`'s reference on its nominal plant model.
pub fn table_for(task: &CompiledTask) -> Result<StaticOptimumTable, ModelError> {
    let (levels, refine) = levels(&task.config.reference)?;
    StaticOptimumTable::build(&problem(task)?, &levels, refine)
}

/// Refuses an episode's reference (a reset option) that the task's table does not cover.
pub fn check_covered(table: &StaticOptimumTable, spec: &ReferenceSpec) -> Result<(), ModelError> {
    let (lo, hi) = table.range();
    let inside = |v: f64| v >= lo - 1e-12 && v <= hi + 1e-12;
    let node = |v: f64| table.levels_n.iter().any(|l| (l - v).abs() <= 1e-12);
    let refined = table.levels_n.len() > 2;
    let ok = match spec {
        ReferenceSpec::Step { tensions_n, .. } => {
            inside(tensions_n[0]) && (refined || node(tensions_n[0]))
        }
        ReferenceSpec::RandomStep { min_n, max_n, .. } => refined && inside(*min_n) && inside(*max_n),
        other => {
            return Err(ModelError::invalid(
                "options.reference",
                format!(
                    "the static_optimal controller cannot tabulate the reference `{}` (only `step`, `random_step`)",
                    reference_type(other)
                ),
            ))
        }
    };
    if ok {
        Ok(())
    } else {
        Err(ModelError::invalid(
            "options.reference",
            format!(
                "the static_optimal table covers u_r in [{lo}, {hi}] N at the levels {:?}; this `{}` reference \
                 leaves it (make the task with this reference instead)",
                table.levels_n,
                reference_type(spec)
            ),
        ))
    }
}
