//! The energy ledger (`Simulation::energy_ledger`): the works of the walls and of the normal
//! and tangential contact forces, and the energy stored in the springs.
//!
//! The books must close: the mechanical energy `E = KE + PE + U` changes by the walls' work
//! less the dissipation, up to a residual that shrinks as `Δt²` (the trapezoidal rule on the
//! full-step powers, module docs of `dem_core::simulation::ledger`). Each channel is checked
//! against a closed form computed here: the restitution loss of a head-on collision, the
//! `(2/7) m v₀²/2` that friction takes from a sphere set sliding without spin, and the work of
//! a vibrating base on an elastic sphere resting on it.

use dem_contact::ContactModel;
use dem_core::{EnergyLedger, Particle, PeriodicBox, PlaneWall, Simulation, Vec3, WallFacing, WallMotion};
use dem_integrators::VelocityVerlet;
use dem_tests::{Model, ShakenBed, lsd_contact_time, lsd_parameters, particle_bits, static_wall, unit_sphere};
use std::f64::consts::TAU;

type Sim = Simulation<Model, VelocityVerlet>;

/// A simulation with the ledger on or off (no spatial sorting, so memory order is kept).
fn build(
    particles: Vec<Particle>,
    side: f64,
    model: Model,
    walls: Vec<PlaneWall<Model>>,
    gravity: f64,
    dt: f64,
    ledger: bool,
) -> Sim {
    Simulation::builder(particles, PeriodicBox::new(side, side), model)
        .walls(walls)
        .gravity(Vec3::new(0.0, 0.0, -gravity))
        .skin(0.1)
        .time_step(dt)
        .spatial_sort_interval(0)
        .energy_ledger(ledger)
        .build()
        .expect("valid set-up")
}

fn ledger(sim: &Sim) -> EnergyLedger {
    sim.energy_ledger().expect("the ledger is kept")
}

/// Kinetic energy, translation and rotation (written out, not the library's).
fn kinetic(particles: &[Particle]) -> f64 {
    particles
        .iter()
        .map(|p| {
            0.5 * p.velocity.norm_squared() / p.inverse_mass
                + 0.5 * p.angular_velocity.norm_squared() / p.inverse_inertia
        })
        .sum()
}

/// The shaken bed of `dem_tests::ShakenBed` (LSD k_n = 1e5, κ = 3/4, μ = 0.5, a lid), with
/// `count` spheres in an 8 d × 8 d box, re-sorted every 4 builds.
fn shaken_bed(count: usize, threads: usize, ledger: bool) -> Sim {
    let bed = ShakenBed {
        count,
        side: 8.0,
        seed: 11,
        layer_spacing: 1.05,
        base_kn: 1.0e5,
        lid: true,
        skin: 0.1,
        sort_every: 4,
    };
    let mut sim = bed.build_with_ledger(ledger);
    sim.set_threads(threads).expect("threads");
    sim
}

/// The ledger only reads: a run keeps its trajectory bit for bit with or without it, and two
/// threads keep the one-thread ledger bit for bit (sums per particle block in memory order).
#[test]
fn the_ledger_changes_no_trajectory_and_no_bit_with_two_threads() {
    let mut plain = shaken_bed(120, 1, false);
    let mut booked = shaken_bed(120, 1, true);
    let mut booked_2 = shaken_bed(120, 2, true);
    for _ in 0..6 {
        plain.run(700).expect("runs");
        booked.run(700).expect("runs");
        booked_2.run(700).expect("runs");
        let bits = |s: &Sim| s.particles().iter().flat_map(particle_bits).collect::<Vec<_>>();
        assert_eq!(bits(&plain), bits(&booked), "the ledger changed the trajectory");
        assert_eq!(bits(&booked), bits(&booked_2), "two threads changed the trajectory");
        let (one, two) = (ledger(&booked), ledger(&booked_2));
        assert_eq!(one, two, "two threads changed the ledger");
        assert!(one.total_wall_work() > 0.0 && one.dissipated_normal().unwrap() > 0.0, "{one:?}");
        assert!(one.dissipated_friction().unwrap() > 0.0, "{one:?}");
    }
    assert!(plain.energy_ledger().is_none());
}

