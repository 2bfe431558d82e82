//! Contact histories survive neighbour-list rebuilds and re-orderings of the particles
//! unchanged, and the trajectory does not notice them.
//!
//! The scene, under gravity: a slow, oblique, sticking pair collision in mid-air (ids 3 and 6,
//! `ψ₁ = κ v_t/(μ v_n) ≈ 0.06`, so the tangential spring is loaded and below the Coulomb
//! limit), a sphere resting on the base with a small sideways velocity (id 4: its wall spring
//! oscillates below the limit), and a few free spheres so that re-orderings move things
//! around. Every particle has at most one pair contact, so the order in which pair forces are
//! summed cannot change any bit, and runs can be compared bit for bit.

use dem_contact::ContactModel;
use dem_core::{Particle, PeriodicBox, Vec3, WallFacing};
use dem_tests::{
    Model, Sim, lsd, lsd_contact_time, pair_history, particle_bits, simulation, sorted_by_id, static_wall, unit_sphere,
};

const KN: f64 = 1.0e5;

type History = <Model as ContactModel>::History;

fn scene(skin: f64, restitution: f64) -> Sim {
    let model = lsd(KN, restitution, 2.0 / 7.0, 0.5);
    let dt = lsd_contact_time(KN, restitution, 0.5) / 100.0;
    // Pair 3–6 approaching along x at 0.2 with a relative tangential velocity 0.02 along y,
    // 5 steps' travel apart.
    let gap = 5.0 * 0.2 * dt;
    let mut particles = vec![
        unit_sphere(3, Vec3::new(5.0, 5.0, 6.0), Vec3::new(0.1, 0.01, 0.0)),
        unit_sphere(6, Vec3::new(6.0 + gap, 5.0, 6.0), Vec3::new(-0.1, -0.01, 0.0)),
        // Resting on the base at its equilibrium overlap m g/k_n, moving sideways.
        unit_sphere(4, Vec3::new(2.0, 7.0, 0.5 - 1.0 / KN), Vec3::new(0.002, 0.0, 0.0)),
    ];
    for (k, id) in [0u64, 1, 2, 5, 7].into_iter().enumerate() {
        particles.push(unit_sphere(id, Vec3::new(1.0 + 1.7 * k as f64, 2.0, 3.0 + k as f64), Vec3::zeros()));
    }
    let base = static_wall("base", 0.0, WallFacing::Up, model);
    simulation(particles, PeriodicBox::new(10.0, 10.0), model, vec![base], Vec3::new(0.0, 0.0, -1.0), skin, dt)
}

fn index_of(sim: &Sim, id: u64) -> usize {
    sim.particles().iter().position(|p| p.id == id).unwrap()
}

/// The pair history of 3–6 and the wall history of 4, found by global id.
fn histories(sim: &Sim) -> (History, History) {
    let pair = pair_history(sim, 3, 6).expect("pair 3-6 is in the list");
    (pair, *sim.wall_history(0, index_of(sim, 4)))
}

fn bits(particles: &[Particle]) -> Vec<Vec<u64>> {
    sorted_by_id(particles).iter().map(particle_bits).collect()
}

fn spring_bits(h: &History) -> [u64; 3] {
    [h.displacement.x.to_bits(), h.displacement.y.to_bits(), h.displacement.z.to_bits()]
}

/// Runs into the middle of the pair contact and checks the springs are loaded and sticking.
fn mid_contact(skin: f64, restitution: f64) -> Sim {
    let mut sim = scene(skin, restitution);
    sim.run(45).unwrap();
    assert_eq!(sim.statistics().pair_contacts, 1);
    assert_eq!(sim.statistics().wall_contacts, 1);
    let (pair, wall) = histories(&sim);
    // Loaded, and well below the Coulomb limit: k_t|ξ| < μ F_n.
    let k_t = 2.0 / 7.0 * KN;
    let pair_force = sim.particles()[index_of(&sim, 3)].force;
    assert!(pair.started && pair.displacement.norm() > 1e-7, "{pair:?}");
    assert!(k_t * pair.displacement.norm() < 0.5 * 0.5 * pair_force.x.abs(), "{pair:?} {pair_force:?}");
    assert!(wall.started && wall.displacement.norm() > 1e-7, "{wall:?}");
    assert!(k_t * wall.displacement.norm() < 0.5 * 0.5, "{wall:?}");
    sim
}

