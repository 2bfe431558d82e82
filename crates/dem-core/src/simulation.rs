//! The step loop.
//!
//! One step of size `Δt` (velocity Verlet, as LAMMPS `fix nve/sphere`):
//!
//! 1. first integrator stage for every particle (`v += F/m Δt/2`, `x += v Δt`), tracking the
//!    largest displacement since the last neighbour build;
//! 2. time advances to `t + Δt`; if a particle has moved more than half the skin, positions
//!    are wrapped into the periodic box and the pair list is rebuilt (histories carried over);
//! 3. forces: gravity, then every wall, then every pair of the list;
//! 4. second integrator stage. A non-finite position (or velocity, drifted into one) counts as
//!    a move beyond the skin, so it is caught at once by a check of every particle before the
//!    rebuild; the end of every run checks them too.
//!
//! Steps 1–4 are fused into one pass over the particles plus the pair loop (see
//! [`Simulation::run`]); with two threads ([`Simulation::set_threads`]) both halves run on two
//! blocks of particles at once, bit-identically (module `parallel`).
//!
//! One module per stage: `step` (the run loop, the wavefront step, the end of a step with a
//! build, the force computation outside a step), `pass` (the fused particle pass), `pairs` (the
//! one pair kernel, for one thread and the two-thread joining pairs alike), `walls` (the wall
//! kernel and the proximity skip), `rebuild` (neighbour-list builds, re-ordering), `events`
//! (observer events), `errors`, `restore` (checkpoint state), `ledger` (the energy ledger),
//! `parallel` (two threads) and `builder`.
//!
//! Everything is generic over the contact law `M` and the integrator `I`, so both are inlined
//! into the loops; there is no allocation, hashing or dynamic dispatch per particle or contact.

use crate::Vec3;
use crate::boundary::{Boundary, PlaneWall, WallState};
use crate::domain::PeriodicBox;
use crate::neighbour::NeighbourList;
use crate::particle::Particle;
use crate::pool::StepPool;
use dem_contact::ContactModel;
use dem_integrators::Integrator;

mod builder;
mod errors;
mod events;
mod ledger;
mod pairs;
mod parallel;
mod pass;
mod rebuild;
mod restore;
mod step;
mod walls;

pub use builder::{
    DEFAULT_GRAVITY, DEFAULT_IMPACT_SPEED, DEFAULT_SKIN_FRACTION, DEFAULT_SORT_INTERVAL, DEFAULT_STEPS_PER_CONTACT,
    SimulationBuilder,
};
pub use errors::{Body, MAX_OVERLAP_FRACTION, SetupError, SimulationError};
pub use ledger::{EnergyLedger, LedgerBlock, LedgerChannels, LedgerState, MAX_LEDGER_WALLS};
use walls::WallHistory;

/// Whether a force computation advances the contact histories.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum HistoryUpdate {
    /// Inside a step: time advances by `Δt` and every contact's history with it.
    Advance,
    /// At set-up and in [`Simulation::refresh`]: time stands still; the forces are evaluated
    /// from the stored histories, which are not changed (LAMMPS's set-up force computation does
    /// the same with `shearupdate = 0`). Calling the model as in a step would add a spurious
    /// `v_s Δt` to every tangential spring each time.
    Keep,
}

/// Counters and extremes gathered by the last force computation.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StepStatistics {
    /// Particle–particle contacts (overlapping pairs).
    pub pair_contacts: usize,
    /// Particle–wall contacts.
    pub wall_contacts: usize,
    /// Largest overlap over the smaller diameter, over all contacts.
    pub max_overlap_fraction: f64,
}