/// A checkpoint carries the books: a run restored from a saved state keeps the ledger of the
/// run it continues, bit for bit.
#[test]
fn a_restored_state_continues_the_books() {
    let mut whole = shaken_bed(60, 1, true);
    whole.run(3000).expect("runs");
    let mut first = shaken_bed(60, 1, true);
    first.run(1500).expect("runs");
    let mut resumed = shaken_bed(60, 1, true);
    resumed.restore(first.state()).expect("restores");
    resumed.run(1500).expect("runs");
    assert_eq!(ledger(&whole), ledger(&resumed));
    let mut unbooked = shaken_bed(60, 1, false);
    assert!(unbooked.restore(first.state()).is_err(), "a state with books into a simulation without");
}

/// The ledger's residual that velocity Verlet leaves, written out: over steps with the forces
/// `F_k`, `v_{k+1} − v_k = (F_k + F_{k+1}) Δt/(2m)` makes the kinetic energy change by the
/// trapezoid of `F·v` less `(|F_{k+1}|² − |F_k|²) Δt²/(8m)` per step, and gravity's trapezoid
/// exceed the fall of the potential energy by `m g·(F_{k+1} − F_k) Δt²/(4m)`: both telescope,
/// so `E − E₀ − W` is exactly `Σ_i [g·ΔF_i Δt²/4 − Δ|F_i|² Δt²/(8 m_i) − Δ|τ_i|² Δt²/(8 I_i)]`
/// between the start and now, whatever happened in between. `start` holds each particle's
/// force and torque at the start.
fn verlet_residual(particles: &[Particle], start: &[(Vec3, Vec3)], gravity: Vec3, dt: f64) -> f64 {
    particles
        .iter()
        .zip(start)
        .map(|(p, (force_0, torque_0))| {
            let (m_inv, i_inv) = (p.inverse_mass, p.inverse_inertia);
            gravity.dot(&(p.force - force_0)) * dt * dt / 4.0
                - (p.force.norm_squared() - force_0.norm_squared()) * m_inv * dt * dt / 8.0
                - (p.torque.norm_squared() - torque_0.norm_squared()) * i_inv * dt * dt / 8.0
        })
        .sum()
}

/// Three bodies and a base, each contact one smooth event: sphere 0 falls with spin onto the
/// base, which rises as `0.05 sin(2π t)`; spheres 1 and 2 meet obliquely in flight. LSD with
/// dashpots (e = 0.8), friction μ = 0.3 and κ = 2/7: every channel works. Stepped by
/// `integrator` at t_c/`steps_per_contact`, the ledger on; returns the simulation and Δt.
fn three_body_simulation<I: dem_integrators::Integrator>(
    integrator: I,
    steps_per_contact: f64,
) -> (Simulation<Model, I>, f64) {
    let kn = 1.0e4;
    let model = lsd_parameters(kn, 0.8, 2.0 / 7.0, 0.3).build().expect("valid");
    let base = PlaneWall {
        name: "base".into(),
        height: 0.0,
        facing: WallFacing::Up,
        motion: WallMotion::Sinusoidal { amplitude: 0.05, frequency: 1.0, phase: 0.0 },
        model,
    };
    let mut falling = unit_sphere(0, Vec3::new(1.0, 1.0, 0.9), Vec3::new(0.4, 0.0, -1.0));
    falling.angular_velocity = Vec3::new(0.0, -3.0, 1.0);
    let a = unit_sphere(1, Vec3::new(3.0, 2.0, 3.0), Vec3::new(1.0, 0.0, 0.0));
    let b = unit_sphere(2, Vec3::new(4.5, 2.4, 3.0), Vec3::new(-1.0, 0.0, 0.0));
    let dt = lsd_contact_time(kn, 0.8, 0.5) / steps_per_contact;
    let sim = Simulation::builder(vec![falling, a, b], PeriodicBox::new(8.0, 8.0), model)
        .integrator(integrator)
        .wall(base)
        .gravity(Vec3::new(0.0, 0.0, -1.0))
        .skin(0.1)
        .time_step(dt)
        .spatial_sort_interval(0)
        .energy_ledger(true)
        .build()
        .expect("valid set-up");
    (sim, dt)
}

