//! The fused particle pass: integrator stages, gravity and walls per particle, and the wavefront that interleaves it with the pairs.

use super::events::{ForceGeometry, emit_force, emit_wall_event};
use super::ledger::{Book, PassBooks, book_wall_contact};
use super::pairs::{Bodies, PairEvents, PairFilter, PairGroup, PairTally, pair_run};
use super::walls::{WallHistory, WallOutcome, wall_force};
use super::{HistoryUpdate, StepStatistics};
use crate::Vec3;
use crate::boundary::{Boundary, WallState};
use crate::domain::PeriodicBox;
use crate::neighbour::{NeighbourList, Pair};
use crate::observer::{ContactObserver, PartnerId};
use crate::particle::Particle;
use dem_contact::ContactModel;
use dem_integrators::Integrator;

/// Whether the particle's position, velocity and angular velocity are all finite, by one sum
/// (any NaN or infinity makes it non-finite; a false alarm needs components near 1e308).
#[inline(always)]
pub(super) fn finite_sum(p: &Particle) -> bool {
    let s = p.position + p.velocity + p.angular_velocity;
    (s.x + s.y + s.z).is_finite()
}

/// `gravity × m` if every particle's inverse mass is bitwise the same (then this equals
/// `gravity * p.mass()` for each), else `None`.
pub(super) fn common_weight(particles: &[Particle], gravity: Vec3) -> Option<Vec3> {
    let first = particles.first()?;
    let same = particles.iter().all(|p| p.inverse_mass.to_bits() == first.inverse_mass.to_bits());
    same.then(|| gravity * first.mass())
}

/// Walls whose history slices the fused pass passes without allocating (the bed has two).
pub(super) const MAX_INLINE_WALLS: usize = 4;

/// The shared inputs of one fused particle pass: the run's constants and the step's own.
pub(super) struct FusedPass<'a, M: ContactModel, I: Integrator, W: Boundary> {
    pub(super) constants: PassConstants<'a, M, I, W>,
    pub(super) wall_states: &'a [WallState],
    pub(super) close_previous: bool,
    /// The step being computed.
    pub(super) step: u64,
    pub(super) next_time: f64,
    pub(super) previous_time: f64,
}

/// What every fused pass of a run shares, fixed for the run: set up by [`PassConstants::new`]
/// for one thread's steps and two threads' alike.
pub(super) struct PassConstants<'a, M: ContactModel, I: Integrator, W: Boundary> {
    pub(super) integrator: &'a I,
    pub(super) walls: &'a [W],
    pub(super) gravity: Vec3,
    /// `gravity × m` if all masses are equal.
    pub(super) common_weight: Option<Vec3>,
    /// A squared displacement above this since the last build asks for a rebuild (length²).
    pub(super) rebuild_threshold_sq: f64,
    pub(super) dt: f64,
    pub(super) model: std::marker::PhantomData<M>,
}

impl<M: ContactModel, I: Integrator, W: Boundary> Clone for PassConstants<'_, M, I, W> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<M: ContactModel, I: Integrator, W: Boundary> Copy for PassConstants<'_, M, I, W> {}

impl<'a, M: ContactModel, I: Integrator, W: Boundary> PassConstants<'a, M, I, W> {
    /// The constants of a run with these parts of the simulation (time step `dt`, time).
    pub(super) fn new(
        integrator: &'a I,
        walls: &'a [W],
        gravity: Vec3,
        common_weight: Option<Vec3>,
        neighbours: &NeighbourList<M::History>,
        dt: f64,
    ) -> Self {
        let rebuild_threshold_sq = neighbours.rebuild_threshold_squared();
        Self { integrator, walls, gravity, common_weight, rebuild_threshold_sq, dt, model: std::marker::PhantomData }
    }
}

/// Where a run stands before a step: the start of the stage (time), the steps taken in it,
/// and the steps taken since the start.
#[derive(Clone, Copy, Debug)]
pub(super) struct StepClock {
    pub(super) stage_start_time: f64,
    pub(super) stage_steps: u64,
    pub(super) step: u64,
}

