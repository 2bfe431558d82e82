//! The event queue: an indexed binary min-heap with exactly one slot per body, holding that
//! body's earliest predicted event. A body's slot is overwritten in place (its key lowered or
//! raised, then sifted, `O(log N)`), so the heap never holds stale copies and never grows past
//! `N` entries.
//!
//! Keys order by time, then by a 64-bit tie word (event kind, then owner, then partner), so
//! events at equal times leave the queue in one fixed order whatever their insertion order.

/// An entry: the event's time and its tie word ([`tie`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Slot {
    /// Time of the event (time; `+∞`: the body has none).
    pub time: f64,
    /// Kind (2 bits), owner (31 bits), partner (31 bits), most significant first.
    pub tie: u64,
}

/// Largest body index and partner code the tie word can hold.
pub(crate) const MAX_INDEX: u32 = (1 << 31) - 1;

/// The tie word of an event of `kind` (0–3) owned by `owner` with `second` (each at most
/// [`MAX_INDEX`]): ordered by kind, then owner, then `second`.
#[inline]
pub(crate) fn tie(kind: u8, owner: u32, second: u32) -> u64 {
    ((kind as u64) << 62) | ((owner as u64) << 31) | second as u64
}

impl Slot {
    /// The owner of the event.
    #[inline]
    pub fn owner(&self) -> usize {
        ((self.tie >> 31) & MAX_INDEX as u64) as usize
    }

    /// The event's kind code (0–3).
    #[inline]
    pub fn kind(&self) -> u8 {
        (self.tie >> 62) as u8
    }

    /// The partner code (a body, a wall, a face).
    #[inline]
    pub fn second(&self) -> u32 {
        (self.tie & MAX_INDEX as u64) as u32
    }

    /// Earlier time first; at equal times the smaller tie word. Times are never NaN.
    #[inline]
    fn before(&self, other: &Slot) -> bool {
        self.time < other.time || (self.time == other.time && self.tie < other.tie)
    }
}

/// The heap of one slot per body: `O(log N)` per update whatever the distribution of event
/// times. The engine uses [`CalendarQueue`] (fewer instructions in the gas); this one is kept as
/// the alternative measured against it and as the tests' second implementation.
#[derive(Clone, Debug, Default)]
#[cfg_attr(not(test), allow(dead_code))]
pub(crate) struct EventQueue {
    /// The heap, in binary-heap order (a parent before its children).
    heap: Vec<Slot>,
    /// Where each body's slot is in `heap`.
    position: Vec<u32>,
}

#[cfg_attr(not(test), allow(dead_code))]
impl EventQueue {
    /// A queue of `n` bodies, none with an event (every slot at `+∞`).
    pub fn new(n: usize) -> Self {
        assert!(n <= MAX_INDEX as usize + 1, "at most 2^31 bodies");
        let heap = (0..n as u32).map(|b| Slot { time: f64::INFINITY, tie: tie(0, b, 0) }).collect();
        Self { heap, position: (0..n as u32).collect() }
    }

    /// The earliest event, if any body has one.
    #[inline]
    pub fn top(&mut self) -> Option<Slot> {
        self.heap.first().copied().filter(|s| s.time < f64::INFINITY)
    }

    /// Sets body `owner`'s event to `time` with `kind` and `second` (`time = +∞`: none).
    pub fn set(&mut self, owner: usize, time: f64, kind: u8, second: u32) {
        let slot = Slot { time, tie: tie(kind, owner as u32, second) };
        let at = self.position[owner] as usize;
        if slot.before(&self.heap[at]) {
            self.sift_up(at, slot);
        } else {
            self.sift_down(at, slot);
        }
    }

    /// Moves `slot` from the hole at `at` towards the root until its parent is before it.
    fn sift_up(&mut self, mut at: usize, slot: Slot) {
        while at > 0 {
            let parent = (at - 1) / 2;
            let p = self.heap[parent];
            if !slot.before(&p) {
                break;
            }
            self.heap[at] = p;
            self.position[p.owner()] = at as u32;
            at = parent;
        }
        self.heap[at] = slot;
        self.position[slot.owner()] = at as u32;
    }

