//! `ImpulseLaw`: the force `J/Δt` of a collision operator, against impulses computed here
//! from the closed forms of docs/physics.md §4 and from the operators applied to the actual
//! bodies (with their own masses, which the contact state does not carry).

use dem_contact::{
    CollisionBody, CollisionOperator, CollisionOutcome, ContactModel, ContactPartner, ContactState, FittedOperator,
    FittedTables, ImpulseHistory, ImpulseLaw, RestitutionTable, Vec3, WaltonOperator,
};
use proptest::prelude::*;

const DT: f64 = 1e-5;

/// The contact state the engine builds for solid spheres `a` (i) and `b` (j) along `n` (from
/// i to j), with lever arms equal to the radii (dem-core's `pair_contact`, written out again).
fn pair_state(a: &CollisionBody, b: &CollisionBody, n: Vec3, dt: f64) -> ContactState {
    let rel = a.velocity - b.velocity;
    let v_n = rel.dot(&n);
    let slip = rel - v_n * n + (a.radius * a.angular_velocity + b.radius * b.angular_velocity).cross(&n);
    ContactState {
        normal: n,
        normal_overlap: 1e-6,
        normal_velocity: v_n,
        slip_velocity: slip,
        effective_mass: 1.0 / (a.inverse_mass + b.inverse_mass),
        effective_radius: a.radius * b.radius / (a.radius + b.radius),
        dt,
        relative_spin: a.angular_velocity - b.angular_velocity,
        radius_i: a.radius,
        radius_j: b.radius,
        first_id: 3,
        partner: ContactPartner::Particle(8),
    }
}

/// The state of sphere `a` against a wall moving with `wall_velocity`, normal `n` from the
/// sphere to the wall (dem-core's `wall_contact`, lever arm R).
fn wall_state(a: &CollisionBody, wall_velocity: Vec3, n: Vec3, dt: f64) -> ContactState {
    let rel = a.velocity - wall_velocity;
    let v_n = rel.dot(&n);
    ContactState {
        normal: n,
        normal_overlap: 1e-6,
        normal_velocity: v_n,
        slip_velocity: rel - v_n * n + a.radius * a.angular_velocity.cross(&n),
        effective_mass: 1.0 / a.inverse_mass,
        effective_radius: a.radius,
        dt,
        relative_spin: a.angular_velocity,
        radius_i: a.radius,
        radius_j: f64::INFINITY,
        first_id: 3,
        partner: ContactPartner::Wall(1),
    }
}

/// The impulse on i that the law's force delivers in one step: `(−F_n n̂ + F_t) Δt`.
fn delivered(law: &impl ContactModel<History = ImpulseHistory>, state: &ContactState) -> (Vec3, bool) {
    let mut h = ImpulseHistory::default();
    let f = law.force(state, &mut h);
    assert!(h.touching);
    (f.on_first(&state.normal) * state.dt, f.sliding)
}

fn close(a: Vec3, b: Vec3, scale: f64) -> bool {
    (a - b).norm() <= 1e-12 * scale
}

/// Equal spheres (m = 1, R = 1/2), docs/physics.md §4: v₁′ = v₁ − ½(1+e)g_n − (1/7)(1+β)g_t,
/// so J = −½(1+e)g_n − (1/7)(1+β)g_t, sticking (β = β₀) and sliding (β = −1 + X).
#[test]
fn equal_spheres_follow_the_closed_form() {
    let (e, beta0, mu) = (0.9, 0.4, 0.3);
    let law = ImpulseLaw::new(WaltonOperator::new(e, beta0, mu).unwrap(), 1e-3).unwrap();
    let n = Vec3::new(2.0, -1.0, 2.0) / 3.0;
    let t = Vec3::new(1.0, 2.0, 0.0) / 5f64.sqrt(); // ⟂ n
    for (v_n, v_s, sticks) in [(2.0, 0.5, true), (1.0, 6.0, false)] {
        let a = CollisionBody::solid_sphere(0.5, 1.0, v_n * n + v_s * t, Vec3::zeros());
        let b = CollisionBody::solid_sphere(0.5, 1.0, Vec3::zeros(), Vec3::zeros());
        let state = pair_state(&a, &b, n, DT);
        let x = 3.5 * mu * (1.0 + e) * v_n / v_s;
        let beta = if sticks { beta0 } else { -1.0 + x };
        assert_eq!(sticks, 1.0 + beta0 <= x);
        let expected = -0.5 * (1.0 + e) * v_n * n - (1.0 + beta) / 7.0 * v_s * t;
        let (j, sliding) = delivered(&law, &state);
        assert!(close(j, expected, expected.norm()), "{j} vs {expected}");
        assert_eq!(sliding, !sticks);
    }
}

