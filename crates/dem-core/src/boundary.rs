//! Boundaries: the [`Boundary`] trait (a geometry, a motion and a contact law of its own, the
//! wall an infinite-mass, non-spinning body), the motion of walls ([`WallMotion`]), and the
//! horizontal plane of the paper's base and lid ([`PlaneWall`]). Other shapes (a plane of any
//! orientation, a cylinder, a triangle mesh, and the set of all of them) are in
//! [`crate::shapes`].
//!
//! The horizontal plane's geometry is a parry3d-f64 half-space, so its outward normal and the
//! particle-to-plane distance follow the same conventions as every other parry shape; the
//! force loop evaluates the plane's signed distance in closed form, which equals parry's
//! `distance` (tested).

use crate::Vec3;
use crate::motion::Motion;
use dem_contact::ContactModel;
use parry3d_f64::shape::HalfSpace;
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;
use std::sync::Arc;

/// Which side of a horizontal plane the particles live on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum WallFacing {
    /// Particles above the plane (a base): the wall's inward normal is `+z`.
    Up,
    /// Particles below the plane (a lid): the wall's inward normal is `−z`.
    Down,
}

impl WallFacing {
    /// `+1` for [`WallFacing::Up`], `−1` for [`WallFacing::Down`].
    #[inline]
    pub fn sign(self) -> f64 {
        match self {
            WallFacing::Up => 1.0,
            WallFacing::Down => -1.0,
        }
    }
}

/// Motion of a wall: fixed, the vertical sinusoid of the paper's base, or any
/// [`Motion`] (a sum of harmonics, a table, a type of one's own). It translates the boundary
/// by its displacement vector ([`WallState`]); for a horizontal [`PlaneWall`] only the z
/// component moves the plane, and x and y slide it within itself (the contact's slip velocity
/// sees them; the plane's position does not change).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum WallMotion {
    /// At rest at its reference height.
    Fixed,
    /// `z(t) = z₀ + A sin(2π f t + φ)`, `u(t) = 2π f A cos(2π f t + φ)`.
    Sinusoidal {
        /// Amplitude `A` (length).
        amplitude: f64,
        /// Frequency `f` (1/time).
        frequency: f64,
        /// Phase `φ` (radians).
        phase: f64,
    },
    /// Any motion (not serialisable: built in code). Evaluated once per step, so the dynamic
    /// call costs nothing per contact.
    #[serde(skip)]
    Custom(Arc<dyn Motion>),
}

impl PartialEq for WallMotion {
    /// Fixed and sinusoidal motions by value; custom ones are equal if they are the same object.
    fn eq(&self, other: &Self) -> bool {
        match (self, other) {
            (WallMotion::Fixed, WallMotion::Fixed) => true,
            (
                WallMotion::Sinusoidal { amplitude: a, frequency: f, phase: p },
                WallMotion::Sinusoidal { amplitude: b, frequency: g, phase: q },
            ) => (a, f, p) == (b, g, q),
            (WallMotion::Custom(a), WallMotion::Custom(b)) => Arc::ptr_eq(a, b),
            _ => false,
        }
    }
}

impl WallMotion {
    /// A wall moved by `motion` ([`WallMotion::Custom`]).
    pub fn custom(motion: impl Motion + 'static) -> Self {
        WallMotion::Custom(Arc::new(motion))
    }

    /// Vertical displacement from the reference height at time `t` (length).
    #[inline]
    pub fn displacement(&self, t: f64) -> f64 {
        match self {
            WallMotion::Fixed => 0.0,
            &WallMotion::Sinusoidal { amplitude, frequency, phase } => amplitude * (TAU * frequency * t + phase).sin(),
            WallMotion::Custom(m) => m.displacement(t).z,
        }
    }

    /// Vertical velocity at time `t` (length/time).
    #[inline]
    pub fn velocity(&self, t: f64) -> f64 {
        match self {
            WallMotion::Fixed => 0.0,
            &WallMotion::Sinusoidal { amplitude, frequency, phase } => {
                TAU * frequency * amplitude * (TAU * frequency * t + phase).cos()
            }
            WallMotion::Custom(m) => m.velocity(t).z,
        }
    }

