//! The `calibrate-camera` and `track` subcommands of `softrod-real`: clap argument structs and their `run_*`
//! functions (the binary parses and calls these, writing to stdout).

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use nalgebra::Isometry3;
use serde::Serialize;

use super::aruco::{FrameStatus, MarkerTracker, TrackerConfig, LINKAGE_COUNT};
use super::averaging::{AveragedFrame, WindowAverager};
use super::calibration::{calibrate_from_path, CalibrationReport, CameraIntrinsics, Checkerboard};
use super::error::{CameraError, CameraResult};
use super::geometry::rvec_tvec_from_pose;
use super::source::{Device, DeviceSettings, FrameSource, ImageFiles, VideoFile};

/// Calibrate the camera from checkerboard images; prints the RMS reprojection error and fx, fy, cx, cy.
#[derive(clap::Args, Debug, Clone)]
pub struct CalibrateCameraArgs {
    /// A directory of checkerboard images (sorted by name), or one image.
    #[arg(long, value_name = "DIR")]
    pub images: PathBuf,
    /// Inner corners of the board, per row x per column (squares − 1 each way), e.g. 9x6.
    #[arg(long, value_name = "COLSxROWS")]
    pub board: String,
    /// Side of one square (mm).
    #[arg(long, value_name = "MM")]
    pub square_mm: f64,
    /// Where to write the calibration JSON.
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
}

/// Runs `calibrate-camera`: calibrates, writes `--out`, prints a summary to `out`.
pub fn run_calibrate_camera(
    args: &CalibrateCameraArgs,
    out: &mut impl Write,
) -> CameraResult<CalibrationReport> {
    let board = Checkerboard::parse(&args.board, args.square_mm)?;
    let report = calibrate_from_path(&args.images, &board)?;
    report.intrinsics.save(&args.out)?;
    let c = &report.intrinsics;
    let io = |source| CameraError::Io {
        path: "stdout".into(),
        source,
    };
    writeln!(
        out,
        "views used: {} (board not found in {})",
        report.views_used,
        report.views_rejected.len()
    )
    .map_err(io)?;
    for v in &report.views_rejected {
        writeln!(out, "  rejected: {v}").map_err(io)?;
    }
    writeln!(
        out,
        "RMS reprojection error: {:.4} px",
        report.rms_reprojection_px
    )
    .map_err(io)?;
    writeln!(
        out,
        "fx = {:.2} px, fy = {:.2} px, cx = {:.2} px, cy = {:.2} px",
        c.fx(),
        c.fy(),
        c.cx(),
        c.cy()
    )
    .map_err(io)?;
    writeln!(out, "dist_coeffs [k1, k2, p1, p2, k3] = {:?}", c.dist_coeffs).map_err(io)?;
    writeln!(out, "wrote {}", args.out.display()).map_err(io)?;
    Ok(report)
}

/// Track the linkage markers and print their averaged poses in the base marker's frame.
#[derive(clap::Args, Debug, Clone)]
#[command(group(clap::ArgGroup::new("input").required(true).args(["image", "video", "device"])))]
pub struct TrackArgs {
    /// An image file, or a directory of images taken as consecutive frames at --rate-hz.
    #[arg(long, value_name = "FILE")]
    pub image: Option<PathBuf>,
    /// A video file, sampled at --rate-hz.
    #[arg(long, value_name = "FILE")]
    pub video: Option<PathBuf>,
    /// A V4L2 camera index (/dev/videoN), sampled at --rate-hz.
    #[arg(long, value_name = "N")]
    pub device: Option<i32>,
    /// The camera calibration JSON (from `calibrate-camera`).
    #[arg(long, value_name = "FILE")]
    pub calibration: PathBuf,
    /// Side of each marker's black square (mm).
    #[arg(long, value_name = "MM", default_value_t = 15.0)]
    pub marker_mm: f64,
    /// Averaging window (s).
    #[arg(long, value_name = "S", default_value_t = 1.0)]
    pub window_s: f64,
    /// Sampling rate (Hz).
    #[arg(long, value_name = "HZ", default_value_t = 10.0)]
    pub rate_hz: f64,
    /// Print one JSON object per window instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Tracker config JSON (`model_from_base_marker`, `corner_refinement`); --marker-mm sets the marker side.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Windows to report from a live device before stopping (0 = until interrupted).
    #[arg(long, value_name = "N", default_value_t = 1)]
    pub windows: u64,
}

