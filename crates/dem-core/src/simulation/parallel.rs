//! Two-thread stepping ([`Simulation::set_threads`]).
//!
//! The particles are two blocks of memory, `[0, middle)` and `[middle, n)` with
//! `middle = n/2` ([`crate::neighbour::PairSegments`]); with spatial sorting each block is a
//! region of the bed. Between two neighbour-list builds the engine runs a *chunk*: the calling
//! thread steps the first block and a thread of the simulation's rayon pool the second, each
//! through the whole chunk, meeting at a spinning barrier once per step:
//!
//! 1. each side runs the wavefront over its block (the fused pass of each slice of particles,
//!    then the block's pairs whose later member is in the slice: `Simulation::wavefront_step`)
//!    and copies its particles of the pairs that join the blocks into its *halo* (each such
//!    particle once, by index, found per chunk in `JoiningTables`: the positions, which the
//!    contact test reads, in one array, the rest of the kinematics in another that the other
//!    side reads only for a contact; the radii, fixed within a run, in the tables); barrier,
//!    which hands both sides the union of their flags (a particle escaped, one moved beyond
//!    half the skin, an overlap beyond the limit); both stop alike if a particle escaped;
//! 2. each side runs every pair joining the blocks, reading the partner from the other side's
//!    halo and adding only its own particle's share. Both sides have now seen the same flags
//!    and joining pairs, so without a second barrier they stop alike if a particle moved
//!    beyond half the skin (the caller then checks, rebuilds and evaluates the pairs of the
//!    flagged particles, as one thread does), on an excessive overlap or at the last step.
//!
//! Within a chunk neither side takes a lock or writes a line the other writes, but for the
//! barrier's two words: the halos are atomics stored before the barrier and loaded after it
//! (plain moves on x86-64), and each side's *post* (its last pass outcome and tallies) is
//! returned when the chunk ends. Halos are double-buffered by the parity of the step: a side
//! that runs ahead into the next step writes the other buffer, and it cannot run two steps
//! ahead without passing the next barrier, which the other side reaches only after its
//! joining pairs.
//!
//! Both sides evaluate each joining pair with the same inputs and arithmetic, so they agree
//! bit for bit; the calling side advances the stored histories of those pairs and the other a
//! copy of them, discarded at the end of the chunk. Every particle adds its forces in the
//! order of one thread (gravity, walls, pairs within its block in list order, then joining
//! pairs in list order, then after a build the pairs of particles that moved beyond half the
//! skin), so a run is bit-identical with one thread or two.
//!
//! Synchronisation is a spin barrier (well under a microsecond when both cores are free): an
//! OS barrier per phase costs more than half a step's work at N = 6400 (BENCHMARKS.md). If the
//! second core is busy the spinning side waits for it to be scheduled (it yields after a short
//! spin), so two threads on one free core run slower than one. Between chunks the pool's
//! thread takes half of the neighbour-list build (the preparation pass, the copying into
//! cell order, the search, the sorting of the pairs) and spins in between
//! (`crate::pool::StepPool`), so it is never put to sleep and woken within a run; data the
//! two sides write at once (halos, the search's output) sit on cache lines of their own.

use super::HistoryUpdate;
use super::Simulation;
use super::ledger::{Book, LedgerBlock, PassBooks, book_touched};
use super::pairs::{PairEvents, PairOutcome, PairTally, pair_kernel, reset_if_loaded};
use super::pass::{FusedPass, MAX_INLINE_WALLS, PassConstants, PassLedger, PassOutcome, StepClock, WaveBlock};
use super::walls::WallHistory;
use crate::Vec3;
use crate::boundary::{Boundary, WallState};
use crate::domain::PeriodicBox;
use crate::neighbour::Pair;
use crate::observer::NoObserver;
use crate::particle::Particle;
use crate::pool::{CacheLine, SPINS_BEFORE_YIELD};
use crate::simulation::{MAX_OVERLAP_FRACTION, SimulationError};
use dem_contact::ContactModel;
use dem_integrators::Integrator;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};

