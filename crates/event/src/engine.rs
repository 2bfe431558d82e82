//! The event-driven engine: hard spheres in free flight between instantaneous collisions,
//! each body's state stored at the time of its last event (the rest follows in closed form),
//! a cell list whose face crossings are events of their own, and one queue of predicted
//! events invalidated by per-body counters.
//!
//! Invariants:
//! * a body's stored `time` is never after the engine's clock, and its state at any later
//!   time is the free flight from it ([`crate::flight`]);
//! * each body owns one live event in the queue: the earliest of its next cell crossing, its
//!   first wall contact and its first pair contact, predicted from the current stored states
//!   (an event records its bodies' counters; a collision increments them). A popped event
//!   whose owner changed since is dropped (the owner has a newer one); one whose partner
//!   changed is the owner's only event, and the owner is predicted again;
//! * pairs are searched in the 27 cells about a body's cell, cells at least one largest
//!   diameter wide, so every pair that can touch before one of them changes cell is predicted
//!   (and is predicted again at every crossing);
//! * events at equal times run in a fixed order (kind, then first body, then second), so a run
//!   is the same bit for bit whatever the platform's heap does with ties.

use crate::flight::{Contact, Gap, first_contact, pair_contact, position_after, quadratic_roots, velocity_after};
use dem_contact::{CollisionBody, CollisionOperator};
use dem_core::{Particle, Vec3, WallFacing, WallMotion};
use std::cmp::Ordering;
use std::collections::BinaryHeap;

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
    /// The clock was asked to go backwards.
    #[error("cannot run to time {target}: the engine is at {now}")]
    Backwards {
        /// The requested time.
        target: f64,
        /// The engine's time.
        now: f64,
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
/// needs).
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
}

impl HardPlane {
    /// Height at time `t` (length).
    #[inline]
    pub fn height_at(&self, t: f64) -> f64 {
        self.height + self.motion.displacement(t)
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

/// A body's stored state: its free flight starts at `time`.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Body {
    position: Vec3,
    velocity: Vec3,
    angular_velocity: Vec3,
    time: f64,
    radius: f64,
    mass: f64,
    id: u64,
    /// Time of the body's last collision (−∞ before the first), for the TC model.
    last_collision: f64,
    /// Incremented at every collision: events predicted before are stale.
    counter: u32,
    /// Its cell, as a flat index, and per axis.
    cell: u32,
    cell_xyz: [u32; 3],
    /// Time of its next cell crossing (∞ if none): the horizon of its wall searches.
    next_crossing: f64,
}

/// What an event is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
#[repr(u8)]
enum Kind {
    Pair = 0,
    Wall = 1,
    Cell = 2,
    Recheck = 3,
}

/// A predicted event: `first`'s with `second` (a body, a wall index or `axis·2 + up` for a cell
/// crossing), valid while the counters match.
#[derive(Clone, Copy, Debug)]
struct Event {
    time: f64,
    kind: Kind,
    first: u32,
    second: u32,
    first_counter: u32,
    second_counter: u32,
}

impl Event {
    fn key(&self) -> (Kind, u32, u32) {
        (self.kind, self.first, self.second)
    }
}

impl PartialEq for Event {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other) == Ordering::Equal
    }
}

impl Eq for Event {}

impl PartialOrd for Event {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for Event {
    /// Reversed, so that the standard max-heap pops the earliest event; ties by kind and bodies.
    fn cmp(&self, other: &Self) -> Ordering {
        other.time.total_cmp(&self.time).then_with(|| other.key().cmp(&self.key()))
    }
}

/// Counts of what the engine did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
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
    /// The wall's index for a wall collision.
    pub wall: usize,
    /// Normal from the first body to the second.
    pub normal: Vec3,
    /// The bodies before.
    pub before: (CollisionBody, CollisionBody),
    /// The bodies after.
    pub after: (CollisionBody, CollisionBody),
    /// Whether the TC model made it elastic and smooth.
    pub tc: bool,
    /// Whether it stuck (the operator's word; false under TC).
    pub sticking: bool,
}

/// A hard-sphere system run event by event with collision rule `R` (for pairs and walls
/// alike): Walton's operator, or any [`CollisionOperator`].
#[derive(Debug)]
pub struct EventSimulation<R> {
    bodies: Vec<Body>,
    walls: Vec<HardPlane>,
    rule: R,
    gravity: Vec3,
    domain: EventBox,
    cells_per_axis: [u32; 3],
    cell_width: Vec3,
    cells: Vec<Vec<u32>>,
    queue: BinaryHeap<Event>,
    now: f64,
    collapse_time: f64,
    counts: EventCounts,
    record: Option<Vec<CollisionRecord>>,
}