/// The seed's Appendix-C wall example (docs/physics.md §4): v = (−100, 0, −50) onto a wall
/// below, e = 0.95, μ = 0.5, β₀ = 1: v′ = (−51.25, 0, 47.5), so J = (48.75, 0, 97.5) (m = 1),
/// sliding.
#[test]
fn seed_wall_example() {
    let law = ImpulseLaw::new(WaltonOperator::new(0.95, 1.0, 0.5).unwrap(), 1e-3).unwrap();
    let a = CollisionBody::solid_sphere(0.5, 1.0, Vec3::new(-100.0, 0.0, -50.0), Vec3::zeros());
    let state = wall_state(&a, Vec3::zeros(), -Vec3::z(), DT);
    let mut h = ImpulseHistory::default();
    let f = law.force(&state, &mut h);
    assert!((f.normal * DT - 97.5).abs() < 1e-12 * 97.5, "{}", f.normal * DT);
    assert!(close(f.tangential * DT, Vec3::new(48.75, 0.0, 0.0), 48.75));
    assert!(f.sliding);
    assert_eq!(h, ImpulseHistory { touching: true, impulses: 1 });
    assert_eq!(f.couple, Vec3::zeros());
}

/// Lever arms are the radii, whatever the overlap; the contact time is the field.
#[test]
fn lever_arms_and_contact_time() {
    let law = ImpulseLaw::new(WaltonOperator::new(0.9, 0.0, 0.5).unwrap(), 2.5e-4).unwrap();
    assert_eq!(law.lever_arm(0.7, 0.01), 0.7);
    assert_eq!(law.wall_lever_arm(0.7, 0.01), 0.7);
    assert_eq!(law.contact_time(0.5, 0.25, 3.0), 2.5e-4);
    assert!(law.has_history());
    for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        assert!(ImpulseLaw::new(WaltonOperator::new(0.9, 0.0, 0.5).unwrap(), bad).is_err(), "{bad}");
    }
}

/// Separating bodies get nothing (but the contact counts as begun); `Δt = 0` (set-up,
/// refresh) gives nothing and leaves the history alone; a struck contact that approaches
/// again is struck again.
#[test]
fn when_impulses_are_applied() {
    let law = ImpulseLaw::new(WaltonOperator::new(0.8, 0.2, 0.5).unwrap(), 1e-3).unwrap();
    let a = CollisionBody::solid_sphere(0.5, 1.0, Vec3::new(0.3, 0.0, -1.0), Vec3::new(0.0, 2.0, 0.0));
    let b = CollisionBody::solid_sphere(0.4, 2.0, Vec3::zeros(), Vec3::zeros());
    let n = -Vec3::z();
    let approaching = pair_state(&a, &b, n, DT);
    let mut separating = approaching;
    separating.normal_velocity = -0.8;

    let mut h = ImpulseHistory::default();
    let at_setup = ContactState { dt: 0.0, ..approaching };
    assert_eq!(law.force(&at_setup, &mut h), dem_contact::ContactForce::normal_only(0.0));
    assert_eq!(h, ImpulseHistory::default());
    assert!(!law.history_loaded(&h));

    assert_eq!(law.force(&separating, &mut h).on_first(&n), Vec3::zeros());
    assert_eq!(h, ImpulseHistory { touching: true, impulses: 0 });
    assert!(law.history_loaded(&h));

    let first = law.force(&approaching, &mut h);
    assert!(first.normal > 0.0);
    assert_eq!(h.impulses, 1);
    assert_eq!(law.force(&separating, &mut h).normal, 0.0);
    let again = law.force(&approaching, &mut h);
    assert_eq!(again, first);
    assert_eq!(h, ImpulseHistory { touching: true, impulses: 2 });
    // A grazing contact (v_n = 0) is not approaching.
    let grazing = ContactState { normal_velocity: 0.0, ..approaching };
    assert_eq!(law.force(&grazing, &mut h).normal, 0.0);
    assert_eq!(h.impulses, 2);
}

/// A user's operator: perfectly smooth elastic spheres (the normal relative velocity
/// reversed, nothing else), written here with the masses it is given.
#[derive(Clone, Debug)]
struct SmoothElastic;

