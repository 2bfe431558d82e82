//! The fitted hard-sphere operator against the soft collisions it was fitted to (issue 18).

use dem_contact::{
    CollisionOperator, CollisionQuantities, ContactForce, ContactModel, ContactState, FittedOperator, FittedTables,
    LinearSpringDashpot, LsdParameters, RestitutionTable,
};
use dem_core::Vec3;
use dem_core::collision::{CollisionOptions, SoftCollision, Target, collide};
use dem_core::fit::{FitError, FitOptions, fit_tables};
use dem_integrators::VelocityVerlet;

const MU: f64 = 0.5;
const KAPPA: f64 = 0.75;
const E: f64 = 0.95;

/// The paper's LSD law: k_n = 1e8, e_n = 0.95, κ = 3/4, μ = 0.5.
fn paper_lsd() -> LinearSpringDashpot {
    LsdParameters::paper().build().unwrap()
}

/// `(m*, R*)` of the unit sphere (R = 0.5, m = 1) against a unit sphere or a wall.
fn effective(wall: bool) -> (f64, f64) {
    if wall { (1.0, 0.5) } else { (0.5, 0.25) }
}

fn target(wall: bool) -> Target {
    if wall { Target::Wall } else { Target::sphere_at_rest(0.5, 1.0) }
}

/// A fresh soft collision of the unit sphere with centre velocity `(v_s, 0, −v_n)`, set up here
/// as `dem collide` does (Δt = t_c/1000, the contact's own t_c, gap half a step).
fn soft<M: ContactModel>(model: &M, wall: bool, v_n: f64, v_s: f64) -> SoftCollision {
    let (m, r) = effective(wall);
    let mut options = CollisionOptions::new(model.contact_time(m, r, v_n) / 1000.0);
    options.record_history = false;
    collide(model, &VelocityVerlet, 0.5, 1.0, Vec3::new(v_s, 0.0, -v_n), Vec3::zeros(), target(wall), &options).unwrap()
}

/// The operator applied to the soft collision's own pre-collision bodies, measured.
fn hard(op: &FittedOperator, c: &SoftCollision) -> CollisionQuantities {
    let out = op.collide(&c.before.0, &c.before.1, &c.normal);
    CollisionQuantities::measure((&c.before.0, &c.before.1), (&out.first, &out.second), &c.normal, KAPPA, MU, E)
}

fn fitted(model: &LinearSpringDashpot, options: &FitOptions) -> (FittedTables, FittedTables) {
    let pair = fit_tables(model, target(false), MU, KAPPA, E, options).unwrap();
    let wall = fit_tables(model, target(true), MU, KAPPA, E, options).unwrap();
    (pair, wall)
}

#[test]
fn the_operator_reproduces_the_driver_at_the_nodes() {
    let model = paper_lsd();
    let options = FitOptions::default();
    let (pair, wall) = fitted(&model, &options);
    let op = FittedOperator::new(pair.clone(), wall.clone()).unwrap();
    for (tables, is_wall) in [(&pair, false), (&wall, true)] {
        // The grid: log-spaced from 1e-2 to 1e2.
        assert_eq!(tables.x.len(), 41);
        for (k, &x) in tables.x.iter().enumerate() {
            let expected = 10f64.powf(-2.0 + k as f64 / 10.0);
            assert!((x / expected - 1.0).abs() < 1e-12, "node {k}: {x} vs {expected}");
        }
        assert_eq!((tables.nominal_restitution, tables.friction), (E, MU));
        for &x in &tables.x {
            // The node's impact, at the fit's β speed: X = 3.5 μ (1 + ê) v_n/v_s.
            let v_n = options.beta_speed;
            let c = soft(&model, is_wall, v_n, 3.5 * MU * 1.95 * v_n / x);
            let soft_q = c.quantities(KAPPA, MU, E);
            let hard_q = hard(&op, &c);
            assert!((soft_q.x / x - 1.0).abs() < 1e-12);
            assert!(
                (hard_q.beta - soft_q.beta).abs() < 1e-10,
                "wall {is_wall}, X = {x}: operator beta {} vs driver {}",
                hard_q.beta,
                soft_q.beta
            );
        }
        // e_n: the LSD restitutes alike at every speed, so the table is one value, that of the
        // grid's lowest speed; a fresh head-on collision there gives it exactly.
        let RestitutionTable::Constant(e) = tables.restitution else {
            panic!("the LSD law's e_n was found to depend on v_n: {:?}", tables.restitution)
        };
        let c = soft(&model, is_wall, options.speed_min, 0.0);
        let soft_e = c.quantities(KAPPA, MU, E).e_n_measured;
        assert_eq!(e, soft_e);
        assert!((hard(&op, &c).e_n_measured - soft_e).abs() < 1e-14);
    }
}