    /// Velocity in the plane of the wall (x and y; z is 0) at time `t` (length/time): zero
    /// but for a custom motion with horizontal components.
    #[inline]
    pub fn sliding_velocity(&self, t: f64) -> Vec3 {
        match self {
            WallMotion::Custom(m) => {
                let v = m.velocity(t);
                Vec3::new(v.x, v.y, 0.0)
            }
            _ => Vec3::zeros(),
        }
    }

    /// Peak speed (length/time): `2π f A` for the sinusoid, the motion's bound for a custom
    /// one; 0 for a fixed wall.
    pub fn peak_velocity(&self) -> f64 {
        match self {
            WallMotion::Fixed => 0.0,
            &WallMotion::Sinusoidal { amplitude, frequency, .. } => TAU * frequency * amplitude.abs(),
            WallMotion::Custom(m) => m.bounds().speed,
        }
    }

    /// Largest distance from the reference position (length): `|A|` for the sinusoid, the
    /// motion's bound for a custom one; 0 for a fixed wall.
    pub fn peak_displacement(&self) -> f64 {
        match self {
            WallMotion::Fixed => 0.0,
            &WallMotion::Sinusoidal { amplitude, .. } => amplitude.abs(),
            WallMotion::Custom(m) => m.bounds().displacement,
        }
    }

    /// Period (time), if the wall moves periodically: `1/f` for the sinusoid,
    /// [`Motion::period`] for a custom motion.
    pub fn period(&self) -> Option<f64> {
        match self {
            WallMotion::Fixed => None,
            &WallMotion::Sinusoidal { frequency, .. } => Some(1.0 / frequency),
            WallMotion::Custom(m) => m.period(),
        }
    }
}

/// Instantaneous placement and velocity of a boundary, evaluated once per step: boundaries
/// translate rigidly (they do not turn), so one displacement and one velocity say it all.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WallState {
    /// Height (length): for a horizontal plane, the plane's height; for another boundary, the
    /// height of its reference point (its `point`, `center` or the mesh origin) plus the
    /// vertical displacement.
    pub height: f64,
    /// Displacement of the boundary from its reference placement (length).
    pub displacement: Vec3,
    /// Velocity of the boundary (length/time); for a plane, components within the plane slide
    /// it within itself (the contact's slip velocity sees them; its position does not change).
    pub velocity: Vec3,
}

impl WallState {
    /// A boundary at its reference placement, at rest, whose reference point is at `height`
    /// (length).
    pub fn at_rest(height: f64) -> Self {
        Self { height, displacement: Vec3::zeros(), velocity: Vec3::zeros() }
    }

    /// The boundary's whole velocity (length/time).
    #[inline(always)]
    pub fn velocity_vector(&self) -> Vec3 {
        self.velocity
    }
}

/// Where a sphere touches a boundary: the contact normal and the overlap.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Touch {
    /// Unit normal from the sphere's centre towards the boundary (body i → body j).
    pub normal: Vec3,
    /// Overlap `δ = R − s` (length), with `s` the signed distance from the surface to the
    /// centre, positive on the particles' side. `δ > R` means the centre is behind the
    /// surface: the particle has escaped.
    pub overlap: f64,
}

