//! Boundaries of other shapes through the engine: an inclined plane (rolling and sliding), a
//! cylinder (angular momentum and energy of an elastic bounce), a triangle mesh (a flat mesh
//! rebounds a sphere as the plane does, on a face, an edge or a vertex), a walled box.
//!
//! Reference values are the closed forms of rigid-body mechanics, written out here.

use dem_contact::{ContactModel, SmoothLinear};
use dem_core::{
    Boundary, Cylinder, MeshWall, Particle, PeriodicBox, Plane, PlaneWall, Simulation, TriangleMesh, Vec3, WallFacing,
    WallMotion,
};
use dem_tests::{lsd_contact_time, lsd_parameters, unit_sphere};
use std::sync::Arc;

const KN: f64 = 1.0e6;
const G: f64 = 1.0;

/// A unit sphere released at rest on the plane inclined at `theta` (radians) with friction
/// `mu`, run for `duration`: its acceleration down the slope from the distance travelled,
/// `a = 2 s/T²`, and its final spin over its final speed over `R` (1 when rolling).
fn incline(theta: f64, mu: f64, duration: f64) -> (f64, f64) {
    let mut parameters = lsd_parameters(KN, 0.5, 2.0 / 7.0, mu);
    // A tangential dashpot damps the spring's oscillation as it loads (ratio 1/2).
    parameters.tangential_damping = (2.0 / 7.0 * KN).sqrt();
    let model = parameters.build().unwrap();
    // The plane z = −x tan θ: inward normal (sin θ, 0, cos θ); downhill along (cos θ, 0, −sin θ).
    let normal = Vec3::new(theta.sin(), 0.0, theta.cos());
    let downhill = Vec3::new(theta.cos(), 0.0, -theta.sin());
    let plane = Plane::new("slope", Vec3::zeros(), normal, WallMotion::Fixed, model).unwrap();
    // Resting at the static overlap m g cos θ / k_n.
    let start = 10.0 * downhill + (0.5 - G * theta.cos() / KN) * normal;
    let sphere = unit_sphere(0, start, Vec3::zeros());
    // Walled along x (the slope is not periodic), periodic along y.
    let domain = PeriodicBox::with_periodicity(400.0, 4.0, false, true);
    let dt = lsd_contact_time(KN, 0.5, 1.0) / 50.0;
    let mut sim = Simulation::builder(vec![sphere], domain, model)
        .walls(vec![plane])
        .gravity(Vec3::new(0.0, 0.0, -G))
        .skin(0.1)
        .time_step(dt)
        .build()
        .unwrap();
    let steps = (duration / dt).round() as u64;
    sim.run(steps).unwrap();
    let p = &sim.particles()[0];
    let travelled = (p.position - start).dot(&downhill);
    let time = sim.time();
    let speed = p.velocity.dot(&downhill);
    // Rolling down +x about −y... the spin that rolls along `downhill` is about n̂ × downhill.
    let axis = normal.cross(&downhill);
    let spin = p.angular_velocity.dot(&axis);
    (2.0 * travelled / (time * time), spin * 0.5 / speed)
}

/// μ ≥ (2/7) tan θ: rolling without slip, `a = (5/7) g sin θ`, `ω R = v`. The error is the
/// start: the tangential spring loads to `(2/7) m g sin θ` within a few contact times
/// (`t_c ≈ 3e-3`), over a run of 20 time units: relative 1e-3 is ample and far below the
/// 40 % gap to the sliding law.
#[test]
fn sphere_rolls_down_an_incline_at_five_sevenths_g_sin_theta() {
    let theta = 20f64.to_radians();
    let (a, roll) = incline(theta, 0.5, 20.0);
    let expected = 5.0 / 7.0 * G * theta.sin();
    assert!((a / expected - 1.0).abs() < 1e-3, "a = {a}, (5/7) g sin θ = {expected}");
    assert!((roll - 1.0).abs() < 1e-3, "ω R / v = {roll}");
}

/// μ < (2/7) tan θ: sliding, `a = g (sin θ − μ cos θ)`, and the friction spins the sphere up
/// at `ω̇ = μ m g cos θ R / I = (5/2) μ g cos θ / R`: `ω R / v = (5/2) μ cos θ / (sin θ − μ cos θ)`.
#[test]
fn sphere_slides_down_a_steep_incline_at_g_sin_minus_mu_cos() {
    let theta = 20f64.to_radians();
    let mu = 0.05; // below (2/7) tan 20° = 0.104
    let (a, roll) = incline(theta, mu, 20.0);
    let expected = G * (theta.sin() - mu * theta.cos());
    assert!((a / expected - 1.0).abs() < 1e-3, "a = {a}, g (sin θ − μ cos θ) = {expected}");
    let spin_ratio = 2.5 * mu * theta.cos() / (theta.sin() - mu * theta.cos());
    assert!((roll / spin_ratio - 1.0).abs() < 1e-3, "ω R / v = {roll}, expected {spin_ratio}");
}

