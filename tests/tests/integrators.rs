//! The two integrators through the engine: velocity Verlet and Gear's predictor–corrector
//! (crate `integrators`).
//!
//! 1. Order on a sphere in permanent contact: resting on a base plane under gravity and
//!    released from an offset, the sphere is a (damped) harmonic oscillator about
//!    `z_eq = R − m g/k_n`, with the closed form written out here. Expected: 2 for velocity
//!    Verlet with the spring alone, 1 with the dashpot (the force sees half-step velocities);
//!    4 for Gear with spring alone and with the dashpot (its predictor is the degree-4
//!    Taylor polynomial, so the local error is `O(Δt⁵)`; the velocity-dependent dashpot is
//!    evaluated at the predicted velocity, whose error is `O(Δt⁴)` locally too, so the order
//!    stays 4: see the crate docs).
//! 2. Binary collisions (`dem_core::collision::collide`): the dashpot force jumps at contact
//!    onset, the tangential spring's first increment is a full `v_s Δt`, so both schemes are
//!    first order in `e_n` and `β`. The errors from `t_c/10` to `t_c/1000` are printed (run
//!    with `--nocapture`) and the fitted order must be at least 0.9.
//! 3. An elastic bed's energy drift per scheme, below a bound derived in the test.
//! 4. Checkpoints (`Simulation::state`/`restore`) continue either scheme bit for bit.

use dem_contact::ContactModel;
use dem_core::collision::{CollisionOptions, Target, collide};
use dem_core::observer::{ContactEvent, ContactObserver};
use dem_core::{Particle, PeriodicBox, Simulation, Vec3, WallFacing};
use dem_integrators::{Gear, GearState, Integrator, VelocityVerlet};
use dem_tests::{
    MASS, Model, RADIUS, lsd, lsd_contact_time, lsd_damping_coefficient, particle_bits, static_wall, unit_sphere,
};
use std::f64::consts::PI;

/// Stiffness of the resting-sphere oscillator (m g/d): equilibrium overlap 1e-3 d.
const REST_KN: f64 = 1.0e3;

/// The closed form of the resting sphere released from `y0 = z(0) − z_eq` at rest:
/// `y'' + 2ζω₀ y' + ω₀² y = 0`, `y = y0 e^{−ζω₀t}(cos ω_d t + ζω₀/ω_d sin ω_d t)`,
/// `y' = −y0 (ω₀²/ω_d) e^{−ζω₀t} sin ω_d t`, with `ω₀² = k_n/m` and `2ζω₀ = c_n/m`.
struct Oscillator {
    omega0: f64,
    zeta: f64,
    y0: f64,
}

impl Oscillator {
    fn omega_d(&self) -> f64 {
        self.omega0 * (1.0 - self.zeta * self.zeta).sqrt()
    }

    fn at(&self, t: f64) -> (f64, f64) {
        let (w0, wd, z) = (self.omega0, self.omega_d(), self.zeta);
        let decay = (-z * w0 * t).exp();
        let y = self.y0 * decay * ((wd * t).cos() + z * w0 / wd * (wd * t).sin());
        let v = -self.y0 * w0 * w0 / wd * decay * (wd * t).sin();
        (y, v)
    }

    /// `y''`, `y'''`, `y''''` at t = 0 from the equation (v(0) = 0), for Gear's exact start.
    fn start_derivatives(&self) -> (f64, f64, f64) {
        let (w2, c) = (self.omega0 * self.omega0, 2.0 * self.zeta * self.omega0);
        let a = -w2 * self.y0;
        let j = -c * a;
        let s = -w2 * a - c * j;
        (a, j, s)
    }
}

