//! Two threads give the one-thread trajectory bit for bit (`Simulation::set_threads`): the
//! same positions, velocities, spins, forces, memory order, pair and wall histories, neighbour
//! builds and statistics after runs that cross many list builds and spatial sorts, in chunks
//! of every length (so runs end in the middle of a build interval and right after a build),
//! with contacts within and across the two particle blocks; and the same errors at the same
//! step when a run fails.

use dem_core::SimulationError;
use dem_tests::{ShakenBed, Sim, particle_bits};

/// The shaken bed of these tests (`dem_tests::ShakenBed`), with a lid, skin 0.1 d and a
/// re-sort every 4 builds.
fn bed(count: usize, side: f64, seed: u64, base_kn: f64) -> Sim {
    ShakenBed { count, side, seed, layer_spacing: 1.05, base_kn, lid: true, skin: 0.1, sort_every: 4 }.build()
}

/// Everything a later step depends on, as bits.
fn fingerprint(sim: &Sim) -> (Vec<Vec<u64>>, String, u64, u64) {
    let state = sim.state();
    let histories = format!("{:?} {:?} {:?}", state.pairs, state.pair_histories, state.wall_histories);
    let stats = sim.statistics();
    (
        sim.particles().iter().map(particle_bits).collect(),
        format!("{histories} {stats:?} {:?}", stats.max_overlap_fraction.to_bits()),
        sim.neighbours().builds(),
        sim.step_count(),
    )
}

/// Pairs joining the two particle blocks that overlap now.
fn joining_pairs_in_contact(sim: &Sim) -> usize {
    let (list, particles) = (sim.neighbours(), sim.particles());
    list.pairs[list.segments().second_block_end..]
        .iter()
        .filter(|pair| {
            let (a, b) = (&particles[pair.i as usize], &particles[pair.j as usize]);
            sim.domain().separation(&a.position, &b.position).norm() < a.radius + b.radius
        })
        .count()
}

#[test]
fn two_threads_are_bit_identical_to_one() {
    for (count, side, seed) in [(1201, 16.0, 3), (800, 20.0, 8)] {
        let mut one = bed(count, side, seed, 1.0e5);
        let mut two = bed(count, side, seed, 1.0e5);
        two.set_threads(2).unwrap();
        assert_eq!((one.threads(), two.threads()), (1, 2));
        let (mut contacts, mut joining_checked, mut joining_contacts) = (0usize, false, 0usize);
        for chunk in [1u64, 1, 2, 37, 500, 3, 4000, 1, 777, 9000, 13] {
            one.run(chunk).unwrap();
            two.run(chunk).unwrap();
            assert_eq!(fingerprint(&one), fingerprint(&two), "N = {count}, after a chunk of {chunk}");
            contacts += one.statistics().pair_contacts;
            let s = one.neighbours().segments();
            joining_checked |= s.second_block_end < one.neighbours().pairs.len() && s.first_block_end > 0;
            joining_contacts += joining_pairs_in_contact(&one);
        }
        // The comparison covered builds, sorts, contacts and pairs of all three groups, and
        // contacts across the blocks (whose partner kinematics come from the other side's halo).
        assert!(one.neighbours().builds() > 40, "{} builds", one.neighbours().builds());
        assert!(contacts > 0 && joining_checked, "contacts {contacts}");
        assert!(joining_contacts > 0, "N = {count}: no contact across the blocks at the chunk ends");
    }
}

#[test]
fn two_threads_fail_like_one() {
    // A base far too soft for the bed: an overlap beyond 5% of a diameter.
    let mut one = bed(800, 20.0, 5, 300.0);
    let mut two = bed(800, 20.0, 5, 300.0);
    two.set_threads(2).unwrap();
    let (a, b) = (one.run(200_000), two.run(200_000));
    assert!(matches!(a, Err(SimulationError::ExcessiveOverlap { .. })), "{a:?}");
    assert_eq!(a, b);
    assert_eq!(fingerprint(&one), fingerprint(&two));

    // A sphere of the second block fired through the base within a step: an escape.
    let mut one = bed(800, 20.0, 5, 1.0e5);
    let mut two = bed(800, 20.0, 5, 1.0e5);
    two.set_threads(2).unwrap();
    for sim in [&mut one, &mut two] {
        sim.run(10).unwrap();
        let lowest = (400..800)
            .min_by(|&a, &b| sim.particles()[a].position.z.total_cmp(&sim.particles()[b].position.z))
            .unwrap();
        sim.particles_mut()[lowest].velocity.z = -5.0e4;
    }
    let (a, b) = (one.run(100), two.run(100));
    assert!(matches!(a, Err(SimulationError::Escaped { .. })), "{a:?}");
    assert_eq!(a, b);

    // A non-finite velocity in the second block.
    let mut one = bed(800, 20.0, 5, 1.0e5);
    let mut two = bed(800, 20.0, 5, 1.0e5);
    two.set_threads(2).unwrap();
    for sim in [&mut one, &mut two] {
        sim.run(10).unwrap();
        sim.particles_mut()[700].velocity.x = f64::NAN;
    }
    let (a, b) = (one.run(100), two.run(100));
    assert!(matches!(a, Err(SimulationError::NonFinite { .. })), "{a:?}");
    // (NaN != NaN: compare the reports.)
    assert_eq!(format!("{a:?}"), format!("{b:?}"));
}

#[test]
fn thread_counts_other_than_one_or_two_are_refused() {
    let mut sim = bed(100, 10.0, 1, 1.0e5);
    for bad in [0, 3, 64] {
        let e = sim.set_threads(bad).unwrap_err().to_string();
        assert!(e.contains("threads") && e.contains("1 or 2"), "{e}");
    }
    assert_eq!(sim.threads(), 1);
}