    /// Moves `slot` from the hole at `at` towards the leaves until no child is before it.
    fn sift_down(&mut self, mut at: usize, slot: Slot) {
        let n = self.heap.len();
        loop {
            let left = 2 * at + 1;
            if left >= n {
                break;
            }
            let right = left + 1;
            let child = if right < n && self.heap[right].before(&self.heap[left]) { right } else { left };
            let c = self.heap[child];
            if !c.before(&slot) {
                break;
            }
            self.heap[at] = c;
            self.position[c.owner()] = at as u32;
            at = child;
        }
        self.heap[at] = slot;
        self.position[slot.owner()] = at as u32;
    }
}

/// The event queue as a calendar (Brown, Commun. ACM 31, 1220, 1988), one entry per body: the
/// time axis cut into days of width `width`, day `d` kept in bucket `d mod B`; the earliest
/// event is the least key among the current day's entries of the current bucket. Insertion and
/// removal are `O(1)`; a refill scans one bucket per entry it takes (a few entries when the
/// width is a few mean intervals between events, kept so from the measured event rate). It
/// returns the same events in the same order as [`EventQueue`]: the order of the keys.
///
/// Ahead of the buckets it keeps the earliest entries in order (the *front*, refilled a few at
/// a time), so that the caller can see the next events ([`CalendarQueue::upcoming`]) and ask
/// the memory for what they will read while it works on the current one. With prefetching on
/// ([`CalendarQueue::set_prefetching`]) an entry bound for a bucket waits a few events in a
/// short list before it is filed, its bucket asked for meanwhile: filing at once waited on two
/// misses in a row (the bucket's header, then its storage) at N = 10^5.
///
/// Where a year is longer than two blocks of [`BLOCK_SHIFT`] days, only the days of the current
/// block and the next have buckets of their own; an entry for a later block is appended to its
/// block's far bucket, and a block's far bucket is dealt out to the days' buckets when the
/// current day enters the block before it. Each body's next event is about `N` events away, so
/// at large `N` most entries are filed far: an append to one of a few lists instead of a push
/// to a bucket at random among `N`, and a queue of `N` entries whose bucket lists take a few
/// cache-sized arrays instead of `N` small allocations.
#[derive(Clone, Debug)]
pub(crate) struct CalendarQueue {
    /// Each bucket's entries: a slot and its day. The first `near` are the days' buckets; the
    /// rest, where the year is longer than two blocks, the far blocks' ([`BLOCK_SHIFT`]).
    buckets: Vec<Bucket>,
    /// `B − 1` (`B` a power of two: days in a year).
    mask: u64,
    /// Day buckets, a power of two: `B`, or two blocks where the year is longer.
    near: usize,
    /// `near − 1`: day `d`'s bucket is `d & near_mask`.
    near_mask: u64,
    /// Far buckets less one (a power of two less one; unused without far buckets): block `b`'s
    /// far bucket is `near + (b & far_mask)`.
    far_mask: u64,
    /// Entries in the far buckets: each on a day of a block at least two after the current
    /// day's.
    far_filed: usize,
    /// Days per block, `2^block_shift` ([`BLOCK_SHIFT`]; smaller in tests).
    block_shift: u32,
    /// Day width (time).
    width: f64,
    /// No entry in the buckets is on a day before this one.
    day: u64,
    /// Entries in the day buckets: a scan of empty buckets stops at once (it would walk a whole
    /// year of days, `B` of them, at every refill while the few events left are all in front).
    filed: usize,
    /// Each body's bucket and index there; [`IN_FRONT`] (found by its owner in the front),
    /// [`IN_PENDING`] (with its index in `pending`) or [`NO_EVENT`].
    place: Vec<(u32, u32)>,
    /// The earliest entries, in order, each before every entry in the buckets and in
    /// `pending`: a ring, the `k`-th earliest at `(front_head + k) mod FRONT`.
    front: [(Slot, u64); FRONT],
    front_head: usize,
    front_len: usize,
    /// Entries bound for the buckets, not yet filed (with prefetching on).
    pending: Vec<(Slot, u64)>,
    /// The next day whose bucket's storage is to be asked of the memory (with prefetching on).
    ahead: u64,
    /// Whether entries wait in `pending` and buckets are prefetched.
    prefetching: bool,
    /// `pending[storage_from..headers_until]`: entries whose buckets' headers were asked for
    /// before the last top and whose storage is still to be asked for.
    storage_from: usize,
    headers_until: usize,
    /// Entries taken from the buckets since the width was last set, and the time of the last
    /// one then.
    calls: u64,
    mark: f64,
}

