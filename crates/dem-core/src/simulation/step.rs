//! The step: the wavefront of fused passes and pairs, the end of a step with a build, and the force computation outside a step.

use super::ledger::{LedgerChannels, PassBooks, book_touched, book_wall_contact};
use super::pairs::{Bodies, PairEvents, PairFilter, PairGroup, PairTally, pair_run};
use super::pass::{
    FusedPass, MAX_INLINE_WALLS, PassConstants, PassLedger, PassOutcome, StepClock, WaveBlock, common_weight,
};
use super::walls::{WallHistory, WallOutcome, wall_force};
use super::{HistoryUpdate, MAX_OVERLAP_FRACTION, Simulation, SimulationError};
use crate::Vec3;
use crate::boundary::{Boundary, WallState};
use crate::neighbour::block_boundary;
use crate::observer::{ContactObserver, NoObserver};
use dem_contact::ContactModel;
use dem_integrators::Integrator;

impl<M: ContactModel, I: Integrator, B: Boundary> Simulation<M, I, B> {
    /// Advances `steps` steps; stops at the first error (the state is then left as it was when
    /// the error was found, for inspection).
    ///
    /// The steps are fused: velocity Verlet's closing half kick of one step, the opening half
    /// kick and drift of the next, gravity and the wall contacts are one pass over the
    /// particles, interleaved with the pair loop slice by slice (each pair right after its
    /// later member in memory has moved, while both records are in cache); the last closing
    /// kick comes after the loop. Each particle sees exactly the arithmetic of separate passes
    /// in the same order (kick, kick, drift; force = gravity, then each wall, then its pairs in
    /// list order), so the trajectory is bit-identical to stepping one step at a time; only
    /// memory traffic is saved. The pairs of a particle that moved beyond half the skin are
    /// evaluated after the neighbour-list build that ends its step.
    pub fn run(&mut self, steps: u64) -> Result<(), SimulationError> {
        self.run_observed(steps, &mut NoObserver)
    }

    /// [`Simulation::run`](super::Simulation::run), reporting contact events to `observer` (module
    /// [`crate::observer`]: begins and ends with full-step states, and optionally every
    /// contact's force at every step). The trajectory is the same as without an observer.
    pub fn run_observed<O: ContactObserver>(&mut self, steps: u64, observer: &mut O) -> Result<(), SimulationError> {
        if steps == 0 {
            return Ok(());
        }
        let dt = self.dt;
        if self.masses_changed {
            self.common_weight = common_weight(&self.particles, self.gravity);
            self.masses_changed = false;
        }
        // The step loop without the ledger is the code it was before the ledger existed; with
        // it, a second copy books the energies (module `ledger`).
        if self.ledger.is_some() {
            self.run_steps::<O, true>(steps, dt, observer)
        } else {
            self.run_steps::<O, false>(steps, dt, observer)
        }
    }

    /// The steps of [`Simulation::run_observed`], with or without the energy ledger.
    fn run_steps<O: ContactObserver, const LEDGER: bool>(
        &mut self,
        steps: u64,
        dt: f64,
        observer: &mut O,
    ) -> Result<(), SimulationError> {
        if !O::ACTIVE && self.runs_two_threads() {
            return self.run_two_threads::<LEDGER>(steps);
        }
        for k in 0..steps {
            self.wavefront_step::<O, LEDGER>(dt, k > 0, observer)?;
        }
        self.closing_kick(dt)
    }

    /// Advances one step.
    pub fn step(&mut self) -> Result<(), SimulationError> {
        self.run(1)
    }