/// A barrier for two threads that spins instead of sleeping, panics if the other side
/// panicked (instead of waiting for it forever), and hands each side the union of both
/// sides' flags ([`Flags`]): what they must agree on to stop alike travels in the barrier's
/// own words, so neither reads the other's data for it (each such read took a cache line
/// from the other core, on the step's critical path).
struct SpinBarrier {
    /// 1 + (flags << 1) added by each arriving side; reset by the second.
    arrived: AtomicUsize,
    /// `(generation << 8) | flags of both`, advanced by the second side to arrive.
    generation: AtomicUsize,
    abandoned: AtomicBool,
}

/// What the sides report at the barrier: bits of a byte.
struct Flags;

impl Flags {
    /// A particle escaped through a wall in this fused pass.
    const ESCAPED: usize = 1;
    /// A particle moved beyond half the skin.
    const FAR: usize = 2;
    /// An overlap of a wall contact or a within-block pair beyond the limit.
    const OVERLAP: usize = 4;
}

impl SpinBarrier {
    fn new() -> Self {
        Self { arrived: AtomicUsize::new(0), generation: AtomicUsize::new(0), abandoned: AtomicBool::new(false) }
    }

    /// Waits for the other side; returns the union of both sides' `flags` (under 256).
    fn wait(&self, flags: usize) -> usize {
        let generation = self.generation.load(Ordering::Acquire);
        let before = self.arrived.fetch_add(1 + (flags << 1), Ordering::AcqRel);
        if before & 1 == 1 {
            // The second to arrive releases the first, with both sides' flags.
            let both = flags | (before >> 1);
            self.arrived.store(0, Ordering::Relaxed);
            self.generation.store(((generation >> 8).wrapping_add(1) << 8) | both, Ordering::Release);
            return both;
        }
        let mut spins = 0u32;
        loop {
            let now = self.generation.load(Ordering::Acquire);
            if now != generation {
                return now & 0xff;
            }
            if self.abandoned.load(Ordering::Relaxed) {
                panic!("the other stepping thread panicked");
            }
            if spins < SPINS_BEFORE_YIELD {
                spins += 1;
                std::hint::spin_loop();
            } else {
                std::thread::yield_now();
            }
        }
    }
}

/// A position whose coordinates one thread stores and the other loads after a barrier:
/// relaxed atomic loads and stores are plain moves on x86-64, and reading them takes no lock
/// (a lock is a write, which takes the lock's cache line from the other core).
#[derive(Debug, Default)]
struct SharedVec3([AtomicU64; 3]);

impl SharedVec3 {
    #[inline]
    fn store(&self, v: &Vec3) {
        for (slot, x) in self.0.iter().zip(v.iter()) {
            slot.store(x.to_bits(), Ordering::Relaxed);
        }
    }

    #[inline]
    fn load(&self) -> Vec3 {
        let [x, y, z] = &self.0;
        let f = |a: &AtomicU64| f64::from_bits(a.load(Ordering::Relaxed));
        Vec3::new(f(x), f(y), f(z))
    }
}

/// Marks the barrier abandoned if its side unwinds.
struct AbandonOnPanic<'a>(&'a SpinBarrier);

impl Drop for AbandonOnPanic<'_> {
    fn drop(&mut self) {
        if std::thread::panicking() {
            self.0.abandoned.store(true, Ordering::Relaxed);
        }
    }
}

/// The rest of a partner's state, read only for a contact (rare: a few joining pairs in
/// contact per hundred steps on the fluidised bed) and, for its `far` flag, in the step that
/// ends in a build; its cache lines mostly stay with the core that writes them.
#[derive(Debug, Default)]
struct HaloMotion {
    velocity: SharedVec3,
    angular_velocity: SharedVec3,
    /// The inverse mass's bits (1/mass).
    inverse_mass: AtomicU64,
    /// The particle moved beyond half the skin this step (its pairs wait for the build).
    far: AtomicBool,
}