/// A boundary the particles touch: its geometry, its motion and its own contact law. The
/// engine ([`crate::Simulation`]) is generic over the boundary type, so the geometry and the law
/// are inlined into the force loop; a set of mixed boundaries is one enum
/// ([`AnyWall`](crate::shapes::AnyWall)) or a type of one's own.
///
/// A boundary translates rigidly with its [`WallMotion`]: [`Boundary::state`] gives its
/// displacement and velocity at a time, and [`Boundary::touch`] finds the contact of a sphere
/// with the boundary so displaced. The wall is an infinite-mass body that does not spin: the
/// contact law sees `m* = m`, `R* = R` and the slip of the particle against the wall's velocity.
///
/// ```
/// use dem_contact::{ContactModel, SmoothLinear};
/// use dem_core::{Boundary, Touch, Vec3, WallMotion, WallState};
///
/// /// A sphere the particles stay outside of, fixed at the origin (radius in lengths).
/// #[derive(Clone, Debug)]
/// struct Boulder { radius: f64, law: SmoothLinear, motion: WallMotion }
///
/// impl Boundary for Boulder {
///     type Law = SmoothLinear;
///     fn name(&self) -> &str { "boulder" }
///     fn law(&self) -> &SmoothLinear { &self.law }
///     fn motion(&self) -> &WallMotion { &self.motion }
///     fn state(&self, t: f64) -> WallState { self.motion.state(0.0, t) }
///     fn touch(&self, state: &WallState, centre: &Vec3, radius: f64) -> Option<Touch> {
///         let offset = centre - state.displacement;
///         let distance = offset.norm();
///         let overlap = radius - (distance - self.radius);
///         (overlap > 0.0).then(|| Touch { normal: -offset / distance, overlap })
///     }
///     fn clearance(&self, point: &Vec3) -> f64 { point.norm() - self.radius }
/// }
///
/// let law = SmoothLinear::elastic(1e5).unwrap();
/// let boulder = Boulder { radius: 2.0, law, motion: WallMotion::Fixed };
/// let touch = boulder.touch(&boulder.state(0.0), &Vec3::new(0.0, 0.0, 2.4), 0.5).unwrap();
/// assert!((touch.overlap - 0.1).abs() < 1e-12 && touch.normal == Vec3::new(0.0, 0.0, -1.0));
/// ```
pub trait Boundary: Clone + std::fmt::Debug + Send + Sync {
    /// The contact law between a particle (body i) and this boundary (body j).
    type Law: ContactModel;

    /// Name used in outputs and errors (`base`, `lid`, ...).
    fn name(&self) -> &str;

    /// The contact law.
    fn law(&self) -> &Self::Law;

    /// The motion about the reference placement.
    fn motion(&self) -> &WallMotion;

    /// Placement and velocity at time `t` (time).
    fn state(&self, t: f64) -> WallState;

    /// The contact of a sphere of radius `radius` (length) centred at `centre` with the
    /// boundary in `state`, or `None` if they do not overlap. At most one contact per
    /// particle and boundary: where a sphere touches several faces of one boundary at once
    /// (an edge or vertex of a mesh), the boundary returns the one nearest contact.
    fn touch(&self, state: &WallState, centre: &Vec3, radius: f64) -> Option<Touch>;

    /// A lower bound on the signed distance (length) from the surface at its reference
    /// placement to `point`, positive on the particles' side. The engine skips a particle's
    /// contact test with this boundary until the next neighbour-list build when
    /// `clearance − reach − R` exceeds a skin, `reach` being the motion's largest displacement
    /// ([`WallMotion::peak_displacement`]); so it must never exceed the true distance.
    fn clearance(&self, point: &Vec3) -> f64;

    /// Whether a sphere of radius `radius` centred at `point` lies wholly on the particles'
    /// side at the reference placement (for placement checks; default from
    /// [`Boundary::clearance`], exact when the clearance is the distance).
    fn contains(&self, point: &Vec3, radius: f64) -> bool {
        self.clearance(point) >= radius
    }
}

/// The contact history a particle keeps with a boundary of type `B`: its law's.
pub type WallHistory<B> = <<B as Boundary>::Law as ContactModel>::History;

/// A horizontal plane wall with its own contact law `M` (for the lid, typically frictionless
/// and undamped; for the base, the particle law or its own parameters). The paper bed's base
/// and lid; [`Plane`](crate::shapes::Plane) is a plane of any orientation.
#[derive(Clone, Debug)]
pub struct PlaneWall<M> {
    /// Name used in outputs and errors (`base`, `lid`, ...).
    pub name: String,
    /// Reference height `z₀` (length).
    pub height: f64,
    /// Side the particles are on.
    pub facing: WallFacing,
    /// Motion about the reference height.
    pub motion: WallMotion,
    /// Contact law between a particle and this wall; the particle is body i, the wall body j.
    pub model: M,
}

