//! Resting on a fixed plane: the end of a bouncing body's infinite sequence of impacts.
//!
//! With `e_n < 1` a body bouncing on a fixed base makes infinitely many impacts in a finite
//! time: each flight lasts `2 v_k/g` with `v_k = e^k v₀`, so the flights sum to
//! `2 v₀/(g (1 − e))` (a Zeno sequence), which an event-driven engine never reaches. The rule
//! here ends it, for planes with [`rest_speed`](super::HardPlane::rest_speed) `v_rest > 0` that
//! are fixed and face against gravity ([`supports_rest`](super::HardPlane::supports_rest)):
//!
//! * **Coming to rest.** After a collision with such a plane, if the body's normal speed away
//!   from it is below `v_rest`, the body is put at rest on it: its normal velocity set to 0,
//!   its height to contact exactly. The rule replaces the remaining tail of impacts
//!   `v_K, e v_K, …` (`v_K < v_rest`), whose flights would have lasted `2 v_K/(g (1 − e))`:
//!   the body rests at most `2 v_rest/(g (1 − e))` earlier than the series says.
//! * **Flight while resting.** The plane's reaction balances gravity's normal component, so
//!   a resting body flies with `(g_x, g_y, 0)`: it keeps its height and its normal velocity 0
//!   exactly. Its cell crossings, its contacts with other planes and its pair contacts are
//!   predicted with that flight, and it has no contact with its own plane.
//! * **Tangential motion.** A resting body keeps the tangential velocity and the spin its last
//!   collision left it with, and slides on them: the plane exerts no friction on a resting
//!   body (no rolling or sliding resistance is modelled). The truncated tail would have
//!   changed them by at most its friction impulse, `μ` times its normal impulse
//!   `m (1 + e) v_K/(1 − e)`, which is of the order of `v_rest` like the truncation itself;
//!   setting them to zero instead (when the rule "sticks") would err by the whole tangential
//!   velocity, and Walton's operator reports sticking also for smooth rules (`β₀ = −1`) and
//!   head-on impacts, where nothing should stop.
//! * **Collisions of a resting body.** The plane holds it along its normal `N̂`: in a pair
//!   collision whose impulse would push it into the plane (a sphere falling onto it), the
//!   collision is resolved with the resting body's inverse mass times `1 − (n̂·N̂)²`, its
//!   effective inverse mass along the pair normal `n̂` when it can move only along the plane;
//!   the impulse is then applied to it at its true mass with the normal component removed
//!   (taken by the plane), so it stays resting, and the pair's momentum along the plane is
//!   conserved. For a smooth collision this is exact: the normal relative velocity leaves
//!   reversed times `e_n` against the held body. (With friction the tangential impulse is the
//!   rule's for the effective masses, an approximation.) Resolving as usual and then
//!   stopping the pushed body would leave a falling sphere of equal mass still approaching
//!   after an impact within `acos √(2e/(1 + e))` of the vertical (25° at `e = 0.7`), to
//!   collide again at the same instant, its speed shrinking geometrically without end;
//!   bouncing the pushed body off its plane sends it back into the falling one at once.
//!   A collision that gives a
//!   resting body a velocity away from its plane lifts it off: it flies again from there.
//!   A collision with another wall (a plane or a wall of another shape) that pushes it
//!   into its own plane is not resolved with the held mass: the body's velocity into its
//!   plane is set to zero afterwards (the plane takes it). Exact for a vertical wall (its
//!   impulse has no component along the plane's normal); a wall tilted from the vertical can
//!   leave the body approaching it again at the same instant, a case not handled yet (no
//!   test combines resting with walls of other shapes; `dem run` leaves resting off).
//! * **Slow collisions.** While some plane supports resting, a pair collision in which the
//!   two approach slower than `v_slow`, the largest rest speed of those planes, is elastic
//!   and smooth (the TC model's rule, chosen by speed instead of time). Otherwise spheres
//!   settling on resting ones collapse as a ball on the plate does: a sphere bouncing on a
//!   resting one, or two flying ones squeezed onto it, collide ever faster with bounces
//!   shrinking geometrically, and the run stops at the limit, where they press into each
//!   other with no normal velocity (measured without this rule, e = 0.7, μ = 0.5, no TC: 50
//!   spheres dropped on a 12 × 12 plate stuck so at t ≈ 10, 80 on 8 × 8 at t ≈ 5–10, millions
//!   of events at one instant). Elastic, the slow collisions keep normal speeds of the order of `v_slow`, so
//!   the bounces last about `2 v_slow/g` or more, while the held impulses push the resting
//!   spheres aside along the plate and the bouncing ones slide off; the loss forgone, under
//!   `½ m* v_slow²` a collision, is of the order of what resting drops. Resting spheres
//!   meeting slowly along the plate bounce elastically too, which rules out their collapse in
//!   the plane. Collisions faster than `v_slow` keep the rule's restitution.
//! * **At the start.** A body placed on such a plane (gap at most [`WALL_TOLERANCE`]) with
//!   normal speed away from it in `[0, v_rest)` starts at rest.
//!
//! What the rule does not do: it models no lasting contact between spheres. A sphere on top
//! of resting ones (a stack) keeps making small elastic bounces instead of lying still, and a
//! packing of more than a layer rattles at a high rate of slow collisions (measured: 80
//! spheres on an 8 × 8 plate, about 10⁵ events per unit time, mostly slow collisions). A
//! collapse of flying spheres at speeds above `v_slow` is the TC model's to prevent.
//!
//! Where it is kept: the plane a body rests on is a field of the body's record; the settings
//! are the planes' ([`rest_speed`](super::HardPlane::rest_speed)); what derives from them
//! (whether any plane supports resting, `v_slow`, the resting flight's acceleration) is set
//! by [`EventSimulation::new`] (`set_up_resting`, for a state built another way).

