//! Everything `--out DIR` writes: CSV tables, SVG figures and the manifest, for each sweep mode.

use crate::dynamic_sweep::{DynamicRow, Run};
use crate::error::ExperimentError;
use crate::linkages::centerline_xz;
use crate::output::{write_dynamic_summary_csv, write_rows_csv, write_trajectories_csv};
use crate::plots::{
    bending_error_figure, grid_figure, Curve, BASELINE_COLOR, PALETTE, PLANT_COLOR, REFERENCE_COLOR,
};
use crate::setup::ExperimentSetup;
use crate::static_sweep::StaticRow;
use std::path::{Path, PathBuf};

/// Times (s) of the rod-shape panels of the dynamic Fig. 12 (the thesis shows 0–3.5 s).
pub const SHAPE_TIMES_S: [f64; 6] = [0.0, 0.5, 1.0, 1.5, 2.5, 3.5];

/// Creates `dir` (and parents).
pub fn ensure_dir(dir: &Path) -> Result<(), ExperimentError> {
    std::fs::create_dir_all(dir).map_err(|e| ExperimentError::output(dir, e))
}

type Panel = (String, String, String, Vec<Curve>);

fn shape_panel(
    setup: &ExperimentSetup,
    title: String,
    u_ref: f64,
    q: [&[f64]; 3],
) -> Result<Panel, ExperimentError> {
    let task = setup.task(u_ref)?;
    let rods = &task.nominal;
    let baseline = rods.baseline.as_ref().expect("experiment tasks have a baseline");
    let mm = |v: Vec<(f64, f64)>| v.into_iter().map(|(x, z)| (x * 1e3, z * 1e3)).collect::<Vec<_>>();
    let curves = vec![
        Curve::dashed(
            "reference",
            REFERENCE_COLOR,
            mm(centerline_xz(&rods.reference, q[0])?),
        ),
        Curve::solid("baseline", BASELINE_COLOR, mm(centerline_xz(baseline, q[1])?)),
        Curve::solid("plant", PLANT_COLOR, mm(centerline_xz(&rods.plant, q[2])?)),
    ];
    Ok((title, "x (mm)".into(), "z (mm)".into(), curves))
}

fn linkage_error_panels(u_refs: &[f64], plant: &[&Vec<f64>], baseline: &[&Vec<f64>]) -> Vec<Panel> {
    let nl = plant.first().map_or(0, |v| v.len());
    let mut curves = Vec::new();
    for i in 0..nl {
        let pts = |src: &[&Vec<f64>]| {
            u_refs
                .iter()
                .zip(src)
                .map(|(u, e)| (*u, e[i]))
                .collect::<Vec<_>>()
        };
        curves
            .push(Curve::solid(&format!("plant, linkage {}", i + 1), PALETTE[i % 4], pts(plant)).with_dots());
        curves.push(
            Curve::dashed(
                &format!("baseline, linkage {}", i + 1),
                PALETTE[i % 4],
                pts(baseline),
            )
            .with_dots(),
        );
    }
    vec![(
        "X–Z error against the reference".into(),
        "u_r (N)".into(),
        "error (mm)".into(),
        curves,
    )]
}

/// Up to `k` evenly spread items of `v` (first and last included).
fn spread<T: Clone>(v: &[T], k: usize) -> Vec<T> {
    if v.len() <= k {
        return v.to_vec();
    }
    (0..k).map(|i| v[i * (v.len() - 1) / (k - 1)].clone()).collect()
}

/// Writes the static sweep's CSV and figures (Fig. 11 and 12 analogues at equilibrium) into `dir`;
/// returns the files written.
pub fn write_static(
    dir: &Path,
    setup: &ExperimentSetup,
    rows: &[StaticRow],
) -> Result<Vec<PathBuf>, ExperimentError> {
    ensure_dir(dir)?;
    let csv = dir.join("static_sweep.csv");
    write_rows_csv(&csv, rows)?;
    let u: Vec<f64> = rows.iter().map(|r| r.u_ref).collect();
    let fig11 = dir.join("fig11_static_linkage_errors.svg");
    let p: Vec<&Vec<f64>> = rows.iter().map(|r| &r.err_linkage_plant_mm).collect();
    let b: Vec<&Vec<f64>> = rows.iter().map(|r| &r.err_linkage_baseline_mm).collect();
    grid_figure(
        &fig11,
        "Static linkage errors against u_r (cf. thesis Fig. 11)",
        (1, 1),
        &linkage_error_panels(&u, &p, &b),
        false,
    )?;
    let fig12 = dir.join("fig12_static_shapes.svg");
    let mut panels = Vec::new();
    for r in spread(rows, 4) {
        let title = format!("u_r = {} N", r.u_ref);
        panels.push(shape_panel(
            setup,
            title,
            r.u_ref,
            [&r.q_reference, &r.q_baseline, &r.q_plant],
        )?);
    }
    grid_figure(
        &fig12,
        "Static equilibria: reference, baseline, plant (cf. thesis Fig. 12)",
        (2, 2),
        &panels,
        true,
    )?;
    Ok(vec![csv, fig11, fig12])
}