/// Energy (kinetic) and angular momentum about the cylinder's axis of the one sphere.
fn energy_and_spin_about(p: &Particle, axis_x: f64, axis_y: f64) -> (f64, f64) {
    let (x, y) = (p.position.x - axis_x, p.position.y - axis_y);
    let l = p.mass() * (x * p.velocity.y - y * p.velocity.x);
    (0.5 * p.mass() * p.velocity.norm_squared(), l)
}

/// The bounces of an elastic, frictionless sphere inside a cylinder of radius 5 at time step
/// `t_c/steps_per_contact`: the kinetic energy after each bounce over the initial one, less 1,
/// the largest relative change of the angular momentum about the axis over the run, and the
/// steps taken.
fn cylinder_bounces(steps_per_contact: f64, bounces: usize) -> (Vec<f64>, f64, u64) {
    let law = SmoothLinear::elastic(KN).unwrap();
    let cylinder = Cylinder::new("side", Vec3::new(6.0, 6.0, 0.0), 5.0, WallMotion::Fixed, law).unwrap();
    // Off-axis, moving across it obliquely (and along it): it bounces around a star polygon.
    let sphere = unit_sphere(0, Vec3::new(7.0, 5.0, 0.0), Vec3::new(0.6, 0.9, 0.3));
    let domain = PeriodicBox::with_periodicity(12.0, 12.0, false, false);
    let t_c = std::f64::consts::PI * (1.0 / KN).sqrt();
    let dt = t_c / steps_per_contact;
    let mut sim = Simulation::builder(vec![sphere], domain, law)
        .walls(vec![cylinder])
        .gravity(Vec3::zeros())
        .skin(0.1)
        .time_step(dt)
        .build()
        .unwrap();
    let (e0, l0) = energy_and_spin_about(&sim.particles()[0], 6.0, 6.0);
    let mut errors = Vec::new();
    let mut worst_l = 0.0f64;
    let mut touching = false;
    while errors.len() < bounces {
        sim.step().unwrap();
        let (e, l) = energy_and_spin_about(&sim.particles()[0], 6.0, 6.0);
        worst_l = worst_l.max((l / l0 - 1.0).abs());
        let now = sim.statistics().wall_contacts > 0;
        if touching && !now {
            errors.push(e / e0 - 1.0);
        }
        touching = now;
    }
    (errors, worst_l, sim.step_count())
}

/// Angular momentum about the axis is conserved to rounding (the wall force is radial: what is
/// left is the rounding of the drift `x += v Δt`, at most about one unit roundoff `ε = 2⁻⁵²`
/// per step, against 1e-4 for a normal tilted by 1e-4).
///
/// Energy: velocity Verlet on the spring of a contact keeps the energy within `(ω Δt)²/4` of
/// its value (`ω = π/t_c`, the oscillation of its shadow energy), and leaves each bounce with an
/// error of that order whose sign depends on the step's phase at entry and exit. So: every
/// bounce's change is below `(π Δt/t_c)²/4`; halving the step shrinks the largest change by
/// more than first order would (factor > 2; the phases scatter it about 4); and the total after
/// 30 bounces is no more than a random walk of such changes (`2 √30 ×` the largest), not a drift.
/// (At `t_c/50` this trajectory, a star polygon whose flight times are all equal, locks its
/// entry phases into a repeating pattern, and the errors do add up: steps of `t_c/100` and
/// `t_c/200` are used.)
#[test]
fn elastic_bounces_in_a_cylinder_keep_angular_momentum_and_energy() {
    let mut largest = Vec::new();
    for steps_per_contact in [100.0, 200.0] {
        let (errors, l_drift, steps) = cylinder_bounces(steps_per_contact, 30);
        let bound = steps as f64 * f64::EPSILON;
        assert!(l_drift < bound, "angular momentum drift {l_drift:e} in {steps} steps at t_c/{steps_per_contact}");
        let mut changes = vec![errors[0]];
        changes.extend(errors.windows(2).map(|w| w[1] - w[0]));
        let worst = changes.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        let shadow = (std::f64::consts::PI / steps_per_contact).powi(2) / 4.0;
        assert!(
            worst < shadow,
            "a bounce changed the energy by {worst:e} at t_c/{steps_per_contact} (bound {shadow:e})"
        );
        let total = errors[errors.len() - 1].abs();
        let walk = 2.0 * (changes.len() as f64).sqrt() * worst;
        assert!(total < walk, "energy drift {total:e} after 30 bounces (random walk {walk:e})");
        largest.push(worst);
    }
    assert!(
        largest[0] / largest[1] > 2.0,
        "halving Δt took the largest error from {:e} to {:e}",
        largest[0],
        largest[1]
    );
}

