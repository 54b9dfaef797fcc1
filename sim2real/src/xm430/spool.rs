//! Tendon length ↔ motor ticks through a spool of known radius.

use super::units::{rad_to_ticks, ticks_to_rad};

/// Which way the motor winds the tendon onto its spool.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SpoolDirection {
    /// Increasing ticks wind the tendon in (shorten it).
    WindOnPositive,
    /// Decreasing ticks wind the tendon in (a motor mounted mirrored).
    WindOnNegative,
}

impl SpoolDirection {
    fn sign(self) -> f64 {
        match self {
            Self::WindOnPositive => 1.0,
            Self::WindOnNegative => -1.0,
        }
    }
}

/// A bad spool parameter or a length the spool cannot express.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SpoolError {
    /// The radius is not a positive finite number.
    #[error("spool radius must be a positive finite number of metres, got {0}")]
    BadRadius(f64),
    /// The length change is NaN or infinite.
    #[error("tendon length change must be finite, got {0} m")]
    BadLength(f64),
}

/// A tendon wound on a motor's spool: `radius_m` is the effective winding radius (spool plus half the tendon).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TendonSpool {
    /// Effective winding radius, m.
    pub radius_m: f64,
    /// Which tick direction shortens the tendon.
    pub direction: SpoolDirection,
}

impl TendonSpool {
    /// A checked spool.
    pub fn new(radius_m: f64, direction: SpoolDirection) -> Result<Self, SpoolError> {
        let spool = Self { radius_m, direction };
        spool.validate()?;
        Ok(spool)
    }

    /// Checks the radius (deserialised spools skip [`TendonSpool::new`]).
    pub fn validate(&self) -> Result<(), SpoolError> {
        if self.radius_m.is_finite() && self.radius_m > 0.0 {
            Ok(())
        } else {
            Err(SpoolError::BadRadius(self.radius_m))
        }
    }

    /// Tick offset (from the calibrated zero) that changes the free tendon length by `delta_length_m`
    /// (negative = shorter = pulled): Δθ = −Δl / r, signed by the direction, rounded to the nearest tick.
    pub fn ticks_for_length_change(&self, delta_length_m: f64) -> Result<i32, SpoolError> {
        self.validate()?;
        if !delta_length_m.is_finite() {
            return Err(SpoolError::BadLength(delta_length_m));
        }
        Ok(rad_to_ticks(
            -delta_length_m / self.radius_m * self.direction.sign(),
        ))
    }

    /// Free tendon length change (m) of a tick offset from the calibrated zero; the inverse of
    /// [`TendonSpool::ticks_for_length_change`] up to the tick rounding (r · 2π/4096 ≈ 15 µm at r = 10 mm).
    pub fn length_change_for_ticks(&self, ticks: i32) -> f64 {
        -ticks_to_rad(ticks) * self.radius_m * self.direction.sign()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test] // r = 10 mm: pulling 2π·10 mm (one circumference) in is exactly one turn = 4096 ticks.
    fn one_circumference_is_one_turn() {
        let spool = TendonSpool::new(0.010, SpoolDirection::WindOnPositive).unwrap();
        assert_eq!(spool.ticks_for_length_change(-2.0 * PI * 0.010).unwrap(), 4096);
        let mirrored = TendonSpool::new(0.010, SpoolDirection::WindOnNegative).unwrap();
        assert_eq!(
            mirrored.ticks_for_length_change(-2.0 * PI * 0.010).unwrap(),
            -4096
        );
        // Paying out 5 mm on a 10 mm spool: 0.5 rad = 325.95 ticks → −326.
        assert_eq!(spool.ticks_for_length_change(0.005).unwrap(), -326);
    }

    #[test] // Round trip within half a tick of arc: r·π/4096 = 7.7 µm at r = 10 mm.
    fn length_round_trip_within_half_a_tick() {
        let spool = TendonSpool::new(0.010, SpoolDirection::WindOnNegative).unwrap();
        for dl in [-0.03, -0.0012, 0.0, 0.004, 0.02] {
            let back = spool.length_change_for_ticks(spool.ticks_for_length_change(dl).unwrap());
            assert!((back - dl).abs() <= 0.010 * PI / 4096.0 + 1e-15, "{dl} -> {back}");
        }
    }

    #[test]
    fn bad_spools_and_lengths_are_refused() {
        assert_eq!(
            TendonSpool::new(0.0, SpoolDirection::WindOnPositive),
            Err(SpoolError::BadRadius(0.0))
        );
        assert!(TendonSpool::new(f64::NAN, SpoolDirection::WindOnPositive).is_err());
        let spool = TendonSpool::new(0.01, SpoolDirection::WindOnPositive).unwrap();
        assert!(matches!(
            spool.ticks_for_length_change(f64::INFINITY),
            Err(SpoolError::BadLength(_))
        ));
    }
}
