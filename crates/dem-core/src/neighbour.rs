//! Neighbour search: a cell list feeding a Verlet pair list with a skin, and the contact
//! history stored alongside the pairs.
//!
//! * The pair list holds every pair closer than `R_i + R_j + skin` at the last build. It is
//!   rebuilt only when some particle has moved more than half the skin since then, so no
//!   contact can be missed in between.
//! * The grid is one of *columns*: cells of the `x`–`y` plane at least one cutoff wide
//!   (where the box is), unbounded in `z`, each holding its particles sorted by height. A
//!   particle's candidates in a neighbouring column are the run of that column within one
//!   cutoff of its height, found by a cursor that only advances (particles of a column come by
//!   height). Memory and time so do not grow with the height of the box (a lone particle near
//!   a lid at 1000 d costs nothing), and the search visits 9 columns per particle (fewer at
//!   the ends of a walled axis, where the grid does not wrap), not 27 cells most of which are
//!   empty in a fluidised bed (in a 3-d grid with cells of one cutoff the bed of the paper
//!   has about eight cells per particle; at N = 6400 the 3-d search took about 0.7 ms per
//!   build on two threads).
//! * The history of pair `k` lives in `histories[k]`, contiguous with the pairs, so the force
//!   loop reads it in order. At a rebuild the histories of the pairs in contact are carried
//!   over by a sorted merge on the key `(smaller id, larger id)`; each pair is
//!   stored with the smaller global id first, so the sign of a tangential spring never
//!   depends on the particles' order in memory.

use crate::Vec3;
use crate::domain::PeriodicBox;
use crate::particle::Particle;
use crate::pool::{CacheLine, StepPool};

/// One entry of the pair list: indices of the two particles in the particle array, the one
/// with the smaller global id first.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Pair {
    /// Index of body i (smaller global id).
    pub i: u32,
    /// Index of body j (larger global id).
    pub j: u32,
}

/// Where the pairs of each particle block lie in the pair list.
///
/// The particles are split into two blocks by memory index, `[0, middle)` and
/// `[middle, n)` with `middle = n/2` whatever the thread count. The pair list holds first the
/// pairs within the first block, then those within the second, then those that join the
/// blocks. Forces are summed in that order with one thread or two (two threads do the first
/// two groups at once, then the third), so a run is bit-identical for either count.
///
/// Within each block the pairs are sorted by their *later member* (the larger particle
/// index), so that the step can evaluate each pair right after the particle pass has moved
/// its later member, while both records are still in cache
/// ([`NeighbourList::later_member_starts`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PairSegments {
    /// Pairs `[0, first_block_end)` join particles of the first block.
    pub first_block_end: usize,
    /// Pairs `[first_block_end, second_block_end)` join particles of the second block; the
    /// rest join one of each.
    pub second_block_end: usize,
    /// First index of the second block.
    pub middle: usize,
}

/// The block boundary for `n` particles: `n/2` (see [`PairSegments`]).
pub fn block_boundary(n: usize) -> usize {
    n / 2
}

/// Where the second half of a build's pair search runs.
pub(crate) enum SearchSplit<'a> {
    /// After the first, on the calling thread.
    Serial,
    /// On the stepping pool's thread, at once; with `keep_warm` that thread then spins for
    /// the job that follows the build ([`StepPool::keep_warm`]).
    Step {
        /// The pool.
        pool: &'a StepPool,
        /// Keep its thread spinning after the search.
        keep_warm: bool,
    },
}

/// What the caller measured of the particles ahead of a build, in its own pass over the
/// records ([`NeighbourList::columns_ahead`], [`NeighbourList::rebuild_split`]): one pass
/// fewer over 152-byte records per build, and in a two-thread run each thread reads only its
/// own block (the records the other core has just moved would otherwise cross between the
/// cores' caches).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Ahead {
    /// The largest particle radius (length).
    pub max_radius: f64,
    /// The largest radius the columns in the buffer of [`NeighbourList::columns_ahead`] were
    /// computed for, if they were: they serve the build if it is `max_radius`.
    pub columns_for: Option<f64>,
}

impl SearchSplit<'_> {
    /// Runs `second` and `first`, at once where the split has a second thread (`second` on
    /// it), and returns when both are done; `Serial` runs `first` then `second`.
    fn both(&self, second: impl FnOnce() + Send, first: impl FnOnce() + Send) {
        match self {
            SearchSplit::Serial => {
                first();
                second();
            }
            SearchSplit::Step { pool, keep_warm } => {
                pool.join(second, first);
                if *keep_warm {
                    pool.keep_warm();
                }
            }
        }
    }
}

