//! One sphere bouncing on a sinusoidally shaken base under gravity, against a reference
//! written here from scratch: the gap `z(t) − R − A sin(ωt)` scanned in small steps for a sign
//! change and bisected, the impact resolved by `v' = u + e (u − v)` with `u` the base's
//! velocity. The map is chaotic (errors grow about a hundredfold per impact at Γ = 60), so
//! only the first three impacts are compared.

use dem_contact::WaltonOperator;
use dem_core::{Particle, Vec3, WallFacing, WallMotion};
use dem_event::{EventBox, EventSimulation, HardPlane, PlaneRule};
use std::f64::consts::TAU;

const AMPLITUDE: f64 = 0.3;
const RADIUS: f64 = 0.5;

/// Frequency of the paper's shaking strength Γ = A ω²/g = 60 at A = 0.3 d (g = 1).
fn frequency() -> f64 {
    (60.0 / AMPLITUDE).sqrt() / TAU
}

/// The reference: impact times and post-impact velocities of a ball dropped from `z0` at
/// rest, by scan (step `h`) and bisection.
fn reference_impacts(z0: f64, restitution: f64, count: usize) -> Vec<(f64, f64)> {
    let omega = TAU * frequency();
    let base = |t: f64| AMPLITUDE * (omega * t).sin();
    let base_velocity = |t: f64| AMPLITUDE * omega * (omega * t).cos();
    let (mut t0, mut z, mut v) = (0.0f64, z0, 0.0f64);
    let gap = |t: f64, t0: f64, z: f64, v: f64| {
        let s = t - t0;
        z + v * s - 0.5 * s * s - RADIUS - base(t)
    };
    let mut impacts = Vec::new();
    let h = 1e-5;
    while impacts.len() < count {
        // Step off the impact just made: the ball recedes, so the gap opens first (by about
        // e × approach speed × h, far above rounding).
        let mut a = t0 + h;
        while gap(a, t0, z, v) > 0.0 {
            a += h;
        }
        let (mut lo, mut hi) = (a - h, a);
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if gap(mid, t0, z, v) > 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let t = lo;
        let v_in = v - (t - t0);
        let u = base_velocity(t);
        let v_out = u + restitution * (u - v_in);
        impacts.push((t, v_out));
        z = z + v * (t - t0) - 0.5 * (t - t0) * (t - t0);
        v = v_out;
        t0 = t;
    }
    impacts
}

#[test]
fn first_impacts_on_the_shaken_base_equal_the_reference() {
    let restitution = 0.9;
    let z0 = 2.0;
    let reference = reference_impacts(z0, restitution, 3);
    let ball = Particle::solid_sphere(0, Vec3::new(2.0, 2.0, z0), Vec3::zeros(), RADIUS, 1.0);
    let base = HardPlane {
        name: "base".into(),
        height: 0.0,
        facing: WallFacing::Up,
        motion: WallMotion::Sinusoidal { amplitude: AMPLITUDE, frequency: frequency(), phase: 0.0 },
        rule: PlaneRule::Particles,
        rest_speed: 0.0,
    };
    let rule = WaltonOperator::new(restitution, -1.0, 0.0).unwrap();
    let domain = EventBox::bed(4.0, 4.0, -AMPLITUDE, 40.0);
    let mut sim = EventSimulation::new(&[ball], domain, vec![base], Vec3::new(0.0, 0.0, -1.0), rule, 0.0).unwrap();
    sim.record_collisions(true);
    let mut impacts = Vec::new();
    while impacts.len() < 3 {
        assert!(sim.run_events(1) == 1, "the queue ran dry");
        for c in sim.take_collisions() {
            // No overlap after the impact: the ball at the base's height plus R, to 1e-10.
            let z = sim.particles_at(c.time)[0].position.z;
            let gap = z - RADIUS - AMPLITUDE * (TAU * frequency() * c.time).sin();
            assert!(gap > -1e-10, "impact at {}: overlap {}", c.time, -gap);
            impacts.push((c.time, c.after.0.velocity.z));
        }
    }
    for (k, ((t, v), (t_ref, v_ref))) in impacts.iter().zip(&reference).enumerate() {
        println!("impact {k}: t = {t:.12} (reference {t_ref:.12}), v = {v:.10} (reference {v_ref:.10})");
        assert!((t - t_ref).abs() < 1e-9, "impact {k}: time {t} vs {t_ref}");
        // A time error δt moves the base's velocity by A ω² δt = 60 δt.
        assert!((v - v_ref).abs() < 1e-7, "impact {k}: velocity {v} vs {v_ref}");
    }
}