/// Runs the resting sphere with `integrator` for three damped periods at `steps_per_period`
/// and returns the relative error `max(|y − y_exact|, |v − v_exact|/ω₀)/|y0|` at the end.
/// `e` is the contact's restitution (1: spring alone). `start` may set the integrator's state
/// (Gear: exact derivatives, so that the start does not limit the order).
fn resting_error<I: Integrator>(
    integrator: I,
    e: f64,
    steps_per_period: u64,
    start: impl FnOnce(&mut Simulation<Model, I>, &Oscillator),
) -> f64 {
    let model = lsd(REST_KN, e, 2.0 / 7.0, 0.0);
    let omega0 = (REST_KN / MASS).sqrt();
    let damping = lsd_damping_coefficient(REST_KN, e, MASS);
    let osc = Oscillator { omega0, zeta: damping / (2.0 * (REST_KN * MASS).sqrt()), y0: -0.3 / REST_KN };
    let z_eq = RADIUS - MASS / REST_KN;
    let period = 2.0 * PI / osc.omega_d();
    let dt = period / steps_per_period as f64;
    let sphere = unit_sphere(0, Vec3::new(2.5, 2.5, z_eq + osc.y0), Vec3::zeros());
    let base = static_wall("base", 0.0, WallFacing::Up, model);
    let gravity = Vec3::new(0.0, 0.0, -1.0);
    let mut sim = Simulation::builder(vec![sphere], PeriodicBox::new(5.0, 5.0), model)
        .integrator(integrator)
        .wall(base)
        .gravity(gravity)
        .skin(0.1)
        .time_step(dt)
        .spatial_sort_interval(0)
        .build()
        .expect("valid set-up");
    start(&mut sim, &osc);
    let steps = 3 * steps_per_period;
    sim.run(steps).expect("the sphere stays in contact");
    let p = sim.particles()[0];
    let (y, v) = osc.at(steps as f64 * dt);
    ((p.position.z - z_eq - y).abs()).max((p.velocity.z - v).abs() / omega0) / osc.y0.abs()
}

/// Gear's state set to the exact derivatives of the oscillator at t = 0 (through a restore,
/// as a caller would).
fn exact_gear_start(sim: &mut Simulation<Model, Gear>, osc: &Oscillator) {
    let (a, j, s) = osc.start_derivatives();
    let mut state = sim.state();
    state.body_states[0] = GearState {
        acceleration: Vec3::new(0.0, 0.0, a),
        jerk: Vec3::new(0.0, 0.0, j),
        snap: Vec3::new(0.0, 0.0, s),
        ..GearState::default()
    };
    sim.restore(state).expect("the same simulation's state");
}

fn orders(errors: &[f64]) -> Vec<f64> {
    errors.windows(2).map(|w| (w[0] / w[1]).log2()).collect()
}

/// Velocity Verlet on the resting sphere (errors at 50, 100, 200 steps per period): second
/// order with the spring alone (each halving divides the error by 4), but first order with
/// the dashpot: kick–drift–kick evaluates the force at the end of a step with the half-step
/// velocity `v(t + Δt/2)`, so the dashpot force is wrong by `c_n a Δt/2` at every step, an
/// `O(Δt)` error of the acceleration that accumulates to a first-order global error.
#[test]
fn velocity_verlet_order_in_permanent_contact() {
    for (e, expected) in [(1.0, 2.0), (0.5, 1.0)] {
        let errors: Vec<f64> = [50, 100, 200].iter().map(|&n| resting_error(VelocityVerlet, e, n, |_, _| {})).collect();
        let o = orders(&errors);
        println!("velocity Verlet, e = {e}: errors {errors:?}, orders {o:.3?}");
        for order in o {
            assert!((order - expected).abs() < 0.1, "e = {e}: order {order}, expected {expected}");
        }
    }
}

/// Gear is fourth order on the resting sphere, spring alone and with the dashpot (from exact
/// start derivatives; halving the step divides the error by about 16). Started by
/// `initialise` (higher derivatives zero) the dashpot case is limited by the start error.
#[test]
fn gear_is_fourth_order_in_permanent_contact() {
    for e in [1.0, 0.5] {
        let errors: Vec<f64> =
            [50, 100, 200].iter().map(|&n| resting_error(Gear::default(), e, n, exact_gear_start)).collect();
        let o = orders(&errors);
        println!("Gear, e = {e}: errors {errors:?}, orders {o:.3?}");
        for order in o {
            assert!((3.7..4.3).contains(&order), "e = {e}: order {order}");
        }
        let started: Vec<f64> =
            [50, 100, 200].iter().map(|&n| resting_error(Gear::default(), e, n, |_, _| {})).collect();
        println!("Gear, e = {e}, initialised start: errors {started:?}, orders {:.3?}", orders(&started));
    }
}

