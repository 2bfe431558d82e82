//! `ImpulseLaw` through the binary-collision driver (`dem_core::collision::collide`, velocity
//! Verlet, no gravity): the bodies leave with Walton's post-collision velocities and spins,
//! computed here by the operator from the pre-collision bodies along the normal the contact
//! has in the step it begins.
//!
//! That normal follows from the driver's documented geometry: the bodies would touch with
//! the line of centres along −z, `gap_fraction · v_n Δt` before the end of the first step;
//! with `gap_fraction = 1/2` the first step ends half a step of relative motion after the
//! touch, so the centre of the moving sphere relative to the target is
//! `(R₁ + R₂) ẑ + (v₁ − v₂) Δt/2`, and the normal is minus its direction. A plane wall's
//! normal is −z whatever the tangential motion.

use dem_contact::{CollisionBody, CollisionOperator, ContactModel, ImpulseLaw, WaltonOperator};
use dem_core::Vec3;
use dem_core::collision::{CollisionOptions, SoftCollision, Target, collide};
use dem_integrators::VelocityVerlet;
use proptest::prelude::*;

const DT: f64 = 1e-4;

/// The pre-collision bodies and the normal at the step the contact begins.
fn reference_geometry(
    radius: f64,
    mass: f64,
    velocity: Vec3,
    spin: Vec3,
    target: Target,
    dt: f64,
) -> (CollisionBody, CollisionBody, Vec3) {
    let moving = CollisionBody::solid_sphere(radius, mass, velocity, spin);
    match target {
        Target::Sphere { radius: r2, mass: m2, velocity: v2, angular_velocity: w2 } => {
            let other = CollisionBody::solid_sphere(r2, m2, v2, w2);
            let centre = (radius + r2) * Vec3::z() + (velocity - v2) * (0.5 * dt);
            (moving, other, -centre.normalize())
        }
        Target::Wall => (moving, CollisionBody::wall(Vec3::zeros()), -Vec3::z()),
    }
}

fn run(law: &ImpulseLaw<WaltonOperator>, r: f64, m: f64, v: Vec3, w: Vec3, target: Target, dt: f64) -> SoftCollision {
    collide(law, &VelocityVerlet, r, m, v, w, target, &CollisionOptions::new(dt)).unwrap()
}

/// `|x − reference| ≤ 1e-12 scale`.
fn close(x: Vec3, reference: Vec3, scale: f64) -> bool {
    (x - reference).norm() <= 1e-12 * scale
}

/// Compares the driver's result with the operator's outcome: velocities relative to the
/// largest speed involved, spins relative to that speed over the radius.
fn assert_matches(
    c: &SoftCollision,
    operator: &WaltonOperator,
    radius: f64,
    mass: f64,
    v: Vec3,
    w: Vec3,
    target: Target,
) {
    let (a, b, n) = reference_geometry(radius, mass, v, w, target, c.dt);
    let out = operator.collide(&a, &b, &n);
    let speed =
        [a.velocity, b.velocity, out.first.velocity, out.second.velocity].iter().map(|x| x.norm()).fold(0.0, f64::max);
    let spin_scale = speed / radius.min(if b.is_wall() { radius } else { b.radius }) + w.norm();
    let (after_a, after_b) = c.after;
    assert!(close(after_a.velocity, out.first.velocity, speed), "v1 {} vs {}", after_a.velocity, out.first.velocity);
    assert!(close(after_b.velocity, out.second.velocity, speed), "v2 {} vs {}", after_b.velocity, out.second.velocity);
    assert!(
        close(after_a.angular_velocity, out.first.angular_velocity, spin_scale),
        "w1 {} vs {}",
        after_a.angular_velocity,
        out.first.angular_velocity
    );
    assert!(
        close(after_b.angular_velocity, out.second.angular_velocity, spin_scale),
        "w2 {} vs {}",
        after_b.angular_velocity,
        out.second.angular_velocity
    );
    // One impulse: exactly one step with a force, the first of the contact.
    let struck: Vec<_> = c.history.iter().filter(|s| s.normal_force != 0.0 || s.tangential_force != 0.0).collect();
    assert_eq!(struck.len(), 1, "{:?}", c.history);
    assert_eq!(struck[0].time, c.history[0].time);
    assert_eq!(struck[0].sliding, !out.sticking);
}

/// Sticking and sliding impacts, equal and unequal spheres (the target moving and spinning)
/// and a wall, at two time steps.
#[test]
fn driver_gives_waltons_post_collision_state() {
    let walton = WaltonOperator::new(0.9, 0.4, 0.5).unwrap();
    let law = ImpulseLaw::new(walton, 1e-3).unwrap();
    let equal = Target::sphere_at_rest(0.5, 1.0);
    let unequal = Target::Sphere {
        radius: 0.3,
        mass: 0.216,
        velocity: Vec3::new(-0.2, 0.1, 0.4),
        angular_velocity: Vec3::new(1.0, -3.0, 0.5),
    };
    // (velocity, spin, sticks against `equal`): (1 + β₀) v_s ≤ μ(1 + e)(7/2) v_n = 3.325 v_n.
    let impacts = [
        (Vec3::new(0.2, -0.1, -1.0), Vec3::new(0.3, 0.0, 0.0), true),
        (Vec3::new(3.0, 1.0, -0.5), Vec3::new(0.0, -2.0, 1.0), false),
    ];
    for dt in [DT, 1e-6] {
        for target in [equal, unequal, Target::Wall] {
            for (v, w, sticks) in impacts {
                let c = run(&law, 0.5, 1.0, v, w, target, dt);
                assert_matches(&c, &walton, 0.5, 1.0, v, w, target);
                let (a, b, n) = reference_geometry(0.5, 1.0, v, w, target, dt);
                assert_eq!(walton.collide(&a, &b, &n).sticking, sticks, "{target:?} {v}");
            }
        }
    }
}

