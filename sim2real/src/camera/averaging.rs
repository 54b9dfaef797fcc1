//! Temporal averaging of linkage poses over a sliding time window (thesis: 1 s at 10 Hz), per marker.
//!
//! Positions are averaged arithmetically; orientations by the quaternion (chordal L2) mean of Markley et al.,
//! "Averaging Quaternions", J. Guidance 30(4), 2007: the unit eigenvector of the largest eigenvalue of Σ q qᵀ,
//! which is sign-invariant (q and −q are the same rotation).

use std::collections::VecDeque;

use nalgebra::{Isometry3, Matrix4, Quaternion, UnitQuaternion, Vector3, Vector4};

use super::aruco::{TrackedFrame, LINKAGE_COUNT};
use super::error::{CameraError, CameraResult};

/// Thesis averaging window (s): "poses were recorded for one second and temporally averaged".
pub const THESIS_WINDOW_S: f64 = 1.0;
/// Thesis camera rate (Hz).
pub const THESIS_RATE_HZ: f64 = 10.0;

/// The averaged pose of one linkage over a window.
#[derive(Clone, Debug, PartialEq)]
pub struct AveragedPose {
    /// Mean position (m).
    pub position_m: Vector3<f64>,
    /// Quaternion mean orientation.
    pub orientation: UnitQuaternion<f64>,
    /// Number of frames in the window in which the marker was seen (with the base).
    pub seen: usize,
    /// RMS distance of the samples from the mean position (m); 0 for one sample.
    pub position_rms_spread_m: f64,
}

impl AveragedPose {
    /// The mean as a pose.
    pub fn pose(&self) -> Isometry3<f64> {
        Isometry3::from_parts(self.position_m.into(), self.orientation)
    }
}

/// The averages of all linkages over the current window.
#[derive(Clone, Debug, PartialEq)]
pub struct AveragedFrame {
    /// Frames in the window (with or without a base).
    pub frames: usize,
    /// Frames in the window in which the base was seen.
    pub frames_with_base: usize,
    /// Per linkage, `None` if it was seen in no frame of the window.
    pub linkages: [Option<AveragedPose>; LINKAGE_COUNT],
}

impl AveragedFrame {
    /// Linkage ids seen in no frame of the window.
    pub fn missing_ids(&self) -> Vec<usize> {
        (0..LINKAGE_COUNT)
            .filter(|&k| self.linkages[k].is_none())
            .collect()
    }
}

/// A sliding window of tracked frames, keyed by capture time.
#[derive(Clone, Debug)]
pub struct WindowAverager {
    window_s: f64,
    frames: VecDeque<(f64, [Option<Isometry3<f64>>; LINKAGE_COUNT])>,
}

impl WindowAverager {
    /// A window of `window_s` seconds: a frame at time t is kept while t > t_newest − window_s.
    pub fn new(window_s: f64) -> CameraResult<Self> {
        if !(window_s.is_finite() && window_s > 0.0) {
            return Err(CameraError::InvalidInput(format!(
                "averaging window {window_s} s must be positive"
            )));
        }
        Ok(Self {
            window_s,
            frames: VecDeque::new(),
        })
    }

    /// Adds a frame captured at `time_s` (non-decreasing), dropping frames that left the window.
    pub fn push(&mut self, time_s: f64, frame: &TrackedFrame) -> CameraResult<()> {
        /// Slack for times built as k / rate: ten 0.1 s frames fit a 1 s window despite rounding.
        const WINDOW_SLACK_S: f64 = 1e-9;
        if !time_s.is_finite() {
            return Err(CameraError::InvalidInput(format!(
                "frame time {time_s} s is not finite"
            )));
        }
        if let Some((last, _)) = self.frames.back() {
            if time_s < *last {
                return Err(CameraError::InvalidInput(format!(
                    "frame time {time_s} s is earlier than the previous {last} s"
                )));
            }
        }
        self.frames.push_back((time_s, frame.linkages));
        while self
            .frames
            .front()
            .is_some_and(|(t, _)| time_s - t >= self.window_s - WINDOW_SLACK_S)
        {
            self.frames.pop_front();
        }
        Ok(())
    }

    /// Forgets every frame.
    pub fn clear(&mut self) {
        self.frames.clear();
    }

    /// Frames currently in the window.
    pub fn len(&self) -> usize {
        self.frames.len()
    }