/// The three bodies under velocity Verlet: at every step the residual must be
/// [`verlet_residual`] (to rounding: 1e-12 of the energies booked); returns the largest
/// |residual| over the run and the ledger at its end.
fn three_bodies(steps_per_contact: f64) -> (f64, EnergyLedger) {
    let (mut sim, dt) = three_body_simulation(VelocityVerlet, steps_per_contact);
    let gravity = Vec3::new(0.0, 0.0, -1.0);
    let start: Vec<(Vec3, Vec3)> = sim.particles().iter().map(|p| (p.force, p.torque)).collect();
    let mut largest = 0.0f64;
    for _ in 0..(0.9 / dt) as usize {
        sim.step().expect("steps");
        let books = sim.energy_ledger().expect("kept");
        let residual = books.residual(sim.mechanical_energy());
        let expected = verlet_residual(sim.particles(), &start, gravity, dt);
        let scale = books.total_wall_work().abs() + books.normal_work.abs() + books.tangential_work.abs() + 1.0;
        assert!((residual - expected).abs() < 1e-12 * scale, "residual {residual}, Verlet's {expected}");
        largest = largest.max(residual.abs());
    }
    (largest, sim.energy_ledger().expect("kept"))
}

/// `ΔE = W_walls − D_n − D_t` closes to the residual velocity Verlet leaves, which is
/// `O(Δt²)` and does not accumulate ([`verlet_residual`]): its largest value over the run falls
/// by about four (3.5–4.5) when Δt is halved, and stays below 1.5e-3 of the energy dissipated at
/// t_c/50.
#[test]
fn the_books_close_as_dt_squared() {
    let (coarse, books) = three_bodies(50.0);
    let (fine, _) = three_bodies(100.0);
    let ratio = coarse / fine;
    let dissipated = books.dissipated_normal().unwrap() + books.dissipated_friction().unwrap();
    eprintln!(
        "largest residual {coarse:.3e} at t_c/50, {fine:.3e} at t_c/100 (ratio {ratio:.3}); dissipated {dissipated:.4}"
    );
    assert!(books.dissipated_normal().unwrap() > 0.0 && books.dissipated_friction().unwrap() > 0.0, "{books:?}");
    assert!(books.wall_work[0] != 0.0, "the moving base works");
    assert!(coarse < 1.5e-3 * dissipated, "residual {coarse} against {dissipated}");
    assert!((3.5..4.5).contains(&ratio), "residual ratio {ratio} for Δt halved");
}

/// Gear's predictor–corrector keeps the same books (the full-step velocities are its
/// corrector's): no telescoping identity here, and Gear is first order where a dashpot makes
/// the force jump at contact onset, so the residual of the three bodies falls about as Δt
/// (measured 2.7e-3 at t_c/50, 1.15e-3 at t_c/100: ratio 2.36); it stays below 5e-3 of the
/// energy dissipated, and halving Δt divides it by more than 1.8.
#[test]
fn gear_books_close_to_its_order() {
    let run = |steps_per_contact: f64| {
        let (mut sim, dt) = three_body_simulation(dem_integrators::Gear::velocity_dependent(), steps_per_contact);
        let mut largest = 0.0f64;
        for _ in 0..(0.9 / dt) as usize {
            sim.step().expect("steps");
            let books = sim.energy_ledger().expect("kept");
            largest = largest.max(books.residual(sim.mechanical_energy()).abs());
        }
        let books = sim.energy_ledger().expect("kept");
        (largest, books.dissipated_normal().unwrap() + books.dissipated_friction().unwrap())
    };
    let (coarse, dissipated) = run(50.0);
    let (fine, _) = run(100.0);
    eprintln!("Gear: largest residual {coarse:.3e} at t_c/50, {fine:.3e} at t_c/100; dissipated {dissipated:.4}");
    assert!(coarse < 5e-3 * dissipated, "{coarse} against {dissipated}");
    assert!(coarse / fine > 1.8, "residual ratio {} for Δt halved", coarse / fine);
}