/// A particle's copy in cell order, for the pair search.
#[derive(Clone, Copy, Debug, Default)]
struct BinnedSphere {
    position: Vec3,
    radius: f64,
    id: u64,
    index: u32,
}

/// The pair search of one build over a range of the cell order.
struct Search<'a> {
    grid: &'a CellGrid,
    shape: GridShape,
    domain: &'a PeriodicBox,
    skin: f64,
    /// The height difference beyond which no pair can be listed: the cutoff (largest diameter
    /// plus skin), widened by a relative 1e-9 so that rounding in the window never drops a
    /// pair the distance test would keep.
    window: f64,
    middle: usize,
}

impl Search<'_> {
    /// Finds the pairs whose earlier member in cell order lies in `slots`, into the three
    /// groups of [`PairSegments`] (cleared first), in the order found.
    fn run(&self, slots: std::ops::Range<usize>, out: &mut [Vec<Pair>; 3]) {
        let (grid, shape) = (self.grid, &self.shape);
        let [first_block, second_block, joining] = out;
        for v in [&mut *first_block, &mut *second_block, &mut *joining] {
            v.clear();
        }
        let binned = &grid.binned;
        // The neighbouring columns of the column in progress: for each, the end of its run and
        // a cursor at its first particle above the lower edge of the current particle's height
        // window.
        // Particles of one column come by increasing height, so the cursors only advance.
        let (mut current, mut stencil) = (usize::MAX, 0);
        let (mut cursors, mut ends) = ([0usize; 9], [0usize; 9]);
        for (slot, a) in binned.iter().enumerate().take(slots.end).skip(slots.start) {
            let (ix, iy) = shape.column(&a.position);
            let own = shape.index(ix, iy);
            if own != current {
                current = own;
                stencil = 0;
                let (columns_x, count_x) = adjacent(ix, shape.nx, shape.periodic_x);
                let (columns_y, count_y) = adjacent(iy, shape.ny, shape.periodic_y);
                for &cy in &columns_y[..count_y] {
                    for &cx in &columns_x[..count_x] {
                        let c = shape.index(cx, cy);
                        cursors[stencil] = grid.column_start[c] as usize;
                        ends[stencil] = grid.column_start[c + 1] as usize;
                        stencil += 1;
                    }
                }
            }
            let (below, above) = (a.position.z - self.window, a.position.z + self.window);
            for (cursor, &end) in cursors.iter_mut().zip(&ends).take(stencil) {
                // Each unordered pair once: from the particle earlier in cell order (a column
                // wholly before `a` is skipped by this test alone).
                if end <= slot + 1 {
                    continue;
                }
                while *cursor < end && binned[*cursor].position.z <= below {
                    *cursor += 1;
                }
                for b in &binned[(*cursor).max(slot + 1)..end] {
                    if b.position.z >= above {
                        break;
                    }
                    let reach = a.radius + b.radius + self.skin;
                    if self.domain.separation(&a.position, &b.position).norm_squared() < reach * reach {
                        let (ka, kb) = (a.index as usize, b.index as usize);
                        let (i, j) = if a.id < b.id { (ka, kb) } else { (kb, ka) };
                        let pair = Pair { i: i as u32, j: j as u32 };
                        match (i < self.middle, j < self.middle) {
                            (true, true) => first_block.push(pair),
                            (false, false) => second_block.push(pair),
                            _ => joining.push(pair),
                        }
                    }
                }
            }
        }
    }
}

/// Reusable grid buffers (no allocation after the first builds).
#[derive(Clone, Debug, Default)]
struct CellGrid {
    /// The particles in cell order: by column, then by height.
    binned: Vec<BinnedSphere>,
    /// Column of each particle.
    column_of: Vec<u32>,
    /// Start of each column in `binned` and `order`; one extra entry at the end.
    column_start: Vec<u32>,
    /// Particle indices in cell order.
    order: Vec<u32>,
}

/// Geometry of the columns chosen at one build.
#[derive(Clone, Copy, Debug)]
pub(crate) struct GridShape {
    nx: usize,
    ny: usize,
    inv_cx: f64,
    inv_cy: f64,
    /// Whether the columns wrap along `x` (the box is periodic there).
    periodic_x: bool,
    /// Whether the columns wrap along `y`.
    periodic_y: bool,
}

