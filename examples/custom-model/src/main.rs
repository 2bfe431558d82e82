//! A downstream program using the engine as a library with a contact law of its own
//! ([`law::ViscousRollingLaw`]): it checks that the law's rolling couple stops a rolling
//! sphere at the distance the rigid-body equations predict, drives a small vibrated bed with
//! it, bounces a sphere off a boundary shape of its own ([`boulder::Boulder`]), then
//! registers them for scenario files (module [`scenario`]: its own parameters in
//! `[contact.parameters]`) and runs `bed.toml` whole and stopped and resumed, comparing the
//! outputs. Exits with a failure status if a check fails (`.ci/run` runs it).
//!
//! Reduced units: lengths in particle diameters d, masses in particle masses m, times in
//! √(d/g), so g = 1.

mod boulder;
mod law;
mod scenario;

use dem_contact::ContactModel;
use dem_core::{Particle, PeriodicBox, PlaneWall, Rng, ShapeWall, Simulation, Vec3, WallFacing, WallMotion};
use law::ViscousRollingLaw;
use std::process::ExitCode;
use std::sync::Arc;

/// Moment-of-inertia factor of a solid sphere, `I = (2/5) m R²`.
const SOLID: f64 = 0.4;

fn main() -> ExitCode {
    let mut failures = Vec::new();
    if let Err(e) = rolling_sphere_stops() {
        failures.push(e);
    }
    if let Err(e) = vibrated_bed() {
        failures.push(e);
    }
    if let Err(e) = boulder_bounce() {
        failures.push(e);
    }
    if let Err(e) = scenario::scenario_run_stops_and_resumes() {
        failures.push(e);
    }
    if failures.is_empty() {
        println!("custom-model: all checks passed");
        ExitCode::SUCCESS
    } else {
        for f in &failures {
            eprintln!("custom-model: FAILED: {f}");
        }
        ExitCode::FAILURE
    }
}

/// A sphere rolling without slip on a fixed plane under the viscous couple `C = −η ω_r`.
///
/// With the rolling constraint `v = R ω`, the friction force `F` and the couple give
/// `m dv/dt = F`, `I dω/dt = −R F − η ω`, so `(I + m R²) dω/dt = −η ω`: the spin and the
/// speed decay as `exp(−t/τ)` with `τ = (I + m R²)/η = (7/5) m R²/η`, and the distance
/// rolled is `x(t) = v₀ τ (1 − e^{−t/τ})`, tending to `v₀ τ`. Without the couple the sphere
/// would roll on at `v₀` for ever, so the check fails for a law that drops its couple (or
/// for an engine that does not apply it).
fn rolling_sphere_stops() -> Result<(), String> {
    let (mass, radius, v0) = (1.0, 0.5, 0.5);
    let tau = 10.0;
    let inertia = SOLID * mass * radius * radius;
    let eta = (inertia + mass * radius * radius) / tau;
    let model = ViscousRollingLaw::with_restitution(1.0e5, 0.9, 2.0 / 7.0, 0.8, eta);
    let base = PlaneWall { name: "base".into(), height: 0.0, facing: WallFacing::Up, motion: WallMotion::Fixed, model };
    // Resting on the plane: overlap m g/k_n, rolling along x (v_x = R ω_y for a contact
    // point at −R ẑ).
    let settle = mass / model.normal_stiffness;
    let mut sphere =
        Particle::solid_sphere(0, Vec3::new(1.0, 1.0, radius - settle), Vec3::new(v0, 0.0, 0.0), radius, mass);
    sphere.angular_velocity = Vec3::new(0.0, v0 / radius, 0.0);
    let dt = model.contact_time(mass, radius, v0) / 50.0;
    let mut sim = Simulation::builder(vec![sphere], PeriodicBox::new(4.0, 4.0), model)
        .wall(base)
        .time_step(dt)
        .build()
        .map_err(|e| format!("set-up of the rolling sphere: {e}"))?;
    // Follow the centre through the periodic wraps by integrating its velocity.
    let (mut travelled, mut last_x) = (0.0, sim.particles()[0].position.x);
    let duration = 6.0 * tau;
    let steps = (duration / dt).round() as u64;
    let chunk = 1000;
    let mut done = 0;
    while done < steps {
        let n = chunk.min(steps - done);
        sim.run(n).map_err(|e| format!("rolling sphere: {e}"))?;
        done += n;
        let x = sim.particles()[0].position.x;
        let mut dx = x - last_x;
        dx -= 4.0 * (dx / 4.0).round();
        travelled += dx;
        last_x = x;
    }
    let t = sim.time();
    let predicted = v0 * tau * (1.0 - (-t / tau).exp());
    let p = &sim.particles()[0];
    let slip = p.velocity.x - radius * p.angular_velocity.y;
    println!(
        "rolling sphere: travelled {travelled:.6} d in {t:.3} (predicted {predicted:.6} d, limit v0 tau = {:.3} d); \
         speed {:.3e}, slip {slip:.2e}",
        v0 * tau,
        p.velocity.x
    );
    // The spring's elastic settling at the start (its deflection is of order μ m g/k_t) and
    // the plane's compliance shift the distance by far less than 1e-3 of it.
    let relative = (travelled - predicted).abs() / predicted;
    if relative > 1.0e-3 {
        return Err(format!("rolling distance {travelled} differs from the prediction {predicted} by {relative:.2e}"));
    }
    Ok(())
}