/// The period-1 orbit of a ball on a sinusoidal plate `A sin(ωt)`: leaving and landing at the
/// same phase a period `T` apart means the same plate height, so the ball leaves at `gT/2`
/// and lands at `−gT/2`; with `v' = u + e (u − v)` the plate's velocity at impact is
/// `u = (1 − e) g T / (2 (1 + e))`, i.e. `cos φ* = π (1 − e)/((1 + e) Γ)` exactly (no small-
/// amplitude approximation). Stable for `Γ` above `π (1 − e)/(1 + e)` up to
/// `√((π(1−e)/(1+e))² + (2(1 + e²)/(1 + e)²)²)` (Holmes 1982); at e = 0.5, Γ = 1.2 (between 1.047
/// and 1.527) the orbit at `φ* = +acos(…)` (plate above its mean, rising and decelerating) is
/// stable and its twin at `−φ*` not: a ball started near the twin ends, within 300 impacts, on
/// the stable orbit: its last impacts a period apart and at cos φ* to 1e-9, sin φ* > 0.
#[test]
fn a_ball_locks_onto_the_period_one_orbit() {
    let (restitution, gamma, omega): (f64, f64, f64) = (0.5, 1.2, 4.0);
    let amplitude = gamma / (omega * omega);
    let frequency = omega / TAU;
    let period = TAU / omega;
    let predicted = std::f64::consts::PI * (1.0 - restitution) / ((1.0 + restitution) * gamma);
    // Started at rest 1 % above the apex of the unstable twin orbit, launched at −φ* (the
    // plate's phase shifted so that that flight starts at t = −T/2, its apex at t = 0).
    let launch = -predicted.acos();
    let plate_phase = launch + 0.5 * omega * period;
    let apex = amplitude * launch.sin() + RADIUS + period * period / 8.0;
    let ball = Particle::solid_sphere(0, Vec3::new(2.0, 2.0, 1.01 * apex), Vec3::zeros(), RADIUS, 1.0);
    let base = HardPlane {
        name: "base".into(),
        height: 0.0,
        facing: WallFacing::Up,
        motion: WallMotion::Sinusoidal { amplitude, frequency, phase: plate_phase },
        rule: PlaneRule::Particles,
        rest_speed: 0.0,
    };
    let rule = WaltonOperator::new(restitution, -1.0, 0.0).unwrap();
    let domain = EventBox::bed(4.0, 4.0, -amplitude, 20.0);
    let mut sim = EventSimulation::new(&[ball], domain, vec![base], Vec3::new(0.0, 0.0, -1.0), rule, 0.0).unwrap();
    sim.record_collisions(true);
    let mut times = Vec::new();
    while times.len() < 300 {
        assert!(sim.run_events(1) == 1, "the queue ran dry after {} impacts", times.len());
        times.extend(sim.take_collisions().iter().map(|c| c.time));
    }
    for pair in times[290..].windows(2) {
        assert!((pair[1] - pair[0] - period).abs() < 1e-9, "impacts {} apart, period {period}", pair[1] - pair[0]);
        let phase = omega * pair[1] + plate_phase;
        assert!((phase.cos() - predicted).abs() < 1e-9, "cos(phase) {} vs {predicted}", phase.cos());
    }
    let last = omega * times[299] + plate_phase;
    assert!(last.sin() > 0.0, "ended on the unstable branch: sin(phase) = {}", last.sin());
    println!(
        "period-1 orbit: cos(phase) = {:.12} (predicted {predicted:.12}), sin(phase) = {:.6}",
        last.cos(),
        last.sin()
    );
}
