//! The event-driven engine: hard spheres in free flight between instantaneous collisions,
//! each body's state stored at the time of its last event (the rest follows in closed form),
//! a cell list whose face crossings are events of their own, a list of predicted pair contacts
//! per body, and a queue holding each body's earliest event (DynamO's scheme: Bannerman,
//! Sargant and Lue, J. Comput. Chem. 32, 3329, 2011; the queue a calendar, Brown 1988, with a
//! look-ahead front from which large systems prefetch the next events' data).
//!
//! Invariants:
//! * a body's stored `time` is never after the engine's clock, and its state at any later
//!   time is the free flight from it ([`crate::flight`]);
//! * each body keeps every pair contact it has found since its last collision (a contact time
//!   is exact while neither body collides, whatever cells they cross), with the partner's
//!   counter at the time (a collision increments it); its next cell crossing and its first
//!   wall contact before that crossing; the queue holds the earliest of these per body. A
//!   popped pair contact whose partner collided since is dropped and the body's next one
//!   takes its place: no cell is searched again;
//! * pairs are searched in the 27 cells about a body's cell after its collisions, and in the
//!   9 cells that become adjacent at each of its crossings; cells are at least one largest
//!   diameter wide, so every pair that can touch has been predicted by one of its bodies
//!   since either last collided (two spheres in contact have centres in adjacent cells, and
//!   two bodies become adjacent only when one of them crosses into a cell next to the other);
//! * events at equal times run in a fixed order (kind, then first body, then second), so a run
//!   is the same bit for bit whatever the order in which the events were found.

use crate::flight::{
    Contact, Gap, accelerated_pair_contact, first_contact, pair_contact, position_after, quadratic_roots,
    velocity_after,
};
use crate::queue::{CalendarQueue, MAX_INDEX, Slot, prefetch};
use crate::walls::{Flight, HardWall, Wall};

/// The queue the engine uses: the calendar, which took 10–15 % fewer instructions and fewer
/// cache misses than the indexed heap ([`crate::queue::EventQueue`]; both give the same events
/// in the same order) in the gas at N = 1000 and 25600.
type Queue = CalendarQueue;
use dem_contact::{CollisionBody, CollisionOperator};
use dem_core::{Particle, Vec3, WallFacing, WallMotion};
use serde::{Deserialize, Serialize};

mod snapshot;
pub use snapshot::EventState;

pub mod resting;

/// The number of bodies from which events prefetch for the next ones
/// ([`EventSimulation::prefetch_ahead`]) and the queue files its entries late: about 300 bytes
/// per body (record, links, cells, queue), so from 5 MB, past this machine's 1 MiB L2. In the
/// gas at φ = 0.05 (`dem bench`, BENCHMARKS.md) the first prefetching (four steps, each
/// finding the cells again) lost 25 % at N = 12 800 and 18 % at 25 600 when the L3 was free;
/// the present one costs 500 instructions per event where that cost 850, and with other
/// tenants loading the L3 it gained 1.5x at 12 800 and 1.8x at 25 600 (2026-12-25,
/// afternoon). Below the threshold its instructions cost more than the misses they save
/// (+35 % at N = 1600, where everything is in L2).
const PREFETCH_BODIES: usize = 16384;

/// The smallest gap between two particles at the start, as a fraction of their contact
/// distance ([`EventError::Touching`]).
pub const START_GAP: f64 = 1e-9;

/// Gap below which a body and a moving plane count as touching (length): the largest overlap
/// a wall collision can leave.
pub const WALL_TOLERANCE: f64 = 1e-12;

/// Errors in setting up or running the event-driven engine.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum EventError {
    /// A setting out of range, by name.
    #[error("{name} = {value} is out of range: allowed {allowed}")]
    OutOfRange {
        /// The setting.
        name: &'static str,
        /// Its value.
        value: f64,
        /// What is allowed.
        allowed: &'static str,
    },
    /// Two particles overlap at the start.
    #[error("particles {first} and {second} overlap by {overlap} at the start (hard spheres may touch, not overlap)")]
    Overlap {
        /// The first particle's id.
        first: u64,
        /// The second particle's id.
        second: u64,
        /// The overlap (length).
        overlap: f64,
    },
    /// Two particles touch at the start (their gap below `START_GAP` of the contact
    /// distance): an event-driven run of touching hard spheres can collide without end at one
    /// instant (a row of touching spheres across a periodic box passes momentum round and round).
    #[error(
        "particles {first} and {second} touch at the start (gap {gap} d): hard spheres need a gap of at least {min_gap:e} d between them; place them apart (a random placement, or a lattice wider than the particles)"
    )]
    Touching {
        /// The first particle's id.
        first: u64,
        /// The second particle's id.
        second: u64,
        /// Their gap (length).
        gap: f64,
        /// The smallest gap allowed (length).
        min_gap: f64,
    },
    /// A particle is behind a wall at the start.
    #[error("particle {particle} is behind wall '{wall}' at the start (gap {gap})")]
    BehindWall {
        /// The particle's id.
        particle: u64,
        /// The wall's name.
        wall: String,
        /// The gap (length, negative).
        gap: f64,
    },
    /// A plane's motion gives no finite bound on its acceleration, which the contact search
    /// needs (the curvature of the gap).
    #[error(
        "wall '{wall}' moves with an acceleration bound of {value}: the event-driven contact search needs a finite bound"
    )]
    UnboundedAcceleration {
        /// The plane's name.
        wall: String,
        /// The bound its motion gave (length/time²).
        value: f64,
    },
    /// The clock was asked to go backwards.
    #[error("cannot run to time {target}: the engine is at {now}")]
    Backwards {
        /// The requested time.
        target: f64,
        /// The engine's time.
        now: f64,
    },
    /// A saved state ([`EventState`]) that does not fit the engine's settings or is not
    /// consistent in itself.
    #[error("the saved event-driven state cannot be restored: {reason}")]
    State {
        /// What is wrong.
        reason: String,
    },
}

/// The box: lengths along x, y, z from `origin` (length), each axis periodic or not. Along a
/// non-periodic axis the walls bound the particles and the outer cells extend to infinity.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EventBox {
    /// Lower corner (length).
    pub origin: Vec3,
    /// Side lengths (length).
    pub lengths: Vec3,
    /// Periodic along x, y, z.
    pub periodic: [bool; 3],
}

impl EventBox {
    /// A box periodic along all three axes, from the origin.
    pub fn periodic(lengths: Vec3) -> Self {
        Self { origin: Vec3::zeros(), lengths, periodic: [true; 3] }
    }

    /// A bed's box: periodic along x and y (`lx`, `ly`), bounded along z by walls between
    /// `z_min` and `z_max` (the cells' extent; length).
    pub fn bed(lx: f64, ly: f64, z_min: f64, z_max: f64) -> Self {
        Self {
            origin: Vec3::new(0.0, 0.0, z_min),
            lengths: Vec3::new(lx, ly, z_max - z_min),
            periodic: [true, true, false],
        }
    }
}

/// A horizontal plane the hard spheres collide with: its reference height (length), the side
/// the particles are on and its motion (its acceleration bound is what the contact search
/// needs), the rule of its collisions, and the speed below which a body comes to rest on it.
#[derive(Clone, Debug)]
pub struct HardPlane {
    /// Name, for messages and outputs.
    pub name: String,
    /// Reference height `z₀` (length).
    pub height: f64,
    /// Particles above (`Up`, a base) or below (`Down`, a lid).
    pub facing: WallFacing,
    /// Motion about `height`.
    pub motion: WallMotion,
    /// How its collisions are resolved: by the simulation's rule (the default) or elastic and
    /// smooth (the soft engine's lid).
    pub rule: PlaneRule,
    /// Rest speed `v_rest` (length/time; 0, the default, turns resting off): a body leaving
    /// a collision with this plane slower than this along its normal is put at rest on it,
    /// if the plane is fixed and faces against gravity (`g·n̂ < 0`, a base under gravity);
    /// while such a plane exists, pair collisions slower than the largest such `v_rest` are
    /// elastic and smooth. The rule in full: [`crate::engine::resting`].
    pub rest_speed: f64,
}

/// How a [`HardPlane`]'s collisions are resolved.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum PlaneRule {
    /// The simulation's collision rule, as between particles (with the TC model if on).
    #[default]
    Particles,
    /// Elastic and smooth: the normal velocity relative to the plane reversed, the tangential
    /// velocity and the spin unchanged (the soft engine's smooth elastic lid). Never counted
    /// as a TC collision, since it is elastic and smooth already.
    ElasticSmooth,
}

impl HardPlane {
    /// Height at time `t` (length).
    #[inline]
    pub fn height_at(&self, t: f64) -> f64 {
        self.height + self.motion.displacement(t)
    }

    /// Whether a body can come to rest on this plane under `gravity` (length/time²): resting
    /// is on (`rest_speed > 0`), the plane is fixed and faces against gravity, `s g_z < 0`
    /// with `s = ±1` the side of its particles (a base under downward gravity).
    pub fn supports_rest(&self, gravity: &Vec3) -> bool {
        self.rest_speed > 0.0 && matches!(self.motion, WallMotion::Fixed) && self.facing.sign() * gravity.z < 0.0
    }

    /// Peak acceleration of the motion (length/time²).
    pub fn peak_acceleration(&self) -> f64 {
        match &self.motion {
            WallMotion::Fixed => 0.0,
            &WallMotion::Sinusoidal { amplitude, frequency, .. } => {
                amplitude.abs() * (std::f64::consts::TAU * frequency).powi(2)
            }
            WallMotion::Custom(m) => m.bounds().acceleration,
        }
    }
}