impl GridShape {
    /// The columns for a box and a neighbour cutoff (length): as many as fit, each at least
    /// one cutoff wide (one column narrower than the cutoff along a walled side shorter than
    /// it).
    fn new(domain: &PeriodicBox, cutoff: f64) -> Self {
        let nx = ((domain.lx / cutoff) as usize).max(1);
        let ny = ((domain.ly / cutoff) as usize).max(1);
        GridShape {
            nx,
            ny,
            inv_cx: nx as f64 / domain.lx,
            inv_cy: ny as f64 / domain.ly,
            periodic_x: domain.periodic_x(),
            periodic_y: domain.periodic_y(),
        }
    }

    /// The column of a position wrapped into the box. A coordinate outside `[0, l)` (on a
    /// walled axis, where nothing wraps it) falls in the end column on its side: the
    /// float-to-integer cast saturates (a negative or NaN value gives 0) and the `min` caps
    /// the rest. Clamping keeps neighbouring columns neighbours (columns at least one cutoff
    /// wide, a pair within the cutoff lies in the same or adjacent columns), so the search
    /// still finds all pairs of such a particle.
    #[inline]
    pub(crate) fn column_of(&self, p: &Vec3) -> u32 {
        let (ix, iy) = self.column(p);
        self.index(ix, iy) as u32
    }

    #[inline]
    fn column(&self, p: &Vec3) -> (usize, usize) {
        let ix = ((p.x * self.inv_cx) as usize).min(self.nx - 1);
        let iy = ((p.y * self.inv_cy) as usize).min(self.ny - 1);
        (ix, iy)
    }

    /// Columns are numbered along `x`, then `y`, and hold their particles by height: sorted
    /// in this order, particles in neighbouring columns lie a few records apart in memory,
    /// and those in neighbouring rows one row of columns apart (about 110 kB at N = 102400),
    /// which stays in a core's L2 while the pair loop sweeps the bed.
    #[inline]
    fn index(&self, ix: usize, iy: usize) -> usize {
        iy * self.nx + ix
    }
}

/// The columns adjacent to column `i` of `n` along one axis, `i` included, in the order the
/// search visits them, and how many there are: on a periodic axis `i − 1, i, i + 1` modulo `n`
/// (distinct: fewer when `n < 3`); on a walled axis those of them within `0..n`, the two end
/// columns not adjacent.
#[inline]
fn adjacent(i: usize, n: usize, periodic: bool) -> ([usize; 3], usize) {
    let mut out = [0; 3];
    let mut count = 0;
    if periodic {
        for &offset in offsets(n) {
            out[count] = wrap(i, offset, n);
            count += 1;
        }
    } else {
        for j in [i.wrapping_sub(1), i, i + 1] {
            if j < n {
                out[count] = j;
                count += 1;
            }
        }
    }
    (out, count)
}

/// Distinct neighbour offsets `{-1, 0, 1}` modulo `n` (fewer when `n < 3`).
fn offsets(n: usize) -> &'static [usize] {
    // Offsets are added modulo n, so −1 is n − 1; these slices are interpreted in `wrap`.
    match n {
        1 => &[0],
        2 => &[0, 1],
        _ => &[usize::MAX, 0, 1],
    }
}

/// `i + offset` modulo `n` for `i < n` and an offset of −1 (`usize::MAX`), 0 or 1, by
/// comparison: an integer division per neighbour cell made the rebuild several times slower.
#[inline]
fn wrap(i: usize, offset: usize, n: usize) -> usize {
    if offset == usize::MAX {
        if i == 0 { n - 1 } else { i - 1 }
    } else {
        let j = i + offset;
        if j >= n { j - n } else { j }
    }
}

/// Errors in neighbour-search set-up.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum NeighbourError {
    /// The box is too small along a periodic side for a unique nearest image.
    #[error(
        "box side {side} = {value} is too small: it must exceed twice the neighbour cutoff {cutoff} (largest diameter + skin)"
    )]
    BoxTooSmall {
        /// `lx` or `ly`.
        side: &'static str,
        /// The side length (length).
        value: f64,
        /// The cutoff (length).
        cutoff: f64,
    },
}

