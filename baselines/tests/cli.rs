//! The `softrod-baselines` binary end to end: JSON keys and shapes, the static feedforward's defining
//! property, static/dynamic agreement at steady state, output files, and bad input.

use serde_json::Value;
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

#[test] // --out writes the CSV, the figures and a manifest with the seed.
fn out_dir_has_csv_figures_manifest() {
    let dir = std::env::temp_dir().join(format!("softrod-baselines-cli-{}", std::process::id()));
    let d = dir.to_str().unwrap();
    let out = run(&[
        "sweep", "--mode", "static", "--u-ref", "0:2:1", "--out", d, "--seed", "5",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    for f in [
        "static_sweep.csv",
        "fig11_static_linkage_errors.svg",
        "fig12_static_shapes.svg",
    ] {
        let meta = std::fs::metadata(dir.join(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
        assert!(meta.len() > 100, "{f} is nearly empty");
    }
    let csv = std::fs::read_to_string(dir.join("static_sweep.csv")).unwrap();
    assert_eq!(csv.lines().count(), 4, "header + 3 rows");
    let m: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(m["seed"], 5);
    assert_eq!(m["mode"], "static");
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