use super::{
    Body, EventError, EventSimulation, NONE, PairContact, WALL_TOLERANCE, accelerated_pair_contact, pair_contact,
};
use crate::walls::HardWall;
use dem_contact::{CollisionBody, CollisionOperator};
use dem_core::Vec3;

// The body record stays three cache lines (its layout: `Body`).
const _: () = assert!(std::mem::size_of::<Body>() == 192);

impl<R: CollisionOperator, W: HardWall> EventSimulation<R, W> {
    /// The plane (an index into [`EventSimulation::walls`]) that body `i` (in the order of
    /// the particles given to [`EventSimulation::new`]) rests on, or `None` while it flies.
    /// See [`HardPlane::rest_speed`](super::HardPlane::rest_speed) and the module's rule.
    pub fn resting_on(&self, i: usize) -> Option<usize> {
        let w = self.bodies[i].rest_wall;
        (w != NONE).then_some(w as usize)
    }

    /// The acceleration of body `b`'s free flight (length/time²): gravity, or gravity less
    /// its normal component while it rests.
    #[inline]
    pub(super) fn body_gravity(&self, b: &Body) -> &Vec3 {
        if self.can_rest && b.rest_wall != NONE { &self.rest_gravity } else { &self.gravity }
    }

    /// Derives the resting settings from the walls and gravity (whether any plane supports
    /// resting, the slow-collision speed, a resting body's acceleration): at construction.
    pub(super) fn set_up_resting(&mut self) {
        let gravity = self.gravity;
        self.can_rest = self.walls.iter().any(|w| w.supports_rest(&gravity));
        self.slow_speed =
            self.walls.iter().filter(|w| w.supports_rest(&gravity)).map(|w| w.rest_speed).fold(0.0, f64::max);
        self.rest_gravity = Vec3::new(gravity.x, gravity.y, 0.0);
    }

    /// Every plane's rest speed finite and at least 0.
    pub(super) fn check_rest_speeds(&self) -> Result<(), EventError> {
        for wall in &self.walls {
            if !(wall.rest_speed >= 0.0 && wall.rest_speed.is_finite()) {
                return Err(EventError::OutOfRange {
                    name: "rest_speed",
                    value: wall.rest_speed,
                    allowed: "a finite speed >= 0 (0: no resting)",
                });
            }
        }
        Ok(())
    }

    /// Puts body `i` at rest on the first plane that supports resting it touches (gap at most
    /// [`WALL_TOLERANCE`]) with a normal speed away from it below the plane's rest speed.
    pub(super) fn rest_at_start(&mut self, i: usize) {
        let b = &self.bodies[i];
        let found = self.walls.iter().position(|wall| {
            let s = wall.facing.sign();
            let gap = s * (b.position.z - wall.height) - b.radius;
            let away = s * b.velocity.z;
            wall.supports_rest(&self.gravity) && gap <= WALL_TOLERANCE && (0.0..wall.rest_speed).contains(&away)
        });
        if let Some(w) = found {
            self.put_to_rest(i, w);
        }
    }