/// A side's copies of its *boundary particles* (its members of the joining pairs, each once,
/// by index: [`JoiningTables::boundary`]), written by its side before a barrier and read by
/// the other after it (the barrier orders the two).
#[derive(Debug, Default)]
pub(super) struct Halo {
    /// What the contact test of a joining pair reads of its partner each step: 24 bytes.
    /// These lines move from the core that writes them to the core that reads them every
    /// step, so they hold nothing else (with all the kinematics in one entry, filling and
    /// reading the halo took about a tenth of a two-thread step, most of it in cache-line
    /// transfers between the cores); the radius, fixed within a run, is in the tables.
    positions: Vec<SharedVec3>,
    motions: Vec<HaloMotion>,
}

/// Scratch: a clone starts empty (it is refilled at the start of each chunk).
impl Clone for Halo {
    fn clone(&self) -> Self {
        Self::default()
    }
}

/// Where the pairs joining the blocks find their members, set up once per chunk.
#[derive(Clone, Debug, Default)]
pub(super) struct JoiningTables {
    /// `own[side][k]`: the index within the side's block of its member of joining pair `k`.
    own: [Vec<u32>; 2],
    /// `boundary[side]`: the side's members of joining pairs, each once, by increasing index
    /// within the block: the particles its halo copies, in this order.
    boundary: [Vec<u32>; 2],
    /// `slot[side][k]`: where the side's member of joining pair `k` lies in its halo.
    slot: [Vec<u32>; 2],
    /// `radius[side][s]`: the radius of the particle in halo slot `s` (length; radii do not
    /// change within a run, so they are copied once per chunk).
    radius: [Vec<f64>; 2],
    /// `id[side][s]`: the global id of the particle in halo slot `s` (fixed within a run),
    /// for the contact state's identities.
    id: [Vec<u64>; 2],
}

impl JoiningTables {
    /// The tables for the joining pairs `pairs` of `particles`, in blocks split at `middle`.
    fn fill(&mut self, pairs: &[Pair], particles: &[Particle], middle: usize) {
        for side in 0..2 {
            self.own[side].clear();
        }
        for pair in pairs {
            let (i, j) = (pair.i as usize, pair.j as usize);
            let (first, second) = if i < middle { (i, j) } else { (j, i) };
            self.own[0].push(first as u32);
            self.own[1].push((second - middle) as u32);
        }
        for side in 0..2 {
            let (own, boundary, slot) = (&self.own[side], &mut self.boundary[side], &mut self.slot[side]);
            boundary.clear();
            boundary.extend_from_slice(own);
            boundary.sort_unstable();
            boundary.dedup();
            slot.clear();
            slot.extend(own.iter().map(|k| boundary.partition_point(|b| b < k) as u32));
            let block = &particles[if side == 0 { 0..middle } else { middle..particles.len() }];
            self.radius[side].clear();
            self.radius[side].extend(boundary.iter().map(|&k| block[k as usize].radius));
            self.id[side].clear();
            self.id[side].extend(boundary.iter().map(|&k| block[k as usize].id));
        }
    }
}

impl Halo {
    /// The partner in halo slot `k`, of radius `radius` and global id `id`, as a particle,
    /// for [`pair_contact`] (which reads nothing else).
    fn particle(&self, k: usize, radius: f64, id: u64) -> Particle {
        let motion = &self.motions[k];
        Particle {
            position: self.positions[k].load(),
            velocity: motion.velocity.load(),
            angular_velocity: motion.angular_velocity.load(),
            force: Vec3::zeros(),
            torque: Vec3::zeros(),
            radius,
            inverse_mass: f64::from_bits(motion.inverse_mass.load(Ordering::Relaxed)),
            inverse_inertia: 0.0,
            id,
        }
    }
}