/// A body's stored state: its free flight starts at `time`. The fields a pair search reads of
/// every neighbour (position, velocity, time, radius) fill the record's first cache line (it is
/// aligned to 64 bytes); the second holds all that a cell crossing and the queue read (the
/// counter, cells, crossing and wall predictions), so that a crossing, most of the events of a
/// dilute gas, touches two lines of its body; the third what a collision needs besides.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[repr(C, align(64))]
struct Body {
    position: Vec3,
    velocity: Vec3,
    time: f64,
    radius: f64,
    /// Incremented at every collision: pair contacts predicted before are stale.
    counter: u32,
    /// Its cell, as a flat index, and per axis.
    cell: u32,
    cell_xyz: [u32; 3],
    /// The plane it rests on ([`NONE`]: flying): a resting body's flight has no acceleration
    /// along the plane's normal (the plane's reaction balances gravity's normal component),
    /// so its stored normal velocity is 0 and its height that of contact.
    rest_wall: u32,
    /// Per axis, the time of its next crossing of a face normal to it (∞ if none) and whether
    /// through the upper face: the motion along each axis is independent of the others, so a
    /// crossing changes only its own axis's. The next crossing is the earliest of them
    /// ([`Body::next_crossing`]).
    axis_crossing: [f64; 3],
    /// Its first wall contact before its next crossing (∞ if none), its wall and kind.
    wall_time: f64,
    wall_index: u32,
    axis_up: [bool; 3],
    wall_kind: Kind,
    angular_velocity: Vec3,
    mass: f64,
    id: u64,
    /// Time of the body's last collision (−∞ before the first), for the TC model.
    last_collision: f64,
}

impl Body {
    /// Time of its next cell crossing (∞ if none; the horizon of its wall searches) and the
    /// face, `axis·2 + up` (0 if none): the earliest of its axes' crossings, the lowest axis
    /// at equal times.
    #[inline(always)]
    fn next_crossing(&self) -> (f64, u32) {
        let mut axis = 0;
        for k in 1..3 {
            if self.axis_crossing[k] < self.axis_crossing[axis] {
                axis = k;
            }
        }
        let time = self.axis_crossing[axis];
        (time, if time < f64::INFINITY { (2 * axis + self.axis_up[axis] as usize) as u32 } else { 0 })
    }
}

// The second cache line ends with the wall event's kind; the record is three lines.
const _: () = assert!(std::mem::offset_of!(Body, wall_kind) == 127);

/// What an event is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[repr(u8)]
enum Kind {
    Pair = 0,
    Wall = 1,
    Cell = 2,
    Recheck = 3,
}

impl Kind {
    fn from_code(code: u8) -> Self {
        match code {
            0 => Kind::Pair,
            1 => Kind::Wall,
            2 => Kind::Cell,
            _ => Kind::Recheck,
        }
    }
}

/// Per body, what unlinking it from its cell and taking its earliest pair contact read: one
/// 12-byte record, one cache line for both (they were three arrays, three cache misses at
/// N = 10^5).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Link {
    /// The next and previous bodies of its cell's list ([`NONE`]: none).
    next: u32,
    prev: u32,
    /// The index in its contact list of the earliest contact (the one in the queue when a pair
    /// contact is the body's next event).
    earliest_contact: u32,
}

impl Link {
    const UNLINKED: Link = Link { next: NONE, prev: NONE, earliest_contact: 0 };
}

/// A pair contact a body found: with `partner` at `time`, valid while the partner's counter
/// is still `partner_counter` (the owner's list is emptied when the owner collides).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
struct PairContact {
    time: f64,
    partner: u32,
    partner_counter: u32,
}

/// What [`EventSimulation::prefetch_ahead`] found of an event two ahead, for its last step one
/// event later.
#[derive(Clone, Debug)]
struct Lookahead {
    /// The event's tie word (`u64::MAX`: none): the step is skipped for another event.
    tie: u64,
    /// The occupied cells it will search, whose heads were asked for (flat indices): the
    /// first `len` of at most 2 × 27.
    cells: [u32; 54],
    len: usize,
}

impl Lookahead {
    const NONE: Lookahead = Lookahead { tie: u64::MAX, cells: [0; 54], len: 0 };

    /// Keeps `cell` (the first 54 only: no event searches more).
    #[inline(always)]
    fn keep(&mut self, cell: usize) {
        if let Some(slot) = self.cells.get_mut(self.len) {
            *slot = cell as u32;
            self.len += 1;
        }
    }
}

/// No body: the end of a cell's list.
const NONE: u32 = u32::MAX;

/// Counts of what the engine did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct EventCounts {
    /// Particle–particle collisions.
    pub pair_collisions: u64,
    /// Particle–wall collisions.
    pub wall_collisions: u64,
    /// Collisions made elastic and smooth by the TC model.
    pub tc_collisions: u64,
    /// Cell crossings.
    pub cell_crossings: u64,
    /// Wall searches resumed after an undecided one.
    pub rechecks: u64,
    /// Events popped that were stale.
    pub stale: u64,
    /// Times a body was put at rest on a plane ([`HardPlane::rest_speed`]; at the start
    /// included). Not events: each came with a wall collision or the construction.
    pub rests: u64,
    /// Pair collisions made elastic and smooth for being slower than the planes' largest rest
    /// speed (and not already by the TC model; see [`HardPlane::rest_speed`]).
    pub slow_collisions: u64,
}

impl EventCounts {
    /// All events processed (stale ones not counted).
    pub fn events(&self) -> u64 {
        self.pair_collisions + self.wall_collisions + self.cell_crossings + self.rechecks
    }
}

/// One collision, as the engine made it: for the collision record and the tests.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CollisionRecord {
    /// Time (time).
    pub time: f64,
    /// The first body's particle id.
    pub first: u64,
    /// The second: a particle id, or `None` for wall `wall`.
    pub second: Option<u64>,
    /// The wall's index for a wall collision, in the engine's numbering (the planes, then the
    /// walls of other shapes: [`EventSimulation::wall_name`]).
    pub wall: usize,
    /// Normal from the first body to the second.
    pub normal: Vec3,
    /// The contact point (length): the first body's centre plus its radius along `normal`
    /// (along a periodic axis it may lie up to one radius outside the box).
    pub contact_point: Vec3,
    /// The bodies before.
    pub before: (CollisionBody, CollisionBody),
    /// The bodies after.
    pub after: (CollisionBody, CollisionBody),
    /// Whether it was made elastic and smooth: by the TC model, or as a slow pair collision
    /// while bodies may rest ([`HardPlane::rest_speed`]).
    pub tc: bool,
    /// Whether it stuck (the operator's word; false under TC).
    pub sticking: bool,
}

/// A hard-sphere system run event by event with collision rule `R` (for pairs and walls
/// alike): Walton's operator, or any [`CollisionOperator`]. Its walls are horizontal planes
/// ([`HardPlane`]: a base and a lid, which bodies can rest on) and walls of any shape of type
/// `W` ([`HardWall`]; by default [`Wall`], a plane of any orientation or a vertical cylinder):
/// a static type, so that no wall search goes through dynamic dispatch. Walls are numbered
/// planes first, then the others ([`CollisionRecord::wall`]).
#[derive(Debug)]
pub struct EventSimulation<R, W = Wall> {
    bodies: Vec<Body>,
    walls: Vec<HardPlane>,
    /// The walls of any shape, numbered after the planes.
    shaped: Vec<W>,
    /// Per cell (flat index), the range `cell_shaped[k]..cell_shaped[k + 1]` of
    /// `shaped_list`: the walls of `shaped` a body in the cell can touch
    /// ([`HardWall::reaches`] for the cell's box and the largest radius). Empty without such
    /// walls.
    cell_shaped: Vec<u32>,
    shaped_list: Vec<u32>,
    rule: R,
    gravity: Vec3,
    /// Whether `gravity` is zero (the gas): free flight is then straight.
    weightless: bool,
    /// Whether some plane supports resting ([`HardPlane::supports_rest`]; derived from the
    /// walls at construction): without one no body rests and every flight is under `gravity`.
    can_rest: bool,
    /// The acceleration of a resting body: `gravity` less its component along the (vertical)
    /// normal, `(g_x, g_y, 0)` (length/time²).
    rest_gravity: Vec3,
    /// The approach speed below which a pair collision is elastic and smooth while resting is
    /// on: the largest rest speed of the planes that support resting (length/time; derived from
    /// the walls at construction, 0 without resting).
    slow_speed: f64,
    domain: EventBox,
    /// Half the box length along each periodic axis, infinity along the others (length).
    half_lengths: Vec3,
    cells_per_axis: [u32; 3],
    cell_width: Vec3,
    /// The first body of each cell's list ([`NONE`]: empty); each body's neighbours in its
    /// cell's doubly linked list are in [`Self::links`].
    cell_head: Vec<u32>,
    /// One bit per cell (flat index), set while its list is not empty: a search skips the
    /// empty cells among the 27 without reading their heads. At low density most are empty
    /// (0.1 bodies per cell at φ = 0.05) and reading their heads was a fifth of the engine's
    /// cache misses at N = 25 600; the bits of a million cells take 128 KiB, the heads 4 MiB.
    occupied: Vec<u64>,
    /// Each body's cell links and earliest contact.
    links: Vec<Link>,
    /// Each body's pair contacts found since its last collision.
    contacts: Vec<Vec<PairContact>>,
    queue: Queue,
    /// Whether events ask the memory ahead for what the next ones read
    /// ([`Self::prefetch_ahead`]): only where the bodies' records outgrow the caches (below
    /// [`PREFETCH_BODIES`] the hints cost more instructions than the misses they save).
    prefetching: bool,
    /// The cells [`Self::prefetch_ahead`] found for the event two ahead, boxed so that it can
    /// be taken out (a pointer's move, not a copy of its 232 bytes) while the rest is read.
    lookahead: Option<Box<Lookahead>>,
    now: f64,
    collapse_time: f64,
    counts: EventCounts,
    record: Option<Vec<CollisionRecord>>,
}

/// The two roots of `½ a t² + v t + c = 0` in order, if real.
fn roots(a: f64, v: f64, c: f64) -> Option<(f64, f64)> {
    quadratic_roots(0.5 * a, v, c)
}