/// Verlet pair list with skin and per-pair contact history of type `H`.
#[derive(Clone, Debug)]
pub struct NeighbourList<H> {
    /// Pairs closer than `R_i + R_j + skin` at the last build.
    pub pairs: Vec<Pair>,
    /// Contact history of each pair, aligned with `pairs`.
    pub histories: Vec<H>,
    skin: f64,
    grid: CellGrid,
    reference_positions: Vec<Vec3>,
    /// The loaded histories of the last list keyed by ids (sorted).
    carried: Vec<((u64, u64), H)>,
    /// The particles' ids at the last build, by index (empty after a restore).
    ids: Vec<u64>,
    /// The largest particle radius at the last build (length), if any.
    last_max_radius: Option<f64>,
    /// True after [`NeighbourList::detach`]: `carried` already holds the histories.
    detached: bool,
    builds: u64,
    segments: PairSegments,
    /// `later_starts[k]`: the first pair within a block whose later member has index `≥ k`
    /// (`n + 1` entries; see [`NeighbourList::later_member_starts`]).
    later_starts: Vec<u32>,
    /// Scratch: the three groups of pairs found from each half of the cell order (each half
    /// on cache lines of its own: two threads push into them at once).
    scratch: [CacheLine<[Vec<Pair>; 3]>; 2],
}

impl<H: Copy + Default + PartialEq> NeighbourList<H> {
    /// An empty list with Verlet skin `skin` (length).
    pub fn new(skin: f64) -> Self {
        Self {
            pairs: Vec::new(),
            histories: Vec::new(),
            skin,
            grid: CellGrid::default(),
            reference_positions: Vec::new(),
            carried: Vec::new(),
            ids: Vec::new(),
            last_max_radius: None,
            detached: false,
            builds: 0,
            segments: PairSegments::default(),
            later_starts: Vec::new(),
            scratch: Default::default(),
        }
    }

    /// Verlet skin (length).
    pub fn skin(&self) -> f64 {
        self.skin
    }

    /// Number of builds so far.
    pub fn builds(&self) -> u64 {
        self.builds
    }

    /// Checks that the box admits the cutoff for particles of largest radius `max_radius`:
    /// each periodic side must exceed twice the cutoff, so that a particle lies within the
    /// cutoff of at most one image of another (the minimum image is then the only one a pair
    /// can be listed by, and a pair is listed once). A walled side has no images and needs no
    /// such margin: its columns do not wrap, and any side length works (one column if it is
    /// shorter than the cutoff); that it be positive is the caller's check.
    pub fn check_box(&self, domain: &PeriodicBox, max_radius: f64) -> Result<(), NeighbourError> {
        let cutoff = 2.0 * max_radius + self.skin;
        for (side, value, periodic) in [("lx", domain.lx, domain.periodic_x()), ("ly", domain.ly, domain.periodic_y())]
        {
            if periodic && value <= 2.0 * cutoff {
                return Err(NeighbourError::BoxTooSmall { side, value, cutoff });
            }
        }
        Ok(())
    }

    /// The squared displacement since the last build beyond which a particle may have come
    /// within contact of another unseen, so that the list must be rebuilt: `skin²/4`
    /// (length²). `d² > skin²/4` is `4 d² > skin²` exactly (powers of two).
    pub fn rebuild_threshold_squared(&self) -> f64 {
        0.25 * self.skin * self.skin
    }

    /// Reference positions of the last build, aligned with the particle array.
    pub fn reference_positions(&self) -> &[Vec3] {
        &self.reference_positions
    }

    /// Rebuilds the list for `particles`, whose `x`, `y` must already be wrapped into
    /// `domain` along its periodic axes and lie in `[0, l)` along its walled ones (one outside
    /// a walled side is counted in the end column on its side: the pairs stay right, nothing
    /// panics, and reporting it is the caller's). Histories of pairs that were in contact are
    /// carried over by global id.
    ///
    /// The particles are first copied in cell order (by column, then height) into a compact
    /// array (position, radius, id, index: 48 bytes), so the search of the 9 neighbouring
    /// columns reads contiguous memory instead of one scattered 152-byte record per candidate.
    /// The pairs come out grouped into the three [`PairSegments`] of the two particle blocks:
    /// the pairs within each block sorted by later member (stably, in the order found), the
    /// joining pairs in the order found.
    pub fn rebuild(&mut self, particles: &[Particle], domain: &PeriodicBox)
    where
        H: Send + Sync,
    {
        self.rebuild_split(particles, domain, SearchSplit::Serial, None);
    }

