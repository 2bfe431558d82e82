//! The dynamic state out and back in, for checkpoints.

use super::Simulation;
use super::walls::WallHistory;
use crate::boundary::Boundary;
use crate::neighbour::Pair;
use crate::state::{RestoreError, SimulationState};
use dem_contact::ContactModel;
use dem_integrators::Integrator;

impl<M: ContactModel, I: Integrator, B: Boundary> Simulation<M, I, B> {
    /// A copy of the complete dynamic state, for a checkpoint (see [`crate::state`]).
    pub fn state(&self) -> SimulationState<M::History, I::BodyState, WallHistory<B>> {
        SimulationState {
            body_states: self.body_states.clone(),
            ledger: self.ledger,
            particles: self.particles.clone(),
            pairs: self.neighbours.pairs.iter().map(|p| (p.i, p.j)).collect(),
            pair_histories: self.neighbours.histories.clone(),
            reference_positions: self.neighbours.reference_positions().to_vec(),
            wall_histories: self.wall_histories.clone(),
            dt: self.dt,
            stage_start_time: self.stage_start_time,
            stage_steps: self.stage_steps,
            step: self.step,
            neighbour_builds: self.neighbours.builds(),
            statistics: self.statistics,
        }
    }

    /// Replaces the dynamic state by `state` (from [`Simulation::state`](super::Simulation::state), possibly of another
    /// process), keeping this simulation's contact law, integrator, walls, gravity, box and
    /// skin. The forces are not recomputed: the next [`step`](Self::step) is exactly the one the
    /// saved run would have taken. The state is checked first (counts against this simulation,
    /// pair indices, ids, finite time step); on error nothing is changed. A state without
    /// integrator states (`body_states` empty) has them set by [`Integrator::initialise`]
    /// from the saved forces.
    pub fn restore(
        &mut self,
        state: SimulationState<M::History, I::BodyState, WallHistory<B>>,
    ) -> Result<(), RestoreError> {
        let n = state.particles.len();
        let count = |what, expected: usize, found: usize| {
            if expected == found { Ok(()) } else { Err(RestoreError::CountMismatch { what, expected, found }) }
        };
        count("particles", self.particles.len(), n)?;
        count("walls", self.walls.len(), state.wall_histories.len())?;
        count("pair histories", state.pairs.len(), state.pair_histories.len())?;
        count("reference positions", n, state.reference_positions.len())?;
        for histories in &state.wall_histories {
            count("wall histories", n, histories.len())?;
        }
        if !state.body_states.is_empty() {
            count("integrator body states", n, state.body_states.len())?;
        }
        let mut ids: Vec<u64> = state.particles.iter().map(|p| p.id).collect();
        ids.sort_unstable();
        if let Some(w) = ids.windows(2).find(|w| w[0] == w[1]) {
            return Err(RestoreError::DuplicateId(w[0]));
        }
        for (index, &(i, j)) in state.pairs.iter().enumerate() {
            let valid =
                (i as usize) < n && (j as usize) < n && state.particles[i as usize].id < state.particles[j as usize].id;
            if !valid {
                return Err(RestoreError::BadPair { index, i, j, particles: n });
            }
        }
        if state.ledger.is_some() != self.ledger.is_some() {
            return Err(RestoreError::LedgerMismatch {
                saved: state.ledger.is_some(),
                simulation: self.ledger.is_some(),
            });
        }
        if !(state.dt > 0.0 && state.dt.is_finite()) {
            return Err(RestoreError::BadValue { what: "dt", value: state.dt, allowed: "a finite value > 0" });
        }
        if !state.stage_start_time.is_finite() {
            return Err(RestoreError::BadValue {
                what: "stage_start_time",
                value: state.stage_start_time,
                allowed: "a finite time",
            });
        }
        self.max_radius = state.particles.iter().map(|p| p.radius).fold(0.0, f64::max);
        self.particles = state.particles;
        self.masses_changed = true;
        self.neighbours.restore(
            state.pairs.into_iter().map(|(i, j)| Pair { i, j }).collect(),
            state.pair_histories,
            state.reference_positions,
            state.neighbour_builds,
        );
        // The saved particles are those the saved list was built for.
        self.neighbours.set_ids(&self.particles);
        self.wall_histories = state.wall_histories;
        self.dt = state.dt;
        self.stage_start_time = state.stage_start_time;
        self.stage_steps = state.stage_steps;
        self.step = state.step;
        self.statistics = state.statistics;
        self.scratch.far.fill(0);
        self.scratch.far_dirty = false;
        self.update_wall_proximity();
        if state.body_states.is_empty() {
            self.initialise_body_states();
        } else {
            self.body_states = state.body_states;
        }
        if let Some(ledger) = state.ledger {
            // Between runs the per-particle book is empty (every step was closed).
            self.ledger = Some(ledger);
            self.scratch.ledger = super::ledger::LedgerScratch::sized(self.particles.len());
        }
        Ok(())
    }
}
