//! A run stopped at arbitrary events, its state written to bytes ([`EventState`] through
//! postcard, as `dem run` checkpoints it), the engine dropped and a new one built from those
//! bytes, is the run that never stopped: the same collisions in the same order, the same
//! counts and the same particles at the end, bit for bit. On a shaken bed under gravity with
//! the TC model (walls, cell crossings, rechecks), on a fixed plate where the spheres come to
//! rest, and in a gas periodic along all three axes (crossings through the periodic faces).

use dem_contact::WaltonOperator;
use dem_core::{Particle, Rng, Vec3, WallFacing, WallMotion};
use dem_event::{CollisionRecord, EventBox, EventSimulation, EventState, HardPlane, PlaneRule};
use std::f64::consts::TAU;

/// What a test system is made of (the settings a restore needs again).
struct System {
    particles: Vec<Particle>,
    domain: EventBox,
    walls: Vec<HardPlane>,
    gravity: Vec3,
    collapse_time: f64,
}

fn rule() -> WaltonOperator {
    WaltonOperator::new(0.9, 0.35, 0.5).unwrap()
}

impl System {
    fn build(&self) -> EventSimulation<WaltonOperator> {
        EventSimulation::new(&self.particles, self.domain, self.walls.clone(), self.gravity, rule(), self.collapse_time)
            .unwrap()
    }

    fn restore(&self, bytes: &[u8]) -> EventSimulation<WaltonOperator> {
        let state: EventState = postcard::from_bytes(bytes).unwrap();
        EventSimulation::from_state(state, self.domain, self.walls.clone(), self.gravity, rule(), self.collapse_time)
            .unwrap()
    }
}

/// 125 spheres in 5 layers on a base shaken at Γ = 60 under a lid at 30 d, 6 d × 6 d.
fn shaken_bed() -> System {
    let (side, per_side, layers, amplitude) = (6.0, 5, 5, 0.3);
    let frequency = (60.0f64 / amplitude).sqrt() / TAU;
    let mut rng = Rng::seed_from(11);
    let spacing = side / per_side as f64;
    let mut particles = Vec::new();
    for layer in 0..layers {
        for ix in 0..per_side {
            for iy in 0..per_side {
                let position =
                    Vec3::new((ix as f64 + 0.5) * spacing, (iy as f64 + 0.5) * spacing, 1.0 + 1.1 * layer as f64);
                let velocity = 0.1 * Vec3::new(rng.normal(), rng.normal(), rng.normal());
                particles.push(Particle::solid_sphere(particles.len() as u64, position, velocity, 0.5, 1.0));
            }
        }
    }
    let walls = vec![
        HardPlane {
            name: "base".into(),
            height: 0.0,
            facing: WallFacing::Up,
            motion: WallMotion::Sinusoidal { amplitude, frequency, phase: 0.0 },
            rule: PlaneRule::Particles,
            rest_speed: 0.0,
        },
        HardPlane {
            name: "lid".into(),
            height: 30.0,
            facing: WallFacing::Down,
            motion: WallMotion::Fixed,
            rule: PlaneRule::ElasticSmooth,
            rest_speed: 0.0,
        },
    ];
    System {
        particles,
        domain: EventBox::bed(side, side, -amplitude, 30.0),
        walls,
        gravity: Vec3::new(0.0, 0.0, -1.0),
        collapse_time: 3e-4,
    }
}

/// 64 spheres dropped on a fixed plate where they come to rest (`rest_speed`), under a lid.
fn resting_bed() -> System {
    let mut rng = Rng::seed_from(8);
    let mut particles = Vec::new();
    for ix in 0..4 {
        for iy in 0..4 {
            for iz in 0..4 {
                let position = Vec3::new(1.5 + 3.0 * ix as f64, 1.5 + 3.0 * iy as f64, 1.0 + 1.5 * iz as f64);
                let velocity = 0.5 * Vec3::new(rng.normal(), rng.normal(), rng.normal());
                particles.push(Particle::solid_sphere(particles.len() as u64, position, velocity, 0.5, 1.0));
            }
        }
    }
    let plane = |name: &str, height: f64, facing: WallFacing, rest_speed: f64| HardPlane {
        name: name.into(),
        height,
        facing,
        motion: WallMotion::Fixed,
        rule: PlaneRule::Particles,
        rest_speed,
    };
    System {
        particles,
        domain: EventBox::bed(12.0, 12.0, 0.0, 20.0),
        walls: vec![plane("base", 0.0, WallFacing::Up, 1e-3), plane("lid", 20.0, WallFacing::Down, 0.0)],
        gravity: Vec3::new(0.0, 0.0, -1.0),
        collapse_time: 0.0,
    }
}