impl<'a, M: ContactModel, I: Integrator, W: Boundary> FusedPass<'a, M, I, W> {
    /// The pass of the step after `clock`: the step's number, its start and end times
    /// (`t_stage + k Δt`, as [`Simulation::time`](super::Simulation::time) computes them), and
    /// `wall_states` (one per wall) set to the walls at its end. `close_previous`: the pass
    /// begins with the previous step's closing stage (not at the start of a run).
    pub(super) fn for_step(
        constants: PassConstants<'a, M, I, W>,
        clock: StepClock,
        close_previous: bool,
        wall_states: &'a mut [WallState],
    ) -> Self {
        let dt = constants.dt;
        let previous_time = clock.stage_start_time + clock.stage_steps as f64 * dt;
        let next_time = clock.stage_start_time + (clock.stage_steps + 1) as f64 * dt;
        for (state, wall) in wall_states.iter_mut().zip(constants.walls) {
            *state = wall.state(next_time);
        }
        let wall_states = &wall_states[..constants.walls.len()];
        FusedPass { constants, wall_states, close_previous, step: clock.step + 1, next_time, previous_time }
    }
}

/// What a fused pass found.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct PassOutcome {
    pub(super) beyond_half_skin: bool,
    pub(super) stats: StepStatistics,
    pub(super) worst_wall: Option<(usize, usize)>,
    pub(super) escaped: Option<(usize, usize)>,
}

impl<M: ContactModel, I: Integrator, W: Boundary> FusedPass<'_, M, I, W> {
    /// The pass over `particles[range]`, with their reference positions and, per wall, their
    /// wall histories (all slices indexed like `particles`); a particle found beyond half the
    /// skin is flagged in `far`. Each particle is independent of the others here, so the pass
    /// can run over any slices in any order with the same result.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn run<O: ContactObserver, const LEDGER: bool>(
        &self,
        particles: &mut [Particle],
        body_states: &mut [I::BodyState],
        reference: &[Vec3],
        near_walls: &[u8],
        wall_histories: &mut [&mut [WallHistory<W>]],
        far: &mut [u8],
        range: std::ops::Range<usize>,
        observer: &mut O,
        book: &mut Book<'_>,
        books: &mut PassBooks,
    ) -> PassOutcome {
        let PassConstants { integrator, walls, gravity, common_weight, rebuild_threshold_sq, dt, .. } = self.constants;
        let (step, next_time, previous_time) = (self.step, self.next_time, self.previous_time);
        let mut out =
            PassOutcome { beyond_half_skin: false, stats: StepStatistics::default(), worst_wall: None, escaped: None };
        // Events (observer module): the walls one step earlier give the full-step state
        // before a contact began.
        let observing_walls = O::ACTIVE;
        let wants_forces = O::ACTIVE && observer.wants_forces();
        let first = range.start;
        // A zero-sized integrator state (velocity Verlet's `()`) is not zipped into the loop:
        // a fourth iterator there cost about 15 instructions per particle-step (callgrind,
        // paper bed), although it carries nothing. Its slot is a local instead; the branch is
        // decided at compile time.
        let stateless = std::mem::size_of::<I::BodyState>() == 0;
        let mut no_state = I::BodyState::default();
        let slices = particles[range.clone()].iter_mut().zip(&reference[range.clone()]).zip(&near_walls[range]);
        for (local, ((p, reference), &near_flags)) in slices.enumerate() {
            let index = first + local;
            let body_state = if stateless { &mut no_state } else { &mut body_states[index] };
            if self.close_previous {
                integrator.post_force(&mut p.body(), body_state, dt);
            }
            integrator.pre_force(&mut p.body(), body_state, dt);
            // An OR, not a running maximum: a maximum carried from particle to particle was a
            // dependency chain that stalled the pass. Written `!(d² <= limit)`, it is also true
            // for a non-finite position (so for a non-finite velocity, drifted into it): the
            // caller then checks every particle before rebuilding.
            #[allow(clippy::neg_cmp_op_on_partial_ord)] // true for NaN, on purpose (above)
            let moved_far = !((p.position - reference).norm_squared() <= rebuild_threshold_sq);
            out.beyond_half_skin |= moved_far;
            if moved_far {
                far[index] = 1;
            }
            p.force = match common_weight {
                Some(weight) => weight,
                // One division per particle, not three (nalgebra divides each component).
                None => gravity * p.mass(),
            };
            p.torque = Vec3::zeros();
            // Within half the skin of its reference position, a particle not flagged near a
            // wall at the last build can neither touch it nor hold a history to reset there
            // (nearly every particle of the fluidised bed); one that has moved farther (this
            // step ends with a build) visits every wall.
            let near = if moved_far { u8::MAX } else { near_flags };
            if near == 0 {
                continue;
            }
            for (w, (wall, state)) in walls.iter().zip(self.wall_states).enumerate() {
                if near & (1 << w.min(7)) == 0 {
                    continue;
                }
                let history = &mut wall_histories[w][index];
                // Contacts are seen to begin and end by their histories: a wall law without one
                // reports no events (as a pair law without one).
                let observing = observing_walls && wall.law().has_history();
                let was_loaded = observing && wall.law().history_loaded(history);
                let found = wall_force(wall, p, w, state, history, dt, HistoryUpdate::Advance);
                out.record_wall(w, index, &found);
                match found {
                    WallOutcome::Open => {
                        if was_loaded {
                            let body = (integrator, &*body_state);
                            let normal = wall.touch(state, &p.position, f64::INFINITY).map(|t| t.normal);
                            let normal = normal.unwrap_or_default();
                            emit_wall_event(observer, false, step, next_time, p, body, &gravity, dt, w, *state, normal);
                        }
                    }
                    WallOutcome::Escaped => {}
                    WallOutcome::Contact(normal, fraction, f) => {
                        if LEDGER {
                            book_wall_contact(book, books, w, index, &f, &normal, state);
                        }
                        if observing && !was_loaded {
                            let before = wall.state(previous_time);
                            let body = (integrator, &*body_state);
                            emit_wall_event(
                                observer,
                                true,
                                step,
                                previous_time,
                                p,
                                body,
                                &gravity,
                                dt,
                                w,
                                before,
                                normal,
                            );
                        }
                        if wants_forces {
                            let overlap = fraction * 2.0 * p.radius;
                            let lever = wall.law().wall_lever_arm(p.radius, overlap);
                            let contact = ForceGeometry {
                                normal,
                                overlap,
                                branch: normal * lever,
                                point_z: p.position.z + lever * normal.z,
                                first_z: p.position.z,
                            };
                            emit_force(observer, step, p.id, PartnerId::Wall(w), &contact, &f);
                        }
                    }
                }
            }
        }
        out
    }
}

