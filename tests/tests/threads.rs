//! Two threads give the one-thread trajectory bit for bit (`Simulation::set_threads`): the
//! same positions, velocities, spins, forces, memory order, pair and wall histories, neighbour
//! builds and statistics after runs that cross many list builds and spatial sorts, in chunks
//! of every length (so runs end in the middle of a build interval and right after a build),
//! with contacts within and across the two particle blocks; and the same errors at the same
//! step when a run fails.

use contact_models::{LinearSpringDashpot, LsdParameters};
use dem_core::{LatticeBed, PeriodicBox, PlaneWall, Rng, Simulation, SimulationError, Vec3, WallFacing, WallMotion};
use dem_tests::particle_bits;
use integrators::VelocityVerlet;

type Sim = Simulation<LinearSpringDashpot, VelocityVerlet>;

/// A shaken bed of `count` spheres in a `side` × `side` box (k_n = 1e5 mg/d so that contacts
/// last 10 steps of the time step used; κ = 3/4, μ = 0.5): dense at first, then fluidised.
fn bed(count: usize, side: f64, seed: u64, base_kn: f64) -> Sim {
    let domain = PeriodicBox::new(side, side);
    let particles = LatticeBed {
        count,
        diameter: 1.0,
        polydispersity: 0.1,
        density: 6.0 / std::f64::consts::PI,
        bottom: 0.6,
        top: 60.0,
        layer_spacing: 1.05,
        velocity_spread: 1.0,
    }
    .place(&domain, &mut Rng::seed_from(seed))
    .expect("the bed fits");
    let parameters = LsdParameters { normal_stiffness: 1.0e5, friction: 0.5, ..LsdParameters::paper() };
    let model = parameters.build().expect("valid");
    let base_model = LsdParameters { normal_stiffness: base_kn, ..parameters }.build().expect("valid");
    let base = PlaneWall {
        name: "base".into(),
        height: 0.0,
        facing: WallFacing::Up,
        motion: WallMotion::Sinusoidal { amplitude: 0.3, frequency: 2.26, phase: 0.0 },
        model: base_model,
    };
    let lid =
        PlaneWall { name: "lid".into(), height: 30.0, facing: WallFacing::Down, motion: WallMotion::Fixed, model };
    let dt = std::f64::consts::PI / (1.0e5f64 / 0.5).sqrt() / 10.0;
    let mut sim =
        Simulation::new(particles, domain, model, VelocityVerlet, vec![base, lid], Vec3::new(0.0, 0.0, -1.0), 0.1, dt)
            .expect("valid set-up");
    sim.set_spatial_sort_interval(4);
    sim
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

#[test]
fn two_threads_are_bit_identical_to_one() {
    for (count, side, seed) in [(1201, 16.0, 3), (800, 20.0, 8)] {
        let mut one = bed(count, side, seed, 1.0e5);
        let mut two = bed(count, side, seed, 1.0e5);
        two.set_threads(2).unwrap();
        assert_eq!((one.threads(), two.threads()), (1, 2));
        let (mut contacts, mut joining_checked) = (0usize, false);
        for chunk in [1u64, 1, 2, 37, 500, 3, 4000, 1, 777, 9000, 13] {
            one.run(chunk).unwrap();
            two.run(chunk).unwrap();
            assert_eq!(fingerprint(&one), fingerprint(&two), "N = {count}, after a chunk of {chunk}");
            contacts += one.statistics().pair_contacts;
            let s = one.neighbours().segments();
            joining_checked |= s.second_block_end < one.neighbours().pairs.len() && s.first_block_end > 0;
        }
        // The comparison covered builds, sorts, contacts and pairs of all three groups.
        assert!(one.neighbours().builds() > 40, "{} builds", one.neighbours().builds());
        assert!(contacts > 0 && joining_checked, "contacts {contacts}");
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
