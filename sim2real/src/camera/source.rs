//! Where frames come from: a V4L2 camera, a video file, or image files. One small trait for all.
//!
//! A live camera is read by a background thread that keeps only the newest frame, so
//! [`FrameSource::latest_frame`] can refuse a frame older than the caller allows (lerobot's
//! `read_latest(max_age_ms)`) instead of handing over a stale one.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc, Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use opencv::core::{Mat, MatTraitConst};
use opencv::prelude::{VideoCaptureTrait, VideoCaptureTraitConst};
use opencv::{imgcodecs, imgproc, videoio};

use super::error::{CameraError, CameraResult, OpenCvContext};

/// One image and when it was captured (or read, for files).
#[derive(Debug)]
pub struct Frame {
    /// The image (8-bit grey or BGR).
    pub image: Mat,
    /// When the frame arrived.
    pub captured_at: Instant,
    /// 0-based position of the frame in its source.
    pub index: u64,
}

impl Frame {
    /// Time since capture.
    pub fn age(&self) -> Duration {
        self.captured_at.elapsed()
    }
}

/// A source of frames.
pub trait FrameSource {
    /// The next frame in order; [`CameraError::EndOfStream`] when a finite source runs out.
    fn next_frame(&mut self) -> CameraResult<Frame>;
    /// The newest frame if it is no older than `max_age`; otherwise [`CameraError::StaleFrame`].
    /// Finite sources (files) have no notion of "newest" and return their next frame, fresh by construction.
    fn latest_frame(&mut self, max_age: Duration) -> CameraResult<Frame>;
    /// A short human-readable name (path or device) for messages.
    fn name(&self) -> String;
}

/// Converts a BGR/BGRA/grey 8-bit image to one grey channel (a copy for grey input).
pub fn to_gray(image: &Mat) -> CameraResult<Mat> {
    if image.empty() {
        return Err(CameraError::InvalidInput("image is empty".into()));
    }
    let code = match image.channels() {
        1 => return image.try_clone().ctx("copying a grey image"),
        3 => imgproc::COLOR_BGR2GRAY,
        4 => imgproc::COLOR_BGRA2GRAY,
        n => {
            return Err(CameraError::InvalidInput(format!(
                "image has {n} channels; expected 1, 3 or 4"
            )))
        }
    };
    let mut gray = Mat::default();
    imgproc::cvt_color_def(image, &mut gray, code).ctx("converting to grey")?;
    Ok(gray)
}

/// Image file extensions [`ImageFiles`] picks up in a directory (case-insensitive).
pub const IMAGE_EXTENSIONS: [&str; 9] = ["png", "jpg", "jpeg", "bmp", "tif", "tiff", "pgm", "ppm", "webp"];

/// Reads one image file, with a clear error if it is missing or not decodable.
pub fn read_image(path: &Path) -> CameraResult<Mat> {
    if !path.is_file() {
        return Err(CameraError::ImageUnreadable {
            path: path.into(),
            reason: "no such file".into(),
        });
    }
    let s = path.to_str().ok_or_else(|| CameraError::ImageUnreadable {
        path: path.into(),
        reason: "path is not UTF-8".into(),
    })?;
    let image = imgcodecs::imread(s, imgcodecs::IMREAD_UNCHANGED).ctx("reading an image")?;
    if image.empty() {
        return Err(CameraError::ImageUnreadable {
            path: path.into(),
            reason: "not a decodable image (corrupt or unsupported format)".into(),
        });
    }
    Ok(image)
}

/// Frames from an image file, or from every image in a directory sorted by file name.
#[derive(Debug)]
pub struct ImageFiles {
    paths: Vec<PathBuf>,
    next: usize,
    origin: PathBuf,
}