/// Advances both runs `steps` steps, asserting bit-identical particles (by id) after each.
fn assert_same_trajectory(a: &mut Sim, b: &mut Sim, steps: usize) {
    for step in 0..steps {
        a.step().unwrap();
        b.step().unwrap();
        assert_eq!(bits(a.particles()), bits(b.particles()), "trajectories differ {step} steps later");
    }
}

/// Rebuilds every few steps (a skin of 1e-4 d) against none at all (a skin of 0.5 d): the
/// same bits, the same springs.
#[test]
fn history_survives_frequent_rebuilds() {
    let mut frequent = scene(1e-4, 0.9);
    let mut rare = scene(0.5, 0.9);
    let (builds_frequent, builds_rare) = (frequent.neighbours().builds(), rare.neighbours().builds());
    let mut in_contact_steps = 0;
    for step in 0..200 {
        frequent.step().unwrap();
        rare.step().unwrap();
        assert_eq!(bits(frequent.particles()), bits(rare.particles()), "step {step}");
        if frequent.statistics().pair_contacts == 1 {
            in_contact_steps += 1;
            let (a, b) = (histories(&frequent), histories(&rare));
            assert_eq!((spring_bits(&a.0), spring_bits(&a.1)), (spring_bits(&b.0), spring_bits(&b.1)), "step {step}");
        }
    }
    let rebuilds = frequent.neighbours().builds() - builds_frequent;
    println!(
        "{in_contact_steps} steps in contact, {rebuilds} rebuilds against {}",
        rare.neighbours().builds() - builds_rare
    );
    assert!(in_contact_steps > 50);
    assert!(rebuilds > 10, "only {rebuilds} rebuilds");
    assert_eq!(rare.neighbours().builds(), builds_rare);
}

/// `permute` (a reversal) and `sort_spatially` in the middle of the contact keep both springs
/// bit for bit, and the run then follows the un-permuted one bit for bit.
#[test]
fn history_survives_reordering() {
    let reference = mid_contact(0.1, 0.9);
    let before = histories(&reference);

    let mut permuted = reference.clone();
    let n = permuted.particles().len();
    let reversal: Vec<usize> = (0..n).rev().collect();
    permuted.permute(&reversal);
    assert_ne!(index_of(&permuted, 4), index_of(&reference, 4));
    assert_eq!(histories(&permuted), before);
    assert_eq!(bits(permuted.particles()), bits(reference.particles()));

    let mut sorted = reference.clone();
    // Shuffle first, so that sorting has work to do.
    let order = [5, 2, 7, 0, 3, 6, 1, 4];
    sorted.permute(&order);
    sorted.sort_spatially();
    assert_eq!(histories(&sorted), before);

    let mut reference_a = reference.clone();
    let mut reference_b = reference;
    assert_same_trajectory(&mut reference_a, &mut permuted, 100);
    assert_same_trajectory(&mut reference_b, &mut sorted, 100);
}

/// Records swapped through `particles_mut` (the two of the contact, and one of them with a
/// free sphere), then `refresh`: the pair history follows the particles' ids, not the indices
/// the pair had before (a build carries histories by index only while no particle moved in
/// memory, and checks it by id).
#[test]
fn history_follows_ids_when_records_are_swapped_by_hand() {
    let reference = mid_contact(0.1, 0.9);
    let before = histories(&reference);
    for (a, b) in [(3, 6), (3, 0), (6, 7)] {
        let mut swapped = reference.clone();
        let (ia, ib) = (index_of(&swapped, a), index_of(&swapped, b));
        swapped.particles_mut().swap(ia, ib);
        swapped.refresh().unwrap();
        assert_eq!(histories(&swapped).0, before.0, "swapping ids {a} and {b} lost the pair's spring");
        let loaded = swapped.neighbours().histories.iter().filter(|h| **h != History::default()).count();
        assert_eq!(loaded, 1, "swapping ids {a} and {b}: one loaded pair history, that of 3-6");
    }
}

/// The same after a restore: the restored list knows the ids its pairs were built for.
#[test]
fn history_follows_ids_when_records_are_swapped_after_a_restore() {
    let reference = mid_contact(0.1, 0.9);
    let before = histories(&reference);
    let mut restored = scene(0.1, 0.9);
    restored.restore(reference.state()).unwrap();
    let (a, b) = (index_of(&restored, 3), index_of(&restored, 6));
    restored.particles_mut().swap(a, b);
    restored.refresh().unwrap();
    assert_eq!(histories(&restored).0, before.0, "the restored pair lost its spring");
}