#[test]
fn sliding_follows_waltons_line_and_head_on_restitutes_with_the_nominal_value() {
    let model = paper_lsd();
    let (pair, wall) = fitted(&model, &FitOptions::default());
    let op = FittedOperator::new(pair, wall).unwrap();
    for curves in [op.pair(), op.wall()] {
        // Below X = 1 the LSD contact slides throughout (ψ₁ = 5.12/X > 4.17, docs/physics.md
        // §5.2): nodes, points between them and points below the grid.
        for x in [3e-3, 1e-2, 0.03, 0.1, 0.2154, 0.5, 0.9] {
            let (v_n, v_s) = (1.0, 3.5 * MU * 1.95 / x);
            let beta = curves.beta(v_n, v_s, 3.5);
            assert!((beta - (-1.0 + x)).abs() < 1e-3, "X = {x}: beta {beta} vs {}", -1.0 + x);
        }
        for v_n in [0.1, 1.0, 4.2555, 10.0] {
            let e = curves.restitution(v_n);
            assert!((e - 0.95).abs() < 1e-3, "v_n = {v_n}: e_n {e}");
        }
    }
    // And head-on through the operator itself.
    let moving = dem_contact::CollisionBody::solid_sphere(0.5, 1.0, Vec3::new(0.0, 0.0, -2.0), Vec3::zeros());
    let out = op.collide(&moving, &dem_contact::CollisionBody::wall(Vec3::zeros()), &Vec3::new(0.0, 0.0, -1.0));
    assert!((out.first.velocity.z / 2.0 - 0.95).abs() < 1e-3);
}

#[test]
fn a_collision_that_does_not_end_is_an_error_naming_x_and_v_n() {
    let options = FitOptions { x_points: 2, max_steps: 50, beta_speed: 0.5, ..FitOptions::default() };
    let err = fit_tables(&paper_lsd(), Target::Wall, MU, KAPPA, E, &options).unwrap_err();
    assert_eq!(err, FitError::NoSeparation { x: 1e-2, v_n: 0.5, steps: 50 });
    let message = err.to_string();
    assert!(message.contains("X = 0.01") && message.contains("v_n = 0.5"), "{message}");
    let moving = Target::Sphere { radius: 0.5, mass: 1.0, velocity: Vec3::x(), angular_velocity: Vec3::zeros() };
    assert!(matches!(fit_tables(&paper_lsd(), moving, MU, KAPPA, E, &options), Err(FitError::MovingTarget { .. })));
}

/// A frictionless Hertz spring with a constant dashpot, `F_n = k δ^{3/2} + c dδ/dt`: its
/// restitution rises with the impact speed (the dashpot's share of the force falls as
/// `v_n^{−1/5}`).
#[derive(Clone, Debug)]
struct HertzConstantDashpot {
    k: f64,
    c: f64,
}

impl ContactModel for HertzConstantDashpot {
    type History = ();
    fn force(&self, contact: &ContactState, _: &mut ()) -> ContactForce {
        let d = contact.normal_overlap.max(0.0);
        ContactForce::normal_only(self.k * d * d.sqrt() + self.c * contact.normal_velocity)
    }
    /// The undamped Hertz duration, `3.2181 (m*/k)^{2/5} v^{−1/5}` (Johnson 1985).
    fn contact_time(&self, m: f64, _: f64, v: f64) -> f64 {
        3.2181 * (m / self.k).powf(0.4) * v.powf(-0.2)
    }
}

#[test]
fn a_speed_dependent_restitution_is_tabulated_against_v_n() {
    let model = HertzConstantDashpot { k: 1e8, c: 50.0 };
    let options = FitOptions { x_points: 2, speed_points: 5, ..FitOptions::default() };
    let t = fit_tables(&model, Target::Wall, MU, KAPPA, 0.9, &options).unwrap();
    let RestitutionTable::Speeds { speeds, values } = &t.restitution else {
        panic!("e_n not tabulated against v_n: {:?}", t.restitution)
    };
    assert_eq!(speeds.len(), 5);
    assert!(values.windows(2).all(|w| w[1] > w[0] + 1e-4), "e_n not rising with v_n: {values:?}");
    // No friction: the slip passes unchanged, β = −1.
    assert!(t.beta.iter().all(|b| (b + 1.0).abs() < 1e-12), "{:?}", t.beta);
    let op = FittedOperator::new(t.clone(), t.clone()).unwrap();
    for (&v, &e) in speeds.iter().zip(values) {
        let c = soft(&model, true, v, 0.0);
        let soft_e = c.quantities(KAPPA, MU, 0.9).e_n_measured;
        assert_eq!(e, soft_e, "v_n = {v}");
        assert!((hard(&op, &c).e_n_measured - soft_e).abs() < 1e-14);
    }
}