/// A block of particles for [`FusedPass::wave`]: the particle slices are indexed alike
/// (local indices; `particles[0]` has global index `offset`), `pairs` and `histories` start at
/// global pair index `pair_base` and hold at least the block's within-block pairs.
pub(super) struct WaveBlock<'a, 'w, H, B, WH> {
    pub(super) particles: &'a mut [Particle],
    /// The integrator's states of `particles`.
    pub(super) body_states: &'a mut [B],
    pub(super) reference: &'a [Vec3],
    pub(super) near_walls: &'a [u8],
    pub(super) wall_histories: &'a mut [&'w mut [WH]],
    pub(super) far: &'a mut [u8],
    pub(super) offset: usize,
    pub(super) pairs: &'a [Pair],
    pub(super) histories: &'a mut [H],
    pub(super) pair_base: usize,
    /// [`NeighbourList::later_member_starts`](crate::neighbour::NeighbourList::later_member_starts) (global indices).
    pub(super) later_starts: &'a [u32],
    /// The energy ledger's books of these particles (empty without the ledger).
    pub(super) ledger: PassLedger<'a>,
}

/// What a pass books for the energy ledger: the per-particle book (indexed like the block's
/// particles) and the wall powers per ledger block.
pub(super) struct PassLedger<'a> {
    pub(super) book: Book<'a>,
    pub(super) sums: &'a mut PassBooks,
}

