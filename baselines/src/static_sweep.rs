//! The static experiment: per reference tension u_r, the equilibria of the gravity-free reference rod
//! (linear tendon at u_r), the uncompensated baseline (same tendon, gravity) and the plant (gravity, all
//! tendons at the static feedforward: bending coordinates equal the reference's, elongation free).

use crate::error::ExperimentError;
use crate::linkages::{mean, xz_errors_mm, LinkagePositions, Linkages};
use crate::setup::ExperimentSetup;
use rayon::prelude::*;
use serde::Serialize;
use softrod_core::equilibrium::{rod_equilibrium, static_feedforward};
use softrod_core::math::Vec3;
use softrod_core::task::static_optimal;

/// One u_r of the static sweep.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StaticRow {
    /// Reference tension (N).
    pub u_ref: f64,
    /// Reference equilibrium q (bending rad, elongation –).
    pub q_reference: Vec<f64>,
    /// Baseline equilibrium q.
    pub q_baseline: Vec<f64>,
    /// Plant equilibrium q.
    pub q_plant: Vec<f64>,
    /// Plant tensions (N, pull > 0).
    pub tension_plant: Vec<f64>,
    /// Whether compensation needed a tension outside [0, T_max] (then bending only approximately matches).
    pub saturated: bool,
    /// Mean X–Z linkage error of the baseline against the reference (mm).
    pub err_baseline_mm: f64,
    /// Mean X–Z linkage error of the plant against the reference (mm).
    pub err_plant_mm: f64,
    /// Per-linkage X–Z error of the baseline (mm).
    pub err_linkage_baseline_mm: Vec<f64>,
    /// Per-linkage X–Z error of the plant (mm).
    pub err_linkage_plant_mm: Vec<f64>,
    /// Reference linkages (m, global).
    pub linkages_reference: Vec<[f64; 3]>,
    /// Baseline linkages (m, global).
    pub linkages_baseline: Vec<[f64; 3]>,
    /// Plant linkages (m, global).
    pub linkages_plant: Vec<[f64; 3]>,
    /// The fourth rod configuration: the plant under the static optimum (the tensions that minimise its
    /// mean linkage error at equilibrium), when computed.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub static_optimal: Option<OptimalRow>,
}

/// The plant under the static-optimal tensions at one u_r.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OptimalRow {
    /// Plant tensions (N).
    pub tension_plant: Vec<f64>,
    /// Plant equilibrium q (the steady-state mean in a dynamic sweep).
    pub q_plant: Vec<f64>,
    /// Mean X–Z linkage error against the reference (mm).
    pub err_plant_mm: f64,
    /// Per-linkage X–Z error (mm).
    pub err_linkage_plant_mm: Vec<f64>,
    /// Plant linkages (m, global).
    pub linkages_plant: Vec<[f64; 3]>,
}

/// Solves the three equilibria at one `u_ref_n`.
pub fn static_point(setup: &ExperimentSetup, u_ref_n: f64) -> Result<StaticRow, ExperimentError> {
    let task = setup.task(u_ref_n)?;
    let rods = &task.nominal;
    let n = rods.reference.dof();
    let zero = vec![0.0; n];
    let cfg = &setup.statics;
    let err = |rod: &'static str| move |source| ExperimentError::Statics { rod, u_ref_n, source };
    let t_ref = [u_ref_n];
    let (q_ref, _) =
        rod_equilibrium(&rods.reference, &t_ref, Vec3::zeros(), &zero, cfg).map_err(err("reference"))?;
    let baseline = rods
        .baseline
        .as_ref()
        .expect("the experiment task has a baseline");
    let (q_base, _) = rod_equilibrium(baseline, &t_ref, rods.gravity, &zero, cfg).map_err(err("baseline"))?;
    let ff = static_feedforward(
        &rods.plant,
        &task.controlled_rows,
        &q_ref,
        rods.gravity,
        task.config.tension_max_n,
        cfg,
    )
    .map_err(err("plant"))?;
    let linkages = Linkages::new(&task)?;
    let (opt, _) = static_optimal::problem(&task)?.optimum_at(u_ref_n)?;
    let opt_pos = linkages.positions(&task, &q_ref, &q_base, &opt.q_plant);
    let pos = linkages.positions(&task, &q_ref, &q_base, &ff.q_plant);
    let mut r = row(
        u_ref_n,
        q_ref,
        q_base,
        ff.q_plant,
        ff.tensions_n,
        ff.saturated,
        pos,
    );
    r.static_optimal = Some(optimal_row(opt.tensions_n, opt.q_plant, &opt_pos));
    Ok(r)
}

