//! The errors that stop a run name their bodies in typed fields (step, particle indices and
//! ids, wall index and name) besides the message, whose text is unchanged; on one thread and
//! two, the indices are those of `Simulation::particles` as the error leaves it.
//!
//! Each case is driven by a time step far too large for its contact: the bodies move freely
//! (no gravity, no contact) until the first step of contact, so where they are then follows
//! from `x + v Δt` alone.

use dem_contact::{LinearSpringDashpot, LsdParameters};
use dem_core::{
    Body, Particle, PeriodicBox, PlaneWall, SetupError, Simulation, SimulationError, Vec3, WallFacing, WallMotion,
};

fn model() -> LinearSpringDashpot {
    LsdParameters::paper().build().unwrap()
}

fn sphere(id: u64, position: Vec3, velocity: Vec3) -> Particle {
    Particle::solid_sphere(id, position, velocity, 0.5, 1.0)
}

fn wall(name: &str, height: f64, facing: WallFacing) -> PlaneWall<LinearSpringDashpot> {
    PlaneWall { name: name.into(), height, facing, motion: WallMotion::Fixed, model: model() }
}

/// A bed in a 20 × 20 box without gravity, with a lid (wall 0) and a base (wall 1), on
/// `threads` threads and without re-sorting (so the indices are the order given).
fn bed(
    particles: Vec<Particle>,
    dt: f64,
    threads: usize,
) -> Simulation<LinearSpringDashpot, dem_integrators::VelocityVerlet> {
    Simulation::builder(particles, PeriodicBox::new(20.0, 20.0), model())
        .wall(wall("lid", 50.0, WallFacing::Down))
        .wall(wall("base", 0.0, WallFacing::Up))
        .gravity(Vec3::zeros())
        .skin(0.1)
        .time_step(dt)
        .threads(threads)
        .spatial_sort_interval(0)
        .build()
        .unwrap()
}

/// Two fillers at rest, far from everything, around the bodies under test.
fn filler(id: u64, x: f64) -> Particle {
    sphere(id, Vec3::new(x, 15.0, 10.0), Vec3::zeros())
}

#[test]
fn an_excessive_pair_overlap_names_both_particles() {
    for threads in [1, 2] {
        // Ids 17 (index 1) and 4 (index 2), 0.01 apart, closing at 2 (length/time): in one
        // step of 0.05 they overlap by 2 × 0.05 − 0.01 = 0.09 diameters. With two threads the
        // pair joins the two blocks (indices 0–1 and 2–3).
        let a = sphere(17, Vec3::new(5.0, 5.0, 10.0), Vec3::new(1.0, 0.0, 0.0));
        let b = sphere(4, Vec3::new(6.01, 5.0, 10.0), Vec3::new(-1.0, 0.0, 0.0));
        let mut sim = bed(vec![filler(100, 12.0), a, b, filler(101, 16.0)], 0.05, threads);
        let error = sim.run(10).unwrap_err();
        let SimulationError::ExcessiveOverlap { step, fraction, limit, ref first, ref second } = error else {
            panic!("{threads} thread(s): expected an overlap, got {error:?}");
        };
        assert_eq!(step, 1, "{threads} thread(s)");
        assert!((fraction - 0.09).abs() < 1e-12, "{threads} thread(s): {fraction}");
        assert_eq!(limit, dem_core::MAX_OVERLAP_FRACTION);
        // The pair's first body is the one with the smaller id.
        assert_eq!(*first, Body::Particle { index: 2, id: 4 }, "{threads} thread(s)");
        assert_eq!(*second, Body::Particle { index: 1, id: 17 }, "{threads} thread(s)");
        assert_eq!(sim.particles()[2].id, 4);
        assert_eq!(
            error.to_string(),
            format!(
                "step 1: overlap of {fraction:.4} diameters between particle 4 and particle 17 exceeds the limit 0.05; \
                 reduce the time step (dt/t_c) or the impact speeds, or raise kn"
            )
        );
        assert!(error.to_string().contains("overlap of 0.0900 diameters"), "{error}");
    }
}