/// The run whose u_r is nearest `u_ref`.
pub fn nearest(runs: &[(Run, DynamicRow)], u_ref: f64) -> Option<&(Run, DynamicRow)> {
    runs.iter()
        .min_by(|a, b| (a.0.u_ref - u_ref).abs().total_cmp(&(b.0.u_ref - u_ref).abs()))
}

/// Writes the dynamic sweep's CSVs and the Fig. 8–12 analogues into `dir`; `figure_u_ref` picks the run of
/// Figs. 8 and 12 (the nearest in the sweep). Returns the files written.
pub fn write_dynamic(
    dir: &Path,
    setup: &ExperimentSetup,
    runs: &[(Run, DynamicRow)],
    figure_u_ref: f64,
) -> Result<Vec<PathBuf>, ExperimentError> {
    ensure_dir(dir)?;
    let rows: Vec<DynamicRow> = runs.iter().map(|r| r.1.clone()).collect();
    let steady: Vec<StaticRow> = rows.iter().map(|r| r.steady.clone()).collect();
    let u: Vec<f64> = rows.iter().map(|r| r.steady.u_ref).collect();
    let mut files = Vec::new();
    let path = dir.join("dynamic_steady.csv");
    write_rows_csv(&path, &steady)?;
    files.push(path);
    let path = dir.join("dynamic_summary.csv");
    write_dynamic_summary_csv(&path, &rows)?;
    files.push(path);
    let path = dir.join("dynamic_trajectories.csv");
    write_trajectories_csv(&path, &runs.iter().map(|r| &r.0).collect::<Vec<_>>())?;
    files.push(path);
    let Some((run, _)) = nearest(runs, figure_u_ref) else {
        return Ok(files);
    };
    // Fig. 8: the four DOFs against time.
    let n = run.samples[0].q_plant.len();
    let names = setup.task(run.u_ref)?.nominal.plant.dof_names();
    let panels: Vec<Panel> = (0..n)
        .map(|j| {
            let pts = |f: &dyn Fn(&crate::dynamic_sweep::Sample) -> f64| {
                run.samples.iter().map(|s| (s.t_s, f(s))).collect()
            };
            let unit = if run.bending_rows.contains(&j) {
                "rad"
            } else {
                "–"
            };
            (
                format!("q{j} ({})", names.get(j).cloned().unwrap_or_default()),
                "t (s)".into(),
                format!("q{j} ({unit})"),
                vec![
                    Curve::dashed("reference", REFERENCE_COLOR, pts(&|s| s.q_reference[j])),
                    Curve::solid("plant", PLANT_COLOR, pts(&|s| s.q_plant[j])),
                    Curve::solid("baseline", BASELINE_COLOR, pts(&|s| s.q_baseline[j])),
                ],
            )
        })
        .collect();
    let path = dir.join("fig8_dof_evolution.svg");
    let title = format!("DOF evolution at u_r = {} N (cf. thesis Fig. 8)", run.u_ref);
    grid_figure(&path, &title, (2, n.div_ceil(2)), &panels, false)?;
    files.push(path);
    // Figs. 9–10: bending errors, full run and last second.
    let path = dir.join("fig9_bending_error_full.svg");
    let full: Vec<_> = rows.iter().map(|r| &r.bending_error_full).collect();
    bending_error_figure(
        &path,
        "Bending q error, mean ± std over 0–5 s (cf. thesis Fig. 9)",
        &u,
        &full,
    )?;
    files.push(path);
    let path = dir.join("fig10_bending_error_steady.svg");
    let st: Vec<_> = rows.iter().map(|r| &r.bending_error_steady).collect();
    bending_error_figure(
        &path,
        "Bending q error, mean ± std over the last second (cf. thesis Fig. 10)",
        &u,
        &st,
    )?;
    files.push(path);
    // Fig. 11: per-linkage errors averaged over the full run.
    let path = dir.join("fig11_linkage_errors.svg");
    let p: Vec<&Vec<f64>> = rows.iter().map(|r| &r.err_linkage_plant_mm_full).collect();
    let b: Vec<&Vec<f64>> = rows.iter().map(|r| &r.err_linkage_baseline_mm_full).collect();
    grid_figure(
        &path,
        "Linkage errors averaged over the run (cf. thesis Fig. 11)",
        (1, 1),
        &linkage_error_panels(&u, &p, &b),
        false,
    )?;
    files.push(path);
    // Fig. 12: rod shapes at chosen times.
    let mut panels = Vec::new();
    for &t in SHAPE_TIMES_S.iter() {
        let Some(s) = run
            .samples
            .iter()
            .min_by(|a, b| (a.t_s - t).abs().total_cmp(&(b.t_s - t).abs()))
        else {
            continue;
        };
        if (s.t_s - t).abs() > 1e-6 {
            continue;
        }
        let title = format!("t = {t} s");
        panels.push(shape_panel(
            setup,
            title,
            run.u_ref,
            [&s.q_reference, &s.q_baseline, &s.q_plant],
        )?);
    }
    let path = dir.join("fig12_shapes.svg");
    let title = format!(
        "Reference, baseline and plant at u_r = {} N (cf. thesis Fig. 12)",
        run.u_ref
    );
    grid_figure(&path, &title, (2, 3), &panels, true)?;
    files.push(path);
    Ok(files)
}
