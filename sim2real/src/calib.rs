//! Zero calibration: the motor ticks at which the rod hangs straight with every tendon just taut.
//!
//! Saved as JSON (`docs/hardware.md`, "Calibration of the zero"):
//! ```json
//! {"format": "softrod-zero-calibration", "version": 1,
//!  "motors": [{"id": 1, "zero_ticks": 2048, "spool": {"radius_m": 0.01, "direction": "wind_on_positive"}}]}
//! ```

use crate::xm430::{TendonSpool, EXTENDED_POSITION_MAX_TICKS, EXTENDED_POSITION_MIN_TICKS, MAX_MOTOR_ID};
use std::path::{Path, PathBuf};

/// The `format` tag of a calibration file.
pub const FORMAT: &str = "softrod-zero-calibration";
/// The file version this code reads and writes.
pub const VERSION: u32 = 1;

/// The zero of one motor.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MotorZero {
    /// Motor id.
    pub id: u8,
    /// Present Position at the zero (straight rod, tendons just taut), ticks.
    pub zero_ticks: i32,
    /// The tendon spool on this motor.
    pub spool: TendonSpool,
}

/// A zero calibration of the arm, one entry per motor (tendon order).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Calibration {
    /// Always [`FORMAT`].
    pub format: String,
    /// Always [`VERSION`].
    pub version: u32,
    /// The motors, in tendon order.
    pub motors: Vec<MotorZero>,
}

/// A calibration that cannot be read, parsed or used.
#[derive(Debug, thiserror::Error)]
pub enum CalibrationError {
    /// The file could not be read or written.
    #[error("calibration file {}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The file is not valid JSON of the expected shape.
    #[error("calibration file {} is corrupt at line {line}, column {column}: {message}", path.display())]
    Parse {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// serde_json's message.
        message: String,
    },
    /// The content breaks a rule.
    #[error("invalid calibration{}: {message}", path.as_ref().map(|p| format!(" in {}", p.display())).unwrap_or_default())]
    Invalid {
        /// The rule broken.
        message: String,
        /// The file, if the calibration came from one.
        path: Option<PathBuf>,
    },
}

impl Calibration {
    /// A checked calibration of the current positions `zero_ticks` of motors `ids`, each with its spool.
    pub fn new(ids: &[u8], zero_ticks: &[i32], spools: &[TendonSpool]) -> Result<Self, CalibrationError> {
        if ids.len() != zero_ticks.len() || ids.len() != spools.len() {
            return Err(CalibrationError::Invalid {
                message: format!(
                    "{} ids, {} zeros and {} spools must match",
                    ids.len(),
                    zero_ticks.len(),
                    spools.len()
                ),
                path: None,
            });
        }
        let motors = ids
            .iter()
            .zip(zero_ticks)
            .zip(spools)
            .map(|((&id, &zero_ticks), &spool)| MotorZero {
                id,
                zero_ticks,
                spool,
            })
            .collect();
        let c = Self {
            format: FORMAT.into(),
            version: VERSION,
            motors,
        };
        c.validate().map_err(|m| CalibrationError::Invalid {
            message: m,
            path: None,
        })?;
        Ok(c)
    }

    /// Parses and validates JSON text (`path` only names the source in errors).
    pub fn from_json(text: &str, path: &Path) -> Result<Self, CalibrationError> {
        let c: Self = serde_json::from_str(text).map_err(|e| CalibrationError::Parse {
            path: path.to_path_buf(),
            line: e.line(),
            column: e.column(),
            message: e.to_string(),
        })?;
        c.validate().map_err(|m| CalibrationError::Invalid {
            message: m,
            path: Some(path.to_path_buf()),
        })?;
        Ok(c)
    }