/// With a tiny step the normal's tilt (|g_t| Δt/2 over R₁ + R₂) is below rounding, and the
/// driver's own quantities along −z give Walton's β = min(β₀, −1 + X) and e_n.
#[test]
fn tiny_steps_give_the_closed_form_along_minus_z() {
    let (e, beta0, mu) = (0.8, 0.3, 0.25);
    let law = ImpulseLaw::new(WaltonOperator::new(e, beta0, mu).unwrap(), 1e-3).unwrap();
    for target in [Target::sphere_at_rest(0.5, 1.0), Target::sphere_at_rest(0.25, 0.125), Target::Wall] {
        for v in [Vec3::new(0.1, 0.0, -1.0), Vec3::new(2.0, -1.0, -1.0)] {
            let c = run(&law, 0.5, 1.0, v, Vec3::zeros(), target, 1e-12);
            let q = c.quantities(1.0, mu, e);
            let x = 3.5 * mu * (1.0 + e) * q.v_n / q.v_s;
            assert!(
                (q.beta - beta0.min(-1.0 + x)).abs() < 1e-10,
                "{target:?} {v}: {} vs {}",
                q.beta,
                beta0.min(-1.0 + x)
            );
            assert!((q.e_n_measured - e).abs() < 1e-10, "{}", q.e_n_measured);
        }
    }
}

/// The law's contact time is only the resolution: the driver uses the given step.
#[test]
fn contact_time_is_the_field() {
    let law = ImpulseLaw::new(WaltonOperator::new(0.9, 0.4, 0.5).unwrap(), 2e-3).unwrap();
    assert_eq!(law.contact_time(0.5, 0.25, 1.0), 2e-3);
    let c = run(&law, 0.5, 1.0, Vec3::new(0.0, 0.0, -1.0), Vec3::zeros(), Target::Wall, 2e-3 / 50.0);
    assert_eq!(c.dt, 2e-3 / 50.0);
}

fn vec3(a: f64) -> impl Strategy<Value = Vec3> {
    prop::array::uniform3(-a..a).prop_map(|c| Vec3::new(c[0], c[1], c[2]))
}

fn target() -> impl Strategy<Value = Target> {
    prop_oneof![
        (0.1..1.0f64, 0.05..5.0f64, vec3(2.0), vec3(5.0)).prop_map(|(radius, mass, velocity, angular_velocity)| {
            Target::Sphere { radius, mass, velocity, angular_velocity }
        }),
        Just(Target::Wall),
    ]
}

fn kinetic(b: &CollisionBody) -> f64 {
    if b.is_wall() {
        0.0
    } else {
        0.5 * b.velocity.norm_squared() / b.inverse_mass + 0.5 * b.angular_velocity.norm_squared() / b.inverse_inertia
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(500))]

    /// Random impacts: the driver's result is Walton's, momentum is conserved (pairs), the
    /// impulse on the moving sphere keeps |J_t| ≤ μ|J_n|, there is one impulse, and the
    /// kinetic energy does not increase (e_n ≤ 1).
    #[test]
    fn random_impacts(
        radius in 0.1..1.0f64, mass in 0.05..5.0f64, v in vec3(3.0), w in vec3(10.0), target in target(),
        e in 0.2..=1.0f64, beta0 in -1.0..=1.0f64, mu in 0.0..1.5f64,
    ) {
        let target_velocity = match target { Target::Sphere { velocity, .. } => velocity, Target::Wall => Vec3::zeros() };
        prop_assume!((v - target_velocity).z < -0.05);
        let walton = WaltonOperator::new(e, beta0, mu).unwrap();
        let law = ImpulseLaw::new(walton, 1e-3).unwrap();
        let c = run(&law, radius, mass, v, w, target, DT);
        assert_matches(&c, &walton, radius, mass, v, w, target);
        let ((a0, b0), (a1, b1)) = (c.before, c.after);
        let j = (a1.velocity - a0.velocity) / a0.inverse_mass;
        let (_, _, n) = reference_geometry(radius, mass, v, w, target, DT);
        let j_n = j.dot(&n);
        let j_t = (j - j_n * n).norm();
        prop_assert!(j_n < 0.0);
        prop_assert!(j_t <= mu * j_n.abs() * (1.0 + 1e-10) + 1e-13 * j.norm(), "{j_t} > {mu} |{j_n}|");
        if !b0.is_wall() {
            let p0 = a0.velocity / a0.inverse_mass + b0.velocity / b0.inverse_mass;
            let p1 = a1.velocity / a1.inverse_mass + b1.velocity / b1.inverse_mass;
            prop_assert!((p1 - p0).norm() <= 1e-12 * (p0.norm() + j.norm()), "{p0} -> {p1}");
        }
        let (k0, k1) = (kinetic(&a0) + kinetic(&b0), kinetic(&a1) + kinetic(&b1));
        prop_assert!(k1 <= k0 * (1.0 + 1e-12), "{k0} -> {k1}");
    }
}
