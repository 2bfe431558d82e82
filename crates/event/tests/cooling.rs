//! Homogeneous cooling of a smooth inelastic gas (constant e_n, no TC): Haff's law
//! `√(T₀/T) = 1 + t/τ_H`, `1/τ_H = (1 − e_n²) ω_E(T₀)/6` with Enskog's collision frequency
//! `ω_E = 4 n σ² g(σ) √(π T/m)` and the Carnahan–Starling `g(σ)` (Haff 1983; derivation in
//! docs/physics.md §10).
//!
//! 1000 spheres at φ = 0.05 in a periodic cube of side L = 21.9 σ. The mean free path is
//! `λ = 1/(√2 π n σ² g(σ)) = 2.2 σ`, so L ≈ 10 λ: below the length `2π λ/√(1 − e_n²)` (20 λ at
//! e_n = 0.95, 44 λ at 0.99) beyond which the shear and clustering instabilities of the cooling
//! gas set in (Goldhirsch & Zanetti, Phys. Rev. Lett. 70, 1619, 1993), so the gas stays
//! homogeneous while it cools tenfold.

use dem_contact::WaltonOperator;
use dem_core::{Particle, Vec3};
use dem_event::{EventBox, EventSimulation, lattice_gas};
use std::f64::consts::PI;

/// `T = m⟨|v − ⟨v⟩|²⟩/3` (the total momentum stays zero, so ⟨v⟩ is rounding).
fn temperature(particles: &[Particle]) -> f64 {
    let n = particles.len() as f64;
    let mean = particles.iter().map(|p| p.velocity).sum::<Vec3>() / n;
    particles.iter().map(|p| p.mass() * (p.velocity - mean).norm_squared()).sum::<f64>() / (3.0 * n)
}

#[test]
fn a_cooling_gas_follows_haffs_law() {
    let phi = 0.05;
    for restitution in [0.95, 0.99] {
        let (particles, length) = lattice_gas(10, phi, 3);
        let n = particles.len() as f64;
        let rule = WaltonOperator::new(restitution, -1.0, 0.0).unwrap();
        let domain = EventBox::periodic(Vec3::new(length, length, length));
        let mut sim = EventSimulation::new(&particles, domain, vec![], Vec3::zeros(), rule, 0.0).unwrap();
        // Five collisions per particle (two bodies each) to leave the lattice start.
        sim.run_events((5.0 * n / 2.0) as u64);
        let t0 = sim.time();
        let temperature_0 = temperature(&sim.particles_at(t0));
        let density = n / length.powi(3);
        let contact_value = (1.0 - phi / 2.0) / (1.0 - phi).powi(3);
        let enskog = 4.0 * density * contact_value * (PI * temperature_0).sqrt();
        let predicted = (1.0 - restitution * restitution) * enskog / 6.0;
        // Samples of √(T₀/T) at times spaced by a fiftieth of the time to cool tenfold by the
        // prediction (√10 − 1 = 2.16 τ_H), until T/T₀ ≤ 0.1.
        let spacing = (10f64.sqrt() - 1.0) / predicted / 50.0;
        let (mut times, mut values) = (Vec::new(), Vec::new());
        let mut t = t0;
        loop {
            t += spacing;
            sim.run_until(t).unwrap();
            let ratio = temperature(&sim.particles_at(t)) / temperature_0;
            times.push(t - t0);
            values.push((1.0 / ratio).sqrt());
            if ratio <= 0.1 {
                break;
            }
            assert!(times.len() < 1000, "e_n {restitution}: the gas did not cool tenfold");
        }
        // Least-squares line through (0, 1): slope = Σ t (y − 1) / Σ t².
        let slope = times.iter().zip(&values).map(|(t, y)| t * (y - 1.0)).sum::<f64>()
            / times.iter().map(|t| t * t).sum::<f64>();
        let relative = slope / predicted - 1.0;
        println!(
            "e_n {restitution}: 1/tau_H fitted {slope:.6e}, Haff-Enskog {predicted:.6e} ({:+.2} %), {} samples, {} collisions",
            100.0 * relative,
            times.len(),
            sim.counts().pair_collisions
        );
        assert!(relative.abs() < 0.03, "e_n {restitution}: 1/tau_H = {slope} vs {predicted}");
    }
}
