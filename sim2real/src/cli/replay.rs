//! `softrod-real replay`: plays a static tendon-length trajectory on the motors and records the camera-tracked
//! linkage positions next to the simulated ones (the thesis' experiment, §VI): a comparison table (measured vs
//! simulated linkage error per u_r) as CSV, a JSON summary on stdout and an SVG plot.
//!
//! Input CSV (one header line, `#` lines are comments), one static row per reference tension:
//! `u_ref_n, dl_0_m, …, dl_{N-1}_m, sim_x_1_m, sim_y_1_m, sim_z_1_m, …, sim_z_4_m`:
//! `dl_i_m` is tendon i's free-length change from the straight rod (m, negative = wound in; the quadrature
//! lengths of `metrics::tendon_lengths` minus the straight rod's), `sim_*_k_m` the simulated position of linkage
//! k (model frame, m). Columns may come in any order; other columns are ignored.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Duration;

use nalgebra::Vector3;
use softrod_core::registry;
use softrod_core::task::CompiledTask;

use super::ArmArgs;
use super::CliResult;
use crate::env::arm::Arm;
use crate::env::camera_rig::{CameraRig, TRACKED_MARKERS};
use crate::env::config::MODEL_TASK;
use crate::safety::interrupt_flag;

/// A motor has reached a row's pose within this many ticks.
const ROW_TOLERANCE_TICKS: i32 = 5;
/// Longest wait for a row's pose.
const ROW_TIMEOUT: Duration = Duration::from_secs(10);

/// Flags of `replay`.
#[derive(Debug, clap::Args)]
pub struct ReplayArgs {
    /// The trajectory CSV (format in the module doc and docs/hardware.md).
    #[arg(long, value_name = "FILE.csv")]
    pub trajectory: PathBuf,
    /// Where to write the comparison table (CSV).
    #[arg(long, value_name = "FILE.csv")]
    pub out: PathBuf,
    /// Also draw linkage error vs u_r as an SVG plot.
    #[arg(long, value_name = "FILE.svg")]
    pub plot: Option<PathBuf>,
    /// The arm: bus or emulation, motors, calibration, limits, camera (needed: synthetic with --emulate, or
    /// a device) and the torque permission (without it nothing moves and the command refuses).
    #[command(flatten)]
    pub arm: ArmArgs,
    /// Frames averaged per row (thesis: 10, i.e. 1 s at 10 Hz).
    #[arg(long, default_value_t = 10)]
    pub frames: usize,
    /// Wait after reaching a row's pose before filming, s (the rod settles).
    #[arg(long, default_value_t = 1.0)]
    pub settle_s: f64,
}

/// One static row of the trajectory.
#[derive(Debug, Clone, PartialEq)]
pub struct TrajectoryRow {
    /// Reference tension (N).
    pub u_ref_n: f64,
    /// Free-length changes (m), one per tendon.
    pub dl_m: Vec<f64>,
    /// Simulated linkage positions (m), linkages 1..5.
    pub sim_m: [Vector3<f64>; TRACKED_MARKERS],
}

