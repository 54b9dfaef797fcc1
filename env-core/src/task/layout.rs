//! The observation and info layouts of a task, derived from its config (envpool's `StateSpec`): the single
//! place where their shapes, bounds, names and units are written.

use super::config::TaskConfig;
use crate::env::{BoxSpace, NamedSlice};

/// Bound on |q| in the observation (rad for bending, – for elongation); observations are clipped to it.
pub const Q_BOUND: f32 = 50.0;
/// Bound on |q̇| in the observation (per s).
pub const QD_BOUND: f32 = 1000.0;
/// Bound on |marker coordinate| in the observation (m).
pub const MARKER_BOUND_M: f32 = 5.0;

/// Builder of contiguous named slices.
#[derive(Debug, Default)]
struct Slices {
    list: Vec<NamedSlice>,
    low: Vec<f32>,
    high: Vec<f32>,
}

impl Slices {
    fn add(&mut self, name: &str, len: usize, unit: &str, doc: &str, lo: f32, hi: f32) -> usize {
        let start = self.low.len();
        self.list.push(NamedSlice {
            name: name.into(),
            start,
            len,
            unit: unit.into(),
            doc: doc.into(),
        });
        self.low.extend(std::iter::repeat_n(lo, len));
        self.high.extend(std::iter::repeat_n(hi, len));
        start
    }
}

/// Offsets of every field in the observation and info arrays.
#[derive(Debug, Clone)]
pub struct Layout {
    /// Observation space.
    pub observation: BoxSpace,
    /// Observation slices.
    pub observation_slices: Vec<NamedSlice>,
    /// Info slices.
    pub info_slices: Vec<NamedSlice>,
    /// Info length.
    pub info_size: usize,
    /// Generalized coordinates per rod.
    pub n: usize,
    /// Plant tendons.
    pub n_plant_tendons: usize,
    /// Reference tendons.
    pub n_reference_tendons: usize,
    /// Markers compared (s > 0).
    pub n_markers: usize,
    /// Observation offsets.
    pub obs: ObsOffsets,
    /// Info offsets.
    pub info: InfoOffsets,
}

/// Offsets in the observation.
#[derive(Debug, Clone, Copy)]
#[allow(missing_docs)]
pub struct ObsOffsets {
    pub q_plant: usize,
    pub qd_plant: usize,
    pub q_reference: usize,
    pub qd_reference: usize,
    pub tension_feedforward: usize,
    pub tension_reference: usize,
    pub time_fraction: usize,
    /// Marker positions (plant then reference), if observed.
    pub markers: Option<(usize, usize)>,
}

/// Offsets in the info array.
#[derive(Debug, Clone, Copy)]
#[allow(missing_docs)]
pub struct InfoOffsets {
    pub reward_error: usize,
    pub reward_action: usize,
    pub error_xz_mm: usize,
    pub error_3d_mm: usize,
    pub baseline: Option<(usize, usize)>,
    pub tension_plant: usize,
    pub saturated: usize,
    pub nonfinite: usize,
    pub obs_clipped: usize,
    pub time_s: usize,
    pub episode_step: usize,
    pub dr_youngs_modulus_factor: usize,
    pub dr_density_factor: usize,
    pub dr_viscosity_factor: usize,
    pub dr_gravity: usize,
    pub dr_delay_steps: usize,
    pub dr_out_of_plane_rms_mm: usize,
    pub dr_pretension: usize,
    /// The opt-in render outputs (`render_points > 0`), after everything else.
    pub render: Option<RenderOffsets>,
}

/// Offsets of the render outputs in the info: x, y, z (m, global frame) per point, rod by rod.
#[derive(Debug, Clone, Copy)]
#[allow(missing_docs)]
pub struct RenderOffsets {
    /// Backbone points per rod, at s = k / (points − 1).
    pub points: usize,
    pub backbone_reference: usize,
    pub backbone_plant: usize,
    pub backbone_baseline: Option<usize>,
    pub markers_reference: usize,
    pub markers_plant: usize,
    pub markers_baseline: Option<usize>,
}

/// The render slices: backbones (`points` each), then the compared markers (`nm` each), of the reference,
/// plant and (if simulated) baseline rods.
fn render_slices(i: &mut Slices, points: usize, nm: usize, baseline: bool) -> RenderOffsets {
    let mut add = |name: &str, len: usize, doc: &str| i.add(name, 3 * len, "m", doc, 0.0, 0.0);
    let backbone_reference = add(
        "render_backbone_reference",
        points,
        "reference backbone (x, y, z per point, s from 0 to 1)",
    );
    let backbone_plant = add("render_backbone_plant", points, "plant backbone");
    let backbone_baseline = baseline.then(|| add("render_backbone_baseline", points, "baseline backbone"));
    let markers_reference = add(
        "render_markers_reference",
        nm,
        "reference marker positions (x, y, z per marker at s > 0)",
    );
    let markers_plant = add("render_markers_plant", nm, "plant marker positions");
    let markers_baseline = baseline.then(|| add("render_markers_baseline", nm, "baseline marker positions"));
    RenderOffsets {
        points,
        backbone_reference,
        backbone_plant,
        backbone_baseline,
        markers_reference,
        markers_plant,
        markers_baseline,
    }
}