/// What a side reports at the end of a chunk: the fused pass of its last step (global
/// indices) and the pair tallies of its block and (the calling side only) of the joining
/// pairs.
#[derive(Clone, Copy, Debug, Default)]
struct Post {
    fused: PassOutcome,
    block: PairTally,
    joining: PairTally,
    /// The energy ledger's wall powers of the last fused pass (this side's block only), for
    /// the step that a build ends (booked by the caller after its pairs).
    walls: PassBooks,
}

/// How a chunk ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum ChunkEnd {
    /// The requested steps are done.
    Done,
    /// A particle moved beyond half the skin: check, rebuild, then the pairs of the flagged
    /// particles (`Simulation::finish_far_step`).
    Rebuild,
    /// A particle escaped through a wall in the last fused pass.
    Escaped,
    /// An overlap beyond the limit in the last step.
    Overlap,
}

/// Everything both sides read.
struct Shared<'a, M: ContactModel, I: Integrator, W: Boundary> {
    model: &'a M,
    /// What the fused passes share (as one thread's).
    constants: PassConstants<'a, M, I, W>,
    joining_pairs: &'a [Pair],
    domain: PeriodicBox,
    stage_start_time: f64,
    /// `stage_steps` and `step` of the simulation at the start of the chunk.
    stage_steps: u64,
    step: u64,
    /// Fused passes to run at most.
    max_steps: u64,
    /// Whether the first fused pass closes the previous step (false at the start of a run).
    close_first: bool,
    /// `NeighbourList::later_member_starts` (global pair indices).
    later_starts: &'a [u32],
    /// On lines of its own: both sides write it every step, and the fields around it are
    /// read every step by both.
    barrier: CacheLine<SpinBarrier>,
    /// `halos[round % 2][side]`: a side may fill its next round's halo while the other still
    /// reads this round's; each on lines of its own.
    halos: [[CacheLine<Halo>; 2]; 2],
}

/// One side's block and the histories it advances.
struct Side<'a, H, B, WH> {
    /// 0: the calling thread's first block; 1: the pool thread's second block.
    me: usize,
    particles: &'a mut [Particle],
    /// The integrator's states of `particles`.
    body_states: &'a mut [B],
    /// Global index of `particles[0]`.
    offset: usize,
    reference: &'a [Vec3],
    near_walls: &'a [u8],
    wall_histories: [&'a mut [WH]; MAX_INLINE_WALLS],
    block_pairs: &'a [Pair],
    /// Global index in the pair list of `block_pairs[0]`.
    pair_base: usize,
    block_histories: &'a mut [H],
    /// This block's part of `Simulation::far`.
    far: &'a mut [u8],
    /// The joining pairs' histories: the stored ones (side 0) or a copy (side 1).
    joining_histories: &'a mut [H],
    /// Per joining pair, the index within `particles` of its member in this block.
    joining_own: &'a [u32],
    /// This block's boundary particles, by index ([`JoiningTables::boundary`]).
    boundary: &'a [u32],
    /// Per joining pair, the halo slot of its member in the other block.
    partner_slots: &'a [u32],
    /// The radii of the other block's halo slots.
    partner_radii: &'a [f64],
    /// The global ids of the other block's halo slots.
    partner_ids: &'a [u64],
    /// The energy ledger's per-particle book of this block (empty without the ledger).
    book: Book<'a>,
    /// The energy ledger's books of this block (`None` without the ledger).
    ledger: Option<&'a mut LedgerBlock>,
}

impl<M: ContactModel, I: Integrator, B: Boundary> Simulation<M, I, B> {
    /// Whether `run` takes the two-thread path.
    pub(super) fn runs_two_threads(&self) -> bool {
        self.pool.is_some() && self.walls.len() <= MAX_INLINE_WALLS && self.particles.len() >= 2
    }

    /// [`Simulation::run`] on two threads (no observer).
    pub(super) fn run_two_threads<const LEDGER: bool>(&mut self, steps: u64) -> Result<(), SimulationError> {
        let result = self.run_chunks::<LEDGER>(steps);
        if let Some(pool) = &self.pool {
            pool.release_warm();
        }
        result
    }

