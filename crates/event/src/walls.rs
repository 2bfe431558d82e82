//! Hard walls of the event-driven engine: the [`HardWall`] trait, which a wall of one's own
//! implements, and two built-in walls moved rigidly by a [`WallMotion`]: a [`Plane`] of any
//! orientation and a vertical [`Cylinder`] the particles fill; [`Wall`] holds either (a set of
//! mixed walls without dynamic dispatch).
//!
//! What the engine needs of a wall, for a sphere of radius `R` in free flight under gravity
//! ([`Flight`]: `x(t) = x₀ + v₀ (t − t₀) + ½ g (t − t₀)²`):
//! * [`HardWall::first_contact`]: the first time in `[from, horizon]` at which the sphere
//!   touches the wall while approaching, never later than the true first contact, or
//!   [`Contact::Undecided`] after a bounded number of steps (the engine looks again from there);
//! * [`HardWall::contact_normal`] and [`HardWall::velocity`]: the unit normal at contact, from the
//!   sphere into the wall, and the wall's velocity there, for the collision operator;
//! * [`HardWall::reaches`]: whether a sphere whose centre is in an axis-aligned box (a cell)
//!   can touch the wall at any time, so that each cell lists only the walls it can reach;
//! * [`HardWall::gap`]: the gap at a time, for the placement check at the start.
//!
//! **Bounds for the search.** A wall that moves is found by conservative advancement
//! ([`crate::flight::first_contact`]), which needs `|f''| ≤ M` for the gap `f` over the time
//! searched (`docs/physics.md` §10). Let `A` be the motion's bound on the wall's acceleration
//! (`Motion::bounds().acceleration`, which the constructors require finite), `V` its bound on
//! the speed and `D` on the displacement.
//! * Plane with inward unit normal `n̂` through `p`, displaced by `u(t)`: `f = n̂·(x − p − u) − R`,
//!   `f'' = n̂·g − n̂·ü`, so `M = |n̂·g| + A` at all times.
//! * Vertical cylinder of radius `R_c` about the displaced axis, sphere inside: with `d(t)` the
//!   horizontal offset of the sphere's centre from the axis, `ρ = |d|` and `L = R_c − R`, the
//!   search uses `f = (L² − ρ²)/(2L)`: zero exactly where the gap `L − ρ` is, equal to it to
//!   first order there (`f = (L − ρ)(L + ρ)/(2L)`), and smooth through the axis, where
//!   `L − ρ` is not (`ρ'' = |d'_⊥|²/ρ` is unbounded as `ρ → 0`). Then `f'' = −(|d'|² + d·d'')/L`
//!   with `d'' = g_xy − ü_xy`, `|d''| ≤ |g_xy| + A`; before the first contact the sphere is
//!   inside, `ρ ≤ L`, so `|f''| ≤ (S² + L (|g_xy| + A))/L` where `S` bounds `|d'|`. Over a
//!   window `[t, t + W]`, `|d'| ≤ |d'(t)| + (|g_xy| + A) W` and `|d'| ≤ |v_xy(t)| + |g_xy| W + V`:
//!   `S` is the smaller. With `g_xy = 0` and `V` finite the second holds for all time and one
//!   window covers the search; otherwise the search runs window by window, each long enough
//!   (`W = (|d'(t)| + √(L (|g_xy| + A)))/(|g_xy| + A)`) that `S` at most doubles the speed plus
//!   the speed scale `√(L (|g_xy| + A))`. A bound that holds only up to the first root still
//!   makes the search safe: a step `τ*` computed from `t` can pass a root `t₀` only if the
//!   lower bound `f + f'τ − ½Mτ²`, valid on `[t, t₀]`, were positive at `t₀ − t`, which
//!   `f(t₀) = 0` forbids. (A start a rounding outside the wall, just after a collision, takes
//!   `max(L, ρ)` for `L` in the `|d·d''|` term.)
//!
//! **Precision.** The search stops at a gap below [`WALL_TOLERANCE`] (10⁻¹²), a time
//! `10⁻¹²/|f'|` before the root: for a graze (`f' → 0`) far more than rounding. Up to
//! [`POLISH_STEPS`] more conservative steps ([`polished_contact`]) bring the gap to rounding
//! and the time to `rounding/|f'|`, never past the root.
//!
//! **Exact cases.** A wall whose acceleration bound is zero moves at a constant velocity `w`
//! (a fixed wall, `w = 0`): a plane's gap is then the quadratic `c + b τ + ½ (n̂·g) τ²`, and a
//! cylinder's, under gravity along z, has a straight relative path `d₀ + (v_xy − w_xy) τ`, so
//! `|d|² = L²` is a quadratic too; both are solved in closed form. A cylinder under gravity
//! with x or y components has a quartic and takes the bounded search above. A sphere on the
//! wall and receding (the collision just made) is not counted again: its next contact is the
//! later root where the gap closes.
//!
//! ```
//! use dem_core::{Vec3, WallMotion};
//! use dem_event::flight::Contact;
//! use dem_event::walls::{Cylinder, Flight, HardWall};
//!
//! // A sphere of radius 0.5 on the axis of a fixed cylinder of radius 3, moving at 2 along x:
//! // its centre reaches 2.5 from the axis at t = 1.25.
//! let drum = Cylinder::new("drum", Vec3::zeros(), 3.0, WallMotion::Fixed).unwrap();
//! let flight = Flight {
//!     position: Vec3::zeros(),
//!     velocity: Vec3::new(2.0, 0.0, 1.0),
//!     time: 0.0,
//!     radius: 0.5,
//!     gravity: Vec3::new(0.0, 0.0, -1.0),
//! };
//! let Contact::At(t) = drum.first_contact(&flight, 0.0, f64::INFINITY) else { panic!() };
//! assert!((t - 1.25).abs() < 1e-15);
//! assert_eq!(drum.contact_normal(&flight.position_at(t), t), Vec3::x());
//! ```

