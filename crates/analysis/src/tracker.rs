//! In-run collision tracking: a [`ContactObserver`] that turns the engine's contact events
//! into [`CollisionRecord`]s, the same records as the post-hoc detector ([`crate::posthoc`])
//! gives from snapshots, plus the contact regime from the force history.
//!
//! * Pre-collision state: the bodies at the end of the last step before they touched;
//!   post-collision state: at the end of the first step after they separated (the engine
//!   reconstructs both full-step states, see `dem_core::observer`).
//! * Conventions (docs/physics.md §7.1): a pair is `i` = the smaller id, `j` the other, `r̂` from
//!   `i` to `j`; for a wall, the wall is `i` (an infinite mass moving with the wall's
//!   velocity), the particle `j`, `r̂` from the wall to the particle.
//! * Contact height ([`CollisionRecord::contact_z`]): at the pre-collision state, with the
//!   normal of the contact's first step (see `CollisionTracker::contact_z`).
//! * `binary`: neither body touched a third body (particle or wall) at any step of the
//!   contact, and neither was in another contact when it began.
//! * Regime (with [`TrackerConfig::force_history`]): the force history's stick/slip phases
//!   while `f_n > 0`, phases of at most `min_phase_fraction` of the contact time merged
//!   (`dem_contact::regime::classify`); the contact time is the number of steps with
//!   overlap times Δt.
//!
//! * Force histories are kept run-length encoded ([`ForceHistory`]: one entry per stick or slip
//!   run, not per step) and replayed into the classifier step by step, so the regime is
//!   exactly (bit for bit in the phase durations) the one of the full per-step history.
//! * Bounded memory: a contact that lasts longer than [`TrackerConfig::max_history_steps`]
//!   drops its history and ends [`HistoryOutcome::Enduring`] (its record is measured as any
//!   other; [`TrackedCollision::regime_name`] gives `enduring`); and the entries held by all
//!   contacts in progress together never exceed [`TrackerConfig::max_history_runs`]: a contact
//!   whose next entry would pass the cap drops its history and ends
//!   [`HistoryOutcome::CapReached`] (`unclassified`), counted by
//!   [`CollisionTracker::histories_dropped`]. Both depend only on the sequence of contact
//!   events, so a resumed run decides exactly as an uninterrupted one.
//!   [`TrackerConfig::memory_bound_bytes`] bounds the tracker's memory.
//!
//! Open contacts and per-particle contact counts live in B-tree maps (no hashing) holding only
//! contacts in progress and the particles in them; a collision is binary if neither particle
//! was in another contact when it began and no other contact began on either while it lasted
//! (per-particle epochs). Nothing is allocated per step beyond the growth of an open contact's
//! force history at a change between stick and slip; completed records are kept (up to
//! [`TrackerConfig::max_records`]) until [`CollisionTracker::take_records`].

use crate::posthoc::{Body, CollisionRecord, Wall};
use dem_contact::ContactModel;
use dem_contact::regime::{DEFAULT_MIN_PHASE_FRACTION, classify};
use dem_contact::{CollisionBody, CollisionQuantities, Regime};
use dem_core::observer::{ContactEvent, ContactObserver, EventBody, ForceEvent, Partner, PartnerId};
use dem_core::{Simulation, Vec3};
use dem_integrators::Integrator;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// What the tracker measures with.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrackerConfig {
    /// Stiffness ratio κ used in ψ₁, ψ₂ (dimensionless).
    pub kappa: f64,
    /// Friction coefficient μ (dimensionless).
    pub mu: f64,
    /// Nominal normal restitution e_n used in X (dimensionless).
    pub restitution: f64,
    /// What each wall index of the simulation is (index → wall); others are ignored.
    pub walls: Vec<Wall>,
    /// Record the force history of each contact and classify its regime.
    pub force_history: bool,
    /// Phases of at most this fraction of the contact time are merged (the paper's 1 %).
    pub min_phase_fraction: f64,
    /// Time step (time), for the phase durations.
    pub dt: f64,
    /// Keep at most this many records; later collisions are counted, not kept.
    pub max_records: usize,
    /// Steps of contact (steps with overlap) up to which a contact's force history is kept: a
    /// contact that lasts more steps drops its history at its `max_history_steps + 1`-th step
    /// and ends [`HistoryOutcome::Enduring`] (CSV regime `enduring`). `u64::MAX` keeps every
    /// history whole however long the contact (no per-contact bound; memory is then bounded
    /// by [`TrackerConfig::max_history_runs`] alone). See [`max_history_steps_for`].
    pub max_history_steps: u64,
    /// Entries ([`ForceHistory`] runs, 8 bytes each) held by all contacts in progress
    /// together: a contact whose next entry would make the total exceed this drops its
    /// history and ends [`HistoryOutcome::CapReached`] (`unclassified`), counted by
    /// [`CollisionTracker::histories_dropped`]. `u64::MAX` for no cap.
    pub max_history_runs: u64,
}

