//! The engine's state as plain data ([`EventState`]), for checkpoints: taken between events
//! and given back to an engine of the same settings, it continues the run bit for bit as if
//! it had never stopped.
//!
//! What it holds is everything a later event depends on: each body's stored flight (its local
//! time, position, velocity, spin, the plane it rests on), its collision counter and last
//! collision (the TC model),
//! its predicted crossing and wall events, its list of pair contacts with their partners'
//! counters, the cell lists' order, the clock and the counts. The queue is not stored: it
//! holds exactly each body's earliest event, which [`EventSimulation::schedule`] recomputes
//! from the stored predictions (no prediction is made again), and both queue
//! implementations give events in the order of their keys alone, whatever their internal
//! layout. The settings (box, walls, gravity, collision rule, TC time) are not part of it:
//! they come from the scenario, as at the start.

use super::{Body, EventCounts, EventError, EventSimulation, Kind, Link, NONE, PairContact};
use crate::engine::{EventBox, HardPlane};
use crate::walls::{HardWall, Wall};
use dem_contact::CollisionOperator;
use dem_core::Vec3;
use serde::{Deserialize, Serialize};

/// The complete dynamic state of an [`EventSimulation`] between two events
/// ([`EventSimulation::state`], [`EventSimulation::from_state`]). Serialisable (serde); with
/// a format that stores `f64` exactly (postcard, bincode) a restored engine is bit-identical.
/// Collision records not yet taken ([`EventSimulation::take_collisions`]) are not part of it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EventState {
    bodies: Vec<Body>,
    cell_next: Vec<u32>,
    cell_prev: Vec<u32>,
    contacts: Vec<Vec<PairContact>>,
    earliest_contact: Vec<u32>,
    now: f64,
    counts: EventCounts,
    recording: bool,
}

impl EventState {
    /// Number of bodies.
    pub fn len(&self) -> usize {
        self.bodies.len()
    }

    /// Whether it holds no body.
    pub fn is_empty(&self) -> bool {
        self.bodies.is_empty()
    }

    /// The clock (time).
    pub fn time(&self) -> f64 {
        self.now
    }

    /// The counts of what the engine had done.
    pub fn counts(&self) -> EventCounts {
        self.counts
    }
}

impl<R: CollisionOperator> EventSimulation<R, Wall> {
    /// The engine of `state` with the settings it was taken with (`domain`, `walls`,
    /// `gravity`, `rule`, `collapse_time`, as for [`EventSimulation::new`]): it runs on from
    /// where `state` was taken exactly as the engine it was taken from would have. Refuses a
    /// state that does not fit the settings (another box or cell grid, a wall it does not
    /// have) or is not consistent in itself (a damaged file), naming what is wrong. An engine
    /// with walls of other shapes: [`EventSimulation::from_state_with_walls`].
    pub fn from_state(
        state: EventState,
        domain: EventBox,
        walls: Vec<HardPlane>,
        gravity: Vec3,
        rule: R,
        collapse_time: f64,
    ) -> Result<Self, EventError> {
        Self::from_state_with_walls(state, domain, walls, Vec::new(), gravity, rule, collapse_time)
    }
}

impl<R: CollisionOperator, W: HardWall> EventSimulation<R, W> {
    /// The engine's state now, for a checkpoint ([`EventState`]); the run is not touched.
    pub fn state(&self) -> EventState {
        EventState {
            bodies: self.bodies.clone(),
            cell_next: self.links.iter().map(|l| l.next).collect(),
            cell_prev: self.links.iter().map(|l| l.prev).collect(),
            contacts: self.contacts.clone(),
            earliest_contact: self.links.iter().map(|l| l.earliest_contact).collect(),
            now: self.now,
            counts: self.counts,
            recording: self.record.is_some(),
        }
    }