/// A bucket's entries (a slot and its day), its list's header aligned to 32 bytes so that it
/// never straddles two cache lines (24-byte headers did for a third of the buckets: a
/// prefetch of a header brought only part of it).
#[derive(Clone, Debug, Default)]
#[repr(align(32))]
struct Bucket(Vec<(Slot, u64)>);

impl std::ops::Deref for Bucket {
    type Target = Vec<(Slot, u64)>;
    fn deref(&self) -> &Self::Target {
        &self.0
    }
}

impl std::ops::DerefMut for Bucket {
    fn deref_mut(&mut self) -> &mut Self::Target {
        &mut self.0
    }
}

/// Mean entries per day the width aims at.
const PER_DAY: f64 = 2.0;

/// Room in the front (a power of two), the number of entries a refill brings it to, and the
/// number below which [`CalendarQueue::top`] refills it.
const FRONT: usize = 16;
const FRONT_FILL: usize = 12;
const FRONT_LOW: usize = 5;
/// Entries waiting to be filed at most.
const PENDING: usize = 32;
/// How many days past the current one the buckets are prefetched.
const AHEAD_DAYS: u64 = 8;
/// How many days after a bucket's storage the places of its entries' owners are asked for.
const PLACES_DAYS: u64 = 4;
/// Days in a block, `2^BLOCK_SHIFT`: the two blocks that have day buckets make a ring of
/// 2048 buckets (with about `PER_DAY` entries each; 64 KiB of headers). In the gas at
/// N = 102 400, φ = 0.05 blocks of 1024 days ran 8 % faster than one bucket per day of the
/// year, blocks of 4096 days 6 % (BENCHMARKS.md, 2026-12-25 evening). Up to N = 2048 the
/// year (the next power of two of N days) is two blocks or less: no far buckets.
const BLOCK_SHIFT: u32 = 10;
/// The block shift of a queue without far buckets: no day is past its first block.
const NO_BLOCKS: u32 = 63;

/// Places of a body's entry other than a bucket.
const NO_EVENT: u32 = u32::MAX;
const IN_FRONT: u32 = u32::MAX - 1;
const IN_PENDING: u32 = u32::MAX - 2;

/// Asks the memory for the cache line holding `value` without waiting for it (a hint: no
/// effect on results; none on targets other than x86-64).
#[inline(always)]
pub(crate) fn prefetch<T>(value: &T) {
    #[cfg(target_arch = "x86_64")]
    safe_arch::prefetch_t0(value);
    #[cfg(not(target_arch = "x86_64"))]
    let _ = value;
}

impl CalendarQueue {
    /// A queue of `n` bodies, none with an event: a bucket for every day of the year, no far
    /// buckets ([`CalendarQueue::split_far_blocks`]).
    pub fn new(n: usize) -> Self {
        // Bucket indices stay below the place markers.
        assert!(n <= MAX_INDEX as usize + 1, "at most 2^31 bodies");
        let year = n.next_power_of_two().max(16);
        Self {
            buckets: vec![Bucket::default(); year],
            mask: year as u64 - 1,
            near: year,
            near_mask: year as u64 - 1,
            far_mask: 0,
            far_filed: 0,
            block_shift: NO_BLOCKS,
            width: 1.0,
            day: 0,
            filed: 0,
            place: vec![(NO_EVENT, 0); n],
            front: [(Slot { time: f64::INFINITY, tie: 0 }, 0); FRONT],
            front_head: 0,
            front_len: 0,
            pending: Vec::with_capacity(PENDING),
            ahead: 0,
            prefetching: false,
            storage_from: 0,
            headers_until: 0,
            calls: 0,
            mark: f64::NAN,
        }
    }