impl<R: CollisionOperator> EventSimulation<R, Wall> {
    /// A system of `particles` (solid spheres: their radius and mass are used, spins kept) in
    /// `domain` with `walls`, under `gravity` (length/time²), colliding by `rule`; with
    /// `collapse_time > 0` the TC model of Luding and McNamara (1998): a collision of a body
    /// that collided less than `collapse_time` before is elastic and smooth. Refuses
    /// overlapping particles, particles behind a wall, and a box narrower than three largest
    /// diameters along a periodic axis. Walls of other shapes: [`EventSimulation::with_walls`].
    pub fn new(
        particles: &[Particle],
        domain: EventBox,
        walls: Vec<HardPlane>,
        gravity: Vec3,
        rule: R,
        collapse_time: f64,
    ) -> Result<Self, EventError> {
        Self::with_walls(particles, domain, walls, Vec::new(), gravity, rule, collapse_time)
    }
}

impl<R: CollisionOperator, W: HardWall> EventSimulation<R, W> {
    /// [`EventSimulation::new`] with walls of any shape besides the planes: `shaped`, numbered
    /// after `walls`. Refuses a particle behind one of them at the start.
    #[allow(clippy::too_many_arguments)]
    pub fn with_walls(
        particles: &[Particle],
        domain: EventBox,
        walls: Vec<HardPlane>,
        shaped: Vec<W>,
        gravity: Vec3,
        rule: R,
        collapse_time: f64,
    ) -> Result<Self, EventError> {
        let diameter = particles.iter().map(|p| 2.0 * p.radius).fold(0.0, f64::max);
        let mut sim = Self::empty(particles.len(), diameter, domain, walls, shaped, gravity, rule, collapse_time)?;
        for p in particles {
            let mut position = p.position;
            sim.wrap(&mut position);
            let mut body = Body {
                position,
                velocity: p.velocity,
                time: 0.0,
                radius: p.radius,
                counter: 0,
                cell: 0,
                cell_xyz: [0; 3],
                axis_crossing: [f64::INFINITY; 3],
                axis_up: [false; 3],
                rest_wall: NONE,
                wall_time: f64::INFINITY,
                wall_kind: Kind::Wall,
                wall_index: 0,
                angular_velocity: p.angular_velocity,
                mass: p.mass(),
                id: p.id,
                last_collision: f64::NEG_INFINITY,
            };
            body.cell_xyz = sim.cell_of(&position);
            body.cell = sim.flat(body.cell_xyz);
            let i = sim.bodies.len();
            sim.bodies.push(body);
            sim.link(i);
        }
        sim.check_start()?;
        if sim.can_rest {
            for i in 0..sim.bodies.len() {
                sim.rest_at_start(i);
            }
        }
        for i in 0..sim.bodies.len() {
            sim.predict(i);
        }
        Ok(sim)
    }

    /// The engine with room for `n` bodies of largest diameter `diameter` and none placed:
    /// the cell grid, the lists and the queue, the settings checked.
    #[allow(clippy::too_many_arguments)]
    fn empty(
        n: usize,
        diameter: f64,
        domain: EventBox,
        walls: Vec<HardPlane>,
        shaped: Vec<W>,
        gravity: Vec3,
        rule: R,
        collapse_time: f64,
    ) -> Result<Self, EventError> {
        if !(collapse_time >= 0.0 && collapse_time.is_finite()) {
            return Err(EventError::OutOfRange { name: "tc", value: collapse_time, allowed: "a finite time >= 0" });
        }
        if n > MAX_INDEX as usize || walls.len() + shaped.len() > MAX_INDEX as usize {
            return Err(EventError::OutOfRange {
                name: "particles",
                value: n as f64,
                allowed: "at most 2^31 - 1 particles and walls",
            });
        }
        let mut cells_per_axis = [1u32; 3];
        let mut cell_width = Vec3::zeros();
        for k in 0..3 {
            let length = domain.lengths[k];
            if !(length > 0.0 && length.is_finite()) {
                return Err(EventError::OutOfRange {
                    name: "box length",
                    value: length,
                    allowed: "a finite length > 0",
                });
            }
            let n = if diameter > 0.0 { (length / diameter).floor().min(1.0e6) as u32 } else { 1 };
            if domain.periodic[k] && n < 3 {
                return Err(EventError::OutOfRange {
                    name: "periodic box length",
                    value: length,
                    allowed: "at least three largest particle diameters",
                });
            }
            cells_per_axis[k] = n.max(1);
            cell_width[k] = length / cells_per_axis[k] as f64;
        }
        let cell_count = cells_per_axis.iter().map(|&n| n as usize).product();
        let (cell_shaped, shaped_list) = shaped_cells(&shaped, &domain, cells_per_axis, cell_width, 0.5 * diameter);
        let mut sim = Self {
            bodies: Vec::with_capacity(n),
            walls,
            shaped,
            cell_shaped,
            shaped_list,
            rule,
            gravity,
            weightless: gravity == Vec3::zeros(),
            can_rest: false,
            rest_gravity: Vec3::zeros(),
            slow_speed: 0.0,
            domain,
            half_lengths: Vec3::from_fn(
                |k, _| if domain.periodic[k] { 0.5 * domain.lengths[k] } else { f64::INFINITY },
            ),
            cells_per_axis,
            cell_width,
            cell_head: vec![NONE; cell_count],
            occupied: vec![0; cell_count.div_ceil(64)],
            links: vec![Link::UNLINKED; n],
            contacts: vec![Vec::new(); n],
            queue: Queue::new(n),
            prefetching: n >= PREFETCH_BODIES,
            lookahead: Some(Box::new(Lookahead::NONE)),
            now: 0.0,
            collapse_time,
            counts: EventCounts::default(),
            record: None,
        };
        sim.check_rest_speeds()?;
        for plane in &sim.walls {
            let value = plane.peak_acceleration();
            if !(value >= 0.0 && value.is_finite()) {
                return Err(EventError::UnboundedAcceleration { wall: plane.name.clone(), value });
            }
        }
        sim.set_up_resting();
        sim.queue.set_prefetching(sim.prefetching);
        sim.queue.split_far_blocks(sim.prefetching);
        Ok(sim)
    }

    /// Keeps a record of every collision from now on ([`EventSimulation::take_collisions`]).
    pub fn record_collisions(&mut self, on: bool) {
        self.record = on.then(Vec::new);
    }

    /// The collisions recorded since the last call.
    pub fn take_collisions(&mut self) -> Vec<CollisionRecord> {
        self.record.as_mut().map(std::mem::take).unwrap_or_default()
    }

    /// The engine's clock (time).
    pub fn time(&self) -> f64 {
        self.now
    }

    /// What the engine has done.
    pub fn counts(&self) -> EventCounts {
        self.counts
    }

    /// The planes (walls `0..walls().len()`).
    pub fn walls(&self) -> &[HardPlane] {
        &self.walls
    }

    /// The walls of other shapes (walls `walls().len()..`, in this order).
    pub fn shaped_walls(&self) -> &[W] {
        &self.shaped
    }

    /// The name of wall `w` in the engine's numbering (planes, then the other walls).
    pub fn wall_name(&self, w: usize) -> &str {
        match self.walls.get(w) {
            Some(plane) => &plane.name,
            None => self.shaped[w - self.walls.len()].name(),
        }
    }

    /// The particles at time `t` (≥ the clock; length, time), as copies advanced in free
    /// flight: the stored states are not touched, so taking them changes nothing of the run.
    /// Positions along periodic axes may lie up to one flight outside the box.
    pub fn particles_at(&self, t: f64) -> Vec<Particle> {
        self.bodies
            .iter()
            .map(|b| {
                let dt = t - b.time;
                let g = self.body_gravity(b);
                let mut p = Particle::solid_sphere(
                    b.id,
                    position_after(&b.position, &b.velocity, g, dt),
                    velocity_after(&b.velocity, g, dt),
                    b.radius,
                    b.mass,
                );
                p.angular_velocity = b.angular_velocity;
                p
            })
            .collect()
    }

    /// Processes events up to time `t_end` and sets the clock to it.
    pub fn run_until(&mut self, t_end: f64) -> Result<(), EventError> {
        if t_end < self.now {
            return Err(EventError::Backwards { target: t_end, now: self.now });
        }
        while let Some(slot) = self.queue.top() {
            if slot.time > t_end {
                break;
            }
            self.run_top(slot);
        }
        self.now = t_end;
        Ok(())
    }

    /// Processes events up to time `t_end` while fewer than `event_limit` events in all
    /// ([`EventCounts::events`]) have run. Returns `true` when it reached `t_end` (the clock is
    /// then `t_end`), `false` when it stopped at the limit (the clock at the last event run,
    /// the next event not yet popped). Stopping here and going on with [`Self::run_until`]
    /// runs the same events as one call of it: a stop changes nothing of the trajectory.
    pub fn run_until_or_after(&mut self, t_end: f64, event_limit: u64) -> Result<bool, EventError> {
        if t_end < self.now {
            return Err(EventError::Backwards { target: t_end, now: self.now });
        }
        while let Some(slot) = self.queue.top() {
            if slot.time > t_end {
                break;
            }
            if self.counts.events() >= event_limit {
                return Ok(false);
            }
            self.run_top(slot);
        }
        self.now = t_end;
        Ok(true)
    }

    /// Processes the next `n` valid events (stale ones are skipped and not counted); returns
    /// how many ran (fewer if the queue ran dry).
    pub fn run_events(&mut self, n: u64) -> u64 {
        let mut done = 0;
        while done < n {
            let Some(slot) = self.queue.top() else { break };
            if self.run_top(slot) {
                done += 1;
            }
        }
        done
    }

    /// Runs `slot`, the queue's top ([`Self::process`]), having first asked the memory for
    /// what the next events will read ([`Self::prefetch_ahead`]) where the system outgrows the
    /// caches.
    #[inline]
    fn run_top(&mut self, slot: Slot) -> bool {
        if self.prefetching {
            self.prefetch_ahead();
        }
        self.process(slot.owner(), slot.time, Kind::from_code(slot.kind()), slot.second() as usize)
    }