/// Resolutions of the collision study (steps per contact time).
const RESOLUTIONS: [f64; 7] = [10.0, 20.0, 50.0, 100.0, 200.0, 500.0, 1000.0];

/// Least-squares slope of `−log err` against `log N` over the asymptotic range `N ≥ 100`
/// (Gear's `e_n` error changes sign between t_c/10 and t_c/20, so the coarse points are
/// pre-asymptotic; all are printed).
fn fitted_order(errors: &[f64]) -> f64 {
    let points: Vec<(f64, f64)> =
        RESOLUTIONS.iter().zip(errors).filter(|(n, _)| **n >= 100.0).map(|(n, e)| (n.ln(), -e.ln())).collect();
    let k = points.len() as f64;
    let (mx, my) = (points.iter().map(|p| p.0).sum::<f64>() / k, points.iter().map(|p| p.1).sum::<f64>() / k);
    let sxy: f64 = points.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let sxx: f64 = points.iter().map(|p| (p.0 - mx).powi(2)).sum();
    sxy / sxx
}

/// `e_n` of head-on collisions (restitution 0.9, k_n = 1e8, sphere–sphere and sphere–wall)
/// against the closed form (the LSD law is a damped oscillator: `e_n` = the nominal 0.9), and
/// `β` of sticking near-normal ones (e_n = 1, κ = 3/4, slip 0.1 v_n, μ = 1000: `β = −cos(π√(7κ/2))`),
/// from `t_c/10` to `t_c/1000`. (In gross sliding β converges much faster: the Coulomb
/// truncation at every step erases the first increment's lead; `tests/tests/dt_convergence.rs`.)
#[test]
fn binary_collisions_converge_at_first_order_with_either_scheme() {
    fn run<I: Integrator>(integrator: &I, name: &str) {
        // A slow impact on a stiff contact: the tangential travel during the contact (about
        // 1e-6 d) leaves the normal's rotation, which β's closed form ignores, negligible.
        let (kn, v_n, mu) = (1.0e8, 1.0e-3, 0.5);
        for (target, m_eff, label) in
            [(Target::sphere_at_rest(RADIUS, MASS), 0.5, "sphere"), (Target::Wall, 1.0, "wall")]
        {
            let head_on = lsd(kn, 0.9, 0.75, mu);
            // Sticking throughout: μ so large that the Coulomb bound binds only in the last
            // ~1e-5 of the contact, where F_n vanishes.
            let sticking_mu = 1.0e3;
            let elastic = lsd(kn, 1.0, 0.75, sticking_mu);
            // A sticking contact with constant k_t = κ k_n: the slip of the contact point is a
            // harmonic oscillator of frequency ω_t = √(7κ/2) ω_n (the 7/2 is 1 + m*R*²/I*
            // for solid spheres) over the normal contact time π/ω_n, so β = −cos(π√(7κ/2)).
            let beta_stick = -(PI * (3.5f64 * 0.75).sqrt()).cos();
            let mut en_errors = Vec::new();
            let mut beta_errors = Vec::new();
            for &n in &RESOLUTIONS {
                let options = CollisionOptions::new(lsd_contact_time(kn, 0.9, m_eff) / n);
                let c = collide(
                    &head_on,
                    integrator,
                    RADIUS,
                    MASS,
                    Vec3::new(0.0, 0.0, -v_n),
                    Vec3::zeros(),
                    target,
                    &options,
                )
                .expect("the collision runs");
                en_errors.push((c.quantities(0.75, mu, 0.9).e_n_measured - 0.9).abs());
                let slip = 0.1 * v_n;
                let options = CollisionOptions::new(lsd_contact_time(kn, 1.0, m_eff) / n);
                let velocity = Vec3::new(slip, 0.0, -v_n);
                let c = collide(&elastic, integrator, RADIUS, MASS, velocity, Vec3::zeros(), target, &options)
                    .expect("the collision runs");
                let q = c.quantities(0.75, sticking_mu, 1.0);
                beta_errors.push((q.beta - beta_stick).abs());
            }
            let (en_order, beta_order) = (fitted_order(&en_errors), fitted_order(&beta_errors));
            println!("{name}, {label}: t_c/dt  |e_n error|  |beta error|");
            for ((n, a), b) in RESOLUTIONS.iter().zip(&en_errors).zip(&beta_errors) {
                println!("{name}, {label}: {n:7}  {a:.3e}  {b:.3e}");
            }
            println!("{name}, {label}: fitted order e_n {en_order:.3}, beta {beta_order:.3}");
            assert!(en_order >= 0.9, "{name} {label}: e_n order {en_order}");
            assert!(beta_order >= 0.9, "{name} {label}: beta order {beta_order}");
        }
    }
    run(&VelocityVerlet, "velocity Verlet");
    run(&Gear::default(), "Gear");
}