    /// The bucket an entry on `day` is filed in: its day's, or its block's far bucket if the
    /// block is two or more after the current day's.
    #[inline(always)]
    fn bucket_of_day(&self, day: u64) -> usize {
        let block = day >> self.block_shift;
        if self.buckets.len() > self.near && block > (self.day >> self.block_shift) + 1 {
            self.near + (block & self.far_mask) as usize
        } else {
            (day & self.near_mask) as usize
        }
    }

    #[inline]
    fn day_of(&self, time: f64) -> u64 {
        // Monotone in time (a saturating cast of a monotone quotient): a later day holds only
        // later times.
        (time / self.width) as u64
    }

    /// Makes entries wait a few events before they are filed and the buckets be asked of the
    /// memory ahead of their scans: worth it only where the queue outgrows the caches.
    pub fn set_prefetching(&mut self, on: bool) {
        self.file_pending();
        self.prefetching = on;
    }

    /// Gives only the current block of [`BLOCK_SHIFT`] days and the next their days' buckets,
    /// later blocks far buckets (`on`), or every day of the year its bucket: worth it where
    /// the buckets outgrow the caches (at N = 6400, in cache, moving each entry from its far
    /// bucket to its day's cost 4 % more instructions per event). The entries are filed again.
    pub fn split_far_blocks(&mut self, on: bool) {
        self.set_blocks(if on { BLOCK_SHIFT } else { NO_BLOCKS });
    }

    /// A queue of `n` bodies with blocks of `2^block_shift` days (tests).
    #[cfg(test)]
    fn with_blocks(n: usize, block_shift: u32) -> Self {
        let mut queue = Self::new(n);
        queue.set_blocks(block_shift);
        queue
    }

    /// Lays the buckets out for blocks of `2^block_shift` days ([`NO_BLOCKS`]: none) and files
    /// the entries again, the current day kept.
    fn set_blocks(&mut self, block_shift: u32) {
        self.file_pending();
        let entries = self.take_entries(0);
        let year = self.mask as usize + 1;
        let near = if block_shift == NO_BLOCKS { year } else { year.min(2 << block_shift) };
        let far = if year > near { year >> block_shift } else { 0 };
        self.buckets = vec![Bucket::default(); near + far];
        (self.near, self.near_mask) = (near, near as u64 - 1);
        self.far_mask = (far as u64).saturating_sub(1);
        self.block_shift = block_shift;
        (self.filed, self.far_filed) = (0, 0);
        for slot in entries {
            self.file_now(slot);
        }
    }

    /// The entry `k` places after the earliest (1: the next), if it is in the front: a hint
    /// of what comes next, never relied on.
    #[inline]
    pub fn upcoming(&self, k: usize) -> Option<&Slot> {
        (k < self.front_len).then(|| &self.front_at(k).0)
    }

    #[inline(always)]
    fn front_at(&self, k: usize) -> &(Slot, u64) {
        &self.front[(self.front_head + k) % FRONT]
    }

    #[inline(always)]
    fn front_at_mut(&mut self, k: usize) -> &mut (Slot, u64) {
        &mut self.front[(self.front_head + k) % FRONT]
    }

    /// Sets body `owner`'s event to `time` with `kind` and `second` (`time = +∞`: none).
    pub fn set(&mut self, owner: usize, time: f64, kind: u8, second: u32) {
        self.remove(owner);
        if time < f64::INFINITY {
            let slot = Slot { time, tie: tie(kind, owner as u32, second) };
            self.insert(owner, slot);
        }
    }

