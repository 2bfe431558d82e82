//! The elastic, smooth hard-sphere gas (periodic in x, y and z, no gravity): what kinetic
//! theory says of it, checked against the engine. Energy and momentum are conserved by every
//! collision, no pair ever overlaps, and the collision frequency per particle is Enskog's
//! `ω_E = 4 n σ² g(σ) √(π T/m)` with `T = m⟨v_x²⟩` and the Carnahan–Starling contact value
//! `g(σ) = (1 − φ/2)/(1 − φ)³` (Chapman and Cowling, *The Mathematical Theory of Non-uniform
//! Gases*, 3rd ed., §16.5; Carnahan and Starling, J. Chem. Phys. 51, 635, 1969).

use dem_contact::WaltonOperator;
use dem_core::{Particle, Rng, Vec3};
use dem_event::{EventBox, EventSimulation, lattice_gas};
use std::f64::consts::PI;

fn smooth_elastic() -> WaltonOperator {
    WaltonOperator::new(1.0, -1.0, 0.0).unwrap()
}

fn kinetic_energy(particles: &[Particle]) -> f64 {
    particles.iter().map(|p| 0.5 * p.mass() * p.velocity.norm_squared()).sum()
}

/// The smallest centre distance over all pairs at time `t`, minimum image (O(N²): N = 1000).
fn closest_pair(particles: &[Particle], length: f64) -> f64 {
    let mut closest = f64::INFINITY;
    for (k, a) in particles.iter().enumerate() {
        for b in &particles[k + 1..] {
            let mut r = b.position - a.position;
            for c in 0..3 {
                r[c] -= length * (r[c] / length).round();
            }
            closest = closest.min(r.norm());
        }
    }
    closest
}

/// 10⁶ collisions of 1000 spheres at φ = 0.2: the kinetic energy stays within 1e-10 of its
/// start relative, the momentum within 1e-10 of Σ m|v|, spins stay zero (to rounding), and at the
/// checkpoints no pair is closer than σ(1 − 1e-10).
#[test]
fn elastic_gas_conserves_energy_and_momentum_over_a_million_collisions() {
    let (particles, length) = lattice_gas(10, 0.2, 11);
    let e0 = kinetic_energy(&particles);
    let scale: f64 = particles.iter().map(|p| p.mass() * p.velocity.norm()).sum();
    let domain = EventBox::periodic(Vec3::new(length, length, length));
    let mut sim = EventSimulation::new(&particles, domain, vec![], Vec3::zeros(), smooth_elastic(), 0.0).unwrap();
    let mut collisions = 0;
    let mut checks = 0;
    while collisions < 1_000_000 {
        sim.run_events(100_000);
        collisions = sim.counts().pair_collisions;
        let now = sim.time();
        let state = sim.particles_at(now);
        let e = kinetic_energy(&state);
        assert!(((e - e0) / e0).abs() < 1e-10, "after {collisions} collisions: energy {e} vs {e0}");
        let momentum: Vec3 = state.iter().map(|p| p.velocity * p.mass()).sum();
        assert!(momentum.norm() < 1e-10 * scale, "after {collisions} collisions: momentum {momentum:?}");
        // Smooth: no spin but the rounding of n̂ × (impulse along n̂), ~1e-17 per collision.
        let spin = state.iter().map(|p| p.angular_velocity.norm()).fold(0.0, f64::max);
        assert!(spin < 1e-12, "after {collisions} collisions: a spin of {spin}");
        if checks < 3 {
            let closest = closest_pair(&state, length);
            assert!(closest > 1.0 - 1e-10, "after {collisions} collisions: two centres {closest} apart");
            checks += 1;
        }
    }
    assert_eq!(sim.counts().wall_collisions, 0);
    assert!(sim.counts().cell_crossings > 0);
}

/// Enskog's collision frequency `ω_E = 4 n σ² g(σ) √(π T/m)` per particle, measured as
/// `2 × pair collisions / (N t)` after 20 collisions per particle of equilibration, within
/// 3 % at φ = 0.05, 0.2 and 0.35 (the statistical error of 3×10⁵ collisions is 0.2 %).
#[test]
fn collision_frequency_is_enskogs() {
    for phi in [0.05, 0.2, 0.35] {
        let (particles, length) = lattice_gas(10, phi, 5);
        let n_particles = particles.len() as f64;
        let domain = EventBox::periodic(Vec3::new(length, length, length));
        let mut sim = EventSimulation::new(&particles, domain, vec![], Vec3::zeros(), smooth_elastic(), 0.0).unwrap();
        sim.run_events((20.0 * n_particles) as u64 / 2 * 3);
        // Past equilibration: measure over a fixed time window from here.
        let (t0, c0) = (sim.time(), sim.counts().pair_collisions);
        let state = sim.particles_at(t0);
        let temperature = state.iter().map(|p| p.mass() * p.velocity.x.powi(2)).sum::<f64>() / n_particles;
        let t_y = state.iter().map(|p| p.mass() * p.velocity.y.powi(2)).sum::<f64>() / n_particles;
        let t_z = state.iter().map(|p| p.mass() * p.velocity.z.powi(2)).sum::<f64>() / n_particles;
        let temperature = (temperature + t_y + t_z) / 3.0;
        let density = n_particles / length.powi(3);
        let contact_value = (1.0 - phi / 2.0) / (1.0 - phi).powi(3);
        let enskog = 4.0 * density * contact_value * (PI * temperature).sqrt();
        // 300 collisions per particle.
        let window = 300.0 / enskog;
        sim.run_until(t0 + window).unwrap();
        let collisions = (sim.counts().pair_collisions - c0) as f64;
        let measured = 2.0 * collisions / (n_particles * window);
        let relative = measured / enskog - 1.0;
        println!("phi {phi}: omega {measured:.5} vs Enskog {enskog:.5} ({:+.2} %)", 100.0 * relative);
        assert!(relative.abs() < 0.03, "phi {phi}: collision frequency {measured} vs Enskog {enskog}");
    }
}