impl ImageFiles {
    /// Opens a file or a directory; a directory without images is an error.
    pub fn open(path: &Path) -> CameraResult<Self> {
        let paths = if path.is_dir() {
            let entries = std::fs::read_dir(path).map_err(|source| CameraError::Io {
                path: path.into(),
                source,
            })?;
            let mut paths: Vec<PathBuf> = entries
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| {
                    p.is_file()
                        && p.extension()
                            .and_then(|e| e.to_str())
                            .is_some_and(|e| IMAGE_EXTENSIONS.contains(&e.to_ascii_lowercase().as_str()))
                })
                .collect();
            paths.sort();
            if paths.is_empty() {
                return Err(CameraError::ImageUnreadable {
                    path: path.into(),
                    reason: format!("directory holds no images ({})", IMAGE_EXTENSIONS.join(", ")),
                });
            }
            paths
        } else if path.is_file() {
            vec![path.to_path_buf()]
        } else {
            return Err(CameraError::ImageUnreadable {
                path: path.into(),
                reason: "no such file or directory".into(),
            });
        };
        Ok(Self {
            paths,
            next: 0,
            origin: path.into(),
        })
    }

    /// The files, in the order they are read.
    pub fn paths(&self) -> &[PathBuf] {
        &self.paths
    }
}

impl FrameSource for ImageFiles {
    fn next_frame(&mut self) -> CameraResult<Frame> {
        let path = self
            .paths
            .get(self.next)
            .ok_or_else(|| CameraError::EndOfStream {
                source_name: self.name(),
            })?;
        let image = read_image(path)?;
        self.next += 1;
        Ok(Frame {
            image,
            captured_at: Instant::now(),
            index: self.next as u64 - 1,
        })
    }

    fn latest_frame(&mut self, _max_age: Duration) -> CameraResult<Frame> {
        self.next_frame()
    }

    fn name(&self) -> String {
        self.origin.display().to_string()
    }
}

/// Frames from a video file (any container/codec the system OpenCV's backends decode).
pub struct VideoFile {
    capture: videoio::VideoCapture,
    path: PathBuf,
    next: u64,
    /// The first frame, decoded by `open` to prove the file is a video.
    first: Option<Mat>,
}

impl VideoFile {
    /// Opens a video file; a missing or undecodable file is an error naming it.
    pub fn open(path: &Path) -> CameraResult<Self> {
        let unreadable = |reason: &str| CameraError::VideoUnreadable {
            path: path.into(),
            reason: reason.into(),
        };
        if !path.is_file() {
            return Err(unreadable("no such file"));
        }
        let s = path.to_str().ok_or_else(|| unreadable("path is not UTF-8"))?;
        let mut capture = videoio::VideoCapture::from_file(s, videoio::CAP_ANY).ctx("opening a video")?;
        if !capture.is_opened().ctx("opening a video")? {
            return Err(unreadable(
                "no OpenCV backend could open it (corrupt or unsupported format)",
            ));
        }
        // Some backends "open" any file; decoding the first frame is the real test.
        let mut first = Mat::default();
        let ok = capture.read(&mut first).unwrap_or(false);
        if !ok || first.empty() {
            return Err(unreadable(
                "no decodable frame (corrupt, empty or unsupported format)",
            ));
        }
        Ok(Self {
            capture,
            path: path.into(),
            next: 0,
            first: Some(first),
        })
    }

    /// Frames per second the file declares (0 if unknown).
    pub fn fps(&self) -> f64 {
        self.capture.get(videoio::CAP_PROP_FPS).unwrap_or(0.0)
    }
}

impl FrameSource for VideoFile {
    fn next_frame(&mut self) -> CameraResult<Frame> {
        let image = match self.first.take() {
            Some(first) => first,
            None => {
                let mut image = Mat::default();
                let ok = self.capture.read(&mut image).ctx("reading a video frame")?;
                if !ok || image.empty() {
                    return Err(CameraError::EndOfStream {
                        source_name: self.name(),
                    });
                }
                image
            }
        };
        self.next += 1;
        Ok(Frame {
            image,
            captured_at: Instant::now(),
            index: self.next - 1,
        })
    }

    fn latest_frame(&mut self, _max_age: Duration) -> CameraResult<Frame> {
        self.next_frame()
    }

    fn name(&self) -> String {
        self.path.display().to_string()
    }
}

/// How long [`Device::next_frame`] waits for a new frame before calling the device unavailable.
pub const DEVICE_FRAME_TIMEOUT: Duration = Duration::from_secs(2);

/// The newest frame of a live device and whether the reader thread has stopped (with why).
#[derive(Default)]
struct Latest {
    frame: Option<(Mat, Instant, u64)>,
    stopped: Option<String>,
}