/// Head-on, without gravity or walls: the normal dashpot takes `(1 − e²) m* v²/2`, friction
/// nothing; with e = 1 the spring hands the energy back and nothing is booked as dissipated
/// at any step of the contact (which fails if the spring energy `k_n δ²/2` were wrong).
#[test]
fn the_normal_dashpot_books_the_restitution_loss() {
    for e in [0.7, 1.0] {
        let kn = 1.0e4;
        let model = lsd_parameters(kn, e, 2.0 / 7.0, 0.5).build().expect("valid");
        let v = 1.0;
        let a = unit_sphere(0, Vec3::new(2.0, 2.0, 2.0), Vec3::new(0.5 * v, 0.0, 0.0));
        let b = unit_sphere(1, Vec3::new(3.05, 2.0, 2.0), Vec3::new(-0.5 * v, 0.0, 0.0));
        let dt = lsd_contact_time(kn, e, 0.5) / 400.0;
        let mut sim = build(vec![a, b], 6.0, model, vec![], 0.0, dt, true);
        let kinetic_start = kinetic(sim.particles());
        let mut worst_elastic = 0.0f64;
        for _ in 0..(0.2 / dt) as usize {
            sim.step().expect("steps");
            let books = ledger(&sim);
            assert_eq!(books.tangential_work, 0.0, "head-on: no tangential force");
            if e == 1.0 {
                worst_elastic = worst_elastic.max(books.dissipated_normal().unwrap().abs());
            }
        }
        assert_eq!(sim.statistics().pair_contacts, 0, "the collision is over");
        let books = ledger(&sim);
        let expected = (1.0 - e * e) * 0.5 * 0.5 * v * v;
        let lost = kinetic_start - kinetic(sim.particles());
        assert!((books.dissipated_normal().unwrap() - expected).abs() < 1e-2 * 0.25, "{books:?} vs {expected}");
        assert!((books.dissipated_normal().unwrap() - lost).abs() < 1e-5 * 0.25, "{books:?} vs lost {lost}");
        assert_eq!(books.dissipated_friction(), Some(0.0));
        if e == 1.0 {
            assert!(worst_elastic < 1e-4 * kinetic_start, "elastic contact booked {worst_elastic} as dissipated");
        }
    }
}

/// A sphere set sliding at v₀ without spin on a static base: friction brings it to rolling
/// at 5 v₀/7, taking `(2/7) m v₀²/2` (with `I = (2/5) m R²`); the static base does no work.
#[test]
fn friction_books_the_sliding_loss() {
    let (kn, v0) = (1.0e5, 1.0);
    let model = lsd_parameters(kn, 0.9, 2.0 / 7.0, 0.4).build().expect("valid");
    let base = static_wall("base", 0.0, WallFacing::Up, model);
    // Resting at the static overlap m g/k_n.
    let sphere = unit_sphere(0, Vec3::new(2.0, 2.0, 0.5 - 1.0 / kn), Vec3::new(v0, 0.0, 0.0));
    let dt = lsd_contact_time(kn, 0.9, 1.0) / 50.0;
    let mut sim = build(vec![sphere], 4.0, model, vec![base], 1.0, dt, true);
    // Sliding lasts 2 v₀/(7 μ g) = 0.71 time units.
    sim.run((1.5 / dt) as u64).expect("runs");
    let p = sim.particles()[0];
    assert!((p.velocity.x - 5.0 / 7.0 * v0).abs() < 1e-2, "rolls at {}", p.velocity.x);
    let books = ledger(&sim);
    let expected = 2.0 / 7.0 * 0.5 * v0 * v0;
    let friction = books.dissipated_friction().unwrap();
    assert!((friction - expected).abs() < 5e-3 * expected, "friction took {friction}, expected {expected}");
    assert!(books.dissipated_normal().unwrap().abs() < 1e-3 * expected, "{books:?}");
    assert_eq!(books.wall_work, vec![0.0], "a static wall does no work");
}