/// [`TrackerConfig::max_history_runs`] of [`TrackerConfig::new`]: 2²⁴ entries (128 MiB of
/// entries, at most 256 MiB allocated, see [`TrackerConfig::memory_bound_bytes`]).
pub const DEFAULT_MAX_HISTORY_RUNS: u64 = 1 << 24;

/// The force-history bound the run uses, in contact times: histories are kept for contacts of
/// up to 10 contact times (see [`max_history_steps_for`]).
pub const DEFAULT_HISTORY_CONTACT_TIMES: f64 = 10.0;

/// [`TrackerConfig::max_history_steps`] for contacts of up to `contact_times` contact times of
/// `contact_time` (time) each at time step `dt` (time): `⌈contact_times × contact_time / dt⌉`,
/// or `None` unless that is a finite number ≥ 0 (it saturates at `u64::MAX` beyond 2⁶⁴).
pub fn max_history_steps_for(contact_times: f64, contact_time: f64, dt: f64) -> Option<u64> {
    let steps = (contact_times * contact_time / dt).ceil();
    // `as` saturates: a finite value beyond u64::MAX gives u64::MAX.
    (steps.is_finite() && steps >= 0.0).then_some(steps as u64)
}

/// Bytes the allocator may add to each allocation beyond its size-class rounding, at most
/// (glibc's malloc: 16).
const ALLOCATION_OVERHEAD: u64 = 32;

/// Heap bytes of a B-tree map of `entries` entries with keys of `key` bytes and values of
/// `value` bytes, at most: every node but the root holds at least 5 of its at most 11 entries
/// (so there are at most `entries / 5 + 1` nodes), and a node is its entries, a 16-byte
/// header, 12 child pointers if internal, and the allocator's overhead.
fn btree_bytes(entries: u64, key: usize, value: usize) -> u64 {
    let node = (11 * (key + value) + 16 + 12 * 8) as u64 + ALLOCATION_OVERHEAD;
    (entries / 5 + 1).saturating_mul(node)
}

impl TrackerConfig {
    /// κ, μ, e_n, the walls (base first), Δt; force histories on; 1 % rule; 1e6 records; no
    /// per-contact bound on the force history (`max_history_steps = u64::MAX`, set it with
    /// [`max_history_steps_for`]); at most [`DEFAULT_MAX_HISTORY_RUNS`] history entries held.
    pub fn new(kappa: f64, mu: f64, restitution: f64, walls: Vec<Wall>, dt: f64) -> Self {
        Self {
            kappa,
            mu,
            restitution,
            walls,
            force_history: true,
            min_phase_fraction: DEFAULT_MIN_PHASE_FRACTION,
            dt,
            max_records: 1_000_000,
            max_history_steps: u64::MAX,
            max_history_runs: DEFAULT_MAX_HISTORY_RUNS,
        }
    }

