//! How far the dynamic sweep's steady state is from the static sweep's equilibria.

use crate::dynamic_sweep::DynamicRow;
use crate::static_sweep::StaticRow;
use serde::Serialize;

/// The largest differences between the two sweeps over all u_r.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Agreement {
    /// max |q_dynamic − q_static| over rods, coordinates and u_r (rad for bending, – for elongation).
    pub max_abs_q_diff: f64,
    /// The u_r (N) where it occurs.
    pub at_u_ref: f64,
    /// Which rod and coordinate it is on, e.g. `q_plant[3]`.
    pub at_coordinate: String,
    /// max |linkage position difference| over rods, linkages and u_r (mm).
    pub max_linkage_diff_mm: f64,
    /// max |err_plant_mm difference| over u_r (mm).
    pub max_err_plant_diff_mm: f64,
    /// max |err_baseline_mm difference| over u_r (mm).
    pub max_err_baseline_diff_mm: f64,
    /// max |tension difference| over tendons and u_r (N).
    pub max_tension_diff_n: f64,
    /// max |q difference| per rod: reference, baseline, plant.
    pub max_abs_q_diff_by_rod: [f64; 3],
}

/// Compares rows with equal u_r (rows without a partner are skipped).
pub fn compare(statics: &[StaticRow], dynamics: &[DynamicRow]) -> Agreement {
    let mut a = Agreement {
        max_abs_q_diff: 0.0,
        at_u_ref: f64::NAN,
        at_coordinate: String::new(),
        max_linkage_diff_mm: 0.0,
        max_err_plant_diff_mm: 0.0,
        max_err_baseline_diff_mm: 0.0,
        max_tension_diff_n: 0.0,
        max_abs_q_diff_by_rod: [0.0; 3],
    };
    for d in dynamics {
        let d = &d.steady;
        let Some(s) = statics.iter().find(|s| s.u_ref == d.u_ref) else {
            continue;
        };
        for (rod, (name, qs, qd)) in [
            ("q_reference", &s.q_reference, &d.q_reference),
            ("q_baseline", &s.q_baseline, &d.q_baseline),
            ("q_plant", &s.q_plant, &d.q_plant),
        ]
        .into_iter()
        .enumerate()
        {
            for (j, (x, y)) in qs.iter().zip(qd.iter()).enumerate() {
                let diff = (x - y).abs();
                a.max_abs_q_diff_by_rod[rod] = a.max_abs_q_diff_by_rod[rod].max(diff);
                if diff > a.max_abs_q_diff || a.at_coordinate.is_empty() {
                    a.max_abs_q_diff = diff;
                    a.at_u_ref = d.u_ref;
                    a.at_coordinate = format!("{name}[{j}]");
                }
            }
        }
        for (ls, ld) in [
            (&s.linkages_reference, &d.linkages_reference),
            (&s.linkages_baseline, &d.linkages_baseline),
            (&s.linkages_plant, &d.linkages_plant),
        ] {
            for (p, r) in ls.iter().zip(ld.iter()) {
                let dist = ((p[0] - r[0]).powi(2) + (p[1] - r[1]).powi(2) + (p[2] - r[2]).powi(2)).sqrt();
                a.max_linkage_diff_mm = a.max_linkage_diff_mm.max(dist * 1e3);
            }
        }
        a.max_err_plant_diff_mm = a
            .max_err_plant_diff_mm
            .max((s.err_plant_mm - d.err_plant_mm).abs());
        a.max_err_baseline_diff_mm = a
            .max_err_baseline_diff_mm
            .max((s.err_baseline_mm - d.err_baseline_mm).abs());
        for (x, y) in s.tension_plant.iter().zip(&d.tension_plant) {
            a.max_tension_diff_n = a.max_tension_diff_n.max((x - y).abs());
        }
    }
    a
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dynamic_sweep::run_adaptive;
    use crate::dynamic_sweep::summarize;
    use crate::setup::ExperimentSetup;
    use crate::static_sweep::static_point;

    #[test] // A row against itself differs by nothing; moving one plant coordinate by 0.25 is found,
            // on the right rod and coordinate (0.25 is exact in binary).
    fn finds_the_largest_difference() {
        let mut setup = ExperimentSetup::new("thesis");
        setup.overrides = Some(serde_json::json!({ "episode_s": 0.05 }));
        let s = static_point(&setup, 0.0).unwrap();
        let run = run_adaptive(&setup, 0.0).unwrap();
        let mut d = summarize(&setup, &run).unwrap();
        d.steady = s.clone();
        let a = compare(std::slice::from_ref(&s), std::slice::from_ref(&d));
        assert_eq!(a.max_abs_q_diff, 0.0);
        d.steady.q_plant[1] += 0.25;
        let a = compare(&[s], &[d]);
        assert_eq!(a.max_abs_q_diff, 0.25);
        assert_eq!(a.at_coordinate, "q_plant[1]");
        assert_eq!(a.max_abs_q_diff_by_rod, [0.0, 0.0, 0.25]);
    }
}