#[test]
fn an_excessive_wall_overlap_names_the_particle_and_the_wall() {
    for threads in [1, 2] {
        // Id 9 at index 2, 0.01 above the base (wall 1), falling at 100: after one step of 1e-3
        // it overlaps the base by 0.1 − 0.01 = 0.09 diameters.
        let falling = sphere(9, Vec3::new(5.0, 5.0, 0.51), Vec3::new(0.0, 0.0, -100.0));
        let mut sim = bed(vec![filler(100, 12.0), filler(101, 14.0), falling, filler(102, 16.0)], 1e-3, threads);
        let error = sim.run(10).unwrap_err();
        let SimulationError::ExcessiveOverlap { step, fraction, ref first, ref second, .. } = error else {
            panic!("{threads} thread(s): expected an overlap, got {error:?}");
        };
        assert_eq!(step, 1);
        assert!((fraction - 0.09).abs() < 1e-12, "{threads} thread(s): {fraction}");
        assert_eq!(*first, Body::Particle { index: 2, id: 9 }, "{threads} thread(s)");
        assert_eq!(*second, Body::Wall { index: 1, name: "base".into() }, "{threads} thread(s)");
        assert!(
            error
                .to_string()
                .starts_with("step 1: overlap of 0.0900 diameters between particle 9 and wall 'base' exceeds"),
            "{error}"
        );
    }
}

#[test]
fn an_escape_names_the_particle_and_the_wall() {
    for threads in [1, 2] {
        // Id 3 at index 1 crosses the base (wall 1) in one step: from 0.6 at −1e4 with Δt =
        // 1e-4 its centre reaches −0.4.
        let fast = sphere(3, Vec3::new(5.0, 5.0, 0.6), Vec3::new(0.0, 0.0, -1.0e4));
        let mut sim = bed(vec![filler(100, 12.0), fast, filler(101, 14.0), filler(102, 16.0)], 1e-4, threads);
        let error = sim.run(10).unwrap_err();
        let SimulationError::Escaped { step, index, id, wall_index, ref wall, z, wall_height } = error else {
            panic!("{threads} thread(s): expected an escape, got {error:?}");
        };
        assert_eq!((step, index, id, wall_index, wall.as_str()), (1, 1, 3, 1, "base"), "{threads} thread(s)");
        assert!((z + 0.4).abs() < 1e-12, "{z}");
        assert_eq!(wall_height, 0.0);
        assert_eq!(
            error.to_string(),
            format!(
                "step 1: particle 3 escaped through wall 'base' (z = {z}, wall at 0); the time step is too large or the \
                 wall too soft"
            )
        );
    }
}

#[test]
fn an_escape_at_set_up_names_the_wall() {
    // Below the base (wall 1) from the start.
    let below = sphere(5, Vec3::new(5.0, 5.0, -0.2), Vec3::zeros());
    let result = Simulation::builder(vec![filler(100, 12.0), below], PeriodicBox::new(20.0, 20.0), model())
        .wall(wall("lid", 50.0, WallFacing::Down))
        .wall(wall("base", 0.0, WallFacing::Up))
        .time_step(1e-4)
        .build();
    match result {
        Err(SetupError::InitialState(SimulationError::Escaped {
            step: 0,
            index: 1,
            id: 5,
            wall_index: 1,
            wall,
            ..
        })) => {
            assert_eq!(wall, "base");
        }
        other => panic!("expected an escape at set-up, got {other:?}"),
    }
}

#[test]
fn a_non_finite_particle_is_named_by_index_and_id() {
    for (threads, sort_every) in [(1, 0), (1, 1), (2, 1)] {
        // Id 8 flies fast (builds come every few steps) with a NaN spin, found at a build.
        let mut flying = sphere(8, Vec3::new(10.0, 10.0, 10.0), Vec3::new(100.0, 0.0, 0.0));
        flying.angular_velocity.x = f64::NAN;
        let particles = vec![filler(100, 2.0), filler(101, 4.0), filler(102, 6.0), flying];
        let mut sim = bed(particles, 1e-4, threads);
        sim.set_spatial_sort_interval(sort_every);
        let error = sim.run(100).unwrap_err();
        let SimulationError::NonFinite { index, id, .. } = error else {
            panic!("expected a non-finite error, got {error:?}");
        };
        assert_eq!(id, 8);
        // The index is the particle's in the order the error leaves them (re-sorted or not).
        assert_eq!(sim.particles()[index].id, 8, "{threads} thread(s), sort every {sort_every}");
        if sort_every == 0 {
            assert_eq!(index, 3);
        }
    }
}