    /// An upper bound (bytes) on the heap memory of a [`CollisionTracker`] with this
    /// configuration while at most `contacts_in_progress` contacts are in progress and at most
    /// `records_held` completed records are kept (not yet taken; the tracker keeps at most
    /// `max_records`). The sum of:
    /// * the map of contacts in progress and the map of their particles (two per contact),
    ///   B-tree nodes at least 5/11 full;
    /// * the history entries, 8 bytes each: at most
    ///   `E = min(max_history_runs, contacts × max_history_steps)` held (none without
    ///   `force_history`), in allocations of at most `2 E + 4 × contacts` entries (a history
    ///   grows by doubling from 4), plus the allocator's overhead per contact;
    /// * the records, `size_of::<TrackedCollision>()` each, allocated at most twice over;
    /// * the walls;
    ///
    /// plus a quarter for the allocator's rounding to its size classes (jemalloc's are at
    /// most 25 % apart; glibc adds at most 16 bytes per allocation, counted above). Saturates
    /// at `u64::MAX`. The bound does not depend on the steps run.
    pub fn memory_bound_bytes(&self, contacts_in_progress: u64, records_held: u64) -> u64 {
        let contacts = contacts_in_progress;
        let maps = btree_bytes(contacts, size_of::<(u64, PartnerId)>(), size_of::<Open>()).saturating_add(btree_bytes(
            contacts.saturating_mul(2),
            size_of::<u64>(),
            size_of::<Busy>(),
        ));
        let entry = size_of::<u64>() as u64;
        let (entries, allocations) = if self.force_history {
            (self.max_history_runs.min(contacts.saturating_mul(self.max_history_steps)), contacts)
        } else {
            (0, 0)
        };
        let histories = entries
            .saturating_mul(2)
            .saturating_add(allocations.saturating_mul(4))
            .saturating_mul(entry)
            .saturating_add(allocations.saturating_mul(ALLOCATION_OVERHEAD));
        let records = records_held
            .min(self.max_records as u64)
            .saturating_mul(2 * size_of::<TrackedCollision>() as u64)
            .saturating_add(ALLOCATION_OVERHEAD);
        let walls = (self.walls.len() * size_of::<Wall>()) as u64 + ALLOCATION_OVERHEAD;
        let total = maps.saturating_add(histories).saturating_add(records).saturating_add(walls);
        total.saturating_add(total / 4)
    }
}

/// A contact's force history, run-length encoded: the steps the classifier counts (those with
/// `f_n > 0`, see `dem_contact::regime::phases`: every step but those with `f_n <= 0`) as
/// runs of equal sliding flag, one 8-byte entry per run (`count << 1 | sliding`), plus the
/// number of steps with `f_n > 0` for the contact time. Memory is proportional to the changes
/// between stick and slip, not to the steps.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct ForceHistory {
    runs: Vec<u64>,
    /// Steps with `f_n > 0` (unlike the runs, not those with `f_n` NaN).
    positive: u64,
}

/// The longest run one entry holds (steps); a longer one continues in the next entry.
const MAX_RUN: u64 = u64::MAX >> 1;

impl ForceHistory {
    /// An empty history.
    pub fn new() -> Self {
        Self::default()
    }

    /// Whether [`ForceHistory::push`] of this step would add an entry (a new run).
    pub fn needs_entry(&self, normal_force: f64, sliding: bool) -> bool {
        if normal_force <= 0.0 {
            return false;
        }
        match self.runs.last() {
            Some(&last) => (last & 1 == 1) != sliding || last >> 1 == MAX_RUN,
            None => true,
        }
    }

    /// Adds one step with normal force `normal_force` (force, positive when repulsive) and the
    /// sliding flag; a step with `normal_force <= 0` is left out, as the classifier skips it.
    /// Allocates only when it starts a run.
    pub fn push(&mut self, normal_force: f64, sliding: bool) {
        if normal_force > 0.0 {
            self.positive += 1;
        } else if normal_force <= 0.0 {
            return;
        }
        if self.needs_entry(normal_force, sliding) {
            self.runs.push(2 | u64::from(sliding));
        } else if let Some(last) = self.runs.last_mut() {
            *last += 2;
        }
    }

    /// Entries held (runs).
    pub fn entries(&self) -> usize {
        self.runs.len()
    }

    /// The runs in order: `(sliding, steps)`.
    pub fn runs(&self) -> impl Iterator<Item = (bool, u64)> + '_ {
        self.runs.iter().map(|&r| (r & 1 == 1, r >> 1))
    }

    /// The history replayed step by step as `(normal_force, sliding)` samples for
    /// `dem_contact::regime::classify`: `(1.0, sliding)` for each counted step (the
    /// classifier reads only the sign of `f_n` and the flag), so its phases accumulate the
    /// same additions of `dt` as from the full history.
    pub fn samples(&self) -> Samples<'_> {
        Samples { runs: &self.runs, left: 0, sliding: false }
    }

    /// Contact time (time) at step `dt` (time): steps with `f_n > 0` times `dt`.
    pub fn contact_time(&self, dt: f64) -> f64 {
        self.positive as f64 * dt
    }

    /// The regime, as `classify` gives it from the full history: phases of at most
    /// `min_phase_fraction` of [`ForceHistory::contact_time`] merged.
    pub fn classify(&self, dt: f64, min_phase_fraction: f64) -> Regime {
        classify(self.samples(), dt, self.contact_time(dt), min_phase_fraction)
    }
}