/// The static-optimal configuration's row from its tensions, q and linkages.
pub fn optimal_row(tension_plant: Vec<f64>, q_plant: Vec<f64>, pos: &LinkagePositions) -> OptimalRow {
    let e = xz_errors_mm(&pos.plant, &pos.reference);
    OptimalRow {
        tension_plant,
        q_plant,
        err_plant_mm: mean(&e),
        err_linkage_plant_mm: e,
        linkages_plant: pos.plant.clone(),
    }
}

/// Assembles a row from the three configurations and their linkages.
pub fn row(
    u_ref: f64,
    q_reference: Vec<f64>,
    q_baseline: Vec<f64>,
    q_plant: Vec<f64>,
    tension_plant: Vec<f64>,
    saturated: bool,
    pos: LinkagePositions,
) -> StaticRow {
    let eb = xz_errors_mm(&pos.baseline, &pos.reference);
    let ep = xz_errors_mm(&pos.plant, &pos.reference);
    StaticRow {
        u_ref,
        q_reference,
        q_baseline,
        q_plant,
        tension_plant,
        saturated,
        err_baseline_mm: mean(&eb),
        err_plant_mm: mean(&ep),
        err_linkage_baseline_mm: eb,
        err_linkage_plant_mm: ep,
        linkages_reference: pos.reference,
        linkages_baseline: pos.baseline,
        linkages_plant: pos.plant,
        static_optimal: None,
    }
}

/// The static sweep over `u_refs` (N), in parallel; `progress` is called after each point.
pub fn static_sweep(
    setup: &ExperimentSetup,
    u_refs: &[f64],
    progress: &(dyn Fn() + Sync),
) -> Result<Vec<StaticRow>, ExperimentError> {
    u_refs
        .par_iter()
        .map(|&u| {
            let r = static_point(setup, u);
            progress();
            r
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test] // The static feedforward's defining property: plant bending = reference bending (to the
            // solver's 1e-10 residual, far below 1e-8 rad), and the reference at u_r = 0 is straight.
    fn plant_bending_matches_reference() {
        let setup = ExperimentSetup::new("thesis");
        let r = static_point(&setup, 2.0).unwrap();
        assert!(!r.saturated);
        for j in 0..3 {
            assert!((r.q_plant[j] - r.q_reference[j]).abs() < 1e-8, "q[{j}]");
        }
        let r0 = static_point(&setup, 0.0).unwrap();
        assert!(r0.q_reference.iter().all(|v| v.abs() < 1e-12));
        assert!(r0.tension_plant.iter().all(|t| *t >= 0.0));
        assert_eq!(r0.linkages_plant.len(), 4);
    }

    #[test] // Gravity sags the uncompensated baseline far more than the compensated plant deviates.
    fn compensation_beats_baseline_at_low_tension() {
        let r = static_point(&ExperimentSetup::new("thesis"), 1.0).unwrap();
        assert!(
            r.err_plant_mm < r.err_baseline_mm,
            "{} vs {}",
            r.err_plant_mm,
            r.err_baseline_mm
        );
    }

    #[test] // A ceiling below what compensation needs is reported as saturation, not an error.
    fn low_ceiling_saturates() {
        let mut setup = ExperimentSetup::new("thesis");
        let free = static_point(&setup, 0.0).unwrap();
        let needed = free.tension_plant.iter().cloned().fold(0.0, f64::max);
        setup.tension_max_n = Some(needed / 2.0);
        let r = static_point(&setup, 0.0).unwrap();
        assert!(r.saturated);
        assert!(r.tension_plant.iter().all(|t| *t <= needed / 2.0 + 1e-12));
    }
}