/// An elastic, frictionless sphere resting on a base vibrating gently (peak acceleration
/// 0.1 g, so it never leaves): every change of its mechanical energy is the base's work, and
/// nothing is dissipated (which fails if a wall contact's channels took the wall's own
/// velocity instead of the relative one).
#[test]
fn a_vibrating_base_works_on_an_elastic_sphere() {
    let kn = 1.0e4;
    let model = lsd_parameters(kn, 1.0, 2.0 / 7.0, 0.0).build().expect("valid");
    let (amplitude, frequency) = (1.0e-4, 5.0);
    assert!(amplitude * (TAU * frequency).powi(2) < 0.2);
    let base = PlaneWall {
        name: "base".into(),
        height: 0.0,
        facing: WallFacing::Up,
        motion: WallMotion::Sinusoidal { amplitude, frequency, phase: 0.0 },
        model,
    };
    let sphere = unit_sphere(0, Vec3::new(2.0, 2.0, 0.5 - 1.0 / kn), Vec3::zeros());
    let dt = lsd_contact_time(kn, 1.0, 1.0) / 100.0;
    let mut sim = build(vec![sphere], 4.0, model, vec![base], 1.0, dt, true);
    let start = sim.mechanical_energy();
    let (mut largest_work, mut worst) = (0.0f64, 0.0f64);
    for _ in 0..200 {
        sim.run((0.01 / dt) as u64).expect("runs");
        assert_eq!(sim.statistics().wall_contacts, 1, "it stays on the base");
        let books = ledger(&sim);
        largest_work = largest_work.max(books.wall_work[0].abs());
        worst = worst.max((sim.mechanical_energy() - start - books.wall_work[0]).abs());
        assert!(books.dissipated_normal().unwrap().abs() < 1e-6, "{books:?}");
        assert_eq!(books.dissipated_friction(), Some(0.0));
    }
    assert!(largest_work > 1e-6, "the base worked: {largest_work}");
    assert!(worst < 1e-3 * largest_work, "ΔE − W_base up to {worst} against work up to {largest_work}");
}

/// The ledger's spring energies are the law's: a pair held at overlap δ with a stretched
/// tangential spring stores `k_n δ²/2 + k_t |ξ|²/2`, read at the state.
#[test]
fn elastic_energy_is_read_from_the_contacts() {
    let kn = 1.0e4;
    let model = lsd_parameters(kn, 0.9, 0.5, 0.5).build().expect("valid");
    let overlap = 1.0e-3;
    let a = unit_sphere(0, Vec3::new(2.0, 2.0, 2.0), Vec3::zeros());
    let b = unit_sphere(1, Vec3::new(3.0 - overlap, 2.0, 2.0), Vec3::zeros());
    let sim = build(vec![a, b], 6.0, model, vec![], 0.0, 1e-4, true);
    let e = sim.elastic_energy().expect("LSD gives it");
    assert!((e.normal - 0.5 * kn * overlap * overlap).abs() < 1e-12 * kn, "{e:?}");
    assert_eq!(e.tangential, 0.0, "a fresh spring");
    let (state, history) = {
        let p = sim.particles();
        let contact = dem_core::contact::pair_contact(&model, &p[0], &p[1], &Vec3::new(1.0 - overlap, 0.0, 0.0), 0.0)
            .expect("overlap");
        let spring = dem_contact::TangentialSpring { displacement: Vec3::new(0.0, 2.0e-4, 0.0), started: true };
        (contact.state, spring)
    };
    let stored = model.elastic_energy(&state, &history).expect("LSD gives it");
    assert!((stored.tangential - 0.5 * 0.5 * kn * 4.0e-8).abs() < 1e-15, "{stored:?}");
}
