//! Particle state: one contiguous record per particle.
//!
//! The record keeps every field the step loop touches together (position, velocity, angular
//! velocity, force, torque, radius, inverse mass and inertia): on the paper's bed one record
//! per particle measured about 4 ns per particle-step for a fused integration-plus-wall pass
//! against about 8 ns for one array per scalar field, and the gap widens to 10× once the
//! arrays outgrow the L2 cache (DEVELOPERS.md; issue 2).

use crate::Vec3;
use serde::{Deserialize, Serialize};

/// Moment of inertia factor `K = I/(m R²)` of a solid sphere.
pub const SOLID_SPHERE_INERTIA_FACTOR: f64 = 0.4;

/// One spherical particle.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[repr(C)]
pub struct Particle {
    /// Centre position (length). `x` and `y` are wrapped into the periodic box at every
    /// neighbour-list rebuild, so between rebuilds they may lie slightly outside it.
    pub position: Vec3,
    /// Centre velocity (length/time).
    pub velocity: Vec3,
    /// Angular velocity (1/time).
    pub angular_velocity: Vec3,
    /// Total force from the last force computation (force).
    pub force: Vec3,
    /// Total torque about the centre from the last force computation (force × length).
    pub torque: Vec3,
    /// Radius `R` (length).
    pub radius: f64,
    /// `1/m` (1/mass).
    pub inverse_mass: f64,
    /// `1/I`, `I = (2/5) m R²` for a solid sphere (1/(mass × length²)).
    pub inverse_inertia: f64,
    /// Stable global identifier: survives re-ordering; names particles in outputs and errors.
    pub id: u64,
}

impl Particle {
    /// A solid sphere of radius `radius` (length) and mass `mass` (mass) at `position`
    /// (length) with velocity `velocity` (length/time), not spinning.
    pub fn solid_sphere(id: u64, position: Vec3, velocity: Vec3, radius: f64, mass: f64) -> Self {
        let inertia = SOLID_SPHERE_INERTIA_FACTOR * mass * radius * radius;
        Self {
            position,
            velocity,
            angular_velocity: Vec3::zeros(),
            force: Vec3::zeros(),
            torque: Vec3::zeros(),
            radius,
            inverse_mass: 1.0 / mass,
            inverse_inertia: 1.0 / inertia,
            id,
        }
    }

    /// Mass `m` (mass).
    #[inline]
    pub fn mass(&self) -> f64 {
        1.0 / self.inverse_mass
    }

    /// Moment of inertia `I` about a diameter (mass × length²).
    #[inline]
    pub fn inertia(&self) -> f64 {
        1.0 / self.inverse_inertia
    }

    /// Diameter `2R` (length).
    #[inline]
    pub fn diameter(&self) -> f64 {
        2.0 * self.radius
    }

    /// Translational kinetic energy `m v²/2` (energy).
    #[inline]
    pub fn translational_energy(&self) -> f64 {
        0.5 * self.mass() * self.velocity.norm_squared()
    }

    /// Rotational kinetic energy `I ω²/2` (energy).
    #[inline]
    pub fn rotational_energy(&self) -> f64 {
        0.5 * self.inertia() * self.angular_velocity.norm_squared()
    }

    /// The integrator's view of this particle.
    #[inline(always)]
    pub fn body(&mut self) -> dem_integrators::BodyMut<'_> {
        dem_integrators::BodyMut {
            position: &mut self.position,
            velocity: &mut self.velocity,
            angular_velocity: &mut self.angular_velocity,
            force: &self.force,
            torque: &self.torque,
            inverse_mass: self.inverse_mass,
            inverse_inertia: self.inverse_inertia,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unit_sphere_inertia() {
        let p = Particle::solid_sphere(0, Vec3::zeros(), Vec3::zeros(), 0.5, 1.0);
        // I = (2/5) m R² = m d²/10 for d = 1.
        assert!((p.inertia() - 0.1).abs() < 1e-15);
        assert_eq!(std::mem::size_of::<Particle>(), 5 * 24 + 4 * 8);
    }
}