    /// Asks the memory, without waiting, for what the next three events in the queue will
    /// read, one step further for each event closer: the owners of successive events are
    /// random in memory, and at N = 10^5 each event waited on a chain of misses (its owner's
    /// record, then the cells it enters, then the bodies in them), each about 150 ns on this
    /// machine. Each step reads only what the step before asked for, one event earlier:
    /// 1. three events ahead: the owner's record, links, contact list and place in the queue;
    ///    a pair's partner's too (its entry is replaced after the collision);
    /// 2. two ahead: the cells the event will search (a crossing's slab of new neighbour
    ///    cells, a pair collision's 27 about each body), of which the occupied ones' heads
    ///    are asked for and kept in [`Lookahead`]; the cells a crossing leaves and enters;
    ///    the partner's bucket;
    /// 3. one ahead: the first body of each cell kept, the owner's first contact, the
    ///    partner's queue entry.
    ///
    /// The cells are found once per event, in step 2 (finding them again in every step cost
    /// 700 instructions per event, as much as the crossing itself).
    ///
    /// Only hints: an event that turns out stale or is overtaken by a new one costs a few
    /// wasted loads, and the results never depend on them.
    fn prefetch_ahead(&mut self) {
        let Some(mut look) = self.lookahead.take() else { return };
        self.prefetch_with(&mut look);
        self.lookahead = Some(look);
    }

    /// [`Self::prefetch_ahead`]'s work, with its [`Lookahead`] taken out.
    #[inline(always)]
    fn prefetch_with(&self, look: &mut Lookahead) {
        let upcoming = |k: usize| self.queue.upcoming(k).copied();
        if let Some(next) = upcoming(1) {
            let o = next.owner();
            if let Some(first) = self.contacts[o].first() {
                prefetch(first);
            }
            if next.tie == look.tie {
                for &cell in &look.cells[..look.len] {
                    let head = self.cell_head[cell as usize];
                    if head != NONE {
                        prefetch(&self.bodies[head as usize]);
                        prefetch(&self.links[head as usize]);
                    }
                }
            }
            if Kind::from_code(next.kind()) == Kind::Pair {
                self.queue.prefetch_entry_of(next.second() as usize);
            }
        }
        (look.tie, look.len) = (u64::MAX, 0);
        if let Some(event) = upcoming(2) {
            let (o, second) = (event.owner(), event.second());
            let mut keep = |cell: usize| {
                prefetch(&self.cell_head[cell]);
                look.keep(cell);
            };
            match Kind::from_code(event.kind()) {
                Kind::Cell => {
                    prefetch(&self.cell_head[self.bodies[o].cell as usize]);
                    if let Some(new) = self.entered_cell(o, second) {
                        prefetch(&self.cell_head[self.flat(new) as usize]);
                        let (axis, up) = ((second / 2) as usize, second % 2 == 1);
                        self.for_each_new_cell(self.bodies[o].cell_xyz, new, axis, up, |cell| {
                            if self.is_occupied(cell) {
                                keep(cell);
                            }
                        });
                    }
                }
                Kind::Pair => {
                    let j = second as usize;
                    self.queue.prefetch_bucket_of(j);
                    self.for_each_occupied_neighbour_cell(self.bodies[o].cell_xyz, &mut keep);
                    self.for_each_occupied_neighbour_cell(self.bodies[j].cell_xyz, &mut keep);
                }
                Kind::Wall | Kind::Recheck => {}
            }
            look.tie = event.tie;
        }
        if let Some(event) = upcoming(3) {
            let o = event.owner();
            let kind = Kind::from_code(event.kind());
            prefetch(&self.bodies[o]);
            prefetch(&self.bodies[o].axis_crossing);
            prefetch(&self.links[o]);
            prefetch(&self.contacts[o]);
            self.queue.prefetch_place(o);
            if kind == Kind::Pair {
                // A collision reads the third line too (spin, mass), and the partner's.
                prefetch(&self.bodies[o].mass);
                let j = event.second() as usize;
                prefetch(&self.bodies[j]);
                prefetch(&self.bodies[j].axis_crossing);
                prefetch(&self.bodies[j].mass);
                prefetch(&self.links[j]);
                prefetch(&self.contacts[j]);
                self.queue.prefetch_place(j);
            }
        }
    }

    /// The cell body `i` enters through `face` (`axis·2 + up`) of its cell, as [`Self::cross`]
    /// finds it (`None` for a code that is not a face).
    #[inline]
    fn entered_cell(&self, i: usize, face: u32) -> Option<[u32; 3]> {
        let (axis, up) = ((face / 2) as usize, face % 2 == 1);
        if axis > 2 {
            return None;
        }
        let old = self.bodies[i].cell_xyz;
        let mut new = old;
        let n = self.cells_per_axis[axis];
        new[axis] = match (up, self.domain.periodic[axis]) {
            // (Compares, not remainders: an integer division costs tens of cycles.)
            (true, true) => {
                if old[axis] + 1 == n {
                    0
                } else {
                    old[axis] + 1
                }
            }
            (false, true) => {
                if old[axis] == 0 {
                    n - 1
                } else {
                    old[axis] - 1
                }
            }
            (true, false) => (old[axis] + 1).min(n - 1),
            (false, false) => old[axis].saturating_sub(1),
        };
        Some(new)
    }

    /// The wrapped position along periodic axes.
    fn wrap(&self, position: &mut Vec3) {
        for k in 0..3 {
            if self.domain.periodic[k] {
                let length = self.domain.lengths[k];
                let origin = self.domain.origin[k];
                let mut x = (position[k] - origin).rem_euclid(length);
                if x >= length {
                    x = 0.0;
                }
                position[k] = origin + x;
            }
        }
    }

    fn cell_of(&self, position: &Vec3) -> [u32; 3] {
        let mut c = [0u32; 3];
        for k in 0..3 {
            let n = self.cells_per_axis[k] as i64;
            let index = ((position[k] - self.domain.origin[k]) / self.cell_width[k]).floor() as i64;
            c[k] = index.clamp(0, n - 1) as u32;
        }
        c
    }

    #[inline]
    fn flat(&self, c: [u32; 3]) -> u32 {
        let [nx, ny, _] = self.cells_per_axis;
        c[0] + nx * (c[1] + ny * c[2])
    }

    /// Puts body `i` at the head of its cell's list.
    fn link(&mut self, i: usize) {
        let cell = self.bodies[i].cell as usize;
        let head = self.cell_head[cell];
        self.links[i].next = head;
        self.links[i].prev = NONE;
        if head != NONE {
            self.links[head as usize].prev = i as u32;
        } else {
            self.mark_occupied(cell, true);
        }
        self.cell_head[cell] = i as u32;
    }

    /// Whether cell `cell`'s list has a body ([`Self::occupied`]).
    #[inline(always)]
    fn is_occupied(&self, cell: usize) -> bool {
        self.occupied[cell / 64] & (1 << (cell % 64)) != 0
    }

    /// Sets (`on`) or clears cell `cell`'s bit in [`Self::occupied`].
    #[inline(always)]
    fn mark_occupied(&mut self, cell: usize, on: bool) {
        let (word, bit) = (&mut self.occupied[cell / 64], 1u64 << (cell % 64));
        if on { *word |= bit } else { *word &= !bit }
    }

    /// Takes body `i` out of its cell's list.
    fn unlink(&mut self, i: usize) {
        let Link { prev, next, .. } = self.links[i];
        if prev == NONE {
            let cell = self.bodies[i].cell as usize;
            self.cell_head[cell] = next;
            if next == NONE {
                self.mark_occupied(cell, false);
            }
        } else {
            self.links[prev as usize].next = next;
        }
        if next != NONE {
            self.links[next as usize].prev = prev;
        }
    }

    /// Position and velocity of body `i` at time `t`.
    #[inline]
    fn state_at(&self, i: usize, t: f64) -> (Vec3, Vec3) {
        let b = &self.bodies[i];
        let dt = t - b.time;
        if self.weightless {
            // The same flight without the terms in g = 0 (they add zeros).
            return (b.position + b.velocity * dt, b.velocity);
        }
        let g = self.body_gravity(b);
        (position_after(&b.position, &b.velocity, g, dt), velocity_after(&b.velocity, g, dt))
    }

    /// The periodic image of `r` nearest the origin, for separations of bodies whose stored
    /// positions lie within a box length of each other (they are wrapped at every crossing of
    /// a periodic face): one conditional shift per axis, no rounding call.
    #[inline]
    fn minimum_image(&self, mut r: Vec3) -> Vec3 {
        for k in 0..3 {
            // Half lengths are infinite along a non-periodic axis: never shifted there.
            let (length, half) = (self.domain.lengths[k], self.half_lengths[k]);
            if r[k] > half {
                r[k] -= length;
            } else if r[k] < -half {
                r[k] += length;
            }
        }
        r
    }

    /// No overlapping pair, no particle behind a wall.
    fn check_start(&self) -> Result<(), EventError> {
        for i in 0..self.bodies.len() {
            let mut found = Ok(());
            self.for_each_neighbour_cell(self.bodies[i].cell_xyz, |cell| {
                let mut j = self.cell_head[cell];
                while j != NONE && found.is_ok() {
                    let k = j as usize;
                    j = self.links[k].next;
                    if k <= i {
                        continue;
                    }
                    let (a, b) = (&self.bodies[i], &self.bodies[k]);
                    let r = self.minimum_image(b.position - a.position);
                    let contact = a.radius + b.radius;
                    let overlap = contact - r.norm();
                    let (first, second) = if a.id < b.id { (a.id, b.id) } else { (b.id, a.id) };
                    if overlap > 0.0 {
                        found = Err(EventError::Overlap { first, second, overlap });
                    } else if -overlap < START_GAP * contact {
                        found = Err(EventError::Touching {
                            first,
                            second,
                            gap: -overlap + 0.0,
                            min_gap: START_GAP * contact,
                        });
                    }
                }
            });
            found?;
            for wall in &self.walls {
                let b = &self.bodies[i];
                let gap = wall.facing.sign() * (b.position.z - wall.height_at(0.0)) - b.radius;
                if gap < 0.0 {
                    return Err(EventError::BehindWall { particle: b.id, wall: wall.name.clone(), gap });
                }
            }
            for wall in &self.shaped {
                let b = &self.bodies[i];
                let gap = wall.gap(&b.position, b.radius, 0.0);
                // `!(gap >= 0)`: a NaN gap (a wall of one's own gone wrong) is refused too.
                if gap < 0.0 || gap.is_nan() {
                    return Err(EventError::BehindWall { particle: b.id, wall: wall.name().to_string(), gap });
                }
            }
        }
        Ok(())
    }

