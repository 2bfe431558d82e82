//! The wavefront step (`Simulation::run`): pairs are evaluated slice by slice right after the
//! fused pass has moved their later member, from the list of the last build; the pairs of a
//! particle that moved beyond half the skin wait for the build that ends the step. Every
//! contact must so be evaluated exactly once per step, from a valid list, whatever the skin.
//!
//! The oracle is the same bed with a skin a hundred times larger, where hardly any step has a
//! particle beyond half the skin: with a tiny skin nearly every step has some, so a contact
//! skipped, missed or evaluated twice shows as a different contact count at that step and a
//! trajectory that departs by far more than the rounding of a different summation order.

use dem_contact::LsdParameters;
use dem_core::{PeriodicBox, PlaneWall, Simulation, Vec3, WallFacing, WallMotion};
use dem_integrators::VelocityVerlet;
use dem_tests::{ShakenBed, Sim, particle_bits, sorted_by_id};

/// A dense bed of 1201 spheres falling onto a shaken base in a 16 d × 16 d box
/// (`dem_tests::ShakenBed`), with Verlet skin `skin` (d).
fn bed(skin: f64) -> Sim {
    ShakenBed {
        count: 1201,
        side: 16.0,
        seed: 11,
        layer_spacing: 1.02,
        base_kn: 1.0e5,
        lid: false,
        skin,
        sort_every: 3,
    }
    .build()
}

#[test]
fn a_tiny_skin_evaluates_every_contact_once() {
    let mut tiny = bed(0.004);
    let mut wide = bed(0.4);
    let mut contacts = 0usize;
    for step in 1..=600 {
        tiny.step().unwrap();
        wide.step().unwrap();
        let (a, b) = (tiny.statistics(), wide.statistics());
        assert_eq!(a.pair_contacts, b.pair_contacts, "pair contacts at step {step}");
        assert_eq!(a.wall_contacts, b.wall_contacts, "wall contacts at step {step}");
        contacts += a.pair_contacts;
    }
    // The tiny skin made the far-particle path the common one; the wide skin hardly used it.
    let (builds_tiny, builds_wide) = (tiny.neighbours().builds(), wide.neighbours().builds());
    assert!(builds_tiny > 300, "the tiny skin rebuilt only {builds_tiny} times in 600 steps");
    assert!(builds_wide < 20, "the wide skin rebuilt {builds_wide} times");
    assert!(contacts > 20_000, "a dense bed: {contacts} pair contacts in 600 steps");
    // Same trajectory up to summation order: a force applied twice or not at all for one step
    // moves a particle by about F Δt²/m ≈ 1e-4 d here. (Positions are compared across the
    // periodic sides: each list build wraps them into the box.)
    let domain = *tiny.domain();
    let worst = sorted_by_id(tiny.particles())
        .iter()
        .zip(sorted_by_id(wide.particles()).iter())
        .map(|(p, q)| domain.separation(&p.position, &q.position).norm() + (p.velocity - q.velocity).norm())
        .fold(0.0, f64::max);
    assert!(worst < 1e-9, "trajectories departed by {worst:e}");
}

#[test]
fn two_threads_match_one_with_a_tiny_skin() {
    let mut one = bed(0.004);
    let mut two = bed(0.004);
    two.set_threads(2).unwrap();
    for chunk in [1u64, 5, 50, 3, 200] {
        one.run(chunk).unwrap();
        two.run(chunk).unwrap();
        let bits = |s: &Sim| s.particles().iter().map(particle_bits).collect::<Vec<_>>();
        assert_eq!(bits(&one), bits(&two), "after a chunk of {chunk}");
        assert_eq!(format!("{:?}", one.state()), format!("{:?}", two.state()));
    }
    assert!(one.neighbours().builds() > 100);
}

/// A step that ends in an error (here a particle through the base) must not leave particles
/// flagged for the next steps: a stale flag would have the pairs of that particle evaluated
/// once in the wavefront and again after the build of a later step in which another particle
/// moves beyond half the skin. The simulation stepped on after the error must agree bit for bit
/// with a fresh one restored from its state (which starts with no flags), on one thread and two.
#[test]
fn no_flag_outlives_a_failed_step() {
    use dem_core::{Particle, SimulationError};
    for threads in [1, 2] {
        let model = LsdParameters { normal_stiffness: 1.0e5, friction: 0.5, ..LsdParameters::paper() }.build().unwrap();
        let make = |particles: Vec<Particle>| {
            let base = PlaneWall {
                name: "base".into(),
                height: 0.0,
                facing: WallFacing::Up,
                motion: WallMotion::Fixed,
                model,
            };
            let domain = PeriodicBox::new(20.0, 20.0);
            let mut sim = Simulation::builder(particles, domain, model)
                .integrator(VelocityVerlet)
                .wall(base)
                .gravity(Vec3::zeros())
                .skin(0.1)
                .time_step(1.0e-4)
                .spatial_sort_interval(0)
                .build()
                .expect("valid set-up");
            sim.set_threads(threads).unwrap();
            sim
        };
        // Particle 0 falls through the base in one step; 1 rests above; 100 fillers (so that
        // the fast particle 102 is in a later slice of the wavefront than 0 and 1).
        let sphere = |id: u64, x: f64, y: f64, z: f64, vz: f64| {
            Particle::solid_sphere(id, Vec3::new(x, y, z), Vec3::new(0.0, 0.0, vz), 0.5, 1.0)
        };
        let mut particles = vec![sphere(0, 2.0, 2.0, 0.6, -1.0e4), sphere(1, 3.49, 2.0, 5.0, 0.0)];
        particles.extend(
            (0..100).map(|k| sphere(2 + k, 1.0 + 1.5 * (k % 10) as f64, 6.0 + 1.5 * (k / 10) as f64, 3.0, 0.0)),
        );
        particles.push(sphere(102, 10.0, 1.0, 10.0, 0.0));
        let mut sim = make(particles.clone());
        let error = sim.run(1).unwrap_err();
        assert!(matches!(error, SimulationError::Escaped { id: 0, .. }), "{error}");
        // Step on from a repaired state: particle 0 now presses on particle 1, and 102 flies
        // fast enough to pass half the skin within a few steps.
        {
            let p = sim.particles_mut();
            p[0].position = Vec3::new(2.5, 2.0, 5.0);
            p[0].velocity = Vec3::zeros();
            p[102].velocity = Vec3::new(100.0, 0.0, 0.0);
        }
        sim.refresh().unwrap();
        let mut twin = make(particles);
        twin.restore(sim.state()).unwrap();
        for step in 1..=20 {
            sim.step().unwrap();
            twin.step().unwrap();
            let bits = |s: &Sim| s.particles().iter().map(particle_bits).collect::<Vec<_>>();
            assert!(bits(&sim) == bits(&twin), "{threads} thread(s): departed at step {step} after the failed step");
        }
        assert!(sim.statistics().pair_contacts > 0, "0 and 1 stay in contact");
        assert!(sim.neighbours().builds() > 3, "102 made the list rebuild");
    }
}