/// A live V4L2 camera (`/dev/video<index>`), read continuously by a background thread that keeps only the
/// newest frame. The thread stops when the `Device` is dropped.
pub struct Device {
    index: i32,
    shared: Arc<(Mutex<Latest>, Condvar)>,
    stop: Arc<AtomicBool>,
    reader: Option<JoinHandle<()>>,
    last_returned: Option<u64>,
}

/// Requested capture settings for a [`Device`] (0 = leave the driver's default).
#[derive(Clone, Copy, Debug, Default)]
pub struct DeviceSettings {
    /// Frame width (px).
    pub width: u32,
    /// Frame height (px).
    pub height: u32,
    /// Frame rate (Hz).
    pub fps: f64,
}

impl Device {
    /// Opens `/dev/video<index>` through V4L2 and starts reading. A missing device is an error naming it.
    pub fn open(index: i32, settings: DeviceSettings) -> CameraResult<Self> {
        let unavailable = |reason: String| CameraError::DeviceUnavailable { index, reason };
        if index < 0 {
            return Err(unavailable("the device index must be ≥ 0".into()));
        }
        let shared = Arc::new((Mutex::new(Latest::default()), Condvar::new()));
        let stop = Arc::new(AtomicBool::new(false));
        let (opened_tx, opened_rx) = mpsc::channel::<Result<(), String>>();
        let (thread_shared, thread_stop) = (shared.clone(), stop.clone());
        let reader = std::thread::Builder::new()
            .name(format!("camera-{index}"))
            .spawn(move || read_device(index, settings, opened_tx, thread_shared, thread_stop))
            .map_err(|e| unavailable(format!("cannot start the reader thread: {e}")))?;
        match opened_rx.recv() {
            Ok(Ok(())) => Ok(Self {
                index,
                shared,
                stop,
                reader: Some(reader),
                last_returned: None,
            }),
            Ok(Err(reason)) => {
                let _ = reader.join();
                Err(unavailable(reason))
            }
            Err(_) => Err(unavailable(
                "the reader thread ended before opening the device".into(),
            )),
        }
    }

    fn wait_for(&self, newer_than: Option<u64>, timeout: Duration) -> CameraResult<Frame> {
        let (lock, cvar) = &*self.shared;
        let deadline = Instant::now() + timeout;
        let mut latest = lock.lock().unwrap_or_else(|p| p.into_inner());
        loop {
            if let Some((image, at, seq)) = &latest.frame {
                if newer_than.is_none_or(|n| *seq > n) {
                    let image = image.try_clone().ctx("copying a frame")?;
                    return Ok(Frame {
                        image,
                        captured_at: *at,
                        index: *seq,
                    });
                }
            }
            if let Some(reason) = &latest.stopped {
                return Err(CameraError::DeviceUnavailable {
                    index: self.index,
                    reason: reason.clone(),
                });
            }
            let now = Instant::now();
            if now >= deadline {
                return Err(CameraError::DeviceUnavailable {
                    index: self.index,
                    reason: format!("no new frame within {timeout:?}"),
                });
            }
            latest = cvar
                .wait_timeout(latest, deadline - now)
                .unwrap_or_else(|p| p.into_inner())
                .0;
        }
    }
}

