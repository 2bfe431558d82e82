//! Property tests of the LSD law against independently written formulas.

use super::*;
use crate::tangential::TangentialSpring;
use crate::{ContactModel, ContactState, Vec3};
use approx::assert_relative_eq;
use proptest::prelude::*;

fn unit(v: [f64; 3]) -> Option<Vec3> {
    let v = Vec3::new(v[0], v[1], v[2]);
    let n = v.norm();
    (n > 1e-3).then(|| v / n)
}

fn tangential_part(v: Vec3, n: Vec3) -> Vec3 {
    v - v.dot(&n) * n
}

prop_compose! {
    fn contact_strategy()(
        normal in prop::array::uniform3(-1.0f64..1.0),
        overlap in 1e-7f64..1e-3,
        normal_velocity in -5.0f64..5.0,
        slip in prop::array::uniform3(-10.0f64..10.0),
        effective_mass in 0.1f64..2.0,
        dt_exp in -7.0f64..-4.0,
    ) -> Option<ContactState> {
        let n = unit(normal)?;
        let slip = tangential_part(Vec3::new(slip[0], slip[1], slip[2]), n);
        Some(ContactState {
            normal: n,
            normal_overlap: overlap,
            normal_velocity,
            slip_velocity: slip,
            effective_mass,
            effective_radius: 0.25,
            dt: 10f64.powf(dt_exp),
            ..ContactState::head_on(0.0, 1.0, 0.25, 0.0)
        })
    }
}