/// Parses a trajectory CSV for `n_tendons` tendons; the error names the line and column.
pub fn parse_trajectory(text: &str, n_tendons: usize, path: &Path) -> Result<Vec<TrajectoryRow>, String> {
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'));
    let (_, header) = lines
        .next()
        .ok_or_else(|| format!("{}: empty trajectory", path.display()))?;
    let cols: Vec<&str> = header.split(',').map(str::trim).collect();
    let col = |name: &str| {
        cols.iter()
            .position(|c| *c == name)
            .ok_or_else(|| format!("{}: no column {name:?} in the header", path.display()))
    };
    let u = col("u_ref_n")?;
    let dl: Vec<usize> = (0..n_tendons)
        .map(|i| col(&format!("dl_{i}_m")))
        .collect::<Result<_, _>>()?;
    let mut sim = Vec::new();
    for k in 1..=TRACKED_MARKERS {
        for a in ["x", "y", "z"] {
            sim.push(col(&format!("sim_{a}_{k}_m"))?);
        }
    }
    let mut rows = Vec::new();
    for (i, line) in lines {
        let cells: Vec<&str> = line.split(',').map(str::trim).collect();
        let get = |c: usize| -> Result<f64, String> {
            let cell = cells
                .get(c)
                .ok_or_else(|| format!("{} line {}: missing column {:?}", path.display(), i + 1, cols[c]))?;
            let v: f64 = cell.parse().map_err(|_| {
                format!(
                    "{} line {}: {:?} = {cell:?} is not a number",
                    path.display(),
                    i + 1,
                    cols[c]
                )
            })?;
            if v.is_finite() {
                Ok(v)
            } else {
                Err(format!(
                    "{} line {}: {:?} is not finite",
                    path.display(),
                    i + 1,
                    cols[c]
                ))
            }
        };
        let mut sim_m = [Vector3::zeros(); TRACKED_MARKERS];
        for (k, s) in sim_m.iter_mut().enumerate() {
            *s = Vector3::new(get(sim[3 * k])?, get(sim[3 * k + 1])?, get(sim[3 * k + 2])?);
        }
        rows.push(TrajectoryRow {
            u_ref_n: get(u)?,
            dl_m: dl.iter().map(|&c| get(c)).collect::<Result<_, _>>()?,
            sim_m,
        });
    }
    if rows.is_empty() {
        return Err(format!("{}: no data rows", path.display()));
    }
    Ok(rows)
}

/// One measured row.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ReplayRow {
    /// Reference tension (N).
    pub u_ref_n: f64,
    /// Mean tracked position of each linkage (mm), `None` if never seen.
    pub measured_mm: Vec<Option<[f64; 3]>>,
    /// Simulated positions (mm).
    pub simulated_mm: Vec<[f64; 3]>,
    /// Distance measured–simulated in the X–Z plane (mm, the thesis' measure), `None` if not seen.
    pub error_xz_mm: Vec<Option<f64>>,
    /// Frames each linkage was seen in.
    pub seen: Vec<usize>,
    /// Mean X–Z error over the linkages seen (mm), `None` if none was.
    pub mean_error_xz_mm: Option<f64>,
}

/// Runs `replay`.
pub fn run(args: ReplayArgs, out: &mut dyn Write) -> CliResult {
    if !args.arm.enable_torque {
        return Err("refusing to replay: torque is never enabled without --enable-torque (nothing was written to the motors)".into());
    }
    if args.frames == 0 {
        return Err("--frames must be at least 1".into());
    }
    if !(args.settle_s.is_finite() && args.settle_s >= 0.0) {
        return Err(format!("--settle-s = {} must be ≥ 0", args.settle_s).into());
    }
    let hw = args.arm.hardware()?;
    let text = std::fs::read_to_string(&args.trajectory)
        .map_err(|e| format!("cannot read {}: {e}", args.trajectory.display()))?;
    let rows = parse_trajectory(&text, hw.ids.len(), &args.trajectory)?;
    let task = CompiledTask::new(registry::default_config(MODEL_TASK)?).map_err(|e| e.to_string())?;
    let interrupted = interrupt_flag()?;
    let mut arm = Arm::open(&hw)?;
    let camera = CameraRig::open(&hw.camera, &task, arm.emulator.as_ref(), &arm.calibration)
        .map_err(|e| e.to_string())
        .and_then(|c| {
            c.ok_or_else(|| {
                "replay needs a camera: --camera synthetic (with --emulate) or --camera device".to_string()
            })
        });
    let results = camera.and_then(|mut camera| play(&mut arm, &mut camera, &rows, &args, &interrupted));
    // Torque off on every path; its failure outranks whatever the replay ended with.
    arm.shutdown()?;
    let results = results?;
    crate::output::write_atomically_or_say(&args.out, table(&results).as_bytes())?;
    if let Some(p) = &args.plot {
        crate::output::write_atomically_or_say(p, svg_plot(&results).as_bytes())?;
    }
    writeln!(
        out,
        "{}",
        serde_json::json!({"trajectory": args.trajectory, "table": args.out, "plot": args.plot,
                           "rows": results, "torque": "off"})
    )?;
    Ok(())
}