    /// The chunks of [`Self::run_two_threads`] and the builds between them.
    fn run_chunks<const LEDGER: bool>(&mut self, steps: u64) -> Result<(), SimulationError> {
        let mut done = 0;
        while done < steps {
            if self.scratch.far_dirty {
                self.scratch.far.fill(0);
                self.scratch.far_dirty = false;
            }
            let (fused, end, walls) = self.two_thread_chunk::<LEDGER>(steps - done, done > 0);
            // The chunk's last pass may have flagged particles however it ended.
            self.scratch.far_dirty = true;
            done += fused;
            match end {
                ChunkEnd::Done => {}
                ChunkEnd::Rebuild => {
                    let events = PairEvents {
                        step: self.step,
                        time: self.time(),
                        gravity: self.gravity,
                        step_dt: self.dt,
                        observing: false,
                        wants_forces: false,
                    };
                    self.finish_far_step::<NoObserver, LEDGER>(&events, &mut NoObserver, true)?;
                    if LEDGER {
                        // As one thread books it: after the build's pairs.
                        self.close_ledger_step(&walls, self.dt);
                    }
                    if self.statistics.max_overlap_fraction > MAX_OVERLAP_FRACTION {
                        return Err(self.overlap_error(self.scratch.worst_pair));
                    }
                }
                ChunkEnd::Escaped => return Err(self.escape_error()),
                ChunkEnd::Overlap => return Err(self.overlap_error(self.scratch.worst_pair)),
            }
        }
        self.closing_kick(self.dt)
    }

