//! The one error type of the camera module: each variant names the layer that failed and the cause.

use std::path::PathBuf;
use std::time::Duration;

/// What went wrong in the camera pipeline (frame source, calibration, tracking, rendering).
#[derive(Debug, thiserror::Error)]
pub enum CameraError {
    /// An OpenCV call failed; `context` says which step called it.
    #[error("OpenCV failed while {context}: {source}")]
    OpenCv {
        /// The step that called OpenCV (e.g. "detecting markers").
        context: String,
        /// OpenCV's own error.
        source: opencv::Error,
    },
    /// A file could not be read or written.
    #[error("cannot access {path}: {source}")]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// An image file exists (or was named) but could not be decoded.
    #[error("cannot read image {path}: {reason}")]
    ImageUnreadable {
        /// The image file.
        path: PathBuf,
        /// Why (missing, not an image, corrupt).
        reason: String,
    },
    /// A camera device could not be opened or stopped delivering frames.
    #[error("camera device {index} is unavailable: {reason}")]
    DeviceUnavailable {
        /// The V4L2 device index (`/dev/video<index>`).
        index: i32,
        /// Why.
        reason: String,
    },
    /// A video file could not be opened.
    #[error("cannot open video {path}: {reason}")]
    VideoUnreadable {
        /// The video file.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// The source has no more frames (end of a video or of an image list).
    #[error("no more frames in {source_name}")]
    EndOfStream {
        /// The source that ran out.
        source_name: String,
    },
    /// The newest frame is older than the caller allows: stale frames are refused, never returned.
    #[error("newest frame from {source_name} is {age:?} old, older than the allowed {max_age:?}")]
    StaleFrame {
        /// The source.
        source_name: String,
        /// Age of the newest frame.
        age: Duration,
        /// The caller's limit.
        max_age: Duration,
    },
    /// A calibration file is corrupt or its values are not a valid camera model.
    #[error("invalid camera calibration{}: {reason}", path.as_ref().map(|p| format!(" in {}", p.display())).unwrap_or_default())]
    InvalidCalibration {
        /// The file, when it came from one.
        path: Option<PathBuf>,
        /// What is wrong with it.
        reason: String,
    },
    /// A checkerboard calibration could not be computed.
    #[error("checkerboard calibration failed: {reason}")]
    CalibrationFailed {
        /// Why (too few usable views, no corners found...).
        reason: String,
    },
    /// An argument is out of its valid range; the message names it.
    #[error("invalid input: {0}")]
    InvalidInput(String),
}

/// Result with [`CameraError`].
pub type CameraResult<T> = Result<T, CameraError>;

/// Adds the calling step to an OpenCV error: `opencv_call().ctx("detecting markers")?`.
pub(crate) trait OpenCvContext<T> {
    /// Wraps the error in [`CameraError::OpenCv`] with `context`.
    fn ctx(self, context: &str) -> CameraResult<T>;
}

impl<T> OpenCvContext<T> for opencv::Result<T> {
    fn ctx(self, context: &str) -> CameraResult<T> {
        self.map_err(|source| CameraError::OpenCv {
            context: context.to_string(),
            source,
        })
    }
}
