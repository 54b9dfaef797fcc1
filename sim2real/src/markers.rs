//! The linkage marker layout the camera tracks (no OpenCV needed to know it): one ArUco marker per linkage,
//! the base ring's first, at the rod's normalized arc lengths s = 0, 0.25, 0.5, 0.75, 1 (docs/hardware.md, "Camera").

/// Number of tracked linkages: the base ring and four disks.
pub const LINKAGE_COUNT: usize = 5;
/// Id of the base ring's marker, whose frame is the measurement frame.
pub const BASE_MARKER_ID: usize = 0;
/// Markers tracked besides the base (linkages 1..5 = the model's markers at s > 0).
pub const TRACKED_MARKERS: usize = LINKAGE_COUNT - 1;
/// Marker side of the thesis prototype (m): five 15 mm markers (thesis §V, experimental setup).
pub const DEFAULT_MARKER_SIDE_M: f64 = 0.015;