    /// Runs one chunk (module docs); returns the fused passes run and how it ended, with the
    /// step counters, statistics and worst contacts updated as one thread would leave them.
    fn two_thread_chunk<const LEDGER: bool>(
        &mut self,
        max_steps: u64,
        close_first: bool,
    ) -> (u64, ChunkEnd, PassBooks) {
        let pool = self.pool.clone().expect("a thread pool");
        let segments = self.neighbours.segments();
        let middle = segments.middle;
        let mut halos = std::mem::take(&mut self.scratch.halos);
        // Each joining pair's member in each block and its halo slot, found once per chunk so
        // that the halo fill and the joining pairs index without a branch on the pair's
        // orientation.
        let mut tables = std::mem::take(&mut self.scratch.joining);
        tables.fill(&self.neighbours.pairs[segments.second_block_end..], &self.particles, middle);
        for parity in &mut halos {
            for (halo, boundary) in parity.iter_mut().zip(&tables.boundary) {
                halo.positions.resize_with(boundary.len(), SharedVec3::default);
                halo.motions.resize_with(boundary.len(), HaloMotion::default);
            }
        }
        let constants = PassConstants::new(
            &self.integrator,
            &self.walls,
            self.gravity,
            self.common_weight,
            &self.neighbours,
            self.dt,
        );
        let (pairs, histories, reference, later_starts) = self.neighbours.parts_mut();
        let (block_pairs_0, rest) = pairs.split_at(segments.first_block_end);
        let (block_pairs_1, joining_pairs) = rest.split_at(segments.second_block_end - segments.first_block_end);
        let (block_histories_0, rest) = histories.split_at_mut(segments.first_block_end);
        let (block_histories_1, joining_histories) =
            rest.split_at_mut(segments.second_block_end - segments.first_block_end);
        self.scratch.joining_copy.clear();
        self.scratch.joining_copy.extend_from_slice(joining_histories);
        // The energy ledger's books (empty slices and no blocks without it).
        let (book_0, book_1) = self.scratch.ledger.sides(middle);
        let (ledger_0, ledger_1) = match &mut self.ledger {
            Some(ledger) => {
                let [block_0, block_1] = &mut ledger.blocks;
                (Some(block_0), Some(block_1))
            }
            None => (None, None),
        };
        let (particles_0, particles_1) = self.particles.split_at_mut(middle);
        let (body_states_0, body_states_1) = self.body_states.split_at_mut(middle);
        let (reference_0, reference_1) = reference.split_at(middle);
        let (near_0, near_1) = self.near_walls.split_at(middle);
        let (far_0, far_1) = self.scratch.far.split_at_mut(middle);
        let mut walls_0: [&mut [WallHistory<B>]; MAX_INLINE_WALLS] = Default::default();
        let mut walls_1: [&mut [WallHistory<B>]; MAX_INLINE_WALLS] = Default::default();
        for (w, histories) in self.wall_histories.iter_mut().enumerate() {
            let (h0, h1) = histories.split_at_mut(middle);
            (walls_0[w], walls_1[w]) = (h0, h1);
        }
        let shared = Shared {
            model: &self.model,
            constants,
            joining_pairs,
            domain: self.domain,
            stage_start_time: self.stage_start_time,
            stage_steps: self.stage_steps,
            step: self.step,
            max_steps,
            close_first,
            later_starts,
            barrier: CacheLine(SpinBarrier::new()),
            halos: halos.map(|pair| pair.map(CacheLine)),
        };
        let side_0 = Side {
            me: 0,
            particles: particles_0,
            body_states: body_states_0,
            offset: 0,
            reference: reference_0,
            near_walls: near_0,
            wall_histories: walls_0,
            block_pairs: block_pairs_0,
            pair_base: 0,
            block_histories: block_histories_0,
            far: far_0,
            joining_histories,
            joining_own: &tables.own[0],
            boundary: &tables.boundary[0],
            partner_slots: &tables.slot[1],
            partner_radii: &tables.radius[1],
            partner_ids: &tables.id[1],
            book: book_0,
            ledger: ledger_0,
        };
        let side_1 = Side {
            me: 1,
            particles: particles_1,
            body_states: body_states_1,
            offset: middle,
            reference: reference_1,
            near_walls: near_1,
            wall_histories: walls_1,
            block_pairs: block_pairs_1,
            pair_base: segments.first_block_end,
            block_histories: block_histories_1,
            far: far_1,
            joining_histories: &mut self.scratch.joining_copy,
            joining_own: &tables.own[1],
            boundary: &tables.boundary[1],
            partner_slots: &tables.slot[0],
            partner_radii: &tables.radius[0],
            partner_ids: &tables.id[0],
            book: book_1,
            ledger: ledger_1,
        };
        let ((other, post_1), ((fused, end), post_0)) =
            pool.join(|| run_side::<M, I, B, LEDGER>(&shared, side_1), || run_side::<M, I, B, LEDGER>(&shared, side_0));
        debug_assert_eq!(other, (fused, end), "the two sides disagree on how the chunk ended");
        if end == ChunkEnd::Rebuild {
            // The build follows at once: keep the pool's thread spinning through it.
            pool.keep_warm();
        }
        self.scratch.halos = shared.halos.map(|pair| pair.map(|h| h.0));
        self.scratch.joining = tables;

        self.step += fused;
        self.stage_steps += fused;
        let walls = post_0.fused.then(post_1.fused);
        self.scratch.escaped = walls.escaped;
        if end == ChunkEnd::Escaped {
            return (fused, end, [post_0.walls[0], post_1.walls[1]]);
        }
        self.statistics = walls.stats;
        self.scratch.worst_wall = walls.worst_wall;
        self.scratch.worst_pair = None;
        // The pair groups in the order of one thread's list: first block, second, joining.
        for tally in [post_0.block, post_1.block, post_0.joining] {
            self.merge_pairs(tally);
        }
        (fused, end, [post_0.walls[0], post_1.walls[1]])
    }
}

