//! Readable fixed-width tables of sweep results for the terminal.

use crate::dynamic_sweep::DynamicRow;
use crate::static_sweep::StaticRow;
use std::fmt::Write;

fn q4(q: &[f64]) -> String {
    q.iter()
        .map(|v| format!("{v:>8.4}"))
        .collect::<Vec<_>>()
        .join(" ")
}

/// The static sweep as a table: u_r, plant bending error, elongation, tensions, task-space errors.
pub fn static_table(rows: &[StaticRow]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:>6} | {:>35} | {:>35} | {:>24} | {:>9} {:>9} {:>9} | sat",
        "u_r N",
        "q_reference (rad, rad, rad, -)",
        "q_plant",
        "tension_plant N",
        "base mm",
        "plant mm",
        "optim mm"
    );
    for r in rows {
        let t = r
            .tension_plant
            .iter()
            .map(|v| format!("{v:>7.3}"))
            .collect::<Vec<_>>()
            .join(" ");
        let _ = writeln!(
            s,
            "{:>6.2} | {} | {} | {:>24} | {:>9.2} {:>9.2} {:>9.2} | {}",
            r.u_ref,
            q4(&r.q_reference),
            q4(&r.q_plant),
            t,
            r.err_baseline_mm,
            r.err_plant_mm,
            r.static_optimal.as_ref().map_or(f64::NAN, |o| o.err_plant_mm),
            if r.saturated { "yes" } else { "no" }
        );
    }
    s
}

/// The dynamic sweep as a table: errors at steady state and over the full run, bending-q error spread.
pub fn dynamic_table(rows: &[DynamicRow]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:>6} | {:>9} {:>9} {:>9} | {:>9} {:>9} {:>9} | {:>10} {:>10} | {:>9} | sat",
        "u_r N",
        "base mm",
        "plant mm",
        "optim mm",
        "base mm",
        "plant mm",
        "optim mm",
        "|dq| full",
        "|dq| last",
        "elong q3"
    );
    let _ = writeln!(
        s,
        "{:>6} | {:>29} | {:>29} | {:>21} | {:>9} |",
        "", "last second", "full run", "max bending err (rad)", "plant"
    );
    for r in rows {
        let max = |v: &[f64]| v.iter().cloned().fold(0.0, f64::max);
        let last = r.steady.q_plant.last().copied().unwrap_or(f64::NAN);
        let _ = writeln!(
            s,
            "{:>6.2} | {:>9.2} {:>9.2} {:>9.2} | {:>9.2} {:>9.2} {:>9.2} | {:>10.2e} {:>10.2e} | {:>9.4} | {}",
            r.steady.u_ref,
            r.steady.err_baseline_mm,
            r.steady.err_plant_mm,
            r.steady.static_optimal.as_ref().map_or(f64::NAN, |o| o.err_plant_mm),
            r.err_baseline_mm_full,
            r.err_plant_mm_full,
            r.err_static_optimal_mm_full.unwrap_or(f64::NAN),
            max(&r.bending_error_full.max_abs),
            max(&r.bending_error_steady.max_abs),
            last,
            if r.steady.saturated { "yes" } else { "no" }
        );
    }
    s
}
