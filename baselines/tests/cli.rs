//! The `softrod-baselines` binary end to end: JSON keys and shapes, the static feedforward's defining
//! property, static/dynamic agreement at steady state, output files, and bad input.

mod svg;

use serde_json::Value;
use softrod_baselines::linkages::CENTERLINE_POINTS;
use softrod_baselines::plots::{BASELINE_COLOR, PALETTE, PLANT_COLOR};
use std::collections::HashMap;
use std::process::{Command, Output};

fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_softrod-baselines"))
        .args(args)
        .output()
        .expect("the binary runs")
}

fn json(args: &[&str]) -> Value {
    let out = run(args);
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("stdout is JSON")
}

fn fails_with(args: &[&str], needle: &str) {
    let out = run(args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{args:?} should fail");
    assert!(err.contains(needle), "{args:?}: stderr `{err}` lacks `{needle}`");
    assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
}

fn nums(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

fn check_row_shapes(row: &Value) {
    for k in ["q_reference", "q_baseline", "q_plant"] {
        assert_eq!(nums(&row[k]).len(), 4, "{k}");
    }
    assert_eq!(nums(&row["tension_plant"]).len(), 3);
    for k in ["linkages_reference", "linkages_baseline", "linkages_plant"] {
        let l = row[k].as_array().expect(k);
        assert_eq!(l.len(), 4, "{k}");
        assert!(l.iter().all(|p| nums(p).len() == 3), "{k}");
    }
    for k in ["u_ref", "err_baseline_mm", "err_plant_mm"] {
        assert!(row[k].as_f64().expect(k).is_finite(), "{k}");
    }
}

#[test] // Static sweep: keys and shapes; the plant's bending equals the reference's to 1e-8 rad (the
        // solver stops at a 1e-10 residual); tensions pull.
fn static_json_keys_and_bending_match() {
    let doc = json(&[
        "sweep", "--preset", "thesis", "--mode", "static", "--json", "--u-ref", "0:1:0.5",
    ]);
    let rows = doc["rows"].as_array().expect("rows");
    assert_eq!(rows.len(), 3);
    for (k, row) in rows.iter().enumerate() {
        check_row_shapes(row);
        assert_eq!(row["u_ref"].as_f64(), Some(0.5 * k as f64));
        let (qr, qp) = (nums(&row["q_reference"]), nums(&row["q_plant"]));
        for j in 0..3 {
            assert!(
                (qr[j] - qp[j]).abs() < 1e-8,
                "u_r {}: q[{j}] {} vs {}",
                row["u_ref"],
                qp[j],
                qr[j]
            );
        }
        assert!(nums(&row["tension_plant"]).iter().all(|t| *t >= 0.0));
        assert_eq!(row["saturated"], false);
    }
}

#[test] // Dynamic sweep: same keys plus full-run values; at steady state the passive rods (reference and
        // baseline) sit at their static equilibria (measured ≤ 1e-3 rad over 0–8 N; tolerance 2e-3 rad),
        // and at u_r = 0 (no step) the compensated plant too (measured 2e-8 rad; tolerance 1e-5 rad).
fn dynamic_json_agrees_with_static_at_steady_state() {
    let doc = json(&["sweep", "--mode", "dynamic", "--json", "--u-ref", "0:1:1"]);
    let rows = doc["rows"].as_array().expect("rows");
    assert_eq!(rows.len(), 2);
    for row in rows {
        check_row_shapes(row);
        for k in ["err_plant_mm_full", "err_baseline_mm_full"] {
            assert!(row[k].as_f64().expect(k).is_finite());
        }
        for k in ["bending_error_full", "bending_error_steady"] {
            for s in ["mean", "std", "max_abs"] {
                assert_eq!(nums(&row[k][s]).len(), 3, "{k}.{s}");
            }
        }
        assert_eq!(nums(&row["err_linkage_plant_mm_full"]).len(), 4);
    }
    let by_rod = nums(&doc["static_agreement"]["max_abs_q_diff_by_rod"]);
    assert!(by_rod[0] < 2e-3 && by_rod[1] < 2e-3, "{by_rod:?}");
    let statics = json(&["sweep", "--mode", "static", "--json", "--u-ref", "0"]);
    let (qs, qd) = (nums(&statics["rows"][0]["q_plant"]), nums(&rows[0]["q_plant"]));
    for j in 0..4 {
        assert!(
            (qs[j] - qd[j]).abs() < 1e-5,
            "u_r 0: q_plant[{j}] static {} dynamic {}",
            qs[j],
            qd[j]
        );
    }
}

#[test] // --out writes the CSV, the figures and a manifest with the seed; the figures plot the CSV's numbers.
fn out_dir_has_csv_figures_manifest() {
    let dir = std::env::temp_dir().join(format!("softrod-baselines-cli-{}", std::process::id()));
    let d = dir.to_str().unwrap();
    let out = run(&[
        "sweep", "--mode", "static", "--u-ref", "0:2:1", "--out", d, "--seed", "5",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let read = |f: &str| std::fs::read_to_string(dir.join(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
    let csv = read("static_sweep.csv");
    assert_eq!(csv.lines().count(), 4, "header + 3 rows");
    let cols = csv_columns(&csv);
    assert_eq!(cols["u_ref_n"], [0.0, 1.0, 2.0]);
    check_linkage_error_figure(&read("fig11_static_linkage_errors.svg"), &cols);
    check_shapes_figure(&read("fig12_static_shapes.svg"), &cols["u_ref_n"]);
    let m: Value = serde_json::from_str(&read("manifest.json")).unwrap();
    assert_eq!(m["seed"], 5);
    assert_eq!(m["mode"], "static");
    std::fs::remove_dir_all(&dir).ok();
}

/// A CSV of numbers (and `true`/`false`) as header name → column.
fn csv_columns(text: &str) -> HashMap<String, Vec<f64>> {
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let mut cols: HashMap<String, Vec<f64>> = header.iter().map(|h| (h.to_string(), vec![])).collect();
    for line in lines {
        for (h, v) in header.iter().zip(line.split(',')) {
            let x = match v {
                "true" => 1.0,
                "false" => 0.0,
                _ => v.parse().unwrap_or_else(|_| panic!("{h} = {v:?}")),
            };
            cols.get_mut(*h).unwrap().push(x);
        }
    }
    cols
}

fn hex(c: plotters::style::RGBColor) -> String {
    format!("#{:02X}{:02X}{:02X}", c.0, c.1, c.2)
}

/// Fig. 11 (static): the title and axis labels, a legend entry per curve, per linkage a solid plant polyline
/// through its three points with a dot on each, and the baseline's dots in the same columns; every dot and
/// vertex lies on one linear axis map of the CSV's u_r and per-linkage errors (±1 px).
fn check_linkage_error_figure(text: &str, cols: &HashMap<String, Vec<f64>>) {
    let els = svg::parse(text);
    let t = svg::texts(&els);
    for label in [
        "Static linkage errors against u_r (cf. thesis Fig. 11)",
        "X–Z error against the reference",
        "u_r (N)",
        "error (mm)",
    ] {
        assert!(t.contains(&label), "fig11 lacks the text {label:?}: {t:?}");
    }
    let u = &cols["u_ref_n"];
    let (mut x_pairs, mut y_pairs) = (Vec::new(), Vec::new());
    for (i, c) in PALETTE.iter().enumerate() {
        let k = i + 1;
        for who in ["plant", "baseline"] {
            let l = format!("{who}, linkage {k}");
            assert!(t.contains(&l.as_str()), "fig11 lacks the legend entry {l:?}");
        }
        let color = hex(*c);
        // The solid plant curve (the dashed baseline is drawn as short dashes; legend samples have 2 points).
        let curves: Vec<_> = svg::polylines(&els, &color, u.len())
            .into_iter()
            .map(|e| e.points())
            .filter(|p| p.len() == u.len() && p[p.len() - 1].0 - p[0].0 > 100.0)
            .collect();
        assert_eq!(
            curves.len(),
            1,
            "linkage {k}: one plant curve of {} points in {color}",
            u.len()
        );
        let dots = svg::dots(&els, &color);
        assert_eq!(
            dots.len(),
            2 * u.len(),
            "linkage {k}: a dot per point of both curves"
        );
        let plant = &cols[&format!("err_linkage{k}_plant_mm")];
        let base = &cols[&format!("err_linkage{k}_baseline_mm")];
        for (j, v) in curves[0].iter().enumerate() {
            let column: Vec<_> = dots.iter().filter(|d| (d.0 - v.0).abs() <= 1.0).collect();
            assert_eq!(
                column.len(),
                2,
                "linkage {k}, u_r = {}: plant and baseline dots",
                u[j]
            );
            let on = column.iter().any(|d| (d.1 - v.1).abs() <= 1.0);
            assert!(on, "linkage {k}: a dot on the plant vertex {v:?}");
            let off = column
                .iter()
                .max_by(|a, b| (a.1 - v.1).abs().total_cmp(&(b.1 - v.1).abs()))
                .unwrap();
            x_pairs.push((u[j], v.0));
            y_pairs.push((plant[j], v.1));
            y_pairs.push((base[j], off.1));
        }
    }
    let (_, bx, worst_x) = svg::linear_fit(&x_pairs);
    let (_, by, worst_y) = svg::linear_fit(&y_pairs);
    assert!(
        bx > 0.0 && worst_x <= 1.0,
        "x pixels are not a linear map of u_r: slope {bx}, worst {worst_x} px"
    );
    assert!(
        by < 0.0 && worst_y <= 1.0,
        "y pixels are not a linear map of the errors: slope {by}, worst {worst_y} px"
    );
}

/// Fig. 12 (static): one panel per u_r with its caption and axis labels; per panel one baseline and one plant
/// centreline of `CENTERLINE_POINTS` points that start at the same base point, the uncompensated baseline's
/// tip below the plant's.
fn check_shapes_figure(text: &str, u: &[f64]) {
    let els = svg::parse(text);
    let t = svg::texts(&els);
    assert!(t.contains(&"Static equilibria: reference, baseline, plant (cf. thesis Fig. 12)"));
    for v in u {
        let caption = format!("u_r = {v} N");
        assert!(
            t.contains(&caption.as_str()),
            "fig12 lacks the panel {caption:?}: {t:?}"
        );
    }
    for label in ["x (mm)", "z (mm)", "reference", "baseline", "plant"] {
        assert_eq!(
            t.iter().filter(|s| **s == label).count(),
            u.len(),
            "{label:?} once per panel"
        );
    }
    let n = CENTERLINE_POINTS;
    let plant = svg::polylines(&els, &hex(PLANT_COLOR), n);
    let base = svg::polylines(&els, &hex(BASELINE_COLOR), n);
    assert_eq!(
        (plant.len(), base.len()),
        (u.len(), u.len()),
        "a plant and a baseline curve per panel"
    );
    for (k, (p, b)) in plant.iter().zip(&base).enumerate() {
        let (p, b) = (p.points(), b.points());
        assert_eq!((p.len(), b.len()), (n, n));
        let d0 = ((p[0].0 - b[0].0).abs(), (p[0].1 - b[0].1).abs());
        assert!(
            d0.0 <= 1.0 && d0.1 <= 1.0,
            "panel {k}: both rods start at the base: {:?} vs {:?}",
            p[0],
            b[0]
        );
        assert!(
            b[n - 1].1 > p[n - 1].1 + 5.0,
            "panel {k}: the baseline sags below the plant"
        );
    }
}

#[test] // `--preset` is a built-in name or a file ending in .toml: a verbatim copy of the thesis preset gives the
        // thesis' numbers bit for bit, a copy with E doubled sags less under gravity (the uncompensated baseline's
        // error at u_r = 0), and a missing file is an error naming it.
fn preset_is_a_name_or_a_toml_file() {
    let dir = std::env::temp_dir().join(format!("softrod-baselines-preset-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let thesis = include_str!("../../presets/thesis.toml");
    let copy = dir.join("copy.toml");
    let stiff = dir.join("stiff.toml");
    std::fs::write(&copy, thesis).unwrap();
    std::fs::write(
        &stiff,
        thesis.replace("youngs_modulus_pa = 425000.0", "youngs_modulus_pa = 850000.0"),
    )
    .unwrap();
    let sweep = |preset: &str| {
        json(&[
            "sweep", "--preset", preset, "--mode", "static", "--json", "--u-ref", "0",
        ])
    };
    let named = sweep("thesis");
    let copied = sweep(copy.to_str().unwrap());
    assert_eq!(copied["rows"], named["rows"], "the same preset from a file");
    let sag = |doc: &Value| doc["rows"][0]["err_baseline_mm"].as_f64().unwrap();
    let (soft, hard) = (sag(&named), sag(&sweep(stiff.to_str().unwrap())));
    assert!(
        hard < 0.8 * soft && hard > 0.3 * soft,
        "sag {hard} mm with 2E vs {soft} mm"
    );
    fails_with(
        &[
            "sweep",
            "--preset",
            dir.join("missing.toml").to_str().unwrap(),
            "--u-ref",
            "1",
        ],
        "cannot read the preset file",
    );
    fails_with(
        &["demo", "--preset", "thesis2"],
        "a path to a preset file ending in .toml",
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test] // Bad input: a clear error naming the cause, never a panic.
fn bad_input_is_a_clear_error() {
    fails_with(
        &["sweep", "--preset", "nope", "--u-ref", "1"],
        "unknown preset `nope`",
    );
    fails_with(&["sweep", "--u-ref", "4:2:1"], "no points");
    fails_with(&["sweep", "--u-ref", "0:NaN:1"], "finite");
    fails_with(
        &["sweep", "--u-ref", "1", "--tension-max", "NaN"],
        "--tension-max",
    );
    fails_with(
        &["sweep", "--u-ref", "1", "--config", "{\"tension_max_n\": NaN}"],
        "not valid JSON",
    );
    fails_with(&["sweep", "--u-ref", "1", "--config", "{\"bogus\": 1}"], "bogus");
    fails_with(
        &["sweep", "--u-ref", "9", "--tension-max", "8"],
        "reference.tensions_n",
    );
    fails_with(
        &["sweep", "--mode", "dynamic", "--u-ref", "1", "--duration", "NaN"],
        "--duration",
    );
}

#[test] // A ceiling below what compensation needs (~9.3 N on the linear tendon at u_r = 0) is saturation:
        // exit 0, `saturated` rows listed, a warning on stderr.
fn low_ceiling_reports_saturation() {
    let out = run(&["sweep", "--json", "--u-ref", "0", "--tension-max", "3"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let doc: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(doc["rows"][0]["saturated"], true);
    assert_eq!(nums(&doc["saturated_u_ref"]), vec![0.0]);
    assert!(nums(&doc["rows"][0]["tension_plant"])
        .iter()
        .all(|t| *t <= 3.0 + 1e-12));
    assert!(String::from_utf8_lossy(&out.stderr).contains("saturated"));
}

#[test] // The demo prints both tables.
fn demo_prints_tables() {
    let out = run(&["demo"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("Static equilibria") && text.contains("Dynamic run"),
        "{text}"
    );
    assert_eq!(
        text.lines()
            .filter(|l| l.trim_start().starts_with("8.00 |"))
            .count(),
        1
    );
}

#[test] // Deterministic: the same command gives byte-identical JSON (rayon keeps the row order and each
        // point is computed independently).
fn same_command_same_output() {
    let args = [
        "sweep",
        "--mode",
        "dynamic",
        "--json",
        "--u-ref",
        "0:1:0.5",
        "--duration",
        "1.5",
    ];
    let (a, b) = (run(&args), run(&args));
    assert!(a.status.success());
    assert_eq!(a.stdout, b.stdout);
}