use crate::engine::{PlaneRule, WALL_TOLERANCE};
use crate::flight::{Contact, Gap, first_contact, position_after, quadratic_roots, velocity_after};
use dem_core::motion::{Motion, MotionBounds};
use dem_core::{Vec3, WallMotion};

/// Windows of the cylinder's search (each of up to [`crate::flight::MAX_ADVANCES`] steps)
/// before it reports [`Contact::Undecided`].
pub const MAX_WINDOWS: usize = 64;

/// Errors in building a wall.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum WallError {
    /// The motion does not bound the wall's acceleration.
    #[error(
        "wall '{wall}': its motion's acceleration bound is {value}, not a finite value >= 0; the event-driven engine finds contacts with a moving wall by stepping with a bound on its acceleration, so the motion must have one (a motion with jumps in velocity has none)"
    )]
    UnboundedAcceleration {
        /// The wall's name.
        wall: String,
        /// The bound the motion gave (length/time²).
        value: f64,
    },
    /// A setting of the geometry out of range.
    #[error("wall '{wall}': {name} = {value} is out of range: allowed {allowed}")]
    OutOfRange {
        /// The wall's name.
        wall: String,
        /// The setting.
        name: &'static str,
        /// Its value (a vector's norm for a vector).
        value: f64,
        /// What is allowed.
        allowed: &'static str,
    },
}

/// The bounds of `motion`, refused if its acceleration bound is not finite and `>= 0` (the
/// search of a moving wall steps by it): for the constructor of a wall of one's own.
pub fn motion_bounds(wall: &str, motion: &WallMotion) -> Result<MotionBounds, WallError> {
    let bounds = Motion::bounds(motion);
    let a = bounds.acceleration;
    if !(a >= 0.0 && a.is_finite()) {
        return Err(WallError::UnboundedAcceleration { wall: wall.to_string(), value: a });
    }
    Ok(bounds)
}