/// `refresh` (a forced rebuild and force recomputation) in the middle of the contact leaves
/// both springs bit for bit as they were, however often it is called: it evaluates the forces
/// without advancing time, so without adding `v_s Δt` to the springs.
#[test]
fn refresh_keeps_histories() {
    for restitution in [0.9, 1.0] {
        let reference = mid_contact(0.1, restitution);
        let before = histories(&reference);
        let mut refreshed = reference.clone();
        let builds = refreshed.neighbours().builds();
        refreshed.refresh().unwrap();
        assert_eq!(refreshed.neighbours().builds(), builds + 1);
        assert_eq!(histories(&refreshed), before, "refresh changed the contact histories");
        refreshed.refresh().unwrap();
        assert_eq!(histories(&refreshed), before, "a second refresh changed the contact histories");
    }
}

/// Without dashpots the forces depend only on positions and springs, so `refresh` on an
/// unchanged state reproduces the step's forces and the run continues as if nothing happened,
/// up to rounding: the only difference is Luding's re-projection of a spring that already lies
/// in the tangent plane, a last-bit change. (With dashpots the step's forces used half-step
/// velocities, `refresh` the current ones, so the damping forces differ by `c_n F Δt/2m`.)
#[test]
fn refresh_of_an_undamped_contact_changes_nothing() {
    let mut reference = mid_contact(0.1, 1.0);
    let mut refreshed = reference.clone();
    refreshed.refresh().unwrap();
    let close = |a: &Sim, b: &Sim, tol: f64| {
        for (p, q) in sorted_by_id(a.particles()).iter().zip(&sorted_by_id(b.particles())) {
            for (u, v) in [(p.position, q.position), (p.velocity, q.velocity), (p.force, q.force), (p.torque, q.torque)]
            {
                assert!((u - v).norm() <= tol * u.norm().max(1e-3), "particle {}: {u:?} vs {v:?}", p.id);
            }
        }
    };
    close(&reference, &refreshed, 4.0 * f64::EPSILON);
    for _ in 0..100 {
        reference.step().unwrap();
        refreshed.step().unwrap();
        close(&reference, &refreshed, 1e-12);
    }
}

/// A contact's spring is dropped when it opens: a sphere bounces obliquely off a vibrating
/// base (the base moves, so the reach test of the fused pass sees the wall's speed) and off a
/// partner, and once each contact is open its history is fresh again, also for a sphere that
/// leaves the wall at many times the speed it came in with. The first steps of each contact
/// load the spring, so a history left behind would show.
#[test]
fn histories_are_dropped_when_contacts_open() {
    let model = lsd(KN, 0.9, 2.0 / 7.0, 0.5);
    let dt = lsd_contact_time(KN, 0.9, 0.5) / 50.0;
    let base = dem_core::PlaneWall {
        name: "base".into(),
        height: 0.0,
        facing: WallFacing::Up,
        motion: dem_core::WallMotion::Sinusoidal { amplitude: 0.05, frequency: 4.0, phase: 0.0 },
        model,
    };
    let particles = vec![
        unit_sphere(0, Vec3::new(2.0, 2.0, 0.56), Vec3::new(0.4, 0.0, -0.3)),
        unit_sphere(1, Vec3::new(6.0, 5.0, 6.0), Vec3::new(0.2, 0.05, 0.0)),
        unit_sphere(2, Vec3::new(7.05, 5.0, 6.0), Vec3::new(-0.2, -0.05, 0.0)),
    ];
    let mut sim = simulation(particles, PeriodicBox::new(10.0, 10.0), model, vec![base], Vec3::zeros(), 0.1, dt);
    let (mut wall_loaded, mut pair_loaded) = (false, false);
    for _ in 0..20_000 {
        sim.run(1).unwrap();
        let i = index_of(&sim, 0);
        let h = *sim.wall_history(0, i);
        let gap = sim.particles()[i].position.z - sim.wall_state(0).height - 0.5;
        if gap < 0.0 {
            wall_loaded |= h != History::default();
        } else {
            assert_eq!(h, History::default(), "wall spring kept with the sphere {gap} above the base");
        }
        let separation =
            (sim.particles()[index_of(&sim, 2)].position - sim.particles()[index_of(&sim, 1)].position).norm();
        match pair_history(&sim, 1, 2) {
            Some(h) if separation < 1.0 => pair_loaded |= h != History::default(),
            Some(h) => assert_eq!(h, History::default(), "pair spring kept at separation {separation}"),
            None => {}
        }
    }
    assert!(
        wall_loaded && pair_loaded,
        "the contacts did not load their springs: wall {wall_loaded}, pair {pair_loaded}"
    );
}
