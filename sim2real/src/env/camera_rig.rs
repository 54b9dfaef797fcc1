//! The environment's camera: a frame source (a V4L2 device, or the digital twin of the emulated bus) and
//! the ArUco tracker, giving marker positions in the model frame with a per-marker `seen` mask.
//! Without the `camera` feature (no OpenCV) there is no camera: only `hardware.camera.source = none` opens.

use nalgebra::Vector3;

pub use crate::markers::TRACKED_MARKERS;

use super::info::TrackingStatus;

#[cfg(feature = "camera")]
pub use with_camera::CameraRig;
#[cfg(not(feature = "camera"))]
pub use without_camera::CameraRig;

/// One tracking result in the model frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Tracking {
    /// Marker positions (m) of linkages 1..5; meaningful only where `seen`.
    pub positions_m: [Vector3<f64>; TRACKED_MARKERS],
    /// Whether each marker was seen.
    pub seen: [bool; TRACKED_MARKERS],
    /// The status.
    pub status: TrackingStatus,
}

impl Tracking {
    /// Nothing seen, with `status`.
    pub fn unseen(status: TrackingStatus) -> Self {
        Self {
            positions_m: [Vector3::zeros(); TRACKED_MARKERS],
            seen: [false; TRACKED_MARKERS],
            status,
        }
    }
}

#[cfg(feature = "camera")]
mod with_camera {
    use std::sync::Arc;
    use std::time::Duration;

    use softrod_core::task::CompiledTask;

    use crate::calib::Calibration;
    use crate::camera::aruco::{to_model_frame, FrameStatus, MarkerTracker, TrackerConfig, LINKAGE_COUNT};
    use crate::camera::calibration::CameraIntrinsics;
    use crate::camera::cli::load_tracker_config;
    use crate::camera::source::{Device, DeviceSettings, FrameSource};
    #[cfg(feature = "emulate")]
    use crate::camera::twin_camera::TwinCamera;
    use crate::env::arm::Emulator;
    use crate::env::config::{CameraConfig, CameraSource};
    use crate::env::info::TrackingStatus;

    use super::Tracking;
    use super::TRACKED_MARKERS;

    /// Device capture settings: 1080p at 30 fps (the thesis' Logitech BRIO).
    const DEVICE_SETTINGS: DeviceSettings = DeviceSettings {
        width: 1920,
        height: 1080,
        fps: 30.0,
    };

    enum Feed {
        #[cfg(feature = "emulate")]
        Twin(Box<TwinCamera>),
        Device(Device),
    }

    /// A frame source and the tracker.
    pub struct CameraRig {
        feed: Feed,
        tracker: MarkerTracker,
        max_age: Duration,
    }

    fn cam_err(e: impl std::fmt::Display) -> String {
        format!("camera: {e}")
    }

    impl CameraRig {
        /// The camera of `cfg` for `task`, or `None` without a camera. The synthetic source films the twin of
        /// `emulator` driven through `calibration`.
        pub fn open(
            cfg: &CameraConfig,
            task: &CompiledTask,
            emulator: Option<&Arc<Emulator>>,
            calibration: &Calibration,
        ) -> Result<Option<Self>, String> {
            if task.markers_s.len() != LINKAGE_COUNT || task.first_marker() != 1 {
                return Err(format!(
                "the task's preset has markers at s = {:?}; the tracker expects {LINKAGE_COUNT}, the base ring first",
                task.markers_s
            ));
            }
            let mut tracker_cfg = match &cfg.tracker {
                Some(p) => load_tracker_config(p).map_err(cam_err)?,
                None => TrackerConfig::default(),
            };
            tracker_cfg.marker_side_m = cfg.marker_side_m;
            let intrinsics = match &cfg.intrinsics {
                Some(p) => Some(CameraIntrinsics::load(p).map_err(cam_err)?),
                None => None,
            };
            let max_age = Duration::from_secs_f64(cfg.max_frame_age_s);
            let (feed, intrinsics) = match cfg.source {
                CameraSource::None => return Ok(None),
                CameraSource::Device(index) => {
                    let intr = intrinsics.ok_or("camera: a device needs hardware.camera.intrinsics")?;
                    (
                        Feed::Device(Device::open(index, DEVICE_SETTINGS).map_err(cam_err)?),
                        intr,
                    )
                }
                CameraSource::Synthetic => {
                    let (feed, intr, model_from_base) =
                        twin_feed(cfg, task, emulator, calibration, intrinsics)?;
                    tracker_cfg.model_from_base_marker = model_from_base;
                    (feed, intr)
                }
            };
            let tracker = MarkerTracker::new(intrinsics, tracker_cfg).map_err(cam_err)?;
            Ok(Some(Self {
                feed,
                tracker,
                max_age,
            }))
        }

        /// The twin camera, when filming the emulated arm (tests hide markers or read the truth through it).
        #[cfg(feature = "emulate")]
        pub fn twin_camera_mut(&mut self) -> Option<&mut TwinCamera> {
            match &mut self.feed {
                Feed::Twin(t) => Some(t.as_mut()),
                Feed::Device(_) => None,
            }
        }