/// A sphere in free flight under gravity: its state at `time`, and the gravity it falls in.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Flight {
    /// Centre at `time` (length).
    pub position: Vec3,
    /// Velocity at `time` (length/time).
    pub velocity: Vec3,
    /// Time of the state (time).
    pub time: f64,
    /// Radius (length).
    pub radius: f64,
    /// Gravity (length/time²).
    pub gravity: Vec3,
}

impl Flight {
    /// Centre at time `t` (length): `x₀ + v₀ (t − t₀) + ½ g (t − t₀)²`.
    #[inline]
    pub fn position_at(&self, t: f64) -> Vec3 {
        position_after(&self.position, &self.velocity, &self.gravity, t - self.time)
    }

    /// Velocity at time `t` (length/time): `v₀ + g (t − t₀)`.
    #[inline]
    pub fn velocity_at(&self, t: f64) -> Vec3 {
        velocity_after(&self.velocity, &self.gravity, t - self.time)
    }
}

/// A hard wall of the event-driven engine: a rigid body of infinite mass that does not spin,
/// which spheres in free flight hit. Implement it for a wall of one's own; the built-ins are
/// [`Plane`] and [`Cylinder`].
///
/// The engine relies on [`HardWall::first_contact`] never reporting a contact later than the
/// first one (a missed contact lets a sphere through the wall) and on [`HardWall::reaches`]
/// never answering `false` for a cell from which a sphere can touch the wall. A moving wall's
/// contact is best found with [`crate::flight::first_contact`] from a [`Gap`] whose curvature
/// bounds `|gap''|`, and its motion's acceleration bound checked by [`motion_bounds`].
///
/// ```
/// use dem_core::{Vec3, WallMotion};
/// use dem_event::flight::{Contact, first_crossing};
/// use dem_event::walls::{Flight, HardWall};
///
/// /// A fixed horizontal floor at height 0 (a one-line wall of one's own).
/// #[derive(Debug)]
/// struct Floor(WallMotion);
///
/// impl HardWall for Floor {
///     fn name(&self) -> &str { "floor" }
///     fn motion(&self) -> &WallMotion { &self.0 }
///     fn gap(&self, centre: &Vec3, radius: f64, _t: f64) -> f64 { centre.z - radius }
///     fn first_contact(&self, f: &Flight, from: f64, horizon: f64) -> Contact {
///         let (z, vz) = (f.position_at(from).z, f.velocity_at(from).z);
///         match first_crossing(z, vz, f.gravity.z, f.radius) {
///             Some(t) if from + t <= horizon => Contact::At(from + t),
///             _ => Contact::None,
///         }
///     }
///     fn contact_normal(&self, _centre: &Vec3, _t: f64) -> Vec3 { -Vec3::z() }
///     fn reaches(&self, lo: &Vec3, _hi: &Vec3, radius: f64) -> bool { lo.z <= radius }
/// }
///
/// let floor = Floor(WallMotion::Fixed);
/// let g = Vec3::new(0.0, 0.0, -2.0);
/// let f = Flight { position: Vec3::new(0.0, 0.0, 1.5), velocity: Vec3::zeros(), time: 0.0, radius: 0.5, gravity: g };
/// // Falls 1 under g = 2 in 1.
/// assert_eq!(floor.first_contact(&f, 0.0, 10.0), Contact::At(1.0));
/// ```
pub trait HardWall: std::fmt::Debug {
    /// Name, for messages and outputs.
    fn name(&self) -> &str;

    /// The rigid translation that moves the wall.
    fn motion(&self) -> &WallMotion;

    /// The gap (length) between a sphere of radius `radius` centred at `centre` and the wall
    /// at time `t`: positive on the particles' side, zero at contact, negative behind.
    fn gap(&self, centre: &Vec3, radius: f64, t: f64) -> f64;