/// A bed of 196 spheres on a base shaken as in the paper (A = 0.3 d, Γ = A(2πf)²/g ≈ 60),
/// under an elastic lid, driven with the custom law for 20 cycles: the bed must fluidise
/// (centre of mass well above the settled packing) and every sphere stay in the box.
fn vibrated_bed() -> Result<(), String> {
    let (lx, ly, layers, per_side) = (8.0, 8.0, 4, 7);
    let model = ViscousRollingLaw::with_restitution(1.0e6, 0.95, 0.75, 0.5, 1.0e-4);
    let lid_model = ViscousRollingLaw { friction: 0.0, rolling_viscosity: 0.0, ..model };
    let frequency = 2.26;
    let base = PlaneWall {
        name: "base".into(),
        height: 0.0,
        facing: WallFacing::Up,
        motion: WallMotion::Sinusoidal { amplitude: 0.3, frequency, phase: 0.0 },
        model,
    };
    let lid_height = 60.0;
    let lid = PlaneWall {
        name: "lid".into(),
        height: lid_height,
        facing: WallFacing::Down,
        motion: WallMotion::Fixed,
        model: lid_model,
    };
    let mut rng = Rng::seed_from(7);
    let spacing = lx / per_side as f64;
    let mut particles = Vec::new();
    for layer in 0..layers {
        for ix in 0..per_side {
            for iy in 0..per_side {
                let position =
                    Vec3::new((ix as f64 + 0.5) * spacing, (iy as f64 + 0.5) * spacing, 1.0 + 1.5 * layer as f64);
                let velocity = 0.1 * Vec3::new(rng.normal(), rng.normal(), rng.normal());
                particles.push(Particle::solid_sphere(particles.len() as u64, position, velocity, 0.5, 1.0));
            }
        }
    }
    let settled_height = 0.5 + layers as f64 / 2.0; // about half the lattice depth
    let dt = model.contact_time(0.5, 0.25, 1.0) / 50.0;
    let mut sim = Simulation::builder(particles, PeriodicBox::new(lx, ly), model)
        .walls(vec![base, lid])
        .time_step(dt)
        .build()
        .map_err(|e| format!("set-up of the bed: {e}"))?;
    let cycles = 20.0;
    let steps = (cycles / frequency / dt).round() as u64;
    // In chunks, to see the custom history at work: the most pair contacts at a chunk's end
    // and how many of them held a loaded spring (a `ShearSpring` other than its default).
    let (mut most_contacts, mut most_loaded, mut done) = (0, 0, 0);
    while done < steps {
        let n = 2000.min(steps - done);
        sim.run(n).map_err(|e| format!("vibrated bed: {e}"))?;
        done += n;
        let loaded = sim.neighbours().histories.iter().filter(|h| **h != law::ShearSpring::default()).count();
        most_contacts = most_contacts.max(sim.statistics().pair_contacts);
        most_loaded = most_loaded.max(loaded);
    }
    let n = sim.particles().len() as f64;
    let z_cm = sim.particles().iter().map(|p| p.position.z).sum::<f64>() / n;
    let temperature = sim.particles().iter().map(|p| p.velocity.norm_squared()).sum::<f64>() / (3.0 * n);
    let spin = sim.particles().iter().map(|p| p.angular_velocity.norm_squared()).sum::<f64>() / (3.0 * n);
    println!(
        "vibrated bed: {} spheres, {steps} steps, z_cm = {z_cm:.3} d, T = {temperature:.4} g d, <w^2>/3 = {spin:.4} g/d; \
         at most {most_contacts} pair contacts at once ({most_loaded} loaded springs)",
        sim.particles().len(),
    );
    if most_loaded == 0 {
        return Err("no pair contact ever loaded its tangential spring".into());
    }
    if z_cm < 2.0 * settled_height {
        return Err(format!("the bed did not fluidise: z_cm = {z_cm} d"));
    }
    if let Some(p) = sim.particles().iter().find(|p| !(p.position.z > 0.0 && p.position.z < lid_height)) {
        return Err(format!("particle {} left the box: z = {}", p.id, p.position.z));
    }
    Ok(())
}