    fn remove(&mut self, owner: usize) {
        let (bucket, index) = self.place[owner];
        match bucket {
            NO_EVENT => return,
            IN_FRONT => {
                let Some(k) = (0..self.front_len).find(|&k| self.front_at(k).0.owner() == owner) else {
                    return;
                };
                if k == 0 {
                    self.front_head = (self.front_head + 1) % FRONT;
                } else {
                    for m in k..self.front_len - 1 {
                        *self.front_at_mut(m) = *self.front_at(m + 1);
                    }
                }
                self.front_len -= 1;
            }
            IN_PENDING => {
                self.pending.swap_remove(index as usize);
                if let Some(moved) = self.pending.get(index as usize) {
                    self.place[moved.0.owner()].1 = index;
                }
            }
            _ => {
                let list = &mut self.buckets[bucket as usize];
                list.swap_remove(index as usize);
                if let Some(moved) = list.get(index as usize) {
                    self.place[moved.0.owner()].1 = index;
                }
                if (bucket as usize) < self.near {
                    self.filed -= 1;
                } else {
                    self.far_filed -= 1;
                }
            }
        }
        self.place[owner].0 = NO_EVENT;
    }

    fn insert(&mut self, owner: usize, slot: Slot) {
        if self.front_len > 0 && slot.before(&self.front_at(self.front_len - 1).0) {
            // Before the front's last: into the front, in order; its last goes back to the
            // buckets if there is no room.
            if self.front_len == FRONT {
                let last = self.front_at(FRONT - 1).0;
                self.front_len -= 1;
                self.file(last.owner(), last);
            }
            let mut at = self.front_len;
            while at > 0 && slot.before(&self.front_at(at - 1).0) {
                *self.front_at_mut(at) = *self.front_at(at - 1);
                at -= 1;
            }
            *self.front_at_mut(at) = (slot, 0);
            self.front_len += 1;
            self.place[owner] = (IN_FRONT, 0);
            return;
        }
        self.file(owner, slot);
    }

    /// Files `slot` in its day's bucket, or with prefetching on in `pending`, its bucket asked
    /// of the memory.
    #[inline(always)]
    fn file(&mut self, owner: usize, slot: Slot) {
        let day = self.day_of(slot.time);
        // Events are never set before the current top's time; this keeps the invariant even
        // if one were.
        self.day = self.day.min(day);
        let bucket = self.bucket_of_day(day);
        if bucket >= self.near {
            // A far block's list: appended to its end, which the last filing there brought in.
            self.place[owner] = (bucket as u32, self.buckets[bucket].len() as u32);
            self.buckets[bucket].push((slot, day));
            self.far_filed += 1;
        } else if self.prefetching {
            if self.pending.len() == PENDING {
                self.file_pending();
            }
            // Only the header now: reading it here would wait for it. Its storage is asked for
            // a top later ([`Self::prefetch_storage`]).
            prefetch(&self.buckets[bucket]);
            self.place[owner] = (IN_PENDING, self.pending.len() as u32);
            self.pending.push((slot, day));
        } else {
            self.place[owner] = (bucket as u32, self.buckets[bucket].len() as u32);
            self.buckets[bucket].push((slot, day));
            self.filed += 1;
        }
    }

    /// Files the pending entries in their buckets.
    #[inline]
    fn file_pending(&mut self) {
        (self.storage_from, self.headers_until) = (0, 0);
        self.filed += self.pending.len();
        // (Each bound for its day's bucket when it was filed: its block was the current one or
        // the next. A day's bucket may hold entries of later days of the same ring position:
        // the scan takes only the current day's.)
        for (slot, day) in self.pending.drain(..) {
            let bucket = (day & self.near_mask) as usize;
            self.place[slot.owner()] = (bucket as u32, self.buckets[bucket].len() as u32);
            self.buckets[bucket].push((slot, day));
        }
    }

    /// The earliest event, if any body has one.
    #[inline]
    pub fn top(&mut self) -> Option<Slot> {
        if self.front_len < FRONT_LOW {
            self.refill();
        }
        if self.prefetching {
            self.prefetch_days();
            self.prefetch_storage();
        }
        (self.front_len > 0).then(|| self.front_at(0).0)
    }