/// A running soft-sphere simulation: particles, box, walls, contact law, integrator, time.
/// Built with [`Simulation::builder`] ([`SimulationBuilder`]: defaults for what is rarely set).
///
/// ```
/// use dem_contact::LsdParameters;
/// use dem_core::{Particle, PeriodicBox, PlaneWall, Simulation, Vec3, WallFacing, WallMotion};
/// use dem_integrators::VelocityVerlet;
///
/// let model = LsdParameters::paper().build().unwrap();
/// let base = PlaneWall { name: "base".into(), height: 0.0, facing: WallFacing::Up,
///                        motion: WallMotion::Fixed, model };
/// let particles = vec![Particle::solid_sphere(0, Vec3::new(2.0, 2.0, 0.6), Vec3::zeros(), 0.5, 1.0)];
/// let mut sim = Simulation::builder(particles, PeriodicBox::new(5.0, 5.0), model)
///     .integrator(VelocityVerlet)
///     .wall(base)
///     .gravity(Vec3::new(0.0, 0.0, -1.0))
///     .skin(0.1)
///     .time_step(1e-5)
///     .build()
///     .unwrap();
/// sim.run(1000).unwrap();
/// assert!(sim.particles()[0].position.z < 0.6); // it fell
/// ```
#[derive(Clone, Debug)]
pub struct Simulation<M: ContactModel, I: Integrator, B: Boundary = PlaneWall<M>> {
    // The set-up, fixed at assembly (except the thread count and sorting interval).
    domain: PeriodicBox,
    model: M,
    integrator: I,
    walls: Vec<B>,
    gravity: Vec3,
    /// Re-sort the particles every this many builds (0: never).
    sort_interval: u64,
    /// The pool whose thread steps the second particle block ([`Simulation::set_threads`]).
    pool: Option<StepPool>,
    // The dynamic state: what [`Simulation::state`] saves.
    particles: Vec<Particle>,
    /// Wall histories: `wall_histories[w][p]` for wall `w` and particle index `p`.
    wall_histories: Vec<Vec<WallHistory<B>>>,
    /// The pair list with its histories (and the grid, its scratch).
    neighbours: NeighbourList<M::History>,
    dt: f64,
    /// Time at which the current time step was set (time).
    stage_start_time: f64,
    /// Steps taken since then.
    stage_steps: u64,
    step: u64,
    statistics: StepStatistics,
    /// The integrator's per-body state, aligned with `particles` (zero-sized for velocity
    /// Verlet: a `Vec<()>` holds no memory).
    body_states: Vec<I::BodyState>,
    /// The energy ledger's books, if it is kept (module `ledger`).
    ledger: Option<LedgerState>,
    // Derived from the state, kept between steps: recomputed by a build, a restore or
    // `particles_mut`.
    max_radius: f64,
    /// Per particle, bit `w` set if the particle may touch wall `w` before the next
    /// neighbour-list build (see [`wall_proximity`](walls::wall_proximity)); every bit is set with more than eight walls.
    near_walls: Vec<u8>,
    /// `gravity × m` when every particle has the same mass (bitwise), else `None`: the fused
    /// pass then sets the weight without a division per particle (a `divsd` was about a
    /// fifth of the pass). Recomputed after [`Simulation::particles_mut`].
    common_weight: Option<Vec3>,
    /// Set by [`Simulation::particles_mut`]: `common_weight` must be recomputed.
    masses_changed: bool,
    scratch: Scratch<M::History, I::BodyState, WallHistory<B>>,
}

/// The step loop's scratch: buffers kept to avoid allocating, and what the step in progress
/// has found so far. Nothing in it survives a step as information or is part of the dynamic
/// state ([`Simulation::state`] omits it): a step writes each entry before it reads it (the
/// `far` flags a step leaves are cleared by the next), and the worst contacts and the escape
/// are read only to report the error that ends their step.
#[derive(Clone, Debug, Default)]
struct Scratch<H, B, W> {
    /// The walls' states at the time of the force computation in progress.
    wall_states: Vec<WallState>,
    /// The wall contact with the largest overlap in the force computation in progress (wall,
    /// particle index).
    worst_wall: Option<(usize, usize)>,
    /// The pair with the largest overlap of the last step, if a pair holds it (indices).
    worst_pair: Option<(usize, usize)>,
    /// The escape found by the last fused pass (wall, particle index).
    escaped: Option<(usize, usize)>,
    /// Per particle, 1 if it moved beyond half the skin in the step in progress: its pairs
    /// wait for the neighbour-list build that ends the step (see [`Simulation::run`]).
    far: Vec<u8>,
    /// Some entry of `far` may be set (cleared at the start of the next step).
    far_dirty: bool,
    /// A re-ordering's permutation, particles, wall histories and `far` flags in the new
    /// order.
    order: Vec<usize>,
    particles: Vec<Particle>,
    histories: Vec<W>,
    far_copy: Vec<u8>,
    /// Two-thread: each side's copies of its particles of the pairs joining the blocks.
    halos: [[parallel::Halo; 2]; 2],
    /// Two-thread: where the joining pairs' members lie in the blocks and the halos.
    joining: parallel::JoiningTables,
    /// Two-thread: the second side's copy of the joining pairs' histories.
    joining_copy: Vec<H>,
    /// A re-ordering's integrator states in the new order.
    body_states: Vec<B>,
    /// The energy ledger's per-particle book of the force evaluation in progress (module
    /// `ledger`).
    ledger: ledger::LedgerScratch,
}