    /// The first time `t` with `from ≤ t ≤ horizon` at which `flight` touches the wall while
    /// approaching ([`Contact::At`], the gap there at most [`WALL_TOLERANCE`]-small), never
    /// later than the true first contact; [`Contact::None`] if there is none in the interval;
    /// or [`Contact::Undecided`] at a time up to which there is none, after a bounded number
    /// of steps. `from` is not before `flight.time`.
    fn first_contact(&self, flight: &Flight, from: f64, horizon: f64) -> Contact;

    /// Unit normal at contact from a sphere centred at `centre` into the wall at time `t`.
    fn contact_normal(&self, centre: &Vec3, t: f64) -> Vec3;

    /// The wall's velocity at time `t` (length/time): its motion's, by default.
    fn velocity(&self, t: f64) -> Vec3 {
        Motion::velocity(self.motion(), t)
    }

    /// How its collisions are resolved: by the simulation's rule (the default) or elastic and
    /// smooth.
    fn rule(&self) -> PlaneRule {
        PlaneRule::Particles
    }

    /// Whether a sphere of radius at most `radius` (length) whose centre is in the box
    /// `[lo, hi]` (length; components may be infinite, for the outer cells) can touch the
    /// wall at some time: `true` whenever it can (`false` only where it cannot).
    fn reaches(&self, lo: &Vec3, hi: &Vec3, radius: f64) -> bool;
}

/// Conservative steps taken past [`WALL_TOLERANCE`] by [`polished_contact`].
pub const POLISH_STEPS: usize = 8;

/// [`crate::flight::first_contact`] with `WALL_TOLERANCE`, its contact then moved on towards
/// the root by up to [`POLISH_STEPS`] more conservative steps (each the first root of the
/// lower bound `f + f'τ − ½Mτ²`, so never past the gap's root): near a simple root each step
/// squares the gap's ratio to `f'²/M`, so a contact found at a gap of 10⁻¹² is brought to
/// rounding, and its time to `rounding/|f'|`, however slow the approach (a graze), instead of
/// `10⁻¹²/|f'|`. Stops early where the gap is no longer positive or closing, or a step would
/// not move the time or pass the horizon.
pub fn polished_contact(gap: &impl Gap, start: f64, horizon: f64) -> Contact {
    let found = first_contact(gap, start, horizon, WALL_TOLERANCE);
    let Contact::At(mut t) = found else { return found };
    let m = gap.curvature();
    for _ in 0..POLISH_STEPS {
        let (f, rate) = (gap.gap(t), gap.rate(t));
        if !(f > 0.0 && rate < 0.0) {
            break;
        }
        // The lower bound's first root (its form without cancellation for M f ≪ f'²), or
        // the straight line's when the gap has no curvature.
        let step = if m > 0.0 { 2.0 * f / (-rate + (rate * rate + 2.0 * m * f).sqrt()) } else { f / -rate };
        let next = t + step;
        if next <= t || next > horizon {
            break;
        }
        t = next;
    }
    Contact::At(t)
}

/// The first time in `[from, horizon]` at which the gap `c + b τ + ½ a τ²` (`τ = t − from`)
/// is zero and closing (`b + a τ < 0`), or at once if it is closed already and closing.
fn quadratic_contact(c: f64, b: f64, a: f64, from: f64, horizon: f64) -> Contact {
    if c <= 0.0 && b < 0.0 {
        return Contact::At(from);
    }
    let Some((lo, hi)) = quadratic_roots(0.5 * a, b, c) else { return Contact::None };
    match [lo, hi].into_iter().find(|&tau| tau >= 0.0 && b + a * tau < 0.0) {
        Some(tau) if from + tau <= horizon => Contact::At(from + tau),
        _ => Contact::None,
    }
}