/// Counts contacts begun.
#[derive(Default)]
struct Begins(u64);

impl ContactObserver for Begins {
    fn contact_begin(&mut self, _event: &ContactEvent) {
        self.0 += 1;
    }
    fn contact_end(&mut self, _event: &ContactEvent) {}
}

/// Mechanical energy of the elastic bed: kinetic, gravitational and the springs' `k_n δ²/2`
/// over every overlapping pair (minimum image) and the base.
fn bed_energy(particles: &[Particle], kn: f64, lx: f64) -> f64 {
    let mut e = 0.0;
    for p in particles {
        e += 0.5 * p.mass() * p.velocity.norm_squared() + 0.5 * p.inertia() * p.angular_velocity.norm_squared();
        e += p.mass() * p.position.z;
        let wall_overlap = p.radius - p.position.z;
        if wall_overlap > 0.0 {
            e += 0.5 * kn * wall_overlap * wall_overlap;
        }
    }
    for (i, a) in particles.iter().enumerate() {
        for b in &particles[i + 1..] {
            let mut d = b.position - a.position;
            d.x -= lx * (d.x / lx).round();
            d.y -= lx * (d.y / lx).round();
            let overlap = a.radius + b.radius - d.norm();
            if overlap > 0.0 {
                e += 0.5 * kn * overlap * overlap;
            }
        }
    }
    e
}

/// 50 unit spheres on a 5 × 5 × 2 lattice in a 6 × 6 box over a static base, random speeds of
/// about 1 √(g d), e_n = 1, μ = 0.
fn elastic_bed<I: Integrator>(integrator: I, kn: f64, dt: f64) -> Simulation<Model, I> {
    let model = lsd(kn, 1.0, 0.75, 0.0);
    let mut particles = Vec::new();
    let mut seed = 12345u64;
    let mut random = move || {
        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((seed >> 11) as f64 / (1u64 << 53) as f64) - 0.5
    };
    for k in 0..50u64 {
        let (ix, iy, iz) = (k % 5, (k / 5) % 5, k / 25);
        let position = Vec3::new(0.6 + 1.2 * ix as f64, 0.6 + 1.2 * iy as f64, 0.6 + 1.2 * iz as f64);
        particles.push(unit_sphere(k, position, Vec3::new(random(), random(), random()) * 2.0));
    }
    let base = static_wall("base", 0.0, WallFacing::Up, model);
    Simulation::builder(particles, PeriodicBox::new(6.0, 6.0), model)
        .integrator(integrator)
        .wall(base)
        .gravity(Vec3::new(0.0, 0.0, -1.0))
        .skin(0.1)
        .time_step(dt)
        .spatial_sort_interval(0)
        .build()
        .expect("valid set-up")
}