    /// Asks the memory for the storage of the buckets of the entries filed late since the top
    /// before the last (their headers, asked for then, have come in since).
    #[inline]
    fn prefetch_storage(&mut self) {
        for k in self.storage_from..self.headers_until.min(self.pending.len()) {
            let bucket = &self.buckets[(self.pending[k].1 & self.near_mask) as usize];
            if let Some(last) = bucket.last() {
                prefetch(last);
            }
        }
        (self.storage_from, self.headers_until) = (self.headers_until, self.pending.len());
    }

    /// Asks the memory for body `owner`'s place (where its entry is): step one of the three
    /// that bring in what replacing its entry reads.
    #[inline]
    pub fn prefetch_place(&self, owner: usize) {
        prefetch(&self.place[owner]);
    }

    /// Step two: reads the place (asked for before) and asks for its bucket's header.
    #[inline]
    pub fn prefetch_bucket_of(&self, owner: usize) {
        let (bucket, _) = self.place[owner];
        if (bucket as usize) < self.buckets.len() {
            prefetch(&self.buckets[bucket as usize]);
        }
    }

    /// Step three: reads the place and the bucket's header (asked for before) and asks for the
    /// entry itself.
    #[inline]
    pub fn prefetch_entry_of(&self, owner: usize) {
        let (bucket, index) = self.place[owner];
        if let Some(entry) = self.buckets.get(bucket as usize).and_then(|b| b.get(index as usize)) {
            prefetch(entry);
        }
    }

    /// Asks the memory for the storage of the next day's bucket not asked for yet, up to
    /// [`AHEAD_DAYS`] days past the current one (the buckets the next refills scan), and for
    /// the places of the owners of the entries of the day [`PLACES_DAYS`] before it.
    #[inline]
    fn prefetch_days(&mut self) {
        if self.ahead <= self.day {
            self.ahead = self.day + 1;
        }
        if self.ahead <= self.day + AHEAD_DAYS {
            if self.ahead >= self.day + PLACES_DAYS {
                // The bucket of a day asked for a few tops ago: the places of its entries'
                // owners, which the refill that takes them writes (the entry's, and the one
                // its removal moves). A write that misses holds up the writes after it.
                let bucket = &self.buckets[((self.ahead - PLACES_DAYS) & self.near_mask) as usize];
                for (slot, _) in bucket.iter().take(4) {
                    prefetch(&self.place[slot.owner()]);
                }
            }
            if let Some(first) = self.buckets[(self.ahead & self.near_mask) as usize].first() {
                prefetch(first);
            }
            self.ahead += 1;
        }
    }

    /// Moves the buckets' earliest entries to the end of the front until it holds
    /// [`FRONT_FILL`] (they are all after the front's, which are before every bucket's).
    fn refill(&mut self) {
        self.file_pending();
        if self.mark.is_nan() {
            self.first_width();
        }
        while self.front_len < FRONT_FILL {
            let Some((bucket, k)) = self.scan() else { return };
            let list = &mut self.buckets[bucket];
            let entry = list.swap_remove(k);
            if let Some(moved) = list.get(k) {
                self.place[moved.0.owner()].1 = k as u32;
            }
            self.filed -= 1;
            self.place[entry.0.owner()] = (IN_FRONT, 0);
            *self.front_at_mut(self.front_len) = entry;
            self.front_len += 1;
            self.tune(entry.0.time);
        }
    }

    /// The bucket and index of the buckets' earliest entry, if any.
    fn scan(&mut self) -> Option<(usize, usize)> {
        if self.filed == 0 {
            if self.far_filed == 0 {
                return None;
            }
            self.jump();
        }
        let mut empty = 0u64;
        loop {
            let bucket = (self.day & self.near_mask) as usize;
            let list = &self.buckets[bucket];
            let mut best = usize::MAX;
            for (k, (slot, day)) in list.iter().enumerate() {
                if *day == self.day && (best == usize::MAX || slot.before(&list[best].0)) {
                    best = k;
                }
            }
            if best != usize::MAX {
                return Some((bucket, best));
            }
            empty += 1;
            if empty > self.near_mask {
                // A whole ring of empty days: jump to the earliest day directly.
                self.jump();
                empty = 0;
            } else {
                self.day += 1;
                if self.day & ((1 << self.block_shift) - 1) == 0 {
                    // A new block: the one after it gets its days' buckets.
                    self.deal_out((self.day >> self.block_shift) + 1);
                }
            }
        }
    }