    /// The cells along axis `k` about index `c`: the three about it (fewer at the ends of a
    /// non-periodic axis; each once).
    #[inline]
    fn axis_cells(&self, k: usize, c: u32) -> ([u32; 3], usize) {
        let n = self.cells_per_axis[k];
        if self.domain.periodic[k] {
            // At least three cells along a periodic axis (checked at construction).
            let below = if c == 0 { n - 1 } else { c - 1 };
            let above = if c + 1 == n { 0 } else { c + 1 };
            return ([below, c, above], 3);
        }
        let (mut out, mut m) = ([0u32; 3], 0);
        if c > 0 {
            out[m] = c - 1;
            m += 1;
        }
        out[m] = c;
        m += 1;
        if c + 1 < n {
            out[m] = c + 1;
            m += 1;
        }
        (out, m)
    }

    /// Calls `f` with each distinct row of the 27 cells about `centre`: the flat index of the
    /// row's cell at x = 0 and the x indices of its cells (three, fewer at the ends of a
    /// non-periodic axis), rows in z then y order.
    #[inline(always)]
    fn for_each_neighbour_row(&self, centre: [u32; 3], mut f: impl FnMut(usize, &[u32])) {
        let (xs, nx) = self.axis_cells(0, centre[0]);
        let (ys, ny) = self.axis_cells(1, centre[1]);
        let (zs, nz) = self.axis_cells(2, centre[2]);
        // Flat index x + nx (y + ny z), the row and layer offsets taken once.
        let [sx, sy, _] = self.cells_per_axis;
        for &z in &zs[..nz] {
            let layer = z * sy;
            for &y in &ys[..ny] {
                f(((layer + y) * sx) as usize, &xs[..nx]);
            }
        }
    }

    /// Calls `f` with each distinct cell of the 27 about `centre`.
    #[inline]
    fn for_each_neighbour_cell(&self, centre: [u32; 3], mut f: impl FnMut(usize)) {
        self.for_each_neighbour_row(centre, |row, xs| {
            for &x in xs {
                f(row + x as usize);
            }
        });
    }

    /// Calls `f` with each occupied cell of the 27 about `centre`, in the order of
    /// [`Self::for_each_neighbour_cell`]: a row of three cells in a row of the grid is read as
    /// three bits of [`Self::occupied`] at once (at φ = 0.05 nine of ten cells are empty).
    #[inline]
    fn for_each_occupied_neighbour_cell(&self, centre: [u32; 3], mut f: impl FnMut(usize)) {
        self.for_each_neighbour_row(centre, |row, xs| {
            // Bit k: whether cell `row + xs[k]` is occupied; three x cells in ascending order
            // (not across a periodic face) are three bits of one or two words.
            let mut bits = if xs.len() == 3 && xs[0] + 2 == xs[2] {
                self.occupancy_bits(row + xs[0] as usize)
            } else {
                xs.iter().enumerate().fold(0, |bits, (k, &x)| bits | (self.is_occupied(row + x as usize) as u64) << k)
            };
            // One call of `f` in the loop, so that it is inlined once.
            while bits != 0 {
                f(row + xs[bits.trailing_zeros() as usize] as usize);
                bits &= bits - 1;
            }
        });
    }

    /// The occupancy bits of cells `first`, `first + 1` and `first + 2` (the last two need
    /// not be in the same word of [`Self::occupied`]; `first + 2` is a cell of the grid).
    #[inline(always)]
    fn occupancy_bits(&self, first: usize) -> u64 {
        let (word, bit) = (first / 64, first % 64);
        let low = self.occupied[word] >> bit;
        let bits = if bit > 61 { low | (self.occupied[word + 1] << (64 - bit)) } else { low };
        bits & 0b111
    }

    /// Calls `f` with each cell that is among the 27 about `new` but not among those about
    /// `old`, where `new` is `old`'s neighbour along `axis` (`up`: above it): the slab of 9
    /// (fewer at the ends of a non-periodic axis) one further along `axis`, none where it
    /// wraps back into the old 27 (a periodic axis of three cells).
    #[inline]
    fn for_each_new_cell(&self, old: [u32; 3], new: [u32; 3], axis: usize, up: bool, mut f: impl FnMut(usize)) {
        let n = self.cells_per_axis[axis];
        let c = new[axis];
        let far = if self.domain.periodic[axis] {
            let far = if up {
                if c + 1 == n { 0 } else { c + 1 }
            } else if c == 0 {
                n - 1
            } else {
                c - 1
            };
            // Already adjacent to the old cell: a periodic axis of three cells.
            let o = old[axis];
            let adjacent =
                far == o || far == if o + 1 == n { 0 } else { o + 1 } || far == if o == 0 { n - 1 } else { o - 1 };
            if adjacent {
                return;
            }
            far
        } else if up {
            if c + 1 >= n {
                return;
            }
            c + 1
        } else {
            if c == 0 {
                return;
            }
            c - 1
        };
        // The slab's flat indices: the stride of each axis times its index, summed.
        let [sx, sy, _] = self.cells_per_axis;
        let stride = [1, sx, sx * sy];
        let (a1, a2) = ((axis + 1) % 3, (axis + 2) % 3);
        let base = far * stride[axis];
        let (us, nu) = self.axis_cells(a1, new[a1]);
        let (ws, nw) = self.axis_cells(a2, new[a2]);
        for &w in &ws[..nw] {
            let plane = base + w * stride[a2];
            for &u in &us[..nu] {
                f((plane + u * stride[a1]) as usize);
            }
        }
    }

    /// Predicts body `i`'s events afresh from the clock on (after its collision): its next
    /// cell crossing, its first contact with a wall it can reach before that crossing, and its
    /// pair contacts with the bodies of the 27 cells about it; queues the earliest.
    fn predict(&mut self, i: usize) {
        self.predict_crossing(i);
        self.predict_walls(i, self.now);
        if self.can_rest {
            self.search_neighbours_resting(i);
        } else {
            let mut found = std::mem::take(&mut self.contacts[i]);
            found.clear();
            let me = self.state_at(i, self.now);
            self.for_each_occupied_neighbour_cell(self.bodies[i].cell_xyz, |cell| {
                self.search_cell(i, &me, cell, &mut found)
            });
            self.contacts[i] = found;
        }
        self.schedule(i);
    }

    /// Adds the contacts of body `i` (position and velocity `me` at the clock) with the bodies
    /// of `cell` (`i` excepted) to `found`.
    #[inline(always)]
    fn search_cell(&self, i: usize, me: &(Vec3, Vec3), cell: usize, found: &mut Vec<PairContact>) {
        let mut j = self.cell_head[cell];
        let now = self.now;
        let (pi, vi) = me;
        let ri = self.bodies[i].radius;
        while j != NONE {
            let k = j as usize;
            j = self.links[k].next;
            if k == i {
                continue;
            }
            let (pj, vj) = self.state_at(k, now);
            let r = self.minimum_image(pj - pi);
            let b = &self.bodies[k];
            if let Some(t) = pair_contact(&r, &(vj - vi), ri + b.radius) {
                found.push(PairContact { time: now + t, partner: k as u32, partner_counter: b.counter });
            }
        }
    }

    /// Queues body `i`'s earliest event: of its crossing, its wall event and its pair contacts
    /// (at equal times in the queue's order: pair, wall, crossing; the smaller partner first).
    fn schedule(&mut self, i: usize) {
        let b = &self.bodies[i];
        let (crossing, face) = b.next_crossing();
        let (mut time, mut kind, mut second) = (crossing, Kind::Cell, face);
        if b.wall_time <= time {
            (time, kind, second) = (b.wall_time, b.wall_kind, b.wall_index);
        }
        let list = &self.contacts[i];
        let mut earliest = None;
        for (k, c) in list.iter().enumerate() {
            let better = match earliest {
                None => c.time <= time,
                Some((t, p, _)) => c.time < t || (c.time == t && c.partner < p),
            };
            if better {
                earliest = Some((c.time, c.partner, k));
            }
        }
        if let Some((t, p, k)) = earliest {
            (time, kind, second) = (t, Kind::Pair, p);
            self.links[i].earliest_contact = k as u32;
        }
        self.queue.set(i, time, kind as u8, second);
    }

    /// The next face crossing of body `i`'s cell (the outer faces of a non-periodic axis are
    /// none: those cells extend to infinity), recorded with its face; also the horizon of the
    /// body's wall searches. After a collision all three axes are predicted again
    /// ([`Self::predict_axis`]), after a crossing only its own; at equal times the lowest axis.
    fn predict_crossing(&mut self, i: usize) {
        for k in 0..3 {
            self.predict_axis(i, k);
        }
    }

    /// Body `i`'s next crossing of a face normal to axis `k`, from the clock.
    #[inline]
    fn predict_axis(&mut self, i: usize, k: usize) {
        let now = self.now;
        let n = self.cells_per_axis[k];
        let periodic = self.domain.periodic[k];
        let b = &self.bodies[i];
        let exit = if n == 1 && !periodic {
            None
        } else {
            // The coordinate and speed along k at the clock (the free flight of one axis).
            let dt = now - b.time;
            // A resting body has no acceleration along the (vertical) normal of its plane.
            // (Checked only where bodies can rest: the field is read only then.)
            let g = if k == 2 && self.can_rest && b.rest_wall != NONE { 0.0 } else { self.gravity[k] };
            let x = b.position[k] + b.velocity[k] * dt + g * (0.5 * dt * dt);
            let v = b.velocity[k] + g * dt;
            let c = b.cell_xyz[k];
            let lo = self.domain.origin[k] + c as f64 * self.cell_width[k];
            let hi = lo + self.cell_width[k];
            let (has_lo, has_hi) = (periodic || c > 0, periodic || c + 1 < n);
            face_exit(x, v, g, lo, hi, has_lo, has_hi)
        };
        let b = &mut self.bodies[i];
        (b.axis_crossing[k], b.axis_up[k]) = exit.map_or((f64::INFINITY, false), |(t, up)| (now + t, up));
    }