/// A flat square mesh of `n × n` cells of side 1 (two triangles each, counter-clockwise seen
/// from +z, so the particles are above), at height 0.
fn flat_mesh(n: usize) -> TriangleMesh {
    let mut triangles = Vec::new();
    for i in 0..n {
        for j in 0..n {
            let (x, y) = (i as f64, j as f64);
            let a = Vec3::new(x, y, 0.0);
            let b = Vec3::new(x + 1.0, y, 0.0);
            let c = Vec3::new(x + 1.0, y + 1.0, 0.0);
            let d = Vec3::new(x, y + 1.0, 0.0);
            triangles.push([a, b, c]);
            triangles.push([a, c, d]);
        }
    }
    TriangleMesh::new(triangles).unwrap()
}

/// The restitution of a unit sphere dropped at 1 √(gd) without gravity onto `wall` at the
/// point (x, y): rebound speed over impact speed.
fn rebound<B: Boundary<Law = dem_tests::Model>>(wall: B, x: f64, y: f64) -> f64 {
    let model = lsd_parameters(KN, 0.8, 0.75, 0.3).build().unwrap();
    let sphere = unit_sphere(0, Vec3::new(x, y, 0.55), Vec3::new(0.0, 0.0, -1.0));
    let dt = lsd_contact_time(KN, 0.8, 1.0) / 100.0;
    let mut sim = Simulation::builder(vec![sphere], PeriodicBox::new(4.0, 4.0), model)
        .walls(vec![wall])
        .gravity(Vec3::zeros())
        .skin(0.1)
        .time_step(dt)
        .build()
        .unwrap();
    sim.run((0.2 / dt) as u64).unwrap();
    let v = sim.particles()[0].velocity;
    assert!(v.x.abs() < 1e-12 && v.y.abs() < 1e-12, "a vertical drop stays vertical: {v:?}");
    v.z
}

/// On a face, on an edge two triangles share, on a diagonal and on a vertex six share, a flat
/// mesh gives the plane's restitution: one contact, of the plane's overlap and normal (to
/// 1e-6; the restitution itself is the LSD law's 0.8 within its time-step error).
#[test]
fn flat_mesh_rebounds_like_the_plane_on_faces_edges_and_vertices() {
    let model = lsd_parameters(KN, 0.8, 0.75, 0.3).build().unwrap();
    let plane =
        PlaneWall { name: "base".into(), height: 0.0, facing: WallFacing::Up, motion: WallMotion::Fixed, model };
    let reference = rebound(plane, 1.3, 1.6);
    assert!((reference - 0.8).abs() < 5e-3, "the plane's restitution {reference}");
    let mesh = Arc::new(flat_mesh(4));
    for (label, x, y) in [("face", 1.3, 1.6), ("edge", 2.0, 1.4), ("diagonal", 1.5, 1.5), ("vertex", 2.0, 2.0)] {
        let wall = MeshWall { name: "mesh".into(), mesh: mesh.clone(), motion: WallMotion::Fixed, law: model };
        let e = rebound(wall, x, y);
        assert!((e - reference).abs() < 1e-6, "{label}: mesh {e}, plane {reference}");
    }
}

