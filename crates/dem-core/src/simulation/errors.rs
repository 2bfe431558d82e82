//! Why a run stops or a set-up is refused: typed errors, and their construction from the state that found them.

use super::Simulation;
use super::pass::finite_sum;
use crate::boundary::Boundary;
use crate::neighbour::NeighbourError;
use dem_contact::ContactModel;
use dem_integrators::Integrator;

/// Largest overlap, as a fraction of the smaller diameter, that a run tolerates before it is
/// stopped as unstable (the time step is too large for the stiffness, or the state blew up).
pub const MAX_OVERLAP_FRACTION: f64 = 0.05;

/// Why a run was stopped.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimulationError {
    /// A position or velocity became NaN or infinite.
    #[error(
        "step {step}: particle {id} has a non-finite state (position {position:?}, velocity {velocity:?}); the time step is probably too large for the contact stiffness"
    )]
    NonFinite {
        /// Step at which it was detected.
        step: u64,
        /// Index of the first particle found, in the memory order of
        /// [`Simulation::particles`](super::Simulation::particles) as the error leaves it.
        index: usize,
        /// Its global id.
        id: u64,
        /// Its position.
        position: [f64; 3],
        /// Its velocity.
        velocity: [f64; 3],
    },
    /// Two particles (or a particle and a wall) overlap by more than [`MAX_OVERLAP_FRACTION`]
    /// of the diameter.
    #[error(
        "step {step}: overlap of {fraction:.4} diameters between {first} and {second} exceeds the limit {limit}; reduce the time step (dt/t_c) or the impact speeds, or raise kn"
    )]
    ExcessiveOverlap {
        /// Step at which it was detected.
        step: u64,
        /// Overlap as a fraction of the smaller diameter.
        fraction: f64,
        /// The limit.
        limit: f64,
        /// First body: a particle (for a pair, the one with the smaller id).
        first: Body,
        /// Second body: the other particle, or the wall.
        second: Body,
    },
    /// A particle's centre crossed a wall.
    #[error(
        "step {step}: particle {id} escaped through wall '{wall}' (z = {z}, wall at {wall_height}); the time step is too large or the wall too soft"
    )]
    Escaped {
        /// Step at which it was detected.
        step: u64,
        /// Index of the particle, in the memory order of [`Simulation::particles`](super::Simulation::particles) as the
        /// error leaves it.
        index: usize,
        /// Its global id.
        id: u64,
        /// Index of the wall in [`Simulation::walls`](super::Simulation::walls).
        wall_index: usize,
        /// Name of the wall.
        wall: String,
        /// Height of the particle centre.
        z: f64,
        /// Height of the wall.
        wall_height: f64,
    },
}

/// A body named by an error: a particle or a wall.
///
/// Displayed as the error messages name it: `particle <id>` or `wall '<name>'`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Body {
    /// A particle.
    Particle {
        /// Its index, in the memory order of [`Simulation::particles`](super::Simulation::particles) as the error leaves it.
        index: usize,
        /// Its global id.
        id: u64,
    },
    /// A wall.
    Wall {
        /// Its index in [`Simulation::walls`](super::Simulation::walls).
        index: usize,
        /// Its name.
        name: String,
    },
}

impl std::fmt::Display for Body {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Body::Particle { id, .. } => write!(f, "particle {id}"),
            Body::Wall { name, .. } => write!(f, "wall '{name}'"),
        }
    }
}

/// Errors in assembling a simulation.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SetupError {
    /// The box is too small for the neighbour search.
    #[error(transparent)]
    Neighbour(#[from] NeighbourError),
    /// A parameter is out of range.
    #[error("{name} = {value} is out of range: {allowed}")]
    OutOfRange {
        /// Parameter name.
        name: &'static str,
        /// Value given.
        value: f64,
        /// What is allowed.
        allowed: &'static str,
    },
    /// Two particles share a global id.
    #[error("particle id {0} is used twice")]
    DuplicateId(u64),
    /// No time step was given and none can be derived: the shortest contact time of the set-up
    /// ([`SimulationBuilder::contact_time`](super::SimulationBuilder::contact_time)) is not finite and positive.
    #[error(
        "no time step was given and the contact time t_c = {contact_time} (at impact speed {impact_speed}) is not a finite value > 0 to derive one from (no particles, an overdamped law, or a speed-dependent law at speed 0): set the time step"
    )]
    NoTimeStep {
        /// The contact time found (time).
        contact_time: f64,
        /// The impact speed it was evaluated at (length/time).
        impact_speed: f64,
    },
    /// The second stepping thread could not be started.
    #[error("could not start a stepping thread: {0}")]
    ThreadPool(String),
    /// The initial state is already unstable (overlapping or escaped particles).
    #[error("the initial state is invalid: {0}")]
    InitialState(#[from] SimulationError),
}

impl<M: ContactModel, I: Integrator, B: Boundary> Simulation<M, I, B> {
    /// Fails on the first particle with a non-finite position, velocity or angular velocity.
    ///
    /// Run at the end of [`Simulation::run`](super::Simulation::run) (every neighbour-list build makes the same check
    /// in its preparation pass, [`Simulation::prepare_build`](super::Simulation::prepare_build)); a position
    /// that becomes non-finite (and with it any velocity that drifts into it) forces a build
    /// at once, so a blow-up that reaches the positions is reported within the step; a
    /// non-finite spin of a particle in free flight (which affects nothing until its next
    /// contact) at the next build or the end of the run.
    pub(super) fn check_finite(&self) -> Result<(), SimulationError> {
        match self.particles.iter().position(|p| !finite_sum(p)) {
            Some(index) => Err(self.non_finite_error(index)),
            None => Ok(()),
        }
    }

    /// The error for the non-finite particle of index `index` at the current step.
    pub(super) fn non_finite_error(&self, index: usize) -> SimulationError {
        let p = &self.particles[index];
        SimulationError::NonFinite {
            step: self.step,
            index,
            id: p.id,
            position: p.position.into(),
            velocity: p.velocity.into(),
        }
    }

    /// The escape found by the last fused pass (`self.scratch.escaped`), reported at the step just
    /// taken with the wall's height at its end.
    pub(super) fn escape_error(&self) -> SimulationError {
        let (w, index) = self.scratch.escaped.expect("an escape was recorded");
        let p = &self.particles[index];
        SimulationError::Escaped {
            step: self.step,
            index,
            id: p.id,
            wall_index: w,
            wall: self.walls[w].name().to_string(),
            z: p.position.z,
            wall_height: self.walls[w].state(self.time()).height,
        }
    }

    /// The error for an overlap beyond [`MAX_OVERLAP_FRACTION`] in the statistics of the step
    /// just computed: between the pair `worst_pair` (indices) if a pair holds the largest
    /// overlap, else the wall contact of the fused pass (one of them holds it: the statistics
    /// and the worst contacts are set together).
    pub(super) fn overlap_error(&self, worst_pair: Option<(usize, usize)>) -> SimulationError {
        let particle = |index: usize| Body::Particle { index, id: self.particles[index].id };
        let (first, second) = match (worst_pair, self.scratch.worst_wall) {
            (Some((i, j)), _) => (particle(i), particle(j)),
            (None, Some((w, p))) => (particle(p), Body::Wall { index: w, name: self.walls[w].name().to_string() }),
            (None, None) => unreachable!("an overlap beyond the limit was recorded with its contact"),
        };
        SimulationError::ExcessiveOverlap {
            step: self.step,
            fraction: self.statistics.max_overlap_fraction,
            limit: MAX_OVERLAP_FRACTION,
            first,
            second,
        }
    }
}
