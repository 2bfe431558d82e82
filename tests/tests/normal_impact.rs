//! Head-on collisions of the LSD model against the closed forms of docs/physics.md §1.1.
//!
//! `k_n = 1e8`, `e_n = 0.95`, `Δt = t_c/100`. The restitution is measured from the normal
//! relative velocity before and after the contact; the contact duration from the linearly
//! interpolated zero crossings of the overlap (docs/physics.md §5.3), and compared with
//! `π/√(k_n/m* − (c_n/2m*)²)`, `m* = m/2` for a pair and `m` for a sphere on a wall.
//!
//! The contact starts at eight phases within a step. The measured restitution depends on where
//! the last step of the contact falls: the unclipped dashpot makes the normal force jump from
//! `−c_n e v_n` to 0 at separation, an impulse uncertainty of up to `c_n e v_n Δt`, i.e. a
//! relative error in `e_n` of up to `2ζω₀Δt ≈ 1.0e-3` at `Δt = t_c/100`. The 0.2 % tolerance
//! covers that with a factor of two; the contact time is off by `≈ 3e-4` (half-step dashpot
//! velocity and Verlet's phase error), well within 0.5 %.

use dem_core::{PeriodicBox, Vec3, WallFacing};
use dem_tests::{ContactTimer, lsd, lsd_contact_time, simulation, static_wall, unit_sphere};

const KN: f64 = 1.0e8;
const E: f64 = 0.95;

struct Measured {
    restitution: f64,
    duration: f64,
    expected_duration: f64,
}

/// Two unit spheres approaching along `x` at relative speed `speed`, a gap of `20 + phase` steps'
/// travel apart, in a large periodic box without gravity or walls.
fn pair_collision(speed: f64, phase: f64) -> Measured {
    let model = lsd(KN, E, 2.0 / 7.0, 0.5);
    let m_eff = 0.5;
    let t_c = lsd_contact_time(KN, E, m_eff);
    let dt = t_c / 100.0;
    let gap = (20.0 + phase) * speed * dt;
    let particles = vec![
        unit_sphere(0, Vec3::new(9.5 - 0.5 * gap, 10.0, 5.0), Vec3::new(0.5 * speed, 0.0, 0.0)),
        unit_sphere(1, Vec3::new(10.5 + 0.5 * gap, 10.0, 5.0), Vec3::new(-0.5 * speed, 0.0, 0.0)),
    ];
    let mut sim = simulation(particles, PeriodicBox::new(20.0, 20.0), model, vec![], Vec3::zeros(), 0.1, dt);
    let mut timer = ContactTimer::default();
    let overlap = |sim: &dem_tests::Sim| {
        let p = sim.particles();
        1.0 - (p[1].position - p[0].position).norm()
    };
    timer.record(sim.time(), overlap(&sim));
    for _ in 0..1000 {
        sim.step().unwrap();
        timer.record(sim.time(), overlap(&sim));
        if timer.end.is_some() {
            break;
        }
    }
    // A few more steps clear of contact: the velocities are final.
    sim.run(5).unwrap();
    assert_eq!(sim.statistics().pair_contacts, 0);
    let p = sim.particles();
    let n = (p[1].position - p[0].position).normalize();
    let approach_after = (p[0].velocity - p[1].velocity).dot(&n);
    Measured {
        restitution: -approach_after / speed,
        duration: timer.duration().expect("the contact ended"),
        expected_duration: t_c,
    }
}

/// A unit sphere falling at speed `speed` onto a static base at `z = 0`, without gravity.
fn wall_collision(speed: f64, phase: f64) -> Measured {
    let model = lsd(KN, E, 2.0 / 7.0, 0.5);
    let m_eff = 1.0;
    let t_c = lsd_contact_time(KN, E, m_eff);
    let dt = t_c / 100.0;
    let gap = (20.0 + phase) * speed * dt;
    let particles = vec![unit_sphere(0, Vec3::new(10.0, 10.0, 0.5 + gap), Vec3::new(0.0, 0.0, -speed))];
    let base = static_wall("base", 0.0, WallFacing::Up, model);
    let mut sim = simulation(particles, PeriodicBox::new(20.0, 20.0), model, vec![base], Vec3::zeros(), 0.1, dt);
    let mut timer = ContactTimer::default();
    let overlap = |sim: &dem_tests::Sim| 0.5 - sim.particles()[0].position.z;
    timer.record(sim.time(), overlap(&sim));
    for _ in 0..1000 {
        sim.step().unwrap();
        timer.record(sim.time(), overlap(&sim));
        if timer.end.is_some() {
            break;
        }
    }
    sim.run(5).unwrap();
    assert_eq!(sim.statistics().wall_contacts, 0);
    Measured {
        restitution: sim.particles()[0].velocity.z / speed,
        duration: timer.duration().expect("the contact ended"),
        expected_duration: t_c,
    }
}

fn check(label: &str, m: &Measured) {
    let e_err = (m.restitution - E).abs() / E;
    let t_err = (m.duration - m.expected_duration).abs() / m.expected_duration;
    println!(
        "{label}: e = {:.6} (rel. err {:.2e}), t_c = {:.6e} vs {:.6e} (rel. err {:.2e})",
        m.restitution, e_err, m.duration, m.expected_duration, t_err
    );
    assert!(e_err < 2e-3, "{label}: e_n = {} is not within 0.2 % of {E}", m.restitution);
    assert!(t_err < 5e-3, "{label}: t_c = {} is not within 0.5 % of {}", m.duration, m.expected_duration);
}

#[test]
fn pair_restitution_and_contact_time() {
    // docs/physics.md §1.1 table: t_c = 2.22174e-4 for the pair; a check of the closed form itself.
    assert!((lsd_contact_time(KN, E, 0.5) / 2.22174e-4 - 1.0).abs() < 1e-5);
    for speed in [1.0, 0.1, 0.01] {
        for k in 0..8 {
            let phase = k as f64 / 8.0;
            check(&format!("pair v_n = {speed} phase {phase}"), &pair_collision(speed, phase));
        }
    }
}

#[test]
fn wall_restitution_and_contact_time() {
    // docs/physics.md §1.1 table: t_c = 3.14201e-4 for a sphere on a wall.
    assert!((lsd_contact_time(KN, E, 1.0) / 3.14201e-4 - 1.0).abs() < 1e-5);
    for speed in [1.0, 0.1, 0.01] {
        for k in 0..8 {
            let phase = k as f64 / 8.0;
            check(&format!("wall v_n = {speed} phase {phase}"), &wall_collision(speed, phase));
        }
    }
}