    /// Body `i` (its stored state at the clock) at rest on plane `w`: normal velocity 0, centre
    /// at contact height.
    fn put_to_rest(&mut self, i: usize, w: usize) {
        let wall = &self.walls[w];
        let b = &mut self.bodies[i];
        b.velocity.z = 0.0;
        b.position.z = wall.height + wall.facing.sign() * b.radius;
        b.rest_wall = w as u32;
        self.counts.rests += 1;
    }

    /// After body `i`'s collision with plane `w` (its velocities settled): a resting body
    /// (on another plane) lifted off or held ([`Self::lift_off`]); a flying one put at rest on
    /// `w` if `w` supports it and the body leaves slower than its rest speed. Returns the
    /// body as it leaves, for the record.
    pub(super) fn rest_after_wall(&mut self, i: usize, w: usize) -> CollisionBody {
        if self.bodies[i].rest_wall != NONE {
            self.lift_off(i);
        } else {
            let wall = &self.walls[w];
            let away = wall.facing.sign() * self.bodies[i].velocity.z;
            if wall.supports_rest(&self.gravity) && away < wall.rest_speed {
                self.put_to_rest(i, w);
            }
        }
        self.collision_body(i)
    }

    /// A resting body `i` after a collision (its stored state at the clock): flying again if
    /// its velocity points away from its plane, held on it (normal velocity 0) if into it.
    pub(super) fn lift_off(&mut self, i: usize) {
        let w = self.bodies[i].rest_wall;
        if w == NONE {
            return;
        }
        let s = self.walls[w as usize].facing.sign();
        let b = &mut self.bodies[i];
        let away = s * b.velocity.z;
        if away > 0.0 {
            b.rest_wall = NONE;
        } else if away < 0.0 {
            b.velocity.z = 0.0;
        }
    }

    /// Whether bodies `i` and `j` (one resting, one flying, their states at the clock) are at
    /// a predicted contact but not closing (`(v_i − v_j)·n̂ ≤ 0`, by this rounding of the
    /// approach): a fallback, since [`accelerated_pair_contact`] reports contacts at a turning
    /// point of the gap only once clearly closing. Then nothing is resolved (an operator must
    /// be given approaching bodies) and both look again from here; returns true. Pairs of the
    /// same flight (a straight relative motion) never get here: their predicted contacts close.
    pub(super) fn receding_with_resting(&mut self, i: usize, j: usize, normal: &Vec3) -> bool {
        let (a, b) = (&self.bodies[i], &self.bodies[j]);
        if (a.rest_wall == NONE) == (b.rest_wall == NONE) || (a.velocity - b.velocity).dot(normal) > 0.0 {
            return false;
        }
        for k in [i, j] {
            let b = &mut self.bodies[k];
            b.counter = b.counter.wrapping_add(1);
        }
        self.predict(i);
        self.predict(j);
        true
    }

    /// Whether a pair collision (`first` and `second` along `normal`, from the first to the
    /// second) is slow: approaching slower than `slow_speed`, and so elastic and smooth.
    pub(super) fn is_slow(&self, first: &CollisionBody, second: &CollisionBody, normal: &Vec3) -> bool {
        (first.velocity - second.velocity).dot(normal) < self.slow_speed
    }