    /// Body `i`'s first contact with a wall whose cells it is in, from time `from` to its next
    /// cell crossing: a wall event, or a recheck where the search stopped undecided; recorded
    /// in the body (at infinity if none).
    #[inline]
    fn predict_walls(&mut self, i: usize, from: f64) {
        // Without walls the body's wall time stays at infinity, where it started.
        if !self.walls.is_empty() || !self.shaped.is_empty() {
            self.search_walls(i, from);
        }
    }

    /// [`Self::predict_walls`] with walls.
    fn search_walls(&mut self, i: usize, from: f64) {
        let mut best: Option<(f64, Kind, usize)> = None;
        {
            let cz = self.bodies[i].cell_xyz[2] as f64;
            let (cell_lo, cell_hi) =
                (self.domain.origin.z + cz * self.cell_width.z, self.domain.origin.z + (cz + 1.0) * self.cell_width.z);
            let body = &self.bodies[i];
            let horizon = body.next_crossing().0;
            let gravity_z = self.body_gravity(body).z;
            for (w, wall) in self.walls.iter().enumerate() {
                if w as u32 == body.rest_wall {
                    continue; // resting on it: no contact until a collision lifts it off
                }
                // Reached from the cells a centre at contact can be in: a centre R above the
                // base's highest position or below it, R below the lid's lowest (the outer cells
                // extend to infinity, so the lowest cell always reaches a base).
                let reach = wall.motion.peak_displacement() + body.radius;
                let reachable = match wall.facing {
                    WallFacing::Up => cell_lo <= wall.height + reach || cz == 0.0,
                    WallFacing::Down => cell_hi >= wall.height - reach || cz + 1.0 == self.cells_per_axis[2] as f64,
                };
                if !reachable {
                    continue;
                }
                let gap = PlaneGap { body, wall, gravity: gravity_z, peak: wall.peak_acceleration() };
                let found = if matches!(wall.motion, WallMotion::Fixed) {
                    gap.first_contact_fixed(from).map_or(Contact::None, Contact::At)
                } else {
                    first_contact(&gap, from, horizon, WALL_TOLERANCE)
                };
                let (time, kind) = match found {
                    Contact::At(t) => (t, Kind::Wall),
                    Contact::Undecided(t) => (t, Kind::Recheck),
                    Contact::None => continue,
                };
                if time <= horizon && best.is_none_or(|(b, _, _)| time < b) {
                    best = Some((time, kind, w));
                }
            }
            if !self.shaped.is_empty() {
                // The walls of other shapes the body's cell can reach, searched along its
                // actual flight (a resting body's has no vertical acceleration).
                let flight = Flight {
                    position: body.position,
                    velocity: body.velocity,
                    time: body.time,
                    radius: body.radius,
                    gravity: *self.body_gravity(body),
                };
                let cell = body.cell as usize;
                let reachable = self.cell_shaped[cell] as usize..self.cell_shaped[cell + 1] as usize;
                for &k in &self.shaped_list[reachable] {
                    let (time, kind) = match self.shaped[k as usize].first_contact(&flight, from, horizon) {
                        Contact::At(t) => (t, Kind::Wall),
                        Contact::Undecided(t) => (t, Kind::Recheck),
                        Contact::None => continue,
                    };
                    if time <= horizon && best.is_none_or(|(b, _, _)| time < b) {
                        best = Some((time, kind, self.walls.len() + k as usize));
                    }
                }
            }
        }
        let b = &mut self.bodies[i];
        (b.wall_time, b.wall_kind, b.wall_index) = match best {
            Some((t, kind, w)) => (t, kind, w as u32),
            None => (f64::INFINITY, Kind::Wall, 0),
        };
    }

    /// Moves body `i`'s stored state to time `t` in free flight.
    fn advance(&mut self, i: usize, t: f64) {
        let (p, v) = self.state_at(i, t);
        let b = &mut self.bodies[i];
        b.position = p;
        b.velocity = v;
        b.time = t;
    }

    fn collision_body(&self, i: usize) -> CollisionBody {
        let b = &self.bodies[i];
        CollisionBody::solid_sphere(b.radius, b.mass, b.velocity, b.angular_velocity)
    }

    /// Runs body `i`'s next event (at `time`, of `kind` with `second`) if it is still valid;
    /// returns whether it was. A pair contact whose partner has collided since is dropped from
    /// the body's list and its next event queued instead.
    fn process(&mut self, i: usize, time: f64, kind: Kind, second: usize) -> bool {
        if kind == Kind::Pair {
            let k = self.links[i].earliest_contact as usize;
            let contact = self.contacts[i][k];
            if contact.partner_counter != self.bodies[second].counter {
                self.counts.stale += 1;
                self.contacts[i].swap_remove(k);
                self.schedule(i);
                return false;
            }
        }
        self.now = time;
        match kind {
            Kind::Pair => self.collide_pair(i, second),
            Kind::Wall => self.collide_wall(i, second),
            Kind::Cell => self.cross(i, second / 2, second % 2 == 1),
            Kind::Recheck => {
                self.counts.rechecks += 1;
                self.predict_walls(i, time);
                self.schedule(i);
            }
        }
        true
    }

    fn tc_applies(&self, bodies: &[usize]) -> bool {
        self.collapse_time > 0.0
            && bodies.iter().any(|&b| self.now - self.bodies[b].last_collision < self.collapse_time)
    }

    /// The bodies after their collision along `normal`: elastic and smooth under the TC model
    /// (never sticking), else the rule's; and whether it stuck.
    fn resolve(
        &self,
        first: &CollisionBody,
        second: &CollisionBody,
        normal: &Vec3,
        tc: bool,
    ) -> (CollisionBody, CollisionBody, bool) {
        if tc {
            let (a, b) = elastic_smooth(first, second, normal);
            (a, b, false)
        } else {
            let out = self.rule.collide(first, second, normal);
            (out.first, out.second, out.sticking)
        }
    }

    /// Body `i`'s collision with plane `w` (`first` the body, `second` the plane, along
    /// `normal`) by the plane's rule ([`PlaneRule`]): the body after, whether the TC model
    /// made it elastic and smooth, and whether it stuck.
    fn resolve_wall(
        &self,
        i: usize,
        w: usize,
        first: &CollisionBody,
        second: &CollisionBody,
        normal: &Vec3,
    ) -> (CollisionBody, bool, bool) {
        let rule = match self.walls.get(w) {
            Some(plane) => plane.rule,
            None => self.shaped[w - self.walls.len()].rule(),
        };
        match rule {
            PlaneRule::Particles => {
                let tc = self.tc_applies(&[i]);
                let (after, _, sticking) = self.resolve(first, second, normal, tc);
                (after, tc, sticking)
            }
            PlaneRule::ElasticSmooth => (elastic_smooth(first, second, normal).0, false, false),
        }
    }

    /// Body `i` leaves its collision at the clock with the velocities of `after`: the pair
    /// contacts predicted with it before are stale.
    fn settle(&mut self, i: usize, after: &CollisionBody) {
        let t = self.now;
        let b = &mut self.bodies[i];
        b.velocity = after.velocity;
        b.angular_velocity = after.angular_velocity;
        b.counter = b.counter.wrapping_add(1);
        b.last_collision = t;
    }

    fn collide_pair(&mut self, i: usize, j: usize) {
        let t = self.now;
        self.advance(i, t);
        self.advance(j, t);
        let r = self.minimum_image(self.bodies[j].position - self.bodies[i].position);
        let normal = r / r.norm();
        let (first, second) = (self.collision_body(i), self.collision_body(j));
        let tc = self.tc_applies(&[i, j]);
        if self.can_rest && self.receding_with_resting(i, j, &normal) {
            return;
        }
        // While bodies may rest, slow collisions are elastic and smooth as well (`resting`).
        let slow = self.can_rest && !tc && self.is_slow(&first, &second, &normal);
        let elastic = tc || slow;
        let (after_first, after_second, sticking) = if self.can_rest {
            self.resolve_supported(i, j, &first, &second, &normal, elastic)
        } else {
            self.resolve(&first, &second, &normal, tc)
        };
        self.settle(i, &after_first);
        self.settle(j, &after_second);
        if self.can_rest {
            self.lift_off(i);
            self.lift_off(j);
        }
        self.counts.pair_collisions += 1;
        self.counts.tc_collisions += tc as u64;
        self.counts.slow_collisions += slow as u64;
        if let Some(record) = &mut self.record {
            let (a, b) = (&self.bodies[i], &self.bodies[j]);
            record.push(CollisionRecord {
                time: t,
                first: a.id,
                second: Some(b.id),
                wall: 0,
                normal,
                contact_point: a.position + normal * a.radius,
                before: (first, second),
                after: (after_first, after_second),
                tc: elastic,
                sticking,
            });
        }
        self.predict(i);
        self.predict(j);
    }

    fn collide_wall(&mut self, i: usize, w: usize) {
        let t = self.now;
        self.advance(i, t);
        let (velocity, normal) = match self.walls.get(w) {
            // The normal from the sphere to the wall: down onto a base, up into a lid.
            Some(wall) => (wall.motion.state(wall.height, t).velocity, Vec3::new(0.0, 0.0, -wall.facing.sign())),
            None => {
                let wall = &self.shaped[w - self.walls.len()];
                (wall.velocity(t), wall.contact_normal(&self.bodies[i].position, t))
            }
        };
        let (first, second) = (self.collision_body(i), CollisionBody::wall(velocity));
        if (first.velocity - second.velocity).dot(&normal) <= 0.0 {
            // Not approaching (a search that ended at a graze): look again from here, as
            // after a collision.
            let b = &mut self.bodies[i];
            b.counter = b.counter.wrapping_add(1);
            self.predict(i);
            return;
        }
        let (after, tc, sticking) = self.resolve_wall(i, w, &first, &second, &normal);
        self.settle(i, &after);
        let after = match (self.can_rest, w < self.walls.len()) {
            (false, _) => after,
            (true, true) => self.rest_after_wall(i, w),
            // No body rests on a wall of another shape; one resting on a plane is lifted off
            // or held on it, as after a collision with another plane.
            (true, false) => {
                self.lift_off(i);
                self.collision_body(i)
            }
        };
        self.counts.wall_collisions += 1;
        self.counts.tc_collisions += tc as u64;
        if let Some(record) = &mut self.record {
            record.push(CollisionRecord {
                time: t,
                first: self.bodies[i].id,
                second: None,
                wall: w,
                normal,
                contact_point: self.bodies[i].position + normal * self.bodies[i].radius,
                before: (first, second),
                after: (after, second),
                tc,
                sticking,
            });
        }
        self.predict(i);
    }