/// The two roots of `½ a t² + v t + c = 0` in order, if real.
fn roots(a: f64, v: f64, c: f64) -> Option<(f64, f64)> {
    quadratic_roots(0.5 * a, v, c)
}

impl<R: CollisionOperator> EventSimulation<R> {
    /// A system of `particles` (solid spheres: their radius and mass are used, spins kept) in
    /// `domain` with `walls`, under `gravity` (length/time²), colliding by `rule`; with
    /// `collapse_time > 0` the TC model of Luding and McNamara (1998): a collision of a body
    /// that collided less than `collapse_time` before is elastic and smooth. Refuses
    /// overlapping particles, particles behind a wall, and a box narrower than three largest
    /// diameters along a periodic axis.
    pub fn new(
        particles: &[Particle],
        domain: EventBox,
        walls: Vec<HardPlane>,
        gravity: Vec3,
        rule: R,
        collapse_time: f64,
    ) -> Result<Self, EventError> {
        if !(collapse_time >= 0.0 && collapse_time.is_finite()) {
            return Err(EventError::OutOfRange { name: "tc", value: collapse_time, allowed: "a finite time >= 0" });
        }
        let diameter = particles.iter().map(|p| 2.0 * p.radius).fold(0.0, f64::max);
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
        let mut sim = Self {
            bodies: Vec::with_capacity(particles.len()),
            walls,
            rule,
            gravity,
            domain,
            cells_per_axis,
            cell_width,
            cells: vec![Vec::new(); cell_count],
            queue: BinaryHeap::new(),
            now: 0.0,
            collapse_time,
            counts: EventCounts::default(),
            record: None,
        };
        for p in particles {
            let mut position = p.position;
            sim.wrap(&mut position);
            let mut body = Body {
                position,
                velocity: p.velocity,
                angular_velocity: p.angular_velocity,
                time: 0.0,
                radius: p.radius,
                mass: p.mass(),
                id: p.id,
                last_collision: f64::NEG_INFINITY,
                counter: 0,
                cell: 0,
                cell_xyz: [0; 3],
                next_crossing: f64::INFINITY,
            };
            body.cell_xyz = sim.cell_of(&position);
            body.cell = sim.flat(body.cell_xyz);
            sim.cells[body.cell as usize].push(sim.bodies.len() as u32);
            sim.bodies.push(body);
        }
        sim.check_start()?;
        for i in 0..sim.bodies.len() {
            sim.predict(i);
        }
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

    /// The walls.
    pub fn walls(&self) -> &[HardPlane] {
        &self.walls
    }

    /// The particles at time `t` (≥ the clock; length, time), as copies advanced in free
    /// flight: the stored states are not touched, so taking them changes nothing of the run.
    /// Positions along periodic axes may lie up to one flight outside the box.
    pub fn particles_at(&self, t: f64) -> Vec<Particle> {
        self.bodies
            .iter()
            .map(|b| {
                let dt = t - b.time;
                let mut p = Particle::solid_sphere(
                    b.id,
                    position_after(&b.position, &b.velocity, &self.gravity, dt),
                    velocity_after(&b.velocity, &self.gravity, dt),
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
        while let Some(event) = self.queue.peek() {
            if event.time > t_end {
                break;
            }
            let event = self.queue.pop().expect("peeked");
            self.process(event);
        }
        self.now = t_end;
        Ok(())
    }

    /// Processes the next `n` valid events (stale ones are skipped and not counted); returns
    /// how many ran (fewer if the queue ran dry).
    pub fn run_events(&mut self, n: u64) -> u64 {
        let mut done = 0;
        while done < n {
            let Some(event) = self.queue.pop() else { break };
            if self.process(event) {
                done += 1;
            }
        }
        done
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

    fn flat(&self, c: [u32; 3]) -> u32 {
        let [nx, ny, _] = self.cells_per_axis;
        c[0] + nx * (c[1] + ny * c[2])
    }

    /// Position and velocity of body `i` at time `t`.
    #[inline]
    fn state_at(&self, i: usize, t: f64) -> (Vec3, Vec3) {
        let b = &self.bodies[i];
        let dt = t - b.time;
        (position_after(&b.position, &b.velocity, &self.gravity, dt), velocity_after(&b.velocity, &self.gravity, dt))
    }

    /// The periodic image of `r` nearest the origin, for separations of bodies whose stored
    /// positions lie within a box length of each other (they are wrapped at every crossing of
    /// a periodic face): one conditional shift per axis, no rounding call.
    #[inline]
    fn minimum_image(&self, mut r: Vec3) -> Vec3 {
        for k in 0..3 {
            if self.domain.periodic[k] {
                let length = self.domain.lengths[k];
                if r[k] > 0.5 * length {
                    r[k] -= length;
                } else if r[k] < -0.5 * length {
                    r[k] += length;
                }
            }
        }
        r
    }

    /// No overlapping pair, no particle behind a wall.
    fn check_start(&self) -> Result<(), EventError> {
        for i in 0..self.bodies.len() {
            for j in self.neighbours(i) {
                if j <= i {
                    continue;
                }
                let (a, b) = (&self.bodies[i], &self.bodies[j]);
                let r = self.minimum_image(b.position - a.position);
                let contact = a.radius + b.radius;
                let overlap = contact - r.norm();
                let (first, second) = if a.id < b.id { (a.id, b.id) } else { (b.id, a.id) };
                if overlap > 0.0 {
                    return Err(EventError::Overlap { first, second, overlap });
                }
                if -overlap < START_GAP * contact {
                    return Err(EventError::Touching {
                        first,
                        second,
                        gap: -overlap + 0.0,
                        min_gap: START_GAP * contact,
                    });
                }
            }
            for wall in &self.walls {
                let b = &self.bodies[i];
                let gap = wall.facing.sign() * (b.position.z - wall.height_at(0.0)) - b.radius;
                if gap < 0.0 {
                    return Err(EventError::BehindWall { particle: b.id, wall: wall.name.clone(), gap });
                }
            }
        }
        Ok(())
    }

    /// The bodies in the 27 cells about body `i`'s (each cell once), `i` included.
    fn neighbours(&self, i: usize) -> Vec<usize> {
        let mut out = Vec::new();
        self.for_each_neighbour_cell(self.bodies[i].cell_xyz, |cell| {
            out.extend(self.cells[cell].iter().map(|&j| j as usize));
        });
        out
    }

    /// The cells along axis `k` about index `c`: the three about it (fewer at the ends of a
    /// non-periodic axis; each once).
    fn axis_cells(&self, k: usize, c: u32) -> ([u32; 3], usize) {
        let n = self.cells_per_axis[k] as i64;
        let c = c as i64;
        if self.domain.periodic[k] {
            // At least three cells along a periodic axis (checked at construction).
            let wrap = |x: i64| x.rem_euclid(n) as u32;
            return ([wrap(c - 1), c as u32, wrap(c + 1)], 3);
        }
        let (mut out, mut m) = ([0u32; 3], 0);
        for x in (c - 1)..=(c + 1) {
            if (0..n).contains(&x) {
                out[m] = x as u32;
                m += 1;
            }
        }
        (out, m)
    }

    /// Calls `f` with each distinct cell of the 27 about `centre`.
    fn for_each_neighbour_cell(&self, centre: [u32; 3], mut f: impl FnMut(usize)) {
        let (xs, nx) = self.axis_cells(0, centre[0]);
        let (ys, ny) = self.axis_cells(1, centre[1]);
        let (zs, nz) = self.axis_cells(2, centre[2]);
        for &z in &zs[..nz] {
            for &y in &ys[..ny] {
                for &x in &xs[..nx] {
                    f(self.flat([x, y, z]) as usize);
                }
            }
        }
    }

    /// Predicts body `i`'s earliest event from the clock on: its next cell crossing, its first
    /// contact with a wall it can reach before that crossing, and its first pair contact with
    /// a body of the 27 cells about it; pushes that one event, owned by `i` (module docs: one
    /// live event per body).
    fn predict(&mut self, i: usize) {
        let now = self.now;
        let mut best = self.predict_crossing(i);
        if let Some(wall) = self.predict_walls(i, now, best.time) {
            best = wall;
        }
        if let Some(pair) = self.predict_pairs(i, best.time) {
            best = pair;
        }
        if best.time.is_finite() {
            self.queue.push(best);
        }
    }

    /// Body `i`'s earliest pair contact before `limit`, if any.
    fn predict_pairs(&self, i: usize, limit: f64) -> Option<Event> {
        let now = self.now;
        let (pi, vi) = self.state_at(i, now);
        let ri = self.bodies[i].radius;
        let mut best: Option<(f64, usize)> = None;
        self.for_each_neighbour_cell(self.bodies[i].cell_xyz, |cell| {
            for &j in &self.cells[cell] {
                let j = j as usize;
                if j == i {
                    continue;
                }
                let (pj, vj) = self.state_at(j, now);
                let r = self.minimum_image(pj - pi);
                if let Some(t) = pair_contact(&r, &(vj - vi), ri + self.bodies[j].radius) {
                    let t = now + t;
                    // Earliest first; at equal times the smaller partner, for determinism.
                    if t < limit && best.is_none_or(|(b, k)| t < b || (t == b && j < k)) {
                        best = Some((t, j));
                    }
                }
            }
        });
        best.map(|(time, j)| Event {
            time,
            kind: Kind::Pair,
            first: i as u32,
            second: j as u32,
            first_counter: self.bodies[i].counter,
            second_counter: self.bodies[j].counter,
        })
    }

    /// The next face crossing of body `i`'s cell (the outer faces of a non-periodic axis are
    /// none: those cells extend to infinity), recorded as its wall-search horizon; an event at
    /// infinity if none.
    fn predict_crossing(&mut self, i: usize) -> Event {
        let now = self.now;
        let (p, v) = self.state_at(i, now);
        let mut best: Option<(f64, usize, bool)> = None;
        for k in 0..3 {
            let n = self.cells_per_axis[k];
            if n == 1 && !self.domain.periodic[k] {
                continue;
            }
            let c = self.bodies[i].cell_xyz[k];
            let lo = self.domain.origin[k] + c as f64 * self.cell_width[k];
            let hi = lo + self.cell_width[k];
            let periodic = self.domain.periodic[k];
            let (has_lo, has_hi) = (periodic || c > 0, periodic || c + 1 < n);
            if let Some((t, up)) = face_exit(p[k], v[k], self.gravity[k], lo, hi, has_lo, has_hi)
                && best.is_none_or(|(b, _, _)| t < b)
            {
                best = Some((t, k, up));
            }
        }
        let (time, second) = best.map_or((f64::INFINITY, 0), |(t, axis, up)| (now + t, 2 * axis + up as usize));
        self.bodies[i].next_crossing = time;
        let counter = self.bodies[i].counter;
        Event {
            time,
            kind: Kind::Cell,
            first: i as u32,
            second: second as u32,
            first_counter: counter,
            second_counter: 0,
        }
    }

    /// Body `i`'s first contact with a wall whose cells it is in, from time `from` to the
    /// earlier of its next cell crossing and `limit`: a wall event, or a recheck where the
    /// search stopped undecided.
    fn predict_walls(&self, i: usize, from: f64, limit: f64) -> Option<Event> {
        let cz = self.bodies[i].cell_xyz[2] as f64;
        let (cell_lo, cell_hi) =
            (self.domain.origin.z + cz * self.cell_width.z, self.domain.origin.z + (cz + 1.0) * self.cell_width.z);
        let body = &self.bodies[i];
        let horizon = body.next_crossing.min(limit);
        let mut best: Option<Event> = None;
        for (w, wall) in self.walls.iter().enumerate() {
            // Reached from the cells a centre at contact can be in: a centre R above the base's
            // highest position or below it, R below the lid's lowest (the outer cells extend
            // to infinity, so the lowest cell always reaches a base).
            let reach = wall.motion.peak_displacement() + body.radius;
            let reachable = match wall.facing {
                WallFacing::Up => cell_lo <= wall.height + reach || cz == 0.0,
                WallFacing::Down => cell_hi >= wall.height - reach || cz + 1.0 == self.cells_per_axis[2] as f64,
            };
            if !reachable {
                continue;
            }
            let gap = PlaneGap { body, wall, gravity: self.gravity.z, peak: wall.peak_acceleration() };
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
            if time <= horizon && best.is_none_or(|b| time < b.time) {
                best = Some(Event {
                    time,
                    kind,
                    first: i as u32,
                    second: w as u32,
                    first_counter: body.counter,
                    second_counter: 0,
                });
            }
        }
        best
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

    /// Runs `event` if it is still valid; returns whether it was. An event whose owner (its
    /// first body) has changed since is dropped: the owner has a newer one. One whose partner
    /// changed but whose owner did not is the owner's only event: the owner is predicted again
    /// from now.
    fn process(&mut self, event: Event) -> bool {
        let (i, j) = (event.first as usize, event.second as usize);
        if event.first_counter != self.bodies[i].counter {
            self.counts.stale += 1;
            return false;
        }
        if event.kind == Kind::Pair && event.second_counter != self.bodies[j].counter {
            self.counts.stale += 1;
            self.now = event.time;
            self.predict(i);
            return false;
        }
        self.now = event.time;
        match event.kind {
            Kind::Pair => self.collide_pair(i, j),
            Kind::Wall => self.collide_wall(i, j),
            Kind::Cell => self.cross(i, j / 2, j % 2 == 1),
            Kind::Recheck => {
                self.counts.rechecks += 1;
                self.predict(i);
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

    /// Body `i` leaves its collision at the clock with the velocities of `after`: its events
    /// predicted before are stale.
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
        let (after_first, after_second, sticking) = self.resolve(&first, &second, &normal, tc);
        self.settle(i, &after_first);
        self.settle(j, &after_second);
        self.counts.pair_collisions += 1;
        self.counts.tc_collisions += tc as u64;
        if let Some(record) = &mut self.record {
            let (a, b) = (&self.bodies[i], &self.bodies[j]);
            record.push(CollisionRecord {
                time: t,
                first: a.id,
                second: Some(b.id),
                wall: 0,
                normal,
                before: (first, second),
                after: (after_first, after_second),
                tc,
                sticking,
            });
        }
        self.predict(i);
        self.predict(j);
    }

    fn collide_wall(&mut self, i: usize, w: usize) {
        let t = self.now;
        self.advance(i, t);
        let wall = &self.walls[w];
        let velocity = wall.motion.state(wall.height, t).velocity;
        // The normal from the sphere to the wall: down onto a base, up into a lid.
        let normal = Vec3::new(0.0, 0.0, -wall.facing.sign());
        let (first, second) = (self.collision_body(i), CollisionBody::wall(velocity));
        if (first.velocity - second.velocity).dot(&normal) <= 0.0 {
            // Not approaching (a search that ended at a graze): look again from here, the
            // events predicted before made stale (they would be predicted twice).
            let b = &mut self.bodies[i];
            b.counter = b.counter.wrapping_add(1);
            self.predict(i);
            return;
        }
        let tc = self.tc_applies(&[i]);
        let (after, _, sticking) = self.resolve(&first, &second, &normal, tc);
        self.settle(i, &after);
        self.counts.wall_collisions += 1;
        self.counts.tc_collisions += tc as u64;
        if let Some(record) = &mut self.record {
            record.push(CollisionRecord {
                time: t,
                first: self.bodies[i].id,
                second: None,
                wall: w,
                normal,
                before: (first, second),
                after: (after, second),
                tc,
                sticking,
            });
        }
        self.predict(i);
    }

    /// Body `i` leaves its cell through the face along `axis` (`up`: the upper face).
    fn cross(&mut self, i: usize, axis: usize, up: bool) {
        self.counts.cell_crossings += 1;
        let n = self.cells_per_axis[axis];
        let old = self.bodies[i].cell_xyz;
        let mut new = old;
        let periodic = self.domain.periodic[axis];
        new[axis] = match (up, periodic) {
            (true, true) => (old[axis] + 1) % n,
            (false, true) => (old[axis] + n - 1) % n,
            (true, false) => (old[axis] + 1).min(n - 1),
            (false, false) => old[axis].saturating_sub(1),
        };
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
        let old_flat = self.bodies[i].cell as usize;
        if let Some(k) = self.cells[old_flat].iter().position(|&b| b as usize == i) {
            self.cells[old_flat].swap_remove(k);
        }
        let flat = self.flat(new);
        self.cells[flat as usize].push(i as u32);
        let b = &mut self.bodies[i];
        b.cell_xyz = new;
        b.cell = flat;
        self.predict(i);
    }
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
fn face_exit(x: f64, v: f64, a: f64, lo: f64, hi: f64, has_lo: bool, has_hi: bool) -> Option<(f64, bool)> {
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
    /// `s (z(t) − h) − R = 0` with the rate `s ż < 0` there.
    fn first_contact_fixed(&self, from: f64) -> Option<f64> {
        let s = self.wall.facing.sign();
        let (z, vz) = self.z(from);
        let c = s * (z - self.wall.height) - self.body.radius;
        if c <= 0.0 {
            return (s * vz < 0.0).then_some(from);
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