/// The steps of a [`ForceHistory`] (see [`ForceHistory::samples`]).
#[derive(Clone, Debug)]
pub struct Samples<'a> {
    runs: &'a [u64],
    left: u64,
    sliding: bool,
}

impl Iterator for Samples<'_> {
    type Item = (f64, bool);

    fn next(&mut self) -> Option<(f64, bool)> {
        while self.left == 0 {
            let (&first, rest) = self.runs.split_first()?;
            self.runs = rest;
            self.left = first >> 1;
            self.sliding = first & 1 == 1;
        }
        self.left -= 1;
        Some((1.0, self.sliding))
    }
}

/// What became of a tracked collision's force history.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum HistoryOutcome {
    /// Kept whole and classified: [`TrackedCollision::regime`] is `Some`.
    Classified,
    /// The contact lasted more than [`TrackerConfig::max_history_steps`]: its history was
    /// dropped, no regime (CSV `enduring`).
    Enduring,
    /// The history was dropped at the cap [`TrackerConfig::max_history_runs`]: no regime (CSV
    /// `unclassified`).
    CapReached,
    /// No force history was recorded ([`TrackerConfig::force_history`] off): no regime (CSV
    /// `unclassified`).
    NotRecorded,
}

/// One tracked collision.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrackedCollision {
    /// The record, as the post-hoc detector writes it (`overlap_seen` is always true).
    pub record: CollisionRecord,
    /// Steps with overlap.
    pub contact_steps: u64,
    /// The regime from the force history (`None` unless `history` is
    /// [`HistoryOutcome::Classified`]).
    pub regime: Option<Regime>,
    /// What became of the force history.
    pub history: HistoryOutcome,
}

impl TrackedCollision {
    /// The name of the regime for CSV and JSON outputs: the classified regime's
    /// (`dem_contact::Regime::name`), `enduring` for a contact that outlasted the
    /// force-history bound, else `unclassified`.
    pub fn regime_name(&self) -> &'static str {
        match (self.history, self.regime) {
            (_, Some(r)) => r.name(),
            (HistoryOutcome::Enduring, None) => "enduring",
            _ => "unclassified",
        }
    }
}

/// A contact's force history while it lasts.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
enum Held {
    /// Not recorded (force histories off, or the contact is not recorded).
    Off,
    /// Being recorded.
    Kept(ForceHistory),
    /// Dropped: the contact outlasted `max_history_steps`.
    Enduring,
    /// Dropped at the cap `max_history_runs`.
    CapReached,
}

/// Contact counts of one particle.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
struct Busy {
    open: u32,
    epoch: u64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct Open {
    key: (u64, PartnerId),
    step_begin: u64,
    /// `(i, j)` in the record's convention.
    pre: (CollisionBody, CollisionBody),
    /// `r̂` from `i` to `j` at the begin event.
    normal: Vec3,
    /// [`CollisionRecord::contact_z`] at the begin event (`NaN` for an adopted contact).
    contact_z: f64,
    binary: bool,
    /// The epochs of the two particles (the second is 0 for a wall) just after this contact
    /// began: a later begin on either changes them, and the collision is not binary.
    epochs: (u64, u64),
    /// False for a contact that was already in progress when tracking began: it marks its
    /// bodies as busy but is not recorded.
    recorded: bool,
    steps: u64,
    history: Held,
}

/// The in-run collision tracker (a [`ContactObserver`]). Serialisable, so that a checkpoint
/// holds the contacts in progress and the records, and a resumed run tracks on exactly.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CollisionTracker {
    config: TrackerConfig,
    /// Contacts in progress by key.
    open: BTreeMap<(u64, PartnerId), Open>,
    /// Per particle id: contacts in progress and contacts begun so far (an epoch that tells a
    /// collision whether a third body arrived during it).
    busy: BTreeMap<u64, Busy>,
    records: Vec<TrackedCollision>,
    /// Collisions completed but not kept (beyond `max_records`).
    dropped: u64,
    /// Contacts with a wall index not in `config.walls` (ignored).
    ignored: u64,
    /// History entries held by the contacts in progress (≤ `config.max_history_runs`).
    history_entries: u64,
    /// Histories dropped at the cap `max_history_runs`.
    histories_dropped: u64,
}