    /// Whether the window holds no frame.
    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }

    /// The per-linkage averages over the window.
    pub fn average(&self) -> AveragedFrame {
        let mut linkages: [Option<AveragedPose>; LINKAGE_COUNT] = Default::default();
        for (k, slot) in linkages.iter_mut().enumerate() {
            let poses: Vec<&Isometry3<f64>> = self.frames.iter().filter_map(|(_, l)| l[k].as_ref()).collect();
            *slot = average_poses(&poses);
        }
        let frames_with_base = self.frames.iter().filter(|(_, l)| l[0].is_some()).count();
        AveragedFrame {
            frames: self.frames.len(),
            frames_with_base,
            linkages,
        }
    }
}

/// Mean position and quaternion-mean orientation of a set of poses; `None` for an empty set.
pub fn average_poses(poses: &[&Isometry3<f64>]) -> Option<AveragedPose> {
    let n = poses.len();
    if n == 0 {
        return None;
    }
    let mean = poses.iter().map(|p| p.translation.vector).sum::<Vector3<f64>>() / n as f64;
    let spread = (poses
        .iter()
        .map(|p| (p.translation.vector - mean).norm_squared())
        .sum::<f64>()
        / n as f64)
        .sqrt();
    let quats: Vec<UnitQuaternion<f64>> = poses.iter().map(|p| p.rotation).collect();
    Some(AveragedPose {
        position_m: mean,
        orientation: quaternion_mean(&quats),
        seen: n,
        position_rms_spread_m: spread,
    })
}

/// Markley's quaternion mean (see the module docs); the sign is chosen to agree with the first sample.
pub fn quaternion_mean(quats: &[UnitQuaternion<f64>]) -> UnitQuaternion<f64> {
    let Some(first) = quats.first() else {
        return UnitQuaternion::identity();
    };
    let m: Matrix4<f64> = quats.iter().map(|q| q.coords * q.coords.transpose()).sum();
    let eig = m.symmetric_eigen();
    let (imax, _) = eig
        .eigenvalues
        .iter()
        .enumerate()
        .fold((0, f64::MIN), |b, (i, &v)| if v > b.1 { (i, v) } else { b });
    let mut v: Vector4<f64> = eig.eigenvectors.column(imax).into_owned();
    if v.dot(&first.coords) < 0.0 {
        v = -v;
    }
    UnitQuaternion::from_quaternion(Quaternion::from(v))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::aruco::FrameStatus;
    use approx::assert_relative_eq;

    fn frame_with(k: usize, pose: Isometry3<f64>) -> TrackedFrame {
        let mut linkages = [None; LINKAGE_COUNT];
        linkages[0] = Some(Isometry3::identity());
        linkages[k] = Some(pose);
        TrackedFrame {
            detections: vec![],
            linkages,
            status: FrameStatus::Ok,
            foreign_ids: vec![],
            duplicate_ids: vec![],
        }
    }

    #[test] // Rotations of ±0.2 rad about z average to the identity, even when one sample is stored as −q.
    fn quaternion_mean_is_sign_invariant() {
        let a = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.2);
        let b = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), -0.2);
        let b_flipped = UnitQuaternion::new_unchecked(-b.into_inner());
        let m = quaternion_mean(&[a, b_flipped]);
        assert_relative_eq!(m.angle(), 0.0, epsilon = 1e-12);
    }

    #[test] // 1 s window at 10 Hz keeps 10 frames (i = 5..=14); marker 3, seen when i % 3 == 0, is seen in
            // i = 6, 9, 12 and averages to x = 0.01 · (6 + 9 + 12) / 3 = 0.09 m (exact sums of three doubles: 1e-15).
    fn window_keeps_one_second_and_counts() {
        let mut avg = WindowAverager::new(THESIS_WINDOW_S).unwrap();
        for i in 0..15 {
            let t = i as f64 / THESIS_RATE_HZ;
            let mut f = frame_with(3, Isometry3::translation(0.01 * i as f64, 0.0, 0.0));
            if i % 3 != 0 {
                f.linkages[3] = None;
            }
            avg.push(t, &f).unwrap();
        }
        let a = avg.average();
        assert_eq!(a.frames, 10);
        let m3 = a.linkages[3].as_ref().unwrap();
        assert_eq!(m3.seen, 3);
        assert_relative_eq!(m3.position_m.x, 0.09, epsilon = 1e-15);
        assert_eq!(a.missing_ids(), vec![1, 2, 4]);
        assert!(avg.push(0.0, &frame_with(1, Isometry3::identity())).is_err());
    }
}
