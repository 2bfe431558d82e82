//! The fused pass skips, for each particle, the walls it cannot reach before the next
//! neighbour-list build (judged at the build from its reference height, the wall's range of
//! motion and the skin). The skip must be exact: with no pair contacts, the skin changes only
//! when builds happen and which walls are skipped, so runs with very different skins must be
//! bit-identical. And the finiteness guard, folded into the displacement test, must still stop
//! a run whose state turns non-finite.

use dem_core::{PeriodicBox, PlaneWall, SimulationError, Vec3, WallFacing, WallMotion};
use dem_tests::{lsd, particle_bits, simulation, static_wall, unit_sphere};

/// Nine spheres in columns 8 d apart between a shaken base and a fixed lid 4 d up, thrown up
/// and down at up to 6 d/τ with some spin, run for 20 000 steps with Verlet skin `skin`.
/// Returns every particle's bits and the number of steps with a wall contact.
fn run(skin: f64) -> (Vec<Vec<u64>>, u64, u64) {
    let model = lsd(1.0e5, 0.9, 2.0 / 7.0, 0.5);
    let base = PlaneWall {
        name: "base".into(),
        height: 0.0,
        facing: WallFacing::Up,
        motion: WallMotion::Sinusoidal { amplitude: 0.3, frequency: 1.3, phase: 0.2 },
        model,
    };
    let lid = PlaneWall { name: "lid".into(), height: 4.0, facing: WallFacing::Down, motion: WallMotion::Fixed, model };
    let particles = (0..9)
        .map(|k| {
            let (col, row) = ((k % 3) as f64, (k / 3) as f64);
            let z = 0.9 + 0.3 * k as f64;
            let vz = [-6.0, 6.0, -2.0, 3.0, -0.5, 5.5, -4.0, 1.0, 2.5][k];
            let mut p = unit_sphere(k as u64, Vec3::new(4.0 + 8.0 * col, 4.0 + 8.0 * row, z), Vec3::new(0.0, 0.0, vz));
            p.angular_velocity = Vec3::new(0.3 * col - 0.2, 0.1 * row, 0.05);
            p
        })
        .collect();
    let mut sim = simulation(
        particles,
        PeriodicBox::new(24.0, 24.0),
        model,
        vec![base, lid],
        Vec3::new(0.0, 0.0, -1.0),
        skin,
        5e-4,
    );
    let mut contact_steps = 0;
    for _ in 0..20_000 {
        sim.run(1).expect("stable");
        contact_steps += u64::from(sim.statistics().wall_contacts > 0);
    }
    let builds = sim.neighbours().builds();
    (sim.particles().iter().map(particle_bits).collect(), contact_steps, builds)
}

#[test]
fn skipping_far_walls_is_exact_for_any_skin() {
    let (reference, contact_steps, builds) = run(3.0);
    // The spheres do hit the walls, often: the comparison is not vacuous.
    assert!(contact_steps > 1000, "only {contact_steps} steps with a wall contact");
    for skin in [0.005, 0.05, 0.4] {
        let (bits, steps, other_builds) = run(skin);
        assert!(other_builds > 3 * builds, "skin {skin}: {other_builds} builds against {builds}");
        assert_eq!(steps, contact_steps, "skin {skin}");
        assert_eq!(bits, reference, "skin {skin}: trajectories differ");
    }
}

fn falling_sphere() -> dem_tests::Sim {
    let model = lsd(1.0e5, 0.9, 2.0 / 7.0, 0.5);
    let p = unit_sphere(7, Vec3::new(2.0, 2.0, 3.0), Vec3::new(0.0, 0.0, -1.0));
    simulation(vec![p], PeriodicBox::new(5.0, 5.0), model, vec![], Vec3::new(0.0, 0.0, -1.0), 0.1, 1e-3)
}

#[test]
fn non_finite_velocity_stops_the_run_within_a_step() {
    let mut sim = falling_sphere();
    sim.run(10).unwrap();
    sim.particles_mut()[0].velocity.z = f64::NAN;
    let step = sim.step_count();
    match sim.run(1000) {
        Err(SimulationError::NonFinite { step: at, id, .. }) => {
            assert_eq!(id, 7);
            assert_eq!(at, step + 1, "reported at step {at}, not the first step after {step}");
        }
        other => panic!("expected a non-finite error, got {other:?}"),
    }
}

#[test]
fn non_finite_spin_or_position_is_reported() {
    for bad in 0..3 {
        let mut sim = falling_sphere();
        sim.run(10).unwrap();
        let p = &mut sim.particles_mut()[0];
        match bad {
            0 => p.angular_velocity.x = f64::INFINITY,
            1 => p.position.y = f64::NEG_INFINITY,
            _ => p.velocity.x = f64::INFINITY,
        }
        let result = sim.run(50);
        assert!(matches!(result, Err(SimulationError::NonFinite { id: 7, .. })), "case {bad}: {result:?}");
    }
}

/// A non-finite particle found at a build leaves the wall proximity flags as they were, also
/// at a build that re-sorts the particles (whose preparation sets no flags): repaired by hand
/// (a spin, no move, so no refresh is needed) and stepped on, the run keeps its wall contact
/// and matches a twin restored from its state, on one thread and two. The bad particle is
/// reported with its own values (an infinite coordinate is not wrapped into a NaN).
#[test]
fn a_failed_build_keeps_the_wall_proximity() {
    for (sort_every, threads) in [(0u64, 1usize), (1, 1), (1, 2)] {
        let model = lsd(1.0e5, 0.9, 2.0 / 7.0, 0.5);
        let make = |particles: Vec<dem_core::Particle>| {
            let base = static_wall("base", 0.0, WallFacing::Up, model);
            let mut sim = simulation(
                particles,
                PeriodicBox::new(20.0, 20.0),
                model,
                vec![base],
                Vec3::new(0.0, 0.0, -1.0),
                0.1,
                1e-4,
            );
            sim.set_threads(threads).unwrap();
            sim.set_spatial_sort_interval(sort_every);
            sim
        };
        // A sphere resting on the base, and one flying fast (builds come often) with a NaN spin.
        let resting = unit_sphere(0, Vec3::new(2.0, 2.0, 0.5 - 1e-5), Vec3::zeros());
        let mut flying = unit_sphere(1, Vec3::new(10.0, 10.0, 10.0), Vec3::new(100.0, 0.0, 0.0));
        flying.angular_velocity.x = f64::NAN;
        let mut sim = make(vec![resting, flying]);
        let error = sim.run(100).unwrap_err();
        assert!(matches!(error, SimulationError::NonFinite { id: 1, .. }), "{error}");
        let k = sim.particles().iter().position(|p| p.id == 1).unwrap();
        sim.particles_mut()[k].angular_velocity = Vec3::zeros();
        let mut twin = make(vec![resting, flying]);
        twin.restore(sim.state()).unwrap();
        sim.step().unwrap();
        twin.step().unwrap();
        let label = format!("sort_every {sort_every}, {threads} thread(s)");
        assert_eq!(sim.statistics().wall_contacts, 1, "{label}: the resting sphere lost its wall contact");
        assert_eq!(
            sim.particles().iter().map(particle_bits).collect::<Vec<_>>(),
            twin.particles().iter().map(particle_bits).collect::<Vec<_>>(),
            "{label}"
        );
    }
    let mut sim = falling_sphere();
    sim.particles_mut()[0].position.x = f64::INFINITY;
    match sim.run(5) {
        Err(SimulationError::NonFinite { position, .. }) => assert_eq!(position[0], f64::INFINITY, "{position:?}"),
        other => panic!("expected a non-finite error, got {other:?}"),
    }
}
