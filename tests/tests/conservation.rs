//! Momentum balance of the engine's pair forces (docs/physics.md §1.5 and the `lever_arm` contract
//! of `ContactModel`), for random overlapping pairs with random velocities, spins, radii,
//! masses, model parameters and tangential histories (built up over a few steps).
//!
//! For a pair the force on j is minus the force on i, so linear momentum is conserved to
//! rounding. About any origin the total torque is `(x_i − x_j) × F_i + (l_i + l_j) n̂ × F_t
//! = (l_i + l_j − |x_j − x_i|) n̂ × F_t`: zero with Luding's lever arms `l = R − δ/2` (their sum
//! is the centre distance), and exactly `δ n̂ × F_t` with LAMMPS's `l = R`.

use dem_contact::TangentialOrdering;
use dem_core::{Particle, PeriodicBox, Vec3};
use dem_tests::{lsd_parameters, simulation};
use proptest::prelude::*;

/// Everything random about one case.
#[derive(Clone, Debug)]
struct Case {
    radii: [f64; 2],
    masses: [f64; 2],
    direction: Vec3,
    overlap_fraction: f64,
    centre: Vec3,
    velocities: [Vec3; 2],
    spins: [Vec3; 2],
    restitution: f64,
    kappa: f64,
    mu: f64,
    dt: f64,
    steps: u64,
}

fn vec3(range: std::ops::Range<f64>) -> impl Strategy<Value = Vec3> {
    prop::array::uniform3(range).prop_map(|a| Vec3::new(a[0], a[1], a[2]))
}

fn case() -> impl Strategy<Value = Case> {
    (
        (prop::array::uniform2(0.3f64..0.7), prop::array::uniform2(0.5f64..2.0)),
        vec3(-1.0..1.0).prop_filter("a direction", |v| v.norm() > 0.1),
        0.004f64..0.04,
        vec3(6.0..14.0),
        (prop::array::uniform2(vec3(-2.0..2.0)), prop::array::uniform2(vec3(-10.0..10.0))),
        (0.5f64..=1.0, 0.2f64..1.0, 0.05f64..1.0),
        (1e-6f64..2e-5, 1u64..6),
    )
        .prop_map(
            |(
                (radii, masses),
                d,
                overlap_fraction,
                centre,
                (velocities, spins),
                (restitution, kappa, mu),
                (dt, steps),
            )| {
                Case {
                    radii,
                    masses,
                    direction: d.normalize(),
                    overlap_fraction,
                    centre,
                    velocities,
                    spins,
                    restitution,
                    kappa,
                    mu,
                    dt,
                    steps,
                }
            },
        )
}

/// Builds the pair, steps it `case.steps` times, and returns the two particles (in id order),
/// or `None` if the contact opened meanwhile.
fn evolve(case: &Case, ordering: TangentialOrdering) -> Option<[Particle; 2]> {
    let mut params = lsd_parameters(1.0e6, case.restitution, case.kappa, case.mu);
    params.ordering = ordering;
    let model = params.build().unwrap();
    // Overlap as a fraction of the smaller diameter, below the engine's 5 % limit.
    let overlap = case.overlap_fraction * 2.0 * case.radii[0].min(case.radii[1]);
    let xj = case.centre + (case.radii[0] + case.radii[1] - overlap) * case.direction;
    let mut particles = Vec::new();
    for (k, x) in [case.centre, xj].into_iter().enumerate() {
        let mut p = Particle::solid_sphere(k as u64, x, case.velocities[k], case.radii[k], case.masses[k]);
        p.angular_velocity = case.spins[k];
        particles.push(p);
    }
    let mut sim = simulation(particles, PeriodicBox::new(20.0, 20.0), model, vec![], Vec3::zeros(), 0.1, case.dt);
    for _ in 0..case.steps {
        sim.step().ok()?;
    }
    if sim.statistics().pair_contacts != 1 {
        return None;
    }
    let p = sim.particles();
    Some([p[0], p[1]])
}

struct Balance {
    /// `|F_i + F_j|`.
    force_sum: f64,
    /// `Σ x × F + T` about the origin.
    torque_sum: Vec3,
    /// Rounding scale of the torque sum: `Σ |x||F| + |T|`.
    torque_scale: f64,
    force_scale: f64,
    /// Overlap and tangential force on i.
    overlap: f64,
    normal: Vec3,
    tangential: Vec3,
}

fn balance(p: &[Particle; 2]) -> Balance {
    let sep = p[1].position - p[0].position;
    let normal = sep / sep.norm();
    let f = p[0].force;
    Balance {
        force_sum: (p[0].force + p[1].force).norm(),
        torque_sum: p.iter().map(|q| q.position.cross(&q.force) + q.torque).sum(),
        torque_scale: p.iter().map(|q| q.position.norm() * q.force.norm() + q.torque.norm()).sum(),
        force_scale: p[0].force.norm() + p[1].force.norm(),
        overlap: p[0].radius + p[1].radius - sep.norm(),
        normal,
        tangential: f - f.dot(&normal) * normal,
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(500))]

    /// Luding's lever arm `R − δ/2`: linear and angular momentum are conserved to rounding.
    #[test]
    fn luding_pair_conserves_momenta(case in case()) {
        let Some(p) = evolve(&case, TangentialOrdering::Luding) else { return Ok(()) };
        let b = balance(&p);
        prop_assert!(b.force_sum <= 4.0 * f64::EPSILON * b.force_scale, "F_i + F_j = {}", b.force_sum);
        prop_assert!(b.tangential.norm() > 0.0);
        let tol = 32.0 * f64::EPSILON * b.torque_scale;
        prop_assert!(
            b.torque_sum.norm() <= tol,
            "torque sum {} > {tol} (|F_t| = {})",
            b.torque_sum.norm(),
            b.tangential.norm()
        );
    }

    /// LAMMPS's lever arm `R`: the torque sum is `δ n̂ × F_t`, nonzero and bounded by
    /// `δ |F_t|`.
    #[test]
    fn lammps_classic_pair_torque_residual_is_overlap_times_tangential_force(case in case()) {
        let Some(p) = evolve(&case, TangentialOrdering::LammpsClassic) else { return Ok(()) };
        let b = balance(&p);
        prop_assert!(b.force_sum <= 4.0 * f64::EPSILON * b.force_scale, "F_i + F_j = {}", b.force_sum);
        let tol = 32.0 * f64::EPSILON * b.torque_scale;
        let expected = b.overlap * b.normal.cross(&b.tangential);
        let residual = b.torque_sum.norm();
        let bound = b.overlap * b.tangential.norm();
        prop_assert!((b.torque_sum - expected).norm() <= tol, "torque sum {:?}, expected {:?}", b.torque_sum, expected);
        prop_assert!(residual <= bound * (1.0 + 1e-12) + tol, "residual {residual} > delta |F_t| = {bound}");
        // Well above rounding, so it is genuinely nonzero.
        prop_assert!(bound > 1e3 * tol, "delta |F_t| = {bound} is not above rounding {tol}");
        prop_assert!(residual > 0.5 * bound, "residual {residual} vs delta |F_t| = {bound}");
    }
}