/// A body of a record and its state.
type NamedBody = (Body, CollisionBody);

fn particle_body(b: &EventBody) -> CollisionBody {
    CollisionBody {
        velocity: b.velocity,
        angular_velocity: b.angular_velocity,
        radius: b.radius,
        inverse_mass: b.inverse_mass,
        inverse_inertia: b.inverse_inertia,
    }
}

/// A wall as a collision body: infinite mass, no spin, moving at `velocity` (its whole
/// velocity, in-plane sliding included: `WallState::velocity_vector`).
fn wall_body(velocity: Vec3) -> CollisionBody {
    CollisionBody { velocity, angular_velocity: Vec3::zeros(), radius: 0.0, inverse_mass: 0.0, inverse_inertia: 0.0 }
}

impl CollisionTracker {
    /// A tracker with nothing recorded yet.
    pub fn new(config: TrackerConfig) -> Self {
        Self {
            config,
            open: BTreeMap::new(),
            busy: BTreeMap::new(),
            records: Vec::new(),
            dropped: 0,
            ignored: 0,
            history_entries: 0,
            histories_dropped: 0,
        }
    }

    /// The configuration.
    pub fn config(&self) -> &TrackerConfig {
        &self.config
    }

    /// Sets the time step (time) for the phase durations of contacts that begin from now on
    /// (a new stage). Contacts in progress will not be recorded (their phases would mix time
    /// steps), but still count as third bodies.
    pub fn set_dt(&mut self, dt: f64) {
        self.config.dt = dt;
        for o in self.open.values_mut() {
            o.recorded = false;
            o.history = Held::Off;
        }
        self.history_entries = 0;
    }

    /// Sets [`TrackerConfig::max_history_steps`] (steps) for the steps from now on (for a new
    /// stage's time step, with [`CollisionTracker::set_dt`]).
    pub fn set_max_history_steps(&mut self, steps: u64) {
        self.config.max_history_steps = steps;
    }

    /// Takes note of the contacts in progress in `sim` (pairs and walls with a loaded history),
    /// so that a tracker attached part-way through a run knows which particles are busy: those
    /// contacts are not recorded, but a collision that begins on one of their particles is not
    /// binary.
    pub fn adopt_contacts_in_progress<M: ContactModel, I: Integrator, B: dem_core::Boundary>(
        &mut self,
        sim: &Simulation<M, I, B>,
    ) {
        let particles = sim.particles();
        let blank = |key: (u64, PartnerId)| Open {
            key,
            step_begin: sim.step_count(),
            pre: (wall_body(Vec3::zeros()), wall_body(Vec3::zeros())),
            normal: Vec3::zeros(),
            contact_z: f64::NAN,
            binary: false,
            epochs: (0, 0),
            recorded: false,
            steps: 0,
            history: Held::Off,
        };
        let list = sim.neighbours();
        for (pair, history) in list.pairs.iter().zip(&list.histories) {
            if *history != M::History::default() {
                let (i, j) = (particles[pair.i as usize].id, particles[pair.j as usize].id);
                self.insert(blank((i, PartnerId::Particle(j))));
            }
        }
        for w in 0..sim.walls().len() {
            for (k, p) in particles.iter().enumerate() {
                if *sim.wall_history(w, k) != Default::default() {
                    self.insert(blank((p.id, PartnerId::Wall(w))));
                }
            }
        }
    }