/// The error function, Abramowitz & Stegun 7.1.26 (absolute error below 1.5e-7: far below
/// the bin probabilities' statistical resolution here).
fn erf(x: f64) -> f64 {
    let t = 1.0 / (1.0 + 0.327_591_1 * x.abs());
    let poly =
        t * (0.254_829_592 + t * (-0.284_496_736 + t * (1.421_413_741 + t * (-1.453_152_027 + t * 1.061_405_429))));
    let value = 1.0 - poly * (-x * x).exp();
    if x < 0.0 { -value } else { value }
}

/// Started far from equilibrium (every speed √3, directions random: a shell, not a
/// Maxwellian), the gas relaxes to the Maxwell distribution: a χ² test of v_x (and v_y, v_z)
/// against the Gaussian of variance T/m, on 10 samples spaced by 5 mean free times, 24 bins of
/// width 0.25 √(T/m) over ±3 √(T/m) plus two tails; χ² below 49.7 (23 degrees of freedom less
/// one for T, p = 0.001). The shell start scores hundreds on its 1000 values alone.
#[test]
fn the_gas_relaxes_to_the_maxwell_distribution() {
    let phi = 0.2;
    let (mut particles, length) = lattice_gas(10, phi, 17);
    let mut rng = Rng::seed_from(23);
    for p in &mut particles {
        let direction = Vec3::new(rng.normal(), rng.normal(), rng.normal()).normalize();
        p.velocity = direction * 3f64.sqrt();
    }
    let mean = particles.iter().map(|p| p.velocity).sum::<Vec3>() / particles.len() as f64;
    for p in &mut particles {
        p.velocity -= mean;
    }
    let chi_square = |values: &[f64], sigma: f64| {
        let bins = 24;
        let width = 0.25;
        let mut observed = vec![0usize; bins + 2];
        for &v in values {
            let u = v / sigma;
            let k = if u < -3.0 {
                0
            } else if u >= 3.0 {
                bins + 1
            } else {
                1 + (((u + 3.0) / width) as usize).min(bins - 1)
            };
            observed[k] += 1;
        }
        let cdf = |u: f64| 0.5 * (1.0 + erf(u / 2f64.sqrt()));
        let total = values.len() as f64;
        (0..bins + 2)
            .map(|k| {
                let (lo, hi) = match k {
                    0 => (f64::NEG_INFINITY, -3.0),
                    k if k == bins + 1 => (3.0, f64::INFINITY),
                    k => (-3.0 + (k - 1) as f64 * width, -3.0 + k as f64 * width),
                };
                let p = if lo.is_infinite() {
                    cdf(hi)
                } else if hi.is_infinite() {
                    1.0 - cdf(lo)
                } else {
                    cdf(hi) - cdf(lo)
                };
                let expected = p * total;
                (observed[k] as f64 - expected).powi(2) / expected
            })
            .sum::<f64>()
    };
    let shell: Vec<f64> = particles.iter().map(|p| p.velocity.x).collect();
    let shell_score = chi_square(&shell, 1.0);
    let domain = EventBox::periodic(Vec3::new(length, length, length));
    let mut sim = EventSimulation::new(&particles, domain, vec![], Vec3::zeros(), smooth_elastic(), 0.0).unwrap();
    // Relax: 20 collisions per particle.
    sim.run_events(10_000);
    let n = particles.len() as f64;
    let density = n / length.powi(3);
    let contact_value = (1.0 - phi / 2.0) / (1.0 - phi).powi(3);
    // T = 1 (the shell's ⟨v_x²⟩ = 1); the mean free time is 1/ω_E.
    let free_time = 1.0 / (4.0 * density * contact_value * PI.sqrt());
    let mut samples = [Vec::new(), Vec::new(), Vec::new()];
    let mut t = sim.time();
    for _ in 0..10 {
        t += 5.0 * free_time;
        sim.run_until(t).unwrap();
        for p in sim.particles_at(t) {
            for (k, axis) in samples.iter_mut().enumerate() {
                axis.push(p.velocity[k]);
            }
        }
    }
    let variance = samples.iter().flatten().map(|v| v * v).sum::<f64>() / (3.0 * samples[0].len() as f64);
    for (k, values) in samples.iter().enumerate() {
        let score = chi_square(values, variance.sqrt());
        println!("axis {k}: chi^2 = {score:.4} (the shell start: {shell_score:.0})");
        assert!(score < 49.7, "axis {k}: chi^2 = {score}");
    }
    assert!(shell_score > 200.0, "the shell start scored only {shell_score}: the test cannot tell");
}
