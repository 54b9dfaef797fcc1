//! The real-only info fields, appended after the simulated task's info layout (whose offsets are unchanged,
//! so code that reads sim info reads real info the same way).

use softrod_core::env::NamedSlice;

/// Tracking status codes in `real_tracking_status`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TrackingStatus {
    /// The base marker was seen: linkage positions are valid where `real_markers_seen` is 1.
    Ok = 0,
    /// Markers were seen but not the base marker: nothing is reported.
    NoBase = 1,
    /// No marker at all in the frame.
    Empty = 2,
    /// No camera configured.
    NoCamera = 3,
    /// The camera failed to deliver a (fresh) frame this step.
    FrameError = 4,
}

/// Offsets of the real-only fields in the info array.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RealInfoOffsets {
    /// Tendon free-length changes commanded (from the model's plant), m, per tendon.
    pub length_goal_m: usize,
    /// Tendon free-length changes measured by the encoders, m, per tendon.
    pub length_encoder_m: usize,
    /// Goal ticks written, per motor.
    pub goal_ticks: usize,
    /// Present currents, A, per motor.
    pub current_a: usize,
    /// Tracked marker positions (model frame, m), 3 per marker at s > 0; 0 where not seen.
    pub markers_tracked: usize,
    /// 1 where the marker was seen in the last tracked frame.
    pub markers_seen: usize,
    /// [`TrackingStatus`] code.
    pub tracking_status: usize,
    /// Steps since the frame the tracked fields come from.
    pub tracking_age_steps: usize,
    /// Mean distance (mm) between the tracked markers that were seen and the model's plant markers.
    pub tracking_error_mm: usize,
    /// Wall time (s) a step ran over its control period (0 when on time).
    pub overrun_s: usize,
    /// Length of the whole info array.
    pub size: usize,
}

impl RealInfoOffsets {
    /// Appends the real fields to `slices` (the sim info of `sim_size` entries) for `np` tendons/motors and
    /// `nm` markers.
    pub fn append(slices: &mut Vec<NamedSlice>, sim_size: usize, np: usize, nm: usize) -> Self {
        let mut next = sim_size;
        let mut add = |name: &str, len: usize, unit: &str, doc: &str| {
            let start = next;
            slices.push(NamedSlice {
                name: name.into(),
                start,
                len,
                unit: unit.into(),
                doc: doc.into(),
            });
            next += len;
            start
        };
        let length_goal_m = add(
            "real_tendon_length_goal_m",
            np,
            "m",
            "tendon free-length change commanded from the model's plant (quadrature length − straight length)",
        );
        let length_encoder_m = add(
            "real_tendon_length_encoder_m",
            np,
            "m",
            "tendon free-length change from the zero calibration, measured by the encoders",
        );
        let goal_ticks = add(
            "real_goal_ticks",
            np,
            "tick",
            "goal positions written to the motors",
        );
        let current_a = add("real_current_a", np, "A", "present motor currents");
        let markers_tracked = add(
            "real_markers_tracked",
            3 * nm,
            "m",
            "camera-tracked marker positions in the model frame (x, y, z per marker at s > 0); 0 where not seen",
        );
        let markers_seen = add("real_markers_seen", nm, "bool", "1 where the marker was seen");
        let tracking_status = add(
            "real_tracking_status",
            1,
            "-",
            "0 ok, 1 base marker not seen, 2 no marker, 3 no camera, 4 frame error",
        );
        let tracking_age_steps = add(
            "real_tracking_age_steps",
            1,
            "-",
            "control steps since the tracked frame",
        );
        let tracking_error_mm = add(
            "real_tracking_error_mm",
            1,
            "mm",
            "mean 3D distance of the seen tracked markers from the model's plant markers (0 if none seen)",
        );
        let overrun_s = add(
            "real_overrun_s",
            1,
            "s",
            "wall time the step ran over its control period",
        );
        Self {
            length_goal_m,
            length_encoder_m,
            goal_ticks,
            current_a,
            markers_tracked,
            markers_seen,
            tracking_status,
            tracking_age_steps,
            tracking_error_mm,
            overrun_s,
            size: next,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test] // 3 tendons, 4 markers: 3·4 + 12 + 4 + 4 scalars = 32 entries after the sim's, contiguous.
    fn appended_slices_are_contiguous() {
        let mut s = Vec::new();
        let o = RealInfoOffsets::append(&mut s, 10, 3, 4);
        assert_eq!(o.length_goal_m, 10);
        assert_eq!(o.size, 10 + 32);
        for w in s.windows(2) {
            assert_eq!(w[0].start + w[0].len, w[1].start);
        }
    }
}