    /// Adds a contact in progress: its particles get one more open contact and a new epoch.
    /// Returns whether either particle was already in another contact, and the new epochs.
    fn insert(&mut self, mut open: Open) -> bool {
        let mut busy = false;
        let mut begin = |id: u64| {
            let b = self.busy.entry(id).or_default();
            busy |= b.open > 0;
            b.open += 1;
            b.epoch += 1;
            b.epoch
        };
        let first = begin(open.key.0);
        let second = match open.key.1 {
            PartnerId::Particle(j) => begin(j),
            PartnerId::Wall(_) => 0,
        };
        open.epochs = (first, second);
        if let Some(old) = self.open.insert(open.key, open) {
            // A contact reported as beginning twice: undo the first's counts.
            self.release(&old);
        }
        busy
    }

    /// Removes a contact's share of its particles' open counts and of the history entries.
    fn release(&mut self, open: &Open) {
        if let Held::Kept(h) = &open.history {
            self.history_entries = self.history_entries.saturating_sub(h.entries() as u64);
        }
        let mut end = |id: u64| {
            if let Some(b) = self.busy.get_mut(&id) {
                b.open = b.open.saturating_sub(1);
                if b.open == 0 {
                    self.busy.remove(&id);
                }
            }
        };
        end(open.key.0);
        if let PartnerId::Particle(j) = open.key.1 {
            end(j);
        }
    }

    /// Whether another contact began on either particle of `open` after it did.
    fn disturbed(&self, open: &Open) -> bool {
        let epoch = |id: u64| self.busy.get(&id).map_or(0, |b| b.epoch);
        epoch(open.key.0) != open.epochs.0 || matches!(open.key.1, PartnerId::Particle(j) if epoch(j) != open.epochs.1)
    }

    /// Completed collisions kept so far, in order of completion.
    pub fn records(&self) -> &[TrackedCollision] {
        &self.records
    }

    /// Takes the completed collisions kept so far.
    pub fn take_records(&mut self) -> Vec<TrackedCollision> {
        std::mem::take(&mut self.records)
    }

    /// Collisions completed beyond the cap (counted, not kept).
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// Contacts in progress.
    pub fn in_progress(&self) -> usize {
        self.open.len()
    }

    /// Force-history entries ([`ForceHistory`] runs) held now by all contacts in progress
    /// together (at most [`TrackerConfig::max_history_runs`]).
    pub fn history_entries(&self) -> u64 {
        self.history_entries
    }

    /// Force histories dropped so far because [`TrackerConfig::max_history_runs`] was reached
    /// (contacts, counted when dropped; such a contact ends [`HistoryOutcome::CapReached`], or
    /// [`HistoryOutcome::Enduring`] if it also outlasts `max_history_steps`).
    pub fn histories_dropped(&self) -> u64 {
        self.histories_dropped
    }

    /// The pair `(i, j)` in the record's convention and `r̂` from `i` to `j`, or `None` for an
    /// unknown wall.
    fn bodies(&self, e: &ContactEvent) -> Option<(NamedBody, NamedBody, Vec3)> {
        let first = (Body::Particle(e.first.id), particle_body(&e.first));
        match e.second {
            Partner::Particle(b) => Some((first, (Body::Particle(b.id), particle_body(&b)), e.normal)),
            Partner::Wall { index, state } => {
                let wall = *self.config.walls.get(index)?;
                // The wall is i; the event's normal points from the particle to the wall.
                Some(((Body::Wall(wall), wall_body(state.velocity_vector())), first, -e.normal))
            }
        }
    }

    /// The height of the contact point of a beginning contact (length), at the event's state
    /// (the pre-collision state, the last full step before the bodies touched) and the normal
    /// of the contact's first step. A pair: `z_i + (R_i − δ/2) n̂_z` with the overlap
    /// `δ = R_i + R_j − D` (negative: they do not touch yet); the event holds no minimum-image
    /// distance `D`, so `D n̂_z` is taken as `z_j − z_i` (heights are not periodic), which gives
    /// `(z_i + z_j)/2 + (R_i − R_j) n̂_z/2`, the centres' mid-height for equal spheres. A wall:
    /// the centre minus the radius towards the wall, `z + R n̂_z` (the event's normal points
    /// from the particle to the wall).
    fn contact_z(e: &ContactEvent) -> f64 {
        let (z, r) = (e.first.position.z, e.first.radius);
        match e.second {
            Partner::Particle(b) => 0.5 * (z + b.position.z) + 0.5 * (r - b.radius) * e.normal.z,
            Partner::Wall { .. } => z + r * e.normal.z,
        }
    }

