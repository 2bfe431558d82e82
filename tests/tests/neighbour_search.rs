//! The cell-list neighbour search finds exactly the pairs that testing every pair finds
//! (`dem_core::neighbour::brute_force_pairs`), on random periodic configurations with
//! polydisperse radii, particles at and near the periodic edges, and a few particles very high
//! up in the same columns as the bed (each column holds its particles by height).

use dem_core::neighbour::brute_force_pairs;
use dem_core::{NeighbourList, Particle, PeriodicBox, Vec3};
use dem_tests::{lsd, simulation, unit_sphere};
use proptest::prelude::*;

/// The list's pairs as sorted `(smaller id, larger id)` keys, checking that each pair is
/// stored with the smaller id first.
fn list_keys<H: Copy + Default + PartialEq>(list: &NeighbourList<H>, particles: &[Particle]) -> Vec<(u64, u64)> {
    let mut keys: Vec<(u64, u64)> = list
        .pairs
        .iter()
        .map(|pair| {
            let (a, b) = (particles[pair.i as usize].id, particles[pair.j as usize].id);
            assert!(a < b, "pair stored with the larger id first: {a} {b}");
            (a, b)
        })
        .collect();
    keys.sort_unstable();
    keys
}

/// The pairs are grouped as [`dem_core::neighbour::PairSegments`] says: first those within
/// the first block of particles (indices below `middle`), then within the second, then across.
fn assert_segments<H: Copy + Default + PartialEq>(list: &NeighbourList<H>, n: usize) {
    let s = list.segments();
    assert_eq!(s.middle, dem_core::neighbour::block_boundary(n));
    assert!(s.first_block_end <= s.second_block_end && s.second_block_end <= list.pairs.len());
    for (k, pair) in list.pairs.iter().enumerate() {
        let (a, b) = ((pair.i as usize) < s.middle, (pair.j as usize) < s.middle);
        let group = if k < s.first_block_end {
            a && b
        } else if k < s.second_block_end {
            !a && !b
        } else {
            a != b
        };
        assert!(group, "pair {k} ({}, {}) outside its segment {s:?}", pair.i, pair.j);
    }
    // Within the blocks the pairs are sorted by later member (larger index), and
    // `later_member_starts` says where each particle's pairs as later member lie.
    let later = |p: &dem_core::neighbour::Pair| p.i.max(p.j) as usize;
    let within = &list.pairs[..s.second_block_end];
    assert!(within.windows(2).all(|w| later(&w[0]) <= later(&w[1])), "within-block pairs out of order");
    let starts = list.later_member_starts();
    if n > 0 {
        assert_eq!(starts.len(), n + 1);
        for k in 0..n {
            let mine = &within[starts[k] as usize..starts[k + 1] as usize];
            assert!(mine.iter().all(|p| later(p) == k), "pairs listed under particle {k}");
            assert_eq!(mine.len(), within.iter().filter(|p| later(p) == k).count(), "pairs of particle {k}");
        }
    }
}

/// One coordinate in `[0, period)`: uniform, or within 0.05 of either edge, or on an edge.
fn coordinate(period: f64) -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => (0.0..1.0f64).prop_map(move |u| u * period),
        2 => 0.0..0.05f64,
        2 => (0.0..0.05f64).prop_map(move |u| period - u),
        1 => Just(0.0),
        1 => Just(period * (1.0 - f64::EPSILON)),
    ]
}