    /// One step but its closing half kick, as a *wavefront* over memory: for each slice of
    /// [`WAVE_CHUNK`](super::pass::WAVE_CHUNK) particles, the fused pass (closing half kick of the previous step if
    /// `close_previous`, opening half kick, drift, gravity, walls, displacement since the last
    /// build), then at once the pairs within a block whose later member is in the slice
    /// ([`NeighbourList::later_member_starts`](crate::neighbour::NeighbourList::later_member_starts)): both members have just been moved and are
    /// still in cache (on a bed larger than the L2 cache a separate pair loop read every record
    /// a second time from L3). Then the pairs joining the two blocks.
    ///
    /// The list is valid for every pair of particles that moved at most half the skin since
    /// the last build (a missed contact needs `|Δx_i| + |Δx_j| > skin`). A particle that moved
    /// farther is flagged in `far` and its pairs are skipped; the step then ends with a build
    /// and the pairs of the new list with a flagged member ([`Self::finish_far_step`]). Every
    /// contact is so evaluated exactly once, from a valid list. A particle's forces are added
    /// in the same order whatever the slice size or thread count: gravity, walls, then its
    /// pairs in list order (within-block, joining, then those of flagged particles).
    pub(super) fn wavefront_step<O: ContactObserver, const LEDGER: bool>(
        &mut self,
        dt: f64,
        close_previous: bool,
        observer: &mut O,
    ) -> Result<(), SimulationError> {
        if self.scratch.far_dirty {
            self.scratch.far.fill(0);
            self.scratch.far_dirty = false;
        }
        let constants =
            PassConstants::new(&self.integrator, &self.walls, self.gravity, self.common_weight, &self.neighbours, dt);
        let clock =
            StepClock { stage_start_time: self.stage_start_time, stage_steps: self.stage_steps, step: self.step };
        self.scratch.wall_states.resize(self.walls.len(), WallState::at_rest(0.0));
        let pass = FusedPass::for_step(constants, clock, close_previous, &mut self.scratch.wall_states);
        let next_time = pass.next_time;
        let observing = O::ACTIVE && self.model.has_history();
        let events = PairEvents {
            step: self.step + 1,
            time: next_time,
            gravity: self.gravity,
            step_dt: dt,
            observing,
            wants_forces: observing && observer.wants_forces(),
        };
        let segments = self.neighbours.segments();
        let (pairs, histories, reference, starts) = self.neighbours.parts_mut();
        let unbuilt = reference.is_empty();
        let (model, domain) = (&self.model, &self.domain);
        let particles = &mut self.particles[..];
        let body_states = &mut self.body_states[..];
        let far = &mut self.scratch.far[..];
        let outcome;
        let mut tally = PairTally::default();
        let mut sums = PassBooks::default();
        let split = block_boundary(particles.len());
        let ledger_book = &mut self.scratch.ledger;
        {
            // The wall histories as slices, without allocating (the vibrated bed has two walls).
            let mut inline: [&mut [WallHistory<B>]; MAX_INLINE_WALLS] = Default::default();
            let mut many: Vec<&mut [WallHistory<B>]> = Vec::new();
            let wall_histories: &mut [&mut [WallHistory<B>]] = if self.walls.len() <= MAX_INLINE_WALLS {
                for (slot, h) in inline.iter_mut().zip(self.wall_histories.iter_mut()) {
                    *slot = &mut h[..];
                }
                &mut inline[..]
            } else {
                many.extend(self.wall_histories.iter_mut().map(|h| &mut h[..]));
                &mut many[..]
            };
            let block = WaveBlock {
                particles: &mut *particles,
                body_states: &mut *body_states,
                reference,
                near_walls: &self.near_walls,
                wall_histories,
                far: &mut *far,
                offset: 0,
                pairs,
                histories: &mut *histories,
                pair_base: 0,
                later_starts: starts,
                ledger: PassLedger { book: ledger_book.whole(split), sums: &mut sums },
            };
            outcome = pass.wave::<O, LEDGER>(block, model, *domain, &events, observer, &mut tally);
        }

        self.step += 1;
        self.stage_steps += 1;
        // Flags set by the pass must not outlive the step, whichever way it ends (a caller may
        // step on after an error).
        self.scratch.far_dirty |= outcome.beyond_half_skin;
        if outcome.escaped.is_some() {
            self.scratch.escaped = outcome.escaped;
            return Err(self.escape_error());
        }
        let any_far = outcome.beyond_half_skin;
        let joining = segments.second_block_end..pairs.len();
        let filter = if any_far { PairFilter::SkipFlagged } else { PairFilter::All };
        let bodies = Bodies { integrator: &self.integrator, states: body_states };
        let book = self.scratch.ledger.whole(split);
        let group = PairGroup {
            pairs: &pairs[joining.clone()],
            histories: &mut histories[joining],
            offset: 0,
            filter,
            bodies,
            book,
        };
        let update = HistoryUpdate::Advance;
        pair_run::<M, I, O, LEDGER>(model, *domain, particles, group, far, dt, update, &events, observer, &mut tally);
        self.statistics = outcome.stats;
        self.scratch.worst_wall = outcome.worst_wall;
        self.scratch.worst_pair = None;
        self.merge_pairs(tally);
        if any_far || unbuilt {
            self.scratch.far_dirty = true;
            self.finish_far_step::<O, LEDGER>(&events, observer, false)?;
        }
        if LEDGER {
            self.close_ledger_step(&sums, dt);
        }
        if self.statistics.max_overlap_fraction > MAX_OVERLAP_FRACTION {
            return Err(self.overlap_error(self.scratch.worst_pair));
        }
        Ok(())
    }

