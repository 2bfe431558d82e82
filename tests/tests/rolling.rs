//! Rolling resistance through the engine: the constant directional torque (model A of Ai,
//! Chen, Rotter & Ooi 2011) of the LSD law, `C = −μ_r R* F_ne ω_r/|ω_r|`.
//!
//! A unit sphere (R = 1/2, m = 1, I = 2/5 m R² = 1/10) rolls without slip on a static base
//! under g = 1. With the rolling torque `M = μ_r R m g` about its centre (R* = R on a plane)
//! and the friction force `F` at the contact, `m v̇ = F`, `I ω̇ = −R F − M` and `v = R ω` give
//! `v̇ = −M R/(I + m R²) = −(5/7) μ_r g`: it stops after `v₀/((5/7) μ_r g)` having travelled
//! `7 v₀²/(10 μ_r g)`. These closed forms are written out below, not taken from the code.
//!
//! The sphere also spins about the normal (a twist, which the model does not resist): a law
//! that forgot to project the relative spin onto the tangent plane would brake the rolling
//! by `ω_y/|ω|` only and brake the twist too, and fail every test here.

use dem_contact::{Composite, ContactModel, NoRolling};
use dem_core::{LatticeBed, Particle, PeriodicBox, PlaneWall, Rng, Simulation, Vec3, WallFacing, WallMotion};
use dem_integrators::VelocityVerlet;
use dem_tests::{Model, lsd_contact_time, lsd_parameters, particle_bits, simulation, static_wall, unit_sphere};
use std::f64::consts::PI;

const KN: f64 = 1.0e6;
const E: f64 = 0.9;
const KAPPA: f64 = 0.75;
const MU: f64 = 0.5;
const MU_R: f64 = 0.1;
const V0: f64 = 0.5;
const TWIST: f64 = 2.0;
const G: f64 = 1.0;

/// The rolling sphere's run: samples of time, x, v_x and ω_y, and the time step.
struct Rolling {
    dt: f64,
    t: Vec<f64>,
    x: Vec<f64>,
    v: Vec<f64>,
    spin: Vec<f64>,
    twist: Vec<f64>,
}

impl Rolling {
    /// Index of the first sample whose spin about y is no longer positive.
    fn first_spin_reversal(&self) -> usize {
        self.spin.iter().position(|&w| w <= 0.0).expect("the spin changes sign")
    }
}

/// The tangential dashpot c_t (m √(g/d)) that damps the tangential spring of the sphere held
/// by its spin (mass m = 1 on k_t = κ k_n) with damping ratio 1/2.
fn tangential_dashpot() -> f64 {
    2.0 * 0.5 * (KAPPA * KN).sqrt()
}

/// Rolls the unit sphere from `v₀` (ω_y = v₀/R, ω_z = TWIST) for `duration` (time).
fn roll(mu_r: f64, duration: f64) -> Rolling {
    let mut parameters = lsd_parameters(KN, E, KAPPA, MU);
    parameters.tangential_damping = tangential_dashpot();
    parameters.rolling_friction = mu_r;
    let model = parameters.build().expect("valid");
    let base = static_wall("base", 0.0, WallFacing::Up, model);
    // Resting at the static overlap m g/k_n, so that the normal force is m g from the start.
    let mut sphere = unit_sphere(3, Vec3::new(2.0, 2.0, 0.5 - G / KN), Vec3::new(V0, 0.0, 0.0));
    sphere.angular_velocity = Vec3::new(0.0, V0 / 0.5, TWIST);
    let dt = lsd_contact_time(KN, E, 1.0) / 50.0;
    let mut sim =
        simulation(vec![sphere], PeriodicBox::new(4.0, 4.0), model, vec![base], Vec3::new(0.0, 0.0, -G), 0.1, dt);
    let steps = (duration / dt) as usize;
    let mut run = Rolling {
        dt,
        t: Vec::with_capacity(steps),
        x: Vec::with_capacity(steps),
        v: Vec::with_capacity(steps),
        spin: Vec::with_capacity(steps),
        twist: Vec::with_capacity(steps),
    };
    // The box is periodic: unwrap x.
    let (mut last_x, mut shift) = (2.0, 0.0);
    for _ in 0..steps {
        sim.step().expect("steps");
        let p = &sim.particles()[0];
        if p.position.x < last_x - 2.0 {
            shift += 4.0;
        }
        last_x = p.position.x;
        run.t.push(sim.time());
        run.x.push(p.position.x + shift - 2.0);
        run.v.push(p.velocity.x);
        run.spin.push(p.angular_velocity.y);
        run.twist.push(p.angular_velocity.z);
    }
    run
}