    /// [`EventSimulation::from_state`] for an engine with walls of other shapes: `shaped`, the
    /// same as it had ([`EventSimulation::with_walls`]).
    #[allow(clippy::too_many_arguments)]
    pub fn from_state_with_walls(
        state: EventState,
        domain: EventBox,
        walls: Vec<HardPlane>,
        shaped: Vec<W>,
        gravity: Vec3,
        rule: R,
        collapse_time: f64,
    ) -> Result<Self, EventError> {
        let n = state.bodies.len();
        let invalid = |reason: String| EventError::State { reason };
        for (name, len) in [
            ("cell_next", state.cell_next.len()),
            ("cell_prev", state.cell_prev.len()),
            ("contacts", state.contacts.len()),
            ("earliest_contact", state.earliest_contact.len()),
        ] {
            if len != n {
                return Err(invalid(format!("{name} has {len} entries for {n} bodies")));
            }
        }
        if !state.now.is_finite() {
            return Err(invalid(format!("the clock is {}", state.now)));
        }
        // The same largest diameter as at the start: the same cell grid.
        let diameter = state.bodies.iter().map(|b| 2.0 * b.radius).fold(0.0, f64::max);
        let mut sim = Self::empty(n, diameter, domain, walls, shaped, gravity, rule, collapse_time)?;
        let cell_count = sim.cell_head.len();
        for (i, b) in state.bodies.iter().enumerate() {
            let on_grid = (0..3).all(|k| b.cell_xyz[k] < sim.cells_per_axis[k]);
            if !on_grid || b.cell as usize >= cell_count || b.cell != sim.flat(b.cell_xyz) {
                return Err(invalid(format!(
                    "body {i} (particle {}) is in cell {:?}, not on this box's grid of {:?} cells",
                    b.id, b.cell_xyz, sim.cells_per_axis
                )));
            }
            if !(b.time <= state.now && b.radius > 0.0 && b.mass > 0.0) {
                return Err(invalid(format!(
                    "body {i} (particle {}): local time {} after the clock {}, or radius {} / mass {} not positive",
                    b.id, b.time, state.now, b.radius, b.mass
                )));
            }
            // What the queue's tie word and the event dispatch take for granted.
            let times_ok = b.axis_crossing.iter().chain([&b.wall_time]).all(|t| !t.is_nan());
            if !times_ok || !matches!(b.wall_kind, Kind::Wall | Kind::Recheck) {
                return Err(invalid(format!(
                    "body {i} (particle {}) has crossing times {:?}, wall event time {} (none may be NaN) and wall event kind {:?} (Wall or Recheck)",
                    b.id, b.axis_crossing, b.wall_time, b.wall_kind
                )));
            }
            let wall_count = sim.walls.len() + sim.shaped.len();
            if b.wall_time < f64::INFINITY && b.wall_index as usize >= wall_count {
                return Err(invalid(format!(
                    "body {i} (particle {}) has an event with wall {}, of {wall_count} walls",
                    b.id, b.wall_index
                )));
            }
            if b.rest_wall != NONE && !sim.walls.get(b.rest_wall as usize).is_some_and(|w| w.supports_rest(&gravity)) {
                return Err(invalid(format!(
                    "body {i} (particle {}) rests on wall {}, which is not a plane it can rest on here",
                    b.id, b.rest_wall
                )));
            }
            if let Some(c) = state.contacts[i].iter().find(|c| c.partner as usize >= n) {
                return Err(invalid(format!("body {i} has a contact with body {}, of {n}", c.partner)));
            }
        }
        // The cell lists: each body once, each list starting at its one body without a
        // predecessor and linked both ways within one cell.
        let index_ok = |j: u32| j == NONE || (j as usize) < n;
        for i in 0..n {
            let (next, prev) = (state.cell_next[i], state.cell_prev[i]);
            if !index_ok(next) || !index_ok(prev) {
                return Err(invalid(format!("body {i}'s cell links {prev}/{next} are out of range")));
            }
            let cell = state.bodies[i].cell;
            let linked = |j: u32, back: &[u32]| {
                j == NONE || (back[j as usize] == i as u32 && state.bodies[j as usize].cell == cell)
            };
            if !linked(next, &state.cell_prev) || !linked(prev, &state.cell_next) {
                return Err(invalid(format!("body {i}'s cell links {prev}/{next} do not link back")));
            }
            if prev == NONE {
                let head = &mut sim.cell_head[cell as usize];
                if *head != NONE {
                    return Err(invalid(format!("cell {cell} has two first bodies, {} and {i}", *head)));
                }
                *head = i as u32;
                sim.mark_occupied(cell as usize, true);
            }
        }
        // Every body reached from the heads once (no cycle).
        let mut reached = 0usize;
        for &head in &sim.cell_head {
            let mut j = head;
            while j != NONE && reached <= n {
                reached += 1;
                j = state.cell_next[j as usize];
            }
        }
        if reached != n {
            return Err(invalid(format!("the cell lists reach {reached} of {n} bodies")));
        }
        sim.bodies = state.bodies;
        for (i, link) in sim.links.iter_mut().enumerate() {
            *link = Link {
                next: state.cell_next[i],
                prev: state.cell_prev[i],
                earliest_contact: state.earliest_contact[i],
            };
        }
        sim.contacts = state.contacts;
        sim.now = state.now;
        sim.counts = state.counts;
        sim.record = state.recording.then(Vec::new);
        for i in 0..n {
            sim.schedule(i);
        }
        Ok(sim)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use dem_contact::WaltonOperator;
    use dem_core::Particle;

    fn two_spheres() -> EventSimulation<WaltonOperator> {
        let a = Particle::solid_sphere(0, Vec3::new(2.0, 2.0, 2.0), Vec3::new(1.0, 0.0, 0.0), 0.5, 1.0);
        let b = Particle::solid_sphere(1, Vec3::new(4.0, 2.0, 2.0), Vec3::new(-1.0, 0.0, 0.0), 0.5, 1.0);
        let rule = WaltonOperator::new(1.0, -1.0, 0.0).unwrap();
        EventSimulation::new(&[a, b], EventBox::periodic(Vec3::new(6.0, 6.0, 6.0)), vec![], Vec3::zeros(), rule, 0.0)
            .unwrap()
    }

    fn restore(state: EventState, side: f64) -> Result<EventSimulation<WaltonOperator>, EventError> {
        let rule = WaltonOperator::new(1.0, -1.0, 0.0).unwrap();
        EventSimulation::from_state(
            state,
            EventBox::periodic(Vec3::new(side, side, side)),
            vec![],
            Vec3::zeros(),
            rule,
            0.0,
        )
    }

    #[test]
    fn a_restored_state_is_the_state() {
        let sim = two_spheres();
        let state = sim.state();
        let again = restore(state.clone(), 6.0).unwrap();
        assert_eq!(again.state(), state);
    }

    #[test]
    fn damaged_or_foreign_states_are_refused() {
        let state = two_spheres().state();
        let refused = |s: EventState, side: f64, what: &str| {
            let e = restore(s, side).err().unwrap_or_else(|| panic!("{what}: accepted"));
            assert!(matches!(e, EventError::State { .. }), "{what}: {e}");
        };
        // Another box: the state's bodies are in cells (2, 2, 2) and (4, 2, 2) of a 6³ grid; a
        // box of side 3 has a 3³ grid, without cell 4 along x.
        refused(state.clone(), 3.0, "a smaller box");
        let mut s = state.clone();
        s.cell_prev[0] = 1;
        refused(s, 6.0, "a link that does not link back");
        let mut s = state.clone();
        s.cell_next.pop();
        refused(s, 6.0, "a list too short");
        let mut s = state.clone();
        s.bodies[1].time = s.now + 1.0;
        refused(s, 6.0, "a body ahead of the clock");
        let mut s = state.clone();
        s.contacts[0].push(PairContact { time: 1.0, partner: 7, partner_counter: 0 });
        refused(s, 6.0, "a contact with a body that does not exist");
        let mut s = state.clone();
        s.bodies[0].axis_crossing[1] = f64::NAN;
        refused(s, 6.0, "a crossing at a time that is not a number");
        let mut s = state;
        s.bodies[1].wall_kind = Kind::Pair;
        refused(s, 6.0, "a wall event of the kind of a pair contact");
    }
}
