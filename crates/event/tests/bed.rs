//! A small vibrated bed driven event by event: 196 rough inelastic spheres (Walton's operator,
//! e_n = 0.95, μ = 0.5, β₀ = 0.35, the TC model with t_c = 3e-4 τ, a soft wall contact's
//! duration at k_n = 1e8) on a base shaken at the paper's Γ = 60 (A = 0.3 d) under a lid at
//! 60 d, periodic 8 d × 8 d. After 40 cycles the bed is fluidised (its centre of mass well above
//! the packed bed's), no sphere has left the box, no pair overlaps by more than 1e-10 d at the
//! samples, and collisions with the base and between spheres both happened.

use dem_contact::WaltonOperator;
use dem_core::{Particle, Rng, Vec3, WallFacing, WallMotion};
use dem_event::{EventBox, EventSimulation, HardPlane, PlaneRule};
use std::f64::consts::TAU;

#[test]
fn a_shaken_bed_fluidises_without_overlaps() {
    let (lx, ly, per_side, layers) = (8.0, 8.0, 7, 4);
    let (amplitude, gamma): (f64, f64) = (0.3, 60.0);
    let frequency = (gamma / amplitude).sqrt() / TAU;
    let mut rng = Rng::seed_from(4);
    let spacing = lx / per_side as f64;
    let mut particles = Vec::new();
    for layer in 0..layers {
        for ix in 0..per_side {
            for iy in 0..per_side {
                let position =
                    Vec3::new((ix as f64 + 0.5) * spacing, (iy as f64 + 0.5) * spacing, 1.0 + 1.1 * layer as f64);
                let velocity = 0.1 * Vec3::new(rng.normal(), rng.normal(), rng.normal());
                particles.push(Particle::solid_sphere(particles.len() as u64, position, velocity, 0.5, 1.0));
            }
        }
    }
    let lid_height = 60.0;
    let walls = vec![
        HardPlane {
            name: "base".into(),
            height: 0.0,
            facing: WallFacing::Up,
            motion: WallMotion::Sinusoidal { amplitude, frequency, phase: 0.0 },
            rule: PlaneRule::Particles,
            rest_speed: 0.0,
        },
        HardPlane {
            name: "lid".into(),
            height: lid_height,
            facing: WallFacing::Down,
            motion: WallMotion::Fixed,
            rule: PlaneRule::Particles,
            rest_speed: 0.0,
        },
    ];
    let rule = WaltonOperator::new(0.95, 0.35, 0.5).unwrap();
    let domain = EventBox::bed(lx, ly, -amplitude, lid_height);
    let mut sim = EventSimulation::new(&particles, domain, walls, Vec3::new(0.0, 0.0, -1.0), rule, 3e-4).unwrap();
    let period = 1.0 / frequency;
    let mut worst_overlap: f64 = 0.0;
    for cycle in 1..=40 {
        let t = cycle as f64 * period;
        sim.run_until(t).unwrap();
        let state = sim.particles_at(t);
        for (k, a) in state.iter().enumerate() {
            for b in &state[k + 1..] {
                let mut r = b.position - a.position;
                r.x -= lx * (r.x / lx).round();
                r.y -= ly * (r.y / ly).round();
                worst_overlap = worst_overlap.max(1.0 - r.norm());
            }
            let base = amplitude * (TAU * frequency * t).sin();
            assert!(
                a.position.z - 0.5 >= base - 1e-10 && a.position.z + 0.5 <= lid_height + 1e-10,
                "cycle {cycle}: particle {} at z = {} (base at {base})",
                a.id,
                a.position.z
            );
        }
    }
    let state = sim.particles_at(sim.time());
    let z_cm = state.iter().map(|p| p.position.z).sum::<f64>() / state.len() as f64;
    let counts = sim.counts();
    println!(
        "z_cm = {z_cm:.3} d; {} pair, {} wall collisions ({} under TC), {} cell crossings; worst overlap {worst_overlap:.2e}",
        counts.pair_collisions, counts.wall_collisions, counts.tc_collisions, counts.cell_crossings
    );
    assert!(worst_overlap < 1e-10, "a pair overlapped by {worst_overlap}");
    // The packed bed's centre of mass is about 0.5 + 4 layers × 0.55 ≈ 2.7 d.
    assert!(z_cm > 4.0, "the bed did not fluidise: z_cm = {z_cm}");
    assert!(counts.pair_collisions > 1000 && counts.wall_collisions > 100, "{counts:?}");
}
