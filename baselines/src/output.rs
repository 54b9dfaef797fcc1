//! Sweep results as JSON (stdout) and CSV tables (files).

use crate::agreement::Agreement;
use crate::dynamic_sweep::{DynamicRow, Run};
use crate::error::ExperimentError;
use crate::static_sweep::StaticRow;
use serde_json::{json, Value};
use std::path::Path;

/// The static sweep's JSON document: `{preset, mode, tension_max_n, saturated_u_ref, rows}`.
pub fn static_json(preset: &str, tension_max_n: f64, rows: &[StaticRow]) -> Value {
    json!({
        "preset": preset,
        "mode": "static",
        "tension_max_n": tension_max_n,
        "saturated_u_ref": rows.iter().filter(|r| r.saturated).map(|r| r.u_ref).collect::<Vec<_>>(),
        "rows": rows,
    })
}

/// The dynamic sweep's JSON document: the static keys per row at steady state, the full-run values,
/// and the agreement with the static sweep.
pub fn dynamic_json(preset: &str, tension_max_n: f64, rows: &[DynamicRow], agreement: &Agreement) -> Value {
    json!({
        "preset": preset,
        "mode": "dynamic",
        "tension_max_n": tension_max_n,
        "steady_state": "mean over the last second of each run",
        "saturated_u_ref": rows.iter().filter(|r| r.steady.saturated).map(|r| r.steady.u_ref).collect::<Vec<_>>(),
        "static_agreement": agreement,
        "rows": rows,
    })
}

fn numbered(prefix: &str, n: usize) -> Vec<String> {
    (0..n).map(|i| format!("{prefix}{i}")).collect()
}

fn xyz(prefix: &str, n: usize) -> Vec<String> {
    (0..n)
        .flat_map(|i| ["x", "y", "z"].map(|c| format!("{prefix}{}_{c}_m", i + 1)))
        .collect()
}

fn nums(v: &[f64]) -> Vec<String> {
    v.iter().map(|x| format!("{x:.12e}")).collect()
}

fn flat(v: &[[f64; 3]]) -> Vec<String> {
    v.iter()
        .flat_map(|p| p.iter().map(|x| format!("{x:.12e}")))
        .collect()
}

fn writer(path: &Path) -> Result<csv::Writer<std::fs::File>, ExperimentError> {
    csv::Writer::from_path(path).map_err(|e| ExperimentError::output(path, e))
}

/// Writes the CSV table at `path` by `fill` through a temporary file (whole or not at all).
fn write_csv(
    path: &Path,
    fill: impl FnOnce(&mut csv::Writer<std::fs::File>) -> Result<(), ExperimentError>,
) -> Result<(), ExperimentError> {
    crate::atomic::write_via_temp(path, |tmp| {
        let mut w = writer(tmp)?;
        fill(&mut w)?;
        w.flush().map_err(|e| ExperimentError::output(path, e))
    })
}

/// Writes one row per u_r of a sweep (static, or a dynamic sweep's steady state) to `path`.
pub fn write_rows_csv(path: &Path, rows: &[StaticRow]) -> Result<(), ExperimentError> {
    let Some(first) = rows.first() else { return Ok(()) };
    let (n, nt, nl) = (
        first.q_plant.len(),
        first.tension_plant.len(),
        first.linkages_plant.len(),
    );
    write_csv(path, |w| {
        let mut header = vec![
            "u_ref_n".to_string(),
            "saturated".into(),
            "err_baseline_mm".into(),
            "err_plant_mm".into(),
        ];
        header.extend(numbered("q_reference_", n));
        header.extend(numbered("q_baseline_", n));
        header.extend(numbered("q_plant_", n));
        header.extend(numbered("tension_plant_n_", nt));
        header.extend((1..=nl).map(|i| format!("err_linkage{i}_baseline_mm")));
        header.extend((1..=nl).map(|i| format!("err_linkage{i}_plant_mm")));
        header.extend(xyz("reference_linkage", nl));
        header.extend(xyz("baseline_linkage", nl));
        header.extend(xyz("plant_linkage", nl));
        let err = |e: csv::Error| ExperimentError::output(path, e);
        w.write_record(&header).map_err(err)?;
        for r in rows {
            let mut rec = vec![r.u_ref.to_string(), r.saturated.to_string()];
            rec.extend(nums(&[r.err_baseline_mm, r.err_plant_mm]));
            rec.extend(nums(&r.q_reference));
            rec.extend(nums(&r.q_baseline));
            rec.extend(nums(&r.q_plant));
            rec.extend(nums(&r.tension_plant));
            rec.extend(nums(&r.err_linkage_baseline_mm));
            rec.extend(nums(&r.err_linkage_plant_mm));
            rec.extend(flat(&r.linkages_reference));
            rec.extend(flat(&r.linkages_baseline));
            rec.extend(flat(&r.linkages_plant));
            w.write_record(&rec).map_err(err)?;
        }
        Ok(())
    })
}