/// A frictionless smooth law is what it says through the engine: a sphere sliding on an
/// elastic smooth floor keeps its spin and its tangential speed.
#[test]
fn smooth_floor_exerts_no_tangential_force() {
    let law = SmoothLinear::elastic(KN).unwrap();
    let floor = Plane::new("floor", Vec3::zeros(), Vec3::z(), WallMotion::Fixed, law).unwrap();
    let mut sphere = unit_sphere(0, Vec3::new(1.0, 1.0, 0.5 - 1.0 / KN), Vec3::new(0.7, 0.0, 0.0));
    sphere.angular_velocity = Vec3::new(0.0, -3.0, 0.0);
    let dt = std::f64::consts::PI * (1.0 / KN).sqrt() / 50.0;
    let mut sim = Simulation::builder(vec![sphere], PeriodicBox::new(4.0, 4.0), law)
        .walls(vec![floor])
        .skin(0.1)
        .time_step(dt)
        .build()
        .unwrap();
    sim.run(2000).unwrap();
    let p = &sim.particles()[0];
    assert_eq!(p.velocity.x, 0.7);
    assert_eq!(p.angular_velocity, Vec3::new(0.0, -3.0, 0.0));
    assert!(law.contact_time(1.0, 0.5, 1.0) > 0.0);
}

/// The skip of far walls is exact for every shape: spheres thrown about inside a cylinder that
/// sways sideways, on a mesh floor shaken vertically and under a tilted plane (a sloping lid)
/// shaken along its normal, give the same trajectory, bit for bit, for skins 100 times apart
/// (the skin changes only when lists are built and which walls each particle visits).
#[test]
fn skipping_far_walls_is_exact_for_every_shape() {
    use dem_core::AnyWall;
    use dem_core::motion::Sinusoid;
    let run = |skin: f64| {
        let model = dem_tests::lsd(1.0e5, 0.9, 2.0 / 7.0, 0.5);
        let sway = WallMotion::custom(Sinusoid::new(Vec3::x(), 0.3, 1.1, 0.0).unwrap());
        let shake = WallMotion::Sinusoidal { amplitude: 0.2, frequency: 1.7, phase: 0.4 };
        let along_normal = WallMotion::custom(Sinusoid::new(Vec3::new(0.1, 0.0, -1.0), 0.15, 0.9, 1.0).unwrap());
        let (lo, hi) = (Vec3::new(-2.0, -2.0, 0.0), Vec3::new(14.0, 14.0, 0.0));
        let (b, d) = (Vec3::new(hi.x, lo.y, 0.0), Vec3::new(lo.x, hi.y, 0.0));
        let floor = TriangleMesh::new(vec![[lo, b, hi], [lo, hi, d]]).unwrap();
        let walls: Vec<AnyWall<dem_tests::Model>> = vec![
            AnyWall::Cylinder(Cylinder::new("side", Vec3::new(6.0, 6.0, 0.0), 5.0, sway, model).unwrap()),
            AnyWall::Mesh(MeshWall { name: "floor".into(), mesh: Arc::new(floor), motion: shake, law: model }),
            AnyWall::Plane(
                Plane::new("roof", Vec3::new(6.0, 6.0, 4.0), Vec3::new(-0.1, 0.0, -1.0), along_normal, model).unwrap(),
            ),
        ];
        let particles = (0..6)
            .map(|k| {
                let angle = k as f64;
                let position = Vec3::new(6.0 + 2.5 * angle.cos(), 6.0 + 2.5 * angle.sin(), 1.0 + 0.4 * k as f64);
                let velocity = Vec3::new(3.0 * angle.sin(), -2.0 * angle.cos(), [-5.0, 5.0, -2.0, 3.0, -1.0, 4.0][k]);
                let mut p = unit_sphere(k as u64, position, velocity);
                p.angular_velocity = Vec3::new(0.2, -0.1 * angle, 0.3);
                p
            })
            .collect();
        let domain = PeriodicBox::with_periodicity(12.0, 12.0, false, false);
        let mut sim = Simulation::builder(particles, domain, model)
            .walls(walls)
            .skin(skin)
            .time_step(5e-4)
            .spatial_sort_interval(0)
            .build()
            .unwrap();
        let mut contacts = [0u64; 1];
        for _ in 0..20_000 {
            sim.run(1).unwrap();
            contacts[0] += sim.statistics().wall_contacts as u64;
        }
        let bits: Vec<Vec<u64>> = sim.particles().iter().map(dem_tests::particle_bits).collect();
        (bits, contacts[0], sim.neighbours().builds())
    };
    let (reference, contacts, builds) = run(2.0);
    assert!(contacts > 1000, "only {contacts} wall contact-steps: the comparison would be vacuous");
    for skin in [0.02, 0.2] {
        let (bits, other_contacts, other_builds) = run(skin);
        assert!(other_builds > 3 * builds, "skin {skin}: {other_builds} builds against {builds}");
        assert_eq!(other_contacts, contacts, "skin {skin}");
        assert_eq!(bits, reference, "skin {skin}: the trajectory depends on the skin");
    }
}