/// A random configuration: box sides, skin, and particles with ids in a shuffled order.
fn configuration() -> impl Strategy<Value = (PeriodicBox, f64, Vec<Particle>)> {
    (4.0f64..12.0, 4.0f64..12.0, 0.01f64..0.3).prop_flat_map(|(lx, ly, skin)| {
        let particle =
            (coordinate(lx), coordinate(ly), prop_oneof![8 => 0.0f64..6.0, 1 => 995.0f64..1005.0], 0.2f64..0.7);
        (Just(lx), Just(ly), Just(skin), prop::collection::vec(particle, 2..150), any::<u64>()).prop_map(
            |(lx, ly, skin, raw, seed)| {
                let n = raw.len() as u64;
                // Ids: 3·((k·p) mod n) with a prime p > n, a permutation of multiples of 3,
                // so that memory order and id order differ.
                let p = [7919, 104_729, 1_299_709][(seed % 3) as usize];
                let particles = raw
                    .into_iter()
                    .enumerate()
                    .map(|(k, (x, y, z, r))| {
                        let id = 3 * ((k as u64 * p) % n);
                        Particle::solid_sphere(id, Vec3::new(x, y, z), Vec3::zeros(), r, 1.0)
                    })
                    .collect();
                (PeriodicBox::new(lx, ly), skin, particles)
            },
        )
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]

    /// A build finds every pair within `R_i + R_j + skin`, once, and nothing else.
    #[test]
    fn cell_list_equals_brute_force((domain, skin, particles) in configuration()) {
        let ids: std::collections::BTreeSet<u64> = particles.iter().map(|p| p.id).collect();
        prop_assert_eq!(ids.len(), particles.len());
        let mut list = NeighbourList::<()>::new(skin);
        let max_radius = particles.iter().map(|p| p.radius).fold(0.0, f64::max);
        prop_assume!(list.check_box(&domain, max_radius).is_ok());
        list.rebuild(&particles, &domain);
        prop_assert_eq!(list_keys(&list, &particles), brute_force_pairs(&particles, &domain, skin));
        assert_segments(&list, particles.len());
    }

    /// The same inside a running simulation: after particles have moved (and the engine has
    /// rebuilt and re-wrapped as it pleased) and after a random re-ordering, the list holds
    /// every pair within `R_i + R_j + skin`.
    #[test]
    fn simulation_list_equals_brute_force_after_steps_and_permutation(
        (domain, skin, particles) in configuration(),
        velocities in prop::collection::vec(prop::array::uniform3(-3.0f64..3.0), 150),
        steps in 0u64..40,
        permutation_seed in any::<u64>(),
        sort_every in 0u64..3,
    ) {
        // Keep only particles that overlap none kept before them (the engine refuses large
        // overlaps), moving laterally.
        let mut kept: Vec<Particle> = Vec::new();
        for (mut p, v) in particles.into_iter().zip(velocities) {
            if kept.iter().all(|q| domain.separation_any(&p.position, &q.position).norm() > p.radius + q.radius) {
                p.velocity = Vec3::new(v[0], v[1], v[2]);
                kept.push(p);
            }
        }
        let particles = kept;
        let max_radius = particles.iter().map(|p| p.radius).fold(0.0, f64::max);
        prop_assume!(NeighbourList::<()>::new(skin).check_box(&domain, max_radius).is_ok());
        let model = lsd(1.0e5, 0.9, 2.0 / 7.0, 0.5);
        let mut sim = simulation(particles, domain, model, vec![], Vec3::zeros(), skin, 1e-3);
        // With re-sorting at every build or every other one, the particles move in memory.
        sim.set_spatial_sort_interval(sort_every);
        for _ in 0..steps {
            sim.step().unwrap();
            // Between builds the list must still hold every pair in contact: this pins the
            // rebuild threshold (half the skin) and the displacement test.
            let listed = list_keys(sim.neighbours(), sim.particles());
            for key in brute_force_pairs(sim.particles(), &domain, 0.0) {
                prop_assert!(listed.binary_search(&key).is_ok(), "contact {key:?} not in the list");
            }
        }
        assert_segments(sim.neighbours(), sim.particles().len());
        let n = sim.particles().len();
        let mut order: Vec<usize> = (0..n).collect();
        let mut s = permutation_seed | 1;
        for k in (1..n).rev() {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            order.swap(k, (s >> 33) as usize % (k + 1));
        }
        sim.permute(&order);
        prop_assert_eq!(
            list_keys(sim.neighbours(), sim.particles()),
            brute_force_pairs(sim.particles(), &domain, skin)
        );
        assert_segments(sim.neighbours(), n);
    }
}

/// A particle that has drifted just across the periodic edge since the last build (which is
/// allowed: positions are re-wrapped only at rebuilds) must still find its neighbours across
/// the edge when `permute` rebuilds the list.
///
/// Box 20 d, skin 0.1 d: cutoff 1.1 d, 18 cells of 1.111 d. Particle 0 moves from `x = 0.01`
/// to `x = −0.035` (less than half the skin, so no rebuild); particle 1 sits at `x = 18.87`,
/// in cell 16, `20 − 0.035 − 18.87 = 1.095 < 1.1` away across the edge. Unwrapped, particle 0
/// falls in cell 0, whose neighbours are cells 17, 0 and 1.
#[test]
fn permute_finds_pairs_of_a_particle_outside_the_box() {
    let domain = PeriodicBox::new(20.0, 20.0);
    let skin = 0.1;
    let particles = vec![
        unit_sphere(0, Vec3::new(0.01, 5.0, 5.0), Vec3::new(-1.0, 0.0, 0.0)),
        unit_sphere(1, Vec3::new(18.87, 5.0, 5.0), Vec3::zeros()),
    ];
    let model = lsd(1.0e5, 0.9, 2.0 / 7.0, 0.5);
    let mut sim = simulation(particles, domain, model, vec![], Vec3::zeros(), skin, 1e-3);
    assert!(sim.neighbours().pairs.is_empty());
    let builds = sim.neighbours().builds();
    sim.run(45).unwrap();
    assert_eq!(sim.neighbours().builds(), builds, "no rebuild expected yet");
    assert!(sim.particles()[0].position.x < 0.0);
    assert_eq!(brute_force_pairs(sim.particles(), &domain, skin), vec![(0, 1)]);
    sim.permute(&[1, 0]);
    assert_eq!(list_keys(sim.neighbours(), sim.particles()), vec![(0, 1)]);
}

/// A build measures the particles' columns in its preparation pass for the largest radius of
/// the build before: when the radii change (by hand, then `refresh`), the columns must be
/// those of the new cutoff. Box 20 d, skin 0.1 d, a 14 x 14 layer 1.4 apart: radius 0.5 gives
/// a cutoff of 1.1 (18 columns a side) and no pairs; radius 0.68 a cutoff of 1.46 (13 columns)
/// and every lattice neighbour within reach (gap 0.04); and back again.
#[test]
fn a_changed_radius_rebins_the_columns() {
    let domain = PeriodicBox::new(20.0, 20.0);
    let skin = 0.1;
    let mut particles = Vec::new();
    for (k, (i, j)) in (0..14).flat_map(|i| (0..14).map(move |j| (i, j))).enumerate() {
        // A small offset per row so that no two heights tie.
        let position = Vec3::new(0.7 + 1.4 * i as f64, 0.7 + 1.4 * j as f64, 1.0 + 1e-3 * j as f64);
        particles.push(unit_sphere(k as u64, position, Vec3::zeros()));
    }
    let model = lsd(1.0e5, 0.9, 2.0 / 7.0, 0.5);
    let mut sim = simulation(particles, domain, model, vec![], Vec3::zeros(), skin, 1e-3);
    sim.run(2).unwrap();
    assert!(sim.neighbours().pairs.is_empty());
    for (radius, expect_pairs) in [(0.68, true), (0.5, false), (0.68, true)] {
        for p in sim.particles_mut() {
            p.radius = radius;
        }
        sim.refresh().unwrap();
        let expected = brute_force_pairs(sim.particles(), &domain, skin);
        assert_eq!(!expected.is_empty(), expect_pairs);
        assert_eq!(list_keys(sim.neighbours(), sim.particles()), expected, "radius {radius}");
        assert_segments(sim.neighbours(), sim.particles().len());
    }
}

/// Columns holding many particles, some at equal heights and some exactly one cutoff apart
/// in height: the height window of the column search keeps every pair the distance test
/// keeps (checked against the brute-force oracle), whatever the particles' order in memory.
#[test]
fn stacked_columns_with_ties_and_gaps_at_the_cutoff() {
    let (domain, skin, radius) = (PeriodicBox::new(6.0, 6.0), 0.1, 0.5);
    let cutoff = 2.0 * radius + skin;
    let mut particles = Vec::new();
    for (k, z) in
        [0.0, cutoff, 2.0 * cutoff, 2.0 * cutoff + 1e-12, 3.0 * cutoff - 1e-12, 0.0, 0.5, 0.5].into_iter().enumerate()
    {
        // Two columns side by side across the periodic edge, and ties in height.
        let x = if k % 2 == 0 { 0.01 } else { 5.99 };
        particles.push(Particle::solid_sphere(100 - k as u64, Vec3::new(x, 3.0, z + 1.0), Vec3::zeros(), radius, 1.0));
    }
    for order in [false, true] {
        if order {
            particles.reverse();
        }
        let mut list: NeighbourList<()> = NeighbourList::new(skin);
        list.rebuild(&particles, &domain);
        let expected = brute_force_pairs(&particles, &domain, skin);
        assert!(expected.len() > 8, "the configuration has pairs at many height differences: {expected:?}");
        assert_eq!(list_keys(&list, &particles), expected);
        assert_segments(&list, particles.len());
    }
}

/// Grids of two to four columns a side (boxes just over twice the cutoff, where the stencil
/// wraps onto itself), every particle in one column, on the box edges, or in a tall column
/// of equal heights (the sort of a long column by height): the oracle's pairs, for 0 to 300
/// particles.
#[test]
fn small_grids_and_crowded_columns() {
    let (skin, radius) = (0.1, 0.5);
    let cutoff = 2.0 * radius + skin;
    let mut state = 12345u64;
    let mut uniform = move || {
        state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    for (lx, ly) in
        [(2.0 * cutoff + 1e-9, 2.0 * cutoff + 1e-9), (2.5 * cutoff, 3.0 * cutoff), (4.0 * cutoff, 4.0 * cutoff)]
    {
        let domain = PeriodicBox::new(lx, ly);
        for n in [0usize, 1, 2, 3, 5, 40, 300] {
            for layout in 0..4 {
                let particles: Vec<Particle> = (0..n)
                    .map(|k| {
                        let (x, y, z) = match layout {
                            0 => (0.3, 0.3, uniform() * 40.0),
                            1 => (uniform() * lx, uniform() * ly, uniform() * 10.0),
                            2 => (
                                [0.0, lx * (1.0 - f64::EPSILON)][k % 2],
                                [0.0, ly / 2.0][k % 3 / 2],
                                (k / 3) as f64 * cutoff,
                            ),
                            _ => (0.3 + 1e-3 * k as f64 / n as f64, 0.3, 5.0 + (k % 7) as f64 * 0.5 * cutoff),
                        };
                        let id = (k as u64 * 7919) % 100_003;
                        Particle::solid_sphere(
                            id,
                            Vec3::new(x, y, z),
                            Vec3::zeros(),
                            radius * (0.5 + 0.5 * uniform()),
                            1.0,
                        )
                    })
                    .collect();
                let mut list: NeighbourList<()> = NeighbourList::new(skin);
                list.rebuild(&particles, &domain);
                let label = format!("box {lx} x {ly}, {n} particles, layout {layout}");
                assert_eq!(list_keys(&list, &particles), brute_force_pairs(&particles, &domain, skin), "{label}");
                assert_segments(&list, particles.len());
            }
        }
    }
}