    /// The columns of the particles if the coming build has the largest radius of the last
    /// one: that radius, the column shape for it, and the buffer of `n` column indices to
    /// fill (`buffer[k]` = `shape.column_of(&particles[k].position)` of the wrapped position),
    /// then passed as [`Ahead::columns_for`] to [`Self::rebuild_split`]. `None` before the
    /// first build.
    pub(crate) fn columns_ahead(&mut self, domain: &PeriodicBox, n: usize) -> Option<(f64, GridShape, &mut [u32])> {
        let max_radius = self.last_max_radius?;
        let shape = GridShape::new(domain, 2.0 * max_radius + self.skin);
        self.grid.column_of.clear();
        self.grid.column_of.resize(n, 0);
        Some((max_radius, shape, &mut self.grid.column_of))
    }

    /// [`Self::rebuild`] with the two halves of the work run as `split` says: with a second
    /// thread each takes half of the copying into cell order, of the pair search (a half of
    /// the cell order) and of the sorting of the pairs and their histories (a particle
    /// block's); the list is the same either way, each half's pairs going to its own groups,
    /// joined in cell order. `ahead`: what the caller measured ahead of the build (the
    /// particles must be as they were then, and the column buffer untouched since: no
    /// [`Self::spatial_order`] in between).
    pub(crate) fn rebuild_split(
        &mut self,
        particles: &[Particle],
        domain: &PeriodicBox,
        split: SearchSplit<'_>,
        ahead: Option<Ahead>,
    ) where
        H: Send + Sync,
    {
        if !self.detached {
            self.collect_carried(particles);
        }
        self.detached = false;
        self.pairs.clear();
        self.histories.clear();
        self.reference_positions.clear();
        self.builds += 1;
        if particles.is_empty() {
            self.segments = PairSegments::default();
            self.later_starts.clear();
            return;
        }
        let max_radius = match ahead {
            Some(ahead) => ahead.max_radius,
            None => max_radius(particles),
        };
        self.last_max_radius = Some(max_radius);
        let columns_known = ahead.is_some_and(|a| a.columns_for == Some(max_radius));
        let cutoff = 2.0 * max_radius + self.skin;
        let shape = self.bin(particles, domain, cutoff, columns_known, &split);
        let n = particles.len();
        let middle = block_boundary(n);
        let window = cutoff * (1.0 + 1e-9);
        let search = Search { grid: &self.grid, shape, domain, skin: self.skin, window, middle };
        let [first, second] = &mut self.scratch;
        // Each thread records the ids and reference positions of one particle block (the
        // records it has just moved, in its own cache), then searches one half of the cell
        // order.
        self.reference_positions.resize(n, Vec3::zeros());
        self.ids.resize(n, 0);
        let (references_0, references_1) = self.reference_positions.split_at_mut(middle);
        let (ids_0, ids_1) = self.ids.split_at_mut(middle);
        let (particles_0, particles_1) = particles.split_at(middle);
        split.both(
            || {
                record_build(particles_1, references_1, ids_1);
                search.run(n / 2..n, second);
            },
            || {
                record_build(particles_0, references_0, ids_0);
                search.run(0..n / 2, first);
            },
        );
        let (block_0, block_1) = (first[0].len() + second[0].len(), first[1].len() + second[1].len());
        self.segments = PairSegments { first_block_end: block_0, second_block_end: block_0 + block_1, middle };
        // The within-block pairs by later member (stably), then the joining pairs, with their
        // histories: a block's pairs on each thread (the first block's later members are
        // below `middle`, the second's at or above it).
        let total = block_0 + block_1 + first[2].len() + second[2].len();
        self.pairs.resize(total, Pair { i: 0, j: 0 });
        self.histories.resize(total, H::default());
        self.later_starts.resize(n + 1, 0);
        let (pairs_0, pairs_rest) = self.pairs.split_at_mut(block_0);
        let (histories_0, histories_rest) = self.histories.split_at_mut(block_0);
        let (starts_0, starts_1) = self.later_starts.split_at_mut(middle);
        let (ids, carried) = (&self.ids[..], &self.carried[..]);
        let (first, second) = (&*first, &*second);
        split.both(
            || {
                let within = first[1].iter().chain(&second[1]).copied();
                let later = |p: &Pair| later_member(p) - middle;
                let (pairs_1, joining) = pairs_rest.split_at_mut(block_1);
                counting_sort(within, later, &mut starts_1[..n - middle], block_0 as u32, |slot, p| pairs_1[slot] = p);
                starts_1[n - middle] = (block_0 + block_1) as u32;
                for (slot, p) in joining.iter_mut().zip(first[2].iter().chain(&second[2])) {
                    *slot = *p;
                }
                attach_histories(pairs_rest, histories_rest, ids, carried);
            },
            || {
                let within = first[0].iter().chain(&second[0]).copied();
                counting_sort(within, later_member, starts_0, 0, |slot, p| pairs_0[slot] = p);
                attach_histories(pairs_0, histories_0, ids, carried);
            },
        );
    }