/// Energy drift of the elastic bed (k_n = 1e4, Δt = t_c/50 of a pair, 20 000 steps: about
/// 700 pair contact times) with each scheme stays below the bound of the force's kinks.
///
/// The bound. Between contact changes the forces are smooth and both schemes' energy errors
/// are of order `(ω Δt)² E` for Verlet (bounded: it conserves a shadow energy) and smaller for
/// Gear. At the step where a contact opens or closes the force has a kink (`k_n δ` from
/// `δ = 0`): the integrated work differs from the true one by at most the spring energy over
/// the part of the step that the step's sampling misses, `k_n (v_rel Δt)²/2`. Two kinks a
/// contact, `N_c` contacts, relative approach speed at most `v_max` (twice the largest speed
/// the bed's energy allows a sphere above the floor): `|ΔE| ≤ N_c k_n (v_max Δt)²`. Measured
/// drifts are far below it (printed); with the bound divided by 100 both still pass, so the
/// test checks the kink scaling with a wide margin but would catch a non-conserving scheme
/// (a sign or coefficient error in a corrector gives drifts of order E itself).
#[test]
fn elastic_bed_energy_drift_is_bounded() {
    fn drift<I: Integrator>(integrator: I, name: &str) {
        let kn = 1.0e4;
        let t_c = lsd_contact_time(kn, 1.0, 0.5);
        let dt = t_c / 50.0;
        let mut sim = elastic_bed(integrator, kn, dt);
        let lx = sim.domain().lx;
        let e0 = bed_energy(sim.particles(), kn, lx);
        let mut begins = Begins::default();
        let mut worst: f64 = 0.0;
        for _ in 0..200 {
            sim.run_observed(100, &mut begins).expect("the bed runs");
            worst = worst.max((bed_energy(sim.particles(), kn, lx) - e0).abs());
        }
        // The lowest energy a sphere can have: at rest on the floor with 5 % of d overlap.
        let floor = 50.0 * MASS * (RADIUS - 0.05);
        let v_max = 2.0 * (2.0 * (e0 - floor) / MASS).sqrt();
        let bound = begins.0 as f64 * kn * (v_max * dt).powi(2);
        println!(
            "{name}: E0 = {e0:.6}, max |E - E0| = {worst:.3e} ({:.2e} of E0), {} contacts, bound {bound:.3e} (ratio {:.2e})",
            worst / e0,
            begins.0,
            worst / bound
        );
        assert!(begins.0 > 100, "the bed must collide: {} contacts", begins.0);
        assert!(worst < bound / 100.0, "{name}: drift {worst} above the bound / 100 = {}", bound / 100.0);
    }
    drift(VelocityVerlet, "velocity Verlet");
    drift(Gear::default(), "Gear");
}

/// Stepping 2N at once and N, saving the state, restoring it into a fresh simulation and
/// stepping N more give bit-identical particles and integrator states, for either scheme.
#[test]
fn checkpoint_restores_either_scheme_bit_for_bit() {
    fn check<I: Integrator>(integrator: I)
    where
        I::BodyState: std::fmt::Debug,
    {
        let kn = 1.0e4;
        let dt = lsd_contact_time(kn, 1.0, 0.5) / 30.0;
        let mut whole = elastic_bed(integrator.clone(), kn, dt);
        whole.run(3000).unwrap();
        let mut first = elastic_bed(integrator.clone(), kn, dt);
        first.run(1500).unwrap();
        let saved = first.state();
        let mut resumed = elastic_bed(integrator, kn, dt);
        resumed.restore(saved).unwrap();
        resumed.run(1500).unwrap();
        let bits = |s: &Simulation<Model, I>| s.particles().iter().map(particle_bits).collect::<Vec<_>>();
        assert_eq!(bits(&whole), bits(&resumed));
        assert_eq!(whole.body_states(), resumed.body_states());
    }
    check(VelocityVerlet);
    check(Gear::default());
}

/// A restored state without integrator states has them set from the saved forces
/// (`Integrator::initialise`); with a wrong count it is refused.
#[test]
fn restore_initialises_missing_states_and_refuses_a_wrong_count() {
    let kn = 1.0e4;
    let dt = lsd_contact_time(kn, 1.0, 0.5) / 30.0;
    let mut sim = elastic_bed(Gear::default(), kn, dt);
    sim.run(500).unwrap();
    let mut state = sim.state();
    state.body_states.clear();
    sim.restore(state.clone()).unwrap();
    for (p, s) in sim.particles().iter().zip(sim.body_states()) {
        assert_eq!(s.acceleration, p.force * p.inverse_mass);
        assert_eq!(s.jerk, Vec3::zeros());
    }
    state.body_states = vec![GearState::default(); 3];
    let e = sim.restore(state).unwrap_err().to_string();
    assert!(e.contains("3 integrator body states"), "{e}");
}

/// The model's contact time is what the tests take it to be (so that the resolutions above
/// are those stated).
#[test]
fn contact_time_matches_the_closed_form() {
    let model = lsd(1.0e5, 0.9, 0.75, 0.5);
    let t_c = model.contact_time(0.5, 0.25, 1.0);
    assert!((t_c / lsd_contact_time(1.0e5, 0.9, 0.5) - 1.0).abs() < 1e-12);
}