impl<M: ContactModel, I: Integrator, B: Boundary> Simulation<M, I, B> {
    /// Assembles a simulation at time 0 and computes the initial forces (from fresh contact
    /// histories, which this does not advance: see `HistoryUpdate::Keep`), on one thread and
    /// without spatial sorting; [`SimulationBuilder::build`] resolves its defaults and calls it.
    ///
    /// * `gravity`: acceleration (length/time²), e.g. `(0, 0, −1)` in reduced units;
    /// * `skin`: Verlet skin (length), e.g. 0.1 d;
    /// * `dt`: time step (time).
    #[allow(clippy::too_many_arguments)]
    fn assemble(
        mut particles: Vec<Particle>,
        domain: PeriodicBox,
        model: M,
        integrator: I,
        walls: Vec<B>,
        gravity: Vec3,
        skin: f64,
        dt: f64,
    ) -> Result<Self, SetupError> {
        let positive = |name, value: f64| {
            if value > 0.0 && value.is_finite() {
                Ok(())
            } else {
                Err(SetupError::OutOfRange { name, value, allowed: "a finite value > 0" })
            }
        };
        positive("dt", dt)?;
        positive("skin", skin)?;
        positive("lx", domain.lx)?;
        positive("ly", domain.ly)?;
        for p in &particles {
            positive("radius", p.radius)?;
            positive("inverse_mass", p.inverse_mass)?;
            positive("inverse_inertia", p.inverse_inertia)?;
        }
        let mut ids: Vec<u64> = particles.iter().map(|p| p.id).collect();
        ids.sort_unstable();
        if let Some(w) = ids.windows(2).find(|w| w[0] == w[1]) {
            return Err(SetupError::DuplicateId(w[0]));
        }
        let max_radius = particles.iter().map(|p| p.radius).fold(0.0, f64::max);
        let neighbours = NeighbourList::new(skin);
        neighbours.check_box(&domain, max_radius)?;
        for p in &mut particles {
            domain.wrap(&mut p.position);
        }
        let wall_histories = walls.iter().map(|_| vec![WallHistory::<B>::default(); particles.len()]).collect();
        let mut sim = Self {
            particles,
            domain,
            model,
            integrator,
            walls,
            wall_histories,
            gravity,
            neighbours,
            dt,
            stage_start_time: 0.0,
            stage_steps: 0,
            step: 0,
            statistics: StepStatistics::default(),
            body_states: Vec::new(),
            ledger: None,
            max_radius,
            near_walls: Vec::new(),
            common_weight: None,
            masses_changed: true,
            sort_interval: 0,
            pool: None,
            scratch: Scratch::default(),
        };
        sim.scratch.far.resize(sim.particles.len(), 0);
        sim.neighbours.rebuild(&sim.particles, &sim.domain);
        sim.update_wall_proximity();
        sim.compute_forces()?;
        sim.initialise_body_states();
        Ok(sim)
    }

    /// The particles, in their current memory order.
    pub fn particles(&self) -> &[Particle] {
        &self.particles
    }

    /// Mutable access to the particles (for set-up and tests). Changing positions by more
    /// than half the skin must be followed by [`Simulation::refresh`].
    pub fn particles_mut(&mut self) -> &mut [Particle] {
        self.masses_changed = true;
        &mut self.particles
    }

    /// Rebuilds the neighbour list (carrying histories over) and recomputes the forces, after
    /// the particles were changed by hand. Time does not advance, so neither do the contact
    /// histories: the forces are those of the stored springs (see `HistoryUpdate::Keep`), and
    /// calling `refresh` on an unchanged state changes no history.
    ///
    /// The integrator's per-body state is then set afresh from the new forces
    /// ([`Integrator::initialise`]; nothing for velocity Verlet, Gear's higher derivatives
    /// are reset).
    pub fn refresh(&mut self) -> Result<(), SimulationError> {
        self.rebuild(false)?;
        self.compute_forces()?;
        self.initialise_body_states();
        Ok(())
    }

    /// Sets every body's integrator state from its current force and torque
    /// ([`Integrator::initialise`]), sized to the particles.
    fn initialise_body_states(&mut self) {
        self.body_states.clear();
        self.body_states.resize(self.particles.len(), I::BodyState::default());
        for (p, state) in self.particles.iter_mut().zip(&mut self.body_states) {
            self.integrator.initialise(&p.body(), state);
        }
    }

    /// The integrator.
    pub fn integrator(&self) -> &I {
        &self.integrator
    }

    /// The integrator's per-body state, aligned with [`Simulation::particles`].
    pub fn body_states(&self) -> &[I::BodyState] {
        &self.body_states
    }

    /// Recomputes the forces and torques at the current state from the stored contact
    /// histories, without advancing them and without rebuilding the neighbour list (gravity,
    /// walls, pairs: the force part of a step). Valid while no particle has moved more than
    /// half the skin since the last build; otherwise use [`Simulation::refresh`]. Benchmarks
    /// use it to time the force loop alone.
    pub fn recompute_forces(&mut self) -> Result<(), SimulationError> {
        self.compute_forces()
    }

    /// The periodic box.
    pub fn domain(&self) -> &PeriodicBox {
        &self.domain
    }

    /// The particle contact law.
    pub fn model(&self) -> &M {
        &self.model
    }