    /// The pairs, their histories (mutable), the reference positions and the later-member
    /// starts, borrowed together.
    pub(crate) fn parts_mut(&mut self) -> (&[Pair], &mut [H], &[Vec3], &[u32]) {
        (&self.pairs, &mut self.histories, &self.reference_positions, &self.later_starts)
    }

    /// Where the pairs within a block lie by later member: the pairs of either block whose
    /// larger particle index is `k` are `pairs[starts[k]..starts[k + 1]]` (`n + 1` entries,
    /// `starts[n]` = the end of the second block's pairs; empty for an empty list). A pass over
    /// particles `[a, b)` can so be followed by the pairs `starts[a]..starts[b]`, all of whose
    /// members it has just moved.
    pub fn later_member_starts(&self) -> &[u32] {
        &self.later_starts
    }

    /// The pair list's grouping by particle block (see [`PairSegments`]).
    pub fn segments(&self) -> PairSegments {
        self.segments
    }

    /// Histories that differ from the default, keyed by the ids of their pairs at the last
    /// build (`ids`; the particles' own ids if unknown, after a restore) and sorted. The ids
    /// of the last build, not the records' ids now: a history follows its particles even if
    /// the records were re-ordered by hand (`Simulation::particles_mut`) since.
    fn collect_carried(&mut self, particles: &[Particle]) {
        self.carried.clear();
        let known = self.ids.len() == particles.len();
        let id = |k: u32| if known { self.ids[k as usize] } else { particles[k as usize].id };
        for (pair, history) in self.pairs.iter().zip(&self.histories) {
            if *history != H::default() {
                self.carried.push(((id(pair.i), id(pair.j)), *history));
            }
        }
        self.carried.sort_unstable_by_key(|entry| entry.0);
    }

    /// Forgets the particle indices of the current pairs (before a re-ordering), keeping
    /// their histories keyed by global ids: those of the last build, or of `particles` (the
    /// order before the re-ordering) if the list does not know them (after a restore without
    /// [`Self::set_ids`]). The next [`rebuild`](Self::rebuild) restores them.
    pub fn detach(&mut self, particles: &[Particle]) {
        self.collect_carried(particles);
        self.pairs.clear();
        self.histories.clear();
        self.reference_positions.clear();
        self.segments = PairSegments::default();
        self.later_starts.clear();
        self.detached = true;
    }

    /// Sorts `particles` into cell order: a counting sort by column (stable: by index within
    /// a column), their compact copies gathered into `binned` in that order, then each
    /// column's run sorted by height (insertion sort, stable: a column holds a few particles,
    /// and after a spatial sort nearly in order already); `order` follows `binned`.
    ///
    /// With `columns_known` the column of each particle is already in `column_of` (for this
    /// cutoff: [`Self::columns_ahead`]).
    ///
    /// The copies are gathered and sorted by height on the two threads of `split` (each the
    /// columns of about half the particles: after a spatial sort mostly its own block's
    /// records, in its own cache).
    fn bin(
        &mut self,
        particles: &[Particle],
        domain: &PeriodicBox,
        cutoff: f64,
        columns_known: bool,
        split: &SearchSplit<'_>,
    ) -> GridShape {
        let shape = GridShape::new(domain, cutoff);
        let columns = shape.nx * shape.ny;
        let grid = &mut self.grid;
        if !columns_known || grid.column_of.len() != particles.len() {
            grid.column_of.clear();
            grid.column_of.extend(particles.iter().map(|p| shape.column_of(&p.position)));
        }
        grid.order.clear();
        grid.order.resize(particles.len(), 0);
        let (order, by_index) = (&mut grid.order, grid.column_of.iter().copied().enumerate());
        grid.column_start.resize(columns + 1, 0);
        counting_sort(
            by_index,
            |&(_, c)| c as usize,
            &mut grid.column_start[..columns],
            0,
            |slot, (p, _)| {
                order[slot] = p as u32;
            },
        );
        let n = particles.len();
        grid.column_start[columns] = n as u32;
        grid.binned.resize(n, BinnedSphere::default());
        // The first column that starts in the second half of the cell order.
        let split_column = grid.column_start.partition_point(|&start| (start as usize) < n / 2);
        let split_slot = grid.column_start[split_column] as usize;
        let (binned_0, binned_1) = grid.binned.split_at_mut(split_slot);
        let (order_0, order_1) = grid.order.split_at_mut(split_slot);
        let starts = &grid.column_start;
        split.both(
            || fill_columns(particles, &starts[split_column..], order_1, binned_1),
            || fill_columns(particles, &starts[..=split_column], order_0, binned_0),
        );
        shape
    }