    fn key(e: &ContactEvent) -> (u64, PartnerId) {
        match e.second {
            Partner::Particle(b) => (e.first.id, PartnerId::Particle(b.id)),
            Partner::Wall { index, .. } => (e.first.id, PartnerId::Wall(index)),
        }
    }
}

impl ContactObserver for CollisionTracker {
    fn wants_forces(&self) -> bool {
        self.config.force_history
    }

    fn contact_begin(&mut self, e: &ContactEvent) {
        let Some(((_, i), (_, j), normal)) = self.bodies(e) else {
            self.ignored += 1;
            return;
        };
        let key = Self::key(e);
        let open = Open {
            key,
            step_begin: e.state_step,
            pre: (i, j),
            normal,
            contact_z: Self::contact_z(e),
            binary: true,
            epochs: (0, 0),
            recorded: true,
            steps: 0,
            history: if self.config.force_history { Held::Kept(ForceHistory::new()) } else { Held::Off },
        };
        // A particle already in another contact makes this collision non-binary; this begin
        // also changes the epochs of its particles, which makes their other contacts
        // non-binary when they end.
        if self.insert(open)
            && let Some(o) = self.open.get_mut(&key)
        {
            o.binary = false;
        }
    }

    fn contact_force(&mut self, f: &ForceEvent) {
        let key = (f.first, f.second);
        let Some(o) = self.open.get_mut(&key) else { return };
        if !o.recorded {
            return;
        }
        o.steps += 1;
        let Held::Kept(h) = &mut o.history else { return };
        if o.steps > self.config.max_history_steps {
            self.history_entries = self.history_entries.saturating_sub(h.entries() as u64);
            o.history = Held::Enduring;
        } else if !h.needs_entry(f.normal_force, f.sliding) {
            h.push(f.normal_force, f.sliding);
        } else if self.history_entries < self.config.max_history_runs {
            h.push(f.normal_force, f.sliding);
            self.history_entries += 1;
        } else {
            self.history_entries = self.history_entries.saturating_sub(h.entries() as u64);
            o.history = Held::CapReached;
            self.histories_dropped += 1;
        }
    }

    fn contact_end(&mut self, e: &ContactEvent) {
        let key = Self::key(e);
        let Some(mut open) = self.open.remove(&key) else {
            return; // began before tracking started
        };
        if self.disturbed(&open) {
            open.binary = false;
        }
        self.release(&open);
        if !open.recorded {
            return;
        }
        let Some(((body_i, post_i), (body_j, post_j), normal_post)) = self.bodies(e) else {
            return;
        };
        if self.records.len() >= self.config.max_records {
            self.dropped += 1;
            return;
        }
        let c = &self.config;
        let quantities = CollisionQuantities::measure(
            (&open.pre.0, &open.pre.1),
            (&post_i, &post_j),
            &open.normal,
            c.kappa,
            c.mu,
            c.restitution,
        );
        let approach = (open.pre.1.velocity - open.pre.0.velocity).dot(&open.normal);
        let recession = (post_j.velocity - post_i.velocity).dot(&normal_post);
        // Enduring wins over a cap drop: an enduring contact keeps no history either way.
        let (regime, history) = match &open.history {
            _ if c.force_history && open.steps > c.max_history_steps => (None, HistoryOutcome::Enduring),
            Held::Kept(h) => (Some(h.classify(c.dt, c.min_phase_fraction)), HistoryOutcome::Classified),
            Held::Enduring => (None, HistoryOutcome::Enduring),
            Held::CapReached => (None, HistoryOutcome::CapReached),
            Held::Off => (None, HistoryOutcome::NotRecorded),
        };
        self.records.push(TrackedCollision {
            record: CollisionRecord {
                step_begin: open.step_begin,
                step_end: e.state_step,
                i: body_i,
                j: body_j,
                binary: open.binary,
                overlap_seen: true,
                pre: open.pre,
                post: (post_i, post_j),
                normal: open.normal,
                normal_post,
                quantities,
                e_n_post_normal: if approach != 0.0 { -recession / approach } else { f64::NAN },
                contact_z: open.contact_z,
            },
            contact_steps: open.steps,
            regime,
            history,
        });
    }
}