impl<M: ContactModel, I: Integrator, W: Boundary> FusedPass<'_, M, I, W> {
    /// The wavefront over one block ([`Simulation::wavefront_step`](super::Simulation::wavefront_step)): for each slice of
    /// [`WAVE_CHUNK`] particles the pass, then the within-block pairs whose later member is in
    /// the slice (skipping those of flagged particles once any is flagged). Returns the
    /// pass's outcome in the block's local indices; adds the pairs to `tally`.
    pub(super) fn wave<O: ContactObserver, const LEDGER: bool>(
        &self,
        block: WaveBlock<'_, '_, M::History, I::BodyState, WallHistory<W>>,
        model: &M,
        domain: PeriodicBox,
        events: &PairEvents,
        observer: &mut O,
        tally: &mut PairTally,
    ) -> PassOutcome {
        let WaveBlock {
            particles,
            body_states,
            reference,
            near_walls,
            wall_histories,
            far,
            offset,
            pairs,
            histories,
            pair_base,
            later_starts,
            mut ledger,
        } = block;
        let n = particles.len();
        let mut outcome = PassOutcome::default();
        let mut start = 0;
        while start < n {
            let end = (start + WAVE_CHUNK).min(n);
            let range = start..end;
            let part = self.run::<O, LEDGER>(
                particles,
                body_states,
                reference,
                near_walls,
                wall_histories,
                far,
                range,
                observer,
                &mut ledger.book,
                &mut *ledger.sums,
            );
            outcome = outcome.then(part);
            let filter = if outcome.beyond_half_skin { PairFilter::SkipFlagged } else { PairFilter::All };
            let first = later_starts[offset + start] as usize - pair_base;
            let last = later_starts[offset + end] as usize - pair_base;
            let bodies = Bodies { integrator: self.constants.integrator, states: &*body_states };
            let group = PairGroup {
                pairs: &pairs[first..last],
                histories: &mut histories[first..last],
                offset,
                filter,
                bodies,
                book: ledger.book.reborrow(),
            };
            let update = HistoryUpdate::Advance;
            let dt = self.constants.dt;
            pair_run::<M, I, O, LEDGER>(model, domain, particles, group, far, dt, update, events, observer, tally);
            start = end;
        }
        outcome
    }
}

impl PassOutcome {
    /// Records what a particle's contact with a wall did (wall `wall`, particle `index`): the
    /// first escape, the contact count and the first contact with the largest overlap. The
    /// fused pass and the force computation outside a step both record through it.
    #[inline(always)]
    pub(super) fn record_wall(&mut self, wall: usize, index: usize, found: &WallOutcome) {
        match *found {
            WallOutcome::Open => {}
            WallOutcome::Escaped => {
                self.escaped.get_or_insert((wall, index));
            }
            WallOutcome::Contact(_, fraction, _) => {
                self.stats.wall_contacts += 1;
                if fraction > self.stats.max_overlap_fraction {
                    self.stats.max_overlap_fraction = fraction;
                    self.worst_wall = Some((wall, index));
                }
            }
        }
    }

    /// This pass's outcome followed by `later`'s (of the particles after these in memory), as
    /// one pass over both would have found them.
    pub(super) fn then(self, later: PassOutcome) -> PassOutcome {
        let mut out = self;
        out.beyond_half_skin |= later.beyond_half_skin;
        out.stats.wall_contacts += later.stats.wall_contacts;
        if later.stats.max_overlap_fraction > out.stats.max_overlap_fraction {
            out.stats.max_overlap_fraction = later.stats.max_overlap_fraction;
            out.worst_wall = later.worst_wall;
        }
        out.escaped = out.escaped.or(later.escaped);
        out
    }

    /// The outcome of a pass over particles that start at global index `offset`.
    pub(super) fn shifted(mut self, offset: usize) -> PassOutcome {
        self.worst_wall = self.worst_wall.map(|(w, i)| (w, i + offset));
        self.escaped = self.escaped.map(|(w, i)| (w, i + offset));
        self
    }
}

/// Particles per slice of the wavefront step ([`Simulation::wavefront_step`](super::Simulation::wavefront_step)): 64 records
/// (9.7 kB) stay in L1 between their pass and their pairs.
pub(super) const WAVE_CHUNK: usize = 64;