    /// Replaces the list by a saved one (see [`crate::state`]): pairs in order, their histories,
    /// the reference positions of the build that made them and the build count. The cell grid
    /// is scratch, refilled at the next build.
    ///
    /// The pairs are grouped and sorted as a build leaves them (stably: a list saved from a
    /// build is unchanged): within-block pairs by later member, then the joining pairs.
    pub fn restore(&mut self, pairs: Vec<Pair>, histories: Vec<H>, reference_positions: Vec<Vec3>, builds: u64) {
        let n = reference_positions.len();
        let middle = block_boundary(n);
        let group = |p: &Pair| match ((p.i as usize) < middle, (p.j as usize) < middle) {
            (true, true) => 0,
            (false, false) => 1,
            _ => 2,
        };
        // Within-block pairs by later member (every first-block index is below every
        // second-block one), joining pairs after all of them.
        let key = |p: &Pair| if group(p) == 2 { n } else { later_member(p) };
        let mut entries: Vec<(Pair, H)> = pairs.into_iter().zip(histories).collect();
        entries.sort_by_key(|(p, _)| key(p));
        let first_block_end = entries.iter().filter(|(p, _)| group(p) == 0).count();
        let second_block_end = first_block_end + entries.iter().filter(|(p, _)| group(p) == 1).count();
        self.segments = PairSegments { first_block_end, second_block_end, middle };
        (self.pairs, self.histories) = entries.into_iter().unzip();
        // The starts of the (already sorted) within-block pairs: a counting sort that places
        // nothing.
        self.later_starts.clear();
        self.later_starts.resize(n + 1, 0);
        let within = self.pairs[..second_block_end].iter();
        counting_sort(within, |p| later_member(p), &mut self.later_starts[..n], 0, |_, _| {});
        self.later_starts[n] = second_block_end as u32;
        self.reference_positions = reference_positions;
        self.carried.clear();
        self.ids.clear();
        self.last_max_radius = None;
        self.detached = false;
        self.builds = builds;
    }

    /// Records the ids of `particles` as those of the particles the list was built for (after
    /// [`Self::restore`], whose saved pairs index them): the histories carried at the next
    /// build then follow these ids even if the records are re-ordered by hand before it.
    pub fn set_ids(&mut self, particles: &[Particle]) {
        self.ids.clear();
        self.ids.extend(particles.iter().map(|p| p.id));
    }

    /// Bins `particles` (positions wrapped into `domain`) into the cell grid without searching
    /// pairs, and returns their indices in cell order: a spatially sorted permutation. The
    /// pair list is untouched.
    pub fn spatial_order(&mut self, particles: &[Particle], domain: &PeriodicBox) -> &[u32] {
        if particles.is_empty() {
            self.grid.order.clear();
        } else {
            let cutoff = 2.0 * max_radius(particles) + self.skin;
            self.bin(particles, domain, cutoff, false, &SearchSplit::Serial);
        }
        &self.grid.order
    }
}

/// Sorts a column's run by height, equal heights by particle index (the order the run was
/// filled in, so the same order as a stable sort): by insertion for the few particles of a
/// column of a fluidised bed (after a spatial sort nearly in order already), by an unstable
/// sort on (height, index) for a long run, where insertion would be quadratic (a tall narrow
/// box, or a bed never re-sorted).
fn sort_by_height(run: &mut [BinnedSphere]) {
    if run.len() > 32 {
        // `+ 0.0` makes −0 equal to +0, as the insertion's `>` has them.
        run.sort_unstable_by(|a, b| (a.position.z + 0.0).total_cmp(&(b.position.z + 0.0)).then(a.index.cmp(&b.index)));
        return;
    }
    for k in 1..run.len() {
        let mut m = k;
        while m > 0 && run[m - 1].position.z > run[m].position.z {
            run.swap(m - 1, m);
            m -= 1;
        }
    }
}