    /// Body `i` leaves its cell through the face along `axis` (`up`: the upper face): its next
    /// crossing and wall contact are predicted again, and its pair contacts with the bodies of
    /// the cells newly adjacent added to those it has.
    fn cross(&mut self, i: usize, axis: usize, up: bool) {
        self.counts.cell_crossings += 1;
        let old = self.bodies[i].cell_xyz;
        let Some(new) = self.entered_cell(i, (2 * axis + up as usize) as u32) else { return };
        let periodic = self.domain.periodic[axis];
        let wraps = periodic && ((up && new[axis] == 0) || (!up && old[axis] == 0));
        if wraps {
            // Bring the stored state to the crossing and shift it by one box length, so that
            // the faces of the new cell are at its coordinates.
            self.advance(i, self.now);
            let length = self.domain.lengths[axis];
            let origin = self.domain.origin[axis];
            // Exactly on the face crossed: the lower face of the first cell going up, the upper
            // face of the last going down.
            self.bodies[i].position[axis] = if up { origin } else { origin + length };
        }
        self.unlink(i);
        let flat = self.flat(new);
        let b = &mut self.bodies[i];
        b.cell_xyz = new;
        b.cell = flat;
        self.link(i);
        self.predict_axis(i, axis);
        self.predict_walls(i, self.now);
        if self.can_rest {
            self.search_new_cells_resting(i, old, new, axis, up);
        } else {
            let mut found = std::mem::take(&mut self.contacts[i]);
            let me = self.state_at(i, self.now);
            self.for_each_new_cell(old, new, axis, up, |cell| {
                if self.is_occupied(cell) {
                    self.search_cell(i, &me, cell, &mut found)
                }
            });
            self.contacts[i] = found;
        }
        self.schedule(i);
    }
}

/// The walls of `shaped` each cell of the grid can reach, as ranges of a list: `(start,
/// list)`, cell `k`'s walls `list[start[k]..start[k + 1]]`, for spheres of radius up to
/// `radius`. A cell's box is its extent, extended to infinity at the ends of a non-periodic
/// axis (the outer cells hold everything beyond the box).
fn shaped_cells<W: HardWall>(
    shaped: &[W],
    domain: &EventBox,
    cells_per_axis: [u32; 3],
    cell_width: Vec3,
    radius: f64,
) -> (Vec<u32>, Vec<u32>) {
    if shaped.is_empty() {
        return (Vec::new(), Vec::new());
    }
    let [nx, ny, nz] = cells_per_axis;
    let mut start = Vec::with_capacity(nx as usize * ny as usize * nz as usize + 1);
    let mut list = Vec::new();
    start.push(0);
    // The cell's extent along axis k: [lo, hi), infinite beyond the ends of a closed axis.
    let extent = |k: usize, c: u32| {
        let lo = domain.origin[k] + c as f64 * cell_width[k];
        let hi = domain.origin[k] + (c + 1) as f64 * cell_width[k];
        let open = !domain.periodic[k];
        (
            if open && c == 0 { f64::NEG_INFINITY } else { lo },
            if open && c + 1 == cells_per_axis[k] { f64::INFINITY } else { hi },
        )
    };
    // In the order of the flat index x + nx (y + ny z).
    for z in 0..nz {
        for y in 0..ny {
            for x in 0..nx {
                let ((x0, x1), (y0, y1), (z0, z1)) = (extent(0, x), extent(1, y), extent(2, z));
                let (lo, hi) = (Vec3::new(x0, y0, z0), Vec3::new(x1, y1, z1));
                list.extend((0..shaped.len() as u32).filter(|&k| shaped[k as usize].reaches(&lo, &hi, radius)));
                start.push(list.len() as u32);
            }
        }
    }
    (start, list)
}

/// Elastic, smooth collision of two bodies along `normal` (the TC model's rule): the normal
/// relative velocity reversed, the tangential and the spins unchanged.
fn elastic_smooth(first: &CollisionBody, second: &CollisionBody, normal: &Vec3) -> (CollisionBody, CollisionBody) {
    let approach = (first.velocity - second.velocity).dot(normal);
    let inverse = first.inverse_mass + second.inverse_mass;
    // Impulse on the first body −J n̂ with J = 2 m* g_n, m* = 1/(1/m₁ + 1/m₂).
    let j = 2.0 * approach / inverse;
    let (mut a, mut b) = (*first, *second);
    a.velocity -= normal * (j * first.inverse_mass);
    b.velocity += normal * (j * second.inverse_mass);
    (a, b)
}

/// When a coordinate at `x` with speed `v` and acceleration `a` leaves the cell `[lo, hi)`
/// (time from now) and whether through the upper face; a face that is absent (the end of a
/// non-periodic axis) is never crossed. The face behind the motion (the one just crossed) is
/// crossed again only after the motion turns (the later root): its rounding cannot give a
/// spurious immediate crossing.
#[inline]
fn face_exit(x: f64, v: f64, a: f64, lo: f64, hi: f64, has_lo: bool, has_hi: bool) -> Option<(f64, bool)> {
    if a == 0.0 {
        // Straight flight along this axis: the face ahead only, at (face − x)/v (the root of
        // the linear equation, as `quadratic_roots` gives it).
        let (ahead, up, has_ahead) = if v > 0.0 {
            (hi, true, has_hi)
        } else if v < 0.0 {
            (lo, false, has_lo)
        } else {
            return None;
        };
        if !has_ahead {
            return None;
        }
        if (up && ahead - x <= 0.0) || (!up && x - ahead <= 0.0) {
            return Some((0.0, up)); // at or past the face ahead already
        }
        let t = -(x - ahead) / v;
        return (t > 0.0).then_some((t, up));
    }
    let direction = if v > 0.0 {
        1.0
    } else if v < 0.0 {
        -1.0
    } else if a > 0.0 {
        1.0
    } else if a < 0.0 {
        -1.0
    } else {
        return None;
    };
    let up = direction > 0.0;
    let (ahead, behind, has_ahead, has_behind) = if up { (hi, lo, has_hi, has_lo) } else { (lo, hi, has_lo, has_hi) };
    let mut best: Option<(f64, bool)> = None;
    if has_ahead {
        if direction * (ahead - x) <= 0.0 {
            return Some((0.0, up)); // at or past the face ahead already
        }
        if let Some((r1, r2)) = roots(a, v, x - ahead) {
            let t = if r1 > 0.0 { r1 } else { r2 };
            if t > 0.0 {
                best = Some((t, up));
            }
        }
    }
    // The face behind is reached only if the acceleration turns the motion.
    if has_behind && a * direction < 0.0 {
        if let Some((_, r2)) = roots(a, v, x - behind) {
            if r2 > 0.0 && best.is_none_or(|(t, _)| r2 < t) {
                best = Some((r2, !up));
            }
        }
    }
    best
}

/// The gap between a body in free flight and a horizontal plane, as [`Gap`] wants it.
struct PlaneGap<'a> {
    body: &'a Body,
    wall: &'a HardPlane,
    gravity: f64,
    peak: f64,
}

impl PlaneGap<'_> {
    fn z(&self, t: f64) -> (f64, f64) {
        let dt = t - self.body.time;
        (
            self.body.position.z + self.body.velocity.z * dt + 0.5 * self.gravity * dt * dt,
            self.body.velocity.z + self.gravity * dt,
        )
    }

    /// The first contact with a fixed plane after `from`, closing: the roots of the quadratic
    /// `s (z(t) − h) − R = 0` with the rate `s ż < 0` there. A body touching or overlapping
    /// by rounding (`c ≤ 0`, as after its collision with the plane) touches at once if closing;
    /// if receding, when gravity has brought it back to the same gap, after the flight's
    /// return time `−2 ż/g` (the quadratic's roots would miss a return to a gap `c < 0`, or
    /// find the collision just made at `c = 0`).
    fn first_contact_fixed(&self, from: f64) -> Option<f64> {
        let s = self.wall.facing.sign();
        let (z, vz) = self.z(from);
        let c = s * (z - self.wall.height) - self.body.radius;
        if c <= 0.0 {
            if s * vz < 0.0 {
                return Some(from);
            }
            if s * vz == 0.0 {
                // Touching at rest with gravity towards the plane: it would sink in at once.
                // The contact once the overlap has grown by one WALL_TOLERANCE, when the body
                // approaches (at `from` itself it does not, and the graze would repeat).
                return (s * self.gravity < 0.0).then(|| from + (2.0 * WALL_TOLERANCE / self.gravity.abs()).sqrt());
            }
            let back = -2.0 * vz / self.gravity;
            return (s * vz > 0.0 && back > 0.0).then_some(from + back);
        }
        let (r1, r2) = roots(s * self.gravity, s * vz, c)?;
        [r1, r2].into_iter().find(|&t| t >= 0.0 && s * (vz + self.gravity * t) < 0.0).map(|t| from + t)
    }
}