    /// Makes the earliest entry's day the current one (entries filed, near or far), and deals
    /// out every far entry of its block or the next.
    fn jump(&mut self) {
        let Some(day) = self.buckets.iter().flat_map(|b| b.iter()).map(|(_, d)| *d).min() else { return };
        self.day = day;
        if self.buckets.len() > self.near {
            let entries = self.take_entries(self.near);
            self.far_filed = 0;
            for slot in entries {
                self.file_now(slot);
            }
        }
    }

    /// Deals block `block`'s entries out of its far bucket to the days' buckets (the bucket's
    /// other entries, of blocks a far year or more later, stay).
    fn deal_out(&mut self, block: u64) {
        if self.buckets.len() == self.near {
            return;
        }
        let from = self.near + (block & self.far_mask) as usize;
        let mut list = std::mem::take(&mut self.buckets[from].0);
        let mut kept = 0;
        for k in 0..list.len() {
            let (slot, day) = list[k];
            if day >> self.block_shift == block {
                let bucket = (day & self.near_mask) as usize;
                self.place[slot.owner()] = (bucket as u32, self.buckets[bucket].len() as u32);
                self.buckets[bucket].push((slot, day));
                self.filed += 1;
                self.far_filed -= 1;
            } else {
                list[kept] = (slot, day);
                self.place[slot.owner()] = (from as u32, kept as u32);
                kept += 1;
            }
        }
        list.truncate(kept);
        self.buckets[from].0 = list;
    }

    /// Takes every entry out of the buckets from index `first` on (0: all; [`Self::near`]: the
    /// far ones), their counts left to the caller.
    fn take_entries(&mut self, first: usize) -> Vec<Slot> {
        self.buckets[first..].iter_mut().flat_map(|b| b.drain(..)).map(|(s, _)| s).collect()
    }

    /// Files `slot` in its bucket at once (its day's or a far one), counted.
    fn file_now(&mut self, slot: Slot) {
        let day = self.day_of(slot.time);
        let bucket = self.bucket_of_day(day);
        self.place[slot.owner()] = (bucket as u32, self.buckets[bucket].len() as u32);
        self.buckets[bucket].push((slot, day));
        if bucket < self.near {
            self.filed += 1;
        } else {
            self.far_filed += 1;
        }
    }

    /// The first width, from the entries: `PER_DAY` times their mean distance from the
    /// earliest over their number (the mean interval if the bodies' events were spread evenly).
    fn first_width(&mut self) {
        let entries = self.take_entries(0);
        let Some(first) = entries.iter().map(|s| s.time).min_by(f64::total_cmp) else { return };
        let spread = entries.iter().map(|s| s.time - first).sum::<f64>() / entries.len() as f64;
        let width = PER_DAY * spread / entries.len() as f64;
        if width > 0.0 && width.is_finite() {
            self.width = width;
        }
        self.refile(entries, first);
    }

    /// Files the buckets' `entries` again at the current width, the current day that of `now`.
    fn refile(&mut self, entries: Vec<Slot>, now: f64) {
        self.day = self.day_of(now);
        (self.calls, self.mark) = (0, now);
        (self.filed, self.far_filed) = (0, 0);
        for slot in entries {
            self.file_now(slot);
        }
    }