/// One side's loop through a chunk: the fused passes run and how the chunk ended (both sides
/// return the same), and the side's post of its last step.
fn run_side<M: ContactModel, I: Integrator, W: Boundary, const LEDGER: bool>(
    shared: &Shared<'_, M, I, W>,
    mut side: Side<'_, M::History, I::BodyState, WallHistory<W>>,
) -> ((u64, ChunkEnd), Post) {
    let _guard = AbandonOnPanic(&shared.barrier.0);
    let (me, other) = (side.me, 1 - side.me);
    let walls = shared.constants.walls;
    let mut fused = 0u64;
    let mut wall_states = [WallState::at_rest(0.0); MAX_INLINE_WALLS];
    let mut round = 0usize;
    let events = PairEvents {
        step: 0,
        time: 0.0,
        gravity: shared.constants.gravity,
        step_dt: shared.constants.dt,
        observing: false,
        wants_forces: false,
    };
    loop {
        let halos = &shared.halos[round % 2];
        round += 1;
        // The wavefront of step `step + fused + 1` over this block, set up as
        // `Simulation::wavefront_step` sets it up.
        let clock = StepClock {
            stage_start_time: shared.stage_start_time,
            stage_steps: shared.stage_steps + fused,
            step: shared.step + fused,
        };
        let close_previous = fused > 0 || shared.close_first;
        let pass = FusedPass::for_step(shared.constants, clock, close_previous, &mut wall_states);
        let mut block = PairTally::default();
        let mut sums = PassBooks::default();
        let offset = side.offset;
        let wave = WaveBlock {
            particles: &mut *side.particles,
            body_states: &mut *side.body_states,
            reference: side.reference,
            near_walls: side.near_walls,
            wall_histories: &mut side.wall_histories[..walls.len()],
            far: &mut *side.far,
            offset,
            pairs: side.block_pairs,
            histories: &mut *side.block_histories,
            pair_base: side.pair_base,
            later_starts: shared.later_starts,
            // Every particle of this side is in its ledger block `me`.
            ledger: PassLedger { book: side.book.reborrow(), sums: &mut sums },
        };
        let outcome =
            pass.wave::<NoObserver, LEDGER>(wave, shared.model, shared.domain, &events, &mut NoObserver, &mut block);

        fill_halo(&halos[me], side.boundary, side.particles, side.far);
        fused += 1;
        // The post is read only at the end of the chunk; what both sides need now is in the
        // flags.
        let mut post = Post { fused: outcome.shifted(offset), block, joining: PairTally::default(), walls: sums };
        let mut flags = 0;
        if outcome.escaped.is_some() {
            flags |= Flags::ESCAPED;
        }
        if outcome.beyond_half_skin {
            flags |= Flags::FAR;
        }
        if outcome.stats.max_overlap_fraction.max(block.max_fraction) > MAX_OVERLAP_FRACTION {
            flags |= Flags::OVERLAP;
        }
        let both = shared.barrier.wait(flags);
        if both & Flags::ESCAPED != 0 {
            return ((fused, ChunkEnd::Escaped), post);
        }
        let any_far = both & Flags::FAR != 0;
        let joining = joining_pairs::<M, I::BodyState, WallHistory<W>, LEDGER>(
            shared.model,
            &shared.domain,
            &mut side,
            shared.joining_pairs,
            &halos[other],
            any_far,
            shared.constants.dt,
        );
        if me == 0 {
            post.joining = joining;
        }
        if any_far {
            return ((fused, ChunkEnd::Rebuild), post);
        }
        if LEDGER && let Some(books) = &mut side.ledger {
            // The step's forces on this block are complete: book its marked particles (the
            // caller does it after a build instead, above).
            let (integrator, dt) = (shared.constants.integrator, shared.constants.dt);
            let gravity = shared.constants.gravity;
            book_touched(integrator, side.particles, side.body_states, gravity, dt, &mut side.book, &mut sums);
            books.close_step(&sums[me], dt);
        }
        if both & Flags::OVERLAP != 0 || joining.max_fraction > MAX_OVERLAP_FRACTION {
            return ((fused, ChunkEnd::Overlap), post);
        }
        if fused == shared.max_steps {
            return ((fused, ChunkEnd::Done), post);
        }
    }
}

