//! The ArUco camera: frame sources, calibration, marker tracking, temporal averaging and a synthetic camera.
//!
//! Pipeline: a [`source::FrameSource`] gives images; [`aruco::MarkerTracker`] detects DICT_4X4_50 markers and
//! estimates each pose by solvePnP (IPPE_SQUARE) with the [`calibration::CameraIntrinsics`]; linkage poses are
//! expressed in the base marker's frame; [`averaging::WindowAverager`] averages them over a time window.
//! [`synthetic::SyntheticCamera`] renders markers and checkerboards at known poses so that all of this is
//! tested on the real OpenCV code paths. Lost markers are `None`, never invented.
//!
//! Built on the system OpenCV 4.6 with contrib (`opencv::aruco`; OpenCV ≥ 4.7 moved ArUco into `objdetect`).

pub mod aruco;
pub mod averaging;
pub mod calibration;
pub mod cli;
pub mod edge_refine;
pub mod error;
pub mod geometry;
pub mod source;
pub mod synthetic;
#[cfg(feature = "emulate")]
pub mod twin_camera;

pub use aruco::{FrameStatus, MarkerDetection, MarkerTracker, TrackedFrame, TrackerConfig, LINKAGE_COUNT};
pub use averaging::{AveragedFrame, AveragedPose, WindowAverager};
pub use calibration::{CalibrationReport, CameraIntrinsics, Checkerboard};
pub use error::{CameraError, CameraResult};
pub use source::{Device, Frame, FrameSource, ImageFiles, VideoFile};
pub use synthetic::{MarkerPlacement, RenderOptions, SyntheticCamera};