/// A plane through `point` with unit normal `normal` pointing into the particles' side, of any
/// orientation (an inclined floor, a box's side wall, a tilted lid), translated rigidly by
/// its motion: at time `t` it passes through `point + u(t)`. A velocity within the plane
/// slides it within itself (the collision sees it in the slip; the gap does not).
#[derive(Clone, Debug)]
pub struct Plane {
    name: String,
    point: Vec3,
    normal: Vec3,
    motion: WallMotion,
    bounds: MotionBounds,
    rule: PlaneRule,
}

impl Plane {
    /// The plane named `name` through `point` (length) with inward normal `normal` (any
    /// finite non-zero length: it is normalised), moved by `motion`. Refuses a motion without
    /// a finite acceleration bound ([`WallError::UnboundedAcceleration`]).
    pub fn new(name: impl Into<String>, point: Vec3, normal: Vec3, motion: WallMotion) -> Result<Self, WallError> {
        let name = name.into();
        let length = normal.norm();
        if !(length > 0.0 && length.is_finite()) {
            return Err(WallError::OutOfRange {
                wall: name,
                name: "normal",
                value: length,
                allowed: "a finite, non-zero vector",
            });
        }
        if !point.iter().all(|c| c.is_finite()) {
            return Err(WallError::OutOfRange {
                wall: name,
                name: "point",
                value: point.norm(),
                allowed: "finite coordinates",
            });
        }
        let bounds = motion_bounds(&name, &motion)?;
        Ok(Self { name, point, normal: normal / length, motion, bounds, rule: PlaneRule::Particles })
    }

    /// The plane colliding by `rule` instead of the simulation's ([`PlaneRule::Particles`],
    /// the default).
    pub fn with_rule(self, rule: PlaneRule) -> Self {
        Self { rule, ..self }
    }

    /// A point of the plane at its reference placement (length).
    pub fn point(&self) -> Vec3 {
        self.point
    }

    /// The unit normal into the particles' side.
    pub fn normal(&self) -> Vec3 {
        self.normal
    }

    /// The motion's bounds (displacement, speed, acceleration).
    pub fn bounds(&self) -> MotionBounds {
        self.bounds
    }
}

/// A plane's gap `n̂·(x − p − u) − R` along a flight, with `|gap''| ≤ |n̂·g| + A`.
struct PlaneGap<'a> {
    plane: &'a Plane,
    flight: &'a Flight,
    curvature: f64,
}

impl Gap for PlaneGap<'_> {
    #[inline]
    fn gap(&self, t: f64) -> f64 {
        self.plane.gap(&self.flight.position_at(t), self.flight.radius, t)
    }

    #[inline]
    fn rate(&self, t: f64) -> f64 {
        self.plane.normal.dot(&(self.flight.velocity_at(t) - Motion::velocity(&self.plane.motion, t)))
    }

    fn curvature(&self) -> f64 {
        self.curvature
    }
}

impl HardWall for Plane {
    fn name(&self) -> &str {
        &self.name
    }

    fn motion(&self) -> &WallMotion {
        &self.motion
    }

    fn rule(&self) -> PlaneRule {
        self.rule
    }

    /// `n̂·(x − p − u(t)) − R`.
    #[inline]
    fn gap(&self, centre: &Vec3, radius: f64, t: f64) -> f64 {
        self.normal.dot(&(centre - self.point - Motion::displacement(&self.motion, t))) - radius
    }

    /// Exact for a wall without acceleration (the quadratic gap), by conservative advancement
    /// with `M = |n̂·g| + A` otherwise.
    fn first_contact(&self, flight: &Flight, from: f64, horizon: f64) -> Contact {
        let a_wall = self.bounds.acceleration;
        if a_wall == 0.0 {
            // The wall moves at its constant velocity w: c + b τ + ½ (n̂·g) τ².
            let c = self.gap(&flight.position_at(from), flight.radius, from);
            let b = self.normal.dot(&(flight.velocity_at(from) - Motion::velocity(&self.motion, from)));
            return quadratic_contact(c, b, self.normal.dot(&flight.gravity), from, horizon);
        }
        let gap = PlaneGap { plane: self, flight, curvature: self.normal.dot(&flight.gravity).abs() + a_wall };
        polished_contact(&gap, from, horizon)
    }