/// One linkage in a window report.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LinkageReport {
    /// Marker id = linkage index.
    pub id: usize,
    /// Frames of the window it was seen in.
    pub seen: usize,
    /// Mean position in the base marker's frame (mm).
    pub position_mm: [f64; 3],
    /// Mean orientation in the base marker's frame as a rotation vector (deg).
    pub rotation_vector_deg: [f64; 3],
    /// Mean position in the model's base frame (mm), through `model_from_base_marker`.
    pub model_position_mm: [f64; 3],
    /// RMS spread of the samples about the mean (mm).
    pub position_spread_mm: f64,
}

/// The averaged result of one window, as printed by `track`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct WindowReport {
    /// Time of the window's first frame from the start of the run (s).
    pub start_s: f64,
    /// Frames in the window.
    pub frames: usize,
    /// Frames in which the base marker was seen.
    pub frames_with_base: usize,
    /// Frames with no marker at all.
    pub frames_empty: usize,
    /// `ok` if the base was seen in some frame, `no_base` if markers but never the base, `empty` if nothing.
    pub status: FrameStatus,
    /// Linkages seen (with the base) in at least one frame, by id.
    pub linkages: Vec<LinkageReport>,
    /// Linkage ids (0..=4) seen in no frame with the base.
    pub missing_ids: Vec<usize>,
}

/// Builds a window report from an average.
pub fn window_report(
    avg: &AveragedFrame,
    model_from_base: &Isometry3<f64>,
    start_s: f64,
    frames_empty: usize,
) -> WindowReport {
    let mm = |v: nalgebra::Vector3<f64>| [v.x * 1e3, v.y * 1e3, v.z * 1e3];
    let linkages = (0..LINKAGE_COUNT)
        .filter_map(|k| {
            let a = avg.linkages[k].as_ref()?;
            let (r, _) = rvec_tvec_from_pose(&a.pose());
            let model = model_from_base * a.pose();
            Some(LinkageReport {
                id: k,
                seen: a.seen,
                position_mm: mm(a.position_m),
                rotation_vector_deg: r.map(f64::to_degrees),
                model_position_mm: mm(model.translation.vector),
                position_spread_mm: a.position_rms_spread_m * 1e3,
            })
        })
        .collect();
    let status = if avg.frames_with_base > 0 {
        FrameStatus::Ok
    } else if frames_empty == avg.frames {
        FrameStatus::Empty
    } else {
        FrameStatus::NoBase
    };
    WindowReport {
        start_s,
        frames: avg.frames,
        frames_with_base: avg.frames_with_base,
        frames_empty,
        status,
        linkages,
        missing_ids: avg.missing_ids(),
    }
}

/// Runs `track`: prints one report per window to `out` and returns them.
pub fn run_track(args: &TrackArgs, out: &mut impl Write) -> CameraResult<Vec<WindowReport>> {
    for (name, v) in [
        ("--window-s", args.window_s),
        ("--rate-hz", args.rate_hz),
        ("--marker-mm", args.marker_mm),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(CameraError::InvalidInput(format!("{name} {v} must be positive")));
        }
    }
    let intrinsics = CameraIntrinsics::load(&args.calibration)?;
    let mut config = match &args.config {
        Some(p) => load_tracker_config(p)?,
        None => TrackerConfig::default(),
    };
    config.marker_side_m = args.marker_mm / 1000.0;
    let tracker = MarkerTracker::new(intrinsics.clone(), config)?;
    let mut run = WindowRun::new(args, &tracker)?;
    let period = Duration::from_secs_f64(1.0 / args.rate_hz);
    if let Some(path) = &args.image {
        let mut src = ImageFiles::open(path)?;
        let mut i = 0u64;
        loop {
            match src.next_frame() {
                Ok(f) => run.add(i as f64 / args.rate_hz, &f.image, out)?,
                Err(CameraError::EndOfStream { .. }) => break,
                Err(e) => return Err(e),
            }
            i += 1;
        }
    } else if let Some(path) = &args.video {
        let mut src = VideoFile::open(path)?;
        let fps = src.fps();
        let frame_dt = if fps > 0.0 { 1.0 / fps } else { 1.0 / args.rate_hz };
        let (mut i, mut next_sample_s) = (0u64, 0.0);
        loop {
            let f = match src.next_frame() {
                Ok(f) => f,
                Err(CameraError::EndOfStream { .. }) => break,
                Err(e) => return Err(e),
            };
            let t = i as f64 * frame_dt;
            i += 1;
            // Sample at --rate-hz: a frame is taken when its time reaches the next sample instant.
            if t + 1e-9 >= next_sample_s {
                run.add(t, &f.image, out)?;
                next_sample_s += 1.0 / args.rate_hz;
            }
        }
    } else if let Some(index) = args.device {
        let settings = DeviceSettings {
            width: intrinsics.image_width,
            height: intrinsics.image_height,
            fps: 0.0,
        };
        let mut src = Device::open(index, settings)?;
        let start = Instant::now();
        let mut tick = start;
        while args.windows == 0 || run.reported < args.windows {
            let f = src.latest_frame(period)?;
            run.add(
                f.captured_at.saturating_duration_since(start).as_secs_f64(),
                &f.image,
                out,
            )?;
            tick += period;
            if let Some(wait) = tick.checked_duration_since(Instant::now()) {
                std::thread::sleep(wait);
            }
        }
        return Ok(run.reports);
    }
    run.flush(out)?;
    Ok(run.reports)
}