/// Copies this side's boundary particles (`boundary`: their indices in `particles`, by
/// increasing index) into its halo, each once and in memory order. On the bed of the paper
/// (N = 6400: about 150 joining pairs, 130–137 boundary particles a side) this took 0.6–0.7 µs
/// per step against 1.0–1.1 µs for a copy per joining pair in pair order (the halo's lines,
/// read by the other core, must each be taken back from it before they are written).
fn fill_halo(halo: &Halo, boundary: &[u32], particles: &[Particle], far: &[u8]) {
    for ((position, motion), &k) in halo.positions.iter().zip(&halo.motions).zip(boundary) {
        let p = &particles[k as usize];
        position.store(&p.position);
        motion.velocity.store(&p.velocity);
        motion.angular_velocity.store(&p.angular_velocity);
        motion.inverse_mass.store(p.inverse_mass.to_bits(), Ordering::Relaxed);
        motion.far.store(far[k as usize] != 0, Ordering::Relaxed);
    }
}

/// The pairs joining the blocks, seen from `side`: the partner comes from the other side's
/// `halo`; only this side's particle receives its share.
fn joining_pairs<M: ContactModel, B, WH, const LEDGER: bool>(
    model: &M,
    domain: &PeriodicBox,
    side: &mut Side<'_, M::History, B, WH>,
    pairs: &[Pair],
    halo: &Halo,
    any_far: bool,
    dt: f64,
) -> PairTally {
    let mut tally = PairTally::default();
    let offset = side.offset;
    // The partners' lines come from the other core: ask for all of them at once (independent
    // loads, so their misses overlap), before the loop's dependent work.
    for position in &halo.positions {
        std::hint::black_box(position.0[0].load(Ordering::Relaxed));
    }
    let entries = pairs.iter().zip(side.joining_histories.iter_mut()).zip(side.joining_own).zip(side.partner_slots);
    for (((&pair, history), &own_index), &slot) in entries {
        let (own_index, slot) = (own_index as usize, slot as usize);
        // As in one thread's step: pairs of a particle beyond half the skin wait for the build.
        if any_far && (side.far[own_index] != 0 || halo.motions[slot].far.load(Ordering::Relaxed)) {
            continue;
        }
        let (partner_position, partner_radius) = (halo.positions[slot].load(), side.partner_radii[slot]);
        let own_particle = &side.particles[own_index];
        // A cheap test first, on the partner's position alone (most joining pairs are apart):
        // the contact test of `pair_contact` on own − partner. When this side holds `j` that
        // is exactly −(x_j − x_i) (IEEE subtraction and the minimum image are odd), and the
        // sum of the radii commutes, so the verdict is one thread's, bit for bit.
        let apart = domain.separation(&partner_position, &own_particle.position);
        let reach = own_particle.radius + partner_radius;
        if apart.norm_squared() >= reach * reach {
            reset_if_loaded(model, history);
            continue;
        }
        let partner = halo.particle(slot, partner_radius, side.partner_ids[slot]);
        let i_is_own = pair.i as usize == own_index + offset;
        let (pi, pj) = if i_is_own { (own_particle, &partner) } else { (&partner, own_particle) };
        let separation = domain.separation(&pi.position, &pj.position);
        // Both sides tally (alike): each decides from it whether the chunk ends.
        let outcome =
            pair_kernel(model, pi, pj, &separation, pair, history, dt, HistoryUpdate::Advance, false, &mut tally);
        if let PairOutcome::Contact { loads, force, .. } = outcome {
            let p = &mut side.particles[own_index];
            if i_is_own {
                p.force += loads.force_on_i;
                p.torque += loads.torque_on_i;
            } else {
                p.force -= loads.force_on_i;
                p.torque += loads.torque_on_j;
            }
            if LEDGER {
                side.book.add(own_index, if i_is_own { force.tangential } else { -force.tangential });
            }
        }
    }
    tally
}
