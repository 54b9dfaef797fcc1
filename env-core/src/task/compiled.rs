//! A task compiled from its config: validated, with the nominal rods and the layouts; shared (immutable)
//! by every instance of a batch.

use super::config::TaskConfig;
use super::dynamics::TaskRods;
use super::layout::Layout;
use super::metrics::Markers;
use crate::control::{bending_rows, ControllerKind};
use crate::math::Vec3;
use crate::preset::Preset;
use crate::rod::{ModelError, Rod, RodParams, MAX_TENDONS};
use crate::static_optimum::StaticOptimumTable;
use crate::tendon::Tendon;
use std::sync::Arc;

/// A task compiled from its config: validated, with the nominal rods and the layouts. Shared by all
/// instances of a batch.
#[derive(Debug)]
pub struct CompiledTask {
    /// The resolved config.
    pub config: TaskConfig,
    /// The preset it builds on.
    pub preset: Preset,
    /// Nominal rod body (preset rod with the config's basis).
    pub body: RodParams,
    /// Nominal plant tendons.
    pub plant_tendons: Vec<Tendon>,
    /// Reference tendons.
    pub reference_tendons: Vec<Tendon>,
    /// The nominal rods (the reference is never randomized).
    pub nominal: TaskRods,
    /// Controlled rows of q (bending).
    pub controlled_rows: Vec<usize>,
    /// Observation/info layout.
    pub layout: Layout,
    /// Marker arc lengths (all, s = 0 first).
    pub markers_s: Vec<f64>,
    /// Reference-rod markers (the reference is the same every episode).
    pub reference_markers: Markers,
    /// The nominal plant's and baseline's markers, shared by every episode that does not randomize the rods.
    pub nominal_markers: (Arc<Markers>, Option<Arc<Markers>>),
    /// The static-optimum table over the reference tension (built when the controller is `static_optimal`).
    pub static_optimum: Option<Arc<StaticOptimumTable>>,
}

impl CompiledTask {
    /// Validates `config` and builds the nominal rods.
    pub fn new(config: TaskConfig) -> Result<Self, ModelError> {
        let preset = config.validate()?;
        let mut body = preset.rod.clone();
        if let Some(b) = &config.basis {
            body.basis = b.clone();
        }
        let plant_tendons = config.resolved_plant_tendons(&preset);
        let reference_tendons: Vec<Tendon> = config
            .reference_tendons
            .iter()
            .map(|&i| preset.tendons[i].clone())
            .collect();
        let gravity = Vec3::from(config.gravity_m_s2.unwrap_or(preset.gravity_m_s2));
        let reference = Rod::new(body.clone(), reference_tendons.clone())?;
        let plant = Rod::new(body.clone(), plant_tendons.clone())?;
        let baseline = if config.baseline {
            Some(Rod::new(body.clone(), reference_tendons.clone())?)
        } else {
            None
        };
        let controlled_rows = bending_rows(&plant);
        if controlled_rows.is_empty() {
            return Err(ModelError::invalid(
                "basis",
                "has no bending coordinate for the controller to act on",
            ));
        }
        let markers_s = preset.linkages_s.clone();
        let reference_markers = Markers::new(&reference, &markers_s)?;
        let nominal_markers = (
            Arc::new(Markers::new(&plant, &markers_s)?),
            match &baseline {
                Some(b) => Some(Arc::new(Markers::new(b, &markers_s)?)),
                None => None,
            },
        );
        let nm = markers_s.iter().filter(|s| **s > 0.0).count();
        let layout = Layout::new(&config, plant.dof(), plant.n_tendons(), reference.n_tendons(), nm);
        let mut task = Self {
            nominal: TaskRods {
                reference: Arc::new(reference),
                plant: Arc::new(plant),
                model: None,
                baseline: baseline.map(Arc::new),
                gravity,
                model_gravity: gravity,
                pretension_n: [0.0; MAX_TENDONS],
            },
            config,
            preset,
            body,
            plant_tendons,
            reference_tendons,
            controlled_rows,
            layout,
            markers_s,
            reference_markers,
            nominal_markers,
            static_optimum: None,
        };
        if task.config.controller == ControllerKind::StaticOptimal {
            task.static_optimum = Some(Arc::new(super::static_optimal::table_for(&task)?));
        }
        Ok(task)
    }

    /// Index of the first marker compared (the first at s > 0).
    pub fn first_marker(&self) -> usize {
        self.markers_s.iter().position(|s| *s > 0.0).unwrap_or(0)
    }
}