/// Moves to each row's pose, lets the rod settle, averages the tracked linkages over the frames.
fn play(
    arm: &mut Arm,
    camera: &mut CameraRig,
    rows: &[TrajectoryRow],
    args: &ReplayArgs,
    interrupted: &std::sync::atomic::AtomicBool,
) -> Result<Vec<ReplayRow>, String> {
    let mut results = Vec::new();
    for row in rows {
        if interrupted.load(std::sync::atomic::Ordering::SeqCst) {
            return Err(arm.bus.interrupt().to_string());
        }
        let goals = arm.calibration.goal_ticks(&row.dl_m).map_err(|e| e.to_string())?;
        arm.move_and_wait(&goals, ROW_TOLERANCE_TICKS, ROW_TIMEOUT)?;
        let settle_end = std::time::Instant::now() + Duration::from_secs_f64(args.settle_s);
        while std::time::Instant::now() < settle_end {
            // Keeps the host watchdog fed while the rod settles.
            arm.bus.write_goals(&goals).map_err(|e| e.to_string())?;
            std::thread::sleep(Duration::from_millis(20));
        }
        let mut sum = [Vector3::zeros(); TRACKED_MARKERS];
        let mut seen = [0usize; TRACKED_MARKERS];
        for _ in 0..args.frames {
            arm.bus.write_goals(&goals).map_err(|e| e.to_string())?;
            let (t, _) = camera.track();
            for k in 0..TRACKED_MARKERS {
                if t.seen[k] {
                    sum[k] += t.positions_m[k];
                    seen[k] += 1;
                }
            }
        }
        results.push(replay_row(row, &sum, &seen));
    }
    Ok(results)
}

/// The comparison of one row from the summed tracked positions and the frames each linkage was seen in.
fn replay_row(
    row: &TrajectoryRow,
    sum: &[Vector3<f64>; TRACKED_MARKERS],
    seen: &[usize; TRACKED_MARKERS],
) -> ReplayRow {
    let mm = |v: &Vector3<f64>| [v.x * 1e3, v.y * 1e3, v.z * 1e3];
    let measured: Vec<Option<Vector3<f64>>> = (0..TRACKED_MARKERS)
        .map(|k| (seen[k] > 0).then(|| sum[k] / seen[k] as f64))
        .collect();
    let error_xz_mm: Vec<Option<f64>> = measured
        .iter()
        .zip(&row.sim_m)
        .map(|(m, s)| m.map(|m| ((m.x - s.x).powi(2) + (m.z - s.z).powi(2)).sqrt() * 1e3))
        .collect();
    let seen_errors: Vec<f64> = error_xz_mm.iter().flatten().copied().collect();
    ReplayRow {
        u_ref_n: row.u_ref_n,
        measured_mm: measured.iter().map(|m| m.as_ref().map(mm)).collect(),
        simulated_mm: row.sim_m.iter().map(mm).collect(),
        error_xz_mm,
        seen: seen.to_vec(),
        mean_error_xz_mm: (!seen_errors.is_empty())
            .then(|| seen_errors.iter().sum::<f64>() / seen_errors.len() as f64),
    }
}

/// The comparison table as CSV.
fn table(rows: &[ReplayRow]) -> String {
    let mut s = String::from("u_ref_n");
    for k in 1..=TRACKED_MARKERS {
        s += &format!(",meas_x_{k}_mm,meas_z_{k}_mm,sim_x_{k}_mm,sim_z_{k}_mm,err_xz_{k}_mm,seen_{k}");
    }
    s += ",mean_err_xz_mm\n";
    let opt = |v: Option<f64>| v.map_or_else(|| "nan".to_string(), |v| format!("{v:.3}"));
    for r in rows {
        s += &format!("{}", r.u_ref_n);
        for k in 0..TRACKED_MARKERS {
            let m = r.measured_mm[k];
            s += &format!(
                ",{},{},{:.3},{:.3},{},{}",
                opt(m.map(|m| m[0])),
                opt(m.map(|m| m[2])),
                r.simulated_mm[k][0],
                r.simulated_mm[k][2],
                opt(r.error_xz_mm[k]),
                r.seen[k]
            );
        }
        s += &format!(",{}\n", opt(r.mean_error_xz_mm));
    }
    s
}

