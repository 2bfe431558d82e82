//! Starting states for gas studies: a simple cubic lattice of `k³` spheres, and exactly `n`
//! spheres on the sites of a face-centred cubic one.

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

/// `n` spheres of diameter 1 and mass 1 on `n` of the `4 k³` sites of a face-centred cubic
/// lattice filling a periodic cube at solid fraction `phi` (`k` the smallest with `4 k³ ≥ n`;
/// the sites taken are a seeded random choice, kept in lattice order, so the gas is uniform
/// for any `n`), with Gaussian velocities of unit variance per component (seeded by `seed`)
/// and the total momentum removed; returns them and the cube's side (length). Neighbouring
/// sites are `a/√2` apart (`a = L/k` the cubic cell), so the spheres are apart for
/// `phi < (π √2/6) n/(4 k³)` (0.74 for a full lattice); `None` where they would touch or `n = 0`.
pub fn fcc_gas(n: usize, phi: f64, seed: u64) -> Option<(Vec<Particle>, f64)> {
    if n == 0 || phi.is_nan() || phi <= 0.0 {
        return None;
    }
    let mut k = 1usize;
    while 4 * k.pow(3) < n {
        k += 1;
    }
    let length = (n as f64 * PI / (6.0 * phi)).cbrt();
    let a = length / k as f64;
    // A gap of at least 1e-6 d between nearest sites (the engine refuses touching spheres).
    if a / 2f64.sqrt() < 1.0 + 1e-6 {
        return None;
    }
    let sites = 4 * k.pow(3);
    let mut rng = Rng::seed_from(seed);
    // A partial Fisher–Yates shuffle picks n distinct sites; sorting them keeps the lattice
    // order (neighbours in space close in memory).
    let mut order: Vec<usize> = (0..sites).collect();
    for m in 0..n.min(sites - 1) {
        let pick = m + ((rng.uniform() * (sites - m) as f64) as usize).min(sites - m - 1);
        order.swap(m, pick);
    }
    let mut chosen = order[..n].to_vec();
    chosen.sort_unstable();
    let basis = [[0.0, 0.0, 0.0], [0.5, 0.5, 0.0], [0.5, 0.0, 0.5], [0.0, 0.5, 0.5]];
    let mut particles = Vec::with_capacity(n);
    for site in chosen {
        let (cell, b) = (site / 4, basis[site % 4]);
        let (ix, iy, iz) = (cell / (k * k), (cell / k) % k, cell % k);
        // Offset by a quarter cell, so that no sphere sits on a face of the box.
        let position =
            Vec3::new((ix as f64 + b[0] + 0.25) * a, (iy as f64 + b[1] + 0.25) * a, (iz as f64 + b[2] + 0.25) * a);
        let velocity = Vec3::new(rng.normal(), rng.normal(), rng.normal());
        particles.push(Particle::solid_sphere(particles.len() as u64, position, velocity, 0.5, 1.0));
    }
    let mean = particles.iter().map(|p| p.velocity).sum::<Vec3>() / n as f64;
    for p in &mut particles {
        p.velocity -= mean;
    }
    Some((particles, length))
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

    /// The FCC start holds exactly n spheres for n = 1, 1000 (1000 of 4·7³ = 1372 sites) and
    /// 6912 (a full lattice, k = 12) at its solid fraction n (π/6)/L³, inside the box, no two
    /// closer than the nearest-site distance a/√2 (minimum image, all pairs for n = 1000), and
    /// with no momentum; it refuses a fraction where the spheres would touch.
    #[test]
    fn the_fcc_gas_has_exactly_n_spheres_apart() {
        for (n, phi) in [(1usize, 0.1), (1000, 0.1), (6912, 0.3)] {
            let (particles, length) = super::fcc_gas(n, phi, 3).unwrap();
            assert_eq!(particles.len(), n);
            let fraction = n as f64 * std::f64::consts::PI / 6.0 / length.powi(3);
            assert!((fraction - phi).abs() < 1e-12 * phi, "n {n}: phi {fraction}");
            assert!(particles.iter().all(|p| (0..3).all(|c| p.position[c] > 0.0 && p.position[c] < length)));
            let momentum: dem_core::Vec3 = particles.iter().map(|p| p.velocity).sum();
            assert!(momentum.norm() < 1e-9, "n {n}: momentum {momentum:?}");
            if n == 1000 {
                // k = 7 (4·6³ = 864 < 1000 ≤ 4·7³): nearest sites a/√2 apart, a = L/7.
                let nearest = length / 7.0 / 2f64.sqrt();
                for (m, p) in particles.iter().enumerate() {
                    for q in &particles[m + 1..] {
                        let mut r = q.position - p.position;
                        for c in 0..3 {
                            r[c] -= length * (r[c] / length).round();
                        }
                        assert!(r.norm() > nearest * (1.0 - 1e-12), "two spheres {} apart", r.norm());
                    }
                }
            }
        }
        // A full lattice touches at φ = π√2/6 ≈ 0.7405.
        assert!(super::fcc_gas(4000, 0.75, 1).is_none());
        assert!(super::fcc_gas(0, 0.1, 1).is_none());
    }
}