    /// The end of a step in which some particle moved beyond half the skin: the finiteness
    /// check, a neighbour-list build, and the pairs of the new list with a flagged member
    /// (module docs of [`Self::wavefront_step`]), evaluated in list order.
    pub(super) fn finish_far_step<O: ContactObserver, const LEDGER: bool>(
        &mut self,
        events: &PairEvents,
        observer: &mut O,
        warm: bool,
    ) -> Result<(), SimulationError> {
        self.rebuild(warm)?;
        let (pairs, histories, _, _) = self.neighbours.parts_mut();
        let mut tally = PairTally::default();
        let bodies = Bodies { integrator: &self.integrator, states: &self.body_states };
        let book = self.scratch.ledger.whole(block_boundary(self.particles.len()));
        let group = PairGroup { pairs, histories, offset: 0, filter: PairFilter::OnlyFlagged, bodies, book };
        let (model, domain, far) = (&self.model, self.domain, &self.scratch.far);
        pair_run::<M, I, O, LEDGER>(
            model,
            domain,
            &mut self.particles,
            group,
            far,
            self.dt,
            HistoryUpdate::Advance,
            events,
            observer,
            &mut tally,
        );
        self.scratch.far.fill(0);
        self.scratch.far_dirty = false;
        self.merge_pairs(tally);
        Ok(())
    }

    /// Adds a pair tally (of pairs after those already counted) to the step's statistics.
    pub(super) fn merge_pairs(&mut self, tally: PairTally) {
        self.statistics.pair_contacts += tally.contacts;
        if tally.max_fraction > self.statistics.max_overlap_fraction {
            self.statistics.max_overlap_fraction = tally.max_fraction;
            self.scratch.worst_pair = tally.worst;
        }
    }

    /// The integrator's closing stage of the last step (velocity Verlet's closing half kick,
    /// Gear's corrector), with the finiteness check.
    pub(super) fn closing_kick(&mut self, dt: f64) -> Result<(), SimulationError> {
        for (p, state) in self.particles.iter_mut().zip(&mut self.body_states) {
            self.integrator.post_force(&mut p.body(), state, dt);
        }
        self.check_finite()
    }

    /// Books the particles marked in the step just computed (after its last pairs) and the
    /// wall powers `walls` of its fused pass, and closes the step's trapezoid (module
    /// `ledger`).
    pub(super) fn close_ledger_step(&mut self, walls: &PassBooks, dt: f64) {
        let powers = self.book_marked(walls);
        if let Some(ledger) = &mut self.ledger {
            for (block, power) in ledger.blocks.iter_mut().zip(&powers) {
                block.close_step(power, dt);
            }
        }
    }

    /// The powers of the force evaluation just completed, per ledger block: the particles
    /// marked by its contacts (cleared) and the wall powers `walls`.
    fn book_marked(&mut self, walls: &PassBooks) -> [LedgerChannels; 2] {
        let mut powers = *walls;
        let split = block_boundary(self.particles.len());
        let mut book = self.scratch.ledger.whole(split);
        book_touched(
            &self.integrator,
            &self.particles,
            &self.body_states,
            self.gravity,
            self.dt,
            &mut book,
            &mut powers,
        );
        powers
    }