/// Writes the full-run figures per u_r (Figs. 9–11 data) to `path`.
pub fn write_dynamic_summary_csv(path: &Path, rows: &[DynamicRow]) -> Result<(), ExperimentError> {
    let Some(first) = rows.first() else { return Ok(()) };
    let nb = first.bending_error_full.mean.len();
    let nl = first.err_linkage_plant_mm_full.len();
    write_csv(path, |w| {
        let mut header = vec![
            "u_ref_n".to_string(),
            "err_plant_mm_full".into(),
            "err_baseline_mm_full".into(),
            "saturated_fraction".into(),
        ];
        for which in ["full", "steady"] {
            for stat in ["mean", "std", "max_abs"] {
                header.extend((0..nb).map(|j| format!("bending_error_{which}_{stat}_q{j}")));
            }
        }
        header.extend((1..=nl).map(|i| format!("err_linkage{i}_plant_mm_full")));
        header.extend((1..=nl).map(|i| format!("err_linkage{i}_baseline_mm_full")));
        let err = |e: csv::Error| ExperimentError::output(path, e);
        w.write_record(&header).map_err(err)?;
        for r in rows {
            let mut rec = vec![r.steady.u_ref.to_string()];
            rec.extend(nums(&[
                r.err_plant_mm_full,
                r.err_baseline_mm_full,
                r.saturated_fraction,
            ]));
            for s in [&r.bending_error_full, &r.bending_error_steady] {
                rec.extend(nums(&s.mean));
                rec.extend(nums(&s.std));
                rec.extend(nums(&s.max_abs));
            }
            rec.extend(nums(&r.err_linkage_plant_mm_full));
            rec.extend(nums(&r.err_linkage_baseline_mm_full));
            w.write_record(&rec).map_err(err)?;
        }
        Ok(())
    })
}

/// Writes every recorded step of every run (Fig. 8 data) to `path`.
pub fn write_trajectories_csv(path: &Path, runs: &[&Run]) -> Result<(), ExperimentError> {
    let Some(s0) = runs.first().and_then(|r| r.samples.first()) else {
        return Ok(());
    };
    let (n, nt, nl) = (
        s0.q_plant.len(),
        s0.tension_plant.len(),
        s0.err_linkage_plant_mm.len(),
    );
    write_csv(path, |w| {
        let mut header = vec![
            "u_ref_n".to_string(),
            "t_s".into(),
            "tension_reference_n".into(),
            "saturated".into(),
        ];
        header.extend(numbered("q_reference_", n));
        header.extend(numbered("q_plant_", n));
        header.extend(numbered("q_baseline_", n));
        header.extend(numbered("tension_plant_n_", nt));
        header.extend((1..=nl).map(|i| format!("err_linkage{i}_plant_mm")));
        header.extend((1..=nl).map(|i| format!("err_linkage{i}_baseline_mm")));
        let err = |e: csv::Error| ExperimentError::output(path, e);
        w.write_record(&header).map_err(err)?;
        for r in runs {
            for s in &r.samples {
                let mut rec = vec![r.u_ref.to_string(), format!("{:.6}", s.t_s)];
                rec.extend(nums(&[s.tension_reference]));
                rec.push(s.saturated.to_string());
                rec.extend(nums(&s.q_reference));
                rec.extend(nums(&s.q_plant));
                rec.extend(nums(&s.q_baseline));
                rec.extend(nums(&s.tension_plant));
                rec.extend(nums(&s.err_linkage_plant_mm));
                rec.extend(nums(&s.err_linkage_baseline_mm));
                w.write_record(&rec).map_err(err)?;
            }
        }
        Ok(())
    })
}
