//! The reference-tension range `START:STOP:STEP` (N) of a sweep.

use crate::error::ExperimentError;
use serde::Serialize;

/// The thesis sweep: u_r = 0, 0.5, …, 8 N (§V).
pub const THESIS_RANGE: URefRange = URefRange {
    start_n: 0.0,
    stop_n: 8.0,
    step_n: 0.5,
};

/// Points of `u_r` from `start_n` to `stop_n` inclusive, every `step_n` (N).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct URefRange {
    /// First tension (N).
    pub start_n: f64,
    /// Last tension, included when the steps land on it (N).
    pub stop_n: f64,
    /// Spacing (N), > 0.
    pub step_n: f64,
}

/// Steps land on `stop_n` when within this fraction of a step (absorbs decimal rounding of 0.1 etc.).
const STOP_SLACK_STEPS: f64 = 1e-9;

impl URefRange {
    /// Parses `START:STOP:STEP` (or a single value `U`, one point).
    pub fn parse(text: &str) -> Result<Self, ExperimentError> {
        let parts: Vec<&str> = text.split(':').collect();
        let num = |name: &str, s: &str| -> Result<f64, ExperimentError> {
            let v: f64 = s.trim().parse().map_err(|_| {
                ExperimentError::Input(format!("--u-ref {name} `{s}` is not a number (in `{text}`)"))
            })?;
            if !v.is_finite() {
                return Err(ExperimentError::Input(format!(
                    "--u-ref {name} is {v}, must be finite (in `{text}`)"
                )));
            }
            Ok(v)
        };
        let range = match parts.as_slice() {
            [u] => {
                let v = num("value", u)?;
                Self {
                    start_n: v,
                    stop_n: v,
                    step_n: 1.0,
                }
            }
            [a, b, c] => Self {
                start_n: num("START", a)?,
                stop_n: num("STOP", b)?,
                step_n: num("STEP", c)?,
            },
            _ => {
                return Err(ExperimentError::Input(format!(
                    "--u-ref `{text}` must be START:STOP:STEP or one value (N)"
                )))
            }
        };
        range.points().map(|_| range)
    }

    /// The tensions (N): at least one, else an error naming the empty range.
    pub fn points(&self) -> Result<Vec<f64>, ExperimentError> {
        let Self {
            start_n,
            stop_n,
            step_n,
        } = *self;
        if ![start_n, stop_n, step_n].iter().all(|v| v.is_finite()) {
            return Err(ExperimentError::Input(format!(
                "--u-ref {start_n}:{stop_n}:{step_n} has a non-finite value"
            )));
        }
        if start_n < 0.0 {
            return Err(ExperimentError::Input(format!(
                "--u-ref START = {start_n} N is negative: a tendon only pulls"
            )));
        }
        if step_n <= 0.0 {
            return Err(ExperimentError::Input(format!(
                "--u-ref STEP = {step_n} N must be > 0"
            )));
        }
        if stop_n < start_n {
            return Err(ExperimentError::Input(format!(
                "--u-ref {start_n}:{stop_n}:{step_n} has no points (STOP < START)"
            )));
        }
        let count = ((stop_n - start_n) / step_n + STOP_SLACK_STEPS).floor() as usize + 1;
        Ok((0..count).map(|k| start_n + k as f64 * step_n).collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test] // The thesis range has 17 points, 0 to 8 N exactly (0.5 is exact in binary).
    fn thesis_range_has_17_points() {
        let p = THESIS_RANGE.points().unwrap();
        assert_eq!(p.len(), 17);
        assert_eq!(p[0], 0.0);
        assert_eq!(p[16], 8.0);
    }

    #[test] // 0.1 is not exact in binary: 0:0.3:0.1 still ends at ~0.3 (4 points), not 3.
    fn decimal_steps_include_stop() {
        let p = URefRange::parse("0:0.3:0.1").unwrap().points().unwrap();
        assert_eq!(p.len(), 4);
        assert!((p[3] - 0.3).abs() < 1e-12);
    }

    #[test] // Bad ranges name their cause.
    fn bad_ranges_are_errors() {
        for (text, needle) in [
            ("4:2:0.5", "no points"),
            ("0:8:0", "STEP"),
            ("0:8:-1", "STEP"),
            ("NaN:8:1", "finite"),
            ("0:x:1", "not a number"),
            ("0:8", "START:STOP:STEP"),
            ("-1:8:1", "negative"),
        ] {
            let e = URefRange::parse(text).unwrap_err().to_string();
            assert!(e.contains(needle), "`{text}` gave `{e}`");
        }
    }

    #[test] // A single value is one point.
    fn single_value() {
        assert_eq!(URefRange::parse("2").unwrap().points().unwrap(), vec![2.0]);
    }
}