impl WallMotion {
    /// The state of a boundary moved by this motion whose reference point is at height
    /// `height` (length), at time `t`: `height + z(t)`, the displacement and the velocity.
    #[inline]
    pub fn state(&self, height: f64, t: f64) -> WallState {
        match self {
            WallMotion::Fixed => WallState::at_rest(height),
            &WallMotion::Sinusoidal { .. } => {
                let dz = self.displacement(t);
                WallState {
                    height: height + dz,
                    displacement: Vec3::new(0.0, 0.0, dz),
                    velocity: Vec3::new(0.0, 0.0, self.velocity(t)),
                }
            }
            WallMotion::Custom(m) => {
                let displacement = m.displacement(t);
                WallState { height: height + displacement.z, displacement, velocity: m.velocity(t) }
            }
        }
    }
}

impl<M> PlaneWall<M> {
    /// Position and velocity at time `t`.
    #[inline]
    pub fn state(&self, t: f64) -> WallState {
        self.motion.state(self.height, t)
    }

    /// The wall's solid region as a parry half-space in the wall's frame: the returned shape
    /// has its boundary through the origin, to be placed at `(0, 0, height)`; its outward
    /// normal points from the solid towards the particles.
    pub fn half_space(&self) -> HalfSpace {
        let outward = parry3d_f64::math::Vector::new(0.0, 0.0, self.facing.sign());
        HalfSpace::new(outward)
    }

    /// Unit normal from a particle towards the wall (the contact normal, body i to body j).
    #[inline]
    pub fn contact_normal(&self) -> Vec3 {
        Vec3::new(0.0, 0.0, -self.facing.sign())
    }
}

impl<M: ContactModel> Boundary for PlaneWall<M> {
    type Law = M;

    fn name(&self) -> &str {
        &self.name
    }

    #[inline(always)]
    fn law(&self) -> &M {
        &self.model
    }

    fn motion(&self) -> &WallMotion {
        &self.motion
    }

    #[inline]
    fn state(&self, t: f64) -> WallState {
        PlaneWall::state(self, t)
    }

    /// Overlap `R − s(z − h)` with `s = ±1` the facing: one subtraction for the bed's walls.
    #[inline(always)]
    fn touch(&self, state: &WallState, centre: &Vec3, radius: f64) -> Option<Touch> {
        let sign = self.facing.sign();
        let overlap = radius - sign * (centre.z - state.height);
        (overlap > 0.0).then(|| Touch { normal: Vec3::new(0.0, 0.0, -sign), overlap })
    }

    #[inline]
    fn clearance(&self, point: &Vec3) -> f64 {
        self.facing.sign() * (point.z - self.height)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sinusoid_velocity_is_derivative() {
        let m = WallMotion::Sinusoidal { amplitude: 0.3, frequency: 2.2576, phase: 0.4 };
        for &t in &[0.0, 0.1, 0.37, 1.3] {
            let h = 1e-6;
            let numeric = (m.displacement(t + h) - m.displacement(t - h)) / (2.0 * h);
            assert!((numeric - m.velocity(t)).abs() < 1e-6, "{numeric} {}", m.velocity(t));
        }
        // Seed: u_b = 2π A f = 4.2555 √(gd) for A = 0.3, f = 2.2576.
        assert!((m.peak_velocity() - 4.2555).abs() < 1e-3);
    }

    /// The closed-form signed distance equals parry's point-to-half-space distance outside the
    /// solid.
    #[test]
    fn distance_matches_parry() {
        use parry3d_f64::query::PointQuery;
        for facing in [WallFacing::Up, WallFacing::Down] {
            let model = dem_contact::SmoothLinear::elastic(1e5).unwrap();
            let wall = PlaneWall { name: "w".into(), height: 2.0, facing, motion: WallMotion::Fixed, model };
            let state = wall.state(0.0);
            let shape = wall.half_space();
            for z in [2.5, 3.0, 1.0, 0.5, 1.7] {
                let d = wall.clearance(&Vec3::new(0.3, -0.2, z));
                assert_eq!(d, wall.facing.sign() * (z - state.height));
                if d > 0.0 {
                    let pose = parry3d_f64::math::Pose::from_translation(parry3d_f64::math::Vector::new(0.0, 0.0, 2.0));
                    let p = parry3d_f64::math::Vector::new(0.3, -0.2, z);
                    let pd = shape.distance_to_point(&pose, p, true);
                    assert!((pd - d).abs() < 1e-12, "{facing:?} z={z}: parry {pd} ours {d}");
                }
            }
        }
    }
}