/// Linkage X–Z error (mm) against u_r (N), one polyline per linkage, as a standalone SVG.
pub fn svg_plot(rows: &[ReplayRow]) -> String {
    let (w, h, m) = (640.0, 400.0, 50.0);
    let umax = rows.iter().map(|r| r.u_ref_n).fold(1e-9, f64::max);
    let umin = rows
        .iter()
        .map(|r| r.u_ref_n)
        .fold(f64::INFINITY, f64::min)
        .min(0.0);
    let emax = rows
        .iter()
        .flat_map(|r| r.error_xz_mm.iter().flatten())
        .fold(1.0f64, |a, b| a.max(*b));
    let x = |u: f64| m + (u - umin) / (umax - umin).max(1e-9) * (w - 2.0 * m);
    let y = |e: f64| h - m - e / emax * (h - 2.0 * m);
    let colors = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728"];
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" font-family=\"sans-serif\" font-size=\"12\">\n\
         <rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n\
         <line x1=\"{m}\" y1=\"{}\" x2=\"{}\" y2=\"{}\" stroke=\"black\"/>\n<line x1=\"{m}\" y1=\"{m}\" x2=\"{m}\" y2=\"{}\" stroke=\"black\"/>\n\
         <text x=\"{}\" y=\"{}\" text-anchor=\"middle\">u_r (N), 0 – {umax:.1}</text>\n\
         <text x=\"12\" y=\"{}\" transform=\"rotate(-90 12 {})\" text-anchor=\"middle\">linkage error X–Z (mm), 0 – {emax:.2}</text>\n",
        h - m, w - m, h - m, h - m, w / 2.0, h - 12.0, h / 2.0, h / 2.0
    );
    for k in 0..TRACKED_MARKERS {
        let pts: Vec<String> = rows
            .iter()
            .filter_map(|r| r.error_xz_mm[k].map(|e| format!("{:.1},{:.1}", x(r.u_ref_n), y(e))))
            .collect();
        s += &format!(
            "<polyline fill=\"none\" stroke=\"{}\" stroke-width=\"2\" points=\"{}\"/>\n<text x=\"{}\" y=\"{}\" fill=\"{}\">linkage {}</text>\n",
            colors[k % 4],
            pts.join(" "),
            w - m - 60.0,
            m + 15.0 * k as f64,
            colors[k % 4],
            k + 1
        );
    }
    s + "</svg>\n"
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header() -> String {
        let mut h = String::from("u_ref_n,dl_0_m,dl_1_m,dl_2_m");
        for k in 1..=4 {
            h += &format!(",sim_x_{k}_m,sim_y_{k}_m,sim_z_{k}_m");
        }
        h
    }

    #[test]
    fn parses_rows_and_names_bad_cells() {
        let row = "2.0,-0.001,0.0,0.0002,0.1,0,0.1,0.2,0,0.2,0.3,0,0.3,0.4,0,0.4";
        let text = format!("# comment\n{}\n{row}\n", header());
        let rows = parse_trajectory(&text, 3, Path::new("t.csv")).unwrap();
        assert_eq!(rows.len(), 1);
        assert_eq!(rows[0].dl_m, vec![-0.001, 0.0, 0.0002]);
        assert_eq!(rows[0].sim_m[3], Vector3::new(0.4, 0.0, 0.4));
        let bad = format!("{}\n{}\n", header(), row.replace("-0.001", "x"));
        let e = parse_trajectory(&bad, 3, Path::new("t.csv")).unwrap_err();
        assert!(e.contains("line 2") && e.contains("dl_0_m"), "{e}");
        let e = parse_trajectory("u_ref_n,dl_0_m\n1,2\n", 3, Path::new("t.csv")).unwrap_err();
        assert!(e.contains("dl_1_m"), "{e}");
    }
}