    /// `−n̂`, wherever the sphere is.
    #[inline]
    fn contact_normal(&self, _centre: &Vec3, _t: f64) -> Vec3 {
        -self.normal
    }

    /// A centre at contact has `n̂·(x − p) = R + n̂·u ≤ R + D`: the box reaches the plane if its
    /// lowest point along `n̂` is within `R + D` of the reference plane (or behind it).
    fn reaches(&self, lo: &Vec3, hi: &Vec3, radius: f64) -> bool {
        let mut lowest = -self.normal.dot(&self.point);
        for k in 0..3 {
            // The corner lowest along n̂; a zero component adds nothing (not 0 × ∞).
            let n = self.normal[k];
            if n > 0.0 {
                lowest += n * lo[k];
            } else if n < 0.0 {
                lowest += n * hi[k];
            }
        }
        // A NaN answers true (the safe side).
        let bound = radius + self.bounds.displacement;
        lowest <= bound || lowest.is_nan() || bound.is_nan()
    }
}

/// A vertical circular cylinder of radius `R_c` about the axis through `centre` parallel to z,
/// the particles inside (a container's side wall), infinite along the axis and translated
/// rigidly by its motion (a vertical component slides it along itself: the collision sees it
/// in the slip).
#[derive(Clone, Debug)]
pub struct Cylinder {
    name: String,
    centre: Vec3,
    radius: f64,
    motion: WallMotion,
    bounds: MotionBounds,
    rule: PlaneRule,
}

impl Cylinder {
    /// The cylinder named `name` of radius `radius` (length, > 0) about the vertical axis
    /// through `centre` (length), moved by `motion`. Refuses a motion without a finite
    /// acceleration bound ([`WallError::UnboundedAcceleration`]).
    pub fn new(name: impl Into<String>, centre: Vec3, radius: f64, motion: WallMotion) -> Result<Self, WallError> {
        let name = name.into();
        if !(radius > 0.0 && radius.is_finite()) {
            return Err(WallError::OutOfRange {
                wall: name,
                name: "radius",
                value: radius,
                allowed: "a finite value > 0",
            });
        }
        if !centre.iter().all(|c| c.is_finite()) {
            return Err(WallError::OutOfRange {
                wall: name,
                name: "centre",
                value: centre.norm(),
                allowed: "finite coordinates",
            });
        }
        let bounds = motion_bounds(&name, &motion)?;
        Ok(Self { name, centre, radius, motion, bounds, rule: PlaneRule::Particles })
    }

    /// The cylinder colliding by `rule` instead of the simulation's
    /// ([`PlaneRule::Particles`], the default).
    pub fn with_rule(self, rule: PlaneRule) -> Self {
        Self { rule, ..self }
    }

    /// A point of the axis at the reference placement (length).
    pub fn centre(&self) -> Vec3 {
        self.centre
    }

    /// The radius `R_c` (length).
    pub fn radius(&self) -> f64 {
        self.radius
    }

    /// The motion's bounds (displacement, speed, acceleration).
    pub fn bounds(&self) -> MotionBounds {
        self.bounds
    }

    /// The horizontal offset `d` (length) of `centre` from the axis displaced to time `t`.
    #[inline]
    fn offset(&self, centre: &Vec3, t: f64) -> (f64, f64) {
        let u = Motion::displacement(&self.motion, t);
        (centre.x - self.centre.x - u.x, centre.y - self.centre.y - u.y)
    }
}

/// A cylinder's scaled gap `f = (L² − ρ²)/(2L)` along a flight, with `curvature` bounding
/// `|f''|` over the window searched.
struct CylinderGap<'a> {
    cylinder: &'a Cylinder,
    flight: &'a Flight,
    /// `L = R_c − R` (length).
    reach: f64,
    curvature: f64,
}