fn params(kappa: f64, mu: f64, e: f64, ordering: TangentialOrdering) -> LsdParameters {
    LsdParameters {
        normal_stiffness: 1.0e8,
        normal_damping: NormalDamping::Restitution(e),
        stiffness_ratio: kappa,
        tangential_damping: 0.0,
        friction: mu,
        ordering,
        first_increment: FirstIncrement::Full,
        bound: FrictionBound::AbsoluteNormal,
        rolling_friction: 0.0,
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    /// |F_t| <= mu |F_n| always, with equality whenever the trial spring force exceeds the
    /// limit; below the limit F_t is exactly the spring force. The trial force is computed
    /// here from the Luding update written out independently.
    #[test]
    fn coulomb_bound_luding(
        contact in contact_strategy(),
        kappa in 0.2f64..1.0,
        mu in 0.0f64..1.0,
        e in 0.5f64..1.0,
        history in prop::array::uniform3(-1e-4f64..1e-4),
    ) {
        let Some(contact) = contact else { return Ok(()) };
        let model = params(kappa, mu, e, TangentialOrdering::Luding).build().unwrap();
        let n = contact.normal;
        // A stored spring from an earlier step: not in the current tangent plane in general.
        let stored = Vec3::new(history[0], history[1], history[2]);
        let mut h = TangentialSpring { displacement: stored, started: true };
        let f = model.force(&contact, &mut h);

        // Independent reference.
        let zeta = e.ln().abs() / (std::f64::consts::PI.powi(2) + e.ln().powi(2)).sqrt();
        let c_n = 2.0 * zeta * (1.0e8 * contact.effective_mass).sqrt();
        let f_n = 1.0e8 * contact.normal_overlap + c_n * contact.normal_velocity;
        prop_assert!((f.normal - f_n).abs() <= 1e-9 * f_n.abs().max(1.0));
        let rotated = {
            let t = stored - stored.dot(&n) * n;
            if t.norm() > 0.0 { t * (stored.norm() / t.norm()) } else { t }
        };
        let xi = rotated + contact.slip_velocity * contact.dt;
        let trial = -kappa * 1.0e8 * xi;
        // The bound is of the law's own normal force, checked against `f_n` just above: where
        // spring and dashpot nearly cancel, |F_n| is small and the two agree only to the
        // rounding of the terms (1e-12 of k_n δ), not of their sum.
        let limit = mu * f.normal.abs();
        let ft = f.tangential.norm();
        prop_assert!(ft <= limit * (1.0 + 1e-12) + 1e-300);
        if trial.norm() > limit * (1.0 + 1e-9) {
            prop_assert!(f.sliding);
            prop_assert!((ft - limit).abs() <= 1e-9 * limit.max(1e-300));
            if limit > 0.0 {
                // Along the trial force.
                prop_assert!((f.tangential / ft - trial / trial.norm()).norm() < 1e-9);
                // The spring is reset to the Coulomb-consistent length mu|F_n|/k_t.
                prop_assert!((h.displacement.norm() * kappa * 1.0e8 - limit).abs() <= 1e-9 * limit);
            }
        } else if trial.norm() < limit * (1.0 - 1e-9) {
            prop_assert!(!f.sliding);
            prop_assert!((f.tangential - trial).norm() <= 1e-9 * trial.norm().max(1e-300));
        }
        // The tangential force lies in the tangent plane.
        prop_assert!(f.tangential.dot(&n).abs() <= 1e-9 * ft.max(1e-300));
    }

    /// The same bound for the LAMMPS-classic order (increment, then project, no rescale).
    #[test]
    fn coulomb_bound_lammps_classic(
        contact in contact_strategy(),
        kappa in 0.2f64..1.0,
        mu in 0.0f64..1.0,
        history in prop::array::uniform3(-1e-4f64..1e-4),
    ) {
        let Some(contact) = contact else { return Ok(()) };
        let model = params(kappa, mu, 0.9, TangentialOrdering::LammpsClassic).build().unwrap();
        let n = contact.normal;
        let stored = Vec3::new(history[0], history[1], history[2]);
        let mut h = TangentialSpring { displacement: stored, started: true };
        let f = model.force(&contact, &mut h);
        let xi = stored + contact.slip_velocity * contact.dt;
        let xi = xi - xi.dot(&n) * n;
        let trial = -kappa * 1.0e8 * xi;
        let limit = mu * f.normal.abs();
        let ft = f.tangential.norm();
        prop_assert!(ft <= limit * (1.0 + 1e-12) + 1e-300);
        if trial.norm() > limit * (1.0 + 1e-9) {
            prop_assert!((ft - limit).abs() <= 1e-9 * limit.max(1e-300));
        } else if trial.norm() < limit * (1.0 - 1e-9) {
            prop_assert!((f.tangential - trial).norm() <= 1e-9 * trial.norm().max(1e-300));
        }
    }

    /// Luding's rotation keeps the spring length under a pure rotation of the normal.
    #[test]
    fn luding_rotation_keeps_length(
        normal in prop::array::uniform3(-1.0f64..1.0),
        tilt in prop::array::uniform3(-0.1f64..0.1),
    ) {
        let Some(n0) = unit(normal) else { return Ok(()) };
        let Some(n1) = unit([n0.x + tilt[0], n0.y + tilt[1], n0.z + tilt[2]]) else { return Ok(()) };
        let any = if n0.x.abs() < 0.9 { Vec3::x() } else { Vec3::y() };
        let stored = n0.cross(&any).normalize() * 1e-6;
        let model = params(0.75, 1.0e6, 1.0, TangentialOrdering::Luding).build().unwrap();
        let mut contact = ContactState::head_on(1e-4, 0.5, 0.25, 1e-6);
        contact.normal = n1;
        let mut h = TangentialSpring { displacement: stored, started: true };
        let f = model.force(&contact, &mut h);
        prop_assert!(!f.sliding);
        prop_assert!((h.displacement.norm() - 1e-6).abs() < 1e-15);
        prop_assert!(h.displacement.dot(&n1).abs() < 1e-15);
    }
}

#[test]
fn overlap_weighted_first_increment() {
    let mut p = params(0.75, 0.5, 1.0, TangentialOrdering::Luding);
    p.first_increment = FirstIncrement::OverlapWeighted;
    let model = p.build().unwrap();
    let dt = 1e-5;
    let mut c = ContactState::head_on(0.3 * 2.0 * dt, 0.5, 0.25, dt);
    c.normal_velocity = 2.0; // overlapped for 0.3 dt
    c.slip_velocity = Vec3::new(0.01, 0.0, 0.0);
    let mut h = TangentialSpring::default();
    model.force(&c, &mut h);
    assert_relative_eq!(h.displacement.x, 0.01 * 0.3 * dt, max_relative = 1e-12);
    // Later steps take the full step.
    model.force(&c, &mut h);
    assert_relative_eq!(h.displacement.x, 0.01 * 1.3 * dt, max_relative = 1e-12);
    // The LAMMPS-faithful choice takes a full step at once.
    let full = params(0.75, 0.5, 1.0, TangentialOrdering::Luding).build().unwrap();
    let mut h = TangentialSpring::default();
    full.force(&c, &mut h);
    assert_relative_eq!(h.displacement.x, 0.01 * dt, max_relative = 1e-12);
}

#[test]
fn lever_arms() {
    let luding = params(0.75, 0.5, 1.0, TangentialOrdering::Luding).build().unwrap();
    let classic = params(0.75, 0.5, 1.0, TangentialOrdering::LammpsClassic).build().unwrap();
    assert_eq!(luding.lever_arm(0.5, 0.01), 0.495);
    assert_eq!(classic.lever_arm(0.5, 0.01), 0.5);
}

#[test]
fn rejects_bad_kappa() {
    let mut p = LsdParameters::paper();
    p.stiffness_ratio = 0.0;
    let err = p.build().unwrap_err();
    assert!(err.to_string().contains("kappa"), "{err}");
    p.stiffness_ratio = 0.5;
    p.friction = -0.1;
    assert!(p.build().unwrap_err().to_string().contains("mu"));
}