impl Layout {
    /// The layout for a config with `n` coordinates, `np` plant and `nr` reference tendons, `nm` markers
    /// compared (those at s > 0).
    pub fn new(cfg: &TaskConfig, n: usize, np: usize, nr: usize, nm: usize) -> Self {
        let tmax = cfg.tension_max_n as f32;
        let mut o = Slices::default();
        let obs = ObsOffsets {
            q_plant: o.add(
                "q_plant",
                n,
                "rad|-",
                "plant generalized coordinates (bending in rad, elongation -)",
                -Q_BOUND,
                Q_BOUND,
            ),
            qd_plant: o.add(
                "qd_plant",
                n,
                "1/s",
                "plant generalized velocities",
                -QD_BOUND,
                QD_BOUND,
            ),
            q_reference: o.add(
                "q_reference",
                n,
                "rad|-",
                "reference generalized coordinates",
                -Q_BOUND,
                Q_BOUND,
            ),
            qd_reference: o.add(
                "qd_reference",
                n,
                "1/s",
                "reference generalized velocities",
                -QD_BOUND,
                QD_BOUND,
            ),
            tension_feedforward: o.add(
                "tension_feedforward",
                np,
                "N",
                "feedforward tensions of the plant tendons (eq. 32)",
                0.0,
                tmax,
            ),
            tension_reference: o.add(
                "tension_reference",
                nr,
                "N",
                "reference tensions u_r(t)",
                0.0,
                tmax,
            ),
            time_fraction: o.add(
                "time_fraction",
                1,
                "-",
                "elapsed fraction of the episode",
                0.0,
                1.0,
            ),
            markers: if cfg.observe_markers {
                Some((
                    o.add(
                        "markers_plant",
                        3 * nm,
                        "m",
                        "plant marker positions (x, y, z per marker at s > 0)",
                        -MARKER_BOUND_M,
                        MARKER_BOUND_M,
                    ),
                    o.add(
                        "markers_reference",
                        3 * nm,
                        "m",
                        "reference marker positions",
                        -MARKER_BOUND_M,
                        MARKER_BOUND_M,
                    ),
                ))
            } else {
                None
            },
        };
        let mut i = Slices::default();
        let info = InfoOffsets {
            reward_error: i.add(
                "reward_error",
                1,
                "-",
                "reward term −w_error · mean marker error (m)",
                0.0,
                0.0,
            ),
            reward_action: i.add(
                "reward_action",
                1,
                "-",
                "reward term −w_action · mean(a²)",
                0.0,
                0.0,
            ),
            error_xz_mm: i.add(
                "error_xz_mm",
                1,
                "mm",
                "mean plant–reference marker distance in the X–Z plane",
                0.0,
                0.0,
            ),
            error_3d_mm: i.add(
                "error_3d_mm",
                1,
                "mm",
                "mean plant–reference marker distance in 3D",
                0.0,
                0.0,
            ),
            baseline: if cfg.baseline {
                Some((
                    i.add(
                        "error_baseline_xz_mm",
                        1,
                        "mm",
                        "mean baseline–reference marker distance, X–Z",
                        0.0,
                        0.0,
                    ),
                    i.add(
                        "error_baseline_3d_mm",
                        1,
                        "mm",
                        "mean baseline–reference marker distance, 3D",
                        0.0,
                        0.0,
                    ),
                ))
            } else {
                None
            },
            tension_plant: i.add(
                "tension_plant",
                np,
                "N",
                "tensions commanded to the plant (feedforward + residual, clipped)",
                0.0,
                0.0,
            ),
            saturated: i.add(
                "saturated",
                1,
                "bool",
                "1 if the feedforward hit a tension bound at the last evaluation",
                0.0,
                0.0,
            ),
            nonfinite: i.add(
                "nonfinite",
                1,
                "bool",
                "1 if the step failed numerically (episode truncated)",
                0.0,
                0.0,
            ),
            obs_clipped: i.add(
                "obs_clipped",
                1,
                "bool",
                "1 if an observation entry was clipped to its bound",
                0.0,
                0.0,
            ),
            time_s: i.add("time_s", 1, "s", "simulated time", 0.0, 0.0),
            episode_step: i.add("episode_step", 1, "-", "control steps since reset", 0.0, 0.0),
            dr_youngs_modulus_factor: i.add(
                "dr_youngs_modulus_factor",
                1,
                "-",
                "sampled factor on E",
                0.0,
                0.0,
            ),
            dr_density_factor: i.add("dr_density_factor", 1, "-", "sampled factor on density", 0.0, 0.0),
            dr_viscosity_factor: i.add(
                "dr_viscosity_factor",
                1,
                "-",
                "sampled factor on viscosity",
                0.0,
                0.0,
            ),
            dr_gravity: i.add("dr_gravity", 3, "m/s^2", "sampled gravity vector", 0.0, 0.0),
            dr_delay_steps: i.add(
                "dr_delay_steps",
                1,
                "-",
                "sampled actuation delay (control steps)",
                0.0,
                0.0,
            ),
            dr_out_of_plane_rms_mm: i.add(
                "dr_out_of_plane_rms_mm",
                1,
                "mm",
                "RMS out-of-plane tendon offset error",
                0.0,
                0.0,
            ),
            dr_pretension: i.add(
                "dr_pretension",
                np,
                "N",
                "sampled pretension (+) / slack (−) per plant tendon",
                0.0,
                0.0,
            ),
            render: (cfg.render_points > 0)
                .then(|| render_slices(&mut i, cfg.render_points as usize, nm, cfg.baseline)),
        };
        Layout {
            observation: BoxSpace::new_f32(o.low, o.high),
            observation_slices: o.list,
            info_size: i.low.len(),
            info_slices: i.list,
            n,
            n_plant_tendons: np,
            n_reference_tendons: nr,
            n_markers: nm,
            obs,
            info,
        }
    }
}
