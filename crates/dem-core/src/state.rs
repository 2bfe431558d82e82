//! The complete dynamic state of a [`Simulation`](crate::Simulation), for checkpoints.
//!
//! A run restored from a [`SimulationState`] continues bit for bit as the uninterrupted run
//! would have: the state holds everything the next steps read (the particles in their memory
//! order, with the forces and torques of the last force computation that the next half kick
//! uses; the pair list in its order, with its contact histories and the reference positions
//! that decide the next rebuild; the wall histories; the time step and the exact
//! representation of the time, `t_stage + k Δt`). What it does not hold is set-up that a
//! caller rebuilds from its configuration: the contact law, the integrator (its per-body state
//! is held), the walls'
//! geometry and motion, gravity, the box and the skin. [`Simulation::restore`](crate::Simulation::restore) checks that
//! the two fit together.
//!
//! The state is plain data with serde derives; the file format around it (header, version,
//! checksum) belongs to the caller (the `dem` tool's `checkpoint` module). It is `Serialize`
//! exactly when the contact history `H` is, and `Deserialize` exactly when `H` is: the engine
//! itself never serialises, so a contact law whose history has no serde derives runs (and
//! yields its state) but cannot be checkpointed.

use crate::Vec3;
use crate::particle::Particle;
use crate::simulation::StepStatistics;
use serde::{Deserialize, Serialize};

/// Everything that evolves in a simulation, with contact histories of type `H` and the
/// integrator's per-body states of type `B` (`()` for velocity Verlet). Serialisable exactly
/// when `H` and `B` are.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(bound(
    serialize = "H: Serialize, B: Serialize, W: Serialize",
    deserialize = "H: Deserialize<'de>, B: Deserialize<'de>, W: Deserialize<'de>"
))]
pub struct SimulationState<H, B = (), W = H> {
    /// Particles in memory order (the order of force summation).
    pub particles: Vec<Particle>,
    /// Pair list `(i, j)` as indices into `particles`, in list order.
    pub pairs: Vec<(u32, u32)>,
    /// Contact history of each pair, aligned with `pairs`.
    pub pair_histories: Vec<H>,
    /// Positions at the last neighbour-list build (length), aligned with `particles`.
    pub reference_positions: Vec<Vec3>,
    /// `wall_histories[w][p]`: history of particle index `p` against wall `w`.
    pub wall_histories: Vec<Vec<W>>,
    /// Time step (time).
    pub dt: f64,
    /// Time at which the current time step was set (time).
    pub stage_start_time: f64,
    /// Steps since then.
    pub stage_steps: u64,
    /// Steps since the start.
    pub step: u64,
    /// Neighbour-list builds so far.
    pub neighbour_builds: u64,
    /// Statistics of the last force computation.
    pub statistics: StepStatistics,
    /// The integrator's per-body states, aligned with `particles` (empty: set afresh from the
    /// saved forces on restore, `Integrator::initialise`).
    pub body_states: Vec<B>,
    /// The energy ledger's books, if the simulation keeps it
    /// ([`crate::SimulationBuilder::energy_ledger`]); a state restores only into a simulation
    /// that keeps it likewise.
    #[serde(default)]
    pub ledger: Option<crate::simulation::LedgerState>,
}

/// Why a state cannot be restored into a simulation.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RestoreError {
    /// The state and the simulation disagree on a count.
    #[error("the saved state has {found} {what}, the simulation built from the configuration has {expected}")]
    CountMismatch {
        /// What is counted.
        what: &'static str,
        /// In the simulation.
        expected: usize,
        /// In the state.
        found: usize,
    },
    /// A pair refers to a particle index out of range, or is not stored smaller id first.
    #[error("saved pair {index} ({i}, {j}) is invalid for {particles} particles")]
    BadPair {
        /// Position in the pair list.
        index: usize,
        /// First index.
        i: u32,
        /// Second index.
        j: u32,
        /// Particle count.
        particles: usize,
    },
    /// A value is not finite or out of range.
    #[error("saved {what} = {value} is invalid: {allowed}")]
    BadValue {
        /// Which value.
        what: &'static str,
        /// The value.
        value: f64,
        /// What is allowed.
        allowed: &'static str,
    },
    /// The saved state keeps the energy ledger and the simulation does not, or the reverse.
    #[error(
        "the saved state {} the energy ledger and the simulation built from the configuration {}",
        if *saved { "keeps" } else { "does not keep" },
        if *simulation { "keeps it" } else { "does not" }
    )]
    LedgerMismatch {
        /// Whether the saved state keeps it.
        saved: bool,
        /// Whether the simulation keeps it.
        simulation: bool,
    },
    /// Two saved particles share a global id.
    #[error("saved particle id {0} appears twice")]
    DuplicateId(u64),
}
