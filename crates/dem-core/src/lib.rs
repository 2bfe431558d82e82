//! Core of the discrete-element engine: particle state, the periodic box, neighbour search
//! with contact history, boundaries and the step loop.
//!
//! This crate knows nothing of files, scenario formats or terminals: the `dem` command-line
//! tool (crate `dem-cli`) builds a [`Simulation`] from a scenario and writes its outputs.
//! The contact law and the integrator are type parameters, chosen once and inlined into the
//! loops (crates `contact-models` and `integrators`).
//!
//! A simulation is built with [`Simulation::builder`]: the particles, the periodic box and the
//! contact law are required, the rest has defaults ([`SimulationBuilder`]: velocity Verlet,
//! no walls, gravity `(0, 0, −1)`, skin 0.1 × the largest diameter, `Δt = t_c/50`, one thread).
//!
//! ```
//! use dem_contact::LsdParameters;
//! use dem_core::{Particle, PeriodicBox, Simulation, Vec3};
//!
//! let model = LsdParameters::paper().build().unwrap();
//! let particles = vec![
//!     Particle::solid_sphere(0, Vec3::new(2.0, 2.0, 2.0), Vec3::new(1.0, 0.0, 0.0), 0.5, 1.0),
//!     Particle::solid_sphere(1, Vec3::new(4.0, 2.0, 2.0), Vec3::new(-1.0, 0.0, 0.0), 0.5, 1.0),
//! ];
//! let mut sim = Simulation::builder(particles, PeriodicBox::new(8.0, 8.0), model)
//!     .gravity(Vec3::zeros())
//!     .build()
//!     .unwrap();
//! // The spheres meet after 0.5 time units and bounce back.
//! sim.run((1.0 / sim.time_step()) as u64).unwrap();
//! assert!(sim.particles()[0].velocity.x < 0.0);
//! ```
//!
//! Determinism: with the same inputs, a run is bit-for-bit reproducible, on one thread or two
//! ([`Simulation::set_threads`]: two threads give the one-thread trajectory bit for bit);
//! nothing in it depends on timing or hashing.
//!
//! Memory: a step streams every particle record (152 bytes) once, so on beds larger than the
//! L2 cache it runs faster with the records on huge pages. This crate does not choose an
//! allocator; the `dem` binary uses jemalloc built with `thp:always` (`.cargo/config.toml`),
//! and a program on glibc's allocator gets the same with `GLIBC_TUNABLES=glibc.malloc.hugetlb=1`
//! (BENCHMARKS.md: +8–11 % at N = 102 400).

pub mod boundary;
pub mod collision;
pub mod contact;
pub mod domain;
pub mod fit;
pub mod init;
pub mod mesh;
pub mod motion;
pub mod neighbour;
pub mod observer;
pub mod particle;
mod pool;
pub mod rng;
pub mod shapes;
pub mod simulation;
pub mod state;

pub use boundary::{Boundary, PlaneWall, Touch, WallFacing, WallHistory, WallMotion, WallState};
pub use domain::PeriodicBox;
pub use init::{LatticeBed, PlacementError};
pub use mesh::{MeshError, MeshFeature, MeshTouch, StlError, TriangleMesh, parse_stl};
pub use neighbour::{NeighbourList, Pair};
pub use observer::{ContactEvent, ContactObserver, EventBody, ForceEvent, NoObserver, Partner, PartnerId};
pub use particle::Particle;
pub use rng::Rng;
pub use shapes::{AnyWall, Cylinder, MeshWall, Plane, ShapeError, ShapeWall, WallShape};
pub use simulation::{
    Body, EnergyLedger, LedgerBlock, LedgerChannels, LedgerState, MAX_LEDGER_WALLS, MAX_OVERLAP_FRACTION, SetupError,
    Simulation, SimulationBuilder, SimulationError, StepStatistics,
};
pub use state::{RestoreError, SimulationState};

/// Three-vector of `f64` used at every API.
pub type Vec3 = nalgebra::Vector3<f64>;

/// The examples of the crate's README.md, compiled and run as doctests.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
pub struct ReadmeDoctests;