        /// Grabs a fresh frame and tracks it. A failed or stale frame is a [`TrackingStatus::FrameError`] with
        /// everything masked (the cause comes back too), never an invented position.
        pub fn track(&mut self) -> (Tracking, Option<String>) {
            let frame = match &mut self.feed {
                #[cfg(feature = "emulate")]
                Feed::Twin(t) => t.latest_frame(self.max_age),
                Feed::Device(d) => d.latest_frame(self.max_age),
            };
            let frame = match frame {
                Ok(f) => f,
                Err(e) => return (Tracking::unseen(TrackingStatus::FrameError), Some(cam_err(e))),
            };
            let tracked = match self.tracker.track(&frame.image) {
                Ok(t) => t,
                Err(e) => return (Tracking::unseen(TrackingStatus::FrameError), Some(cam_err(e))),
            };
            let status = match tracked.status {
                FrameStatus::Ok => TrackingStatus::Ok,
                FrameStatus::NoBase => TrackingStatus::NoBase,
                FrameStatus::Empty => TrackingStatus::Empty,
            };
            let mut out = Tracking::unseen(status);
            for k in 0..TRACKED_MARKERS {
                if let Some(base_from_marker) = &tracked.linkages[k + 1] {
                    let p = to_model_frame(self.tracker.model_from_base(), base_from_marker);
                    out.positions_m[k] = p.translation.vector;
                    out.seen[k] = true;
                }
            }
            (out, None)
        }
    }

    /// The synthetic camera filming the digital twin of `emulator`: the feed, its intrinsics and the base marker's
    /// pose in the model frame.
    #[cfg(feature = "emulate")]
    fn twin_feed(
        cfg: &CameraConfig,
        task: &CompiledTask,
        emulator: Option<&Arc<Emulator>>,
        calibration: &Calibration,
        intrinsics: Option<CameraIntrinsics>,
    ) -> Result<(Feed, CameraIntrinsics, crate::camera::aruco::FrameTransform), String> {
        use crate::camera::synthetic::{RenderOptions, SyntheticCamera};
        use crate::emulated::twin::RodTwin;
        let emu = emulator.ok_or("camera: the synthetic source needs the emulated bus")?;
        let options = RenderOptions {
            noise_sigma: cfg.noise_sigma,
            ..RenderOptions::default()
        };
        let camera = match intrinsics {
            Some(i) => SyntheticCamera::new(i, options, 0),
            None => SyntheticCamera::brio_like(options, 0),
        }
        .map_err(cam_err)?;
        let intr = camera.intrinsics().clone();
        let n = &task.nominal;
        let twin = RodTwin::new(
            (*n.plant).clone(),
            n.gravity,
            &task.markers_s,
            task.config.tension_max_n,
        )
        .map_err(cam_err)?;
        let mut tc = TwinCamera::new(
            Arc::clone(emu),
            calibration.clone(),
            twin,
            camera,
            cfg.marker_side_m,
        )
        .map_err(cam_err)?;
        for &id in &cfg.hidden_markers {
            tc.hide_marker(id);
        }
        let model_from_base = tc.model_from_base_marker();
        Ok((Feed::Twin(Box::new(tc)), intr, model_from_base))
    }

    #[cfg(not(feature = "emulate"))]
    fn twin_feed(
        _cfg: &CameraConfig,
        _task: &CompiledTask,
        _emulator: Option<&Arc<Emulator>>,
        _calibration: &Calibration,
        _intrinsics: Option<CameraIntrinsics>,
    ) -> Result<(Feed, CameraIntrinsics, crate::camera::aruco::FrameTransform), String> {
        Err("camera: the synthetic source films the emulated arm; this build has no `emulate` feature".into())
    }
}

#[cfg(not(feature = "camera"))]
mod without_camera {
    use std::sync::Arc;

    use softrod_core::task::CompiledTask;

    use super::Tracking;
    use crate::calib::Calibration;
    use crate::env::arm::Emulator;
    use crate::env::config::{CameraConfig, CameraSource};

    /// Built without the `camera` feature: there is no camera, and this type has no values.
    pub enum CameraRig {}

    impl CameraRig {
        /// `None` for `source = none`; any other source is an error naming the missing feature.
        pub fn open(
            cfg: &CameraConfig,
            _task: &CompiledTask,
            _emulator: Option<&Arc<Emulator>>,
            _calibration: &Calibration,
        ) -> Result<Option<Self>, String> {
            match cfg.source {
                CameraSource::None => Ok(None),
                _ => Err("hardware.camera.source: this softrod-real was built without the `camera` feature (OpenCV); only `none` is available".into()),
            }
        }

        /// Never called: there is no value.
        pub fn track(&mut self) -> (Tracking, Option<String>) {
            match *self {}
        }
    }
}