/// A sphere dropped on the top of a fixed [`boulder::Boulder`] (a wall shape of our own, run
/// through `dem_core::ShapeWall`): a head-on impact, so the sphere must leave with `e_n` times
/// its impact speed, straight up, after the wall contact time `π/ω_d` of the law at `m* = m`
/// (the boulder is an infinite mass). A normal of the wrong sign lets the sphere sink through;
/// the pair's `m* = m/2` would shorten the contact by √2.
fn boulder_bounce() -> Result<(), String> {
    let (mass, radius, restitution) = (1.0, 0.5, 0.9);
    let model = ViscousRollingLaw::with_restitution(1.0e8, restitution, 2.0 / 7.0, 0.5, 0.0);
    let rock = boulder::Boulder { centre: [2.0, 2.0, 1.0], radius: 1.0 };
    let wall = ShapeWall { name: "boulder".into(), shape: Arc::new(rock), motion: WallMotion::Fixed, law: model };
    let drop = 1.5; // gap between the sphere's bottom and the boulder's top
    let start = Vec3::new(2.0, 2.0, 2.0 + radius + drop);
    let sphere = Particle::solid_sphere(0, start, Vec3::zeros(), radius, mass);
    let contact_time = model.contact_time(mass, radius, 1.0);
    let dt = contact_time / 50.0;
    let mut sim = Simulation::builder(vec![sphere], PeriodicBox::new(4.0, 4.0), model)
        .walls(vec![wall])
        .time_step(dt)
        .build()
        .map_err(|e| format!("set-up of the boulder bounce: {e}"))?;
    let gap = |position: Vec3| (position - Vec3::new(2.0, 2.0, 1.0)).norm() - 1.0 - radius;
    // Fall to the first overlap, recording the speed there; then on to the end of the contact.
    let (mut impact, mut steps_in_contact) = (None, 0u64);
    let limit = (4.0 * (2.0 * drop).sqrt() / dt) as u64;
    for _ in 0..limit {
        let before = sim.particles()[0].velocity;
        sim.run(1).map_err(|e| format!("boulder bounce: {e}"))?;
        let touching = gap(sim.particles()[0].position) < 0.0;
        match (impact, touching) {
            (None, true) => impact = Some(before),
            (Some(_), true) => steps_in_contact += 1,
            (Some(v_in), false) => {
                let v_out = sim.particles()[0].velocity;
                // The speed the free fall gives at the surface, √(2 g h), and e_n times it out;
                // g t_c (3e-4 here) is the gravity impulse during contact.
                let fall = (2.0 * drop).sqrt();
                let ratio = v_out.z / -v_in.z;
                let duration = (steps_in_contact + 1) as f64 * dt;
                println!(
                    "boulder bounce: impact {:.6} d/tau (free fall {fall:.6}), rebound ratio {ratio:.5} (e_n \
                     {restitution}), contact {duration:.3e} tau (law at m* = m: {contact_time:.3e})",
                    -v_in.z
                );
                if (-v_in.z - fall).abs() > 1e-3 * fall {
                    return Err(format!("the sphere met the boulder at {} d/tau, free fall gives {fall}", -v_in.z));
                }
                if (ratio - restitution).abs() > 2e-3 || v_out.xy().norm() > 1e-9 {
                    return Err(format!("rebound {v_out:?} after impact {v_in:?}: ratio {ratio}, e_n {restitution}"));
                }
                if (duration - contact_time).abs() > 0.05 * contact_time {
                    return Err(format!("contact lasted {duration} tau, the wall contact time is {contact_time}"));
                }
                return Ok(());
            }
            (None, false) => {}
        }
    }
    Err(format!("the sphere did not bounce off the boulder within {limit} steps (impact: {impact:?})"))
}