impl CylinderGap<'_> {
    /// The offset `d` from the axis and its rate `d'` at `t`, horizontal.
    #[inline]
    fn relative(&self, t: f64) -> ((f64, f64), (f64, f64)) {
        let d = self.cylinder.offset(&self.flight.position_at(t), t);
        let v = self.flight.velocity_at(t);
        let w = Motion::velocity(&self.cylinder.motion, t);
        (d, (v.x - w.x, v.y - w.y))
    }
}

impl Gap for CylinderGap<'_> {
    #[inline]
    fn gap(&self, t: f64) -> f64 {
        let ((dx, dy), _) = self.relative(t);
        let l = self.reach;
        // (L − ρ)(L + ρ)/(2L) with ρ² taken whole: no square root.
        (l * l - (dx * dx + dy * dy)) / (2.0 * l)
    }

    /// `f' = −d·d'/L`.
    #[inline]
    fn rate(&self, t: f64) -> f64 {
        let ((dx, dy), (ux, uy)) = self.relative(t);
        -(dx * ux + dy * uy) / self.reach
    }

    fn curvature(&self) -> f64 {
        self.curvature
    }
}

impl HardWall for Cylinder {
    fn name(&self) -> &str {
        &self.name
    }

    fn motion(&self) -> &WallMotion {
        &self.motion
    }

    fn rule(&self) -> PlaneRule {
        self.rule
    }

    /// `R_c − R − ρ`, `ρ` the centre's distance from the displaced axis.
    #[inline]
    fn gap(&self, centre: &Vec3, radius: f64, t: f64) -> f64 {
        let (dx, dy) = self.offset(centre, t);
        self.radius - radius - dx.hypot(dy)
    }

    /// Exact for a wall without acceleration under gravity along z (the quadratic
    /// `|d₀ + u τ|² = L²`); by conservative advancement window by window otherwise (the module's
    /// bound). A sphere wider than the cylinder touches it at once.
    fn first_contact(&self, flight: &Flight, from: f64, horizon: f64) -> Contact {
        let l = self.radius - flight.radius;
        if l <= 0.0 || l.is_nan() {
            return Contact::At(from);
        }
        let g = &flight.gravity;
        let g_xy = g.x.hypot(g.y);
        let a_wall = self.bounds.acceleration;
        let relative = |t: f64| {
            let d = self.offset(&flight.position_at(t), t);
            let v = flight.velocity_at(t);
            let w = Motion::velocity(&self.motion, t);
            (d, (v.x - w.x, v.y - w.y), v.x.hypot(v.y))
        };
        if a_wall == 0.0 && g_xy == 0.0 {
            // Straight relative path d₀ + u τ: |u|² τ² + 2 (d₀·u) τ + |d₀|² − L² = 0, leaving
            // (d·d' > 0) at the root; at or outside the wall and leaving: at once.
            let ((dx, dy), (ux, uy), _) = relative(from);
            let (a, b, c) = (ux * ux + uy * uy, dx * ux + dy * uy, dx * dx + dy * dy - l * l);
            if c >= 0.0 && b > 0.0 {
                return Contact::At(from);
            }
            let Some((lo, hi)) = quadratic_roots(a, 2.0 * b, c) else { return Contact::None };
            return match [lo, hi].into_iter().find(|&tau| tau >= 0.0 && b + a * tau > 0.0) {
                Some(tau) if from + tau <= horizon => Contact::At(from + tau),
                _ => Contact::None,
            };
        }
        let k = g_xy + a_wall; // bound on |d''|
        let v_bound = self.bounds.speed;
        let mut t = from;
        for _ in 0..MAX_WINDOWS {
            let ((dx, dy), (ux, uy), v_xy) = relative(t);
            let rho = dx.hypot(dy);
            let relative_speed = ux.hypot(uy);
            // The window and the bound S on |d'| over it.
            let (speed, end) = if g_xy == 0.0 && v_bound.is_finite() {
                (v_xy + v_bound, f64::INFINITY)
            } else {
                let w = (relative_speed + (l * k).sqrt()) / k;
                ((relative_speed + k * w).min(v_xy + g_xy * w + v_bound), t + w)
            };
            // |f''| ≤ (S² + ρ_max |d''|)/L, ρ_max = L inside (a start a rounding outside the
            // wall counts its own ρ).
            let curvature = (speed * speed + l.max(rho) * k) / l;
            let gap = CylinderGap { cylinder: self, flight, reach: l, curvature };
            match polished_contact(&gap, t, end.min(horizon)) {
                Contact::None if end < horizon => t = end,
                found => return found,
            }
        }
        Contact::Undecided(t)
    }