    /// The walls.
    pub fn walls(&self) -> &[B] {
        &self.walls
    }

    /// Gravitational acceleration (length/time²).
    pub fn gravity(&self) -> Vec3 {
        self.gravity
    }

    /// The neighbour list, with the pair contact histories.
    pub fn neighbours(&self) -> &NeighbourList<M::History> {
        &self.neighbours
    }

    /// History of particle index `particle` against wall `wall`.
    pub fn wall_history(&self, wall: usize, particle: usize) -> &WallHistory<B> {
        &self.wall_histories[wall][particle]
    }

    /// Current time step (time).
    pub fn time_step(&self) -> f64 {
        self.dt
    }

    /// Sets a new time step (time) from now on; the time and so the walls' phase stay
    /// continuous. The integrator's per-body states are passed to
    /// [`Integrator::time_step_changed`] (Gear's hold unscaled derivatives and need nothing).
    pub fn set_time_step(&mut self, dt: f64) -> Result<(), SetupError> {
        if !(dt > 0.0 && dt.is_finite()) {
            return Err(SetupError::OutOfRange { name: "dt", value: dt, allowed: "a finite value > 0" });
        }
        for state in &mut self.body_states {
            self.integrator.time_step_changed(state, self.dt, dt);
        }
        self.stage_start_time = self.time();
        self.stage_steps = 0;
        self.dt = dt;
        Ok(())
    }

    /// Simulated time (time). Computed as `t_stage + k Δt`, not accumulated, so it does not
    /// drift over millions of steps.
    #[inline]
    pub fn time(&self) -> f64 {
        self.stage_start_time + self.stage_steps as f64 * self.dt
    }

    /// Steps taken since the start.
    pub fn step_count(&self) -> u64 {
        self.step
    }

    /// Statistics of the last force computation.
    pub fn statistics(&self) -> StepStatistics {
        self.statistics
    }

    /// State of wall `index` at the current time.
    pub fn wall_state(&self, index: usize) -> WallState {
        self.walls[index].state(self.time())
    }

    /// Steps on `threads` threads: 1 (the default) or 2.
    ///
    /// With 2, [`Simulation::run`] splits the particles into two blocks of memory stepped at
    /// once by the calling thread and a thread of a rayon pool owned by this simulation,
    /// meeting at a spin barrier once per step (module `simulation::parallel`). The
    /// trajectory is bit-identical to one thread's: forces are added in the same order. Runs
    /// with an observer ([`Simulation::run_observed`] with an active one), more than four
    /// walls or fewer than two particles step on one thread. The blocks are ranges of memory,
    /// so they are regions of the bed only with spatial sorting
    /// ([`Simulation::set_spatial_sort_interval`]); without it most pairs join the blocks
    /// and the second thread gains little. The waiting side spins, and during a run the
    /// pool's thread also spins through each neighbour-list build (at most 2 ms at a time,
    /// and not after `run` returns): with the second core busy two threads run slower than
    /// one.
    pub fn set_threads(&mut self, threads: usize) -> Result<(), SetupError> {
        match threads {
            1 => self.pool = None,
            2 => {
                self.pool = Some(StepPool::new().map_err(|e| SetupError::ThreadPool(e.to_string()))?);
            }
            _ => {
                return Err(SetupError::OutOfRange { name: "threads", value: threads as f64, allowed: "1 or 2" });
            }
        }
        Ok(())
    }

    /// Threads set by [`Simulation::set_threads`].
    pub fn threads(&self) -> usize {
        if self.pool.is_some() { 2 } else { 1 }
    }

    /// Threads that [`Simulation::run`] steps on now: [`Simulation::threads`], except 1 with
    /// more than four walls or fewer than two particles. [`Simulation::run_observed`] with an
    /// active observer always steps on one.
    pub fn stepping_threads(&self) -> usize {
        if self.runs_two_threads() { 2 } else { 1 }
    }

    /// The interval set by [`Self::set_spatial_sort_interval`] (builds; 0: never).
    pub fn spatial_sort_interval(&self) -> u64 {
        self.sort_interval
    }

    /// Re-order the particles by cell at every `builds`-th neighbour-list build (0: never,
    /// the default, which keeps the particles in the order they were given).
    ///
    /// On a fluidised bed the particles mix within a few hundred thousand steps; without
    /// re-sorting, the pair loop and the list builds then read scattered records (BENCHMARKS.md
    /// gives the gain, and two threads need it: their blocks are ranges of memory). Sorting is
    /// part of the trajectory: the same interval and state give the same run.
    pub fn set_spatial_sort_interval(&mut self, builds: u64) {
        self.sort_interval = builds;
    }

    /// Largest particle radius (length).
    pub fn max_radius(&self) -> f64 {
        self.max_radius
    }
}
