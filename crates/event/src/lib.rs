//! Event-driven dynamics of hard spheres ([`EventSimulation`]): particles fly freely under
//! gravity between instantaneous collisions, which a [`dem_contact::CollisionOperator`]
//! resolves (Walton's operator, [`dem_contact::WaltonOperator`], or one of one's own); the
//! engine predicts each next event exactly ([`flight`]), keeps them in one queue invalidated by
//! per-body counters, and advances the clock from event to event. Optional TC model against
//! inelastic collapse (Luding and McNamara 1998). A plane ([`HardPlane`]) collides by the
//! simulation's rule or elastic and smooth ([`PlaneRule`]), and a fixed base can bring bouncing
//! bodies to rest on it ([`HardPlane::rest_speed`], the rule in [`engine::resting`]). Walls of
//! other shapes ([`walls`]: a plane of any orientation, a vertical cylinder, or a type
//! implementing [`HardWall`]), each moved with a bounded acceleration, join them through
//! [`EventSimulation::with_walls`].
//!
//! ```
//! use dem_contact::WaltonOperator;
//! use dem_core::{Particle, Vec3};
//! use dem_event::{EventBox, EventSimulation};
//!
//! // Two spheres of diameter 1 approaching head on along x in a periodic box, no gravity.
//! let a = Particle::solid_sphere(0, Vec3::new(2.0, 2.0, 2.0), Vec3::new(1.0, 0.0, 0.0), 0.5, 1.0);
//! let b = Particle::solid_sphere(1, Vec3::new(4.0, 2.0, 2.0), Vec3::new(-1.0, 0.0, 0.0), 0.5, 1.0);
//! let elastic = WaltonOperator::new(1.0, -1.0, 0.0).unwrap();
//! let domain = EventBox::periodic(Vec3::new(6.0, 6.0, 6.0));
//! let mut sim = EventSimulation::new(&[a, b], domain, vec![], Vec3::zeros(), elastic, 0.0).unwrap();
//! sim.run_until(1.0).unwrap();
//! // They met at t = 0.5 (gap 1 closed at 2) and swapped velocities.
//! let p = sim.particles_at(1.0);
//! assert!((p[0].velocity.x + 1.0).abs() < 1e-12 && (p[0].position.x - 2.0).abs() < 1e-12);
//! assert_eq!(sim.counts().pair_collisions, 1);
//! ```

pub mod engine;
pub mod flight;
mod queue;
pub mod start;
pub mod walls;

pub use engine::{
    CollisionRecord, EventBox, EventCounts, EventError, EventSimulation, EventState, HardPlane, PlaneRule,
};
pub use start::{fcc_gas, lattice_gas};
pub use walls::{Flight, HardWall, Wall, WallError};