    /// Computes forces and torques on every particle at the current positions, velocities and
    /// time, outside a step (set-up, [`Simulation::refresh`] and
    /// [`Simulation::recompute_forces`]): gravity, walls, then pairs, with the contact
    /// histories left as they are ([`HistoryUpdate::Keep`]: the law sees `Δt = 0` and a scratch
    /// copy of each history, so incremental springs are evaluated as stored, not advanced;
    /// contacts found open are reset, as in a step). Within a step the same kernels run in the
    /// fused pass and the pair loop ([`Simulation::wavefront_step`]). Each particle adds its
    /// forces in a step's order: gravity, each wall, then its pairs in list order.
    pub(super) fn compute_forces(&mut self) -> Result<(), SimulationError> {
        if self.ledger.is_some() { self.compute_forces_with::<true>() } else { self.compute_forces_with::<false>() }
    }

    /// [`Self::compute_forces`], with or without the energy ledger; with it, the powers at the
    /// current state become the ledger's last power (no work is added: time stands still).
    fn compute_forces_with<const LEDGER: bool>(&mut self) -> Result<(), SimulationError> {
        let time = self.time();
        self.scratch.wall_states.clear();
        self.scratch.wall_states.extend(self.walls.iter().map(|w| w.state(time)));
        let gravity = self.gravity;
        let split = block_boundary(self.particles.len());
        let mut walls_found = PassOutcome::default();
        let mut wall_sums = [LedgerChannels::default(); 2];
        let mut book = self.scratch.ledger.whole(split);
        for (index, p) in self.particles.iter_mut().enumerate() {
            // One division per particle, not three (nalgebra divides each component).
            p.force = gravity * p.mass();
            p.torque = Vec3::zeros();
            for (w, (wall, state)) in self.walls.iter().zip(&self.scratch.wall_states).enumerate() {
                let history = &mut self.wall_histories[w][index];
                let found = wall_force(wall, p, w, state, history, 0.0, HistoryUpdate::Keep);
                walls_found.record_wall(w, index, &found);
                if let (true, WallOutcome::Contact(normal, _, f)) = (LEDGER, &found) {
                    book_wall_contact(&mut book, &mut wall_sums, w, index, f, normal, state);
                }
            }
        }
        if walls_found.escaped.is_some() {
            self.scratch.escaped = walls_found.escaped;
            return Err(self.escape_error());
        }
        self.statistics = walls_found.stats;
        self.scratch.worst_wall = walls_found.worst_wall;
        let events =
            PairEvents { step: self.step, time, gravity, step_dt: self.dt, observing: false, wants_forces: false };
        let mut tally = PairTally::default();
        let (pairs, histories, _, _) = self.neighbours.parts_mut();
        let bodies = Bodies { integrator: &self.integrator, states: &self.body_states };
        let group = PairGroup { pairs, histories, offset: 0, filter: PairFilter::All, bodies, book };
        let (model, domain, far) = (&self.model, self.domain, &self.scratch.far);
        let (update, observer) = (HistoryUpdate::Keep, &mut NoObserver);
        pair_run::<M, I, NoObserver, LEDGER>(
            model,
            domain,
            &mut self.particles,
            group,
            far,
            0.0,
            update,
            &events,
            observer,
            &mut tally,
        );
        self.scratch.worst_pair = None;
        self.merge_pairs(tally);
        if LEDGER {
            let powers = self.book_marked(&wall_sums);
            if let Some(ledger) = &mut self.ledger {
                for (block, power) in ledger.blocks.iter_mut().zip(&powers) {
                    block.set_power(power);
                }
            }
        }
        if self.statistics.max_overlap_fraction > MAX_OVERLAP_FRACTION {
            return Err(self.overlap_error(self.scratch.worst_pair));
        }
        Ok(())
    }
}
