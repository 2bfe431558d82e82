//! A boundary shape of our own: a fixed sphere the particles stay outside of (a boulder in the
//! bed), registered for scenario files as `kind = "boulder"` with its geometry in the entry's
//! `parameters` (`centre`, d; `radius`, d).

use dem_core::{Touch, Vec3, WallShape, WallState};
use dem_scenario::registry::ScenarioBoundary;
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::sync::Arc;

/// A sphere of radius `radius` (d) about `centre` (d) at its reference placement; the
/// particles are outside it.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Boulder {
    /// Centre at the reference placement (d).
    pub centre: [f64; 3],
    /// Radius (d).
    pub radius: f64,
}

impl Boulder {
    fn centre(&self) -> Vec3 {
        Vec3::from(self.centre)
    }
}

impl WallShape for Boulder {
    /// With `s = |x − c − u| − R_b` the gap between the particle's centre and the boulder's
    /// surface (`u` the displacement), overlap `R − s`, normal from the particle towards the
    /// boulder's centre.
    fn touch(&self, state: &WallState, centre: &Vec3, radius: f64) -> Option<Touch> {
        let offset = centre - (self.centre() + state.displacement);
        let distance = offset.norm();
        let overlap = radius - (distance - self.radius);
        (overlap > 0.0 && distance > 0.0).then(|| Touch { normal: -offset / distance, overlap })
    }

    /// The exact distance from the surface.
    fn clearance(&self, point: &Vec3) -> f64 {
        (point - self.centre()).norm() - self.radius
    }

    fn reference_height(&self) -> f64 {
        self.centre[2]
    }
}

/// The registration: `[[walls]]` entries of `kind = "boulder"`.
pub struct BoulderKind;

impl ScenarioBoundary for BoulderKind {
    const KIND: &'static str = "boulder";
    type Parameters = Boulder;

    fn build(p: &Boulder, _base_dir: Option<&Path>) -> Result<Arc<dyn WallShape>, String> {
        if !(p.radius > 0.0 && p.radius.is_finite()) {
            return Err(format!("radius = {} is out of range: allowed a finite value > 0 (d)", p.radius));
        }
        if !p.centre.iter().all(|c| c.is_finite()) {
            return Err(format!("centre = {:?} is out of range: allowed finite coordinates (d)", p.centre));
        }
        Ok(Arc::new(p.clone()))
    }
}