    /// Loads and validates a calibration file.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, CalibrationError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| CalibrationError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_json(&text, path)
    }

    /// Writes the calibration as pretty JSON (atomically: a temporary file in the same folder, renamed).
    pub fn save(&self, path: impl AsRef<Path>) -> Result<(), CalibrationError> {
        let path = path.as_ref();
        self.validate().map_err(|m| CalibrationError::Invalid {
            message: m,
            path: Some(path.to_path_buf()),
        })?;
        let text = serde_json::to_string_pretty(self).map_err(|e| CalibrationError::Invalid {
            message: e.to_string(),
            path: None,
        })?;
        crate::output::write_atomically(path, (text + "\n").as_bytes()).map_err(|source| {
            CalibrationError::Io {
                path: path.to_path_buf(),
                source,
            }
        })
    }

    /// The rules: right format and version, 1+ motors, distinct ids ≤ 252, zeros in the extended range, valid spools.
    pub fn validate(&self) -> Result<(), String> {
        if self.format != FORMAT {
            return Err(format!("format is {:?}, expected {FORMAT:?}", self.format));
        }
        if self.version != VERSION {
            return Err(format!(
                "version {} is not supported (this build reads version {VERSION})",
                self.version
            ));
        }
        if self.motors.is_empty() {
            return Err("no motors".into());
        }
        for (i, m) in self.motors.iter().enumerate() {
            if m.id > MAX_MOTOR_ID {
                return Err(format!("motor id {} is outside 0..={MAX_MOTOR_ID}", m.id));
            }
            if self.motors[..i].iter().any(|o| o.id == m.id) {
                return Err(format!("motor id {} appears twice", m.id));
            }
            if !(EXTENDED_POSITION_MIN_TICKS..=EXTENDED_POSITION_MAX_TICKS).contains(&m.zero_ticks) {
                return Err(format!(
                    "zero of motor {} ({} ticks) is outside the extended position range",
                    m.id, m.zero_ticks
                ));
            }
            m.spool.validate().map_err(|e| format!("motor {}: {e}", m.id))?;
        }
        Ok(())
    }

    /// The motor ids, in tendon order.
    pub fn ids(&self) -> Vec<u8> {
        self.motors.iter().map(|m| m.id).collect()
    }

    /// Goal ticks for free-length changes `delta_lengths_m` from the zero (negative = pulled), in tendon order.
    pub fn goal_ticks(&self, delta_lengths_m: &[f64]) -> Result<Vec<i32>, CalibrationError> {
        if delta_lengths_m.len() != self.motors.len() {
            return Err(CalibrationError::Invalid {
                message: format!(
                    "{} length changes for {} tendons",
                    delta_lengths_m.len(),
                    self.motors.len()
                ),
                path: None,
            });
        }
        self.motors
            .iter()
            .zip(delta_lengths_m)
            .map(|(m, &dl)| {
                let offset = m
                    .spool
                    .ticks_for_length_change(dl)
                    .map_err(|e| CalibrationError::Invalid {
                        message: format!("motor {}: {e}", m.id),
                        path: None,
                    })?;
                m.zero_ticks
                    .checked_add(offset)
                    .ok_or_else(|| CalibrationError::Invalid {
                        message: format!("motor {}: goal overflows", m.id),
                        path: None,
                    })
            })
            .collect()
    }

    /// Free-length changes (m) from the zero of present positions `ticks`, in tendon order.
    pub fn length_changes_m(&self, ticks: &[i32]) -> Vec<f64> {
        self.motors
            .iter()
            .zip(ticks)
            .map(|(m, &t)| m.spool.length_change_for_ticks(t.saturating_sub(m.zero_ticks)))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::xm430::SpoolDirection;

    const GOOD: &str = r#"{"format": "softrod-zero-calibration", "version": 1, "motors": [
        {"id": 1, "zero_ticks": 2048, "spool": {"radius_m": 0.01, "direction": "wind_on_positive"}},
        {"id": 2, "zero_ticks": -100, "spool": {"radius_m": 0.01, "direction": "wind_on_negative"}}]}"#;

    #[test] // Pulling tendon 1 in by one 10 mm-spool circumference is +4096 ticks from its zero 2048.
    fn parses_and_maps_lengths_to_ticks() {
        let c = Calibration::from_json(GOOD, Path::new("good.json")).unwrap();
        assert_eq!(c.ids(), vec![1, 2]);
        let circumference = 2.0 * std::f64::consts::PI * 0.01;
        assert_eq!(
            c.goal_ticks(&[-circumference, -circumference]).unwrap(),
            vec![6144, -4196]
        );
        let back = c.length_changes_m(&[6144, -4196]);
        assert!((back[0] + circumference).abs() < 1e-12 && (back[1] + circumference).abs() < 1e-12);
    }

    #[test]
    fn corrupt_files_get_clear_errors() {
        let truncated = &GOOD[..40];
        let e = Calibration::from_json(truncated, Path::new("t.json")).unwrap_err();
        assert!(matches!(e, CalibrationError::Parse { line: 1, .. }), "{e}");
        let dup = GOOD.replace("\"id\": 2", "\"id\": 1");
        assert!(Calibration::from_json(&dup, Path::new("d.json"))
            .unwrap_err()
            .to_string()
            .contains("motor id 1 appears twice"));
        let bad_radius = GOOD.replace(
            "0.01, \"direction\": \"wind_on_negative\"",
            "-0.01, \"direction\": \"wind_on_negative\"",
        );
        assert!(Calibration::from_json(&bad_radius, Path::new("r.json"))
            .unwrap_err()
            .to_string()
            .contains("motor 2: spool radius"));
        let extra = GOOD.replace("\"version\": 1,", "\"version\": 1, \"colour\": 3,");
        assert!(matches!(
            Calibration::from_json(&extra, Path::new("x.json")),
            Err(CalibrationError::Parse { .. })
        ));
        let v2 = GOOD.replace("\"version\": 1", "\"version\": 2");
        assert!(Calibration::from_json(&v2, Path::new("v.json"))
            .unwrap_err()
            .to_string()
            .contains("version 2 is not supported"));
        let missing = Calibration::load("/nonexistent/softrod/calib.json").unwrap_err();
        assert!(
            missing.to_string().contains("/nonexistent/softrod/calib.json"),
            "{missing}"
        );
    }

    #[test]
    fn save_load_round_trip() {
        let spool = TendonSpool::new(0.008, SpoolDirection::WindOnPositive).unwrap();
        let c = Calibration::new(&[1, 2, 3], &[10, 20, 30], &[spool; 3]).unwrap();
        let path = std::env::temp_dir().join(format!("softrod-calib-{}.json", std::process::id()));
        c.save(&path).unwrap();
        let back = Calibration::load(&path).unwrap();
        let _ = std::fs::remove_file(&path);
        assert_eq!(back, c);
    }
}