    /// The pair collision of bodies `i` and `j` (`first` and `second`, along `normal` from the
    /// first to the second) with a resting body held by its plane: as [`Self::resolve`] when
    /// no resting body is pushed into its plane; otherwise resolved again with each pushed
    /// body's inverse mass times `1 − n_z²` and the impulse applied to it at its true mass
    /// less its normal (vertical) component (the module's rule). Returns the bodies after and
    /// whether it stuck.
    pub(super) fn resolve_supported(
        &self,
        i: usize,
        j: usize,
        first: &CollisionBody,
        second: &CollisionBody,
        normal: &Vec3,
        tc: bool,
    ) -> (CollisionBody, CollisionBody, bool) {
        let (a1, a2, sticking) = self.resolve(first, second, normal, tc);
        let pushed = |k: usize, before: &CollisionBody, after: &CollisionBody| {
            let w = self.bodies[k].rest_wall;
            w != NONE && self.walls[w as usize].facing.sign() * (after.velocity.z - before.velocity.z) < 0.0
        };
        let held = [pushed(i, first, &a1), pushed(j, second, &a2)];
        if !held[0] && !held[1] {
            return (a1, a2, sticking);
        }
        // Held along the vertical, a body moves along n̂ by its in-plane part only: the
        // impulse J n̂ changes the normal relative speed by J (1 − n_z²)/m for it.
        let keep = 1.0 - normal.z * normal.z;
        let (mut c1, mut c2) = (*first, *second);
        if held[0] {
            c1.inverse_mass *= keep;
        }
        if held[1] {
            c2.inverse_mass *= keep;
        }
        let (b1, b2, sticking) = self.resolve(&c1, &c2, normal, tc);
        // The impulse on the first body, from whichever body moved in the operator's view:
        // Δv₁ = J/m₁', Δv₂ = −J/m₂' (both held only by friction, never both of zero mass
        // along n̂: that needs n̂ vertical, whose normal impulse pushes one body up).
        let impulse = if c2.inverse_mass > 0.0 {
            (second.velocity - b2.velocity) / c2.inverse_mass
        } else if c1.inverse_mass > 0.0 {
            (b1.velocity - first.velocity) / c1.inverse_mass
        } else {
            Vec3::zeros()
        };
        let hold = |is_held: bool, before: &CollisionBody, after: CollisionBody, impulse: Vec3| {
            if !is_held {
                return after;
            }
            let mut out = after;
            out.inverse_mass = before.inverse_mass;
            out.velocity = before.velocity + impulse * before.inverse_mass;
            out.velocity.z = 0.0; // the plane takes the normal part
            out
        };
        (hold(held[0], first, b1, impulse), hold(held[1], second, b2, -impulse), sticking)
    }

    /// Body `i`'s pair contacts with the bodies of the 27 cells about it, found afresh
    /// ([`Self::predict`] where bodies may rest). Out of line, with locals of its own, so that
    /// the search without resting keeps its state in registers as before (measured with
    /// cachegrind: chosen per cell, or sharing the caller's locals, it cost the gas without
    /// resting about 5 % more instructions; so, about 2 %).
    #[inline(never)]
    pub(super) fn search_neighbours_resting(&mut self, i: usize) {
        let mut found = std::mem::take(&mut self.contacts[i]);
        found.clear();
        let me = self.state_at(i, self.now);
        self.for_each_neighbour_cell(self.bodies[i].cell_xyz, |cell| {
            self.search_cell_resting(i, &me, cell, &mut found)
        });
        self.contacts[i] = found;
    }

    /// Body `i`'s pair contacts with the bodies of the cells that became adjacent when it
    /// crossed from cell `old` to `new` along `axis` (`up`: the upper face), added to those
    /// it has ([`Self::cross`] where bodies may rest; out of line as
    /// [`Self::search_neighbours_resting`]).
    #[inline(never)]
    pub(super) fn search_new_cells_resting(&mut self, i: usize, old: [u32; 3], new: [u32; 3], axis: usize, up: bool) {
        let mut found = std::mem::take(&mut self.contacts[i]);
        let me = self.state_at(i, self.now);
        self.for_each_new_cell(old, new, axis, up, |cell| self.search_cell_resting(i, &me, cell, &mut found));
        self.contacts[i] = found;
    }

    /// [`Self::search_cell`] where bodies may rest: a pair of different flights (one resting,
    /// one flying) has relative acceleration `g`'s normal component, and its contact is the
    /// first root of a quartic ([`accelerated_pair_contact`]); pairs of one flight are straight
    /// relative to each other, as without resting.
    #[inline(always)]
    fn search_cell_resting(&self, i: usize, me: &(Vec3, Vec3), cell: usize, found: &mut Vec<PairContact>) {
        if !self.is_occupied(cell) {
            return;
        }
        let mut j = self.cell_head[cell];
        let now = self.now;
        let (pi, vi) = me;
        let ri = self.bodies[i].radius;
        let gi = *self.body_gravity(&self.bodies[i]);
        while j != NONE {
            let k = j as usize;
            j = self.links[k].next;
            if k == i {
                continue;
            }
            let (pj, vj) = self.state_at(k, now);
            let r = self.minimum_image(pj - pi);
            let b = &self.bodies[k];
            let gk = self.body_gravity(b);
            let contact = ri + b.radius;
            let t = if *gk == gi {
                pair_contact(&r, &(vj - vi), contact)
            } else {
                accelerated_pair_contact(&r, &(vj - vi), &(gk - gi), contact)
            };
            if let Some(t) = t {
                found.push(PairContact { time: now + t, partner: k as u32, partner_counter: b.counter });
            }
        }
    }
}
