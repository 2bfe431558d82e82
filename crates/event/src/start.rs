//! Starting states for gas studies.

use dem_core::{Particle, Rng, Vec3};
use std::f64::consts::PI;

/// `per_side³` spheres of diameter 1 and mass 1 on a simple cubic lattice filling a periodic
/// cube at solid fraction `phi` (`0 < phi < π/6`, where neighbours would touch), with Gaussian
/// velocities of unit variance per component (seeded by `seed`) and the total momentum
/// removed; returns them and the cube's side (length).
pub fn lattice_gas(per_side: usize, phi: f64, seed: u64) -> (Vec<Particle>, f64) {
    let n = per_side.pow(3);
    let length = (n as f64 * PI / (6.0 * phi)).cbrt();
    let spacing = length / per_side as f64;
    let mut rng = Rng::seed_from(seed);
    let mut particles = Vec::with_capacity(n);
    for ix in 0..per_side {
        for iy in 0..per_side {
            for iz in 0..per_side {
                let position = Vec3::new(ix as f64 + 0.5, iy as f64 + 0.5, iz as f64 + 0.5) * spacing;
                let velocity = Vec3::new(rng.normal(), rng.normal(), rng.normal());
                particles.push(Particle::solid_sphere(particles.len() as u64, position, velocity, 0.5, 1.0));
            }
        }
    }
    let mean = particles.iter().map(|p| p.velocity).sum::<Vec3>() / n as f64;
    for p in &mut particles {
        p.velocity -= mean;
    }
    (particles, length)
}

#[cfg(test)]
mod tests {
    /// 27 spheres at φ = 0.2: the cube holds them at that solid fraction, 27·(π/6)/L³, and
    /// their momentum is zero.
    #[test]
    fn the_lattice_gas_has_its_solid_fraction_and_no_momentum() {
        let (particles, length) = super::lattice_gas(3, 0.2, 1);
        assert_eq!(particles.len(), 27);
        let phi = 27.0 * std::f64::consts::PI / 6.0 / length.powi(3);
        assert!((phi - 0.2).abs() < 1e-14);
        let momentum: dem_core::Vec3 = particles.iter().map(|p| p.velocity).sum();
        assert!(momentum.norm() < 1e-12);
    }
}