    /// Every `B` entries taken from the buckets, sets the width to `PER_DAY` mean intervals
    /// between them if it is off by more than a factor of two, and re-files the entries.
    fn tune(&mut self, now: f64) {
        self.calls += 1;
        if self.calls <= self.mask {
            return;
        }
        let elapsed = now - self.mark;
        let calls = self.calls;
        (self.calls, self.mark) = (0, now);
        let width = PER_DAY * elapsed / calls as f64;
        if !(width > 0.0 && width.is_finite()) || (width > 0.5 * self.width && width < 2.0 * self.width) {
            return;
        }
        self.width = width;
        let entries = self.take_entries(0);
        self.refile(entries, now);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use dem_core::Rng;

    /// Random updates of `n` slots (times drawn from `levels` values per unit of a clock that
    /// advances, so ties are common and the calendar re-tunes): after each, the top of the
    /// heap and of the calendar are both the minimum of a plain array of the same keys, found
    /// by a linear scan. Times are never set before the current minimum, as in the engine.
    fn check_against_a_scan(n: usize, levels: f64, steps: usize, seed: u64, prefetching: bool, block_shift: u32) {
        let mut heap = EventQueue::new(n);
        let mut calendar = CalendarQueue::with_blocks(n, block_shift);
        calendar.set_prefetching(prefetching);
        let mut plain = vec![(f64::INFINITY, 0u8, 0u32); n];
        let mut rng = Rng::seed_from(seed);
        assert_eq!(heap.top(), None);
        assert_eq!(calendar.top(), None);
        let mut now = 0.0;
        for step in 0..steps {
            let body = (rng.uniform() * n as f64) as usize % n;
            let time = if rng.uniform() < 0.05 {
                f64::INFINITY
            } else {
                now + (rng.uniform() * levels).floor() / levels * (1.0 + 10.0 * (step / 5000) as f64)
            };
            let kind = (rng.uniform() * 4.0) as u8 % 4;
            let second = (rng.uniform() * 3.0) as u32;
            heap.set(body, time, kind, second);
            calendar.set(body, time, kind, second);
            plain[body] = (time, kind, second);
            let mut sorted: Vec<(f64, u8, usize, u32)> = plain
                .iter()
                .enumerate()
                .filter(|(_, s)| s.0 < f64::INFINITY)
                .map(|(b, s)| (s.0, s.1, b, s.2))
                .collect();
            sorted.sort_by(|x, y| x.0.total_cmp(&y.0).then((x.1, x.2, x.3).cmp(&(y.1, y.2, y.3))));
            let as_tuple = |s: Slot| (s.time, s.kind(), s.owner(), s.second());
            assert_eq!(heap.top().map(as_tuple), sorted.first().copied(), "heap, step {step}");
            assert_eq!(calendar.top().map(as_tuple), sorted.first().copied(), "calendar, step {step}");
            // What the calendar shows of the events after the top is what they are.
            for k in 1..FRONT {
                if let Some(slot) = calendar.upcoming(k) {
                    assert_eq!(Some(as_tuple(*slot)), sorted.get(k).copied(), "upcoming {k}, step {step}");
                }
            }
            if let Some((t, ..)) = sorted.first() {
                now = *t;
            }
        }
    }

    #[test]
    fn the_top_is_the_minimum_after_random_updates() {
        for prefetching in [false, true] {
            check_against_a_scan(50, 8.0, 20_000, 7, prefetching, NO_BLOCKS);
            check_against_a_scan(700, 1000.0, 30_000, 8, prefetching, NO_BLOCKS);
            check_against_a_scan(3, 2.0, 2_000, 9, prefetching, NO_BLOCKS);
        }
    }

    /// The same with blocks of 2, 4 and 16 days, so that most entries go through the far
    /// buckets (years of 64 and 1024 days: 4 to 512 far buckets), blocks are dealt out as the
    /// days advance, entries more than a far year ahead wait in their bucket, and the
    /// re-tuning files both kinds again.
    #[test]
    fn the_top_is_the_minimum_with_far_buckets() {
        for prefetching in [false, true] {
            for block_shift in [1, 2, 4] {
                check_against_a_scan(50, 8.0, 20_000, 10, prefetching, block_shift);
                check_against_a_scan(700, 1000.0, 30_000, 11, prefetching, block_shift);
                check_against_a_scan(700, 3.0, 10_000, 12, prefetching, block_shift);
            }
        }
    }
}