/// Least-squares slope of `y(t)`.
fn slope(t: &[f64], y: &[f64]) -> f64 {
    let n = t.len() as f64;
    let (mt, my) = (t.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let num: f64 = t.iter().zip(y).map(|(a, b)| (a - mt) * (b - my)).sum();
    let den: f64 = t.iter().map(|a| (a - mt) * (a - mt)).sum();
    num / den
}

/// Predicted deceleration (5/7) μ_r g, stopping time and distance 7 v₀²/(10 μ_r g).
fn predicted() -> (f64, f64, f64) {
    let deceleration = 5.0 / 7.0 * MU_R * G;
    (deceleration, V0 / deceleration, 7.0 * V0 * V0 / (10.0 * MU_R * G))
}

/// Rolling decelerates at (5/7) μ_r g: the slope of v(t) over the middle 80 % of the rolling
/// phase, to 1e-8 relative (measured: 2e-11; velocity Verlet integrates a constant
/// deceleration exactly, and the tangential spring's ringing from the start has decayed
/// before the window opens). The twist is not braked at all.
#[test]
fn rolling_sphere_decelerates_at_five_sevenths_mu_r_g() {
    let (deceleration, t_stop, _) = predicted();
    let run = roll(MU_R, t_stop + 0.5);
    let stop = run.first_spin_reversal();
    let window: Vec<usize> = (0..stop).filter(|&k| run.t[k] > 0.1 * t_stop && run.t[k] < 0.9 * t_stop).collect();
    let t: Vec<f64> = window.iter().map(|&k| run.t[k]).collect();
    let v: Vec<f64> = window.iter().map(|&k| run.v[k]).collect();
    let measured = -slope(&t, &v);
    assert!((measured / deceleration - 1.0).abs() < 1e-8, "deceleration {measured}, predicted {deceleration}");
    // Rolling without slip throughout: v = ω R (measured to 4e-16).
    for &k in &window {
        assert!(
            (run.v[k] - 0.5 * run.spin[k]).abs() < 1e-9,
            "slip {} at t = {}",
            run.v[k] - 0.5 * run.spin[k],
            run.t[k]
        );
    }
    assert!(run.twist.iter().all(|&w| w == TWIST), "the twist about the normal must not be resisted");
}

/// The distance to the first sign change of the spin is 7 v₀²/(10 μ_r g), within
/// `v₀ Δt` (the step: the start and the detection of the reversal, each within a step)
/// plus the tangential spring's elongation under the rolling friction force,
/// `(5/7) μ_r m g / k_t` (the centre travels that much relative to the rolling contact
/// as the spring loads; it is 1e-7 here, v₀ Δt 3e-5). Measured: 2.7e-8.
#[test]
fn rolling_sphere_stops_at_seven_tenths_v0_squared_over_mu_r_g() {
    let (deceleration, t_stop, distance) = predicted();
    let run = roll(MU_R, t_stop + 0.5);
    let stop = run.first_spin_reversal();
    let tolerance = V0 * run.dt + deceleration / (KAPPA * KN);
    let travelled = run.x[stop];
    assert!(
        (travelled - distance).abs() < tolerance,
        "stopped after {travelled}, predicted {distance} (tolerance {tolerance}, at t = {} of {t_stop})",
        run.t[stop]
    );
}

/// After the spin first reverses, model A does not stop the sphere exactly: the torque
/// reverses with the spin, which jitters about zero. Once the tangential spring's ringing
/// from the stop has decayed (damping ratio 1/2: 0.05 time units are 20 e-folding times)
/// the centre's speed stays below (5/7) μ_r g Δt for the rest of the run (1 time unit), it
/// stays at the predicted stopping distance, and
/// the spin stays within a few steps' worth of torque of zero. Measured: |v| ≤ 6.3e-7 against
/// the bound 4.5e-6, |ω| ≤ 1.3e-6 against one step's 3.1e-5. Before the ringing decays |v|
/// reaches 4e-5, of the order of its amplitude (5/7) μ_r g/√(k_t/m) = 8e-5: model A holds
/// the spin, and only the tangential dashpot stops the centre.
#[test]
fn rolling_sphere_then_jitters_below_one_step_of_deceleration() {
    let (deceleration, t_stop, _) = predicted();
    let run = roll(MU_R, t_stop + 1.2);
    let stop = run.first_spin_reversal();
    let settled = run.t[stop] + 0.05;
    let bound = deceleration * run.dt;
    let after: Vec<usize> = (stop..run.t.len()).filter(|&k| run.t[k] > settled).collect();
    assert!(run.t[*after.last().unwrap()] > settled + 1.0);
    let worst = after.iter().map(|&k| run.v[k].abs()).fold(0.0, f64::max);
    assert!(worst < bound, "|v| reached {worst} after the stop, bound (5/7) mu_r g dt = {bound}");
    // And it stays where it stopped, at 7 v₀²/(10 μ_r g) within the tolerance of the stopping
    // test (the ringing moves it by 4e-5/√(k_t/m) = 5e-8 at most).
    let (_, _, distance) = predicted();
    let tolerance = V0 * run.dt + deceleration / (KAPPA * KN);
    for &k in &after {
        assert!((run.x[k] - distance).abs() < tolerance, "at {} at t = {}, stopped at {distance}", run.x[k], run.t[k]);
    }
    // The torque μ_r R m g changes the spin by μ_r R m g Δt / I per step.
    let spin_step = MU_R * 0.5 * G * run.dt / 0.1;
    let worst_spin = after.iter().map(|&k| run.spin[k].abs()).fold(0.0, f64::max);
    assert!(worst_spin < 2.0 * spin_step, "|ω| reached {worst_spin}, one step's change {spin_step}");
}

/// A pair's rolling torque is a pure couple: two spheres spinning differently collide
/// obliquely with rolling friction, and the total angular momentum about the origin,
/// Σ (m x × v + I ω), is conserved to rounding, 1e-10 relative (a couple applied to one
/// body only, or with the same sign to both, would change it by its impulse, about 0.2
/// here).
#[test]
fn pair_rolling_couple_conserves_angular_momentum() {
    let mut parameters = lsd_parameters(KN, E, KAPPA, MU);
    parameters.rolling_friction = 0.5;
    let model = parameters.build().expect("valid");
    let mut a = unit_sphere(1, Vec3::new(2.0, 2.0, 2.0), Vec3::new(0.5, 0.0, 0.0));
    let mut b = unit_sphere(2, Vec3::new(3.2, 2.3, 2.0), Vec3::new(-0.5, 0.0, 0.1));
    a.angular_velocity = Vec3::new(0.0, 0.0, 30.0);
    b.angular_velocity = Vec3::new(10.0, -20.0, 0.0);
    let momentum = |p: &[Particle]| -> Vec3 {
        p.iter().map(|q| q.position.cross(&q.velocity) / q.inverse_mass + q.angular_velocity / q.inverse_inertia).sum()
    };
    let dt = lsd_contact_time(KN, E, 0.5) / 50.0;
    let mut sim = simulation(vec![a, b], PeriodicBox::new(6.0, 6.0), model, vec![], Vec3::zeros(), 0.1, dt);
    let before = momentum(sim.particles());
    let spins_before: Vec<Vec3> = sim.particles().iter().map(|p| p.angular_velocity).collect();
    sim.run((1.0 / dt) as u64).expect("steps");
    let after = momentum(sim.particles());
    assert!((after - before).norm() < 1e-10 * before.norm(), "L from {before} to {after}");
    let spun: f64 = sim.particles().iter().zip(&spins_before).map(|(p, w)| (p.angular_velocity - w).norm()).sum();
    assert!(spun > 0.1, "the spins changed by only {spun}: no contact?");
}

/// A small shaken bed with the contact law `model` on particles and base.
fn bed<M: ContactModel>(model: M, threads: usize) -> Simulation<M, VelocityVerlet> {
    let domain = PeriodicBox::new(6.0, 6.0);
    let particles = LatticeBed {
        count: 120,
        diameter: 1.0,
        polydispersity: 0.1,
        density: 6.0 / PI,
        bottom: 0.6,
        top: 40.0,
        layer_spacing: 1.2,
        velocity_spread: 1.0,
    }
    .place(&domain, &mut Rng::seed_from(11))
    .expect("the bed fits");
    let base = PlaneWall {
        name: "base".into(),
        height: 0.0,
        facing: WallFacing::Up,
        motion: WallMotion::Sinusoidal { amplitude: 0.3, frequency: 2.26, phase: 0.0 },
        model: model.clone(),
    };
    let dt = lsd_contact_time(1.0e5, 0.95, 0.5) / 10.0;
    let mut sim = Simulation::builder(particles, domain, model)
        .wall(base)
        .gravity(Vec3::new(0.0, 0.0, -1.0))
        .skin(0.2)
        .time_step(dt)
        .spatial_sort_interval(0)
        .build()
        .expect("valid set-up");
    sim.set_threads(threads).expect("threads");
    sim
}

fn bits<M: ContactModel>(sim: &Simulation<M, VelocityVerlet>) -> Vec<Vec<u64>> {
    let mut particles = sim.particles().to_vec();
    particles.sort_by_key(|p| p.id);
    particles.iter().map(particle_bits).collect()
}

/// μ_r = 0 is today's law bit for bit: a shaken bed with the LSD law at `rolling_friction =
/// 0` and the same law with no rolling part at all ([`NoRolling`]) give identical positions,
/// velocities, spins, forces and torques after 3000 steps, on one and on two threads; with
/// μ_r = 0.1 they differ (so the comparison sees the rolling torque).
#[test]
fn zero_rolling_friction_is_bit_identical_to_no_rolling() {
    let with = |mu_r: f64| -> Model {
        let mut p = lsd_parameters(1.0e5, 0.95, 0.75, 0.5);
        p.rolling_friction = mu_r;
        p.build().expect("valid")
    };
    let zero = with(0.0);
    let none = Composite { normal: zero.normal, tangential: zero.tangential, rolling: NoRolling };
    for threads in [1, 2] {
        let mut a = bed(zero, threads);
        let mut b = bed(none, threads);
        let mut c = bed(with(0.1), threads);
        for _ in 0..3 {
            a.run(1000).expect("steps");
            b.run(1000).expect("steps");
            c.run(1000).expect("steps");
            assert_eq!(bits(&a), bits(&b), "threads {threads}, step {}", a.step_count());
        }
        assert_ne!(bits(&a), bits(&c), "rolling friction 0.1 changed nothing");
    }
}
