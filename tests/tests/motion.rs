//! Walls moved by any `dem_core::motion::Motion` (`WallMotion::custom`): a motion type of the
//! test's own drives the base exactly; a table of the paper's sinusoid drives it within the
//! table's interpolation error; a base sliding in its own plane drags a sphere resting on it to
//! the rolling speed a belt gives, `2u/7` (closed form below, not the code's).

use dem_core::motion::{Motion, MotionBounds, TableEnd, TableMotion};
use dem_core::{PeriodicBox, PlaneWall, Simulation, Vec3, WallFacing, WallMotion};
use dem_integrators::VelocityVerlet;
use dem_tests::{Model, lsd_contact_time, lsd_parameters, unit_sphere};
use std::f64::consts::TAU;

type Sim = Simulation<Model, VelocityVerlet>;

/// A motion of the test's own: `z(t) = c t²` for `t < 1`, then at rest (a jerk-free start is
/// not needed here: the engine only reads the values).
#[derive(Debug)]
struct Parabola {
    c: f64,
}

impl Motion for Parabola {
    fn displacement(&self, t: f64) -> Vec3 {
        let t = t.min(1.0);
        Vec3::new(0.0, 0.0, self.c * t * t)
    }
    fn velocity(&self, t: f64) -> Vec3 {
        Vec3::new(0.0, 0.0, if t < 1.0 { 2.0 * self.c * t } else { 0.0 })
    }
    fn acceleration(&self, t: f64) -> Vec3 {
        Vec3::new(0.0, 0.0, if t < 1.0 { 2.0 * self.c } else { 0.0 })
    }
    fn bounds(&self) -> MotionBounds {
        MotionBounds { displacement: self.c.abs(), speed: 2.0 * self.c.abs(), acceleration: 2.0 * self.c.abs() }
    }
}

/// A belt: the plane slides along x at speed `u`.
#[derive(Debug)]
struct Belt {
    u: f64,
}

impl Motion for Belt {
    fn displacement(&self, t: f64) -> Vec3 {
        Vec3::new(self.u * t, 0.0, 0.0)
    }
    fn velocity(&self, _t: f64) -> Vec3 {
        Vec3::new(self.u, 0.0, 0.0)
    }
    fn acceleration(&self, _t: f64) -> Vec3 {
        Vec3::zeros()
    }
    fn bounds(&self) -> MotionBounds {
        MotionBounds { displacement: f64::INFINITY, speed: self.u.abs(), acceleration: 0.0 }
    }
}

fn one_sphere(motion: WallMotion, z: f64, velocity: Vec3, dt: f64, kn: f64, mu: f64) -> Sim {
    let model = lsd_parameters(kn, 0.9, 2.0 / 7.0, mu).build().expect("valid");
    let base = PlaneWall { name: "base".into(), height: 0.0, facing: WallFacing::Up, motion, model };
    Simulation::builder(vec![unit_sphere(0, Vec3::new(2.0, 2.0, z), velocity)], PeriodicBox::new(4.0, 4.0), model)
        .wall(base)
        .time_step(dt)
        .build()
        .expect("valid set-up")
}

#[test]
fn a_motion_of_ones_own_drives_the_base_exactly() {
    let dt = 1e-4;
    let mut sim = one_sphere(WallMotion::custom(Parabola { c: 0.25 }), 3.0, Vec3::zeros(), dt, 1e4, 0.3);
    for _ in 0..30 {
        sim.run(500).expect("runs");
        let t = sim.time();
        let expected = 0.25 * t.min(1.0) * t.min(1.0);
        let state = sim.wall_state(0);
        assert_eq!(state.height, expected, "base_z at t = {t}");
        assert_eq!(state.velocity.z, if t < 1.0 { 0.5 * t } else { 0.0 });
    }
}

/// The paper's drive tabulated 64 times per period (repeating): the base follows the sinusoid
/// within the table's error, and a sphere bouncing on it within a small multiple of it.
#[test]
fn a_table_of_the_sinusoid_drives_the_base_as_the_sinusoid_does() {
    let (amplitude, frequency) = (0.05, 2.0);
    let n = 64;
    let times: Vec<f64> = (0..=n).map(|k| k as f64 / (n as f64 * frequency)).collect();
    let mut values: Vec<f64> = times.iter().map(|&t| amplitude * (TAU * frequency * t).sin()).collect();
    values[n] = values[0];
    let table = TableMotion::new(Vec3::z(), times, values, TableEnd::Repeat).expect("a valid table");
    // Cubic Hermite with three-point slopes: |error| ≤ about h³ |x'''|/12 (h the spacing).
    let h = 1.0 / (n as f64 * frequency);
    let bound = h.powi(3) * amplitude * (TAU * frequency).powi(3) / 12.0;
    let dt = lsd_contact_time(1e4, 0.9, 1.0) / 50.0;
    let sine = WallMotion::Sinusoidal { amplitude, frequency, phase: 0.0 };
    let mut exact = one_sphere(sine, 1.2, Vec3::zeros(), dt, 1e4, 0.3);
    let mut tabled = one_sphere(WallMotion::custom(table), 1.2, Vec3::zeros(), dt, 1e4, 0.3);
    let mut worst_base = 0.0f64;
    let mut worst_sphere = 0.0f64;
    for _ in 0..(1.5 / dt / 20.0) as usize {
        exact.run(20).expect("runs");
        tabled.run(20).expect("runs");
        worst_base = worst_base.max((exact.wall_state(0).height - tabled.wall_state(0).height).abs());
        worst_sphere = worst_sphere.max((exact.particles()[0].position - tabled.particles()[0].position).norm());
    }
    assert!(worst_base <= bound, "base off by {worst_base}, table bound {bound}");
    assert!(worst_sphere < 20.0 * bound, "sphere off by {worst_sphere} (table bound {bound})");
    assert!(exact.particles()[0].position.z < 1.0, "the sphere has landed and bounced");
}

/// A base sliding at `u` under a sphere at rest on it: friction speeds the sphere up and spins
/// it back until its contact point moves with the belt, `v − R ω_y = u`; with
/// `m v = F t`, `I ω_y = −R F t` and `I = (2/5) m R²` that is `(7/2) v = u`: v = 2u/7. The
/// plane's height does not move.
#[test]
fn a_sliding_base_drags_a_sphere_to_two_sevenths_of_its_speed() {
    let (kn, u) = (1e5, 0.7);
    let dt = lsd_contact_time(kn, 0.9, 1.0) / 50.0;
    let mut sim = one_sphere(WallMotion::custom(Belt { u }), 0.5 - 1.0 / kn, Vec3::zeros(), dt, kn, 0.5);
    // Sliding lasts (2/7) u/(μ g) = 0.4 time units.
    sim.run((1.0 / dt) as u64).expect("runs");
    let p = sim.particles()[0];
    assert!((p.velocity.x - 2.0 * u / 7.0).abs() < 1e-2 * u, "v = {} against 2u/7 = {}", p.velocity.x, 2.0 * u / 7.0);
    let slip = p.velocity.x - 0.5 * p.angular_velocity.y - u;
    assert!(slip.abs() < 1e-2 * u, "the contact point moves with the belt: slip {slip}");
    assert_eq!(sim.wall_state(0).height, 0.0);
}