fn read_device(
    index: i32,
    settings: DeviceSettings,
    opened: mpsc::Sender<Result<(), String>>,
    shared: Arc<(Mutex<Latest>, Condvar)>,
    stop: Arc<AtomicBool>,
) {
    let open = || -> Result<videoio::VideoCapture, String> {
        let mut cap = videoio::VideoCapture::new(index, videoio::CAP_V4L2).map_err(|e| e.to_string())?;
        if !cap.is_opened().map_err(|e| e.to_string())? {
            return Err(format!(
                "/dev/video{index} cannot be opened (missing, busy, or not a capture device)"
            ));
        }
        // Best effort: the driver may refuse a property; the frames then show what it chose.
        if settings.width > 0 {
            let _ = cap.set(videoio::CAP_PROP_FRAME_WIDTH, settings.width as f64);
        }
        if settings.height > 0 {
            let _ = cap.set(videoio::CAP_PROP_FRAME_HEIGHT, settings.height as f64);
        }
        if settings.fps > 0.0 {
            let _ = cap.set(videoio::CAP_PROP_FPS, settings.fps);
        }
        let _ = cap.set(videoio::CAP_PROP_BUFFERSIZE, 1.0);
        Ok(cap)
    };
    let mut cap = match open() {
        Ok(cap) => {
            let _ = opened.send(Ok(()));
            cap
        }
        Err(e) => {
            let _ = opened.send(Err(e));
            return;
        }
    };
    let (lock, cvar) = &*shared;
    let mut seq = 0u64;
    while !stop.load(Ordering::Relaxed) {
        let mut image = Mat::default();
        let stopped = match cap.read(&mut image) {
            Ok(true) if !image.empty() => None,
            Ok(_) => Some("the device returned no frame (unplugged?)".to_string()),
            Err(e) => Some(format!("reading failed: {e}")),
        };
        let mut latest = lock.lock().unwrap_or_else(|p| p.into_inner());
        match stopped {
            None => latest.frame = Some((image, Instant::now(), seq)),
            Some(reason) => {
                latest.stopped = Some(reason);
                cvar.notify_all();
                return;
            }
        }
        seq += 1;
        cvar.notify_all();
    }
}

impl FrameSource for Device {
    fn next_frame(&mut self) -> CameraResult<Frame> {
        let frame = self.wait_for(self.last_returned, DEVICE_FRAME_TIMEOUT)?;
        self.last_returned = Some(frame.index);
        Ok(frame)
    }

    fn latest_frame(&mut self, max_age: Duration) -> CameraResult<Frame> {
        let frame = fresh(self.wait_for(None, DEVICE_FRAME_TIMEOUT)?, max_age, &self.name())?;
        self.last_returned = Some(frame.index);
        Ok(frame)
    }

    fn name(&self) -> String {
        format!("/dev/video{}", self.index)
    }
}

/// The frame if it is no older than `max_age`, else [`CameraError::StaleFrame`].
pub fn fresh(frame: Frame, max_age: Duration, source_name: &str) -> CameraResult<Frame> {
    let age = frame.age();
    if age > max_age {
        return Err(CameraError::StaleFrame {
            source_name: source_name.into(),
            age,
            max_age,
        });
    }
    Ok(frame)
}

impl Drop for Device {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(reader) = self.reader.take() {
            let _ = reader.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test] // A frame captured 50 ms ago passes a 100 ms limit and is refused under a 10 ms one, with both ages named.
    fn stale_frames_are_refused() {
        let old = || Frame {
            image: Mat::default(),
            captured_at: Instant::now() - Duration::from_millis(50),
            index: 3,
        };
        assert_eq!(fresh(old(), Duration::from_millis(100), "cam").unwrap().index, 3);
        let e = fresh(old(), Duration::from_millis(10), "cam").unwrap_err();
        assert!(matches!(e, CameraError::StaleFrame { .. }), "{e}");
        assert!(e.to_string().contains("10ms"), "{e}");
    }

    #[test] // A device index with no /dev/video node is refused with the device named, not a panic.
    fn missing_device_is_a_clear_error() {
        let e = Device::open(97, DeviceSettings::default())
            .err()
            .expect("no /dev/video97 on a test machine");
        let msg = e.to_string();
        assert!(
            matches!(e, CameraError::DeviceUnavailable { index: 97, .. }),
            "{msg}"
        );
        assert!(msg.contains("97"), "{msg}");
    }

    #[test] // A file that is not an image, and a path that does not exist, are refused with the path named.
    fn unreadable_image_is_a_clear_error() {
        let dir = std::env::temp_dir().join(format!("softrod-src-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let junk = dir.join("junk.png");
        std::fs::write(&junk, b"this is not a PNG").unwrap();
        let e = read_image(&junk).unwrap_err().to_string();
        assert!(
            e.contains("junk.png") && e.contains("not a decodable image"),
            "{e}"
        );
        let e = ImageFiles::open(&dir.join("absent.png")).unwrap_err().to_string();
        assert!(e.contains("absent.png") && e.contains("no such"), "{e}");
        let e = VideoFile::open(&junk).err().unwrap().to_string();
        assert!(e.contains("junk.png"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