    /// Radially outwards from the displaced axis through the centre (`x̂` on the axis itself,
    /// where any radial direction is as good).
    #[inline]
    fn contact_normal(&self, centre: &Vec3, t: f64) -> Vec3 {
        let (dx, dy) = self.offset(centre, t);
        let rho = dx.hypot(dy);
        if rho > 0.0 { Vec3::new(dx / rho, dy / rho, 0.0) } else { Vec3::x() }
    }

    /// A centre at contact is `L = R_c − R` from the displaced axis, so at least `L − D` from
    /// the reference axis: the box reaches the wall if its corner farthest from the axis (in
    /// x, y) is that far (`R` the largest radius: smaller spheres reach farther out).
    fn reaches(&self, lo: &Vec3, hi: &Vec3, radius: f64) -> bool {
        let fx = (lo.x - self.centre.x).abs().max((hi.x - self.centre.x).abs());
        let fy = (lo.y - self.centre.y).abs().max((hi.y - self.centre.y).abs());
        let (far, bound) = (fx.hypot(fy), self.radius - radius - self.bounds.displacement);
        // A NaN answers true (the safe side).
        far >= bound || far.is_nan() || bound.is_nan()
    }
}

/// One of the built-in walls: a set of mixed walls as one type, each call a `match` (no
/// dynamic dispatch).
#[derive(Clone, Debug)]
pub enum Wall {
    /// A plane of any orientation.
    Plane(Plane),
    /// A vertical cylinder, particles inside.
    Cylinder(Cylinder),
}

impl From<Plane> for Wall {
    fn from(plane: Plane) -> Self {
        Wall::Plane(plane)
    }
}

impl From<Cylinder> for Wall {
    fn from(cylinder: Cylinder) -> Self {
        Wall::Cylinder(cylinder)
    }
}

/// `wall.$call` on whichever wall it holds.
macro_rules! each {
    ($wall:expr, $w:ident => $call:expr) => {
        match $wall {
            Wall::Plane($w) => $call,
            Wall::Cylinder($w) => $call,
        }
    };
}

impl HardWall for Wall {
    fn name(&self) -> &str {
        each!(self, w => w.name())
    }

    fn motion(&self) -> &WallMotion {
        each!(self, w => w.motion())
    }

    #[inline]
    fn gap(&self, centre: &Vec3, radius: f64, t: f64) -> f64 {
        each!(self, w => w.gap(centre, radius, t))
    }

    #[inline]
    fn first_contact(&self, flight: &Flight, from: f64, horizon: f64) -> Contact {
        each!(self, w => w.first_contact(flight, from, horizon))
    }

    #[inline]
    fn contact_normal(&self, centre: &Vec3, t: f64) -> Vec3 {
        each!(self, w => w.contact_normal(centre, t))
    }

    #[inline]
    fn velocity(&self, t: f64) -> Vec3 {
        each!(self, w => w.velocity(t))
    }

    fn reaches(&self, lo: &Vec3, hi: &Vec3, radius: f64) -> bool {
        each!(self, w => w.reaches(lo, hi, radius))
    }

    fn rule(&self) -> PlaneRule {
        each!(self, w => w.rule())
    }
}
