//! Kinetic energies of the whole bed.
//!
//! All energies are per particle, divided by `m̄ u²` where `m̄` is the mean particle mass and
//! `u` a velocity scale chosen by the caller (for the vibrated bed, the base's peak velocity
//! `u_b = 2π A f`). The `_fluct` variants are taken about the instantaneous mass-weighted mean
//! velocity and mean angular velocity of all particles.

use dem_core::{Particle, Vec3};
use serde::Serialize;

/// Energies and centre of mass of the bed at one instant.
///
/// ```
/// use dem_analysis::EnergySample;
/// use dem_core::{Particle, Vec3};
///
/// // Two unit spheres moving apart at ±1 along x, with the base's u_b = 2 as the scale.
/// let a = Particle::solid_sphere(0, Vec3::new(0.0, 0.0, 1.0), Vec3::new(1.0, 0.0, 0.0), 0.5, 1.0);
/// let b = Particle::solid_sphere(1, Vec3::new(2.0, 0.0, 3.0), Vec3::new(-1.0, 0.0, 0.0), 0.5, 1.0);
/// let e = EnergySample::measure(&[a, b], 2.0);
/// assert!((e.ke_trans - 0.5 / 4.0).abs() < 1e-15); // (m v²/2) / (m u_b²) per particle
/// assert!((e.z_cm - 2.0).abs() < 1e-15);
/// ```
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct EnergySample {
    /// Translational kinetic energy per particle, `Σ m v²/2 / (N m̄ u²)`.
    pub ke_trans: f64,
    /// Rotational kinetic energy per particle, `Σ I ω²/2 / (N m̄ u²)`.
    pub ke_rot: f64,
    /// Translational kinetic energy about the mean velocity, per particle, in `m̄ u²`.
    pub ke_trans_fluct: f64,
    /// Rotational kinetic energy about the mean angular velocity, per particle, in `m̄ u²`.
    pub ke_rot_fluct: f64,
    /// Height of the centre of mass (length).
    pub z_cm: f64,
}

impl EnergySample {
    /// Computes the sample for `particles` with velocity scale `velocity_scale` (length/time).
    /// An empty bed gives all zeros.
    pub fn measure(particles: &[Particle], velocity_scale: f64) -> Self {
        let n = particles.len();
        if n == 0 {
            return Self::default();
        }
        let mut mass = 0.0;
        let mut inertia = 0.0;
        let mut momentum = Vec3::zeros();
        let mut angular = Vec3::zeros();
        let mut mz = 0.0;
        let (mut ke_t, mut ke_r) = (0.0, 0.0);
        for p in particles {
            let (m, i) = (p.mass(), p.inertia());
            mass += m;
            inertia += i;
            momentum += m * p.velocity;
            angular += i * p.angular_velocity;
            mz += m * p.position.z;
            ke_t += 0.5 * m * p.velocity.norm_squared();
            ke_r += 0.5 * i * p.angular_velocity.norm_squared();
        }
        let mean_v = momentum / mass;
        let mean_w = angular / inertia;
        // Σ m|v − v̄|²/2 = Σ m v²/2 − M v̄²/2 (and likewise for rotation); computed directly
        // instead to avoid cancellation when the fluctuations are small.
        let (mut fl_t, mut fl_r) = (0.0, 0.0);
        for p in particles {
            fl_t += 0.5 * p.mass() * (p.velocity - mean_v).norm_squared();
            fl_r += 0.5 * p.inertia() * (p.angular_velocity - mean_w).norm_squared();
        }
        let unit = (mass / n as f64) * velocity_scale * velocity_scale * n as f64;
        Self {
            ke_trans: ke_t / unit,
            ke_rot: ke_r / unit,
            ke_trans_fluct: fl_t / unit,
            ke_rot_fluct: fl_r / unit,
            z_cm: mz / mass,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sphere(id: u64, z: f64, v: Vec3, w: Vec3) -> Particle {
        let mut p = Particle::solid_sphere(id, Vec3::new(0.0, 0.0, z), v, 0.5, 1.0);
        p.angular_velocity = w;
        p
    }

    #[test]
    fn two_particles_by_hand() {
        // v = (±1, 0, 0) + (0, 0, 2) drift; ω = (0, 3, 0) and 0.
        let ps = [
            sphere(0, 1.0, Vec3::new(1.0, 0.0, 2.0), Vec3::new(0.0, 3.0, 0.0)),
            sphere(1, 3.0, Vec3::new(-1.0, 0.0, 2.0), Vec3::zeros()),
        ];
        let u = 2.0;
        let e = EnergySample::measure(&ps, u);
        // Σ m v²/2 = (5 + 5)/2 = 5; per particle 2.5; in units of u² = 4: 0.625.
        assert!((e.ke_trans - 0.625).abs() < 1e-14);
        // Fluctuation about (0,0,2): Σ m 1²/2 = 1, per particle 0.5, /4 = 0.125.
        assert!((e.ke_trans_fluct - 0.125).abs() < 1e-14);
        // I = 0.1: rotational Σ I ω²/2 = 0.45; per particle 0.225; /4.
        assert!((e.ke_rot - 0.225 / 4.0).abs() < 1e-14);
        // Mean ω = (0, 1.5, 0): Σ I (1.5²)/2 × 2 = 0.225; per particle 0.1125; /4.
        assert!((e.ke_rot_fluct - 0.1125 / 4.0).abs() < 1e-14);
        assert!((e.z_cm - 2.0).abs() < 1e-14);
    }

    #[test]
    fn empty_bed() {
        assert_eq!(EnergySample::measure(&[], 1.0), EnergySample::default());
    }
}