impl Gap for PlaneGap<'_> {
    fn gap(&self, t: f64) -> f64 {
        self.wall.facing.sign() * (self.z(t).0 - self.wall.height_at(t)) - self.body.radius
    }

    fn rate(&self, t: f64) -> f64 {
        self.wall.facing.sign() * (self.z(t).1 - self.wall.motion.velocity(t))
    }

    fn curvature(&self) -> f64 {
        self.gravity.abs() + self.peak
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use dem_contact::WaltonOperator;
    use dem_core::Rng;

    /// `n` spheres of diameter 1 at random non-overlapping places in a periodic cube of side
    /// `side`, with Gaussian velocities.
    fn random_gas(n: usize, side: f64, seed: u64) -> Vec<Particle> {
        let mut rng = Rng::seed_from(seed);
        let mut out: Vec<Particle> = Vec::new();
        while out.len() < n {
            let p = Vec3::new(rng.uniform(), rng.uniform(), rng.uniform()) * side;
            let apart = out.iter().all(|q| {
                let mut r = q.position - p;
                for c in 0..3 {
                    r[c] -= side * (r[c] / side).round();
                }
                r.norm() > 1.01
            });
            if apart {
                let v = Vec3::new(rng.normal(), rng.normal(), rng.normal());
                out.push(Particle::solid_sphere(out.len() as u64, p, v, 0.5, 1.0));
            }
        }
        out
    }

    /// An elastic smooth gas of `start` in a periodic cube of side `side`, recording its
    /// collisions.
    fn recording_elastic_gas(start: &[Particle], side: f64) -> EventSimulation<WaltonOperator> {
        let elastic = WaltonOperator::new(1.0, -1.0, 0.0).unwrap();
        let domain = EventBox::periodic(Vec3::new(side, side, side));
        let mut sim = EventSimulation::new(start, domain, vec![], Vec3::zeros(), elastic, 0.0).unwrap();
        sim.record_collisions(true);
        sim
    }

    /// An engine can be moved to another thread and shared between threads (a study runs one
    /// per job; a reader may share one): nothing in it (the prefetching's scratch included) is
    /// a cell. Checked when the tests compile.
    #[test]
    fn an_engine_is_send_and_sync() {
        fn check<T: Send + Sync>() {}
        check::<EventSimulation<WaltonOperator>>();
        check::<EventSimulation<WaltonOperator, Wall>>();
    }

    /// The occupied cells of the 27 about any cell, read three bits at a time, are those a
    /// cell-by-cell walk finds occupied, in the same order: in a periodic box of 67 cells a
    /// side (rows straddle the 64-bit words; x wraps at both ends), in a box closed along z
    /// (fewer cells at its ends) and in one closed along x and z (rows of two cells at the x
    /// ends), with occupancy from a gas of a few thousand spheres.
    #[test]
    fn occupied_neighbour_cells_are_those_of_a_cell_by_cell_walk() {
        let side = 67.0;
        let start = random_gas(6000, side, 11);
        let elastic = WaltonOperator::new(1.0, -1.0, 0.0).unwrap();
        let periodic = EventBox::periodic(Vec3::new(side, side, side));
        let closed = EventBox::bed(side, side, 0.0, side);
        let closed_x = EventBox { periodic: [false, true, false], ..closed };
        for domain in [periodic, closed, closed_x] {
            let sim = EventSimulation::new(&start, domain, vec![], Vec3::zeros(), elastic, 0.0).unwrap();
            assert_eq!(sim.cells_per_axis, [67, 67, 67]);
            let mut rng = Rng::seed_from(5);
            let mut checked = 0;
            for _ in 0..20_000 {
                let centre = [0, 1, 2].map(|_| (rng.uniform() * 67.0) as u32 % 67);
                let (mut fast, mut slow) = (Vec::new(), Vec::new());
                sim.for_each_occupied_neighbour_cell(centre, |cell| fast.push(cell));
                sim.for_each_neighbour_cell(centre, |cell| {
                    if sim.is_occupied(cell) {
                        slow.push(cell);
                    }
                });
                assert_eq!(fast, slow, "about cell {centre:?}");
                checked += slow.len();
            }
            assert!(checked > 8000, "only {checked} occupied cells met");
        }
    }

    /// The first 60 collisions of 40 spheres in a periodic cube of side 7 (φ ≈ 0.06) match
    /// those of a reference written here without cells or lists: after each collision every
    /// pair is tried against all 27 periodic images of the separation, the earliest root of
    /// `|r + u t|² = 1` (the textbook formula) taken, every sphere moved to it, and the elastic
    /// smooth rule of equal masses `v₁' = v₁ − ((v₁ − v₂)·n̂) n̂` applied. Same pairs in the same
    /// order, times to 1e-9: no contact missed, none invented, whatever cells the spheres cross.
    #[test]
    fn collisions_match_an_all_pairs_reference() {
        let side = 7.0;
        let start = random_gas(40, side, 3);
        let mut sim = recording_elastic_gas(&start, side);
        let mut engine = Vec::new();
        // 60 collisions come within a few thousand events (crossings between them); an engine
        // that lost its contacts would cross cells for ever.
        for _ in 0..100_000 {
            if engine.len() >= 60 {
                break;
            }
            assert_eq!(sim.run_events(1), 1);
            engine.extend(
                sim.take_collisions()
                    .iter()
                    .map(|c| (c.time, c.first.min(c.second.unwrap()), c.first.max(c.second.unwrap()))),
            );
        }
        assert!(engine.len() >= 60, "only {} collisions in 100000 events", engine.len());
        let (mut x, mut v): (Vec<Vec3>, Vec<Vec3>) = start.iter().map(|p| (p.position, p.velocity)).unzip();
        let mut now = 0.0;
        for (k, &(time, a, b)) in engine.iter().enumerate() {
            let mut best = (f64::INFINITY, 0, 0, Vec3::zeros());
            for i in 0..x.len() {
                for j in i + 1..x.len() {
                    let u = v[j] - v[i];
                    for image in 0..27 {
                        let shift = Vec3::new(
                            (image % 3) as f64 - 1.0,
                            ((image / 3) % 3) as f64 - 1.0,
                            (image / 9) as f64 - 1.0,
                        );
                        let r = x[j] - x[i] + shift * side;
                        // |r + u t|² = 1: u² t² + 2 (r·u) t + r² − 1 = 0, the smaller root.
                        let (qa, qb, qc) = (u.norm_squared(), 2.0 * r.dot(&u), r.norm_squared() - 1.0);
                        let d = qb * qb - 4.0 * qa * qc;
                        if qb < 0.0 && d >= 0.0 {
                            let t = (-qb - d.sqrt()) / (2.0 * qa);
                            if t > -1e-9 && now + t < best.0 {
                                best = (now + t, i, j, r);
                            }
                        }
                    }
                }
            }
            let (t, i, j, r) = best;
            assert_eq!((i as u64, j as u64), (a, b), "collision {k}: pair");
            assert!((t - time).abs() < 1e-9 * time.max(1.0), "collision {k}: time {time} vs {t}");
            let dt = t - now;
            for m in 0..x.len() {
                x[m] += v[m] * dt;
            }
            let n = (r + (v[j] - v[i]) * dt).normalize();
            let g = (v[i] - v[j]).dot(&n);
            v[i] -= n * g;
            v[j] += n * g;
            now = t;
        }
    }

    /// Each pair collision's contact point lies one radius from both centres (the nearest
    /// periodic image of the second): on the line of centres, at the touching spheres'
    /// common surface point. A sign error in the normal would put it 1.5 d from the second.
    #[test]
    fn a_pair_collision_is_recorded_at_the_contact_point() {
        let side = 7.0;
        let mut sim = recording_elastic_gas(&random_gas(40, side, 5), side);
        let mut checked = 0;
        for _ in 0..100_000 {
            if checked >= 40 {
                break;
            }
            sim.run_events(1);
            let records = sim.take_collisions();
            let particles = sim.particles_at(sim.time());
            for c in records {
                let at = |id: u64| particles.iter().find(|p| p.id == id).unwrap().position;
                let (a, b) = (at(c.first), at(c.second.unwrap()));
                let mut to_b = b - c.contact_point;
                for k in 0..3 {
                    to_b[k] -= side * (to_b[k] / side).round();
                }
                assert!(((c.contact_point - a).norm() - 0.5).abs() < 1e-9, "{c:?}");
                assert!((to_b.norm() - 0.5).abs() < 1e-9, "{c:?}");
                checked += 1;
            }
        }
        assert!(checked >= 40, "only {checked} collisions");
    }

    /// The prefetching of large systems (its hints, the queue's entries filed late, its far
    /// buckets) changes nothing of the run: the same gas with it on and off is in the same
    /// state, bit for bit, after 300 000 events (fails if a late-filed entry were lost or
    /// reordered).
    #[test]
    fn prefetching_changes_nothing() {
        let n = PREFETCH_BODIES + 1000;
        let (particles, side) = crate::fcc_gas(n, 0.05, 3).unwrap();
        let run = |prefetching: bool| {
            let rule = WaltonOperator::new(0.9, -0.5, 0.3).unwrap();
            let domain = EventBox::periodic(Vec3::new(side, side, side));
            let mut sim = EventSimulation::new(&particles, domain, vec![], Vec3::zeros(), rule, 0.0).unwrap();
            assert!(sim.prefetching, "a system of {n} bodies prefetches");
            sim.prefetching = prefetching;
            sim.queue.set_prefetching(prefetching);
            sim.queue.split_far_blocks(prefetching);
            assert_eq!(sim.run_events(300_000), 300_000);
            sim.state()
        };
        assert!(run(true) == run(false), "the runs with and without prefetching differ");
    }

    /// Two engines from the same start run the same events: after 20000 events of a gas their
    /// states are equal bit for bit, and so are their counts.
    #[test]
    fn a_run_is_deterministic() {
        let run = || {
            let (particles, length) = crate::fcc_gas(300, 0.2, 5).unwrap();
            let elastic = WaltonOperator::new(1.0, -1.0, 0.0).unwrap();
            let domain = EventBox::periodic(Vec3::new(length, length, length));
            let mut sim = EventSimulation::new(&particles, domain, vec![], Vec3::zeros(), elastic, 0.0).unwrap();
            sim.run_events(20_000);
            let t = sim.time();
            let state: Vec<[u64; 6]> = sim
                .particles_at(t)
                .iter()
                .map(|p| {
                    let (x, v) = (p.position, p.velocity);
                    [x.x, x.y, x.z, v.x, v.y, v.z].map(f64::to_bits)
                })
                .collect();
            (t.to_bits(), state, sim.counts())
        };
        let (first, second) = (run(), run());
        assert!(first.2.pair_collisions > 1000);
        assert_eq!(first, second);
    }
}