impl CollisionOperator for SmoothElastic {
    fn collide(&self, first: &CollisionBody, second: &CollisionBody, normal: &Vec3) -> CollisionOutcome {
        let g_n = (first.velocity - second.velocity).dot(normal);
        let m = 1.0 / (first.inverse_mass + second.inverse_mass);
        let j = -2.0 * m * g_n * normal;
        let mut a = *first;
        let mut b = *second;
        a.velocity += first.inverse_mass * j;
        b.velocity -= second.inverse_mass * j;
        CollisionOutcome { first: a, second: b, sticking: true }
    }
}

#[test]
fn a_user_operator() {
    let law = ImpulseLaw::new(SmoothElastic, 1e-3).unwrap();
    let a = CollisionBody::solid_sphere(0.5, 1.0, Vec3::new(0.3, 0.2, -1.5), Vec3::new(1.0, 2.0, 0.0));
    let b = CollisionBody::solid_sphere(0.3, 0.25, Vec3::new(0.0, 0.0, 0.5), Vec3::zeros());
    // m* = 0.2, g_n = 2 along −z: J = −2 m* g_n n̂ = 0.8 ẑ.
    let (j, sliding) = delivered(&law, &pair_state(&a, &b, -Vec3::z(), DT));
    assert!(close(j, Vec3::new(0.0, 0.0, 0.8), 0.8), "{j}");
    assert!(!sliding);
}

/// Fitted tables (a linear β(X) between two nodes and a speed-dependent e_n).
fn fitted() -> FittedOperator {
    let tables = |e_hi: f64| FittedTables {
        x: vec![0.5, 50.0],
        beta: vec![-0.2, 0.5],
        restitution: RestitutionTable::Speeds { speeds: vec![0.1, 10.0], values: vec![0.95, e_hi] },
        nominal_restitution: 0.9,
        friction: 0.4,
    };
    FittedOperator::new(tables(0.7), tables(0.6)).unwrap()
}

fn vec3(a: f64) -> impl Strategy<Value = Vec3> {
    prop::array::uniform3(-a..a).prop_map(|c| Vec3::new(c[0], c[1], c[2]))
}

fn unit() -> impl Strategy<Value = Vec3> {
    (-1.0..1.0f64, 0.0..std::f64::consts::TAU).prop_map(|(c, phi)| {
        let s = (1.0 - c * c).sqrt();
        Vec3::new(s * phi.cos(), s * phi.sin(), c)
    })
}

fn sphere() -> impl Strategy<Value = CollisionBody> {
    (0.2..1.0f64, 0.1..10.0f64, vec3(5.0), vec3(5.0)).prop_map(|(r, m, v, w)| CollisionBody::solid_sphere(r, m, v, w))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(1000))]

    /// For solid spheres of any masses and radii (pair) or a moving wall, the law's impulse
    /// (built from m*, the radii and g only) is the operator's impulse on the actual bodies,
    /// Walton's and the fitted one; Walton's keeps |J_t| ≤ μ|J_n|.
    #[test]
    fn impulse_is_the_operators_on_the_actual_bodies(
        a in sphere(), b in sphere(), wall_velocity in vec3(5.0), wall in any::<bool>(), n in unit(),
        e in 0.3..=1.0f64, beta0 in -1.0..=1.0f64, mu in 0.0..2.0f64,
    ) {
        let target = if wall { CollisionBody::wall(wall_velocity) } else { b };
        let n = if (a.velocity - target.velocity).dot(&n) < 0.0 { -n } else { n };
        prop_assume!((a.velocity - target.velocity).dot(&n) > 1e-3);
        let state = if wall { wall_state(&a, wall_velocity, n, DT) } else { pair_state(&a, &b, n, DT) };
        let walton = WaltonOperator::new(e, beta0, mu).unwrap();
        let reference = walton.impulse(&a, &target, &n).unwrap();
        let law = ImpulseLaw::new(walton, 1e-3).unwrap();
        let (j, sliding) = delivered(&law, &state);
        let scale = reference.impulse.norm();
        prop_assert!(close(j, reference.impulse, scale), "{j} vs {}", reference.impulse);
        prop_assert_eq!(sliding, !reference.sticking);
        let j_n = j.dot(&n);
        let j_t = (j - j_n * n).norm();
        prop_assert!(j_t <= mu * j_n.abs() * (1.0 + 1e-12) + 1e-14 * scale, "{j_t} > {mu} {j_n}");
        prop_assert!(j_n < 0.0); // repulsive

        let fitted = fitted();
        let (reference, sticking) = fitted.impulse(&a, &target, &n).unwrap();
        let (j, sliding) = delivered(&ImpulseLaw::new(fitted, 1e-3).unwrap(), &state);
        prop_assert!(close(j, reference, reference.norm()), "fitted {j} vs {reference}");
        prop_assert_eq!(sliding, !sticking);
    }
}