/// 125 spheres on a lattice with random velocities, periodic along x, y and z, no gravity.
fn periodic_gas() -> System {
    let mut rng = Rng::seed_from(5);
    let (side, per_side) = (10.0, 5);
    let mut particles = Vec::new();
    for ix in 0..per_side {
        for iy in 0..per_side {
            for iz in 0..per_side {
                let position = Vec3::new(ix as f64 * 2.0 + 1.0, iy as f64 * 2.0 + 1.0, iz as f64 * 2.0 + 1.0);
                let velocity = Vec3::new(rng.normal(), rng.normal(), rng.normal());
                particles.push(Particle::solid_sphere(particles.len() as u64, position, velocity, 0.5, 1.0));
            }
        }
    }
    System {
        particles,
        domain: EventBox::periodic(Vec3::new(side, side, side)),
        walls: vec![],
        gravity: Vec3::zeros(),
        collapse_time: 0.0,
    }
}

/// The run to `t_end`, stopped after each event count of `stops` (ascending), its state
/// written to bytes and read back into a new engine each time: its collisions, counts and
/// final particles (as postcard bytes: every bit).
fn run(system: &System, t_end: f64, stops: &[u64]) -> (Vec<CollisionRecord>, dem_event::EventCounts, Vec<u8>) {
    let mut sim = system.build();
    sim.record_collisions(true);
    let mut records = Vec::new();
    for &stop in stops {
        let reached = sim.run_until_or_after(t_end, stop).unwrap();
        assert!(!reached, "the run ended before event {stop}");
        assert_eq!(sim.counts().events(), stop);
        records.extend(sim.take_collisions());
        let bytes = postcard::to_stdvec(&sim.state()).unwrap();
        drop(sim);
        sim = system.restore(&bytes);
    }
    sim.run_until(t_end).unwrap();
    records.extend(sim.take_collisions());
    (records, sim.counts(), postcard::to_stdvec(&sim.particles_at(t_end)).unwrap())
}

fn stopped_runs_equal_the_uninterrupted_one(system: System, t_end: f64) {
    let (reference, counts, particles) = run(&system, t_end, &[]);
    let events = counts.events();
    assert!(events > 10_000 && counts.pair_collisions > 500, "too short a run: {counts:?}");
    // Stops at events drawn at random over the run, and at the first events.
    let mut rng = Rng::seed_from(2026);
    let mut stops: Vec<u64> = (0..6).map(|_| 1 + (rng.uniform() * (events - 2) as f64) as u64).collect();
    stops.extend([1, 2]);
    stops.sort_unstable();
    stops.dedup();
    let (records, again, end) = run(&system, t_end, &stops);
    assert_eq!(again, counts);
    assert_eq!(records.len(), reference.len());
    for (k, (a, b)) in reference.iter().zip(&records).enumerate() {
        // Debug prints every f64 in full (shortest round trip): equal text, equal bits.
        assert_eq!(format!("{a:?}"), format!("{b:?}"), "collision {k} differs");
    }
    assert!(end == particles, "the final particles differ");
}

#[test]
fn a_shaken_bed_stopped_and_restored_at_random_events_is_the_same_run() {
    let system = shaken_bed();
    let frequency = match system.walls[0].motion {
        WallMotion::Sinusoidal { frequency, .. } => frequency,
        _ => unreachable!(),
    };
    stopped_runs_equal_the_uninterrupted_one(system, 100.0 / frequency);
}

#[test]
fn a_bed_coming_to_rest_stopped_and_restored_at_random_events_is_the_same_run() {
    stopped_runs_equal_the_uninterrupted_one(resting_bed(), 150.0);
}

#[test]
fn a_periodic_gas_stopped_and_restored_at_random_events_is_the_same_run() {
    stopped_runs_equal_the_uninterrupted_one(periodic_gas(), 300.0);
}
