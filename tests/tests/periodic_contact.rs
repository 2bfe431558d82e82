//! A contact across the periodic boundary behaves exactly like its unwrapped copy in the middle
//! of the box: same forces and torques, and the same collision, through neighbour rebuilds
//! that re-wrap the positions and carry the contact history across.

use dem_core::{Particle, PeriodicBox, Vec3};
use dem_tests::{Sim, lsd, lsd_contact_time, simulation};
use proptest::prelude::*;

const L: f64 = 20.0;

fn vec3(range: std::ops::Range<f64>) -> impl Strategy<Value = Vec3> {
    prop::array::uniform3(range).prop_map(|a| Vec3::new(a[0], a[1], a[2]))
}

/// A colliding pair of random sizes whose first particle sits within 0.6 of the corner
/// `x = y = 0`, so that the pair straddles the `x` edge, the `y` edge or both. `shift` moves
/// the whole configuration (then wrapped into the box by the engine).
#[allow(clippy::too_many_arguments)]
fn pair(
    radii: [f64; 2],
    corner_offset: Vec3,
    direction: Vec3,
    overlap: f64,
    velocities: [Vec3; 2],
    spins: [Vec3; 2],
    shift: Vec3,
) -> Vec<Particle> {
    let xi = corner_offset + Vec3::new(0.0, 0.0, 5.0) + shift;
    let xj = xi + (radii[0] + radii[1] - overlap) * direction;
    [xi, xj]
        .into_iter()
        .enumerate()
        .map(|(k, x)| {
            let mut p = Particle::solid_sphere(k as u64, x, velocities[k], radii[k], 1.0);
            p.angular_velocity = spins[k];
            p
        })
        .collect()
}

/// Largest difference between the two runs, `b` being `a` moved by `shift`: positions
/// (modulo the box) relative to the box side, velocities relative to `max(|v|, 1)`, forces and
/// torques relative to `force_scale` and `force_scale·R`.
fn compare(a: &Sim, b: &Sim, shift: Vec3, force_scale: f64) -> f64 {
    let domain = a.domain();
    let mut worst: f64 = 0.0;
    for (p, q) in a.particles().iter().zip(b.particles()) {
        assert_eq!(p.id, q.id);
        worst = worst.max(domain.separation_any(&(p.position + shift), &q.position).norm() / L);
        for (u, v) in [(p.velocity, q.velocity), (p.angular_velocity, q.angular_velocity)] {
            worst = worst.max((u - v).norm() / u.norm().max(1.0));
        }
        worst = worst.max((p.force - q.force).norm() / force_scale);
        worst = worst.max((p.torque - q.torque).norm() / (force_scale * p.radius));
    }
    worst
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// The pair straddling a periodic edge and the same pair moved by half a box agree at every
    /// step of a full collision, up to rounding. The two differ only in the rounding of their
    /// positions (`ulp(L) ≈ 4e-15`), which perturbs the forces by `≈ k_n·4e-15`, a relative
    /// `4e-12` of the force scale `k_n δ₀` (`δ₀ ≥ 1e-3`); over 150 steps of a two-body
    /// collision that stays well below `1e-9`.
    #[test]
    fn contact_across_the_boundary_equals_its_unwrapped_copy(
        radii in prop::array::uniform2(0.35f64..0.65),
        corner_offset in vec3(-0.6..0.6),
        direction in vec3(-1.0..1.0).prop_filter("a direction", |v| v.norm() > 0.1),
        overlap in 1e-3f64..2e-2,
        velocities in prop::array::uniform2(vec3(-1.0..1.0)),
        spins in prop::array::uniform2(vec3(-5.0..5.0)),
        kappa in 0.2f64..1.0,
        mu in 0.05f64..1.0,
    ) {
        let direction = direction.normalize();
        let model = lsd(1.0e6, 0.9, kappa, mu);
        let dt = lsd_contact_time(1.0e6, 0.9, 0.5) / 50.0;
        let domain = PeriodicBox::new(L, L);
        // A small skin: the list is rebuilt (and positions re-wrapped) every few steps. At most
        // an eighth of the fastest particle's travel over the 150 steps, so that slow pairs too
        // see several rebuilds (a fixed 0.004 gave fewer than four for |v| < 0.7, a case
        // proptest found and keeps in periodic_contact.proptest-regressions); at least 1e-6
        // (a pair at rest still moves apart by half its overlap, ≥ 5e-4).
        let fastest = velocities.iter().map(|v| v.norm()).fold(0.0, f64::max);
        let skin = (fastest * 150.0 * dt / 8.0).clamp(1e-6, 0.004);
        let across = pair(radii, corner_offset, direction, overlap, velocities, spins, Vec3::zeros());
        let shift = Vec3::new(0.5 * L, 0.5 * L, 0.0);
        let inside = pair(radii, corner_offset, direction, overlap, velocities, spins, shift);
        let mut a = simulation(across, domain, model, vec![], Vec3::zeros(), skin, dt);
        let mut b = simulation(inside, domain, model, vec![], Vec3::zeros(), skin, dt);
        prop_assert_eq!(a.statistics().pair_contacts, 1);
        // Only pairs whose stored positions lie on opposite sides of an edge.
        let straddles = |sim: &Sim| {
            let p = sim.particles();
            let d = p[1].position - p[0].position;
            d.x.abs() > 0.5 * L || d.y.abs() > 0.5 * L
        };
        prop_assume!(straddles(&a));
        prop_assert!(!straddles(&b));
        let force_scale = 1.0e6 * overlap;
        let mut worst = compare(&a, &b, shift, force_scale);
        for _ in 0..150 {
            a.step().unwrap();
            b.step().unwrap();
            prop_assert_eq!(a.statistics().pair_contacts, b.statistics().pair_contacts);
            worst = worst.max(compare(&a, &b, shift, force_scale));
        }
        prop_assert!(worst < 1e-9, "runs differ by {worst:e}");
        // The collision is over and the list was rebuilt several times during it.
        prop_assert_eq!(a.statistics().pair_contacts, 0);
        prop_assert!(a.neighbours().builds() > 3);
    }
}