/// The largest radius of `particles` (length; 0 for none).
pub(crate) fn max_radius(particles: &[Particle]) -> f64 {
    particles.iter().map(|p| p.radius).fold(0.0, f64::max)
}

/// The later member (larger particle index) of a pair.
fn later_member(p: &Pair) -> usize {
    p.i.max(p.j) as usize
}

/// A stable counting sort of `items` over `starts.len()` buckets (particles by column, pairs
/// by later member): calls `place(slot, item)` for each item in order, `slot` counted from 0,
/// and sets `starts[b]` to `base` + the slot at which bucket `b` begins (the end of the last
/// bucket, the item count, is the caller's to record). `items` is walked twice, to count and
/// to place.
fn counting_sort<T>(
    items: impl Iterator<Item = T> + Clone,
    bucket: impl Fn(&T) -> usize,
    starts: &mut [u32],
    base: u32,
    mut place: impl FnMut(usize, T),
) {
    starts.fill(0);
    for item in items.clone() {
        starts[bucket(&item)] += 1;
    }
    let mut sum = 0;
    for start in starts.iter_mut() {
        (*start, sum) = (sum, sum + *start);
    }
    // A cursor per bucket: `starts[b]` advanced past each placed item, so that afterwards it
    // holds the end of bucket b, the start of b + 1; then shifted back by one bucket.
    for item in items {
        let cursor = &mut starts[bucket(&item)];
        let slot = *cursor as usize;
        *cursor += 1;
        place(slot, item);
    }
    for b in (1..starts.len()).rev() {
        starts[b] = starts[b - 1] + base;
    }
    if let Some(start) = starts.first_mut() {
        *start = base;
    }
}

/// Fills the compact copies of a run of whole columns, whose starts (in cell order, and the
/// end of the last) are `starts`, from the particle indices `order` (by column), sorts each
/// column by height, and sets `order` to follow the copies.
fn fill_columns(particles: &[Particle], starts: &[u32], order: &mut [u32], binned: &mut [BinnedSphere]) {
    for (copy, &k) in binned.iter_mut().zip(order.iter()) {
        let p = &particles[k as usize];
        *copy = BinnedSphere { position: p.position, radius: p.radius, index: k, id: p.id };
    }
    let first = starts.first().copied().unwrap_or(0);
    for column in starts.windows(2) {
        sort_by_height(&mut binned[(column[0] - first) as usize..(column[1] - first) as usize]);
    }
    for (slot, copy) in order.iter_mut().zip(binned.iter()) {
        *slot = copy.index;
    }
}

/// Records the ids and positions of `particles` (at a build) in `ids` and `references`,
/// aligned with them.
fn record_build(particles: &[Particle], references: &mut [Vec3], ids: &mut [u64]) {
    for ((p, reference), id) in particles.iter().zip(references).zip(ids) {
        *reference = p.position;
        *id = p.id;
    }
}

/// Sets the history of each of `pairs` from `carried` (sorted by id keys) by the ids of its
/// particles (`ids`, by index: 51 kB at N = 6400, rather than two scattered records per pair),
/// the default where none was carried.
fn attach_histories<H: Copy + Default>(pairs: &[Pair], histories: &mut [H], ids: &[u64], carried: &[((u64, u64), H)]) {
    if carried.is_empty() {
        histories.fill(H::default());
        return;
    }
    for (pair, history) in pairs.iter().zip(histories) {
        let key = (ids[pair.i as usize], ids[pair.j as usize]);
        *history = match carried.binary_search_by(|(k, _)| k.cmp(&key)) {
            Ok(pos) => carried[pos].1,
            Err(_) => H::default(),
        };
    }
}

/// All pairs closer than `R_i + R_j + skin`, by testing every pair (by the minimum image along
/// the periodic axes of `domain`, the plain distance along its walled ones): the oracle for
/// tests. Returned as sorted `(smaller id, larger id)` keys.
pub fn brute_force_pairs(particles: &[Particle], domain: &PeriodicBox, skin: f64) -> Vec<(u64, u64)> {
    let mut out = Vec::new();
    for (a, pa) in particles.iter().enumerate() {
        for pb in &particles[a + 1..] {
            let reach = pa.radius + pb.radius + skin;
            if domain.separation_any(&pa.position, &pb.position).norm_squared() < reach * reach {
                out.push((pa.id.min(pb.id), pa.id.max(pb.id)));
            }
        }
    }
    out.sort_unstable();
    out
}