/// Reads a [`TrackerConfig`] JSON file.
pub fn load_tracker_config(path: &Path) -> CameraResult<TrackerConfig> {
    let text = std::fs::read_to_string(path).map_err(|source| CameraError::Io {
        path: path.into(),
        source,
    })?;
    serde_json::from_str(&text)
        .map_err(|e| CameraError::InvalidInput(format!("tracker config {}: {e}", path.display())))
}

/// Consecutive, non-overlapping windows of frames.
struct WindowRun<'a> {
    tracker: &'a MarkerTracker,
    averager: WindowAverager,
    window_s: f64,
    json: bool,
    start_s: Option<f64>,
    empty: usize,
    reported: u64,
    reports: Vec<WindowReport>,
}

impl<'a> WindowRun<'a> {
    fn new(args: &TrackArgs, tracker: &'a MarkerTracker) -> CameraResult<Self> {
        Ok(Self {
            tracker,
            // One slot more than the window: the run itself cuts windows, the averager only accumulates.
            averager: WindowAverager::new(args.window_s * 2.0)?,
            window_s: args.window_s,
            json: args.json,
            start_s: None,
            empty: 0,
            reported: 0,
            reports: Vec::new(),
        })
    }

    fn add(&mut self, time_s: f64, image: &opencv::core::Mat, out: &mut impl Write) -> CameraResult<()> {
        /// Slack so that frames at k / rate fill a window of exactly n / rate.
        const SLACK_S: f64 = 1e-9;
        if self
            .start_s
            .is_some_and(|s| time_s - s >= self.window_s - SLACK_S)
        {
            self.flush(out)?;
        }
        let frame = self.tracker.track(image)?;
        self.start_s.get_or_insert(time_s);
        if frame.status == FrameStatus::Empty {
            self.empty += 1;
        }
        self.averager.push(time_s, &frame)
    }

    fn flush(&mut self, out: &mut impl Write) -> CameraResult<()> {
        let Some(start_s) = self.start_s.take() else {
            return Ok(());
        };
        let report = window_report(
            &self.averager.average(),
            self.tracker.model_from_base(),
            start_s,
            self.empty,
        );
        print_report(&report, self.json, out)?;
        self.averager.clear();
        self.empty = 0;
        self.reported += 1;
        self.reports.push(report);
        Ok(())
    }
}

fn print_report(r: &WindowReport, json: bool, out: &mut impl Write) -> CameraResult<()> {
    let io = |source| CameraError::Io {
        path: "stdout".into(),
        source,
    };
    if json {
        let line = serde_json::to_string(r).expect("plain numbers and strings always serialise");
        return writeln!(out, "{line}").map_err(io);
    }
    let status = match r.status {
        FrameStatus::Ok => "ok",
        FrameStatus::NoBase => "NO BASE MARKER: no positions",
        FrameStatus::Empty => "EMPTY: no marker detected",
    };
    writeln!(
        out,
        "window at {:.2} s: {} frames, base seen in {}, {status}",
        r.start_s, r.frames, r.frames_with_base
    )
    .map_err(io)?;
    writeln!(
        out,
        "  id  seen   x (mm)    y (mm)    z (mm)    rx (deg)  ry (deg)  rz (deg)  spread (mm)"
    )
    .map_err(io)?;
    for l in &r.linkages {
        let (p, v) = (l.position_mm, l.rotation_vector_deg);
        writeln!(
            out,
            "  {:>2}  {:>4}  {:>8.2}  {:>8.2}  {:>8.2}  {:>8.2}  {:>8.2}  {:>8.2}  {:>8.3}",
            l.id, l.seen, p[0], p[1], p[2], v[0], v[1], v[2], l.position_spread_mm
        )
        .map_err(io)?;
    }
    let missing: Vec<String> = r.missing_ids.iter().map(|k| k.to_string()).collect();
    writeln!(
        out,
        "  missing ids: {}",
        if missing.is_empty() {
            "none".into()
        } else {
            missing.join(", ")
        }
    )
    .map_err(io)
}
