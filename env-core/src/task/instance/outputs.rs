//! The observation and info arrays of a task instance (the layout's named slices, `task/layout.rs`).

use super::TaskInstance;
use crate::rod::MAX_TENDONS;
use crate::task::layout::{MARKER_BOUND_M, QD_BOUND, Q_BOUND};
use crate::task::metrics::mean_marker_error;

impl TaskInstance {
    /// Writes the observation and the info of the current state; returns the reward, the exact sum of its
    /// terms' f64 values (the info reports them in f32). `action_mean_sq` is the mean square of the clipped
    /// action that led here (0 at reset).
    pub(super) fn write_outputs(&self, obs: &mut [f32], info: &mut [f32], action_mean_sq: f64) -> f64 {
        let task = &self.task;
        let cfg = &task.config;
        let lay = &task.layout;
        let n = lay.n;
        let np = lay.n_plant_tendons;
        let nr = lay.n_reference_tendons;
        let mut clipped = false;
        let mut put = |dst: &mut [f32], i: usize, v: f64, bound: f32| {
            let x = v as f32;
            let c = if x.is_finite() {
                x.clamp(-bound, bound)
            } else {
                0.0
            };
            if c != x {
                clipped = true;
            }
            dst[i] = c;
        };
        let o = &lay.obs;
        for a in 0..n {
            put(obs, o.q_plant + a, self.q[n + a], Q_BOUND);
            put(obs, o.qd_plant + a, self.qd[n + a], QD_BOUND);
            put(obs, o.q_reference + a, self.q[a], Q_BOUND);
            put(obs, o.qd_reference + a, self.qd[a], QD_BOUND);
        }
        let tmax = cfg.tension_max_n as f32;
        for i in 0..np {
            obs[o.tension_feedforward + i] = (self.actuation.feedforward.tensions[i] as f32).clamp(0.0, tmax);
        }
        for i in 0..nr {
            obs[o.tension_reference + i] = (self.actuation.reference_tensions_n[i] as f32).clamp(0.0, tmax);
        }
        obs[o.time_fraction] = ((self.t / cfg.episode_s) as f32).clamp(0.0, 1.0);
        let (r, p, b) = self.marker_positions();
        let first = task.first_marker();
        let count = task.markers_s.len();
        if let Some((mp, mr)) = o.markers {
            for (k, m) in (first..count).enumerate() {
                for c in 0..3 {
                    put(obs, mp + 3 * k + c, p[m][c], MARKER_BOUND_M);
                    put(obs, mr + 3 * k + c, r[m][c], MARKER_BOUND_M);
                }
            }
        }
        let err_xz = mean_marker_error(&p, &r, first, count, true);
        let err_3d = mean_marker_error(&p, &r, first, count, false);
        let err = if cfg.reward.error_3d { err_3d } else { err_xz };
        let reward_error = -cfg.reward.error * err;
        let reward_action = -cfg.reward.action * action_mean_sq;
        let inf = &lay.info;
        info.fill(0.0);
        info[inf.reward_error] = reward_error as f32;
        info[inf.reward_action] = reward_action as f32;
        info[inf.error_xz_mm] = (err_xz * 1e3) as f32;
        info[inf.error_3d_mm] = (err_3d * 1e3) as f32;
        if let (Some((bx, b3)), Some(b)) = (inf.baseline, b) {
            info[bx] = (mean_marker_error(&b, &r, first, count, true) * 1e3) as f32;
            info[b3] = (mean_marker_error(&b, &r, first, count, false) * 1e3) as f32;
        }
        for i in 0..np {
            info[inf.tension_plant + i] = self.actuation.plant_tensions_n[i] as f32;
        }
        info[inf.saturated] = self.actuation.feedforward.saturated as u8 as f32;
        info[inf.nonfinite] = self.failed as u8 as f32;
        info[inf.obs_clipped] = clipped as u8 as f32;
        info[inf.time_s] = self.t as f32;
        info[inf.episode_step] = self.steps as f32;
        let (e, rho, eta, g, d, oop, pre) = match &self.sample {
            Some(s) => (
                s.youngs_modulus_factor,
                s.density_factor,
                s.viscosity_factor,
                s.gravity_m_s2,
                s.delay_steps,
                s.out_of_plane_rms_m,
                s.pretension_n,
            ),
            None => (
                1.0,
                1.0,
                1.0,
                self.rods.gravity.into(),
                0,
                0.0,
                [0.0; MAX_TENDONS],
            ),
        };
        info[inf.dr_youngs_modulus_factor] = e as f32;
        info[inf.dr_density_factor] = rho as f32;
        info[inf.dr_viscosity_factor] = eta as f32;
        for c in 0..3 {
            info[inf.dr_gravity + c] = g[c] as f32;
        }
        info[inf.dr_delay_steps] = d as f32;
        info[inf.dr_out_of_plane_rms_mm] = (oop * 1e3) as f32;
        for i in 0..np {
            info[inf.dr_pretension + i] = pre[i] as f32;
        }
        if let Some(r) = &inf.render {
            crate::task::render::write(self, r, info);
        }
        reward_error + reward_action
    }
}
